# Stage 3 (a check, not a training step): which segmentation protocol brings the plain
# joint-space DMP row closest to the paper's? Uses no learned model. docs/design.md records
# the result; the configured protocol is compared with the closest one.

CALIBRATION_MOVEMENTS = [m for m in ["walking", "balance", "kicking", "punching"] if m in DATASETS]


rule calibrate_segmentation:
    input:
        status=[
            f"{RESOURCES}/status/{DATASETS[m]['eval_trial']}.json" for m in CALIBRATION_MOVEMENTS
        ],
        code=step_code("calibrate_segmentation"),
    output:
        json="results/calibration/segmentation.json",
        md="results/calibration/segmentation.md",
    params:
        movements=CALIBRATION_MOVEMENTS,
        candidates=[{"segmentation": "resample"}]
        + [{"segmentation": "window", "window_frames": n} for n in (70, 105, 140, 210, 280)],
        configured={k: config["preprocess"][k] for k in ("segmentation", "window_frames")},
        frames=config["preprocess"]["frames"],
        variance_threshold=config["preprocess"]["variance_threshold"],
        dmp=DMP_SETTINGS,
    conda:
        CONDA_ENV
    log:
        "logs/calibrate_segmentation.log",
    benchmark:
        "results/benchmarks/calibrate_segmentation.tsv"
    script:
        "../scripts/step.py"
