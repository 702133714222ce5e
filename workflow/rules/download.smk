# Stage 1: raw CMU files. One job per trial; its output is a status file (ok/unavailable),
# written last, with the AMC and the subject's ASF placed beside it under
# resources/cmu/subjects/NN/ (see aedmp.data.download for the source layout).


rule download_trial:
    priority: DATA_PRIORITY
    output:
        status=f"{RESOURCES}/status/{{trial}}.json",
    params:
        source=DATA_SOURCE,
        skip_unavailable=SKIP_UNAVAILABLE,
        manifest=lambda w, input: input.manifest,
        retries=config["data"]["retries"],
        timeout_s=config["data"]["timeout_s"],
        resources_dir=lambda w, output: str(Path(output.status).parent.parent),
    input:
        manifest=config["data"]["manifest"],
        code=step_code("download_trial"),
    conda:
        CONDA_ENV
    log:
        "logs/download/{trial}.log",
    benchmark:
        "results/benchmarks/download/{trial}.tsv"
    wildcard_constraints:
        trial=r"[0-9]{1,3}_[0-9]{2}",
    resources:
        downloads=1,
    script:
        "../scripts/step.py"


# On a cluster these run in the main process (the login node): the downloads need the
# network, which compute nodes often lack, and take a second each (as SLURM jobs they took
# 3 s each, one after another); the availability checkpoint merges the status files.
localrules:
    download_trial,
    data_availability,


checkpoint data_availability:
    """Which trials each dataset got; decides which datasets later stages build."""
    input:
        status=sorted(
            {f"{RESOURCES}/status/{t}.json" for d in DATASETS.values() for t in d["trials"]}
        ),
        code=step_code("data_availability"),
    output:
        "results/data/availability.json",
    params:
        datasets=DATASETS,
    conda:
        CONDA_ENV
    log:
        "logs/data_availability.log",
    benchmark:
        "results/benchmarks/data_availability.tsv"
    script:
        "../scripts/step.py"
