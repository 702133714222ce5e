# CI profile: tiny training (config/ci.yaml over config/config.yaml), local execution.
# Use: snakemake --workflow-profile profiles/ci   (the data mirror comes from
# AEDMP_DATA_MIRROR, which .ci/run sets to ../shared/cmu-mocap).
cores: 2
configfile: [config/config.yaml, config/ci.yaml]
printshellcmds: true
rerun-incomplete: true
show-failed-logs: true
resources:
  downloads: 4
