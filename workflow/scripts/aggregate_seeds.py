from aedmp.workflow_steps import aggregate_seeds, run_step

run_step(snakemake, aggregate_seeds)  # noqa: F821 (injected by Snakemake)
