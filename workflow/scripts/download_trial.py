from aedmp.steps import run_step
from aedmp.steps.data import download_trial

run_step(snakemake, download_trial)  # noqa: F821 (snakemake is injected by the script directive)
