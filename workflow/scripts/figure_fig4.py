from aedmp.steps import run_step
from aedmp.steps.figures import fig4

run_step(snakemake, fig4)  # noqa: F821 (snakemake is injected by the script directive)
