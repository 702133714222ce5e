from aedmp.steps import run_step
from aedmp.steps.figures import anim_slow_jog

run_step(snakemake, anim_slow_jog)  # noqa: F821 (snakemake is injected by the script directive)
