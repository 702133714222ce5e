"""Table I raw and with the tracking glitches repaired (issue 25, item 5; workflow rule
``glitch_repair_table``).

Both readings run Table I's reading of III-B (config ``table1_protocol``) with the same
models and settings: ``raw`` on the data as CMU has it (``preprocess.glitch_repair: none``,
the paper's data: the protocol study's result), ``repaired`` on the copy of the dataset
whose glitches are bridged by interpolation (``{dataset}__repaired``,
:func:`aedmp.data.glitches.repair_glitches`). Each error is reported with the share of it
that falls on the *repaired channels*: the channels with a glitch in the evaluated trial
within the frames the dataset models.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from aedmp.experiments import paper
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
        for model in TABLE1_MODELS:
            for reading in GLITCH_READINGS:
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


def rows_to_csv(rows: Sequence[Mapping]) -> str:
    cells = {
        "mse_rad2": lambda v: f"{v:.4g}",
        "paper_mse_rad2": lambda v: "" if v is None else f"{v:.2g}",
        "repaired_channels": " ".join,
        "repaired_share": lambda v: f"{v:.3f}",
    }
    return csv_table(
        [{k: cells.get(k, str)(v) for k, v in row.items()} for row in rows], GLITCH_TABLE_COLUMNS
    )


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
