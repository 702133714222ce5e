from aedmp.steps import run_step
from aedmp.steps.table1 import evaluate_learned_model

run_step(snakemake, evaluate_learned_model)  # noqa: F821 (snakemake is injected by the script directive)
