"""Which reading of III-B reproduces Table I: every model under every reading, side by side.

Section III-B reads: "21 sequences are trained ... After that, additional results of 5
subjects with 1 sequence for every movement are evaluated." What each learned model of a
movement is trained on is not said; three readings are computed with the same
hyper-parameters for all (never chosen by score):

* ``per_movement``: each movement's models are trained on that movement's dataset (every
  trial the data has) and evaluated on its evaluation trial, one of the demonstrations.
* ``walking_model``: the walking models serve every movement: the movement is mapped into
  walking's normalisation, a DMP is fitted to it in their latent space by least squares
  (AE-DMP's own per-demonstration weights exist only for walking), PCA is fitted on walking.
* ``one_sequence``: each movement's learned models (autoencoder pre-training, AE-DMP, its
  λ = 0 ablation, the non-integrated model) and PCA are fitted on its evaluated sequence
  alone, normalised on itself, "as a DMP is trained from one demonstration".

The joint-space DMP needs no training set: its row is the same under every reading.

Notation: ``mse``/``sd`` are the mean and standard deviation over frames and joints of the
squared joint-angle error (rad²) of the evaluated sequence, averaged over seeds;
``seed_spread`` is the standard deviation of the per-seed MSEs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from aedmp.data.preprocess import Dataset, sequence_ids
from aedmp.experiments import paper
from aedmp.experiments.table1 import (
    aggregate_seeds,
    evaluate_joint_dmp,
    evaluate_learned_model,
    evaluate_pca_dmp,
)
from aedmp.settings import DMPSettings
from aedmp.tables import csv_table, markdown_table, number_cell

READINGS = ("per_movement", "walking_model", "one_sequence")
LEARNED_MODELS = ("aedmp", "aedmp_nolambda", "noninteg")
#: Table I's rows (the ablation is evaluated too, but the paper reports no number for it).
TABLE1_MODELS = paper.TABLE1_MODELS
#: The orderings the paper's Table I shows for every movement ("AE-DMP is superior").
PAPER_ORDERING = ("aedmp", "noninteg", "dmp", "pca_dmp")


def evaluate_reading(
    reading: str,
    dataset: Dataset,
    eval_trial: str,
    train_set: Dataset,
    checkpoints: Mapping[str, Mapping[int, dict]],
    dmp: DMPSettings,
    *,
    n_components: int,
) -> dict:
    """Every model of one movement (``dataset``, its ``eval_trial`` evaluated) under one
    ``reading`` of :data:`READINGS`.

    ``train_set``: what this reading's models were trained on (``dataset`` itself, the
    walking dataset, or the one-sequence subset of ``dataset``); ``checkpoints``:
    ``model -> seed -> checkpoint`` for ``"ae"`` (the pre-trained autoencoders), ``"aedmp"``
    and ``"aedmp_nolambda"``, trained on ``train_set``, optionally ``"vaedmp"``
    (``aedmp.models.vaedmp``, adds a ``vaedmp`` model); ``n_components``: PCA-DMP's.

    Returns ``{"reading", "dataset", "eval_trial", "models": {model: summary}}``; each summary
    has ``mse``, ``sd``, ``seed_spread``, ``per_seed_mse``, ``seeds`` and ``train_sequences``
    (``[trial, segment]`` pairs the model was fitted on).
    """
    if reading not in READINGS:
        raise ValueError(f"unknown reading {reading!r}; expected one of {READINGS}")
    if reading == "one_sequence":
        # Evaluated in the subset's own normalisation; its sequence 0 is the evaluation trial.
        evaluated, reference = train_set, None
    elif reading == "walking_model" and train_set.name != dataset.name:
        evaluated, reference = dataset, train_set
    else:
        evaluated, reference = dataset, None
    trained_on = sequence_ids(train_set)
    eval_sequences = [s for s in sequence_ids(evaluated) if s[0] == eval_trial]

    models = {}
    joint, _ = evaluate_joint_dmp(dataset, eval_trial, dmp)
    models["dmp"] = {**_summary(joint), "seeds": [], "train_sequences": eval_sequences}
    pca, _ = evaluate_pca_dmp(
        evaluated, eval_trial, dmp, n_components=n_components, reference=reference
    )
    models["pca_dmp"] = {**_summary(pca), "seeds": [], "train_sequences": trained_on}
    per_seed: dict[str, list] = {}
    for model in LEARNED_MODELS:
        per_seed[model] = []
        for seed, ae_checkpoint in sorted(checkpoints["ae"].items()):
            aedmp_checkpoint = None if model == "noninteg" else checkpoints[model][seed]
            summary, _ = evaluate_learned_model(
                evaluated, eval_trial, model, ae_checkpoint, aedmp_checkpoint, dmp,
                reference=reference,
            )  # fmt: skip
            per_seed[model].append({**summary, "seed": int(seed)})
    if "vaedmp" in checkpoints:  # aedmp.models.vaedmp, evaluated as AE-DMP is
        from aedmp.experiments.vaedmp import evaluate_vaedmp

        per_seed["vaedmp"] = [
            {**evaluate_vaedmp(evaluated, eval_trial, ckpt, dmp, reference=reference)[0], "seed": s}
            for s, ckpt in sorted(checkpoints["vaedmp"].items())
        ]
    for model, runs in per_seed.items():
        combined = aggregate_seeds(runs)
        models[model] = {
            **_summary(combined),
            "per_seed_mse": combined["per_seed_mse"],
            "seeds": combined["seeds"],
            "train_sequences": trained_on,
        }
    return {
        "reading": reading,
        "dataset": dataset.name,
        "eval_trial": eval_trial,
        "evaluated_sequences": eval_sequences,
        "models": models,
    }


def _summary(metrics: Mapping) -> dict:
    return {
        "mse": float(metrics["mse"]),
        "sd": float(metrics["sd"]),
        "seed_spread": float(metrics.get("seed_spread", 0.0)),
        # rad² per channel (seed means): what the glitch study's channel shares are of
        "per_joint_mse": {c: float(v) for c, v in metrics["per_joint_mse"].items()},
    }


PROTOCOL_COLUMNS = "protocol movement model mse sd seed_spread paper_mse ratio".split()


def protocol_rows(
    results: Mapping[tuple[str, str], Mapping],
    readings: Sequence[str],
    movements: Sequence[str],
    models: Sequence[str] = (*TABLE1_MODELS, "aedmp_nolambda", "vaedmp"),
) -> list[dict]:
    """One row per (reading, movement, model) the data allows; ``ratio`` = ours / paper.

    ``results`` maps ``(reading, movement)`` to :func:`evaluate_reading`'s output; a
    movement without results (its data is missing) has no rows.
    """
    rows = []
    for reading in readings:
        for movement in movements:
            result = results.get((reading, movement))
            if result is None:
                continue
            for model in models:
                ours = result["models"].get(model)
                if ours is None:
                    continue
                paper_mse = paper.TABLE1.get(movement, {}).get(model, (math.nan,))[0]
                rows.append(
                    {
                        "protocol": reading,
                        "movement": movement,
                        "model": model,
                        "mse": ours["mse"],
                        "sd": ours["sd"],
                        "seed_spread": ours["seed_spread"],
                        "paper_mse": paper_mse,
                        "ratio": ours["mse"] / paper_mse if paper_mse == paper_mse else math.nan,
                    }
                )
    return rows


def within_factor(ratio: float, factor: float = 2.0) -> bool:
    """True when ``ratio`` (ours / paper) lies in ``[1 / factor, factor]`` (the report's
    "reproduced")."""
    return bool(np.isfinite(ratio)) and 1.0 / factor <= ratio <= factor


def ordering_holds(mses: Mapping[str, float], order: Sequence[str] = PAPER_ORDERING) -> bool:
    """Whether ``mses[order[0]] < mses[order[1]] < ...`` (the paper's ordering of models)."""
    values = [mses[m] for m in order]
    return all(a < b for a, b in zip(values, values[1:]))


def reading_summary(rows: Sequence[Mapping], reading: str) -> dict:
    """How close one reading's Table I is to the paper's: ``cells`` (Table I cells with a
    paper value), ``within_2x`` (cells whose ratio lies in [1/2, 2]), ``mean_abs_log10_ratio``,
    and per movement whether the paper's ordering AE-DMP < non-integrated < DMP < PCA-DMP
    holds (``orderings``) and whether AE-DMP beats the joint-space DMP (``aedmp_beats_dmp``).
    """
    mine = [r for r in rows if r["protocol"] == reading and r["model"] in TABLE1_MODELS]
    with_paper = [r for r in mine if np.isfinite(r["paper_mse"])]
    log_ratios = [abs(math.log10(r["ratio"])) for r in with_paper if r["ratio"] > 0]
    orderings, beats = {}, {}
    for movement in dict.fromkeys(r["movement"] for r in mine):
        mses = {r["model"]: r["mse"] for r in mine if r["movement"] == movement}
        if all(m in mses for m in PAPER_ORDERING):
            orderings[movement] = ordering_holds(mses)
            beats[movement] = bool(mses["aedmp"] < mses["dmp"])
    return {
        "reading": reading,
        "cells": len(with_paper),
        "within_2x": sum(within_factor(r["ratio"]) for r in with_paper),
        "mean_abs_log10_ratio": float(np.mean(log_ratios)) if log_ratios else math.nan,
        "orderings": orderings,
        "orderings_held": sum(orderings.values()),
        "aedmp_beats_dmp": beats,
    }


def rows_to_csv(rows: Sequence[Mapping]) -> str:
    """``table1_protocols.csv``: one line per row, floats to 3 significant digits."""
    return csv_table(rows, PROTOCOL_COLUMNS, number_cell)


def rows_to_markdown(rows: Sequence[Mapping], summaries: Sequence[Mapping]) -> str:
    """The study as markdown: one table per reading (ours, paper, ratio) and the summary."""
    head = ["movement", "model", "ours (MSE ± SD, rad²)", "seed spread", "paper", "ours / paper"]
    parts = ["# Table I under each reading of III-B\n"]
    for summary in summaries:
        body = [
            [
                r["movement"],
                paper.MODEL_LABELS.get(r["model"], r["model"]),
                f"{r['mse']:.2e} ± {r['sd']:.1e}",
                f"{r['seed_spread']:.1e}",
                number_cell(r["paper_mse"]),
                number_cell(r["ratio"]),
            ]
            for r in rows
            if r["protocol"] == summary["reading"]
        ]
        parts.append(f"## {summary['reading']}\n\n" + markdown_table(head, body))
        parts.append(_summary_line(summary) + "\n")
    return "\n".join(parts)


def _summary_line(summary: Mapping) -> str:
    held = [m for m, ok in summary["orderings"].items() if ok]
    beats = [m for m, ok in summary["aedmp_beats_dmp"].items() if ok]
    return (
        f"{summary['within_2x']} of {summary['cells']} cells within [1/2, 2] of the paper; "
        f"mean |log10 ratio| {summary['mean_abs_log10_ratio']:.2f}; the paper's ordering "
        f"AE-DMP < non-integrated < DMP < PCA-DMP holds for {len(held)} of "
        f"{len(summary['orderings'])} movements ({', '.join(held) or 'none'}); AE-DMP beats "
        f"the joint-space DMP on {len(beats)} ({', '.join(beats) or 'none'})."
    )
