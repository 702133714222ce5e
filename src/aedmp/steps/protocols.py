"""Workflow steps of stage 6b: the protocol and capacity study (rules in protocols.smk)."""

from __future__ import annotations

from types import SimpleNamespace

from aedmp.atomic import write_json_atomic, write_text_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.settings import DMPSettings
from aedmp.steps import load_json, load_json_by, log, params_of, seed_checkpoints, write_csv_rows


def evaluate_reading(job: SimpleNamespace) -> None:
    """Every Table I model of one movement under one reading of III-B."""
    from aedmp.experiments.protocols import evaluate_reading as evaluate

    p = params_of(job)
    dataset, train_set = load_dataset(job.input.data), load_dataset(job.input.train_set)
    # model -> the rule's input of its per-seed files (VAE-DMP where the rule has it)
    inputs = {"ae": "autoencoders", **{m: m for m in ("aedmp", "aedmp_nolambda", "vaedmp")}}
    checkpoints = {
        model: seed_checkpoints(job.input[key], p["seeds"])
        for model, key in inputs.items()
        if key != "vaedmp" or key in job.input.keys()
    }
    result = evaluate(
        p["reading"],
        dataset,
        p["eval_trial"],
        train_set,
        checkpoints,
        DMPSettings.from_mapping(p["dmp"]),
        n_components=p["n_components"],
    )
    result.update({"trainset": p["trainset"], "settings": p})
    log.info(
        "%s %s: %s",
        p["reading"],
        dataset.name,
        {m: f"{v['mse']:.3g}" for m, v in result["models"].items()},
    )
    write_json_atomic(job.output[0], result)


def table1_protocols(job: SimpleNamespace) -> None:
    """``table1_protocols.csv``/``.md`` and the per-reading summary the report reads."""
    from aedmp.experiments import protocols as experiment

    p = params_of(job)
    results = load_json_by(job.input.results, "reading", "dataset")
    rows = experiment.protocol_rows(results, p["readings"], p["movements"])
    summaries = [experiment.reading_summary(rows, reading) for reading in p["readings"]]
    write_text_atomic(job.output.csv, experiment.rows_to_csv(rows))
    write_text_atomic(job.output.md, experiment.rows_to_markdown(rows, summaries))
    write_json_atomic(
        job.output.summary,
        {"selected": p["selected"], "rows": rows, "summaries": summaries, "settings": p},
    )


def _capacity_point(data_path, ae_paths, aedmp_paths, seeds) -> dict:
    """AE-DMP and autoencoder-alone MSE (rad²) on their own training sequences, per seed."""
    import numpy as np
    import torch

    from aedmp.data.preprocess import sequence_ids
    from aedmp.models.training import aedmp_from_checkpoint, autoencoder_from_checkpoint

    dataset = load_dataset(data_path)
    x = torch.as_tensor(dataset.sequences, dtype=torch.float64)
    aes, aedmps = seed_checkpoints(ae_paths, seeds), seed_checkpoints(aedmp_paths, seeds)
    per_model: dict[str, list[float]] = {"aedmp": [], "autoencoder": []}
    for seed in seeds:
        with torch.no_grad():
            z_ae = autoencoder_from_checkpoint(aes[seed])(x).numpy()
        z_dmp = aedmp_from_checkpoint(aedmps[seed]).reconstruct(x, torch.arange(x.shape[0]))
        for model, z in (("autoencoder", z_ae), ("aedmp", z_dmp["reconstruction"].numpy())):
            per_model[model].append(float(((dataset.to_radians(z) - dataset.radians) ** 2).mean()))
    return {
        "n_sequences": int(x.shape[0]),
        "train_sequences": sequence_ids(dataset),
        "models": {
            model: {
                "mse": float(np.mean(v)),
                "seed_spread": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0,
                "per_seed_mse": v,
            }
            for model, v in per_model.items()
        },
    }


def capacity(job: SimpleNamespace) -> None:
    """``capacity.csv`` (latent, n_train, model, mse, seed_spread), its JSON and figure."""
    from aedmp.experiments import paper
    from aedmp.figures.study import capacity_figure
    from aedmp.figures.style import save_figure

    p = params_of(job)
    seeds, n_seeds = p["seeds"], len(p["seeds"])
    ae_paths, aedmp_paths = list(job.input.autoencoders), list(job.input.aedmp)
    results, points = [], []
    for k, (latent, n_train) in enumerate(p["points"]):
        window = slice(k * n_seeds, (k + 1) * n_seeds)
        result = {
            "latent": latent,
            "n_train": n_train,
            "seeds": seeds,
            **_capacity_point(job.input.data[k], ae_paths[window], aedmp_paths[window], seeds),
        }
        results.append(result)
        point = {"latent": latent, "n_train": n_train, "n_sequences": result["n_sequences"]}
        points += [
            {**point, "model": model, "mse": m["mse"], "seed_spread": m["seed_spread"]}
            for model, m in result["models"].items()
        ]
        log.info("capacity latent %d, %s sequences: %s", latent, n_train, result["models"])
    write_csv_rows(
        job.output.csv,
        [{**q, "mse": f"{q['mse']:.3g}", "seed_spread": f"{q['seed_spread']:.3g}"} for q in points],
    )
    write_json_atomic(job.output.json, {"dataset": p["dataset"], "points": results, "settings": p})
    walking = paper.TABLE1[p["dataset"]]
    reference = {"AE-DMP": walking["aedmp"][0], "non-integrated": walking["noninteg"][0]}
    n_all = max(q["n_sequences"] for q in points)
    save_figure(capacity_figure(points, reference, n_all), job.output.png, dpi=p["dpi"])


def fig_protocols(job: SimpleNamespace) -> None:
    """Ours under every reading against the paper, per movement and model."""
    from aedmp.figures.study import protocols_figure
    from aedmp.figures.style import save_figure

    p = params_of(job)
    rows = load_json(job.input.summary)["rows"]
    save_figure(protocols_figure(rows), job.output.png, dpi=p["dpi"])


def _raw_and_repaired(movements, raw, repaired) -> dict:
    """(reading, movement) -> the JSON result of each movement's raw and repaired input."""
    readings = (("raw", raw), ("repaired", repaired))
    return {(r, m): load_json(path) for r, paths in readings for m, path in zip(movements, paths)}


def glitch_repair_table(job: SimpleNamespace) -> None:
    """``glitch_repair.csv`` (Table I: movement × model × reading raw/repaired),
    ``glitch_repair_heldout.csv`` (the held-out fold tables of ``heldout_movements``, raw
    and repaired) and their summary, with the glitch count of every dataset a table reads."""
    from aedmp.experiments import glitch_repair as experiment
    from aedmp.experiments.verdict_statistics import VerdictSettings

    p = params_of(job)
    movements, heldout_movements = p["movements"], p["heldout_movements"]
    meta = {m: load_json(path) for m, path in zip(movements, job.input.repaired_meta)}
    results = _raw_and_repaired(movements, job.input.raw, job.input.repaired)
    rows = experiment.glitch_rows(results, meta, movements)
    write_text_atomic(job.output.csv, experiment.rows_to_csv(rows))
    folds = _raw_and_repaired(heldout_movements, job.input.heldout_raw, job.input.heldout_repaired)
    fold_rows = experiment.heldout_rows(folds, meta, heldout_movements)
    write_text_atomic(job.output.heldout_csv, experiment.heldout_rows_to_csv(fold_rows))
    verdict_settings = VerdictSettings.from_mapping(p["verdict"])
    per_dataset = load_json(job.input.glitches).get("per_dataset", {})
    write_json_atomic(
        job.output.summary,
        {
            "protocol": p["protocol"],
            "movements": [experiment.movement_summary(rows, m) for m in movements],
            "rows": rows,
            "heldout": [
                experiment.heldout_summary(fold_rows, m, verdict_settings)
                for m in heldout_movements
            ],
            "heldout_rows": fold_rows,
            # which datasets each table reads and their glitches: a table of a dataset
            # without one is the same raw and repaired (the report says so from these)
            "tables": {
                name: {d: per_dataset.get(d) for d in datasets}
                for name, datasets in p["table_datasets"].items()
            },
            "settings": p,
        },
    )
