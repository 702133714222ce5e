# Stage 5: autoencoder pre-training (eq. 2), then joint AE-DMP training (eq. 9). One job
# trains every seed of one configuration as one batched model (aedmp.models.training;
# each seed's model equals the one it would give alone). Variants: aedmp (eq. 9),
# aedmp_nolambda (eq. 9 with lambda = 0, the ablation of Fig 4a) and sparse (eq. 9 +
# eq. 10). Where Table I's readings need AE-DMP and its ablation on the same training set,
# both are one batch (train_aedmp_with_ablation: each model its own lambda); the capacity
# subsets train AE-DMP alone (train_aedmp).
#
# {trainset} is what the models are trained on: a dataset (results/data/{dataset}.npz), a
# subset of one (`{dataset}__one_sequence`, `{dataset}__first{n}`, see preprocess.smk),
# optionally with another latent size (`...__latent{k}`: the autoencoder's last layer).

VARIANT_LAMBDA = {
    "aedmp": TRAINING["lambda_forcing"],
    "aedmp_nolambda": 0.0,
    "sparse": TRAINING["lambda_forcing"],
}
VARIANT_ETA = {"aedmp": 0.0, "aedmp_nolambda": 0.0, "sparse": TRAINING["eta_sparse"]}
ABLATION_PAIR = ["aedmp", "aedmp_nolambda"]
# The training sets of Table I's readings: a dataset or its evaluation trial alone.
READING_TRAINSET_PATTERN = (
    "(?:" + "|".join(sorted(DATASETS)) + r")(?:__repaired)?(?:__one_sequence)?"
)


# A reading's training set gets both variants from one job; any other from train_aedmp.
ruleorder: train_aedmp_with_ablation > train_aedmp


rule pretrain_autoencoder:
    group:
        "training"
    priority: TRAINING_PRIORITY
    input:
        data=lambda w: trainset_data(w.trainset),
        code=step_code("pretrain_autoencoder"),
    output:
        models=expand("results/models/{{trainset}}/ae_seed{seed}.pt", seed=SEEDS),
        histories=expand("results/models/{{trainset}}/ae_seed{seed}.history.json", seed=SEEDS),
    params:
        seeds=SEEDS,
        autoencoder=lambda w: trainset_autoencoder(w.trainset),
        training=PRETRAIN_SETTINGS,
    wildcard_constraints:
        trainset=TRAINSET_PATTERN,
    conda:
        CONDA_ENV
    log:
        "logs/training/ae_{trainset}.log",
    benchmark:
        "results/benchmarks/training/ae_{trainset}.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"


rule train_aedmp:
    group:
        "training"
    priority: TRAINING_PRIORITY
    input:
        data=lambda w: trainset_data(w.trainset),
        autoencoders=expand("results/models/{{trainset}}/ae_seed{seed}.pt", seed=SEEDS),
        code=step_code("train_aedmp"),
    output:
        models=expand("results/models/{{trainset}}/{{variant}}_seed{seed}.pt", seed=SEEDS),
        histories=expand(
            "results/models/{{trainset}}/{{variant}}_seed{seed}.history.json", seed=SEEDS
        ),
    params:
        seeds=SEEDS,
        lambda_forcing=lambda w: VARIANT_LAMBDA[w.variant],
        eta_sparse=lambda w: VARIANT_ETA[w.variant],
        dmp=DMP_SETTINGS,
        training=FINETUNE_SETTINGS,
    wildcard_constraints:
        trainset=TRAINSET_PATTERN,
        variant="aedmp|aedmp_nolambda|sparse",
    conda:
        CONDA_ENV
    log:
        "logs/training/{variant}_{trainset}.log",
    benchmark:
        "results/benchmarks/training/{variant}_{trainset}.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"


rule train_aedmp_with_ablation:
    """AE-DMP (eq. 9) and its lambda = 0 ablation on one training set, every seed, as one
    batch: both start from the same autoencoders; each model has its own lambda."""
    group:
        "training"
    priority: TRAINING_PRIORITY
    input:
        data=lambda w: trainset_data(w.trainset),
        autoencoders=expand("results/models/{{trainset}}/ae_seed{seed}.pt", seed=SEEDS),
        code=step_code("train_aedmp_with_ablation"),
    output:
        models=expand(
            "results/models/{{trainset}}/{variant}_seed{seed}.pt",
            variant=ABLATION_PAIR,
            seed=SEEDS,
        ),
        histories=expand(
            "results/models/{{trainset}}/{variant}_seed{seed}.history.json",
            variant=ABLATION_PAIR,
            seed=SEEDS,
        ),
    params:
        seeds=SEEDS,
        penalties={v: [VARIANT_LAMBDA[v], VARIANT_ETA[v]] for v in ABLATION_PAIR},
        dmp=DMP_SETTINGS,
        training=FINETUNE_SETTINGS,
    wildcard_constraints:
        trainset=READING_TRAINSET_PATTERN,
    conda:
        CONDA_ENV
    log:
        "logs/training/aedmp_with_ablation_{trainset}.log",
    benchmark:
        "results/benchmarks/training/aedmp_with_ablation_{trainset}.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"
