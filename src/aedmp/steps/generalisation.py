"""Workflow steps of the generalisation stage (issue 11): leave-one-trial-out training of
every fold of a movement as one batched job, held-out representation, goal changes that
stay human, the MAP fill of an unseen trial's missing section, tables and figures."""

from __future__ import annotations

import math
import statistics
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.settings import DMPSettings
from aedmp.steps import (
    asf_of_status,
    load_json,
    log,
    own_normaliser,
    params_of,
    save_arrays,
    seed_checkpoints,
    write_csv_rows,
)

BUNDLE_KIND = "fold_bundle"
#: The columns of goal_generalisation.csv after (movement, model, fraction, n): the goal
#: error and the plausibility measures of :func:`summarise_goal_rows`.
GOAL_MEASURES = (
    "goal_error_rad nearest_pose_rad outside_range_fraction penetration_cm below_floor_fraction "
    "skating_cm_s msj"
).split()


def _jsonable(value):
    """inf -> "inf" (strict JSON has no infinity), recursively."""
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def _folds(paths) -> dict:
    """held-out trial -> fold training set (``derive_training_set``'s ``loo{trial}``)."""

    folds = {}
    for path in paths:
        fold = load_dataset(path)
        # the trial the fold leaves out, recorded by derive_training_set
        trial = fold.meta.get("held_out_trial")
        if not trial:
            raise ValueError(
                f"{fold.name!r} is not a leave-one-out training set (no held_out_trial)"
            )
        if trial in fold.sequence_trials:
            raise ValueError(f"{path}: fold of {trial} trains on {trial}")
        folds[trial] = fold
    return folds


def _save_runs(job: SimpleNamespace, folds, runs, p) -> None:
    """The fold models' bundle (``output.models``) and last-epoch losses (``output.histories``)."""
    from aedmp.models.model_file import save_model_file
    from aedmp.steps.training import last_epoch

    write_json_atomic(
        job.output.histories,
        {
            "settings": p,
            "folds": {
                trial: {
                    str(seed): last_epoch(history)
                    for seed, (_, history) in zip(p["seeds"], fold_runs)
                }
                for trial, fold_runs in zip(folds, runs)
            },
            "note": "last epoch's loss terms of every (fold, seed) model",
        },
    )
    bundle = {"kind": BUNDLE_KIND, "seeds": list(p["seeds"]), "folds": {}}
    for trial, checkpoints in fold_checkpoints_of(folds, runs).items():
        train_sequences = folds[trial].meta.get("train_sequences")
        bundle["folds"][trial] = {"train_sequences": train_sequences, "checkpoints": checkpoints}
    save_model_file(job.output.models, bundle)


def fold_checkpoints_of(folds: dict, runs) -> dict:
    """trial -> [checkpoint per seed] of the (checkpoint, history) ``runs`` of a batched
    fold training (fold-major, as ``folds``), each stamped with its fold's sequences."""
    for fold, fold_runs in zip(folds.values(), runs):
        for checkpoint, _ in fold_runs:
            checkpoint["sequence_trials"] = list(fold.sequence_trials)
    return {trial: [c for c, _ in fold_runs] for trial, fold_runs in zip(folds, runs)}


def load_bundle(path, kind: str = BUNDLE_KIND, what: str = "aedmp fold bundle") -> dict:
    """A bundle of models written by one job, checked to be of ``kind``; a fold bundle is
    ``{"seeds": [...], "folds": {trial: {"train_sequences", "checkpoints"}}}``."""
    import torch

    from aedmp.atomic import require_regular_file, verify_checksum
    from aedmp.models.model_file import ModelFileError

    require_regular_file(path)
    verify_checksum(path)
    bundle = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(bundle, dict) or bundle.get("kind") != kind:
        raise ModelFileError(f"{path}: not an {what}")
    return bundle


def _train_folds(job: SimpleNamespace, family: str) -> None:
    """Every fold's (and seed's) ``family`` model as one batched model
    (:func:`aedmp.steps.training.train_runs`); an AE-DMP from its fold's autoencoders."""
    from aedmp.steps.training import train_runs

    p = params_of(job)
    folds = _folds(job.input.data)
    pretrained = None
    if family == "aedmp":
        bundle = load_bundle(job.input.autoencoders)
        pretrained = [bundle["folds"][trial]["checkpoints"] for trial in folds]
    sequences = [f.sequences for f in folds.values()]
    _save_runs(job, folds, train_runs(p, family, sequences, pretrained, folds=True), p)


def train_folds_autoencoder(job: SimpleNamespace) -> None:
    """Every fold's (and seed's) denoising autoencoder as one batched model."""
    _train_folds(job, "autoencoder")


def train_folds_aedmp(job: SimpleNamespace) -> None:
    """Every fold's AE-DMP (eq. 9) as one batched model, from the fold autoencoders."""
    _train_folds(job, "aedmp")


def train_folds_vaedmp(job: SimpleNamespace) -> None:
    """Every fold's (and seed's) VAE-DMP (VAE pre-training, DMP pre-training, joint
    training) as one batched model, with the hyper-parameters of Table I's VAE-DMP."""
    _train_folds(job, "vaedmp")


def _fold_checkpoints(job: SimpleNamespace, family: str, folds, seeds) -> dict:
    """trial -> seed -> checkpoint of one model family, from its bundle (input
    ``{family}_bundle``, batched training) or from the per-fold checkpoints of the training
    rules (input ``{family}_models``, fold-major, seed-minor)."""
    from aedmp.models.model_file import load_model_file

    if f"{family}_bundle" in job.input.keys():
        bundle = load_bundle(getattr(job.input, f"{family}_bundle"))
        return {t: dict(zip(bundle["seeds"], bundle["folds"][t]["checkpoints"])) for t in folds}
    files, n = list(getattr(job.input, f"{family}_models")), len(seeds)
    return {
        t: dict(zip(seeds, map(load_model_file, files[k * n : (k + 1) * n])))
        for k, t in enumerate(folds)
    }


def _fold_family(job: SimpleNamespace, family: str, folds, seeds) -> dict:
    """trial -> [model per seed] of ``family`` (``aedmp`` or ``vaedmp``), each checked to
    be trained on its fold's sequences (:func:`_fold_checkpoints`)."""
    from aedmp.models.training import aedmp_from_checkpoint
    from aedmp.models.vaedmp import vaedmp_from_checkpoint

    build, what = {
        "aedmp": (aedmp_from_checkpoint, "AE-DMP"),
        "vaedmp": (vaedmp_from_checkpoint, "VAE-DMP"),
    }[family]
    ckpts = _fold_checkpoints(job, family, folds, seeds)
    for t, by_seed in ckpts.items():
        if any(
            list(c["sequence_trials"]) != list(folds[t].sequence_trials) for c in by_seed.values()
        ):
            raise ValueError(f"fold {t}: {what} not trained on the fold's sequences")
    return {t: [build(c[s]) for s in seeds] for t, c in ckpts.items()}


def _fold_models(job: SimpleNamespace, folds, seeds):
    """trial -> [autoencoder per seed], trial -> [AE-DMP per seed] (:func:`_fold_checkpoints`)."""
    from aedmp.models.training import autoencoder_from_checkpoint

    ae = _fold_checkpoints(job, "ae", folds, seeds)
    aedmps = _fold_family(job, "aedmp", folds, seeds)
    return {t: [autoencoder_from_checkpoint(ae[t][s]) for s in seeds] for t in folds}, aedmps


def _fold_record(folds) -> dict:
    return {
        t: {"train_sequences": f.meta.get("train_sequences"), "n_train": len(f.sequence_trials)}
        for t, f in folds.items()
    }


def _fold_study(job: SimpleNamespace, study: str) -> None:
    """One movement's leave-one-trial-out study ``heldout`` (every model represents the
    held-out trial) or ``missing`` (the MAP fill of its missing section): per-fold results,
    logged and written with their summary over folds."""
    from aedmp.experiments import generalisation as experiment

    p = params_of(job)
    full = load_dataset(job.input.data)
    folds = _folds(job.input.folds)
    autoencoders, aedmps = _fold_models(job, folds, p["seeds"])
    dmp, fit = DMPSettings.from_mapping(p["dmp"]), experiment.FitSettings.from_mapping(p["fit"])
    if study == "heldout":
        vaedmps = _fold_family(job, "vaedmp", folds, p["seeds"])
        per_fold = experiment.heldout_folds(
            full, folds, autoencoders, aedmps, dmp, p["n_components"], fit, vaedmps=vaedmps
        )
        what, unit = "held out", "rad^2 (MSE over every frame and joint of the held-out sequence)"
    else:
        by_seed = {t: dict(zip(p["seeds"], models)) for t, models in aedmps.items()}
        k, n_observed = p["n_components"], p["n_observed"]
        per_fold = experiment.missing_folds(full, folds, by_seed, dmp, k, n_observed, fit)
        what, unit = "missing", "rad^2 (MSE over the filled frames and every joint)"
    summary = experiment.fold_summary(per_fold)
    for model, s in summary.items():
        message = "%s %s %s: %.3g ± %.3g rad^2"
        log.info(message, full.name, what, model, s["mse"], s["sd_over_folds"])
    record = _fold_study_record(full, p, folds, per_fold, unit)
    write_json_atomic(job.output[0], _jsonable({**record, "summary": summary}))


def _fold_study_record(full, p: dict, folds, per_fold: dict, unit: str) -> dict:
    """What every per-movement fold study records beside its results."""
    record = {"movement": full.name, "seeds": p["seeds"], "settings": p, "unit": unit}
    return {**record, "folds": _fold_record(folds), "per_fold": per_fold}


def heldout_representation(job: SimpleNamespace) -> None:
    _fold_study(job, "heldout")


def unseen_missing_section(job: SimpleNamespace) -> None:
    _fold_study(job, "missing")


def goal_generalisation(job: SimpleNamespace) -> None:
    from aedmp.data.asf import parse_asf
    from aedmp.experiments import generalisation as experiment
    from aedmp.experiments.generation import sequence_dt_seconds
    from aedmp.models.model_file import load_model_file
    from aedmp.models.training import aedmp_from_checkpoint, autoencoder_from_checkpoint
    from aedmp.models.vaedmp import vaedmp_from_checkpoint
    from aedmp.steps.experiments import _checkpoint_trained_on

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    skeleton = parse_asf(asf_of_status(job.input.status))
    reference = experiment.PlausibilityReference.of(
        dataset, skeleton, contact_cm=p["contact_cm"], dt=sequence_dt_seconds(dataset)
    )
    aedmps = [aedmp_from_checkpoint(_checkpoint_trained_on(f, dataset)) for f in job.input.aedmp]
    vaedmps = [vaedmp_from_checkpoint(_checkpoint_trained_on(f, dataset)) for f in job.input.vaedmp]
    autoencoders = [autoencoder_from_checkpoint(load_model_file(f)) for f in job.input.autoencoders]
    rows, panel = experiment.run_goal_generalisation(
        dataset,
        autoencoders,
        aedmps,
        DMPSettings.from_mapping(p["dmp"]),
        n_components=p["n_components"],
        fractions=p["fractions"],
        reference=reference,
        vaedmps=vaedmps,
    )
    for r in rows:
        r["movement"] = dataset.name
        if r["seed"] is not None:
            r["seed"] = p["seeds"][r["seed"]]
    panel.update(channels=dataset.channels, all_channels=dataset.all_channels)
    panel["floor"] = reference.floor
    save_arrays(job.output.arrays, panel)
    write_json_atomic(
        job.output.metrics,
        {
            "movement": dataset.name,
            "seeds": p["seeds"],
            "settings": p,
            "floor_asf_units": reference.floor,
            "cm_per_asf_unit": reference.cm_per_unit,
            "rows": rows,
            "summary": experiment.summarise_goal_rows(rows),
        },
    )


def generalisation_tables(job: SimpleNamespace) -> None:
    """heldout.csv, goal_generalisation.csv, missing_section_unseen.csv and the summary the
    report and the figures read."""
    from aedmp.experiments.generalisation import verdicts
    from aedmp.experiments.verdict_statistics import VerdictSettings

    p = params_of(job)
    heldout = [load_json(f) for f in job.input.heldout]
    missing = [load_json(f) for f in job.input.missing]
    goal = [load_json(f) for f in job.input.goal]
    for results, column, path in (
        (heldout, "model", job.output.heldout),
        (missing, "method", job.output.missing),
    ):
        # mse: the mean over the fold's seeds (n_seeds; 1 for the models without a seed)
        rows = []
        for h in results:
            for fold, models in h["per_fold"].items():
                for m, v in models.items():
                    seeds = v.get("per_seed", [v["mse"]])
                    sd = statistics.stdev(seeds) if len(seeds) > 1 else 0.0
                    rows.append(
                        [h["movement"], m, fold, f"{v['mse']:.6g}", len(seeds), f"{sd:.6g}"]
                    )
        header = ["movement", column, "fold", "mse", "n_seeds", "sd_over_seeds"]
        write_csv_rows(path, [dict(zip(header, row)) for row in rows], header)
    rows = [
        {
            "movement": g["movement"],
            "model": r["model"],
            "fraction": "" if r["fraction"] is None else f"{r['fraction']:g}",
            "n": r["n"],
            **{k: f"{r[k]:.6g}" for k in GOAL_MEASURES},
        }
        for g in goal
        for r in g["summary"]
    ]
    write_csv_rows(job.output.goal, rows, ["movement", "model", "fraction", "n", *GOAL_MEASURES])
    summary = {
        "heldout": {h["movement"]: h["summary"] for h in heldout},
        "missing": {h["movement"]: h["summary"] for h in missing},
        "missing_strengths": {
            h["movement"]: {
                m: {f: fold[m].get("strength") for f, fold in h["per_fold"].items()}
                for m in ("aedmp_map", "pca_map")
            }
            for h in missing
        },
        "missing_recipes": {
            h["movement"]: {f: fold["aedmp_cv"]["recipe"] for f, fold in h["per_fold"].items()}
            for h in missing
            if all("aedmp_cv" in fold for fold in h["per_fold"].values())
        },
        "goal": {g["movement"]: g["summary"] for g in goal},
        "floor": {g["movement"]: g["floor_asf_units"] for g in goal},
        "fold_seeds": p["seeds"],
        "settings": p,
    }
    summary["verdicts"] = verdicts(summary, VerdictSettings.from_mapping(p["verdict"]))
    write_csv_rows(job.output.verdicts, verdict_rows(summary["verdicts"]), VERDICT_COLUMNS)
    write_json_atomic(job.output.summary, _jsonable(summary))


#: The columns of generalisation_verdicts.csv, one row per held-out claim.
VERDICT_COLUMNS = (
    "study movement ours theirs n_folds n_seeds_ours n_seeds_theirs folds_lower folds_higher "
    "p_sign ratio_geomean ratio_ci95_low ratio_ci95_high bootstrap_seed verdict"
).split()


def verdict_rows(v: dict) -> list[dict]:
    """Every held-out verdict of the generalisation summary as a row of
    :data:`VERDICT_COLUMNS` (one per claim)."""
    studies = (
        ("heldout", "aedmp", v.get("heldout", {})),
        ("heldout", "vaedmp", v.get("vaedmp", {}).get("heldout", {})),
        ("missing_unseen", "aedmp_map", {m: x["vs"] for m, x in v.get("missing", {}).items()}),
        ("iiie_heldout", "aedmp_cv", v.get("iiie_heldout", {})),
    )
    rows = []
    for study, ours, per_movement in studies:
        for movement, per in per_movement.items():
            for theirs, r in per.items():
                (lo, hi), seeds = r["ratio_ci95"], r["n_seeds"]
                ratios = (r["p_sign"], r["ratio_geomean"], lo, hi)
                rows.append(
                    {
                        **r,
                        "study": study,
                        "movement": movement,
                        "ours": ours,
                        "theirs": theirs,
                        "n_seeds_ours": seeds["ours"],
                        "n_seeds_theirs": seeds["theirs"],
                        **{k: f"{x:.4g}" for k, x in zip(VERDICT_COLUMNS[9:13], ratios)},
                    }
                )
    return [{k: row[k] for k in VERDICT_COLUMNS} for row in rows]


def fig_generalisation(job: SimpleNamespace) -> None:
    from aedmp.figures.generalisation import goal_figure, goal_sticks_figure, heldout_figure
    from aedmp.figures.style import save_figure

    p = params_of(job)
    summary = load_json(job.input.summary)
    save_figure(goal_figure(summary), job.output.goal_png, dpi=p["dpi"])
    save_figure(
        goal_sticks_figure(list(job.input.arrays), [asf_of_status(s) for s in job.input.status]),
        job.output.sticks_png,
        dpi=p["dpi"],
    )
    save_figure(heldout_figure(summary), job.output.heldout_png, dpi=p["dpi"])


def table2_readings(job: SimpleNamespace) -> None:
    """Table II under both readings (issue 25): in sample (every trial of the dataset, the
    Table I autoencoders of every training seed, trained on all of them) and held out (every
    leave-one-trial-out fold, every seed the fold models hold, each fold's test trial in the
    fold's own normalisation)."""
    from aedmp.atomic import write_text_atomic
    from aedmp.data.preprocess import take_sequences
    from aedmp.experiments import imputation as imp
    from aedmp.experiments.generalisation import fold_test_set
    from aedmp.models.training import autoencoder_from_checkpoint

    p = params_of(job)
    full = load_dataset(job.input.data)
    trials = list(dict.fromkeys(full.sequence_trials))
    settings = {"steps": p["steps"], "pca_components": p["pca_components"]}
    files = list(job.input.autoencoders)
    in_sample = seed_checkpoints(files, p["seeds"])
    # The dataset's own normalisation: the test sequences are training sequences.
    normaliser = own_normaliser(full)
    in_sample_models = {s: autoencoder_from_checkpoint(c) for s, c in in_sample.items()}
    units = [
        imp.reading_unit(
            "in_sample",
            t,
            full,
            take_sequences(full, full.sequences_of(t), f"{full.name}_{t}", normaliser, {}),
            in_sample_models,
            {s: c["sequence_trials"] for s, c in in_sample.items()},
            **settings,
        )
        for t in trials
    ]
    folds = _folds(job.input.folds)
    missing_folds = sorted(set(trials) - set(folds))
    if missing_folds:
        raise ValueError(f"no fold models for trials {missing_folds} of {full.name!r}")
    checkpoints = _fold_checkpoints(job, "ae", folds, p["fold_seeds"])
    for t, fold in folds.items():
        ckpts = checkpoints[t]
        units.append(
            imp.reading_unit(
                "held_out",
                t,
                fold,
                fold_test_set(full, fold, t),
                {int(s): autoencoder_from_checkpoint(c) for s, c in ckpts.items()},
                {int(s): c["sequence_trials"] for s, c in ckpts.items()},
                **settings,
            )
        )
    rows = imp.summarise_readings(units)
    for r in rows:
        if r["joint"] == imp.ALL_JOINTS:
            message = "Table II {reading} {case}: DAE {dae_mse:.3g} ± {dae_sd:.3g} (n = {n}), "
            log.info((message + "mean {mean_mse:.3g}, paper {paper_mse:.3g} rad^2").format_map(r))
    n = {r["reading"]: (r["n_folds"], r["n_seeds"]) for r in rows}
    note = (
        f"in sample: {n['in_sample'][0]} trials × {n['in_sample'][1]} seed(s) of the {full.name} models "
        f"(trained on every trial); held out: {n['held_out'][0]} leave-one-trial-out folds × "
        f"{n['held_out'][1]} fold seed(s); k = {p['steps']} steps."
    )
    write_text_atomic(job.output.csv, imp.readings_to_csv(rows))
    write_text_atomic(job.output.md, imp.readings_to_markdown(rows, note))
    write_text_atomic(job.output.tex, imp.readings_to_latex(rows))
    write_json_atomic(
        job.output.metrics,
        {
            "experiment": "III-D missing joints (Table II), in sample and held out",
            "dataset": full.name,
            "settings": p,
            "in_sample_seeds": [int(s) for s in in_sample],
            "held_out_seeds": sorted(
                {s for u in units if u["reading"] == "held_out" for s in u["seeds"]}
            ),
            "models": {"in_sample": files, "held_out": _fold_record(folds)},
            "unit": "rad^2: per (test trial, seed) the MSE over the trial's frames of the squared "
            "joint-angle error, mean over the case's four joints; mean ± SD (ddof 1) over units",
            "note": note,
            "rows": rows,
            "units": units,
        },
    )
