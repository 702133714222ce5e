"""AE-DMP (paper II-C, eq. 9), its sparse variant (II-D, eq. 10) and the non-integrated
model, checked against independent computations with the aedmp.dmp core and numpy."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from aedmp import dmp as dmp_core
from aedmp.models.aedmp import AEDMP, non_integrated_reconstruction
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.models.training import (
    autoencoder_from_checkpoint,
    finetune_aedmps,
    train_autoencoder_run,
)
from aedmp.settings import AutoencoderSettings, DMPSettings, PretrainSettings

T, D, K, ALPHA_Z = 70, 50, 20, 25.0
HIDDEN = (36, 20, 5)


@pytest.fixture(scope="module")
def walking(walking_dataset):
    return walking_dataset


@pytest.fixture(scope="module")
def x3(walking) -> torch.Tensor:
    """Three real walking demonstrations (3, 70, 50), normalised."""
    return torch.as_tensor(walking.sequences[:3], dtype=torch.float64)


@pytest.fixture(scope="module")
def ae_ckpt(walking):
    """An autoencoder briefly pre-trained on those three demonstrations (about 1 s)."""
    torch.set_num_threads(1)
    ckpt, _ = train_autoencoder_run(
        walking.sequences[:3],
        AutoencoderSettings(hidden=HIDDEN, masking_p=0.1),
        PretrainSettings(epochs=200, lr=1e-2, batch=4096, device="cpu"),
        seed=0,
    )
    return ckpt


def make_model(ae_ckpt, n_demos=3, lam=1e-7, eta=0.0, ridge=1e-6) -> AEDMP:
    layer = LatentDMPLayer(T, DMPSettings(n_kernels=K, alpha_z=ALPHA_Z, ridge=ridge))
    return AEDMP(autoencoder_from_checkpoint(ae_ckpt), n_demos, layer, lam, eta).double()


def independent_forcing(y: torch.Tensor, w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """f_t (eq. 7) of y (B, T, k) and f_s (eq. 4) of w (B, k, K), from the functional core."""
    dt = 1.0 / (T - 1)
    f_t = dmp_core.forcing_targets(y, dt, 1.0, ALPHA_Z, ALPHA_Z / 4)
    centres = dmp_core.kernel_centres(K)
    s = dmp_core.phase(T, dt, 1.0, dtype=torch.float64)
    design = dmp_core.basis_functions(s, centres, dmp_core.kernel_widths(centres))  # Ψ_i / ΣΨ_j
    f_s = torch.einsum("tk,bdk->btd", design, w)
    return f_t, f_s


# ---------------------------------------------------------------------------- forward


def test_forward_shapes(ae_ckpt, x3):
    model = make_model(ae_ckpt).eval()
    z, y_roll, y, f_t, f_s = model(x3, torch.arange(3))
    assert z.shape == (3, T, D)
    for t in (y_roll, y, f_t, f_s):
        assert t.shape == (3, T, 5)
    assert model.forcing_weights.shape == (3, 5, K)
    # the rollout starts at the encoded start and z̃ is its decoding
    torch.testing.assert_close(y_roll[:, 0], y[:, 0], rtol=0, atol=1e-12)
    torch.testing.assert_close(z, model.autoencoder.decode(y_roll), rtol=0, atol=0)
    # demo_index selects the weight set: a subset of demonstrations gives the same rows
    z1 = model(x3[[2]], torch.tensor([2]))[0]
    torch.testing.assert_close(z1, z[[2]], rtol=0, atol=1e-12)


def test_train_mode_latent_is_encoding_of_masked_input(ae_ckpt, x3):
    model = make_model(ae_ckpt).train()
    y = model.latent(x3, torch.Generator().manual_seed(4))
    ref = model.autoencoder.encode(model.autoencoder.corrupt(x3, torch.Generator().manual_seed(4)))
    torch.testing.assert_close(y, ref, rtol=0, atol=0)
    model.eval()
    torch.testing.assert_close(model.latent(x3), model.autoencoder.encode(x3), rtol=0, atol=0)


# ------------------------------------------------------------------------- loss terms


def test_forcing_term_is_sum_of_squared_eq7_residuals(ae_ckpt, x3):
    model = make_model(ae_ckpt, lam=1e-7)
    model.init_forcing_weights(x3)
    with torch.no_grad():
        model.forcing_weights.add_(
            0.5 * torch.randn(model.forcing_weights.shape, dtype=torch.float64)
        )
    model.eval()
    idx = torch.arange(3)
    terms = model.loss_terms(x3, idx)
    with torch.no_grad():
        y = model.autoencoder.encode(x3)
    f_t, f_s = independent_forcing(y, model.forcing_weights.detach())
    expected = ((f_t - f_s) ** 2).sum()
    torch.testing.assert_close(terms["forcing"] * 3, expected, rtol=1e-12, atol=0)
    # eq. 7 by hand in the interior: central differences, g = last frame, τ = 1
    yn, ft = y.detach().numpy(), f_t.numpy()
    dt = 1.0 / (T - 1)
    ydd = (yn[:, 2:] - 2 * yn[:, 1:-1] + yn[:, :-2]) / dt**2
    yd = (yn[:, 2:] - yn[:, :-2]) / (2 * dt)
    g = yn[:, -1:, :]
    ft_hand = ydd - ALPHA_Z * (ALPHA_Z / 4 * (g - yn[:, 1:-1]) - yd)
    np.testing.assert_allclose(ft[:, 1:-1], ft_hand, rtol=1e-9, atol=1e-7)
    # the other terms and the total
    z, y_rollout = model(x3, idx)[:2]
    torch.testing.assert_close(
        terms["reconstruction"] * 3, ((x3 - z) ** 2).sum(), rtol=1e-12, atol=0
    )
    # eq. 10 on the feature layer the decoder reads: the DMP layer's output
    torch.testing.assert_close(terms["sparsity"] * 3, y_rollout.abs().sum(), rtol=1e-12, atol=0)
    torch.testing.assert_close(
        terms["total"], terms["reconstruction"] + 1e-7 * terms["forcing"], rtol=1e-12, atol=0
    )


def _grads(model, loss):
    model.zero_grad(set_to_none=True)
    loss.backward()
    return {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}


def test_lambda_zero_forcing_has_no_influence_on_gradients(ae_ckpt, x3, monkeypatch):
    idx = torch.arange(3)
    model = make_model(ae_ckpt, lam=0.0)
    model.init_forcing_weights(x3)
    model.eval()
    g_total = _grads(model, model.loss_terms(x3, idx)["total"])
    g_rec = _grads(model, model.loss_terms(x3, idx)["reconstruction"])
    assert g_total.keys() == g_rec.keys() and "forcing_weights" in g_total
    for n in g_total:
        assert torch.equal(g_total[n], g_rec[n]), n
    # replacing f_s with something else entirely does not move a single gradient at λ = 0
    real_forcing = model.dmp.forcing
    monkeypatch.setattr(
        model.dmp, "forcing", lambda w, y0=None, goal=None: 1e3 * real_forcing(w, y0, goal) + 7.0
    )
    g_patched = _grads(model, model.loss_terms(x3, idx)["total"])
    for n in g_total:
        assert torch.equal(g_total[n], g_patched[n]), n
    monkeypatch.undo()
    # ... while at λ > 0 the forcing term does change them (weights and encoder alike)
    model.lambda_forcing = 1e-6
    g_lam = _grads(model, model.loss_terms(x3, idx)["total"])
    assert not torch.allclose(g_lam["forcing_weights"], g_total["forcing_weights"])
    assert not torch.allclose(g_lam["autoencoder.weights.0"], g_total["autoencoder.weights.0"])
    assert torch.equal(
        g_lam["autoencoder.decoder_biases.0"], g_total["autoencoder.decoder_biases.0"]
    )


def test_init_forcing_weights_is_least_squares(ae_ckpt, x3):
    model = make_model(ae_ckpt, ridge=0.0)
    model.autoencoder.train()  # init must use the evaluation-mode encoder regardless
    model.init_forcing_weights(x3)
    assert model.autoencoder.training  # mode restored
    w = model.forcing_weights.detach()
    with torch.no_grad():
        y = model.autoencoder.eval().encode(x3)
    f_t, _ = independent_forcing(y, w)
    centres = dmp_core.kernel_centres(K)
    design = dmp_core.basis_functions(
        dmp_core.phase(T, 1 / (T - 1), 1.0, dtype=torch.float64),
        centres,
        dmp_core.kernel_widths(centres),
    ).numpy()
    for b in range(3):
        w_np = np.linalg.lstsq(design, f_t[b].numpy(), rcond=None)[0].T  # (k, K)
        np.testing.assert_allclose(w[b].numpy(), w_np, rtol=1e-7, atol=1e-6 * np.abs(w_np).max())

    def residual(weights):
        return float(((f_t - independent_forcing(y, weights)[1]) ** 2).sum())

    r0 = residual(w)
    gen = torch.Generator().manual_seed(0)
    for scale in (1e-3, 1e-1, 10.0):
        for _ in range(5):
            delta = torch.randn(w.shape, generator=gen, dtype=torch.float64) * scale
            assert residual(w + delta) > r0
    # the config's ridge (1e-6) gives the ridge solution (XᵀX + rI)⁻¹ Xᵀ f_t
    ridged = make_model(ae_ckpt, ridge=1e-6)
    ridged.init_forcing_weights(x3)
    a = design.T @ design + 1e-6 * np.eye(K)
    w_ridge = np.stack([np.linalg.solve(a, design.T @ f_t[b].numpy()).T for b in range(3)])
    np.testing.assert_allclose(
        ridged.forcing_weights.detach().numpy(),
        w_ridge,
        rtol=1e-6,
        atol=1e-6 * np.abs(w_ridge).max(),
    )


# ---------------------------------------------------------------------------- training


def _finetune(ae_ckpt, x, lam, eta, epochs=40, lr=1e-3):
    model = make_model(ae_ckpt, n_demos=x.shape[0], lam=lam, eta=eta)
    model.init_forcing_weights(x)
    (history,) = finetune_aedmps([model], x, epochs=epochs, lr=lr)
    return model, history


def test_joint_loss_decreases_on_real_walking(ae_ckpt, x3):
    torch.set_num_threads(1)
    model, history = _finetune(ae_ckpt, x3, lam=1e-7, eta=0.0, epochs=40)
    totals = [e["total"] for e in history.epochs]
    assert len(totals) == 40
    assert totals[-1] < 0.95 * totals[0], (totals[0], totals[-1])
    assert np.all(np.diff(totals[-10:]) < 0)  # still going down at the end
    # the trained model, evaluated from scratch, is as good as the last training loss says
    with torch.no_grad():
        final = model.eval().loss_terms(x3, torch.arange(3))["total"].item()
    assert final < totals[0]
    assert abs(final - totals[-1]) / totals[-1] < 0.02


def test_sparsity_term_reduces_mean_abs_features(ae_ckpt, x3):
    torch.set_num_threads(1)
    dense, _ = _finetune(ae_ckpt, x3, lam=1e-7, eta=0.0, epochs=40)
    sparse, _ = _finetune(ae_ckpt, x3, lam=1e-7, eta=1.0, epochs=40)
    idx = torch.arange(3)
    y_dense = dense.reconstruct(x3, idx)["latent_rollout"].abs().mean().item()
    y_sparse = sparse.reconstruct(x3, idx)["latent_rollout"].abs().mean().item()
    assert y_sparse < 0.95 * y_dense, (y_sparse, y_dense)


# -------------------------------------------------------------------------- evaluation


def test_reconstruct_is_eval_mode_and_restores_mode(ae_ckpt, x3):
    model = make_model(ae_ckpt, lam=1e-7)
    model.init_forcing_weights(x3)
    model.train()
    out = model.reconstruct(x3, torch.arange(3))
    assert model.training and model.autoencoder.training
    y = model.autoencoder.eval().encode(x3)
    torch.testing.assert_close(out["latent"], y, rtol=0, atol=0)
    w = model.forcing_weights.detach()
    y_roll = model.dmp.rollout(w, y[:, 0], y[:, -1], model.dmp.initial_velocity(y))
    torch.testing.assert_close(out["latent_rollout"], y_roll, rtol=0, atol=1e-12)
    torch.testing.assert_close(
        out["reconstruction"], model.autoencoder.decode(y_roll), rtol=0, atol=1e-12
    )


def test_non_integrated_equals_decoded_latent_dmp(ae_ckpt, x3):
    ae = autoencoder_from_checkpoint(ae_ckpt)
    layer = LatentDMPLayer(T, DMPSettings(n_kernels=K, alpha_z=ALPHA_Z, ridge=1e-6))
    out = non_integrated_reconstruction(ae, layer, x3)
    # independently: encode (eval mode), fit + roll out the estimator DMP in latent space, decode
    ae.eval()
    y = ae.encode(x3).detach()
    rolled = (
        dmp_core.DMP(n_kernels=K, alpha_z=ALPHA_Z, forcing="paper", ridge=1e-6)
        .fit(y.numpy())
        .predict()
    )
    z_ref = ae.decode(torch.as_tensor(rolled)).detach()
    torch.testing.assert_close(out["latent"], y, rtol=0, atol=0)
    torch.testing.assert_close(out["latent_rollout"], torch.as_tensor(rolled), rtol=1e-9, atol=1e-9)
    torch.testing.assert_close(out["reconstruction"], z_ref, rtol=1e-9, atol=1e-9)
    # the rollout is a DMP of the latent, not the latent itself, and decoding is not the identity
    assert (out["latent_rollout"] - y).abs().max() > 1e-6
    assert ((out["reconstruction"] - x3) ** 2).mean() < ((x3 - x3.mean()) ** 2).mean()


def test_the_latent_dmp_base_needs_a_latent_and_a_loss():
    from aedmp.models.autoencoder import TiedDenoisingAutoencoder
    from aedmp.models.dmp_layer import LatentDMPModel

    class NoLoss(LatentDMPModel):
        def latent_mean(self, x):
            return x

    with pytest.raises(TypeError, match="loss_terms_of"):
        NoLoss("net", TiedDenoisingAutoencoder(), 2, LatentDMPLayer(70), 0.0)
