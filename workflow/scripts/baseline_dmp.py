from aedmp.steps import run_step
from aedmp.steps.table1 import baseline_dmp

run_step(snakemake, baseline_dmp)  # noqa: F821 (snakemake is injected by the script directive)
