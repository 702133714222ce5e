"""Novel motion generation with the sparse AE-DMP (paper III-C, Figs 7 and 8).

Model: the sparse AE-DMP (eq. 9 + eq. 10) trained on ``walking_jogging`` (walking and
jogging trials of subject 35 together, one normalisation). Latent features are the DMP
layer's output ỹ (the decoded trajectory, "after the DMP component"), per sequence.

Unit classes (Fig 7), a numeric rule: the activity of unit u in movement m is the mean of
|ỹ_u| over every frame of m's sequences; u is *active* for m when that activity exceeds
``experiments.active_threshold`` (tanh units, default 0.1, i.e. 10 % of the range). Classes:
``both`` (active in walking and jogging), ``jogging_only``, ``walking_only``, ``neither``.

Generation: the generating unit is the jogging-only unit with the largest jog − walk
activity difference; if no unit is jogging-only, the unit with the largest jog − walk
difference among all units (recorded as ``fallback``). Its *jogging level* is its mean
(signed) value over the jogging frames, its *walking level* the mean over the walking
frames. From the source walking sequence's latent rollout ỹ (``T × k``) the unit's
trajectory is interpolated towards the constant jogging level,
``ỹ_u(t; α) = (1 − α) ỹ_u(t) + α · level_jog`` for ``α = k / (n − 1)``, ``k = 0..n−1``
(``n = experiments.generation_steps``; α = 0 is the model's own walking reconstruction,
α = 1 the unit "switched to jogging"), all other units unchanged, and decoded.

Measures, per interpolation step, in radians:

* stride period: the dominant frequency of the hip flexion channels ``rfemur.rx`` and
  ``lfemur.rx`` by a least-squares periodogram (fit ``a cos 2πft + b sin 2πft + c`` to each
  channel on a frequency grid within ``experiments.stride_band_hz``; the frequency that
  explains the most variance summed over both channels). A 70-frame sequence holds only
  about one stride, where the FFT's bin spacing (1 / duration) is far too coarse and
  leakage biases a zero-padded FFT peak; the least-squares fit has neither problem. Time
  base: the source window, ``dt = (W − 1) / 120 Hz / (F − 1)``.
* posture: the mean over frames of knee (``rtibia.rx``, ``ltibia.rx``) and elbow
  (``rradius.rx``, ``lradius.rx``) flexion; its Euclidean distance to the walking and the
  jogging mean posture (over all frames of each movement's recorded sequences), and the
  fraction of the way from walking to jogging (projection on the walk → jog difference).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from aedmp.experiments.amc_export import embed

HIP_CHANNELS = ("rfemur.rx", "lfemur.rx")
POSTURE_CHANNELS = ("rtibia.rx", "ltibia.rx", "rradius.rx", "lradius.rx")


def unit_activity(latent: np.ndarray) -> np.ndarray:
    """Mean |y| per unit over every frame of (N, T, k) (or (T, k)) latents: (k,)."""
    latent = np.asarray(latent, dtype=np.float64)
    return np.abs(latent.reshape(-1, latent.shape[-1])).mean(axis=0)


def classify_units(
    activity_walk: np.ndarray, activity_jog: np.ndarray, threshold: float
) -> list[str]:
    """Class of every unit from its activities (module docstring)."""
    by_activity = {  # (active in walking, active in jogging) -> class
        (True, True): "both",
        (False, True): "jogging_only",
        (True, False): "walking_only",
        (False, False): "neither",
    }
    return [
        by_activity[bool(w > threshold), bool(j > threshold)]
        for w, j in zip(np.asarray(activity_walk), np.asarray(activity_jog))
    ]


def select_generating_unit(
    classes: Sequence[str], activity_walk: np.ndarray, activity_jog: np.ndarray
) -> tuple[int, bool]:
    """(unit, fallback): the jogging-only unit with the largest jog − walk activity
    difference, else (fallback = True) the unit with the largest difference overall."""
    diff = np.asarray(activity_jog, dtype=np.float64) - np.asarray(activity_walk, dtype=np.float64)
    candidates = [u for u, c in enumerate(classes) if c == "jogging_only"]
    if candidates:
        return int(max(candidates, key=lambda u: diff[u])), False
    return int(np.argmax(diff)), True


def interpolation_weights(n_steps: int) -> np.ndarray:
    """α_k = k / (n − 1), k = 0..n−1 (a single step means α = 1)."""
    return np.linspace(0.0, 1.0, n_steps) if n_steps > 1 else np.ones(1)


def interpolate_unit(
    latent: np.ndarray, unit: int, level: float, alphas: Sequence[float]
) -> np.ndarray:
    """(T, k) latent -> (S, T, k) with unit ``unit`` moved towards the constant ``level``."""
    latent = np.asarray(latent, dtype=np.float64)
    out = np.repeat(latent[None], len(alphas), axis=0)
    for s, a in enumerate(alphas):
        out[s, :, unit] = (1.0 - a) * latent[:, unit] + a * level
    return out


def dominant_frequency(
    signals: np.ndarray, dt: float, band_hz: Sequence[float], n_freq: int = 2000
) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares periodogram of (T, C) signals: (f*, grid, explained variance).

    For every f on a linear grid over ``band_hz`` the model ``a cos(2πft) + b sin(2πft) + c``
    is fitted per channel; the score is the variance it explains summed over channels.
    """
    x = np.asarray(signals, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    lo, hi = float(band_hz[0]), float(band_hz[1])
    if not 0 < lo < hi:
        raise ValueError(f"band must satisfy 0 < low < high, got {band_hz}")
    t = np.arange(x.shape[0]) * dt
    grid = np.linspace(lo, hi, n_freq)
    phase = 2 * np.pi * grid[:, None] * t[None, :]  # (F, T)
    design = np.stack([np.cos(phase), np.sin(phase), np.ones_like(phase)], axis=-1)  # (F, T, 3)
    coef = np.linalg.pinv(design) @ x  # (F, 3, C)
    fitted = design @ coef  # (F, T, C)
    centred = x - x.mean(axis=0)
    explained = (centred**2).sum() - ((x[None] - fitted) ** 2).sum(axis=(1, 2))
    best = int(np.argmax(explained))
    return float(grid[best]), grid, explained


def stride_period(
    x_rad: np.ndarray,
    channels: Sequence[str],
    dt: float,
    band_hz: Sequence[float],
    hip_channels: Sequence[str] = HIP_CHANNELS,
) -> float:
    """Stride period (s) of a (T, D) sequence from its hip flexion channels."""
    cols = [list(channels).index(c) for c in hip_channels]
    f, _, _ = dominant_frequency(np.asarray(x_rad)[:, cols], dt, band_hz)
    return 1.0 / f


def posture(
    x_rad: np.ndarray, channels: Sequence[str], posture_channels: Sequence[str] = POSTURE_CHANNELS
) -> np.ndarray:
    """Mean over frames (and sequences) of the posture channels: (P,) radians."""
    x = np.asarray(x_rad, dtype=np.float64)
    cols = [list(channels).index(c) for c in posture_channels]
    return x.reshape(-1, x.shape[-1])[:, cols].mean(axis=0)


def posture_measures(p: np.ndarray, p_walk: np.ndarray, p_jog: np.ndarray) -> dict:
    """Distances (rad) of posture p to the walking and jogging means, and the fraction of
    the way from walking (0) to jogging (1) along their difference."""
    d = p_jog - p_walk
    return {
        "distance_to_walking": float(np.linalg.norm(p - p_walk)),
        "distance_to_jogging": float(np.linalg.norm(p - p_jog)),
        "fraction_walk_to_jog": float((p - p_walk) @ d / (d @ d)) if d @ d > 0 else float("nan"),
    }


def run_generation(
    dataset,
    model,
    source_index: int,
    movement_of: Sequence[str],
    *,
    threshold: float,
    n_steps: int,
    dt: float,
    band_hz: Sequence[float],
) -> tuple[dict, dict]:
    """One sparse AE-DMP: unit classes, the generated sequences and their measures.

    ``movement_of``: "walking" or "jogging" per dataset sequence; ``source_index``: the
    walking sequence generated from. Returns (metrics, arrays); arrays' joint values in
    radians, ``generated_rad`` (S, T, D).
    """
    import torch

    movement_of = np.asarray(movement_of)
    if movement_of[source_index] != "walking":
        raise ValueError(f"source sequence {source_index} is not a walking sequence")
    walk, jog = np.flatnonzero(movement_of == "walking"), np.flatnonzero(movement_of == "jogging")
    if walk.size == 0 or jog.size == 0:
        raise ValueError("need walking and jogging sequences")
    x = torch.as_tensor(dataset.sequences, dtype=torch.float64)
    out = model.reconstruct(x, torch.arange(x.shape[0]))
    rollout, encoded = out["latent_rollout"].numpy(), out["latent"].numpy()
    recon_rad = dataset.to_radians(out["reconstruction"].numpy())

    act_w, act_j = unit_activity(rollout[walk]), unit_activity(rollout[jog])
    classes = classify_units(act_w, act_j, threshold)
    unit, fallback = select_generating_unit(classes, act_w, act_j)
    level_jog = float(rollout[jog][..., unit].mean())
    level_walk = float(rollout[walk][..., unit].mean())
    alphas = interpolation_weights(n_steps)
    latents = interpolate_unit(rollout[source_index], unit, level_jog, alphas)
    with torch.no_grad():
        generated = model.autoencoder.decode(torch.as_tensor(latents)).numpy()
    generated_rad = dataset.to_radians(generated)

    channels = dataset.channels
    truth = dataset.radians
    p_walk, p_jog = posture(truth[walk], channels), posture(truth[jog], channels)
    periods = {
        name: np.array([stride_period(s, channels, dt, band_hz) for s in truth[idx]])
        for name, idx in (("walking", walk), ("jogging", jog))
    }
    steps = [
        {
            "alpha": float(a),
            "stride_period_s": stride_period(g, channels, dt, band_hz),
            "posture_rad": dict(zip(POSTURE_CHANNELS, posture(g, channels).tolist())),
            **posture_measures(posture(g, channels), p_walk, p_jog),
        }
        for a, g in zip(alphas, generated_rad)
    ]
    source_truth = truth[source_index]
    metrics = {
        "unit_activity": {"walking": act_w.tolist(), "jogging": act_j.tolist()},
        "unit_activity_encoder": {
            "walking": unit_activity(encoded[walk]).tolist(),
            "jogging": unit_activity(encoded[jog]).tolist(),
        },
        "unit_classes": classes,
        "generating_unit": unit,
        "generating_unit_fallback": fallback,
        "generating_unit_rule": (
            "largest jog - walk activity among units with no jogging-only unit"
            if fallback
            else "jogging-only unit with the largest jog - walk activity"
        ),
        "level_jogging": level_jog,
        "level_walking": level_walk,
        "steps": steps,
        "reference": {
            **{
                f"{name}_stride_period_s": {
                    "mean": float(p.mean()),
                    "sd": float(p.std()),
                    "per_sequence": p.tolist(),
                }
                for name, p in periods.items()
            },
            "source_truth_stride_period_s": stride_period(source_truth, channels, dt, band_hz),
            "walking_posture_rad": dict(zip(POSTURE_CHANNELS, p_walk.tolist())),
            "jogging_posture_rad": dict(zip(POSTURE_CHANNELS, p_jog.tolist())),
            "source_truth_posture": posture_measures(
                posture(source_truth, channels), p_walk, p_jog
            ),
            "reconstruction_mse_rad2": {
                "walking": float(((recon_rad[walk] - truth[walk]) ** 2).mean()),
                "jogging": float(((recon_rad[jog] - truth[jog]) ** 2).mean()),
            },
        },
    }
    arrays = {
        "latent_walking": rollout[walk],
        "latent_jogging": rollout[jog],
        "encoded_walking": encoded[walk],
        "encoded_jogging": encoded[jog],
        "walking_trials": np.asarray([dataset.sequence_trials[i] for i in walk]),
        "jogging_trials": np.asarray([dataset.sequence_trials[i] for i in jog]),
        "unit_classes": np.asarray(classes),
        "activity_walking": act_w,
        "activity_jogging": act_j,
        "generating_unit": np.asarray(unit),
        "alphas": alphas,
        "generated_latent": latents,
        "generated_rad": generated_rad,
        "source_truth_rad": source_truth,
        "walking_truth_rad": truth[walk],
        "jogging_truth_rad": truth[jog],
        "channels": np.asarray(channels),
        "all_channels": np.asarray(dataset.all_channels),
        "source_index": np.asarray(source_index),
        "dt_s": np.asarray(dt),
    }
    arrays["generated_full_rad"] = embed(
        np.repeat(dataset.full_radians[source_index][None], len(alphas), axis=0),
        dataset.all_channels,
        generated_rad,
        channels,
    )
    arrays["walking_full_rad"] = dataset.full_radians[walk]
    arrays["jogging_full_rad"] = dataset.full_radians[jog]
    return metrics, arrays


def sequence_dt_seconds(dataset) -> float:
    """Real time between two frames of a dataset sequence (s): the source window of W frames
    at 120 Hz spans (W − 1) / 120 s over F − 1 intervals (``resample`` mode: the trial's)."""
    seg = dataset.meta.get("segmentation") or {}
    n_frames = dataset.sequences.shape[1]
    rate = float(seg.get("source_frame_rate_hz", 120.0))
    if seg.get("mode") == "window":
        return (int(seg["window_frames"]) - 1) / rate / (n_frames - 1)
    raise ValueError(
        f"dataset {dataset.name!r}: the real frame interval needs window segmentation, got {seg.get('mode')!r}"
    )


def aggregate_generation(per_seed: Mapping[int, dict]) -> dict:
    """Across seeds: the step measures' mean and SD (units differ per seed, so only the
    measures, never the unit indices, are averaged)."""
    seeds = list(per_seed)
    n = len(per_seed[seeds[0]]["steps"])
    keys = ("stride_period_s", "distance_to_walking", "distance_to_jogging", "fraction_walk_to_jog")
    steps = []
    for k in range(n):
        entry = {"alpha": per_seed[seeds[0]]["steps"][k]["alpha"]}
        for key in keys:
            vals = np.array([per_seed[s]["steps"][k][key] for s in seeds])
            entry[key] = {"mean": float(vals.mean()), "sd": float(vals.std())}
        steps.append(entry)
    return {
        "seeds": seeds,
        "steps": steps,
        "fallback_seeds": [s for s in seeds if per_seed[s]["generating_unit_fallback"]],
    }
