# Stage 7: the experiments of III-C..III-F.
#
#   III-D missing joints (Fig 9)            -> imputation
#   III-D Table II, in sample and held out  -> table2_readings
#   III-E missing section (Fig 10)          -> missing_section
#   III-C novel motion generation (Figs 7-8) -> generation
#   III-F changing the goal attractor (Fig 11) -> goal_change
#
# III-D and III-E test on trials no model saw: heldout_split holds imputation.test_trials
# out of imputation.dataset, and heldout_autoencoder / heldout_aedmp train on the rest with
# exactly the settings of pretrain_autoencoder / train_aedmp (`use rule`; needs
# training.smk included first). Table II is computed under both readings of III-D by
# table2_readings: in sample (the Table I models) and held out over every
# leave-one-trial-out fold of the generalisation stage (needs generalisation.smk first).
# Everything else uses the models of training.smk.

from types import SimpleNamespace

IMPUTATION = config["imputation"]
EXPERIMENTS = config["experiments"]
HELDOUT = f"results/experiments/heldout/{IMPUTATION['dataset']}"
GENERATION_DATASET = "walking_jogging"  # III-C: walking and jogging in one model
GOAL_CHANGE_DATASET = "punching"  # III-F: the paper's punching movement


rule heldout_split:
    group:
        "training"
    input:
        data="results/data/{dataset}.npz",
        code=step_code("heldout_split"),
    output:
        train="results/experiments/heldout/{dataset}/train.npz",
        train_meta="results/experiments/heldout/{dataset}/train.json",
        test="results/experiments/heldout/{dataset}/test.npz",
        test_meta="results/experiments/heldout/{dataset}/test.json",
    params:
        test_trials=IMPUTATION["test_trials"],
    conda:
        CONDA_ENV
    log:
        "logs/experiments/heldout_split_{dataset}.log",
    benchmark:
        "results/benchmarks/experiments/heldout_split_{dataset}.tsv"
    script:
        "../scripts/step.py"


use rule pretrain_autoencoder as heldout_autoencoder with:
    input:
        data="results/experiments/heldout/{dataset}/train.npz",
        code=step_code("heldout_autoencoder"),
    output:
        models=expand("results/experiments/heldout/{{dataset}}/ae_seed{seed}.pt", seed=SEEDS),
        histories=expand(
            "results/experiments/heldout/{{dataset}}/ae_seed{seed}.history.json", seed=SEEDS
        ),
    params:
        seeds=SEEDS,
        autoencoder=AUTOENCODER_SETTINGS,
        training=PRETRAIN_SETTINGS,
    wildcard_constraints:
        dataset="|".join(sorted(DATASETS)),
    conda:
        CONDA_ENV
    log:
        "logs/experiments/heldout_ae_{dataset}.log",
    benchmark:
        "results/benchmarks/experiments/heldout_ae_{dataset}.tsv"


use rule train_aedmp as heldout_aedmp with:
    input:
        data="results/experiments/heldout/{dataset}/train.npz",
        autoencoders=expand("results/experiments/heldout/{{dataset}}/ae_seed{seed}.pt", seed=SEEDS),
        code=step_code("heldout_aedmp"),
    output:
        models=expand(
            "results/experiments/heldout/{{dataset}}/{{variant}}_seed{seed}.pt", seed=SEEDS
        ),
        histories=expand(
            "results/experiments/heldout/{{dataset}}/{{variant}}_seed{seed}.history.json",
            seed=SEEDS,
        ),
    wildcard_constraints:
        dataset="|".join(sorted(DATASETS)),
        variant="aedmp",
    conda:
        CONDA_ENV
    log:
        "logs/experiments/heldout_{variant}_{dataset}.log",
    benchmark:
        "results/benchmarks/experiments/heldout_{variant}_{dataset}.tsv"


rule imputation:
    group:
        "experiments"
    input:
        train=f"{HELDOUT}/train.npz",
        test=f"{HELDOUT}/test.npz",
        autoencoders=expand(f"{HELDOUT}/ae_seed{{seed}}.pt", seed=SEEDS),
        status=status_file(IMPUTATION["test_trials"][0]),
        code=step_code("imputation"),
    output:
        metrics="results/metrics/imputation.json",
        steps="results/experiments/imputation_steps.npz",
    params:
        seeds=SEEDS,
        steps=IMPUTATION["steps"],
        init=IMPUTATION["init"],
        dataset=IMPUTATION["dataset"],
        test_trials=IMPUTATION["test_trials"],
        figure_frames=IMPUTATION["figure_frames"],
        pca_components=config["pca"]["n_components"],
    conda:
        CONDA_ENV
    log:
        "logs/experiments/imputation.log",
    benchmark:
        "results/benchmarks/experiments/imputation.tsv"
    script:
        "../scripts/step.py"


rule table2_readings:
    """Table II under both readings of III-D: in sample (every trial of imputation.dataset
    imputed by the Table I autoencoders of every seed, which trained on it) and held out
    (every trial by its leave-one-trial-out fold autoencoders, every fold seed)."""
    group:
        "experiments"
    input:
        unpack(table2_fold_autoencoders),
        data=f"results/data/{IMPUTATION['dataset']}.npz",
        autoencoders=expand(
            f"results/models/{IMPUTATION['dataset']}/ae_seed{{seed}}.pt", seed=SEEDS
        ),
        folds=lambda w: fold_datasets(SimpleNamespace(dataset=IMPUTATION["dataset"])),
        code=step_code("table2_readings"),
    output:
        metrics="results/metrics/table2_readings.json",
        csv="results/tables/table2.csv",
        md="results/tables/table2.md",
        tex="results/tables/table2.tex",
    params:
        seeds=SEEDS,
        fold_seeds=FOLD_SEEDS,
        steps=IMPUTATION["steps"],
        pca_components=config["pca"]["n_components"],
    conda:
        CONDA_ENV
    log:
        "logs/experiments/table2_readings.log",
    benchmark:
        "results/benchmarks/experiments/table2_readings.tsv"
    script:
        "../scripts/step.py"


rule missing_section:
    group:
        "experiments"
    input:
        train=f"{HELDOUT}/train.npz",
        test=f"{HELDOUT}/test.npz",
        models=expand(f"{HELDOUT}/aedmp_seed{{seed}}.pt", seed=SEEDS),
        code=step_code("missing_section"),
    output:
        metrics="results/metrics/missing_section.json",
        arrays="results/experiments/missing_section.npz",
    params:
        seeds=SEEDS,
        dataset=IMPUTATION["dataset"],
        test_trials=IMPUTATION["test_trials"],
        n_observed=EXPERIMENTS["missing_section_observed"],
        method=EXPERIMENTS["missing_section_method"],
        dmp=DMP_SETTINGS,
    conda:
        CONDA_ENV
    log:
        "logs/experiments/missing_section.log",
    benchmark:
        "results/benchmarks/experiments/missing_section.tsv"
    script:
        "../scripts/step.py"


rule missing_section_in_sample:
    """III-E under the paper's "we train the model as III-B": the filled sequence is one of
    the training demonstrations (the walking models of Table I, trained on every walking
    trial), beside the same baselines."""
    group:
        "experiments"
    input:
        train=f"results/data/{IMPUTATION['dataset']}.npz",
        models=expand(f"results/models/{IMPUTATION['dataset']}/aedmp_seed{{seed}}.pt", seed=SEEDS),
        code=step_code("missing_section_in_sample"),
    output:
        metrics="results/metrics/missing_section_in_sample.json",
        arrays="results/experiments/missing_section_in_sample.npz",
    params:
        seeds=SEEDS,
        dataset=IMPUTATION["dataset"],
        test_trials=IMPUTATION["test_trials"],
        n_observed=EXPERIMENTS["missing_section_observed"],
        method=EXPERIMENTS["missing_section_method"],
        dmp=DMP_SETTINGS,
        in_sample=True,
    conda:
        CONDA_ENV
    log:
        "logs/experiments/missing_section_in_sample.log",
    benchmark:
        "results/benchmarks/experiments/missing_section_in_sample.tsv"
    script:
        "../scripts/step.py"


rule generation:
    group:
        "experiments"
    input:
        data=f"results/data/{GENERATION_DATASET}.npz",
        models=expand(f"results/models/{GENERATION_DATASET}/sparse_seed{{seed}}.pt", seed=SEEDS),
        status=status_file(EXPERIMENTS["generation_source_trial"]),
        code=step_code("generation"),
    output:
        metrics="results/metrics/generation.json",
        arrays="results/experiments/generation.npz",
        amc=[
            f"results/generated/slow_jog_step{k}.amc"
            for k in range(EXPERIMENTS["generation_steps"])
        ],
    params:
        seeds=SEEDS,
        dataset=GENERATION_DATASET,
        walking_trials=DATASETS["walking"]["trials"],
        jogging_trials=DATASETS["jogging"]["trials"],
        source_trial=EXPERIMENTS["generation_source_trial"],
        steps=EXPERIMENTS["generation_steps"],
        active_threshold=EXPERIMENTS["active_threshold"],
        stride_band_hz=EXPERIMENTS["stride_band_hz"],
        amc_source_rate=EXPERIMENTS["amc_source_rate"],
        eta_sparse=TRAINING["eta_sparse"],
    conda:
        CONDA_ENV
    log:
        "logs/experiments/generation.log",
    benchmark:
        "results/benchmarks/experiments/generation.tsv"
    script:
        "../scripts/step.py"


rule goal_change:
    group:
        "experiments"
    input:
        data=f"results/data/{GOAL_CHANGE_DATASET}.npz",
        models=expand(f"results/models/{GOAL_CHANGE_DATASET}/aedmp_seed{{seed}}.pt", seed=SEEDS),
        code=step_code("goal_change"),
    output:
        metrics="results/metrics/goal_change.json",
        arrays="results/experiments/goal_change.npz",
    params:
        seeds=SEEDS,
        dataset=GOAL_CHANGE_DATASET,
        trial=DATASETS[GOAL_CHANGE_DATASET]["eval_trial"],
        offsets=EXPERIMENTS["goal_offsets"],
    conda:
        CONDA_ENV
    log:
        "logs/experiments/goal_change.log",
    benchmark:
        "results/benchmarks/experiments/goal_change.tsv"
    script:
        "../scripts/step.py"
