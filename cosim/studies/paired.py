"""Paired comparison of two designs on the same motions (or ensemble samples).

Design ``a`` and design ``b`` are scored on the same ``n`` cases (lower is better). The
comparison works on the per-case differences ``d_i = a_i - b_i`` (negative: ``a`` better):

* ``mean_difference``: the mean of ``d``;
* ``ci95``: a percentile bootstrap 95 % interval of that mean (``scipy.stats.bootstrap``,
  ``method="percentile"``, 9999 resamples of the cases, seeded: the same numbers give the same
  interval). The percentile method is used rather than BCa because BCa's jackknife fails on
  the few-case, tied differences a small study produces;
* ``wins_a``: the cases where ``a`` scores lower (``ties``: equal);
* ``p_value``: the two-sided Wilcoxon signed-rank test of ``d`` (``scipy.stats.wilcoxon``,
  zero differences dropped, the exact distribution for small ``n`` without ties); 1.0 when every
  difference is 0 (nothing to test).

``significant`` is the verdict a sentence may state: the interval excludes 0 *and* the Wilcoxon
p-value is below 0.05. Both are asked for because a percentile bootstrap of a handful of cases
is too narrow (four wins out of four give an interval that excludes 0, while the signed-rank
test cannot go below p = 2/16 = 0.125 there). Otherwise there is no significant difference.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

__all__ = ["paired", "RESAMPLES", "ALPHA"]

#: bootstrap resamples (scipy's default)
RESAMPLES = 9999
#: the signed-rank test's level for ``significant``
ALPHA = 0.05


def paired(a: Sequence[float], b: Sequence[float], *, seed: int = 0, resamples: int = RESAMPLES) -> dict:
    """Paired differences of ``a`` against ``b`` and their statistics (module docstring).

    Parameters
    ----------
    a, b : sequence of float
        The two designs' scores on the same cases, in the same order (lower is better).
    seed : int
        Seed of the bootstrap's generator.
    resamples : int
        Bootstrap resamples.

    Returns
    -------
    dict
        ``n``, ``differences`` (a - b per case), ``mean_difference``, ``ci95`` ([low, high]),
        ``wins_a``, ``ties``, ``p_value``, ``significant`` (the interval excludes 0 and p < 0.05).

    Raises
    ------
    ValueError
        Unequal lengths, fewer than 2 cases, or a non-finite score.
    """
    from scipy import stats

    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"a, b: shapes {a.shape} and {b.shape}: expected two sequences of one length")
    if a.size < 2:
        raise ValueError(f"a, b: {a.size} case(s): expected at least 2 for an interval")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("a, b: a non-finite score: expected finite scores (a failed run cannot be compared)")
    d = a - b
    mean = float(np.mean(d))
    if np.all(d == d[0]):  # no spread: every resample has the same mean
        lo = hi = mean
    else:
        res = stats.bootstrap((d,), np.mean, n_resamples=resamples, method="percentile", confidence_level=0.95,
                              vectorized=True, rng=np.random.default_rng(seed))
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    p = 1.0 if np.all(d == 0) else float(stats.wilcoxon(d).pvalue)
    return {"n": int(d.size), "differences": [float(v) for v in d], "mean_difference": mean, "ci95": [lo, hi],
            "wins_a": int(np.sum(d < 0)), "ties": int(np.sum(d == 0)), "p_value": p,
            "significant": bool((lo > 0 or hi < 0) and p < ALPHA)}
