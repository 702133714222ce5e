"""VAE-DMP judged like the rest: Table I rows and the movements it samples
(``aedmp.models.vaedmp``).

Table I (:func:`evaluate_vaedmp`)
---------------------------------
As :func:`aedmp.experiments.table1.evaluate_learned_model` for AE-DMP: the model's own
decoded DMP rollout of the evaluated demonstration, with ε = 0 (the latent mean); under
``walking_model`` (the checkpoint was trained on another dataset) a DMP is fitted by least
squares to the encoded mean of the mapped sequence and its rollout decoded.

Movement samples (:func:`sampling_model`, :class:`GaussianPrior`)
-----------------------------------------------------------------
Each training demonstration i is a point θ_i = (w_i, y0_i, ẏ0_i, g_i − y0_i) in the space of
its DMP: forcing weights (k × K), start, initial velocity and goal offset (k each). The
initial velocity is part of it because every demonstration starts mid-stride: without it
every sample would start at rest. The Gaussian prior over them has the demonstrations' mean
and sample covariance (ddof = 1). With N demonstrations in P = k(K + 3) ≥ N dimensions the
covariance has rank ≤ N − 1: the Gaussian lives on the affine span of the demonstrations
and is sampled through its SVD factor, θ = θ̄ + Vᵀ diag(s / √(N − 1)) u, u ~ N(0, I)
(nothing is added outside the span, so there is no ridge to choose).

Samples are drawn from the predictive of :mod:`aedmp.experiments.vaedmp_calibration` with
nothing observed (that prior, the mixture over demonstrations, the latent and the
observation noise, each switchable), for three models of the same training demonstrations:

* ``vaedmp``: the model's weights; y0, ẏ0, g of the encoder's mean trajectory; decoded
  with the VAE decoder;
* ``aedmp``: AE-DMP's weights; y0, ẏ0, g of its encoder (eval mode); its decoder (no
  latent posterior);
* ``joint_dmp``: a DMP per joint channel of the normalised joint-space demonstration
  (least squares, the Table I baseline; :class:`JointSpaceDMP`) — θ in k = 50 dimensions,
  no decoder, no latent posterior.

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
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from aedmp.data.preprocess import Dataset
from aedmp.experiments.metrics import mean_squared_jerk
from aedmp.experiments.table1 import evaluated_input, learned_evaluation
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

    idx, space, x = evaluated_input(dataset, eval_trial, reference)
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
    return learned_evaluation(dataset, idx, space, out)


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


class JointSpaceDMP:
    """The joint-space DMP as a model the predictive reads (identity codec): one DMP per
    channel of the normalised demonstrations x (N, T, d), weights by least squares."""

    def __init__(self, x: torch.Tensor, dmp: DMPSettings):
        self.dmp = LatentDMPLayer(x.shape[1], dmp)
        self.forcing_weights = self.dmp.fit_weights(x)

    def eval(self) -> JointSpaceDMP:
        return self

    def reconstruct(self, x: torch.Tensor, demo_index: torch.Tensor) -> dict:
        """Each demonstration's own DMP rollout (B, T, d): latent = x, no decoder."""
        w, layer = self.forcing_weights[demo_index], self.dmp
        roll = layer.rollout(w, x[:, 0], x[:, -1], layer.initial_velocity(x))
        return {"latent": x, "latent_rollout": roll, "reconstruction": roll}


def sampling_model(kind: str, checkpoint: dict | None, dataset: Dataset, dmp: DMPSettings):
    """The model of ``kind`` (:data:`PRIOR_MODELS`) on the training ``dataset`` (whose
    sequences, in order, the checkpoint was trained on; none for ``joint_dmp``)."""
    if kind == "joint_dmp":
        return JointSpaceDMP(torch.as_tensor(dataset.sequences, dtype=torch.float64), dmp)
    from aedmp.experiments.amc_export import check_trained_on
    from aedmp.models.training import aedmp_from_checkpoint
    from aedmp.models.vaedmp import vaedmp_from_checkpoint

    build = {"vaedmp": vaedmp_from_checkpoint, "aedmp": aedmp_from_checkpoint}
    if kind not in build:
        raise ValueError(f"unknown model {kind!r}; expected one of {PRIOR_MODELS}")
    if checkpoint.get("kind") != kind:
        raise ValueError(f"expected a {kind} checkpoint, got kind {checkpoint.get('kind')!r}")
    check_trained_on(checkpoint, dataset, f"the {kind} model")
    model = build[kind](checkpoint)
    if model.forcing_weights.shape[0] != dataset.sequences.shape[0]:
        raise ValueError(
            f"the {kind} model has {model.forcing_weights.shape[0]} demonstrations, "
            f"{dataset.name!r} {dataset.sequences.shape[0]} sequences"
        )
    return model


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
