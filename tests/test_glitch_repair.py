"""Table I raw and repaired (aedmp.experiments.glitch_repair): rows, channel shares, report."""

from __future__ import annotations

import pytest

from aedmp.experiments.glitch_repair import (
    channel_share,
    glitch_rows,
    modelled_frames,
    movement_summary,
    repaired_channels,
    rows_to_csv,
)

META = {
    "channels": ["lhumerus.rx", "rfoot.rx", "rfoot.rz", "rtoes.rx"],
    "segmentation": {
        "mode": "window",
        "start_frame": 0,
        "window_frames": 210,
        "segments_per_trial": 1,
    },
    "glitches_repaired": [
        {"trial": "74_03", "channel": "rfoot.rx", "first_frame": 199, "last_frame": 211},
        {
            "trial": "74_03",
            "channel": "lhumerus.rx",
            "first_frame": 258,
            "last_frame": 258,
        },  # after the window
        {
            "trial": "74_04",
            "channel": "rtoes.rx",
            "first_frame": 161,
            "last_frame": 164,
        },  # another trial
    ],
}


def test_repaired_channels_are_the_evaluated_trials_glitches_inside_the_modelled_frames():
    assert modelled_frames(META) == (0, 210)
    assert repaired_channels(META, "74_03") == ["rfoot.rx"]
    assert repaired_channels(META, "74_04") == ["rtoes.rx"]
    resampled = {**META, "segmentation": {**META["segmentation"], "mode": "resample"}}
    assert repaired_channels(resampled, "74_03") == ["lhumerus.rx", "rfoot.rx"]


def test_channel_share_is_the_channels_part_of_the_summed_error():
    per_joint = {"a": 3.0, "b": 1.0, "c": 0.0}
    assert channel_share(per_joint, ["a"]) == pytest.approx(0.75)
    assert channel_share(per_joint, []) == 0.0
    with pytest.raises(KeyError, match="'z'"):
        channel_share(per_joint, ["z"])


def _result(scale: float) -> dict:
    models = {
        m: {
            "mse": scale * (i + 1),
            "per_joint_mse": {
                "rfoot.rx": scale * (i + 1) * 4 * 0.5,
                "rtoes.rx": scale * (i + 1) * 4 * 0.5,
            },
        }
        for i, m in enumerate(("aedmp", "noninteg", "dmp", "pca_dmp"))
    }
    return {"eval_trial": "74_03", "models": models}


def test_rows_put_raw_beside_repaired_with_the_paper_value_and_shares():
    results = {("raw", "kicking"): _result(1e-2), ("repaired", "kicking"): _result(1e-3)}
    rows = glitch_rows(results, {"kicking": META}, ["kicking"])
    assert [(r["model"], r["reading"]) for r in rows[:2]] == [
        ("aedmp", "raw"),
        ("aedmp", "repaired"),
    ]
    assert rows[0]["mse_rad2"] == pytest.approx(1e-2) and rows[1]["mse_rad2"] == pytest.approx(1e-3)
    assert rows[0]["paper_mse_rad2"] == pytest.approx(2.3e-4)  # Table I, kicking AE-DMP
    assert rows[0]["repaired_channels"] == ["rfoot.rx"]
    assert rows[0]["repaired_share"] == pytest.approx(0.5)
    summary = movement_summary(rows, "kicking")
    assert summary["models"]["aedmp"]["repaired_over_raw"] == pytest.approx(0.1)
    csv_text = rows_to_csv(rows)
    assert csv_text.splitlines()[1] == "kicking,aedmp,raw,0.01,0.00023,rfoot.rx,0.500"


def test_report_line_per_movement():
    from aedmp.report import section

    results = {("raw", "kicking"): _result(1e-2), ("repaired", "kicking"): _result(1e-3)}
    rows = glitch_rows(results, {"kicking": META}, ["kicking"])
    text = "\n".join(
        section(
            "glitch_repair",
            {"protocol": "one_sequence", "movements": [movement_summary(rows, "kicking")]},
        )
    )
    assert (
        "- **kicking** (repaired channels `rfoot.rx`): AE-DMP 1.00e-02 (50%) → 1.00e-03 (50%; paper 2.30e-04)"
        in text
    )
