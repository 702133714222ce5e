"""PCA of the PCA-DMP baseline and the error measures of Table I / Fig 5 / Fig 6."""

from __future__ import annotations

import numpy as np
import pytest

from aedmp.experiments import metrics
from aedmp.experiments.metrics import (
    error_summary,
    mean_squared_jerk,
    r_squared_per_joint,
    squared_errors,
)
from aedmp.models import pca as pca_module
from aedmp.models.pca import PCA


def low_rank(n=300, d=12, rank=3, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, rank)) @ rng.normal(size=(rank, d)) * 2.0 + rng.normal(size=d) * 5.0


# ---------------------------------------------------------------------------------- PCA


@pytest.mark.parametrize("rank,k", [(3, 3), (3, 5), (1, 1)])
def test_pca_reconstructs_rank_k_data_exactly(rank, k):
    x = low_rank(rank=rank)
    p = PCA(k).fit(x)
    np.testing.assert_allclose(
        p.inverse_transform(p.transform(x)), x, rtol=0, atol=1e-9 * np.abs(x).max()
    )
    # and not data of higher rank
    y = low_rank(rank=k + 2, seed=1)
    q = PCA(k).fit(y)
    assert np.abs(q.inverse_transform(q.transform(y)) - y).max() > 1e-3


def test_pca_components_orthonormal_and_shapes():
    x = np.random.default_rng(2).normal(size=(200, 10)) @ np.diag(np.arange(1, 11.0))
    p = PCA(5).fit(x)
    assert p.components_.shape == (5, 10) and p.mean_.shape == (10,)
    np.testing.assert_allclose(p.components_ @ p.components_.T, np.eye(5), atol=1e-12)
    np.testing.assert_allclose(p.mean_, x.mean(axis=0), atol=1e-12)
    assert p.transform(x[None]).shape == (1, 200, 5)  # (..., d) → (..., k)
    assert np.all(np.diff(p.explained_variance_) <= 0)


def test_pca_matches_numpy_svd_explained_variance():
    x = np.random.default_rng(3).normal(size=(150, 8)) @ np.random.default_rng(4).normal(
        size=(8, 8)
    )
    p = PCA(4).fit(x)
    xc = x - x.mean(axis=0)
    sv = np.linalg.svd(xc, compute_uv=False)
    np.testing.assert_allclose(p.explained_variance_, sv[:4] ** 2 / (x.shape[0] - 1), rtol=1e-12)
    np.testing.assert_allclose(p.explained_variance_ratio_, sv[:4] ** 2 / (sv**2).sum(), rtol=1e-12)
    # the variance of each score is the explained variance (ddof = 1)
    np.testing.assert_allclose(
        p.transform(x).var(axis=0, ddof=1), p.explained_variance_, rtol=1e-10
    )
    # the components span the top right-singular subspace (projector equality, sign-free)
    vt = np.linalg.svd(xc, full_matrices=False)[2][:4]
    np.testing.assert_allclose(p.components_.T @ p.components_, vt.T @ vt, atol=1e-10)
    full = PCA(8).fit(x)
    assert full.explained_variance_ratio_.sum() == pytest.approx(1.0, abs=1e-12)


def test_pca_sign_convention_stable(monkeypatch):
    x = np.random.default_rng(5).normal(size=(120, 6)) @ np.diag([6, 5, 4, 3, 2, 1.0])
    ref = PCA(4).fit(x).components_
    # largest |loading| of each component is positive
    rows = np.arange(4)
    assert np.all(ref[rows, np.abs(ref).argmax(axis=1)] > 0)
    # a LAPACK that returns opposite-signed singular vectors gives identical components
    real_svd = np.linalg.svd
    flips = np.array([-1, 1, -1, -1, 1, -1.0])

    def flipped_svd(a, *args, **kwargs):
        u, s, vt = real_svd(a, *args, **kwargs)
        return u * flips[: u.shape[1]], s, vt * flips[: vt.shape[0], None]

    monkeypatch.setattr(pca_module.np.linalg, "svd", flipped_svd)
    np.testing.assert_allclose(PCA(4).fit(x).components_, ref, atol=1e-12)
    monkeypatch.undo()
    # row order and negating the data do not change the components either
    np.testing.assert_allclose(PCA(4).fit(x[::-1]).components_, ref, atol=1e-10)
    np.testing.assert_allclose(PCA(4).fit(-x).components_, ref, atol=1e-10)


def test_pca_rejects_bad_input():
    with pytest.raises(ValueError):
        PCA(3).fit(np.zeros((10, 2)))
    with pytest.raises(ValueError):
        PCA(1).fit(np.zeros(10))


# ------------------------------------------------------------------------------ metrics


def test_error_summary_matches_hand_computation():
    rng = np.random.default_rng(6)
    truth = rng.normal(size=(2, 7, 3))
    pred = truth + rng.normal(scale=0.1, size=truth.shape)
    s = error_summary(truth, pred, ["a", "b", "c"])
    e = [
        (truth[i, t, j] - pred[i, t, j]) ** 2 for i in range(2) for t in range(7) for j in range(3)
    ]
    mean = sum(e) / len(e)
    sd = (sum((v - mean) ** 2 for v in e) / len(e)) ** 0.5  # population SD of the squared errors
    assert s["mse"] == pytest.approx(mean, rel=1e-12)
    assert s["sd"] == pytest.approx(sd, rel=1e-12)
    for j, c in enumerate("abc"):
        ej = [(truth[i, t, j] - pred[i, t, j]) ** 2 for i in range(2) for t in range(7)]
        assert s["per_joint_mse"][c] == pytest.approx(sum(ej) / len(ej), rel=1e-12)
    assert s["n_frames"] == 14 and s["n_joints"] == 3
    with pytest.raises(ValueError):
        squared_errors(truth, pred[:, :-1])


def test_r_squared_perfect_and_mean_predictor():
    rng = np.random.default_rng(7)
    truth = rng.normal(size=(3, 40, 4)) + np.arange(4)
    np.testing.assert_allclose(r_squared_per_joint(truth, truth), 1.0)
    mean_pred = np.broadcast_to(truth.reshape(-1, 4).mean(axis=0), truth.shape)
    np.testing.assert_allclose(r_squared_per_joint(truth, mean_pred), 0.0, atol=1e-12)
    # hand formula for a noisy predictor
    pred = truth + rng.normal(scale=0.3, size=truth.shape)
    t, p = truth.reshape(-1, 4), pred.reshape(-1, 4)
    hand = 1 - ((t - p) ** 2).sum(0) / ((t - t.mean(0)) ** 2).sum(0)
    np.testing.assert_allclose(r_squared_per_joint(truth, pred), hand, rtol=1e-12)
    assert np.all(hand > 0.5) and np.all(hand < 1)
    s = error_summary(truth, truth, list("wxyz"))
    assert s["mse"] == 0 and all(v == 1.0 for v in s["per_joint_r2"].values())


def test_mean_squared_jerk():
    dt = 0.01
    t = np.arange(50)[:, None] * dt
    quad = np.hstack([3 * t**2 - t + 1, -0.5 * t**2])
    assert mean_squared_jerk(quad, dt) == pytest.approx(0.0, abs=1e-6)
    cubic = np.hstack([2 * t**3, -(t**3) + t**2])  # jerk 12 and -6 everywhere
    assert mean_squared_jerk(cubic, dt) == pytest.approx((12**2 + 6**2) / 2, rel=1e-6)
    # the same samples read with twice the frame spacing: jerk / 8, squared jerk / 64
    assert metrics.mean_squared_jerk(cubic, 2 * dt) == pytest.approx(
        (12**2 + 6**2) / 2 / 64, rel=1e-6
    )
