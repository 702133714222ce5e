from aedmp.workflow_steps import baseline_pca_dmp, run_step

run_step(snakemake, baseline_pca_dmp)  # noqa: F821 (injected by Snakemake)
