"""Error measures of the paper, all in radians.

Table I: "MSE ± SD of the joint angle in radians, averaged over all joints over a whole
movement": the mean and the standard deviation of the squared errors e_{t,j} =
(x_{t,j} − x̂_{t,j})² over every frame t and joint j. (The paper's SDs exceed its MSEs,
which fits the spread of squared errors, not of signed errors.)
Fig 6: per-joint R² = 1 − Σ_t e_{t,j} / Σ_t (x_{t,j} − mean_t x_{t,j})², shown as √R²
(clipped at 0).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


def squared_errors(truth_rad: np.ndarray, pred_rad: np.ndarray) -> np.ndarray:
    """Element-wise squared error; both (..., T, D) in radians."""
    truth_rad = np.asarray(truth_rad, dtype=np.float64)
    pred_rad = np.asarray(pred_rad, dtype=np.float64)
    if truth_rad.shape != pred_rad.shape:
        raise ValueError(f"shape mismatch: truth {truth_rad.shape} vs prediction {pred_rad.shape}")
    return (truth_rad - pred_rad) ** 2


def r_squared_per_joint(truth_rad: np.ndarray, pred_rad: np.ndarray) -> np.ndarray:
    """R² per joint over time (and sequences); inputs (..., T, D) → (D,)."""
    t = np.asarray(truth_rad, dtype=np.float64).reshape(-1, np.shape(truth_rad)[-1])
    p = np.asarray(pred_rad, dtype=np.float64).reshape(t.shape)
    ss_res = ((t - p) ** 2).sum(axis=0)
    ss_tot = ((t - t.mean(axis=0)) ** 2).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = np.where(ss_tot > 0, 1.0 - ss_res / ss_tot, np.where(ss_res == 0, 1.0, 0.0))
    return r2


def error_summary(truth_rad: np.ndarray, pred_rad: np.ndarray, channels: Sequence[str]) -> dict:
    """MSE ± SD over all joints and frames, plus per-joint MSE and R² (radians)."""
    err = squared_errors(truth_rad, pred_rad)
    per_joint = err.reshape(-1, err.shape[-1]).mean(axis=0)
    r2 = r_squared_per_joint(truth_rad, pred_rad)
    return {
        "mse": float(err.mean()),
        "sd": float(err.std()),
        "per_joint_mse": dict(zip(channels, per_joint.tolist())),
        "per_joint_r2": dict(zip(channels, r2.tolist())),
        "n_frames": int(np.prod(err.shape[:-1])),
        "n_joints": int(err.shape[-1]),
        "unit": "rad^2",
    }


def mean_sd(values: Sequence[float]) -> tuple[float, float]:
    """Mean and standard deviation (ddof 1; 0 for a single value) of ``values``: the
    spread of a number over seeds or folds."""
    v = np.asarray(values, dtype=np.float64)
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def seed_summary(per_seed: Sequence[Mapping[str, float]], means: Sequence[str] = ()) -> dict:
    """One error over a model's seeds (each entry a seed's ``mse`` and ``sd``, rad²): the
    mean MSE, the mean SD, the ``seed_spread`` (SD of the MSE over the seeds, ddof 1), the
    per-seed MSEs, and the mean over the seeds of each key of ``means``."""
    mses = [e["mse"] for e in per_seed]
    mse, spread = mean_sd(mses)
    return {
        "mse": mse,
        "sd": float(np.mean([e["sd"] for e in per_seed])),
        "seed_spread": spread,
        "per_seed_mse": mses,
        **{k: float(np.mean([e[k] for e in per_seed])) for k in means},
    }


def mean_squared_jerk(trajectory: np.ndarray, dt: float) -> float:
    """Mean squared third derivative (finite differences) of a (T, D) trajectory: a
    smoothness number for Fig 5 (lower is smoother)."""
    x = np.asarray(trajectory, dtype=np.float64)
    jerk = np.diff(x, n=3, axis=0) / dt**3
    return float((jerk**2).mean())
