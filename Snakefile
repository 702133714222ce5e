# aedmp: the AE-DMP paper (Chen, Bayer, Urban, van der Smagt) rebuilt from raw CMU files.
#
#   snakemake --cores all          # whole workflow, default profile (profiles/default)
#   snakemake --cores all -n       # dry run
#
# Stages, one rule file each: download -> preprocess -> calibrate -> baselines (DMP,
# PCA-DMP) -> training (AE pre-training, AE-DMP joint fine-tuning) -> evaluation (Table I)
# -> experiments -> figures -> report.

from snakemake.utils import min_version, validate

min_version("9.0")

configfile: "config/config.yaml"

# Validate (and fill defaults) before any job is scheduled: a wrong key or type stops here.
validate(config, "workflow/schemas/config.schema.yaml", set_default=True)

include: "workflow/rules/common.smk"
include: "workflow/rules/download.smk"
include: "workflow/rules/preprocess.smk"
include: "workflow/rules/calibrate.smk"
include: "workflow/rules/baselines.smk"
include: "workflow/rules/training.smk"
include: "workflow/rules/evaluation.smk"


def all_targets(wildcards):
    """Everything the paper reports, for the datasets the data source provided."""
    return rules.table1.output


rule all:
    default_target: True
    input:
        all_targets,
