"""Workflow steps of stage 2: trials to normalised datasets (rule ``preprocess_dataset``)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from aedmp.steps import load_json, log, params_of, write_csv_rows


def _glitch_settings(p: dict):
    from aedmp.data.glitches import GlitchSettings

    return GlitchSettings(
        threshold_deg_s=p["glitch_threshold_deg_s"],
        max_s=p["glitch_max_s"],
        repair=p["glitch_repair"],
    )


def preprocess_dataset(job: SimpleNamespace) -> None:
    from dataclasses import fields

    from aedmp.data.preprocess import SegmentationSettings, build_dataset, save_dataset

    p = params_of(job)
    triples, skipped, expected_frames = [], [], {}
    for trial, status_path in zip(p["trials"], job.input.status):
        entry = load_json(status_path)
        if entry["status"] != "ok":
            skipped.append({"trial": trial, "reason": entry.get("reason", entry["status"])})
            continue
        triples.append((trial, Path(entry["asf"]), Path(entry["amc"])))
        # The count the download checked against the manifest: a file changed since
        # (cut at a frame boundary, say) is refused rather than silently shorter.
        expected_frames[trial] = entry["frames"]
    # every field from the rule's params of the same name
    settings = SegmentationSettings(**{f.name: p[f.name] for f in fields(SegmentationSettings)})
    dataset = build_dataset(
        # the repaired copy of a dataset (preprocess_repaired_dataset) has its own name
        p.get("dataset_name", job.wildcards.dataset),
        triples,
        settings,
        p["variance_threshold"],
        skipped,
        expected_frames=expected_frames,
        glitches=_glitch_settings(p),
    )
    log.info(
        "dataset %s: %d sequences x %d frames x %d channels; dropped %s; skipped %s",
        dataset.name,
        *dataset.sequences.shape,
        list(dataset.meta["dropped_low_variance_channels"]),
        [s["trial"] for s in skipped],
    )
    save_dataset(dataset, job.output.npz, job.output.meta)


def find_glitches(job: SimpleNamespace) -> None:
    """Every tracking glitch of every trial of the config (``results/data/glitches.csv``),
    and the angular-speed percentiles the threshold is judged against
    (``results/metrics/glitches.json``)."""
    import numpy as np

    from aedmp.atomic import write_json_atomic
    from aedmp.data import glitches, preprocess

    p = params_of(job)
    settings = _glitch_settings(p)
    found, speeds, searched = [], [], []
    for trial, status_path in zip(p["trials"], job.input.status):
        entry = load_json(status_path)
        if entry["status"] != "ok":
            continue
        frames, channels = preprocess.load_trial_radians(
            entry["asf"], entry["amc"], entry["frames"]
        )
        angles = [i for i, c in enumerate(channels) if preprocess.is_angle_channel(c)]
        degrees = np.degrees(frames[:, angles])
        speeds.append(glitches.angular_speeds(degrees, preprocess.CMU_FRAME_RATE_HZ))
        found += preprocess.detect_trial_glitches(frames, channels, settings, trial)
        searched.append(trial)
    rows = [g.as_row() for g in found]
    write_csv_rows(
        job.output.csv,
        [
            {**r, "size_deg": f"{r['size_deg']:.2f}", "speed_deg_s": f"{r['speed_deg_s']:.0f}"}
            for r in rows
        ],
        glitches.GLITCH_COLUMNS,
    )
    percentiles = glitches.speed_percentiles(speeds)
    summary = glitches.glitch_summary(
        found, searched, percentiles, settings, datasets=p["datasets"]
    )
    write_json_atomic(job.output.summary, summary)
    log.info("%d glitches in %s", len(found), summary["per_trial"])


def derive_training_set(job: SimpleNamespace) -> None:
    """A subset of a dataset (``one_sequence``, ``first{n}``, or ``loo{trial}``: every trial
    but one, a leave-one-out fold), normalised on itself."""
    from aedmp.data.preprocess import load_dataset, save_dataset, select_trials

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    trials = list(dict.fromkeys(dataset.sequence_trials))
    held_out = None
    if p["subset"] == "one_sequence":
        chosen = [p["eval_trial"]]
    elif p["subset"].startswith("loo"):
        held_out = p["subset"].removeprefix("loo")
        if held_out not in trials:
            raise ValueError(
                f"subset {p['subset']!r}: dataset {dataset.name!r} has no trial {held_out}"
            )
        chosen = [t for t in trials if t != held_out]
        if not chosen:
            raise ValueError(f"subset {p['subset']!r}: no trial left for training")
    else:
        count = int(p["subset"].removeprefix("first"))
        if not 1 <= count <= len(trials):
            raise ValueError(
                f"subset {p['subset']!r}: dataset {dataset.name!r} has {len(trials)} trials"
            )
        chosen = trials[:count]
    subset = select_trials(dataset, chosen, f"{dataset.name}__{p['subset']}")
    if held_out is not None:
        subset.meta["held_out_trial"] = held_out
    log.info("%s: trials %s", subset.name, chosen)
    save_dataset(subset, job.output.npz, job.output.meta)
