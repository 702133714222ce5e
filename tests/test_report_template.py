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
WORDING_FIXES: list[tuple[str, str]] = [
    # issue 26 item 4: samples from the predictive, source by source; the superseded
    # latent-only III-E band retired (the calibration section keeps its row)
    (
        "Movements from a Gaussian prior over the walking demonstrations' DMP parameters (weights, start, initial velocity, goal), 8 draws per model and seed (`results/metrics/vaedmp_samples.json`, VAE-DMP's as `results/generated/vaedmp_sample_*.amc`):\n"
        "\n"
        "| samples of | nearest training pose (rad, RMS) | foot penetration (mm, mean) | frames penetrating | mean squared jerk | diversity (rad, RMS between samples) |\n"
        "|---|---|---|---|---|---|\n"
        "| training sequences | 0.000 | 7.2 | 0.48 | 6.88e+08 | 0.149 |\n"
        "| AE-DMP | 0.034 | 12.6 | 0.66 | 6.32e+06 | 0.120 |\n"
        "| joint dmp | 0.064 | 21.6 | 0.68 | 1.1e+07 | 0.137 |\n"
        "| VAE-DMP | 0.041 | 20.4 | 0.73 | 5.05e+06 | 0.110 |\n"
        "\n"
        "III-E (held out, 10 frames observed, 60 filled, method nearest_shifted): VAE-DMP fill 5.36e-03 ± 2.23e-02 rad² against AE-DMP's 8.61e-03 ± 3.03e-02. With the latent variance (200 Monte-Carlo draws): mean predictive spread 0.00522 rad, mean width of the 90 % band 0.017 rad; the truth lies inside the band in **11.3 %** of the filled (frame, joint) cells (nominal 90 %; first third of the filled frames 9.0 %, last third 10.4 %).",
        "Movements from the predictive of section \"VAE-DMP's calibrated missing-section band\" with nothing observed, for each model of the walking demonstrations, its sources switched on in turn, cumulatively: the Gaussian prior over the demonstrations' DMP parameters (weights, start, initial velocity, goal offset) first (with nothing observed, no movement without it); then the mixture centred on each demonstration, the latent noise (VAE-DMP only: AE-DMP and the joint-space DMP have no latent posterior) and the joint-space observation noise. Every step from the same seed (0: the steps differ by their source, not by their random numbers), 8 draws per model seed, mean over seeds (`results/tables/vaedmp_sampling_sources.csv`; VAE-DMP's draws with every source but the observation noise, what `aedmp sample` writes by default, as `results/generated/vaedmp_sample_*.amc`):\n"
        "\n"
        "| samples of | sources | nearest training pose (rad, RMS) | foot penetration (mm, mean) | frames penetrating | mean squared jerk | diversity (rad, RMS between samples) |\n"
        "|---|---|---|---|---|---|---|\n"
        "| training sequences | – | 0.000 | 7.2 | 0.48 | 6.88e+08 | 0.149 |\n"
        "| VAE-DMP | parameters | 0.041 | 20.4 | 0.73 | 5.05e+06 | 0.110 |\n"
        "| AE-DMP | parameters | 0.034 | 12.6 | 0.66 | 6.32e+06 | 0.120 |\n"
        "| joint dmp | parameters | 0.064 | 21.6 | 0.68 | 1.1e+07 | 0.137 |",
    ),
]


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
