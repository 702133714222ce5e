"""VAE-DMP judged like the rest: Table I rows, a movement prior and its samples, and the
uncertainty of the III-E missing-section fill (``aedmp.models.vaedmp``).

Table I (:func:`evaluate_vaedmp`)
---------------------------------
As :func:`aedmp.experiments.table1.evaluate_learned_model` for AE-DMP: the model's own
decoded DMP rollout of the evaluated demonstration, with ε = 0 (the latent mean); under
``walking_model`` (the checkpoint was trained on another dataset) a DMP is fitted by least
squares to the encoded mean of the mapped sequence and its rollout decoded.

Movement prior (:class:`GaussianPrior`, :func:`demonstration_parameters`)
-------------------------------------------------------------------------
Each training demonstration i is a point θ_i = (w_i, y0_i, ẏ0_i, g_i) in the space of its
DMP: forcing weights (k × K), start, initial velocity and goal (k each). The initial
velocity is part of it because every demonstration starts mid-stride: without it every
sample would start at rest. The prior is the Gaussian with the demonstrations' mean and
sample covariance (ddof = 1). With N demonstrations in P = k(K + 3) ≥ N dimensions the
covariance has rank ≤ N − 1: the Gaussian lives on the affine span of the demonstrations
and is sampled through its SVD factor, θ = θ̄ + Vᵀ diag(s / √(N − 1)) u, u ~ N(0, I)
(nothing is added outside the span, so there is no ridge to choose).

The same prior is fitted to three models' parameters of the same training demonstrations:

* ``vaedmp``: the model's weights; y0, ẏ0, g of the encoder's mean trajectory; decoded
  with the VAE decoder (ε = 0);
* ``aedmp``: AE-DMP's weights; y0, ẏ0, g of its encoder (eval mode); its decoder;
* ``joint_dmp``: a DMP per joint channel of the normalised joint-space demonstration
  (least squares, the Table I baseline) — θ in k = 50 dimensions, no decoder.

A sample θ is rolled out with the DMP layer and decoded.

Sample measures (:func:`sample_measures`), all on the radians of the 50 modelled channels
and their forward kinematics (the root's channels zeroed, dropped channels at their
dataset mean, as the stick figures):

* ``nearest_pose_rad``: per frame, the RMS joint-angle distance to the nearest training
  frame, averaged over frames and samples (small = the poses are the data's);
* ``foot_penetration_m``: the body's pelvis rides at the training frames' mean pelvis
  height above the lowest foot point (lfoot, ltoes, rfoot, rtoes end points); a frame
  whose lowest foot point is below that floor penetrates it by the difference. Reported:
  the mean depth over frames (m) and the fraction of frames that penetrate; the training
  sequences' own numbers are the reference (the pelvis bobs while walking);
* ``jerk``: mean squared jerk of the joint angles over the unit-duration sequence
  (rad² per unit time⁶; :func:`aedmp.experiments.metrics.mean_squared_jerk`), training
  sequences as the reference;
* ``diversity_rad``: mean RMS joint-angle distance between two samples (frame by frame) —
  a prior that returned its mean would score best on the three measures above.

III-E uncertainty (:func:`fill_with_uncertainty`)
-------------------------------------------------
The point fill is AE-DMP's recipe (``aedmp.experiments.missing_section``) on the encoder
means: start and velocity of the observed mean, weights and (shifted) goal of the nearest
training demonstration. The predictive distribution adds the VAE's latent variance by
Monte Carlo, S draws: (1) the start y0 ~ q(y_0 | x_0) (the goal moves with it under
``nearest_shifted``); (2) the rollout ỹ; (3) every frame's latent y_t ~ N(ỹ_t, σ_t²),
with σ_t the encoder's variance at the pose the rollout decodes to, σ(dec(ỹ_t)) (the
filled frames have no observation to encode); (4) decode. Per frame and joint: the spread
(standard deviation over draws, radians) and the central ``band`` (90 %) interval;
coverage = the fraction of (frame, joint) cells of the filled section whose truth lies
inside, also per frame.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch

from aedmp.data.preprocess import Dataset
from aedmp.experiments.metrics import error_summary, mean_squared_jerk
from aedmp.experiments.missing_section import METHODS, dmp_parameters
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.settings import DMPSettings

FOOT_JOINTS = ("lfoot", "ltoes", "rfoot", "rtoes")
PRIOR_MODELS = ("vaedmp", "aedmp", "joint_dmp")


# ------------------------------------------------------------------------- Table I


def evaluate_vaedmp(
    dataset: Dataset,
    eval_trial: str,
    checkpoint: dict,
    dmp: DMPSettings,
    *,
    reference: Dataset | None = None,
) -> tuple[dict, dict]:
    """VAE-DMP's Table I error (rad²) of ``eval_trial`` (module docstring)."""
    from aedmp.models.vaedmp import vaedmp_from_checkpoint

    idx = dataset.sequences_of(eval_trial)
    space = reference or dataset
    x = torch.as_tensor(space.to_normalised(dataset.radians[idx]), dtype=torch.float64)
    model = vaedmp_from_checkpoint(checkpoint)
    with torch.no_grad():
        if reference is not None:
            mu = model.vae.encode(x)[0]
            layer = LatentDMPLayer(x.shape[1], dmp)
            w = layer.fit_weights(mu)
            roll = layer.rollout(w, mu[:, 0], mu[:, -1], layer.initial_velocity(mu))
            out = {"reconstruction": model.vae.decode(roll), "latent": mu, "latent_rollout": roll}
        else:
            out = model.reconstruct(x, torch.as_tensor(idx))
    pred = space.to_radians(out["reconstruction"].numpy())
    truth = dataset.radians[idx]
    return error_summary(truth, pred, dataset.channels), {
        "truth_rad": truth,
        "prediction_rad": pred,
        "latent": out["latent"].numpy(),
        "latent_rollout": out["latent_rollout"].numpy(),
    }


# ------------------------------------------------------------------ movement prior


class GaussianPrior:
    """Gaussian with the sample mean and covariance of points (N, P), sampled on their
    span (module docstring)."""

    def __init__(self, points: np.ndarray):
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[0] < 1:
            raise ValueError(f"need points of shape (N, P), got {points.shape}")
        self.n_points = points.shape[0]
        self.mean = points.mean(axis=0)
        centred = points - self.mean
        if self.n_points > 1:
            _, s, vt = np.linalg.svd(centred, full_matrices=False)
            keep = s > s.max() * 1e-12 if s.size and s.max() > 0 else np.zeros_like(s, bool)
            self.factor = (vt[keep] * (s[keep] / np.sqrt(self.n_points - 1))[:, None]).T
        else:
            self.factor = np.zeros((points.shape[1], 0))

    @property
    def rank(self) -> int:
        return int(self.factor.shape[1])

    @property
    def covariance(self) -> np.ndarray:
        return self.factor @ self.factor.T

    def sample(self, n: int, generator: np.random.Generator) -> np.ndarray:
        """(n, P) draws."""
        u = generator.standard_normal((int(n), self.rank))
        return self.mean + u @ self.factor.T


def _pack(w: torch.Tensor, y0: torch.Tensor, v0: torch.Tensor, goal: torch.Tensor) -> np.ndarray:
    n = w.shape[0]
    return torch.cat([w.reshape(n, -1), y0, v0, goal], dim=1).numpy()


def _unpack(theta: np.ndarray, k: int, n_kernels: int):
    t = torch.as_tensor(np.asarray(theta), dtype=torch.float64)
    n, kw = t.shape[0], k * n_kernels
    w = t[:, :kw].reshape(n, k, n_kernels)
    y0, v0, goal = t[:, kw : kw + k], t[:, kw + k : kw + 2 * k], t[:, kw + 2 * k : kw + 3 * k]
    return w, y0, v0, goal


class ParameterSpace:
    """One model's DMP space: the demonstrations' θ and the decoder of a rolled-out θ."""

    def __init__(self, kind: str, model, layer: LatentDMPLayer, x: torch.Tensor):
        self.kind, self.model, self.layer = kind, model, layer
        with torch.no_grad():
            if kind == "vaedmp":
                y, w = model.vae.encode(x)[0], model.forcing_weights.detach()
            elif kind == "aedmp":
                model.eval()
                y, w = model.autoencoder.encode(x), model.forcing_weights.detach()
            elif kind == "joint_dmp":
                y = x
                w = layer.fit_weights(x)
            else:
                raise ValueError(f"unknown model {kind!r}; expected one of {PRIOR_MODELS}")
            if w.shape[0] != x.shape[0]:
                raise ValueError(
                    f"the {kind} model has {w.shape[0]} demonstrations, the data {x.shape[0]}"
                )
            self.k = y.shape[-1]
            self.theta = _pack(w, y[:, 0], layer.initial_velocity(y), y[:, -1])

    def decode(self, theta: np.ndarray) -> np.ndarray:
        """(n, P) parameters → (n, T, d) normalised joint sequences."""
        w, y0, v0, goal = _unpack(theta, self.k, self.layer.n_kernels)
        with torch.no_grad():
            roll = self.layer.rollout(w, y0, goal, v0)
            if self.kind == "vaedmp":
                roll = self.model.vae.decode(roll)
            elif self.kind == "aedmp":
                roll = self.model.autoencoder.decode(roll)
        return roll.numpy()


def parameter_space(kind: str, checkpoint: dict | None, dataset: Dataset, dmp: DMPSettings):
    """The :class:`ParameterSpace` of ``kind`` on the training ``dataset`` (whose
    sequences, in order, the checkpoint was trained on; none for ``joint_dmp``)."""
    x = torch.as_tensor(dataset.sequences, dtype=torch.float64)
    if kind == "joint_dmp":
        return ParameterSpace(kind, None, LatentDMPLayer(x.shape[1], dmp), x)
    from aedmp.models.training import aedmp_from_checkpoint
    from aedmp.models.vaedmp import vaedmp_from_checkpoint

    trained = checkpoint.get("sequence_trials")
    if trained is not None and list(trained) != list(dataset.sequence_trials):
        raise ValueError(
            f"the {kind} model was trained on sequences {trained}, not on {dataset.name!r}'s "
            f"{dataset.sequence_trials}: its demonstration weights do not match"
        )
    build = {"vaedmp": vaedmp_from_checkpoint, "aedmp": aedmp_from_checkpoint}
    if checkpoint.get("kind") != kind:
        raise ValueError(f"expected a {kind} checkpoint, got kind {checkpoint.get('kind')!r}")
    model = build[kind](checkpoint)
    return ParameterSpace(kind, model, model.dmp, x)


def sample_movements(space: ParameterSpace, n: int, seed: int) -> np.ndarray:
    """``n`` movements (n, T, d) normalised, drawn from the prior of ``space``'s demonstrations."""
    prior = GaussianPrior(space.theta)
    return space.decode(prior.sample(n, np.random.default_rng(int(seed))))


# ---------------------------------------------------------------------- measures


def _foot_heights(stick, values_rad: np.ndarray, channels: Sequence[str]) -> np.ndarray:
    """Lowest foot point (m, pelvis at 0) per frame of (..., T, D) radians: (..., T)."""
    pos = stick.positions(values_rad, channels)
    feet = [stick.joints.index(j) for j in FOOT_JOINTS if j in stick.joints]
    if not feet:
        raise ValueError(f"the skeleton has none of the foot joints {FOOT_JOINTS}")
    return pos[..., feet, 1].min(axis=-1)


def sample_measures(
    samples_rad: np.ndarray,
    train_rad: np.ndarray,
    stick,
    channels: Sequence[str],
    *,
    floor_m: float,
) -> dict:
    """Measures of movements (n, T, D) radians against the training frames (module
    docstring); ``floor_m``: the floor's height relative to the pelvis (negative)."""
    samples = np.asarray(samples_rad, dtype=np.float64)
    n, t, d = samples.shape
    train_frames = np.asarray(train_rad, dtype=np.float64).reshape(-1, d)
    flat = samples.reshape(-1, d)
    sq = (flat**2).sum(1)[:, None] + (train_frames**2).sum(1)[None] - 2 * flat @ train_frames.T
    nearest = np.sqrt(np.maximum(sq.min(axis=1), 0.0) / d)
    depth = np.maximum(floor_m - _foot_heights(stick, samples, channels), 0.0)
    dt = 1.0 / (t - 1)
    if n > 1:
        pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
        diversity = float(
            np.mean([np.sqrt(((samples[a] - samples[b]) ** 2).mean()) for a, b in pairs])
        )
    else:
        diversity = 0.0
    return {
        "n": int(n),
        "nearest_pose_rad": float(nearest.mean()),
        "foot_penetration_m": float(depth.mean()),
        "foot_penetration_frames": float((depth > 0).mean()),
        "jerk": float(np.mean([mean_squared_jerk(s, dt) for s in samples])),
        "diversity_rad": diversity,
    }


def pelvis_floor(stick, train_rad: np.ndarray, channels: Sequence[str]) -> float:
    """The floor relative to the pelvis (m): minus the training frames' mean pelvis height
    above their lowest foot point."""
    return float(_foot_heights(stick, train_rad, channels).mean())


def training_reference(train_rad: np.ndarray, stick, channels: Sequence[str], floor_m: float):
    """The measures of the training sequences themselves (their nearest pose is another
    frame of the data, so it is not measured: 0 by construction)."""
    m = sample_measures(train_rad, train_rad, stick, channels, floor_m=floor_m)
    m["nearest_pose_rad"] = 0.0
    return m


# ----------------------------------------------------------------- III-E uncertainty


def fill_with_uncertainty(
    model,
    train_x: np.ndarray,
    observed_x: np.ndarray,
    method: str,
    *,
    n_samples: int,
    generator: torch.Generator,
) -> dict:
    """VAE-DMP fill of one sequence from its observed frames (n_obs, d) (normalised): the
    point fill (ε = 0) and ``n_samples`` Monte-Carlo draws (module docstring)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    model.eval()
    vae, layer = model.vae, model.dmp
    with torch.no_grad():
        demos = vae.encode(torch.as_tensor(train_x, dtype=torch.float64))[0]
        mu_obs, lv_obs = vae.encode(torch.as_tensor(observed_x, dtype=torch.float64))
        p = dmp_parameters(method, mu_obs, demos, model.forcing_weights.detach(), layer)
        roll = layer.rollout(p["weights"][None], p["y0"][None], p["goal"][None], p["v0"][None])
        point = vae.decode(roll)[0]
        k = mu_obs.shape[-1]
        start_eps = torch.randn((n_samples, k), generator=generator, dtype=torch.float64)
        frame_eps = torch.randn(
            (n_samples, roll.shape[1], k), generator=generator, dtype=torch.float64
        )
        y0 = p["y0"][None] + (0.5 * lv_obs[0]).exp()[None] * start_eps
        goal = p["goal"][None] + (y0 - p["y0"][None] if method != "nearest_absolute" else 0.0)
        w = p["weights"][None].expand(n_samples, *p["weights"].shape)
        rolls = layer.rollout(w, y0, goal, p["v0"][None].expand(n_samples, k))
        sigma = (0.5 * vae.encode(vae.decode(rolls))[1]).exp()
        draws = vae.decode(rolls + sigma * frame_eps)
    return {
        "decoded": point.numpy(),
        "draws": draws.numpy(),
        "latent_rollout": roll[0].numpy(),
        "latent_sigma": sigma.mean(0).numpy(),
        "nearest": p["nearest"],
    }


def band_coverage(truth: np.ndarray, draws: np.ndarray, band: float) -> dict:
    """Spread and coverage of draws (S, T, D) around truth (T, D), both radians."""
    lo, hi = np.quantile(draws, [(1 - band) / 2, (1 + band) / 2], axis=0)
    inside = (truth >= lo) & (truth <= hi)
    spread = draws.std(axis=0)
    return {
        "coverage": float(inside.mean()),
        "coverage_per_frame": inside.mean(axis=1).tolist(),
        "spread_rad_mean": float(spread.mean()),
        "spread_rad_per_frame": spread.mean(axis=1).tolist(),
        "band_width_rad_mean": float((hi - lo).mean()),
    }


def run_vaedmp_missing_section(
    train: Dataset,
    test: Dataset,
    models: Mapping[int, object],
    *,
    n_obs: int,
    method: str,
    n_samples: int,
    seed: int,
    band: float,
) -> tuple[dict, dict]:
    """III-E with VAE-DMP (held out: no test trial in ``train``): the point fill's error
    over the filled frames (rad², as AE-DMP's) and, per seed, the predictive spread and
    the coverage of the ``band`` interval over the filled frames."""
    overlap = set(train.sequence_trials) & set(test.sequence_trials)
    if overlap:
        raise ValueError(f"test trials {sorted(overlap)} are also in the training data")
    truth = test.sequences
    n_frames = truth.shape[1]
    if not 4 <= n_obs < n_frames:
        raise ValueError(f"n_obs must be in [4, {n_frames - 1}], got {n_obs}")
    per_seed, arrays = {}, {}
    for seed_index, (model_seed, model) in enumerate(models.items()):
        gen = torch.Generator()
        gen.manual_seed(int(seed) * 1000 + int(model_seed))
        fills = [
            fill_with_uncertainty(
                model, train.sequences, truth[s, :n_obs], method, n_samples=n_samples, generator=gen
            )
            for s in range(truth.shape[0])
        ]
        point = np.stack([f["decoded"] for f in fills])
        filled = np.concatenate([truth[:, :n_obs], point[:, n_obs:]], axis=1)
        truth_rad = test.to_radians(truth)[:, n_obs:]
        err = error_summary(truth_rad, test.to_radians(filled)[:, n_obs:], test.channels)
        draws = np.stack([test.to_radians(f["draws"])[:, n_obs:] for f in fills], 1)  # S,N,T,D
        cov = band_coverage(
            truth_rad.reshape(-1, truth_rad.shape[-1]),
            draws.reshape(draws.shape[0], -1, draws.shape[-1]),
            band,
        )
        per_frame = [band_coverage(truth_rad[s], draws[:, s], band) for s in range(truth.shape[0])]
        cov["coverage_per_frame"] = np.mean(
            [c["coverage_per_frame"] for c in per_frame], 0
        ).tolist()
        cov["spread_rad_per_frame"] = np.mean(
            [c["spread_rad_per_frame"] for c in per_frame], 0
        ).tolist()
        per_seed[int(model_seed)] = {
            "mse": err["mse"],
            "sd": err["sd"],
            **cov,
            "nearest_training_trial": [train.sequence_trials[f["nearest"]] for f in fills],
        }
        if seed_index == 0:
            arrays = {
                "truth_rad": test.to_radians(truth),
                "filled_rad": test.to_radians(filled),
                "draws_rad": np.stack([test.to_radians(f["draws"]) for f in fills], 1),
                "n_observed": np.asarray(n_obs),
                "channels": np.asarray(test.channels),
                "figure_seed": np.asarray(int(model_seed)),
            }
    seeds = list(per_seed)
    mses = np.array([per_seed[s]["mse"] for s in seeds])
    metrics = {
        "method": method,
        "band": band,
        "n_samples": int(n_samples),
        "mse": float(mses.mean()),
        "sd": float(np.mean([per_seed[s]["sd"] for s in seeds])),
        "seed_spread": float(mses.std(ddof=1)) if len(mses) > 1 else 0.0,
        "coverage": float(np.mean([per_seed[s]["coverage"] for s in seeds])),
        "spread_rad_mean": float(np.mean([per_seed[s]["spread_rad_mean"] for s in seeds])),
        "band_width_rad_mean": float(np.mean([per_seed[s]["band_width_rad_mean"] for s in seeds])),
        "coverage_per_frame": np.mean(
            [per_seed[s]["coverage_per_frame"] for s in seeds], 0
        ).tolist(),
        "spread_rad_per_frame": np.mean(
            [per_seed[s]["spread_rad_per_frame"] for s in seeds], 0
        ).tolist(),
        "per_seed": {str(s): per_seed[s] for s in seeds},
        "n_observed": int(n_obs),
        "n_filled": int(n_frames - n_obs),
        "test_trials": list(test.sequence_trials),
        "unit": "rad^2 (mse); rad (spread, band width)",
    }
    return metrics, arrays


# ------------------------------------------------------------------------ AMC files


def full_frames(samples_rad: np.ndarray, dataset: Dataset, *, source_rate: bool) -> list:
    """Each sample (T, D) radians as whole AMC frames (T', 62): the modelled channels in
    place, the root and the dropped channels at the training frames' mean (the models do
    not model the root: the body stays in place); resampled to the source's 120 Hz when
    ``source_rate`` and the dataset is window-segmented."""
    from aedmp.experiments.amc_export import embed, resample_to_source_rate, window_frames_of

    base = dataset.full_radians.reshape(-1, dataset.full_radians.shape[-1]).mean(axis=0)
    window = window_frames_of(dataset) if source_rate else None
    out = []
    for sample in np.asarray(samples_rad):
        full = embed(
            np.repeat(base[None], sample.shape[0], 0),
            dataset.all_channels,
            sample,
            dataset.channels,
        )
        out.append(resample_to_source_rate(full, window) if window else full)
    return out


def write_sample_amc(
    paths: Sequence, samples_rad: np.ndarray, dataset: Dataset, skeleton, *, source_rate: bool,
    note: str,
) -> None:  # fmt: skip
    """Write samples (n, T, D) radians as AMC files, one per path."""
    from aedmp.experiments.amc_export import window_frames_of, write_frames_amc

    frames = full_frames(samples_rad, dataset, source_rate=source_rate)
    if len(frames) != len(paths):
        raise ValueError(f"{len(frames)} samples for {len(paths)} files")
    rate = "resampled to 120 Hz" if source_rate and window_frames_of(dataset) else "dataset grid"
    for k, (path, full) in enumerate(zip(paths, frames)):
        write_frames_amc(
            path,
            full,
            dataset.all_channels,
            skeleton,
            comments=[
                f"aedmp sample {k} of {len(paths)}: {note}",
                f"root and non-modelled channels at the training frames' mean; {rate}",
            ],
        )
