from aedmp.workflow_steps import train_aedmp, run_step

run_step(snakemake, train_aedmp)  # noqa: F821 (injected by Snakemake)
