# Stage 4: baselines of Table I that learn no network: a DMP per trial in joint space, and
# PCA (5 components) with a DMP per trial in PCA space.


rule baseline_dmp:
    group:
        "baselines"
    input:
        data="results/data/{dataset}.npz",
        code=code("steps.table1", "dmp", "experiments.table1", "experiments.metrics", "data.preprocess"),
    output:
        metrics="results/metrics/dmp/{dataset}.json",
        predictions="results/predictions/dmp/{dataset}.npz",
    params:
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
        n_kernels=config["dmp"]["n_kernels"],
        alpha_z=config["dmp"]["alpha_z"],
        forcing=config["dmp"]["forcing"],
        ridge=config["dmp"]["ridge"],
    conda:
        CONDA_ENV
    log:
        "logs/baselines/dmp_{dataset}.log",
    benchmark:
        "results/benchmarks/baselines/dmp_{dataset}.tsv"
    script:
        "../scripts/baseline_dmp.py"


rule baseline_pca_dmp:
    group:
        "baselines"
    input:
        unpack(reference_input),
        data="results/data/{dataset}.npz",
        code=code("steps.table1", "dmp", "models.pca", "experiments.table1", "experiments.metrics", "data.preprocess"),
    output:
        metrics="results/metrics/pca_dmp/{dataset}.json",
        predictions="results/predictions/pca_dmp/{dataset}.npz",
    params:
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
        n_components=config["pca"]["n_components"],
        n_kernels=config["dmp"]["n_kernels"],
        alpha_z=config["dmp"]["alpha_z"],
        forcing=config["dmp"]["forcing"],
        ridge=config["dmp"]["ridge"],
    conda:
        CONDA_ENV
    log:
        "logs/baselines/pca_dmp_{dataset}.log",
    benchmark:
        "results/benchmarks/baselines/pca_dmp_{dataset}.tsv"
    script:
        "../scripts/baseline_pca_dmp.py"
