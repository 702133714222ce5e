from aedmp.steps import run_step
from aedmp.steps.table1 import pretrain_autoencoder

run_step(snakemake, pretrain_autoencoder)  # noqa: F821 (snakemake is injected by the script directive)
