# Stage 6d: eq. 9 under both readings of its encoder input (issue 25, item 4;
# aedmp.experiments.joint_objective). Every AE-DMP of the workflow is trained with the
# reading of `training.finetune_masking`; train_joint_objective trains the other reading's
# models -- Table I's AE-DMP and lambda = 0 ablation (every seed) and the generalisation
# folds' AE-DMP (the fold seeds) -- from the same pre-trained autoencoders, in ONE job (each
# group of one shape one batched computation); joint_objective evaluates them as Table I
# and heldout.csv do and puts both readings side by side.
#
# Both rules are a job group of their own (profiles/slurm): in the "training" group
# train_joint_objective, which reads 20 training sets and the fold autoencoders, joined those
# chains into one connected part that one SLURM job ran member after member; in the
# "evaluation" group joint_objective, which reads the held-out analyses (experiments), held
# Table I's protocol evaluations back until the experiments had finished.

JOINT_DIR = "results/joint_objective"


rule train_joint_objective:
    group:
        "joint_objective"
    priority: FOLD_PRIORITY
    input:
        unpack(joint_training_inputs),
        code=step_code("train_joint_objective"),
    output:
        models=f"{JOINT_DIR}/models.pt",
    params:
        movements=lambda w: joint_movements(),
        fold_movements=lambda w: generalisation_movements(),
        seeds=SEEDS,
        fold_seeds=FOLD_SEEDS,
        penalties={v: [VARIANT_LAMBDA[v], VARIANT_ETA[v]] for v in ABLATION_PAIR},
        fold_penalty=[TRAINING["lambda_forcing"], 0.0],
        dmp=DMP_SETTINGS,
        training=FINETUNE_SETTINGS,
    conda:
        CONDA_ENV
    log:
        "logs/joint_objective/train.log",
    benchmark:
        "results/benchmarks/joint_objective/train.tsv"
    resources:
        gpu=1 if TRAINING["device"] == "cuda" else 0,
    script:
        "../scripts/step.py"


rule joint_objective:
    group:
        "joint_objective"
    input:
        unpack(joint_objective_inputs),
        code=step_code("joint_objective"),
    output:
        csv=report(
            "results/tables/joint_objective.csv",
            caption="../report/joint_objective.rst",
            category="Studies",
        ),
        summary="results/metrics/joint_objective.json",
    params:
        movements=lambda w: joint_movements(),
        fold_movements=lambda w: generalisation_movements(),
        eval_trials={d: DATASETS[d]["eval_trial"] for d in DATASETS},
        reading=config["table1_protocol"],
        default_reading="masked" if FINETUNE_SETTINGS["masking"] else "unmasked",
        seeds=SEEDS,
        dmp=DMP_SETTINGS,
        n_components=config["pca"]["n_components"],
        fit=FIT_SETTINGS,
    conda:
        CONDA_ENV
    log:
        "logs/joint_objective/table.log",
    benchmark:
        "results/benchmarks/joint_objective/table.tsv"
    script:
        "../scripts/step.py"
