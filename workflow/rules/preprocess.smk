# Stage 2: trials -> normalised 50-channel, 70-frame datasets (paper III-A).


rule preprocess_dataset:
    input:
        status=trial_status_files,
        code=step_code("preprocess_dataset"),
    output:
        npz="results/data/{dataset}.npz",
        meta="results/data/{dataset}.json",
    params:
        trials=lambda w: DATASETS[w.dataset]["trials"],
        frames=config["preprocess"]["frames"],
        segmentation=lambda w: segmentation_setting(w.dataset, "segmentation"),
        window_frames=lambda w: segmentation_setting(w.dataset, "window_frames"),
        start_frame=lambda w: segmentation_setting(w.dataset, "start_frame"),
        segments_per_trial=lambda w: segmentation_setting(w.dataset, "segments_per_trial"),
        variance_threshold=config["preprocess"]["variance_threshold"],
    conda:
        CONDA_ENV
    log:
        "logs/preprocess/{dataset}.log",
    benchmark:
        "results/benchmarks/preprocess/{dataset}.tsv"
    script:
        "../scripts/step.py"
