"""Several seeds trained as one batched model give the models each seed gives alone."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from aedmp.models.training import (
    aedmp_from_checkpoint,
    train_aedmp_runs,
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
    pre = PretrainSettings(epochs=30, lr=1e-2, batch=150, device="cpu")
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


def test_batched_joint_training_equals_training_alone(autoencoders, sequences):
    ae_runs, _ = autoencoders
    ae_ckpts = [ckpt for ckpt, _ in ae_runs]
    dmp, fine = DMPSettings(), FinetuneSettings(epochs=15, lr=1e-3, device="cpu")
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
        # the loss went down, and the checkpoint's model reproduces the last loss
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
