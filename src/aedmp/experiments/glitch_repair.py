"""Table I raw and with the tracking glitches repaired (issue 25, item 5; workflow rule
``glitch_repair_table``).

Both readings run Table I's reading of III-B (config ``table1_protocol``) with the same
models and settings: ``raw`` on the data as CMU has it (``preprocess.glitch_repair: none``,
the paper's data: the protocol study's result), ``repaired`` on the copy of the dataset
whose glitches are bridged by interpolation (``{dataset}__repaired``,
:func:`aedmp.data.glitches.repair_glitches`). Each error is reported with the share of it
that falls on the *repaired channels*: the channels with a glitch in the evaluated trial
within the frames the dataset models.

The held-out (leave-one-trial-out) table does the same for the generalisation stage's fold
models (:func:`heldout_rows`): ``raw`` = ``results/generalisation/heldout_{movement}.json``,
``repaired`` = the same rules on the repaired copy (``heldout_{movement}__repaired.json``);
a fold's repaired channels are those of its held-out trial.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

from aedmp.experiments import paper
from aedmp.experiments.metrics import mean_sd
from aedmp.experiments.verdict_statistics import VerdictSettings, fold_verdict
from aedmp.tables import csv_table

#: The two readings, in table order.
GLITCH_READINGS = ("raw", "repaired")
#: The models of Table I, in the paper's row order.
TABLE1_MODELS = ("aedmp", "noninteg", "dmp", "pca_dmp")
GLITCH_TABLE_COLUMNS = (
    "movement",
    "model",
    "reading",
    "mse_rad2",
    "paper_mse_rad2",
    "repaired_channels",
    "repaired_share",
)


def modelled_frames(meta: Mapping) -> tuple[int, int] | None:
    """The source frames ``[start, stop)`` (120 Hz) a dataset's sequences are cut from
    (its ``segmentation`` metadata), or ``None`` when the whole trial is resampled."""
    seg = meta["segmentation"]
    if seg["mode"] == "resample":
        return None
    start = int(seg["start_frame"])
    return start, start + int(seg["window_frames"]) * int(seg["segments_per_trial"])


def repaired_channels(meta: Mapping, trial: str) -> list[str]:
    """Channels of the dataset with a repaired glitch of ``trial`` overlapping the
    modelled frames (``meta``: the repaired dataset's metadata), in channel order."""
    window = modelled_frames(meta)
    hit = {
        g["channel"]
        for g in meta.get("glitches_repaired", [])
        if g["trial"] == trial
        and (window is None or (g["first_frame"] < window[1] and g["last_frame"] >= window[0]))
    }
    return [c for c in meta["channels"] if c in hit]


def channel_share(per_joint_mse: Mapping[str, float], channels: Sequence[str]) -> float:
    """The fraction of an error (the mean over channels of ``per_joint_mse``, rad²) that
    the ``channels`` carry: their sum over the sum of every channel's (0 for none)."""
    total = sum(per_joint_mse.values())
    if not channels or total == 0:
        return 0.0
    missing = [c for c in channels if c not in per_joint_mse]
    if missing:
        raise KeyError(f"channels {missing} have no per-joint error")
    return float(sum(per_joint_mse[c] for c in channels) / total)


def glitch_rows(
    results: Mapping[tuple[str, str], Mapping],
    repaired_meta: Mapping[str, Mapping],
    movements: Sequence[str],
) -> list[dict]:
    """One row per movement × model × reading.

    results: ``(reading, movement) -> evaluate_reading result`` (its ``models`` carry
    ``mse`` and ``per_joint_mse`` in rad²); repaired_meta: movement -> the repaired
    dataset's metadata (which glitches were repaired).
    """
    rows = []
    for movement in movements:
        channels = repaired_channels(
            repaired_meta[movement], results[("raw", movement)]["eval_trial"]
        )
        for model, reading in itertools.product(TABLE1_MODELS, GLITCH_READINGS):
            m = results[(reading, movement)]["models"][model]
            rows.append(
                {
                    "movement": movement,
                    "model": model,
                    "reading": reading,
                    "mse_rad2": float(m["mse"]),
                    "paper_mse_rad2": paper.TABLE1.get(movement, {}).get(model, (None,))[0],
                    "repaired_channels": channels,
                    "repaired_share": channel_share(m["per_joint_mse"], channels),
                }
            )
    return rows


#: How each column that is not written by ``str`` is written.
CELLS = {
    "mse_rad2": lambda v: f"{v:.4g}",
    "sd_over_folds_rad2": lambda v: f"{v:.4g}",
    "paper_mse_rad2": lambda v: "" if v is None else f"{v:.2g}",
    "repaired_channels": " ".join,
    "repaired_share": lambda v: f"{v:.3f}",
}


def rows_to_csv(rows: Sequence[Mapping], columns: Sequence[str] = GLITCH_TABLE_COLUMNS) -> str:
    """The Table I table (or, with ``HELDOUT_TABLE_COLUMNS``, the held-out one) as CSV."""
    return csv_table([{k: CELLS.get(k, str)(row[k]) for k in columns} for row in rows], columns)


def movement_summary(rows: Sequence[Mapping], movement: str) -> dict:
    """Per model: raw and repaired error, their ratio and the repaired channels' shares."""
    out: dict = {"movement": movement, "models": {}}
    for row in rows:
        if row["movement"] != movement:
            continue
        out["repaired_channels"] = row["repaired_channels"]
        entry = out["models"].setdefault(row["model"], {"paper": row["paper_mse_rad2"]})
        entry[row["reading"]] = row["mse_rad2"]
        entry[f"{row['reading']}_share"] = row["repaired_share"]
    for entry in out["models"].values():
        entry["repaired_over_raw"] = entry["repaired"] / entry["raw"] if entry["raw"] else None
    return out


# ------------------------------------------------------------------ held out (fold) tables

HELDOUT_TABLE_COLUMNS = (
    "movement",
    "model",
    "reading",
    "n_folds",
    "n_seeds",
    "mse_rad2",
    "sd_over_folds_rad2",
    "repaired_share",
)


def pooled_share(per_joint_by_fold: Sequence[Mapping[str, float]], channels_by_fold) -> float:
    """The share of the mean error over folds that the repaired channels carry: each fold's
    ``per_joint_mse`` (channel -> rad²) with that fold's repaired channels (those of its
    held-out trial); every fold's error is a mean over the same number of values, so the
    pooled share is the folds' shares weighted by their error."""
    totals = [sum(pj.values()) for pj in per_joint_by_fold]
    if sum(totals) == 0:
        return 0.0
    shares = [channel_share(pj, ch) for pj, ch in zip(per_joint_by_fold, channels_by_fold)]
    return float(sum(t * s for t, s in zip(totals, shares)) / sum(totals))


def heldout_rows(
    results: Mapping[tuple[str, str], Mapping],
    repaired_meta: Mapping[str, Mapping],
    movements: Sequence[str],
) -> list[dict]:
    """One row per movement × model × reading of the held-out (leave-one-trial-out) table.

    results: ``(reading, movement) -> heldout_representation result`` (``per_fold``: held-out
    trial -> model -> {mse: mean over seeds, per_seed, per_joint_mse}, rad²); both readings
    must have the same folds. A fold's repaired channels are those of its held-out trial
    (:func:`repaired_channels` of the repaired dataset's metadata)."""
    rows = []
    for movement in movements:
        raw = results[("raw", movement)]["per_fold"]
        folds = list(raw)
        channels = [repaired_channels(repaired_meta[movement], f) for f in folds]
        for model, reading in itertools.product(next(iter(raw.values())), GLITCH_READINGS):
            per_fold = results[(reading, movement)]["per_fold"]
            if sorted(per_fold) != sorted(folds):
                raise ValueError(
                    f"{movement} {reading}: folds {sorted(per_fold)}, raw has {sorted(folds)}"
                )
            entries = [per_fold[f][model] for f in folds]
            mse, sd = mean_sd([e["mse"] for e in entries])
            rows.append(
                {
                    "movement": movement,
                    "model": model,
                    "reading": reading,
                    "n_folds": len(folds),
                    "n_seeds": min(len(e["per_seed"]) for e in entries),
                    "mse_rad2": mse,
                    "sd_over_folds_rad2": sd,
                    "repaired_share": pooled_share([e["per_joint_mse"] for e in entries], channels),
                    "per_fold_seeds": {f: list(e["per_seed"]) for f, e in zip(folds, entries)},
                    "repaired_channels": dict(zip(folds, channels)),
                }
            )
    return rows


def heldout_rows_to_csv(rows: Sequence[Mapping]) -> str:
    return rows_to_csv(rows, HELDOUT_TABLE_COLUMNS)


def heldout_summary(rows: Sequence[Mapping], movement: str, settings: VerdictSettings) -> dict:
    """Per model of one movement's held-out table: raw and repaired error and share, and two
    held-out verdicts (:func:`fold_verdict`, over folds × seeds): the repaired reading's
    error against the raw one's (``repaired_vs_raw``: "holds" = lower repaired), and AE-DMP
    against the model under each reading (``aedmp_vs``: {raw, repaired})."""
    mine = [r for r in rows if r["movement"] == movement]
    by = {(r["model"], r["reading"]): r for r in mine}
    first = mine[0]
    out: dict = {
        "movement": movement,
        "n_folds": first["n_folds"],
        "n_seeds": first["n_seeds"],
        "repaired_channels": first["repaired_channels"],
        "models": {},
    }
    for model in dict.fromkeys(r["model"] for r in mine):
        raw, rep = by[(model, "raw")], by[(model, "repaired")]
        entry = {
            "raw": raw["mse_rad2"],
            "repaired": rep["mse_rad2"],
            "raw_share": raw["repaired_share"],
            "repaired_share": rep["repaired_share"],
            "repaired_over_raw": rep["mse_rad2"] / raw["mse_rad2"] if raw["mse_rad2"] else None,
            "repaired_vs_raw": fold_verdict(rep["per_fold_seeds"], raw["per_fold_seeds"], settings),
        }
        if model != "aedmp" and ("aedmp", "raw") in by:
            entry["aedmp_vs"] = {
                reading: fold_verdict(
                    by[("aedmp", reading)]["per_fold_seeds"],
                    by[(model, reading)]["per_fold_seeds"],
                    settings,
                )
                for reading in GLITCH_READINGS
            }
        out["models"][model] = entry
    return out
