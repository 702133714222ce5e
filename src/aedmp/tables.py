"""The experiments' tables (results/tables/*.csv, .md, .tex), all written by pandas.

The callers format every cell to its string first (each table has its own number format);
this module only lays the strings out: CSV (``DataFrame.to_csv``: comma-separated, quoted
where needed, newline-terminated), Markdown (``DataFrame.to_markdown``: GitHub pipe table,
columns padded to their width) and LaTeX (``DataFrame.to_latex``: a booktabs tabular).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence


def _frame(header: Sequence[str], body: Sequence[Sequence[str]]):
    # pandas on first use: importing it costs 0.4 s, and most jobs that import a module
    # with a table writer (e.g. every evaluation job through experiments.table1) write none.
    import pandas as pd

    return pd.DataFrame([list(r) for r in body], columns=list(header), dtype=object)


def number_cell(value: object) -> str:
    """A table cell: a float to 3 significant digits (NaN empty), anything else as text."""
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.3g}"
    return str(value)


def csv_table(
    rows: Sequence[Mapping], columns: Sequence[str], cell: Callable[[object], str] = str
) -> str:
    """``rows`` (one mapping each) as CSV with a header line; ``cell`` formats each value."""
    body = [[cell(row[c]) for c in columns] for row in rows]
    return _frame(columns, body).to_csv(index=False, lineterminator="\n")


def markdown_table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    """A Markdown pipe table, newline-terminated."""
    return (
        _frame(header, body).to_markdown(index=False, tablefmt="github", disable_numparse=True)
        + "\n"
    )


def latex_table(header: Sequence[str], body: Sequence[Sequence[str]], column_format: str) -> str:
    """A LaTeX tabular (booktabs rules); the cells are LaTeX already (no escaping)."""
    return _frame(header, body).to_latex(index=False, escape=False, column_format=column_format)
