"""The protocol and capacity study: its arithmetic (unit tests) and, on the ci-profile run
of the whole DAG, the numbers it writes."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from aedmp.data.preprocess import Normaliser, select_trials, sequence_ids
from aedmp.experiments import paper
from aedmp.experiments.protocols import (
    ordering_holds,
    protocol_rows,
    reading_summary,
    within_factor,
)


def _result(reading, movement, mses):
    return {
        "reading": reading,
        "dataset": movement,
        "models": {m: {"mse": v, "sd": v, "seed_spread": 0.0} for m, v in mses.items()},
    }


def test_within_factor_boundaries():
    assert within_factor(0.5) and within_factor(2.0) and within_factor(1.0)
    assert not within_factor(0.4999) and not within_factor(2.0001)
    assert not within_factor(math.nan)


def test_ordering_holds_only_for_the_strict_paper_order():
    assert ordering_holds({"aedmp": 1, "noninteg": 2, "dmp": 3, "pca_dmp": 4})
    assert not ordering_holds({"aedmp": 1, "noninteg": 3, "dmp": 2, "pca_dmp": 4})
    assert not ordering_holds({"aedmp": 1, "noninteg": 1, "dmp": 2, "pca_dmp": 4})


def test_rows_carry_the_paper_value_and_ratio():
    walk = paper.TABLE1["walking"]
    results = {("r", "walking"): _result("r", "walking", {"aedmp": 2 * walk["aedmp"][0]})}
    (row,) = protocol_rows(results, ["r"], ["walking", "taichi"], models=["aedmp"])
    assert row["paper_mse"] == walk["aedmp"][0]
    assert row["ratio"] == pytest.approx(2.0)
    # a movement without results (tai chi: not in the data) has no rows
    assert all(r["movement"] == "walking" for r in protocol_rows(results, ["r"], ["taichi"]))


def test_reading_summary_counts_cells_and_orderings():
    t = paper.TABLE1
    good = {m: t["walking"][m][0] for m in ("aedmp", "noninteg", "dmp", "pca_dmp")}
    bad = {m: 10 * t["kicking"][m][0] for m in ("aedmp", "noninteg", "dmp", "pca_dmp")}
    bad["aedmp"] = 100 * t["kicking"]["dmp"][0]
    results = {
        ("r", "walking"): _result("r", "walking", good),
        ("r", "kicking"): _result("r", "kicking", bad),
    }
    rows = protocol_rows(results, ["r"], ["walking", "kicking"])
    summary = reading_summary(rows, "r")
    assert summary["cells"] == 8
    assert summary["within_2x"] == 4
    # log10 ratios: four 0s (walking), three 1s and log10(100 * 20e-4 / 2.3e-4) (kicking)
    expected = np.mean([0, 0, 0, 0, 1, 1, 1, math.log10(100 * 20e-4 / 2.3e-4)])
    assert summary["mean_abs_log10_ratio"] == pytest.approx(expected)
    assert summary["orderings"] == {"walking": True, "kicking": False}
    assert summary["aedmp_beats_dmp"] == {"walking": True, "kicking": False}


def test_select_trials_refits_the_normalisation_on_the_subset(walking_dataset):
    subset = select_trials(walking_dataset, ["35_02", "35_01"], "two")
    assert subset.sequence_trials == ["35_02", "35_01"]
    np.testing.assert_array_equal(subset.radians[1], walking_dataset.radians[0])
    ref = Normaliser().fit(subset.radians)
    np.testing.assert_allclose(subset.offset, ref.offset_)
    np.testing.assert_allclose(subset.to_radians(subset.sequences), subset.radians, atol=1e-12)
    assert np.abs(subset.sequences).max() == pytest.approx(1.0)
    assert subset.meta["train_sequences"] == [["35_02", 0], ["35_01", 0]]
    assert sequence_ids(walking_dataset)[:2] == [["35_01", 0], ["35_02", 0]]
    with pytest.raises(KeyError, match="35_99"):
        select_trials(walking_dataset, ["35_99"], "none")


# ------------------------------------------------------------------ on the ci-profile run


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.mark.e2e
def test_every_reading_fills_every_cell_the_data_allows(ci_runs):
    wd = ci_runs[0]
    rows = _csv(wd / "results/tables/table1_protocols.csv")
    cells = {(r["protocol"], r["movement"], r["model"]) for r in rows}
    movements = ("walking", "balance", "kicking", "punching")  # tai chi: not in the mirror
    models = ("aedmp", "aedmp_nolambda", "noninteg", "dmp", "pca_dmp", "vaedmp")
    readings = ("per_movement", "walking_model", "one_sequence")
    assert cells == {(p, mv, m) for p in readings for mv in movements for m in models}
    for r in rows:
        assert np.isfinite(float(r["mse"])) and float(r["mse"]) > 0, r
        if r["paper_mse"]:
            assert float(r["ratio"]) == pytest.approx(
                float(r["mse"]) / float(r["paper_mse"]), rel=2e-2
            )


@pytest.mark.e2e
def test_the_joint_space_dmp_is_the_same_under_every_reading(ci_runs):
    rows = _csv(ci_runs[0] / "results/tables/table1_protocols.csv")
    for movement in ("walking", "balance", "kicking", "punching"):
        values = {r["mse"] for r in rows if r["movement"] == movement and r["model"] == "dmp"}
        assert len(values) == 1, (movement, values)


@pytest.mark.e2e
def test_selected_reading_equals_table1(ci_runs):
    wd = ci_runs[0]
    selected = json.loads((wd / "results/metrics/table1_protocols.json").read_text())["selected"]
    assert selected == "one_sequence"  # the config's default, chosen by the paper's text
    protocols = {
        (r["movement"], r["model"]): float(r["mse"])
        for r in _csv(wd / "results/tables/table1_protocols.csv")
        if r["protocol"] == selected
    }
    table1 = [r for r in _csv(wd / "results/tables/table1.csv") if r["mse"]]
    assert len(table1) == 16
    for r in table1:
        assert protocols[(r["movement"], r["model"])] == pytest.approx(float(r["mse"]), rel=2e-2)


@pytest.mark.e2e
def test_training_sets_are_recorded_and_match_the_reading(ci_runs):
    wd = ci_runs[0]
    for movement, trial in (("kicking", "74_03"), ("walking", "35_01")):
        one = json.loads((wd / f"results/protocols/one_sequence/{movement}.json").read_text())
        per = json.loads((wd / f"results/protocols/per_movement/{movement}.json").read_text())
        walk = json.loads((wd / f"results/protocols/walking_model/{movement}.json").read_text())
        for model in ("aedmp", "aedmp_nolambda", "noninteg", "pca_dmp"):
            assert one["models"][model]["train_sequences"] == [[trial, 0]]
            assert len(per["models"][model]["train_sequences"]) > 1
            assert all(t.startswith("35_") for t, _ in walk["models"][model]["train_sequences"])
    # one sequence: far fewer frames to represent, so the autoencoder alone fits it closer
    kick = {
        r["protocol"]: float(r["mse"])
        for r in _csv(wd / "results/tables/table1_protocols.csv")
        if r["movement"] == "kicking" and r["model"] == "noninteg"
    }
    assert kick["one_sequence"] < kick["per_movement"] < kick["walking_model"]


@pytest.mark.e2e
def test_capacity_curve_covers_every_point(ci_runs):
    wd = ci_runs[0]
    rows = _csv(wd / "results/tables/capacity.csv")
    points = {(r["latent"], r["n_train"], r["model"]) for r in rows}
    assert points == {
        (latent, n, model)
        for latent in ("5", "10")
        for n in ("1", "2", "4", "8", "all")
        for model in ("aedmp", "autoencoder")
    }
    n_seq = {r["n_train"]: int(r["n_sequences"]) for r in rows}
    assert [n_seq[k] for k in ("1", "2", "4", "8")] == [1, 2, 4, 8] and n_seq["all"] > 8
    report = (wd / "results/REPORT.md").read_text()
    assert "## Which reading reproduces the paper" in report
    assert "## Capacity" in report
    assert "missing section, in sample" in report


def test_readme_block_is_the_reports_sections_and_splices_between_markers(tmp_path):
    from aedmp.cli import main
    from aedmp.report.readme import README_BEGIN, README_END, report_sections

    report = "\n".join(
        [
            "# report",
            "## Provenance",
            "commit abc",
            "## Table I: model error",
            "| a | b |",
            "### Orderings",
            "x",
            "## Which reading reproduces the paper",
            "one_sequence",
            "## Figures",
            "- fig",
        ]
    )
    block = report_sections(report)
    assert block == (
        "### Table I: model error\n| a | b |\n#### Orderings\nx\n"
        "### Which reading reproduces the paper\none_sequence\n"
    )
    (tmp_path / "REPORT.md").write_text(report)
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\nstale\n{README_END}\nrest\n")
    args = ["update-readme", "--report", str(tmp_path / "REPORT.md"), "--readme", str(readme)]
    assert main(args) == 0
    text = readme.read_text()
    assert "stale" not in text and "one_sequence" in text and "commit abc" not in text
    assert text.startswith("intro\n") and text.endswith(f"{README_END}\nrest\n")
    assert main(args) == 0 and readme.read_text() == text  # idempotent
    readme.write_text("no markers\n")
    assert main(args) == 2
    assert readme.read_text() == "no markers\n"


def test_update_readme_fills_the_studies_page_with_the_other_sections(tmp_path):
    """`--studies` copies the study sections (not Table I) into that page; a page without the
    markers stops the command before either file is written."""
    from aedmp.cli import main
    from aedmp.report.readme import README_BEGIN, README_END

    report = "\n".join(
        ["# report", "## Table I: model error", "t1", "## Table II: imputation", "t2"]
        + ["## Capacity: walking", "cap", "## Figures", "- fig"]
    )
    (tmp_path / "REPORT.md").write_text(report)
    readme, studies = tmp_path / "README.md", tmp_path / "studies.md"
    readme.write_text(f"{README_BEGIN}\n{README_END}\n")
    studies.write_text(f"# Studies\n{README_BEGIN}\nold\n{README_END}\n")
    args = ["update-readme", "--report", str(tmp_path / "REPORT.md"), "--readme", str(readme)]
    assert main([*args, "--studies", str(studies)]) == 0
    assert "t1" in readme.read_text() and "t2" not in readme.read_text()
    page = studies.read_text()
    assert "### Table II: imputation\nt2\n### Capacity: walking\ncap\n" in page
    assert "t1" not in page and "old" not in page and "fig" not in page
    studies.write_text("no markers\n")
    readme.write_text(f"{README_BEGIN}\nstale\n{README_END}\n")
    assert main([*args, "--studies", str(studies)]) == 2
    assert "stale" in readme.read_text()
