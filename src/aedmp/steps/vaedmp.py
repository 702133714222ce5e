"""Workflow steps of the VAE-DMP stage (rules in workflow/rules/vaedmp.smk)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.settings import DMPSettings
from aedmp.steps import asf_of_status, load_json, log, params_of, save_arrays, write_csv_rows


def vaedmp_samples(job: SimpleNamespace) -> None:
    """N movements from each model's predictive with nothing observed (VAE-DMP, AE-DMP,
    joint-space DMP), each source switched on in turn, measured; the table; VAE-DMP's
    draws with the default sources of ``aedmp sample`` (every one but the per-frame
    observation noise) of the first seed's model as AMC files (what ``aedmp sample`` writes
    at the same seed) and the arrays of the animation."""
    from aedmp.data.asf import parse_asf
    from aedmp.experiments import vaedmp as ex
    from aedmp.experiments import vaedmp_calibration as calibration
    from aedmp.models.model_file import load_model_file
    from aedmp.steps.figures import stick_for

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    dmp = DMPSettings.from_mapping(p["dmp"])
    stick = stick_for(job.input.status, dataset)
    channels = dataset.channels
    floor = ex.pelvis_floor(stick, dataset.radians, channels)
    reference = ex.training_reference(dataset.radians, stick, channels, floor)
    checkpoints = {
        "vaedmp": [load_model_file(path) for path in job.input.vaedmp],
        "aedmp": [load_model_file(path) for path in job.input.aedmp],
        "joint_dmp": [None],
    }
    n, seed = p["n_samples"], p["sample_seed"]
    rows, first = [], {}
    for kind, kind_checkpoints in checkpoints.items():
        by_step: dict = {}
        for checkpoint in kind_checkpoints:
            model = ex.sampling_model(kind, checkpoint, dataset, dmp)
            steps = calibration.source_steps(calibration.model_sources(model))
            samples_by_step = calibration.source_samples(model, dataset.sequences, n, seed)
            for label, samples in samples_by_step.items():
                rad = dataset.to_radians(samples)
                m = ex.sample_measures(rad, dataset.radians, stick, channels, floor_m=floor)
                by_step.setdefault(label, []).append(m)
                if steps[label] == calibration.movement_sources(model):
                    first.setdefault(kind, rad)  # aedmp sample's default, first seed's model
        for label, ms in by_step.items():
            rows.append(
                {
                    "model": kind,
                    "sources": label,
                    **{k: float(np.mean([m[k] for m in ms])) for k in ms[0] if k != "n"},
                    "n_samples": n,
                    "sample_seed": seed,
                    "model_seeds": " ".join(str(c["seed"]) for c in kind_checkpoints if c) or "-",
                }
            )
            log.info("%s samples, %s: %s", kind, label, rows[-1])
    ex.write_sample_amc(
        list(job.output.amc),
        first["vaedmp"],
        dataset,
        parse_asf(asf_of_status(job.input.status)),
        source_rate=p["amc_source_rate"],
        note=f"VAE-DMP predictive (every source but observation) of {job.input.vaedmp[0]}, "
        f"draw seed {seed}",
    )
    write_csv_rows(job.output.table, rows)
    write_json_atomic(
        job.output.metrics,
        {
            "dataset": dataset.name,
            "n_samples": n,
            "sample_seed": seed,
            "floor_m": floor,
            "training": reference,
            "rows": rows,
            "settings": p,
        },
    )
    save_arrays(
        job.output.arrays,
        {
            **{f"{kind}_rad": v for kind, v in first.items()},
            "train_rad": dataset.radians,
            "channels": np.asarray(channels),
        },
    )


def anim_vaedmp_samples(job: SimpleNamespace) -> None:
    """Three VAE-DMP samples beside an AE-DMP and a joint-space DMP sample (aedmp sample's
    default sources: every one but the observation noise)."""
    from aedmp.figures import style
    from aedmp.steps.figures import _animate, _gap, _npz, _strings, stick_for

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    stick = stick_for(job.input.status, dataset)
    z = _npz(job.input.arrays)
    channels = _strings(z["channels"])
    poses = [stick.positions(z["vaedmp_rad"][k], channels) for k in range(3)]
    poses += [stick.positions(z["aedmp_rad"][0], channels)]
    poses += [stick.positions(z["joint_dmp_rad"][0], channels)]
    gap = _gap(poses, p["view"])
    labels = ["VAE-DMP 1", "VAE-DMP 2", "VAE-DMP 3", "AE-DMP", "joint DMP"]
    colors = [style.PREDICTION_COLOR] * 3 + ["0.3", "0.55"]
    tracks = [
        {"positions": pos, "label": label, "offset": (k * gap, 0.0), "color": color}
        for k, (pos, label, color) in enumerate(zip(poses, labels, colors))
    ]
    title = "movements drawn from each model's predictive (nothing observed)"
    _animate(job, p, stick, tracks, title=title)


def vaedmp_summary(job: SimpleNamespace) -> None:
    """What the report's VAE-DMP section reads: VAE-DMP and AE-DMP in Table I under every
    reading, the samples' measures, and VAE-DMP's held-out and goal-change verdicts of the
    generalisation stage."""
    p = params_of(job)
    protocols = load_json(job.input.protocols)
    rows = [r for r in protocols["rows"] if r["model"] in ("aedmp", "vaedmp", "dmp")]
    gen = load_json(job.input.generalisation)
    compared = ("vaedmp", "aedmp", "dmp")
    write_json_atomic(
        job.output[0],
        {
            "table1": rows,
            "samples": load_json(job.input.samples),
            "generalisation": {
                "heldout": {
                    movement: {m: models[m] for m in compared if m in models}
                    for movement, models in gen["heldout"].items()
                },
                "verdicts": gen["verdicts"].get("vaedmp", {}),
            },
            "settings": p,
        },
    )


def vaedmp_calibration(job: SimpleNamespace) -> None:
    """One movement's held-out folds: VAE-DMP's calibrated predictive and the two
    baselines, scored (:mod:`aedmp.experiments.vaedmp_calibration`)."""

    from aedmp.experiments import vaedmp_calibration as ex
    from aedmp.steps.generalisation import _fold_family, _fold_study_record, _folds

    p = params_of(job)
    full = load_dataset(job.input.data)
    folds = _folds(job.input.folds)
    seeds = p["seeds"]
    aedmps = _fold_family(job, "aedmp", folds, seeds)
    per_fold = ex.calibration_folds(
        full,
        folds,
        _fold_family(job, "vaedmp", folds, seeds),
        aedmps,
        DMPSettings.from_mapping(p["dmp"]),
        p["n_observed"],
        ex.CalibrationSettings.from_mapping(p["calibration"]),
    )
    unit = (
        "rad (coverage: fraction of predicted (frame, joint) cells; width, CRPS: rad; "
        "log density: nats per cell of radians)"
    )
    write_json_atomic(job.output[0], _fold_study_record(full, p, folds, per_fold, unit))


def vaedmp_calibration_summary(job: SimpleNamespace) -> None:
    """The table, the reliability diagram and the report's metrics over the movements."""
    from aedmp.experiments import vaedmp_calibration as ex
    from aedmp.experiments.verdict_statistics import VerdictSettings
    from aedmp.figures.style import save_figure
    from aedmp.figures.vaedmp_calibration import reliability_figure

    p = params_of(job)
    studies = [load_json(path) for path in job.input.studies]
    levels = [float(a) for a in p["calibration"]["levels"]]
    movements = ex.summarise(
        {s["movement"]: s["per_fold"] for s in studies},
        levels,
        VerdictSettings.from_mapping(p["verdict"]),
    )
    summary = {
        "levels": levels,
        "n_observed": p["n_observed"],
        "n_draws": p["calibration"]["n_draws"],
        "seed": p["calibration"]["seed"],
        "movements": movements,
        "coverage_check": ex.coverage_check(movements) if 0.9 in levels else {},
    }
    write_csv_rows(job.output.table, [r for m in movements.values() for r in m["rows"]])
    save_figure(reliability_figure(summary), job.output.figure)
    write_json_atomic(job.output.metrics, summary)
