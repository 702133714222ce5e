"""The reproduction report: ``results/REPORT.md`` and ``results/provenance.json``, generated
from the metrics files (never typed by hand).

Verdicts compare our number with the paper's by their ratio r = ours / paper (errors span
orders of magnitude, so a ratio is the fair yardstick): *reproduced* if 1/2 ≤ r ≤ 2,
*better* if r < 1/2, *worse* if r > 2, *not run* when the data or the experiment is
missing (the reason is given). Orderings the paper claims (e.g. "AE-DMP is more accurate
than DMP") are checked on our means and marked *holds* or *fails*; where the gap is
smaller than the spread over seeds it is marked *within seed spread*.
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
import statistics
import subprocess
import sys
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path

from aedmp.experiments import paper
from aedmp.experiments.generalisation import HELDOUT_LABELS
from aedmp.experiments.imputation import ALL_JOINTS, CASES, READINGS
from aedmp.experiments.table1 import table1_columns

VERDICT_FACTOR = 2.0
PACKAGES = [
    "aedmp",
    "torch",
    "numpy",
    "scipy",
    "pandas",
    "matplotlib",
    "snakemake",
    "pyyaml",
    "jsonschema",
    "pillow",
]


def verdict(ours: float | None, theirs: float | None) -> str:
    """reproduced / better / worse by the ratio ours/paper; not run when ours is missing."""
    if ours is None or theirs is None or (isinstance(ours, float) and math.isnan(ours)):
        return "not run"
    ratio = ours / theirs
    if ratio < 1.0 / VERDICT_FACTOR:
        return "better"
    if ratio > VERDICT_FACTOR:
        return "worse"
    return "reproduced"


def ordering_verdict(better: dict | None, worse: dict | None) -> str:
    """Does the model claimed better have the lower MSE? Uses the seed spread when known."""
    if not better or not worse:
        return "not run"
    gap = worse["mse"] - better["mse"]
    spread = math.hypot(better.get("seed_spread") or 0.0, worse.get("seed_spread") or 0.0)
    if abs(gap) <= spread:
        return "within seed spread"
    return "holds" if gap > 0 else "fails"


def fmt(x: float | None) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2e}"


def _ours(m: dict | None) -> str:
    if not m:
        return "–"
    spread = m.get("seed_spread")
    return f"{fmt(m['mse'])} ± {fmt(m['sd'])}" + (
        f" (seeds {m.get('seeds')}: ±{fmt(spread)})" if spread else ""
    )


def table1_section(
    metrics: Mapping[tuple[str, str], dict],
    availability: Mapping[str, dict],
    movements: Sequence[str],
) -> list[str]:
    lines = [
        "## Table I: model error per movement (MSE ± SD, rad²)",
        "",
        "| movement | model | paper | ours | verdict |",
        "|---|---|---|---|---|",
    ]
    for movement in movements:
        for model in ("aedmp", "noninteg", "dmp", "pca_dmp"):
            p_mse, p_sd = paper.TABLE1[movement][model]
            m = metrics.get((movement, model))
            v = verdict(m["mse"] if m else None, p_mse)
            if not m and movement not in availability:
                v += " (not in this configuration: config/full.yaml has it)"
            elif not m:
                skipped = availability.get(movement, {}).get("trials_skipped", [])
                v += f" (trials missing from the data source: {', '.join(skipped) or '?'})"
            lines.append(
                f"| {paper.MOVEMENT_LABELS[movement]} | {paper.MODEL_LABELS[model]} | "
                f"{fmt(p_mse)} ± {fmt(p_sd)} | {_ours(m)} | {v} |"
            )
    lines.append("")
    lines += [
        "### Orderings claimed in III-B",
        "",
        "| claim | movement | verdict |",
        "|---|---|---|",
    ]
    claims = [
        ("aedmp", "noninteg", "AE-DMP better than non-integrated"),
        ("aedmp", "dmp", "AE-DMP better than DMP"),
        ("aedmp", "pca_dmp", "AE-DMP better than PCA-DMP"),
    ]
    for better, worse, text in claims:
        for movement in movements:
            lines.append(
                f"| {text} | {paper.MOVEMENT_LABELS[movement]} | "
                f"{ordering_verdict(metrics.get((movement, better)), metrics.get((movement, worse)))} |"
            )
    gains = {}
    for movement in movements:
        a, n = metrics.get((movement, "aedmp")), metrics.get((movement, "noninteg"))
        if a and n:
            gains[movement] = n["mse"] / a["mse"]
    if gains:
        lines += [
            "",
            "Improvement of AE-DMP over the non-integrated model (MSE ratio non-integrated / AE-DMP; "
            "the paper claims it is largest for kicking and tai chi): "
            + ", ".join(f"{paper.MOVEMENT_LABELS[m]} {g:.2f}" for m, g in gains.items()),
            "",
        ]
    return lines


def claim_row(
    name: str, paper_value: tuple[float, float], ours: dict | None, note: str = ""
) -> str:
    v = verdict(ours["mse"] if ours else None, paper_value[0])
    return f"| {name} | {fmt(paper_value[0])} ± {fmt(paper_value[1])} | {_ours(ours)} | {v}{(' — ' + note) if note else ''} |"


def data_section(availability: Mapping) -> list[str]:
    lines = [
        "## Data used",
        "",
        "| dataset | trials used | trials skipped (not in the data source) |",
        "|---|---|---|",
    ]
    for name, entry in availability["datasets"].items():
        lines.append(
            f"| {name} | {' '.join(entry['trials_used']) or '–'} | {' '.join(entry['trials_skipped']) or '–'} |"
        )
    lines.append("")
    unverified = {
        trial: status
        for trial, status in sorted(availability.get("trials", {}).items())
        if status.get("status") == "ok" and status.get("validated_by") == "parse only"
    }
    if unverified:
        lines += [
            "Trials of unknown hash (config/manifest.tsv has none: validated by parsing only). "
            "The canonical SHA-256 seen at their first download, to compare with another run:",
            "",
            "| trial | AMC canonical sha256 | ASF canonical sha256 |",
            "|---|---|---|",
            *(
                f"| {trial} | `{status.get('amc_canonical_sha256')}` | "
                f"`{status.get('asf_canonical_sha256')}` |"
                for trial, status in unverified.items()
            ),
            "",
        ]
    return lines


def versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_state(repo: Path) -> dict:
    def run(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=repo, capture_output=True, text=True, timeout=30
        ).stdout.strip()

    try:
        commit = run("rev-parse", "HEAD")
        dirty = bool(run("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit or None, "dirty": dirty if commit else None}


def config_hash(config: Mapping) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()


def read_benchmarks(paths: Iterable[Path]) -> dict[str, dict]:
    """Snakemake ``benchmark:`` TSVs → {job: {s, max_rss_mb}}."""
    out = {}
    for path in sorted(paths):
        lines = path.read_text().splitlines()
        if len(lines) < 2:
            continue
        head, values = lines[0].split("\t"), lines[1].split("\t")
        row = dict(zip(head, values))
        out[str(path)] = {
            "s": float(row.get("s", "nan")),
            "max_rss_mb": float(row.get("max_rss", "nan") or "nan"),
        }
    return out


def build_provenance(
    *, repo: Path, config: Mapping, status_files: Iterable[Path], benchmark_files: Iterable[Path]
) -> dict:
    data = {}
    for path in status_files:
        entry = json.loads(Path(path).read_text())
        data[entry["trial"]] = {
            k: entry.get(k)
            for k in (
                "status",
                "validated_by",
                "amc_canonical_sha256",
                "asf_canonical_sha256",
                "frames",
                "fetched_from",
                "looked_at",
                "reason",
            )
        }
    bench = read_benchmarks(Path(p) for p in benchmark_files)
    return {
        "git": git_state(repo),
        "config": config,
        "config_sha256": config_hash(config),
        "seeds": config.get("training", {}).get("seeds"),
        "versions": versions(),
        "data": data,
        "benchmarks": bench,
        "benchmark_total_s": sum(b["s"] for b in bench.values() if not math.isnan(b["s"])),
    }


def provenance_section(prov: Mapping) -> list[str]:
    v = prov["versions"]
    git = prov["git"]
    return [
        "## Provenance",
        "",
        f"- git commit `{git.get('commit')}`"
        + (" (working tree had uncommitted changes)" if git.get("dirty") else ""),
        f"- config sha256 `{prov['config_sha256'][:16]}…`, seeds {prov['seeds']}",
        "- software: " + ", ".join(f"{k} {val}" for k, val in v.items()),
        f"- summed job time (Snakemake benchmarks): {prov['benchmark_total_s']:.0f} s over {len(prov['benchmarks'])} jobs",
        "",
    ]


def iiib_section(walk: dict) -> list[str]:
    ours = (
        {
            "mse": walk["mse"],
            "sd": walk["sd"],
            "seed_spread": walk.get("seed_spread"),
            "seeds": walk.get("seeds"),
        }
        if walk.get("mse") is not None
        else None
    )
    return [
        "## Section III-B: AE-DMP on walking",
        "",
        "| claim | paper | ours | verdict |",
        "|---|---|---|---|",
        claim_row(
            "joint-space MSE of AE-DMP on walking",
            paper.WALKING_IIIB,
            ours,
            f"eval trial {walk.get('eval_trial')}",
        ),
        "",
    ]


#: Table II's joints per case, in the paper's order (the names of ``imputation.CASES``).
TABLE2_JOINTS = {case: list(names.values()) for case, names in CASES.items()}
#: The reading REPORT.md heads Table II with, and why (decided by the paper's text).
TABLE2_HEADLINE = "in_sample"
TABLE2_HEADLINE_REASON = (
    'III-D says only that four joints were removed from the data "to generate two time sequences of '
    'testing data": it names no second training set and no trial left out, and the only walking model the '
    "paper trains is III-B's, on all 21 sequences; so by the text the test sequences are among the "
    "autoencoder's training sequences. The held-out reading (every trial left out in turn) is the check "
    "that the imputation generalises. The headline is chosen from the text, not from the scores."
)


def table2_section(readings: dict) -> list[str]:
    """Table II under both readings side by side (``results/metrics/table2_readings.json``),
    a verdict per reading against the paper's value, each with its n."""
    rows = readings["rows"]
    by = {(r["reading"], r["case"], r["joint"]): r for r in rows}
    present = [g for g in READINGS if any(r["reading"] == g for r in rows)]
    label = {g: g.replace("_", " ") for g in present}
    lines = [
        "## Table II: missing-joint imputation, in sample and held out (MSE ± SD, rad²)",
        "",
        f"Headline reading: **{label.get(TABLE2_HEADLINE, TABLE2_HEADLINE)}**. {TABLE2_HEADLINE_REASON}",
        "",
        f"Test data: {readings.get('note', '')} Ours: mean ± SD over the n (test trial, seed) units of "
        "the unit's MSE; the paper's ± is its SD over frames. Verdict: ratio of our mean to the paper's "
        "MSE (the joint set: the mean of its four joints' MSEs).",
        "",
        "| case | joint (channel) | paper | "
        + " | ".join(f"{label[g]}: ours (n) | {label[g]}: verdict" for g in present)
        + " |",
        "|---|---|---|" + "---|---|" * len(present),
    ]
    for case, joints in TABLE2_JOINTS.items():
        for joint in [*joints, ALL_JOINTS]:
            first = next((by[(g, case, joint)] for g in present if (g, case, joint) in by), None)
            if first is None:
                continue
            name = f"{joint} (`{first['channel']}`)" if first["channel"] else f"**{joint}**"
            paper_cell = fmt(first["paper_mse"]) + (
                f" ± {fmt(first['paper_sd'])}" if first["paper_sd"] is not None else ""
            )
            cells = []
            for g in present:
                r = by[(g, case, joint)]
                cells.append(
                    f"{fmt(r['dae_mse'])} ± {fmt(r['dae_sd'])} ({r['n']}) | {verdict(r['dae_mse'], r['paper_mse'])}"
                )
            lines.append(
                f"| {case.replace('_', ' ')} | {name} | {paper_cell} | " + " | ".join(cells) + " |"
            )
    lines += [
        "",
        "Reference imputers on the same units (the joint set; mean ± SD over test trials, one value each):",
        "",
        "| case | reading | n (DAE) | DAE | channel mean | PCA, least squares | PCA, iterative |",
        "|---|---|---|---|---|---|---|",
    ]
    for case in TABLE2_JOINTS:
        for g in present:
            r = by.get((g, case, ALL_JOINTS))
            if r is None:
                continue
            lines.append(
                f"| {case.replace('_', ' ')} | {label[g]} | {r['n_folds']} × {r['n_seeds']} | "
                + " | ".join(
                    f"{fmt(r[f'{m}_mse'])} ± {fmt(r[f'{m}_sd'])}"
                    for m in ("dae", "mean", "pca_lstsq", "pca_iterative")
                )
                + " |"
            )
    return lines + [""]


def missing_section_section(ms: dict, generalisation: Mapping | None = None) -> list[str]:
    """III-E. In sample: the test trial's fill against the paper. Held out: the single
    trial's numbers (Fig 10's trial, no verdict: one trial is no evidence), then the verdict
    over every fold × seed of the generalisation stage (:func:`iiie_heldout_lines`)."""
    reading = ms.get("reading", "held_out").replace("_", " ")
    held_out = ms.get("reading", "held_out") == "held_out"
    lines = [
        f"## Section III-E: missing section, {reading} (first 10 frames observed, last 60 filled)",
        "",
        f"Test data: {ms.get('test_data_note', '')}. Method: {ms.get('method', '')}",
        "",
        "| model | MSE ± SD (rad²) | verdict vs paper |",
        "|---|---|---|",
        f"| paper (AE-DMP) | {fmt(paper.MISSING_SECTION[0])} ± {fmt(paper.MISSING_SECTION[1])} | |",
        f"| AE-DMP (ours) | {_ours({**ms['aedmp'], 'seeds': ms.get('seeds')})} | "
        + (
            "one trial: see the verdict over every fold below |"
            if held_out
            else f"{verdict(ms['aedmp']['mse'], paper.MISSING_SECTION[0])} |"
        ),
    ]
    for name, b in ms.get("baselines", {}).items():
        lines.append(
            f"| {name.replace('_', ' ')} (baseline) | {fmt(b['mse'])} ± {fmt(b.get('sd'))} | |"
        )
    lines.append("")
    if held_out:
        lines += iiie_heldout_lines(generalisation or {})
    return lines


#: III-E held out: the methods shown over every fold, as the report names them.
IIIE_LABELS = {
    "aedmp_cv": "AE-DMP, recipe chosen on the fold's training trials",
    "aedmp_nearest_shifted": "AE-DMP, nearest shifted (fixed recipe, as above)",
    "hold_last_pose": "hold last pose (baseline)",
    "joint_dmp": "joint-space DMP continuation (baseline)",
    "nearest_copy": "nearest training copy (baseline)",
}


def iiie_heldout_lines(gen: Mapping) -> list[str]:
    """III-E held out over every fold × seed (``results/tables/missing_section_unseen.csv``):
    AE-DMP with the fill recipe picked per fold by leave-one-out cross-validation on that
    fold's training trials, against the baselines, by :func:`fold_verdict`."""
    from aedmp.experiments.generalisation import verdict_words

    missing = gen.get("missing", {})
    vv = gen.get("verdicts", {}).get("iiie_heldout", {})
    if not vv:
        return [
            "III-E held out over every fold: not run (no generalisation stage), so no held-out "
            "verdict is given.",
            "",
        ]
    lines = []
    for movement, per in vv.items():
        methods = missing[movement]
        ours = methods["aedmp_cv"]
        recipes = Counter(gen.get("missing_recipes", {}).get(movement, {}).values())
        n_folds = ours.get("n_folds", len(ours["per_fold"]))
        n_seeds = len(gen.get("fold_seeds") or [])
        lines += [
            f"III-E held out over every fold ({movement}; `results/tables/missing_section_unseen.csv`): "
            f"{n_folds} leave-one-trial-out folds × {n_seeds} fold-model "
            f"seed{'s' if n_seeds != 1 else ''}; in each fold the fill "
            "recipe is chosen by leave-one-out cross-validation over that fold's training trials "
            "only, then applied to the held-out trial (chosen: "
            + ", ".join(f"{r.replace('_', ' ')} in {c}" for r, c in recipes.most_common())
            + ").",
            "",
            "| method | mean over folds (rad²) | median [min, max] over folds | verdict vs paper "
            "| AE-DMP (chosen recipe) against it |",
            "|---|---|---|---|---|",
        ]
        for method, label in IIIE_LABELS.items():
            if method not in methods:
                continue
            values = sorted(methods[method]["per_fold"].values())
            median = statistics.median(values)
            paper_word = (
                verdict(methods[method]["mse"], paper.MISSING_SECTION[0])
                if method == "aedmp_cv" and movement == "walking"
                else ""
            )
            against = (
                verdict_words(per[method])
                if method in per
                else ("(ours)" if method == "aedmp_cv" else "–")
            )
            lines.append(
                f"| {label} | {fmt(methods[method]['mse'])} | {fmt(median)} "
                f"[{fmt(values[0])}, {fmt(values[-1])}] | {paper_word} | {against} |"
            )
        lines.append("")
    return lines


def generation_section(gen: dict) -> list[str]:
    seed0 = gen["per_seed"][str(gen.get("figure_seed", 0))]
    ref = seed0["reference"]
    lines = [
        "## Section III-C: novel motion generation (sparse AE-DMP, walking + jogging)",
        "",
        "The paper could not evaluate this numerically; we measure its claim that the generated motion keeps "
        "walking's rhythm while its posture moves to jogging.",
        "",
        f"- latent unit classes (seed {gen.get('figure_seed', 0)}): {seed0['unit_classes']}; generating unit "
        f"{seed0['generating_unit']}"
        + (
            f" (fallback: {seed0.get('generating_unit_rule')})"
            if seed0.get("generating_unit_fallback")
            else ""
        ),
        f"- stride period: walking {ref['walking_stride_period_s']['mean']:.3f} s, jogging {ref['jogging_stride_period_s']['mean']:.3f} s",
        "",
        "| step | unit level α (0 = walking, 1 = jogging) | stride period (s) | posture: fraction of the way walk → jog |",
        "|---|---|---|---|",
    ]
    for i, step in enumerate(gen["across_seeds"]["steps"]):
        lines.append(
            f"| {i} | {step['alpha']:.2f} | {step['stride_period_s']['mean']:.3f} ± {step['stride_period_s']['sd']:.3f} | "
            f"{step['fraction_walk_to_jog']['mean']:.3f} ± {step['fraction_walk_to_jog']['sd']:.3f} |"
        )
    last = gen["across_seeds"]["steps"][-1]
    walk_p, jog_p = ref["walking_stride_period_s"]["mean"], ref["jogging_stride_period_s"]["mean"]
    keeps_rhythm = abs(last["stride_period_s"]["mean"] - walk_p) < abs(
        last["stride_period_s"]["mean"] - jog_p
    )
    moves = last["fraction_walk_to_jog"]["mean"] > 0.5
    lines += [
        "",
        f"Verdict: rhythm kept (closer to walking's period): **{'holds' if keeps_rhythm else 'fails'}**; "
        f"posture moves past half-way to jogging: **{'holds' if moves else 'fails'}**.",
        "",
    ]
    return lines


def goal_change_section(goal: dict) -> list[str]:
    lines = [
        "## Section III-F: changing the goal attractor (punching)",
        "",
        f"{goal.get('note', '')}",
        "",
        "| seed | max end-point distance to shifted goal | end point follows the offset (shift ratio) | max jerk ratio (joint space) vs unshifted |",
        "|---|---|---|---|",
    ]
    for seed, s in goal["per_seed"].items():
        ratios = [
            o["shift_ratio"] for o in s["per_offset"] if o.get("shift_ratio") is not None
        ]  # undefined at offset 0
        lines.append(
            f"| {seed} | {s['end_distance_max']:.3f} | {min(ratios):.3f}–{max(ratios):.3f} | {s['msj_joint_ratio_max']:.2f} |"
        )
    return lines + [""]


def fig5_section(smooth: dict) -> list[str]:
    return [
        "## Fig 5: smoothness of the kicking latent trajectory",
        "",
        f"Mean squared jerk of the encoder latent: AE-DMP {smooth['aedmp']['mean_squared_jerk']:.3g}, non-integrated "
        f"{smooth['noninteg']['mean_squared_jerk']:.3g} (ratio {smooth['ratio_noninteg_over_aedmp']:.2f}); claim "
        f"'integrated is smoother': **{'holds' if smooth['aedmp_smoother'] else 'fails'}**.",
        "",
    ]


def glitches_section(summary: dict) -> list[str]:
    """Tracking glitches of the data (``results/metrics/glitches.json``, from the
    find_glitches rule): how many, where, and the threshold beside the percentiles of the
    angular-speed distribution it was chosen against."""
    pct = summary["speed_percentiles_deg_s"]
    glitches = summary["glitches"]
    repair = summary["repair"]
    lines = [
        "## Tracking glitches in the data",
        "",
        f"A joint angle that changes faster than **{summary['threshold_deg_s']:.0f} °/s** between consecutive "
        f"120 Hz frames is a tracking glitch (`aedmp.data.glitches`; fast changes at most {summary['max_s']:g} s "
        "apart are one glitch). The threshold comes from the angular-speed distribution of every angle channel "
        f"of every trial of the config ({pct['n']} per-frame speeds), never from model errors: median "
        f"{pct['p50']:.0f}, 99th percentile {pct['p99']:.0f}, 99.9th {pct['p99.9']:.0f}, 99.99th "
        f"{pct['p99.99']:.0f}, maximum {pct['max']:.0f} °/s; the threshold is "
        f"{summary['threshold_over_p99_9']:.1f}× the 99.9th percentile.",
        "",
    ]
    if not glitches:
        return lines + [f"No glitch in the {len(summary['trials_searched'])} trials searched.", ""]
    per_trial = ", ".join(f"{t} ({n})" for t, n in summary["per_trial"].items())
    per_channel = ", ".join(f"`{c}` ({n})" for c, n in summary["per_channel"].items())
    lines += [
        f"**{len(glitches)} glitches** in {len(summary['per_trial'])} of {len(summary['trials_searched'])} "
        f"trials: {per_trial}; by channel: {per_channel}. Every one is in `results/data/glitches.csv`:",
        "",
        "| trial | channel | frames (120 Hz) | size (°) | fastest change (°/s) |",
        "|---|---|---|---|---|",
        *(
            f"| {g['trial']} | `{g['channel']}` | {g['first_frame']}–{g['last_frame']} | "
            f"{g['size_deg']:.0f} | {g['speed_deg_s']:.0f} |"
            for g in glitches
        ),
        "",
        "The datasets above use the data "
        + (
            "as CMU has it (`preprocess.glitch_repair: none`, the paper's data)."
            if repair == "none"
            else f"with every glitch repaired (`preprocess.glitch_repair: {repair}`)."
        ),
        "",
    ]
    return lines


def glitch_repair_section(study: dict) -> list[str]:
    """Table I raw and repaired (``results/metrics/glitch_repair.json``): a line per movement."""
    names = {"aedmp": "AE-DMP", "noninteg": "non-integrated", "dmp": "DMP", "pca_dmp": "PCA-DMP"}
    lines = [
        "### Table I with the glitches repaired",
        "",
        f"The same reading ({study['protocol']}), models and settings on the data as CMU has it (raw, the "
        "paper's data) and with every glitch bridged by interpolation (repaired); MSE in rad², and the share "
        "of it on the repaired channels (`results/tables/glitch_repair.csv`):",
        "",
    ]
    for entry in study["movements"]:
        channels = ", ".join(f"`{c}`" for c in entry.get("repaired_channels", [])) or "none"
        parts = [
            f"{names.get(model, model)} {fmt(m['raw'])} ({m['raw_share']:.0%}) → {fmt(m['repaired'])} "
            f"({m['repaired_share']:.0%}; paper {fmt(m['paper'])})"
            for model, m in entry["models"].items()
        ]
        lines.append(
            f"- **{entry['movement']}** (repaired channels {channels}): " + "; ".join(parts) + "."
        )
    return lines + [""]


def protocols_section(study: dict) -> list[str]:
    """Which reading of III-B reproduces the paper: per reading, the Table I cells within
    [1/2, 2] of the paper, the paper's orderings that hold and the mean |log10 ratio|."""
    lines = [
        "## Which reading reproduces the paper",
        "",
        "III-B does not say what each movement's models are trained on. Every reading below "
        "uses the same hyper-parameters (`results/tables/table1_protocols.md`); Table I above "
        f"is the `{study['selected']}` reading (config `table1_protocol`, chosen by the paper's "
        "text, not by these numbers).",
        "",
        "| reading | cells within [1/2, 2] | mean abs log10(ours/paper) | paper's ordering AE-DMP < "
        "non-integrated < DMP < PCA-DMP holds | AE-DMP beats the joint-space DMP |",
        "|---|---|---|---|---|",
    ]
    for s in study["summaries"]:
        held = [m for m, ok in s["orderings"].items() if ok]
        beats = [m for m, ok in s["aedmp_beats_dmp"].items() if ok]
        lines.append(
            f"| {s['reading']} | {s['within_2x']} of {s['cells']} | "
            f"{s['mean_abs_log10_ratio']:.2f} | {len(held)} of {len(s['orderings'])} "
            f"({', '.join(held) or 'none'}) | {len(beats)} of {len(s['aedmp_beats_dmp'])} "
            f"({', '.join(beats) or 'none'}) |"
        )
    ranked = sorted(study["summaries"], key=lambda s: s["mean_abs_log10_ratio"])
    if ranked:
        best = ranked[0]
        lines += [
            "",
            f"Closest to the paper: **{best['reading']}** (mean abs log10 ratio "
            f"{best['mean_abs_log10_ratio']:.2f}, {best['within_2x']} of {best['cells']} cells "
            "within [1/2, 2]).",
        ]
    return lines + [""]


def joint_objective_section(study: dict) -> list[str]:
    """Eq. 9 with and without the masking noise of eq. 2: both readings' errors in sample
    and held out, which scores better (n stated), and the reading the workflow trains."""
    label = {"aedmp": "AE-DMP", "aedmp_nolambda": "AE-DMP (λ = 0)"}
    n_seeds, n_fold_seeds = len(study["seeds"]), len(study["fold_seeds"])
    lines = [
        "## Eq. 9: joint training with or without masking noise",
        "",
        'The AE-DMP objective is "rewritten from (2) and (8)"; (2) is the denoising objective. '
        "`masked`: eq. 9 with the masking noise of eq. 2 on the encoder's input (a fresh mask "
        "per frame and epoch, first layer unscaled; evaluated as at test time, scaled by 1 − p). "
        "`unmasked`: the autoencoder as at test time during joint training. Every model of the "
        f"workflow is trained `{study['default']}` (config `training.finetune_masking`, chosen by "
        "the paper's text, not by these numbers); the other reading's models start from the same "
        "pre-trained autoencoders (`results/tables/joint_objective.csv`). MSE in rad²; in sample: "
        f"Table I's evaluation (`{study['table1_protocol']}`), mean over n = {n_seeds} seed(s); "
        "held out: the generalisation folds (leave one trial out), mean over folds of the "
        f"seed means (n = {n_fold_seeds} fold seed(s)), exact two-sided sign test over folds.",
        "",
        "| movement | model | in sample masked | in sample unmasked | better in sample | "
        "held out masked | held out unmasked | folds where masked is lower | sign test p |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in study["comparisons"]:
        ins, held = c["in_sample"], c.get("heldout")
        held_cells = (
            f"{fmt(held['masked'])} | {fmt(held['unmasked'])} | "
            f"{held['masked_lower_in_folds']} of {held['n_folds']} | {held['sign_test_p']:.2g}"
            if held
            else "– | – | – | –"
        )
        lines.append(
            f"| {c['movement']} | {label.get(c['model'], c['model'])} | {fmt(ins['masked'])} | "
            f"{fmt(ins['unmasked'])} | {ins['better']} | {held_cells} |"
        )
    aedmp = [c for c in study["comparisons"] if c["model"] == "aedmp"]
    if aedmp:
        wins = sum(1 for c in aedmp if c["in_sample"]["better"] == "masked")
        lines += [
            "",
            f"In sample, AE-DMP scores better `masked` in {wins} of {len(aedmp)} movements "
            f"(seed means, n = {n_seeds} seed(s) each).",
        ]
        for c in aedmp:
            held = c.get("heldout")
            if held:
                lines.append(
                    f"Held out ({c['movement']}): `{held['better']}` has the lower mean; masked "
                    f"is lower in {held['masked_lower_in_folds']} of {held['n_folds']} folds "
                    f"(sign test p = {held['sign_test_p']:.2g}, n = {held['n_folds']} folds × "
                    f"{held['n_fold_seeds']} seed(s))."
                )
    return lines + [""]


def capacity_section(capacity: dict) -> list[str]:
    """How many walking sequences a small AE-DMP holds at the paper's error."""
    walking = paper.TABLE1["walking"]["aedmp"][0]
    lines = [
        "## Capacity: reconstruction error against training sequences and latent size (walking)",
        "",
        f"Paper's AE-DMP walking error: {fmt(walking)} rad². Error of each model on its own "
        "training sequences (`results/tables/capacity.csv`).",
        "",
        "| latent | training sequences | AE-DMP | autoencoder alone | AE-DMP at the paper's error? |",
        "|---|---|---|---|---|",
    ]
    for point in sorted(capacity["points"], key=lambda q: (q["latent"], q["n_sequences"])):
        aedmp, alone = point["models"]["aedmp"], point["models"]["autoencoder"]
        lines.append(
            f"| {point['latent']} | {point['n_sequences']} | {fmt(aedmp['mse'])} ± "
            f"{fmt(aedmp['seed_spread'])} | {fmt(alone['mse'])} ± {fmt(alone['seed_spread'])} | "
            f"{verdict(aedmp['mse'], walking)} |"
        )
    return lines + [""]


#: Model names of the generalisation tables as the report writes them (held out: the
#: joint-space DMP fitted to the held-out trial is a per-trial fit, not a generalisation).
GENERALISATION_LABELS = HELDOUT_LABELS
#: The goal changes' joint-space DMP is sent to another goal: it does generalise.
GOAL_LABELS = {**GENERALISATION_LABELS, "dmp": "joint-space DMP"}


def _ratio(ours: float | None, theirs: float | None) -> str:
    if ours is None or not theirs:
        return "–"
    return f"{ours / theirs:.2f}"


def _fold_word(verdict: Mapping | None, missing: str = "–") -> str:
    """A held-out verdict with its n and its test (:func:`verdict_words`)."""
    from aedmp.experiments.generalisation import verdict_words

    return verdict_words(verdict) if verdict else missing


#: How every held-out verdict of the report is reached (aedmp.experiments.generalisation.fold_verdict).
FOLD_VERDICT_RULE = (
    "Every held-out verdict compares two models fold by fold on the seed-mean error of each "
    "fold: *holds* = lower in more folds with an exact two-sided sign test p ≤ α and a 95 % "
    "bootstrap interval over folds of the geometric-mean error ratio below 1, *fails* = the "
    "mirror image, *inconclusive* otherwise; each verdict states its folds, seeds, p and ratio "
    "[interval] (`results/tables/heldout_verdicts.csv`)."
)


def vaedmp_generalisation_table(gen: Mapping) -> list[str]:
    """VAE-DMP against AE-DMP and the joint-space DMP on the held-out folds and the goal
    changes at fraction 1, from ``verdicts.vaedmp`` of the generalisation summary."""
    vv = gen.get("verdicts", {}).get("vaedmp", {})
    if not (vv.get("heldout") or vv.get("goal")):
        return []
    from aedmp.experiments.generalisation import GOAL_MEASURES

    names = dict(GOAL_MEASURES)
    lines = [
        "",
        'VAE-DMP (section "VAE-DMP") on the same folds, by the same fit (posterior-mean encoding, '
        "least squares, refinement through the frozen decoder), and on the same goal changes at "
        "fraction 1 (Table I's VAE-DMP models; latent goal = posterior mean of the target pose), "
        "against AE-DMP and the joint-space DMP (held out: the per-trial DMP fit, which sees the "
        "held-out trial); lower is better. " + FOLD_VERDICT_RULE,
        "",
        "| movement | measure | VAE-DMP | AE-DMP | VAE-DMP / AE-DMP | VAE-DMP lower than AE-DMP? "
        "| joint-space DMP (held out: per-trial fit) | VAE-DMP lower than it? |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for movement, per in vv.get("heldout", {}).items():
        a, d = per.get("aedmp"), per.get("dmp")
        ours = (a or d or {}).get("ours")
        sd = gen.get("heldout", {}).get(movement, {}).get("vaedmp", {}).get("sd_over_folds")
        lines.append(
            f"| {movement} | held-out MSE (rad², ± SD over folds) | {fmt(ours)} ± {fmt(sd)} | "
            f"{fmt(a['theirs']) if a else '–'} | {_ratio(ours, a['theirs'] if a else None)} | "
            f"{_fold_word(a)} | {fmt(d['theirs']) if d else '–'} | {_fold_word(d)} |"
        )
    for movement, measures in vv.get("goal", {}).items():
        for measure, per in measures.items():
            a, d = per.get("aedmp"), per.get("dmp")
            ours = (a or d or {}).get("ours")
            if ours is None:
                continue
            cells = [f"{ours:.3g}"]
            cells += (
                [f"{a['theirs']:.3g}", _ratio(ours, a["theirs"]), a["verdict"]] if a else ["–"] * 3
            )
            cells += [f"{d['theirs']:.3g}", d["verdict"]] if d else ["–"] * 2
            lines.append(f"| {movement} | {names[measure]} | " + " | ".join(cells) + " |")
    return lines


def vaedmp_generalisation_sentences(gen: Mapping) -> list[str]:
    """Where VAE-DMP stands against AE-DMP and the joint-space DMP on the held-out and goal
    measures, in sentences (``gen``: what vaedmp_summary copies from the generalisation
    summary: ``heldout`` and ``verdicts``, VAE-DMP's own)."""
    vv = gen.get("verdicts", {})
    held, goal = vv.get("heldout", {}), vv.get("goal", {})
    if not (held or goal):
        return []
    from aedmp.experiments.generalisation import GOAL_MEASURES

    names = dict(GOAL_MEASURES)
    parts = []
    for movement, per in held.items():
        a, d = per.get("aedmp"), per.get("dmp")
        if not (a and d):
            continue
        parts.append(
            f"{movement} {fmt(a['ours'])} rad², {_ratio(a['ours'], a['theirs'])}× AE-DMP's "
            f"{fmt(a['theirs'])} (VAE-DMP against it: {_fold_word(a)}) and "
            f"{_ratio(d['ours'], d['theirs'])}× the per-trial DMP fit's (no generalisation) "
            f"{fmt(d['theirs'])} ({_fold_word(d)})"
        )
    lines = [
        "",
        'Generalisation (section "Does AE-DMP generalise better?", the same folds and goal changes '
        "as AE-DMP):",
    ]
    if parts:
        lines[-1] += (
            " held out (leave one trial out, `results/tables/heldout.csv`), VAE-DMP "
            + "; ".join(parts)
            + "."
        )
    for movement, measures in goal.items():
        lower = {
            other: [
                m for m, per in measures.items() if per.get(other, {}).get("verdict") == "holds"
            ]
            for other in ("aedmp", "dmp")
        }
        n = len(measures)
        lines += [
            "",
            f"Goal changes at fraction 1 ({movement}, `results/tables/goal_generalisation.csv`): "
            f"VAE-DMP lower than AE-DMP in {len(lower['aedmp'])} of {n} measures"
            + (f" ({', '.join(names[m] for m in lower['aedmp'])})" if lower["aedmp"] else "")
            + f", lower than the joint-space DMP in {len(lower['dmp'])} of {n}"
            + (f" ({', '.join(names[m] for m in lower['dmp'])})" if lower["dmp"] else "")
            + ".",
        ]
    return lines


def generalisation_section(gen: dict) -> list[str]:
    """Does AE-DMP generalise better? One verdict per measure, from the generalisation tables."""
    v = gen.get("verdicts", {})
    labels = {k: GENERALISATION_LABELS[k] for k in GENERALISATION_LABELS if k != "aedmp"}
    goal_labels = GOAL_LABELS
    lines = [
        "## Does AE-DMP generalise better?",
        "",
        "Leave one trial out (`results/tables/heldout.csv`): every model of a fold trained on the "
        f"other trials only (fold seeds {gen.get('fold_seeds')}); a fold's error is the mean "
        "over its seeds, the spread is over folds. The per-trial DMP fit sees the held-out "
        "trial itself (a reference, no generalisation); the two training-weight joint-space "
        "DMPs get only the trial's start and goal. "
        + FOLD_VERDICT_RULE
        + " α = "
        + f"{gen.get('settings', {}).get('verdict', {}).get('verdict_alpha', 0.05)}.",
        "",
        "| movement | model | held-out MSE ± SD over folds (rad²) | AE-DMP against it |",
        "|---|---|---|---|",
    ]
    for movement, models in gen.get("heldout", {}).items():
        for model, s in models.items():
            word = _fold_word(v.get("heldout", {}).get(movement, {}).get(model), "(ours)")
            lines.append(
                f"| {movement} | {labels.get(model, 'AE-DMP' if model == 'aedmp' else model)} | "
                f"{fmt(s['mse'])} ± {fmt(s['sd_over_folds'])} | {word} |"
            )
    lines += [
        "",
        "Goal changes at fraction 1 (`results/tables/goal_generalisation.csv`): AE-DMP against each model, lower is better.",
        "",
    ]
    others = ("dmp", "pca_dmp", "noninteg", "vaedmp")
    lines += [
        "| movement | measure | AE-DMP | " + " | ".join(goal_labels[m] for m in others) + " |",
        "|---|---|---|" + "---|" * len(others),
    ]
    from aedmp.experiments.generalisation import GOAL_MEASURES

    names = dict(GOAL_MEASURES)
    for movement, measures in v.get("goal", {}).items():
        for measure, per in measures.items():
            ours = next(iter(per.values()))["ours"] if per else None
            cells = [
                f"{per[m]['theirs']:.3g} (**{per[m]['verdict']}**)" if m in per else "–"
                for m in others
            ]
            lines.append(
                f"| {movement} | {names[measure]} | {ours:.3g} | " + " | ".join(cells) + " |"
            )
    demo = {
        m: next((r for r in rows if r["model"] == "demonstration"), None)
        for m, rows in gen.get("goal", {}).items()
    }
    for movement, r in demo.items():
        if r:
            lines.append(
                f"\nThe {movement} demonstrations themselves: skating {r['skating_cm_s']:.3g} cm/s, "
                f"mean squared jerk {r['msj']:.3g}, no penetration, zero distance to the training poses."
            )
    lines += vaedmp_generalisation_table(gen)
    lines += [
        "",
        "Missing section of an unseen trial (first 10 frames observed, 60 filled; "
        "`results/tables/missing_section_unseen.csv`): AE-DMP's MAP fill against every method, per fold.",
        "",
    ]
    for movement, methods in gen.get("missing", {}).items():
        vm = v.get("missing", {}).get(movement, {})
        lines += [
            f"| {movement}: method | MSE ± SD over folds (rad²) | MAP fill against it |",
            "|---|---|---|",
        ]
        for method, s in sorted(methods.items(), key=lambda kv: kv[1]["mse"]):
            word = _fold_word(vm.get("vs", {}).get(method), "(ours)")
            lines.append(
                f"| {method.replace('_', ' ')} | {fmt(s['mse'])} ± {fmt(s['sd_over_folds'])} | {word} |"
            )
        if vm:
            lines += [
                "",
                f"Target (AE-DMP MAP fill below every other method on {movement}, each by the "
                f"held-out rule): **{'holds' if vm['below_every_baseline'] else 'not shown'}**; "
                "lowest mean: "
                f"{vm['best_method'].replace('_', ' ')} ({fmt(methods[vm['best_method']]['mse'])}).",
            ]
            nearest = methods.get("aedmp_nearest_absolute", {}).get("mse")
            if (
                not vm["below_every_baseline"]
                and "aedmp_mean" in methods
                and nearest is not None
                and nearest < 0.5 * methods["aedmp_mean"]["mse"]
            ):
                lines.append(
                    "Measured reason: the Gaussian prior is one mode over demonstrations that start at "
                    f"different phases of the movement; its mean's recipe (aedmp mean, "
                    f"{fmt(methods['aedmp_mean']['mse'])}) is far from the phase-matched nearest "
                    "demonstration's (aedmp nearest absolute, "
                    f"{fmt(nearest)}), and 10 observed "
                    "frames (a seventh of the movement) leave most forcing weights to the prior."
                )
        lines.append("")
    strengths = gen.get("missing_strengths", {})
    for movement, per in strengths.items():
        chosen = per.get("aedmp_map", {})
        if chosen:
            lines.append(
                f"\nPrior strengths chosen by cross-validation on the training trials ({movement}, AE-DMP): "
                + ", ".join(f"{f}: {b}" for f, b in chosen.items())
            )
    return lines + [""]


def vaedmp_section(summary: dict) -> list[str]:
    """VAE-DMP (aedmp.models.vaedmp) against AE-DMP: Table I under every reading, samples
    of the Gaussian movement prior, and III-E with its predictive band."""
    lines = [
        "## VAE-DMP: the probabilistic AE-DMP of the paper's conclusion",
        "",
        "Our construction (`aedmp.models.vaedmp`; config `vaedmp`): AE-DMP with a Gaussian latent, "
        "loss = decoded-rollout reconstruction + β KL + λ forcing residual. Table I error (rad²) of "
        "VAE-DMP beside AE-DMP and the joint-space DMP, every reading "
        "(`results/tables/table1_protocols.csv`):",
        "",
        "| reading | movement | AE-DMP | VAE-DMP | VAE-DMP / AE-DMP | DMP |",
        "|---|---|---|---|---|---|",
    ]
    cells = {(r["protocol"], r["movement"], r["model"]): r for r in summary["table1"]}
    ratios = []
    for reading, movement in dict.fromkeys(
        (r["protocol"], r["movement"]) for r in summary["table1"]
    ):
        a, v = cells.get((reading, movement, "aedmp")), cells.get((reading, movement, "vaedmp"))
        d = cells.get((reading, movement, "dmp"))
        if not (a and v):
            continue
        ratio = v["mse"] / a["mse"] if a["mse"] > 0 else math.nan
        ratios.append(ratio)
        lines.append(
            f"| {reading} | {movement} | {fmt(a['mse'])} | {fmt(v['mse'])} | {ratio:.2f} | "
            f"{fmt(d['mse']) if d else '–'} |"
        )
    if ratios:
        finite = [r for r in ratios if math.isfinite(r)]
        lines += [
            "",
            f"VAE-DMP's error is below AE-DMP's in {sum(r < 1 for r in finite)} of {len(finite)} cells; "
            f"median ratio {sorted(finite)[len(finite) // 2]:.2f}.",
        ]
    samples = summary["samples"]
    lines += [
        "",
        f"Movements from a Gaussian prior over the {samples['dataset']} demonstrations' DMP parameters "
        f"(weights, start, initial velocity, goal), {samples['n_samples']} draws per model and seed "
        "(`results/metrics/vaedmp_samples.json`, VAE-DMP's as `results/generated/vaedmp_sample_*.amc`):",
        "",
        "| samples of | nearest training pose (rad, RMS) | foot penetration (mm, mean) | frames "
        "penetrating | mean squared jerk | diversity (rad, RMS between samples) |",
        "|---|---|---|---|---|---|",
    ]
    rows = [("training sequences", samples["training"])] + [
        (paper.MODEL_LABELS.get(k, k.replace("_", " ")), m) for k, m in samples["models"].items()
    ]
    for label, m in rows:
        lines.append(
            f"| {label} | {m['nearest_pose_rad']:.3f} | {1000 * m['foot_penetration_m']:.1f} | "
            f"{m['foot_penetration_frames']:.2f} | {m['jerk']:.3g} | {m['diversity_rad']:.3f} |"
        )
    ms, ae = summary["missing_section"], summary["aedmp_missing_section"]
    per_frame = ms["coverage_per_frame"]
    third = max(len(per_frame) // 3, 1)
    lines += [
        "",
        f"III-E (held out, {ms['n_observed']} frames observed, {ms['n_filled']} filled, method "
        f"{ms['method']}): VAE-DMP fill {fmt(ms['mse'])} ± {fmt(ms['sd'])} rad² against AE-DMP's "
        f"{fmt(ae['mse'])} ± {fmt(ae['sd'])}. With the latent variance ({ms['n_samples']} Monte-Carlo "
        f"draws): mean predictive spread {ms['spread_rad_mean']:.3g} rad, mean width of the "
        f"{100 * ms['band']:.0f} % band {ms['band_width_rad_mean']:.3g} rad; the truth lies inside the "
        f"band in **{100 * ms['coverage']:.1f} %** of the filled (frame, joint) cells (nominal "
        f"{100 * ms['band']:.0f} %; first third of the filled frames "
        f"{100 * sum(per_frame[:third]) / third:.1f} %, last third "
        f"{100 * sum(per_frame[-third:]) / third:.1f} %).",
    ]
    lines += vaedmp_generalisation_sentences(summary.get("generalisation", {}))
    return lines + [""]


def vaedmp_calibration_lines(summary: dict) -> list[str]:
    """VAE-DMP's calibrated III-E band (issue 26): wording and verdicts in
    :func:`aedmp.experiments.vaedmp_calibration.report_lines`."""
    from aedmp.experiments.vaedmp_calibration import report_lines

    return report_lines(summary)


#: The studies of this reproduction beyond the paper: metrics key -> section builder.
STUDY_SECTIONS = {
    "glitches": glitches_section,
    "glitch_repair": glitch_repair_section,
    "missing_section_in_sample": missing_section_section,
    "protocols": protocols_section,
    "capacity": capacity_section,
    "generalisation": generalisation_section,
    "vaedmp": vaedmp_section,
    "vaedmp_calibration": lambda summary: vaedmp_calibration_lines(summary),
    "joint_objective": joint_objective_section,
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
    lines = [
        "# AE-DMP reproduction report",
        "",
        "Generated by the workflow from the metrics files (`aedmp.report`); every number below comes from "
        "`results/metrics/`. Verdicts: ratio ours/paper within [1/2, 2] = reproduced, < 1/2 = better, > 2 = worse.",
        "",
    ]
    lines += provenance_section(provenance) + data_section(availability)
    lines += table1_section(table1_metrics, availability["datasets"], table1_columns(movements))
    lines += iiib_section(walking_iiib)
    for section, value in (
        (fig5_section, fig5),
        (table2_section, table2),
        (
            lambda ms: missing_section_section(ms, (studies or {}).get("generalisation")),
            missing_section,
        ),
        (generation_section, generation),
        (goal_change_section, goal_change),
    ):
        if value:
            lines += section(value)
    for key, value in (studies or {}).items():
        lines += STUDY_SECTIONS[key](value)
    lines += ["## Figures", ""] + [f"- `{f}`" for f in figures] + [""]
    return "\n".join(lines)


#: The sections of REPORT.md that the README's results summary repeats (by heading prefix).
README_SECTIONS = ("## Table I:", "## Which reading reproduces the paper")
# The fuller generated results, copied into docs/studies.md between the same markers: the
# README keeps Table I and the reading verdict so that it stays a five-minute read.
STUDIES_SECTIONS = (
    "## Section III-B",
    "## Fig 5",
    "## Table II",
    "## Section III-E",
    "## Section III-C",
    "## Section III-F",
    "## Tracking glitches",
    "## Capacity",
    "## Does AE-DMP generalise better?",
    "## VAE-DMP",
    "## Eq. 9",
)
README_BEGIN = "<!-- results: generated by `make readme` from results/REPORT.md; do not edit -->"
README_END = "<!-- end of generated results -->"


def report_sections(report: str, prefixes: Sequence[str] = README_SECTIONS) -> str:
    """The level-2 sections of a report whose heading starts with one of ``prefixes``, in
    the report's order, each demoted one level (they sit under the README's own heading)."""
    chunks, keep = [], False
    for line in report.splitlines():
        if line.startswith("## "):
            keep = line.startswith(tuple(prefixes))
        if keep:
            chunks.append("#" + line if line.startswith("#") else line)
    return "\n".join(chunks).strip() + "\n"


def splice_readme(readme: str, block: str) -> str:
    """``readme`` with the text between :data:`README_BEGIN` and :data:`README_END`
    replaced by ``block``; a README without the markers is an error (nothing is guessed)."""
    start, end = readme.find(README_BEGIN), readme.find(README_END)
    if start < 0 or end < start:
        raise ValueError(f"README lacks the markers {README_BEGIN!r} ... {README_END!r}")
    return readme[: start + len(README_BEGIN)] + "\n\n" + block + "\n" + readme[end:]
