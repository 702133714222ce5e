"""Tied denoising autoencoder (paper II-A, eq. 1-2) and the training utilities around it
(determinism, checkpoints, device selection, a tiny end-to-end run on real walking data)."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from aedmp.models.autoencoder import TiedDenoisingAutoencoder, reconstruction_loss
from aedmp.models.engine import resolve_device
from aedmp.models.model_file import ModelFileError, load_model_file, save_model_file
from aedmp.models.training import autoencoder_from_checkpoint, train_autoencoder_run
from aedmp.settings import AutoencoderSettings, PretrainSettings

HIDDEN = (36, 20, 5)


def make_model(p: float = 0.2, seed: int = 0) -> TiedDenoisingAutoencoder:
    torch.manual_seed(seed)
    model = TiedDenoisingAutoencoder(50, HIDDEN, p).double()
    with torch.no_grad():  # non-zero biases, so that bias handling is exercised too
        for b in (*model.encoder_biases, *model.decoder_biases):
            b.uniform_(-0.3, 0.3)
    return model


def frames(n: int = 64, seed: int = 1) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.rand(n, 50, generator=g, dtype=torch.float64) * 2 - 1


def manual_encode(x, weights, biases, first_scale=1.0):
    h = x
    for i, (w, b) in enumerate(zip(weights, biases)):
        w = w * first_scale if i == 0 else w
        h = torch.tanh(h @ w.T + b)
    return h


def manual_decode(y, weights, biases):
    """Decoder written independently: layer l maps with W_lᵀ (g @ W_l == (W_lᵀ g)ᵀ)."""
    g = y
    for w, b in zip(reversed(list(weights)), reversed(list(biases))):
        g = torch.tanh(torch.einsum("...o,oi->...i", g, w) + b)
    return g


# ------------------------------------------------------------------------ shapes, tying


def test_shapes_sequence_batch():
    model = make_model()
    x = frames(4 * 70).reshape(4, 70, 50)
    for mode in (model.train, model.eval):
        mode()
        y = model.encode(x)
        assert y.shape == (4, 70, 5)
        assert model.decode(y).shape == (4, 70, 50)
        assert model(x).shape == (4, 70, 50)
    assert model.latent_dim == 5


def test_parameter_count_is_three_per_layer():
    model = make_model()
    params = list(model.parameters())
    assert len(params) == len(HIDDEN) * 3  # one W, one encoder bias, one decoder bias per layer
    sizes = (50, *HIDDEN)
    n_expected = sum(sizes[i] * sizes[i + 1] + sizes[i + 1] + sizes[i] for i in range(len(HIDDEN)))
    assert sum(p.numel() for p in params) == n_expected
    # no parameter (and no state_dict entry) for a separate decoder weight
    assert len(model.state_dict()) == len(HIDDEN) * 3


def test_decoder_uses_the_encoder_weight_objects():
    model = make_model().eval()
    x = frames()
    y = model.encode(x)
    ref = manual_decode(y, model.weights, model.decoder_biases)
    torch.testing.assert_close(model.decode(y), ref, rtol=0, atol=1e-12)
    # editing an encoder weight in place changes the decoder output exactly as the tied form says
    with torch.no_grad():
        model.weights[1].mul_(1.7)
    torch.testing.assert_close(
        model.decode(y), manual_decode(y, model.weights, model.decoder_biases), rtol=0, atol=1e-12
    )
    assert not torch.allclose(model.decode(y), ref)


def test_weight_gradient_is_sum_of_encoder_and_decoder_paths():
    """With tied weights dL/dW = dL/dW_enc + dL/dW_dec of an untied copy."""
    model = make_model(p=0.0).train()
    x = frames()
    loss = reconstruction_loss(x, model(x))
    loss.backward()
    enc_w = [w.detach().clone().requires_grad_(True) for w in model.weights]
    dec_w = [w.detach().clone().requires_grad_(True) for w in model.weights]
    enc_b = [b.detach() for b in model.encoder_biases]
    dec_b = [b.detach() for b in model.decoder_biases]
    z = manual_decode(manual_encode(x, enc_w, enc_b), dec_w, dec_b)
    untied = reconstruction_loss(x, z)
    torch.testing.assert_close(untied, loss.detach())
    untied.backward()
    for w, we, wd in zip(model.weights, enc_w, dec_w):
        torch.testing.assert_close(w.grad, we.grad + wd.grad, rtol=1e-10, atol=1e-12)
        assert we.grad.abs().sum() > 0 and wd.grad.abs().sum() > 0  # both paths contribute


def test_gradient_step_changes_decoder_through_shared_weight():
    """Freeze the decoder biases: the decoder output at a fixed latent still changes after
    one step on the reconstruction loss, so the decoder's weights are the trained ones."""
    model = make_model(p=0.0).train()
    for b in model.decoder_biases:
        b.requires_grad_(False)
    x = frames()
    y_fixed = torch.rand(16, 5, dtype=torch.float64) * 2 - 1
    before = model.decode(y_fixed).detach().clone()
    bias_before = [b.detach().clone() for b in model.decoder_biases]
    opt = torch.optim.SGD([p for p in model.parameters() if p.requires_grad], lr=0.1)
    opt.zero_grad()
    reconstruction_loss(x, model(x)).backward()
    opt.step()
    for b, b0 in zip(model.decoder_biases, bias_before):
        assert torch.equal(b, b0)
    after = model.decode(y_fixed).detach()
    assert (after - before).abs().max() > 1e-4
    torch.testing.assert_close(
        after, manual_decode(y_fixed, model.weights, model.decoder_biases), rtol=0, atol=1e-12
    )


# ------------------------------------------------------------------------ masking noise


@pytest.mark.parametrize("p", [0.1, 0.3])
def test_masking_rate_matches_p(p):
    model = make_model(p=p)
    x = torch.rand(4000, 50, dtype=torch.float64) * 0.9 + 0.1  # no zeros in the input
    out = model.corrupt(x, torch.Generator().manual_seed(123))
    masked = out == 0
    n = masked.numel()
    rate = masked.double().mean().item()
    sigma = math.sqrt(p * (1 - p) / n)
    assert abs(rate - p) < 5 * sigma, (rate, p)
    # per joint as well (independent per frame and joint, not one mask per frame)
    per_joint = masked.double().mean(dim=0)
    sigma_j = math.sqrt(p * (1 - p) / x.shape[0])
    assert (per_joint - p).abs().max() < 5 * sigma_j
    # per frame: a binomial(50, p) fraction (a whole-frame mask would give 0/1 fractions)
    per_frame = masked.double().mean(dim=1)
    assert per_frame.std() < 1.5 * math.sqrt(p * (1 - p) / x.shape[1])


def test_masking_zeros_only_where_masked_rest_unchanged():
    model = make_model(p=0.25)
    x = torch.rand(500, 50, dtype=torch.float64) * 0.9 + 0.1
    out = model.corrupt(x, torch.Generator().manual_seed(7))
    masked = out == 0
    assert masked.any() and (~masked).any()
    assert torch.equal(out[~masked], x[~masked])  # untouched values bit-identical
    assert torch.all(out[masked] == 0)
    assert x.min() > 0  # so every zero of `out` is a masked entry
    # reproducible from the generator, and p = 0 is the identity
    assert torch.equal(out, model.corrupt(x, torch.Generator().manual_seed(7)))
    assert torch.equal(make_model(p=0.0).corrupt(x), x)


def test_train_forward_applies_masking_eval_forward_does_not():
    model = make_model(p=0.3)
    x = frames()
    model.train()
    z = model(x, torch.Generator().manual_seed(5))
    ref = model.decode(model.encode(model.corrupt(x, torch.Generator().manual_seed(5))))
    torch.testing.assert_close(z, ref, rtol=0, atol=0)
    assert not torch.allclose(z, model.decode(model.encode(x)))
    model.eval()
    # eval: no noise (deterministic, not the masked output) and W_1 scaled by (1 - p), by hand
    w, b = [p.detach() for p in model.weights], [p.detach() for p in model.encoder_biases]
    expected = manual_decode(
        manual_encode(x, w, b, first_scale=0.7), w, [p.detach() for p in model.decoder_biases]
    )
    torch.testing.assert_close(model(x, torch.Generator().manual_seed(5)), expected)
    assert not torch.allclose(model(x), z)


def test_invalid_masking_p_rejected():
    for p in (-0.1, 1.0, 1.5):
        with pytest.raises(ValueError):
            TiedDenoisingAutoencoder(50, HIDDEN, p)


# ------------------------------------------------------------------- (1 - p) at evaluation


@pytest.mark.parametrize("p", [0.0, 0.2, 0.5])
def test_eval_scales_first_layer_weights_by_one_minus_p(p):
    model = make_model(p=p)
    x = frames()
    model.eval()
    y_eval = model.encode(x)
    # by hand, from the raw parameters
    ref = manual_encode(
        x, [w.detach() for w in model.weights], [b.detach() for b in model.encoder_biases], 1.0 - p
    )
    torch.testing.assert_close(y_eval, ref, rtol=0, atol=1e-12)
    # = train-mode encode of a copy whose first-layer weights are multiplied by (1 - p)
    scaled = copy.deepcopy(model).train()
    with torch.no_grad():
        scaled.weights[0].mul_(1.0 - p)
    torch.testing.assert_close(y_eval, scaled.encode(x), rtol=0, atol=1e-12)
    if p > 0:
        model.train()
        assert not torch.allclose(model.encode(x), y_eval)  # train mode: no scaling


def test_decoder_not_scaled_at_evaluation():
    model = make_model(p=0.4)
    y = torch.rand(32, 5, dtype=torch.float64) * 2 - 1
    model.eval()
    z_eval = model.decode(y)
    model.train()
    torch.testing.assert_close(z_eval, model.decode(y), rtol=0, atol=0)
    ref = manual_decode(
        y, [w.detach() for w in model.weights], [b.detach() for b in model.decoder_biases]
    )
    torch.testing.assert_close(z_eval, ref, rtol=0, atol=1e-12)


def test_output_in_unit_interval():
    model = make_model()
    with torch.no_grad():
        for w in model.weights:
            w.mul_(20.0)  # saturate tanh
    x = frames() * 5
    for mode in (model.train, model.eval):
        mode()
        for out in (model(x), model.encode(x)):
            assert out.min() >= -1.0 and out.max() <= 1.0
    assert (model(x).abs() > 0.99).any()


# ------------------------------------------------------------------------------ training


def tiny_run(sequences, seed, epochs=5):
    return train_autoencoder_run(
        sequences,
        AutoencoderSettings(hidden=HIDDEN, masking_p=0.1),
        PretrainSettings(epochs=epochs, lr=1e-2, batch=64, device="cpu"),
        seed=seed,
    )


def test_training_is_deterministic_for_a_seed():
    x = frames(6 * 70, seed=3).reshape(6, 70, 50).numpy()
    a, ha = tiny_run(x, seed=11)
    b, hb = tiny_run(x, seed=11)
    c, _ = tiny_run(x, seed=12)
    assert a["state_dict"].keys() == b["state_dict"].keys()
    for k in a["state_dict"]:
        assert torch.equal(a["state_dict"][k], b["state_dict"][k]), k
    assert [e["reconstruction"] for e in ha.epochs] == [e["reconstruction"] for e in hb.epochs]
    assert any(not torch.equal(a["state_dict"][k], c["state_dict"][k]) for k in a["state_dict"])
    assert not torch.equal(a["state_dict"]["weights.0"], c["state_dict"]["weights.0"])


def test_checkpoint_round_trip(tmp_path):
    x = frames(2 * 70).reshape(2, 70, 50).numpy()
    ckpt, _ = tiny_run(x, seed=0, epochs=2)
    path = tmp_path / "sub" / "ae.pt"
    save_model_file(path, ckpt)
    loaded = load_model_file(path)
    assert (
        loaded["init"] == ckpt["init"] and loaded["seed"] == 0 and loaded["kind"] == "autoencoder"
    )
    for k, v in ckpt["state_dict"].items():
        assert torch.equal(loaded["state_dict"][k], v)
    m1, m2 = autoencoder_from_checkpoint(ckpt), autoencoder_from_checkpoint(loaded)
    xt = torch.as_tensor(x)
    torch.testing.assert_close(m1(xt), m2(xt), rtol=0, atol=0)
    assert list(path.parent.iterdir()) == [path]  # no temporary left


class _NotATensor:
    pass


def test_load_checkpoint_is_weights_only(tmp_path):
    path = tmp_path / "evil.pt"
    torch.save({"obj": _NotATensor()}, path)
    with pytest.raises(ModelFileError) as err:
        load_model_file(path)
    assert str(err.value) == (
        f"{path}: not an aedmp model file (it holds objects other than tensors and plain values)"
    )


def test_interrupted_save_leaves_no_file(tmp_path, monkeypatch):
    path = tmp_path / "model.pt"

    def broken_save(obj, f, *args, **kwargs):
        # save_model_file saves to memory, then writes the bytes atomically
        if hasattr(f, "write"):
            f.write(b"partial checkpoint bytes")
        else:
            Path(f).write_bytes(b"partial checkpoint bytes")
        raise KeyboardInterrupt("killed mid-write")

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(KeyboardInterrupt):
        save_model_file(path, {"a": torch.zeros(3)})
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []  # the temporary is removed too
    # an existing checkpoint survives an interrupted overwrite unchanged
    monkeypatch.undo()
    save_model_file(path, {"a": torch.ones(3)})
    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(KeyboardInterrupt):
        save_model_file(path, {"a": torch.zeros(3)})
    monkeypatch.undo()
    assert torch.equal(torch.load(path, weights_only=True)["a"], torch.ones(3))
    assert list(tmp_path.iterdir()) == [path]


def test_resolve_device(monkeypatch):
    assert resolve_device("cpu") == torch.device("cpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == torch.device("cpu")
    assert resolve_device() == torch.device("cpu")
    with pytest.raises(RuntimeError):
        resolve_device("cuda")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto") == torch.device("cuda")  # only the choice; nothing is allocated


# --------------------------------------------------------------- end to end on real data


@pytest.fixture(scope="module")
def walking(walking_dataset):
    return walking_dataset


def test_tiny_training_on_walking_beats_untrained(walking):
    torch.set_num_threads(1)
    seqs = walking.sequences
    ae = AutoencoderSettings(hidden=HIDDEN, masking_p=0.1)
    untrained, _ = train_autoencoder_run(
        seqs, ae, PretrainSettings(epochs=0, lr=1e-2, batch=4096, device="cpu"), seed=0
    )
    trained, history = train_autoencoder_run(
        seqs, ae, PretrainSettings(epochs=300, lr=1e-2, batch=4096, device="cpu"), seed=0
    )
    x = torch.as_tensor(seqs)

    def mse_rad(ckpt):
        with torch.no_grad():
            z = autoencoder_from_checkpoint(ckpt)(x).numpy()  # eval mode: no masking, (1-p) scaling
        return float(((walking.to_radians(z) - walking.radians) ** 2).mean())

    e0, e1 = mse_rad(untrained), mse_rad(trained)
    assert np.isfinite(e1) and e1 * 5 <= e0, (e0, e1)
    assert history.epochs[-1]["reconstruction"] < 0.2 * history.epochs[0]["reconstruction"]
