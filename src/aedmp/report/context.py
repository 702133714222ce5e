"""What the REPORT.md template is filled from: the metrics (as the workflow loads them), the
verdicts of :mod:`aedmp.report.verdicts`, the paper's values, and the few selections of the
metrics that Jinja cannot write briefly. No prose here: it is all in templates/report.md.j2."""

from __future__ import annotations

import math
import statistics
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from functools import cache

import jinja2

from aedmp.experiments import paper
from aedmp.experiments.generalisation import GOAL_MEASURES, HELDOUT_LABELS
from aedmp.experiments.imputation import ALL_JOINTS, CASES, READINGS
from aedmp.experiments.vaedmp_calibration import LABELS as CALIBRATION_LABELS
from aedmp.report.verdicts import fold_words, holds, ordering_verdict, ratio, verdict

#: Table II's joints per case, in the paper's order (the names of ``imputation.CASES``).
TABLE2_JOINTS = {case: list(names.values()) for case, names in CASES.items()}
#: The reading REPORT.md heads Table II with (decided by the paper's text; the template says why).
TABLE2_HEADLINE = "in_sample"
GOAL_MEASURE_NAMES = dict(GOAL_MEASURES)


def fmt(x: float | None) -> str:
    """A number in the report's scientific notation (2.00e-04); – when missing or NaN."""
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2e}"


def ours_cell(m: Mapping | None) -> str:
    """Our mean ± SD, with the spread over seeds when there are several; – when not run."""
    if not m:
        return "–"
    spread = m.get("seed_spread")
    return f"{fmt(m['mse'])} ± {fmt(m['sd'])}" + (
        f" (seeds {m.get('seeds')}: ±{fmt(spread)})" if spread else ""
    )


def unverified_trials(availability: Mapping) -> list[tuple[str, Mapping]]:
    """(trial, status) of the trials validated by parsing only (no hash in the manifest)."""
    return [
        (trial, status)
        for trial, status in sorted(availability.get("trials", {}).items())
        if status.get("status") == "ok" and status.get("validated_by") == "parse only"
    ]


def mse_ratios(metrics: Mapping, movements: Sequence[str], over: str, under: str) -> dict:
    """movement -> MSE of ``over`` / MSE of ``under`` where both ran."""
    return {
        m: metrics[(m, over)]["mse"] / metrics[(m, under)]["mse"]
        for m in movements
        if metrics.get((m, over)) and metrics.get((m, under))
    }


def readings_by(readings: Mapping) -> dict:
    """(reading, case, joint) -> row of ``results/metrics/table2_readings.json``."""
    return {(r["reading"], r["case"], r["joint"]): r for r in readings["rows"]}


def readings_present(readings: Mapping) -> list[str]:
    return [g for g in READINGS if any(r["reading"] == g for r in readings["rows"])]


def first_reading_row(by: Mapping, present: Sequence[str], case: str, joint: str):
    return next((by[(g, case, joint)] for g in present if (g, case, joint) in by), None)


def row_where(rows: Iterable[Mapping], **match) -> Mapping | None:
    return next((r for r in rows if all(r.get(k) == v for k, v in match.items())), None)


def protocol_cells(rows: Iterable[Mapping]) -> dict:
    """(protocol, movement, model) -> row of a Table I protocols summary."""
    return {(r["protocol"], r["movement"], r["model"]): r for r in rows}


def protocol_pairs(rows: Iterable[Mapping]) -> list[tuple[str, str]]:
    """(protocol, movement) in their first order of appearance."""
    return list(dict.fromkeys((r["protocol"], r["movement"]) for r in rows))


def lower_measures(measures: Mapping, other: str) -> list[str]:
    """Names of the goal measures where the verdict against ``other`` holds."""
    return [
        GOAL_MEASURE_NAMES[m]
        for m, per in measures.items()
        if per.get(other, {}).get("verdict") == "holds"
    ]


def sample_rows(samples: Mapping) -> list[tuple[str, str, Mapping]]:
    """(label, sources, measures) of the training sequences, then of each model's samples
    per source step."""
    return [("training sequences", "–", samples["training"])] + [
        (paper.MODEL_LABELS.get(r["model"], r["model"].replace("_", " ")), r["sources"], r)
        for r in samples["rows"]
    ]


def strict(f):
    """A filter that fails on an undefined value as the template's own names do."""

    def filter_(x, *args):
        if isinstance(x, jinja2.Undefined):
            str(x)  # StrictUndefined: raises UndefinedError naming the missing key
        return f(x, *args)

    return filter_


@cache
def template_module():
    """The template's macros (one per section), StrictUndefined: a name the metrics lack fails."""
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("aedmp.report", "templates"),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters.update(sci=strict(fmt), ours=strict(ours_cell), f=strict(format))
    env.filters["code"] = lambda s: f"`{s}`"
    env.tests["finite"] = math.isfinite
    env.globals.update(
        paper=paper,
        nan=math.nan,
        median=statistics.median,
        most_common=lambda values: Counter(values).most_common(),
        true_keys=lambda flags: [k for k, ok in flags.items() if ok],
        TABLE2_HEADLINE=TABLE2_HEADLINE,
        TABLE2_JOINTS=TABLE2_JOINTS,
        ALL_JOINTS=ALL_JOINTS,
        HELDOUT_LABELS=HELDOUT_LABELS,
        # the goal changes' joint-space DMP is sent to another goal: it does generalise
        GOAL_LABELS={**HELDOUT_LABELS, "dmp": "joint-space DMP"},
        GOAL_MEASURE_NAMES=GOAL_MEASURE_NAMES,
        CALIBRATION_LABELS=CALIBRATION_LABELS,
        **{
            f.__name__: f
            for f in (
                verdict,
                ordering_verdict,
                holds,
                fold_words,
                ratio,
                unverified_trials,
                mse_ratios,
                readings_by,
                readings_present,
                first_reading_row,
                row_where,
                protocol_cells,
                protocol_pairs,
                lower_measures,
                sample_rows,
            )
        },
    )
    return env.get_template("report.md.j2").module


def render(section: str, *args, **kwargs) -> str:
    """One section of the template (a macro) as text, every line ending in a newline."""
    return str(getattr(template_module(), section)(*args, **kwargs))


def lines(section: str, *args, **kwargs) -> list[str]:
    """One section (a macro of the template: table1, data, iiib, table2, missing_section,
    iiie_heldout, generation, ...) as the list of its lines."""
    text = render(section, *args, **kwargs)
    return text[:-1].split("\n") if text else []
