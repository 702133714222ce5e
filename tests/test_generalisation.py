"""The generalisation stage (issue 11): leave-one-out folds, batched fold training,
plausibility measures and the MAP fill of a missing section."""

from __future__ import annotations

import csv
import json
import re
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from aedmp.data.asf import parse_asf
from aedmp.data.preprocess import load_dataset, save_dataset, select_trials, sequence_ids
from aedmp.experiments import generalisation as gen
from aedmp.experiments import verdict_statistics as stats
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
    pre = PretrainSettings(epochs=6, lr=1e-2, batch=150, device="cpu", precision="float64")
    fine = FinetuneSettings(epochs=4, device="cpu", precision="float64")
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
                < 1e-9  # batched products sum in another order than one model alone
            )
        for (a, _), (b, _) in zip(joint[k], alone_joint):
            assert (
                max(
                    float((a["state_dict"][n] - b["state_dict"][n]).abs().max())
                    for n in a["state_dict"]
                )
                < 1e-9  # batched products sum in another order than one model alone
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


@pytest.mark.e2e
def test_vaedmp_rows_of_the_generalisation_tables(ci_runs):
    from aedmp.steps.generalisation import load_bundle

    wd = ci_runs[0]
    cfg = json.loads((wd / "results/metrics/generalisation.json").read_text())
    heldout = _csv(wd / "results/tables/heldout.csv")
    goal = _csv(wd / "results/tables/goal_generalisation.csv")
    for movement in cfg["settings"]["movements"]:
        trials = json.loads((wd / f"results/data/{movement}.json").read_text())["trials_used"]
        rows = {
            r["fold"]: float(r["mse"])
            for r in heldout
            if r["movement"] == movement and r["model"] == "vaedmp"
        }
        assert set(rows) == set(trials)  # a VAE-DMP row for every fold
        assert all(np.isfinite(v) and v > 0 for v in rows.values())
        # each fold's VAE-DMP (one batched job per movement) never saw its held-out trial
        bundle = load_bundle(wd / f"results/generalisation/models/{movement}/vaedmp_folds.pt")
        assert set(bundle["folds"]) == set(trials)
        for trial, entry in bundle["folds"].items():
            assert trial not in {t for t, _ in entry["train_sequences"]}
            for checkpoint in entry["checkpoints"]:
                assert checkpoint["kind"] == "vaedmp" and trial not in checkpoint["sequence_trials"]
        summary = cfg["heldout"][movement]["vaedmp"]
        assert summary["n_folds"] == len(trials)
        assert summary["mse"] == pytest.approx(np.mean(list(rows.values())), rel=1e-5)
        verdict = cfg["verdicts"]["vaedmp"]["heldout"][movement]["aedmp"]
        assert verdict["folds_lower"] == sum(
            rows[r["fold"]] < float(r["mse"])
            for r in heldout
            if r["movement"] == movement and r["model"] == "aedmp"
        )
        settings = json.loads((wd / f"results/generalisation/goal_{movement}.json").read_text())
        vaedmp_goal = [r for r in goal if r["movement"] == movement and r["model"] == "vaedmp"]
        assert {float(r["fraction"]) for r in vaedmp_goal} == set(settings["settings"]["fractions"])
        n_pairs = json.loads((wd / f"results/data/{movement}.json").read_text())["n_sequences"]
        assert {int(r["n"]) for r in vaedmp_goal} == {n_pairs * len(settings["seeds"])}
    report = (wd / "results/REPORT.md").read_text()
    assert "| VAE-DMP lower than AE-DMP? |" in report
    vaedmp_section = report[report.index("## VAE-DMP") :]
    assert 'Generalisation (section "Does AE-DMP generalise better?"' in vaedmp_section


@pytest.mark.e2e
def test_per_fold_training_plans_one_vaedmp_job_per_fold(ci_runs, mirror):
    import yaml

    from workflow_support import run_snakemake

    wd = ci_runs[1]
    path = wd / "config" / "config.yaml"
    original = path.read_text()
    cfg = yaml.safe_load(original)
    cfg["generalisation"]["fold_training"] = "per_fold"
    try:
        path.write_text(yaml.safe_dump(cfg, sort_keys=False))
        proc = run_snakemake(wd, "--workflow-profile", "profiles/ci", "-n", mirror=mirror)
    finally:
        path.write_text(original)
    out = proc.stdout + proc.stderr
    movements = cfg["generalisation"]["movements"]
    # the glitch study's held-out reading trains the folds of each repaired copy too
    glitch = cfg["glitch_study"]
    repaired = [m for m in glitch["movements"] if glitch["heldout"] and m in movements]
    n_folds = sum(
        len(json.loads((wd / f"results/data/{m}.json").read_text())["trials_used"])
        for m in [*movements, *repaired]
    )
    planned = dict(re.findall(r"^(\w+)\s+(\d+)$", out, re.M))
    assert repaired and int(planned.get("train_vaedmp", 0)) == n_folds, out[-3000:]
    for m in repaired:
        assert re.search(rf"wildcards: trainset={m}__repaired__loo\w+", out)
    assert "train_folds_vaedmp" not in planned
    assert re.search(r"wildcards: trainset=walking__loo35_01\b", out) and "vaedmp_seed0.pt" in out


# ------------------------------------------------------------------ VAE-DMP in the stage

TINY_VAEDMP = {"pretrain_epochs": 6, "finetune_epochs": 3, "beta": 1e-3}
TINY_FIT = {
    "refine_steps": 5,
    "refine_lr": 0.05,
    "map_steps": 5,
    "map_lr": 0.05,
    "map_strengths": [0.0],
    "map_shrinkages": [1.0],
}


class _Files(SimpleNamespace):
    """Snakemake's named inputs: attributes and ``keys()``."""

    def keys(self):
        return vars(self).keys()


def _step_job(inputs, outputs, params):
    return SimpleNamespace(
        input=_Files(**inputs),
        output=_Files(**outputs) if isinstance(outputs, dict) else list(outputs),
        params=dict(params),
        wildcards=SimpleNamespace(),
        threads=1,
        log=[],
    )


def derive_tiny_folds(folder, walking_dataset, n: int = 3) -> tuple[list, list]:
    """The leave-one-out folds of the first ``n`` walking trials, derived beside
    ``folder/walking.npz``; returns the trials and the fold dataset paths."""
    trials = list(dict.fromkeys(walking_dataset.sequence_trials))[:n]
    for trial in trials:
        _derive(folder, f"loo{trial}")
    return trials, [str(folder / f"walking__loo{trial}.npz") for trial in trials]


def train_tiny_fold_bundles(folds, out, seeds) -> dict:
    """The batched fold-training steps (autoencoders, AE-DMPs, VAE-DMPs) on ``folds``
    (fold dataset paths), tiny epochs, bundles written to ``out``; returns the VAE-DMP
    step's params."""
    from aedmp.settings import VAEDMPSettings
    from aedmp.steps import generalisation as steps

    def bundle(name):
        return {"models": str(out / f"{name}.pt"), "histories": str(out / f"{name}.json")}

    dmp = DMPSettings().as_dict()
    steps.train_folds_autoencoder(
        _step_job(
            {"data": folds},
            bundle("ae_folds"),
            {
                "seeds": seeds,
                "autoencoder": AutoencoderSettings().as_dict(),
                "training": PretrainSettings(epochs=3, batch=150, device="cpu").as_dict(),
            },
        )
    )
    steps.train_folds_aedmp(
        _step_job(
            {"data": folds, "autoencoders": str(out / "ae_folds.pt")},
            bundle("aedmp_folds"),
            {
                "seeds": seeds,
                "lambda_forcing": 1e-8,
                "eta_sparse": 0.0,
                "dmp": dmp,
                "training": FinetuneSettings(epochs=2, device="cpu").as_dict(),
            },
        )
    )
    vaedmp_params = {
        "seeds": seeds,
        "autoencoder": AutoencoderSettings().as_dict(),
        "dmp": dmp,
        "vaedmp": VAEDMPSettings.from_mapping(TINY_VAEDMP).as_dict(),
        "device": "cpu",
        "optimizer": "adam",
        "precision": "float64",
    }
    steps.train_folds_vaedmp(_step_job({"data": folds}, bundle("vaedmp_folds"), vaedmp_params))
    return vaedmp_params


@pytest.fixture(scope="module")
def fold_stage(saved_walking, walking_dataset, tmp_path_factory):
    """The batched fold training steps and the held-out representation step on three
    leave-one-out folds of walking (tiny epochs, one seed)."""
    from aedmp.steps import generalisation as steps

    trials, folds = derive_tiny_folds(saved_walking, walking_dataset)
    out = tmp_path_factory.mktemp("folds")
    seeds = [0]
    dmp = DMPSettings().as_dict()
    vaedmp_params = train_tiny_fold_bundles(folds, out, seeds)
    heldout = out / "heldout.json"
    steps.heldout_representation(
        _step_job(
            {
                "ae_bundle": str(out / "ae_folds.pt"),
                "aedmp_bundle": str(out / "aedmp_folds.pt"),
                "vaedmp_bundle": str(out / "vaedmp_folds.pt"),
                "data": str(saved_walking / "walking.npz"),
                "folds": folds,
            },
            [str(heldout)],
            {"seeds": seeds, "dmp": dmp, "n_components": 5, "fit": TINY_FIT},
        )
    )
    return {
        "trials": trials,
        "folds": folds,
        "out": out,
        "heldout": json.loads(heldout.read_text()),
        "vaedmp_params": vaedmp_params,
    }


def test_every_fold_vaedmp_is_trained_without_its_held_out_trial(fold_stage):
    from aedmp.steps.generalisation import load_bundle

    bundle = load_bundle(fold_stage["out"] / "vaedmp_folds.pt")
    assert list(bundle["folds"]) == fold_stage["trials"]
    for trial, entry in bundle["folds"].items():
        recorded = {t for t, _ in entry["train_sequences"]}
        assert trial not in recorded and len(recorded) == 12
        (checkpoint,) = entry["checkpoints"]
        assert checkpoint["kind"] == "vaedmp" and checkpoint["seed"] == 0
        assert trial not in checkpoint["sequence_trials"]
        assert set(checkpoint["sequence_trials"]) == recorded
        assert checkpoint["n_demos"] == 12
    history = json.loads((fold_stage["out"] / "vaedmp_folds.json").read_text())
    for trial in fold_stage["trials"]:
        last = history["folds"][trial]["0"]
        assert last["pretrain"]["epoch"] == TINY_VAEDMP["pretrain_epochs"] - 1
        assert last["finetune"]["epoch"] == TINY_VAEDMP["finetune_epochs"] - 1


def test_fold_vaedmp_bundle_equals_the_model_trained_alone_on_the_fold(fold_stage):
    from aedmp.data.preprocess import load_dataset
    from aedmp.models.vaedmp import train_vaedmp_runs
    from aedmp.settings import VAEDMPSettings
    from aedmp.steps.generalisation import load_bundle

    bundle = load_bundle(fold_stage["out"] / "vaedmp_folds.pt")
    trial, path = fold_stage["trials"][1], fold_stage["folds"][1]
    ((alone, _),) = train_vaedmp_runs(
        load_dataset(path).sequences,
        AutoencoderSettings(),
        DMPSettings(),
        VAEDMPSettings.from_mapping(TINY_VAEDMP),
        seeds=[0],
        device="cpu",
        precision="float64",
    )
    batched = bundle["folds"][trial]["checkpoints"][0]["state_dict"]
    assert (
        max(float((batched[k] - alone["state_dict"][k]).abs().max()) for k in batched) < 1e-9
    )  # batched products sum in another order than one model alone


def test_heldout_representation_has_a_vaedmp_row_for_every_fold(fold_stage):
    h = fold_stage["heldout"]
    assert set(h["per_fold"]) == set(fold_stage["trials"])
    for trial, models in h["per_fold"].items():
        assert set(models) == set(gen.HELDOUT_MODELS)
        v = models["vaedmp"]
        assert np.isfinite(v["mse"]) and v["mse"] > 0
        assert len(v["per_seed"]) == 1
        # the refinement keeps its best iterate: never worse than the least-squares start
        assert v["normalised_sse_after"][0] <= v["normalised_sse_before"][0] + 1e-12
        assert trial not in {t for t, _ in h["folds"][trial]["train_sequences"]}
    s = h["summary"]["vaedmp"]
    assert s["n_folds"] == 3
    assert s["mse"] == pytest.approx(
        np.mean([h["per_fold"][t]["vaedmp"]["mse"] for t in s["per_fold"]])
    )


def test_heldout_vaedmp_is_refused_when_not_trained_on_the_fold(fold_stage, saved_walking):
    from aedmp.models.model_file import save_model_file
    from aedmp.steps.generalisation import _fold_family, _folds, load_bundle

    bundle = load_bundle(fold_stage["out"] / "vaedmp_folds.pt")
    first, second = fold_stage["trials"][:2]
    bundle["folds"][first], bundle["folds"][second] = (
        bundle["folds"][second],
        bundle["folds"][first],
    )
    swapped = fold_stage["out"] / "swapped.pt"
    save_model_file(swapped, bundle)
    job = _step_job({"vaedmp_bundle": str(swapped)}, [], {})
    with pytest.raises(ValueError, match=f"fold {first}: VAE-DMP not trained"):
        _fold_family(job, "vaedmp", _folds(fold_stage["folds"]), [0])


def test_per_fold_vaedmp_checkpoints_give_the_same_fold_models_as_the_bundle(fold_stage):
    # generalisation.fold_training: per_fold reads train_vaedmp's checkpoints of every fold
    # trainset (fold-major, seed-minor) instead of the bundle
    from aedmp.models.model_file import save_model_file
    from aedmp.steps.generalisation import _fold_family, _folds, load_bundle

    bundle = load_bundle(fold_stage["out"] / "vaedmp_folds.pt")
    files = []
    for trial in fold_stage["trials"]:
        path = fold_stage["out"] / f"loo{trial}_vaedmp_seed0.pt"
        save_model_file(path, bundle["folds"][trial]["checkpoints"][0])
        files.append(str(path))
    folds = _folds(fold_stage["folds"])
    from_files = _fold_family(_step_job({"vaedmp_models": files}, [], {}), "vaedmp", folds, [0])
    from_bundle = _fold_family(
        _step_job({"vaedmp_bundle": str(fold_stage["out"] / "vaedmp_folds.pt")}, [], {}),
        "vaedmp",
        folds,
        [0],
    )
    assert list(from_files) == list(from_bundle) == fold_stage["trials"]
    for trial in fold_stage["trials"]:
        a, b = from_files[trial][0].state_dict(), from_bundle[trial][0].state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match="VAE-DMP not trained"):
        _fold_family(_step_job({"vaedmp_models": files[::-1]}, [], {}), "vaedmp", folds, [0])


def test_vaedmp_latent_model_encodes_by_the_posterior_mean(walking_dataset):
    from aedmp.models.vaedmp import TiedGaussianVAE

    torch.manual_seed(3)
    vae = TiedGaussianVAE(walking_dataset.sequences.shape[-1]).double()
    weights = torch.randn(4, 5, 20, dtype=torch.float64)
    vaedmp = SimpleNamespace(vae=vae, forcing_weights=weights)  # what latent_model reads
    layer = LatentDMPLayer(walking_dataset.sequences.shape[1], DMPSettings())
    model = gen.latent_model("vaedmp", vaedmp, walking_dataset.sequences[:4], layer)
    mu, logvar = vae.encode(torch.as_tensor(walking_dataset.sequences[:4]))
    assert torch.equal(model.train_latent, mu.detach())
    assert torch.equal(model.train_weights, weights)
    assert torch.equal(
        model.encode(walking_dataset.sequences[5]),
        vae.encode(torch.as_tensor(walking_dataset.sequences[5]))[0],
    )
    # the batched frozen decoder of the refinement is the VAE's decoder
    y = torch.rand(1, 2, 7, 5, dtype=torch.float64)
    assert torch.allclose(gen.stacked_decoder([vae])(y)[0], vae.decode(y[0]), atol=1e-13)


def test_goal_change_of_vaedmp_at_fraction_zero_is_its_own_reconstruction(walking_dataset):
    from aedmp.models.aedmp import AEDMP
    from aedmp.models.vaedmp import VAEDMP, TiedGaussianVAE

    torch.manual_seed(4)
    data = select_trials(walking_dataset, walking_dataset.sequence_trials[:4], "walking4")
    x = torch.as_tensor(data.sequences)
    layer = LatentDMPLayer(x.shape[1], DMPSettings())
    ae = TiedDenoisingAutoencoder(x.shape[-1]).double().eval()
    aedmp = AEDMP(TiedDenoisingAutoencoder(x.shape[-1]).double(), 4, layer).double().eval()
    aedmp.init_forcing_weights(x)
    vaedmp = VAEDMP(TiedGaussianVAE(x.shape[-1]).double(), 4, layer).double().eval()
    vaedmp.init_forcing_weights(x)
    out = gen.goal_movements(data, [ae], [aedmp], DMPSettings(), 5, [0.0, 1.0], vaedmps=[vaedmp])
    moves = out["movements"]["vaedmp"]
    assert moves.shape == (1, 4, 2, *x.shape[1:])
    own = vaedmp.reconstruct(x, torch.arange(4))["reconstruction"].numpy()
    src = [i for i, _ in out["pairs"]]
    # fraction 0: the latent goal is the source's own posterior-mean goal (its reconstruction)
    np.testing.assert_allclose(moves[0, :, 0], own[src], atol=1e-10)
    # fraction 1: the goal is the posterior mean of the target pose, not the source's
    assert np.abs(moves[0, :, 1] - moves[0, :, 0]).max() > 1e-6
    mu = vaedmp.vae.encode(x)[0]
    dst = [j for _, j in out["pairs"]]
    roll = vaedmp.dmp.rollout(
        vaedmp.forcing_weights[src], mu[src, 0], mu[dst, -1], vaedmp.dmp.initial_velocity(mu)[src]
    )
    np.testing.assert_allclose(moves[0, :, 1], vaedmp.vae.decode(roll).detach().numpy(), atol=1e-10)


def test_vaedmp_verdicts_compare_vaedmp_with_every_model():
    per_fold = {f"t{k:02d}": 1.0 + 0.1 * k for k in range(12)}  # 12 folds: sign test p 5e-4
    summary = {
        "heldout": {
            "walking": {
                "aedmp": {"per_fold": per_fold},
                "vaedmp": {"per_fold": {f: v * 0.5 for f, v in per_fold.items()}},
                "dmp": {"per_fold": {f: v * 0.25 for f, v in per_fold.items()}},
            }
        },
        "goal": {
            "walking": [
                {
                    "model": "demonstration",
                    "fraction": None,
                    **{m: 0.0 for m, _ in gen.GOAL_MEASURES},
                },
                *(
                    {"model": model, "fraction": f, **{m: value + f for m, _ in gen.GOAL_MEASURES}}
                    for model, value in (("aedmp", 1.0), ("vaedmp", 2.0), ("dmp", 3.0))
                    for f in (0.0, 1.0)
                ),
            ]
        },
    }
    v = gen.verdicts(summary)
    held = v["vaedmp"]["heldout"]["walking"]
    assert held["aedmp"]["verdict"] == "holds" and held["aedmp"]["folds_lower"] == 12
    assert held["dmp"]["verdict"] == "fails" and held["dmp"]["folds_lower"] == 0
    assert held["aedmp"]["ours"] == pytest.approx(0.5 * np.mean(list(per_fold.values())))
    assert held["aedmp"]["ratio_geomean"] == pytest.approx(0.5)
    assert v["heldout"]["walking"]["vaedmp"]["verdict"] == "fails"
    goal = v["vaedmp"]["goal"]["walking"]
    assert set(goal) == {m for m, _ in gen.GOAL_MEASURES}
    for per in goal.values():
        assert per["aedmp"]["verdict"] == "fails" and per["dmp"]["verdict"] == "holds"
        assert per["aedmp"]["ours"] == 3.0 and per["aedmp"]["theirs"] == 2.0
        assert "demonstration" not in per
    assert v["goal"]["walking"]["goal_error_rad"]["vaedmp"]["verdict"] == "holds"


def test_report_states_where_vaedmp_stands(walking_dataset):
    from aedmp.report import section

    folds = [f"t{k:02d}" for k in range(12)]
    summary = {
        "heldout": {
            "walking": {
                "aedmp": {"per_fold": dict.fromkeys(folds, 2.0), "mse": 2.0, "sd_over_folds": 0.0},
                "vaedmp": {
                    "per_fold": {f: 3.0 if k % 2 else 1.0 for k, f in enumerate(folds)},
                    "mse": 2.0,
                    "sd_over_folds": 1.4,
                },
                "dmp": {"per_fold": dict.fromkeys(folds, 4.0), "mse": 4.0, "sd_over_folds": 0.0},
            }
        },
        "goal": {
            "walking": [
                {"model": m, "fraction": 1.0, **{k: val for k, _ in gen.GOAL_MEASURES}}
                for m, val in (("aedmp", 0.5), ("vaedmp", 0.25), ("dmp", 1.0))
            ]
        },
    }
    summary["verdicts"] = gen.verdicts(summary)
    table = "\n".join(section("vaedmp_generalisation_table", summary))
    assert (
        "| walking | held-out MSE (rad², ± SD over folds) | 2.00e+00 ± 1.40e+00 | 2.00e+00 | 1.00 "
        "| **inconclusive** (lower in 6/12 folds × 1 seed, sign test p = 1; ratio 0.87 "
        "[0.66, 1.14]) | 4.00e+00 | **holds** (lower in 12/12 folds × 1 seed, sign test "
        "p = 0.00049; ratio 0.43 [0.33, 0.57]) |" in table
    )
    assert (
        "| walking | goal error (rad, RMS over joints) | 0.25 | 0.5 | 0.50 | holds | 1 | holds |"
        in table
    )
    text = " ".join(
        section(
            "vaedmp_generalisation_sentences",
            {"heldout": summary["heldout"], "verdicts": summary["verdicts"]["vaedmp"]},
        )
    )
    assert "VAE-DMP walking 2.00e+00 rad², 1.00× AE-DMP's 2.00e+00" in text
    assert "VAE-DMP against it: **inconclusive** (lower in 6/12 folds" in text
    assert "the per-trial DMP fit's (no generalisation) 4.00e+00 (**holds**" in text
    assert (
        f"lower than AE-DMP in {len(gen.GOAL_MEASURES)} of {len(gen.GOAL_MEASURES)} measures"
        in text
    )


def test_generalisation_figures_have_a_vaedmp_line_and_bar():
    from aedmp.figures.generalisation import goal_figure, heldout_figure

    models = ("dmp", "aedmp", "vaedmp")
    summary = {
        "heldout": {
            "walking": {
                m: {"mse": 1e-3 * (k + 1), "sd_over_folds": 1e-4} for k, m in enumerate(models)
            }
        },
        "goal": {
            "walking": [
                {
                    "model": m,
                    "fraction": f,
                    **{key: 0.1 * (k + 1) + f for key, _ in gen.GOAL_MEASURES},
                }
                for k, m in enumerate(models)
                for f in (0.0, 1.0)
            ]
        },
    }
    fig = goal_figure(summary)
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert "VAE-DMP" in lines
    np.testing.assert_allclose(lines["VAE-DMP"].get_ydata(), [0.3, 1.3])
    fig = heldout_figure(summary)
    labels = [c.get_label() for c in fig.axes[0].containers]
    assert "VAE-DMP" in labels
    bar = fig.axes[0].containers[labels.index("VAE-DMP")]
    assert bar.patches[0].get_height() == pytest.approx(3e-3)


def test_unseen_missing_section_picks_each_folds_recipe_on_its_training_trials(
    fold_stage, saved_walking
):
    from aedmp.steps import generalisation as steps

    out = fold_stage["out"] / "missing.json"
    steps.unseen_missing_section(
        _step_job(
            {
                "ae_bundle": str(fold_stage["out"] / "ae_folds.pt"),
                "aedmp_bundle": str(fold_stage["out"] / "aedmp_folds.pt"),
                "data": str(saved_walking / "walking.npz"),
                "folds": fold_stage["folds"],
            },
            [str(out)],
            {
                "seeds": [0],
                "dmp": DMPSettings().as_dict(),
                "n_components": 5,
                "n_observed": 10,
                "fit": TINY_FIT,
            },
        )
    )
    result = json.loads(out.read_text())
    assert set(result["per_fold"]) == set(fold_stage["trials"])
    for fold in result["per_fold"].values():
        assert set(fold) == set(gen.MISSING_METHODS)
        cv = fold["aedmp_cv"]
        assert cv["recipe"] in gen.IIIE_RECIPES
        errors = cv["cv_mse_per_seed"][0]
        assert cv["recipe"] == min(gen.IIIE_RECIPES, key=lambda r: errors[r])
        source = "aedmp_map" if cv["recipe"] == "map" else f"aedmp_{cv['recipe']}"
        assert cv["per_seed"] == fold[source]["per_seed"]
        assert errors["map"] == pytest.approx(min(fold["aedmp_map"]["validation_mse"][0]))
    held = fold_stage["heldout"]["per_fold"]
    for fold in held.values():
        assert {"dmp_mean_weights", "dmp_nearest_weights"} <= set(fold)
        # the per-trial fit sees the trial: it is at least as close as the training-weight DMPs
        assert fold["dmp"]["mse"] <= fold["dmp_mean_weights"]["mse"]


def check_heldout_verdicts(wd):
    """The workflow's held-out verdicts: every row of heldout_verdicts.csv is the fold rule
    applied to the tables' seed-mean errors (recomputed here), and REPORT.md's III-E held out
    comes from every fold, not from one trial."""
    cfg = json.loads((wd / "results/metrics/generalisation.json").read_text())
    settings = stats.VerdictSettings.from_mapping(cfg["settings"]["verdict"])
    tables = {
        "heldout": _csv(wd / "results/tables/heldout.csv"),
        "iiie_heldout": _csv(wd / "results/tables/missing_section_unseen.csv"),
    }
    rows = _csv(wd / "results/tables/heldout_verdicts.csv")
    checked = 0
    for r in rows:
        if r["study"] not in tables:
            continue
        column = "model" if r["study"] == "heldout" else "method"
        per = {
            name: {
                t["fold"]: float(t["mse"])
                for t in tables[r["study"]]
                if t["movement"] == r["movement"] and t[column] == name
            }
            for name in (r["ours"], r["theirs"])
        }
        v = stats.fold_verdict(per[r["ours"]], per[r["theirs"]], settings)
        assert (v["verdict"], v["folds_lower"], v["n_folds"]) == (
            r["verdict"],
            int(r["folds_lower"]),
            int(r["n_folds"]),
        )
        assert v["p_sign"] == pytest.approx(float(r["p_sign"]), rel=1e-3)
        checked += 1
    assert checked and any(r["study"] == "iiie_heldout" for r in rows)
    assert {r["theirs"] for r in rows if r["study"] == "iiie_heldout"} == set(gen.IIIE_BASELINES)
    report = (wd / "results/REPORT.md").read_text()
    held_out = report[report.index("## Section III-E: missing section, held out") :]
    held_out = held_out[: held_out.index("\n## ")]
    assert "one trial: see the verdict over every fold below" in held_out
    n = len(json.loads((wd / "results/data/walking.json").read_text())["trials_used"])
    assert f"{n} leave-one-trial-out folds × {len(cfg['fold_seeds'])} fold-model seed" in held_out
    assert "per-trial DMP fit (no generalisation)" in report


@pytest.mark.e2e
def test_every_held_out_verdict_of_the_workflow_is_the_fold_rule(ci_runs):
    check_heldout_verdicts(ci_runs[0])
