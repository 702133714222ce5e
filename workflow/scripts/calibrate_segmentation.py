from aedmp.steps import run_step
from aedmp.steps.data import calibrate_segmentation

run_step(snakemake, calibrate_segmentation)  # noqa: F821 (snakemake is injected by the script directive)
