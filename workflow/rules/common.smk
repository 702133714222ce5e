# Shared helpers: data source, trial lists, seeds, source-module inputs.

import functools
import os
import re
from pathlib import Path
from types import SimpleNamespace

from aedmp.config_support import (
    check_config_references,
    resolve_data_source,
    resolve_skip_unavailable,
    set_job_malloc_defaults,
    step_sources,
)
from aedmp.settings import (
    AutoencoderSettings,
    DMPSettings,
    FinetuneSettings,
    PretrainSettings,
    VAEDMPSettings,
)

# What the schema cannot say (exact ids and names, finite numbers, cross-references),
# checked before any job is planned; the error names every offending key.
check_config_references(config)
# Fixed glibc malloc thresholds for every job (inherited through the environment): the
# training's per-epoch tensors stay in the heap instead of being faulted in anew each epoch.
set_job_malloc_defaults(os.environ)

# Job order among ready jobs (results never depend on it). A local run on 2 cores is
# throughput-bound, so what matters is that no long job is left for the end with a core
# idle: data preparation first (each job under a second; every chain starts from it), then
# the longest chains (the fold models, then fits through their decoders; the joint-objective
# training, which needs every fold and Table I autoencoder), then the other training jobs
# (whose models the long chains and most tables wait for), then the rest. Measured
# (2026-12-21, main): with the fold chains alone prioritised, the kicking data were
# preprocessed at 388 s of a 593 s run and the joint-objective training ran alone at the end.
DATA_PRIORITY = 20
FOLD_PRIORITY = 10
TRAINING_PRIORITY = 5

DATA_SOURCE = resolve_data_source(config["data"]["source"], os.environ)
SKIP_UNAVAILABLE = resolve_skip_unavailable(config["data"]["skip_unavailable"], os.environ)
RESOURCES = "resources/cmu"
# One pip-based environment for every rule (for --sdm conda; see workflow/envs/aedmp.yaml).
CONDA_ENV = "../envs/aedmp.yaml"
SEEDS = [int(s) for s in config["training"]["seeds"]]
DATASETS = config["datasets"]
TRAINING = config["training"]
# One settings value per concern (aedmp.settings), built once from the validated config
# and handed to the rules' params as plain dicts; a stage gets only the keys it reads, so
# a change reruns exactly the jobs that depend on it.
DMP_SETTINGS = DMPSettings.from_mapping(config["dmp"]).as_dict()
AUTOENCODER_SETTINGS = AutoencoderSettings.from_mapping(config["autoencoder"]).as_dict()
PRETRAIN_SETTINGS = PretrainSettings.from_training_config(TRAINING).as_dict()
FINETUNE_SETTINGS = FinetuneSettings.from_training_config(TRAINING).as_dict()
VAEDMP_SETTINGS = VAEDMPSettings.from_mapping(config["vaedmp"]).as_dict()


def available_datasets():
    """Datasets whose evaluation trial was fetched (read from the availability checkpoint).

    With skip_unavailable a dataset may lose trials, or all of them (tai chi on our
    mirror); the tables and the report list what was not run and why.
    """
    import json

    path = checkpoints.data_availability.get().output[0]
    with open(path) as fh:
        availability = json.load(fh)
    return [name for name, entry in availability["datasets"].items() if entry["evaluable"]]


def dataset_trials_used(dataset):
    """The trials of `dataset` (or of the dataset a `{dataset}__repaired` copy repairs) the
    data source provided (read from the availability checkpoint)."""
    import json

    path = checkpoints.data_availability.get().output[0]
    with open(path) as fh:
        return json.load(fh)["datasets"][dataset.removesuffix("__repaired")]["trials_used"]


def trial_status_files(wildcards):
    return [f"{RESOURCES}/status/{t}.json" for t in DATASETS[wildcards.dataset]["trials"]]


def step_code(rule):
    """Source files of every aedmp module the rule's step imports (found by walking the
    imports, so the list cannot drift), declared as inputs so that editing one reruns the
    rules that use it (Snakemake does not track imported modules). Paths inside the working
    directory are relative, so that a copy of a finished run directory is still finished."""
    return [workdir_relative(path) for path in step_sources(rule)]


@functools.cache  # the rules share a few dozen modules: each path resolved once, not per rule
def workdir_relative(path):
    """``path`` relative to the working directory if it lies inside it, else as it is."""
    return (
        os.path.relpath(path) if Path(path).resolve().is_relative_to(Path.cwd().resolve()) else path
    )


# from Snakefile
def all_targets(wildcards):
    """Everything the paper reports, for the datasets the data source provided.

    Asked of the availability checkpoint first, so that no job past the downloads is planned
    before it finishes: the whole rest of the DAG appears in one update. Job groups need
    that (profiles/slurm): Snakemake 9.27 caches a group it planned before a checkpoint, and
    a group that gains members at the update (e.g. the capacity curve's one-sequence chain,
    which the one_sequence reading's VAE-DMP joins) is merged without re-sorting its members,
    so the new ones are lost and the run stops with a KeyError in DAG.update_ready.
    """
    checkpoints.data_availability.get()
    return [
        *rules.table1.output,
        *rules.report_markdown.output,
        *FIGURE_TARGETS,
        *rules.imputation.output,
        *rules.table2_readings.output,
        *rules.missing_section.output,
        *rules.generation.output,
        *rules.goal_change.output,
        *rules.table1_protocols.output,
        *rules.capacity.output,
        *rules.fig_protocols.output,
        *rules.generalisation_tables.output,
        *rules.fig_generalisation.output,
        *rules.joint_objective.output,
        *rules.find_glitches.output,
        *(rules.glitch_repair_table.output if GLITCH_STUDY["movements"] else []),
        *VAEDMP_TARGETS,
    ]


# from workflow/rules/preprocess.smk
def segmentation_setting(dataset, key):
    """A dataset's own preprocess override, else the global setting."""
    return DATASETS[dataset].get("preprocess", {}).get(key, config["preprocess"][key])


# from workflow/rules/evaluation.smk and protocols.smk
def reading_trainset(reading, dataset):
    """What a reading of III-B trains `dataset`'s models on (a training.smk trainset): the
    dataset itself (per_movement), the walking_model reference, or the evaluation trial
    alone (one_sequence; a dataset whose only available trial is that one is its own)."""
    if reading == "walking_model":
        return config["protocol_study"]["walking_model"]["reference"]
    if reading == "one_sequence" and dataset_trials_used(dataset) != [
        DATASETS[dataset]["eval_trial"]
    ]:
        return f"{dataset}__one_sequence"
    return dataset


def trained_on(dataset):
    """The trainset whose models serve ``dataset`` in Table I (config `table1_protocol`)."""
    return reading_trainset(config["table1_protocol"], dataset)


def evaluated_data(wildcards):
    """The dataset file Table I evaluates `dataset` in: its own, or under one_sequence the
    one-sequence set (normalised on itself)."""
    if config["table1_protocol"] == "one_sequence":
        return trainset_data(trained_on(wildcards.dataset))
    return f"results/data/{wildcards.dataset}.npz"


def reference_input(wildcards):
    """Under the walking_model protocol, the reference dataset (its normalisation and frames)."""
    trainset = trained_on(wildcards.dataset)
    if config["table1_protocol"] != "walking_model" or trainset == wildcards.dataset:
        return {}
    return {"reference": trainset_data(trainset)}


def model_inputs(wildcards):
    t = trained_on(wildcards.dataset)
    files = {
        "data": evaluated_data(wildcards),
        "autoencoders": [f"results/models/{t}/ae_seed{s}.pt" for s in SEEDS],
        **reference_input(wildcards),
    }
    if wildcards.model != "noninteg":
        files["models"] = [f"results/models/{t}/{wildcards.model}_seed{s}.pt" for s in SEEDS]
    return files


# from workflow/rules/evaluation.smk
def table1_inputs(wildcards):
    available = available_datasets()
    return {
        "availability": "results/data/availability.json",
        "metrics": [
            f"results/metrics/{m}/{d}.json"
            for d in config["table1_movements"]
            if d in available
            for m in TABLE1_MODELS
        ],
    }


# from workflow/rules/figures.smk
def eval_status(dataset):
    return f"{RESOURCES}/status/{DATASETS[dataset]['eval_trial']}.json"


# from workflow/rules/figures.smk
def figure_outputs(name):
    return {
        "png": report(
            f"results/figures/{name}.png", caption=f"../report/{name}.rst", category="Figures"
        ),
        "pdf": f"results/figures/{name}.pdf",
    }


# from workflow/rules/figures.smk
def fig6_movements():
    available = available_datasets()
    return [d for d in config["table1_movements"] if d in available]


# from workflow/rules/figures.smk
def gif_output(name):
    return report(
        f"results/figures/{name}.gif", caption=f"../report/{name}.rst", category="Animations"
    )


# from workflow/rules/experiments.smk
def status_file(trial):
    return f"{RESOURCES}/status/{trial}.json"


# from workflow/rules/report.smk
def report_inputs(wildcards):
    inputs = table1_inputs(wildcards)
    return {
        "availability": inputs["availability"],
        "table1_metrics": inputs["metrics"],
        "walking_iiib": "results/metrics/table1_walking_iiib.json",
        "fig5": "results/metrics/fig5_smoothness.json",
        "provenance": "results/provenance.json",
        "figures": FIGURES,
        "protocols": "results/metrics/table1_protocols.json",
        "capacity": "results/metrics/capacity.json",
        "generalisation": "results/metrics/generalisation.json",
        "vaedmp": "results/metrics/vaedmp.json",
        "vaedmp_calibration": "results/metrics/vaedmp_calibration.json",
        "joint_objective": "results/metrics/joint_objective.json",
        "glitches": "results/metrics/glitches.json",
        **(
            {"glitch_repair": "results/metrics/glitch_repair.json"}
            if GLITCH_STUDY["movements"]
            else {}
        ),
        **EXPERIMENT_METRICS,
    }


# What a model is trained on (training.smk): a dataset, optionally a subset of it
# (`__one_sequence`: its evaluation trial alone; `__first{n}`: its first n trials;
# `__loo{trial}`: every trial but one, a generalisation fold) and another latent size
# (`__latent{k}`).
TRAINSET_PATTERN = (
    "(?:"
    + "|".join(sorted(DATASETS))
    + r")(?:__repaired)?(?:__one_sequence|__first\d+|__loo\d+_\d+)?(?:__latent\d+)?"
)


def trainset_data(trainset):
    """The dataset file a training set reads (its latent-size suffix is a model setting)."""
    return f"results/data/{re.sub(r'__latent[0-9]+$', '', trainset)}.npz"


def trainset_autoencoder(trainset):
    """The autoencoder settings of a training set: the config's, with the latent size of a
    `__latent{k}` suffix as the last layer."""
    match = re.search(r"__latent([0-9]+)$", trainset)
    if not match:
        return AUTOENCODER_SETTINGS
    return {
        **AUTOENCODER_SETTINGS,
        "hidden": [*AUTOENCODER_SETTINGS["hidden"][:-1], int(match.group(1))],
    }


# from workflow/rules/protocols.smk
def reading_inputs(wildcards):
    trainset = reading_trainset(wildcards.reading, wildcards.dataset)
    models = f"results/models/{trainset}"
    return {
        "data": f"results/data/{wildcards.dataset}.npz",
        "train_set": trainset_data(trainset),
        "autoencoders": expand(f"{models}/ae_seed{{seed}}.pt", seed=SEEDS),
        "aedmp": expand(f"{models}/aedmp_seed{{seed}}.pt", seed=SEEDS),
        "aedmp_nolambda": expand(f"{models}/aedmp_nolambda_seed{{seed}}.pt", seed=SEEDS),
        "vaedmp": expand(f"{models}/vaedmp_seed{{seed}}.pt", seed=SEEDS),
    }


def protocol_results(wildcards):
    available = available_datasets()
    return [
        f"results/protocols/{reading}/{d}.json"
        for reading in READINGS
        for d in config["table1_movements"]
        if d in available
    ]


def capacity_trainset(latent, n_train):
    """The training set of a capacity point. One sequence is the first trial; when that is
    the evaluation trial, it is the one_sequence reading's training set (the same data,
    normalised on itself), whose models Table I trains anyway."""
    dataset = CAPACITY["dataset"]
    if n_train == "all":
        base = dataset
    elif int(n_train) == 1 and DATASETS[dataset]["trials"][0] == DATASETS[dataset]["eval_trial"]:
        base = f"{dataset}__one_sequence"
    else:
        base = f"{dataset}__first{n_train}"
    return base if int(latent) == AUTOENCODER_SETTINGS["hidden"][-1] else f"{base}__latent{latent}"


def capacity_points():
    return [(int(latent), n) for latent in CAPACITY["latent"] for n in CAPACITY["n_train"]]


# from workflow/rules/glitches.smk
GLITCH_STUDY = config["glitch_study"]


def repaired_trainset(trainset):
    """The same training set cut from the repaired copy of its dataset:
    `kicking__one_sequence` -> `kicking__repaired__one_sequence`."""
    for name in sorted(DATASETS, key=len, reverse=True):
        if trainset == name or trainset.startswith(f"{name}__"):
            return f"{name}__repaired{trainset[len(name):]}"
    raise ValueError(f"training set {trainset!r} is not of a configured dataset")


def repaired_reading_inputs(wildcards):
    """Table I's reading (table1_protocol) on the repaired copy of `dataset`: its models
    trained on the repaired copy of the training set that reading uses."""
    trainset = repaired_trainset(reading_trainset(config["table1_protocol"], wildcards.dataset))
    models = f"results/models/{trainset}"
    return {
        "data": f"results/data/{wildcards.dataset}__repaired.npz",
        "train_set": trainset_data(trainset),
        "autoencoders": expand(f"{models}/ae_seed{{seed}}.pt", seed=SEEDS),
        "aedmp": expand(f"{models}/aedmp_seed{{seed}}.pt", seed=SEEDS),
        "aedmp_nolambda": expand(f"{models}/aedmp_nolambda_seed{{seed}}.pt", seed=SEEDS),
    }


def glitch_study_movements():
    available = available_datasets()
    return [d for d in GLITCH_STUDY["movements"] if d in available]


# The fold rules of generalisation.smk also train and evaluate a movement's repaired copy
# (`kicking__repaired`, the glitch study's held-out reading): their `dataset` wildcard.
FOLD_DATASET = "(?:" + "|".join(sorted(DATASETS)) + ")(?:__repaired)?"


def glitch_heldout_movements():
    """The glitch study's movements whose held-out (fold) tables are also computed repaired:
    those of the generalisation stage, when glitch_study.heldout."""
    if not GLITCH_STUDY["heldout"]:
        return []
    return [d for d in glitch_study_movements() if d in generalisation_movements()]


# from workflow/rules/generalisation.smk
def generalisation_movements():
    available = available_datasets()
    return [d for d in GENERALISATION["movements"] if d in available]


def fold_datasets(wildcards):
    """The fold training sets of a movement: one per trial the data source provided."""
    return [
        f"results/data/{wildcards.dataset}__loo{t}.npz"
        for t in dataset_trials_used(wildcards.dataset)
    ]


def fold_model_inputs(wildcards):
    if GENERALISATION["fold_training"] == "batched":
        return {
            "ae_bundle": f"{GEN_DIR}/models/{wildcards.dataset}/ae_folds.pt",
            "aedmp_bundle": f"{GEN_DIR}/models/{wildcards.dataset}/aedmp_folds.pt",
        }
    trials = dataset_trials_used(wildcards.dataset)
    return {
        "ae_models": [
            f"results/models/{wildcards.dataset}__loo{t}/ae_seed{s}.pt"
            for t in trials
            for s in FOLD_SEEDS
        ],
        "aedmp_models": [
            f"results/models/{wildcards.dataset}__loo{t}/aedmp_seed{s}.pt"
            for t in trials
            for s in FOLD_SEEDS
        ],
    }


def fold_aedmp_inputs(wildcards):
    """The fold AE-DMPs of a movement (fold_model_inputs without the autoencoders)."""
    return {k: v for k, v in fold_model_inputs(wildcards).items() if k.startswith("aedmp")}


def fold_vaedmp_inputs(wildcards):
    """The fold VAE-DMPs of a movement (held-out representation only): the bundle of
    train_folds_vaedmp, or train_vaedmp's models of every fold trainset (per_fold)."""
    if GENERALISATION["fold_training"] == "batched":
        return {"vaedmp_bundle": f"{GEN_DIR}/models/{wildcards.dataset}/vaedmp_folds.pt"}
    trials = dataset_trials_used(wildcards.dataset)
    return {
        "vaedmp_models": [
            f"results/models/{wildcards.dataset}__loo{t}/vaedmp_seed{s}.pt"
            for t in trials
            for s in FOLD_SEEDS
        ],
    }


wildcard_constraints:
    dataset="|".join(sorted(DATASETS)),
    seed=r"\d+",


# Inputs of the eq. 9 study (joint_objective.smk; JOINT_DIR is defined there).
def joint_movements():
    """Table I's movements the data source provided."""
    available = available_datasets()
    return [d for d in config["table1_movements"] if d in available]


def fold_inputs_of(dataset):
    """A movement's fold datasets and fold autoencoders under input names of their own."""
    w = SimpleNamespace(dataset=dataset)
    models = fold_model_inputs(w)
    if "ae_bundle" in models:
        ae = {f"ae_{dataset}_bundle": models["ae_bundle"]}
    else:
        ae = {f"ae_{dataset}_models": models["ae_models"]}
    return {f"folds_{dataset}": fold_datasets(w), **ae}


def joint_training_inputs(wildcards):
    inputs = {
        "train_sets": [trainset_data(trained_on(d)) for d in joint_movements()],
        "autoencoders": [
            f"results/models/{trained_on(d)}/ae_seed{s}.pt"
            for d in joint_movements()
            for s in SEEDS
        ],
    }
    for d in generalisation_movements():
        inputs.update(fold_inputs_of(d))
    return inputs


def joint_objective_inputs(wildcards):
    inputs = {
        **joint_training_inputs(wildcards),
        "models": f"{JOINT_DIR}/models.pt",
        "data": [f"results/data/{d}.npz" for d in joint_movements()],
        "protocol_results": [
            f"results/protocols/{config['table1_protocol']}/{d}.json" for d in joint_movements()
        ],
        "heldout": [f"{GEN_DIR}/heldout_{d}.json" for d in generalisation_movements()],
        "full": [f"results/data/{d}.npz" for d in generalisation_movements()],
    }
    return inputs


# Inputs of Table II's readings (experiments.smk).
def table2_fold_autoencoders(wildcards):
    """The fold autoencoders of imputation.dataset: the batched bundle or the per-fold
    checkpoints (generalisation.fold_training), as fold_model_inputs names them."""
    inputs = fold_model_inputs(SimpleNamespace(dataset=IMPUTATION["dataset"]))
    return {k: v for k, v in inputs.items() if k.startswith("ae_")}
