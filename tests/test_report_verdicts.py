"""The report's verdicts and sections: ratios at their boundaries, orderings against the
seed spread, and every section's rows recomputed here from the metrics they are built from."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest

from aedmp import report
from aedmp.experiments.imputation import ALL_JOINTS, CASES
from aedmp.report import context, provenance, verdicts

# ---------------------------------------------------------------------------- verdict


@pytest.mark.parametrize(
    ("ours", "theirs", "expected"),
    [
        (0.5, 1.0, "reproduced"),  # r = 1/2 exactly: inside
        (2.0, 1.0, "reproduced"),  # r = 2 exactly: inside
        (1.0, 1.0, "reproduced"),
        (1e-4, 2e-4, "reproduced"),  # 1/2 in floating point on the paper's scale
        (4e-4, 2e-4, "reproduced"),
        (0.4999, 1.0, "better"),
        (2.0001, 1.0, "worse"),
        (1e-5, 5.6e-4, "better"),
        (5.6e-3, 5.6e-4, "worse"),  # a 10x unit slip
        (None, 1.0, "not run"),
        (1.0, None, "not run"),
        (math.nan, 1.0, "not run"),
    ],
)
def test_verdict_by_the_ratio_and_its_boundaries(ours, theirs, expected):
    assert verdicts.verdict(ours, theirs) == expected


def test_verdict_factor_is_two():
    assert verdicts.VERDICT_FACTOR == 2.0


def test_ordering_verdict_against_the_seed_spread():
    a = {"mse": 1.0, "seed_spread": 0.3}
    b = {"mse": 2.0, "seed_spread": 0.4}
    assert verdicts.ordering_verdict(a, b) == "holds"  # gap 1 > hypot(0.3, 0.4) = 0.5
    assert verdicts.ordering_verdict(b, a) == "fails"
    # gap equal to the combined spread is within it; just above it is not
    assert verdicts.ordering_verdict(
        {"mse": 1.0, "seed_spread": 0.3}, {"mse": 1.5, "seed_spread": 0.4}
    ) == ("within seed spread")
    assert verdicts.ordering_verdict(
        {"mse": 1.0, "seed_spread": 0.3}, {"mse": 1.51, "seed_spread": 0.4}
    ) == ("holds")
    assert verdicts.ordering_verdict({"mse": 1.0}, {"mse": 1.51, "seed_spread": 0.4}) == "holds"
    assert verdicts.ordering_verdict({"mse": 1.0}, {"mse": 1.39, "seed_spread": 0.4}) == (
        "within seed spread"
    )
    # no spread (one seed): any gap decides, a tie is within the (zero) spread
    assert (
        verdicts.ordering_verdict({"mse": 1.0, "seed_spread": None}, {"mse": 1.0 + 1e-12})
        == "holds"
    )
    assert verdicts.ordering_verdict({"mse": 1.0}, {"mse": 1.0}) == "within seed spread"
    assert verdicts.ordering_verdict({"mse": 1.0 + 1e-12}, {"mse": 1.0}) == "fails"
    assert verdicts.ordering_verdict(None, b) == "not run"
    assert verdicts.ordering_verdict(a, None) == "not run"
    assert verdicts.ordering_verdict(a, {}) == "not run"


def test_fmt_and_ours():
    assert context.fmt(None) == "–" and context.fmt(math.nan) == "–"
    assert context.fmt(3.3e-4) == "3.30e-04"
    assert context.ours_cell(None) == "–"
    assert context.ours_cell({"mse": 1e-3, "sd": 2e-3}) == "1.00e-03 ± 2.00e-03"
    assert (
        context.ours_cell({"mse": 1e-3, "sd": 2e-3, "seed_spread": 1e-4, "seeds": [0, 1]})
        == "1.00e-03 ± 2.00e-03 (seeds [0, 1]: ±1.00e-04)"
    )


# ---------------------------------------------------------------------------- Table I


def t1_metrics():
    return {
        ("walking", "aedmp"): {"mse": 3.0e-4, "sd": 1e-3, "seed_spread": 0.0},
        ("walking", "noninteg"): {"mse": 6.0e-4, "sd": 2e-3, "seed_spread": 0.0},
        ("walking", "dmp"): {"mse": 2.0e-4, "sd": 1e-3},
        ("walking", "pca_dmp"): {"mse": 5.0e-3, "sd": 4e-3},
        ("kicking", "aedmp"): {"mse": 1.0e-3, "sd": 1e-3, "seed_spread": 2e-4, "seeds": [0, 1]},
        ("kicking", "noninteg"): {"mse": 1.1e-3, "sd": 1e-3, "seed_spread": 2e-4, "seeds": [0, 1]},
        ("kicking", "dmp"): {"mse": 2.0e-3, "sd": 2e-2},
        ("kicking", "pca_dmp"): {"mse": 4.5e-3, "sd": 3e-2},
    }


def test_table1_section_rows_and_verdicts_recomputed():
    avail = {"taichi": {"trials_skipped": ["12_04"]}}
    lines = report.section("table1", t1_metrics(), avail, ["walking", "kicking", "taichi"])
    assert lines[0] == "## Table I: model error per movement (MSE ± SD, rad²)"
    rows = [ln for ln in lines if ln.startswith("| walking |")]
    assert rows == [
        # 3.0e-4 / 3.3e-4 = 0.91; 6.0e-4 / 5.1e-4 = 1.18; 2e-4 / 5.6e-4 = 0.36; 5e-3 / 1.1e-3 = 4.5
        "| walking | AE-DMP | 3.30e-04 ± 1.20e-03 | 3.00e-04 ± 1.00e-03 | reproduced |",
        "| walking | non-integrated | 5.10e-04 ± 2.40e-03 | 6.00e-04 ± 2.00e-03 | reproduced |",
        "| walking | DMP | 5.60e-04 ± 2.50e-03 | 2.00e-04 ± 1.00e-03 | better |",
        "| walking | PCA-DMP | 1.10e-03 ± 4.00e-03 | 5.00e-03 ± 4.00e-03 | worse |",
    ]
    assert (
        "| kicking | AE-DMP | 2.30e-04 ± 1.70e-03 | 1.00e-03 ± 1.00e-03 (seeds [0, 1]: ±2.00e-04) "
        "| worse |" in lines
    )
    assert (
        "| tai chi | DMP | 2.60e-03 ± 1.30e-02 | – | not run (trials missing from the data "
        "source: 12_04) |" in lines
    )
    orderings = {ln for ln in lines if ln.startswith("| AE-DMP better than")}
    assert orderings == {
        "| AE-DMP better than non-integrated | walking | holds |",
        "| AE-DMP better than non-integrated | kicking | within seed spread |",
        "| AE-DMP better than non-integrated | tai chi | not run |",
        "| AE-DMP better than DMP | walking | fails |",
        "| AE-DMP better than DMP | kicking | holds |",
        "| AE-DMP better than DMP | tai chi | not run |",
        "| AE-DMP better than PCA-DMP | walking | holds |",
        "| AE-DMP better than PCA-DMP | kicking | holds |",
        "| AE-DMP better than PCA-DMP | tai chi | not run |",
    }
    gains = [ln for ln in lines if ln.startswith("Improvement of AE-DMP")]
    assert len(gains) == 1 and gains[0].endswith(": walking 2.00, kicking 1.10")
    # a movement with no trials at all names the unknown reason
    lines = report.section("table1", {}, {"walking": {}}, ["walking"])
    assert (
        "| walking | AE-DMP | 3.30e-04 ± 1.20e-03 | – | not run (trials missing from the data source: ?) |"
        in lines
    )
    assert not any(ln.startswith("Improvement") for ln in lines)


def test_claim_row_and_iiib_section():
    assert report.section("claim_row", "x", (2e-4, 1e-3), {"mse": 5e-4, "sd": 1e-3}, "note") == [
        "| x | 2.00e-04 ± 1.00e-03 | 5.00e-04 ± 1.00e-03 | worse — note |"
    ]
    assert report.section("claim_row", "x", (2e-4, 1e-3), None) == [
        "| x | 2.00e-04 ± 1.00e-03 | – | not run |"
    ]
    lines = report.section(
        "iiib", {"mse": 4e-4, "sd": 1e-3, "seed_spread": 0.0, "seeds": [0], "eval_trial": "35_01"}
    )
    assert lines[0] == "## Section III-B: AE-DMP on walking"
    # 4e-4 / 3.8e-4 (the paper's III-B number)
    assert (
        "| joint-space MSE of AE-DMP on walking | 3.80e-04 ± 1.20e-03 | 4.00e-04 ± 1.00e-03 | "
        "reproduced — eval trial 35_01 |" in lines
    )
    lines = report.section("iiib", {"mse": None, "eval_trial": "35_01"})
    assert lines[4].endswith("| – | not run — eval trial 35_01 |")


def test_data_section():
    lines = report.section(
        "data",
        {
            "datasets": {
                "walking": {"trials_used": ["35_01", "35_02"], "trials_skipped": []},
                "taichi": {"trials_used": [], "trials_skipped": ["12_04"]},
            }
        },
    )
    assert lines[0] == "## Data used"
    assert lines[4:] == ["| walking | 35_01 35_02 | – |", "| taichi | – | 12_04 |", ""]


def test_data_section_lists_the_hash_seen_for_trials_of_unknown_hash():
    ok = {"status": "ok", "validated_by": "canonical_sha256, frames and parse"}
    seen = {
        "status": "ok",
        "validated_by": "parse only",
        "amc_canonical_sha256": "a" * 64,
        "asf_canonical_sha256": "b" * 64,
    }
    availability = {
        "datasets": {"walking": {"trials_used": ["35_01", "35_14"], "trials_skipped": ["35_15"]}},
        "trials": {"35_01": ok, "35_14": seen, "35_15": {"status": "unavailable"}},
    }
    lines = report.section("data", availability)
    assert f"| 35_14 | `{'a' * 64}` | `{'b' * 64}` |" in lines
    assert not any(ln.startswith(("| 35_01 |", "| 35_15 |")) for ln in lines)
    # every trial verified by hash: no such table
    availability["trials"] = {"35_01": ok}
    assert not any("unknown hash" in ln for ln in report.section("data", availability))


def test_table1_section_says_a_movement_is_not_in_the_configuration():
    lines = report.section("table1", t1_metrics(), {"walking": {}}, ["walking", "taichi"])
    assert (
        "| tai chi | AE-DMP | 3.40e-04 ± 1.70e-03 | – | not run (not in this configuration: "
        "config/full.yaml has it) |" in lines
    )


# ---------------------------------------------------------------------------- Table II, III-E


#: Paper Table II typed by hand (rad²), in the paper's order.
PAPER_TABLE2 = {
    "right_leg": [1.5e-3, 1.1e-3, 0.33e-3, 5.0e-3],
    "left_arm": [0.74e-3, 0.73e-3, 0.38e-3, 2.7e-3],
}
#: Our DAE's MSE per joint in the fixture: in sample 1e-3·(k+1), held out 10x that.
OURS_SCALE = {"in_sample": 1.0, "held_out": 10.0}


def table2_readings_metrics(readings=("in_sample", "held_out")):
    rows = []
    for reading in readings:
        n_folds, n_seeds = (13, 3) if reading == "in_sample" else (13, 1)
        for case, names in CASES.items():
            ours = [1e-3 * (k + 1) * OURS_SCALE[reading] for k in range(4)]
            for k, (channel, joint) in enumerate([*names.items(), ("", ALL_JOINTS)]):
                all_four = not channel
                rows.append(
                    {
                        "reading": reading,
                        "case": case,
                        "joint": joint,
                        "channel": channel,
                        "n_folds": n_folds,
                        "n_seeds": n_seeds,
                        "n": n_folds * n_seeds,
                        "dae_mse": float(np.mean(ours)) if all_four else ours[k],
                        "dae_sd": 1e-3,
                        **{
                            f"{m}_{s}": 9e-3
                            for m in ("mean", "pca_lstsq", "pca_iterative")
                            for s in ("mse", "sd")
                        },
                        "paper_mse": float(np.mean(PAPER_TABLE2[case]))
                        if all_four
                        else PAPER_TABLE2[case][k],
                        "paper_sd": None if all_four else 2e-3,
                    }
                )
    return {"rows": rows, "note": "13 trials."}


def by_hand_verdict(ours: float, theirs: float) -> str:
    r = ours / theirs
    return "better" if r < 0.5 else "worse" if r > 2 else "reproduced"


def test_table2_section_both_readings_side_by_side_with_verdicts_and_n():
    lines = report.section("table2", table2_readings_metrics())
    assert lines[0].startswith("## Table II")
    assert lines[2].startswith("Headline reading: **in sample**.") and "21 sequences" in lines[2]
    assert lines[4].startswith("Test data: 13 trials.")
    header = next(ln for ln in lines if ln.startswith("| case | joint"))
    assert header == (
        "| case | joint (channel) | paper | in sample: ours (n) | in sample: verdict | "
        "held out: ours (n) | held out: verdict |"
    )
    body = [
        ln
        for ln in lines
        if ln.startswith(("| right leg | ", "| left arm | "))
        and ("`" in ln or "**all four**" in ln)
    ]
    assert len(body) == 10
    assert body[0] == (
        "| right leg | hip pitch (`rfemur.rx`) | 1.50e-03 ± 2.00e-03 | 1.00e-03 ± 1.00e-03 (39) | reproduced | "
        "1.00e-02 ± 1.00e-03 (13) | worse |"
    )
    for case, paper_values in PAPER_TABLE2.items():
        label = case.replace("_", " ")
        rows = [ln.split(" | ") for ln in body if ln.startswith(f"| {label} |")]
        ours = [1e-3 * (k + 1) for k in range(4)]
        for k, cells in enumerate(rows):
            theirs = paper_values[k] if k < 4 else np.mean(paper_values)
            mine = ours[k] if k < 4 else np.mean(ours)
            assert cells[4] == by_hand_verdict(mine, theirs), (case, k)
            assert cells[6].rstrip(" |") == by_hand_verdict(10 * mine, theirs), (case, k)
    # the joint set's paper value has no SD
    assert body[4].split(" | ")[2] == f"{np.mean(PAPER_TABLE2['right_leg']):.2e}"
    # reference imputers: one row per case and reading, n as folds × seeds
    assert (
        "| right leg | held out | 13 × 1 | 2.50e-02 ± 1.00e-03 | 9.00e-03 ± 9.00e-03 |"
        in "\n".join(lines)
    )
    # one reading only: its columns alone
    lines = report.section("table2", table2_readings_metrics(("held_out",)))
    header = next(ln for ln in lines if ln.startswith("| case | joint"))
    assert header == "| case | joint (channel) | paper | held out: ours (n) | held out: verdict |"


def test_missing_section_section():
    ms = {
        "reading": "held_out",
        "test_data_note": "35_13",
        "method": "nearest",
        "aedmp": {"mse": 1.7e-3, "sd": 3e-3},
        "seeds": [0],
        "baselines": {"hold_last_pose": {"mse": 5e-3, "sd": 6e-3}},
    }
    lines = report.section("missing_section", ms)
    assert lines[0] == (
        "## Section III-E: missing section, held out (first 10 frames observed, last 60 filled)"
    )
    assert lines[2] == "Test data: 35_13. Method: nearest"
    assert "| paper (AE-DMP) | 8.10e-04 ± 3.40e-03 | |" in lines
    # held out, one trial is no evidence: the verdict comes from every fold (generalisation)
    assert (
        "| AE-DMP (ours) | 1.70e-03 ± 3.00e-03 | one trial: see the verdict over every fold below |"
        in lines
    )
    assert "| hold last pose (baseline) | 5.00e-03 ± 6.00e-03 | |" in lines
    ms["reading"] = "in_sample"
    assert "| AE-DMP (ours) | 1.70e-03 ± 3.00e-03 | worse |" in report.section(
        "missing_section", ms
    )
    ms["aedmp"]["mse"] = 1.6e-3  # ratio 1.98
    assert "| AE-DMP (ours) | 1.60e-03 ± 3.00e-03 | reproduced |" in report.section(
        "missing_section", ms
    )


# ---------------------------------------------------------------------------- III-C, III-F, Fig 5


def generation_metrics(last_period: float, last_fraction: float):
    step = lambda a, p, f: {  # noqa: E731
        "alpha": a,
        "stride_period_s": {"mean": p, "sd": 0.01},
        "fraction_walk_to_jog": {"mean": f, "sd": 0.02},
    }
    return {
        "figure_seed": 0,
        "per_seed": {
            "0": {
                "unit_classes": ["both", "jogging_only"],
                "generating_unit": 1,
                "generating_unit_fallback": False,
                "reference": {
                    "walking_stride_period_s": {"mean": 1.1},
                    "jogging_stride_period_s": {"mean": 0.7},
                },
            }
        },
        "across_seeds": {"steps": [step(0.0, 1.1, 0.0), step(1.0, last_period, last_fraction)]},
    }


def test_generation_section_verdicts():
    lines = report.section("generation", generation_metrics(1.0, 0.6))
    assert "| 1 | 1.00 | 1.000 ± 0.010 | 0.600 ± 0.020 |" in lines
    assert "- stride period: walking 1.100 s, jogging 0.700 s" in lines
    assert "- latent unit classes (seed 0): ['both', 'jogging_only']; generating unit 1" in lines
    verdict = [ln for ln in lines if ln.startswith("Verdict")][0]
    assert verdict == (
        "Verdict: rhythm kept (closer to walking's period): **holds**; posture moves past "
        "half-way to jogging: **holds**."
    )
    # 0.89 s is closer to 0.7 than to 1.1; 0.5 is not past half-way
    verdict = [
        ln
        for ln in report.section("generation", generation_metrics(0.89, 0.5))
        if ln.startswith("Verdict")
    ][0]
    assert "**fails**; posture" in verdict and verdict.endswith("**fails**.")
    # 0.91 s is closer to 1.1
    assert "period): **holds**" in report.section("generation", generation_metrics(0.91, 0.5))[-2]
    g = generation_metrics(1.0, 0.6)
    g["per_seed"]["0"].update(generating_unit_fallback=True, generating_unit_rule="largest")
    assert any(
        ln.endswith("generating unit 1 (fallback: largest)")
        for ln in report.section("generation", g)
    )


def test_goal_change_section():
    goal = {
        "note": "punching",
        "per_seed": {
            "0": {
                "end_distance_max": 0.0123,
                "msj_joint_ratio_max": 1.234,
                "per_offset": [
                    {"shift_ratio": None},
                    {"shift_ratio": 0.9},
                    {"shift_ratio": 1.1},
                    {"shift_ratio": 0.95},
                ],
            }
        },
    }
    lines = report.section("goal_change", goal)
    assert lines[2] == "punching"
    assert lines[-2] == "| 0 | 0.012 | 0.900–1.100 | 1.23 |"


def test_fig5_section():
    smooth = {
        "aedmp": {"mean_squared_jerk": 12.345},
        "noninteg": {"mean_squared_jerk": 123.45},
        "ratio_noninteg_over_aedmp": 10.0,
        "aedmp_smoother": True,
    }
    line = report.section("fig5", smooth)[2]
    assert line == (
        "Mean squared jerk of the encoder latent: AE-DMP 12.3, non-integrated 123 (ratio 10.00); "
        "claim 'integrated is smoother': **holds**."
    )
    smooth["aedmp_smoother"] = False
    assert report.section("fig5", smooth)[2].endswith("**fails**.")


# ---------------------------------------------------------------------------- studies


def test_protocols_section_names_the_closest_reading():
    study = {
        "selected": "one_sequence",
        "summaries": [
            {
                "reading": "per_movement",
                "within_2x": 3,
                "cells": 16,
                "mean_abs_log10_ratio": 0.5,
                "orderings": {"walking": True, "kicking": False},
                "aedmp_beats_dmp": {"walking": False},
            },
            {
                "reading": "one_sequence",
                "within_2x": 9,
                "cells": 16,
                "mean_abs_log10_ratio": 0.25,
                "orderings": {"walking": False},
                "aedmp_beats_dmp": {"walking": True},
            },
        ],
    }
    lines = report.section("protocols", study)
    assert "is the `one_sequence` reading" in lines[2]
    assert "| per_movement | 3 of 16 | 0.50 | 1 of 2 (walking) | 0 of 1 (none) |" in lines
    assert "| one_sequence | 9 of 16 | 0.25 | 0 of 1 (none) | 1 of 1 (walking) |" in lines
    assert lines[-2] == (
        "Closest to the paper: **one_sequence** (mean abs log10 ratio 0.25, 9 of 16 cells "
        "within [1/2, 2])."
    )


def test_capacity_section_verdicts_against_the_papers_walking_number():
    cap = {
        "points": [
            {
                "latent": 10,
                "n_sequences": 1,
                "models": {
                    "aedmp": {"mse": 3.3e-4, "seed_spread": 0.0},
                    "autoencoder": {"mse": 1e-4, "seed_spread": 0.0},
                },
            },
            {
                "latent": 5,
                "n_sequences": 8,
                "models": {
                    "aedmp": {"mse": 1e-3, "seed_spread": 1e-4},
                    "autoencoder": {"mse": 5e-4, "seed_spread": 0.0},
                },
            },
        ]
    }
    lines = report.section("capacity", cap)
    assert "Paper's AE-DMP walking error: 3.30e-04 rad²." in lines[2]
    body = [ln for ln in lines if ln.startswith("| 5 ") or ln.startswith("| 10 ")]
    assert body == [  # sorted by (latent, sequences)
        "| 5 | 8 | 1.00e-03 ± 1.00e-04 | 5.00e-04 ± 0.00e+00 | worse |",  # 1e-3 / 3.3e-4 = 3.03
        "| 10 | 1 | 3.30e-04 ± 0.00e+00 | 1.00e-04 ± 0.00e+00 | reproduced |",
    ]


# ---------------------------------------------------------------------------- provenance, whole


def test_provenance_helpers(tmp_path):
    cfg = {"b": 1, "a": [1, 2]}
    assert provenance.config_hash(cfg) == hashlib.sha256(b'{"a": [1, 2], "b": 1}').hexdigest()
    (tmp_path / "x.tsv").write_text("s\th:m:s\tmax_rss\n1.5\t0:00:01\t100.25\n")
    (tmp_path / "empty.tsv").write_text("s\n")
    (tmp_path / "norss.tsv").write_text("s\tmax_rss\n2.0\t\n")
    bench = provenance.read_benchmarks(tmp_path.glob("*.tsv"))
    assert bench[str(tmp_path / "x.tsv")] == {"s": 1.5, "max_rss_mb": 100.25}
    assert math.isnan(bench[str(tmp_path / "norss.tsv")]["max_rss_mb"])
    assert str(tmp_path / "empty.tsv") not in bench
    status = tmp_path / "35_01.json"
    status.write_text(json.dumps({"trial": "35_01", "status": "ok", "frames": 10, "extra": 1}))
    prov = provenance.build_provenance(
        repo=tmp_path,
        config={"training": {"seeds": [0, 1]}},
        status_files=[status],
        benchmark_files=tmp_path.glob("*.tsv"),
    )
    assert prov["seeds"] == [0, 1] and prov["benchmark_total_s"] == 3.5
    assert prov["data"]["35_01"]["frames"] == 10 and "extra" not in prov["data"]["35_01"]
    assert prov["git"] == {"commit": None, "dirty": None}  # not a repository
    assert prov["versions"]["numpy"] != "not installed"
    lines = report.section("provenance", prov)
    assert lines[0] == "## Provenance"
    assert f"- config sha256 `{prov['config_sha256'][:16]}…`, seeds [0, 1]" in lines
    assert "- summed job time (Snakemake benchmarks): 4 s over 2 jobs" in lines


def test_git_state_of_this_repository(repo):
    state = provenance.git_state(repo)
    assert len(state["commit"]) == 40 and isinstance(state["dirty"], bool)


def test_build_report_has_every_section_in_order():
    prov = {
        "versions": {"python": "3.11"},
        "git": {"commit": "abc", "dirty": True},
        "config_sha256": "0" * 64,
        "seeds": [0],
        "benchmark_total_s": 1.0,
        "benchmarks": {},
    }
    text = report.build_report(
        availability={"datasets": {"walking": {"trials_used": ["35_01"], "trials_skipped": []}}},
        table1_metrics=t1_metrics(),
        movements=["walking"],
        walking_iiib={"mse": 4e-4, "sd": 1e-3, "eval_trial": "35_01"},
        table2=table2_readings_metrics(),
        missing_section={"aedmp": {"mse": 1e-3, "sd": 1e-3}},
        generation=generation_metrics(1.0, 0.6),
        goal_change=None,
        fig5={
            "aedmp": {"mean_squared_jerk": 1.0},
            "noninteg": {"mean_squared_jerk": 2.0},
            "ratio_noninteg_over_aedmp": 2.0,
            "aedmp_smoother": True,
        },
        provenance=prov,
        figures=["results/figures/fig10.png"],
        studies={
            "missing_section_in_sample": {
                "reading": "in_sample",
                "aedmp": {"mse": 1e-3, "sd": 1e-3},
            }
        },
    )
    heads = [ln for ln in text.splitlines() if ln.startswith("## ")]
    assert [h.split(":")[0].split(",")[0] for h in heads] == [
        "## Provenance",
        "## Data used",
        "## Table I",
        "## Section III-B",
        "## Fig 5",
        "## Table II",
        "## Section III-E",
        "## Section III-C",
        "## Section III-E",
        "## Figures",
    ]
    assert "(working tree had uncommitted changes)" in text
    assert "missing section, in sample" in text
    assert text.splitlines()[-1] == "- `results/figures/fig10.png`"
    assert "III-F" not in text  # no goal change metrics, no section
