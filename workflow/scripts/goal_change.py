from aedmp.steps import run_step
from aedmp.steps.experiments import goal_change

run_step(snakemake, goal_change)  # noqa: F821 (snakemake is injected by the script directive)
