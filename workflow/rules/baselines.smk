# Stage 4: baselines of Table I that learn no network: a DMP per trial in joint space, and
# PCA (5 components) with a DMP per trial in PCA space.


rule baseline_dmp:
    group:
        "baselines"
    input:
        data="results/data/{dataset}.npz",
        code=step_code("baseline_dmp"),
    output:
        metrics="results/metrics/dmp/{dataset}.json",
        predictions="results/predictions/dmp/{dataset}.npz",
    params:
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
        dmp=DMP_SETTINGS,
    conda:
        CONDA_ENV
    log:
        "logs/baselines/dmp_{dataset}.log",
    benchmark:
        "results/benchmarks/baselines/dmp_{dataset}.tsv"
    script:
        "../scripts/step.py"


rule baseline_pca_dmp:
    group:
        "baselines"
    input:
        unpack(reference_input),
        data=evaluated_data,
        code=step_code("baseline_pca_dmp"),
    output:
        metrics="results/metrics/pca_dmp/{dataset}.json",
        predictions="results/predictions/pca_dmp/{dataset}.npz",
    params:
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
        n_components=config["pca"]["n_components"],
        dmp=DMP_SETTINGS,
    conda:
        CONDA_ENV
    log:
        "logs/baselines/pca_dmp_{dataset}.log",
    benchmark:
        "results/benchmarks/baselines/pca_dmp_{dataset}.tsv"
    script:
        "../scripts/step.py"
