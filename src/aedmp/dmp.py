r"""Discrete Dynamic Movement Primitives (Ijspeert et al. 2013), batched and differentiable.

A small functional core (pure torch functions, shapes documented) under a thin
scikit-learn-style class :class:`DMP`.  Every function follows the device and dtype of its
tensor inputs and is batched over demonstrations and channels by broadcasting (no Python
loop over either), so that AE-DMP can hold one weight tensor per demonstration as an
``nn.Parameter``, compute ``f_t`` from encoder outputs (:func:`forcing_targets`) and ``f_s``
(:func:`forcing_term`), and back-propagate through :func:`rollout`.

Notation and units
------------------
``B`` demonstrations, ``T`` frames, ``D`` channels (latent features or joints), ``K``
kernels.  A trajectory ``y`` has shape ``(B, T, D)`` (any leading batch shape works);
frame ``n`` is at ``t_n = n * dt`` seconds, so the movement lasts ``t_end = (T - 1) * dt``.
Without a ``dt`` (:meth:`DMP.fit`) time is normalised: ``dt = 1 / (T - 1)``, ``t_end = 1``.

Transformation system (per channel), with the scaled velocity ``z = tau * yd``::

    tau^2 * ydd = alpha_z * (beta_z * (g - y) - tau * yd) + f(s)
    i.e.  tau * zd = alpha_z * (beta_z * (g - y) - z) + f(s),      tau * yd = z.

The paper's eq. 3 prints ``z`` as ``yd``; its eq. 7 (the forcing targets) has ``tau * yd``.
We use the form of eq. 7 and Ijspeert et al. 2013 eq. 2.1, the only one in which ``tau`` is
a pure time scaling: in ``u = t / tau`` it reads ``y'' = alpha_z (beta_z (g - y) - y') + f``
whatever ``tau`` is, so a DMP run with ``2 * tau`` traces the same path at half the speed.

Canonical system ``tau * sd = -alpha_s * s``, ``s(0) = 1``, solved exactly:
``s(t) = exp(-alpha_s * t / tau)``.  ``tau`` (s) is fitted as the duration ``t_end`` (1 in
normalised time), so ``alpha_z, beta_z, alpha_s`` are dimensionless and the defaults do not
depend on the frame rate.  ``alpha_s = ln(100)`` (default) gives ``s(t_end) = 0.01``: the
kernels cover almost the whole phase range ``(1, 0.01]``, the phase-gated ``"standard"``
forcing has decayed to 1 % at the end so that ``g`` dominates, and it is
movement_primitives' value, which keeps our oracle comparison exact.

Kernels (paper eq. 6): ``Psi_i(s) = exp(-(s - c_i)^2 / (2 sigma_i^2))``, centred at the
phase of ``K`` equally spaced times, ``c_i = exp(-alpha_s * i / (K - 1))`` (independent of
``tau``), with ``sigma_i = |c_{i+1} - c_i| / sqrt(2 ln(1 / overlap))``, ``sigma_{K-1} =
sigma_{K-2}``: kernel ``i`` has the value ``overlap`` (0.8) at the next centre, the
movement_primitives convention (``h_i = 1 / (2 sigma_i^2) = ln(1/overlap) / (c_{i+1} -
c_i)^2``).  Defaults: ``K = 20`` (paper III-B), ``alpha_z = 25``, ``beta_z = alpha_z / 4``
(critical damping, the paper and [10]).

Forcing term, two forms (``forcing=``):

* ``"paper"`` (default), eq. 4 exactly: ``f(s) = sum_i Psi_i(s) w_i / sum_i Psi_i(s)``,
  no phase and no ``(g - y0)`` factor (III-F allows the latter where invariance is
  needed; the punching and walking experiments do not).  It does not vanish as
  ``s -> 0``: a rollout continued past ``t_end`` settles at ``g + f(0) / (alpha_z
  beta_z)``, not at ``g``; within ``[0, t_end]`` it reproduces the demonstration.
* ``"standard"`` (Ijspeert et al. 2013 eq. 2.3): ``f(s) = s * a * sum_i Psi_i(s) w_i /
  sum_i Psi_i(s)`` with the amplitude ``a = sign(g - y0) * max(|g - y0|, amplitude_floor)``
  (``sign(0) = +1``) in fitting and rollout.  Walking is cyclic, so ``g ~ y0`` in many
  channels: unfloored, the weights would grow like ``1 / (g - y0)`` and a goal change be
  amplified by ``(g' - y0) / (g - y0)``.  The floor (default ``1e-2``, 1 % of the ``[-1,
  1]`` range of normalised data and tanh features) leaves the fitted forcing and the
  reproduction unchanged and keeps the weights finite; goal scaling is meaningful only
  where the amplitude exceeds it.  Prefer ``"paper"`` for cyclic data.

Forcing targets (paper eq. 7), per frame, with ``g`` the last frame::

    f_t = tau^2 * ydd_demo - alpha_z * (beta_z * (g - y_demo) - tau * yd_demo),

the derivatives (:func:`derivatives`) by central differences in the interior and
second-order one-sided differences at both ends (exact for quadratics; ``T >= 4``)::

    yd_0    = (-3 y_0 + 4 y_1 - y_2) / (2 dt),        yd_n  = (y_{n+1} - y_{n-1}) / (2 dt),
    ydd_0   = (2 y_0 - 5 y_1 + 4 y_2 - y_3) / dt^2,    ydd_n = (y_{n+1} - 2 y_n + y_{n-1}) / dt^2,

mirrored at the last frame, as dense ``(T, T)`` matrices (:func:`derivative_matrices`), so
eq. 7 is one matrix product per batch.

Weights (paper eq. 8), per demonstration and channel: ``w = argmin ||f_t - a X w||^2 +
ridge ||w||^2`` over the ``T`` frames, ``X`` (T, K) the design matrix (normalised kernels,
times ``s`` for ``"standard"``), ``a`` the amplitude (1 for ``"paper"``).  ``X`` is shared,
so it is decomposed once (SVD, float64) and ``w`` is a linear, differentiable map of
``f_t``; ``ridge = 0`` gives the minimum-norm least-squares solution.  The kernels overlap
strongly, so unregularised weights can be large and alternating (``cond(X) ~ 1.4e2`` for
20 kernels on 70 frames, but the standard form's late kernels need ``w ~ f / s`` with
``s ~ 0.01``); ``ridge > 0`` penalises ``||w||^2`` (for both forms, not ``||a w||^2``).

Rollout: classical 4th-order Runge-Kutta, ``substeps`` (default 4) steps per frame
interval on the demonstration's grid, the forcing evaluated at the exact phase of every
stage time.  Start ``y(0) = y0`` (first frame) and ``yd(0) = v0``: by default the
demonstration's initial velocity by the scheme of the forcing targets (so that, with the
exact targets, the ODE reproduces the demonstration), or zero (``initial_velocity="zero"``,
for a demonstration that starts at rest).  A changed ``tau`` keeps ``z = tau * yd``:
``yd(0) = v0 * tau_fit / tau``.  The system is linear with constant coefficients, so RK4 is
a fixed linear map of the start state, the goal and the forcing samples: we run the
recursion once in float64 for unit inputs (start, start velocity, goal, each of the ``K``
basis functions as forcing) and superpose, so every rollout is one small matrix product --
the same RK4 result as stepping each channel -- differentiable in ``w``, ``y0``, ``goal``
and ``v0``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from typing import Literal

import numpy as np
import torch
from torch import Tensor

from aedmp.settings import (
    DEFAULT_ALPHA_Z,
    DEFAULT_N_KERNELS,
    FORCING_FORMS,
    DMPSettings,
    ForcingForm,
)

DEFAULT_ALPHA_S = math.log(100.0)  # s(t_end) = 0.01 at tau = t_end
DEFAULT_KERNEL_OVERLAP = 0.8
DEFAULT_SUBSTEPS = 4
DEFAULT_AMPLITUDE_FLOOR = 1e-2


def phase(
    n_steps: int,
    dt: float,
    tau: float,
    alpha_s: float = DEFAULT_ALPHA_S,
    *,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> Tensor:
    """Phase ``s_n = exp(-alpha_s * n * dt / tau)`` at the frames, shape ``(n_steps,)``.

    Exact solution of the canonical system ``tau * sd = -alpha_s * s``, ``s(0) = 1``.
    """
    times = torch.arange(n_steps, dtype=torch.float64, device=device) * dt
    return torch.exp(-alpha_s * times / tau).to(dtype or torch.get_default_dtype())


def kernel_centres(
    n_kernels: int = DEFAULT_N_KERNELS,
    alpha_s: float = DEFAULT_ALPHA_S,
    *,
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
) -> Tensor:
    """Centres ``c_i = exp(-alpha_s * i / (K - 1))``, shape ``(K,)``, decreasing from 1.

    The phase at ``K`` equally spaced times over the movement (``t_i = i tau / (K-1)``).
    """
    if n_kernels < 2:
        raise ValueError(f"n_kernels must be >= 2, got {n_kernels}")
    index = torch.arange(n_kernels, dtype=torch.float64, device=device)
    return torch.exp(-alpha_s * index / (n_kernels - 1)).to(dtype)


def kernel_widths(centres: Tensor, overlap: float = DEFAULT_KERNEL_OVERLAP) -> Tensor:
    """Standard deviations ``sigma_i = |c_{i+1} - c_i| / sqrt(2 ln(1/overlap))``, ``(K,)``.

    Kernel ``i`` takes the value ``overlap`` at centre ``i + 1``; the last kernel copies
    the width of the one before it.
    """
    if not 0.0 < overlap < 1.0:
        raise ValueError(f"overlap must lie in (0, 1), got {overlap}")
    spacing = (centres[1:] - centres[:-1]).abs()
    sigma = spacing / math.sqrt(2.0 * math.log(1.0 / overlap))
    return torch.cat([sigma, sigma[-1:]])


def basis_functions(s: Tensor, centres: Tensor, widths: Tensor) -> Tensor:
    """Normalised Gaussian kernels ``Psi_i(s) / sum_j Psi_j(s)``, shape ``(T, K)``, of the
    phase values ``s`` (T,), centres ``c_i`` (K,) and widths ``sigma_i`` (K,).

    Computed as a softmax of ``-(s - c_i)^2 / (2 sigma_i^2)`` over the kernels, which is
    the same ratio but cannot underflow to 0/0 far from every centre.
    """
    log_kernels = -((s[:, None] - centres[None, :]) ** 2) / (2.0 * widths[None, :] ** 2)
    return torch.softmax(log_kernels, dim=-1)


def design_matrix(
    s: Tensor, centres: Tensor, widths: Tensor, forcing: ForcingForm = "paper"
) -> Tensor:
    """Regressors ``X`` of the forcing term, shape ``(T, K)``.

    ``"paper"``: the normalised kernels; ``"standard"``: the normalised kernels times the
    phase ``s`` (the amplitude ``g - y0`` is per channel and applied separately, see
    :func:`forcing_amplitude`).
    """
    _check_forcing(forcing)
    basis = basis_functions(s, centres, widths)
    return basis * s[:, None] if forcing == "standard" else basis


def forcing_amplitude(
    goal: Tensor,
    y0: Tensor,
    forcing: ForcingForm = "paper",
    floor: float = DEFAULT_AMPLITUDE_FLOOR,
) -> Tensor | None:
    """Per-channel amplitude of the forcing, shape ``(B, D)``, or ``None`` for ``"paper"``.

    ``"standard"``: ``sign(g - y0) * max(|g - y0|, floor)`` with ``sign(0) = +1`` (see the
    module docstring: it keeps the weights finite when ``g ~ y0``).
    """
    _check_forcing(forcing)
    if forcing == "paper":
        return None
    amplitude = goal - y0
    if floor > 0.0:
        floor_value = torch.full_like(amplitude, floor)
        floored = torch.where(amplitude < 0, -floor_value, floor_value)
        amplitude = torch.where(amplitude.abs() < floor, floored, amplitude)
    return amplitude


# --------------------------------------------------------------------------------------
# demonstration → forcing targets → weights → forcing
# --------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=32)
def _difference_stencils(n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """(T, T) float64 matrices of the scheme for ``dt = 1``: ``yd = S1 y``, ``ydd = S2 y``."""
    if n_frames < 4:
        raise ValueError(f"need at least 4 frames for the derivative scheme, got {n_frames}")
    first, second = np.zeros((n_frames, n_frames)), np.zeros((n_frames, n_frames))
    interior = np.arange(1, n_frames - 1)
    first[interior, interior - 1], first[interior, interior + 1] = -0.5, 0.5
    for offset, value in ((-1, 1.0), (0, -2.0), (1, 1.0)):
        second[interior, interior + offset] = value
    first[0, :3] = [-1.5, 2.0, -0.5]
    first[-1, -3:] = [0.5, -2.0, 1.5]
    second[0, :4] = [2.0, -5.0, 4.0, -1.0]
    second[-1, -4:] = [-1.0, 4.0, -5.0, 2.0]
    first.setflags(write=False)
    second.setflags(write=False)
    return first, second


def derivative_matrices(
    n_frames: int,
    dt: float,
    *,
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
) -> tuple[Tensor, Tensor]:
    """Differentiation matrices ``(D1, D2)``, each ``(T, T)``: ``yd = D1 @ y``, ``ydd = D2 @ y``.

    Central differences in the interior, second-order one-sided differences at the first
    and last frame (formulas in the module docstring); ``T >= 4``.  Dense, so meant for
    movement segments (``T`` up to a few thousand frames): applying them is one matrix
    product, much faster on a batch than the equivalent slicing.
    """
    first, second = _difference_stencils(int(n_frames))
    return (
        torch.tensor(first / dt, dtype=dtype, device=device),
        torch.tensor(second / dt**2, dtype=dtype, device=device),
    )


def derivatives(y: Tensor, dt: float) -> tuple[Tensor, Tensor]:
    """``(yd, ydd)``, the first and second time derivatives of a trajectory ``y``
    (..., T, D), ``T >= 4``, along the frame axis (spacing ``dt`` seconds), each shaped
    like ``y``, by the scheme of :func:`derivative_matrices`."""
    first, second = derivative_matrices(y.shape[-2], dt, dtype=y.dtype, device=y.device)
    return torch.matmul(first, y), torch.matmul(second, y)


def forcing_targets(
    y: Tensor,
    dt: float,
    tau: float,
    alpha_z: float = DEFAULT_ALPHA_Z,
    beta_z: float | None = None,
    goal: Tensor | None = None,
) -> Tensor:
    """Forcing targets (paper eq. 7) ``f_t = tau^2 ydd - alpha_z (beta_z (g - y) - tau yd)``
    of demonstrations ``y`` (B, T, D), shape ``(B, T, D)``.

    ``dt``: frame spacing (s); ``tau``: time constant (s), normally ``(T - 1) * dt``;
    ``beta_z=None`` means ``alpha_z / 4``; ``goal`` (B, D), ``None``: the last frame.
    """
    beta_z = alpha_z / 4.0 if beta_z is None else beta_z
    goal = y[..., -1, :] if goal is None else goal
    first, second = derivative_matrices(y.shape[-2], dt, dtype=y.dtype, device=y.device)
    # eq. 7 rearranged: f_t = (tau^2 D2 + alpha_z tau D1 + alpha_z beta_z I) y - alpha_z beta_z g
    identity = torch.eye(y.shape[-2], dtype=y.dtype, device=y.device)
    operator = tau**2 * second + alpha_z * tau * first + alpha_z * beta_z * identity
    return torch.matmul(operator, y) - (alpha_z * beta_z) * goal[..., None, :]


def fit_forcing_weights(
    f_t: Tensor,
    design: Tensor,
    amplitude: Tensor | None = None,
    ridge: float = 0.0,
) -> Tensor:
    """Least-squares forcing weights (paper eq. 8), shape ``(B, D, K)``: per demonstration
    ``b`` and channel ``d``,
    ``w[b, d] = argmin_w ||f_t[b, :, d] - a[b, d] * design @ w||^2 + ridge * ||w||^2``,
    with ``f_t`` (B, T, D) the forcing targets, ``design`` the ``X`` (T, K) of
    :func:`design_matrix` (shared by all), ``amplitude`` the ``a`` (B, D) or ``None``
    (``a = 1``, the paper's form) and ``ridge >= 0`` (with ``ridge == 0``, singular values
    of ``X`` below ``max(T, K) * eps(float64) * max`` are dropped: minimum-norm solution).

    ``X = U S V^T`` is decomposed once in float64; the solution
    ``w = V diag(a s / (a^2 s^2 + ridge)) U^T f_t`` is linear in ``f_t`` and
    differentiable in ``f_t`` and ``amplitude`` (``design`` is treated as a constant).
    """
    if ridge < 0.0:
        raise ValueError(f"ridge must be >= 0, got {ridge}")
    n_frames, n_kernels = design.shape
    if f_t.shape[-2] != n_frames:
        raise ValueError(f"f_t has {f_t.shape[-2]} frames, design has {n_frames}")
    u, sv, vh = torch.linalg.svd(design.detach().to(torch.float64), full_matrices=False)
    if amplitude is None or ridge == 0.0:
        # one (K, T) solution operator shared by every demonstration and channel
        if ridge == 0.0:
            rcond = max(n_frames, n_kernels) * torch.finfo(torch.float64).eps
            keep = sv > rcond * sv.max()
            gains = torch.where(keep, 1.0 / torch.where(keep, sv, 1.0), 0.0)
        else:
            gains = sv / (sv**2 + ridge)
        solve = (vh.mT * gains) @ u.mT
        w = torch.matmul(solve.to(f_t.dtype), f_t).transpose(-1, -2)  # (B, D, K)
        return w if amplitude is None else w / amplitude[..., None]
    # ridge with a per-channel amplitude: per-channel gains in the SVD basis
    projected = torch.matmul(u.mT.to(f_t.dtype), f_t)  # U^T f_t, (B, K, D)
    a = amplitude[..., None, :]
    sv = sv.to(f_t.dtype)[:, None]
    gains = a * sv / (a**2 * sv**2 + ridge)
    return torch.matmul(vh.mT.to(f_t.dtype), projected * gains).transpose(-1, -2)


def forcing_term(w: Tensor, design: Tensor, amplitude: Tensor | None = None) -> Tensor:
    """Forcing ``f = a * design @ w`` at the design's frames, shape ``(B, T, D)``, of the
    weights ``w`` (B, D, K), ``design`` (T, K) from :func:`design_matrix` and ``amplitude``
    ``a`` (B, D) (``"standard"`` form) or ``None`` (``"paper"``)."""
    if amplitude is not None:
        w = w * amplitude[..., None]
    return torch.matmul(design.to(w.dtype), w.transpose(-1, -2))


# --------------------------------------------------------------------------------------
# integration
# --------------------------------------------------------------------------------------


def _rk4_step_matrices(
    alpha_z: float, beta_z: float, tau: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of ``x' = A x + e2 * b(t)``, ``x = (y, yd)``, as a linear map.

    Returns ``propagator`` (2, 2) and ``input_gains`` (2, 3) with
    ``x(t + h) = propagator @ x(t) + input_gains @ (b(t), b(t + h/2), b(t + h))``.
    """
    a = np.array([[0.0, 1.0], [-alpha_z * beta_z / tau**2, -alpha_z / tau]])
    e2 = np.array([0.0, 1.0])

    def rk4(x: np.ndarray, b0: float, b_half: float, b1: float) -> np.ndarray:
        k1 = a @ x + e2 * b0
        k2 = a @ (x + 0.5 * step * k1) + e2 * b_half
        k3 = a @ (x + 0.5 * step * k2) + e2 * b_half
        k4 = a @ (x + step * k3) + e2 * b1
        return x + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    zero = np.zeros(2)
    propagator = np.stack([rk4(np.eye(2)[:, j], 0.0, 0.0, 0.0) for j in range(2)], axis=1)
    input_gains = np.stack(
        [rk4(zero, 1.0, 0.0, 0.0), rk4(zero, 0.0, 1.0, 0.0), rk4(zero, 0.0, 0.0, 1.0)], axis=1
    )
    return propagator, input_gains


@functools.lru_cache(maxsize=64)
def _rollout_coefficients(
    n_steps: int,
    dt: float,
    tau: float,
    alpha_z: float,
    beta_z: float,
    alpha_s: float,
    centres: tuple[float, ...],
    widths: tuple[float, ...],
    forcing: str,
    substeps: int,
) -> np.ndarray:
    """RK4 responses at the frames to unit inputs, float64, shape ``(n_steps, 3 + K)``.

    Columns: start position, start velocity, goal, then each basis function ``k`` as
    forcing (the design column at the exact phase of every RK4 stage time).  Any rollout
    is ``y = C[:, 0] y0 + C[:, 1] v0 + C[:, 2] g + a * C[:, 3:] @ w``.
    """
    n_kernels = len(centres)
    coefficients = np.zeros((n_steps, 3 + n_kernels))
    coefficients[0, 0] = 1.0
    if n_steps == 1:
        return coefficients
    step = dt / substeps
    propagator, input_gains = _rk4_step_matrices(alpha_z, beta_z, tau, step)

    # Inputs b(t) on the acceleration at every RK4 stage time t_q = q * step / 2.
    n_samples = 2 * substeps * (n_steps - 1) + 1
    sample_times = torch.arange(n_samples, dtype=torch.float64) * (0.5 * step)
    s = torch.exp(-alpha_s * sample_times / tau)
    design = design_matrix(
        s,
        torch.tensor(centres, dtype=torch.float64),
        torch.tensor(widths, dtype=torch.float64),
        forcing,  # type: ignore[arg-type]
    ).numpy()
    inputs = np.zeros((n_samples, 3 + n_kernels))
    inputs[:, 2] = alpha_z * beta_z / tau**2
    inputs[:, 3:] = design / tau**2

    # One frame interval = `substeps` RK4 steps = 2*substeps+1 input samples; its effect
    # from zero state is a fixed (2, 2*substeps+1) window, the same for every interval.
    window = np.zeros((2, 2 * substeps + 1))
    frame_propagator = np.eye(2)
    for i in reversed(range(substeps)):  # effect of sub-step i after the remaining ones
        window[:, 2 * i : 2 * i + 3] += frame_propagator @ input_gains
        frame_propagator = frame_propagator @ propagator
    windows = np.lib.stride_tricks.sliding_window_view(inputs, 2 * substeps + 1, axis=0)
    frame_inputs = np.einsum("iq,ncq->nic", window, windows[:: 2 * substeps])  # (n-1, 2, C)

    state = np.zeros((2, 3 + n_kernels))
    state[0, 0] = state[1, 1] = 1.0
    for n in range(n_steps - 1):
        state = frame_propagator @ state + frame_inputs[n]
        coefficients[n + 1] = state[0]
    coefficients.setflags(write=False)
    return coefficients


def rollout_coefficients(
    n_steps: int,
    dt: float,
    tau: float,
    *,
    alpha_z: float,
    beta_z: float,
    alpha_s: float,
    centres: Tensor,
    widths: Tensor,
    forcing: ForcingForm = "paper",
    substeps: int = DEFAULT_SUBSTEPS,
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
) -> Tensor:
    """The rollout as a linear map, shape ``(n_steps, 3 + K)``: every rollout of
    :func:`rollout` is ``y = C[:, 0] y0 + C[:, 1] v0 + C[:, 2] g + C[:, 3:] @ (a w)``
    (``a`` the amplitude of the ``"standard"`` form, 1 for ``"paper"``); the columns are
    the RK4 responses at the frames to a unit start, start velocity, goal and kernel weight.
    """
    # hashable arguments for the cache: Python numbers, the kernels as tuples of floats
    constants = (float(dt), float(tau), float(alpha_z), float(beta_z), float(alpha_s))
    kernels = (tuple(centres.detach().cpu().tolist()), tuple(widths.detach().cpu().tolist()))
    coefficients = _rollout_coefficients(int(n_steps), *constants, *kernels, forcing, int(substeps))
    return torch.tensor(coefficients, dtype=dtype, device=device)


def rollout(
    w: Tensor,
    y0: Tensor,
    goal: Tensor,
    n_steps: int,
    dt: float,
    tau: float,
    *,
    alpha_z: float = DEFAULT_ALPHA_Z,
    beta_z: float | None = None,
    alpha_s: float = DEFAULT_ALPHA_S,
    centres: Tensor | None = None,
    widths: Tensor | None = None,
    forcing: ForcingForm = "paper",
    initial_velocity: Tensor | None = None,
    substeps: int = DEFAULT_SUBSTEPS,
    amplitude_floor: float = DEFAULT_AMPLITUDE_FLOOR,
) -> Tensor:
    """Integrate the DMP from ``t = 0`` on the grid ``t_n = n dt``; shape ``(B, n_steps, D)``.

    RK4 with ``substeps`` steps per frame interval (module docstring), from the start ``y0``
    (B, D) with ``yd(0) = initial_velocity`` (B, D; ``None``: zero) towards the attractor
    ``goal`` (B, D), with the forcing weights ``w`` (B, D, K); ``n_steps`` output frames
    (the first is ``y0``), ``dt`` the frame spacing (s), ``tau`` the time constant (s;
    ``2 * tau_fit`` is half speed), ``beta_z=None``: ``alpha_z / 4``.  ``centres``, ``widths``
    (K,): the kernels, ``None``: the defaults for ``K`` (:func:`kernel_centres`,
    :func:`kernel_widths` with overlap 0.8), constants of the integrator (no gradient flows
    into them).  ``"standard"`` forcing takes its amplitude ``g - y0`` from these
    ``goal``/``y0``, floored by ``amplitude_floor``.

    Differentiable with respect to ``w``, ``y0``, ``goal`` and ``initial_velocity``.
    """
    _check_forcing(forcing)
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    beta_z = alpha_z / 4.0 if beta_z is None else beta_z
    n_kernels = w.shape[-1]
    if centres is None:
        centres = kernel_centres(n_kernels, alpha_s)
    if widths is None:
        widths = kernel_widths(centres, DEFAULT_KERNEL_OVERLAP)
    if centres.shape[-1] != n_kernels or widths.shape[-1] != n_kernels:
        raise ValueError(f"weights have {n_kernels} kernels, centres/widths {centres.shape[-1]}")
    coefficients = rollout_coefficients(
        n_steps,
        dt,
        tau,
        alpha_z=alpha_z,
        beta_z=beta_z,
        alpha_s=alpha_s,
        centres=centres,
        widths=widths,
        forcing=forcing,
        substeps=substeps,
        dtype=w.dtype,
        device=w.device,
    )
    amplitude = forcing_amplitude(goal, y0, forcing, amplitude_floor)
    if amplitude is not None:
        w = w * amplitude[..., None]
    if initial_velocity is None:
        initial_velocity = torch.zeros_like(y0)
    # numpy's, not torch's: torch.broadcast_shapes imports sympy (1 s) on its first call.
    batch_shape = np.broadcast_shapes(y0.shape, initial_velocity.shape, goal.shape, w.shape[:-1])
    y0, initial_velocity, goal = (x.expand(batch_shape) for x in (y0, initial_velocity, goal))
    w = w.expand(*batch_shape, n_kernels)
    # superposition: y = C[:, 0] y0 + C[:, 1] v0 + C[:, 2] g + C[:, 3:] (a w)
    inputs = torch.cat(
        [y0[..., None, :], initial_velocity[..., None, :], goal[..., None, :], w.transpose(-1, -2)],
        dim=-2,
    )  # (B, 3 + K, D)
    return torch.matmul(coefficients, inputs)


def _check_forcing(forcing: str) -> None:
    if forcing not in FORCING_FORMS:
        raise ValueError(f"forcing must be one of {FORCING_FORMS}, got {forcing!r}")


# --------------------------------------------------------------------------------------
# estimator
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(eq=False)
class DMP:
    """Discrete DMPs for a batch of demonstrations, scikit-learn style.

    Hyper-parameters (the dataclass fields, commented below) are stored unchanged;
    :meth:`fit` sets the fitted state (trailing underscore).  Arrays in, arrays out: fitted attributes and
    :meth:`predict` results are numpy arrays if ``Y`` was one, torch tensors otherwise
    (same dtype and device as ``Y``).

    Fitted attributes: ``weights_`` (B, D, K), ``y0_`` (B, D), ``goal_`` (B, D), ``v0_``
    (B, D), ``tau_`` and ``dt_`` (s), ``n_steps_``, ``alpha_s_``, ``beta_z_``,
    ``centres_`` and ``widths_`` (K,), ``design_`` (T, K), ``forcing_targets_`` (B, T, D)
    (eq. 7) and ``forcing_`` (B, T, D), the fitted forcing at the frames, so that
    ``L(f_t, f_s)`` of eq. 9 is ``forcing_targets_`` against ``forcing_``.
    A single demonstration ``(T, D)`` is accepted and gives unbatched results.
    """

    n_kernels: int = DEFAULT_N_KERNELS  # K kernels per channel
    alpha_z: float = DEFAULT_ALPHA_Z  # transformation-system gains alpha_z, beta_z
    beta_z: float | None = None  # None: alpha_z / 4
    alpha_s: float | None = None  # canonical decay; None: ln 100, s(t_end) = 0.01
    forcing: ForcingForm = "paper"  # "paper" (eq. 4) or "standard" (s (g - y0) factor)
    ridge: float = DMPSettings.ridge  # Tikhonov coefficient of the weight regression
    substeps: int = DEFAULT_SUBSTEPS  # RK4 steps per frame interval in predict
    kernel_overlap: float = DEFAULT_KERNEL_OVERLAP  # value of kernel i at centre i + 1
    # "demo": start with the demonstration's estimated initial velocity (consistent with
    # the forcing targets), or "zero"
    initial_velocity: Literal["demo", "zero"] = "demo"
    amplitude_floor: float = DEFAULT_AMPLITUDE_FLOOR  # floor on |g - y0| ("standard" form)

    def fit(self, Y: np.ndarray | Tensor, dt: float | None = None) -> DMP:
        """Fit one DMP per demonstration and channel of ``Y`` (B, T, D) or (T, D), numpy or
        torch; ``dt``: frame spacing (s), ``None``: normalised time, ``dt = 1 / (T - 1)``."""
        _check_forcing(self.forcing)
        if self.initial_velocity not in ("demo", "zero"):
            raise ValueError(
                f"initial_velocity must be 'demo' or 'zero', got {self.initial_velocity!r}"
            )
        self._numpy_io = isinstance(Y, np.ndarray)
        y = torch.as_tensor(Y)
        if not y.is_floating_point():
            y = y.to(torch.get_default_dtype())
        if y.ndim not in (2, 3):
            raise ValueError(f"Y must have shape (B, T, D) or (T, D), got {tuple(y.shape)}")
        n_frames = y.shape[-2]
        dt = 1.0 / (n_frames - 1) if dt is None else float(dt)

        alpha_s = DEFAULT_ALPHA_S if self.alpha_s is None else float(self.alpha_s)
        beta_z = self.alpha_z / 4.0 if self.beta_z is None else float(self.beta_z)
        tau = (n_frames - 1) * dt
        centres = kernel_centres(self.n_kernels, alpha_s, dtype=y.dtype, device=y.device)
        widths = kernel_widths(centres, self.kernel_overlap)
        s = phase(n_frames, dt, tau, alpha_s, dtype=y.dtype, device=y.device)
        design = design_matrix(s, centres, widths, self.forcing)
        y0, goal = y[..., 0, :], y[..., -1, :]
        amplitude = forcing_amplitude(goal, y0, self.forcing, self.amplitude_floor)
        if amplitude is not None and bool(((goal - y0).abs() < self.amplitude_floor).any()):
            warnings.warn(
                "forcing='standard' with |g - y0| < amplitude_floor in some channels "
                f"(floor {self.amplitude_floor} used there): goal changes are strongly "
                "amplified in those channels; consider forcing='paper'",
                RuntimeWarning,
                stacklevel=2,
            )
        f_t = forcing_targets(y, dt, tau, self.alpha_z, beta_z, goal)
        weights = fit_forcing_weights(f_t, design, amplitude, self.ridge)
        if self.initial_velocity == "demo":
            v0 = derivatives(y[..., :4, :], dt)[0][..., 0, :]
        else:
            v0 = torch.zeros_like(y0)

        self._dtype, self._device = y.dtype, y.device
        self.dt_, self.tau_, self.n_steps_ = dt, tau, n_frames
        self.alpha_s_, self.beta_z_ = alpha_s, beta_z
        self.centres_, self.widths_ = self._output(centres), self._output(widths)
        self.design_ = self._output(design)
        self.weights_ = self._output(weights)
        self.y0_, self.goal_, self.v0_ = self._output(y0), self._output(goal), self._output(v0)
        self.forcing_targets_ = self._output(f_t)
        self.forcing_ = self._output(forcing_term(weights, design, amplitude))
        return self

    def predict(
        self,
        n_steps: int | None = None,
        tau: float | None = None,
        goal: np.ndarray | Tensor | None = None,
        y0: np.ndarray | Tensor | None = None,
    ) -> np.ndarray | Tensor:
        """Roll out the fitted DMPs on the grid ``t_n = n * dt_``, shape ``(B, n_steps, D)``.

        ``n_steps`` output frames, ``None``: the whole movement at this ``tau``,
        ``round((n_steps_ - 1) * tau / tau_) + 1``; ``tau``: time constant (s), ``None``:
        ``tau_`` (``2 * tau_`` is half speed); ``goal``, ``y0``: new attractor / start, shape
        ``(B, D)`` or ``(D,)``, ``None``: the fitted ones.
        """
        if not hasattr(self, "weights_"):
            raise RuntimeError("DMP is not fitted; call fit first")
        tau = self.tau_ if tau is None else float(tau)
        if n_steps is None:
            n_steps = int(round((self.n_steps_ - 1) * tau / self.tau_)) + 1
        weights = self._input(self.weights_)
        start = self._input(self.y0_ if y0 is None else y0)
        target = self._input(self.goal_ if goal is None else goal)
        start, target = torch.broadcast_tensors(start, target)
        # keep the scaled velocity z = tau * yd: the demonstration's speed scales by tau_/tau
        v0 = self._input(self.v0_) * (self.tau_ / tau)
        y = rollout(
            weights,
            start,
            target,
            n_steps,
            self.dt_,
            tau,
            alpha_z=self.alpha_z,
            beta_z=self.beta_z_,
            alpha_s=self.alpha_s_,
            centres=self._input(self.centres_),
            widths=self._input(self.widths_),
            forcing=self.forcing,
            initial_velocity=v0,
            substeps=self.substeps,
            amplitude_floor=self.amplitude_floor,
        )
        return self._output(y)

    # ----------------------------------------------------------------------------------

    def _output(self, x: Tensor) -> np.ndarray | Tensor:
        return x.detach().cpu().numpy() if self._numpy_io else x

    def _input(self, x: np.ndarray | Tensor) -> Tensor:
        return torch.as_tensor(x, dtype=self._dtype, device=self._device)
