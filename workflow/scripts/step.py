# Every rule's script: run the step that aedmp.steps.STEPS registers for this rule.
from aedmp.steps import run_rule

run_rule(snakemake)
