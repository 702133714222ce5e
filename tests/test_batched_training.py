"""Several seeds trained as one batched model give the models each seed gives alone."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from aedmp.models.aedmp import AEDMP
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.models.training import (
    aedmp_from_checkpoint,
    autoencoder_from_checkpoint,
    finetune_aedmps,
    train_aedmp_runs,
    train_aedmp_variants,
    train_autoencoder_runs,
)
from aedmp.settings import AutoencoderSettings, DMPSettings, FinetuneSettings, PretrainSettings

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def sequences(walking_dataset):
    return walking_dataset.sequences[:4]


@pytest.fixture(scope="module")
def autoencoders(sequences):
    # 2 minibatches per epoch, so shuffling and masking noise are drawn several times.
    # float64: batched and alone then agree to rounding (in float32 to its last bit, ~1e-7)
    pre = PretrainSettings(epochs=30, lr=1e-2, batch=150, device="cpu", precision="float64")
    ae = AutoencoderSettings(hidden=(36, 20, 5), masking_p=0.2)
    batched = train_autoencoder_runs(sequences, ae, pre, seeds=SEEDS)
    alone = [train_autoencoder_runs(sequences, ae, pre, seeds=[s])[0] for s in SEEDS]
    return batched, alone


def _max_difference(a: dict, b: dict) -> float:
    assert a.keys() == b.keys()
    return max(float((a[k] - b[k]).abs().max()) for k in a)


def test_batched_pretraining_equals_training_alone(autoencoders):
    batched, alone = autoencoders
    for (ckpt_b, hist_b), (ckpt_a, hist_a), seed in zip(batched, alone, SEEDS):
        assert ckpt_b["seed"] == ckpt_a["seed"] == seed
        assert _max_difference(ckpt_b["state_dict"], ckpt_a["state_dict"]) < 1e-12
        np.testing.assert_allclose(
            [e["reconstruction"] for e in hist_b.epochs],
            [e["reconstruction"] for e in hist_a.epochs],
            rtol=1e-12,
        )


def test_seeds_in_a_batch_stay_different(autoencoders):
    batched, _ = autoencoders
    (a, _), (b, _) = batched[:2]
    assert _max_difference(a["state_dict"], b["state_dict"]) > 1e-3


@pytest.mark.parametrize("masking", [False, True], ids=["unmasked", "masked"])
def test_batched_joint_training_equals_training_alone(autoencoders, sequences, masking):
    ae_runs, _ = autoencoders
    ae_ckpts = [ckpt for ckpt, _ in ae_runs]
    dmp, fine = (
        DMPSettings(),
        FinetuneSettings(epochs=15, lr=1e-3, device="cpu", precision="float64", masking=masking),
    )
    kw = dict(lambda_forcing=1e-8, eta_sparse=0.5)
    batched = train_aedmp_runs(sequences, ae_ckpts, dmp, fine, seeds=SEEDS, **kw)
    x = torch.as_tensor(sequences)
    for (ckpt_b, hist_b), ae_ckpt, seed in zip(batched, ae_ckpts, SEEDS):
        ckpt_a, hist_a = train_aedmp_runs(sequences, [ae_ckpt], dmp, fine, seeds=[seed], **kw)[0]
        assert _max_difference(ckpt_b["state_dict"], ckpt_a["state_dict"]) < 1e-10
        for term in ("total", "reconstruction", "forcing", "sparsity"):
            np.testing.assert_allclose(
                [e[term] for e in hist_b.epochs], [e[term] for e in hist_a.epochs], rtol=1e-10
            )
        # the loss went down (under masking each epoch sees new noise, so only the clean
        # reconstruction below is compared), and the checkpoint's model reproduces it
        if not masking:
            assert hist_b.epochs[-1]["total"] < hist_b.epochs[0]["total"]
        model = aedmp_from_checkpoint(ckpt_b)
        with torch.no_grad():
            final = model.loss_terms(x, torch.arange(x.shape[0]))["reconstruction"].item()
        assert final < hist_b.epochs[0]["reconstruction"]


def test_mismatched_autoencoders_and_seeds_are_refused(autoencoders, sequences):
    ae_runs, _ = autoencoders
    with pytest.raises(ValueError, match="1 autoencoders for seeds"):
        train_aedmp_runs(
            sequences,
            [ae_runs[0][0]],
            DMPSettings(),
            FinetuneSettings(epochs=1, device="cpu"),
            lambda_forcing=0.0,
            eta_sparse=0.0,
            seeds=[0, 1],
        )


def test_ablation_trained_beside_aedmp_equals_training_alone(autoencoders, sequences):
    """AE-DMP and its lambda = 0 ablation in one batch (each its own lambda) give the models
    each gives alone; the two variants really differ."""
    ae_ckpts = [ckpt for ckpt, _ in autoencoders[0]]
    dmp, fine = (
        DMPSettings(),
        FinetuneSettings(epochs=12, lr=1e-3, device="cpu", precision="float64"),
    )
    penalties = {"aedmp": (1e-3, 0.0), "aedmp_nolambda": (0.0, 0.0)}
    pair = train_aedmp_variants(
        [sequences], [ae_ckpts], dmp, fine, penalties=penalties, seeds=SEEDS
    )
    assert list(pair) == list(penalties)
    for name, (lam, eta) in penalties.items():
        alone = train_aedmp_runs(
            sequences, ae_ckpts, dmp, fine, lambda_forcing=lam, eta_sparse=eta, seeds=SEEDS
        )
        for (ckpt_p, hist_p), (ckpt_a, hist_a) in zip(pair[name][0], alone):
            assert ckpt_p["lambda_forcing"] == ckpt_a["lambda_forcing"] == lam
            assert _max_difference(ckpt_p["state_dict"], ckpt_a["state_dict"]) < 1e-10
            np.testing.assert_allclose(
                [e["total"] for e in hist_p.epochs], [e["total"] for e in hist_a.epochs], rtol=1e-10
            )
    with_lambda, without = pair["aedmp"][0][0][0], pair["aedmp_nolambda"][0][0][0]
    assert _max_difference(with_lambda["state_dict"], without["state_dict"]) > 1e-8


@pytest.mark.parametrize("forcing", ["paper", "standard"])
def test_batched_loss_is_the_models_own_loss(autoencoders, sequences, forcing):
    """The batched training's eq. 9/10 terms (the DMP layer as linear maps) equal
    AEDMP.loss_terms of the same model: the first epoch's recorded terms are the loss of
    the untrained model, for each of several models with different lambda and eta."""
    x = torch.as_tensor(sequences)
    index = torch.arange(x.shape[0])
    models = []
    for (ckpt, _), lam, eta in zip(autoencoders[0], (1e-8, 0.0, 1e-3), (0.0, 0.5, 0.1)):
        layer = LatentDMPLayer(x.shape[1], DMPSettings(forcing=forcing))
        model = AEDMP(autoencoder_from_checkpoint(ckpt), x.shape[0], layer, lam, eta).double()
        model.init_forcing_weights(x)
        with torch.no_grad():
            # weights away from the least-squares fit, so the forcing term is not ~0
            model.forcing_weights.add_(0.1 * torch.randn_like(model.forcing_weights))
        models.append(model)
    with torch.no_grad():
        expected = [{k: float(v) for k, v in m.eval().loss_terms(x, index).items()} for m in models]
    histories = finetune_aedmps(models, x, epochs=1, lr=0.0)
    for history, terms in zip(histories, expected):
        for name, value in terms.items():
            assert history.epochs[0][name] == pytest.approx(value, rel=1e-12), name
    assert expected[0]["forcing"] > 1.0
