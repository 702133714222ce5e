from aedmp.steps import run_step
from aedmp.steps.data import data_availability

run_step(snakemake, data_availability)  # noqa: F821 (snakemake is injected by the script directive)
