# Stage 3 (a check, not a training step): which segmentation protocol brings the plain
# joint-space DMP row closest to the paper's? Uses no learned model. The README records
# the result; the configured protocol is compared with the closest one.

CALIBRATION_MOVEMENTS = [m for m in ["walking", "balance", "kicking", "punching"] if m in DATASETS]


rule calibrate_segmentation:
    input:
        status=[f"{RESOURCES}/status/{DATASETS[m]['eval_trial']}.json" for m in CALIBRATION_MOVEMENTS],
        code=code("steps.data", "experiments.calibration", "experiments.paper", "data.preprocess", "dmp"),
    output:
        json="results/calibration/segmentation.json",
        md="results/calibration/segmentation.md",
    params:
        movements=CALIBRATION_MOVEMENTS,
        candidates=[{"segmentation": "resample"}] + [{"segmentation": "window", "window_frames": n} for n in (70, 105, 140, 210, 280)],
        configured={k: config["preprocess"][k] for k in ("segmentation", "window_frames")},
        frames=config["preprocess"]["frames"],
        variance_threshold=config["preprocess"]["variance_threshold"],
        n_kernels=config["dmp"]["n_kernels"],
        alpha_z=config["dmp"]["alpha_z"],
        forcing=config["dmp"]["forcing"],
        ridge=config["dmp"]["ridge"],
    conda:
        CONDA_ENV
    log:
        "logs/calibrate_segmentation.log",
    script:
        "../scripts/calibrate_segmentation.py"
