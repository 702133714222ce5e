from aedmp.steps import run_step
from aedmp.steps.report import report_markdown

run_step(snakemake, report_markdown)  # noqa: F821 (snakemake is injected by the script directive)
