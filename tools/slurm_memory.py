"""Peak memory of every rule, from Snakemake's ``benchmark:`` files, for the SLURM profile.

Every rule that runs a step writes ``results/benchmarks/<...>.tsv`` (its ``benchmark:``
directive; Snakemake records ``max_rss``, the job's peak resident set in MB, and ``s``, its
wall time in seconds). This tool maps each benchmark file back to its rule through the
rule files' ``benchmark:`` patterns and writes, per rule, the largest ``max_rss`` and ``s``
over its jobs::

    python tools/slurm_memory.py --benchmarks RUN/results/benchmarks \\
        --label "default config, commit abc1234, 2026-12-21" \\
        [--fallback OTHER/results/benchmarks --fallback-label "ci config, ..."]... \\
        -o workflow/profiles/slurm/measured_memory.tsv

A rule without benchmarks in ``--benchmarks`` (a rule whose ``benchmark:`` directive came
after that run, or a stage the run did not reach) is taken from a ``--fallback``; a rule
several runs measured gets the largest peak (column ``run`` names the run it came from).
``tests/test_slurm_profile.py`` checks that every rule has a row and that the profile gives each rule at least
:data:`MARGIN` times its recorded ``max_rss`` (``mem_mb``: its ``set-resources`` entry, else
``default-resources``). The tool prints the smallest ``default-resources`` ``mem_mb`` that
does so for every rule. Standard library only.
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RULE_FILES = sorted((REPO / "workflow/rules").glob("*.smk"))
BENCHMARK_ROOT = "results/benchmarks/"
#: Memory the profile gives a rule, as a multiple of its measured peak: the measured runs
#: are one configuration on one machine (other data, library builds, devices move it).
MARGIN = 1.5
ROUND_MB = 100  # recommended mem_mb values are rounded up to this

_RULE_START = re.compile(
    r"^(?:(?:rule|checkpoint) (?P<name>\w+):|use rule \w+ as (?P<alias>\w+) with:)", re.M
)
_BENCHMARK = re.compile(r"^    benchmark:\n        f?\"([^\"]+)\"", re.M)
_ACTION = re.compile(r"^    (?:script|shell|run|wrapper|notebook):", re.M)


def rule_blocks(paths: list[Path] = RULE_FILES) -> dict[str, str]:
    """``{rule: its text}`` of every rule, checkpoint and ``use rule ... as NAME`` in ``paths``."""
    blocks = {}
    for path in paths:
        text = path.read_text(encoding="utf-8")
        starts = list(_RULE_START.finditer(text))
        for start, end in zip(starts, [*starts[1:], None]):
            name = start.group("name") or start.group("alias")
            block = text[start.start() : end.start() if end else len(text)]
            blocks[name] = block.split("\n\n\n")[0]  # up to the next top-level statement
    return blocks


def job_rules(paths: list[Path] = RULE_FILES) -> list[str]:
    """The rules that run a job (an action, or a ``use rule`` of one), sorted."""
    blocks = rule_blocks(paths)
    return sorted(
        name for name, block in blocks.items() if _ACTION.search(block) or block.startswith("use")
    )


def benchmark_patterns(paths: list[Path] = RULE_FILES) -> dict[str, str]:
    """``{rule: benchmark path below results/benchmarks/}`` (wildcards as ``{name}``)."""
    patterns = {}
    for name, block in rule_blocks(paths).items():
        found = _BENCHMARK.search(block)
        if found:
            pattern = found.group(1).replace("{{", "{").replace("}}", "}")
            if not pattern.startswith(BENCHMARK_ROOT):
                raise ValueError(f"rule {name}: benchmark {pattern!r} not under {BENCHMARK_ROOT}")
            patterns[name] = pattern.removeprefix(BENCHMARK_ROOT)
    return patterns


def _regex(pattern: str) -> re.Pattern:
    parts = re.split(r"\{\w+\}", pattern)
    return re.compile("[^/]+".join(re.escape(p) for p in parts))


def rule_of(relpath: str, patterns: dict[str, str]) -> str:
    """The rule whose benchmark pattern matches ``relpath`` (below results/benchmarks/).

    Where several match (``training/{variant}_{trainset}.tsv`` also matches
    ``training/ae_walking.tsv``), the pattern with the most literal text wins: Snakemake's
    wildcard constraints keep the general one from that file.
    """
    matches = [
        (len(re.sub(r"\{\w+\}", "", pattern)), rule)
        for rule, pattern in patterns.items()
        if _regex(pattern).fullmatch(relpath)
    ]
    if not matches:
        raise ValueError(f"{relpath}: no rule's benchmark pattern matches it")
    matches.sort(reverse=True)
    if len(matches) > 1 and matches[0][0] == matches[1][0]:
        raise ValueError(f"{relpath}: matches {matches[0][1]} and {matches[1][1]} equally")
    return matches[0][1]


def measure(root: Path, patterns: dict[str, str]) -> dict[str, dict[str, float]]:
    """``{rule: {"jobs", "max_rss_mb", "max_s"}}`` over the benchmark files under ``root``."""
    measured: dict[str, dict[str, float]] = {}
    for path in sorted(root.rglob("*.tsv")):
        with path.open(newline="") as handle:
            rows = list(csv.DictReader(handle, delimiter="\t"))
        if not rows:
            raise ValueError(f"{path}: no benchmark row")
        rule = rule_of(path.relative_to(root).as_posix(), patterns)
        entry = measured.setdefault(rule, {"jobs": 0, "max_rss_mb": 0.0, "max_s": 0.0})
        entry["jobs"] += 1
        for row in rows:
            # "NA" where the job ended before psutil's first sample (a sub-second job)
            rss = float(row["max_rss"]) if row["max_rss"] != "NA" else 0.0
            entry["max_rss_mb"] = max(entry["max_rss_mb"], rss)
            entry["max_s"] = max(entry["max_s"], float(row["s"]))
    return measured


def read_table(path: Path) -> dict[str, dict[str, str]]:
    """The written table: ``{rule: {"jobs", "max_rss_mb", "max_s", "run"}}``."""
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    return {row["rule"]: row for row in csv.DictReader(lines, delimiter="\t")}


def required_mem_mb(max_rss_mb: float) -> int:
    """What the profile must give a rule: MARGIN x its peak, rounded up to ROUND_MB."""
    return math.ceil(MARGIN * max_rss_mb / ROUND_MB) * ROUND_MB


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--benchmarks", type=Path, required=True, help="a run's results/benchmarks")
    parser.add_argument("--label", required=True, help="what that run was (config, commit, date)")
    parser.add_argument(
        "--fallback", type=Path, action="append", default=[], help="more runs' benchmarks"
    )
    parser.add_argument("--fallback-label", action="append", default=[], help="one per --fallback")
    parser.add_argument("-o", "--output", type=Path, required=True)
    args = parser.parse_args(argv)

    patterns = benchmark_patterns()
    rules = job_rules()
    unbenchmarked = sorted(set(rules) - set(patterns))
    if unbenchmarked:
        print(f"rules without a benchmark: directive: {unbenchmarked}", file=sys.stderr)
        return 1
    if len(args.fallback_label) != len(args.fallback):
        parser.error("give one --fallback-label per --fallback")
    sources = [(args.label, measure(args.benchmarks, patterns))]
    for root, label in zip(args.fallback, args.fallback_label):
        sources.append((label, measure(root, patterns)))
    lines = [
        "# Peak memory (Snakemake benchmark max_rss, MB) and wall time (s) of every rule, the",
        "# largest over its jobs; written by tools/slurm_memory.py, read by",
        "# tests/test_slurm_profile.py. Runs (column run):",
        *(f"#   {n}: {label}" for n, (label, _) in enumerate(sources, 1)),
        "rule\tjobs\tmax_rss_mb\tmax_s\trun",
    ]
    missing = []
    for rule in rules:
        found = [(n, m[rule]) for n, (_, m) in enumerate(sources, 1) if rule in m]
        if not found:
            missing.append(rule)
            continue
        n, entry = max(found, key=lambda item: item[1]["max_rss_mb"])
        lines.append(
            f"{rule}\t{entry['jobs']}\t{entry['max_rss_mb']:.2f}\t{entry['max_s']:.2f}\t{n}"
        )
    if missing:
        print(f"no benchmarks in any run for: {missing}", file=sys.stderr)
        return 1
    args.output.write_text("\n".join(lines) + "\n")
    table = read_table(args.output)
    peak = max(float(row["max_rss_mb"]) for row in table.values())
    print(
        f"{args.output}: {len(table)} rules; largest max_rss {peak:.0f} MB: a default mem_mb of "
        f"{required_mem_mb(peak)} covers every rule with a {MARGIN}x margin"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
