"""Workflow steps of the last stage: provenance and the generated reproduction report."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic, write_text_atomic
from aedmp.steps import load_json, load_json_by, params_of


def provenance(job: SimpleNamespace) -> None:
    from aedmp.report.provenance import build_provenance

    p = params_of(job)
    bench = (
        sorted(Path(p["benchmark_dir"]).rglob("*.tsv")) if Path(p["benchmark_dir"]).is_dir() else []
    )
    # The workflow runs from the repository root: its git state is the code that ran.
    prov = build_provenance(
        repo=Path.cwd(), config=p["config"], status_files=job.input.status, benchmark_files=bench
    )
    write_json_atomic(job.output[0], prov)


def report_markdown(job: SimpleNamespace) -> None:
    from aedmp.report import STUDY_SECTIONS, build_report

    p = params_of(job)
    metrics = load_json_by(job.input.table1_metrics, "dataset", "model")
    # build_report's argument -> the rule's input holding it
    sections = {"availability": "availability", "walking_iiib": "walking_iiib"}
    sections |= {"table2": "table2_readings", "missing_section": "missing_section"}
    sections |= {key: key for key in ("generation", "goal_change", "fig5", "provenance")}
    text = build_report(
        **{argument: load_json(job.input[key]) for argument, key in sections.items()},
        table1_metrics=metrics,
        movements=p["movements"],
        figures=[str(f) for f in job.input.figures],
        studies={
            key: load_json(job.input[key]) for key in STUDY_SECTIONS if key in job.input.keys()
        },
    )
    write_text_atomic(job.output[0], text)
