from aedmp.workflow_steps import evaluate_learned_model, run_step

run_step(snakemake, evaluate_learned_model)  # noqa: F821 (injected by Snakemake)
