"""Workflow steps of stage 1: raw CMU files (rules ``download_trial``, ``data_availability``)."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.steps import params_of

log = logging.getLogger("aedmp")


def download_trial(job: SimpleNamespace) -> None:
    from aedmp.data.download import DownloadError
    from aedmp.data.manifest import split_trial_id, subject_dir_name

    p = params_of(job)
    subject, _ = split_trial_id(job.wildcards.trial)
    folder = Path(p["resources_dir"]) / "subjects" / subject_dir_name(subject)
    try:
        status = _download(job, p, subject, folder)
    except DownloadError as exc:
        raise DownloadError(exc.url, f"trial {job.wildcards.trial}: {exc.detail}") from None
    log.info("trial %s: %s", job.wildcards.trial, status.get("status"))


def _download(job: SimpleNamespace, p: dict, subject: int, folder: Path) -> dict:
    from aedmp.data.download import download_trial_to
    from aedmp.data.manifest import asf_file_name

    return download_trial_to(
        subject,
        job.wildcards.trial,
        amc_out=folder / f"{job.wildcards.trial}.amc",
        asf_out=folder / asf_file_name(subject),
        status_out=job.output.status,
        # The rule's params carry the already-resolved source and skip flag (so that a
        # change of either reruns the download); don't let the environment apply twice.
        source=p["source"],
        manifest_path=p["manifest"],
        skip_unavailable=p["skip_unavailable"],
        timeout=p["timeout_s"],
        retries=p["retries"],
        env={},
    )


def data_availability(job: SimpleNamespace) -> None:
    """Summarise the per-trial status files into which datasets can be built/evaluated."""
    status = {}
    for path in job.input.status:
        entry = json.loads(Path(path).read_text())
        status[entry["trial"]] = entry
    datasets = {}
    for name, spec in job.params.datasets.items():
        used = [t for t in spec["trials"] if status[t]["status"] == "ok"]
        skipped = [t for t in spec["trials"] if status[t]["status"] != "ok"]
        datasets[name] = {
            "trials_used": used,
            "trials_skipped": skipped,
            "eval_trial": spec["eval_trial"],
            "evaluable": spec["eval_trial"] in used,
        }
        if skipped:
            log.warning("dataset %s: skipped unavailable trials %s", name, skipped)
    write_json_atomic(job.output[0], {"datasets": datasets, "trials": status})
