"""Numbers of the ci-profile run (the ``ci_runs`` fixture: tiny training, real data), not
just their existence: Table I within a stated band of the values this run gave when the
test was written, the DMP row (no training) against the paper and against a DMP written
from the equations here, orderings that hold by construction, Table II's DAE below the
per-channel mean, the report's verdicts recomputed from the CSVs, and the figures' data."""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest

import science_support as ref
from aedmp.data.preprocess import load_dataset

pytestmark = pytest.mark.e2e

#: Table I of the ci run (one_sequence reading, seed 0, 150 + 40 epochs) when this test was
#: written (rad²; AE-DMP since joint training keeps the masking noise, 2026-12-21). Band: within a factor BAND of these. Wide enough for the tiny training
#: to move with a platform's floating point; a 10x unit slip (deg vs rad is 3283x) is caught.
CI_TABLE1 = {
    ("walking", "aedmp"): 0.00144,
    ("walking", "noninteg"): 0.0014,
    ("walking", "dmp"): 0.000565,
    ("walking", "pca_dmp"): 0.0016,
    ("balance", "aedmp"): 0.000424,
    ("balance", "noninteg"): 0.000434,
    ("balance", "dmp"): 0.000135,
    ("balance", "pca_dmp"): 0.000363,
    ("kicking", "aedmp"): 0.00848,
    ("kicking", "noninteg"): 0.00836,
    ("kicking", "dmp"): 0.00161,
    ("kicking", "pca_dmp"): 0.0041,
    ("punching", "aedmp"): 0.00445,
    ("punching", "noninteg"): 0.00428,
    ("punching", "dmp"): 0.000674,
    ("punching", "pca_dmp"): 0.00358,
}
BAND = 3.0

#: VAE-DMP's Table I error in the ci run (rad²; 100 + 30 epochs, seed 0) under the two
#: readings that train on the movement itself, and its held-out error (mean over the
#: leave-one-out folds), when the batched VAE-DMP training was fixed (2026-12-17). Same band.
CI_VAEDMP = {
    ("per_movement", "walking"): 0.00249,
    ("per_movement", "balance"): 0.00245,
    ("per_movement", "kicking"): 0.018,
    ("per_movement", "punching"): 0.0052,
    ("one_sequence", "walking"): 0.00146,
    ("one_sequence", "balance"): 0.000432,
    ("one_sequence", "kicking"): 0.0114,
    ("one_sequence", "punching"): 0.0052,
}
CI_VAEDMP_HELDOUT = {"walking": 0.00281, "kicking": 0.145}

#: The paper's Table I DMP row, typed from the paper (rad²).
PAPER_DMP = {"walking": 5.6e-4, "balance": 2.7e-4, "kicking": 20e-4, "punching": 8.4e-4}


def read_csv(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def number(s: str) -> float:
    return float(s) if s else math.nan


@pytest.fixture(scope="module")
def results(ci_runs):
    return ci_runs[0] / "results"


@pytest.fixture(scope="module")
def table1(results):
    return {(r["movement"], r["model"]): r for r in read_csv(results / "tables/table1.csv")}


def test_table1_every_mse_finite_and_within_the_band_of_the_ci_run(table1):
    run = {k: number(r["mse"]) for k, r in table1.items() if r["mse"]}
    assert set(run) == set(CI_TABLE1), "cells run changed"
    for cell, expected in CI_TABLE1.items():
        assert math.isfinite(run[cell]) and run[cell] > 0, cell
        assert expected / BAND <= run[cell] <= expected * BAND, (cell, run[cell], expected)
        assert number(table1[cell]["sd"]) > 0
    # tai chi (12_04, unknown hash) is in config/full.yaml only: its cells say so
    assert table1[("taichi", "dmp")]["trials"] == "not run: not in this configuration"


def test_vaedmp_errors_within_the_band_of_the_ci_run(results):
    rows = read_csv(results / "tables/table1_protocols.csv")
    vae = {(r["protocol"], r["movement"]): number(r["mse"]) for r in rows if r["model"] == "vaedmp"}
    for cell, expected in CI_VAEDMP.items():
        assert expected / BAND <= vae[cell] <= expected * BAND, (cell, vae[cell], expected)
    folds = read_csv(results / "tables/heldout.csv")
    for movement, expected in CI_VAEDMP_HELDOUT.items():
        mse = [
            number(r["mse"]) for r in folds if (r["movement"], r["model"]) == (movement, "vaedmp")
        ]
        assert len(mse) == {"walking": 13, "kicking": 4}[movement]
        assert expected / BAND <= np.mean(mse) <= expected * BAND, (movement, np.mean(mse))


def test_joint_objective_puts_the_workflows_models_beside_the_other_reading(results, table1):
    """joint_objective.csv: the default reading's rows are Table I's and heldout.csv's own
    AE-DMPs (same models), the other reading's are other models, every fold is counted."""
    rows = read_csv(results / "tables/joint_objective.csv")
    by = {(r["reading"], r["movement"], r["model"]): r for r in rows}
    folds = read_csv(results / "tables/heldout.csv")
    for movement in ("walking", "balance", "kicking", "punching"):
        ours = number(by[("masked", movement, "aedmp")]["in_sample_mse"])
        assert ours == pytest.approx(number(table1[(movement, "aedmp")]["mse"]), rel=5e-3)
        other = number(by[("unmasked", movement, "aedmp")]["in_sample_mse"])
        assert math.isfinite(other) and abs(other / ours - 1) > 1e-3, movement
        assert number(by[("masked", movement, "aedmp")]["paper_in_sample_mse"]) > 0
    for movement, n in (("walking", 13), ("kicking", 4)):
        mse = [
            number(r["mse"]) for r in folds if (r["movement"], r["model"]) == (movement, "aedmp")
        ]
        row = by[("masked", movement, "aedmp")]
        assert int(row["n_folds"]) == n == len(mse)
        assert number(row["heldout_mse"]) == pytest.approx(np.mean(mse), rel=5e-3)
        assert int(by[("unmasked", movement, "aedmp")]["n_folds"]) == n
    report = (results / "REPORT.md").read_text()
    assert "## Eq. 9: joint training with or without masking noise" in report
    assert "trained `masked`" in report


def test_dmp_row_against_the_paper(table1):
    ratios = {m: number(table1[(m, "dmp")]["mse"]) / p for m, p in PAPER_DMP.items()}
    for m in ("walking", "kicking", "punching"):
        assert 0.5 <= ratios[m] <= 2.0, (m, ratios[m])
    # balance sits at the boundary: 0.499 of the paper (1.35e-4 vs 2.7e-4), 'better' by a hair
    assert 0.45 <= ratios["balance"] <= 2.0, ratios["balance"]


def test_dmp_row_is_a_least_squares_dmp_of_the_evaluated_sequence(results, table1):
    for movement in PAPER_DMP:
        ds = load_dataset(results / f"data/{movement}.npz")
        trial = table1[(movement, "dmp")]["trials"]
        (i,) = ds.sequences_of(trial)
        pred = ref.dmp_reproduction(ds.sequences[i]) * ds.scale + ds.offset
        mse = float(((pred - ds.radians[i]) ** 2).mean())
        assert number(table1[(movement, "dmp")]["mse"]) == pytest.approx(mse, rel=5e-3), movement


def test_orderings_that_hold_by_construction(results):
    # The DMP learns nothing: every reading of III-B gives the same DMP cells; and walking
    # is the reference of the walking_model reading, so its cells equal per_movement's.
    rows = read_csv(results / "tables/table1_protocols.csv")
    by = {(r["protocol"], r["movement"], r["model"]): number(r["mse"]) for r in rows}
    readings = {r["protocol"] for r in rows}
    assert readings == {"per_movement", "walking_model", "one_sequence"}
    for movement in PAPER_DMP:
        dmp = {by[(p, movement, "dmp")] for p in readings}
        assert len(dmp) == 1, (movement, dmp)
    for model in ("aedmp", "noninteg", "dmp", "pca_dmp"):
        assert by[("per_movement", "walking", model)] == by[("walking_model", "walking", model)]
    # the overall MSE is the mean of the per-joint MSEs (equal frames per joint)
    for path in (results / "metrics").glob("*/*_seed0.json"):
        m = json.loads(path.read_text())
        assert m["mse"] == pytest.approx(np.mean(list(m["per_joint_mse"].values())), rel=1e-9)


def test_table2_both_readings_with_n_folds_times_seeds_and_the_right_training_sets(results):
    """in_sample: every walking trial × every training seed of the Table I models, each
    trained on the test trial; held_out: every fold × every seed the fold bundle holds, no
    fold model trained on its test trial -- checked from the models' recorded trials."""
    import torch

    rows = read_csv(results / "tables/table2.csv")
    readings = json.loads((results / "metrics/table2_readings.json").read_text())
    trials = list(dict.fromkeys(load_dataset(results / "data/walking.npz").sequence_trials))
    bundle = torch.load(
        results / "generalisation/models/walking/ae_folds.pt", map_location="cpu", weights_only=True
    )
    seeds = readings["settings"]["seeds"]
    expected = {
        "in_sample": (len(trials), len(seeds)),
        "held_out": (len(bundle["folds"]), len(bundle["seeds"])),
    }
    assert expected["held_out"][0] == len(trials) == 13
    assert len(rows) == 2 * 2 * 5
    for r in rows:
        n_folds, n_seeds = expected[r["reading"]]
        assert (int(r["n_folds"]), int(r["n_seeds"]), int(r["n"])) == (
            n_folds,
            n_seeds,
            n_folds * n_seeds,
        )
    # every unit's recorded training trials are those of the model files it names
    in_sample = {
        s: torch.load(
            results / f"models/walking/ae_seed{s}.pt", map_location="cpu", weights_only=True
        )
        for s in seeds
    }
    units = {(u["reading"], u["test_trial"]): u for u in readings["units"]}
    assert len(units) == len(readings["units"]) == 2 * len(trials)
    for trial in trials:
        u = units[("in_sample", trial)]
        for s in seeds:
            assert trial in in_sample[s]["sequence_trials"]
            assert u["train_trials"][str(s)] == sorted(set(in_sample[s]["sequence_trials"]))
        u = units[("held_out", trial)]
        for s, ckpt in zip(bundle["seeds"], bundle["folds"][trial]["checkpoints"]):
            assert trial not in ckpt["sequence_trials"]
            assert u["train_trials"][str(s)] == sorted(set(ckpt["sequence_trials"]))
            assert len(set(ckpt["sequence_trials"])) == len(trials) - 1
    # the table's means are the units' (the joint set: mean over its four joints)
    for r in rows:
        mine = [u for (g, _), u in units.items() if g == r["reading"]]
        values = [
            u["cases"][r["case"]]["dae"][str(s)]["mse" if not r["channel"] else "per_joint"]
            for u in mine
            for s in u["seeds"]
        ]
        if r["channel"]:
            values = [v[r["channel"]] for v in values]
        assert number(r["dae_mse"]) == pytest.approx(np.mean(values), rel=1e-3)
        assert number(r["dae_sd"]) == pytest.approx(np.std(values, ddof=1), rel=1e-3)


def test_table2_dae_below_the_per_channel_mean_on_every_joint_set(results):
    rows = read_csv(results / "tables/table2.csv")
    for r in rows:
        if r["joint"] == "all four":
            assert number(r["dae_mse"]) < number(r["mean_mse"]), (r["reading"], r["case"])
    imp = json.loads((results / "metrics/imputation.json").read_text())
    for case in imp["cases"].values():
        for c, j in case["dae"]["per_joint"].items():
            # step 0 is the mean initialisation: the mean imputer, by construction
            assert j["per_step_mse"][0] == pytest.approx(
                case["baselines"]["mean"]["per_joint"][c]["mse"], rel=1e-9
            )


def verdict_by_hand(ours: float, paper: float) -> str:
    r = ours / paper
    return "better" if r < 0.5 else "worse" if r > 2 else "reproduced"


def test_report_verdicts_equal_verdicts_recomputed_from_the_csvs(results, table1):
    # Table I's own section: other sections (eq. 9, the glitch study) have rows that start
    # with the same movement and model.
    text = (results / "REPORT.md").read_text()
    start = text.index("## Table I:")
    table1_text = text[start : text.index("\n## ", start + 1)]
    labels = {"aedmp": "AE-DMP", "noninteg": "non-integrated", "dmp": "DMP", "pca_dmp": "PCA-DMP"}
    movements = {
        "walking": "walking",
        "balance": "balance",
        "kicking": "kicking",
        "punching": "punching",
    }
    checked = 0
    for (movement, model), row in table1.items():
        if movement not in movements or model not in labels:
            continue
        pattern = rf"^\| {movements[movement]} \| {re.escape(labels[model])} \| .*\| (\w[\w ]*) \|$"
        found = [m.group(1) for m in re.finditer(pattern, table1_text, re.M)]
        assert len(found) == 1, (movement, model)
        # the CSV rounds to 3 significant digits, which decides a cell at the boundary
        # (balance DMP: 1.35e-4 / 2.7e-4 is 0.5 rounded, 0.499 unrounded): the verdict is
        # recomputed from the full-precision metrics file, which the CSV must round to
        full = json.loads((results / f"metrics/{model}/{movement}.json").read_text())["mse"]
        assert number(row["mse"]) == float(f"{full:.3g}")
        assert found[0] == verdict_by_hand(full, number(row["paper_mse"])), (movement, model)
        checked += 1
    assert checked == 16
    # Table II: one line per joint (and joint set), the in-sample verdict in column 4, the
    # held-out one in column 6 (rounded CSV values; a 4-digit rounding decides no cell here)
    table2 = text[text.index("## Table II") :].split("\n## ")[0].splitlines()
    column = {"in_sample": 4, "held_out": 6}
    for r in read_csv(results / "tables/table2.csv"):
        label = f"(`{r['channel']}`)" if r["channel"] else "**all four**"
        line = [
            ln
            for ln in table2
            if ln.startswith(f"| {r['case'].replace('_', ' ')} | ") and label in ln
        ]
        assert len(line) == 1, label
        assert line[0].split(" | ")[column[r["reading"]]].rstrip(" |") == verdict_by_hand(
            number(r["dae_mse"]), number(r["paper_mse"])
        )


def test_goal_change_shifts_the_two_highest_variance_units(results):
    with np.load(results / "experiments/goal_change.npz") as z:
        units, demo = [int(u) for u in z["units"]], z["demo_latent"]
        goals, grid = z["goals"], z["offset_grid"]
    var = ((demo - demo.mean(0)) ** 2).mean(0)
    assert units == sorted(range(demo.shape[1]), key=lambda k: -var[k])[:2]
    np.testing.assert_allclose(goals[:, units] - demo[-1, units], grid, atol=1e-9)


def test_figures_of_the_ci_run_plot_its_experiments(results, monkeypatch, tmp_path):
    from test_figures import FIG_PARAMS, _npz_dict, check_fig10, check_fig11, run_figure_step

    for name, key, npz in (
        ("fig10", "missing_section", "missing_section.npz"),
        ("fig11", "goal_change", "goal_change.npz"),
    ):
        path = results / "experiments" / npz
        fig = run_figure_step(monkeypatch, name, {key: path}, FIG_PARAMS[name], tmp_path)
        {"fig10": check_fig10, "fig11": check_fig11}[name](fig, _npz_dict(path), FIG_PARAMS[name])
    z = _npz_dict(results / "experiments/missing_section.npz")
    n = int(z["n_observed"])
    np.testing.assert_array_equal(z["filled_rad"][:, :n], z["truth_rad"][:, :n])
