"""Tests of the batched, differentiable DMP core (:mod:`aedmp.dmp`).

Independent references: closed-form derivatives of polynomials and sines, a plain
numpy RK4 that steps each channel on its own, normal equations / ``numpy.linalg.lstsq``
for the regression, exact invariances of the ODE (time scaling, spatial scaling), and
``movement_primitives.dmp.DMP`` (test-only dependency) as an oracle. The estimator is tested
without regularisation (``ridge=0.0``), the minimum-norm least squares the references solve.
"""

from __future__ import annotations

import importlib
import math
import warnings

import numpy as np
import pytest
import torch

from aedmp import dmp
from aedmp.dmp import (
    DMP,
    basis_functions,
    derivatives,
    design_matrix,
    fit_forcing_weights,
    forcing_amplitude,
    forcing_targets,
    forcing_term,
    kernel_centres,
    kernel_widths,
    phase,
    rollout,
)

F64 = torch.float64


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def moving_demo(n_frames: int) -> np.ndarray:
    """(1, T, 3): minimum jerk + sinusoids, non-zero start and end velocity; the third
    channel is cyclic (g == y0)."""
    u = np.linspace(0.0, 1.0, n_frames)
    return np.stack(
        [
            minimum_jerk(u) + 0.3 * np.sin(2 * np.pi * 1.5 * u),
            -0.5 * minimum_jerk(u) + 0.2 * np.cos(2 * np.pi * u),
            0.4 * np.sin(2 * np.pi * u),
        ],
        axis=1,
    )[None]


def resting_demo(n_frames: int, n_demos: int = 1) -> np.ndarray:
    """(B, T, 2): minimum jerk + enveloped sinusoid; at rest (zero velocity and
    acceleration) at both ends."""
    u = np.linspace(0.0, 1.0, n_frames)
    envelope = 16 * (u * (1 - u)) ** 2
    demos = []
    for b in range(n_demos):
        demos.append(
            np.stack(
                [
                    (1.0 + 0.3 * b) * minimum_jerk(u) + 0.3 * np.sin(2 * np.pi * 2 * u) * envelope,
                    -0.5 * minimum_jerk(u) + (0.2 - 0.1 * b) * np.sin(2 * np.pi * u) * envelope,
                ],
                axis=1,
            )
        )
    return np.stack(demos)


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


# --------------------------------------------------------------------------------------
# derivatives, phase, kernels
# --------------------------------------------------------------------------------------


def test_derivatives_exact_on_quadratics():
    rng = np.random.default_rng(0)
    dt = 0.037
    t = np.arange(9) * dt
    a, b, c = rng.normal(size=(3, 2, 1, 3))  # (B, 1, D) coefficients
    y = a + b * t[None, :, None] + c * t[None, :, None] ** 2
    yd, ydd = derivatives(torch.tensor(y), dt)
    np.testing.assert_allclose(
        yd.numpy(), np.broadcast_to(b + 2 * c * t[:, None], y.shape), atol=1e-12
    )
    np.testing.assert_allclose(ydd.numpy(), np.broadcast_to(2 * c, y.shape), atol=1e-10)


def test_acceleration_exact_on_cubics_and_scheme_second_order_everywhere():
    dt = 0.05
    t = np.arange(12) * dt
    y = 0.7 - t + 0.4 * t**2 - 1.3 * t**3
    _, ydd = derivatives(torch.tensor(y[:, None]), dt)
    np.testing.assert_allclose(ydd.numpy()[:, 0], 0.8 - 7.8 * t, atol=1e-9)

    # sin: the error at every frame (interior and both ends) falls ~4x per halving of dt
    errors = []
    for n_frames in (41, 81, 161):
        t = np.linspace(0.0, 1.0, n_frames)
        yd, ydd = derivatives(torch.tensor(np.sin(3 * t + 0.5)[:, None]), t[1] - t[0])
        yd, ydd = yd.numpy()[:, 0], ydd.numpy()[:, 0]
        pick = [0, n_frames // 2, n_frames - 1]  # the same times at every resolution
        errors.append(
            np.concatenate(
                [
                    np.abs(yd - 3 * np.cos(3 * t + 0.5))[pick],
                    np.abs(ydd + 9 * np.sin(3 * t + 0.5))[pick],
                ]
            )
        )
    for coarse, fine in zip(errors[:-1], errors[1:]):
        assert np.all(coarse / fine > 3.3), coarse / fine  # first order would give 2


def test_phase_centres_widths():
    s = phase(70, 1.0 / 69, 1.0, dtype=F64)
    assert s[0] == 1.0 and s[-1] == pytest.approx(0.01, rel=1e-12)
    np.testing.assert_allclose(
        s.numpy(), np.exp(-math.log(100) * np.linspace(0, 1, 70)), rtol=1e-12
    )
    # tau scales time: at tau = 2 the phase is at sqrt(0.01) at the old end time
    assert phase(70, 1.0 / 69, 2.0, dtype=F64)[-1] == pytest.approx(0.1, rel=1e-12)

    centres = kernel_centres(20)
    assert centres[0] == 1.0 and centres[-1] == pytest.approx(0.01)
    np.testing.assert_allclose(torch.log(centres).diff().numpy(), -math.log(100) / 19, rtol=1e-12)
    widths = kernel_widths(centres, overlap=0.8)
    # kernel i has value `overlap` at the next centre
    value_at_next = torch.exp(-((centres[1:] - centres[:-1]) ** 2) / (2 * widths[:-1] ** 2))
    np.testing.assert_allclose(value_at_next.numpy(), 0.8, rtol=1e-12)
    assert widths[-1] == widths[-2]

    basis = basis_functions(s, centres, widths)
    assert basis.shape == (70, 20)
    np.testing.assert_allclose(basis.sum(1).numpy(), 1.0, rtol=1e-12)
    raw = np.exp(-((s.numpy()[:, None] - centres.numpy()) ** 2) / (2 * widths.numpy() ** 2))
    np.testing.assert_allclose(
        basis.numpy(), raw / raw.sum(1, keepdims=True), rtol=1e-12, atol=1e-300
    )
    standard = design_matrix(s, centres, widths, "standard")
    np.testing.assert_allclose(standard.numpy(), basis.numpy() * s.numpy()[:, None], rtol=1e-12)


# --------------------------------------------------------------------------------------
# regression
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("ridge", [0.0, 0.3])
def test_weights_solve_the_least_squares_problem(ridge):
    rng = np.random.default_rng(1)
    s = phase(30, 1 / 29, 1.0, dtype=F64)
    centres = kernel_centres(8)
    design = design_matrix(s, centres, kernel_widths(centres), "standard")
    f_t = torch.tensor(rng.normal(size=(3, 30, 2)) * 50)
    amplitude = torch.tensor([[0.5, -2.0], [1.0, 0.05], [-0.3, 3.0]], dtype=F64)
    w = fit_forcing_weights(f_t, design, amplitude, ridge=ridge).numpy()
    w_paper = fit_forcing_weights(f_t, design, None, ridge=ridge).numpy()
    x = design.numpy()
    for b in range(3):
        for d in range(2):
            a = amplitude[b, d].item()
            normal = np.linalg.solve(
                a**2 * x.T @ x + ridge * np.eye(8), a * x.T @ f_t[b, :, d].numpy()
            )
            np.testing.assert_allclose(w[b, d], normal, rtol=1e-6, atol=1e-8)
            normal = np.linalg.solve(x.T @ x + ridge * np.eye(8), x.T @ f_t[b, :, d].numpy())
            np.testing.assert_allclose(w_paper[b, d], normal, rtol=1e-6, atol=1e-8)
            if ridge == 0.0:
                lstsq = np.linalg.lstsq(a * x, f_t[b, :, d].numpy(), rcond=None)[0]
                np.testing.assert_allclose(w[b, d], lstsq, rtol=1e-8, atol=1e-8)


# --------------------------------------------------------------------------------------
# integration
# --------------------------------------------------------------------------------------


def _numpy_rk4_rollout(
    w, y0, goal, v0, n_steps, dt, tau, forcing, substeps, alpha_s, centres, widths
):
    """Reference: classical RK4 on (y, yd), one channel at a time, forcing from scratch."""
    alpha_z, beta_z = 25.0, 6.25

    def forcing_at(t, weights, amplitude):
        s = math.exp(-alpha_s * t / tau)
        psi = np.exp(-((s - centres) ** 2) / (2 * widths**2))
        f = psi @ weights / psi.sum()
        return f * s * amplitude if forcing == "standard" else f

    out = np.zeros((w.shape[0], n_steps, w.shape[1]))
    h = dt / substeps
    for b in range(w.shape[0]):
        for d in range(w.shape[1]):
            g, amplitude = goal[b, d], goal[b, d] - y0[b, d]
            y, v = y0[b, d], v0[b, d]
            out[b, 0, d] = y

            def acc(t, y, v, g=g, weights=w[b, d], amplitude=amplitude):
                return (
                    alpha_z * (beta_z * (g - y) - tau * v) + forcing_at(t, weights, amplitude)
                ) / tau**2

            t = 0.0
            for n in range(1, n_steps):
                for _ in range(substeps):
                    k1y, k1v = v, acc(t, y, v)
                    k2y, k2v = v + h / 2 * k1v, acc(t + h / 2, y + h / 2 * k1y, v + h / 2 * k1v)
                    k3y, k3v = v + h / 2 * k2v, acc(t + h / 2, y + h / 2 * k2y, v + h / 2 * k2v)
                    k4y, k4v = v + h * k3v, acc(t + h, y + h * k3y, v + h * k3v)
                    y += h / 6 * (k1y + 2 * k2y + 2 * k3y + k4y)
                    v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
                    t += h
                out[b, n, d] = y
    return out


@pytest.mark.parametrize("forcing", ["paper", "standard"])
def test_rollout_equals_stepwise_rk4(forcing):
    rng = np.random.default_rng(2)
    w = rng.normal(size=(2, 3, 6)) * 40
    y0, goal, v0 = rng.normal(size=(3, 2, 3))
    n_steps, dt, tau, substeps = 13, 0.1, 1.7, 3  # tau != movement duration on purpose
    centres = kernel_centres(6)
    widths = kernel_widths(centres)
    ours = rollout(
        torch.tensor(w),
        torch.tensor(y0),
        torch.tensor(goal),
        n_steps,
        dt,
        tau,
        forcing=forcing,
        initial_velocity=torch.tensor(v0),
        substeps=substeps,
        amplitude_floor=0.0,
    ).numpy()
    reference = _numpy_rk4_rollout(
        w,
        y0,
        goal,
        v0,
        n_steps,
        dt,
        tau,
        forcing,
        substeps,
        dmp.DEFAULT_ALPHA_S,
        centres.numpy(),
        widths.numpy(),
    )
    np.testing.assert_allclose(ours, reference, rtol=1e-11, atol=1e-11)


def test_forcing_targets_invert_the_rollout():
    """A trajectory generated by the DMP gives back (eq. 7) the forcing that drove it, up
    to the O(dt^2) error of the derivative scheme."""
    rng = np.random.default_rng(3)
    w = torch.tensor(rng.normal(size=(2, 2, 10)) * 30)
    y0, goal, v0 = (torch.tensor(x) for x in rng.normal(size=(3, 2, 2)))
    tau = 2.5
    centres = kernel_centres(10)
    widths = kernel_widths(centres)
    for form in ("paper", "standard"):
        errors = []
        for n_frames in (401, 801):
            dt = tau / (n_frames - 1)
            y = rollout(
                w, y0, goal, n_frames, dt, tau, forcing=form, initial_velocity=v0, substeps=2
            )
            f_t = forcing_targets(y, dt, tau, goal=goal)
            design = design_matrix(phase(n_frames, dt, tau, dtype=F64), centres, widths, form)
            f = forcing_term(w, design, forcing_amplitude(goal, y0, form))
            errors.append((f_t - f).abs().max().item() / f.abs().max().item())
        assert errors[1] < 5e-3 and errors[0] / errors[1] > 3.5, errors


# --------------------------------------------------------------------------------------
# the estimator: reproduction, goal, tau, batching
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("forcing", ["paper", "standard"])
def test_reproduction_error_falls_with_n_kernels(forcing):
    y = moving_demo(400)
    errors, residuals = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # cyclic channel, standard form
        for n_kernels in (5, 10, 20, 40):
            model = DMP(ridge=0.0, n_kernels=n_kernels, forcing=forcing).fit(y, dt=2.0 / 399)
            errors.append(rms(model.predict() - y))
            residuals.append(rms(model.forcing_ - model.forcing_targets_))
    assert all(coarse > 2.5 * fine for coarse, fine in zip(errors[:-1], errors[1:])), errors
    assert all(coarse > 5 * fine for coarse, fine in zip(residuals[:-1], residuals[1:])), residuals
    assert errors[-1] < 2e-5  # movement range ~1.5


def test_paper_setting_reproduces_a_70_frame_demo():
    y = moving_demo(70)
    model = DMP(ridge=0.0).fit(y)  # 20 kernels, normalised time
    assert model.weights_.shape == (1, 3, 20) and model.tau_ == 1.0
    assert rms(model.predict() - y) < 5e-4
    # starting from rest instead of the demo's velocity is visibly worse here
    assert rms(DMP(ridge=0.0, initial_velocity="zero").fit(y).predict() - y) > 10 * rms(
        model.predict() - y
    )


@pytest.mark.parametrize("forcing", ["paper", "standard"])
def test_rollout_ends_at_goal(forcing):
    y = resting_demo(70, n_demos=2)
    model = DMP(ridge=0.0, forcing=forcing).fit(y, dt=0.02)
    assert np.abs(model.predict()[:, -1] - y[:, -1]).max() < 1e-3
    # Long after the movement (s ~ 1e-10) the standard form has reached g; the paper's
    # eq. 4 has no phase factor, so its forcing tends to f(s=0) and the rest point is
    # g + f(0) / (alpha_z beta_z).
    late = model.predict(n_steps=5 * 69 + 1)[:, -1]
    forcing_at_zero = np.einsum(
        "k,bdk->bd",
        basis_functions(
            torch.zeros(1, dtype=F64), torch.tensor(model.centres_), torch.tensor(model.widths_)
        )[0].numpy(),
        model.weights_,
    )
    rest = y[:, -1] if forcing == "standard" else y[:, -1] + forcing_at_zero / (25.0 * 6.25)
    np.testing.assert_allclose(late, rest, atol=1e-6)


@pytest.mark.parametrize("forcing", ["paper", "standard"])
def test_changed_goal_moves_the_end_point(forcing):
    y = resting_demo(70, n_demos=2)
    model = DMP(ridge=0.0, forcing=forcing, initial_velocity="zero").fit(y, dt=0.02)
    new_goal = y[:, -1] + np.array([[0.5, -0.3], [-0.4, 0.2]])
    moved = model.predict(goal=new_goal)
    assert np.abs(moved[:, -1] - new_goal).max() < 2e-3
    np.testing.assert_allclose(moved[:, 0], y[:, 0])  # start unchanged
    if forcing == "standard":
        # spatial scaling invariance of the standard form: y' - y0 = k (y - y0)
        k = (new_goal - y[:, 0]) / (y[:, -1] - y[:, 0])
        expected = y[:, :1] + k[:, None] * (model.predict() - y[:, :1])
        np.testing.assert_allclose(moved, expected, atol=1e-12)


def test_changed_start():
    y = resting_demo(70)
    model = DMP(ridge=0.0).fit(y, dt=0.02)
    start = y[:, 0] + np.array([[0.2, -0.1]])
    moved = model.predict(y0=start)
    np.testing.assert_allclose(moved[:, 0], start)
    assert np.abs(moved[:, -1] - y[:, -1]).max() < 2e-3  # still reaches the goal


@pytest.mark.parametrize("forcing", ["paper", "standard"])
def test_tau_two_is_half_speed(forcing):
    y = moving_demo(70)[:, :, :2]  # moving at both ends: the initial velocity must scale too
    model = DMP(ridge=0.0, forcing=forcing).fit(y)
    normal = model.predict()
    slow = model.predict(tau=2.0)
    assert slow.shape == (1, 139, 2)
    np.testing.assert_allclose(slow[:, ::2], normal, atol=1e-6)
    # and it is really slower: halfway through the slow run is the middle of the path
    assert np.abs(slow[:, 69] - normal[:, 69]).max() > 0.1


def test_batch_equals_one_by_one():
    ys = np.concatenate([resting_demo(50, n_demos=2), moving_demo(50)[:, :, :2]])
    for forcing in ("paper", "standard"):
        batch = DMP(ridge=0.0, forcing=forcing, n_kernels=12).fit(ys)
        predicted = batch.predict(tau=1.3, goal=ys[:, -1] + 0.1)
        for b in range(len(ys)):
            single = DMP(ridge=0.0, forcing=forcing, n_kernels=12).fit(ys[b : b + 1])
            np.testing.assert_allclose(batch.weights_[b], single.weights_[0], rtol=1e-10, atol=1e-9)
            np.testing.assert_allclose(batch.forcing_[b], single.forcing_[0], rtol=1e-10, atol=1e-9)
            np.testing.assert_allclose(
                predicted[b],
                single.predict(tau=1.3, goal=ys[b : b + 1, -1] + 0.1)[0],
                rtol=1e-10,
                atol=1e-12,
            )
        unbatched = DMP(ridge=0.0, forcing=forcing, n_kernels=12).fit(ys[1])
        assert unbatched.weights_.shape == (2, 12)
        np.testing.assert_allclose(unbatched.predict(), batch.predict()[1], atol=1e-12)


def test_numpy_and_torch_io_and_dtype():
    y = resting_demo(40)
    as_numpy = DMP(ridge=0.0).fit(y).predict()
    assert isinstance(as_numpy, np.ndarray)
    model = DMP(ridge=0.0).fit(torch.tensor(y, dtype=torch.float32))
    as_torch = model.predict()
    assert isinstance(as_torch, torch.Tensor) and as_torch.dtype == torch.float32
    assert isinstance(model.weights_, torch.Tensor) and isinstance(
        model.forcing_targets_, torch.Tensor
    )
    np.testing.assert_allclose(as_torch.numpy(), as_numpy, atol=1e-4)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu():
    y = torch.tensor(resting_demo(70, n_demos=3))
    cpu = DMP(ridge=0.0, forcing="standard").fit(y).predict(tau=1.5)
    gpu_model = DMP(ridge=0.0, forcing="standard").fit(y.cuda())
    gpu = gpu_model.predict(tau=1.5)
    assert gpu.device.type == "cuda" and gpu_model.weights_.device.type == "cuda"
    np.testing.assert_allclose(gpu.cpu().numpy(), cpu.numpy(), atol=1e-9)


# --------------------------------------------------------------------------------------
# standard form on cyclic channels
# --------------------------------------------------------------------------------------


def test_standard_form_on_cyclic_channel_is_guarded():
    y = moving_demo(70)  # channel 2 has g == y0 exactly
    with pytest.warns(RuntimeWarning, match="amplitude_floor"):
        standard = DMP(ridge=0.0, forcing="standard").fit(y)
    paper = DMP(ridge=0.0, forcing="paper").fit(y)
    assert np.isfinite(standard.weights_).all()
    amplitude = forcing_amplitude(torch.tensor(y[:, -1]), torch.tensor(y[:, 0]), "standard", 1e-2)
    assert abs(amplitude[0, 2].item()) == 1e-2  # g - y0 = sin(2 pi) ~ -2e-16
    # the floor bounds the weights (|w| ~ |f_t| / (floor * s)); reproduction is unaffected
    assert np.abs(standard.weights_[0, 2]).max() > 50 * np.abs(standard.weights_[0, 0]).max()
    cyclic_error = rms(standard.predict()[0, :, 2] - y[0, :, 2])
    assert cyclic_error < 2 * rms(paper.predict()[0, :, 2] - y[0, :, 2]) + 1e-4
    # the ill-conditioning it guards against: a goal change of 0.05 is amplified by 5x in the
    # standard form's cyclic channel, but just moves the end point in the paper form
    new_goal = y[:, -1] + 0.05
    standard_moved = standard.predict(goal=new_goal)[0, :, 2] - standard.predict()[0, :, 2]
    paper_moved = paper.predict(goal=new_goal)[0, :, 2] - paper.predict()[0, :, 2]
    assert np.abs(standard_moved).max() > 20 * 0.05
    assert np.abs(paper_moved).max() < 0.05 + 1e-9
    # without the floor the weights scale like 1 / |g - y0| (here ~1e-16)
    unguarded = fit_forcing_weights(
        torch.tensor(standard.forcing_targets_),
        torch.tensor(standard.design_),
        forcing_amplitude(torch.tensor(y[:, -1]), torch.tensor(y[:, 0]), "standard", 0.0),
    )
    assert unguarded[0, 2].abs().max().item() > 1e10 * np.abs(standard.weights_[0, 2]).max()


# --------------------------------------------------------------------------------------
# gradients
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("forcing", ["paper", "standard"])
def test_gradients_match_finite_differences(forcing):
    gen = torch.Generator().manual_seed(4)
    n_frames, dt, tau = 9, 0.1, 0.8

    def dmp_of_weights(w, y0, goal, v0):
        return rollout(
            w, y0, goal, n_frames, dt, tau, forcing=forcing, initial_velocity=v0, substeps=2
        )

    w = torch.randn(2, 2, 5, dtype=F64, generator=gen, requires_grad=True)
    y0, goal, v0 = (
        torch.randn(2, 2, dtype=F64, generator=gen, requires_grad=True) for _ in range(3)
    )
    with torch.no_grad():
        goal += 1.0  # keep |g - y0| away from the floor's kink
    assert torch.autograd.gradcheck(dmp_of_weights, (w, y0, goal, v0))

    centres = kernel_centres(5)
    design = design_matrix(
        phase(n_frames, dt, tau, dtype=F64), centres, kernel_widths(centres), forcing
    )

    def fit_then_rollout(demo):
        """Demo trajectory -> eq. 7 targets -> eq. 8 weights -> rollout (AE-DMP's path)."""
        y0, goal = demo[:, 0], demo[:, -1]
        amplitude = forcing_amplitude(goal, y0, forcing)
        f_t = forcing_targets(demo, dt, tau, goal=goal)
        weights = fit_forcing_weights(f_t, design, amplitude, ridge=1e-3)
        return rollout(
            weights, y0, goal, n_frames, dt, tau, forcing=forcing, substeps=2
        ), forcing_term(weights, design, amplitude)

    demo = torch.randn(2, n_frames, 2, dtype=F64, generator=gen)
    demo[:, -1] += 1.0
    demo.requires_grad_(True)
    assert torch.autograd.gradcheck(fit_then_rollout, (demo,))


# --------------------------------------------------------------------------------------
# oracle: movement_primitives
# --------------------------------------------------------------------------------------


def _movement_primitives_dmp():
    """The oracle's implementation module, ``movement_primitives.dmp._dmp`` (its functions,
    e.g. ``determine_forces``, are not re-exported by the package)."""
    return importlib.import_module("movement_primitives.dmp._dmp")


def _oracle(y: np.ndarray, t: np.ndarray, n_kernels: int):
    mp = _movement_primitives_dmp()
    model = mp.DMP(
        n_dims=y.shape[1], execution_time=t[-1], dt=t[1] - t[0], n_weights_per_dim=n_kernels
    )
    model.imitate(t, y)
    return mp, model


def _euler_richardson(model, dt: float) -> np.ndarray:
    """movement_primitives' semi-implicit Euler at int_dt = dt/100 and dt/200, Richardson
    extrapolated (the error is first order in int_dt) -- a ~1e-7 accurate ODE solution.

    (Its RK4 is not used: it evaluates the forcing at t + dt, t + 3dt/2, t + 2dt for the
    step from t to t + dt, i.e. one step late, which on 70 frames moves the path by ~0.08.)
    """
    solutions = []
    for divisions in (100, 200):
        model.int_dt = dt / divisions
        solutions.append(model.open_loop(step_function="euler-cython")[1])
    return 2 * solutions[1] - solutions[0]


def test_oracle_kernels_design_and_weights():
    n_frames, n_kernels = 70, 20
    t = np.linspace(0.0, 1.3, n_frames)
    y = resting_demo(n_frames)[0]
    mp, model = _oracle(y, t, n_kernels)
    term = model.forcing_term
    centres = kernel_centres(n_kernels)
    widths = kernel_widths(centres, overlap=term.overlap)
    np.testing.assert_allclose(centres.numpy(), term.centers, rtol=1e-13)
    np.testing.assert_allclose(1 / (2 * widths.numpy() ** 2), term.widths, rtol=1e-12)
    s = phase(n_frames, t[1] - t[0], t[-1], dtype=F64)
    np.testing.assert_allclose(s.numpy(), term.phase(t), rtol=1e-13)
    design = design_matrix(s, centres, widths, "standard")
    np.testing.assert_allclose(design.numpy(), term.design_matrix(t).T, rtol=1e-12, atol=1e-15)

    # same targets in -> same weights out; ours carry the (g - y0) factor separately
    targets = mp.determine_forces(t, y, model.alpha_y, model.beta_y, term.alpha_z, False)[0]
    amplitude = forcing_amplitude(torch.tensor(y[-1]), torch.tensor(y[0]), "standard")
    weights = fit_forcing_weights(torch.tensor(targets), design, amplitude)
    np.testing.assert_allclose(
        (weights * amplitude[:, None]).numpy(),
        term.weights_,
        rtol=1e-7,
        atol=1e-8 * np.abs(term.weights_).max(),
    )


def test_oracle_integration():
    """Same weights, start, goal: our RK4 rollout vs movement_primitives' integrator."""
    n_frames = 70
    t = np.linspace(0.0, 1.3, n_frames)
    dt = t[1] - t[0]
    y = resting_demo(n_frames)[0]
    _, model = _oracle(y, t, 20)
    reference = _euler_richardson(model, dt)
    amplitude = y[-1] - y[0]
    ours = rollout(
        torch.tensor(model.forcing_term.weights_ / amplitude[:, None]),
        torch.tensor(y[0]),
        torch.tensor(y[-1]),
        n_frames,
        dt,
        t[-1],
        forcing="standard",
    ).numpy()
    assert np.abs(ours - reference).max() < 2e-6
    # the forcing-free part (shared by both forcing forms)
    model.forcing_term.weights_[:] = 0.0
    reference = _euler_richardson(model, dt)
    for forcing in ("paper", "standard"):
        free = rollout(
            torch.zeros(2, 20, dtype=F64),
            torch.tensor(y[0]),
            torch.tensor(y[-1]) + 0.5,
            n_frames,
            dt,
            t[-1],
            forcing=forcing,
        ).numpy()
        model.configure(goal_y=y[-1] + 0.5)
        assert np.abs(free - _euler_richardson(model, dt)).max() < 2e-6


def test_oracle_fit_and_rollout_end_to_end():
    """Whole pipeline with matched settings (standard form, zero start velocity).

    The only remaining difference is the derivative estimate of the targets
    (movement_primitives: np.gradient applied twice, first-order ends, final velocity and
    acceleration set to 0; ours: the second-order scheme), an O(dt^2) discrepancy: it
    must shrink ~4x when the sampling is doubled.
    """
    gaps = []
    for n_frames in (70, 140):
        t = np.linspace(0.0, 1.3, n_frames)
        y = resting_demo(n_frames)[0]
        _, model = _oracle(y, t, 20)
        reference = _euler_richardson(model, t[1] - t[0])
        ours = (
            DMP(ridge=0.0, forcing="standard", initial_velocity="zero")
            .fit(y, dt=t[1] - t[0])
            .predict()
        )
        gaps.append(np.abs(ours - reference).max())
    assert gaps[0] < 2e-3  # movement range ~1.1
    assert gaps[0] / gaps[1] > 3.5, gaps
