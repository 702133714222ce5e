r"""A calibrated VAE-DMP fill of an unseen trial's missing section (issue 26), scored as
forecasters are scored against two baselines.

Protocol: the held-out folds of :mod:`aedmp.experiments.generalisation` (leave one trial
out; every fold model trained on the other trials only). Of the held-out sequence the
first ``n_obs`` frames are observed, frames ``n_obs..T-1`` are predicted, in radians.

Predictive distribution of VAE-DMP (:func:`vaedmp_predictive`), every source switchable
-------------------------------------------------------------------------------------
Parameters of the unseen trial's latent DMP: θ = (w, y0, v0, δ) — forcing weights
(k × K), start, initial velocity and goal offset δ = g − y0 (k each). With the paper's
forcing (eq. 4) the rollout is LINEAR in θ: ỹ_t = (c0_t + c2_t) y0 + c1_t v0 + c2_t δ + C_t w
(:func:`aedmp.dmp.rollout_coefficients`), so conditioning is closed form:

* ``parameters``: prior over θ from the training demonstrations θ_i (the model's own
  weights; y0_i, v0_i, δ_i of their encoded means). ``mixture`` on: the recipe borrows from
  demonstrations, so the prior is the mixture (1/N) Σ_i N(θ_i, h² Σ) (Σ the sample
  covariance, on the span of the θ_i as :class:`aedmp.experiments.vaedmp.GaussianPrior`;
  h = N^(−1/(r+4)), Scott's rule, r = rank of Σ: no tuning). ``mixture`` off: the single
  Gaussian N(θ̄, Σ). Observed: μ_obs,t = ỹ_t(θ) + e_t for t < n_obs, e_t ~ N(0, σ²_t + τ²)
  — σ²_t the encoder's posterior variance at the observed frames, τ² (per unit) the
  latent DMP's residual variance over the training demonstrations (μ_i − ỹ_i)². Each
  component is conditioned in closed form (linear-Gaussian); the mixture weights are the
  components' marginal likelihoods of the observation (the borrowing weighted by
  likelihood). ``parameters`` off: θ at the ``nearest_shifted`` recipe's point (AE-DMP's
  recipe: y0, v0 of μ_obs, w and δ of the nearest demonstration) — the old band.
* ``latent``: every frame's latent ỹ_t + σ_t ε_t, σ_t the encoder's σ at the pose the
  draws' mean rollout decodes to (the model's own reparameterisation noise); with
  ``parameters`` off also the start y0 ~ q(y0 | x_0) (δ fixed: the goal moves with it; with
  it on, the observation noise σ²_t is in the conditioning).
* ``observation``: joint-space noise x = dec(·) + ν, ν ~ N(0, diag s²), s²_c the per-channel
  residual variance of the model's own reconstruction dec(ỹ_i) of its TRAINING trials
  (the Gaussian likelihood the squared-error loss implies, its variance estimated).

S draws per case (``n_draws``); per predicted cell the draws' mean m and SD σ (radians):
the predictive is summarised as N(m, σ²) per cell.

Calibration on training data only (:func:`conformal_calibration`)
---------------------------------------------------------------
Within each fold and seed, every training trial j in turn is filled from its first
``n_obs`` frames with the OTHER training trials as the demonstrations (prior, mixture,
residual variances without j). No retraining: the fold model was trained on those trials
(the data it may use), so the calibration scores are optimistic; the held-out trial is
never used. Normalised split-conformal: scores z = |y − m| / σ over the calibration cells;
the band at level α is m ± q̂_α σ with q̂_α the ⌈(n + 1) α⌉-th smallest score (≥ α
coverage for exchangeable cases). CRPS and log density use N(m, (c σ)²) with
c² = mean z² on the calibration cells (variance matched, training data only).

Baselines: ``aedmp``: AE-DMP's point fill (recipe ``nearest_shifted``), σ per channel = the
RMS of its leave-one-out residuals on the fold's training trials; ``joint_dmp``: the
joint-space DMP continuation (:func:`aedmp.experiments.missing_section.fill_joint_dmp`),
the same. Both calibrated by the same conformal rule. Also reported, not calibrated:
``vaedmp_uncalibrated`` (every source, c = 1, q̂_α = Φ⁻¹((1 + α)/2)) and
``vaedmp_latent_only`` (the old band: the ``latent`` source alone).

Samples (:func:`source_samples`, issue 26 item 4): the same predictive with nothing
observed (θ from the prior), each source switched on in turn, cumulatively
(:func:`source_steps`: ``parameters`` first — with nothing observed and no θ drawn nothing
moves — then ``mixture``, ``latent``, ``observation``), every step from the same seed (common
random numbers: the steps differ by their source, not by their draw). AE-DMP and the
joint-space DMP (:class:`aedmp.experiments.vaedmp.JointSpaceDMP`) have no latent posterior:
their steps skip ``latent`` (:func:`model_sources`). ``vaedmp_samples`` and ``aedmp sample``
both draw through :func:`sample_movements`.

Scores on the held-out trial's predicted cells: coverage and mean width (rad) of the 50,
80, 90, 95 % bands, CRPS (rad; Gaussian closed form) and mean log predictive density
(nats per cell, radians). Per fold the mean over seeds; verdicts
:func:`aedmp.experiments.verdict_statistics.fold_verdict` on the per-fold CRPS.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from aedmp import dmp as dmp_core
from aedmp.data.preprocess import Dataset
from aedmp.experiments.missing_section import dmp_parameters, fill_aedmp, fill_joint_dmp
from aedmp.experiments.vaedmp import GaussianPrior
from aedmp.models.dmp_layer import LatentDMPLayer

SOURCES = ("parameters", "mixture", "latent", "observation")
BASELINES = ("aedmp", "joint_dmp")
LABELS = {
    "vaedmp": "VAE-DMP, every source, conformal",
    "vaedmp_uncalibrated": "VAE-DMP, every source, uncalibrated",
    "vaedmp_latent_only": "VAE-DMP, latent noise only (old band)",
    "aedmp": "AE-DMP point + conformal",
    "joint_dmp": "joint-space DMP + conformal",
}
METHODS = tuple(LABELS)


@dataclass(frozen=True)
class CalibrationSettings:
    """Config ``vaedmp_calibration``: band levels, Monte-Carlo draws per case, seed."""

    levels: tuple[float, ...] = (0.5, 0.8, 0.9, 0.95)
    n_draws: int = 50
    seed: int = 0

    @classmethod
    def from_mapping(cls, m: Mapping) -> CalibrationSettings:
        return cls(tuple(float(v) for v in m["levels"]), int(m["n_draws"]), int(m["seed"]))


# ----------------------------------------------------------------- scoring rules


def gaussian_crps(y: np.ndarray, m: np.ndarray, s: np.ndarray) -> np.ndarray:
    """CRPS of N(m, s²) at y, elementwise (closed form, Gneiting & Raftery 2007)."""
    z = (np.asarray(y) - m) / s
    cdf = torch.special.ndtr(torch.as_tensor(z, dtype=torch.float64)).numpy()
    pdf = np.exp(-0.5 * z**2) / math.sqrt(2 * math.pi)
    return s * (z * (2 * cdf - 1) + 2 * pdf - 1 / math.sqrt(math.pi))


def gaussian_log_density(y: np.ndarray, m: np.ndarray, s: np.ndarray) -> np.ndarray:
    z = (np.asarray(y) - m) / s
    return -0.5 * z**2 - np.log(s) - 0.5 * math.log(2 * math.pi)


def conformal_quantile(scores: np.ndarray, level: float) -> float:
    """The ⌈(n + 1) level⌉-th smallest of n scores (inf when that exceeds n)."""
    s = np.sort(np.asarray(scores, dtype=np.float64).ravel())
    rank = math.ceil((s.size + 1) * level)
    return float(s[rank - 1]) if rank <= s.size else math.inf


def conformal_calibration(y: np.ndarray, m: np.ndarray, s: np.ndarray, levels) -> dict:
    """Normalised split-conformal quantiles q̂_α and the variance scale c of calibration
    cells (any shape, radians) (module docstring)."""
    z = np.abs(np.asarray(y) - m) / s
    return {
        "quantiles": {float(a): conformal_quantile(z, a) for a in levels},
        "scale": float(np.sqrt(np.mean(z**2))),
        "n_cells": int(z.size),
    }


def score(y: np.ndarray, m: np.ndarray, s: np.ndarray, calibration: Mapping) -> dict:
    """Coverage and width per level, CRPS and log density of one case's cells (radians)."""
    z = np.abs(y - m) / s
    c = calibration["scale"]
    return {
        "coverage": {str(a): float((z <= q).mean()) for a, q in calibration["quantiles"].items()},
        "width_rad": {
            str(a): float((2 * q * s).mean()) for a, q in calibration["quantiles"].items()
        },
        "crps_rad": float(gaussian_crps(y, m, c * s).mean()),
        "log_density": float(gaussian_log_density(y, m, c * s).mean()),
    }


def uncalibrated(levels) -> dict:
    """The Gaussian's own quantiles: q_α = Φ⁻¹((1 + α)/2), c = 1."""
    q = torch.special.ndtri(torch.tensor([(1 + float(a)) / 2 for a in levels], dtype=torch.float64))
    return {"quantiles": dict(zip(map(float, levels), q.tolist())), "scale": 1.0}


# ---------------------------------------------------------- VAE-DMP predictive


def _rollout_columns(layer: LatentDMPLayer) -> torch.Tensor:
    if layer.forcing_form != "paper":
        raise ValueError(
            f"the closed-form conditioning needs the paper's forcing (eq. 4), not "
            f"{layer.forcing_form!r}: the rollout is not linear in the weights otherwise"
        )
    return dmp_core.rollout_coefficients(
        layer.n_steps, layer.dt, layer.tau, **layer._integrator()
    )  # (T, 3 + K)


def condition_mixture(
    centres: np.ndarray,
    factor: np.ndarray,
    bandwidth: float,
    design: np.ndarray,
    residual: np.ndarray,
    noise_var: np.ndarray,
) -> dict:
    """Posterior of θ = θ_i + h F u under the prior (1/N) Σ_i N(θ_i, h² F Fᵀ), u ~ N(0, I_r),
    given y = design θ + e, e ~ N(0, diag noise_var) (all components share the design).

    centres (N, P), factor F (P, r), design (M, P), residual (N, M) = y − design θ_i,
    noise_var (M,). Returns log mixture weights (N,), posterior means of u (N, r) and
    the shared posterior covariance's Cholesky factor (r, r)."""
    g = bandwidth * design @ factor  # (M, r)
    r = g.shape[1]
    gi = g / noise_var[:, None]
    precision = np.eye(r) + g.T @ gi
    cov = np.linalg.inv(precision)
    means = residual @ gi @ cov  # (N, r)  (cov symmetric)
    # log N(residual; 0, G Gᵀ + R) up to a constant shared by all components (Woodbury)
    quad = (residual**2 / noise_var).sum(1) - np.einsum(
        "nr,rs,ns->n", residual @ gi, cov, residual @ gi
    )
    log_w = -0.5 * quad
    log_w -= log_w.max()
    log_w -= np.log(np.exp(log_w).sum())
    chol = np.linalg.cholesky(0.5 * (cov + cov.T)) if r else np.zeros((0, 0))
    return {"log_weights": log_w, "means": means, "chol": chol}


def vaedmp_predictive(
    model,
    train_x: np.ndarray,
    observed_x: np.ndarray,
    *,
    n_draws: int,
    rng: np.random.Generator,
    sources: Sequence[str] = SOURCES,
    train_index: Sequence[int] | None = None,
    summaries: Mapping | None = None,
) -> np.ndarray:
    """Draws (S, T, d) normalised of the VAE-DMP predictive of one sequence from its
    observed frames (n_obs, d), with the given ``sources`` on (module docstring).

    ``train_x`` (N, T, d): every training demonstration of the model (in its training
    order: the weights are per demonstration); ``train_index``: the demonstrations used as
    the recipe's training set (default all; leave-one-out: all but the filled one);
    ``summaries``: :func:`model_summaries` of (model, train_x), computed once."""
    unknown = set(sources) - set(model_sources(model))
    if unknown:
        raise ValueError(
            f"sources {sorted(unknown)} are not available for this model; it has "
            f"{model_sources(model)} (AE-DMP and the joint-space DMP have no latent posterior)"
        )
    if "parameters" not in sources and not len(observed_x):
        raise ValueError("with no observed frame the source 'parameters' must be on")
    model.eval()
    encode, decode = _codec(model)
    layer = model.dmp
    s = summaries if summaries is not None else model_summaries(model, train_x)
    idx = np.arange(train_x.shape[0]) if train_index is None else np.asarray(train_index)
    n_obs = observed_x.shape[0]
    k, n_k = s["latent"].shape[-1], layer.n_kernels
    with torch.no_grad():
        mu_obs, lv_obs = encode(torch.as_tensor(observed_x, dtype=torch.float64))
    posterior_var = np.exp(lv_obs.numpy()) if lv_obs is not None else np.zeros(mu_obs.shape)
    theta = s["theta"][idx]  # (N, P): w flattened (k, K), then y0, v0, δ (k each)
    cols = s["columns"]
    kw = k * n_k
    if "parameters" in sources:
        # observed frame t < n_obs, unit j: ỹ_tj = (c0 + c2)_t y0_j + c1_t v0_j + c2_t δ_j + C_t w_j
        design = np.zeros((n_obs, k, kw + 3 * k))
        for j in range(k):
            design[:, j, j * n_k : (j + 1) * n_k] = cols[:n_obs, 3:]
            design[:, j, kw + j] = cols[:n_obs, 0] + cols[:n_obs, 2]
            design[:, j, kw + k + j] = cols[:n_obs, 1]
            design[:, j, kw + 2 * k + j] = cols[:n_obs, 2]
        design = design.reshape(n_obs * k, kw + 3 * k)
        noise_var = (posterior_var + s["latent_residual_var"][idx].mean(0)).ravel()
        prior = GaussianPrior(theta)
        if "mixture" in sources:
            centres, bandwidth = theta, len(idx) ** (-1.0 / (prior.rank + 4))
        else:
            centres, bandwidth = prior.mean[None], 1.0
        post = condition_mixture(
            centres,
            prior.factor,
            bandwidth,
            design,
            mu_obs.numpy().ravel()[None] - centres @ design.T,
            noise_var,
        )
        comp = rng.choice(len(centres), size=n_draws, p=np.exp(post["log_weights"]))
        u = post["means"][comp] + rng.standard_normal((n_draws, prior.rank)) @ post["chol"].T
        draws_theta = centres[comp] + bandwidth * u @ prior.factor.T
    else:
        p = dmp_parameters(
            "nearest_shifted",
            mu_obs,
            torch.as_tensor(s["latent"][idx]),
            torch.as_tensor(s["weights"][idx]),
            layer,
        )
        point = torch.cat([p["weights"].ravel(), p["y0"], p["v0"], p["goal"] - p["y0"]])
        draws_theta = np.repeat(point.numpy()[None], n_draws, 0)
        if "latent" in sources:  # the start's posterior q(y0 | x_0); the goal moves with it
            sd0 = np.exp(0.5 * lv_obs[0].numpy())
            draws_theta[:, kw : kw + k] += sd0 * rng.standard_normal((n_draws, k))
    t = torch.as_tensor(draws_theta)
    w = t[:, :kw].reshape(n_draws, k, n_k)
    start, v0, delta = t[:, kw : kw + k], t[:, kw + k : kw + 2 * k], t[:, kw + 2 * k :]
    with torch.no_grad():
        # the rollout as its linear map (the RK4 integrator's own impulse responses)
        c = torch.as_tensor(cols)
        rolls = (
            c[None, :, :1] * start[:, None]
            + c[None, :, 1:2] * v0[:, None]
            + c[None, :, 2:3] * (start + delta)[:, None]
            + torch.einsum("tk,sjk->stj", c[:, 3:], w)
        )
        if "latent" in sources:
            # σ at the pose the draws' mean rollout decodes to (one encoding per case, not
            # per draw: the σ head is smooth and this is the step's main cost)
            sigma = (0.5 * encode(decode(rolls.mean(0)))[1]).exp()
            rolls = rolls + sigma * torch.as_tensor(rng.standard_normal(tuple(rolls.shape)))
        draws = decode(rolls).numpy()
    if "observation" in sources:
        var = s["joint_residual_var"][idx].mean(0)  # (d,)
        draws = draws + np.sqrt(var) * rng.standard_normal(draws.shape)
    return draws


def _codec(model):
    """(encode: x -> (mean, log-variance or None), decode) of a VAE-DMP, an AE-DMP (no
    posterior variance) or the joint-space DMP (the identity)."""
    if hasattr(model, "vae"):
        return model.vae.encode, model.vae.decode
    if hasattr(model, "autoencoder"):
        return (lambda x: (model.autoencoder.encode(x), None)), model.autoencoder.decode
    return (lambda x: (x, None)), (lambda y: y)


def model_sources(model) -> tuple[str, ...]:
    """The sources of uncertainty ``model`` has: every one of :data:`SOURCES` but
    ``latent`` where it has no latent posterior (AE-DMP, the joint-space DMP)."""
    return SOURCES if hasattr(model, "vae") else tuple(s for s in SOURCES if s != "latent")


def movement_sources(model) -> tuple[str, ...]:
    """The default sources of ``aedmp sample``: every source of :func:`model_sources` but
    ``observation``. The observation noise is independent per frame (measurement noise of
    the joint-space model), so a draw with it is far rougher than any recorded movement
    (results/tables/vaedmp_sampling_sources.csv: jerk); it is switched on by name."""
    return tuple(s for s in model_sources(model) if s != "observation")


def model_summaries(model, train_x: np.ndarray) -> dict:
    """What every fill of one model reads, computed once: per training demonstration the
    encoded means (N, T, k), weights (N, k, K), θ = (w, y0, v0, δ) (N, P), the latent DMP's
    residual variance per unit (N, k), the reconstruction's residual variance per joint
    (N, d) (normalised units) and the rollout's linear columns (T, 3 + K)."""
    model.eval()
    x = torch.as_tensor(np.asarray(train_x), dtype=torch.float64)
    with torch.no_grad():
        out = model.reconstruct(x, torch.arange(x.shape[0]))
        mu, roll = out["latent"], out["latent_rollout"]
        w = model.forcing_weights.detach()
    n = x.shape[0]
    return {
        "latent": mu.numpy(),
        "weights": w.numpy(),
        "theta": torch.cat(
            [w.reshape(n, -1), mu[:, 0], model.dmp.initial_velocity(mu), mu[:, -1] - mu[:, 0]], 1
        ).numpy(),
        "latent_residual_var": ((mu - roll) ** 2).mean(1).numpy(),
        "joint_residual_var": ((x - out["reconstruction"]) ** 2).mean(1).numpy(),
        "columns": _rollout_columns(model.dmp).numpy(),
    }


# ------------------------------------------------------------------- per fold


def _moments(draws_rad: np.ndarray, n_obs: int, floor: float = 1e-9) -> tuple:
    section = draws_rad[:, n_obs:]
    return section.mean(0), np.maximum(section.std(0), floor)


def _predictive_moments(predict, cases, dataset: Dataset, n_obs: int, sources, loo=None) -> tuple:
    """Per-cell mean and SD (S, T', d) (radians, predicted frames) of the predictive draws of
    each case (its observed frames); ``loo``: per case the demonstrations it may use."""
    pairs = [
        _moments(dataset.to_radians(predict(observed, sources=sources, train_index=index)), n_obs)
        for observed, index in zip(cases, loo or [None] * len(cases))
    ]
    return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])


def fold_scores(
    fold: Dataset,
    test: Dataset,
    vaedmps: Sequence,
    aedmps: Sequence,
    layer: LatentDMPLayer,
    n_obs: int,
    settings: CalibrationSettings,
    *,
    fold_index: int = 0,
) -> dict:
    """Every method's scores on one fold's held-out sequences (their predicted cells
    pooled; method -> per-seed list of :func:`score` dicts; the joint-space DMP has one),
    calibrated on the fold's training trials only (module docstring)."""
    from aedmp.experiments.generalisation import recipe_loo_fills

    train = fold.sequences
    n, t, d = train.shape
    if n < 2:
        raise ValueError(f"fold {fold.name!r}: conformal calibration needs >= 2 training trials")
    truth = test.radians[:, n_obs:]  # (S, T', d)
    observed = test.sequences[:, :n_obs]
    cal_truth = fold.radians[:, n_obs:]
    loo = [[i for i in range(n) if i != j] for j in range(n)]  # leave one out
    out: dict = {m: [] for m in METHODS}
    for seed_index, model in enumerate(vaedmps):
        predict = functools.partial(
            vaedmp_predictive,
            model,
            train,
            n_draws=settings.n_draws,
            rng=np.random.default_rng([settings.seed, fold_index, seed_index]),
            summaries=model_summaries(model, train),
        )
        m_c, s_c = _predictive_moments(predict, train[:, :n_obs], fold, n_obs, SOURCES, loo)
        m, s = _predictive_moments(predict, observed, test, n_obs, SOURCES)
        calibration = conformal_calibration(cal_truth, m_c, s_c, settings.levels)
        out["vaedmp"].append(score(truth, m, s, calibration))
        out["vaedmp_uncalibrated"].append(score(truth, m, s, uncalibrated(settings.levels)))
        m, s = _predictive_moments(predict, observed, test, n_obs, ("latent",))
        out["vaedmp_latent_only"].append(score(truth, m, s, uncalibrated(settings.levels)))

    def baseline(cal_fills: np.ndarray, point: np.ndarray) -> dict:
        """A point fill (S, T, d) with, per channel, the RMS over cases and frames of its
        training leave-one-out fills' (N, T, d) residuals as its SD, conformal."""
        m_c = fold.to_radians(cal_fills)[:, n_obs:]
        sd = np.maximum(np.sqrt(((m_c - cal_truth) ** 2).mean(axis=(0, 1))), 1e-9)
        cal = conformal_calibration(cal_truth, m_c, np.broadcast_to(sd, m_c.shape), settings.levels)
        return score(
            truth, test.to_radians(point)[:, n_obs:], np.broadcast_to(sd, truth.shape), cal
        )

    for model in aedmps:
        fills = recipe_loo_fills(model, train, n_obs, ("nearest_shifted",))["nearest_shifted"]
        point = [fill_aedmp(model, train, obs, "nearest_shifted")["decoded"] for obs in observed]
        out["aedmp"].append(baseline(fills, np.stack(point)))
    fills = [
        fill_joint_dmp(train[loo[j]], train[j, :n_obs], t, layer.settings)["decoded"]
        for j in range(n)
    ]
    point = [fill_joint_dmp(train, obs, t, layer.settings)["decoded"] for obs in observed]
    out["joint_dmp"].append(baseline(np.stack(fills), np.stack(point)))
    return out


def calibration_folds(
    full: Dataset,
    folds: Mapping[str, Dataset],
    vaedmps: Mapping[str, Sequence],
    aedmps: Mapping[str, Sequence],
    dmp,
    n_obs: int,
    settings: CalibrationSettings,
) -> dict:
    """fold (held-out trial) -> method -> per-seed scores, for one movement."""
    from aedmp.experiments.generalisation import _fold_tests

    tests, layer, _ = _fold_tests(full, folds, dmp)
    if not 4 <= n_obs < layer.n_steps:
        raise ValueError(f"n_obs must be in [4, {layer.n_steps - 1}], got {n_obs}")
    return {
        h: fold_scores(
            folds[h], tests[h], vaedmps[h], aedmps[h], layer, n_obs, settings, fold_index=i
        )
        for i, h in enumerate(folds)
    }


# ------------------------------------------------------- samples, source by source


def source_steps(sources: Sequence[str]) -> dict:
    """label -> sources: the given ``sources`` (in :data:`SOURCES`' order) switched on in
    turn, cumulatively ("parameters", "+ mixture", ...; the last: all of them)."""
    on = [s for s in SOURCES if s in sources]
    return {(s if i == 0 else f"+ {s}"): tuple(on[: i + 1]) for i, s in enumerate(on)}


def sample_movements(model, train_x: np.ndarray, n: int, seed: int, sources=None, summaries=None):
    """``n`` movements (n, T, d) normalised from the predictive with nothing observed
    (:func:`vaedmp_predictive` with 0 observed frames), ``sources`` on (default: every
    source the model has), drawn from ``seed``; ``train_x`` (N, T, d) the model's training
    sequences in its training order."""
    return vaedmp_predictive(
        model,
        train_x,
        np.zeros((0, np.asarray(train_x).shape[-1])),
        n_draws=n,
        rng=np.random.default_rng(int(seed)),
        sources=model_sources(model) if sources is None else sources,
        summaries=summaries,
    )


def source_samples(model, train_x: np.ndarray, n: int, seed: int) -> dict:
    """:func:`sample_movements` for each step of :func:`source_steps` of every source the
    model has, each step from the same ``seed``: label -> samples (n, T, d)."""
    summ = model_summaries(model, train_x)
    return {
        label: sample_movements(model, train_x, n, seed, on, summ)
        for label, on in source_steps(model_sources(model)).items()
    }


# ----------------------------------------------------------------- summaries


def _fold_mean(per_fold: Mapping, method: str, key: str, level: str | None = None) -> float:
    """Mean over the folds that ran ``method`` of its mean over seeds of score ``key``
    (its ``level`` entry for the per-level scores)."""
    folds = [f for f in per_fold if per_fold[f].get(method)]
    return float(
        np.mean(
            [
                np.mean([r[key][level] if level else r[key] for r in per_fold[f][method]])
                for f in folds
            ]
        )
    )


def summarise(per_movement: Mapping[str, Mapping], levels, verdict_settings=None) -> dict:
    """movement -> {table rows (method: mean over folds of the seed means), verdicts of
    VAE-DMP's CRPS against each baseline (:func:`fold_verdict`), n folds and seeds}."""
    from aedmp.experiments.verdict_statistics import VerdictSettings, fold_verdict

    vs = verdict_settings or VerdictSettings()
    out = {}
    for movement, per_fold in per_movement.items():
        rows = []
        for method in METHODS:
            folds = [f for f in per_fold if per_fold[f].get(method)]
            if not folds:
                continue
            row = {
                "movement": movement,
                "method": method,
                "label": LABELS[method],
                "n_folds": len(folds),
                "n_seeds": min(len(per_fold[f][method]) for f in folds),
                "crps_rad": _fold_mean(per_fold, method, "crps_rad"),
                "log_density": _fold_mean(per_fold, method, "log_density"),
            }
            for a in levels:
                for measure in ("coverage", "width_rad"):
                    row[f"{measure}_{float(a)}"] = _fold_mean(
                        per_fold, method, measure, str(float(a))
                    )
            rows.append(row)
        crps = {
            m: {f: [r["crps_rad"] for r in per_fold[f][m]] for f in per_fold if per_fold[f].get(m)}
            for m in METHODS
        }
        verdicts = {b: fold_verdict(crps["vaedmp"], crps[b], vs) for b in BASELINES if crps[b]}
        out[movement] = {"rows": rows, "crps_verdicts": verdicts}
    return out


def coverage_check(summary: Mapping, level: float = 0.9, within=(0.85, 0.95)) -> dict:
    """movement -> is VAE-DMP's held-out coverage of the ``level`` band within ``within``?"""
    out = {}
    for movement, s in summary.items():
        row = next(r for r in s["rows"] if r["method"] == "vaedmp")
        cov = row[f"coverage_{float(level)}"]
        out[movement] = {"coverage": cov, "within": bool(within[0] <= cov <= within[1])}
    return out
