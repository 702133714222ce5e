from aedmp.steps import run_step
from aedmp.steps.figures import anim_punch_goal_shift

run_step(snakemake, anim_punch_goal_shift)  # noqa: F821 (snakemake is injected by the script directive)
