from aedmp.steps import run_step
from aedmp.steps.figures import fig3

run_step(snakemake, fig3)  # noqa: F821 (snakemake is injected by the script directive)
