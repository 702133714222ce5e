"""Preprocessing (paper III-A) on real CMU files and small synthetic arrays."""

from __future__ import annotations

import numpy as np
import pytest

from aedmp.data.preprocess import (
    Normaliser,
    SegmentationSettings,
    build_dataset,
    load_dataset,
    load_trial_radians,
    resample_sequence,
    save_dataset,
    segment_trial,
    select_channels,
    unwrap_angles,
)


def trial(mirror, trial_id):
    subject = trial_id.split("_")[0]
    return (
        trial_id,
        mirror / "subjects" / subject / f"{subject}.asf",
        mirror / "subjects" / subject / f"{trial_id}.amc",
    )


@pytest.mark.parametrize("trial_id", ["74_03", "143_23"])
def test_unwrapped_real_trials_have_no_2pi_jumps(mirror, trial_id):
    _, asf, amc = trial(mirror, trial_id)
    frames, channels = load_trial_radians(asf, amc)
    angles = [i for i, c in enumerate(channels) if c not in ("root.tx", "root.ty", "root.tz")]
    jumps = np.abs(np.diff(frames[:, angles], axis=0))
    assert jumps.max() < np.pi


def test_unwrap_removes_a_wrap_inserted_into_a_real_trial(mirror):
    _, asf, amc = trial(mirror, "74_03")
    frames, channels = load_trial_radians(asf, amc)
    col = channels.index("rfemur.ry")
    wrapped = frames.copy()
    wrapped[200:, col] -= 2 * np.pi  # what a ±180° convention does to an angle crossing the seam
    out = unwrap_angles(wrapped, channels)
    assert np.abs(np.diff(out[:, col])).max() < 0.5
    assert np.allclose(out[:, col] - out[0, col], frames[:, col] - frames[0, col])


def test_unwrap_leaves_translations_alone():
    x = np.zeros((3, 2))
    x[:, 0] = [0.0, 7.0, 0.0]  # a translation may jump
    x[:, 1] = [3.1, -3.1, 3.1]  # an angle wrapping around ±π
    out = unwrap_angles(x, ["root.tx", "lfemur.rx"])
    assert np.array_equal(out[:, 0], x[:, 0])
    assert np.allclose(out[:, 1], [3.1, 2 * np.pi - 3.1, 3.1])


def test_resampling_keeps_the_end_points_and_is_linear():
    seq = np.stack([np.linspace(0, 1, 211), np.linspace(5, -5, 211) ** 2], axis=1)
    out = resample_sequence(seq, 70)
    assert out.shape == (70, 2)
    assert np.array_equal(out[0], seq[0]) and np.array_equal(out[-1], seq[-1])
    assert np.allclose(out[:, 0], np.linspace(0, 1, 70))


def test_window_segmentation_and_too_short_trial():
    frames = np.arange(500, dtype=float)[:, None] * np.ones((1, 3))
    s = SegmentationSettings(
        frames=70, segmentation="window", window_frames=210, start_frame=10, segments_per_trial=3
    )
    segs = segment_trial(frames, s, "x")
    assert len(segs) == 2  # 10-220, 220-430; a third would end at 640 > 500
    assert segs[0][0, 0] == 10 and segs[0][-1, 0] == 219 and segs[1][0, 0] == 220
    whole = segment_trial(frames, SegmentationSettings(segmentation="resample"), "x")[0]
    assert whole[0, 0] == 0 and whole[-1, 0] == 499
    with pytest.raises(ValueError, match="trial short"):
        segment_trial(frames[:100], s, "short")


def test_normaliser_zero_mean_within_unit_range_and_round_trip():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 70, 5)) * [1, 10, 0.1, 3, 2] + [0, 5, -2, 1, 100]
    norm = Normaliser().fit(x)
    z = norm.transform(x)
    assert np.allclose(z.reshape(-1, 5).mean(axis=0), 0, atol=1e-12)
    assert np.isclose(np.abs(z).max(axis=(0, 1)), 1).all()
    assert np.allclose(norm.inverse_transform(z), x)


def test_low_variance_channels_are_the_clavicle_and_finger_ones(mirror):
    _, asf, amc = trial(mirror, "35_01")
    frames, channels = load_trial_radians(asf, amc)
    kept, dropped = select_channels(frames[None], channels, 1e-10)
    assert sorted(dropped) == sorted(
        [
            "rclavicle.ry",
            "rclavicle.rz",
            "lclavicle.ry",
            "lclavicle.rz",
            "rfingers.rx",
            "lfingers.rx",
        ]
    )
    assert len(kept) == 50 and not any(c.startswith("root.") for c in kept)


def test_build_save_load_dataset_round_trip(mirror, tmp_path):
    triples = [trial(mirror, t) for t in ("74_03", "74_04")]
    ds = build_dataset(
        "kick",
        triples,
        SegmentationSettings(window_frames=140),
        1e-10,
        skipped=[{"trial": "74_99", "reason": "test"}],
    )
    assert ds.sequences.shape == (2, 70, 50) and ds.full_radians.shape == (2, 70, 62)
    assert np.allclose(ds.to_radians(ds.sequences), ds.radians)
    assert list(ds.sequences_of("74_04")) == [1]
    save_dataset(ds, tmp_path / "kick.npz", tmp_path / "kick.json")
    back = load_dataset(tmp_path / "kick.npz")
    assert np.array_equal(back.sequences, ds.sequences) and back.channels == ds.channels
    assert (
        back.meta["trials_skipped"][0]["trial"] == "74_99"
        and back.meta["frames_before"]["74_03"] == 396
    )
    with pytest.raises(ValueError, match="no trial available"):
        build_dataset("empty", [], SegmentationSettings(window_frames=140), 1e-10)
