"""Eq. 9 under both readings of its encoder input (issue 25, item 4).

The AE-DMP objective is "rewritten from (2) and (8)": with the masking noise of eq. 2 on
the encoder's input during joint training (``masked``), or with the autoencoder run as at
test time (``unmasked``: every joint present, first layer scaled by 1 − p). The config's
``training.finetune_masking`` picks the reading every AE-DMP of the workflow is trained
with; this study trains the other reading's models from the same pre-trained autoencoders
and DMP pre-training and compares the two:

- in sample: Table I's evaluation (the ``table1_protocol`` reading's training sets and
  evaluation trials; AE-DMP and its λ = 0 ablation, every training seed);
- held out: the generalisation stage's leave-one-trial-out folds (AE-DMP, the fold
  seeds), each fold's held-out trial represented as in ``heldout.csv`` (the fold model's
  encoder, least squares, then the refinement through its decoder).

Errors are MSE in rad² over every frame and joint. Held-out verdicts are paired over
folds: the exact two-sided sign test on the per-fold seed-mean errors.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from aedmp.experiments.metrics import mean_sd
from aedmp.experiments.verdict_statistics import sign_test_p
from aedmp.settings import DMPSettings, FinetuneSettings
from aedmp.tables import csv_table, number_cell

READINGS = ("masked", "unmasked")
#: Table I's learned models whose joint training eq. 9 is (label, in the table).
MODELS = {"aedmp": "AE-DMP", "aedmp_nolambda": "AE-DMP (lambda = 0)"}
CSV_COLUMNS = (
    "reading",
    "movement",
    "model",
    "in_sample_mse",
    "in_sample_seed_sd",
    "n_seeds",
    "paper_in_sample_mse",
    "heldout_mse",
    "heldout_sd_over_folds",
    "n_folds",
    "n_fold_seeds",
)


def reading_of(masking: bool) -> str:
    """The reading a ``training.finetune_masking`` value trains."""
    return "masked" if masking else "unmasked"


def other_reading(training: FinetuneSettings) -> FinetuneSettings:
    """``training`` with the other reading of eq. 9's input."""
    return replace(training, masking=not training.masking)


def train_in_sample(
    train_sets: Mapping[str, np.ndarray],
    ae_checkpoints: Mapping[str, Sequence[dict]],
    dmp: DMPSettings,
    training: FinetuneSettings,
    *,
    penalties: Mapping[str, tuple[float, float]],
    seeds: Sequence[int],
) -> dict[str, dict[str, list[dict]]]:
    """AE-DMP variants (``penalties``: variant -> (λ, η)) of every movement's training set
    (N, T, d) from its pre-trained autoencoders (one per seed), with ``training``; the
    movements whose training sets have one shape train as one batched computation.

    Returns movement -> variant -> checkpoints (one per seed)."""
    from aedmp.models.training import train_aedmp_variants

    groups: dict[tuple, list[str]] = {}
    for movement, x in train_sets.items():
        groups.setdefault(tuple(np.shape(x)), []).append(movement)
    out: dict[str, dict[str, list[dict]]] = {}
    for movements in groups.values():
        runs = train_aedmp_variants(
            [train_sets[m] for m in movements],
            [ae_checkpoints[m] for m in movements],
            dmp,
            training,
            penalties=penalties,
            seeds=seeds,
        )
        for f, movement in enumerate(movements):
            out[movement] = {v: [c for c, _ in runs[v][f]] for v in penalties}
    return out


def sign_test(differences: Sequence[float]) -> dict:
    """Exact two-sided sign test of paired differences (ties dropped): n, the counts of
    each sign and p = P(a split at least as uneven | each sign with probability 1/2)."""
    positive = sum(1 for d in differences if d > 0)
    negative = sum(1 for d in differences if d < 0)
    n = positive + negative
    return {"n": n, "positive": positive, "negative": negative, "p": sign_test_p(negative, n)}


def heldout_summary(per_fold: Mapping[str, Sequence[float]]) -> dict:
    """fold -> per-seed MSE → mean and SD over folds of the per-fold seed means."""
    fold_means = {h: float(np.mean(v)) for h, v in per_fold.items()}
    mean, sd = mean_sd(list(fold_means.values()))
    n_seeds = {len(v) for v in per_fold.values()}
    return {
        "mse": mean,
        "sd_over_folds": sd,
        "n_folds": len(fold_means),
        "n_fold_seeds": min(n_seeds) if n_seeds else 0,
        "per_fold": fold_means,
    }


def study(
    in_sample: Mapping[str, Mapping[str, Mapping[str, Sequence[float]]]],
    heldout: Mapping[str, Mapping[str, Mapping[str, Sequence[float]]]],
    paper_in_sample: Mapping[str, float | None],
    *,
    default: str,
) -> dict:
    """Rows of ``joint_objective.csv`` and the comparison of the readings.

    ``in_sample``: reading -> movement -> model -> per-seed MSE (rad²);
    ``heldout``: reading -> movement -> fold -> per-seed MSE of AE-DMP;
    ``paper_in_sample``: movement -> the paper's Table I AE-DMP value.

    The comparison per movement: in sample, the seed means (n = seeds); held out, the
    sign test over folds of masked − unmasked per-fold seed means (n = folds)."""
    if default not in READINGS:
        raise ValueError(f"unknown reading {default!r}; expected one of {READINGS}")
    movements = list(dict.fromkeys(m for r in READINGS for m in in_sample.get(r, {})))
    rows, comparisons = [], []
    for reading, movement, model in itertools.product(READINGS, movements, MODELS):
        values = in_sample.get(reading, {}).get(movement, {}).get(model)
        if not values:
            continue
        mean, sd = mean_sd(values)
        held = heldout.get(reading, {}).get(movement) if model == "aedmp" else None
        h = heldout_summary(held) if held else {}  # no held-out value: empty cells
        rows.append(
            {
                "reading": reading,
                "movement": movement,
                "model": model,
                "in_sample_mse": mean,
                "in_sample_seed_sd": sd,
                "n_seeds": len(values),
                "paper_in_sample_mse": paper_in_sample.get(movement) if model == "aedmp" else None,
                "heldout_mse": h.get("mse"),
                "heldout_sd_over_folds": h.get("sd_over_folds"),
                "n_folds": h.get("n_folds"),
                "n_fold_seeds": h.get("n_fold_seeds"),
            }
        )
    for movement, model in itertools.product(movements, MODELS):
        pair = [in_sample.get(r, {}).get(movement, {}).get(model) for r in READINGS]
        if not all(pair):
            continue
        masked, unmasked = (float(np.mean(v)) for v in pair)
        entry = {
            "movement": movement,
            "model": model,
            "in_sample": {
                "masked": masked,
                "unmasked": unmasked,
                "better": "masked" if masked < unmasked else "unmasked",
                "n_seeds": min(len(v) for v in pair),
            },
        }
        folds = [heldout.get(r, {}).get(movement) for r in READINGS]
        if model == "aedmp" and all(folds):
            common = [h for h in folds[0] if h in folds[1]]
            if len(common) != len(folds[0]) or len(common) != len(folds[1]):
                raise ValueError(f"{movement}: the readings' held-out folds differ")
            diffs = [float(np.mean(folds[0][h]) - np.mean(folds[1][h])) for h in common]
            test = sign_test(diffs)
            s_masked, s_unmasked = heldout_summary(folds[0]), heldout_summary(folds[1])
            entry["heldout"] = {
                "masked": s_masked["mse"],
                "unmasked": s_unmasked["mse"],
                "better": "masked" if s_masked["mse"] < s_unmasked["mse"] else "unmasked",
                "masked_lower_in_folds": test["negative"],
                "unmasked_lower_in_folds": test["positive"],
                "n_folds": len(common),
                "n_fold_seeds": s_masked["n_fold_seeds"],
                "sign_test_p": test["p"],
            }
        comparisons.append(entry)
    return {"default": default, "rows": rows, "comparisons": comparisons}


def rows_to_csv(rows: Sequence[Mapping]) -> str:
    """``joint_objective.csv``: floats to 3 significant digits, a value not measured empty."""
    return csv_table(rows, CSV_COLUMNS, lambda v: "" if v is None else number_cell(v))
