from aedmp.steps import run_step
from aedmp.steps.data import preprocess_dataset

run_step(snakemake, preprocess_dataset)  # noqa: F821 (snakemake is injected by the script directive)
