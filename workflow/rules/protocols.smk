# Stage 6b: the protocol and capacity study (which reading of III-B reproduces Table I).
# Every reading of aedmp.experiments.protocols for every movement of Table I, with the same
# hyper-parameters for all; the capacity curve of AE-DMP on walking (training sequences x
# latent size); III-E in sample is in experiments.smk. Readings are independent jobs, so changing one
# reading's setting reruns only that reading's jobs.

STUDY = config["protocol_study"]
READINGS = STUDY["readings"]
CAPACITY = STUDY["capacity"]


rule evaluate_reading:
    group:
        "evaluation"
    input:
        unpack(reading_inputs),
        code=step_code("evaluate_reading"),
    output:
        "results/protocols/{reading}/{dataset}.json",
    params:
        reading=lambda w: w.reading,
        trainset=lambda w: reading_trainset(w.reading, w.dataset),
        eval_trial=lambda w: DATASETS[w.dataset]["eval_trial"],
        seeds=SEEDS,
        dmp=DMP_SETTINGS,
        n_components=config["pca"]["n_components"],
    wildcard_constraints:
        reading="per_movement|walking_model|one_sequence",
    conda:
        CONDA_ENV
    log:
        "logs/protocols/{reading}_{dataset}.log",
    benchmark:
        "results/benchmarks/protocols/{reading}_{dataset}.tsv"
    script:
        "../scripts/step.py"


rule table1_protocols:
    group:
        "evaluation"
    input:
        results=protocol_results,
        code=step_code("table1_protocols"),
    output:
        csv="results/tables/table1_protocols.csv",
        md="results/tables/table1_protocols.md",
        summary="results/metrics/table1_protocols.json",
    params:
        readings=READINGS,
        selected=config["table1_protocol"],
        movements=config["table1_movements"],
    conda:
        CONDA_ENV
    log:
        "logs/protocols/table1_protocols.log",
    benchmark:
        "results/benchmarks/protocols/table1_protocols.tsv"
    script:
        "../scripts/step.py"


rule capacity:
    """AE-DMP and the autoencoder alone, each on its own training sequences, for every
    (latent size, number of training sequences) point; one job reads every model."""
    group:
        "evaluation"
    input:
        data=[trainset_data(capacity_trainset(latent, n)) for latent, n in capacity_points()],
        autoencoders=[
            f"results/models/{capacity_trainset(latent, n)}/ae_seed{s}.pt"
            for latent, n in capacity_points()
            for s in SEEDS
        ],
        aedmp=[
            f"results/models/{capacity_trainset(latent, n)}/aedmp_seed{s}.pt"
            for latent, n in capacity_points()
            for s in SEEDS
        ],
        code=step_code("capacity"),
    output:
        **figure_outputs("capacity"),
        csv="results/tables/capacity.csv",
        json="results/metrics/capacity.json",
    params:
        points=[[latent, str(n)] for latent, n in capacity_points()],
        dataset=CAPACITY["dataset"],
        seeds=SEEDS,
        dpi=200,
    conda:
        CONDA_ENV
    log:
        "logs/protocols/capacity.log",
    benchmark:
        "results/benchmarks/protocols/capacity.tsv"
    script:
        "../scripts/step.py"


rule fig_protocols:
    group:
        "figures"
    input:
        summary="results/metrics/table1_protocols.json",
        code=step_code("fig_protocols"),
    output:
        **figure_outputs("protocols"),
    params:
        dpi=200,
    conda:
        CONDA_ENV
    log:
        "logs/figures/protocols.log",
    benchmark:
        "results/benchmarks/figures/protocols.tsv"
    script:
        "../scripts/step.py"
