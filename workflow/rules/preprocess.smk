# Stage 2: trials -> normalised 50-channel, 70-frame datasets (paper III-A).


rule preprocess_dataset:
    input:
        status=trial_status_files,
        code=code("data"),
    output:
        npz="results/data/{dataset}.npz",
        meta="results/data/{dataset}.json",
    params:
        trials=lambda w: DATASETS[w.dataset]["trials"],
        frames=config["preprocess"]["frames"],
        segmentation=config["preprocess"]["segmentation"],
        window_frames=config["preprocess"]["window_frames"],
        start_frame=config["preprocess"]["start_frame"],
        segments_per_trial=config["preprocess"]["segments_per_trial"],
        variance_threshold=config["preprocess"]["variance_threshold"],
    log:
        "logs/preprocess/{dataset}.log",
    benchmark:
        "results/benchmarks/preprocess/{dataset}.tsv"
    script:
        "../scripts/preprocess_dataset.py"
