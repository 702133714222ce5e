from aedmp.steps import run_step
from aedmp.steps.figures import fig5

run_step(snakemake, fig5)  # noqa: F821 (snakemake is injected by the script directive)
