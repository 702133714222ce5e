# CI profile: tiny training (config/ci.yaml over config/config.yaml), local execution.
# Use: snakemake --workflow-profile profiles/ci   (the data mirror comes from
# AEDMP_DATA_MIRROR, which .ci/run sets to ../shared/cmu-mocap).
cores: 2
configfile: [config/config.yaml, config/ci.yaml]
printshellcmds: true
rerun-incomplete: true
show-failed-logs: true
# Scheduling cost of the main Snakemake process, measured on the ci config (144 jobs, 2
# cores): 293 s with Snakemake's defaults, 250 s with these two. The default rate limit
# (100 jobs/1 s) re-runs the job selection every second, reading the size of every input
# of every waiting job; the greedy selector skips the ILP solve (nothing here is worth
# optimising jointly: no temp files, one resource).
scheduler: greedy
max-jobs-per-timespan: 1000/10s
resources:
  downloads: 4
