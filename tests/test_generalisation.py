"""The generalisation stage (issue 11): leave-one-out folds, batched fold training,
plausibility measures and the MAP fill of a missing section."""

from __future__ import annotations

import csv
import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from aedmp.data.asf import parse_asf
from aedmp.data.preprocess import load_dataset, save_dataset, select_trials, sequence_ids
from aedmp.experiments import generalisation as gen
from aedmp.models.autoencoder import TiedDenoisingAutoencoder
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.settings import AutoencoderSettings, DMPSettings, FinetuneSettings, PretrainSettings


@pytest.fixture(scope="module")
def saved_walking(walking_dataset, tmp_path_factory):
    folder = tmp_path_factory.mktemp("data")
    save_dataset(walking_dataset, folder / "walking.npz", folder / "walking.json")
    return folder


def _derive(folder, subset):
    from aedmp.steps.preprocess import derive_training_set

    out = SimpleNamespace(
        npz=str(folder / f"walking__{subset}.npz"), meta=str(folder / f"walking__{subset}.json")
    )
    job = SimpleNamespace(
        input=SimpleNamespace(data=str(folder / "walking.npz")),
        output=out,
        params={"subset": subset, "eval_trial": "35_01"},
    )
    derive_training_set(job)
    return json.loads((folder / f"walking__{subset}.json").read_text())


def test_every_fold_training_set_excludes_its_held_out_trial(saved_walking, walking_dataset):
    trials = list(dict.fromkeys(walking_dataset.sequence_trials))
    for held_out in trials:
        meta = _derive(saved_walking, f"loo{held_out}")
        recorded = {trial for trial, _ in meta["train_sequences"]}
        assert held_out not in recorded
        assert recorded == set(trials) - {held_out}
        assert meta["held_out_trial"] == held_out
        fold = load_dataset(saved_walking / f"walking__loo{held_out}.npz")
        assert held_out not in fold.sequence_trials
        # normalisation refitted on the fold's trials only
        assert np.allclose(fold.offset, fold.radians.reshape(-1, fold.radians.shape[-1]).mean(0))


def test_unknown_held_out_trial_is_refused(saved_walking):
    with pytest.raises(ValueError, match="no trial 99_99"):
        _derive(saved_walking, "loo99_99")


def test_batched_folds_equal_each_fold_trained_alone(walking_dataset):
    from aedmp.models.training import (
        train_aedmp_folds,
        train_aedmp_runs,
        train_autoencoder_folds,
        train_autoencoder_runs,
    )

    folds = [
        select_trials(walking_dataset, trials, f"f{k}").sequences
        for k, trials in enumerate([["35_01", "35_02", "35_03"], ["35_04", "35_05", "35_06"]])
    ]
    pre = PretrainSettings(epochs=6, lr=1e-2, batch=150, device="cpu")
    fine = FinetuneSettings(epochs=4, device="cpu")
    ae = AutoencoderSettings()
    batched = train_autoencoder_folds(folds, ae, pre, seeds=[0, 1])
    joint = train_aedmp_folds(
        folds,
        [[c for c, _ in f] for f in batched],
        DMPSettings(),
        fine,
        lambda_forcing=1e-8,
        eta_sparse=0.0,
        seeds=[0, 1],
    )
    for k, x in enumerate(folds):
        alone = train_autoencoder_runs(x, ae, pre, seeds=[0, 1])
        alone_joint = train_aedmp_runs(
            x,
            [c for c, _ in alone],
            DMPSettings(),
            fine,
            lambda_forcing=1e-8,
            eta_sparse=0.0,
            seeds=[0, 1],
        )
        for (a, _), (b, _) in zip(batched[k], alone):
            assert (
                max(
                    float((a["state_dict"][n] - b["state_dict"][n]).abs().max())
                    for n in a["state_dict"]
                )
                < 1e-10
            )
        for (a, _), (b, _) in zip(joint[k], alone_joint):
            assert (
                max(
                    float((a["state_dict"][n] - b["state_dict"][n]).abs().max())
                    for n in a["state_dict"]
                )
                < 1e-10
            )


@pytest.fixture(scope="module")
def reference(walking_dataset, mirror):
    skeleton = parse_asf(mirror / "subjects" / "35" / "35.asf")
    return gen.PlausibilityReference.of(walking_dataset, skeleton, contact_cm=3.0, dt=1.75 / 69)


def test_a_training_demonstration_is_plausible(walking_dataset, reference):
    for i in range(3):
        m = reference.measure(walking_dataset.radians[i], walking_dataset.full_radians[i])
        assert m["nearest_pose_rad"] == 0.0
        assert m["outside_range_fraction"] == 0.0
        assert m["penetration_cm"] == 0.0 and m["below_floor_fraction"] == 0.0
    dist = gen.nearest_pose_distance(walking_dataset.radians[0], reference.train_frames)
    assert np.all(dist == 0.0)


def test_a_pose_below_the_floor_is_caught(walking_dataset, reference):
    full = np.array(walking_dataset.full_radians[0], copy=True)
    ty = walking_dataset.all_channels.index("root.ty")
    full[5, ty] -= 2.0  # two ASF units down at one frame
    m = reference.measure(walking_dataset.radians[0], full)
    assert m["below_floor_fraction"] == pytest.approx(1 / full.shape[0])
    assert m["penetration_max_cm"] > 2.0 * reference.cm_per_unit - 20.0
    assert m["penetration_max_cm"] > 0


def test_a_pose_outside_the_channel_ranges_is_caught(walking_dataset, reference):
    q = np.array(walking_dataset.radians[0], copy=True)
    q[:, 3] = reference.high[3] + 0.1
    out = gen.outside_range(q, reference.low, reference.high)
    assert out["per_channel"][3] == 1.0
    assert out["fraction"] == pytest.approx(1.0 / q.shape[1])
    assert gen.nearest_pose_distance(q, reference.train_frames).min() > 0


def test_foot_contact_measures_of_a_hand_built_movement():
    # one toe sliding 1 unit per frame at floor height, the other in the air
    t = np.arange(5, dtype=float)
    toes = np.zeros((5, 2, 3))
    toes[:, 0, 0] = t
    toes[:, 1, 1] = 10.0
    toes[2, 0, 1] = -0.5  # below the floor at frame 2
    m = gen.foot_contact_measures(toes, 0.0, cm_per_unit=2.0, contact_cm=1.0, dt=0.5)
    assert m["skating_cm_s"] == pytest.approx(4.0)  # 1 unit = 2 cm per 0.5 s
    assert m["below_floor_fraction"] == pytest.approx(1 / 5)
    assert m["penetration_max_cm"] == pytest.approx(1.0)


@pytest.fixture(scope="module")
def tiny_map_problem():
    torch.manual_seed(0)
    ae = TiedDenoisingAutoencoder(6, (5, 3), 0.0).double().eval()
    layer = LatentDMPLayer(30, DMPSettings(n_kernels=5))
    demos = torch.rand(4, 30, 6, dtype=torch.float64) * 0.5
    with torch.no_grad():
        latent = ae.encode(demos)
        weights = layer.fit_weights(latent)
    prior = gen.gaussian_prior(weights, latent)
    observed_x = demos[:1, :8][None]
    with torch.no_grad():
        observed_latent = ae.encode(observed_x)
    stacked = {k: prior[k][None, None] for k in ("mean", "root")}
    return ae, layer, prior, stacked, observed_x, observed_latent


def _prior_mean_rollout(ae, layer, prior, observed_latent):
    k = observed_latent.shape[-1]
    mean = prior["mean"]
    w = mean[: k * layer.n_kernels].reshape(1, k, layer.n_kernels)
    y0 = observed_latent[0, :, 0]
    v0 = layer.initial_velocity(observed_latent[0])
    with torch.no_grad():
        return ae.decode(layer.rollout(w, y0, y0 + mean[k * layer.n_kernels :], v0))


def test_map_fill_with_an_infinitely_strong_prior_is_the_prior_means_rollout(tiny_map_problem):
    ae, layer, prior, stacked, observed_x, observed_latent = tiny_map_problem
    settings = gen.FitSettings(map_steps=50)
    decode = gen.stacked_decoder([ae])
    fill = gen.map_fill(
        decode,
        layer,
        observed_latent,
        observed_x,
        stacked,
        torch.tensor([[float("inf")]]),
        30,
        settings,
    )
    expected = _prior_mean_rollout(ae, layer, prior, observed_latent)
    assert torch.allclose(fill["decoded"][0], expected, atol=1e-12)
    strong = gen.map_fill(
        decode, layer, observed_latent, observed_x, stacked, torch.tensor([[1e9]]), 30, settings
    )
    assert torch.allclose(strong["decoded"][0], expected, atol=1e-5)
    weak = gen.map_fill(
        decode, layer, observed_latent, observed_x, stacked, torch.tensor([[0.0]]), 30, settings
    )
    assert float(weak["data_after"][0, 0]) <= float(fill["data_after"][0, 0])


def test_stacked_decoder_equals_each_decoder():
    torch.manual_seed(1)
    aes = [TiedDenoisingAutoencoder(6, (5, 3), 0.1).double().eval() for _ in range(3)]
    y = torch.rand(3, 2, 7, 3, dtype=torch.float64)
    out = gen.stacked_decoder(aes)(y)
    for k, ae in enumerate(aes):
        assert torch.allclose(out[k], ae.decode(y[k]), atol=1e-13)


def test_sequence_ids_of_a_fold_record_every_training_sequence(walking_dataset):
    fold = select_trials(walking_dataset, ["35_02", "35_03"], "f")
    assert sequence_ids(fold) == [["35_02", 0], ["35_03", 0]]


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.mark.e2e
def test_heldout_table_has_every_fold_and_model(ci_runs):
    wd = ci_runs[0]
    rows = _csv(wd / "results/tables/heldout.csv")
    walking = json.loads((wd / "results/data/walking.json").read_text())["trials_used"]
    folds = {r["fold"] for r in rows if r["movement"] == "walking"}
    assert folds == set(walking)
    assert {r["model"] for r in rows} == set(gen.HELDOUT_MODELS)
    for r in rows:
        assert np.isfinite(float(r["mse"])) and float(r["mse"]) > 0
    for trial in walking:
        meta = json.loads((wd / f"results/data/walking__loo{trial}.json").read_text())
        assert trial not in {t for t, _ in meta["train_sequences"]}
    assert (wd / "results/tables/goal_generalisation.csv").exists()
    assert "## Does AE-DMP generalise better?" in (wd / "results/REPORT.md").read_text()
