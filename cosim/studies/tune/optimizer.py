"""The optimizer of a study: scipy's differential evolution over batches of evaluations."""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

__all__ = ["optimize"]


def optimize(bounds: Sequence[tuple], evaluate_batch: Callable[[list], list], budget: int, population: int,
             seed: int) -> dict:
    """Differential evolution of ``evaluate_batch`` (points -> scores, a whole generation per
    call) over ``bounds``, with exactly ``population * (budget // population)`` evaluations:
    a seeded Latin hypercube of ``population`` points, then ``budget // population - 1``
    generations; no polishing, no early stop (module docstring: ``atol = -inf``, so that scipy's
    convergence test never holds; the count is checked). Returns ``{"x", "score", "evaluations"}``.

    Parameters
    ----------
    bounds : sequence of tuple
        ``(low, high)`` per coordinate.
    evaluate_batch : callable
        Points -> scores, a whole generation per call.
    budget : int
        Evaluations.
    population : int
        Population size (>= 5).
    seed : int
        The optimizer's seed.

    Returns
    -------
    dict
        ``{"x": best point, "score": float, "evaluations": int}``.

    Raises
    ------
    RuntimeError
        If the optimizer made another number of evaluations than ``population * (budget // population)``.
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    dim = len(bounds)
    lo = np.array([b[0] for b in bounds], dtype=float)
    hi = np.array([b[1] for b in bounds], dtype=float)
    init = lo + qmc.LatinHypercube(d=dim, rng=np.random.default_rng([seed, 1])).random(population) * (hi - lo)
    count = [0]

    def func(xs):
        pts = [list(map(float, col)) for col in np.atleast_2d(xs).T] if np.ndim(xs) == 2 else [list(map(float, xs))]
        count[0] += len(pts)
        return np.asarray(evaluate_batch(pts), dtype=float)

    generations = budget // population - 1
    # tol = 0 and atol = -inf: the convergence test std(energies) <= atol + tol |mean| never holds,
    # also for a population collapsed to one score (std 0), which tol = atol = 0 would stop
    res = differential_evolution(func, list(zip(lo, hi)), maxiter=generations, init=init, tol=0.0, atol=-math.inf,
                                 polish=False, updating="deferred", vectorized=True, rng=np.random.default_rng(seed))
    expected = population * (budget // population)
    if count[0] != expected or res.nit != generations:
        raise RuntimeError(f"differential evolution made {count[0]} evaluations in {res.nit} generations "
                           f"({res.message}); expected exactly {expected} in {generations}")
    return {"x": [float(u) for u in res.x], "score": float(res.fun), "evaluations": count[0]}


