# SLURM profile (snakemake-executor-plugin-slurm 2.8). On a cluster's login node:
#
#   snakemake --workflow-profile profiles/slurm
#
# Partition and account: not set here, so that the profile works unedited on any cluster.
# Without them the plugin submits to the cluster's default partition (the one `sinfo`
# marks with *) and guesses the account from your recent jobs (through `sacct`; where
# that fails, e.g. without accounting, it submits without -A, which such clusters accept).
# To name them, add `slurm_partition: <partition>` and `slurm_account: <account>` under
# default-resources below. Not on the command line alone: a --default-resources there
# replaces this whole list (runtime and mem_mb too), so it must repeat them:
#   --default-resources slurm_partition=short slurm_account=mylab runtime=10 mem_mb=1600
#
# Memory: every rule's peak (Snakemake's benchmark max_rss, the largest over its jobs) is
# recorded in measured_memory.tsv beside this file (written by tools/slurm_memory.py): from
# a complete default-config run on a fresh clone (3acc4d9, 2026-12-21); rules outside the
# default DAG (calibrate_segmentation) or measured higher elsewhere from ci-config runs and
# a run of calibrate_segmentation alone; the larger where two runs measured a rule. Each
# rule gets at least 1.5x its peak (tests/test_slurm_profile.py checks it): the largest
# peak, 1052 MB (unseen_missing_section: MAP fits through every fold x seed model), sets
# the default, and no rule needs more. Not measured: config/full.yaml's longer movements
# and training.device: cuda (the CUDA runtime's host memory): raise mem_mb for them.
# Time (minutes): at least 3x every rule's longest measured job (measured_memory.tsv's
# max_s; the longest, the walking fold autoencoders, 217 s). Kept short because a group
# job asks for its members' summed runtime: with 15 min here and 60 for training, the ci
# config's largest training group asked SLURM for 25 h 45 min, beyond many partitions'
# time limit.
default-resources:
  runtime: 10
  mem_mb: 1600
#
# GPU training: set `training.device: cuda` in the config; the training rules then ask
# for gpu=1 (the plugin maps it to --gpus).
executor: slurm
jobs: 50
latency-wait: 60
rerun-incomplete: true
# A job that fails or is cancelled (scancel, node failure, preemption) is resubmitted once.
retries: 1

# Job status from `squeue`, not the plugin's default `sacct`: sacct needs the accounting
# database (slurmdbd); without one it answers "accounting storage is disabled" and the
# run waits forever. squeue asks the controller, which works with and without slurmdbd.
# Trade-off: the controller forgets a finished job MinJobAge seconds after it ends
# (slurm.conf; default 300 s), so every job must be polled within that time. The plugin's
# polling interval starts at slurm-init-seconds-before-status-checks and grows by 10 s per
# poll in which nothing finished, up to 180 s: MinJobAge must be >= 180 s (the default
# 300 s is fine). The plugin also falls back to sacct when MinJobAge is below 3x the
# initial interval. And squeue gives no failure reason (look in the job's SLURM log).
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 20

# Job groups (set with `group:` in workflow/rules/*.smk): many small jobs go to SLURM as
# one job. Inside a group job the plugin runs the members one after the other, so a group
# job asks for one CPU (`cores: 1`: the most CPUs a group job requests) and the members'
# summed runtime. group-components: how many unconnected parts of the DAG one group job
# may take; 1000 = all, 1 (Snakemake's default, the groups not listed) = one SLURM job per
# connected part (only these two are used and tested here).
#   preprocess   the datasets, built from the downloads                  (one job)
#   training     a training set's chain: its derived subset, pre-training, AE-DMP (and
#                ablation or sparse variant), VAE-DMP; a movement's fold subsets and fold
#                models; the III-D/E held-out split and its models (up to 10 chains a job)
#   baselines    DMP and PCA-DMP rows of Table I                          (one job)
#   evaluation   the evaluations of Table I, of the protocol study and capacity (one job)
#   experiments  III-C..III-F and the generalisation analyses          (one job)
#   figures      figures, the VAE-DMP summary                            (one job)
#   animations   the four animations, beside the figures                 (one job)
#   report       Table I, provenance and REPORT.md                      (one job)
# Up to 10 training chains share a SLURM job: a chain of the ci config trains for seconds,
# less than a SLURM job's own start (about 15 s: sbatch, the job step's Snakemake parsing
# the workflow, the step's imports), and the default config's 19 chains still go to two
# jobs that run side by side. The downloads and the availability checkpoint are local rules
# (download.smk): they run on the login node, which has the network.
cores: 1
group-components:
  preprocess: 1000
  training: 10
  baselines: 1000
  evaluation: 1000
  experiments: 1000
  figures: 1000
  animations: 1000
  report: 1000
set-resources:
  # One CPU: a training job runs its rule's threads (1), which is what aedmp.steps gives
  # torch; all seeds of a configuration are one batched job, so jobs run side by side.
  # Memory: the default's (their measured peaks are below 450 MB, measured_memory.tsv).
  pretrain_autoencoder:
    runtime: 20
    cpus_per_task: 1
  train_aedmp:
    runtime: 20
    cpus_per_task: 1
  train_aedmp_with_ablation:
    runtime: 20
    cpus_per_task: 1
  train_folds_autoencoder:
    runtime: 20
    cpus_per_task: 1
  train_folds_aedmp:
    runtime: 20
    cpus_per_task: 1
  train_folds_vaedmp:
    runtime: 20
    cpus_per_task: 1
  train_joint_objective:
    runtime: 20
    cpus_per_task: 1
