from aedmp.steps import run_step
from aedmp.steps.figures import fig6

run_step(snakemake, fig6)  # noqa: F821 (snakemake is injected by the script directive)
