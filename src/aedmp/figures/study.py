"""Figures of the reproduction's own studies (not in the paper): Table I under every
reading of III-B, and the capacity curve of AE-DMP. Errors on log axes, in rad²."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from aedmp.experiments import paper
from aedmp.figures import style

READING_MARKERS = {"per_movement": "o", "walking_model": "s", "one_sequence": "^"}
MODEL_COLOURS = {
    "aedmp": "tab:blue",
    "noninteg": "tab:orange",
    "dmp": "tab:green",
    "pca_dmp": "tab:purple",
}


def protocols_figure(rows: Sequence[Mapping]) -> Figure:
    """Per movement (panels) and model (x positions): ours under each reading (markers)
    against the paper's value (a black bar), on a log axis. ``rows``:
    :func:`aedmp.experiments.protocols.protocol_rows` (``protocol``, ``movement``, ``model``,
    ``mse``, ``paper_mse``)."""
    movements = list(dict.fromkeys(r["movement"] for r in rows))
    models = [m for m in MODEL_COLOURS if any(r["model"] == m for r in rows)]
    readings = list(dict.fromkeys(r["protocol"] for r in rows))
    fig = style.new_figure(width=style.PAGE_WIDTH, height=2.3)
    axes = np.atleast_1d(fig.subplots(1, max(len(movements), 1), sharey=True))
    for ax, movement in zip(axes, movements):
        for i, model in enumerate(models):
            mine = [r for r in rows if r["movement"] == movement and r["model"] == model]
            paper_mse = paper.TABLE1.get(movement, {}).get(model, (np.nan,))[0]
            if np.isfinite(paper_mse):
                ax.hlines(paper_mse, i - 0.35, i + 0.35, color="black", linewidth=1.2)
            for j, reading in enumerate(readings):
                for r in (r for r in mine if r["protocol"] == reading):
                    ax.plot(
                        i + (j - (len(readings) - 1) / 2) * 0.2,
                        r["mse"],
                        marker=READING_MARKERS.get(reading, "x"),
                        color=MODEL_COLOURS[model],
                        markersize=4,
                        linestyle="none",
                    )
        ax.set_yscale("log")
        ax.set_xticks(range(len(models)))
        ax.set_xticklabels([paper.MODEL_LABELS.get(m, m) for m in models], rotation=60, fontsize=6)
        ax.set_title(paper.MOVEMENT_LABELS.get(movement, movement), fontsize=7)
    axes[0].set_ylabel("MSE (rad²)")
    handles = [
        axes[0].plot([], [], marker=READING_MARKERS.get(r, "x"), color="0.3", linestyle="none")[0]
        for r in readings
    ] + [axes[0].hlines([], 0, 0, color="black")]
    fig.legend(
        handles, [*readings, "paper"], loc="outside upper center", ncol=len(readings) + 1,
        fontsize=6, frameon=False,
    )  # fmt: skip
    return fig


def capacity_figure(
    points: Sequence[Mapping], reference: Mapping[str, float], n_all: int
) -> Figure:
    """Reconstruction error of AE-DMP and of the autoencoder alone against the number of
    training sequences, one line per (model, latent size), with the paper's walking values
    as horizontal reference lines. ``points``: ``latent``, ``n_sequences``, ``model``
    (``aedmp`` or ``autoencoder``), ``mse``, ``seed_spread``; ``reference``: label → the
    paper's MSE (rad²); ``n_all``: sequences of the whole dataset (the ``all`` point)."""
    fig = style.new_figure(width=style.COLUMN_WIDTH, height=2.6)
    ax = fig.add_subplot()
    styles = {"aedmp": "-", "autoencoder": "--"}
    for latent in sorted({p["latent"] for p in points}):
        for model in ("aedmp", "autoencoder"):
            mine = sorted(
                (p for p in points if p["latent"] == latent and p["model"] == model),
                key=lambda p: p["n_sequences"],
            )
            if not mine:
                continue
            ax.errorbar(
                [p["n_sequences"] for p in mine],
                [p["mse"] for p in mine],
                yerr=[p["seed_spread"] for p in mine],
                linestyle=styles[model],
                marker="o",
                markersize=3,
                capsize=2,
                label=f"{'AE-DMP' if model == 'aedmp' else 'autoencoder alone'}, latent {latent}",
            )
    for k, (label, value) in enumerate(reference.items()):
        ax.axhline(value, color=f"{0.2 + 0.3 * k:.1f}", linewidth=0.8, linestyle=":")
        ax.text(1, value, f" paper: {label}", fontsize=5.5, va="bottom")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel(f"training sequences (walking; {n_all} = all)")
    ax.set_ylabel("reconstruction MSE (rad²)")
    ax.legend(fontsize=5.5, frameon=False)
    return fig
