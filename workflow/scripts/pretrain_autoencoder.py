from aedmp.workflow_steps import pretrain_autoencoder, run_step

run_step(snakemake, pretrain_autoencoder)  # noqa: F821 (injected by Snakemake)
