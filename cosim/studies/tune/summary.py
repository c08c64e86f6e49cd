"""A study's summary: the spread over the seeds, the comparisons between designs, the candidates."""

from __future__ import annotations

import json

import numpy as np

from .spec import REFERENCE_DESIGN, StudySpec
from .scores import case_score

__all__ = ["candidates", "comparisons", "motion_labels"]


def spread(values: list) -> dict:
    """Min, median, max and standard deviation of values (over the seeds)."""
    v = np.asarray(values, dtype=float)
    return {"min": float(v.min()), "median": float(np.median(v)), "max": float(v.max()),
            "std": float(v.std(ddof=1)) if v.size > 1 else 0.0}


def motion_labels(spec: StudySpec) -> dict:
    """The motion labels of each set (``summary.json``'s ``motions``).

    Parameters
    ----------
    spec : StudySpec
        The spec.

    Returns
    -------
    dict
        ``{"training": [...], "validation": [...], "test": [...], "ensemble": [...]}``.
    """
    return {"training": [m[0] for m in spec.train], "validation": [m[0] for m in spec.validation],
            "test": [m[0] for m in spec.test], "ensemble": [m[0] for m in spec.ensemble]}


def comparisons(spec: StudySpec, summary: dict) -> list:
    """The paired verdicts (:mod:`cosim.studies.paired`): the tuned :data:`REFERENCE_DESIGN` against
    every other tuned design, on the test motions and on the ensemble samples; the objective
    per case, and beside it the mean over the cases of the peak damper force and of the peak
    inter-story drift of both designs.

    Parameters
    ----------
    spec : StudySpec
        The spec.
    summary : dict
        The study's summary (its ``strategies``).

    Returns
    -------
    list of dict
        ``{"a", "b", "motions", "n", "mean_difference", "ci95", "wins_a", "ties", "p_value",
        "significant", "differences", "peak_force_N": [a, b], "peak_drift_m": [a, b]}``.
    """
    from ..paired import paired

    designs = summary["strategies"]
    if REFERENCE_DESIGN not in designs:
        return []
    out = []
    for phase, cases in (("test", spec.test), ("ensemble", spec.ensemble)):
        if len(cases) < 2:
            continue
        labels = [c[0] for c in cases]
        a = designs[REFERENCE_DESIGN]["tuned"][phase]["motions"]
        for other, e in designs.items():
            b = e["tuned"][phase]["motions"]
            if other == REFERENCE_DESIGN or any(k not in a or k not in b for k in labels):
                continue  # a failed run has no score to pair
            stats = paired([case_score(spec, a[k]) for k in labels], [case_score(spec, b[k]) for k in labels],
                           seed=spec.seeds[0])
            out.append({"a": REFERENCE_DESIGN, "b": other, "motions": phase, **stats,
                        "peak_force_N": [float(np.mean([m[k]["peak_force_N"] for k in labels])) for m in (a, b)],
                        "peak_drift_m": [float(np.mean([m[k]["peak_drift_m"] for k in labels])) for m in (a, b)]})
    return out


def candidates(spec: StudySpec, history: list) -> list:
    """The checkpoints of one optimization that the validation motions choose from: the best
    training design so far at ``candidates`` evenly spaced points of it (after 1/K, 2/K, ...,
    all of its evaluations; repeats dropped). Early stopping by validation: a design the
    optimizer kept refining on the training motions is chosen only if the held-out validation
    motions agree (the defaults are added by the caller: they win if no tuned design beats
    them there).

    Parameters
    ----------
    spec : StudySpec
        The spec (``candidates``).
    history : list
        ``(x, training score)`` of every evaluation of the optimization, in order.

    Returns
    -------
    list
        Optimizer points.
    """
    out, seen = [], set()
    n = len(history)
    for k in range(1, spec.candidates + 1):
        upto = history[:max(1, round(k * n / spec.candidates))]
        best = min(upto, key=lambda r: r[1])[0]
        if json.dumps(best) not in seen:
            seen.add(json.dumps(best))
            out.append(best)
    return out


