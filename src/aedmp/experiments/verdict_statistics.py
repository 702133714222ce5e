"""The statistics of every held-out verdict: the exact sign test over folds and the seeded
bootstrap interval of the geometric-mean error ratio (:func:`fold_verdict`), and how they
are configured (:class:`VerdictSettings`). Numpy and the standard library only, so that a
step that only tests verdicts does not load torch (a test checks)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields

import numpy as np


def from_config(cls, m: Mapping):
    """The settings ``cls`` of the config mapping ``m`` (other keys ignored), each cast to
    its default's type (tuples of floats)."""
    return cls(
        **{
            f.name: tuple(float(v) for v in m[f.name])
            if isinstance(f.default, tuple)
            else type(f.default)(m[f.name])
            for f in fields(cls)
            if f.name in m
        }
    )


@dataclass(frozen=True)
class VerdictSettings:
    """How a held-out claim is tested (config ``generalisation``: ``verdict_alpha``,
    ``bootstrap_samples``, ``bootstrap_seed``)."""

    verdict_alpha: float = 0.05
    bootstrap_samples: int = 10000
    bootstrap_seed: int = 0

    from_mapping = classmethod(from_config)


#: The configuration schema's defaults.
DEFAULT_VERDICT_SETTINGS = VerdictSettings()


def sign_test_p(n_lower: int, n: int) -> float:
    """Exact two-sided sign test: P(a Binomial(n, 1/2) count at least as far from n/2 as
    ``n_lower``), i.e. ``min(1, 2 P(X <= min(k, n - k)))``; 1 for n = 0."""
    if not 0 <= n_lower <= n:
        raise ValueError(f"need 0 <= n_lower <= n, got {n_lower} of {n}")
    if n == 0:
        return 1.0
    k = min(n_lower, n - n_lower)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def _seed_means(values: Mapping[str, float | Sequence[float]]) -> tuple[dict, int]:
    """fold -> mean over its seeds (a number is one seed); and the fewest seeds of a fold."""
    means, n_seeds = {}, []
    for fold, v in values.items():
        arr = np.atleast_1d(np.asarray(v, dtype=np.float64))
        if arr.size == 0:
            raise ValueError(f"fold {fold!r} has no values")
        means[fold] = float(arr.mean())
        n_seeds.append(arr.size)
    return means, min(n_seeds) if n_seeds else 0


def fold_verdict(
    ours: Mapping[str, float | Sequence[float]],
    theirs: Mapping[str, float | Sequence[float]],
    settings: VerdictSettings = DEFAULT_VERDICT_SETTINGS,
) -> dict:
    """Is ``ours`` lower than ``theirs`` on held-out folds? The one rule of every held-out
    claim of the report.

    ``ours``, ``theirs``: fold -> error (a number, or the per-seed errors of that fold's
    models). Per fold the seed mean is compared (the unit of replication is the held-out
    trial; seeds of one fold are not independent evidence). Tests over the n folds both
    have: the exact two-sided sign test of "lower in more folds" (ties dropped) and a
    percentile bootstrap interval (``bootstrap_samples`` resamples of the folds, generator
    seeded with ``bootstrap_seed``) of the geometric-mean ratio ours/theirs.

    ``holds``: lower in most folds with sign-test p <= ``verdict_alpha`` and the interval
    below 1; ``fails``: the mirror image; otherwise ``inconclusive`` (always so for
    n <= 5 folds at alpha 0.05: the smallest two-sided p of 5 folds is 0.0625).
    """
    folds = [f for f in ours if f in theirs]
    if not folds:
        raise ValueError("no fold in common: nothing to compare")
    a, seeds_a = _seed_means({f: ours[f] for f in folds})
    b, seeds_b = _seed_means({f: theirs[f] for f in folds})
    x = np.array([a[f] for f in folds])
    y = np.array([b[f] for f in folds])
    lower, higher = int((x < y).sum()), int((x > y).sum())
    p = sign_test_p(lower, lower + higher)
    ratio, interval = math.nan, (math.nan, math.nan)
    if (x > 0).all() and (y > 0).all():
        log_ratio = np.log(x) - np.log(y)
        ratio = float(np.exp(log_ratio.mean()))
        rng = np.random.default_rng(settings.bootstrap_seed)
        picks = rng.integers(0, len(folds), size=(settings.bootstrap_samples, len(folds)))
        boot = np.exp(log_ratio[picks].mean(axis=1))
        interval = (float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975)))
    alpha = settings.verdict_alpha
    if p <= alpha and lower > higher and interval[1] < 1.0:
        word = "holds"
    elif p <= alpha and higher > lower and interval[0] > 1.0:
        word = "fails"
    else:
        word = "inconclusive"
    return {
        "verdict": word,
        "folds_lower": lower,
        "folds_higher": higher,
        "n_folds": len(folds),
        "n_seeds": {"ours": seeds_a, "theirs": seeds_b},
        "ours": float(x.mean()),
        "theirs": float(y.mean()),
        "ratio_geomean": ratio,
        "ratio_ci95": list(interval),
        "p_sign": p,
        "alpha": alpha,
        "bootstrap_samples": settings.bootstrap_samples,
        "bootstrap_seed": settings.bootstrap_seed,
        "test": "exact two-sided sign test over folds of the seed-mean error; percentile "
        "bootstrap over folds of the geometric-mean ratio",
    }
