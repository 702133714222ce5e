# Default profile: found by Snakemake as profiles/default (profiles -> workflow/profiles)
# next to the top-level Snakefile, and used by every plain `snakemake` call.
cores: all
printshellcmds: true
rerun-incomplete: true
rerun-triggers: [mtime, params, input, software-env, code]
show-failed-logs: true
keep-going: false
# Scheduling cost of the main Snakemake process, measured on the ci config (144 jobs, 2
# cores): 293 s with Snakemake's defaults, 250 s with these two. The default rate limit
# (100 jobs/1 s) re-runs the job selection every second, reading the size of every input
# of every waiting job; the greedy selector skips the ILP solve (nothing here is worth
# optimising jointly: no temp files, one resource).
scheduler: greedy
max-jobs-per-timespan: 1000/10s
resources:
  downloads: 4   # at most 4 downloads at once (politeness to the data source)
default-resources:
  mem_mb: 2000   # every job of this workflow fits in 2 GB
