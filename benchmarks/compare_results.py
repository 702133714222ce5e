"""Compare two runs' results: every table cell and every sentence of REPORT.md.

    .venv/bin/python benchmarks/compare_results.py BEFORE/results AFTER/results \
        --output benchmarks/results/compare_results.json

For each CSV of ``tables/`` (and of ``generalisation/`` and ``calibration/`` where present):
the same rows and columns, identical text cells, and per numeric cell the relative change
|a − b| / max(|a|, |b|). For REPORT.md: the lines whose words differ once every number is
masked (a verdict, or any sentence chosen from the numbers, that changed). Prints a summary,
writes the details, and exits 1 when a table's shape or text, or a report sentence, differs,
or when an error cell (a column named like ``mse``/``error``) moved by more than
``--tolerance`` (default 2 %).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import sys
from pathlib import Path

NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
#: Commit and config hashes (the provenance lines), masked before the numbers.
HASH = re.compile(r"\b[0-9a-f]{7,64}\b")
ERROR_COLUMN = re.compile(r"(^|_)(mse|error|rmse|mae)($|_)")
FOLDERS = ("tables", "generalisation", "calibration")


def _number(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value


def _relative(a: float, b: float) -> float:
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if scale > 0 else math.inf


def compare_table(before: Path, after: Path) -> dict:
    rows_a = list(csv.reader(before.open()))
    rows_b = list(csv.reader(after.open()))
    entry = {"rows": len(rows_a) - 1, "identical": rows_a == rows_b, "problems": []}
    if len(rows_a) != len(rows_b) or (rows_a and rows_a[0] != rows_b[0]):
        entry["problems"].append("different rows or columns")
        return entry
    header = rows_a[0] if rows_a else []
    worst = {"all": 0.0, "error": 0.0}
    worst_cell = None
    for i, (ra, rb) in enumerate(zip(rows_a[1:], rows_b[1:]), start=1):
        if len(ra) != len(rb):
            entry["problems"].append(f"row {i}: different lengths")
            continue
        for column, a, b in zip(header, ra, rb):
            x, y = _number(a), _number(b)
            if x is None or y is None:
                if a != b:
                    entry["problems"].append(f"row {i} {column}: {a!r} -> {b!r}")
                continue
            change = _relative(x, y)
            if change > worst["all"]:
                worst["all"] = change
                worst_cell = {"row": i, "column": column, "before": a, "after": b}
            if ERROR_COLUMN.search(column):
                worst["error"] = max(worst["error"], change)
    entry["max_relative_change"] = worst["all"]
    entry["max_relative_change_of_errors"] = worst["error"]
    entry["largest_change"] = worst_cell
    return entry


def report_sentences(path: Path) -> list[str]:
    return [NUMBER.sub("#", HASH.sub("<hash>", line)) for line in path.read_text().splitlines()]


def compare_report(before: Path, after: Path) -> list[dict]:
    a, b = report_sentences(before), report_sentences(after)
    if len(a) != len(b):
        return [{"line": None, "before": f"{len(a)} lines", "after": f"{len(b)} lines"}]
    return [
        {"line": i + 1, "before": x, "after": y} for i, (x, y) in enumerate(zip(a, b)) if x != y
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path, help="results/ of the reference run")
    ap.add_argument("after", type=Path, help="results/ of the run to check")
    ap.add_argument("--tolerance", type=float, default=0.02)
    ap.add_argument("--output", type=Path, default=None)
    args = ap.parse_args(argv)
    tables = {}
    for folder in FOLDERS:
        for path in sorted((args.before / folder).glob("*.csv")):
            other = args.after / folder / path.name
            name = f"{folder}/{path.name}"
            tables[name] = (
                compare_table(path, other) if other.exists() else {"problems": ["missing"]}
            )
    report = compare_report(args.before / "REPORT.md", args.after / "REPORT.md")
    failed = [name for name, t in tables.items() if t["problems"]]
    over = [
        name
        for name, t in tables.items()
        if t.get("max_relative_change_of_errors", 0.0) > args.tolerance
    ]
    result = {
        "before": str(args.before),
        "after": str(args.after),
        "tolerance_on_errors": args.tolerance,
        "tables": tables,
        "report_lines_changed": report,
        "passed": not failed and not over and not report,
    }
    for name, t in tables.items():
        if "max_relative_change" in t:
            print(
                f"{name:45s} {'identical' if t['identical'] else 'changed':9s} "
                f"max change {t['max_relative_change']:.2e} "
                f"(errors {t['max_relative_change_of_errors']:.2e})"
            )
        for problem in t["problems"][:5]:
            print(f"  {name}: {problem}")
    for change in report[:20]:
        print(f"REPORT.md line {change['line']}:\n  - {change['before']}\n  + {change['after']}")
    print(
        f"{len(tables)} tables, {len(failed)} with other rows or text, {len(over)} with an "
        f"error moved by more than {args.tolerance:.0%}, {len(report)} report lines changed"
    )
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.output.with_suffix(".tmp")
        tmp.write_text(json.dumps(result, indent=2) + "\n")
        tmp.replace(args.output)
    return 0 if result["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
