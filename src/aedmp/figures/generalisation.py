"""Figures of the generalisation stage (issue 11): plausibility of goal changes against the
goal fraction (a line per model), stick figures of the fraction-1 movements, and the
held-out representation error per model and movement."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from aedmp.experiments.generalisation import (
    GOAL_MEASURES,
    GOAL_MODELS,
    HELDOUT_LABELS,
    HELDOUT_MODELS,
)
from aedmp.figures import style
from aedmp.figures.study import MODEL_COLOURS

LABELS = {
    "dmp": "DMP (joint space)",
    "pca_dmp": "PCA-DMP",
    "noninteg": "non-integrated",
    "noninteg_refined": "non-integrated + refinement",
    "aedmp": "AE-DMP",
    "vaedmp": "VAE-DMP",
    "demonstration": "demonstrations",
}
COLOURS = {
    **MODEL_COLOURS,
    "noninteg_refined": "tab:red",
    "dmp_mean_weights": "tab:olive",
    "dmp_nearest_weights": "tab:brown",
    "vaedmp": "tab:cyan",
    "demonstration": "0.4",
}
LOG_MEASURES = {"msj"}


def goal_figure(summary: Mapping) -> Figure:
    """Rows = movements, columns = measures; x = goal fraction, a line per model and the
    demonstrations' own value as a dotted grey line."""
    goal = summary["goal"]
    movements = list(goal)
    fig = style.new_figure(width=2.0 * len(GOAL_MEASURES), height=1.9 * max(len(movements), 1))
    axes = fig.subplots(max(len(movements), 1), len(GOAL_MEASURES), squeeze=False)
    for r, movement in enumerate(movements):
        rows = goal[movement]
        demo = next((x for x in rows if x["model"] == "demonstration"), None)
        for c, (measure, label) in enumerate(GOAL_MEASURES):
            ax = axes[r, c]
            for model in GOAL_MODELS:
                pts = sorted(
                    (x["fraction"], x[measure])
                    for x in rows
                    if x["model"] == model and x["fraction"] is not None
                )
                if pts:
                    f, v = zip(*pts)
                    ax.plot(f, v, marker="o", ms=3, color=COLOURS[model], label=LABELS[model])
            if demo is not None and measure != "goal_error_rad":
                ax.axhline(
                    demo[measure],
                    color=COLOURS["demonstration"],
                    ls=":",
                    lw=1,
                    label=LABELS["demonstration"],
                )
            if measure in LOG_MEASURES:
                ax.set_yscale("log")
            ax.set_title(label, fontsize=7)
            ax.set_xlabel("goal fraction")
            if c == 0:
                ax.set_ylabel(movement)
    if movements:
        axes[0, 0].legend(fontsize=6, frameon=False)
    return fig


def goal_sticks_figure(array_paths: Sequence[str], asf_paths: Sequence[str]) -> Figure:
    """Per movement and model, the fraction-1 movement (every 10th frame) as stick figures,
    the target pose (the other demonstration's final pose) dashed beside the last one."""
    from aedmp.figures.stick import StickModel, draw_pose

    data = [np.load(p, allow_pickle=False) for p in array_paths]
    n_rows = sum(len(d["models"]) for d in data if "full_source" in d.files) or 1
    fig = style.new_figure(width=7.0, height=0.9 * n_rows + 0.3)
    axes = fig.subplots(n_rows, 1, squeeze=False)[:, 0]
    row = 0
    for d, asf in zip(data, asf_paths):
        if "full_source" not in d.files:
            continue
        all_channels = [str(c) for c in d["all_channels"]]
        model = StickModel.from_asf(asf)
        root = [c.startswith("root.") for c in all_channels]
        keep = [c for c, is_root in zip(all_channels, root) if not is_root]
        cols = [all_channels.index(c) for c in keep]
        source, target = (str(t) for t in d["pair"])
        for name in (str(m) for m in d["models"]):
            ax = axes[row]
            frames = d[f"full_{name}"][:, cols]
            pos = model.positions(frames, keep)
            step, spacing, segs = 10, 0.9, model.segments
            for k, t in enumerate(range(0, pos.shape[0], step)):
                draw_pose(
                    ax, pos[t], segs, offset=(k * spacing, 0.0), color=COLOURS[name], linewidth=0.8
                )
            dashed = {"color": "0.3", "linestyle": "--", "linewidth": 0.8}
            target_pos = model.positions(d["full_target"][-1, cols], keep)
            draw_pose(ax, target_pos, segs, offset=((k + 1) * spacing, 0.0), **dashed)
            ax.set_aspect("equal", adjustable="box")
            ax.set_axis_off()
            ax.set_title(
                f"{LABELS[name]}: {source} → final pose of {target} (dashed)",
                fontsize=7,
                loc="left",
            )
            row += 1
    return fig


def heldout_figure(summary: Mapping) -> Figure:
    """Held-out representation MSE (rad², log axis) per model, mean ± SD over folds, one
    group per movement."""
    heldout = summary["heldout"]
    movements = list(heldout)
    fig = style.new_figure(width=3.5, height=2.4)
    ax = fig.subplots()
    width = 0.8 / len(HELDOUT_MODELS)
    for k, model in enumerate(HELDOUT_MODELS):
        xs, ys, es = [], [], []
        for i, movement in enumerate(movements):
            if model in heldout[movement]:
                xs.append(i + (k - (len(HELDOUT_MODELS) - 1) / 2) * width)
                ys.append(heldout[movement][model]["mse"])
                es.append(heldout[movement][model]["sd_over_folds"])
        ax.bar(xs, ys, width, yerr=es, color=COLOURS[model], label=HELDOUT_LABELS[model], capsize=2)
    ax.set_xticks(range(len(movements)))
    ax.set_xticklabels(movements)
    ax.set_yscale("log")
    ax.set_ylabel("held-out MSE (rad²)")
    ax.legend(fontsize=6, frameon=False)
    return fig
