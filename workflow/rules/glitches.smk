# Stage 6d: Table I raw and with the tracking glitches repaired (issue 25, item 5;
# aedmp.experiments.glitch_repair). The glitches themselves are found in preprocessing
# (rule find_glitches, preprocess.smk). For each movement of glitch_study.movements:
#
#   1. a repaired copy of its dataset, `{dataset}__repaired` (preprocess_repaired_dataset:
#      the same trials and settings, glitch_repair = interpolate);
#   2. the training set Table I's reading uses, cut from that copy
#      (derive_repaired_training_set, e.g. `kicking__repaired__one_sequence`), and its models
#      trained by the training rules (trainset `..__repaired..`);
#   3. the reading evaluated on it (evaluate_repaired_reading) beside the raw result of the
#      protocol study (results/protocols/{table1_protocol}/{dataset}.json);
#   4. with glitch_study.heldout, for those movements in generalisation.movements: the fold
#      models and held-out representation of the generalisation stage on the repaired copy
#      (its rules with dataset `{dataset}__repaired`: train_folds_* on the repaired folds
#      `{dataset}__repaired__loo{trial}`, heldout_representation ->
#      results/generalisation/heldout_{dataset}__repaired.json) beside the raw
#      heldout_{dataset}.json (results/tables/glitch_repair_heldout.csv).
#
# Nothing here is tuned: the threshold comes from the angular-speed distribution only.


rule preprocess_repaired_dataset:
    group:
        "preprocess"
    priority: DATA_PRIORITY
    input:
        status=trial_status_files,
        code=step_code("preprocess_repaired_dataset"),
    output:
        npz="results/data/{dataset}__repaired.npz",
        meta="results/data/{dataset}__repaired.json",
    params:
        dataset_name=lambda w: f"{w.dataset}__repaired",
        trials=lambda w: DATASETS[w.dataset]["trials"],
        frames=config["preprocess"]["frames"],
        segmentation=lambda w: segmentation_setting(w.dataset, "segmentation"),
        window_frames=lambda w: segmentation_setting(w.dataset, "window_frames"),
        start_frame=lambda w: segmentation_setting(w.dataset, "start_frame"),
        segments_per_trial=lambda w: segmentation_setting(w.dataset, "segments_per_trial"),
        variance_threshold=config["preprocess"]["variance_threshold"],
        glitch_threshold_deg_s=config["preprocess"]["glitch_threshold_deg_s"],
        glitch_max_s=config["preprocess"]["glitch_max_s"],
        glitch_repair="interpolate",
    conda:
        CONDA_ENV
    log:
        "logs/preprocess/{dataset}__repaired.log",
    benchmark:
        "results/benchmarks/glitches/preprocess_{dataset}.tsv"
    script:
        "../scripts/step.py"


rule derive_repaired_training_set:
    """derive_training_set on the repaired copy of a dataset."""
    group:
        "training"
    priority: DATA_PRIORITY
    input:
        data="results/data/{dataset}__repaired.npz",
        code=step_code("derive_repaired_training_set"),
    output:
        npz="results/data/{dataset}__repaired__{subset}.npz",
        meta="results/data/{dataset}__repaired__{subset}.json",
    params:
        subset=lambda w: w.subset,
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
    wildcard_constraints:
        subset=r"one_sequence|first\d+|loo\d+_\d+",
    conda:
        CONDA_ENV
    log:
        "logs/preprocess/{dataset}__repaired__{subset}.log",
    benchmark:
        "results/benchmarks/glitches/derive_{dataset}__{subset}.tsv"
    script:
        "../scripts/step.py"


rule evaluate_repaired_reading:
    """Table I's reading of III-B (table1_protocol) on the repaired copy of a dataset."""
    group:
        "evaluation"
    input:
        unpack(repaired_reading_inputs),
        code=step_code("evaluate_repaired_reading"),
    output:
        "results/glitch_repair/repaired/{dataset}.json",
    params:
        reading=config["table1_protocol"],
        trainset=lambda w: repaired_trainset(reading_trainset(config["table1_protocol"], w.dataset)),
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
        seeds=SEEDS,
        dmp=DMP_SETTINGS,
        n_components=config["pca"]["n_components"],
    conda:
        CONDA_ENV
    log:
        "logs/glitches/evaluate_{dataset}.log",
    benchmark:
        "results/benchmarks/glitches/evaluate_{dataset}.tsv"
    script:
        "../scripts/step.py"


rule glitch_repair_table:
    group:
        "evaluation"
    input:
        raw=lambda w: [
            f"results/protocols/{config['table1_protocol']}/{d}.json"
            for d in glitch_study_movements()
        ],
        repaired=lambda w: [
            f"results/glitch_repair/repaired/{d}.json" for d in glitch_study_movements()
        ],
        repaired_meta=lambda w: [
            f"results/data/{d}__repaired.json" for d in glitch_study_movements()
        ],
        heldout_raw=lambda w: [f"{GEN_DIR}/heldout_{d}.json" for d in glitch_heldout_movements()],
        heldout_repaired=lambda w: [
            f"{GEN_DIR}/heldout_{d}__repaired.json" for d in glitch_heldout_movements()
        ],
        glitches="results/metrics/glitches.json",
        code=step_code("glitch_repair_table"),
    output:
        csv="results/tables/glitch_repair.csv",
        heldout_csv="results/tables/glitch_repair_heldout.csv",
        summary="results/metrics/glitch_repair.json",
    params:
        movements=lambda w: glitch_study_movements(),
        heldout_movements=lambda w: glitch_heldout_movements(),
        protocol=config["table1_protocol"],
        verdict={
            k: GENERALISATION[k] for k in ("verdict_alpha", "bootstrap_samples", "bootstrap_seed")
        },
        # the datasets each table reads (their glitch counts: the same raw and repaired
        # where there is none)
        table_datasets=lambda w: {
            "table1": [d for d in config["table1_movements"] if d in available_datasets()],
            "table2": [IMPUTATION["dataset"]],
            "heldout": generalisation_movements(),
        },
    conda:
        CONDA_ENV
    log:
        "logs/glitches/glitch_repair_table.log",
    benchmark:
        "results/benchmarks/glitches/glitch_repair_table.tsv"
    script:
        "../scripts/step.py"
