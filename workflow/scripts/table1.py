from aedmp.workflow_steps import table1, run_step

run_step(snakemake, table1)  # noqa: F821 (injected by Snakemake)
