"""Workflow steps of stage 6: Table I (per-seed evaluation of the learned models, aggregation, table)."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.steps import params_of, reference_dataset, save_arrays

log = logging.getLogger("aedmp")


def evaluate_learned_model(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.dmp import DMPSettings
    from aedmp.experiments.table1 import evaluate_learned_model as evaluate
    from aedmp.models.training import load_checkpoint

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    aedmp_ckpt = load_checkpoint(job.input.model) if "model" in job.input.keys() else None
    summary, arrays = evaluate(
        dataset,
        p["eval_trial"],
        p["model"],
        load_checkpoint(job.input.autoencoder),
        aedmp_ckpt,
        DMPSettings.from_mapping(p["dmp"]),
        reference=reference_dataset(job),
    )
    summary.update(
        {
            "model": p["model"],
            "dataset": dataset.name,
            "eval_trial": p["eval_trial"],
            "seed": p["seed"],
            "protocol": p["protocol"],
            "settings": p,
            "trials_used": dataset.meta.get("trials_used"),
            "trials_skipped": dataset.meta.get("trials_skipped"),
        }
    )
    log.info(
        "%s %s seed %d: MSE %.3g ± %.3g rad^2",
        p["model"],
        dataset.name,
        p["seed"],
        summary["mse"],
        summary["sd"],
    )
    save_arrays(job.output.predictions, arrays)
    write_json_atomic(job.output.metrics, summary)


def aggregate_seeds(job: SimpleNamespace) -> None:
    from aedmp.experiments.table1 import aggregate_seeds as combine

    per_seed = [json.loads(Path(f).read_text()) for f in job.input.metrics]
    write_json_atomic(job.output[0], combine(per_seed))


def table1(job: SimpleNamespace) -> None:
    from aedmp.atomic import write_text_atomic
    from aedmp.experiments import paper
    from aedmp.experiments.table1 import rows_to_csv, rows_to_latex, rows_to_markdown, table1_rows

    p = params_of(job)
    availability = json.loads(Path(job.input.availability).read_text())["datasets"]
    metrics = {}
    for path in job.input.metrics:
        m = json.loads(Path(path).read_text())
        metrics[(m["dataset"], m["model"])] = m
    rows = table1_rows(metrics, p["movements"], p["models"], availability)
    write_text_atomic(job.output.csv, rows_to_csv(rows))
    write_text_atomic(job.output.md, rows_to_markdown(rows))
    write_text_atomic(job.output.tex, rows_to_latex(rows))
    # III-B's walking number: the AE-DMP trained on every walking sequence (per_movement).
    walk = json.loads(Path(job.input.iiib).read_text())["models"]["aedmp"]
    write_json_atomic(
        job.output.walking,
        {
            "claim": "III-B: AE-DMP on walking (trained on every walking sequence), MSE in joint space",
            "paper_mse": paper.WALKING_IIIB[0],
            "paper_sd": paper.WALKING_IIIB[1],
            "mse": walk["mse"],
            "sd": walk["sd"],
            "seed_spread": walk["seed_spread"],
            "seeds": walk["seeds"],
            "eval_trial": json.loads(Path(job.input.iiib).read_text())["eval_trial"],
            "train_sequences": walk["train_sequences"],
        },
    )
