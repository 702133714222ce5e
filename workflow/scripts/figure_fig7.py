from aedmp.steps import run_step
from aedmp.steps.figures import fig7

run_step(snakemake, fig7)  # noqa: F821 (snakemake is injected by the script directive)
