# Stage 6: Table I. Each learned model is evaluated per seed on the dataset's evaluation
# trial; seeds are aggregated; the table puts the paper's value beside ours.

LEARNED_MODELS = ["aedmp", "aedmp_nolambda", "noninteg"]
TABLE1_MODELS = ["aedmp", "noninteg", "dmp", "pca_dmp"]


rule evaluate_learned_model:
    group:
        "evaluation"
    input:
        unpack(model_inputs),
        code=step_code("evaluate_learned_model"),
    output:
        metrics="results/metrics/{model}/{dataset}_seed{seed}.json",
        predictions="results/predictions/{model}/{dataset}_seed{seed}.npz",
    params:
        model=lambda w: w.model,
        seed=lambda w: int(w.seed),
        protocol=config["table1_protocol"],
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
        dmp=DMP_SETTINGS,
    wildcard_constraints:
        model="aedmp|aedmp_nolambda|noninteg",
        seed=r"\d+",
    conda:
        CONDA_ENV
    log:
        "logs/evaluation/{model}_{dataset}_seed{seed}.log",
    script:
        "../scripts/step.py"


rule aggregate_seeds:
    group:
        "evaluation"
    input:
        metrics=expand("results/metrics/{{model}}/{{dataset}}_seed{seed}.json", seed=SEEDS),
        code=step_code("aggregate_seeds"),
    output:
        "results/metrics/{model}/{dataset}.json",
    params:
        seeds=SEEDS,
    wildcard_constraints:
        model="aedmp|aedmp_nolambda|noninteg",
    conda:
        CONDA_ENV
    log:
        "logs/evaluation/aggregate_{model}_{dataset}.log",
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
    script:
        "../scripts/step.py"
