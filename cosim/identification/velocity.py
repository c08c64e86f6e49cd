"""The piston velocity of a record derived from its displacement (Savitzky-Golay)."""

from __future__ import annotations

import math

import numpy as np
from scipy import interpolate, signal

__all__ = ["VELOCITY_POLYORDER", "VELOCITY_WINDOW_S", "velocity_from_displacement"]


#: Velocity from displacement: a cubic Savitzky-Golay differentiating filter over a window of
#: this duration (zero phase: a symmetric window). Its gain against the ideal derivative is within
#: 0.3 % up to 50 Hz and 4 % at 100 Hz (the error depends on f * window only; tests check 50 Hz).
VELOCITY_WINDOW_S = 7e-3
VELOCITY_POLYORDER = 3


def is_uniform(t: np.ndarray) -> bool:
    """Whether the sample times are evenly spaced (to the rounding of printed times)."""
    dt = np.diff(t)
    return bool(np.all(np.abs(dt - np.median(dt)) <= 1e-4 * np.median(dt)))  # printed times round


def velocity_window(t: np.ndarray) -> int:
    """Samples of the Savitzky-Golay window on the (median-step) grid: odd, >= polyorder + 2."""
    h = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    n = int(round(VELOCITY_WINDOW_S / h))
    n = max(n, VELOCITY_POLYORDER + 2)
    return n if n % 2 == 1 else n + 1


def velocity_from_displacement(time_s: np.ndarray, displacement_m: np.ndarray) -> np.ndarray:
    """Zero-phase derivative of a sampled displacement [m/s].

    A cubic Savitzky-Golay differentiating filter (:func:`scipy.signal.savgol_filter`,
    ``deriv=1``, ``mode="interp"``: polynomial fits at the ends) over a window of
    :data:`VELOCITY_WINDOW_S` (odd number of samples, at least 5). Uneven timestamps: the
    displacement is first resampled onto a uniform grid at the median step by a cubic spline
    (not-a-knot), differentiated there, and the derivative is interpolated back to the samples
    by a cubic spline.

    Parameters
    ----------
    time_s : ndarray
        Strictly increasing sample times [s].
    displacement_m : ndarray
        Displacement at those times [m].

    Returns
    -------
    ndarray
        Velocity at the sample times [m/s].
    """
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(displacement_m, dtype=float)
    n = velocity_window(t)
    if len(t) < n:
        raise ValueError(f"len(time_s) = {len(t)}: the velocity filter needs at least {n} samples")
    if is_uniform(t):
        h = float(np.median(np.diff(t)))
        return signal.savgol_filter(x, n, VELOCITY_POLYORDER, deriv=1, delta=h, mode="interp")
    h = float(np.median(np.diff(t)))
    m = int(math.floor((t[-1] - t[0]) / h)) + 1
    grid = t[0] + h * np.arange(m)
    xg = interpolate.CubicSpline(t, x)(grid)
    vg = signal.savgol_filter(xg, n, VELOCITY_POLYORDER, deriv=1, delta=h, mode="interp")
    return interpolate.CubicSpline(grid, vg)(t)


