"""The reproduction report: ``results/REPORT.md`` and ``results/provenance.json``, generated
from the metrics files (never typed by hand).

Verdicts compare our number with the paper's by their ratio r = ours / paper (errors span
orders of magnitude, so a ratio is the fair yardstick): *reproduced* if 1/2 ≤ r ≤ 2,
*better* if r < 1/2, *worse* if r > 2, *not run* when the data or the experiment is
missing (the reason is given). Orderings the paper claims (e.g. "AE-DMP is more accurate
than DMP") are checked on our means and marked *holds* or *fails*; where the gap is
smaller than the spread over seeds it is marked *within seed spread*.
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from aedmp.experiments import paper

VERDICT_FACTOR = 2.0
PACKAGES = ["aedmp", "torch", "numpy", "scipy", "pandas", "matplotlib", "snakemake", "pyyaml", "jsonschema", "pillow"]


def verdict(ours: float | None, theirs: float | None) -> str:
    """reproduced / better / worse by the ratio ours/paper; not run when ours is missing."""
    if ours is None or theirs is None or (isinstance(ours, float) and math.isnan(ours)):
        return "not run"
    ratio = ours / theirs
    if ratio < 1.0 / VERDICT_FACTOR:
        return "better"
    if ratio > VERDICT_FACTOR:
        return "worse"
    return "reproduced"


def ordering_verdict(better: dict | None, worse: dict | None) -> str:
    """Does the model claimed better have the lower MSE? Uses the seed spread when known."""
    if not better or not worse:
        return "not run"
    gap = worse["mse"] - better["mse"]
    spread = math.hypot(better.get("seed_spread") or 0.0, worse.get("seed_spread") or 0.0)
    if abs(gap) <= spread:
        return "within seed spread"
    return "holds" if gap > 0 else "fails"


def fmt(x: float | None) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2e}"


def _ours(m: dict | None) -> str:
    if not m:
        return "–"
    spread = m.get("seed_spread")
    return f"{fmt(m['mse'])} ± {fmt(m['sd'])}" + (f" (seeds {m.get('seeds')}: ±{fmt(spread)})" if spread else "")


def table1_section(metrics: Mapping[tuple[str, str], dict], availability: Mapping[str, dict], movements: Sequence[str]) -> list[str]:
    lines = ["## Table I: model error per movement (MSE ± SD, rad²)", "",
             "| movement | model | paper | ours | verdict |", "|---|---|---|---|---|"]
    for movement in movements:
        for model in ("aedmp", "noninteg", "dmp", "pca_dmp"):
            p_mse, p_sd = paper.TABLE1[movement][model]
            m = metrics.get((movement, model))
            v = verdict(m["mse"] if m else None, p_mse)
            if not m:
                skipped = availability.get(movement, {}).get("trials_skipped", [])
                v += f" (trials missing from the data source: {', '.join(skipped) or '?'})"
            lines.append(f"| {paper.MOVEMENT_LABELS[movement]} | {paper.MODEL_LABELS[model]} | "
                         f"{fmt(p_mse)} ± {fmt(p_sd)} | {_ours(m)} | {v} |")
    lines.append("")
    lines += ["### Orderings claimed in III-B", "", "| claim | movement | verdict |", "|---|---|---|"]
    claims = [("aedmp", "noninteg", "AE-DMP better than non-integrated"), ("aedmp", "dmp", "AE-DMP better than DMP"),
              ("aedmp", "pca_dmp", "AE-DMP better than PCA-DMP")]
    for better, worse, text in claims:
        for movement in movements:
            lines.append(f"| {text} | {paper.MOVEMENT_LABELS[movement]} | "
                         f"{ordering_verdict(metrics.get((movement, better)), metrics.get((movement, worse)))} |")
    gains = {}
    for movement in movements:
        a, n = metrics.get((movement, "aedmp")), metrics.get((movement, "noninteg"))
        if a and n:
            gains[movement] = n["mse"] / a["mse"]
    if gains:
        lines += ["", "Improvement of AE-DMP over the non-integrated model (MSE ratio non-integrated / AE-DMP; "
                  "the paper claims it is largest for kicking and tai chi): "
                  + ", ".join(f"{paper.MOVEMENT_LABELS[m]} {g:.2f}" for m, g in gains.items()), ""]
    return lines


def claim_row(name: str, paper_value: tuple[float, float], ours: dict | None, note: str = "") -> str:
    v = verdict(ours["mse"] if ours else None, paper_value[0])
    return f"| {name} | {fmt(paper_value[0])} ± {fmt(paper_value[1])} | {_ours(ours)} | {v}{(' — ' + note) if note else ''} |"


def data_section(availability: Mapping) -> list[str]:
    lines = ["## Data used", "", "| dataset | trials used | trials skipped (not in the data source) |", "|---|---|---|"]
    for name, entry in availability["datasets"].items():
        lines.append(f"| {name} | {' '.join(entry['trials_used']) or '–'} | {' '.join(entry['trials_skipped']) or '–'} |")
    return lines + [""]


def versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_state(repo: Path) -> dict:
    def run(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=repo, capture_output=True, text=True, timeout=30).stdout.strip()

    try:
        commit = run("rev-parse", "HEAD")
        dirty = bool(run("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit or None, "dirty": dirty if commit else None}


def config_hash(config: Mapping) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()


def read_benchmarks(paths: Iterable[Path]) -> dict[str, dict]:
    """Snakemake ``benchmark:`` TSVs → {job: {s, max_rss_mb}}."""
    out = {}
    for path in sorted(paths):
        lines = path.read_text().splitlines()
        if len(lines) < 2:
            continue
        head, values = lines[0].split("\t"), lines[1].split("\t")
        row = dict(zip(head, values))
        out[str(path)] = {"s": float(row.get("s", "nan")), "max_rss_mb": float(row.get("max_rss", "nan") or "nan")}
    return out


def build_provenance(*, repo: Path, config: Mapping, status_files: Iterable[Path], benchmark_files: Iterable[Path]) -> dict:
    data = {}
    for path in status_files:
        entry = json.loads(Path(path).read_text())
        data[entry["trial"]] = {k: entry.get(k) for k in ("status", "amc_canonical_sha256", "asf_canonical_sha256",
                                                           "frames", "fetched_from", "looked_at", "reason")}
    bench = read_benchmarks(Path(p) for p in benchmark_files)
    return {
        "git": git_state(repo),
        "config": config,
        "config_sha256": config_hash(config),
        "seeds": config.get("training", {}).get("seeds"),
        "versions": versions(),
        "data": data,
        "benchmarks": bench,
        "benchmark_total_s": sum(b["s"] for b in bench.values() if not math.isnan(b["s"])),
    }


def provenance_section(prov: Mapping) -> list[str]:
    v = prov["versions"]
    git = prov["git"]
    return [
        "## Provenance", "",
        f"- git commit `{git.get('commit')}`" + (" (working tree had uncommitted changes)" if git.get("dirty") else ""),
        f"- config sha256 `{prov['config_sha256'][:16]}…`, seeds {prov['seeds']}",
        "- software: " + ", ".join(f"{k} {val}" for k, val in v.items()),
        f"- summed job time (Snakemake benchmarks): {prov['benchmark_total_s']:.0f} s over {len(prov['benchmarks'])} jobs",
        "",
    ]
