"""Workflow steps of stage 3: the segmentation-protocol check (rule ``calibrate_segmentation``)."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.steps import params_of

log = logging.getLogger("aedmp")


def calibrate_segmentation(job: SimpleNamespace) -> None:
    from aedmp.atomic import write_text_atomic
    from aedmp.dmp import DMPSettings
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
    write_text_atomic(job.output.md, calibration_markdown(result, p["configured"]))
    write_json_atomic(job.output.json, result)
