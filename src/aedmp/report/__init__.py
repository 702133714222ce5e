"""The reproduction report: ``results/REPORT.md`` and ``results/provenance.json``, generated
from the metrics files (never typed by hand).

REPORT.md's prose is the Jinja2 template ``templates/report.md.j2`` (a macro per section),
filled from the metrics by :mod:`aedmp.report.context` with the verdicts of
:mod:`aedmp.report.verdicts` (ours against the paper by the ratio ours / paper; orderings
against the seed spread; held-out claims by fold verdicts).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from aedmp.experiments.table1 import table1_columns
from aedmp.report.context import lines as section
from aedmp.report.context import render
from aedmp.report.readme import README_SECTIONS, STUDIES_SECTIONS, report_sections, splice_readme

__all__ = [  # the names the command line (update-readme) and the tests read from here
    "README_SECTIONS",
    "STUDIES_SECTIONS",
    "STUDY_SECTIONS",
    "build_report",
    "report_sections",
    "section",
    "splice_readme",
]

#: The studies of this reproduction beyond the paper: metrics key -> the template's macro.
STUDY_SECTIONS = {
    "glitches": "glitches",
    "glitch_repair": "glitch_repair",
    "missing_section_in_sample": "missing_section",
    "protocols": "protocols",
    "capacity": "capacity",
    "generalisation": "generalisation",
    "vaedmp": "vaedmp",
    "vaedmp_calibration": "vaedmp_calibration",
    "joint_objective": "joint_objective",
}


def build_report(
    *,
    availability: dict,
    table1_metrics: Mapping[tuple[str, str], dict],
    movements: Sequence[str],
    walking_iiib: dict,
    table2: dict | None,
    missing_section: dict | None,
    generation: dict | None,
    goal_change: dict | None,
    fig5: dict | None,
    provenance: dict,
    figures: Sequence[str],
    studies: Mapping[str, dict] | None = None,
) -> str:
    """REPORT.md: the template's sections in order, each from its metrics (a section whose
    metrics are missing is left out; the studies in the order given)."""
    studies = studies or {}
    parts = [
        render("header"),
        render("provenance", provenance),
        render("data", availability),
        render("table1", table1_metrics, availability["datasets"], table1_columns(movements)),
        render("iiib", walking_iiib),
    ]
    for name, value, extra in (
        ("fig5", fig5, ()),
        ("table2", table2, ()),
        ("missing_section", missing_section, (studies.get("generalisation"),)),
        ("generation", generation, ()),
        ("goal_change", goal_change, ()),
    ):
        if value:
            parts.append(render(name, value, *extra))
    parts += [render(STUDY_SECTIONS[key], value) for key, value in studies.items()]
    parts.append(render("figures", figures))
    return "".join(parts)[:-1]
