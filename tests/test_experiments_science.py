"""Experiments III-C..III-F and the calibration on real walking data, each against an
independent computation: imputation iterated by hand through the autoencoder written out
in numpy; the missing section's observed frames untouched and its error recomputed;
generation's unit choice and interpolation by hand; the periodogram on a known sinusoid;
the calibration's ranking from the paper's DMP row typed by hand; goal change units by
numpy variance."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import science_support as ref
from aedmp.data.preprocess import SegmentationSettings, load_trial_radians, segment_trial
from aedmp.experiments import calibration, generation, goal_change, imputation, missing_section
from aedmp.models.aedmp import AEDMP
from aedmp.models.autoencoder import TiedDenoisingAutoencoder
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.settings import DMPSettings

P = 0.2
DMP = DMPSettings()


def autoencoder(seed: int, n_inputs: int = 50, hidden=(36, 20, 5)) -> TiedDenoisingAutoencoder:
    torch.manual_seed(seed)
    return TiedDenoisingAutoencoder(n_inputs, hidden, P).double().eval()


def model_on(x: np.ndarray, seed: int = 0) -> AEDMP:
    """An AE-DMP whose forcing weights are the least-squares fit of its latent (the DMP
    pre-training), on demonstrations x (N, T, D)."""
    m = AEDMP(autoencoder(seed, x.shape[-1]), x.shape[0], LatentDMPLayer(x.shape[1], DMP)).double()
    m.init_forcing_weights(torch.as_tensor(x))
    return m.eval()


def state_of(ae) -> dict:
    return {k: v.detach() for k, v in ae.state_dict().items()}


@pytest.fixture(scope="module")
def split(walking_dataset):
    return imputation.heldout_split(walking_dataset, ["35_13"])


# ---------------------------------------------------------------------------- imputation


@pytest.fixture(scope="module")
def imputed(split):
    train, test = split
    aes = {0: autoencoder(0), 1: autoencoder(1)}
    metrics, arrays = imputation.run_imputation(
        train, test, aes, steps=3, pca_components=5, figure_frames=[0, 5]
    )
    return train, test, aes, metrics, arrays


def test_run_imputation_equals_the_iteration_by_hand(imputed):
    train, test, aes, metrics, arrays = imputed
    x = test.sequences.reshape(-1, 50)
    truth = test.radians.reshape(-1, 50)
    for case, names in imputation.CASES.items():
        cols = [test.channels.index(c) for c in names]
        m = metrics["cases"][case]
        assert m["channels"] == list(names) and m["n_test_frames"] == 70
        per_seed, states = [], {}
        for seed, ae in aes.items():
            state = x.copy()
            state[:, cols] = 0.0  # the training mean in normalised space
            for _ in range(3):
                out = ref.decode(state_of(ae), ref.encode(state_of(ae), state, P))
                state[:, cols] = out[:, cols]
            rad = state * test.scale + test.offset
            states[seed] = rad
            per_seed.append(((rad[:, cols] - truth[:, cols]) ** 2).mean(axis=0))
            np.testing.assert_array_equal(np.delete(state, cols, 1), np.delete(x, cols, 1))
            assert m["dae_per_seed"][str(seed)]["observed_unchanged"] is True
        per_seed = np.array(per_seed)
        for j, c in enumerate(names):
            got = m["dae"]["per_joint"][c]
            assert got["mse"] == pytest.approx(per_seed[:, j].mean(), rel=1e-8)
            assert got["seed_spread"] == pytest.approx(per_seed[:, j].std(ddof=1), rel=1e-6)
            assert got["per_seed_mse"] == pytest.approx(per_seed[:, j].tolist(), rel=1e-8)
            # step 0 (the mean initialisation) is the mean imputer, by construction
            mean_mse = (
                (
                    train.radians.reshape(-1, 50).mean(0)[test.channels.index(c)]
                    - truth[:, test.channels.index(c)]
                )
                ** 2
            ).mean()
            assert got["per_step_mse"][0] == pytest.approx(mean_mse, rel=1e-8)
            assert m["baselines"]["mean"]["per_joint"][c]["mse"] == pytest.approx(
                mean_mse, rel=1e-8
            )
        assert m["dae"]["mse_mean_over_joints"] == pytest.approx(per_seed.mean(), rel=1e-8)
        # the figure's frames are the test frames asked for
        np.testing.assert_allclose(arrays[f"{case}_truth_rad"], truth[[0, 5]])
        assert arrays[f"{case}_steps_rad"].shape == (4, 2, 50)
        # and they show the first seed's states
        np.testing.assert_allclose(arrays[f"{case}_steps_rad"][-1], states[0][[0, 5]], atol=1e-12)


def test_run_imputation_rejects_overlap_and_pca_baselines_by_numpy(imputed, walking_dataset):
    train, test, aes, metrics, _ = imputed
    with pytest.raises(ValueError, match="also in the training data"):
        imputation.run_imputation(train, train, aes, steps=1, pca_components=5, figure_frames=[0])
    frames = train.sequences.reshape(-1, 50)
    _, sv, _ = np.linalg.svd(frames - frames.mean(0), full_matrices=False)
    np.testing.assert_allclose(
        metrics["pca_explained_variance_ratio"], (sv**2 / (sv**2).sum())[:5], rtol=1e-8
    )


def _readings_units(walking_dataset, trials):
    """In-sample units (two seeds, trained on every trial) and held-out units (one seed, one
    leave-one-trial-out split per trial) of ``trials``, with the models' training trials."""
    from aedmp.data.preprocess import Normaliser, take_sequences

    full = walking_dataset
    normaliser = Normaliser()
    normaliser.offset_, normaliser.scale_ = full.offset, full.scale
    seeds_in = {0: autoencoder(0), 1: autoencoder(1)}
    units = [
        imputation.reading_unit(
            "in_sample",
            t,
            full,
            take_sequences(full, full.sequences_of(t), t, normaliser, {}),
            seeds_in,
            {s: full.sequence_trials for s in seeds_in},
            steps=2,
            pca_components=5,
        )
        for t in trials
    ]
    for t in trials:
        train, test = imputation.heldout_split(full, [t])
        units.append(
            imputation.reading_unit(
                "held_out",
                t,
                train,
                test,
                {7: autoencoder(7)},
                {7: train.sequence_trials},
                steps=2,
                pca_components=5,
            )
        )
    return units


@pytest.fixture(scope="module")
def readings(walking_dataset):
    trials = ["35_01", "35_05", "35_13"]
    units = _readings_units(walking_dataset, trials)
    return trials, units, imputation.summarise_readings(units)


def test_table2_readings_both_readings_with_n_and_their_numbers(readings, walking_dataset):
    trials, units, rows = readings
    assert [r["reading"] for r in rows] == ["in_sample"] * 10 + ["held_out"] * 10
    assert [(r["case"], r["joint"]) for r in rows[:10]] == [
        ("right_leg", "hip pitch"),
        ("right_leg", "hip yaw"),
        ("right_leg", "hip roll"),
        ("right_leg", "knee pitch"),
        ("right_leg", imputation.ALL_JOINTS),
        ("left_arm", "shoulder pitch"),
        ("left_arm", "shoulder yaw"),
        ("left_arm", "shoulder roll"),
        ("left_arm", "elbow pitch"),
        ("left_arm", imputation.ALL_JOINTS),
    ]
    # n = test trials × seeds: 3 × 2 in sample, 3 folds × 1 seed held out
    assert {(r["reading"], r["n_folds"], r["n_seeds"], r["n"]) for r in rows} == {
        ("in_sample", 3, 2, 6),
        ("held_out", 3, 1, 3),
    }
    full = walking_dataset
    channels = list(full.channels)
    for r in rows:
        mine = [u for u in units if u["reading"] == r["reading"]]
        names = list(imputation.CASES[r["case"]])
        cols = [channels.index(c) for c in (names if not r["channel"] else [r["channel"]])]
        # the unit MSE by hand: each test trial's frames, each seed's autoencoder
        by_hand = []
        for u in mine:
            if r["reading"] == "in_sample":
                index = full.sequences_of(u["test_trial"])
                x, truth = full.sequences[index], full.radians[index]
                offset, scale = full.offset, full.scale
            else:
                train, test = imputation.heldout_split(full, [u["test_trial"]])
                x, truth, offset, scale = test.sequences, test.radians, train.offset, train.scale
            x, truth = x.reshape(-1, 50), truth.reshape(-1, 50)
            missing = [channels.index(c) for c in names]
            for seed in u["seeds"]:
                state = x.copy()
                state[:, missing] = 0.0
                for _ in range(2):
                    weights = state_of(autoencoder(seed))
                    out = ref.decode(weights, ref.encode(weights, state, P))
                    state[:, missing] = out[:, missing]
                pred = state * scale + offset
                by_hand.append(((pred[:, cols] - truth[:, cols]) ** 2).mean(0).mean())
        assert r["dae_mse"] == pytest.approx(np.mean(by_hand), rel=1e-8)
        assert r["dae_sd"] == pytest.approx(np.std(by_hand, ddof=1), rel=1e-8)
    # the paper's values: per joint Table II, the joint set the mean of its four (no SD)
    right_leg = [r for r in rows if r["case"] == "right_leg" and r["reading"] == "held_out"]
    assert [r["paper_mse"] for r in right_leg] == [
        1.5e-3,
        1.1e-3,
        0.33e-3,
        5.0e-3,
        pytest.approx((1.5e-3 + 1.1e-3 + 0.33e-3 + 5.0e-3) / 4),
    ]
    assert right_leg[-1]["paper_sd"] is None and right_leg[0]["paper_sd"] == 2.0e-3
    csv_lines = imputation.readings_to_csv(rows).splitlines()
    assert csv_lines[0].split(",") == imputation.READINGS_COLUMNS and len(csv_lines) == 21
    assert csv_lines[5].split(",")[-1] == ""  # the joint set's paper SD: none


def test_table2_readings_held_out_mean_imputer_is_the_folds_training_mean(
    readings, walking_dataset
):
    trials, units, rows = readings
    channels = list(walking_dataset.channels)
    c = "rfemur.rx"
    per_fold = []
    for t in trials:
        train, test = imputation.heldout_split(walking_dataset, [t])
        truth = test.radians.reshape(-1, 50)[:, channels.index(c)]
        per_fold.append(
            ((train.radians.reshape(-1, 50)[:, channels.index(c)].mean() - truth) ** 2).mean()
        )
    row = next(r for r in rows if r["reading"] == "held_out" and r["channel"] == c)
    assert row["mean_mse"] == pytest.approx(np.mean(per_fold), rel=1e-8)
    assert row["mean_sd"] == pytest.approx(np.std(per_fold, ddof=1), rel=1e-8)


def test_table2_a_swapped_reading_fails(readings, walking_dataset):
    _, units, _ = readings
    # in-sample numbers labelled held out: the recorded training trials contain the test trial
    swapped = [dict(u, reading="held_out") if u["reading"] == "in_sample" else u for u in units]
    with pytest.raises(ValueError, match="held-out unit of 35_01: the model was trained on it"):
        imputation.summarise_readings(swapped)
    swapped = [dict(u, reading="in_sample") if u["reading"] == "held_out" else u for u in units]
    with pytest.raises(
        ValueError, match="in-sample unit of 35_01: the model was not trained on it"
    ):
        imputation.summarise_readings(swapped)
    # and a unit cannot be built under the wrong reading either
    train, test = imputation.heldout_split(walking_dataset, ["35_05"])
    with pytest.raises(ValueError, match="not trained on it"):
        imputation.reading_unit(
            "in_sample",
            "35_05",
            train,
            test,
            {0: autoencoder(0)},
            {0: train.sequence_trials},
            steps=1,
            pca_components=5,
        )
    with pytest.raises(ValueError, match="was trained on it"):
        imputation.reading_unit(
            "held_out",
            "35_05",
            train,
            test,
            {0: autoencoder(0)},
            {0: walking_dataset.sequence_trials},
            steps=1,
            pca_components=5,
        )
    with pytest.raises(ValueError, match="unknown Table II reading 'both'"):
        imputation.check_reading("both", "35_05", [])


# ---------------------------------------------------------------------------- missing section


@pytest.fixture(scope="module")
def missing(split):
    train, test = split
    models = {0: model_on(train.sequences, 0), 3: model_on(train.sequences, 3)}
    m, a = missing_section.run_missing_section(
        train, test, models, DMP, n_obs=10, method="nearest_shifted"
    )
    return train, test, models, m, a


def test_fill_keeps_the_observed_frames_and_the_error_is_over_the_filled_ones(missing):
    train, test, models, m, a = missing
    n = 10
    np.testing.assert_array_equal(a["filled_rad"][:, :n], a["truth_rad"][:, :n])
    np.testing.assert_allclose(a["truth_rad"], test.radians, atol=1e-12)
    np.testing.assert_array_equal(a["filled_rad"][:, n:], a["rollout_rad"][:, n:])
    assert not np.allclose(a["filled_rad"][:, n:], a["truth_rad"][:, n:], atol=1e-3)
    # the seed-0 fill by hand: encode, nearest demo over the observed window, its weights,
    # its goal shifted by the start offset, rolled out from the observed start and velocity
    model = models[0]
    st = {k: v.detach() for k, v in model.autoencoder.state_dict().items()}
    demos = ref.encode(st, train.sequences, P)
    y_obs = ref.encode(st, test.sequences[0, :n], P)
    d = ((demos[:, :n] - y_obs) ** 2).sum(-1).mean(-1)
    k = int(np.argmin(d))
    w = model.forcing_weights.detach()[k].numpy()
    goal = demos[k, -1] + y_obs[0] - demos[k, 0]
    v0 = ref.derivatives(y_obs, 1 / 69)[0][0]
    roll = ref.rollout(w, y_obs[0], goal, v0, 70)
    fill = ref.decode(st, roll) * test.scale + test.offset
    np.testing.assert_allclose(a["filled_rad"][0, n:], fill[n:], atol=1e-5)
    assert m["aedmp_per_seed"]["0"]["nearest_shifted"]["nearest_training_trial"] == [
        train.sequence_trials[k]
    ]
    # error over frames 10..69 only, mean over seeds
    per_seed = []
    for s in ("0", "3"):
        per_seed.append(m["aedmp_per_seed"][s]["nearest_shifted"]["mse"])
    assert m["aedmp"]["mse"] == pytest.approx(np.mean(per_seed))
    assert per_seed[0] == pytest.approx(((fill[n:] - test.radians[0, n:]) ** 2).mean(), rel=1e-4)
    assert m["aedmp"]["seed_spread"] == pytest.approx(np.std(per_seed, ddof=1))
    assert m["n_observed"] == 10 and m["n_filled"] == 60 and m["method"] == "nearest_shifted"
    assert m["aedmp"]["mse"] == m["aedmp_variants"]["nearest_shifted"]["mse"]
    # the seam: the first filled frame against the last observed one, by hand
    seam = [
        np.abs(fill[n] - test.radians[0, n - 1]).mean()
        if s == "0"
        else m["aedmp_per_seed"][s]["nearest_shifted"]["seam_jump_rad_mean"]
        for s in ("0", "3")
    ]
    assert m["aedmp_per_seed"]["0"]["nearest_shifted"]["seam_jump_rad_mean"] == pytest.approx(
        seam[0], rel=1e-4
    )
    assert m["aedmp"]["seam_jump_rad_mean"] == pytest.approx(np.mean(seam), rel=1e-4)
    hold_seam = m["baselines"]["hold_last_pose"]["seam_jump_rad_mean"]
    assert hold_seam == pytest.approx(0.0, abs=1e-12)  # holding the pose does not jump


def test_missing_section_baselines_by_hand(missing):
    train, test, _, m, a = missing
    n = 10
    truth = test.radians[0]
    hold = np.repeat(truth[n - 1 : n], 60, 0)
    assert m["baselines"]["hold_last_pose"]["mse"] == pytest.approx(
        ((hold - truth[n:]) ** 2).mean(), rel=1e-10
    )
    np.testing.assert_allclose(a["baseline_hold_last_pose_rad"][0, n:], hold, atol=1e-12)
    # nearest copy in joint space: nearest demo over the observed window, moved by the start offset
    x = test.sequences[0]
    d = ((train.sequences[:, :n] - x[:n]) ** 2).sum(-1).mean(-1)
    demo = train.sequences[int(np.argmin(d))]
    copy = (demo + x[0] - demo[0]) * test.scale + test.offset
    assert m["baselines"]["nearest_copy"]["mse"] == pytest.approx(
        ((copy[n:] - truth[n:]) ** 2).mean(), rel=1e-10
    )


def test_missing_section_checks_its_inputs(split, missing):
    train, test, models = missing[0], missing[1], missing[2]
    with pytest.raises(ValueError, match="also in the training data"):
        missing_section.run_missing_section(train, train, models, DMP, n_obs=10, method="mean")
    with pytest.raises(ValueError, match="n_obs must be in"):
        missing_section.run_missing_section(train, test, models, DMP, n_obs=3, method="mean")
    with pytest.raises(ValueError, match="not training demonstrations"):
        missing_section.run_missing_section(
            train, test, models, DMP, n_obs=10, method="mean", in_sample=True
        )


def test_in_sample_fill_of_a_training_demonstration_is_its_own_rollout(split):
    train, _ = split
    model = model_on(train.sequences, 0)
    obs = train.sequences[4, :10]
    fill = missing_section.fill_aedmp(model, train.sequences, obs, "nearest_shifted")
    assert fill["nearest"] == 4
    own = model.reconstruct(torch.as_tensor(train.sequences), torch.arange(len(train.sequences)))
    np.testing.assert_allclose(fill["decoded"], own["reconstruction"][4].numpy(), atol=1e-10)
    np.testing.assert_allclose(fill["y0"], own["latent"][4, 0].numpy(), atol=1e-12)


# ---------------------------------------------------------------------------- generation


def test_dominant_frequency_of_a_known_sinusoid():
    dt = 1 / 120
    t = np.arange(240) * dt
    x = np.stack([0.3 * np.sin(2 * np.pi * 1.37 * t + 0.4), 0.1 * np.cos(2 * np.pi * 1.37 * t)], -1)
    f, grid, explained = generation.dominant_frequency(x + 0.2, dt, (0.5, 3.0))
    assert abs(f - 1.37) <= (grid[1] - grid[0])
    assert grid[0] == 0.5 and grid[-1] == 3.0 and grid.size == 2000
    # at the peak the model explains (almost) all the variance
    assert explained.max() == pytest.approx(((x - x.mean(0)) ** 2).sum(), rel=1e-3)
    f1, _, _ = generation.dominant_frequency(x[:, 0] + 5.0, dt, (0.5, 3.0), n_freq=501)
    assert abs(f1 - 1.37) <= 2.5 / 500
    # a second, weaker frequency does not move the peak
    f2, _, _ = generation.dominant_frequency(
        x + 0.05 * np.sin(2 * np.pi * 2.6 * t)[:, None], dt, (0.5, 3.0)
    )
    assert abs(f2 - 1.37) < 0.01
    for band in ((0.0, 1.0), (2.0, 1.0)):
        with pytest.raises(ValueError, match="band"):
            generation.dominant_frequency(x, dt, band)


@pytest.fixture(scope="module")
def walk_jog(mirror):
    from aedmp.data.preprocess import build_dataset

    folder = mirror / "subjects" / "35"
    trials = [
        (t, folder / "35.asf", folder / f"{t}.amc") for t in ("35_01", "35_02", "35_17", "35_18")
    ]
    return build_dataset(
        "walking_jogging", trials, SegmentationSettings(window_frames=160), variance_threshold=1e-10
    )


def test_run_generation_by_hand(walk_jog):
    ds = walk_jog
    model = model_on(ds.sequences, 2)
    dt = generation.sequence_dt_seconds(ds)
    assert dt == pytest.approx(159 / 120 / 69)
    movement = ["walking", "walking", "jogging", "jogging"]
    m, a = generation.run_generation(
        ds, model, 1, movement, threshold=0.05, n_steps=3, dt=dt, band_hz=(0.3, 3.0)
    )
    out = model.reconstruct(torch.as_tensor(ds.sequences), torch.arange(4))
    roll = out["latent_rollout"].numpy()
    act_w = np.abs(roll[:2]).reshape(-1, 5).mean(0)
    act_j = np.abs(roll[2:]).reshape(-1, 5).mean(0)
    np.testing.assert_allclose(m["unit_activity"]["walking"], act_w, rtol=1e-10)
    np.testing.assert_allclose(m["unit_activity"]["jogging"], act_j, rtol=1e-10)
    u = m["generating_unit"]
    jog_only = [k for k in range(5) if act_j[k] > 0.05 and act_w[k] <= 0.05]
    if jog_only:
        assert u == max(jog_only, key=lambda k: act_j[k] - act_w[k])
    else:
        assert u == int(np.argmax(act_j - act_w)) and m["generating_unit_fallback"]
    level = roll[2:, :, u].mean()
    assert m["level_jogging"] == pytest.approx(level) and m["level_walking"] == pytest.approx(
        roll[:2, :, u].mean()
    )
    lat = a["generated_latent"]
    np.testing.assert_allclose(lat[0], roll[1], atol=1e-12)  # α = 0: the model's own rollout
    np.testing.assert_allclose(lat[1][:, u], 0.5 * roll[1, :, u] + 0.5 * level, atol=1e-12)
    np.testing.assert_allclose(lat[2][:, u], level, atol=1e-12)
    np.testing.assert_array_equal(np.delete(lat[2], u, 1), np.delete(roll[1], u, 1))
    # α = 0 decodes to the model's reconstruction of the source sequence
    np.testing.assert_allclose(
        a["generated_rad"][0], ds.to_radians(out["reconstruction"][1].numpy()), atol=1e-10
    )
    # stride periods and postures from the truth
    hips = [ds.channels.index(c) for c in ("rfemur.rx", "lfemur.rx")]
    walk_periods = [
        1 / generation.dominant_frequency(ds.radians[i][:, hips], dt, (0.3, 3.0))[0] for i in (0, 1)
    ]
    assert m["reference"]["walking_stride_period_s"]["mean"] == pytest.approx(np.mean(walk_periods))
    assert 0.8 < np.mean(walk_periods) < 1.6  # a human walking stride
    post = [ds.channels.index(c) for c in generation.POSTURE_CHANNELS]
    p_walk = ds.radians[:2][..., post].mean(axis=(0, 1))
    p_jog = ds.radians[2:][..., post].mean(axis=(0, 1))
    p0 = a["generated_rad"][0][:, post].mean(0)
    frac = (p0 - p_walk) @ (p_jog - p_walk) / ((p_jog - p_walk) @ (p_jog - p_walk))
    assert m["steps"][0]["fraction_walk_to_jog"] == pytest.approx(frac)
    assert [s["alpha"] for s in m["steps"]] == [0.0, 0.5, 1.0]
    # the knees bend more jogging than walking
    assert p_jog[:2].mean() > p_walk[:2].mean()
    with pytest.raises(ValueError, match="not a walking sequence"):
        generation.run_generation(
            ds, model, 2, movement, threshold=0.05, n_steps=3, dt=dt, band_hz=(0.3, 3.0)
        )


# ---------------------------------------------------------------------------- calibration


def test_calibration_ranks_protocols_by_the_papers_dmp_row(mirror):
    folder = mirror / "subjects"
    trials = {
        "walking": ("35_01", folder / "35/35.asf", folder / "35/35_01.amc", None),
        "kicking": ("74_03", folder / "74/74.asf", folder / "74/74_03.amc", None),
    }
    cands = [
        {"segmentation": "window", "window_frames": 210},
        {"segmentation": "resample"},
        {"segmentation": "window", "window_frames": 100000},  # longer than any trial
    ]
    small = DMPSettings()
    res = calibration.calibrate_segmentation(
        trials, cands, small, frames=70, variance_threshold=1e-10
    )
    paper_dmp = {"walking": 5.6e-4, "kicking": 20e-4}  # Table I, typed from the paper
    dists = []
    for cand, r in zip(cands[:2], res["candidates"][:2]):
        logs = []
        for movement, (trial, asf, amc, _) in trials.items():
            frames_rad, channels = load_trial_radians(asf, amc, None)
            seg = segment_trial(
                frames_rad,
                SegmentationSettings(
                    frames=70,
                    segmentation=cand["segmentation"],
                    window_frames=cand.get("window_frames", 70),
                    start_frame=0,
                ),
            )[0]
            keep = [
                j
                for j, c in enumerate(channels)
                if not c.startswith("root.") and seg[:, j].var() >= 1e-10
            ]
            x = seg[:, keep]
            mse = ((ref.dmp_reproduction(x) - x) ** 2).mean()
            e = r["errors"][movement]
            assert e["trial"] == trial and e["mse"] == pytest.approx(mse, rel=1e-3)
            assert e["ratio"] == pytest.approx(mse / paper_dmp[movement], rel=1e-3)
            logs.append(abs(math.log10(mse / paper_dmp[movement])))
        assert r["mean_abs_log10_ratio"] == pytest.approx(np.mean(logs), abs=1e-3)
        dists.append(np.mean(logs))
    too_long = res["candidates"][2]
    assert too_long["mean_abs_log10_ratio"] is None and too_long["errors"]["walking"]["mse"] is None
    assert res["closest"] == cands[int(np.argmin(dists))]
    assert res["candidates"][0]["label"] == "window 210 frames"
    assert res["candidates"][1]["label"] == "resample"
    md = calibration.calibration_markdown(res, {"segmentation": "window"})
    assert "too short" in md and "(closest)" in md and md.count("(closest)") == 1


# ---------------------------------------------------------------------------- goal change


def test_pca_and_export_reject_what_they_cannot_use(walking_dataset):
    from aedmp.experiments import amc_export
    from aedmp.models.pca import PCA

    with pytest.raises(ValueError, match="expects"):
        PCA(2).fit(np.zeros((3, 4, 5)))
    ckpt = {
        "kind": "autoencoder",
        "state_dict": autoencoder(0).state_dict(),
        "init": {"n_inputs": 50, "hidden": [36, 20, 5], "masking_p": P},
    }
    for unit in (5, 6, -1):
        with pytest.raises(ValueError, match="outside the 5 latent units"):
            amc_export.model_trial_motion(ckpt, walking_dataset, "35_01", unit=unit, level=0.5)


def test_top_variance_units_by_hand():
    rng = np.random.default_rng(0)
    latent = rng.normal(size=(50, 5)) * np.array([0.5, 0.1, 2.0, 0.05, 1.0])
    assert goal_change.top_variance_units(latent) == [2, 4]
    assert goal_change.top_variance_units(latent, 3) == [2, 4, 0]
    assert goal_change.top_variance_units(latent[None]) == [2, 4]


def test_goal_change_on_a_real_punch_shifts_the_two_largest_variance_units(mirror):
    from aedmp.data.preprocess import build_dataset

    folder = mirror / "subjects" / "143"
    ds = build_dataset(
        "punching",
        [("143_23", folder / "143.asf", folder / "143_23.amc")],
        SegmentationSettings(window_frames=140),
        variance_threshold=1e-10,
    )
    model = model_on(ds.sequences, 5)
    summary, arrays = goal_change.run_goal_change(
        model, ds.sequences[0], 0, [-0.1, 0.0, 0.1], to_radians=ds.to_radians, dt_joint=1 / 120
    )
    var = ref.encode(state_of(model.autoencoder), ds.sequences[0], P).var(axis=0)
    order = sorted(range(5), key=lambda k: -var[k])
    assert summary["units"] == order[:2]
    assert var[order[1]] > var[order[2]]  # the choice is not a tie
    moved = arrays["goals"] - arrays["demo_latent"][-1]
    np.testing.assert_allclose(moved[:, order[:2]], arrays["offset_grid"], atol=1e-12)
    np.testing.assert_allclose(moved[:, order[2:]], 0.0, atol=1e-12)
    np.testing.assert_allclose(summary["latent_variance"], var, rtol=1e-8)
