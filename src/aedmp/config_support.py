"""Small helpers the Snakemake workflow uses at parse time (no heavy imports here)."""

from __future__ import annotations

import ast
import functools
import gc
import math
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import aedmp
from aedmp.data.errors import UserInputError

PACKAGE_DIR = Path(aedmp.__file__).resolve().parent


def resolve_data_source(config_value: str, env: Mapping[str, str] = os.environ) -> str:
    """The data source as one string (``$AEDMP_DATA_MIRROR`` overrides the config; a local
    folder becomes an absolute path, so jobs elsewhere resolve it the same way)."""
    from aedmp.data.download import resolve_source

    return str(resolve_source(config_value, env))


def resolve_skip_unavailable(config_value: bool, env: Mapping[str, str] = os.environ) -> bool:
    """``data.skip_unavailable``, switched on by ``$AEDMP_SKIP_UNAVAILABLE=1``."""
    from aedmp.data.download import skip_unavailable_from_env

    return skip_unavailable_from_env(config_value, env)


#: glibc malloc settings for the workflow's jobs (see :func:`set_job_malloc_defaults`).
JOB_MALLOC_DEFAULTS = {
    # glibc's largest mmap threshold on 64-bit (32 MiB): every activation tensor of the
    # batched training (≈ 1–10 MB) comes from the heap, not from a fresh mapping ...
    "MALLOC_MMAP_THRESHOLD_": str(32 * 1024 * 1024),
    # ... and the heap is not trimmed back to the kernel between two epochs.
    "MALLOC_TRIM_THRESHOLD_": str(1024 * 1024 * 1024),
}


def set_job_malloc_defaults(env: dict = os.environ) -> dict:
    """Give the jobs the workflow starts fixed glibc malloc thresholds, unless ``env``
    already sets either (then both are left to the user: a trim threshold alone switches
    glibc's adaptive mmap threshold off, which makes every large block a fresh mapping).

    Why: each training epoch frees and reallocates the same activation and gradient
    tensors of ≈ 1–10 MB. With glibc's adaptive defaults these go back to the kernel and
    are faulted in again, page by page, every epoch: ≈ 415 000 minor page faults in 300
    joint-training epochs of walking (6 models) against ≈ 98 000 with these thresholds,
    which made those epochs 1.11× and pre-training 1.06× faster on this project's virtual
    machines (``benchmarks/bench_malloc.py``, ``benchmarks/results/bench_malloc.json``). The thresholds change where memory comes
    from, never the arithmetic: every number the workflow writes stays bitwise the same.
    Jobs inherit the environment (locally, and through ``sbatch``'s default
    ``--export=ALL`` on SLURM). Returns the variables it set.
    """
    if any(name in env for name in JOB_MALLOC_DEFAULTS):
        return {}
    env.update(JOB_MALLOC_DEFAULTS)
    return dict(JOB_MALLOC_DEFAULTS)


@functools.cache  # asked for every dotted prefix of every import, of every module walked
def _module_file(module: str) -> Path | None:
    """Source file of an ``aedmp`` module (``aedmp.models.training``), None if not one."""
    parts = module.split(".")
    if parts[0] != "aedmp":
        return None
    base = PACKAGE_DIR.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _import_statements(body: list[ast.AST]) -> Iterator[ast.Import | ast.ImportFrom]:
    """The ``import`` statements in ``body`` and in the statement blocks nested in it.

    An import is a statement, so only statement blocks are searched (``body``, ``orelse``,
    ``finalbody``, ``except`` handlers and ``match`` cases), never expressions: what
    ``ast.walk`` finds, without visiting the expression nodes, most of a module's tree
    (measured over the 66 modules the rules import: 0.075 s of CPU for ``ast.walk``, 0.010 s
    here; every Snakemake process pays it, on a cluster each job's own).
    """
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        for block in ("body", "orelse", "finalbody", "handlers", "cases"):
            yield from _import_statements(getattr(node, block, ()))


def _parse(path: Path) -> ast.Module:
    """``ast.parse`` of ``path`` with the cyclic garbage collector paused: a tree is many
    new objects and no garbage, and the collections they trigger doubled the parse time
    (the 66 modules, 0.7 MB: 0.21-0.25 s of CPU, 0.10-0.12 s paused)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        return ast.parse(path.read_text(), str(path))
    finally:
        if enabled:
            gc.enable()


# Cached for the process: Snakemake parses the workflow once per process (the main one,
# and each job's own on a cluster), and ~50 rules walk the same few dozen modules.
@functools.cache
def _imported_modules(module: str) -> frozenset[str]:
    """Every ``aedmp`` module that ``module`` imports, at module level or inside functions,
    relative imports included, with the packages Python runs on the way (``aedmp``,
    ``aedmp.models``, ...)."""
    path = _module_file(module)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in _import_statements(_parse(path).body):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, *([base] if base else [])])
            # ``from aedmp.experiments import paper``: ``paper`` may be a module itself.
            names = [base, *(f"{base}.{alias.name}" for alias in node.names)]
        for name in names:
            parts = name.split(".")
            for depth in range(1, len(parts) + 1):
                prefix = ".".join(parts[:depth])
                if _module_file(prefix) is not None:
                    found.add(prefix)
    return frozenset(found)


def module_sources(module: str) -> list[str]:
    """Source files (sorted absolute paths) of ``module`` (dotted, ``"aedmp.steps.training"``)
    and of every ``aedmp`` module it imports, transitively, with the templates of the
    packages among them: declared as a rule's ``code`` input they make an edit of any module
    the step can run rerun the rule (Snakemake does not track imports)."""
    return list(_module_sources(module))


@functools.cache
def _module_sources(module: str) -> tuple[str, ...]:
    if _module_file(module) is None:
        raise FileNotFoundError(f"aedmp module {module!r} not found under {PACKAGE_DIR}")
    seen = {module, *(".".join(module.split(".")[:d]) for d in range(1, module.count(".") + 1))}
    queue = list(seen)
    while queue:
        for name in _imported_modules(queue.pop()) - seen:
            seen.add(name)
            queue.append(name)
    files = {_module_file(name) for name in seen}
    # a package's templates (aedmp/report/templates/*.j2) are code too: the prose of REPORT.md
    templates = {
        t for f in files if f.name == "__init__.py" for t in f.parent.glob("templates/*.j2")
    }
    return tuple(sorted(str(f) for f in files | templates))


def step_sources(rule: str) -> list[str]:
    """:func:`module_sources` of the step module registered for ``rule`` (plus the step
    dispatcher's package, through which every step runs)."""
    from aedmp.steps import step_module

    return module_sources(step_module(rule))


# ----------------------------------------------------------------------------- config checks

#: A dataset name: it becomes part of output paths (``results/data/NAME.npz``).
DATASET_NAME_RE = re.compile(r"[a-z][a-z0-9_]*")
#: A CMU trial id ``SS_TT``: subject without leading zero, two-digit trial number.
TRIAL_ID_RE = re.compile(r"[1-9][0-9]*_[0-9]{2}")
#: Datasets the rule files refer to by name, and what for.
WORKFLOW_DATASETS = {
    "walking": "Figs 3-5, the III-C generation's source and the walking_model protocol",
    "jogging": "the III-C generation (its trials are the jogging sequences)",
    "walking_jogging": "the III-C generation (one model on walking and jogging)",
    "punching": "the III-F goal change",
}


class ConfigError(ValueError, UserInputError):
    """A configuration that passed the schema but cannot be run; one line per problem,
    each starting with the key (``datasets.walking.eval_trial: ...``)."""

    def __init__(self, problems: Sequence[str]) -> None:
        self.problems = list(problems)
        super().__init__("invalid configuration:\n" + "\n".join(self.problems))


def check_config_references(config: Mapping[str, Any]) -> None:
    """Check what the schema cannot: names, exact trial ids, finite numbers, cross-references.

    ``config`` is the workflow configuration after schema validation (defaults filled).
    Checked: dataset names match ``[a-z][a-z0-9_]*`` and trial ids ``[1-9][0-9]*_[0-9]{2}``
    exactly (the schema's ``$`` also accepts a final newline); every number is finite; the
    datasets of :data:`WORKFLOW_DATASETS` exist; each ``eval_trial`` is one of its dataset's
    ``trials``; ``table1_movements`` and ``imputation.dataset`` name datasets;
    ``imputation.test_trials`` are trials of that dataset and leave at least one for
    training; ``experiments.generation_source_trial`` is a walking trial of the generation
    dataset; frame indices are within ``preprocess.frames``. Raises :class:`ConfigError`
    listing every problem found, each naming its key.
    """
    problems: list[str] = []
    problems += _non_finite_numbers(config, "")
    datasets = config["datasets"]
    for name, spec in datasets.items():
        key = f"datasets.{name}"
        if not (isinstance(name, str) and DATASET_NAME_RE.fullmatch(name)):
            problems.append(f"datasets: name {name!r} is not [a-z][a-z0-9_]* (it names files)")
        for index, trial in enumerate(spec["trials"]):
            problems += _trial_id_problems(f"{key}.trials[{index}]", trial)
        problems += _trial_reference_problems(
            f"{key}.eval_trial", spec["eval_trial"], spec["trials"], f"{key}.trials"
        )
    for name, use in WORKFLOW_DATASETS.items():
        if name not in datasets:
            problems.append(f"datasets: no dataset {name!r}, which the workflow needs for {use}")

    known = ", ".join(map(repr, datasets))
    movements = config["table1_movements"]
    for index, movement in enumerate(movements):
        if movement in datasets and movements.index(movement) != index:
            problems.append(f"table1_movements[{index}]: {movement!r} listed twice")

    # every key that names a dataset
    study = config.get("protocol_study", {})
    glitch_movements = config.get("glitch_study", {}).get("movements", [])
    generalisation = config.get("generalisation", {}).get("movements", [])
    named = [
        *((f"table1_movements[{i}]", m) for i, m in enumerate(movements)),
        ("protocol_study.walking_model.reference", study.get("walking_model", {}).get("reference")),
        ("protocol_study.capacity.dataset", study.get("capacity", {}).get("dataset")),
        ("imputation.dataset", config["imputation"]["dataset"]),
        *((f"glitch_study.movements[{i}]", m) for i, m in enumerate(glitch_movements)),
        *((f"generalisation.movements[{i}]", m) for i, m in enumerate(generalisation)),
    ]
    for key, name in named:
        if name is not None and name not in datasets:
            problems.append(f"{key}: {name!r} is not a dataset ({known})")
    readings = study.get("readings", [])
    if glitch_movements and readings and config["table1_protocol"] not in readings:
        problems.append(
            f"glitch_study.movements: the raw reading is the protocol study's {config['table1_protocol']!r} "
            f"(table1_protocol), which protocol_study.readings {readings} lacks"
        )

    for index, movement in enumerate(generalisation):
        if movement in datasets and len(datasets[movement]["trials"]) < 2:
            problems.append(
                f"generalisation.movements[{index}]: {movement!r} has one trial; leave-one-out needs 2+"
            )

    imputation = config["imputation"]
    held_out_of = imputation["dataset"]
    if held_out_of in datasets:
        trials = datasets[held_out_of]["trials"]
        for index, trial in enumerate(imputation["test_trials"]):
            problems += _trial_reference_problems(
                f"imputation.test_trials[{index}]", trial, trials, f"datasets.{held_out_of}.trials"
            )
        if set(trials) <= set(imputation["test_trials"]):
            problems.append(
                f"imputation.test_trials: holds out every trial of datasets.{held_out_of}, "
                "leaving none to train on"
            )
    frames = config["preprocess"]["frames"]
    for index, frame in enumerate(imputation["figure_frames"]):
        if frame >= frames:
            problems.append(
                f"imputation.figure_frames[{index}]: {frame} is not a frame index "
                f"below preprocess.frames ({frames})"
            )

    experiments = config["experiments"]
    source = experiments["generation_source_trial"]
    for name in ("walking", "walking_jogging"):
        if name in datasets:
            problems += _trial_reference_problems(
                "experiments.generation_source_trial",
                source,
                datasets[name]["trials"],
                f"datasets.{name}.trials",
            )
    if experiments["missing_section_observed"] >= frames:
        problems.append(
            f"experiments.missing_section_observed: {experiments['missing_section_observed']} "
            f"leaves no frame of the {frames} (preprocess.frames) to fill"
        )
    low, high = experiments["stride_band_hz"]
    if not low < high:
        problems.append(f"experiments.stride_band_hz: [{low}, {high}] is not [low, high]")
    if problems:
        raise ConfigError(list(dict.fromkeys(problems)))  # a bad id checked twice, once


def _trial_id_problems(key: str, trial: Any) -> list[str]:
    if isinstance(trial, str) and TRIAL_ID_RE.fullmatch(trial):
        return []
    return [f"{key}: {trial!r} is not a CMU trial id SS_TT like '35_01' (no leading zero)"]


def _trial_reference_problems(
    key: str, trial: Any, trials: Sequence[str], trials_key: str
) -> list[str]:
    """The problem with ``trial`` as an id, else with it not being one of ``trials``."""
    problems = _trial_id_problems(key, trial)
    if not problems and trial not in trials:
        problems.append(f"{key}: {trial!r} is not among {trials_key}")
    return problems


def _non_finite_numbers(value: Any, key: str) -> list[str]:
    """``key: ...`` for every NaN or infinite float in a nested config value."""
    if isinstance(value, float):
        return [] if math.isfinite(value) else [f"{key}: {value} is not a finite number"]
    if isinstance(value, Mapping):
        return [
            problem
            for name, item in value.items()
            for problem in _non_finite_numbers(item, f"{key}.{name}" if key else str(name))
        ]
    if isinstance(value, list | tuple):
        return [
            problem
            for index, item in enumerate(value)
            for problem in _non_finite_numbers(item, f"{key}[{index}]")
        ]
    return []
