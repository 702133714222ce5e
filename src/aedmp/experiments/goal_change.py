"""Changing the goal attractor of the latent DMP (paper III-F, Fig 11).

Model: the punching AE-DMP. Its demonstration's latent trajectory y = h_θ(x) (eval mode)
gives start ``y0 = y[0]``, goal ``g = y[T−1]`` and initial velocity; the forcing weights are
the model's own for that demonstration. The goal is shifted by every offset pair
``(δ_a, δ_b)`` of the grid ``experiments.goal_offsets × experiments.goal_offsets`` along the
two latent units of largest variance over the demonstration's frames (the paper's "two
largest variance neurons"), other units unchanged. Every rollout starts from the same
``y0`` and velocity and is decoded to joint space.

Checks, per offset:

* end point: ``‖ỹ_δ(t_end) − (g + δ)‖`` (the distance to the shifted goal), also relative to
  ``‖δ‖``; and ``shift_ratio = (ỹ_δ(t_end) − ỹ_0(t_end)) · δ / ‖δ‖²``: how much of the offset
  the end point follows. With the paper's forcing (eq. 4, no phase factor) the rollout at
  ``t_end`` is near, but not exactly at, g: the forcing does not vanish at the end. The
  system is linear, so the end point moves by ``h(t_end) δ`` with ``h`` the attractor's step
  response (goal 1, start 0, zero forcing; ``expected_shift_ratio``, ≈ 1 − 13.5 e^{−12.5}
  for α_z = 25, β_z = α_z/4, τ = 1), whatever the forcing.
* smoothness: mean squared jerk of the latent rollout (normalised time) and of the decoded
  joint trajectory (seconds), and its ratio to the unshifted rollout's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from aedmp.experiments.metrics import mean_squared_jerk


def top_variance_units(latent: np.ndarray, n: int = 2) -> list[int]:
    """Indices of the ``n`` units of largest variance over the frames of (…, T, k)."""
    latent = np.asarray(latent, dtype=np.float64)
    var = latent.reshape(-1, latent.shape[-1]).var(axis=0)
    return [int(u) for u in np.argsort(var)[::-1][:n]]


def offset_grid(offsets: Sequence[float]) -> np.ndarray:
    """All pairs (δ_a, δ_b), shape (n², 2), δ_a varying slowest."""
    o = np.asarray(offsets, dtype=np.float64)
    a, b = np.meshgrid(o, o, indexing="ij")
    return np.stack([a.ravel(), b.ravel()], axis=-1)


def shifted_goal_rollouts(
    layer,
    weights: torch.Tensor,
    y0: torch.Tensor,
    v0: torch.Tensor,
    goal: torch.Tensor,
    units: Sequence[int],
    grid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Rollouts (G, T, k) from the same start towards ``goal`` shifted by each grid row
    along ``units``; and the shifted goals (G, k)."""
    g = goal.detach().clone().repeat(grid.shape[0], 1)
    g[:, list(units)] += torch.as_tensor(grid, dtype=g.dtype)
    n = grid.shape[0]
    with torch.no_grad():
        roll = layer.rollout(
            weights[None].expand(n, -1, -1), y0[None].expand(n, -1), g, v0[None].expand(n, -1)
        )
    return roll.numpy(), g.numpy()


def step_response_end(layer) -> float:
    """h(t_end): the attractor's response at the last frame to a unit goal (start 0, rest, no forcing)."""
    w = torch.zeros(1, 1, layer.n_kernels, dtype=torch.float64)
    zero, one = torch.zeros(1, 1, dtype=torch.float64), torch.ones(1, 1, dtype=torch.float64)
    return float(layer.rollout(w, zero, one, zero)[0, -1, 0])


def run_goal_change(
    model,
    x_norm: np.ndarray,
    demo_index: int,
    offsets: Sequence[float],
    *,
    to_radians,
    dt_joint: float,
) -> tuple[dict, dict]:
    """The experiment for demonstration ``demo_index`` of the model (x_norm (T, D) its data)."""
    model.eval()
    ae, layer = model.autoencoder, model.dmp
    with torch.no_grad():
        y = ae.encode(torch.as_tensor(x_norm, dtype=torch.float64)[None])[0]
        v0 = layer.initial_velocity(y[None])[0]
        w = model.forcing_weights.detach()[demo_index]
    units = top_variance_units(y.numpy())
    grid = offset_grid(offsets)
    rollouts, goals = shifted_goal_rollouts(layer, w, y[0], v0, y[-1], units, grid)
    with torch.no_grad():
        joints = to_radians(ae.decode(torch.as_tensor(rollouts)).numpy())
        demo_rollout = layer.rollout(w[None], y[0][None], y[-1][None], v0[None])[0].numpy()
    zero = np.flatnonzero((grid == 0).all(axis=1))
    if zero.size == 0:  # the demonstration's own rollout is the unshifted one
        unshifted = demo_rollout
        with torch.no_grad():
            unshifted_joint = to_radians(ae.decode(torch.as_tensor(unshifted[None])).numpy())[0]
    else:
        unshifted, unshifted_joint = rollouts[zero[0]], joints[zero[0]]

    h_end = step_response_end(layer)
    dt_latent = layer.dt
    jerk0_latent = mean_squared_jerk(unshifted, dt_latent)
    jerk0_joint = mean_squared_jerk(unshifted_joint, dt_joint)
    unshifted_end_distance = float(np.linalg.norm(unshifted[-1] - y[-1].numpy()))
    per_offset = []
    for delta, roll, goal, joint in zip(grid, rollouts, goals, joints):
        norm = float(np.linalg.norm(delta))
        end_dist = float(np.linalg.norm(roll[-1] - goal))
        move = roll[-1, units] - unshifted[-1, units]
        entry = {
            "offset": delta.tolist(),
            "offset_norm": norm,
            "end_distance_to_goal": end_dist,
            "end_distance_relative_to_offset": end_dist / norm if norm > 0 else None,
            "shift_ratio": float(move @ delta / norm**2) if norm > 0 else None,
            "msj_latent": mean_squared_jerk(roll, dt_latent),
            "msj_joint_rad": mean_squared_jerk(joint, dt_joint),
        }
        entry["msj_latent_ratio_to_unshifted"] = entry["msj_latent"] / jerk0_latent
        entry["msj_joint_ratio_to_unshifted"] = entry["msj_joint_rad"] / jerk0_joint
        per_offset.append(entry)
    shifted = [e for e in per_offset if e["offset_norm"] > 0]
    summary = {
        "units": units,
        "latent_variance": np.asarray(y.numpy()).var(axis=0).tolist(),
        "expected_shift_ratio": h_end,
        "shift_ratio_min": min((e["shift_ratio"] for e in shifted), default=None),
        "shift_ratio_max": max((e["shift_ratio"] for e in shifted), default=None),
        "unshifted_end_distance_to_goal": unshifted_end_distance,
        "end_distance_max": max(e["end_distance_to_goal"] for e in per_offset),
        "end_distance_relative_max": max(
            (e["end_distance_relative_to_offset"] for e in shifted), default=None
        ),
        "msj_latent_unshifted": jerk0_latent,
        "msj_joint_unshifted": jerk0_joint,
        "msj_latent_ratio_max": max(e["msj_latent_ratio_to_unshifted"] for e in per_offset),
        "msj_joint_ratio_max": max(e["msj_joint_ratio_to_unshifted"] for e in per_offset),
        "per_offset": per_offset,
    }
    arrays = {
        "offsets": np.asarray(offsets, dtype=np.float64),
        "offset_grid": grid,
        "units": np.asarray(units),
        "goals": goals,
        "rollouts": rollouts,
        "joint_rad": joints,
        "demo_latent": y.numpy(),
        "demo_rollout": demo_rollout,
        "truth_rad": to_radians(np.asarray(x_norm)),
        "end_distance": np.array([e["end_distance_to_goal"] for e in per_offset]),
        "shift_ratio": np.array(
            [np.nan if e["shift_ratio"] is None else e["shift_ratio"] for e in per_offset]
        ),
    }
    return summary, arrays
