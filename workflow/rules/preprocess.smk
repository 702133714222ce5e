# Stage 2: trials -> normalised 50-channel, 70-frame datasets (paper III-A).


rule preprocess_dataset:
    group:
        "preprocess"
    priority: DATA_PRIORITY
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
        glitch_threshold_deg_s=config["preprocess"]["glitch_threshold_deg_s"],
        glitch_max_s=config["preprocess"]["glitch_max_s"],
        glitch_repair=config["preprocess"]["glitch_repair"],
    conda:
        CONDA_ENV
    log:
        "logs/preprocess/{dataset}.log",
    benchmark:
        "results/benchmarks/preprocess/{dataset}.tsv"
    script:
        "../scripts/step.py"


rule derive_training_set:
    """A subset of a dataset that models are trained on: `one_sequence` = the evaluation
    trial alone (Table I's one_sequence reading), `first{n}` = the first n trials (the
    capacity curve), `loo{trial}` = every trial but that one (a leave-one-out fold of the
    generalisation stage). The normalisation is refitted on the subset."""
    group:
        "training"
    priority: DATA_PRIORITY
    input:
        data="results/data/{dataset}.npz",
        code=step_code("derive_training_set"),
    output:
        npz="results/data/{dataset}__{subset}.npz",
        meta="results/data/{dataset}__{subset}.json",
    params:
        subset=lambda w: w.subset,
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
    wildcard_constraints:
        subset=r"one_sequence|first\d+|loo\d+_\d+",
    conda:
        CONDA_ENV
    log:
        "logs/preprocess/{dataset}__{subset}.log",
    benchmark:
        "results/benchmarks/preprocess/{dataset}__{subset}.tsv"
    script:
        "../scripts/step.py"


rule find_glitches:
    """Tracking glitches (aedmp.data.glitches) of every trial of the config, whatever the
    repair setting: the list, and the angular-speed percentiles the threshold stands on."""
    group:
        "preprocess"
    priority: DATA_PRIORITY
    input:
        status=[
            f"{RESOURCES}/status/{t}.json"
            for t in sorted({t for d in DATASETS.values() for t in d["trials"]})
        ],
        code=step_code("find_glitches"),
    output:
        csv="results/data/glitches.csv",
        summary="results/metrics/glitches.json",
    params:
        trials=sorted({t for d in DATASETS.values() for t in d["trials"]}),
        datasets={name: list(d["trials"]) for name, d in DATASETS.items()},
        glitch_threshold_deg_s=config["preprocess"]["glitch_threshold_deg_s"],
        glitch_max_s=config["preprocess"]["glitch_max_s"],
        glitch_repair=config["preprocess"]["glitch_repair"],
    conda:
        CONDA_ENV
    log:
        "logs/preprocess/find_glitches.log",
    benchmark:
        "results/benchmarks/preprocess/find_glitches.tsv"
    script:
        "../scripts/step.py"
