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
