"""Independent reference implementations for the science tests: a DMP written from the
equations (numpy + scipy's adaptive ODE solver, no code shared with ``aedmp.dmp``) and the
autoencoder's forward pass by hand from a checkpoint's state dict."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

ALPHA_S = math.log(100.0)
OVERLAP = 0.8


def kernel_design(n_frames: int, n_kernels: int = 20) -> np.ndarray:
    """Normalised Gaussian kernels Ψ_i(s) / Σ_j Ψ_j(s) at the frames' phases, (T, K)."""
    t = np.linspace(0.0, 1.0, n_frames)
    return _design(np.exp(-ALPHA_S * t), n_kernels)


def _design(s: np.ndarray, n_kernels: int) -> np.ndarray:
    c = np.exp(-ALPHA_S * np.arange(n_kernels) / (n_kernels - 1))
    h = math.log(1.0 / OVERLAP) / np.diff(c) ** 2
    h = np.append(h, h[-1])
    psi = np.exp(-h * (np.asarray(s)[..., None] - c) ** 2)
    return psi / psi.sum(axis=-1, keepdims=True)


def derivatives(y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of y (T, D): central differences inside, second-order
    one-sided differences at both ends."""
    yd, ydd = np.empty_like(y), np.empty_like(y)
    yd[1:-1] = (y[2:] - y[:-2]) / (2 * dt)
    yd[0] = (-3 * y[0] + 4 * y[1] - y[2]) / (2 * dt)
    yd[-1] = (3 * y[-1] - 4 * y[-2] + y[-3]) / (2 * dt)
    ydd[1:-1] = (y[2:] - 2 * y[1:-1] + y[:-2]) / dt**2
    ydd[0] = (2 * y[0] - 5 * y[1] + 4 * y[2] - y[3]) / dt**2
    ydd[-1] = (2 * y[-1] - 5 * y[-2] + 4 * y[-3] - y[-4]) / dt**2
    return yd, ydd


def lstsq_weights(
    y: np.ndarray, n_kernels: int = 20, alpha_z: float = 25.0, ridge: float = 1e-6
) -> np.ndarray:
    """Forcing weights (D, K) of the paper's eq. 4 fitted to y (T, D) by eq. 7 and 8."""
    n = y.shape[0]
    dt = 1.0 / (n - 1)
    yd, ydd = derivatives(y, dt)
    f_t = ydd - alpha_z * (alpha_z / 4 * (y[-1] - y) - yd)
    x = kernel_design(n, n_kernels)
    return np.linalg.solve(x.T @ x + ridge * np.eye(n_kernels), x.T @ f_t).T


def rollout(
    w: np.ndarray,
    y0: np.ndarray,
    goal: np.ndarray,
    v0: np.ndarray,
    n_frames: int,
    alpha_z: float = 25.0,
) -> np.ndarray:
    """ÿ = α_z(β_z(g − y) − ẏ) + f(s(t)), y(0) = y0, ẏ(0) = v0, on t ∈ [0, 1] (T, D)."""
    d, k = w.shape

    def rhs(t, state):
        y, v = state[:d], state[d:]
        f = _design(np.array([math.exp(-ALPHA_S * t)]), k)[0] @ w.T
        return np.concatenate([v, alpha_z * (alpha_z / 4 * (goal - y) - v) + f])

    t = np.linspace(0.0, 1.0, n_frames)
    sol = solve_ivp(rhs, (0.0, 1.0), np.concatenate([y0, v0]), t_eval=t, rtol=1e-10, atol=1e-12)
    assert sol.success
    return sol.y[:d].T


def dmp_reproduction(y: np.ndarray, ridge: float = 1e-6, n_kernels: int = 20) -> np.ndarray:
    """Least-squares DMP per channel of y (T, D), rolled out from its start and velocity."""
    dt = 1.0 / (y.shape[0] - 1)
    w = lstsq_weights(y, n_kernels=n_kernels, ridge=ridge)
    return rollout(w, y[0], y[-1], derivatives(y, dt)[0][0], y.shape[0])


def encode(state: dict, x: np.ndarray, masking_p: float, prefix: str = "") -> np.ndarray:
    """Eval-mode encoder by hand: tanh layers, the first weight scaled by (1 − p)."""
    n = sum(1 for k in state if k.startswith(f"{prefix}weights."))
    h = np.asarray(x, dtype=np.float64)
    for i in range(n):
        w = state[f"{prefix}weights.{i}"].double().numpy() * ((1.0 - masking_p) if i == 0 else 1.0)
        h = np.tanh(h @ w.T + state[f"{prefix}encoder_biases.{i}"].double().numpy())
    return h


def decode(state: dict, y: np.ndarray, prefix: str = "") -> np.ndarray:
    """Tied decoder by hand: W_lᵀ in reverse order, own biases, tanh."""
    n = sum(1 for k in state if k.startswith(f"{prefix}weights."))
    g = np.asarray(y, dtype=np.float64)
    for i in reversed(range(n)):
        w = state[f"{prefix}weights.{i}"].double().numpy()
        g = np.tanh(g @ w + state[f"{prefix}decoder_biases.{i}"].double().numpy())
    return g
