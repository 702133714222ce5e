from aedmp.steps import run_step
from aedmp.steps.figures import fig9

run_step(snakemake, fig9)  # noqa: F821 (snakemake is injected by the script directive)
