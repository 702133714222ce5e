from aedmp.steps import run_step
from aedmp.steps.figures import fig10

run_step(snakemake, fig10)  # noqa: F821 (snakemake is injected by the script directive)
