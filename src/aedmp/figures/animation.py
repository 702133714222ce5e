"""Animated GIFs of stick figures (matplotlib's PillowWriter; no external binaries).

:func:`animate_tracks` draws one or more pose sequences ("tracks") in the same fixed
view, frame by frame, and writes a looping GIF atomically. Each track is a dict:

``positions`` (T, J, 3) in metres; ``label``; optional ``color`` (one colour for every
segment; default: shades by body side), ``linestyle``, ``linewidth``, ``offset``
((dx, dy) metres, to put tracks side by side) and ``highlight`` (segment index -> colour).

Byte stability: every frame is rendered by Agg from the same figure and converted to a
palette image by Pillow, which is deterministic for a given Pillow version; the GIF
carries no timestamp. Two runs with the same inputs and library versions give the same
bytes (tests/test_figures.py checks it).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.lines import Line2D

from aedmp.atomic import atomic_path
from aedmp.figures import style
from aedmp.figures.stick import DEFAULT_VIEW, draw_pose, pose_extent, project

#: A track's drawing settings where it has none (see the module docstring).
TRACK_DEFAULTS = {"linestyle": "-", "linewidth": 1.4, "alpha": 1.0, "zorder": 2.0}


class GifWriter(PillowWriter):
    """PillowWriter that names the GIF format explicitly (so it can write to a temporary
    file without a ``.gif`` suffix) and keeps every frame (no frame merging)."""

    def finish(self):
        self._frames[0].save(
            self.outfile,
            format="GIF",
            save_all=True,
            append_images=self._frames[1:],
            duration=int(round(1000 / self.fps)),
            loop=0,
            optimize=False,
        )


def animate_tracks(
    path: str | os.PathLike,
    stick,
    tracks: Sequence[dict],
    *,
    fps: float = 15.0,
    title: str | None = None,
    view: str = DEFAULT_VIEW,
    dpi: int = 80,
    height: float = 3.0,
) -> int:
    """Write an animated GIF of ``tracks`` (see module docstring); return the frame count.

    Every track must have the same number of frames T. The axes are fixed over the whole
    animation (the extent of every pose of every track), labelled in metres; the figure is
    ``height`` inches high and as wide as the data's aspect needs.
    """
    n_frames = {np.asarray(t["positions"]).shape[0] for t in tracks}
    if len(n_frames) != 1:
        raise ValueError(f"tracks have different frame counts: {sorted(n_frames)}")
    (n_frames,) = n_frames
    placed = [np.asarray(t["positions"], dtype=np.float64) for t in tracks]
    offsets = [np.asarray(t.get("offset", (0.0, 0.0)), dtype=np.float64) for t in tracks]
    los, his = zip(*(pose_extent(p, view) for p in placed))
    lo = np.min([low + o for low, o in zip(los, offsets)], axis=0) - 0.08
    hi = np.max([h + o for h, o in zip(his, offsets)], axis=0) + 0.08

    # A fixed layout (no constrained layout): every frame has the same geometry. Margins in
    # inches; the width follows the data's aspect (equal axes).
    n_labels = sum(bool(t.get("label")) for t in tracks)
    left, right, top = 0.55, 0.1, 0.3
    bottom = 0.45 + 0.14 * n_labels  # x label + a one-column legend (the worst case)
    axes_h = height - bottom - top
    width = max(3.0, left + right + axes_h * float(hi[0] - lo[0]) / float(hi[1] - lo[1]))
    legend_columns = n_labels if width >= 2.3 * max(n_labels, 1) else 1
    if legend_columns > 1:
        bottom = 0.6
    fig = style.new_figure(width, height, layout=None)
    fig.subplots_adjust(
        left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height
    )
    ax = fig.subplots()
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("forward (m)" if view == "side" else "horizontal (m)")
    ax.set_ylabel("height rel. pelvis (m)")
    # Lines are created once (first frame) and then moved: much faster than redrawing.
    artists = []
    for t, pos, off in zip(tracks, placed, offsets):
        colors = stick.segment_colors(t.get("color"), t.get("highlight"))
        drawn = {k: t.get(k, default) for k, default in TRACK_DEFAULTS.items()}
        artists.append(
            draw_pose(ax, pos[0], stick.segments, view=view, offset=off, color=colors, **drawn)
        )
    handles = [
        Line2D(
            [],
            [],
            color=t.get("color") or style.POSE_COLOR,
            linestyle=t.get("linestyle", "-"),
            label=t.get("label", ""),
        )
        for t in tracks
    ]
    if any(h.get_label() for h in handles):
        fig.legend(
            handles=handles, loc="lower center", ncol=legend_columns, fontsize=6, frameon=False
        )
    heading = ax.set_title("")
    projected = [project(pos, view) + off for pos, off in zip(placed, offsets)]  # (T, J, 2) each
    writer = GifWriter(fps=fps)
    with atomic_path(path) as tmp:
        with writer.saving(fig, str(tmp), dpi):
            for frame in range(n_frames):
                for lines, xy in zip(artists, projected):
                    for line, (a, b) in zip(lines, stick.segments):
                        line.set_data(xy[frame, [a, b], 0], xy[frame, [a, b], 1])
                heading.set_text(f"{title + ' — ' if title else ''}frame {frame + 1}/{n_frames}")
                writer.grab_frame()
    plt.close(fig)
    return n_frames
