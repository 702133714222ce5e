from aedmp.steps import run_step
from aedmp.steps.table1 import table1

run_step(snakemake, table1)  # noqa: F821 (snakemake is injected by the script directive)
