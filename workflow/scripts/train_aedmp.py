from aedmp.steps import run_step
from aedmp.steps.table1 import train_aedmp

run_step(snakemake, train_aedmp)  # noqa: F821 (snakemake is injected by the script directive)
