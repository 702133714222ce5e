from aedmp.steps import run_step
from aedmp.steps.report import provenance

run_step(snakemake, provenance)  # noqa: F821 (snakemake is injected by the script directive)
