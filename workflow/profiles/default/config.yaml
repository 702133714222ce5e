# Default profile: found by Snakemake as profiles/default (profiles -> workflow/profiles)
# next to the top-level Snakefile, and used by every plain `snakemake` call.
cores: all
printshellcmds: true
rerun-incomplete: true
rerun-triggers: [mtime, params, input, software-env, code]
show-failed-logs: true
keep-going: false
resources:
  downloads: 4   # at most 4 downloads at once (politeness to the data source)
default-resources:
  mem_mb: 2000   # every job of this workflow fits in 2 GB
