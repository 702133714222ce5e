"""Check what `make reproduce` left in a clone: the report, the HTML, every figure and table.

    python .ci/check_reproduction.py CLONE [snakemake arguments of the run ...]

Run by .ci/run after its newcomer step, with the clone's own Python (its .venv has only the
[workflow] extras: nothing here may need more than the standard library and snakemake).
Fails (exit 1, one line per problem) unless:

- Snakemake, asked again with the run's arguments, has nothing left to do (so every target
  of the `all` rule exists and is up to date);
- results/REPORT.md and results/report.html exist and are not empty;
- Figs 3-11 (PNG and PDF) and Tables I-II (CSV, Markdown, LaTeX) exist and are not empty;
- the HTML report names every figure and animation of results/figures/.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REQUIRED = [
    "results/REPORT.md",
    "results/report.html",
    *(f"results/figures/fig{n}.{ext}" for n in range(3, 12) for ext in ("png", "pdf")),
    *(f"results/tables/table{n}.{ext}" for n in ("1", "2") for ext in ("csv", "md", "tex")),
]


def problems_in(clone: Path, snakemake_args: list[str]) -> list[str]:
    problems = [
        f"{name}: missing or empty"
        for name in REQUIRED
        if not (clone / name).is_file() or (clone / name).stat().st_size == 0
    ]
    dry = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", *snakemake_args],
        cwd=clone,
        capture_output=True,
        text=True,
    )
    if dry.returncode != 0 or "Nothing to be done" not in dry.stdout + dry.stderr:
        tail = " | ".join((dry.stdout + dry.stderr).strip().splitlines()[-8:])
        problems.append(f"snakemake -n still has jobs to run after make reproduce: {tail}")
    html = clone / "results/report.html"
    if html.is_file():
        text = html.read_text(errors="replace")
        shown = sorted((clone / "results/figures").glob("*.png")) + sorted(
            (clone / "results/figures").glob("*.gif")
        )
        if not shown:
            problems.append("results/figures: no PNG or GIF")
        problems += [
            f"results/report.html does not name {p.name}" for p in shown if p.name not in text
        ]
    return problems


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    clone, snakemake_args = Path(argv[0]), argv[1:]
    problems = problems_in(clone, snakemake_args)
    for problem in problems:
        print(f"check_reproduction: {problem}", file=sys.stderr)
    if not problems:
        print(
            f"check_reproduction: {clone}: report, HTML, {len(REQUIRED) - 2} figure and table files"
        )
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
