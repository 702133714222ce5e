r"""Does AE-DMP generalise better than a DMP in joint space? (issue 11)

The paper claims that DMPs "generalise well" in AE-DMP's latent space and "do not
generalise well" in joint space. Three measurements turn the claim into numbers, every
model side by side, nothing tuned on a held-out trial.

1. Held-out representation (leave one trial out)
------------------------------------------------
Fold ``h`` of a movement: every model is trained on the movement's other trials only
(normalisation included: :func:`aedmp.data.preprocess.select_trials`), then represents the
held-out sequence ``x`` (normalised with the fold's map) by its own fitting procedure:

* ``dmp``: a DMP per joint channel, least squares (eq. 8) on the held-out sequence
  itself: the "per-trial DMP fit (no generalisation)", a reference that sees the trial.
* ``dmp_mean_weights`` / ``dmp_nearest_weights``: joint-space DMPs that must generalise:
  the held-out trial's start, initial velocity and goal, the forcing weights of the fold's
  training demonstrations (their mean / the demonstration of nearest start pose).
* ``pca_dmp``: PCA of the fold's training frames; a least-squares DMP per component of
  ``x``'s scores; back through the PCA.
* ``noninteg``: the fold's autoencoder (trained alone); least-squares DMP of ``x``'s
  encoding; decoded.
* ``aedmp``: the fold's jointly trained AE-DMP, encoder and decoder frozen: ``x``'s
  encoding gives least-squares weights ``w``, start ``y0 = y[0]``, goal ``g = y[T-1]``
  (and ``v0``, kept), then ``w, y0, g`` are refined by gradient descent (Adam,
  ``refine_steps`` at ``refine_lr``) on the joint-space error ``‖x − g_θ'(ỹ(w, y0, g))‖²``
  through the frozen decoder.
* ``noninteg_refined`` (ablation): the same refinement with the non-integrated
  autoencoder, so that what the refinement buys can be told from what joint training buys.
* ``vaedmp``: the fold's VAE-DMP (:mod:`aedmp.models.vaedmp`) by AE-DMP's procedure:
  ``x`` encoded by the posterior MEAN, least-squares ``w``, ``y0``, ``g`` of that encoding,
  refined the same way through the frozen decoder (the model's own weights give ``σ_w``).

Every refinement runs in whitened coordinates ``p = p_LS + σ_p u`` (``u`` starts at 0),
``σ_p`` the spread of that parameter over the training demonstrations (the model's own
weights for AE-DMP; the latent SD over the training frames for ``y0`` and ``g``), so one
learning rate suits weights of size ~100 and latent positions of size ~1.

Error: MSE (rad²) of the representation against ``x`` over all frames and joints; per fold
the mean over the fold models' seeds (``generalisation.fold_seeds``); per model and
movement the mean ± SD over folds.

2. Goal changes that stay human
-------------------------------
The models of Table I (trained on every demonstration of the movement) do the same task:
from demonstration ``i``'s start reach the final pose of demonstration ``j = i + 1 (mod
N)``, and intermediate goals, fractions ``a`` of the way. Joint-space DMP: the goal
``(1 − a) x_i[T−1] + a x_j[T−1]``; PCA-DMP / non-integrated / AE-DMP: the same
interpolation between the latent goal of ``i`` and the projection / encoding of
``x_j[T−1]`` (VAE-DMP: the posterior mean of both). Start, initial velocity and weights
are demonstration ``i``'s (the least-squares ones; AE-DMP's and VAE-DMP's own trained
ones). Measures of each generated movement:

* goal error: RMS over joints (rad) of the last frame minus the target pose
  ``(1 − a) x_i[T−1] + a x_j[T−1]`` (at ``a = 1`` the other demonstration's final pose);
* distance to the nearest training pose: per frame, the smallest RMS-over-joints distance
  (rad) to any frame of any training demonstration; mean over frames (0 for a training
  demonstration itself);
* out of range: the fraction of (frame, joint) values outside the range ``[min, max]``
  that joint takes over the training frames (0 for a training demonstration);
* foot penetration: forward kinematics of the generated joints on the source
  demonstration's root trajectory (the root is not modelled); the floor is the lowest toe
  height (``ltoes``/``rtoes`` end points) over every frame of every demonstration;
  penetration = mean over frames of how far the lower toe is below the floor, in cm
  (ASF length units × 2.54 / 0.45), and the fraction of frames below it;
* foot skating: mean horizontal speed (cm/s) of a toe over the frame pairs in which it is
  in contact (both frames within ``contact_cm`` of the floor);
* mean squared jerk of the joint trajectory (rad/s³)² (:func:`mean_squared_jerk`).

3. Missing section of an unseen trial, done properly (MAP)
---------------------------------------------------------
In every fold the held-out trial's first ``n_obs`` frames are observed and the other
``T − n_obs`` filled. The unseen trial's DMP weights ``w`` and goal offset ``δ = g − y0``
(``y0``, ``v0`` from the encoded observation) are the MAP estimate under a Gaussian prior
over the training demonstrations' weights and goal offsets (diagonal: per-parameter mean
and SD over the demonstrations; with the paper's forcing the DMP translates with
``(y0, g)``, so the offset, not the absolute goal, is what the demonstrations share):

    minimise  Σ_{t < n_obs} ‖x_t − dec(ỹ_t(w, y0 + δ))‖²  +  β Σ_p ((p − μ_p) / σ_p)²

(whitened as above, started at the prior mean; ``map_steps`` Adam steps). ``β = ∞`` is
the prior mean's rollout (:func:`map_fill` returns it exactly). ``β`` is chosen per fold
and model from ``map_strengths`` ∪ {∞} by leave-one-out cross-validation on the fold's
training trials only: each training demonstration in turn is the "unseen" one, its prior
from the others, the error of its filled frames averaged. (The fold's networks have seen
those demonstrations, so the validation errors are optimistic; the prior never contains
the demonstration being filled.) ``aedmp_map`` uses the frozen AE-DMP decoder and its own
trained weights; ``pca_map`` the same in the fold's PCA space (least-squares weights of
the training scores). Beside them: the III-E recipes (``aedmp_nearest_shifted``, ...) and
baselines (hold last pose, joint-space DMP continuation, nearest training copy) of
:mod:`aedmp.experiments.missing_section`, on the same folds. ``aedmp_cv`` (III-E held
out): in each fold the recipe of :data:`IIIE_RECIPES` with the lowest leave-one-out error
over the fold's training trials (mean over the fold's seeds; MAP with its cross-validated
prior), applied to the held-out trial.

Verdicts
--------
Every held-out claim is :func:`fold_verdict`: per fold the mean over its seeds, an exact
two-sided sign test over the folds and a seeded bootstrap interval of the geometric-mean
error ratio; the verdict states n (folds, seeds), p and the interval.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from aedmp.data.preprocess import Dataset, Normaliser, take_sequences
from aedmp.dmp import DMPSettings
from aedmp.experiments.amc_export import embed
from aedmp.experiments.metrics import mean_sd, mean_squared_jerk
from aedmp.experiments.missing_section import METHODS as MISSING_SECTION_METHODS
from aedmp.experiments.missing_section import dmp_parameters, run_missing_section
from aedmp.experiments.verdict_statistics import (
    DEFAULT_VERDICT_SETTINGS,
    VerdictSettings,
    fold_verdict,
    from_config,
)
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.models.engine import StackedOptimizer

#: The held-out models (part 1) and how the held-out tables and figures name each. The joint-space DMP fitted to the
#: held-out trial itself sees that trial: a per-trial fit, not a generalisation.
HELDOUT_LABELS = {
    "dmp": "per-trial DMP fit (no generalisation)",
    "dmp_mean_weights": "joint-space DMP, training mean weights",
    "dmp_nearest_weights": "joint-space DMP, nearest-start training weights",
    "pca_dmp": "PCA-DMP",
    "noninteg": "non-integrated",
    "noninteg_refined": "non-integrated + refinement",
    "aedmp": "AE-DMP",
    "vaedmp": "VAE-DMP",
}
HELDOUT_MODELS = tuple(HELDOUT_LABELS)
GOAL_MODELS = ("dmp", "pca_dmp", "noninteg", "aedmp", "vaedmp")
#: III-E held out: the recipe chosen by cross-validation on each fold's training trials
#: (``aedmp_cv``) against these baselines.
IIIE_BASELINES = ("hold_last_pose", "joint_dmp", "nearest_copy")
#: Part 3's methods: the cross-validated recipe, the MAP fills, the III-E recipes of
#: :mod:`aedmp.experiments.missing_section` and its baselines.
MISSING_METHODS = (
    "aedmp_cv",
    "aedmp_map",
    "pca_map",
    *(f"aedmp_{m}" for m in MISSING_SECTION_METHODS),
    *IIIE_BASELINES,
)
TOE_JOINTS = ("ltoes", "rtoes")
INCH_CM = 2.54


@dataclass(frozen=True)
class FitSettings:
    """Gradient-descent fits through a frozen decoder (config ``generalisation``)."""

    refine_steps: int = 300
    refine_lr: float = 0.05
    map_steps: int = 300
    map_lr: float = 0.05
    map_strengths: tuple[float, ...] = (0.0, 0.01, 0.1, 1.0, 10.0, 100.0)
    map_shrinkages: tuple[float, ...] = (1.0,)

    from_mapping = classmethod(from_config)


# ----------------------------------------------------------------------------- decoders


def stacked_decoder(autoencoders: Sequence) -> Callable[[torch.Tensor], torch.Tensor]:
    """The decoders of M autoencoders as one batched map ``(M, ..., k) -> (M, ..., d)``
    (the tied decoder of :class:`TiedDenoisingAutoencoder`, frozen)."""
    n_layers = len(autoencoders[0].weights)
    weights = [
        torch.stack([ae.weights[i].detach() for ae in autoencoders]) for i in range(n_layers)
    ]
    biases = [
        torch.stack([ae.decoder_biases[i].detach() for ae in autoencoders]) for i in range(n_layers)
    ]

    def decode(y: torch.Tensor) -> torch.Tensor:
        g = y.reshape(y.shape[0], -1, y.shape[-1])  # (M, rows, k): one batched product per layer
        for w, b in zip(reversed(weights), reversed(biases)):
            g = torch.tanh(torch.baddbmm(b[:, None, :], g, w))
        return g.reshape(*y.shape[:-1], g.shape[-1])

    return decode


def linear_decoder(components: np.ndarray, means: np.ndarray) -> Callable:
    """PCA back-projections of M models, ``scores (M, ..., k) -> (M, ..., d)``;
    ``components`` (M, k, d), ``means`` (M, d)."""
    c = torch.as_tensor(np.asarray(components), dtype=torch.float64)
    mu = torch.as_tensor(np.asarray(means), dtype=torch.float64)

    def decode(y: torch.Tensor) -> torch.Tensor:
        g = torch.baddbmm(mu[:, None, :], y.reshape(y.shape[0], -1, y.shape[-1]), c)
        return g.reshape(*y.shape[:-1], g.shape[-1])

    return decode


# ------------------------------------------------------------------ fits through a decoder


def fit_through_decoder(
    decode: Callable,
    layer: LatentDMPLayer,
    target: torch.Tensor,
    n_fit: int,
    base: Mapping[str, torch.Tensor],
    n_free: int,
    unpack: Callable[[torch.Tensor], dict],
    *,
    strength: torch.Tensor | None = None,
    steps: int,
    lr: float,
) -> dict:
    """Fit the free DMP parameters of M × B independent problems to ``target`` frames
    ``0 .. n_fit-1`` through a frozen ``decode``.

    ``base``: ``w`` (M, B, k, K), ``y0``, ``goal``, ``v0`` (M, B, k); the free parameters
    are whitened coordinates ``u`` (M, B, ``n_free``) starting at 0, and the parameters
    ``base[name] + unpack(u)[name]`` (``unpack`` applies the scales, or a prior's
    square-root covariance). ``target`` (M, B, T, d) normalised. ``strength`` (M, B): β of
    the prior term ``β Σ u²`` (None: no prior); a problem with ``β = ∞`` keeps ``u = 0``
    (the prior mean). Adam on the summed loss: each problem gets its own gradient and Adam
    acts elementwise, so the problems stay independent. Returns the fitted parameters, the
    decoded rollout (M, B, T, d) and the data term (M, B) before and after.
    """
    m, b = target.shape[:2]
    if strength is None:
        strength = torch.zeros(m, b, dtype=target.dtype)
    strength = torch.as_tensor(strength, dtype=target.dtype).expand(m, b)
    active = torch.isfinite(strength).to(target.dtype)[..., None]
    weight = torch.where(torch.isfinite(strength), strength, torch.zeros_like(strength))
    u = torch.zeros(m, b, n_free, dtype=target.dtype, requires_grad=True)

    def current() -> dict:
        return {
            **base,
            **{name: base[name] + delta for name, delta in unpack(active * u).items()},
        }

    def terms(p: Mapping, every_frame: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        roll = layer.rollout(p["w"], p["y0"], p["goal"], p["v0"])
        z = decode(roll if every_frame else roll[:, :, :n_fit])  # only fitted frames decoded
        data = ((target[:, :, :n_fit] - z[:, :, :n_fit]) ** 2).sum(dim=(-1, -2))
        return data, ((active * u) ** 2).sum(-1), z

    with torch.no_grad():
        data0, prior0, _ = terms(current())
        best_loss = data0 + weight * prior0
        best_u = u.detach().clone()
    if steps > 0 and bool(active.any()):
        opt = StackedOptimizer("adam", [u], lr, int(steps))
        for step in range(int(steps) + 1):  # the last pass only scores the final iterate
            data, prior, _ = terms(current())
            per_problem = data + weight * prior
            with torch.no_grad():  # keep every problem's best iterate (Adam may overshoot)
                better = per_problem < best_loss
                best_loss = torch.where(better, per_problem, best_loss)
                best_u = torch.where(better[..., None], u.detach(), best_u)
            if step == int(steps):
                break
            u.grad = None
            per_problem.sum().backward()
            opt.step([u.grad])
            opt.end_epoch(step)
    with torch.no_grad():
        u.copy_(best_u)
        p = {k: v.detach() for k, v in current().items()}
        data1, _, z = terms(p, every_frame=True)
    return {"params": p, "decoded": z.detach(), "data_before": data0, "data_after": data1}


def _spread(x: torch.Tensor, dim: int = 0) -> torch.Tensor:
    """SD over ``dim`` (ddof 1 where there are 2+ samples), floored so that no whitened
    coordinate is infinite: at least 1e-6 of the largest SD (and 1e-12)."""
    sd = x.std(dim=dim, unbiased=x.shape[dim] > 1) if x.shape[dim] > 1 else torch.zeros_like(x[0])
    floor = max(float(sd.max()) * 1e-6, 1e-12) if sd.numel() else 1e-12
    return sd.clamp_min(floor)


# ------------------------------------------------------------------------------ spaces


@dataclass
class LatentModel:
    """One fold model's DMP space: its encoder (numpy/torch frames -> latent), the
    training demonstrations' latent trajectories and DMP weights, and the network whose
    decoder is frozen in the fits (None for PCA)."""

    encode: Callable[[torch.Tensor], torch.Tensor]
    train_latent: torch.Tensor  # (N, T, k)
    train_weights: torch.Tensor  # (N, k, K)
    network: object = None


def latent_model(family: str, member, train_x: np.ndarray, layer: LatentDMPLayer) -> LatentModel:
    """The DMP space of one trained model of ``family`` (eval mode) on its training
    demonstrations ``train_x`` (N, T, d) normalised: an AE-DMP's autoencoder and its own
    forcing weights (``"aedmp"``); a VAE-DMP's VAE, which encodes by the posterior mean (no
    sampling), and its own weights (``"vaedmp"``); otherwise the non-integrated autoencoder
    ``member`` itself, with the least-squares weights of its encoding."""
    network = (
        member.vae if family == "vaedmp" else member.autoencoder if family == "aedmp" else member
    )
    network.eval()

    def encode(x):
        z = network.encode(torch.as_tensor(x, dtype=torch.float64))
        return z[0] if family == "vaedmp" else z  # a VAE's (mean, log-variance): the mean

    with torch.no_grad():
        y = encode(train_x)
        own = family in ("aedmp", "vaedmp")
        w = member.forcing_weights.detach() if own else layer.fit_weights(y)
    return LatentModel(encode, y, w, network)


def pca_model(pca, train_x: np.ndarray, layer: LatentDMPLayer) -> LatentModel:
    def encode(x):
        return torch.as_tensor(pca.transform(np.asarray(x)), dtype=torch.float64)

    y = encode(train_x)
    with torch.no_grad():
        w = layer.fit_weights(y)
    return LatentModel(encode, y, w)


def refine_representation(
    models: Sequence[LatentModel],
    decode: Callable,
    layer: LatentDMPLayer,
    x: np.ndarray,
    settings: FitSettings,
    *,
    refine: bool = True,
) -> dict:
    """Represent sequences ``x`` (M, S, T, d) (normalised; model m's own ``x[m]``) in each
    model's latent DMP space: least squares on the encoding, then (``refine``) gradient
    descent on the joint-space error through the frozen decoder (module docstring, 1).
    Returns ``decoded`` (M, S, T, d) and the squared error before and after (M, S)."""
    xt = torch.as_tensor(np.asarray(x), dtype=torch.float64)
    with torch.no_grad():
        ys = torch.stack([mdl.encode(xt[k]) for k, mdl in enumerate(models)])  # (M, S, T, k)
        w = layer.fit_weights(ys)
        v0 = layer.initial_velocity(ys)
    base = {"w": w, "y0": ys[:, :, 0], "goal": ys[:, :, -1], "v0": v0}
    latent_sd = torch.stack(
        [_spread(mdl.train_latent.reshape(-1, mdl.train_latent.shape[-1])) for mdl in models]
    )[:, None]
    weight_sd = torch.stack([_spread(mdl.train_weights) for mdl in models])[:, None]
    k, n_kernels = w.shape[-2:]
    n_w = k * n_kernels

    def unpack(u: torch.Tensor) -> dict:  # whitened (M, S, kK + 2k) -> w, y0, goal changes
        return {
            "w": weight_sd * u[..., :n_w].reshape(*u.shape[:-1], k, n_kernels),
            "y0": latent_sd * u[..., n_w : n_w + k],
            "goal": latent_sd * u[..., n_w + k :],
        }

    return fit_through_decoder(
        decode,
        layer,
        xt,
        xt.shape[2],
        base,
        n_w + 2 * k,
        unpack,
        steps=settings.refine_steps if refine else 0,
        lr=settings.refine_lr,
    )


# ------------------------------------------------------------------------------ MAP fill


def gaussian_prior(weights: torch.Tensor, latent: torch.Tensor, shrinkage: float = 1.0) -> dict:
    """Gaussian over the demonstrations' forcing weights (N, k, K) and goal offsets
    ``y[T-1] − y[0]`` of their latent trajectories (N, T, k), as one vector of P = kK + k
    parameters: its mean (P,) and a square root ``A`` (P, P) of the covariance
    ``(1 − ρ) S + ρ diag(S)`` (S the sample covariance, ρ = ``shrinkage``: 1 = diagonal,
    0 = the demonstrations' span only), so that ``θ = mean + A u`` with ``u ~ N(0, I)``.
    At ρ = 1 ``A`` is diagonal and returned as its diagonal (P,): ``A u`` is then ``A * u``,
    the same numbers as the (P, P) product without its P² − P multiplications by zero."""
    offsets = latent[:, -1] - latent[:, 0]
    theta = torch.cat([weights.reshape(weights.shape[0], -1), offsets], dim=1)  # (N, P)
    mean = theta.mean(0)
    sd = _spread(theta)
    if shrinkage >= 1.0 or theta.shape[0] < 2:
        root = sd
    else:
        centred = (theta - mean) / sd  # correlation form: shrink towards the identity
        corr = centred.T @ centred / (theta.shape[0] - 1)
        corr = (1.0 - shrinkage) * corr + shrinkage * torch.eye(corr.shape[0], dtype=corr.dtype)
        values, vectors = torch.linalg.eigh(corr)
        values = values.clamp_min(float(values.max()) * 1e-12)
        root = sd[:, None] * (vectors * values.sqrt())
    return {"mean": mean, "root": root, "n_weights": weights.shape[1] * weights.shape[2]}


def map_fill(
    decode: Callable,
    layer: LatentDMPLayer,
    observed_latent: torch.Tensor,
    observed_x: torch.Tensor,
    prior: Mapping[str, torch.Tensor],
    strength: torch.Tensor,
    n_frames: int,
    settings: FitSettings,
) -> dict:
    """MAP fill of M × B problems (module docstring, 3).

    ``observed_latent`` (M, B, n, k) the encoded observed frames, ``observed_x`` (M, B, n,
    d) those frames (normalised), ``prior``: ``mean`` (M, B, P) and ``root`` (M, B, P, P)
    of :func:`gaussian_prior` (``root`` (M, B, P) where diagonal), ``strength`` (M, B) β
    (∞ = the prior mean's rollout).
    Returns ``decoded`` (M, B, n_frames, d) and the parameters.
    """
    n = observed_latent.shape[-2]
    if n < 4:
        raise ValueError(f"need at least 4 observed frames for the initial velocity, got {n}")
    if n >= n_frames:
        raise ValueError(f"{n} observed frames leave nothing to fill in {n_frames}")
    y0 = observed_latent[..., 0, :]
    v0 = layer.initial_velocity(observed_latent)
    k, n_kernels = y0.shape[-1], layer.n_kernels
    mean, root = prior["mean"], prior["root"]  # (M, B, P), (M, B, P[, P])

    def unpack(theta: torch.Tensor) -> dict:  # (..., P) -> weights (..., k, K), goal offset
        return {
            "w": theta[..., : k * n_kernels].reshape(*theta.shape[:-1], k, n_kernels),
            "goal": theta[..., k * n_kernels :],
        }

    start = unpack(mean)
    base = {"w": start["w"], "y0": y0, "goal": y0 + start["goal"], "v0": v0}
    pad = torch.zeros(
        *observed_x.shape[:2], n_frames - n, observed_x.shape[-1], dtype=observed_x.dtype
    )
    target = torch.cat([observed_x, pad], dim=2)
    grid = LatentDMPLayer(n_frames, layer.settings) if n_frames != layer.n_steps else layer
    return fit_through_decoder(
        decode,
        grid,
        target,
        n,
        base,
        mean.shape[-1],
        lambda u: unpack(root * u if root.ndim == u.ndim else (root @ u[..., None])[..., 0]),
        strength=strength,
        steps=settings.map_steps,
        lr=settings.map_lr,
    )


def map_cross_validation(
    models: Sequence[LatentModel],
    decode: Callable,
    layer: LatentDMPLayer,
    train_x: np.ndarray,
    scale_rad: np.ndarray,
    n_obs: int,
    settings: FitSettings,
) -> dict:
    """The prior per model, by leave-one-out on the training demonstrations ``train_x``
    (M, N, T, d) (model m's own, normalised; ``scale_rad`` (M, d) maps errors to radians):
    each demonstration in turn is filled from its first ``n_obs`` frames with the prior of
    the others, for every candidate (shrinkage ρ, strength β) of ``map_shrinkages`` ×
    (``map_strengths`` ∪ {∞}). Returns the candidates, the mean validation MSE (rad²) per
    model and candidate (M, C) and the chosen candidate per model."""
    strengths = [*settings.map_strengths, math.inf]
    x = torch.as_tensor(np.asarray(train_x), dtype=torch.float64)
    n_demo, n_frames = x.shape[1], x.shape[2]
    if n_demo < 2:
        raise ValueError("cross-validation needs at least 2 training demonstrations")
    m, g = len(models), len(strengths)
    scale = torch.as_tensor(np.asarray(scale_rad), dtype=torch.float64)[:, None, None]
    observed_latent = torch.stack([mdl.train_latent[:, :n_obs] for mdl in models]).repeat(
        1, g, 1, 1
    )
    observed_x = x[:, :, :n_obs].repeat(1, g, 1, 1)
    # problems: strength-major, then demonstration: index = s * N + i
    strength = (
        torch.tensor(strengths, dtype=torch.float64).repeat_interleave(n_demo)[None].expand(m, -1)
    )
    others = [[j for j in range(n_demo) if j != i] for i in range(n_demo)]
    candidates, curves = [], []
    for shrinkage in settings.map_shrinkages:
        priors = [  # model -> demonstration left out -> its prior from the others
            [gaussian_prior(mdl.train_weights[o], mdl.train_latent[o], shrinkage) for o in others]
            for mdl in models
        ]
        prior = {
            k: torch.stack([torch.stack([p[k] for p in per_demo]) for per_demo in priors]).repeat(
                1, g, *([1] * priors[0][0][k].ndim)
            )
            for k in ("mean", "root")
        }
        out = map_fill(
            decode, layer, observed_latent, observed_x, prior, strength, n_frames, settings
        )
        err = (((out["decoded"] - x.repeat(1, g, 1, 1)) * scale) ** 2)[:, :, n_obs:]
        curves.append(err.mean(dim=(-1, -2)).reshape(m, g, n_demo).mean(-1))
        candidates += [(float(shrinkage), float(b)) for b in strengths]
    curve = torch.cat(curves, dim=1)
    chosen = [candidates[int(k)] for k in curve.argmin(-1)]
    return {"candidates": candidates, "validation_mse": curve.numpy(), "chosen": chosen}


# --------------------------------------------------------------------- plausibility measures


def nearest_pose_distance(frames_rad: np.ndarray, train_frames_rad: np.ndarray) -> np.ndarray:
    """Per frame of ``frames_rad`` (T, d): the smallest RMS-over-joints distance (rad) to
    any row of ``train_frames_rad`` (n, d). Shape (T,)."""
    a = np.asarray(frames_rad, dtype=np.float64)
    b = np.asarray(train_frames_rad, dtype=np.float64)
    out = np.empty(a.shape[0])
    for start in range(0, a.shape[0], 16):  # exact differences (a frame equal to a pose gives 0)
        chunk = a[start : start + 16]
        out[start : start + 16] = ((chunk[:, None] - b[None]) ** 2).mean(-1).min(1)
    return np.sqrt(out)


def outside_range(frames_rad: np.ndarray, low: np.ndarray, high: np.ndarray) -> dict:
    """Fraction of (frame, joint) values of (T, d) outside ``[low, high]``, overall and per
    joint (d,)."""
    x = np.asarray(frames_rad, dtype=np.float64)
    out = (x < low) | (x > high)
    return {"fraction": float(out.mean()), "per_channel": out.mean(axis=0)}


def cm_per_unit(skeleton) -> float:
    """Centimetres per ASF length unit (CMU ``length 0.45``: 1/0.45 inch)."""
    return INCH_CM / float(skeleton.units.get("length", 1.0))


def toe_positions(skeleton, all_channels: Sequence[str], full_frames_rad: np.ndarray) -> np.ndarray:
    """World positions (..., 2, 3) of the left and right toe end points (ASF units; y up)."""
    from aedmp.data.amc import channel_layout
    from aedmp.data.skeleton import embed_channels, forward_kinematics, joint_names

    layout = list(channel_layout(skeleton))
    frames = embed_channels(np.asarray(full_frames_rad), list(all_channels), layout)
    positions = forward_kinematics(skeleton, layout, frames)
    names = joint_names(skeleton)
    return positions[..., [names.index(j) for j in TOE_JOINTS], :]


def foot_contact_measures(
    toes: np.ndarray, floor: float, *, cm_per_unit: float, contact_cm: float, dt: float
) -> dict:
    """Penetration and skating of one movement's toes (T, 2, 3) (ASF units).

    ``penetration_cm``: mean over frames of ``max(0, floor − lower toe height)`` in cm;
    ``below_floor_fraction``: frames whose lower toe is below the floor; ``skating_cm_s``:
    mean horizontal (x, z) speed of a toe over the frame pairs where it is within
    ``contact_cm`` of the floor in both frames (0 when never in contact)."""
    toes = np.asarray(toes, dtype=np.float64)
    height_cm = (toes[..., 1] - floor) * cm_per_unit  # (T, 2)
    depth = np.clip(-height_cm.min(axis=1), 0.0, None)
    contact = height_cm < contact_cm
    both = contact[1:] & contact[:-1]  # (T-1, 2)
    step = np.linalg.norm(np.diff(toes[..., [0, 2]], axis=0), axis=-1) * cm_per_unit / dt
    return {
        "penetration_cm": float(depth.mean()),
        "penetration_max_cm": float(depth.max()),
        "below_floor_fraction": float((depth > 0).mean()),
        "skating_cm_s": float(step[both].mean()) if both.any() else 0.0,
        "contact_fraction": float(both.mean()),
    }


@dataclass
class PlausibilityReference:
    """What a generated movement of one dataset is compared with: the training frames
    (rad, d channels), their per-channel ``low`` and ``high`` over those frames, the floor
    (the lowest toe height over every frame of every demonstration), the skeleton and the
    frame layout."""

    train_frames: np.ndarray
    low: np.ndarray
    high: np.ndarray
    floor: float
    skeleton: object
    channels: list
    all_channels: list
    cm_per_unit: float
    contact_cm: float
    dt: float

    @classmethod
    def of(cls, dataset: Dataset, skeleton, *, contact_cm: float, dt: float):
        frames = dataset.radians.reshape(-1, dataset.radians.shape[-1])
        toes = toe_positions(skeleton, dataset.all_channels, dataset.full_radians)
        return cls(
            frames,
            frames.min(axis=0),
            frames.max(axis=0),
            float(toes[..., 1].min()),
            skeleton,
            list(dataset.channels),
            list(dataset.all_channels),
            cm_per_unit(skeleton),
            float(contact_cm),
            float(dt),
        )

    def full_frames(self, joints_rad: np.ndarray, source_full: np.ndarray) -> np.ndarray:
        """The modelled joints (T, d) put into a source movement's full frames (T, 62)."""
        return embed(source_full, self.all_channels, joints_rad, self.channels)

    def measure(self, joints_rad: np.ndarray, source_full: np.ndarray) -> dict:
        """Every plausibility measure of one movement (T, d) on a source's root (T, 62)."""
        toes = toe_positions(
            self.skeleton, self.all_channels, self.full_frames(joints_rad, source_full)
        )
        return {
            "nearest_pose_rad": float(nearest_pose_distance(joints_rad, self.train_frames).mean()),
            "outside_range_fraction": outside_range(joints_rad, self.low, self.high)["fraction"],
            **foot_contact_measures(
                toes,
                self.floor,
                cm_per_unit=self.cm_per_unit,
                contact_cm=self.contact_cm,
                dt=self.dt,
            ),
            "msj": mean_squared_jerk(joints_rad, self.dt),
        }


# --------------------------------------------------------------------------- experiments


def fold_test_set(full: Dataset, fold: Dataset, trial: str) -> Dataset:
    """The held-out trial's sequences of ``full`` in the fold's normalisation."""
    if trial in fold.sequence_trials:
        raise ValueError(f"fold {fold.name!r} trains on its held-out trial {trial}")
    normaliser = Normaliser(fold.offset, fold.scale)
    name = f"{full.name}_heldout_{trial}"
    return take_sequences(
        full, full.sequences_of(trial), name, normaliser, {"test_trials": [trial]}
    )


def _mse_rad(test: Dataset, pred_norm: np.ndarray, frames: slice = slice(None)) -> float:
    truth = test.radians[:, frames]
    pred = test.to_radians(np.asarray(pred_norm))[..., frames, :]
    return float(((truth - pred) ** 2).mean())


def _heldout_errors(test: Dataset, preds_norm: Sequence[np.ndarray]) -> dict:
    """One model's held-out errors from its representations ``preds_norm`` (one per seed,
    each (S, T, d) normalised): ``per_seed`` MSE (rad²) and ``per_joint_mse``, channel ->
    MSE (rad², mean over seeds, sequences and frames; their mean is the error), from which
    a channel's share of the error is read (the glitch study)."""
    per_joint = np.mean(
        [
            ((test.radians - test.to_radians(np.asarray(p))) ** 2).mean(axis=(0, 1))
            for p in preds_norm
        ],
        axis=0,
    )
    return {
        "per_seed": [_mse_rad(test, p) for p in preds_norm],
        "per_joint_mse": dict(zip(test.channels, map(float, per_joint))),
    }


def _fold_tests(full: Dataset, folds: Mapping[str, Dataset], dmp: DMPSettings) -> tuple:
    """Every fold's test set (held-out trial -> Dataset), their DMP layer and an empty
    result per fold."""
    tests = {h: fold_test_set(full, fold, h) for h, fold in folds.items()}
    test_shapes = sorted({t.sequences.shape for t in tests.values()})
    train_shapes = sorted({f.sequences.shape for f in folds.values()})
    if len(test_shapes) != 1 or len(train_shapes) != 1:
        raise ValueError(
            f"folds of unequal shapes cannot be batched: test sets {test_shapes}, "
            f"training sets {train_shapes}"
        )
    layer = LatentDMPLayer(next(iter(tests.values())).sequences.shape[1], dmp)
    return tests, layer, {h: {} for h in folds}


def _with_mean_mse(out: dict) -> dict:
    """Each entry's ``mse``: the mean of its ``per_seed`` values."""
    for entries in out.values():
        for entry in entries.values():
            entry["mse"] = float(np.mean(entry["per_seed"]))
    return out


def training_dmp_baselines(
    train_x: np.ndarray, test_x: np.ndarray, layer: LatentDMPLayer
) -> dict[str, np.ndarray]:
    """Joint-space DMPs that must generalise: the held-out sequences ``test_x`` (S, T, d)
    (normalised) get their own start ``x[0]``, initial velocity and goal ``x[T-1]``, and
    forcing weights from the fold's training demonstrations ``train_x`` (N, T, d) only:

    * ``dmp_mean_weights``: the mean of the demonstrations' least-squares weights;
    * ``dmp_nearest_weights``: the weights of the demonstration whose start pose is nearest
      (squared distance of frame 0, normalised units).

    Returns name -> rollout (S, T, d), normalised."""
    train = torch.as_tensor(np.asarray(train_x), dtype=torch.float64)
    x = torch.as_tensor(np.asarray(test_x), dtype=torch.float64)
    with torch.no_grad():
        weights = layer.fit_weights(train)  # (N, d, K)
        y0, goal, v0 = x[:, 0], x[:, -1], layer.initial_velocity(x)
        nearest = ((y0[:, None] - train[None, :, 0]) ** 2).sum(-1).argmin(1)  # (S,)
        choices = {
            "dmp_mean_weights": weights.mean(0).expand(x.shape[0], -1, -1),
            "dmp_nearest_weights": weights[nearest],
        }
        return {name: layer.rollout(w, y0, goal, v0).numpy() for name, w in choices.items()}


def heldout_folds(
    full: Dataset,
    folds: Mapping[str, Dataset],
    autoencoders: Mapping[str, Sequence],
    aedmps: Mapping[str, Sequence],
    dmp: DMPSettings,
    n_components: int,
    settings: FitSettings,
    vaedmps: Mapping[str, Sequence] | None = None,
) -> dict:
    """Part 1 for every fold (held-out trial -> its fold's training set, the fold's
    autoencoders, AE-DMPs and, when given, VAE-DMPs, one per seed): fold -> model -> {mse
    (mean over seeds), per_seed, per_joint_mse, ...} (:func:`_heldout_errors`). The
    gradient-descent refinements of every (fold, seed) run as one batch per model."""
    from aedmp.experiments.table1 import fit_rollout_dmp
    from aedmp.models.pca import PCA

    tests, layer, out = _fold_tests(full, folds, dmp)
    names = list(folds)
    for h in names:
        test, fold = tests[h], folds[h]
        out[h]["dmp"] = _heldout_errors(test, [fit_rollout_dmp(test.sequences, dmp)])
        for name, rollout in training_dmp_baselines(fold.sequences, test.sequences, layer).items():
            out[h][name] = _heldout_errors(test, [rollout])
        pca = PCA(n_components).fit(fold.sequences.reshape(-1, fold.sequences.shape[-1]))
        rep = refine_representation(
            [pca_model(pca, fold.sequences, layer)],
            linear_decoder(pca.components_[None], pca.mean_[None]),
            layer,
            test.sequences[None],
            settings,
            refine=False,
        )
        out[h]["pca_dmp"] = _heldout_errors(test, [rep["decoded"][0].numpy()])
    families = {"noninteg": autoencoders, "noninteg_refined": autoencoders, "aedmp": aedmps}
    for name, fold_models in {**families, "vaedmp": vaedmps}.items():
        if fold_models is not None:
            refine = name != "noninteg"
            represented = represent_heldout(
                name, tests, folds, fold_models, layer, settings, refine=refine
            )
            for h in names:
                out[h][name] = represented[h]
    return _with_mean_mse(out)


def represent_heldout(
    family: str,
    tests: Mapping[str, Dataset],
    folds: Mapping[str, Dataset],
    fold_models: Mapping[str, Sequence],
    layer: LatentDMPLayer,
    settings: FitSettings,
    *,
    refine: bool = True,
) -> dict:
    """Part 1 for one model family: every fold's held-out sequences (``tests[h]``)
    represented by each of the fold's models (one per seed: autoencoders for the
    non-integrated families, AE-DMPs for ``"aedmp"``, VAE-DMPs for ``"vaedmp"``), all
    (fold, seed) fits as one batch. Returns fold -> {per_seed: MSE (rad²) per model,
    per_joint_mse, normalised_sse_before/after} (:func:`_heldout_errors`)."""
    owners = [h for h in folds for _ in fold_models[h]]
    models = [
        latent_model(family, m, folds[h].sequences, layer) for h in folds for m in fold_models[h]
    ]
    x = np.stack([tests[h].sequences for h in owners])
    decode = stacked_decoder([m.network for m in models])
    rep = refine_representation(models, decode, layer, x, settings, refine=refine)
    out = {}
    for h in folds:
        rows = [k for k, owner in enumerate(owners) if owner == h]
        out[h] = {
            **_heldout_errors(tests[h], [rep["decoded"][k].numpy() for k in rows]),
            "normalised_sse_before": [float(rep["data_before"][k].mean()) for k in rows],
            "normalised_sse_after": [float(rep["data_after"][k].mean()) for k in rows],
        }
    return out


#: The fill recipes of an unseen trial's missing section that cross-validation picks from.
IIIE_RECIPES = ("nearest_shifted", "nearest_absolute", "mean", "map")


def recipe_loo_fills(
    model, train_x: np.ndarray, n_obs: int, recipes: Sequence[str] | None = None
) -> dict:
    """Leave-one-out fills of each III-E recipe (default every one of
    :data:`aedmp.experiments.missing_section.METHODS`) on one fold model's training
    demonstrations ``train_x`` (N, T, d) (normalised): demonstration i is filled from its
    first ``n_obs`` frames with the other demonstrations (their latent trajectories and the
    model's own weights of them) as the recipe's training set. Returns recipe -> decoded
    rollouts (N, T, d), normalised. (The network has seen demonstration i, so the fills are
    optimistic for every recipe alike; no recipe sees i's own weights.)"""
    x = torch.as_tensor(np.asarray(train_x), dtype=torch.float64)
    n = x.shape[0]
    if n < 2:
        raise ValueError("recipe cross-validation needs at least 2 training demonstrations")
    model.eval()
    ae, layer = model.autoencoder, model.dmp
    weights = model.forcing_weights.detach()
    out = {}
    with torch.no_grad():
        demos = ae.encode(x)  # framewise: the observed frames' encoding is demos[i, :n_obs]
        for recipe in MISSING_SECTION_METHODS if recipes is None else recipes:
            params = []
            for i in range(n):
                others = [j for j in range(n) if j != i]
                params.append(
                    dmp_parameters(recipe, demos[i, :n_obs], demos[others], weights[others], layer)
                )
            roll = layer.rollout(
                *(torch.stack([p[k] for p in params]) for k in ("weights", "y0", "goal", "v0"))
            )
            out[recipe] = ae.decode(roll).numpy()
    return out


def recipe_loo_errors(model, train_x: np.ndarray, scale_rad: np.ndarray, n_obs: int) -> dict:
    """recipe -> (N,) MSE (rad²) over the filled frames and joints of each demonstration's
    :func:`recipe_loo_fills` (``scale_rad`` (d,) maps normalised units to radians)."""
    x = np.asarray(train_x, dtype=np.float64)
    scale = np.asarray(scale_rad, dtype=np.float64)
    return {
        recipe: (((fill - x) * scale)[:, n_obs:] ** 2).mean(axis=(-1, -2))
        for recipe, fill in recipe_loo_fills(model, x, n_obs).items()
    }


def choose_recipe(cv_per_seed: Sequence[Mapping[str, float]]) -> str:
    """The recipe of lowest mean (over a fold's seeds) cross-validation error; ties go to
    the earlier recipe of :data:`IIIE_RECIPES`."""
    recipes = [r for r in IIIE_RECIPES if all(r in cv for cv in cv_per_seed)]
    if not recipes:
        raise ValueError("no recipe has a cross-validation error for every seed")
    return min(recipes, key=lambda r: float(np.mean([cv[r] for cv in cv_per_seed])))


def missing_folds(
    full: Dataset,
    folds: Mapping[str, Dataset],
    aedmps: Mapping[str, Mapping[int, object]],
    dmp: DMPSettings,
    n_components: int,
    n_obs: int,
    settings: FitSettings,
) -> dict:
    """Part 3 for every fold: fold -> method -> {mse over the filled frames (rad²), per
    seed; for the MAP fills the cross-validated strength and validation curve}. The MAP
    fits (validation and test) of every (fold, seed) run as one batch per model family."""
    from aedmp.models.pca import PCA

    tests, layer, out = _fold_tests(full, folds, dmp)
    names = list(folds)
    for h in names:
        seeds = list(aedmps[h])
        metrics, _ = run_missing_section(
            folds[h], tests[h], aedmps[h], dmp, n_obs=n_obs, method="nearest_shifted"
        )
        for m in MISSING_SECTION_METHODS:
            out[h][f"aedmp_{m}"] = {
                "per_seed": [metrics["aedmp_per_seed"][str(s)][m]["mse"] for s in seeds]
            }
        for name, b in metrics["baselines"].items():
            out[h][name] = {"per_seed": [b["mse"]]}
    pcas = {
        h: PCA(n_components).fit(f.sequences.reshape(-1, f.sequences.shape[-1]))
        for h, f in folds.items()
    }
    families = {}  # name -> (the fold of each model, the models, their batched decoder)
    aedmp_models = [
        latent_model("aedmp", m, folds[h].sequences, layer)
        for h in names
        for m in aedmps[h].values()
    ]
    families["aedmp_map"] = (
        [h for h in names for _ in aedmps[h]],
        aedmp_models,
        stacked_decoder([m.network for m in aedmp_models]),
    )
    families["pca_map"] = (
        names,
        [pca_model(pcas[h], folds[h].sequences, layer) for h in names],
        linear_decoder(
            np.stack([pcas[h].components_ for h in names]), np.stack([pcas[h].mean_ for h in names])
        ),
    )
    for name, (own, models, decode) in families.items():
        train_x = np.stack([folds[h].sequences for h in own])
        scales = np.stack([folds[h].scale for h in own])
        cv = map_cross_validation(models, decode, layer, train_x, scales, n_obs, settings)
        x = torch.as_tensor(np.stack([tests[h].sequences for h in own]), dtype=torch.float64)
        m, s = x.shape[:2]
        with torch.no_grad():
            observed_latent = torch.stack(
                [mdl.encode(x[k, :, :n_obs]) for k, mdl in enumerate(models)]
            )
        priors = [
            gaussian_prior(mdl.train_weights, mdl.train_latent, cv["chosen"][k][0])
            for k, mdl in enumerate(models)
        ]
        if len({p["root"].ndim for p in priors}) > 1:  # diagonal and full roots: all full
            priors = [
                {**p, "root": torch.diag_embed(p["root"]) if p["root"].ndim == 1 else p["root"]}
                for p in priors
            ]
        prior = {
            key: torch.stack([p[key] for p in priors])[:, None].expand(m, s, *priors[0][key].shape)
            for key in ("mean", "root")
        }
        strength = torch.tensor([c[1] for c in cv["chosen"]], dtype=torch.float64)[:, None].expand(
            m, s
        )
        fill = map_fill(
            decode,
            layer,
            observed_latent,
            x[:, :, :n_obs],
            prior,
            strength,
            layer.n_steps,
            settings,
        )
        for h in names:
            rows = [k for k, owner in enumerate(own) if owner == h]
            out[h][name] = {  # the error of the filled frames n_obs.. only
                "per_seed": [
                    _mse_rad(tests[h], fill["decoded"][k].numpy(), slice(n_obs, None)) for k in rows
                ],
                "shrinkage": [cv["chosen"][k][0] for k in rows],
                "strength": [cv["chosen"][k][1] for k in rows],
                "validation_candidates": [list(c) for c in cv["candidates"]],
                "validation_mse": [cv["validation_mse"][k].tolist() for k in rows],
            }
    # III-E held out: the recipe of each fold chosen on its training trials only.
    for h in names:
        cv_per_seed = []
        for k, model in enumerate(aedmps[h].values()):
            errors = recipe_loo_errors(model, folds[h].sequences, folds[h].scale, n_obs)
            cv = {recipe: float(e.mean()) for recipe, e in errors.items()}
            cv["map"] = float(min(out[h]["aedmp_map"]["validation_mse"][k]))
            cv_per_seed.append(cv)
        recipe = choose_recipe(cv_per_seed)
        source = "aedmp_map" if recipe == "map" else f"aedmp_{recipe}"
        out[h]["aedmp_cv"] = {
            "per_seed": list(out[h][source]["per_seed"]),
            "recipe": recipe,
            "cv_mse_per_seed": cv_per_seed,
        }
    return _with_mean_mse(out)


def goal_movements(
    dataset: Dataset,
    autoencoders: Sequence,
    aedmps: Sequence,
    dmp: DMPSettings,
    n_components: int,
    fractions: Sequence[float],
    vaedmps: Sequence = (),
) -> dict:
    """Part 2's movements: model -> array (S, P, F, T, d) normalised, with S seeds (1 for
    the models without seeds), P pairs (each demonstration to the next, cyclic), F fractions; and the target
    poses (P, F, d) normalised. VAE-DMP (when ``vaedmps`` are given) encodes by the
    posterior mean: its latent goal is the mean of the target pose."""
    from aedmp.models.pca import PCA

    x = torch.as_tensor(dataset.sequences, dtype=torch.float64)
    n, n_frames = x.shape[0], x.shape[1]
    pairs = [(i, (i + 1) % n) for i in range(n)] if n > 1 else []  # source -> target
    src = [i for i, _ in pairs]
    dst = [j for _, j in pairs]
    a = torch.tensor(list(fractions), dtype=torch.float64)
    layer = LatentDMPLayer(n_frames, dmp)

    def interpolated(goal_src, goal_dst):  # (P, k) -> (P, F, k)
        return goal_src[:, None] + a[None, :, None] * (goal_dst - goal_src)[:, None]

    def roll(y, w):  # y (N, T, k) latent, w (N, k, K) -> (P, F, T, k)
        v0 = layer.initial_velocity(y)
        goals = interpolated(y[src, -1], y[dst, -1])
        f = len(fractions)
        return layer.rollout(
            w[src][:, None].expand(-1, f, -1, -1),
            y[src, 0][:, None].expand(-1, f, -1),
            goals,
            v0[src][:, None].expand(-1, f, -1),
        )

    out = {}
    with torch.no_grad():
        out["dmp"] = roll(x, layer.fit_weights(x))[None].numpy()
        pca = PCA(n_components).fit(dataset.sequences.reshape(-1, x.shape[-1]))
        scores = torch.as_tensor(pca.transform(dataset.sequences), dtype=torch.float64)
        out["pca_dmp"] = pca.inverse_transform(roll(scores, layer.fit_weights(scores)).numpy())[
            None
        ]
        for name, members in {"noninteg": autoencoders, "aedmp": aedmps, "vaedmp": vaedmps}.items():
            models = [latent_model(name, m, dataset.sequences, layer) for m in members]
            if models:  # one movement per seed
                out[name] = np.stack(
                    [
                        m.network.decode(roll(m.train_latent, m.train_weights)).numpy()
                        for m in models
                    ]
                )
        targets = interpolated(x[src, -1], x[dst, -1]).numpy()
    return {"movements": out, "targets": targets, "pairs": pairs}


def run_goal_generalisation(
    dataset: Dataset,
    autoencoders: Sequence,
    aedmps: Sequence,
    dmp: DMPSettings,
    *,
    n_components: int,
    fractions: Sequence[float],
    reference: PlausibilityReference,
    vaedmps: Sequence = (),
) -> tuple[list[dict], dict]:
    """Part 2 for one movement: one row per (model, seed, pair, fraction) with every
    measure, plus the demonstrations' own measures (model ``demonstration``, fraction
    ``None``); and the arrays of the stick-figure panel."""
    result = goal_movements(
        dataset, autoencoders, aedmps, dmp, n_components, fractions, vaedmps=vaedmps
    )
    trials = dataset.sequence_trials

    def row(model, seed, i, j, fraction, goal_error, q) -> dict:
        return {
            "model": model,
            "seed": seed,
            "source": trials[i],
            "target": trials[j],
            "fraction": fraction,
            "goal_error_rad": goal_error,
            **reference.measure(q, dataset.full_radians[i]),
        }

    rows = [
        row("demonstration", None, i, i, None, 0.0, dataset.radians[i])
        for i in range(dataset.sequences.shape[0])
    ]
    targets_rad = dataset.to_radians(result["targets"])
    for model, movements in result["movements"].items():
        joints = dataset.to_radians(movements)  # (S, P, F, T, d)
        for s in range(joints.shape[0]):
            for p, (i, j) in enumerate(result["pairs"]):
                for f, a in enumerate(fractions):
                    q = joints[s, p, f]
                    error = float(np.sqrt(((q[-1] - targets_rad[p, f]) ** 2).mean()))
                    rows.append(row(model, s, i, j, float(a), error, q))
    last = len(fractions) - 1
    panel = {
        "pair": np.asarray([trials[k] for k in result["pairs"][0]] if result["pairs"] else []),
        "fraction": np.asarray(fractions[last]),
        "models": np.asarray(list(result["movements"])),
    }
    if result["pairs"]:
        i, j = result["pairs"][0]
        for model, movements in result["movements"].items():
            panel[f"full_{model}"] = reference.full_frames(
                dataset.to_radians(movements[0, 0, last]), dataset.full_radians[i]
            )
        panel["full_source"] = dataset.full_radians[i]
        panel["full_target"] = dataset.full_radians[j]
    return rows, panel


def summarise_goal_rows(rows: Sequence[Mapping]) -> list[dict]:
    """Mean of every measure per (movement, model, fraction) over pairs and seeds."""
    measures = [
        k for k in rows[0] if k not in ("movement", "model", "seed", "source", "target", "fraction")
    ]
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault((r.get("movement"), r["model"], r["fraction"]), []).append(r)
    return [
        {
            **dict(zip(("movement", "model", "fraction"), key)),
            "n": len(rs),
            **{k: float(np.mean([r[k] for r in rs])) for k in measures},
        }
        for key, rs in groups.items()
    ]


def fold_summary(per_fold: Mapping[str, Mapping[str, Mapping]]) -> dict:
    """model -> mean ± SD over folds of the per-fold MSE, and the folds' values."""
    models = list(next(iter(per_fold.values())))
    out = {}
    for model in models:
        values = [per_fold[f][model]["mse"] for f in per_fold]
        mse, sd = mean_sd(values)
        out[model] = {
            "mse": mse,
            "sd_over_folds": sd,
            "n_folds": len(values),
            "per_fold": {f: float(per_fold[f][model]["mse"]) for f in per_fold},
            "per_fold_seeds": {
                f: [
                    float(v)
                    for v in per_fold[f][model].get("per_seed", [per_fold[f][model]["mse"]])
                ]
                for f in per_fold
            },
        }
    return out


# ------------------------------------------------------------------------------ verdicts

#: Part 2's measures, lower = more plausible / more accurate (name, label).
GOAL_MEASURES = (
    ("goal_error_rad", "goal error (rad, RMS over joints)"),
    ("nearest_pose_rad", "distance to the nearest training pose (rad)"),
    ("outside_range_fraction", "fraction of angles outside the training range"),
    ("penetration_cm", "foot penetration below the floor (cm)"),
    ("skating_cm_s", "foot skating (cm/s)"),
    ("msj", "mean squared jerk ((rad/s³)²)"),
)


def _fold_values(summary_entry: Mapping) -> Mapping:
    """fold -> per-seed errors of one model's summary (the seed means when no seeds kept)."""
    return summary_entry.get("per_fold_seeds") or summary_entry["per_fold"]


def _heldout_verdicts(
    models: Mapping, ours: str, settings: VerdictSettings, others: Sequence[str] | None = None
) -> dict:
    """``ours`` against every other model of one movement's held-out summary (or those of
    ``others`` it has) (:func:`fold_verdict`)."""
    return {
        other: fold_verdict(_fold_values(models[ours]), _fold_values(models[other]), settings)
        for other in (models if others is None else others)
        if other != ours and other in models
    }


def _goal_at_one(rows: Sequence[Mapping]) -> dict:
    """model -> summary row at the largest goal fraction (the other demonstration's goal)."""
    fractions = [x["fraction"] for x in rows if x["fraction"] is not None]
    if not fractions:
        return {}
    return {r["model"]: r for r in rows if r["fraction"] == max(fractions)}


def _goal_verdicts(at_one: Mapping, ours: str) -> dict:
    """measure -> other model -> is ``ours`` lower at the largest fraction?"""
    return {
        measure: {
            other: {
                "verdict": "holds" if at_one[ours][measure] < at_one[other][measure] else "fails",
                "ours": at_one[ours][measure],
                "theirs": at_one[other][measure],
            }
            for other in at_one
            if other != ours
        }
        for measure, _ in GOAL_MEASURES
    }


def verdicts(summary: Mapping, settings: VerdictSettings = DEFAULT_VERDICT_SETTINGS) -> dict:
    """One verdict per measure, computed from the tables' summary (module docstring):
    AE-DMP against every model (``heldout``, ``goal``, ``missing``), VAE-DMP against every
    model on the held-out and goal measures (``vaedmp``), and III-E held out: AE-DMP's
    cross-validated fill recipe against the baselines (``iiie_heldout``). Every held-out
    verdict is :func:`fold_verdict` over the folds and seeds of the summary."""
    out: dict = {
        "heldout": {},
        "goal": {},
        "missing": {},
        "iiie_heldout": {},
        "vaedmp": {"heldout": {}, "goal": {}},
    }
    for ours, into in (("aedmp", out), ("vaedmp", out["vaedmp"])):
        for movement, models in summary.get("heldout", {}).items():
            if ours in models:
                into["heldout"][movement] = _heldout_verdicts(models, ours, settings)
        for movement, rows in summary.get("goal", {}).items():
            if ours in (at_one := _goal_at_one(rows)):
                into["goal"][movement] = _goal_verdicts(at_one, ours)
    for movement, methods in summary.get("missing", {}).items():
        if "aedmp_cv" in methods:
            out["iiie_heldout"][movement] = _heldout_verdicts(
                methods, "aedmp_cv", settings, IIIE_BASELINES
            )
        if "aedmp_map" not in methods:
            continue
        per = _heldout_verdicts(methods, "aedmp_map", settings)
        best = min(methods, key=lambda k: methods[k]["mse"])
        out["missing"][movement] = {
            "vs": per,
            "below_every_baseline": all(
                per[b]["verdict"] == "holds" for b in methods if b != "aedmp_map"
            ),
            "best_method": best,
        }
    return out
