"""One figure style for every plot of the workflow, and byte-stable saving.

Sizes follow the paper's two-column IEEE layout: :data:`COLUMN_WIDTH` (one column,
3.5 in) and :data:`PAGE_WIDTH` (both columns, 7.16 in). Colours follow the paper's
captions: red for the ground truth / encoder output, blue for the DMP prediction or the
filled / reconstructed data, black for goals, and a grey scale (black = 1, white = 0)
for Fig 6.

Byte stability: the Agg backend draws deterministically for a given matplotlib and
FreeType; what would still change between two runs is metadata (the software version in
PNG, creation dates and producer in PDF) and the random ids of SVG elements. They are
all fixed here, so saving the same figure twice gives the same bytes.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from aedmp.atomic import atomic_path  # noqa: E402

#: One IEEE column and the full two-column page width, inches.
COLUMN_WIDTH = 3.5
PAGE_WIDTH = 7.16
DEFAULT_DPI = 200

#: Caption colours.
TRUTH_COLOR = "tab:red"
PREDICTION_COLOR = "tab:blue"
GOAL_COLOR = "black"
MISSING_COLOR = "red"
POSE_COLOR = "0.15"
#: Fig 6: grey scale with black = 1 and white = 0.
GREY_CMAP = "gray_r"

PNG_METADATA = {"Software": None}
PDF_METADATA = {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None}

RC = {
    "font.family": "DejaVu Sans",
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 7,
    "legend.framealpha": 0.85,
    "lines.linewidth": 1.2,
    "axes.linewidth": 0.6,
    "axes.grid": False,
    "figure.dpi": 100,
    "savefig.dpi": DEFAULT_DPI,
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "svg.hashsalt": "aedmp",
    "path.simplify": True,
}


def apply_style() -> None:
    """Set the shared rcParams (idempotent). Every figure function calls it first."""
    matplotlib.rcParams.update(RC)


def new_figure(width: float = COLUMN_WIDTH, height: float = 2.4, **kwargs) -> Figure:
    """A styled figure ``width`` x ``height`` inches (constrained layout unless told)."""
    apply_style()
    kwargs.setdefault("layout", "constrained")
    return plt.figure(figsize=(width, height), **kwargs)


def save_figure(
    fig: Figure, stem: str | os.PathLike, dpi: int = DEFAULT_DPI, close: bool = True
) -> tuple[Path, Path]:
    """Write ``stem.png`` and ``stem.pdf`` (each atomically, metadata fixed); return the paths.

    ``stem`` may carry a ``.png``/``.pdf`` suffix, which is dropped.
    """
    apply_style()
    stem = Path(stem)
    if stem.suffix.lower() in (".png", ".pdf"):
        stem = stem.with_suffix("")
    png, pdf = stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".pdf")
    with atomic_path(png) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, metadata=PNG_METADATA)
    with atomic_path(pdf) as tmp:
        fig.savefig(tmp, format="pdf", metadata=PDF_METADATA)
    if close:
        plt.close(fig)
    return png, pdf


def panel_label(ax, text: str, x: float = -0.02, y: float = 1.02) -> None:
    """A bold panel letter such as "(a)" above the axes' top-left corner."""
    ax.text(x, y, text, transform=ax.transAxes, ha="right", va="bottom", fontweight="bold")
