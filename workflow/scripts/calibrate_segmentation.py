from aedmp.workflow_steps import calibrate_segmentation, run_step

run_step(snakemake, calibrate_segmentation)  # noqa: F821 (injected by Snakemake)
