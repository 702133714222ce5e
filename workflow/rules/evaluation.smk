# Stage 6: Table I. Each learned model is evaluated, every seed, on the dataset's evaluation
# trial; seeds are aggregated; the table puts the paper's value beside ours.

LEARNED_MODELS = ["aedmp", "aedmp_nolambda", "noninteg"]
TABLE1_MODELS = ["aedmp", "noninteg", "dmp", "pca_dmp"]


rule evaluate_learned_model:
    """Every seed of one learned model on one dataset, then their aggregate: one job (the
    seeds share the data and the imports, which cost more than the evaluation itself)."""
    group:
        "evaluation"
    input:
        unpack(model_inputs),
        code=step_code("evaluate_learned_model"),
    output:
        metrics=expand("results/metrics/{{model}}/{{dataset}}_seed{seed}.json", seed=SEEDS),
        predictions=expand("results/predictions/{{model}}/{{dataset}}_seed{seed}.npz", seed=SEEDS),
        summary="results/metrics/{model}/{dataset}.json",
    params:
        model=lambda w: w.model,
        seeds=SEEDS,
        protocol=config["table1_protocol"],
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
        dmp=DMP_SETTINGS,
    wildcard_constraints:
        model="aedmp|aedmp_nolambda|noninteg",
    conda:
        CONDA_ENV
    log:
        "logs/evaluation/{model}_{dataset}.log",
    benchmark:
        "results/benchmarks/evaluation/{model}_{dataset}.tsv"
    script:
        "../scripts/step.py"


rule table1:
    group:
        "report"
    input:
        unpack(table1_inputs),
        # III-B's own walking number is the model trained on every walking sequence.
        iiib="results/protocols/per_movement/walking.json",
        code=step_code("table1"),
    output:
        csv="results/tables/table1.csv",
        md="results/tables/table1.md",
        tex="results/tables/table1.tex",
        walking="results/metrics/table1_walking_iiib.json",
    params:
        movements=config["table1_movements"],
        models=TABLE1_MODELS,
        datasets=DATASETS,
        seeds=SEEDS,
    conda:
        CONDA_ENV
    log:
        "logs/evaluation/table1.log",
    benchmark:
        "results/benchmarks/evaluation/table1.tsv"
    script:
        "../scripts/step.py"
