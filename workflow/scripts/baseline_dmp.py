from aedmp.workflow_steps import baseline_dmp, run_step

run_step(snakemake, baseline_dmp)  # noqa: F821 (injected by Snakemake)
