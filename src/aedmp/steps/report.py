"""Workflow steps of the last stage: provenance and the generated reproduction report."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic, write_text_atomic
from aedmp.steps import load_json, params_of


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
    metrics = {}
    for path in job.input.table1_metrics:
        m = load_json(path)
        metrics[(m["dataset"], m["model"])] = m
    text = build_report(
        availability=load_json(job.input.availability),
        table1_metrics=metrics,
        movements=p["movements"],
        walking_iiib=load_json(job.input.walking_iiib),
        table2=load_json(job.input.table2_readings),
        missing_section=load_json(job.input.missing_section),
        generation=load_json(job.input.generation),
        goal_change=load_json(job.input.goal_change),
        fig5=load_json(job.input.fig5),
        provenance=load_json(job.input.provenance),
        figures=[str(f) for f in job.input.figures],
        studies={
            key: load_json(job.input[key]) for key in STUDY_SECTIONS if key in job.input.keys()
        },
    )
    write_text_atomic(job.output[0], text)
