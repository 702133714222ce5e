"""Workflow steps of stage 1-3: download, preprocessing, calibration."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.steps import params_of

log = logging.getLogger("aedmp")


def download_trial(job: SimpleNamespace) -> None:
    from aedmp.data.download import download_trial_to
    from aedmp.data.manifest import asf_file_name, split_trial_id, subject_dir_name

    p = params_of(job)
    subject, _ = split_trial_id(job.wildcards.trial)
    folder = Path(p["resources_dir"]) / "subjects" / subject_dir_name(subject)
    status = download_trial_to(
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
    log.info("trial %s: %s", job.wildcards.trial, status.get("status"))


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


def preprocess_dataset(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import SegmentationSettings, build_dataset, save_dataset

    p = params_of(job)
    triples, skipped, expected_frames = [], [], {}
    for trial, status_path in zip(p["trials"], job.input.status):
        entry = json.loads(Path(status_path).read_text())
        if entry["status"] != "ok":
            skipped.append({"trial": trial, "reason": entry.get("reason", entry["status"])})
            continue
        triples.append((trial, Path(entry["asf"]), Path(entry["amc"])))
        # The count the download checked against the manifest: a file changed since
        # (cut at a frame boundary, say) is refused rather than silently shorter.
        expected_frames[trial] = entry["frames"]
    settings = SegmentationSettings(
        frames=p["frames"],
        segmentation=p["segmentation"],
        window_frames=p["window_frames"],
        start_frame=p["start_frame"],
        segments_per_trial=p["segments_per_trial"],
    )
    dataset = build_dataset(
        job.wildcards.dataset,
        triples,
        settings,
        p["variance_threshold"],
        skipped,
        expected_frames=expected_frames,
    )
    log.info(
        "dataset %s: %d sequences x %d frames x %d channels; dropped %s; skipped %s",
        dataset.name,
        *dataset.sequences.shape,
        list(dataset.meta["dropped_low_variance_channels"]),
        [s["trial"] for s in skipped],
    )
    save_dataset(dataset, job.output.npz, job.output.meta)


def calibrate_segmentation(job: SimpleNamespace) -> None:
    from aedmp.atomic import write_text_atomic
    from aedmp.experiments.calibration import calibrate_segmentation as calibrate
    from aedmp.experiments.calibration import calibration_markdown

    p = params_of(job)
    trials = {}
    for movement, status_path in zip(p["movements"], job.input.status):
        entry = json.loads(Path(status_path).read_text())
        if entry["status"] == "ok":
            trials[movement] = (entry["trial"], entry["asf"], entry["amc"], entry["frames"])
    result = calibrate(
        trials,
        p["candidates"],
        frames=p["frames"],
        n_kernels=p["n_kernels"],
        alpha_z=p["alpha_z"],
        forcing=p["forcing"],
        ridge=p["ridge"],
        variance_threshold=p["variance_threshold"],
    )
    result["configured"] = p["configured"]
    result["configured_is_closest"] = bool(result["closest"]) and all(
        result["closest"].get(k) == v for k, v in p["configured"].items() if k in result["closest"]
    )
    if not result["configured_is_closest"]:
        log.warning(
            "configured protocol %s is not the closest to the paper's DMP row (%s)",
            p["configured"],
            result["closest"],
        )
    write_text_atomic(job.output.md, calibration_markdown(result, p["configured"]))
    write_json_atomic(job.output.json, result)
