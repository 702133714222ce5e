"""The workflow's model files are the API's: a model the ci-profile run trained works with
`aedmp info`, `aedmp impute` and `aedmp.load_model` (the other direction, a model of
`aedmp fit` in `sample` and `export-amc`, is in test_own_data.py)."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

import aedmp
from aedmp.cli import main
from aedmp.data.amc import parse_amc
from aedmp.data.asf import parse_asf

pytestmark = pytest.mark.e2e


def _run(args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in args])
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def workflow_model(ci_local_run):
    """The ci run's AE-DMP of the walking training set (seed 0)."""
    models = sorted((ci_local_run.workdir / "results" / "models").glob("*/aedmp_seed0.pt"))
    walking = [m for m in models if m.parent.name.startswith("walking")]
    assert walking, models
    return walking[0]


def test_a_workflow_model_describes_itself(workflow_model) -> None:
    status, out, err = _run(["info", workflow_model, "--json"])
    assert status == 0, err
    info = json.loads(out)
    assert info["kind"] == "aedmp" and info["has_denoising_autoencoder"]
    assert info["skeleton"]["file"] == "35.asf" and len(info["channels"]) == 50
    assert set(info["training"]) == {"pretrain", "finetune"}
    assert info["network"]["n_demos"] == info["n_sequences"]
    status, out, err = _run(["info", workflow_model])
    assert status == 0, err
    assert "aedmp: tied tanh 50-" in out and "skeleton: " in out and "from 35.asf" in out


def test_a_workflow_model_imputes_a_recording(workflow_model, mirror, tmp_path) -> None:
    skeleton = parse_asf(mirror / "subjects" / "35" / "35.asf")
    recording = mirror / "subjects" / "35" / "35_05.amc"
    truth = parse_amc(recording, skeleton)
    out = tmp_path / "imputed.amc"
    status, _, err = _run(
        ["impute", recording, "--model", workflow_model, "--missing", "rfemur,rtibia", "-o", out]
    )
    assert status == 0, err
    filled = parse_amc(out, skeleton)
    leg = [i for i, c in enumerate(truth.channels) if c.split(".")[0] in ("rfemur", "rtibia")]
    others = np.setdiff1d(np.arange(len(truth.channels)), leg)
    assert np.array_equal(filled.frames[:, others], truth.frames[:, others])
    assert np.isfinite(filled.frames[:, leg]).all()
    assert not np.allclose(filled.frames[:, leg], truth.frames[:, leg])
    model = aedmp.load_model(workflow_model)
    assert model.channels_ == tuple(
        json.loads(_run(["info", workflow_model, "--json"])[1])["channels"]
    )
    np.testing.assert_array_equal(
        model.impute(truth, missing=["rfemur", "rtibia"]).frames, filled.frames
    )
