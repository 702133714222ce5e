"""Choosing the segmentation protocol by the one row of Table I that learns nothing.

The plain joint-space DMP row depends only on how a trial becomes a 70-frame sequence
(scale the whole trial, or cut a window of some length and resample it). So the protocol
is calibrated on that row alone — never on how the learned models score: for each
candidate protocol we fit a 20-kernel DMP per channel to each movement's evaluation
sequence and compare its MSE with the paper's DMP row. The distance of a protocol is the
mean |log10(ours / paper)| over the movements (errors span orders of magnitude, so ratios,
not differences, are what "closest" should mean).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from aedmp.data.preprocess import (
    SegmentationSettings,
    load_trial_radians,
    segment_trial,
    select_channels,
)
from aedmp.dmp import DMP, DMPSettings
from aedmp.experiments import paper
from aedmp.tables import markdown_table


def dmp_error_for_protocol(
    frames_rad: np.ndarray,
    channels: Sequence[str],
    settings: SegmentationSettings,
    dmp: DMPSettings,
    *,
    variance_threshold: float,
) -> float:
    """MSE (rad²) of a per-channel DMP on the first sequence the protocol cuts from a trial."""
    seq = segment_trial(frames_rad, settings)[0][None]  # (1, F, 62)
    kept, _ = select_channels(seq, channels, variance_threshold)
    cols = [list(channels).index(c) for c in kept]
    x = seq[:, :, cols]
    pred = DMP(**dmp.as_dict()).fit(x).predict()
    return float(((pred - x) ** 2).mean())


def calibrate_segmentation(
    trials: Mapping[str, tuple[str, str, str, int | None]],
    candidates: Sequence[dict],
    dmp: DMPSettings,
    *,
    frames: int,
    variance_threshold: float,
) -> dict:
    """trials: movement -> (trial id, asf path, amc path, expected frame count or None, as
    recorded in the trial's download status); candidates: dicts with
    ``segmentation`` and ``window_frames``. Returns every protocol's errors, its distance
    to the paper's DMP row and the closest protocol."""
    loaded = {
        m: (t, *load_trial_radians(asf, amc, frames)) for m, (t, asf, amc, frames) in trials.items()
    }
    results = []
    for cand in candidates:
        settings = SegmentationSettings(
            frames=frames,
            segmentation=cand["segmentation"],
            window_frames=cand.get("window_frames", frames),
            start_frame=0,
        )
        errors, log_ratios = {}, []
        for movement, (trial, frames_rad, channels) in loaded.items():
            try:
                mse = dmp_error_for_protocol(
                    frames_rad, channels, settings, dmp, variance_threshold=variance_threshold
                )
            except ValueError as exc:  # trial shorter than the window
                errors[movement] = {"trial": trial, "mse": None, "error": str(exc)}
                continue
            ref = paper.TABLE1[movement]["dmp"][0]
            errors[movement] = {"trial": trial, "mse": mse, "paper_mse": ref, "ratio": mse / ref}
            log_ratios.append(abs(math.log10(mse / ref)))
        complete = len(log_ratios) == len(loaded)
        results.append(
            {
                "protocol": cand,
                "label": cand["segmentation"]
                if cand["segmentation"] == "resample"
                else f"window {cand['window_frames']} frames",
                "errors": errors,
                "mean_abs_log10_ratio": float(np.mean(log_ratios)) if complete else None,
            }
        )
    ranked = [r for r in results if r["mean_abs_log10_ratio"] is not None]
    best = min(ranked, key=lambda r: r["mean_abs_log10_ratio"]) if ranked else None
    return {
        "candidates": results,
        "closest": best["protocol"] if best else None,
        "criterion": "mean over movements of |log10(DMP MSE ours / paper)|",
    }


def calibration_markdown(result: dict, configured: dict) -> str:
    movements = list(result["candidates"][0]["errors"])
    head = [
        "protocol",
        *(f"{m} (paper {paper.TABLE1[m]['dmp'][0]:.2g})" for m in movements),
        "mean abs log10 ratio",
    ]
    body = []
    for r in result["candidates"]:
        cells = [
            f"{r['errors'][m]['mse']:.2g}" if r["errors"][m].get("mse") is not None else "too short"
            for m in movements
        ]
        dist = f"{r['mean_abs_log10_ratio']:.2f}" if r["mean_abs_log10_ratio"] is not None else "-"
        mark = " (closest)" if r["protocol"] == result["closest"] else ""
        body.append([f"{r['label']}{mark}", *cells, dist])
    return markdown_table(head, body) + f"\nConfigured protocol: {configured}.\n"
