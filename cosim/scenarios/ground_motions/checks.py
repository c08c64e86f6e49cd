"""Units, the errors of a ground-motion file and the argument checks (``ValueError`` naming the
parameter, its value and the rule)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CSV_TIME_STEP_REL_TOL", "GroundMotionError", "GroundMotionFileNotFoundError", "STANDARD_GRAVITY_M_PER_S2",
           "UNIT_FACTORS_TO_M_PER_S2", "check_number"]


STANDARD_GRAVITY_M_PER_S2 = 9.80665
"""Standard gravity g_n [m/s^2] (CGPM 1901, exact by definition); converts records in g."""

UNIT_FACTORS_TO_M_PER_S2 = {
    "g": STANDARD_GRAVITY_M_PER_S2,
    "m/s2": 1.0,
    "cm/s2": 0.01,
}
"""Accepted ``units`` of :func:`read_csv` and the factor that converts each to m/s^2."""

CSV_TIME_STEP_REL_TOL = 1e-3
"""Relative tolerance on the uniformity of CSV time columns (0.1 % of a step).

Loose enough for times printed with rounded digits (e.g. 4 significant digits), tight enough to
reject a missing, doubled or shifted sample, which is off by a whole step.
"""

SNAP_ABS_TOL = 1e-9
"""Sample-index distance [samples] below which a time counts as lying on a record sample.

``k * dt_grid / dt_record`` is off an integer by a few ulps when the grids are commensurate
(e.g. 0.001 s on a record compressed to 0.004 s); snapping makes :meth:`GroundMotion.on_grid`
return the record's samples bit for bit there. Moving a time by 1e-9 samples changes the
interpolated value by at most 1e-9 of one step's increment.
"""

EPS = float(np.finfo(float).eps)


class GroundMotionError(ValueError):
    """A ground-motion file is malformed or cannot be read.

    The message reads ``"<file>:<line>: <what was wrong>; expected <what>"`` (``"<file>: ..."``
    when no line applies, e.g. a missing file). The parts are kept as attributes ``path``,
    ``line`` (1-based, or None), ``problem`` and ``expected`` for programs that report them.
    """

    path: str | None = None
    line: int | None = None
    problem: str = ""
    expected: str = ""


class GroundMotionFileNotFoundError(GroundMotionError, FileNotFoundError):
    """The ground-motion file does not exist (also catchable as ``FileNotFoundError``)."""


# ---------------------------------------------------------------------------------------------
# Argument checks (ValueError naming parameter, value and rule)
# ---------------------------------------------------------------------------------------------


def check_positive(name, value, unit):
    """:func:`check_number` with the rule ``> 0``."""
    return check_number(name, value, unit, "> 0", lambda v: v > 0.0)


def check_nonnegative(name, value, unit):
    """:func:`check_number` with the rule ``>= 0``."""
    return check_number(name, value, unit, ">= 0", lambda v: v >= 0.0)


def check_number(name, value, unit, rule, ok):
    """``value`` as a float, or a one-line ``ValueError`` naming the parameter, the value and the
    rule: the check of every ground-motion parameter (records, random motions, the stochastic
    earthquake model of :mod:`cosim.scenarios.stochastic_motions`).

    Parameters
    ----------
    name : str
        The parameter's name, as the user wrote it.
    value : object
        What was given (a bool is refused: it is not a number here).
    unit : str
        Its unit ("" for none).
    rule : str
        The rule in words, e.g. ``"> 0"``.
    ok : callable
        ``ok(v)`` for the float ``v``: True when the rule holds.

    Returns
    -------
    float
    """
    u = f" {unit}" if unit else ""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} = {value!r}: must be a finite number {rule}{u}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a finite number {rule}{u}") from None
    if not (math.isfinite(v) and ok(v)):
        raise ValueError(f"{name} = {value!r}{u}: must be finite and {rule}")
    return v


def check_finite(name, value):
    """``float(value)``, refused unless it is a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a finite number") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} = {value!r}: must be finite")
    return v


def check_seed(seed):
    """A random generator's seed: an integer >= 0."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(
            f"seed = {seed!r}: must be an integer >= 0 (a fixed seed makes the motion "
            "reproducible bit for bit)")
    return int(seed)


def count_on_grid(duration_s, dt_s):
    """Number of grid points k * dt_s with 0 <= k * dt_s <= duration_s (k = 0, 1, ...).

    A ratio within rounding of an integer counts as that integer, so that e.g. 6.236 s on a
    0.001 s grid has 6237 points whatever the last bits of 6.236 / 0.001.
    """
    ratio = duration_s / dt_s
    return int(math.floor(ratio + SNAP_ABS_TOL + 8.0 * EPS * ratio)) + 1


def check_duration_dt(duration_s, dt_s):
    """``(duration, dt, samples)`` of a generated motion, each checked (at least 2 samples)."""
    dt = check_positive("dt_s", dt_s, "s")
    duration = check_positive("duration_s", duration_s, "s")
    n = count_on_grid(duration, dt)
    if n < 2:
        raise ValueError(f"duration_s = {duration_s!r} s: must be >= dt_s = {dt_s!r} s "
                         "(at least 2 samples)")
    return duration, dt, n


def rms_factor(x, rms):
    """Factor that brings the sample RMS of x to rms (0 if rms is 0)."""
    if rms == 0.0:
        return 0.0
    current = math.sqrt(float(np.mean(x * x)))
    if current == 0.0:  # only if every kept bin was zero: not reachable with Gaussian draws
        raise ValueError("the generated noise is identically zero; cannot scale it to rms")
    return rms / current
