"""REPORT.md rendered from a fixture of a real default run's metrics equals that run's REPORT.md.

tests/data/report_fixture/ holds the metrics the report reads from the default run of commit
3acc4d9 (its ``results/``), cut to the keys the report reads, and the REPORT.md that run wrote.
"""

from __future__ import annotations

import json
from pathlib import Path

import jinja2
import pytest

from aedmp import report

FIXTURE = Path(__file__).parent / "data" / "report_fixture"
MOVEMENTS = ["walking", "balance", "kicking", "punching"]
MODELS = ["aedmp", "noninteg", "dmp", "pca_dmp"]
#: Metrics key -> file of results/metrics (workflow/rules/common.smk report_inputs).
STUDY_FILES = {"protocols": "table1_protocols"}
#: Deliberate wording changes since the fixture's REPORT.md: (old text, new text).
WORDING_FIXES: list[tuple[str, str]] = []


def _load(rel: str) -> dict:
    return json.loads((FIXTURE / rel).read_text())


def render_fixture() -> str:
    metrics = {}
    for movement in MOVEMENTS:
        for model in MODELS:
            m = _load(f"metrics/{model}/{movement}.json")
            metrics[(m["dataset"], m["model"])] = m
    studies = {
        key: _load(f"metrics/{STUDY_FILES.get(key, key)}.json")
        for key in report.STUDY_SECTIONS
        if (FIXTURE / f"metrics/{STUDY_FILES.get(key, key)}.json").exists()
    }
    return report.build_report(
        availability=_load("data/availability.json"),
        table1_metrics=metrics,
        movements=MOVEMENTS,
        walking_iiib=_load("metrics/table1_walking_iiib.json"),
        table2=_load("metrics/table2_readings.json"),
        missing_section=_load("metrics/missing_section.json"),
        generation=_load("metrics/generation.json"),
        goal_change=_load("metrics/goal_change.json"),
        fig5=_load("metrics/fig5_smoothness.json"),
        provenance=_load("provenance.json"),
        figures=[f"results/figures/fig{n}.png" for n in range(3, 12)],
        studies=studies,
    )


def test_fixture_is_small():
    assert sum(p.stat().st_size for p in FIXTURE.rglob("*") if p.is_file()) < 300_000


def test_report_from_the_fixture_equals_the_runs_report():
    expected = (FIXTURE / "REPORT.md").read_text()
    for old, new in WORDING_FIXES:
        assert old in expected, old
        expected = expected.replace(old, new)
    rendered = render_fixture()
    assert rendered.splitlines() == expected.splitlines()
    assert rendered == expected


def test_a_name_the_metrics_lack_fails_the_render():
    with pytest.raises(jinja2.UndefinedError, match="mean_squared_jerk"):
        report.section("fig5", {"aedmp": {}, "noninteg": {}})
    with pytest.raises(jinja2.UndefinedError, match="per_seed"):
        report.section("goal_change", {"note": "x"})  # a missing name in text, not in a filter
