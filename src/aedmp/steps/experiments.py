"""Workflow steps of stage 7: the experiments of III-C..III-F (Table II, Figs 7-11 data)."""

from __future__ import annotations

from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.settings import DMPSettings
from aedmp.steps import asf_of_status, log, own_normaliser, params_of, save_arrays, seed_files


def _checkpoint_trained_on(path: str, dataset) -> dict:
    """Load an AE-DMP checkpoint and check it was trained on ``dataset``'s sequences (its
    per-demonstration DMP weights are indexed by them)."""
    from aedmp.models.model_file import load_model_file

    ckpt = load_model_file(path)
    trained_on = list(ckpt.get("sequence_trials", dataset.sequence_trials))
    if trained_on != list(dataset.sequence_trials):
        raise ValueError(
            f"{path} was trained on {trained_on}, not on {dataset.name!r}'s sequences "
            f"{list(dataset.sequence_trials)}"
        )
    return ckpt


def _model_settings(checkpoint: dict) -> dict:
    """What a checkpoint says about how it was trained (recorded beside every result)."""
    keys = (
        "kind",
        "seed",
        "init",
        "autoencoder_init",
        "n_steps",
        "dmp",
        "n_demos",
        "lambda_forcing",
        "eta_sparse",
        "sequence_trials",
    )
    return {k: checkpoint[k] for k in keys if k in checkpoint}


def heldout_split(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import save_dataset
    from aedmp.experiments.imputation import heldout_split as split

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    train, test = split(dataset, p["test_trials"])
    for part in (train, test):
        part.meta["trials_skipped"] = dataset.meta.get("trials_skipped", [])
    log.info(
        "held-out split of %s: train %s, test %s",
        dataset.name,
        train.meta["train_trials"],
        p["test_trials"],
    )
    save_dataset(test, job.output.test, job.output.test_meta)
    save_dataset(train, job.output.train, job.output.train_meta)


def imputation(job: SimpleNamespace) -> None:
    """Fig 9's imputation chain on the held-out split (one trial, every seed) and the joint
    naming check; Table II itself is :func:`aedmp.steps.generalisation.table2_readings`."""
    from aedmp.data.asf import parse_asf
    from aedmp.experiments import imputation as imp
    from aedmp.models.model_file import load_model_file
    from aedmp.models.training import autoencoder_from_checkpoint

    p = params_of(job)
    train, test = load_dataset(job.input.train), load_dataset(job.input.test)
    files = seed_files(job.input.autoencoders, p["seeds"])
    checkpoints = {s: load_model_file(f) for s, f in files.items()}
    autoencoders = {s: autoencoder_from_checkpoint(c) for s, c in checkpoints.items()}
    metrics, arrays = imp.run_imputation(
        train,
        test,
        autoencoders,
        steps=p["steps"],
        pca_components=p["pca_components"],
        figure_frames=p["figure_frames"],
    )
    naming = imp.joint_naming_check(parse_asf(asf_of_status(job.input.status)))
    if not naming["all_consistent"]:
        log.warning("Table II joint names disagree with the ASF axes: %s", naming)
    metrics.update(
        {
            "experiment": "III-D missing joints (Table II)",
            "seeds": list(files),
            "figure_seed": next(iter(files)),
            "settings": p,
            "train_trials": train.meta.get("train_trials"),
            "test_trials": test.meta.get("test_trials"),
            "trials_skipped": train.meta.get("trials_skipped"),
            "test_data_note": "test trials are held out: the autoencoders (and the normalisation) were fitted on the "
            "other trials' sequences only",
            "init_note": "missing joints start at the training mean of their channel = 0 in normalised space",
            "eval_note": "autoencoder in eval mode: first-layer weights scaled by (1 - p), no masking",
            "unit": "rad^2 (MSE and SD over test frames of the squared joint-angle error)",
            "joint_naming": naming,
            "models": {str(s): f for s, f in files.items()},
            "model_settings": {str(s): _model_settings(c) for s, c in checkpoints.items()},
        }
    )
    for case, m in metrics["cases"].items():
        for c, v in m["dae"]["per_joint"].items():
            log.info(
                "%s %s: DAE %.3g ± %.3g, mean %.3g, PCA %.3g, paper %.3g",
                case,
                c,
                v["mse"],
                v["sd"],
                m["baselines"]["mean"]["per_joint"][c]["mse"],
                m["baselines"]["pca_lstsq"]["per_joint"][c]["mse"],
                m["paper"][c]["mse"],
            )
    save_arrays(job.output.steps, arrays)
    write_json_atomic(job.output.metrics, metrics)


def missing_section(job: SimpleNamespace) -> None:
    from aedmp.experiments.missing_section import run_missing_section
    from aedmp.models.training import aedmp_from_checkpoint

    p = params_of(job)
    train = load_dataset(job.input.train)
    in_sample = bool(p.get("in_sample", False))
    if in_sample:
        # The test sequences are training demonstrations, in the training normalisation.
        from aedmp.data.preprocess import take_sequences

        index = [i for t in p["test_trials"] for i in train.sequences_of(t)]
        meta = {"test_trials": p["test_trials"]}
        test = take_sequences(train, index, f"{train.name}_in_sample", own_normaliser(train), meta)
    else:
        test = load_dataset(job.input.test)
    files = seed_files(job.input.models, p["seeds"])
    models, settings = {}, {}
    for s, f in files.items():
        ckpt = _checkpoint_trained_on(f, train)
        settings[str(s)] = _model_settings(ckpt)
        models[s] = aedmp_from_checkpoint(ckpt)
    metrics, arrays = run_missing_section(
        train,
        test,
        models,
        DMPSettings.from_mapping(p["dmp"]),
        n_obs=p["n_observed"],
        method=p["method"],
        in_sample=in_sample,
    )
    metrics.update(
        {
            "experiment": "III-E missing section (Fig 10)",
            "reading": "in_sample" if in_sample else "held_out",
            "seeds": list(files),
            "figure_seed": next(iter(files)),
            "settings": p,
            "train_trials": train.meta.get("train_trials"),
            "test_trials": test.meta.get("test_trials"),
            "test_data_note": "the test trials are training demonstrations of the AE-DMP (in sample)"
            if in_sample
            else "the test trials are held out of the AE-DMP's training data",
            "dmp_setup": "y0, v0 from the encoded observed frames; forcing weights and goal from the training "
            "demonstration nearest in latent space over the observed window (see method / aedmp_variants)",
            "models": {str(s): f for s, f in files.items()},
            "model_settings": settings,
        }
    )
    log.info(
        "missing section: AE-DMP %.3g ± %.3g (paper %.3g ± %.3g); baselines %s",
        metrics["aedmp"]["mse"],
        metrics["aedmp"]["sd"],
        *metrics["paper"].values(),
        {k: round(v["mse"], 6) for k, v in metrics["baselines"].items()},
    )
    save_arrays(job.output.arrays, arrays)
    write_json_atomic(job.output.metrics, metrics)


def generation(job: SimpleNamespace) -> None:
    from aedmp.data.asf import parse_asf
    from aedmp.experiments import amc_export
    from aedmp.experiments import generation as gen
    from aedmp.models.training import aedmp_from_checkpoint

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    walking, jogging = set(p["walking_trials"]), set(p["jogging_trials"])
    movement_of = [
        "walking" if t in walking else "jogging" if t in jogging else "other"
        for t in dataset.sequence_trials
    ]
    source_index = int(dataset.sequences_of(p["source_trial"])[0])
    dt = gen.sequence_dt_seconds(dataset)
    files = seed_files(job.input.models, p["seeds"])
    per_seed, arrays_first = {}, None
    for s, f in files.items():
        ckpt = _checkpoint_trained_on(f, dataset)
        if ckpt.get("eta_sparse", 0.0) <= 0:
            log.warning("%s has eta_sparse = %s: not a sparse AE-DMP", f, ckpt.get("eta_sparse"))
        metrics, arrays = gen.run_generation(
            dataset,
            aedmp_from_checkpoint(ckpt),
            source_index,
            movement_of,
            threshold=p["active_threshold"],
            n_steps=p["steps"],
            dt=dt,
            band_hz=p["stride_band_hz"],
        )
        metrics["model_settings"] = _model_settings(ckpt)
        per_seed[s] = metrics
        if arrays_first is None:
            arrays_first = arrays
        log.info(
            "seed %d: classes %s, unit %d (fallback %s), periods %s",
            s,
            metrics["unit_classes"],
            metrics["generating_unit"],
            metrics["generating_unit_fallback"],
            [round(st["stride_period_s"], 3) for st in metrics["steps"]],
        )
    first = next(iter(files))
    skeleton = parse_asf(asf_of_status(job.input.status))
    window = amc_export.window_frames_of(dataset)
    amc_files = list(job.output.amc)
    if len(amc_files) != arrays_first["generated_full_rad"].shape[0]:
        raise ValueError(
            f"{len(amc_files)} AMC outputs for {arrays_first['generated_full_rad'].shape[0]} steps"
        )
    for k, (path, frames) in enumerate(zip(amc_files, arrays_first["generated_full_rad"])):
        if p["amc_source_rate"] and window:
            frames = amc_export.resample_to_source_rate(frames, window)
        step = per_seed[first]["steps"][k]
        amc_export.write_frames_amc(
            path,
            frames,
            dataset.all_channels,
            skeleton,
            comments=[
                f"aedmp: sparse AE-DMP (seed {first}) generation from walking trial {p['source_trial']}",
                f"latent unit {per_seed[first]['generating_unit']} moved to its jogging level, alpha = {step['alpha']:.4f}",
                f"root and non-modelled channels from the source sequence; "
                f"{'resampled to 120 Hz' if p['amc_source_rate'] and window else f'{frames.shape[0]} frames of the 70-frame grid'}",
            ],
        )
    summary = {
        "experiment": "III-C novel motion generation (Figs 7, 8)",
        "dataset": dataset.name,
        "trials_used": dataset.meta.get("trials_used"),
        "trials_skipped": dataset.meta.get("trials_skipped"),
        "source_trial": p["source_trial"],
        "seeds": list(files),
        "figure_seed": first,
        "settings": p,
        "dt_s": dt,
        "per_seed": {str(s): m for s, m in per_seed.items()},
        "across_seeds": gen.aggregate_generation(per_seed),
        "amc_files": amc_files,
        "amc_seed": first,
        "models": {str(s): f for s, f in files.items()},
    }
    save_arrays(job.output.arrays, arrays_first)
    write_json_atomic(job.output.metrics, summary)


def goal_change(job: SimpleNamespace) -> None:
    import numpy as np

    from aedmp.experiments.generation import sequence_dt_seconds
    from aedmp.experiments.goal_change import run_goal_change
    from aedmp.models.training import aedmp_from_checkpoint

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    index = int(dataset.sequences_of(p["trial"])[0])
    files = seed_files(job.input.models, p["seeds"])
    per_seed, arrays_first = {}, None
    for s, f in files.items():
        ckpt = _checkpoint_trained_on(f, dataset)
        summary, arrays = run_goal_change(
            aedmp_from_checkpoint(ckpt),
            dataset.sequences[index],
            index,
            p["offsets"],
            to_radians=dataset.to_radians,
            dt_joint=sequence_dt_seconds(dataset),
        )
        summary["model_settings"] = _model_settings(ckpt)
        per_seed[s] = summary
        if arrays_first is None:
            arrays_first = arrays
        log.info(
            "seed %d: units %s, shift ratio %.6f..%.6f (expected %.6f), unshifted end distance %.3g, "
            "max jerk ratio latent %.3g joint %.3g",
            s,
            summary["units"],
            summary["shift_ratio_min"],
            summary["shift_ratio_max"],
            summary["expected_shift_ratio"],
            summary["unshifted_end_distance_to_goal"],
            summary["msj_latent_ratio_max"],
            summary["msj_joint_ratio_max"],
        )
    first = next(iter(files))
    full = np.repeat(dataset.full_radians[index][None], arrays_first["joint_rad"].shape[0], axis=0)
    cols = [dataset.all_channels.index(c) for c in dataset.channels]
    full[..., cols] = arrays_first["joint_rad"]
    arrays_first.update(
        {
            "joint_full_rad": full,
            "channels": np.asarray(dataset.channels),
            "all_channels": np.asarray(dataset.all_channels),
            "figure_seed": np.asarray(first),
        }
    )
    write = {
        "experiment": "III-F changing the goal attractor (Fig 11)",
        "dataset": dataset.name,
        "trial": p["trial"],
        "trials_used": dataset.meta.get("trials_used"),
        "seeds": list(files),
        "figure_seed": first,
        "settings": p,
        "per_seed": {str(s): v for s, v in per_seed.items()},
        "note": "paper forcing (eq. 4, no phase factor): the rollout ends near, not exactly at, its goal; "
        "shift_ratio is how much of the goal offset the end point follows (expected_shift_ratio from the "
        "attractor's step response)",
        "models": {str(s): f for s, f in files.items()},
    }
    save_arrays(job.output.arrays, arrays_first)
    write_json_atomic(job.output.metrics, write)
