"""The body of every Snakemake rule: thin functions from (inputs, outputs, params) to files.

Each rule's script in ``workflow/scripts/`` is two lines that hand the ``snakemake``
object to :func:`run_step` with one of the step functions of this package's modules
(``data``, ``table1``, ...). Steps read only what the rule declares, take every setting
from ``params`` and write every output atomically.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

log = logging.getLogger("aedmp")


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
        try:
            step(job)
        except BaseException:
            log.exception("step %s failed", step.__name__)
            raise
        finally:
            log.info("step %s finished in %.1f s", step.__name__, time.time() - start)
            root.removeHandler(handler)


def params_of(job: SimpleNamespace) -> dict:
    return dict(job.params.items())


def save_arrays(path: str, arrays: dict) -> None:
    """Write named arrays to an ``.npz`` atomically."""
    import numpy as np

    from aedmp.atomic import atomic_path

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{k: np.asarray(v) for k, v in arrays.items()})
