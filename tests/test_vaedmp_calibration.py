"""The calibrated VAE-DMP predictive (aedmp.experiments.vaedmp_calibration, issue 26)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from aedmp.experiments import vaedmp_calibration as vc
from aedmp.models.dmp_layer import LatentDMPLayer

T, D, N_OBS = 40, 3, 10


class IdentityVAE:
    """Encoder and decoder the identity on d = k = 3 channels, a negligible posterior σ."""

    latent_dim = D

    def encode(self, x):
        return x, torch.full_like(x, math.log(1e-12))

    def decode(self, y):
        return y


class SyntheticVAEDMP:
    """The interface of :class:`aedmp.models.vaedmp.VAEDMP` that the predictive reads,
    with DMP pre-training's least-squares weights of the training demonstrations."""

    def __init__(self, train_x: np.ndarray):
        self.vae = IdentityVAE()
        self.dmp = LatentDMPLayer(T)
        x = torch.as_tensor(train_x)
        self.forcing_weights = self.dmp.fit_weights(x)

    def eval(self):
        return self

    def reconstruct(self, x, index):
        w = self.forcing_weights[index]
        roll = self.dmp.rollout(w, x[:, 0], x[:, -1], self.dmp.initial_velocity(x))
        return {"latent": x, "latent_rollout": roll, "reconstruction": roll}


def noisy_movements(n: int, noise_sd: float, rng: np.random.Generator) -> np.ndarray:
    """n copies of one smooth movement (T, D) plus N(0, noise_sd²) per cell."""
    t = np.linspace(0.0, 1.0, T)[:, None]
    clean = 0.5 * np.sin(2 * np.pi * t + np.arange(D)) + t
    return clean[None] + noise_sd * rng.standard_normal((n, T, D))


def band_coverage(sources, noise_sd=0.05, level=0.9) -> float:
    rng = np.random.default_rng(3)
    train = noisy_movements(12, noise_sd, rng)
    tests = noisy_movements(30, noise_sd, rng)
    model = SyntheticVAEDMP(train)
    summ = vc.model_summaries(model, train)
    covered = []
    for x in tests:
        draws = vc.vaedmp_predictive(
            model, train, x[:N_OBS], n_draws=400, rng=rng, sources=sources, summaries=summ
        )
        m, s = draws[:, N_OBS:].mean(0), draws[:, N_OBS:].std(0)
        covered.append(vc.score(x[N_OBS:], m, s, vc.uncalibrated([level]))["coverage"][str(level)])
    return float(np.mean(covered))


def test_the_observation_term_makes_a_known_noise_band_nominal():
    without = band_coverage(("parameters", "mixture", "latent"))
    with_obs = band_coverage(vc.SOURCES)
    assert without < 0.7, without  # parameter uncertainty alone: far too narrow
    assert 0.85 <= with_obs <= 0.96, with_obs


def test_conformal_band_covers_at_least_nominal_on_exchangeable_data():
    rng = np.random.default_rng(0)
    coverage = []
    for _ in range(300):
        # heavy-tailed errors and a predicted SD off by a factor 3: the Gaussian band is wrong
        y = rng.standard_t(3, size=1099) * 3.0
        m, s = np.zeros_like(y), np.ones_like(y)
        cal = vc.conformal_calibration(y[:99], m[:99], s[:99], [0.8, 0.9])
        cov = vc.score(y[99:], m[99:], s[99:], cal)["coverage"]
        coverage.append([cov["0.8"], cov["0.9"]])
    mean = np.mean(coverage, axis=0)
    assert mean[0] >= 0.8 - 0.005 and mean[1] >= 0.9 - 0.005, mean
    assert mean[1] <= 0.93  # and not vacuous
    naive = vc.score(y[99:], m[99:], s[99:], vc.uncalibrated([0.9]))["coverage"]["0.9"]
    assert naive < 0.6


def test_conformal_quantile_rank():
    scores = np.arange(1.0, 10.0)  # n = 9
    assert vc.conformal_quantile(scores, 0.5) == 5.0  # ceil(10 * 0.5) = 5th smallest
    assert vc.conformal_quantile(scores, 0.9) == 9.0
    assert vc.conformal_quantile(scores, 0.95) == math.inf


def test_gaussian_crps_closed_form():
    # CRPS(N(0, 1), 0) = 2 φ(0) − 1/√π = (√2 − 1)/√π
    assert vc.gaussian_crps(np.array(0.0), 0.0, 1.0) == pytest.approx(
        (math.sqrt(2) - 1) / math.sqrt(math.pi), rel=1e-12
    )
    # against the sample form E|X − y| − ½ E|X − X'|
    rng = np.random.default_rng(1)
    x = 0.3 + 2.0 * rng.standard_normal(400_000)
    sample = np.abs(x - 1.1).mean() - 0.5 * np.abs(x[::2] - x[1::2]).mean()
    assert vc.gaussian_crps(np.array(1.1), 0.3, 2.0) == pytest.approx(sample, rel=5e-3)
    assert vc.gaussian_log_density(np.array(1.0), 0.0, 2.0) == pytest.approx(
        -0.125 - math.log(2.0) - 0.5 * math.log(2 * math.pi)
    )


def test_condition_mixture_matches_gaussian_conditioning():
    rng = np.random.default_rng(2)
    p, r, m = 6, 3, 8
    centres = rng.standard_normal((2, p))
    factor = rng.standard_normal((p, r))
    design = rng.standard_normal((m, p))
    noise = rng.uniform(0.5, 2.0, m)
    y = rng.standard_normal(m)
    h = 0.7
    post = vc.condition_mixture(centres, factor, h, design, y[None] - centres @ design.T, noise)
    g = h * design @ factor
    for i in range(2):
        resid = y - design @ centres[i]
        cov_y = g @ g.T + np.diag(noise)
        mean_u = g.T @ np.linalg.solve(cov_y, resid)  # E[u | y]
        np.testing.assert_allclose(post["means"][i], mean_u, rtol=1e-9, atol=1e-12)
    cov_u = np.eye(r) - g.T @ np.linalg.solve(g @ g.T + np.diag(noise), g)
    np.testing.assert_allclose(post["chol"] @ post["chol"].T, cov_u, rtol=1e-9, atol=1e-12)
    logml = [
        -0.5 * (y - design @ c) @ np.linalg.solve(g @ g.T + np.diag(noise), y - design @ c)
        for c in centres
    ]
    expected = np.array(logml) - np.logaddexp.reduce(logml)
    np.testing.assert_allclose(post["log_weights"], expected, rtol=1e-9, atol=1e-12)


def test_unknown_source_and_standard_forcing_are_refused():
    rng = np.random.default_rng(0)
    train = noisy_movements(4, 0.05, rng)
    model = SyntheticVAEDMP(train)
    with pytest.raises(ValueError, match="not available"):
        vc.vaedmp_predictive(model, train, train[0, :N_OBS], n_draws=2, rng=rng, sources=("x",))
    from aedmp.dmp import DMPSettings

    model.dmp = LatentDMPLayer(T, DMPSettings(forcing="standard"))
    with pytest.raises(ValueError, match="paper's forcing"):
        vc.model_summaries(model, train)


# ------------------------------------------------------- the rules' steps, tiny folds


@pytest.fixture(scope="module")
def calibration_stage(walking_dataset, tmp_path_factory):
    """The vaedmp_calibration and vaedmp_calibration_summary steps on three leave-one-out
    folds of walking, their AE-DMPs and VAE-DMPs trained by the batched fold steps (tiny
    epochs, two seeds)."""
    from aedmp.data.preprocess import save_dataset
    from aedmp.settings import DMPSettings
    from aedmp.steps import vaedmp as vsteps
    from test_generalisation import _step_job, derive_tiny_folds, train_tiny_fold_bundles

    data = tmp_path_factory.mktemp("data")
    save_dataset(walking_dataset, data / "walking.npz", data / "walking.json")
    trials, folds = derive_tiny_folds(data, walking_dataset)
    out = tmp_path_factory.mktemp("calibration")
    seeds, dmp = [0, 1], DMPSettings().as_dict()
    train_tiny_fold_bundles(folds, out, seeds)
    calibration = {"levels": [0.5, 0.9], "n_draws": 20, "seed": 0}
    study = out / "vaedmp_calibration_walking.json"
    params = {"seeds": seeds, "dmp": dmp, "n_observed": 10, "calibration": calibration}
    inputs = {
        "aedmp_bundle": str(out / "aedmp_folds.pt"),
        "vaedmp_bundle": str(out / "vaedmp_folds.pt"),
        "data": str(data / "walking.npz"),
        "folds": folds,
    }
    vsteps.vaedmp_calibration(_step_job(inputs, [str(study)], params))
    outputs = {
        "table": str(out / "vaedmp_calibration.csv"),
        "figure": str(out / "vaedmp_calibration.png"),
        "figure_pdf": str(out / "vaedmp_calibration.pdf"),
        "metrics": str(out / "vaedmp_calibration.json"),
    }
    verdict = {"verdict_alpha": 0.05, "bootstrap_samples": 200, "bootstrap_seed": 0}
    vsteps.vaedmp_calibration_summary(
        _step_job(
            {"studies": [str(study)]},
            outputs,
            {"n_observed": 10, "calibration": calibration, "verdict": verdict},
        )
    )
    rerun = out / "again.json"
    vsteps.vaedmp_calibration(_step_job(inputs, [str(rerun)], params))
    return {
        "trials": trials,
        "study": json.loads(study.read_text()),
        "rerun": json.loads(rerun.read_text()),
        "summary": json.loads(Path(outputs["metrics"]).read_text()),
        "outputs": outputs,
    }


def test_calibration_step_scores_every_fold_seed_and_method(calibration_stage):
    study = calibration_stage["study"]
    assert set(study["per_fold"]) == set(calibration_stage["trials"])
    for fold in study["per_fold"].values():
        assert set(fold) == set(vc.METHODS)
        for method, rows in fold.items():
            assert len(rows) == (1 if method == "joint_dmp" else 2)
            for r in rows:
                assert set(r["coverage"]) == {"0.5", "0.9"}
                assert 0 <= r["coverage"]["0.5"] <= r["coverage"]["0.9"] <= 1
                assert r["width_rad"]["0.5"] < r["width_rad"]["0.9"]
                assert r["crps_rad"] > 0 and np.isfinite(r["log_density"])
    # seeded: the same numbers again
    assert study["per_fold"] == calibration_stage["rerun"]["per_fold"]


def test_calibration_summary_writes_table_figure_and_verdicts(calibration_stage):
    import csv

    s = calibration_stage["summary"]["movements"]["walking"]
    assert {r["method"] for r in s["rows"]} == set(vc.METHODS)
    assert all(r["n_folds"] == 3 for r in s["rows"])
    for baseline in vc.BASELINES:
        v = s["crps_verdicts"][baseline]
        assert v["n_folds"] == 3 and v["verdict"] == "inconclusive"  # 3 folds never decide
    rows = list(csv.DictReader(open(calibration_stage["outputs"]["table"])))
    assert len(rows) == len(vc.METHODS) and {"coverage_0.9", "crps_rad"} <= set(rows[0])
    assert Path(calibration_stage["outputs"]["figure"]).stat().st_size > 10_000
    # the diagram plots each method's observed coverage against the nominal levels
    from aedmp.figures.vaedmp_calibration import reliability_figure

    summary = calibration_stage["summary"]
    (ax,) = reliability_figure(summary).axes
    levels = [float(a) for a in summary["levels"]]
    plotted = {line.get_label(): line for line in ax.get_lines()}
    np.testing.assert_array_equal(plotted["nominal"].get_ydata(), [0, 1])
    for row in s["rows"]:
        line = plotted[row["label"]]
        np.testing.assert_array_equal(line.get_xdata(), levels)
        np.testing.assert_array_equal(line.get_ydata(), [row[f"coverage_{a}"] for a in levels])
    assert len(plotted) == len(s["rows"]) + 1
    from aedmp.report import section

    text = "\n".join(section("vaedmp_calibration", calibration_stage["summary"]))
    assert "## VAE-DMP's calibrated missing-section band" in text
    assert "/3 folds × 2 seeds" in text  # n stated: folds lower of n, seeds
    assert "walking: the conformal 90 % band covers" in text


def test_samples_with_nothing_observed_spread_as_their_sources_add_up():
    rng = np.random.default_rng(4)
    train = noisy_movements(12, 0.05, rng)
    drawn = vc.source_samples(SyntheticVAEDMP(train), train, 300, seed=5)
    assert list(drawn) == ["parameters", "+ mixture", "+ latent", "+ observation"]
    spread = {label: float(s.std(axis=0).mean()) for label, s in drawn.items()}
    # nothing observed: the parameters come from the prior, centred on the demonstrations
    np.testing.assert_allclose(drawn["parameters"].mean(0), train.mean(0), atol=0.05)
    assert spread["+ observation"] > spread["+ latent"]
    # the observation term adds the training residual's variance, about the known noise's
    extra = spread["+ observation"] ** 2 - spread["+ latent"] ** 2
    assert 0.5 * 0.05**2 < extra < 1.5 * 0.05**2


class SyntheticAEDMP(SyntheticVAEDMP):
    """The same with an AE-DMP's deterministic encoder: no latent posterior."""

    def __init__(self, train_x: np.ndarray):
        super().__init__(train_x)
        del self.vae
        self.autoencoder = type("Identity", (), {"encode": staticmethod(lambda x: x)})()
        self.autoencoder.decode = lambda y: y


def test_a_model_without_latent_posterior_samples_every_other_source():
    rng = np.random.default_rng(6)
    train = noisy_movements(8, 0.05, rng)
    model = SyntheticAEDMP(train)
    assert vc.model_sources(model) == ("parameters", "mixture", "observation")
    drawn = vc.source_samples(model, train, 50, seed=1)
    assert list(drawn) == ["parameters", "+ mixture", "+ observation"]
    as_vaedmp = vc.source_samples(SyntheticVAEDMP(train), train, 50, seed=1)
    # the identity encoder's negligible σ: the same draws as the VAE-DMP's without latent
    np.testing.assert_allclose(drawn["+ mixture"], as_vaedmp["+ mixture"], atol=1e-9)
    with pytest.raises(ValueError, match="no latent posterior"):
        vc.sample_movements(model, train, 2, seed=0, sources=("parameters", "latent"))
    with pytest.raises(ValueError, match="'parameters' must be on"):
        vc.sample_movements(model, train, 2, seed=0, sources=("mixture",))
