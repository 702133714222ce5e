from aedmp.workflow_steps import data_availability, run_step

run_step(snakemake, data_availability)  # noqa: F821 (injected by Snakemake)
