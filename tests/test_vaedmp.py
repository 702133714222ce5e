"""VAE-DMP (aedmp.models.vaedmp, aedmp.experiments.vaedmp): KL in closed form, seeded
sampling, the DMP's point attractor, batched = alone, prior samples as readable AMC."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import torch

from aedmp.experiments import vaedmp as ex
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.models.model_file import load_model_file, save_model_file
from aedmp.models.vaedmp import (
    VAEDMP,
    TiedGaussianVAE,
    finetune_vaedmps,
    kl_to_standard_normal,
    pretrain_vaes,
    reparameterise,
    train_vaedmp_folds,
    train_vaedmp_runs,
    vae_loss_terms,
    vaedmp_from_checkpoint,
)
from aedmp.settings import AutoencoderSettings, DMPSettings, VAEDMPSettings

SEEDS = (0, 1, 2)
TINY = VAEDMPSettings(pretrain_epochs=20, finetune_epochs=8, beta=1e-3)


@pytest.fixture(scope="module")
def sequences(walking_dataset):
    return walking_dataset.sequences[:3]


@pytest.fixture(scope="module")
def runs(sequences):
    return train_vaedmp_runs(
        sequences,
        AutoencoderSettings(),
        DMPSettings(),
        TINY,
        seeds=SEEDS,
        device="cpu",
        precision="float64",
    )


def test_kl_matches_the_closed_form_and_a_monte_carlo_estimate():
    mu = torch.tensor([0.0, 0.7, -1.3], dtype=torch.float64)
    logvar = torch.tensor([0.0, math.log(0.25), math.log(2.0)], dtype=torch.float64)
    var = logvar.exp()
    closed = 0.5 * (mu**2 + var - 1 - torch.log(var))
    assert torch.allclose(kl_to_standard_normal(mu, logvar), closed, atol=0, rtol=1e-15)
    assert float(kl_to_standard_normal(torch.zeros(3), torch.zeros(3)).sum()) == 0.0
    # E_q[log q - log p] by sampling agrees with the closed form
    gen = torch.Generator().manual_seed(0)
    y = reparameterise(mu, logvar, torch.randn((200_000, 3), dtype=torch.float64, generator=gen))
    log_q = torch.distributions.Normal(mu, var.sqrt()).log_prob(y)
    log_p = torch.distributions.Normal(0.0, 1.0).log_prob(y)
    np.testing.assert_allclose((log_q - log_p).mean(0).numpy(), closed.numpy(), atol=0.01)


def test_reparameterised_sampling_is_reproducible_under_a_seed():
    mu, logvar = torch.zeros(4, 5, dtype=torch.float64), torch.full((4, 5), -2.0)
    draw = [
        reparameterise(
            mu,
            logvar.double(),
            torch.randn((4, 5), dtype=torch.float64, generator=torch.Generator().manual_seed(s)),
        )
        for s in (7, 7, 8)
    ]
    assert torch.equal(draw[0], draw[1])
    assert not torch.equal(draw[0], draw[2])
    assert torch.equal(reparameterise(mu, logvar, None), mu)


def test_zero_weights_roll_the_latent_mean_into_its_goal(sequences):
    layer = LatentDMPLayer(sequences.shape[1], DMPSettings())
    model = VAEDMP(TiedGaussianVAE(sequences.shape[-1]).double(), 3, layer).double()
    x = torch.as_tensor(sequences)
    out = model.reconstruct(x, torch.arange(3))  # forcing weights are 0 at construction
    mu, roll = out["latent"], out["latent_rollout"]
    assert torch.allclose(roll[:, 0], mu[:, 0])
    # no forcing: a critically damped point attractor -- it ends at the mean's goal ...
    assert torch.allclose(
        roll[:, -1], mu[:, -1], atol=1e-2 * float((mu[:, -1] - mu[:, 0]).abs().max()) + 1e-3
    )
    # ... and the distance to the goal never grows after the start velocity has decayed
    dist = (roll - mu[:, -1:]).norm(dim=-1)
    assert torch.all(dist[:, 20:].diff(dim=1) <= 1e-9)
    # and the forcing term the zero weights give is zero
    assert torch.count_nonzero(out["forcing"]) == 0


def test_batched_training_equals_training_alone(runs, sequences):
    for (ckpt_b, hist_b), seed in zip(runs, SEEDS):
        ckpt_a, hist_a = train_vaedmp_runs(
            sequences,
            AutoencoderSettings(),
            DMPSettings(),
            TINY,
            seeds=[seed],
            device="cpu",
            precision="float64",
        )[0]
        diff = max(
            float((ckpt_b["state_dict"][k] - ckpt_a["state_dict"][k]).abs().max())
            for k in ckpt_a["state_dict"]
        )
        assert diff < 1e-9  # batched products sum in another order than one model alone
        for stage in ("pretrain", "finetune"):
            np.testing.assert_allclose(
                [e["total"] for e in hist_b[stage]], [e["total"] for e in hist_a[stage]], rtol=1e-10
            )
    (a, _), (b, _) = runs[:2]
    assert (
        float((a["state_dict"]["forcing_weights"] - b["state_dict"]["forcing_weights"]).abs().max())
        > 1e-6
    )


def _adam_on_the_module(model, loss_of_epoch, epochs: int, lr: float) -> list[float]:
    """The model trained by its own forward pass (no stacking): the reference the batched
    training must reproduce, Adam and the cosine schedule as in training."""
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs)
    totals = []
    for _ in range(epochs):
        loss = loss_of_epoch()
        opt.zero_grad()
        loss.backward()
        opt.step()
        schedule.step()
        totals.append(float(loss.detach()))
    return totals


def test_batched_stages_train_the_modules_own_loss(sequences):
    # The batched stages compute the loss from stacked parameters; every parameter the
    # module's own forward pass uses must get its gradient (an encoder layer read from a
    # stale copy would stay at its initial value and the two would part after one step).
    x = torch.as_tensor(sequences)
    n, t, d = x.shape
    frames = x.reshape(-1, d)
    beta, epochs, lr = 1e-2, 5, 1e-2

    def fresh(seed):
        vae = TiedGaussianVAE(d).double()
        vae.reset_parameters(torch.Generator().manual_seed(seed))
        return vae

    def pretrain_total(vae, gen):
        return vae_loss_terms(
            frames, vae(frames, torch.randn((n * t, 5), dtype=torch.float64, generator=gen)), beta
        )["total"]

    def finetune_total(model, index, gen):
        return model.loss_terms(
            x, index, torch.randn((n, t, 5), dtype=torch.float64, generator=gen)
        )["total"]

    batched = [fresh(s) for s in (0, 1)]
    gens = [torch.Generator().manual_seed(s) for s in (0, 1)]
    hist = pretrain_vaes(batched, frames, epochs=epochs, lr=lr, beta=beta, generators=gens)
    layer = LatentDMPLayer(t, DMPSettings())
    for s, vae_b in enumerate(batched):
        vae_a, gen = fresh(s), torch.Generator().manual_seed(s)
        totals = _adam_on_the_module(
            vae_a, functools.partial(pretrain_total, vae_a, gen), epochs, lr
        )
        np.testing.assert_allclose([e["total"] for e in hist[s].epochs], totals, rtol=1e-12)
        for (name, a), b in zip(vae_a.named_parameters(), vae_b.parameters()):
            assert float((a - b).detach().abs().max()) < 1e-12, name
            assert float((a - fresh(s).state_dict()[name]).detach().abs().max()) > 1e-4, name
    # joint training, from the pre-trained VAEs
    models = []
    for vae in batched:
        model = VAEDMP(vae, n, layer, beta, 1e-8).double()
        model.init_forcing_weights(x)
        models.append(model)
    references = [
        VAEDMP(TiedGaussianVAE(d).double(), n, layer, beta, 1e-8).double() for _ in models
    ]
    for ref, model in zip(references, models):
        ref.load_state_dict(model.state_dict())
    gens = [torch.Generator().manual_seed(10 + s) for s in (0, 1)]
    hist = finetune_vaedmps(models, x, epochs=epochs, lr=1e-3, generators=gens)
    for s, (ref, model) in enumerate(zip(references, models)):
        gen, index = torch.Generator().manual_seed(10 + s), torch.arange(n)
        totals = _adam_on_the_module(
            ref, functools.partial(finetune_total, ref, index, gen), epochs, 1e-3
        )
        np.testing.assert_allclose([e["total"] for e in hist[s].epochs], totals, rtol=1e-10)
        for (name, a), b in zip(ref.named_parameters(), model.parameters()):
            assert float((a - b).detach().abs().max()) < 1e-10, name


def test_fold_batched_training_equals_each_fold_trained_alone(walking_dataset):
    # two leave-one-out-like training sets of one shape, trained as one batch (every fold and
    # seed), against each fold trained alone
    folds = [walking_dataset.sequences[[0, 1, 2]], walking_dataset.sequences[[3, 4, 5]]]
    batched = train_vaedmp_folds(
        folds,
        AutoencoderSettings(),
        DMPSettings(),
        TINY,
        seeds=[0, 1],
        device="cpu",
        precision="float64",
    )
    assert [len(f) for f in batched] == [2, 2]
    for k, x in enumerate(folds):
        alone = train_vaedmp_runs(
            x,
            AutoencoderSettings(),
            DMPSettings(),
            TINY,
            seeds=[0, 1],
            device="cpu",
            precision="float64",
        )
        for (a, hist_a), (b, hist_b), seed in zip(batched[k], alone, (0, 1)):
            assert a["seed"] == b["seed"] == seed
            diff = max(
                float((a["state_dict"][n] - b["state_dict"][n]).abs().max())
                for n in a["state_dict"]
            )
            assert diff < 1e-9  # batched products sum in another order than one model alone
            for stage in ("pretrain", "finetune"):
                np.testing.assert_allclose(
                    [e["total"] for e in hist_a[stage]],
                    [e["total"] for e in hist_b[stage]],
                    rtol=1e-10,
                )
    # the folds' data differ, so the same seed gives different models on the two folds
    (a, _), (b, _) = batched[0][0], batched[1][0]
    assert (
        float((a["state_dict"]["vae.weights.0"] - b["state_dict"]["vae.weights.0"]).abs().max())
        > 1e-6
    )
    with pytest.raises(ValueError, match="one shape"):
        train_vaedmp_folds(
            [folds[0], folds[1][:2]], AutoencoderSettings(), DMPSettings(), TINY, seeds=[0]
        )


def test_training_lowers_the_loss_and_checkpoints_round_trip(runs, sequences, tmp_path):
    checkpoint, history = runs[0]
    assert history["pretrain"][-1]["total"] < history["pretrain"][0]["total"]
    assert history["finetune"][-1]["total"] < history["loss_after_dmp_pretraining"]["total"] * 1.5
    path = tmp_path / "vaedmp.pt"
    save_model_file(path, checkpoint)
    model = vaedmp_from_checkpoint(load_model_file(path))
    x = torch.as_tensor(sequences)
    out = model.reconstruct(x, torch.arange(x.shape[0]))
    assert out["reconstruction"].shape == x.shape
    assert torch.isfinite(out["latent_logvar"]).all()


def test_gaussian_prior_has_the_demonstrations_moments():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(6, 40))
    prior = ex.GaussianPrior(points)
    assert prior.rank == 5
    np.testing.assert_allclose(prior.covariance, np.cov(points, rowvar=False), atol=1e-12)
    draws = prior.sample(20000, np.random.default_rng(1))
    np.testing.assert_allclose(draws.mean(0), points.mean(0), atol=0.05)
    # the draws stay on the demonstrations' affine span
    centred = draws - points.mean(0)
    basis = np.linalg.svd(points - points.mean(0), full_matrices=False)[2][:5]
    assert np.abs(centred - centred @ basis.T @ basis).max() < 1e-9
    assert np.array_equal(
        prior.sample(3, np.random.default_rng(2)), prior.sample(3, np.random.default_rng(2))
    )


def test_sample_command_draws_from_the_predictive_source_by_source(
    runs, walking_dataset, mirror, tmp_path
):
    """`aedmp sample` writes the predictive's draws as AMC files (by default every source
    but the per-frame observation noise): the same at the same seed, other draws with a
    source switched off, wider and rougher with the observation noise on."""
    from aedmp.cli import main
    from aedmp.data.amc import parse_amc
    from aedmp.data.asf import parse_asf
    from aedmp.data.preprocess import select_trials
    from aedmp.experiments.vaedmp_calibration import sample_movements
    from aedmp.models.model_file import model_file

    data = select_trials(walking_dataset, walking_dataset.sequence_trials[:3], "walking3")
    checkpoint = {**runs[0][0], "sequence_trials": list(data.sequence_trials)}
    path = tmp_path / "vaedmp.pt"
    save_model_file(path, model_file(checkpoint, data))
    asf = mirror / "subjects" / "35" / "35.asf"
    skeleton = parse_asf(asf)

    def sample(name: str, *extra: str) -> np.ndarray:
        out = tmp_path / name
        argv = ["sample", "--model", str(path), "--asf", str(asf), "-n", "6", "-o", str(out)]
        assert main([*argv, *extra]) == 0
        motions = [parse_amc(out / f"vaedmp_sample_{k}.amc", skeleton) for k in range(6)]
        cols = [list(motions[0].channels).index(c) for c in data.channels]
        return np.stack([m.radians()[:, cols] for m in motions])  # (6, T, 50) radians

    default = sample("default")
    np.testing.assert_array_equal(default, sample("again"))
    model = vaedmp_from_checkpoint(checkpoint)
    direct = sample_movements(model, data.sequences, 6, 0, ("parameters", "mixture", "latent"))
    np.testing.assert_allclose(default, data.to_radians(direct), atol=1e-6)
    every = sample("every", "--sources", "parameters,mixture,latent,observation")
    direct = sample_movements(model, data.sequences, 6, seed=0)
    np.testing.assert_allclose(every, data.to_radians(direct), atol=1e-6)
    steps = [
        every,
        default,
        sample("no_latent", "--sources", "parameters,mixture"),
        sample("prior", "--sources", "parameters"),
    ]
    for on, off in zip(steps, steps[1:]):
        assert np.abs(on - off).mean() > 1e-4  # switching a source off changes the draws
    assert np.abs(every - sample("seed1", "--seed", "1")).mean() > 1e-4
    # the observation noise is independent of the rest (same seed, same draws before it):
    # it widens the spread over draws and roughens every draw
    assert every.std(axis=0).mean() > 1.05 * steps[1].std(axis=0).mean()
    assert np.abs(np.diff(every, axis=1)).mean() > np.abs(np.diff(steps[1], axis=1)).mean()
    assert main(["sample", "--model", str(path), "--asf", str(asf), "-o", str(tmp_path),
                 "--sources", "latent"]) == 2  # fmt: skip
    with pytest.raises(ValueError, match="trained on sequences"):
        ex.sampling_model("vaedmp", runs[0][0] | {"sequence_trials": ["1_01"]}, data, DMPSettings())
