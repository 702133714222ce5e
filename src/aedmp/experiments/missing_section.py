"""Missing section: the first frames of a sequence observed, the rest filled (paper III-E, Fig 10).

Protocol
--------
The model is the walking AE-DMP trained as in III-B, but on the held-out split of
:func:`aedmp.experiments.imputation.heldout_split`: the test trial's sequence is in no
training batch (``imputation.test_trials``; the same split as Table II). Of the test
sequence (T = 70 frames) the first ``n_obs`` (``experiments.missing_section_observed``,
the paper's 10) are observed, the last ``T − n_obs`` (60) are filled. The total duration
(T frames on the unit-duration grid of every sequence) is taken as known, as in the paper.

How the DMP of the unseen sequence is set up (the paper does not say; our choice)
-------------------------------------------------------------------------------
A DMP needs start ``y0``, initial velocity ``v0``, goal ``g`` and forcing weights ``w``.
Only the first two can be read from the observation:

* ``y_obs = h_θ(x_{0..n_obs-1})``: the encoder (eval mode) applied to the observed frames;
* ``y0 = y_obs[0]``, ``v0`` = the derivative of ``y_obs`` at frame 0 by the scheme of the
  forcing targets (what the model uses for every training demonstration);
* ``w`` and ``g`` come from the **nearest training demonstration** ``i*``: the one whose
  latent trajectory over the observed window is closest,
  ``i* = argmin_i mean_t ‖y_obs[t] − y_i[t]‖²`` (t < n_obs) -- the demonstration in the
  same gait phase and posture. ``w = w_{i*}`` (the model's own weights of that
  demonstration) and ``g = g_{i*} + (y0 − y_{i*}[0])``.

Why shift the goal: with the paper's forcing (eq. 4, no ``(g − y0)`` factor) the DMP is a
linear system whose solution translates with ``(y0, g)``: with ``w_{i*}`` and
``g = g_{i*} + δ``, ``y0 = y_{i*}[0] + δ`` (and the demonstration's velocity) the rollout is
demonstration ``i*``'s exactly, moved by ``δ``. The nearest-neighbour rule matches the
gait phase, so ``δ`` is mostly a per-trial posture offset, which a shifted goal keeps over
the whole movement; an unshifted goal pulls the rollout back onto ``i*``'s own posture
within the attractor's time constant (~0.1 of the movement). Both are computed; the
configured one (``experiments.missing_section_method``) is the reported number, the others
are ablations: ``nearest_shifted`` (default), ``nearest_absolute`` (``g = g_{i*}``) and
``mean`` (``w`` = the mean of all training weights, ``g = y0 + mean_i (g_i − y_i[0])``).

The DMP is rolled out from frame 0 over the full T frames (the paper's setting: the
observation is the demonstration of the movement's start); the filled section is the
decoded rollout at frames ``n_obs..T−1``. Its error is measured in radians against the
truth over the filled frames only (``error_summary``: MSE ± SD of the squared error over
all filled frames and the 50 joints), and the jump at the seam (frame ``n_obs − 1`` observed
→ frame ``n_obs`` filled) is reported beside the truth's own change there.

Baselines (same observation, same training data):

* ``hold_last_pose``: the last observed frame repeated;
* ``joint_dmp``: the same recipe in joint space -- a DMP per joint channel (the config's
  DMP settings), the nearest training demonstration by the joint-space distance over the
  observed window, its least-squares weights, start/velocity from the observed frames and
  the shifted goal;
* ``nearest_copy``: the nearest training demonstration's frames (joint space), moved by
  the start offset -- what the DMP recipe would give without its dynamics.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch

from aedmp.data.preprocess import Dataset
from aedmp.dmp import DMPSettings
from aedmp.experiments import paper
from aedmp.experiments.amc_export import embed
from aedmp.experiments.metrics import error_summary, seed_summary
from aedmp.models.dmp_layer import LatentDMPLayer

METHODS = ("nearest_shifted", "nearest_absolute", "mean")
#: What the metrics keep of each seed's fill by each method.
PER_SEED_KEYS = (
    "mse",
    "sd",
    "nearest_training_trial",
    "seam_jump_rad_mean",
    "observed_window_rollout_mse",
)


def nearest_demonstration(observed: np.ndarray, demos: np.ndarray) -> tuple[int, np.ndarray]:
    """Index of the demonstration (N, T, d) closest to ``observed`` (n, d) over its first n
    frames, by the mean squared distance per frame; and all distances (N,)."""
    observed = np.asarray(observed, dtype=np.float64)
    n = observed.shape[0]
    d = ((np.asarray(demos, dtype=np.float64)[:, :n] - observed[None]) ** 2).sum(-1).mean(-1)
    return int(np.argmin(d)), d


def dmp_parameters(
    method: str,
    y_obs: torch.Tensor,
    demos: torch.Tensor,
    weights: torch.Tensor,
    layer: LatentDMPLayer,
) -> dict:
    """Start, velocity, goal and weights of the unseen sequence (module docstring).

    y_obs (n, k) observed latent (or joint) frames, demos (N, T, k) the training
    demonstrations in the same space, weights (N, k, K) their forcing weights.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if y_obs.shape[0] < 4:
        raise ValueError(
            f"need at least 4 observed frames for the initial velocity, got {y_obs.shape[0]}"
        )
    y0 = y_obs[0]
    v0 = layer.initial_velocity(y_obs[None])[0]
    nearest, distances = nearest_demonstration(y_obs.numpy(), demos.numpy())
    if method == "mean":
        w = weights.mean(0)
        goal = y0 + (demos[:, -1] - demos[:, 0]).mean(0)
    else:
        w = weights[nearest]
        goal = (
            demos[nearest, -1] + (y0 - demos[nearest, 0])
            if method == "nearest_shifted"
            else demos[nearest, -1]
        )
    return {
        "y0": y0,
        "v0": v0,
        "goal": goal,
        "weights": w,
        "nearest": nearest,
        "distances": distances,
    }


def _rollout(layer: LatentDMPLayer, p: Mapping) -> torch.Tensor:
    return layer.rollout(p["weights"][None], p["y0"][None], p["goal"][None], p["v0"][None])[0]


def fill_aedmp(model, train_x: np.ndarray, observed_x: np.ndarray, method: str) -> dict:
    """AE-DMP fill of one sequence from its observed frames (n_obs, D) (normalised).

    Returns the decoded rollout over all T frames (T, D) normalised, the latent rollout,
    the observed latent and the DMP parameters used."""
    model.eval()
    ae, layer = model.autoencoder, model.dmp
    with torch.no_grad():
        demos = ae.encode(torch.as_tensor(train_x, dtype=torch.float64))
        y_obs = ae.encode(torch.as_tensor(observed_x, dtype=torch.float64))
        p = dmp_parameters(method, y_obs, demos, model.forcing_weights.detach(), layer)
        y_roll = _rollout(layer, p)
        z = ae.decode(y_roll)
    return {
        "decoded": z.numpy(),
        "latent_rollout": y_roll.numpy(),
        "latent_observed": y_obs.numpy(),
        "nearest": p["nearest"],
        "goal": p["goal"].numpy(),
        "y0": p["y0"].numpy(),
        "distances": p["distances"],
    }


def fill_joint_dmp(
    train_x: np.ndarray, observed_x: np.ndarray, n_frames: int, dmp: DMPSettings
) -> dict:
    """Joint-space DMP continuation with the ``nearest_shifted`` recipe (module docstring)."""
    layer = LatentDMPLayer(n_frames, dmp)
    demos = torch.as_tensor(train_x, dtype=torch.float64)
    with torch.no_grad():
        weights = layer.fit_weights(demos)
        y_obs = torch.as_tensor(observed_x, dtype=torch.float64)
        p = dmp_parameters("nearest_shifted", y_obs, demos, weights, layer)
        y = _rollout(layer, p)
    return {"decoded": y.numpy(), "nearest": p["nearest"]}


def fill_nearest_copy(train_x: np.ndarray, observed_x: np.ndarray) -> dict:
    nearest, _ = nearest_demonstration(observed_x, train_x)
    demo = np.asarray(train_x[nearest], dtype=np.float64)
    return {"decoded": demo + (observed_x[0] - demo[0]), "nearest": nearest}


def fill_hold(observed_x: np.ndarray, n_frames: int) -> dict:
    return {
        "decoded": np.concatenate(
            [observed_x, np.repeat(observed_x[-1:], n_frames - observed_x.shape[0], 0)]
        )
    }


def _section_errors(test: Dataset, truth_norm: np.ndarray, fills: np.ndarray, n_obs: int) -> dict:
    """Error over the filled frames (radians) of fills (S, T, D) against truth (S, T, D)."""
    truth, pred = test.to_radians(truth_norm), test.to_radians(fills)
    summary = error_summary(truth[:, n_obs:], pred[:, n_obs:], test.channels)
    seam = truth[:, n_obs - 1]  # the last observed frame
    summary["seam_jump_rad_mean"] = float(np.abs(pred[:, n_obs] - seam).mean())
    summary["truth_step_at_seam_rad_mean"] = float(np.abs(truth[:, n_obs] - seam).mean())
    return summary


def run_missing_section(
    train: Dataset,
    test: Dataset,
    models: Mapping[int, object],
    dmp: DMPSettings,
    *,
    n_obs: int,
    method: str,
    in_sample: bool = False,
) -> tuple[dict, dict]:
    """Every test sequence, every seed's AE-DMP (``models``: seed -> AEDMP trained on the
    sequences of ``train``, in that order: its forcing weights are indexed by them), baselines.

    ``in_sample=False`` (held out): no test trial may be in ``train``. ``in_sample=True``
    (the paper's "we train the model as III-B"): every test trial must be one of the
    training demonstrations, whose own weights the nearest-demonstration rule can then find.
    """
    overlap = set(train.sequence_trials) & set(test.sequence_trials)
    if not in_sample and overlap:
        raise ValueError(f"test trials {sorted(overlap)} are also in the training data")
    if in_sample and set(test.sequence_trials) - overlap:
        raise ValueError(
            f"in sample: test trials {sorted(set(test.sequence_trials) - overlap)} are not "
            "training demonstrations"
        )
    n_frames = test.sequences.shape[1]
    if not 4 <= n_obs < n_frames:
        raise ValueError(f"n_obs must be in [4, {n_frames - 1}], got {n_obs}")
    truth = test.sequences
    observed = truth[:, :n_obs]

    per_seed, fig = {}, None  # fig: the first seed's fills by ``method``, for Fig 10
    for seed, model in models.items():
        variants = {}
        for m in METHODS:
            fills = [fill_aedmp(model, train.sequences, obs, m) for obs in observed]
            decoded = np.stack([f["decoded"] for f in fills])
            filled = np.concatenate([observed, decoded[:, n_obs:]], axis=1)
            summary = _section_errors(test, truth, filled, n_obs)
            obs_err = error_summary(
                test.to_radians(observed), test.to_radians(decoded[:, :n_obs]), test.channels
            )
            summary["observed_window_rollout_mse"] = obs_err["mse"]
            summary["nearest_training_trial"] = [train.sequence_trials[f["nearest"]] for f in fills]
            variants[m] = summary
            if m == method and fig is None:
                fig = {"filled": filled, "decoded": decoded, "fills": fills}
        per_seed[int(seed)] = variants

    seeds = list(per_seed)

    def aggregate(m: str) -> dict:
        means = ("seam_jump_rad_mean", "observed_window_rollout_mse")
        return seed_summary([per_seed[s][m] for s in seeds], means)

    baseline_fills = {
        "hold_last_pose": lambda obs: fill_hold(obs, n_frames),
        "joint_dmp": lambda obs: fill_joint_dmp(train.sequences, obs, n_frames, dmp),
        "nearest_copy": lambda obs: fill_nearest_copy(train.sequences, obs),
    }
    baselines, baselines_fill = {}, {}
    for name, fill in baseline_fills.items():
        dec = np.stack([fill(obs)["decoded"] for obs in observed])
        filled = np.concatenate([observed, dec[:, n_obs:]], axis=1)
        s = _section_errors(test, truth, filled, n_obs)
        baselines[name] = {k: s[k] for k in ("mse", "sd", "seam_jump_rad_mean", "per_joint_mse")}
        baselines_fill[name] = filled

    primary = aggregate(method)
    primary_per_joint = {
        c: float(np.mean([per_seed[s][method]["per_joint_mse"][c] for s in seeds]))
        for c in test.channels
    }
    metrics = {
        "method": method,
        "aedmp": {**primary, "per_joint_mse": primary_per_joint},
        "aedmp_variants": {m: aggregate(m) for m in METHODS},
        "aedmp_per_seed": {
            str(s): {m: {k: v[k] for k in PER_SEED_KEYS} for m, v in per_seed[s].items()}
            for s in seeds
        },
        "baselines": baselines,
        "paper": {"mse": paper.MISSING_SECTION[0], "sd": paper.MISSING_SECTION[1]},
        "n_observed": int(n_obs),
        "n_filled": int(n_frames - n_obs),
        "n_test_sequences": int(truth.shape[0]),
        "unit": "rad^2 (squared joint-angle error over the filled frames and all joints)",
    }
    arrays = {
        "truth_rad": test.to_radians(truth),
        "filled_rad": test.to_radians(fig["filled"]),
        "rollout_rad": test.to_radians(fig["decoded"]),
        "truth_full_rad": test.full_radians,
        "n_observed": np.asarray(n_obs),
        "channels": np.asarray(test.channels),
        "all_channels": np.asarray(test.all_channels),
        "test_trials": np.asarray(test.sequence_trials),
        "latent_observed": np.stack([f["latent_observed"] for f in fig["fills"]]),
        "latent_rollout": np.stack([f["latent_rollout"] for f in fig["fills"]]),
        "figure_seed": np.asarray(seeds[0]),
        **{f"baseline_{k}_rad": test.to_radians(v) for k, v in baselines_fill.items()},
    }
    arrays["filled_full_rad"] = embed(
        test.full_radians, test.all_channels, arrays["filled_rad"], test.channels
    )
    return metrics, arrays
