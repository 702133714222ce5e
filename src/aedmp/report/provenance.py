"""``results/provenance.json``: the code, configuration, software, data and job times of a run."""

from __future__ import annotations

import hashlib
import json
import math
import platform
import subprocess
import sys
from collections.abc import Iterable, Mapping
from importlib import metadata
from pathlib import Path

#: The distributions whose versions a run records.
PACKAGES = "aedmp torch numpy scipy pandas matplotlib snakemake pyyaml jsonschema pillow".split()
#: What provenance.json keeps of each trial's download status file.
STATUS_KEYS = (
    "status validated_by amc_canonical_sha256 asf_canonical_sha256 frames fetched_from "
    "looked_at reason"
).split()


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
        return subprocess.run(
            ["git", *args], cwd=repo, capture_output=True, text=True, timeout=30
        ).stdout.strip()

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
        out[str(path)] = {
            "s": float(row.get("s", "nan")),
            "max_rss_mb": float(row.get("max_rss", "nan") or "nan"),
        }
    return out


def build_provenance(
    *, repo: Path, config: Mapping, status_files: Iterable[Path], benchmark_files: Iterable[Path]
) -> dict:
    data = {}
    for path in status_files:
        entry = json.loads(Path(path).read_text())
        data[entry["trial"]] = {k: entry.get(k) for k in STATUS_KEYS}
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
