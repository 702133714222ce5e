from aedmp.steps import run_step
from aedmp.steps.figures import fig8

run_step(snakemake, fig8)  # noqa: F821 (snakemake is injected by the script directive)
