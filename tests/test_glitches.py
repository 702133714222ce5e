"""The glitch detector and repair (aedmp.data.glitches) on synthetic arrays."""

from __future__ import annotations

import numpy as np
import pytest

from aedmp.data.glitches import (
    Glitch,
    GlitchSettings,
    angular_speeds,
    find_glitches,
    glitch_summary,
    repair_glitches,
    speed_percentiles,
)
from aedmp.data.preprocess import SegmentationSettings, dataset_from_trials, detect_trial_glitches

RATE = 120.0


def smooth_trial(n_frames: int = 240) -> np.ndarray:
    """(T, 2) degrees: a 1 Hz swing of ±40° (peak 251 °/s) and a fast 4 Hz one of ±60°
    (peak 1508 °/s, as fast as a real kick) - both well under the threshold."""
    t = np.arange(n_frames) / RATE
    return np.stack([40 * np.sin(2 * np.pi * t), 60 * np.sin(2 * np.pi * 4 * t)], axis=1)


def test_a_planted_jump_is_found_with_its_frames_and_size():
    frames = smooth_trial()
    frames[100:110, 0] += 120.0  # the foot "flips" for frames 100..109, then comes back
    found = find_glitches(frames, ["a", "b"], RATE, 6000.0, 30, trial="t")
    assert len(found) == 1
    g = found[0]
    assert (g.trial, g.channel, g.first_frame, g.last_frame) == ("t", "a", 100, 109)
    assert g.size_deg == pytest.approx(120.0, abs=1.0)
    # the jump's speed: 120° plus the swing's own change in one frame, times 120 Hz
    assert g.speed_deg_s == pytest.approx(120 * RATE, rel=0.02)


def test_a_smooth_fast_movement_under_the_threshold_is_not_a_glitch():
    frames = smooth_trial()
    assert angular_speeds(frames, RATE).max() > 1400  # fast, but physically possible
    assert find_glitches(frames, ["a", "b"], RATE, 6000.0, 30) == []
    # ... while a threshold below its speed flags it: the test above can fail
    assert find_glitches(frames, ["a", "b"], RATE, 1000.0, 30) != []


def test_jumps_further_apart_than_max_frames_are_two_glitches():
    frames = np.zeros((200, 1))
    frames[50] = 90.0  # a one-frame spike
    frames[150:] = 80.0  # a step that never comes back
    found = find_glitches(frames, ["a"], RATE, 6000.0, 30)
    assert [(g.first_frame, g.last_frame) for g in found] == [(50, 50), (150, 150)]
    assert found[0].size_deg == pytest.approx(90.0)


def test_interpolation_replaces_the_glitch_by_the_line_between_its_anchors():
    frames = smooth_trial()
    clean = frames.copy()
    frames[100:110, 0] += 120.0
    found = find_glitches(frames, ["a", "b"], RATE, 6000.0, 30)
    repaired = repair_glitches(frames, ["a", "b"], found, "interpolate", period=360.0)
    line = np.interp(np.arange(100, 110), [99, 110], clean[[99, 110], 0])
    np.testing.assert_allclose(repaired[100:110, 0], line)
    np.testing.assert_array_equal(repaired[:100], clean[:100])
    np.testing.assert_array_equal(repaired[110:], clean[110:])
    np.testing.assert_array_equal(repaired[:, 1], clean[:, 1])  # the other channel untouched
    assert np.abs(repaired - clean).max() < 2.0  # the swing is nearly linear over 11 frames
    np.testing.assert_array_equal(repair_glitches(frames, ["a", "b"], found, "none"), frames)


def test_repair_undoes_the_turn_unwrap_chose_across_a_glitch():
    """74_05's right foot: up 180° at the glitch, back by +160° (unwrap's pick) instead of
    -200°, so the rest of the trial sits one turn (360°) too high."""
    frames = np.full((60, 1), 10.0)
    frames[20:30] = 190.0
    frames[30:] = 350.0  # = -10°, one turn up
    found = find_glitches(frames, ["a"], RATE, 6000.0, 30)
    assert [(g.first_frame, g.last_frame) for g in found] == [(20, 29)]
    # the line from 10° (frame 19) to -10° (frame 30) is at -8.2° on frame 29
    assert found[0].size_deg == pytest.approx(190.0 - (10.0 - 20.0 * 10 / 11))
    repaired = repair_glitches(frames, ["a"], found, period=360.0)
    np.testing.assert_allclose(repaired[30:, 0], -10.0)
    np.testing.assert_allclose(repaired[19:31, 0], np.linspace(10.0, -10.0, 12))


def test_bad_input_is_refused_in_one_line():
    with pytest.raises(ValueError, match="glitch repair must be one of"):
        GlitchSettings(repair="spline")
    with pytest.raises(ValueError, match="frames must be"):
        angular_speeds(np.zeros(5), RATE)
    with pytest.raises(KeyError, match="'c'"):
        repair_glitches(np.zeros((5, 1)), ["a"], [Glitch("t", "c", 1, 2, 1.0, 1.0)])


def test_summary_records_the_percentiles_beside_the_threshold():
    speeds = [np.arange(1001.0)]  # 0..1000 °/s
    pct = speed_percentiles(speeds)
    assert pct["p50"] == pytest.approx(500.0) and pct["p99.9"] == pytest.approx(999.0)
    g = Glitch("74_03", "rfoot.rx", 5, 9, 140.0, 13000.0)
    summary = glitch_summary([g], ["35_01", "74_03"], pct, GlitchSettings(threshold_deg_s=4995.0))
    assert summary["n_glitches"] == 1 and summary["per_trial"] == {"74_03": 1}
    assert summary["threshold_over_p99_9"] == pytest.approx(5.0)


def test_preprocessing_repairs_only_when_asked():
    """The dataset of a trial with a glitch: untouched by default (the paper's data),
    bridged with glitch_repair = interpolate, and the repair listed in its metadata."""
    channels = ["root.tx", "a", "b"]
    deg = np.concatenate([np.zeros((240, 1)), smooth_trial()], axis=1)
    deg[100:110, 1] += 120.0
    trial = [("1_01", np.radians(deg), channels, "synthetic")]
    settings = SegmentationSettings(frames=240, window_frames=240)
    raw = dataset_from_trials("d", trial, settings, 0.0)
    assert raw.meta["glitches_repaired"] == []
    np.testing.assert_allclose(np.degrees(raw.radians[0, :, 0]), deg[:, 1])
    fixed = dataset_from_trials(
        "d", trial, settings, 0.0, glitches=GlitchSettings(repair="interpolate")
    )
    assert [(g["channel"], g["first_frame"]) for g in fixed.meta["glitches_repaired"]] == [
        ("a", 100)
    ]
    assert np.abs(np.degrees(fixed.radians[0, :, 0]) - smooth_trial()[:, 0]).max() < 2.0
    # the root's translation is never searched (it is not an angle)
    assert (
        detect_trial_glitches(np.radians(deg), channels, GlitchSettings(), "1_01")[0].channel == "a"
    )


def test_report_section_counts_the_glitches_and_states_the_threshold():
    from aedmp.report import section

    pct = speed_percentiles([np.arange(1001.0)])
    glitch = Glitch("74_03", "rfoot.rx", 199, 211, 144.2, 13317.0)
    summary = glitch_summary([glitch], ["35_01", "74_03"], pct, GlitchSettings())
    text = "\n".join(section("glitches", summary))
    assert "**6000 °/s**" in text and "99.9th 999" in text
    assert "**1 glitches** in 1 of 2 trials: 74_03 (1)" in text
    assert "| 74_03 | `rfoot.rx` | 199–211 | 144 | 13317 |" in text
    assert "as CMU has it" in text
    clean = glitch_summary([], ["35_01"], pct, GlitchSettings(repair="interpolate"))
    assert "No glitch in the 1 trials searched" in "\n".join(section("glitches", clean))


def test_the_real_kicking_trial_has_the_foot_glitch_and_a_walk_has_none(mirror):
    """CMU's 74_03: the right foot's rx leaves its path for frames 199-211 (by 144°, at
    13 317 °/s); 35_01 (walking, the same threshold) has no glitch."""
    from aedmp.data.preprocess import load_trial_radians

    def glitches_of(trial):
        subject = trial.split("_")[0]
        frames, channels = load_trial_radians(
            mirror / "subjects" / subject / f"{subject}.asf",
            mirror / "subjects" / subject / f"{trial}.amc",
        )
        return detect_trial_glitches(frames, channels, GlitchSettings(), trial)

    foot = [g for g in glitches_of("74_03") if g.channel == "rfoot.rx"]
    assert [(g.first_frame, g.last_frame) for g in foot] == [(199, 211)]
    assert foot[0].size_deg == pytest.approx(144.2, abs=0.5)
    assert foot[0].speed_deg_s == pytest.approx(13317, abs=5)
    assert glitches_of("35_01") == []


def test_datasets_without_a_glitch_are_named_the_same_raw_and_repaired():
    """Counts per dataset from its trials; the report names the clean datasets (Table II's
    walking among them) as the same under both readings, and no dataset with a glitch."""
    from aedmp.report import section

    pct = speed_percentiles([np.arange(1001.0)])
    glitches = [Glitch("74_03", "rfoot.rx", 199, 211, 144.2, 13317.0)] * 2
    datasets = {"walking": ["35_01", "35_02"], "kicking": ["74_03", "74_04"]}
    summary = glitch_summary(
        glitches, ["35_01", "35_02", "74_03", "74_04"], pct, GlitchSettings(), datasets
    )
    assert summary["per_dataset"] == {"walking": 0, "kicking": 2}
    text = "\n".join(section("glitches", summary))
    assert "Glitches per dataset: kicking 2, walking 0." in text
    assert "A dataset without a glitch (walking) has the same data raw and repaired" in text
    assert "of those with glitches (kicking), the glitch-repair study" in text
