"""Shared fixtures: real CMU files, and the local ci run that several test files compare with.

Where the CMU files come from, first match wins:

1. ``AEDMP_DATA_MIRROR``: a folder with CMU's layout;
2. ``AEDMP_DATA_MIRROR``, an http(s) URL: the trials the tests use, fetched once from it;
3. ``../shared/cmu-mocap`` beside the repository (the reference mirror);
4. otherwise (a fresh clone) those trials fetched once from the config's ``data.source``
   (CMU's site); fetched trials go into ``resources/cmu``, the workflow's download cache
   (:mod:`data_support`). Offline, the session stops with one line saying what to set.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from data_support import TestDataUnavailable, fetch_test_data
from workflow_support import copy_workflow, run_snakemake

REPO = Path(__file__).resolve().parents[1]
BESIDE = (REPO / ".." / "shared" / "cmu-mocap").resolve()
CACHE = REPO / "resources" / "cmu"  # the workflow's download cache (download.smk)


def pytest_collection_modifyitems(config, items):
    """Mark the tests that need the reference mirror's own records (``reference_mirror``), so
    that a session on fetched data can run them apart against the mirror folder (.ci/run)."""
    for item in items:
        if "reference_mirror" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.reference_mirror)


@pytest.fixture(scope="session")
def mirror() -> Path:
    """Folder with CMU's layout ``subjects/NN/NN.asf`` and ``subjects/NN/NN_TT.amc``."""
    env = os.environ.get("AEDMP_DATA_MIRROR", "").strip()
    if env and not env.startswith(("http://", "https://")):
        folder = Path(env).resolve()
        if not (folder / "subjects").is_dir():
            pytest.exit(f"AEDMP_DATA_MIRROR={env}: no subjects/ folder there", returncode=4)
        return folder
    # A URL the user set wins over the mirror beside the repository, so that a session can
    # run as a fresh clone does (.ci/run serves the mirror over loopback HTTP).
    if not env and (BESIDE / "subjects").is_dir():
        return BESIDE
    source = env or yaml.safe_load((REPO / "config" / "config.yaml").read_text())["data"]["source"]
    try:
        return fetch_test_data(CACHE, source, REPO / "config" / "manifest.tsv")
    except TestDataUnavailable as exc:
        pytest.exit(str(exc), returncode=4)


@pytest.fixture(scope="session")
def reference_mirror(mirror) -> Path:
    """The reference mirror itself, with its records INDEX.txt (CMU's trial descriptions)
    and SOURCES.tsv (where each file came from); a fetched cache has neither."""
    if not ((mirror / "INDEX.txt").is_file() and (mirror / "SOURCES.tsv").is_file()):
        pytest.skip(
            f"{mirror} has no INDEX.txt/SOURCES.tsv (files fetched from CMU's site): "
            "set AEDMP_DATA_MIRROR to the reference mirror to run this test"
        )
    return mirror


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def walking_dataset(mirror):
    """Subject 35's walking trials in the mirror, preprocessed with the default settings
    (built here from the raw files, so tests need no earlier workflow run)."""
    from aedmp.data.preprocess import SegmentationSettings, build_dataset

    folder = mirror / "subjects" / "35"
    trials = [
        (p.stem, folder / "35.asf", p)
        for p in sorted(folder.glob("35_*.amc"))
        if int(p.stem[3:]) <= 16
    ]
    return build_dataset(
        "walking", trials, SegmentationSettings(window_frames=140), variance_threshold=1e-10
    )


@dataclass(frozen=True)
class LocalRun:
    workdir: Path  # the workflow copy it ran in
    wall_s: float  # its wall time
    output: Path  # Snakemake's stdout and stderr


@pytest.fixture(scope="session")
def ci_local_run(tmp_path_factory, mirror) -> LocalRun:
    """One full local run of the ci profile (tiny training, real data), made once per session
    for the tests that compare with it (test_execution.py, test_slurm.py)."""
    wd = copy_workflow(tmp_path_factory.mktemp("run_a") / "wf")
    start = time.monotonic()
    proc = run_snakemake(wd, "--workflow-profile", "profiles/ci", mirror=mirror, timeout=1800)
    wall = time.monotonic() - start
    output = wd.parent / "snakemake.out"
    output.write_text(proc.stdout + proc.stderr)
    return LocalRun(wd, wall, output)


@pytest.fixture(scope="session")
def ci_runs(ci_local_run, tmp_path_factory) -> list[Path]:
    """Two work directories of the finished ci-profile run: :func:`ci_local_run`'s, kept as it
    is, and a copy of it (times and Snakemake's records kept, so it is finished too) for the
    tests that change the config or the code and dry-run."""
    wd = tmp_path_factory.mktemp("run_b") / "wf"
    shutil.copytree(ci_local_run.workdir, wd, symlinks=True)
    return [ci_local_run.workdir, wd]


@pytest.fixture(scope="session")
def ci_table1_rerun(tmp_path_factory, mirror) -> Path:
    """An independent second run of the ci profile, to Table I (its downloads, datasets,
    every model and baseline of it): the run that shows a seed gives the same numbers."""
    wd = copy_workflow(tmp_path_factory.mktemp("run_c") / "wf")
    run_snakemake(
        wd,
        "--workflow-profile",
        "profiles/ci",
        "results/tables/table1.csv",
        mirror=mirror,
        timeout=1800,
    )
    return wd
