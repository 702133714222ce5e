# Shared helpers: data source, trial lists, seeds, source-module inputs.

import os
from pathlib import Path

from aedmp.config_support import (
    resolve_data_source,
    resolve_skip_unavailable,
    source_modules,
)

DATA_SOURCE = resolve_data_source(config["data"]["source"], os.environ)
SKIP_UNAVAILABLE = resolve_skip_unavailable(config["data"]["skip_unavailable"], os.environ)
RESOURCES = "resources/cmu"
SEEDS = [int(s) for s in config["training"]["seeds"]]
DATASETS = config["datasets"]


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


def trial_status_files(wildcards):
    return [f"{RESOURCES}/status/{t}.json" for t in DATASETS[wildcards.dataset]["trials"]]


def code(*modules):
    """Source files of the aedmp modules a rule runs, declared as inputs so that editing
    one reruns the rules that use it (Snakemake does not track imported modules)."""
    return source_modules(*modules)




wildcard_constraints:
    dataset="|".join(sorted(DATASETS)),
    seed=r"\d+",
