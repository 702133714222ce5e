from aedmp.workflow_steps import preprocess_dataset, run_step

run_step(snakemake, preprocess_dataset)  # noqa: F821 (injected by Snakemake)
