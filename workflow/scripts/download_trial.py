from aedmp.workflow_steps import download_trial, run_step

run_step(snakemake, download_trial)  # noqa: F821 (injected by Snakemake)
