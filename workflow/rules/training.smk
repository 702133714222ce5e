# Stage 5: autoencoder pre-training (eq. 2), then joint AE-DMP training (eq. 9), per
# dataset and seed. Variants: aedmp (eq. 9), aedmp_nolambda (eq. 9 with lambda = 0, the
# ablation of Fig 4a) and sparse (eq. 9 + eq. 10).

VARIANT_LAMBDA = {"aedmp": TRAINING["lambda_forcing"], "aedmp_nolambda": 0.0, "sparse": TRAINING["lambda_forcing"]}
VARIANT_ETA = {"aedmp": 0.0, "aedmp_nolambda": 0.0, "sparse": TRAINING["eta_sparse"]}


rule pretrain_autoencoder:
    input:
        data="results/data/{dataset}.npz",
        code=step_code("pretrain_autoencoder"),
    output:
        model="results/models/{dataset}/ae_seed{seed}.pt",
        history="results/models/{dataset}/ae_seed{seed}.history.json",
    params:
        seed=lambda w: int(w.seed),
        autoencoder=AUTOENCODER_SETTINGS,
        training=PRETRAIN_SETTINGS,
    wildcard_constraints:
        seed=r"\d+",
    conda:
        CONDA_ENV
    log:
        "logs/training/ae_{dataset}_seed{seed}.log",
    benchmark:
        "results/benchmarks/training/ae_{dataset}_seed{seed}.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"


rule train_aedmp:
    input:
        data="results/data/{dataset}.npz",
        autoencoder="results/models/{dataset}/ae_seed{seed}.pt",
        code=step_code("train_aedmp"),
    output:
        model="results/models/{dataset}/{variant}_seed{seed}.pt",
        history="results/models/{dataset}/{variant}_seed{seed}.history.json",
    params:
        seed=lambda w: int(w.seed),
        lambda_forcing=lambda w: VARIANT_LAMBDA[w.variant],
        eta_sparse=lambda w: VARIANT_ETA[w.variant],
        dmp=DMP_SETTINGS,
        training=FINETUNE_SETTINGS,
    wildcard_constraints:
        variant="aedmp|aedmp_nolambda|sparse",
        seed=r"\d+",
    conda:
        CONDA_ENV
    log:
        "logs/training/{variant}_{dataset}_seed{seed}.log",
    benchmark:
        "results/benchmarks/training/{variant}_{dataset}_seed{seed}.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"
