from aedmp.steps import run_step
from aedmp.steps.experiments import missing_section

run_step(snakemake, missing_section)  # noqa: F821 (snakemake is injected by the script directive)
