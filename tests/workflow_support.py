"""Helpers for tests that run the Snakemake workflow on a copy of it (real data, mirror)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def copy_workflow(dest: Path) -> Path:
    """Copy what the workflow needs (Snakefile, workflow/, config/, profiles link, and the
    package source, which :func:`run_snakemake` puts first on PYTHONPATH) to dest, so a test
    can change any of it without touching the repository."""
    dest.mkdir(parents=True, exist_ok=True)
    # Byte code too (`make test` compiles src/): copy2 keeps the sources' mtimes, which the
    # .pyc files are checked against, so a module a test edits is recompiled.
    shutil.copytree(REPO / "src", dest / "src", ignore=shutil.ignore_patterns("*.egg-info"))
    shutil.copy2(REPO / "Snakefile", dest / "Snakefile")
    shutil.copytree(REPO / "workflow", dest / "workflow", symlinks=True)
    shutil.copytree(REPO / "config", dest / "config")
    (dest / "profiles").symlink_to("workflow/profiles")
    return dest


def run_snakemake(
    workdir: Path,
    *args: str,
    mirror: Path,
    timeout: float = 900,
    check: bool = True,
    extra_env: dict | None = None,
) -> subprocess.CompletedProcess:
    """Run ``python -m snakemake ARGS`` in workdir with the data mirror set."""
    env = dict(os.environ)
    env["AEDMP_DATA_MIRROR"] = str(mirror)
    env["AEDMP_SKIP_UNAVAILABLE"] = "1"
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    # The copy's own package source, ahead of the editable install of the repository.
    env["PYTHONPATH"] = str(workdir / "src") + (
        os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else ""
    )
    env.update(extra_env or {})
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", *args],
        cwd=workdir,
        env=env,
        text=True,
        capture_output=True,
        timeout=timeout,
    )
    if check and proc.returncode != 0:
        raise AssertionError(
            f"snakemake {' '.join(args)} failed ({proc.returncode}):\n{proc.stdout[-6000:]}\n{proc.stderr[-6000:]}"
        )
    return proc
