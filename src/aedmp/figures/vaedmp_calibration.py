"""Reliability diagram of the III-E held-out predictive bands (issue 26): nominal against
observed coverage, one line per method, one panel per movement."""

from __future__ import annotations

from collections.abc import Mapping

from aedmp.figures.style import PAGE_WIDTH, new_figure, panel_label

MARKERS = {
    "vaedmp": "o",
    "vaedmp_uncalibrated": "v",
    "vaedmp_latent_only": "x",
    "aedmp": "s",
    "joint_dmp": "^",
}


def reliability_figure(summary: Mapping):
    """The diagram of ``summary`` (``results/metrics/vaedmp_calibration.json``) as a
    matplotlib Figure: panel per movement (in ``summary``'s order), a line per method row
    (x: the nominal levels, y: the observed coverage at each)."""
    movements = list(summary["movements"])
    levels = [float(a) for a in summary["levels"]]
    fig = new_figure(PAGE_WIDTH, 3.4)
    axes = fig.subplots(1, max(len(movements), 1), squeeze=False)[0]
    for i, (ax, movement) in enumerate(zip(axes, movements)):
        ax.plot([0, 1], [0, 1], color="0.6", lw=0.8, ls="--", label="nominal")
        for row in summary["movements"][movement]["rows"]:
            observed = [row[f"coverage_{a}"] for a in levels]
            ax.plot(
                levels,
                observed,
                marker=MARKERS.get(row["method"], "."),
                lw=1.0,
                label=row["label"],
            )
        n = summary["movements"][movement]["rows"][0]
        ax.set_title(f"{movement} ({n['n_folds']} folds × {n['n_seeds']} seeds)")
        ax.set_xlabel("nominal coverage")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_aspect("equal")
        if i == 0:
            ax.set_ylabel("observed coverage (held out)")
        panel_label(ax, f"({chr(97 + i)})")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=6)
    return fig
