# aedmp: the AE-DMP paper (Chen, Bayer, Urban, van der Smagt) rebuilt from raw CMU files.
#
#   snakemake --cores all          # whole workflow, default profile (profiles/default)
#   snakemake --cores all -n       # dry run
#
# Stages, one rule file each: download -> preprocess -> calibrate -> baselines (DMP,
# PCA-DMP) -> training (AE pre-training, AE-DMP joint fine-tuning) -> evaluation (Table I)
# -> protocol study -> generalisation (issue 11) -> experiments (III-C..F) -> figures -> report.

from snakemake.utils import min_version, validate

min_version("9.0")


configfile: "config/config.yaml"


report: "workflow/report/workflow.rst"


# Validate (and fill defaults) before any job is scheduled: a wrong key or type stops here.
validate(config, "workflow/schemas/config.schema.yaml", set_default=True)


include: "workflow/rules/common.smk"
include: "workflow/rules/download.smk"
include: "workflow/rules/preprocess.smk"
include: "workflow/rules/calibrate.smk"
include: "workflow/rules/baselines.smk"
include: "workflow/rules/training.smk"
include: "workflow/rules/evaluation.smk"
include: "workflow/rules/protocols.smk"
include: "workflow/rules/generalisation.smk"
include: "workflow/rules/joint_objective.smk"
include: "workflow/rules/glitches.smk"
include: "workflow/rules/vaedmp.smk"
include: "workflow/rules/experiments.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/report.smk"


rule all:
    default_target: True
    input:
        all_targets,
