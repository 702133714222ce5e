# SLURM profile (snakemake-executor-plugin-slurm). On a cluster's login node:
#   snakemake --workflow-profile profiles/slurm
# Set your account/partition below or with --default-resources slurm_account=... .
# GPU training: set `training.device: cuda` in the config; the training rules then ask
# for gpu=1 (the plugin maps it to --gpus).
executor: slurm
jobs: 50
latency-wait: 60
rerun-incomplete: true
retries: 1
default-resources:
  slurm_partition: "normal"
  runtime: 20          # minutes
  mem_mb: 4000
  cpus_per_task: 1
set-resources:
  pretrain_autoencoder:
    runtime: 60
    mem_mb: 8000
    cpus_per_task: 2
  train_aedmp:
    runtime: 60
    mem_mb: 8000
    cpus_per_task: 2
  download_trial:
    runtime: 10
    mem_mb: 1000
