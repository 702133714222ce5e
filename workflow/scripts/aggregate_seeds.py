from aedmp.steps import run_step
from aedmp.steps.table1 import aggregate_seeds

run_step(snakemake, aggregate_seeds)  # noqa: F821 (snakemake is injected by the script directive)
