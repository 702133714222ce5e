"""The body of every Snakemake rule: thin functions from (inputs, outputs, params) to files.

Every rule runs ``workflow/scripts/step.py``, which hands the ``snakemake`` object to
:func:`run_rule`; :data:`STEPS` maps the rule's name to its step function, one module
per stage as the rule files (``download``, ``preprocess``, ``calibrate``, ``baselines``,
``training``, ``evaluation``, ``experiments``, ``figures``, ``report``). Steps read only
what the rule declares, take every setting from ``params`` and write every output
atomically. Step modules import their heavy dependencies inside the functions, so a job
loads only what its step needs.
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import json
import logging
import os
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

log = logging.getLogger("aedmp")

#: Step module (relative to this package) → the rules whose step is its function of the
#: rule's own name.
_STEP_MODULES = {
    "download": "download_trial data_availability",
    "preprocess": "preprocess_dataset derive_training_set find_glitches",
    "calibrate": "calibrate_segmentation",
    "baselines": "baseline_dmp baseline_pca_dmp",
    "training": "pretrain_autoencoder train_aedmp train_aedmp_with_ablation train_vaedmp",
    "evaluation": "evaluate_learned_model table1",
    "protocols": "evaluate_reading glitch_repair_table table1_protocols capacity fig_protocols",
    "generalisation": "train_folds_autoencoder train_folds_aedmp train_folds_vaedmp "
    "heldout_representation unseen_missing_section goal_generalisation table2_readings "
    "generalisation_tables fig_generalisation",
    "joint_objective": "train_joint_objective joint_objective",
    "experiments": "heldout_split imputation missing_section generation goal_change",
    "figures": "fig3 fig4 fig5 fig6 fig7 fig8 fig9 fig10 fig11 anim_walk_reconstruction "
    "anim_slow_jog anim_punch_goal_shift",
    "vaedmp": "vaedmp_samples anim_vaedmp_samples vaedmp_summary vaedmp_calibration "
    "vaedmp_calibration_summary",
    "report": "provenance report_markdown",
}
#: Rules that run another rule's step: the glitch-repaired copies of the data rules, the
#: in-sample reading of III-E, and ``heldout_*``, the ``use rule`` copies of the training
#: rules for III-D/III-E.
_SAME_STEP = {
    "preprocess_repaired_dataset": "preprocess_dataset",
    "derive_repaired_training_set": "derive_training_set",
    "evaluate_repaired_reading": "evaluate_reading",
    "missing_section_in_sample": "missing_section",
    "heldout_autoencoder": "pretrain_autoencoder",
    "heldout_aedmp": "train_aedmp",
}
#: Rule name → ``"module:function"`` of its step.
STEPS: dict[str, str] = {
    rule: f"{module}:{rule}" for module, rules in _STEP_MODULES.items() for rule in rules.split()
}
STEPS |= {rule: STEPS[step] for rule, step in _SAME_STEP.items()}


def step_module(rule: str) -> str:
    """Dotted name of the module holding ``rule``'s step (``aedmp.steps.training``)."""
    if rule not in STEPS:
        raise KeyError(f"no step registered for rule {rule!r} (see aedmp.steps.STEPS)")
    return f"{__name__}.{STEPS[rule].split(':')[0]}"


def step_function(rule: str) -> Callable[[SimpleNamespace], None]:
    """The step function of ``rule``, imported on demand."""
    module = importlib.import_module(step_module(rule))
    return getattr(module, STEPS[rule].split(":")[1])


def run_rule(smk: Any) -> None:
    """Entry point of ``workflow/scripts/step.py``: run the step registered for ``smk.rule``.

    The job's compute libraries (torch, numpy's BLAS) get the rule's ``threads``, unless the
    environment says otherwise: with ``--cores N`` Snakemake runs up to N one-thread jobs at
    once, and each one spawning a thread per core would oversubscribe the machine.
    """
    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(variable, str(max(int(smk.threads), 1)))
    from aedmp.atomic import ChecksumMismatchError, recording_checksums, verify_checksum
    from aedmp.data.errors import UserInputError

    try:
        # Every input written by an earlier job is checked against the checksum recorded
        # when it was written, and every output records its own (docs/faults.md).
        for path in smk.input:
            verify_checksum(path)
        with recording_checksums():
            run_step(smk, step_function(smk.rule))
    except (UserInputError, ChecksumMismatchError) as exc:
        # Bad data or settings, not a defect of the code: the one line that names the file
        # and what was expected says it all (the log has the same line).
        raise SystemExit(f"error: {' '.join(str(exc).split())}") from None
    except (OSError, ImportError, MemoryError) as exc:
        # A full disk (or quota) or a memory limit is the machine's state, not a defect of
        # the code: one line naming the file or the job (the log has the traceback).
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            raise SystemExit(
                f"error: {exc.filename}: {exc.strerror} ({errno.errorcode[exc.errno]}); "
                "nothing was written under that name: free space and rerun"
            ) from None
        if _out_of_memory(exc):
            detail = " ".join(str(exc).split()) or type(exc).__name__
            raise SystemExit(
                f"error: rule {smk.rule}: out of memory ({detail}); nothing was written: "
                "rerun with more memory"
            ) from None
        raise


def _out_of_memory(exc: BaseException) -> bool:
    """Whether ``exc`` says the process could not get memory: Python's MemoryError, ENOMEM,
    or a shared library (torch's) that could not be mapped under an address-space limit."""
    if isinstance(exc, MemoryError):
        return True
    if isinstance(exc, OSError) and exc.errno == errno.ENOMEM:
        return True
    text = str(exc).lower()
    return "failed to map segment" in text or "cannot allocate memory" in text


def run_step(smk: Any, step: Callable[[SimpleNamespace], None]) -> None:
    """Run ``step`` with the rule's input/output/params/wildcards, logging to its ``log:``.

    stdout, stderr and the ``aedmp`` logger all go to the rule's log file, so training
    progress and per-epoch losses end up there.
    """
    job = SimpleNamespace(
        input=smk.input,
        output=smk.output,
        params=smk.params,
        wildcards=smk.wildcards,
        threads=smk.threads,
        log=smk.log,
    )
    log_path = Path(smk.log[0]) if len(smk.log) else None
    if log_path is None:
        step(job)
        return
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with (
        open(log_path, "w", buffering=1) as fh,
        contextlib.redirect_stdout(fh),
        contextlib.redirect_stderr(fh),
    ):
        handler = logging.StreamHandler(fh)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        root = logging.getLogger()
        root.addHandler(handler)
        root.setLevel(logging.INFO)
        start = time.time()
        from aedmp.data.errors import UserInputError

        try:
            step(job)
        except UserInputError as exc:
            log.error("step %s failed: %s", step.__name__, " ".join(str(exc).split()))
            raise
        except BaseException:
            log.exception("step %s failed", step.__name__)
            raise
        finally:
            log.info("step %s finished in %.1f s", step.__name__, time.time() - start)
            root.removeHandler(handler)


def params_of(job: SimpleNamespace) -> dict:
    """The rule's ``params`` as a plain ``dict``."""
    return dict(job.params.items())


def load_json(path) -> Any:
    """The content of a JSON input (metrics, a status file, a sidecar)."""
    return json.loads(Path(path).read_text())


def load_json_by(paths, *fields: str) -> dict:
    """The JSON inputs ``paths`` keyed by the tuple of their ``fields``, in input order."""
    return {tuple(m[f] for f in fields): m for m in map(load_json, paths)}


def asf_of_status(status_path) -> Path:
    """The subject's ASF path recorded by ``download_trial`` in a trial's status file."""
    status = load_json(status_path)
    if status.get("status") != "ok":
        raise ValueError(
            f"{status_path}: trial {status.get('trial')} is {status.get('status')} "
            f"({status.get('reason', 'no reason recorded')}), no skeleton"
        )
    return Path(status["asf"])


def seed_files(paths, seeds, what: str = "model files") -> dict[int, str]:
    """seed -> file of the rule's per-seed inputs ``paths`` (one per seed, in seed order)."""
    paths = list(paths)
    if len(paths) != len(seeds):
        raise ValueError(f"{len(paths)} {what} for seeds {seeds}")
    return dict(zip((int(s) for s in seeds), paths))


def seed_checkpoints(paths, seeds) -> dict[int, dict]:
    """seed -> loaded model file of the rule's per-seed inputs (:func:`seed_files`)."""
    from aedmp.models.model_file import load_model_file

    return {s: load_model_file(path) for s, path in seed_files(paths, seeds).items()}


def own_normaliser(dataset):
    """A :class:`~aedmp.data.preprocess.Normaliser` holding ``dataset``'s own normalisation
    (for test sequences that are training sequences of the dataset)."""
    from aedmp.data.preprocess import Normaliser

    normaliser = Normaliser()
    normaliser.offset_, normaliser.scale_ = dataset.offset, dataset.scale
    return normaliser


def write_csv_rows(path: str, rows, fieldnames=None) -> None:
    """``rows`` (mappings) as CSV atomically; the header is ``fieldnames`` or the first
    row's keys."""
    import csv
    import io

    from aedmp.atomic import write_text_atomic

    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fieldnames or list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buffer.getvalue())


def reference_dataset(job: SimpleNamespace):
    """The walking dataset under the ``walking_model`` protocol (input ``reference``), else None."""
    from aedmp.data.preprocess import load_dataset

    return load_dataset(job.input.reference) if "reference" in job.input.keys() else None


def save_arrays(path: str, arrays: dict) -> None:
    """Write named arrays to an ``.npz`` atomically."""
    import numpy as np

    from aedmp.atomic import atomic_path

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{k: np.asarray(v) for k, v in arrays.items()})
