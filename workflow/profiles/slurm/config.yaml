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
# one job. Inside a group job, the job's own Snakemake runs with `--jobs 1` (the plugin,
# 2.8, sets it: snakemake-executor-plugin-slurm issue 469): it starts one `srun` and a fresh
# Snakemake (≈ 1.8 s of CPU on the 2-core test machine: 1.1 s Snakemake's imports, the rest
# its set-up and the workflow's parsing; more than most ci-config jobs take) for each
# connected part of the group (a training chain, one evaluation, one figure), one part after
# the other (the plugin passes no --group-components to the job's Snakemake, so that splits
# the SLURM job into its parts again, and no setting changes that); that Snakemake runs the
# part's members on the CPUs its job step may use (one, where SLURM binds tasks to CPUs,
# e.g. task/affinity or task/cgroup). So a group job asks for one CPU (`cores: 1`: the most
# CPUs a group job requests) and its members' summed runtime, and the parallelism comes
# from SLURM jobs running side by side: more CPUs for a group job would help only inside
# one connected part (its members that do not need each other), never across parts, and
# would sit idle between them.
# group-components: how many connected parts of the DAG (a training set's chain, one
# evaluation, one figure, ...) one SLURM job takes; Snakemake fills each SLURM job with that
# many parts of a group, in no particular order, and a SLURM job starts once every one of
# its parts can. Trade-off: a large number gives few SLURM jobs, but each runs many members
# in series while other CPUs idle, and waits for its slowest part's inputs; a small one
# gives more jobs to submit, schedule and poll (each with its own start, ≈ 4 s), which run
# side by side. The numbers below give the ci config's stages after the datasets two or
# more SLURM jobs each, so that two run side by side at every stage; the default config's
# larger DAG gets proportionally more, each about as long.
#   preprocess      the datasets, built from the downloads                   (one job)
#   training        a training set's chain: its derived subset, pre-training, AE-DMP (and
#                   ablation or sparse variant), VAE-DMP; a movement's fold subsets and
#                   fold models; the III-D/E held-out split and its models (3 chains a job)
#   joint_objective the joint-objective study: its training and its table   (one job)
#   baselines       DMP and PCA-DMP rows of Table I                          (4 a job)
#   evaluation      the evaluations of Table I, the protocol study, capacity (3 a job)
#   experiments     III-C..III-F and the generalisation analyses             (3 a job)
#   figures         figures, the VAE-DMP summary                             (4 a job)
#   animations      the four animations                                      (one job)
#   report          Table I, provenance and REPORT.md                       (one job)
# The downloads and the availability checkpoint are local rules (download.smk): they run
# on the login node, which has the network.
cores: 1
group-components:
  # All of it, as before: split into parts, the preprocess group (what the availability
  # checkpoint's DAG update adds) sent Snakemake 9.27's dry-run into an endless loop.
  preprocess: 1000
  training: 3
  joint_objective: 1000
  baselines: 4
  evaluation: 3
  experiments: 3
  figures: 4
  animations: 1000
  report: 1000
# The greedy job selector, in the main process and in every job's own Snakemake (the plugin
# passes --scheduler on): nothing here is worth an ILP solve (no temp files; the only
# resources are memory and CPUs, which SLURM allocates), and a group job's Snakemake picks
# its next member after every member.
scheduler: greedy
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
