# Stage 6c: VAE-DMP (aedmp.models.vaedmp), the probabilistic AE-DMP of the paper's
# conclusion, judged like the rest:
#
#   train_vaedmp            every seed of one {trainset} as one batched model (the trainsets
#                           Table I's readings use, the same naming as training.smk; the
#                           leave-one-out folds `{dataset}__loo{trial}` under
#                           generalisation.fold_training: per_fold)
#   vaedmp_samples          movements from the predictive of vaedmp_calibration with nothing
#                           observed (the Gaussian prior over the walking demonstrations'
#                           (w, y0, v0, g - y0), then each source switched on in turn), for
#                           VAE-DMP, AE-DMP and the joint-space DMP; N samples each, measured
#                           (results/tables/vaedmp_sampling_sources.csv); VAE-DMP's as AMC files
#   anim_vaedmp_samples     the animation of the samples
#   vaedmp_calibration      III-E held out (issue 26): VAE-DMP's predictive with every source
#                           (conditioned DMP parameters, likelihood-weighted mixture, latent and
#                           observation noise), conformal on each fold's training trials, scored
#                           beside AE-DMP's and the joint-space DMP's conformal bands (the fold
#                           models of generalisation.smk; no training)
#   vaedmp_calibration_summary  its table, reliability diagram and the report's metrics
#   vaedmp_summary          what the report's VAE-DMP section reads (with VAE-DMP's verdicts
#                           of the generalisation stage, generalisation.smk)
#
# Table I's vaedmp rows come from evaluate_reading (protocols.smk), which reads the
# train_vaedmp models of each reading's trainset; its held-out and goal-generalisation rows
# from generalisation.smk (train_folds_vaedmp, heldout_representation, goal_generalisation).

# VAEDMP_SETTINGS: common.smk (train_folds_vaedmp in generalisation.smk reads it too).
VAEDMP_PRIOR_DATASET = "walking"  # the movement prior is fitted to the walking demonstrations
VAEDMP_SAMPLE_AMC = [
    f"results/generated/vaedmp_sample_{k}.amc" for k in range(VAEDMP_SETTINGS["n_samples"])
]


rule train_vaedmp:
    group:
        "training"
    priority: TRAINING_PRIORITY
    input:
        data=lambda w: trainset_data(w.trainset),
        code=step_code("train_vaedmp"),
    output:
        models=expand("results/models/{{trainset}}/vaedmp_seed{seed}.pt", seed=SEEDS),
        histories=expand("results/models/{{trainset}}/vaedmp_seed{seed}.history.json", seed=SEEDS),
    params:
        seeds=SEEDS,
        autoencoder=lambda w: trainset_autoencoder(w.trainset),
        dmp=DMP_SETTINGS,
        vaedmp=VAEDMP_SETTINGS,
        device=TRAINING["device"],
        optimizer=TRAINING["optimizer"],
        precision=TRAINING["precision"],
    wildcard_constraints:
        trainset=TRAINSET_PATTERN,
    conda:
        CONDA_ENV
    log:
        "logs/training/vaedmp_{trainset}.log",
    benchmark:
        "results/benchmarks/training/vaedmp_{trainset}.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"


rule vaedmp_samples:
    group:
        "experiments"
    input:
        data=f"results/data/{VAEDMP_PRIOR_DATASET}.npz",
        vaedmp=expand(f"results/models/{VAEDMP_PRIOR_DATASET}/vaedmp_seed{{seed}}.pt", seed=SEEDS),
        aedmp=expand(f"results/models/{VAEDMP_PRIOR_DATASET}/aedmp_seed{{seed}}.pt", seed=SEEDS),
        status=eval_status(VAEDMP_PRIOR_DATASET),
        code=step_code("vaedmp_samples"),
    output:
        metrics="results/metrics/vaedmp_samples.json",
        table="results/tables/vaedmp_sampling_sources.csv",
        arrays="results/experiments/vaedmp_samples.npz",
        amc=VAEDMP_SAMPLE_AMC,
    params:
        seeds=SEEDS,
        dmp=DMP_SETTINGS,
        n_samples=VAEDMP_SETTINGS["n_samples"],
        sample_seed=VAEDMP_SETTINGS["sample_seed"],
        amc_source_rate=config["experiments"]["amc_source_rate"],
    conda:
        CONDA_ENV
    log:
        "logs/vaedmp/samples.log",
    benchmark:
        "results/benchmarks/vaedmp/samples.tsv"
    script:
        "../scripts/step.py"


rule anim_vaedmp_samples:
    group:
        "animations"
    input:
        data=f"results/data/{VAEDMP_PRIOR_DATASET}.npz",
        arrays="results/experiments/vaedmp_samples.npz",
        status=eval_status(VAEDMP_PRIOR_DATASET),
        code=step_code("anim_vaedmp_samples"),
    output:
        gif=gif_output("anim_vaedmp_samples"),
    params:
        fps=15,
        dpi=100,
        view="side",
    conda:
        CONDA_ENV
    log:
        "logs/vaedmp/anim_samples.log",
    benchmark:
        "results/benchmarks/vaedmp/anim_samples.tsv"
    script:
        "../scripts/step.py"


rule vaedmp_summary:
    group:
        "figures"
    input:
        protocols="results/metrics/table1_protocols.json",
        samples="results/metrics/vaedmp_samples.json",
        generalisation="results/metrics/generalisation.json",
        code=step_code("vaedmp_summary"),
    output:
        "results/metrics/vaedmp.json",
    params:
        vaedmp=VAEDMP_SETTINGS,
    conda:
        CONDA_ENV
    log:
        "logs/vaedmp/summary.log",
    benchmark:
        "results/benchmarks/vaedmp/summary.tsv"
    script:
        "../scripts/step.py"


rule vaedmp_calibration:
    group:
        "experiments"
    input:
        unpack(fold_aedmp_inputs),
        unpack(fold_vaedmp_inputs),
        data="results/data/{dataset}.npz",
        folds=fold_datasets,
        code=step_code("vaedmp_calibration"),
    output:
        f"{GEN_DIR}/vaedmp_calibration_{{dataset}}.json",
    params:
        seeds=FOLD_SEEDS,
        dmp=DMP_SETTINGS,
        n_observed=config["experiments"]["missing_section_observed"],
        calibration=config["vaedmp_calibration"],
    conda:
        CONDA_ENV
    log:
        "logs/vaedmp/calibration_{dataset}.log",
    benchmark:
        "results/benchmarks/vaedmp/calibration_{dataset}.tsv"
    script:
        "../scripts/step.py"


rule vaedmp_calibration_summary:
    group:
        "figures"
    input:
        studies=lambda w: [
            f"{GEN_DIR}/vaedmp_calibration_{d}.json" for d in generalisation_movements()
        ],
        code=step_code("vaedmp_calibration_summary"),
    output:
        table="results/tables/vaedmp_calibration.csv",
        figure="results/figures/vaedmp_calibration.png",
        figure_pdf="results/figures/vaedmp_calibration.pdf",
        metrics="results/metrics/vaedmp_calibration.json",
    params:
        n_observed=config["experiments"]["missing_section_observed"],
        calibration=config["vaedmp_calibration"],
        verdict={
            k: GENERALISATION[k] for k in ("verdict_alpha", "bootstrap_samples", "bootstrap_seed")
        },
    conda:
        CONDA_ENV
    log:
        "logs/vaedmp/calibration_summary.log",
    benchmark:
        "results/benchmarks/vaedmp/calibration_summary.tsv"
    script:
        "../scripts/step.py"


VAEDMP_TARGETS = [
    "results/metrics/vaedmp.json",
    "results/metrics/vaedmp_calibration.json",
    "results/figures/anim_vaedmp_samples.gif",
    *VAEDMP_SAMPLE_AMC,
]
