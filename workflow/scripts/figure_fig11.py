from aedmp.steps import run_step
from aedmp.steps.figures import fig11

run_step(snakemake, fig11)  # noqa: F821 (snakemake is injected by the script directive)
