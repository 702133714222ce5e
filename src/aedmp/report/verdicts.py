"""Every verdict of REPORT.md, in one place: ours against the paper, model against model.

Ours against the paper by the ratio r = ours / paper (errors span orders of magnitude, so a
ratio is the fair yardstick): *reproduced* if 1/2 ≤ r ≤ 2, *better* if r < 1/2, *worse* if
r > 2, *not run* when the data or the experiment is missing. Orderings the paper claims
(e.g. "AE-DMP is more accurate than DMP") are checked on our means and marked *holds* or
*fails*; where the gap is smaller than the spread over seeds, *within seed spread*. Held-out
verdicts come from :func:`aedmp.experiments.verdict_statistics.fold_verdict` (its statistics stay
there); :func:`fold_words` writes one as the report states it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

VERDICT_FACTOR = 2.0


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


def ordering_verdict(better: Mapping | None, worse: Mapping | None) -> str:
    """Does the model claimed better have the lower MSE? Uses the seed spread when known."""
    if not better or not worse:
        return "not run"
    gap = worse["mse"] - better["mse"]
    spread = math.hypot(better.get("seed_spread") or 0.0, worse.get("seed_spread") or 0.0)
    if abs(gap) <= spread:
        return "within seed spread"
    return "holds" if gap > 0 else "fails"


def holds(claim: bool) -> str:
    """A yes/no claim measured on our numbers (rhythm kept, smoother, ...)."""
    return "holds" if claim else "fails"


def fold_words(v: Mapping | None, missing: str = "–") -> str:
    """One held-out verdict (a :func:`fold_verdict` result) as the report writes it: word,
    folds lower of n, seeds, sign-test p and the ratio's interval; ``missing`` when none."""
    if not v:
        return missing
    lo, hi = v["ratio_ci95"]
    seeds = v["n_seeds"]
    seed_text = (
        f"{seeds['ours']} seed{'s' if seeds['ours'] != 1 else ''}"
        if seeds["ours"] == seeds["theirs"]
        else f"{seeds['ours']} vs {seeds['theirs']} seeds"
    )
    return (
        f"**{v['verdict']}** (lower in {v['folds_lower']}/{v['n_folds']} folds × {seed_text}, "
        f"sign test p = {v['p_sign']:.2g}; ratio {v['ratio_geomean']:.2f} [{lo:.2f}, {hi:.2f}])"
    )


def ratio(ours: float | None, theirs: float | None) -> str:
    """ours / theirs to two decimals, – when either is missing."""
    if ours is None or not theirs:
        return "–"
    return f"{ours / theirs:.2f}"
