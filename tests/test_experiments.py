"""Experiments of III-C..III-F: imputation, missing section, generation, goal change, AMC export."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from aedmp.data.amc import parse_amc, parse_amc_text
from aedmp.data.asf import parse_asf
from aedmp.data.preprocess import Dataset, Normaliser
from aedmp.experiments import amc_export, generation, goal_change, imputation, missing_section
from aedmp.models.aedmp import AEDMP
from aedmp.models.autoencoder import TiedDenoisingAutoencoder
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.models.pca import PCA
from aedmp.settings import AutoencoderSettings, DMPSettings, PretrainSettings

CASE_CHANNELS = [*imputation.CASES["right_leg"], *imputation.CASES["left_arm"]]


def low_rank(n: int, d: int, rank: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, rank)) @ rng.normal(size=(rank, d)) + rng.normal(size=d)


def projector(frames: np.ndarray, rank: int):
    """The exact reconstruction of data lying in a ``rank``-dim affine subspace: a perfect model."""
    pca = PCA(rank).fit(frames)
    return lambda x: pca.inverse_transform(pca.transform(x))


def make_dataset(
    radians: np.ndarray, channels, trials, name="synthetic", normaliser=None
) -> Dataset:
    """A Dataset (N, T, D) with the 62-channel frames = the D channels (no root)."""
    norm = normaliser or Normaliser().fit(radians)
    return Dataset(
        name=name,
        sequences=norm.transform(radians),
        radians=radians,
        full_radians=radians.copy(),
        sequence_trials=list(trials),
        channels=list(channels),
        all_channels=list(channels),
        offset=norm.offset_,
        scale=norm.scale_,
        meta={},
    )


# ----------------------------------------------------------------------------- imputation


def test_iterative_imputation_with_a_perfect_model_recovers_and_never_touches_observed():
    x = low_rank(200, 12, 3)
    missing = [2, 7, 9]
    states = imputation.impute_iterative(projector(x, 3), x, missing, steps=300, init=0.0)
    assert states.shape == (301, 200, 12)
    assert np.all(states[0][:, missing] == 0.0)
    observed = np.setdiff1d(np.arange(12), missing)
    for s in states:  # exactly the input, at every step
        assert np.array_equal(s[:, observed], x[:, observed])
    err = ((states[:, :, missing] - x[:, missing]) ** 2).mean(axis=(1, 2))
    assert np.all(np.diff(err) <= 1e-12)  # alternating projections: monotone
    assert err[-1] < 1e-8 * err[0]


def test_iterative_imputation_takes_the_autoencoder_output_in_eval_mode():
    torch.manual_seed(0)
    ae = TiedDenoisingAutoencoder(8, (6, 3), masking_p=0.3).double()
    ae.train()
    x = np.random.default_rng(1).uniform(-1, 1, size=(5, 8))
    reconstruct = imputation.autoencoder_reconstructor(ae)
    assert not ae.training
    missing = [1, 4]
    states = imputation.impute_iterative(reconstruct, x, missing, steps=3)
    w0 = ae.weights[0].detach() * 0.7  # the (1 - p) scaling of the first layer, by hand
    for k in range(1, 4):
        h = torch.as_tensor(states[k - 1])
        h = torch.tanh(h @ w0.T + ae.encoder_biases[0])
        h = torch.tanh(h @ ae.weights[1].T + ae.encoder_biases[1])
        expected = ae.decode(h).detach().numpy()
        np.testing.assert_allclose(states[k][:, missing], expected[:, missing], atol=1e-12)
        np.testing.assert_array_equal(np.delete(states[k], missing, 1), np.delete(x, missing, 1))


def test_mean_imputer_is_the_training_channel_mean():
    rng = np.random.default_rng(2)
    train, x = rng.normal(size=(50, 6)), rng.normal(size=(4, 6))
    out = imputation.mean_impute(train, x, [0, 3])
    np.testing.assert_allclose(out[:, [0, 3]], np.broadcast_to(train.mean(0)[[0, 3]], (4, 2)))
    np.testing.assert_array_equal(out[:, [1, 2, 4, 5]], x[:, [1, 2, 4, 5]])


def test_pca_imputer_is_exact_on_data_in_the_pca_subspace():
    frames = low_rank(300, 10, 3, seed=3)
    pca = PCA(3).fit(frames[:200])
    test = frames[200:]
    corrupted = test.copy()
    corrupted[:, [0, 5, 6, 8]] = 123.0  # ignored
    np.testing.assert_allclose(imputation.pca_impute(pca, corrupted, [0, 5, 6, 8]), test, atol=1e-9)
    # and on data off the subspace it is not the identity (it does impute)
    off = test + np.random.default_rng(4).normal(size=test.shape)
    assert not np.allclose(imputation.pca_impute(pca, off, [0, 5])[:, [0, 5]], off[:, [0, 5]])


def test_run_case_records_errors_per_step_and_matches_the_perfect_model():
    rng = np.random.default_rng(5)
    channels = CASE_CHANNELS + ["a.rx", "b.rx", "c.rx", "d.rx"]
    radians = (rng.normal(size=(6 * 20, 2)) @ rng.normal(size=(2, 12)) * 0.2).reshape(6, 20, 12)
    trials = [f"35_{i:02d}" for i in range(1, 7)]
    train = make_dataset(radians[:4], channels, trials[:4])
    norm = Normaliser(train.offset, train.scale)
    test = make_dataset(radians[4:], channels, trials[4:], normaliser=norm)
    perfect = projector(train.sequences.reshape(-1, 12), 2)
    pca = PCA(2).fit(train.sequences.reshape(-1, 12))
    m, arrays = imputation.run_case(
        train, test, {0: perfect}, "right_leg", steps=60, pca=pca, figure_frames=[0, 3]
    )
    per_step = m["dae"]["per_joint"]["rfemur.rx"]["per_step_mse"]
    assert len(per_step) == 61
    # step 0 is the mean initialisation = the mean imputer
    assert per_step[0] == pytest.approx(m["baselines"]["mean"]["per_joint"]["rfemur.rx"]["mse"])
    assert per_step[-1] < 1e-6 * per_step[0]
    assert m["dae"]["per_joint"]["rfemur.rx"]["mse"] == pytest.approx(per_step[-1])
    assert m["baselines"]["pca_lstsq"]["per_joint"]["rtibia.rx"]["mse"] < 1e-20
    assert m["dae_per_seed"]["0"]["observed_unchanged"]
    assert arrays["right_leg_steps_rad"].shape == (61, 2, 12)
    np.testing.assert_allclose(arrays["right_leg_truth_rad"], test.radians.reshape(-1, 12)[[0, 3]])


def test_heldout_split_keeps_test_trials_out_and_normalises_on_train():
    rng = np.random.default_rng(6)
    radians = rng.normal(size=(4, 10, 3))
    ds = make_dataset(
        radians, ["a.rx", "b.rx", "c.rx"], ["35_01", "35_02", "35_13", "35_04"], name="walking"
    )
    train, test = imputation.heldout_split(ds, ["35_13"])
    assert "35_13" not in train.sequence_trials and test.sequence_trials == ["35_13"]
    np.testing.assert_allclose(train.sequences.reshape(-1, 3).mean(0), 0, atol=1e-12)
    np.testing.assert_allclose(test.radians, radians[2:3])
    np.testing.assert_allclose(test.to_radians(test.sequences), radians[2:3])
    with pytest.raises(KeyError):
        imputation.heldout_split(ds, ["35_99"])


def test_joint_names_agree_with_the_asf_axes(mirror: Path):
    check = imputation.joint_naming_check(parse_asf(mirror / "subjects/35/35.asf"))
    assert check["all_consistent"]
    leg = check["cases"]["right_leg"]
    assert leg["rfemur.ry"]["abs_cos_with_bone_direction"] > 0.99  # yaw = twist about the femur
    assert leg["rfemur.rx"]["nearest_world_axis"].startswith(
        "mediolateral"
    )  # pitch = sagittal flexion
    # a wrong name is caught
    wrong = imputation.joint_naming_check(
        parse_asf(mirror / "subjects/35/35.asf"), {"x": {"rfemur.ry": "hip roll"}}
    )
    assert not wrong["all_consistent"]


# ----------------------------------------------------------------------------- missing section


def test_missing_section_nearest_shifted_reproduces_a_translated_demonstration():
    t = np.linspace(0, 1, 30)
    demos = np.stack(
        [np.stack([np.sin(2 * np.pi * (t + p)), np.cos(3 * t + p)], -1) for p in (0.0, 0.3, 0.6)]
    )
    delta = np.array([0.2, -0.1])
    test = demos[1] + delta
    fill = missing_section.fill_joint_dmp(
        demos, test[:8], 30, DMPSettings(n_kernels=10, alpha_z=25.0, forcing="paper", ridge=0.0)
    )
    assert fill["nearest"] == 1
    layer = LatentDMPLayer(30, DMPSettings(n_kernels=10, alpha_z=25.0, ridge=0.0))
    y = torch.as_tensor(demos[1:2])
    w = layer.fit_weights(y)
    own = layer.rollout(w, y[:, 0], y[:, -1], layer.initial_velocity(y))[0].numpy()
    np.testing.assert_allclose(fill["decoded"], own + delta, atol=1e-9)  # the DMP moved by delta
    hold = missing_section.fill_hold(test[:8], 30)["decoded"]
    np.testing.assert_array_equal(hold[8:], np.repeat(test[7:8], 22, 0))
    copy = missing_section.fill_nearest_copy(demos, test[:8])["decoded"]
    np.testing.assert_allclose(copy, test, atol=1e-12)


def test_missing_section_goal_modes():
    layer = LatentDMPLayer(20, DMPSettings(n_kernels=5))
    demos = torch.as_tensor(np.random.default_rng(7).normal(size=(3, 20, 2)))
    w = layer.fit_weights(demos)
    obs = demos[2, :6] + 1.0
    shifted = missing_section.dmp_parameters("nearest_shifted", obs, demos, w, layer)
    absolute = missing_section.dmp_parameters("nearest_absolute", obs, demos, w, layer)
    mean = missing_section.dmp_parameters("mean", obs, demos, w, layer)
    assert shifted["nearest"] == 2
    torch.testing.assert_close(shifted["goal"], demos[2, -1] + 1.0)
    torch.testing.assert_close(absolute["goal"], demos[2, -1])
    torch.testing.assert_close(mean["weights"], w.mean(0))
    torch.testing.assert_close(shifted["y0"], obs[0])


# ----------------------------------------------------------------------------- generation


def test_unit_classification_rule():
    walk = np.array([0.5, 0.02, 0.01, 0.4])
    jog = np.array([0.6, 0.3, 0.02, 0.05])
    classes = generation.classify_units(walk, jog, threshold=0.1)
    assert classes == ["both", "jogging_only", "neither", "walking_only"]
    assert generation.select_generating_unit(classes, walk, jog) == (1, False)
    # no jogging-only unit: the largest jog - walk difference, flagged
    assert generation.select_generating_unit(
        ["both", "both", "neither", "walking_only"], walk, jog
    ) == (1, True)
    latent = np.zeros((2, 3, 4))
    latent[..., 0] = -0.5
    latent[1, :, 1] = 0.3
    np.testing.assert_allclose(generation.unit_activity(latent), [0.5, 0.15, 0, 0])


def test_stride_period_of_a_sinusoid():
    dt = 159 / 120 / 69  # a 160-frame window resampled to 70 frames
    t = np.arange(70) * dt
    rng = np.random.default_rng(8)
    for period in (0.7, 1.1, 1.3):
        hips = np.stack(
            [
                0.4 * np.sin(2 * np.pi * t / period + 0.3) + 0.1,
                -0.35 * np.sin(2 * np.pi * t / period + 0.3) - 0.2,
            ],
            -1,
        )
        hips = hips + 0.01 * rng.normal(size=hips.shape)
        est = generation.stride_period(hips, ["rfemur.rx", "lfemur.rx"], dt, (0.5, 3.0))
        assert est == pytest.approx(period, rel=0.01)


def test_interpolation_moves_only_the_unit():
    latent = np.random.default_rng(9).normal(size=(10, 3))
    out = generation.interpolate_unit(latent, 1, 0.7, generation.interpolation_weights(3))
    np.testing.assert_array_equal(out[0], latent)
    np.testing.assert_allclose(out[-1][:, 1], 0.7)
    np.testing.assert_allclose(out[1][:, 1], 0.5 * latent[:, 1] + 0.35)
    np.testing.assert_array_equal(out[:, :, [0, 2]], np.repeat(latent[None][:, :, [0, 2]], 3, 0))


def test_posture_measures():
    m = generation.posture_measures(
        np.array([1.0, 0.0]), np.array([0.0, 0.0]), np.array([2.0, 0.0])
    )
    assert m == {
        "distance_to_walking": 1.0,
        "distance_to_jogging": 1.0,
        "fraction_walk_to_jog": 0.5,
    }


# ----------------------------------------------------------------------------- AMC export


@pytest.fixture(scope="module")
def walk35(mirror: Path):
    skeleton = parse_asf(mirror / "subjects/35/35.asf")
    return skeleton, parse_amc(mirror / "subjects/35/35_01.amc", skeleton)


def test_amc_export_round_trips(walk35, tmp_path):
    from aedmp.data.amc import Motion, amc_text

    skeleton, motion = walk35
    frames_rad = motion.radians()[:40]
    frames_rad[:, 10] += np.linspace(0, 3.0, 40)  # unwrapped angles beyond ±180° stay numbers
    path = tmp_path / "out.amc"
    amc_export.write_frames_amc(path, frames_rad, motion.channels, skeleton, comments=["test"])
    back = parse_amc(path, skeleton)
    assert back.channels == motion.channels and back.angle_unit == "deg"
    degrees = frames_rad.copy()
    degrees[:, 3:] = np.rad2deg(degrees[:, 3:])
    np.testing.assert_allclose(back.frames, degrees, atol=1e-6, rtol=0)  # 6 decimals
    np.testing.assert_allclose(back.frames[:, :3], motion.frames[:40, :3], atol=1e-6, rtol=0)
    # the one writer: the original file's values, written again, read back bit for bit
    again = parse_amc_text(amc_text(motion, skeleton), skeleton)
    np.testing.assert_array_equal(again.frames, motion.frames)
    radians = Motion(motion.radians(), motion.channels, "rad")
    np.testing.assert_array_equal(
        parse_amc_text(amc_text(radians, skeleton), skeleton).frames, radians.frames
    )
    with pytest.raises(ValueError, match="not a permutation of root and the bones"):
        amc_text(Motion(motion.frames[:, :-1], motion.channels[:-1], "deg"), skeleton)
    with pytest.raises(ValueError, match="do not match"):
        amc_export.write_frames_amc(path, frames_rad[:, :-1], motion.channels, skeleton)


def test_cli_export_amc(walk35, mirror, tmp_path):
    from aedmp.cli import main
    from aedmp.data.preprocess import SegmentationSettings, build_dataset, save_dataset
    from aedmp.models.model_file import save_model_file
    from aedmp.models.training import autoencoder_from_checkpoint, train_autoencoder_run

    skeleton, _ = walk35
    asf = mirror / "subjects/35/35.asf"
    ds = build_dataset(
        "walk2",
        [(t, asf, mirror / f"subjects/35/{t}.amc") for t in ("35_01", "35_02")],
        SegmentationSettings(frames=20, window_frames=60),
        1e-10,
    )
    save_dataset(ds, tmp_path / "d.npz", tmp_path / "d.json")
    ckpt, _ = train_autoencoder_run(
        ds.sequences,
        AutoencoderSettings(hidden=(8, 3), masking_p=0.1),
        PretrainSettings(epochs=3, lr=1e-2, batch=64, device="cpu"),
        seed=0,
    )
    save_model_file(tmp_path / "ae.pt", ckpt)
    out = tmp_path / "gen.amc"
    args = [
        "export-amc",
        "--model",
        str(tmp_path / "ae.pt"),
        "--data",
        str(tmp_path / "d.npz"),
        "--asf",
        str(asf),
        "--trial",
        "35_02",
        "-o",
        str(out),
    ]
    assert main(args + ["--unit", "1", "--level", "0.5"]) == 0
    back = parse_amc(out, skeleton)
    # the expectation by hand: the trial's sequence encoded (eval mode), unit 1 set to 0.5,
    # decoded, mapped to radians, in the 62-channel frames of the trial (root and dropped
    # channels from the data)
    ae = autoencoder_from_checkpoint(ckpt)
    idx = ds.sequences_of("35_02")[0]
    with torch.no_grad():
        y = ae.encode(torch.as_tensor(ds.sequences[idx]))
        y[:, 1] = 0.5
        z = ae.decode(y).numpy()
    cols = [ds.all_channels.index(c) for c in ds.channels]
    got = back.radians()
    ch = list(back.channels)
    got_cols = [ch.index(c) for c in ds.channels]
    np.testing.assert_allclose(got[:, got_cols], z * ds.scale + ds.offset, atol=np.deg2rad(1e-4))
    root = [ch.index(c) for c in ds.all_channels if c.startswith("root.")]
    root_ds = [ds.all_channels.index(c) for c in ds.all_channels if c.startswith("root.")]
    np.testing.assert_allclose(got[:, root], ds.full_radians[idx][:, root_ds], atol=1e-5)
    assert len(cols) == 50 and back.n_frames == 20
    plain, _ = amc_export.model_trial_motion(ckpt, ds, "35_02")
    assert not np.allclose(plain[:, cols], got[:, got_cols], atol=1e-3)  # the unit changes it
    assert main(args + ["--source-rate"]) == 0 and parse_amc(out, skeleton).n_frames == 60
    bad = [a if a != "35_02" else "35_99" for a in args[:-1]] + [str(tmp_path / "x.amc")]
    assert main(bad) == 2
    assert not (tmp_path / "x.amc").exists()


# ----------------------------------------------------------------------------- goal change


def test_goal_change_end_points_move_with_the_offset():
    torch.manual_seed(1)
    ae = TiedDenoisingAutoencoder(6, (5, 3), masking_p=0.1).double().eval()
    layer = LatentDMPLayer(25, DMPSettings(n_kernels=8))
    model = AEDMP(ae, 1, layer).double()
    t = np.linspace(0, 1, 25)
    x = np.stack([0.5 * np.sin(2 * np.pi * (t + k / 6)) for k in range(6)], -1)
    model.init_forcing_weights(torch.as_tensor(x[None]))
    offsets = [-0.2, 0.0, 0.3]
    summary, arrays = goal_change.run_goal_change(
        model, x, 0, offsets, to_radians=lambda z: 2 * z, dt_joint=0.02
    )
    assert arrays["rollouts"].shape == (9, 25, 3) and arrays["goals"].shape == (9, 3)
    units = summary["units"]
    var = ((arrays["demo_latent"] - arrays["demo_latent"].mean(0)) ** 2).mean(0)
    assert units == sorted(range(3), key=lambda k: -var[k])[:2]  # the two largest, by hand
    assert min(var[units]) > max(np.delete(var, units))
    h = summary["expected_shift_ratio"]
    assert 0.999 < h <= 1.0
    zero = 4  # (0, 0) in the 3 x 3 grid
    np.testing.assert_allclose(arrays["rollouts"][zero], arrays["demo_rollout"], atol=1e-12)
    for g, delta in enumerate(arrays["offset_grid"]):
        moved = arrays["rollouts"][g, -1] - arrays["rollouts"][zero, -1]
        np.testing.assert_allclose(moved[units], h * delta, atol=1e-9)  # the end follows the shift
        other = [u for u in range(3) if u not in units]
        np.testing.assert_allclose(moved[other], 0.0, atol=1e-12)
        np.testing.assert_allclose(
            arrays["goals"][g][units] - arrays["demo_latent"][-1][units], delta, atol=1e-12
        )
        np.testing.assert_allclose(
            arrays["rollouts"][g, 0], arrays["demo_latent"][0], atol=1e-12
        )  # same start
    for e in summary["per_offset"]:
        if e["offset_norm"] > 0:
            assert e["shift_ratio"] == pytest.approx(h, abs=1e-9)
    assert summary["per_offset"][zero]["msj_latent_ratio_to_unshifted"] == pytest.approx(1.0)
