"""The training engine's hand-written gradients are those of the models' own loss terms
(autograd through the modules), for every stage, on real walking data."""

from __future__ import annotations

import functools

import pytest
import torch

from aedmp.models import engine
from aedmp.models.aedmp import AEDMP
from aedmp.models.autoencoder import TiedDenoisingAutoencoder
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.models.vaedmp import VAEDMP, TiedGaussianVAE, vae_loss_terms
from aedmp.settings import DMPSettings

N_MODELS = 3


@pytest.fixture(scope="module")
def sequences(walking_dataset):
    return torch.as_tensor(walking_dataset.sequences[:3])


def _perturbed(model: torch.nn.Module, seed: int) -> torch.nn.Module:
    """Every parameter moved off its initial value (zero biases hide wrong bias gradients)."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.1 * torch.randn(p.shape, generator=gen, dtype=p.dtype))
    return model


def _autograd(models, losses) -> dict[str, torch.Tensor]:
    """Stacked autograd gradients of each model's own total loss."""
    grads = {}
    for model, loss in zip(models, losses):
        model.zero_grad()
        loss.backward()
    for name, _ in models[0].named_parameters():
        grads[name] = torch.stack([dict(m.named_parameters())[name].grad for m in models])
    return grads


def _engine(updates) -> tuple[torch.Tensor, dict]:
    ((terms, grads, _),) = list(updates())
    return terms, grads


def _assert_same(grads, reference):
    assert grads.keys() == reference.keys()
    for name in reference:
        scale = float(reference[name].abs().max())
        assert scale > 0, name
        difference = float((grads[name] - reference[name]).abs().max())
        assert difference <= 1e-10 * max(scale, 1.0), (name, difference, scale)


def _autoencoders():
    return [
        _perturbed(TiedDenoisingAutoencoder(50, (36, 20, 5), 0.2).double(), s)
        for s in range(N_MODELS)
    ]


def test_denoising_pretraining_gradients(sequences):
    frames = sequences.reshape(-1, 50)
    models = _autoencoders()
    params = engine.stack_parameters(models)
    updates = engine.denoising_updates(
        params,
        frames,
        masking_p=0.2,
        batch_size=10_000,
        generators=[engine.generator(s) for s in range(N_MODELS)],
    )
    terms, grads = _engine(updates)
    losses = []
    for s, model in enumerate(models):
        gen = engine.generator(s)
        order = torch.randperm(frames.shape[0], generator=gen)
        batch = frames[order]
        keep = torch.rand(batch.shape, generator=gen, dtype=torch.float64) >= 0.2
        model.train()
        z = model(batch, keep=keep)
        losses.append(((batch - z) ** 2).sum(-1).mean())
    torch.testing.assert_close(terms[0], torch.stack(losses).detach(), rtol=1e-12, atol=0)
    _assert_same(grads, _autograd(models, losses))


@pytest.mark.parametrize("forcing", ["paper", "standard"])
@pytest.mark.parametrize("shared", [True, False])
def test_joint_training_gradients(sequences, forcing, shared):
    n_demos, n_steps, _ = sequences.shape
    layer = LatentDMPLayer(n_steps, DMPSettings(forcing=forcing))
    lambdas, etas = torch.tensor([1e-8, 0.0, 1e-6]), torch.tensor([0.0, 0.3, 1.0])
    models = []
    data = sequences if shared else torch.stack([sequences + 0.01 * s for s in range(N_MODELS)])
    for s, autoencoder in enumerate(_autoencoders()):
        model = AEDMP(autoencoder, n_demos, layer, float(lambdas[s]), float(etas[s])).double()
        model.init_forcing_weights(data if shared else data[s])
        models.append(_perturbed(model, 10 + s))
    params = engine.stack_parameters(models)
    updates = engine.aedmp_updates(
        params,
        data,
        layer.linear_operators(),
        forcing_form=forcing,
        first_scale=0.8,
        lambdas=lambdas.double(),
        etas=etas.double(),
    )
    terms, grads = _engine(updates)
    index = torch.arange(n_demos)
    losses = []
    for s, model in enumerate(models):
        model.train()
        model.autoencoder.eval()
        own = model.loss_terms(data if shared else data[s], index)
        losses.append(own["total"])
        for j, name in enumerate(engine.AEDMP_TERMS):
            torch.testing.assert_close(terms[j, s], own[name].detach(), rtol=1e-10, atol=1e-12)
    _assert_same(grads, _autograd(models, losses))


@pytest.mark.parametrize("forcing", ["paper", "standard"])
@pytest.mark.parametrize("shared", [True, False])
def test_masked_joint_training_gradients(sequences, forcing, shared):
    """Eq. 9 with the masking noise of eq. 2 (training.finetune_masking): the engine's
    terms and gradients are those of each model's own loss_terms in train mode (masked
    input, W_1 unscaled) with the same masks, drawn from the model's own generator."""
    n_demos, n_steps, _ = sequences.shape
    layer = LatentDMPLayer(n_steps, DMPSettings(forcing=forcing))
    lambdas, etas = torch.tensor([1e-8, 0.0, 1e-6]), torch.tensor([0.0, 0.3, 1.0])
    models = []
    data = sequences if shared else torch.stack([sequences + 0.01 * s for s in range(N_MODELS)])
    for s, autoencoder in enumerate(_autoencoders()):
        model = AEDMP(autoencoder, n_demos, layer, float(lambdas[s]), float(etas[s])).double()
        model.init_forcing_weights(data if shared else data[s])
        models.append(_perturbed(model, 10 + s))
    params = engine.stack_parameters(models)
    seeds = [5, 6, 7]
    updates = engine.aedmp_updates(
        params,
        data,
        layer.linear_operators(),
        forcing_form=forcing,
        first_scale=0.8,
        lambdas=lambdas.double(),
        etas=etas.double(),
        masking_p=0.2,
        generators=[engine.generator(seed) for seed in seeds],
    )
    terms, grads = _engine(updates)
    index = torch.arange(n_demos)
    losses = []
    for s, model in enumerate(models):
        model.train()  # the autoencoder in train mode: masking noise, W_1 unscaled
        x = data if shared else data[s]
        own = model.loss_terms(x, index, engine.generator(seeds[s]))
        losses.append(own["total"])
        for j, name in enumerate(engine.AEDMP_TERMS):
            torch.testing.assert_close(terms[j, s], own[name].detach(), rtol=1e-10, atol=1e-12)
        with torch.no_grad():  # and the noise is really there: test time gives other terms
            clean = model.eval().loss_terms(x, index)
        difference = float(clean["reconstruction"]) - float(own["reconstruction"].detach())
        assert abs(difference) > 1e-6
    _assert_same(grads, _autograd(models, losses))


def test_masked_joint_training_draws_a_new_mask_every_epoch(sequences):
    """Two epochs of the masked stage see different masks (per frame per epoch), the
    unmasked stage the same input; with p = 0 the masked stage is the unscaled network."""
    n_demos, n_steps, _ = sequences.shape
    layer = LatentDMPLayer(n_steps, DMPSettings())
    autoencoder = _autoencoders()[0]
    model = AEDMP(autoencoder, n_demos, layer, 1e-8, 0.0).double()
    model.init_forcing_weights(sequences)
    common = dict(
        forcing_form="paper",
        first_scale=0.8,
        lambdas=torch.tensor([1e-8]).double(),
        etas=torch.tensor([0.0]).double(),
    )
    params = engine.stack_parameters([model])
    operators = layer.linear_operators()
    masked = engine.aedmp_updates(
        params, sequences, operators, masking_p=0.2, generators=[engine.generator(0)], **common
    )
    first, second = _engine(masked)[0], _engine(masked)[0]
    assert not torch.equal(first, second)
    plain = engine.aedmp_updates(params, sequences, operators, **common)
    assert torch.equal(_engine(plain)[0], _engine(plain)[0])


def _vaes():
    return [_perturbed(TiedGaussianVAE(50, (36, 20, 5)).double(), 20 + s) for s in range(N_MODELS)]


def test_vae_pretraining_gradients(sequences):
    frames = sequences.reshape(-1, 50)
    models = _vaes()
    params = engine.stack_parameters(models)
    updates = engine.vae_updates(
        params, frames, beta=1e-2, generators=[engine.generator(s) for s in range(N_MODELS)]
    )
    terms, grads = _engine(updates)
    losses = []
    for s, model in enumerate(models):
        eps = torch.randn((frames.shape[0], 5), generator=engine.generator(s), dtype=torch.float64)
        own = vae_loss_terms(frames, model(frames, eps), 1e-2)
        losses.append(own["total"])
        for j, name in enumerate(engine.VAE_TERMS):
            torch.testing.assert_close(terms[j, s], own[name].detach(), rtol=1e-10, atol=1e-12)
    _assert_same(grads, _autograd(models, losses))


@pytest.mark.parametrize("forcing", ["paper", "standard"])
def test_vaedmp_joint_training_gradients(sequences, forcing):
    n_demos, n_steps, _ = sequences.shape
    layer = LatentDMPLayer(n_steps, DMPSettings(forcing=forcing))
    betas, lambdas = torch.tensor([1e-2, 1e-1, 1.0]), torch.tensor([1e-8, 0.0, 1e-6])
    models = []
    for s, vae in enumerate(_vaes()):
        model = VAEDMP(vae, n_demos, layer, float(betas[s]), float(lambdas[s])).double()
        model.init_forcing_weights(sequences)
        models.append(_perturbed(model, 30 + s))
    params = engine.stack_parameters(models)
    updates = engine.vaedmp_updates(
        params,
        sequences,
        layer.linear_operators(),
        forcing_form=forcing,
        betas=betas.double(),
        lambdas=lambdas.double(),
        generators=[engine.generator(s) for s in range(N_MODELS)],
    )
    terms, grads = _engine(updates)
    index = torch.arange(n_demos)
    losses = []
    for s, model in enumerate(models):
        eps = torch.randn((n_demos, n_steps, 5), generator=engine.generator(s), dtype=torch.float64)
        own = model.loss_terms(sequences, index, eps)
        losses.append(own["total"])
        for j, name in enumerate(engine.VAEDMP_TERMS):
            torch.testing.assert_close(terms[j, s], own[name].detach(), rtol=1e-10, atol=1e-12)
    _assert_same(grads, _autograd(models, losses))


def test_optimise_lowers_the_loss_and_fills_the_models(sequences):
    frames = sequences.reshape(-1, 50)
    models = _autoencoders()
    before = [m.weights[0].detach().clone() for m in models]
    build = functools.partial(
        engine.denoising_updates,
        masking_p=0.2,
        batch_size=64,
        generators=[engine.generator(s) for s in range(N_MODELS)],
    )
    histories = engine.optimise(
        models, frames, build, engine.AE_TERMS, set_ndim=2, epochs=20, lr=1e-2
    )
    for model, history, start in zip(models, histories, before):
        assert len(history.epochs) == 20
        assert history.epochs[-1]["reconstruction"] < 0.7 * history.epochs[0]["reconstruction"]
        assert not torch.equal(model.weights[0], start)
        assert not model.training


def test_shared_draws_equal_drawing_alone():
    """Generators in one state (the folds of a batch share each seed) draw once, and every
    model gets, and its generator is left at, what drawing alone gives it."""
    seeds = [0, 1, 0, 1, 0, 7]
    draws = engine.Draws([engine.generator(s) for s in seeds])
    assert draws.drawing == [0, 1, 5]  # one drawing generator per state
    alone = [engine.generator(s) for s in seeds]
    for shape in [(4, 3), (6,), (2, 2)]:
        got = draws.each(lambda g, shape=shape: torch.rand(shape, generator=g))
        want = torch.stack([torch.rand(shape, generator=g) for g in alone])
        assert torch.equal(got, want)
    perms = draws.each(lambda g: torch.randperm(9, generator=g))
    assert torch.equal(perms, torch.stack([torch.randperm(9, generator=g) for g in alone]))
    for g, h in zip(draws.generators, alone):  # every generator where drawing alone leaves it
        assert torch.equal(g.get_state(), h.get_state())


def test_shared_draws_keep_distinct_streams_apart():
    """Different states are never merged: a model's draws are its own seed's."""
    draws = engine.Draws([engine.generator(s) for s in (3, 4)])
    got = draws.each(lambda g: torch.rand(5, generator=g))
    assert not draws.shared and not torch.equal(got[0], got[1])
    assert torch.equal(got[1], torch.rand(5, generator=engine.generator(4)))
