"""Workflow steps of stage 1: raw CMU files (rules ``download_trial``, ``data_availability``)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.steps import load_json, log, params_of


def download_trial(job: SimpleNamespace) -> None:
    from aedmp.data.download import DownloadError, download_trial_to
    from aedmp.data.manifest import asf_file_name, split_trial_id, subject_dir_name

    p = params_of(job)
    trial = job.wildcards.trial
    subject, _ = split_trial_id(trial)
    folder = Path(p["resources_dir"]) / "subjects" / subject_dir_name(subject)
    try:
        status = download_trial_to(
            subject,
            trial,
            amc_out=folder / f"{trial}.amc",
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
    except DownloadError as exc:
        raise DownloadError(exc.url, f"trial {trial}: {exc.detail}") from None
    log.info("trial %s: %s", trial, status.get("status"))


def data_availability(job: SimpleNamespace) -> None:
    """Summarise the per-trial status files into which datasets can be built/evaluated."""
    status = {entry["trial"]: entry for entry in map(load_json, job.input.status)}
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
