from aedmp.steps import run_step
from aedmp.steps.experiments import generation

run_step(snakemake, generation)  # noqa: F821 (snakemake is injected by the script directive)
