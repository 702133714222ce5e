"""The paper's Figs 3-11, one function each, from arrays already loaded.

Every function takes plain numpy arrays (and, for stick figures, a
:class:`aedmp.figures.stick.StickModel`-like object with ``segments`` and
``segment_colors``), returns a :class:`matplotlib.figure.Figure` and never touches
files; :mod:`aedmp.steps.figures` loads the workflow's outputs and saves the figures.

Conventions shared by all figures
---------------------------------
* Latent ("hidden") units are numbered from 1 as in the paper ("hidden neuron 2"); their
  values are tanh activations, dimensionless.
* Time is in frames of the 70-frame sequences (frame 0 .. 69; the DMP's unit-duration
  grid has dt = 1/69).
* Joint angles are drawn in degrees, stick-figure coordinates in metres.
* Red = ground truth (the encoder's latent trajectory, or the recorded angles), blue =
  the DMP prediction / the reconstruction, black circles = goals (Fig 11).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from aedmp.experiments import paper
from aedmp.experiments.metrics import mean_squared_jerk
from aedmp.figures import style
from aedmp.figures.stick import (
    DEFAULT_VIEW,
    VIEW_DESCRIPTIONS,
    draw_filmstrip,
    draw_pose,
    pose_extent,
)

LATENT_UNIT = "(dimensionless)"


def frame_label(n_frames: int) -> str:
    """x-axis label of a plot over the frames of one ``n_frames``-frame sequence."""
    return f"frame ({n_frames}-frame sequence)"


HEIGHT_LABEL = "height rel. pelvis (m)"


def unit_label(unit: int, two_lines: bool = False) -> str:
    return f"hidden unit {unit + 1}{chr(10) if two_lines else ' '}{LATENT_UNIT}"


def units_by_variance(latent: np.ndarray) -> np.ndarray:
    """Latent unit indices sorted by decreasing variance over every frame (and sequence)."""
    flat = np.asarray(latent, dtype=np.float64).reshape(-1, np.shape(latent)[-1])
    return np.argsort(-flat.var(axis=0), kind="stable")


def _tick(value: float) -> str:
    """Two-decimal tick label without a "-0.00"."""
    return f"{round(float(value), 2) + 0.0:.2f}"


def _as_2d(latent: np.ndarray) -> np.ndarray:
    """(1, T, k) or (T, k) -> (T, k)."""
    latent = np.asarray(latent, dtype=np.float64)
    return latent[0] if latent.ndim == 3 else latent


def smoothness(latent: np.ndarray, dt: float) -> dict:
    """Mean squared jerk of a latent trajectory (T, k): over all units and per unit."""
    latent = _as_2d(latent)
    return {
        "mean_squared_jerk": mean_squared_jerk(latent, dt),
        "per_unit": [mean_squared_jerk(latent[:, [u]], dt) for u in range(latent.shape[1])],
        "dt": dt,
    }


def _latent_panel(
    ax, latent: np.ndarray, rollout: np.ndarray, unit: int, legend: bool, title: str, size: float
) -> None:
    """Encoder (red) and DMP (blue) trajectory of one unit of (T, k) latents, titled."""
    frames = np.arange(latent.shape[0])
    ax.plot(frames, latent[:, unit], color=style.TRUTH_COLOR, label="encoder (ground truth)")
    ax.plot(frames, rollout[:, unit], color=style.PREDICTION_COLOR, label="DMP prediction")
    mse = float(np.mean((latent[:, unit] - rollout[:, unit]) ** 2))
    ax.text(
        0.98, 0.04, f"MSE {mse:.2e}", transform=ax.transAxes, ha="right", va="bottom", fontsize=6.5
    )
    ax.set_xlabel(frame_label(latent.shape[0]))
    ax.set_ylabel(unit_label(unit, two_lines=True))
    ax.set_xlim(frames[0], frames[-1])
    ax.set_title(title, fontsize=size)
    if legend:
        ax.legend(loc="best", frameon=True)


def _in_plane(ax, points: np.ndarray, units: Sequence[int], **kwargs) -> None:
    """Plot points (..., k) in the plane of latent units (a, b)."""
    ax.plot(points[..., units[0]], points[..., units[1]], **kwargs)


# ---------------------------------------------------------------------------- Fig 3


def latent_grid(
    latents: np.ndarray, units: Sequence[int], n: int = 5
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A regular n x n grid over the range of two latent units, the others at their mean.

    Returns (values of unit a (n,), values of unit b (n,), grid points (n_b, n_a, k)):
    row r, column c holds unit a = values_a[c], unit b = values_b[r].
    """
    flat = np.asarray(latents, dtype=np.float64).reshape(-1, np.shape(latents)[-1])
    a, b = units
    va, vb = (np.linspace(flat[:, u].min(), flat[:, u].max(), n) for u in (a, b))
    points = np.broadcast_to(flat.mean(axis=0), (n, n, flat.shape[1])).copy()
    points[:, :, a] = va[None, :]
    points[:, :, b] = vb[:, None]
    return va, vb, points


def fig3(
    rollout_latents: np.ndarray,
    units: Sequence[int],
    grid_a: np.ndarray,
    grid_b: np.ndarray,
    grid_positions: np.ndarray,
    stick,
    *,
    highlight_sequence: np.ndarray | None = None,
    view: str = DEFAULT_VIEW,
) -> Figure:
    """Walking data in the two highest-variance latent units after the DMP (left) and the
    decoded poses of a grid of latent points (right).

    rollout_latents (N, T, k): the DMP rollouts of every walking sequence; units (a, b);
    grid_a (n_a,), grid_b (n_b,): the grid's values; grid_positions (n_b, n_a, J, 3):
    the decoded pose of grid point (row = b, column = a) in metres.
    """
    a, b = units
    fig = style.new_figure(style.PAGE_WIDTH, 4.1)
    left, right = fig.subplots(1, 2, width_ratios=[1.0, 1.3])
    flat = np.asarray(rollout_latents).reshape(-1, rollout_latents.shape[-1])
    blue = {"color": style.PREDICTION_COLOR}
    walking = "walking sequences (DMP rollout)"
    _in_plane(left, flat, units, ls="none", marker="*", ms=3.0, **blue, alpha=0.55, label=walking)
    if highlight_sequence is not None:
        _in_plane(left, highlight_sequence, units, **blue, lw=0.8, label="evaluation sequence")
    ga, gb = np.meshgrid(grid_a, grid_b)
    circles = {"ls": "none", "marker": "o", "mfc": "none", "label": "grid points (decoded right)"}
    left.plot(ga.ravel(), gb.ravel(), ms=5, mec=style.TRUTH_COLOR, **circles)
    left.set_xlabel(unit_label(a))
    left.set_ylabel(unit_label(b))
    left.set_title("DMP-layer output of the walking data", fontsize=7)
    left.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    style.panel_label(left, "(a)")

    # Right: poses at grid index coordinates (equal aspect), ticks labelled with latent values.
    n_b, n_a = grid_positions.shape[:2]
    lo, hi = pose_extent(grid_positions, view)
    size = float(np.max(hi - lo))
    scale = 0.95 / size if size > 0 else 1.0
    centre = (lo + hi) / 2
    colors = stick.segment_colors()
    for r in range(n_b):
        for c in range(n_a):
            draw_pose(
                right,
                grid_positions[r, c],
                stick.segments,
                view=view,
                scale=scale,
                offset=(c - centre[0] * scale, r - centre[1] * scale),
                color=colors,
                linewidth=1.1,
            )
    right.set_xlim(-0.5, n_a - 0.5)
    right.set_ylim(-0.5, n_b - 0.5)
    right.set_aspect("equal")
    right.set_xticks(range(n_a), [_tick(v) for v in grid_a])
    right.set_yticks(range(n_b), [_tick(v) for v in grid_b])
    right.set_xlabel(unit_label(a))
    right.set_ylabel(unit_label(b))
    right.set_title(
        f"decoded poses ({VIEW_DESCRIPTIONS[view]}; 1 grid cell = {1 / scale:.2f} m)", fontsize=7
    )
    style.panel_label(right, "(b)")
    return fig


# ---------------------------------------------------------------------------- Fig 4 / 5


FIG4_TITLES = {
    "aedmp_nolambda": "no forcing regulariser (λ = 0)",
    "aedmp": "with forcing regulariser",
}


def fig4(
    latents: Mapping[str, np.ndarray],
    rollouts: Mapping[str, np.ndarray],
    variants: Sequence[str] = ("aedmp_nolambda", "aedmp"),
) -> Figure:
    """Walking latent trajectories, encoder (red) vs DMP prediction (blue), for the
    highest- and lowest-variance unit of each variant: row (a) without the forcing
    regulariser (λ = 0), row (b) with it. latents/rollouts: variant -> (T, k)."""
    fig = style.new_figure(style.PAGE_WIDTH, 3.9)
    axes = fig.subplots(len(variants), 2, squeeze=False)
    for row, variant in enumerate(variants):
        latent, rollout = _as_2d(latents[variant]), _as_2d(rollouts[variant])
        order = units_by_variance(latent)
        for col, (unit, what) in enumerate(((order[0], "highest"), (order[-1], "lowest"))):
            title = f"({'ab'[row]}) {FIG4_TITLES.get(variant, variant)}\nunit {unit + 1} ({what} variance)"
            _latent_panel(axes[row, col], latent, rollout, int(unit), row + col == 0, title, 7)
    return fig


def fig5(
    latents: Mapping[str, np.ndarray],
    rollouts: Mapping[str, np.ndarray],
    dt: float,
    variants: Sequence[str] = ("aedmp", "noninteg"),
) -> tuple[Figure, dict]:
    """Kicking latent trajectory, integrated (a) vs non-integrated (b) model.

    Each panel shows the unit whose encoder trajectory has the largest mean squared jerk
    (the least smooth unit of that model) and prints the model's smoothness number (mean
    squared jerk of the encoder latent over all units, ``mean_squared_jerk(latent, dt)``).
    Returns the figure and the smoothness numbers {variant: smoothness(...)}.
    """
    fig = style.new_figure(style.PAGE_WIDTH, 2.7)
    axes = fig.subplots(1, len(variants), squeeze=False)[0]
    numbers = {}
    for k, variant in enumerate(variants):
        latent, rollout = _as_2d(latents[variant]), _as_2d(rollouts[variant])
        numbers[variant] = smooth = smoothness(latent, dt)
        unit = int(np.argmax(smooth["per_unit"]))
        title = (
            f"({'ab'[k]}) {paper.MODEL_LABELS.get(variant, variant)}: unit {unit + 1} (its least smooth unit)\n"
            f"mean squared jerk of the encoder latent:\n"
            f"{smooth['mean_squared_jerk']:.3g} (all units), {smooth['per_unit'][unit]:.3g} (this unit)"
        )
        _latent_panel(axes[k], latent, rollout, unit, k == 0, title, 6.5)
    return fig, numbers


# ---------------------------------------------------------------------------- Fig 6


def sqrt_r2_matrix(per_joint_r2: Mapping[str, float], channels: Sequence[str]) -> np.ndarray:
    """√R² per channel (R² clipped to [0, 1]); NaN for a channel the metrics lack."""
    r2 = np.array([per_joint_r2.get(c, np.nan) for c in channels], dtype=np.float64)
    return np.sqrt(np.clip(r2, 0.0, 1.0))


def fig6(
    r2: Mapping[str, Mapping[str, Mapping[str, float]]],
    channels: Sequence[str],
    models: Sequence[str],
    movements: Sequence[str],
) -> Figure:
    """√R² per joint: one panel per model, rows = movements, 50 columns = joint channels;
    grey scale black = 1, white = 0 (R² clipped at 0). r2[model][movement][channel]."""
    fig = style.new_figure(
        style.PAGE_WIDTH, 1.15 + 0.2 * len(models) * max(len(movements), 1) + 0.6
    )
    axes = fig.subplots(len(models), 1, squeeze=False, sharex=True)[:, 0]
    # missing cells: white with a cross
    cmap = matplotlib.colormaps[style.GREY_CMAP].with_extremes(bad="white")
    image = None
    for ax, model in zip(axes, models):
        rows = [sqrt_r2_matrix(r2.get(model, {}).get(m, {}), channels) for m in movements]
        matrix = np.ma.masked_invalid(np.array(rows))
        image = ax.imshow(
            matrix, cmap=cmap, vmin=0.0, vmax=1.0, aspect="auto", interpolation="nearest"
        )
        ax.set_yticks(range(len(movements)), [paper.MOVEMENT_LABELS.get(m, m) for m in movements])
        ax.set_ylabel(paper.MODEL_LABELS.get(model, model), rotation=0, ha="right", va="center")
        ax.set_xticks(np.arange(-0.5, len(channels), 1), minor=True)
        ax.set_yticks(np.arange(-0.5, len(movements), 1), minor=True)
        ax.grid(which="minor", color="0.8", linewidth=0.3)
        ax.tick_params(which="minor", length=0)
        for i, j in zip(*np.where(np.ma.getmaskarray(matrix))):
            ax.text(j, i, "×", ha="center", va="center", fontsize=5, color="0.5")
    axes[-1].set_xticks(range(len(channels)), list(channels), rotation=90, fontsize=5.5)
    axes[-1].set_xlabel("joint channel (angle)")
    bar = fig.colorbar(image, ax=list(axes), fraction=0.03, pad=0.01)
    bar.set_label("√R² (dimensionless)")
    return fig


# ---------------------------------------------------------------------------- Fig 7

#: kind -> (short name, panel description)
UNIT_KINDS = {
    "both": ("both-active", "walking and jogging active"),
    "jogging_only": ("jogging-only", "jogging active, walking not"),
    "walking_only": ("walking-only", "walking active, jogging not"),
    "neither": ("inactive", "neither active"),
}


def pick_unit_kinds(
    classes: Sequence[str],
    activity_walk: np.ndarray,
    activity_jog: np.ndarray,
    kinds: Sequence[str] = ("both", "jogging_only", "neither"),
) -> list[tuple[int, str]]:
    """One representative unit per kind for Fig 7, with its (two-line) panel description.

    both: the unit with the largest min(walk, jog) activity; jogging_only: the largest
    jog − walk difference; neither: the smallest max(walk, jog) activity; each chosen
    among the units of that class. A kind no unit has is shown with the unit closest to
    it, and the description says so.
    """
    act_w, act_j = (
        np.asarray(activity_walk, dtype=np.float64),
        np.asarray(activity_jog, dtype=np.float64),
    )
    score = {
        "both": np.minimum(act_w, act_j),
        "jogging_only": act_j - act_w,
        "walking_only": act_w - act_j,
        "neither": -np.maximum(act_w, act_j),
    }
    out, used = [], set()
    for kind in kinds:
        members = [u for u, c in enumerate(classes) if c == kind and u not in used]
        pool = (
            members
            or [u for u in range(len(classes)) if u not in used]
            or list(range(len(classes)))
        )
        unit = int(max(pool, key=lambda u: score[kind][u]))
        used.add(unit)
        short, text = UNIT_KINDS.get(kind, (kind, kind))
        if not members:
            text = f"no {short} unit; closest shown ({classes[unit]})"
        activity = f"mean |activation|: walking {act_w[unit]:.2f}, jogging {act_j[unit]:.2f}"
        out.append((unit, f"{text}\n{activity}"))
    return out


def fig7(
    walking: np.ndarray,
    jogging: np.ndarray,
    kinds: Sequence[tuple[int, str]],
    threshold: float | None = None,
) -> Figure:
    """The three kinds of sparse latent units: for each (unit, description) in ``kinds``
    (top to bottom: both active, jogging only, neither), every walking (red) and
    jogging (blue) sequence's latent trajectory. walking (N_w, T, k), jogging (N_j, T, k).
    ``threshold``: the activity threshold (mean |y|), drawn as ±threshold."""
    fig = style.new_figure(style.COLUMN_WIDTH, 1.45 * len(kinds) + 0.7)
    axes = fig.subplots(len(kinds), 1, squeeze=False, sharex=True)[:, 0]
    walking, jogging = np.asarray(walking), np.asarray(jogging)
    frames = np.arange(walking.shape[1])
    groups = (("walking", walking, style.TRUTH_COLOR), ("jogging", jogging, style.PREDICTION_COLOR))
    for k, (ax, (unit, description)) in enumerate(zip(axes, kinds)):
        for label, sequences, color in groups:
            for n, seq in enumerate(sequences):
                ax.plot(seq[:, unit], color=color, lw=0.8, alpha=0.7, label=None if n else label)
        if threshold is not None:
            for sign, label in ((-1, None), (1, "activity threshold")):
                ax.axhline(sign * threshold, color="0.6", lw=0.5, ls=":", label=label)
        ax.set_title(f"({'abcdefgh'[k]}) unit {unit + 1}: {description}", fontsize=6)
        ax.set_ylabel(f"unit {unit + 1}\n{LATENT_UNIT}")
        ax.set_ylim(-1.05, 1.05)
    handles = axes[0].get_legend_handles_labels()
    fig.legend(*handles, loc="outside upper center", ncol=3, fontsize=6, frameon=False)
    axes[-1].set_xlabel(frame_label(len(frames)))
    axes[-1].set_xlim(frames[0], frames[-1])
    return fig


# ---------------------------------------------------------------------------- Fig 8


def fig8(
    rows: Sequence[tuple[str, np.ndarray]], stick, step: int = 6, view: str = DEFAULT_VIEW
) -> Figure:
    """Filmstrips: one row per (label, positions (T, J, 3) in metres), a pose every
    ``step`` frames, time running left to right (paper: jogging, walking, generated)."""
    all_pos = np.concatenate([np.asarray(p)[::step] for _, p in rows])
    lo, hi = pose_extent(all_pos, view)
    spacing = float(hi[0] - lo[0]) * 0.9  # poses are narrower than the union of them all
    n_poses = max(len(range(0, np.asarray(p).shape[0], step)) for _, p in rows)
    # Height from the strips' data aspect (equal axes): no space wasted between rows.
    data_w = (n_poses - 1) * spacing + (hi[0] - lo[0]) + 0.1
    data_h = (hi[1] - lo[1]) + 0.1
    fig = style.new_figure(
        style.PAGE_WIDTH, len(rows) * ((style.PAGE_WIDTH - 0.7) * data_h / data_w + 0.42) + 0.3
    )
    axes = fig.subplots(len(rows), 1, squeeze=False)[:, 0]
    for ax, (label, positions) in zip(axes, rows):
        draw_filmstrip(ax, stick, np.asarray(positions), step=step, spacing=spacing, view=view)
        ax.set_ylim(lo[1] - 0.05, hi[1] + 0.05)
        ax.set_xlim(
            lo[0] - 0.05, (len(range(0, positions.shape[0], step)) - 1) * spacing + hi[0] + 0.05
        )
        ax.set_title(label.replace("\n", ", "), loc="left", fontsize=7, pad=2)
        ax.set_ylabel(HEIGHT_LABEL)
        ax.set_xlabel(f"frame (a pose every {step} frames; {VIEW_DESCRIPTIONS[view]})")
    for ax in axes[:-1]:
        ax.set_xlabel("")
    return fig


# ---------------------------------------------------------------------------- Fig 9


def fig9(
    truth: Mapping[str, np.ndarray],
    steps: Mapping[str, np.ndarray],
    missing_segments: Mapping[str, Sequence[int]],
    stick,
    step_labels: Sequence[str] | None = None,
    view: str = "oblique",
    case_labels: Mapping[str, str] | None = None,
    frame_labels: Sequence[str] | None = None,
) -> Figure:
    """Missing-joint reconstruction, one row per case (e.g. right leg, left arm), one
    column per imputation step (step 0 = the initial fill).

    truth[case] (F, J, 3) or (J, 3): the recorded pose of F frames; steps[case]
    (S, F, J, 3) or (S, J, 3): the poses after each step. The F frames of a panel stand
    side by side. The missing limb (``missing_segments[case]``, segment indices) is red:
    dashed = ground truth, solid = reconstruction; observed joints are grey/black.
    """
    cases = list(steps)
    # one frame (J, 3) as a frame axis of length 1: (F, J, 3) and (S, F, J, 3)
    truth = {c: np.asarray(truth[c]).reshape(-1, *np.shape(truth[c])[-2:]) for c in cases}
    steps = {
        c: np.asarray(steps[c]).reshape(len(steps[c]), -1, *np.shape(steps[c])[-2:]) for c in cases
    }
    n_steps = max(steps[c].shape[0] for c in cases)
    n_frames = max(steps[c].shape[1] for c in cases)
    labels = list(step_labels) if step_labels is not None else [f"step {k}" for k in range(n_steps)]
    everything = np.concatenate(
        [np.concatenate([steps[c].reshape(-1, *steps[c].shape[-2:]), truth[c]]) for c in cases]
    )
    lo, hi = pose_extent(everything, view)
    spacing = float(hi[0] - lo[0]) * 1.05
    # Height from the panels' data aspect (equal axes), so that no space is wasted.
    data_w = (hi[0] - lo[0]) + (n_frames - 1) * spacing + 0.1
    data_h = (hi[1] - lo[1]) + 0.1
    panel_w = (style.PAGE_WIDTH - 0.6) / n_steps
    fig = style.new_figure(style.PAGE_WIDTH, len(cases) * (panel_w * data_h / data_w + 0.45) + 0.5)
    axes = fig.subplots(len(cases), n_steps, squeeze=False, sharex=True, sharey=True)
    segs, limb = stick.segments, {"color": style.MISSING_COLOR, "linestyle": "--", "zorder": 3}
    for r, case in enumerate(cases):
        colors = stick.segment_colors(
            None, {k: style.MISSING_COLOR for k in missing_segments[case]}
        )
        for s in range(n_steps):
            ax = axes[r, s]
            if s >= steps[case].shape[0]:
                ax.set_visible(False)
                continue
            for f in range(steps[case].shape[1]):
                place = {"view": view, "offset": (f * spacing, 0.0), "linewidth": 0.9}
                draw_pose(ax, truth[case][f], segs, **place, **limb, only=missing_segments[case])
                draw_pose(ax, steps[case][s, f], segs, **place, color=colors)
            ax.set_aspect("equal")
            ax.set_xlim(lo[0] - 0.05, hi[0] + (n_frames - 1) * spacing + 0.05)
            ax.set_ylim(lo[1] - 0.05, hi[1] + 0.05)
            if frame_labels is not None and n_frames > 1:
                ax.set_xticks(
                    [f * spacing + (lo[0] + hi[0]) / 2 for f in range(n_frames)], list(frame_labels)
                )
            if r == 0:
                ax.set_title(labels[s])
            if s == 0:
                ax.set_ylabel(f"{(case_labels or {}).get(case, case)}\n{HEIGHT_LABEL}")
            if r == len(cases) - 1:
                ax.set_xlabel(
                    "frame of the test sequence"
                    if frame_labels is not None and n_frames > 1
                    else "horizontal (m)"
                )
    handles = [
        Line2D([], [], color=style.MISSING_COLOR, ls="--", label="missing limb, ground truth"),
        Line2D([], [], color=style.MISSING_COLOR, label="missing limb, reconstruction"),
        Line2D([], [], color=style.POSE_COLOR, label="observed joints"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, frameon=False)
    return fig


# ---------------------------------------------------------------------------- Fig 10


def fig10(
    truth_deg: np.ndarray, filled_deg: np.ndarray, n_observed: int, labels: Sequence[str]
) -> Figure:
    """Missing section: truth_deg, filled_deg (T, m) angles in degrees (e.g. right hip and
    knee pitch); the first ``n_observed`` frames are the demonstration (solid red), the
    rest the missing section's truth (dotted red) and the AE-DMP fill (blue)."""
    truth_deg, filled_deg = np.asarray(truth_deg), np.asarray(filled_deg)
    fig = style.new_figure(style.COLUMN_WIDTH, 1.25 * truth_deg.shape[1] + 0.5)
    axes = fig.subplots(truth_deg.shape[1], 1, squeeze=False, sharex=True)[:, 0]
    frames = np.arange(truth_deg.shape[0])
    obs = slice(0, n_observed)
    miss = slice(max(n_observed - 1, 0), None)  # joined to the demo's last frame
    curves = (
        (obs, truth_deg, style.TRUTH_COLOR, "-", "demonstration"),
        (miss, truth_deg, style.TRUTH_COLOR, ":", "truth (missing)"),
        (miss, filled_deg, style.PREDICTION_COLOR, "-", "filled by AE-DMP"),
    )
    for k, ax in enumerate(axes):
        for part, values, color, linestyle, label in curves:
            ax.plot(frames[part], values[part, k], color=color, linestyle=linestyle, label=label)
        ax.axvline(n_observed - 0.5, color="0.6", linewidth=0.5)
        ax.set_ylabel(f"{labels[k]} (deg)")
    legend = {"ncol": 3, "fontsize": 6, "frameon": False, "handlelength": 1.6, "columnspacing": 1.0}
    axes[0].legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), **legend)
    axes[-1].set_xlabel(frame_label(len(frames)))
    axes[-1].set_xlim(frames[0], frames[-1])
    return fig


# ---------------------------------------------------------------------------- Fig 11


def goal_selection(offset_grid: np.ndarray, shown: str = "cross") -> np.ndarray:
    """Indices of the goal offsets to draw: ``all``; ``cross`` (one unit shifted at a
    time, plus the unshifted goal); ``diagonal`` (both units shifted equally)."""
    grid = np.asarray(offset_grid, dtype=np.float64)
    if shown == "all":
        return np.arange(grid.shape[0])
    if shown == "cross":
        return np.flatnonzero(np.isclose(grid, 0.0).any(axis=1))
    if shown == "diagonal":
        return np.flatnonzero(np.isclose(grid[:, 0], grid[:, 1]))
    raise ValueError(f"unknown goal selection {shown!r} (all, cross, diagonal)")


def fig11(
    demo: np.ndarray,
    rollouts: np.ndarray,
    goals: np.ndarray,
    units: Sequence[int],
    demo_rollout: np.ndarray | None = None,
) -> Figure:
    """Goal change in the plane of two latent units: demonstration (solid), rollouts
    towards shifted goals (dashed), the goals (black circles). demo (T, k) the encoder's
    latent trajectory, rollouts (G, T, k), goals (G, k); ``demo_rollout`` (T, k), the DMP
    rollout towards the unshifted goal, is drawn thin if given."""
    a, b = units
    demo, goals = _as_2d(demo), np.asarray(goals)
    fig = style.new_figure(style.COLUMN_WIDTH, 3.4)
    ax = fig.subplots()
    blue = {"color": style.PREDICTION_COLOR}
    for g, roll in enumerate(np.asarray(rollouts)):
        label = None if g else "generalised (shifted goal)"
        _in_plane(ax, roll, units, **blue, ls="--", lw=0.8, alpha=0.8, label=label)
        _in_plane(ax, roll[-1], units, marker=".", **blue, ms=3, ls="none")
    curves = [(demo, {"color": style.TRUTH_COLOR, "lw": 1.4, "label": "demonstration"})]
    if demo_rollout is not None:
        original = {"color": "0.3", "lw": 0.7, "label": "DMP rollout, original goal"}
        curves.append((_as_2d(demo_rollout), original))
    for points, kwargs in curves:
        _in_plane(ax, points, units, ls="-", zorder=3, **kwargs)
    start = {"marker": "s", "color": "0.3", "ms": 4, "label": "common start"}
    _in_plane(ax, demo[0], units, ls="none", zorder=4, **start)
    circles = {"marker": "o", "ms": 6, "mfc": "none", "mec": style.GOAL_COLOR, "mew": 1.0}
    _in_plane(ax, goals, units, ls="none", **circles, label="shifted goals", zorder=4)
    ax.set_xlabel(unit_label(a))
    ax.set_ylabel(unit_label(b))
    handles = ax.get_legend_handles_labels()
    fig.legend(*handles, loc="outside lower center", ncol=2, fontsize=6, frameon=False)
    return fig
