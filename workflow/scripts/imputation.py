from aedmp.steps import run_step
from aedmp.steps.experiments import imputation

run_step(snakemake, imputation)  # noqa: F821 (snakemake is injected by the script directive)
