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
    keys = "kind seed init autoencoder_init n_steps dmp n_demos lambda_forcing eta_sparse"
    return {k: checkpoint[k] for k in [*keys.split(), "sequence_trials"] if k in checkpoint}


def _seed_models(job: SimpleNamespace, p: dict, dataset) -> tuple[dict, dict]:
    """seed -> AE-DMP checkpoint of the rule's ``models`` input (each checked to be trained
    on ``dataset``), and what a result records of them (:func:`_seed_record`)."""
    files = seed_files(job.input.models, p["seeds"])
    checkpoints = {s: _checkpoint_trained_on(f, dataset) for s, f in files.items()}
    return checkpoints, _seed_record(files, p)


def _seed_record(files: dict, p: dict) -> dict:
    """The seeds, the figure's seed (the first), settings and model files of a result."""
    models = {str(s): f for s, f in files.items()}
    return {"seeds": list(files), "figure_seed": next(iter(files)), "settings": p, "models": models}


def heldout_split(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import save_dataset
    from aedmp.experiments.imputation import heldout_split as split

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    train, test = split(dataset, p["test_trials"])
    for part in (train, test):
        part.meta["trials_skipped"] = dataset.meta.get("trials_skipped", [])
    message = "held-out split of %s: train %s, test %s"
    log.info(message, dataset.name, train.meta["train_trials"], p["test_trials"])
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
            **_seed_record(files, p),
            "experiment": "III-D missing joints (Table II)",
            "train_trials": train.meta.get("train_trials"),
            "test_trials": test.meta.get("test_trials"),
            "trials_skipped": train.meta.get("trials_skipped"),
            "test_data_note": "test trials are held out: the autoencoders (and the normalisation) were fitted on the "
            "other trials' sequences only",
            "init_note": "missing joints start at the training mean of their channel = 0 in normalised space",
            "eval_note": "autoencoder in eval mode: first-layer weights scaled by (1 - p), no masking",
            "unit": "rad^2 (MSE and SD over test frames of the squared joint-angle error)",
            "joint_naming": naming,
            "model_settings": {str(s): _model_settings(c) for s, c in checkpoints.items()},
        }
    )
    for case, m in metrics["cases"].items():
        for c, v in m["dae"]["per_joint"].items():
            baselines = [m["baselines"][b]["per_joint"][c]["mse"] for b in ("mean", "pca_lstsq")]
            message = "%s %s: DAE %.3g ± %.3g, mean %.3g, PCA %.3g, paper %.3g"
            log.info(message, case, c, v["mse"], v["sd"], *baselines, m["paper"][c]["mse"])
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
    checkpoints, record = _seed_models(job, p, train)
    models = {s: aedmp_from_checkpoint(c) for s, c in checkpoints.items()}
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
            **record,
            "experiment": "III-E missing section (Fig 10)",
            "reading": "in_sample" if in_sample else "held_out",
            "train_trials": train.meta.get("train_trials"),
            "test_trials": test.meta.get("test_trials"),
            "test_data_note": "the test trials are training demonstrations of the AE-DMP (in sample)"
            if in_sample
            else "the test trials are held out of the AE-DMP's training data",
            "dmp_setup": "y0, v0 from the encoded observed frames; forcing weights and goal from the training "
            "demonstration nearest in latent space over the observed window (see method / aedmp_variants)",
            "model_settings": {str(s): _model_settings(c) for s, c in checkpoints.items()},
        }
    )
    ours = [metrics["aedmp"][k] for k in ("mse", "sd")] + list(metrics["paper"].values())
    baselines = {k: round(v["mse"], 6) for k, v in metrics["baselines"].items()}
    log.info(
        "missing section: AE-DMP %.3g ± %.3g (paper %.3g ± %.3g); baselines %s", *ours, baselines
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
    checkpoints, record = _seed_models(job, p, dataset)
    per_seed, arrays_first = {}, None
    for s, ckpt in checkpoints.items():
        if ckpt.get("eta_sparse", 0.0) <= 0:
            log.warning(
                "%s has eta_sparse = %s: not a sparse AE-DMP",
                record["models"][str(s)],
                ckpt.get("eta_sparse"),
            )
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
        periods = [round(st["stride_period_s"], 3) for st in metrics["steps"]]
        message = (
            "classes {unit_classes}, unit {generating_unit} (fallback {generating_unit_fallback})"
        )
        log.info("seed %d: %s, periods %s", s, message.format_map(metrics), periods)
    first = record["figure_seed"]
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
        **record,
        "dt_s": dt,
        "per_seed": {str(s): m for s, m in per_seed.items()},
        "across_seeds": gen.aggregate_generation(per_seed),
        "amc_files": amc_files,
        "amc_seed": first,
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
    checkpoints, record = _seed_models(job, p, dataset)
    per_seed, arrays_first = {}, None
    for s, ckpt in checkpoints.items():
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
        message = (
            "units {units}, shift ratio {shift_ratio_min:.6f}..{shift_ratio_max:.6f} "
            "(expected {expected_shift_ratio:.6f}), unshifted end distance "
            "{unshifted_end_distance_to_goal:.3g}, max jerk ratio latent {msj_latent_ratio_max:.3g} "
            "joint {msj_joint_ratio_max:.3g}"
        )
        log.info("seed %d: %s", s, message.format_map(summary))
    first = record["figure_seed"]
    full = np.repeat(dataset.full_radians[index][None], arrays_first["joint_rad"].shape[0], axis=0)
    cols = [dataset.all_channels.index(c) for c in dataset.channels]
    full[..., cols] = arrays_first["joint_rad"]
    arrays_first.update(joint_full_rad=full, channels=dataset.channels)
    arrays_first.update(all_channels=dataset.all_channels, figure_seed=first)
    write = {
        "experiment": "III-F changing the goal attractor (Fig 11)",
        "dataset": dataset.name,
        "trial": p["trial"],
        "trials_used": dataset.meta.get("trials_used"),
        **record,
        "per_seed": {str(s): v for s, v in per_seed.items()},
        "note": "paper forcing (eq. 4, no phase factor): the rollout ends near, not exactly at, its goal; "
        "shift_ratio is how much of the goal offset the end point follows (expected_shift_ratio from the "
        "attractor's step response)",
    }
    save_arrays(job.output.arrays, arrays_first)
    write_json_atomic(job.output.metrics, write)
