from aedmp.steps import run_step
from aedmp.steps.figures import anim_walk_reconstruction

run_step(snakemake, anim_walk_reconstruction)  # noqa: F821 (snakemake is injected by the script directive)
