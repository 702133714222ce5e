"""Workflow steps of stage 3: the segmentation-protocol check (rule ``calibrate_segmentation``)."""

from __future__ import annotations

from types import SimpleNamespace

from aedmp.atomic import write_json_atomic, write_text_atomic
from aedmp.steps import load_json, log, params_of


def calibrate_segmentation(job: SimpleNamespace) -> None:
    from aedmp.dmp import DMPSettings
    from aedmp.experiments import calibration

    p = params_of(job)
    trials = {}
    for movement, status_path in zip(p["movements"], job.input.status):
        entry = load_json(status_path)
        if entry["status"] == "ok":
            trials[movement] = (entry["trial"], entry["asf"], entry["amc"], entry["frames"])
    result = calibration.calibrate_segmentation(
        trials,
        p["candidates"],
        DMPSettings.from_mapping(p["dmp"]),
        frames=p["frames"],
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
    write_text_atomic(job.output.md, calibration.calibration_markdown(result, p["configured"]))
    write_json_atomic(job.output.json, result)
