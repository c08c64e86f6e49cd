"""One MRDamper over a sampled record in one C call (``mrc_damper_series`` of the compiled
backend's library), for the least-squares fits of ``mr-cosim identify`` (:mod:`cosim.identification`).
"""

from __future__ import annotations

import ctypes
import dataclasses
from typing import Optional

import numpy as np

from .compiled_library import BOUC_WEN, ERR_INPUT, ERR_STATE, ERR_STEP, ERR_TOO_FAST, LUGRE, library

__all__ = ["damper_series"]

#: The library's number of stories used for the damper-only entry point (the damper does not depend on it).
SERIES_STORIES = 3


def damper_series(params, v_max_V: float, dt_s: np.ndarray, displacement_m: np.ndarray,
                  velocity_m_per_s: np.ndarray, voltage_V: np.ndarray, substeps: Optional[np.ndarray] = None,
                  use_substeps: bool = False) -> tuple:
    """One damper over a sampled record in C (``mrc_damper_series``, mrc_loop.h).

    At each sample ``k`` the force at the state of ``t_k`` for the inputs of sample ``k``, then the
    damper's step over ``dt_s[k]`` with those inputs held: MRDamper at a communication step of
    length ``dt_s[k]``, ported from :class:`~fmus.damper.mr_damper_models.LuGreDamper` and
    :class:`~fmus.damper.mr_damper_models.SpencerBoucWenDamper` (linear velocity hold).

    Parameters
    ----------
    params : LuGreParams or BoucWenParams
        The damper.
    v_max_V : float
        Upper voltage limit [V]; the command is clipped to ``[0, v_max_V]``.
    dt_s : ndarray
        ``n - 1`` step lengths [s], each > 0.
    displacement_m, velocity_m_per_s, voltage_V : ndarray
        ``n`` samples of the inputs.
    substeps : ndarray of int64, optional
        ``n - 1`` Bouc-Wen RK4 sub-step counts: written with the rule's counts, or, with
        ``use_substeps``, used instead of the rule (each >= 1).
    use_substeps : bool
        See ``substeps``.

    Returns
    -------
    force_N : ndarray
        ``n`` forces [N] (valid up to the failed sample).
    failed : int
        0, or the 1-based sample at which the run stopped.
    reason : str
        Empty, or why it stopped ("input", "step", "too fast", "state").
    """
    from fmus.damper import mr_damper_models as dm

    lib = library(SERIES_STORIES)
    lugre = isinstance(params, dm.LuGreParams)
    p = np.zeros(14)
    values = [float(getattr(params, f.name)) for f in dataclasses.fields(params)]
    p[:len(values)] = values
    n = len(displacement_m)
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (dt_s, displacement_m, velocity_m_per_s, voltage_V)]
    if len(arrays[0]) != n - 1 or any(len(a) != n for a in arrays[1:]):
        raise ValueError(f"damper_series: dt_s must have n - 1 = {n - 1} entries and the inputs n = {n}")
    if substeps is not None:
        if substeps.dtype != np.int64 or not substeps.flags.c_contiguous or len(substeps) != n - 1:
            raise ValueError("damper_series: substeps must be a contiguous int64 array of n - 1 entries")
        if ctypes.sizeof(ctypes.c_long) != 8:  # pragma: no cover - 64-bit Windows
            raise RuntimeError("damper_series: substeps need a 64-bit C long")
    force = np.zeros(n)
    err = ctypes.c_int(0)
    failed = lib.mrc_damper_series(
        LUGRE if lugre else BOUC_WEN, p.ctypes.data, float(v_max_V), 0.0 if lugre else params.z_bound_m(),
        1, n, *(a.ctypes.data for a in arrays), force.ctypes.data,
        None if substeps is None else substeps.ctypes.data, 1 if use_substeps else 0, ctypes.byref(err))
    reasons = {ERR_INPUT: "input", ERR_STEP: "step", ERR_TOO_FAST: "too fast", ERR_STATE: "state"}
    return force, int(failed), reasons.get(err.value, "")
