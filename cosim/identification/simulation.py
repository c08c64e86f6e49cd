"""The damper simulated at a record's own sample steps (the C port when a compiler is found,
else the Python classes), and the fit's score."""

from __future__ import annotations

from typing import Optional

import numpy as np

__all__ = ["nrmse", "simulate"]


def compiled_available() -> bool:
    """Whether the C damper series of the compiled backend builds here (a C compiler)."""
    from ..master.backends import compiled

    return compiled.available(compiled._SERIES_STORIES)


def simulate_python(params, v_max_V, dt, x, xd, v) -> np.ndarray:
    """:func:`simulate` by the Python damper classes: the force at each sample [N]."""
    from fmus.damper import mr_damper_models as dm

    d = dm.make_damper(params, v_max_V)
    n = len(x)
    f = np.empty(n)
    xl, xdl, vl, dtl = x.tolist(), xd.tolist(), v.tolist(), dt.tolist()
    for k in range(n):
        f[k] = d.force_N(xl[k], xdl[k], vl[k])
        if k < n - 1:
            d.step(xl[k], xdl[k], vl[k], dtl[k])
    return f


def simulate(params, v_max_V: float, time_s, displacement_m, velocity_m_per_s, voltage_V,
             backend: str = "auto", substeps: Optional[np.ndarray] = None, use_substeps: bool = False) -> np.ndarray:
    """The damper's force over a sampled record, as MRDamper.fmu produces it.

    At each sample ``k`` the force at the state of ``t_k`` for the inputs of sample ``k``, then
    the step over ``t_k+1 - t_k`` with the inputs held (LuGre: exact z update; Bouc-Wen: RK4
    with the per-step sub-step rule and the linear velocity hold). The state starts at zero.

    Parameters
    ----------
    params : LuGreParams or BoucWenParams
        The damper.
    v_max_V : float
        Upper voltage limit [V] (the command is clipped to ``[0, v_max_V]``).
    time_s, displacement_m, velocity_m_per_s, voltage_V : array_like
        The record (times strictly increasing).
    backend : {"auto", "compiled", "python"}
        ``compiled``: the C port (``mrc_damper_series``); ``python``: the classes of
        ``mr_damper_models`` (the reference); ``auto``: compiled when a C compiler is found.
    substeps, use_substeps
        Compiled backend only: Bouc-Wen sub-step counts written (or, with ``use_substeps``,
        used instead of the rule: smooth finite differences), see
        :func:`cosim.master.backends.compiled.damper_series`.

    Returns
    -------
    ndarray
        The force [N] at each sample.

    Raises
    ------
    ValueError
        When the damper cannot be stepped (a velocity too fast for the step, a non-finite state).
    """
    t = np.asarray(time_s, dtype=float)
    dt = np.diff(t)
    x = np.asarray(displacement_m, dtype=float)
    xd = np.asarray(velocity_m_per_s, dtype=float)
    v = np.asarray(voltage_V, dtype=float)
    if backend not in ("auto", "compiled", "python"):
        raise ValueError(f"backend = {backend!r}: must be 'auto', 'compiled' or 'python'")
    if backend == "auto":
        backend = "compiled" if compiled_available() else "python"
    if backend == "python":
        return simulate_python(params, v_max_V, dt, x, xd, v)
    from ..master.backends import compiled

    f, failed, why = compiled.damper_series(params, v_max_V, dt, x, xd, v, substeps, use_substeps)
    if failed:
        raise ValueError(f"the damper could not be simulated at sample {failed} (t = {t[failed - 1]!r} s): {why}")
    return f


def nrmse(measured: np.ndarray, predicted: np.ndarray) -> float:
    """Normalised RMS error ``rms(measured - predicted) / std(measured)``.

    The error as a fraction of the measured force's variation about its mean, so that a load
    cell's offset does not flatter it.

    Parameters
    ----------
    measured, predicted : ndarray
        Equal lengths.

    Returns
    -------
    float
    """
    m = np.asarray(measured, dtype=float)
    p = np.asarray(predicted, dtype=float)
    return float(np.sqrt(np.mean((m - p) ** 2)) / np.std(m))


