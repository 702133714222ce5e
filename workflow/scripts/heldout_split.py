from aedmp.steps import run_step
from aedmp.steps.experiments import heldout_split

run_step(snakemake, heldout_split)  # noqa: F821 (snakemake is injected by the script directive)
