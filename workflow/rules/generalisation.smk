# Stage 6c: does AE-DMP generalise better than a DMP in joint space? (issue 11;
# aedmp.experiments.generalisation)
#
#   1. held-out representation: leave one trial out of each movement; every model of a
#      fold is trained on the other trials only (derive_training_set `{dataset}__loo{trial}`:
#      normalisation refitted on them) and represents the held-out sequence;
#   2. goal changes that stay human (the Table I models of the movement);
#   3. the missing section of an unseen trial by a MAP fit (the fold models).
#
# Fold training (generalisation.fold_training): `batched` = every fold (and fold seed) of a
# movement trained as ONE vmapped job (train_folds_autoencoder / train_folds_aedmp /
# train_folds_vaedmp: all folds have N-1 sequences of 70 frames), the cost-effective default;
# `per_fold` = one job per fold through the training rules of training.smk and vaedmp.smk
# (trainset `{dataset}__loo{trial}`, every seed), independent jobs for a cluster. Same
# hyper-parameters as Table I either way. VAE-DMP (vaedmp.smk) is represented and sent to new
# goals like AE-DMP. The fold models and the held-out representation also take a movement's
# repaired copy (`dataset` = FOLD_DATASET, e.g. `kicking__repaired`: the glitch study's
# held-out reading, glitches.smk); the other rules take the configured datasets only.

GENERALISATION = config["generalisation"]
FOLD_SEEDS = SEEDS[: GENERALISATION["fold_seeds"]]
GEN_DIR = "results/generalisation"
FIT_SETTINGS = {
    k: GENERALISATION[k]
    for k in ("refine_steps", "refine_lr", "map_steps", "map_lr", "map_strengths", "map_shrinkages")
}


rule train_folds_autoencoder:
    group:
        "training"
    priority: FOLD_PRIORITY
    input:
        data=fold_datasets,
        code=step_code("train_folds_autoencoder"),
    output:
        models=f"{GEN_DIR}/models/{{dataset}}/ae_folds.pt",
        histories=f"{GEN_DIR}/models/{{dataset}}/ae_folds.history.json",
    params:
        seeds=FOLD_SEEDS,
        autoencoder=AUTOENCODER_SETTINGS,
        training=PRETRAIN_SETTINGS,
    wildcard_constraints:
        dataset=FOLD_DATASET,
    conda:
        CONDA_ENV
    log:
        "logs/generalisation/ae_folds_{dataset}.log",
    benchmark:
        "results/benchmarks/generalisation/ae_folds_{dataset}.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"


rule train_folds_aedmp:
    group:
        "training"
    priority: FOLD_PRIORITY
    input:
        data=fold_datasets,
        autoencoders=f"{GEN_DIR}/models/{{dataset}}/ae_folds.pt",
        code=step_code("train_folds_aedmp"),
    output:
        models=f"{GEN_DIR}/models/{{dataset}}/aedmp_folds.pt",
        histories=f"{GEN_DIR}/models/{{dataset}}/aedmp_folds.history.json",
    params:
        seeds=FOLD_SEEDS,
        lambda_forcing=TRAINING["lambda_forcing"],
        eta_sparse=0.0,
        dmp=DMP_SETTINGS,
        training=FINETUNE_SETTINGS,
    wildcard_constraints:
        dataset=FOLD_DATASET,
    conda:
        CONDA_ENV
    log:
        "logs/generalisation/aedmp_folds_{dataset}.log",
    benchmark:
        "results/benchmarks/generalisation/aedmp_folds_{dataset}.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"


rule train_folds_vaedmp:
    group:
        "training"
    priority: FOLD_PRIORITY
    input:
        data=fold_datasets,
        code=step_code("train_folds_vaedmp"),
    output:
        models=f"{GEN_DIR}/models/{{dataset}}/vaedmp_folds.pt",
        histories=f"{GEN_DIR}/models/{{dataset}}/vaedmp_folds.history.json",
    params:
        seeds=FOLD_SEEDS,
        autoencoder=AUTOENCODER_SETTINGS,
        dmp=DMP_SETTINGS,
        vaedmp=VAEDMP_SETTINGS,
        device=TRAINING["device"],
        optimizer=TRAINING["optimizer"],
        precision=TRAINING["precision"],
    wildcard_constraints:
        dataset=FOLD_DATASET,
    conda:
        CONDA_ENV
    log:
        "logs/generalisation/vaedmp_folds_{dataset}.log",
    benchmark:
        "results/benchmarks/generalisation/vaedmp_folds_{dataset}.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"


rule heldout_representation:
    group:
        "experiments"
    priority: FOLD_PRIORITY
    input:
        unpack(fold_model_inputs),
        unpack(fold_vaedmp_inputs),
        data="results/data/{dataset}.npz",
        folds=fold_datasets,
        code=step_code("heldout_representation"),
    output:
        f"{GEN_DIR}/heldout_{{dataset}}.json",
    params:
        seeds=FOLD_SEEDS,
        dmp=DMP_SETTINGS,
        n_components=config["pca"]["n_components"],
        fit=FIT_SETTINGS,
    wildcard_constraints:
        dataset=FOLD_DATASET,
    conda:
        CONDA_ENV
    log:
        "logs/generalisation/heldout_{dataset}.log",
    benchmark:
        "results/benchmarks/generalisation/heldout_{dataset}.tsv"
    script:
        "../scripts/step.py"


rule unseen_missing_section:
    group:
        "experiments"
    priority: FOLD_PRIORITY
    input:
        unpack(fold_model_inputs),
        data="results/data/{dataset}.npz",
        folds=fold_datasets,
        code=step_code("unseen_missing_section"),
    output:
        f"{GEN_DIR}/missing_{{dataset}}.json",
    params:
        seeds=FOLD_SEEDS,
        dmp=DMP_SETTINGS,
        n_components=config["pca"]["n_components"],
        n_observed=config["experiments"]["missing_section_observed"],
        fit=FIT_SETTINGS,
    conda:
        CONDA_ENV
    log:
        "logs/generalisation/missing_{dataset}.log",
    benchmark:
        "results/benchmarks/generalisation/missing_{dataset}.tsv"
    script:
        "../scripts/step.py"


rule goal_generalisation:
    group:
        "experiments"
    input:
        data="results/data/{dataset}.npz",
        autoencoders=expand("results/models/{{dataset}}/ae_seed{seed}.pt", seed=SEEDS),
        aedmp=expand("results/models/{{dataset}}/aedmp_seed{seed}.pt", seed=SEEDS),
        vaedmp=expand("results/models/{{dataset}}/vaedmp_seed{seed}.pt", seed=SEEDS),
        status=lambda w: eval_status(w.dataset),
        code=step_code("goal_generalisation"),
    output:
        metrics=f"{GEN_DIR}/goal_{{dataset}}.json",
        arrays=f"{GEN_DIR}/goal_{{dataset}}.npz",
    params:
        seeds=SEEDS,
        dmp=DMP_SETTINGS,
        n_components=config["pca"]["n_components"],
        fractions=GENERALISATION["fractions"],
        contact_cm=GENERALISATION["contact_cm"],
    conda:
        CONDA_ENV
    log:
        "logs/generalisation/goal_{dataset}.log",
    benchmark:
        "results/benchmarks/generalisation/goal_{dataset}.tsv"
    script:
        "../scripts/step.py"


rule generalisation_tables:
    group:
        "experiments"
    input:
        heldout=lambda w: [f"{GEN_DIR}/heldout_{d}.json" for d in generalisation_movements()],
        missing=lambda w: [f"{GEN_DIR}/missing_{d}.json" for d in generalisation_movements()],
        goal=lambda w: [f"{GEN_DIR}/goal_{d}.json" for d in generalisation_movements()],
        code=step_code("generalisation_tables"),
    output:
        heldout=report(
            "results/tables/heldout.csv",
            caption="../report/heldout_table.rst",
            category="Generalisation",
        ),
        missing="results/tables/missing_section_unseen.csv",
        goal=report(
            "results/tables/goal_generalisation.csv",
            caption="../report/goal_generalisation_table.rst",
            category="Generalisation",
        ),
        summary="results/metrics/generalisation.json",
        verdicts="results/tables/heldout_verdicts.csv",
    params:
        seeds=FOLD_SEEDS,
        fold_training=GENERALISATION["fold_training"],
        movements=GENERALISATION["movements"],
        verdict={
            k: GENERALISATION[k] for k in ("verdict_alpha", "bootstrap_samples", "bootstrap_seed")
        },
    conda:
        CONDA_ENV
    log:
        "logs/generalisation/tables.log",
    benchmark:
        "results/benchmarks/generalisation/tables.tsv"
    script:
        "../scripts/step.py"


rule fig_generalisation:
    group:
        "figures"
    input:
        summary="results/metrics/generalisation.json",
        arrays=lambda w: [f"{GEN_DIR}/goal_{d}.npz" for d in generalisation_movements()],
        status=lambda w: [eval_status(d) for d in generalisation_movements()],
        code=step_code("fig_generalisation"),
    output:
        goal_png=report(
            "results/figures/goal_generalisation.png",
            caption="../report/goal_generalisation.rst",
            category="Generalisation",
        ),
        goal_pdf="results/figures/goal_generalisation.pdf",
        sticks_png=report(
            "results/figures/goal_sticks.png",
            caption="../report/goal_sticks.rst",
            category="Generalisation",
        ),
        sticks_pdf="results/figures/goal_sticks.pdf",
        heldout_png=report(
            "results/figures/heldout.png",
            caption="../report/heldout.rst",
            category="Generalisation",
        ),
        heldout_pdf="results/figures/heldout.pdf",
    params:
        dpi=200,
    conda:
        CONDA_ENV
    log:
        "logs/figures/generalisation.log",
    benchmark:
        "results/benchmarks/figures/generalisation.tsv"
    script:
        "../scripts/step.py"
