"""Table I raw and repaired (aedmp.experiments.glitch_repair): rows, channel shares, report."""

from __future__ import annotations

import numpy as np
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


# ------------------------------------------------------------------ held out (fold) tables

KICKING = ("74_03", "74_04", "74_05", "74_06")


@pytest.fixture(scope="module")
def kicking_heldout(mirror):
    """Real kicking (74_03-06, the config's segmentation), raw and with its glitches
    repaired: every leave-one-trial-out fold's held-out errors of the two joint-space
    baselines of heldout.csv that need no training (the per-trial DMP fit and the
    training-weight DMP), as heldout_representation records them (per_seed,
    per_joint_mse)."""
    from aedmp.data.glitches import GlitchSettings
    from aedmp.data.preprocess import SegmentationSettings, build_dataset, select_trials
    from aedmp.dmp import DMPSettings
    from aedmp.experiments import generalisation as gen
    from aedmp.experiments.table1 import fit_rollout_dmp
    from aedmp.models.dmp_layer import LatentDMPLayer

    folder = mirror / "subjects" / "74"
    triples = [(t, folder / "74.asf", folder / f"{t}.amc") for t in KICKING]
    dmp = DMPSettings()
    out, meta = {}, {}
    for reading, repair in (("raw", "none"), ("repaired", "interpolate")):
        full = build_dataset(
            "kicking",
            triples,
            SegmentationSettings(window_frames=210),
            1e-10,
            glitches=GlitchSettings(repair=repair),
        )
        meta[reading] = full.meta
        layer = LatentDMPLayer(full.sequences.shape[1], dmp)
        per_fold = {}
        for h in KICKING:
            fold = select_trials(full, [t for t in KICKING if t != h], f"kicking__loo{h}")
            test = gen.fold_test_set(full, fold, h)
            baselines = gen.training_dmp_baselines(fold.sequences, test.sequences, layer)
            per_fold[h] = {
                "dmp": gen._heldout_errors(test, [fit_rollout_dmp(test.sequences, dmp)]),
                "dmp_mean_weights": gen._heldout_errors(test, [baselines["dmp_mean_weights"]]),
            }
        out[("raw" if repair == "none" else "repaired", "kicking")] = {
            "per_fold": gen._with_mean_mse(per_fold)
        }
    return out, meta


def test_heldout_rows_on_real_kicking_put_each_reading_and_fold_channels_right(kicking_heldout):
    from aedmp.experiments.glitch_repair import heldout_rows, heldout_rows_to_csv, pooled_share

    results, meta = kicking_heldout
    rows = heldout_rows(results, {"kicking": meta["repaired"]}, ["kicking"])
    by = {(r["model"], r["reading"]): r for r in rows}
    assert [(r["model"], r["reading"]) for r in rows[:2]] == [("dmp", "raw"), ("dmp", "repaired")]
    # each fold's repaired channels are its held-out trial's glitches in the 210 frames
    assert by[("dmp", "raw")]["repaired_channels"] == {
        "74_03": ["rfoot.rx"],
        "74_04": ["rfoot.rx", "rtoes.rx"],
        "74_05": ["rfoot.rx", "rfoot.rz", "rtoes.rx"],
        "74_06": ["rfoot.rx", "rfoot.rz", "rtoes.rx"],
    }
    assert meta["raw"]["glitches_repaired"] == []
    for model in ("dmp", "dmp_mean_weights"):
        raw, rep = by[(model, "raw")], by[(model, "repaired")]
        assert (raw["n_folds"], raw["n_seeds"]) == (4, 1)
        # the glitches inflate the raw error, and it sits on the repaired channels
        assert raw["mse_rad2"] > rep["mse_rad2"]
        assert raw["repaired_share"] > 0.3 > rep["repaired_share"]
        for row, key in ((raw, "raw"), (rep, "repaired")):
            per_fold = results[(key, "kicking")]["per_fold"]
            assert row["mse_rad2"] == pytest.approx(
                np.mean([f[model]["mse"] for f in per_fold.values()])
            )
            # the share of the mean error: summed over folds, each on its own channels ...
            num = sum(
                sum(per_fold[f][model]["per_joint_mse"][c] for c in channels)
                for f, channels in row["repaired_channels"].items()
            )
            den = sum(sum(per_fold[f][model]["per_joint_mse"].values()) for f in per_fold)
            assert row["repaired_share"] == pytest.approx(num / den)
        # ... not on the evaluation trial's channels for every fold
        entries = [
            results[("raw", "kicking")]["per_fold"][f][model]["per_joint_mse"] for f in KICKING
        ]
        wrong = pooled_share(entries, [["rfoot.rx"]] * 4)
        assert abs(raw["repaired_share"] - wrong) > 0.01
        # the mean of the per-joint errors is the fold's error
        for e in results[("raw", "kicking")]["per_fold"].values():
            assert np.mean(list(e[model]["per_joint_mse"].values())) == pytest.approx(
                e[model]["mse"]
            )
    lines = heldout_rows_to_csv(rows).splitlines()
    assert lines[0] == (
        "movement,model,reading,n_folds,n_seeds,mse_rad2,sd_over_folds_rad2,repaired_share"
    )
    assert lines[1].startswith("kicking,dmp,raw,4,1,")


def test_heldout_rows_refuse_readings_with_other_folds(kicking_heldout):
    from aedmp.experiments.glitch_repair import heldout_rows

    results, meta = kicking_heldout
    fewer = dict(results)
    fewer[("repaired", "kicking")] = {
        "per_fold": {
            f: v for f, v in results[("repaired", "kicking")]["per_fold"].items() if f != "74_06"
        }
    }
    with pytest.raises(ValueError, match="kicking repaired: folds"):
        heldout_rows(fewer, {"kicking": meta["repaired"]}, ["kicking"])


def _fold_result(errors: dict) -> dict:
    """model -> fold -> per-seed errors, as heldout_representation's per_fold (one channel
    `rfoot.rx` carrying half of each error)."""
    per_fold: dict = {}
    for model, folds in errors.items():
        for fold, seeds in folds.items():
            m = float(np.mean(seeds))
            per_fold.setdefault(fold, {})[model] = {
                "mse": m,
                "per_seed": list(seeds),
                "per_joint_mse": {"rfoot.rx": m, "lhumerus.rx": m},
            }
    return {"per_fold": per_fold}


def test_heldout_summary_verdicts_compare_the_right_reading():
    """Repaired lower than raw in every fold, and AE-DMP below the DMP only when raw: the
    summary's verdicts and the report's sentence say so (a swap of readings fails)."""
    from aedmp.experiments.glitch_repair import heldout_rows, heldout_summary
    from aedmp.experiments.verdict_statistics import VerdictSettings
    from aedmp.report import section

    folds = [f"74_0{k}" for k in range(3, 9)]  # six folds: a sign test can decide
    raw = {
        "aedmp": {f: [1.0, 1.2] for f in folds},
        "dmp": {f: [2.0, 2.0] for f in folds},
    }
    repaired = {
        "aedmp": {f: [0.5, 0.6] for f in folds},
        "dmp": {f: [0.2, 0.2] for f in folds},
    }
    results = {
        ("raw", "kicking"): _fold_result(raw),
        ("repaired", "kicking"): _fold_result(repaired),
    }
    meta = {
        **META,
        "glitches_repaired": [
            {"trial": "74_03", "channel": "rfoot.rx", "first_frame": 1, "last_frame": 2}
        ],
    }
    rows = heldout_rows(results, {"kicking": meta}, ["kicking"])
    s = heldout_summary(rows, "kicking", VerdictSettings(bootstrap_samples=200))
    a, d = s["models"]["aedmp"], s["models"]["dmp"]
    assert (s["n_folds"], s["n_seeds"]) == (6, 2)
    assert a["raw"] == pytest.approx(1.1) and a["repaired"] == pytest.approx(0.55)
    # only fold 74_03 has a repaired channel (half of its error): 1/12 of the mean error
    assert a["raw_share"] == pytest.approx(1 / 12)
    assert a["repaired_vs_raw"]["verdict"] == "holds" and a["repaired_vs_raw"]["folds_lower"] == 6
    assert d["aedmp_vs"]["raw"]["verdict"] == "holds"
    assert d["aedmp_vs"]["repaired"]["verdict"] == "fails"
    text = "\n".join(
        section(
            "glitch_repair",
            {
                "protocol": "one_sequence",
                "movements": [],
                "heldout": [s],
                "tables": {"table2": {"walking": 0}, "heldout": {"walking": 0, "kicking": 11}},
            },
        )
    )
    assert (
        "Glitches in the data each table reads: Table II: walking (0, the same raw and "
        "repaired); the held-out tables: walking (0, the same raw and repaired), kicking (11, "
        "raw and repaired, here).\n\n### Held-out tables with the glitches repaired: kicking"
        in text
    )
    assert "### Held-out tables with the glitches repaired: kicking" in text
    assert "(6 folds × 2 seeds)" in text
    assert (
        "Held out, kicking: the repair takes AE-DMP's error from 1.10e+00 (8% on the repaired "
        "channels) to 5.50e-01 (8%), repaired lower than raw **holds** (lower in 6/6 folds"
    ) in text
    assert "change for per-trial DMP fit (no generalisation) (holds raw, fails repaired)" in text
    # six folds can decide (p = 0.031 < 0.05): no note that they cannot
    assert "smallest two-sided sign-test p" not in text
