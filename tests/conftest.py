"""Shared fixtures: the real CMU mirror beside the repository (``../shared/cmu-mocap``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _mirror() -> Path:
    env = os.environ.get("AEDMP_DATA_MIRROR")
    if env and not env.startswith(("http://", "https://")):
        return Path(env).resolve()
    return (REPO / ".." / "shared" / "cmu-mocap").resolve()


MIRROR = _mirror()


@pytest.fixture(scope="session")
def mirror() -> Path:
    """Folder with CMU's layout ``subjects/NN/NN.asf`` and ``subjects/NN/NN_TT.amc``."""
    if not (MIRROR / "subjects").is_dir():
        pytest.fail(f"CMU mirror not found at {MIRROR}; set AEDMP_DATA_MIRROR")
    return MIRROR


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
    return build_dataset("walking", trials, SegmentationSettings(), variance_threshold=1e-10)


@pytest.fixture(scope="session")
def ci_runs(tmp_path_factory, mirror):
    """Two independent full runs of the whole DAG with the ``ci`` profile, in two copies of
    the workflow; returns their work directories (shared by the end-to-end tests)."""
    from workflow_support import copy_workflow, run_snakemake

    dirs = []
    for name in ("run_a", "run_b"):
        wd = copy_workflow(tmp_path_factory.mktemp(name) / "wf")
        run_snakemake(wd, "--workflow-profile", "profiles/ci", mirror=mirror, timeout=1800)
        dirs.append(wd)
    return dirs
