"""Controller physics of MRController.fmu: a sampled digital controller for the MR damper.

Three strategies (DESIGN.md sections 1-2), selected by :attr:`ControllerConfig.strategy`:

1. ``STRATEGY_PASSIVE``: a constant voltage (passive-off at 0 V, passive-on at a fixed voltage).
2. ``STRATEGY_ADAPTIVE``: the paper's fully adaptive scheme. The adaptive reference controller
   (paper eqs 9-13, regressor corrected in DESIGN.md sec 2) gives the command force ``fc``; the
   adaptive inverse controller (paper eq 7, corrected) turns ``fc`` into the voltage through the
   identified LuGre model.
3. ``STRATEGY_CLIPPED_OPTIMAL``: Dyke, Spencer, Sain & Carlson (1996): an H2/LQG controller
   designed on the nominal structure gives ``fc``; ``v = Vmax H((fc - f) f)``.
4. ``STRATEGY_LYAPUNOV``: Leitmann (1994), McClamroch & Gavin (1995), in the form of Jansen &
   Dyke (2000): ``v = Vmax H(-s_hat^T P B f)``, ``A^T P + P A = -Q`` on the nominal structure,
   ``s_hat`` the clipped-optimal's Kalman estimate.
5. ``STRATEGY_DECENTRALIZED_BANG_BANG``: McClamroch & Gavin (1995): ``v = Vmax H((x1' + xg') f)``
   (the absolute velocity of floor 1; ``xg'`` from a leaky integral of the measured ``xg''``).
6. ``STRATEGY_MAXIMUM_ENERGY_DISSIPATION``: McClamroch & Gavin (1995): ``v = Vmax H(x1' f)``.
7. ``STRATEGY_MODULATED_HOMOGENEOUS_FRICTION``: Inaudi (1997), in the form of Jansen & Dyke
   (2000): ``v = Vmax H(g |P[x1]| - |f|)``, ``P[x1]`` the stroke at its last local extremum.

The adaptive identification of the damper (paper eqs 4-6: observer of ``z`` and normalised
gradient law) runs in every strategy, on the voltage actually applied.

Sampling (DESIGN.md sec 4). :meth:`MRControllerLaw.step` is called once per communication step
with the measurements sampled at ``t_k``; it returns the voltage ``v_k`` held over
``[t_k, t_k+1)`` and advances every internal state (observer ``z_hat``, estimates, reference
filter ``q``, Kalman filter) to ``t_k+1``. The measured force ``f_k`` was produced with the
previous voltage ``v_k-1``, which is therefore the voltage in the regressor of the
identification error at ``t_k``. The derivations of every discretisation and of the step-size
limits are in ``fmus/controller/README.md``.

Per-step code uses plain Python floats and :mod:`math` (a numpy scalar operation costs ~1 us);
the clipped-optimal strategy uses one small numpy mat-vec. This module never imports pythonfmu.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import operator
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from scipy import linalg

from ..constants import DEFAULT_STEP_S
from ..damper import mr_damper_models as dm
from ..damper.mr_damper_models import physical_from_theta, theta_from_physical  # the one theta map
from ..structure import shear_frame_models as sfm

__all__ = [
    "STRATEGY_PASSIVE",
    "STRATEGY_ADAPTIVE",
    "STRATEGY_CLIPPED_OPTIMAL",
    "STRATEGY_LYAPUNOV",
    "STRATEGY_DECENTRALIZED_BANG_BANG",
    "STRATEGY_MAXIMUM_ENERGY_DISSIPATION",
    "STRATEGY_MODULATED_HOMOGENEOUS_FRICTION",
    "KALMAN_STRATEGIES",
    "STRATEGY_NAMES",
    "STRATEGIES",
    "DESIGN_STEP_S",
    "ControllerConfig",
    "validate_step_size",
    "step_size_limits",
    "theta_from_physical",
    "physical_from_theta",
    "observer_z_step",
    "inverse_voltage",
    "clipped_optimal_voltage",
    "lyapunov_matrix",
    "prior_peak_step",
    "LQGDesign",
    "design_lqg",
    "discretize_kalman",
    "MRControllerLaw",
]

STRATEGY_PASSIVE = 1
STRATEGY_ADAPTIVE = 2
STRATEGY_CLIPPED_OPTIMAL = 3
STRATEGY_LYAPUNOV = 4
STRATEGY_DECENTRALIZED_BANG_BANG = 5
STRATEGY_MAXIMUM_ENERGY_DISSIPATION = 6
STRATEGY_MODULATED_HOMOGENEOUS_FRICTION = 7
#: The strategies by the names scenarios and the command line use -> the FMU's ``strategy``
#: code: the one table (the native header's codes are generated from it, cosim/native.py).
STRATEGIES = {
    "passive": STRATEGY_PASSIVE,
    "adaptive": STRATEGY_ADAPTIVE,
    "clipped-optimal": STRATEGY_CLIPPED_OPTIMAL,
    "lyapunov": STRATEGY_LYAPUNOV,
    "decentralized-bang-bang": STRATEGY_DECENTRALIZED_BANG_BANG,
    "maximum-energy-dissipation": STRATEGY_MAXIMUM_ENERGY_DISSIPATION,
    "modulated-homogeneous-friction": STRATEGY_MODULATED_HOMOGENEOUS_FRICTION,
}
#: The strategies that estimate the structure's state with the clipped-optimal's Kalman filter
#: (floor accelerations and the stroke measured, the force a known input).
KALMAN_STRATEGIES = (STRATEGY_CLIPPED_OPTIMAL, STRATEGY_LYAPUNOV)
#: Strategy code -> name (the FMU's enumeration, as identifiers).
STRATEGY_NAMES = {code: name.replace("-", "_") for name, code in STRATEGIES.items()}

#: The step [s] the defaults below are designed for: the project's default communication step
#: (DESIGN.md sec 4); they satisfy every discrete step-size limit at this step with a margin of 2.
DESIGN_STEP_S = DEFAULT_STEP_S


# --------------------------------------------------------------------------------------------
# defaults derived from the other sub-packages' presets (computed once, at import)
# --------------------------------------------------------------------------------------------
def _damper_physical(p: "dm.LuGreParams") -> tuple:
    return (float(p.sigma_a_N_per_m), float(p.sigma_0_N_per_m_V), float(p.a0_per_m),
            float(p.sigma_2_N_s_per_m), float(p.sigma_b_N_s_per_m_V))


def building_matrices(structure) -> tuple:
    """``(M, C, K)`` as float arrays from a shear frame or from the three matrices.

    Parameters
    ----------
    structure : ShearFrameParams or tuple
        A shear frame (its matrices, ``sfm.mck_matrices``) or ``(M, C, K)`` (N x N each; mass
        [kg], damping [N s/m], stiffness [N/m]).

    Returns
    -------
    tuple of ndarray
        ``(M, C, K)``, copies.
    """
    if isinstance(structure, sfm.ShearFrameParams):
        return sfm.mck_matrices(structure)
    m, c, k = structure
    return (np.array(m, dtype=float), np.array(c, dtype=float), np.array(k, dtype=float))


def structure_theta(structure, story: int = 1) -> tuple:
    """``theta_S = (K_j1..K_jN, C_j1..C_jN, M_jj)`` of row ``j = story`` (README section 6).

    For story 1 of a shear frame the non-zero entries are today's ``(k1+k2, -k2, c1+c2, -c2,
    m1)`` (DESIGN.md sec 2).

    Parameters
    ----------
    structure : ShearFrameParams or tuple
        The building (:func:`building_matrices`).
    story : int
        The damper's story j (1-based): the row of floor j.

    Returns
    -------
    tuple of float
        2N + 1 entries.
    """
    m, c, k = building_matrices(structure)
    j = int(story) - 1
    return tuple(float(v) for v in k[j]) + tuple(float(v) for v in c[j]) + (float(m[j, j]),)


def _within(values, rng: float) -> bool:
    """True when every entry is finite and in ``[-rng, rng]`` (one pass each in C: min, max and
    the sum, which is finite for finite entries unless it overflows, a case left to the
    per-entry checks like any other False)."""
    return -rng <= min(values) and max(values) <= rng and math.isfinite(sum(values))


def _tuple_matrix(a) -> tuple:
    return tuple(tuple(float(v) for v in row) for row in np.asarray(a, dtype=float))


_NOMINAL_DAMPER = dm.PRESETS["lugre_fit_spencer"]
#: The default nominal building of the controller: Dyke et al. (1996) as published (K22 =
#: 13.7e5 N/m; DESIGN.md section 3), the structure FMU's defaults for 3 floors. (Row 1, which
#: the default theta_S is, equals the former shear-frame fit's.)
_DYKE_M, _DYKE_C, _DYKE_K = sfm.dyke1996_published_matrices()
_NOMINAL_MATRICES = (_tuple_matrix(_DYKE_M), _tuple_matrix(_DYKE_C), _tuple_matrix(_DYKE_K))
_V_MAX_DEFAULT = float(dm.V_MAX_SPENCER_V)

#: Projection band of the damper estimates around the nominal model: [1/5, 5] x nominal.
DAMPER_BAND = 5.0
#: Projection band of the structure estimates around the nominal structure: [1/2, 2] x nominal.
STRUCTURE_BAND = 2.0

_DEFAULT_DAMPER_EST = _damper_physical(_NOMINAL_DAMPER)
_DEFAULT_S1 = float(_NOMINAL_DAMPER.sigma_1_N_s_per_m)
_DEFAULT_DAMPER_LO = tuple(v / DAMPER_BAND for v in _DEFAULT_DAMPER_EST)
_DEFAULT_DAMPER_HI = tuple(v * DAMPER_BAND for v in _DEFAULT_DAMPER_EST)

#: theta_S of story 1 of the default nominal building: the five entries today's shear-frame form
#: had, ``(K11, K12, C11, C12, M11)``, the reference values of the tuned adaptation gains
#: (:func:`default_adaptation_gains`).
_THETA_ROLE_REF = (float(_DYKE_K[0, 0]), float(_DYKE_K[0, 1]), float(_DYKE_C[0, 0]), float(_DYKE_C[0, 1]),
                   float(_DYKE_M[0, 0]))
_DEFAULT_STRUCT_EST = structure_theta(_NOMINAL_MATRICES, 1)


def projection_band(values: Sequence[float], factor: float) -> tuple:
    """``(lower, upper)`` bounds ``value / factor .. value * factor`` keeping each sign."""
    lo, hi = [], []
    for v in values:
        a, b = (v / factor, v * factor) if v >= 0.0 else (v * factor, v / factor)
        lo.append(a)
        hi.append(b)
    return tuple(lo), tuple(hi)


_DEFAULT_STRUCT_LO, _DEFAULT_STRUCT_HI = projection_band(_DEFAULT_STRUCT_EST, STRUCTURE_BAND)


def theta_roles(n_stories: int, story: int) -> tuple:
    """The role of each entry of ``theta_S`` of story j: 0 ``K_jj``, 1 ``K_jk`` (k != j), 2
    ``C_jj``, 3 ``C_jk``, 4 ``M_jj``: the entries of today's five-entry shear-frame form
    ``(k1+k2, -k2, c1+c2, -c2, m1)`` that each generalises.

    Parameters
    ----------
    n_stories : int
        N.
    story : int
        The damper's story j (1-based).

    Returns
    -------
    tuple of int
        2N + 1 roles.
    """
    n, j = int(n_stories), int(story) - 1
    return (tuple(0 if k == j else 1 for k in range(n)) + tuple(2 if k == j else 3 for k in range(n))
            + (4,))


def default_adaptation_gains(theta0: Sequence[float], story: int, role_gains: Sequence[float]) -> tuple:
    """Adaptation gains ``P`` of eq 13 for ``theta_S`` of story j: each entry at the relative rate
    the five tuned gains (of ``(K11, K12, C11, C12, M11)`` of the default building) give the
    entry of its role: ``P_k = g_role (theta0_k / theta_ref_role)^2``; 0 for an entry whose
    nominal value is 0 (it stays 0).

    Parameters
    ----------
    theta0 : sequence of float
        The nominal ``theta_S`` (2N + 1 entries).
    story : int
        The damper's story j.
    role_gains : sequence of float
        The five gains of the roles (:func:`theta_roles`), at the default building's story 1.

    Returns
    -------
    tuple of float
        2N + 1 gains.
    """
    n = (len(theta0) - 1) // 2
    out = []
    for t, r in zip(theta0, theta_roles(n, story)):
        ratio = float(t) / _THETA_ROLE_REF[r]
        out.append(float(role_gains[r]) * (ratio * ratio))
    return tuple(out)

#: The fundamental frequency [rad/s] of the shear-frame fit to Dyke et al. (1996) (5.440 Hz; the
#: published matrices: 5.457 Hz), the one the named designs below were fixed with: kept so that
#: they keep their values.
_FIRST_MODE_RAD_PER_S = float(2.0 * math.pi * sfm.natural_frequencies_hz(sfm.dyke1996_params())[0])
#: The tuned defaults of the adaptive and clipped-optimal strategies: the designs chosen by the
#: design study ``mr-cosim tune default`` (cosim/data/studies/default.toml: differential evolution
#: with equal budgets for every strategy on El Centro and band-limited noise, the choice made on
#: held-out validation motions, the adaptive designs' estimates required to settle and their El
#: Centro 8 s responses to reach J2 <= 0.295 and an RMS ratio <= 0.1545; results in docs/data/study/). The values are the study's ``best_parameters.toml``, digit for digit
#: (tests/studies/test_tune.py holds them equal).
#: The tuned adaptation gains of ``(K11, K12, C11, C12, M11)`` of story 1 (the study's
#: ``adaptation.P[1..5]``); :func:`default_adaptation_gains` gives every entry of any story its
#: role's rate.
TUNED_P_ROLE_GAINS = (3699254946.1919804, 1201887932.0177743, 78.67339078272876, 6.422317614916633,
                      24.82325946320071)
TUNED_ADAPTIVE = {
    "zeta": 0.057965896773143955,
    "omega_rad_per_s": 3.540838318094115,
    "kappa_N_s_per_m": 1701.117250149119,
    "P_diag": default_adaptation_gains(_DEFAULT_STRUCT_EST, 1, TUNED_P_ROLE_GAINS),
    "Gamma_diag": (8.804485182253124,) * 5,
    "observer_gain_L": 5.926059189614612e-05,
    "delta": 148.1756757865145,
    "dead_zone_N": 21.005970534698097,
    "leakage_per_s": 0.27052017068795453,
    "gain_margin": 0.2572822367638762,
}
TUNED_CLIPPED_OPTIMAL = {
    "lqg_accel_weight_s4_per_m2": 5041.17407399734,
    "lqg_ground_accel_intensity_m2_per_s3": 361.9380593744427,
    "lqg_accel_noise_intensity_m2_per_s3": 4.0850644031794776e-05,
    "lqg_disp_noise_intensity_m2_s": 4.231505911881333e-07,
}
#: Named clipped-optimal designs from the literature (ControllerConfig fields; with the clipped-optimal
#: strategy). ``"dyke1996"``: Dyke, Spencer, Sain & Carlson (1996), Smart Mater. Struct. 5:565-575, as far as
#: its text establishes it (docs/validation.md, what each value rests on and what was assumed): the LQR
#: cost weights the top floor's absolute acceleration; the control weight is not established and is taken in
#: the cheap-control limit (q/r = 1e15, where the gain's direction has converged to 0.4 % per decade); the
#: Kalman filter takes the ground acceleration's intensity 25 times each sensor's noise (gamma = 25), the
#: displacement sensor with the accelerometers' signal-to-noise ratio at the first mode.
LQG_DESIGNS = {
    "dyke1996": {
        "lqg_regulated_floor": 3,
        "lqg_accel_weight_s4_per_m2": 1e15,
        "lqg_force_weight_per_N2": 1.0,
        "lqg_ground_accel_intensity_m2_per_s3": 25.0,
        "lqg_accel_noise_intensity_m2_per_s3": 1.0,
        "lqg_disp_noise_intensity_m2_s": 1.0 / _FIRST_MODE_RAD_PER_S ** 4,
    },
}
#: The settings of the identification experiments (the paper's Fig 3, ``mr-cosim hysteresis``):
#: the plain normalised gradient law at h Gamma = 1, no robust modification. The tuned adaptive
#: design identifies slowly (h Gamma about 0.009, with a dead zone, leakage and a gain margin), which
#: is right for control on this benchmark and too slow for an experiment about identification.
IDENTIFICATION_EXPERIMENT = {"Gamma_diag": (1000.0,) * 5, "dead_zone_N": 0.0, "leakage_per_s": 0.0,
                             "gain_margin": 1.0}
_DEFAULT_OMEGA = TUNED_ADAPTIVE["omega_rad_per_s"]
#: The defaults before the design study (a hand-made grid of 288 points, now gone): the plain
#: gradient law at h Gamma = 1, the reference model at half the nominal first mode, the LQG
#: weights of Dyke et al. as commonly reproduced. Kept so that tests of the law's properties at
#: that operating point, and the README's before/after tables, can name them.
HAND_TUNED_DEFAULTS = {
    "zeta": 0.5, "omega_rad_per_s": 0.5 * _FIRST_MODE_RAD_PER_S, "kappa_N_s_per_m": 300.0,
    "P_diag": tuple(1e-3 * v * v for v in _DEFAULT_STRUCT_EST), "Gamma_diag": (1000.0,) * 5,
    "observer_gain_L": 0.0, "delta": 1.0, "dead_zone_N": 0.0, "leakage_per_s": 0.0, "gain_margin": 1.0,
    "lqg_accel_weight_s4_per_m2": 1e6, "lqg_ground_accel_intensity_m2_per_s3": 1.0,
    "lqg_accel_noise_intensity_m2_per_s3": 0.04, "lqg_disp_noise_intensity_m2_s": 0.04 / _FIRST_MODE_RAD_PER_S ** 4,
}


# --------------------------------------------------------------------------------------------
# small helpers (construction time)
# --------------------------------------------------------------------------------------------
def _fail(name: str, value, unit: str, rule: str) -> ValueError:
    u = f" {unit}" if unit else ""
    return ValueError(f"{name} = {value!r}{u}: {rule}")


def _real(name: str, value, unit: str = "") -> float:
    if isinstance(value, bool):
        raise _fail(name, value, unit, "must be a real number")
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise _fail(name, value, unit, "must be a real number") from None
    if not math.isfinite(f):
        raise _fail(name, value, unit, "must be finite")
    return f


def _vector(name: str, values, n: int, unit: str = "") -> tuple:
    try:
        seq = tuple(values)
    except TypeError:
        raise _fail(name, values, unit, f"must be a sequence of {n} numbers") from None
    if len(seq) != n:
        raise _fail(name, values, unit, f"must have {n} entries")
    return tuple(_real(f"{name}[{i}]", v, unit) for i, v in enumerate(seq))


def _float_tuple(name: str, values, unit: str = "") -> tuple:
    try:
        seq = tuple(values)
    except TypeError:
        raise _fail(name, values, unit, "must be a sequence of numbers") from None
    return tuple(_real(f"{name}[{i}]", v, unit) for i, v in enumerate(seq))


_DAMPER_UNITS = ("N/m", "N/(m V)", "1/m", "N s/m", "N s/(m V)")
_DAMPER_NAMES = ("sigma_a", "sigma_0", "a0", "sigma_2", "sigma_b")


def structure_theta_names(n_stories: int, story: int) -> tuple:
    """Names and units of the entries of ``theta_S`` of story j: ``(K_j1.., C_j1.., M_jj)``.

    Parameters
    ----------
    n_stories : int
        N.
    story : int
        The damper's story j.

    Returns
    -------
    tuple
        ``(names, units)``, 2N + 1 strings each.
    """
    n, j = int(n_stories), int(story)
    names = ([f"K{j},{k}" for k in range(1, n + 1)] + [f"C{j},{k}" for k in range(1, n + 1)]
             + [f"M{j},{j}"])
    units = ["N/m"] * n + ["N s/m"] * n + ["kg"]
    return tuple(names), tuple(units)


def check_building_matrices(m, c, k, names=("M", "C", "K")) -> tuple:
    """``(M, C, K)`` as arrays, checked: square N x N alike, finite, symmetric (to 1e-9 of the
    largest entry), M positive definite, C and K positive semi-definite (eigenvalues >= -1e-12 of
    the largest).

    Parameters
    ----------
    m, c, k : array_like
        Mass [kg], damping [N s/m] and stiffness [N/m] matrices.
    names : tuple of str
        Their names in the messages.

    Returns
    -------
    tuple of ndarray

    Raises
    ------
    ValueError
        One line naming the matrix, the entry or eigenvalue and the rule.
    """
    out = []
    n = None
    for name, a, unit in zip(names, (m, c, k), ("kg", "N s/m", "N/m")):
        try:
            arr = np.array(a, dtype=float)
        except (TypeError, ValueError):
            raise _fail(name, a, unit, "must be an N x N matrix of numbers") from None
        if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] < 1:
            raise _fail(name, a, unit, "must be a square N x N matrix (N >= 1)")
        if n is None:
            n = arr.shape[0]
        elif arr.shape[0] != n:
            raise _fail(name, a, unit, f"must be {n} x {n} like {names[0]}")
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            i, j = bad[0]
            raise _fail(f"{name}[{i}][{j}]", float(arr[i, j]), unit, "must be finite")
        scale = float(np.max(np.abs(arr)))
        asym = np.abs(arr - arr.T)
        if scale > 0.0 and float(asym.max()) > 1e-9 * scale:
            i, j = np.unravel_index(int(np.argmax(asym)), asym.shape)
            raise _fail(f"{name}[{i}][{j}]", float(arr[i, j]), unit,
                        f"must equal {name}[{j}][{i}] = {float(arr[j, i])!r} (symmetric to 1e-9 of the largest entry)")
        ev = linalg.eigvalsh(0.5 * (arr + arr.T))
        if name == names[0]:
            if not ev[0] > 0.0:
                raise _fail(name, _tuple_matrix(arr), unit, f"must be positive definite (smallest eigenvalue {ev[0]!r})")
        elif ev[0] < -1e-12 * max(abs(ev[-1]), 1.0):
            raise _fail(name, _tuple_matrix(arr), unit,
                        f"must be positive semi-definite (smallest eigenvalue {ev[0]!r})")
        out.append(arr)
    return tuple(out)



#: Reference motion of the balanced coordinates: the paper's identification test (Fig. 3),
#: a 1.5 cm sinusoid at 2.5 Hz, at half the maximum voltage.
BALANCE_AMPLITUDE_M = 0.015
BALANCE_FREQUENCY_HZ = 2.5


def balanced_coordinate_scale(params: "dm.LuGreParams", v_max_V: float,
                              dt_s: float = DESIGN_STEP_S) -> tuple:
    """Scale ``S`` of the balanced identification coordinates ``theta_M = S vartheta``.

    Runs the LuGre model ``params`` over two periods of ``x = A sin(2 pi f t)`` (A = 1.5 cm,
    f = 2.5 Hz, the paper's identification test) at ``v = v_max/2`` with the exact z update and
    takes, over the second period, ``rms_i = rms(phi_i)`` of the regressor entries and
    ``F_ref = sqrt(mean_i rms(theta_i phi_i)^2)``; ``S_i = F_ref / rms_i``. Then every entry of
    ``psi = S phi`` [N] has the RMS ``F_ref`` on that test, whatever the spread of the raw
    entries (1e-5 m for z to 1e-1 m/s for x' with the Spencer-sized fit). Construction time only.
    """
    th = params.theta()
    a0 = params.a0_per_m
    w = 2.0 * math.pi * BALANCE_FREQUENCY_HZ
    n = int(round(1.0 / (BALANCE_FREQUENCY_HZ * dt_s)))
    v = 0.5 * v_max_V
    z = 0.0
    acc = [0.0] * 5
    for k in range(2 * n):
        xd = BALANCE_AMPLITUDE_M * w * math.cos(w * k * dt_s)
        if k >= n:
            ph = dm.lugre_regressor(z, xd, v)
            for i in range(5):
                acc[i] += ph[i] * ph[i]
        z = dm.lugre_z_step(z, xd, a0, dt_s)
    rms = [math.sqrt(a / n) for a in acc]
    # explicit products and a left-to-right sum, so that the C build (MRControllerNative)
    # reproduces S to the last bit whatever the Python version's sum() does
    total = 0.0
    for i in range(5):
        t = float(th[i]) * rms[i]
        total += t * t
    f_ref = math.sqrt(total / 5.0)
    return tuple(f_ref / r for r in rms)


# --------------------------------------------------------------------------------------------
# configuration
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControllerConfig:
    """Every setting of :class:`MRControllerLaw` (value, unit, meaning, source / why).

    Defaults marked "(derived)" are computed at import from the damper preset
    ``PRESETS["lugre_fit_spencer"]`` (the controller's nominal damper model, ``dm``) and from
    ``dyke1996_params()`` (the nominal structure, ``sfm``); ``fmus/controller/README.md``
    gives the numbers and the reasoning in full.

    Parameters
    ----------
    strategy : int, default 2 (``STRATEGY_ADAPTIVE``)
        1 passive, 2 adaptive (the paper), 3 clipped-optimal (Dyke et al. 1996), 4 Lyapunov,
        5 decentralized bang-bang, 6 maximum energy dissipation, 7 modulated homogeneous
        friction (Jansen & Dyke 2000's forms).
    passive_voltage_V : float, default 1.0 V
        Voltage of the passive strategy, clipped to ``[0, v_max_V]`` at run time; must be
        finite and >= 0. 1.0 V is the paper's "fixed voltage 1.0 [V]" comparison (Fig. 5).
    v_max_V : float, default 2.25 V
        Saturation voltage of the damper driver (Spencer et al. 1997; DESIGN.md sec 3).

    zeta : float, default 0.0249 [-] (tuned)
        Damping ratio of the reference model ``x1'' + 2 zeta w x1' + w^2 x1 = -xg''``.
    omega_rad_per_s : float, default 7.48 rad/s (tuned)
        Natural frequency of the reference model: about a quarter of the nominal structure's
        fundamental frequency (34.2 rad/s, 5.44 Hz for Dyke 1996): a much softer reference
        than the structure asks floor 1 to isolate, which the damper approaches by dissipating.
    kappa_N_s_per_m : float, default 5064 N s/m (tuned)
        Feedback gain on the reference error ``xi``: error time constant ``m1/kappa``
        ~19 ms (m1 = 98.3 kg), below the discrete limit ``h kappa < 2 m1`` at 1 ms (5.1 < 98).
    P_diag : 2N + 1 floats or None, default None (the tuned gains, :func:`default_adaptation_gains`)
        Adaptation gains of eq 13, ``theta_S_hat' = -P phi_S xi`` [units of theta_i^2 per N m],
        proportional to the squared nominal parameters so that every entry adapts at the same
        relative rate (fmus/controller/README.md section 6); the study's factor is 1.6e-3 of the
        former 1e-3 theta_S0**2: the structure estimates barely move within a record.
    structure_initial_estimates : 2N + 1 floats or None, default None (the nominal theta_S)
        ``theta_S_hat(0) = (K_j1..K_jN [N/m], C_j1..C_jN [N s/m], M_jj [kg])`` of row
        j = ``damper_story`` (README section 6).
    structure_lower_bounds, structure_upper_bounds : 2N + 1 floats or None, default None
        Projection box of ``theta_S_hat``: nominal / 2 .. nominal x 2 (sign kept; [0, 0] for
        an entry whose nominal value is 0).

    sigma_1_N_s_per_m : float, default (derived) s1 of the nominal damper
        The fixed, known s1 (DESIGN.md sec 2); only five combinations are identifiable.
    damper_initial_estimates : 5 floats, default (derived) the nominal damper
        ``(sa [N/m], s0 [N/(m V)], a0 [1/m], s2 [N s/m], sb [N s/(m V)])``.
    damper_lower_bounds, damper_upper_bounds : 5 floats, default (derived)
        Projection box of the physical estimates, nominal / 5 .. nominal x 5 (a band of one
        decade and a half around the fit; keeps every estimate > 0, so a0_hat > 0, the
        observer stable and ``|z_hat| <= 1/a0_min``).
    damper_coordinate_nominal : 5 floats or None, default None (= damper_initial_estimates)
        Physical ``(sa, s0, a0, s2, sb)`` (all > 0) of the model that fixes the identification
        coordinates ``theta_M = S vartheta`` (README "Balanced coordinates"): ``S_i =
        F_ref / rms(phi_i)`` over the paper's identification test (1.5 cm, 2.5 Hz sinusoid at
        ``v_max/2``) of this model, ``F_ref`` the RMS of its five term forces; the gradient law
        runs on ``vartheta`` with the regressor ``psi = S phi`` [N], every entry of which has the
        same RMS ``F_ref`` on that test. Removes the 1e-5..1e-1 spread of the raw entries and
        gives every parameter the same share of the normalised gain.
    a0_sensitivity : bool, default True
        Use the total derivative ``d f_hat / d theta3 = -|x'| z_hat + g w / s1`` as the
        regressor of theta3 (``g = df_hat/dz_hat``, ``w = dz_hat/da0_hat`` propagated with the
        observer), because ``z_hat`` depends on ``a0_hat``. False: the paper's
        ``-|x'| z_hat``, with which a0_hat diverged in the matched tests (README
        "Why the a0 sensitivity").
    Gamma_diag : 5 floats, default (0.128,)*5 1/s (tuned)
        Gains of eq 5 in the balanced coordinates. ``h max(Gamma) < 2`` is the discrete limit
        (README "Gain limit"). The tuned design identifies slowly (with the settling
        requirement of the study, and its leakage, its estimates stay near the prior);
        identification experiments use :data:`IDENTIFICATION_EXPERIMENT` (1000 1/s).
    lambda1, lambda2 : float
        Defaults 0.0 1/s and 0.0 [-].
        Eq 6 ``Gamma' = l1 Gamma - l2 Gamma psi_N psi_N^T Gamma`` (l1 >= 0, 0 <= l2 < 2). Both
        0: constant Gamma (the paper's practice).
    Gamma_trace_max : float or None, default None (= sum(Gamma_diag))
        With eq 6 active, Gamma is rescaled so that its trace never exceeds this [1/s]
        (constant-trace cap against wind-up); then ``h trace_max < 2`` is the gain limit.
    mu : float, default 1.0 N^2
        Normalisation ``N = sqrt(mu + psi . psi)`` (the paper's rho; DESIGN renames it mu).
        1 N^2 = (1 N)^2: below ~1 N of force contributions adaptation is slowed.
    observer_gain_L : float, default 4.9e-5 m/(N s) (tuned)
        L of eq 4, ``0 <= L <= 1/s1``. 0: the observer is the identified model itself, for
        which the a0 sensitivity is exact (README "Observer"). At run time the effective gain
        is capped at ``1 / (h (sa_hat + s0_hat v))``, which keeps the sampled observer's error
        multiplier in [0, 1).
    delta : float, default 499 N/V (tuned)
        Regularisation of eq 7: ``d(q) = q`` if ``|q| >= delta`` else ``delta sign(q)``
        (sign(0) = +1): a voltage authority below ``delta v_max`` is treated as ``delta``, which
        with the tuned value softens the inverse at small strokes.

    dead_zone_N : float, default 0.27 N (tuned; 0: off)
        Bound d0 of the continuous dead zone on the prediction error: the gradient law uses
        ``eps_d = eps - d0`` (eps > d0), ``eps + d0`` (eps < -d0), else 0; the observer (eq 4)
        and eq 6 are unchanged. Must be finite and >= 0. Set d0 to a bound of the force the
        LuGre model cannot represent (model mismatch, sensor noise).
    leakage_per_s : float, default 45.9 1/s (tuned; 0: off)
        sigma of the leakage (sigma-modification) toward the initial estimates:
        ``theta_k+1 = theta_k - (gradient step) - h sigma (theta_k - theta_M0)`` per entry,
        before the projection. Must be finite and >= 0; ``h sigma < 1`` is a step-size limit
        (:func:`step_size_limits` key ``"leakage"``).
    gain_margin : float, default 0.309 [-] (tuned; 1: off)
        Cap of the per-step normalised gain ``g = h psi^T Gamma psi / N^2`` (the contraction
        of the error along psi is ``1 - g``; stable for ``g < 2``): when ``g > 2 gain_margin``
        the step is scaled by ``2 gain_margin / g``. ``0 < gain_margin <= 1``; 1 leaves the
        law as it is (``g < 2`` already holds by the step-size limit), 0.5 forbids the
        overshoot along psi (``g <= 1``).

    nominal_mass_matrix, nominal_damping_matrix, nominal_stiffness_matrix : N x N nested tuples
        The nominal building (kg, N s/m, N/m; any array-like is accepted and stored as tuples)
        of the reference controller's theta_S and of the H2/LQG and Lyapunov designs; default
        Dyke et al. (1996) as published (``sfm.dyke1996_published_matrices``). Checked: square,
        symmetric, M positive definite, C and K positive semi-definite; for the adaptive
        strategy row ``damper_story`` of M must be diagonal.
    damper_story : int, default 1
        The story j of this controller's damper (between floors j-1 and j): theta_S is row j's,
        the stroke the drift of story j.
    damper_stories : tuple of int, default (1,)
        Every story of the system with a damper (must contain ``damper_story``): the
        clipped-optimal and Lyapunov designs take all of them.
    lqg_accel_weight_s4_per_m2 : float, default 5041 s^4/m^2 (tuned)
        Weight q on each absolute floor acceleration in ``J = E[q |xa''|^2 + r f^2]`` (the
        former hand-set 1e6 gave an ideal-actuator command of ~1.2 kN under El Centro).
    lqg_force_weight_per_N2 : float, default 1.0 1/N^2
        Weight r on the control force (only q/r matters; the study searches q).
    lqg_ground_accel_intensity_m2_per_s3 : float, default 1303 m^2/s^3 (tuned)
        Intensity W of the white ground acceleration (process noise) of the Kalman filter.
    lqg_accel_noise_intensity_m2_per_s3 : float, default 1.5e-4 m^2/s^3 (tuned)
        Intensity of each accelerometer's noise (formerly W/25, the ratio of Dyke et al.'s
        acceleration feedback designs as commonly reproduced). Only the ratios W/V matter.
    lqg_disp_noise_intensity_m2_s : float, default 3.9e-9 m^2 s (tuned)
        Intensity of the displacement sensor's noise.
    lqg_regulated_floor : int, default 0
        Which absolute floor accelerations the LQR cost weights: 0 every floor with the same
        weight q (the default design), k in 1..n only floor k's (Dyke et al. 1996 weight the
        top floor's, :data:`LQG_DESIGNS` ``"dyke1996"``).

    lyapunov_displacement_weight : float, default 1.0 [-]
        Lyapunov strategy: ``Q = blockdiag(w K, M)`` of ``A^T P + P A = -Q`` on the nominal
        structure (K, M its stiffness and mass matrices): w = 1 weights the strain and kinetic
        energies equally, larger w the displacements more. Must be finite and > 0. Only the
        ratio matters (the law uses the sign of ``s_hat^T P B f``).
    ground_velocity_cutoff_rad_per_s : float, default 1.0 rad/s
        Decentralized bang-bang: corner ``wc`` of the leaky integral ``u' = xg'' - wc u`` that
        estimates the ground velocity from the measured ground acceleration (the absolute floor
        velocity is ``x1' + u``). Must be finite and > 0; well below the structure's first mode
        (34 rad/s) the estimate is the ground velocity without the drift of a plain integral.
    friction_gain_N_per_m : float, default 2e5 N/m
        Modulated homogeneous friction: gain ``g`` of the friction level ``g |P[x1]|`` [N], the
        stroke at its last local extremum times g. Must be finite and > 0.

    max_abs_displacement_m, max_abs_velocity_m_per_s, max_abs_accel_m_per_s2, max_abs_force_N : float
        Sensor ranges, default 1.0 m, 10.0 m/s, 1000.0 m/s^2, 1e6 N. Measurements are saturated to these ranges, as an ADC does, so that finite but absurd
        inputs cannot overflow the arithmetic (every product stays finite). Values far beyond
        any laboratory or building motion; the saturation is counted.

    Raises
    ------
    ValueError
        Naming the field, the value and the rule.

    Notes
    -----
    The defaults of the adaptive strategy (zeta, omega, kappa, P, Gamma, L, delta and the
    robust modifications) and of the clipped-optimal one (the LQG weights and intensities) are
    the designs of the design study ``mr-cosim tune default`` (:data:`TUNED_ADAPTIVE`,
    :data:`TUNED_CLIPPED_OPTIMAL`; docs/results.md).

    The robust modifications of the gradient law (Ioannou & Sun 1996, ch. 8; README section
    4.6): each is off at 0 (dead zone, leakage) or 1 (gain margin), which reproduce the plain
    law bit for bit; the tuned defaults switch all three on.
    """

    strategy: int = STRATEGY_ADAPTIVE
    passive_voltage_V: float = 1.0
    v_max_V: float = _V_MAX_DEFAULT
    # reference controller
    zeta: float = TUNED_ADAPTIVE["zeta"]
    omega_rad_per_s: float = _DEFAULT_OMEGA
    kappa_N_s_per_m: float = TUNED_ADAPTIVE["kappa_N_s_per_m"]
    P_diag: Optional[tuple] = None
    structure_initial_estimates: Optional[tuple] = None
    structure_lower_bounds: Optional[tuple] = None
    structure_upper_bounds: Optional[tuple] = None
    # damper identification
    sigma_1_N_s_per_m: float = _DEFAULT_S1
    damper_initial_estimates: tuple = _DEFAULT_DAMPER_EST
    damper_lower_bounds: tuple = _DEFAULT_DAMPER_LO
    damper_upper_bounds: tuple = _DEFAULT_DAMPER_HI
    damper_coordinate_nominal: Optional[tuple] = None
    a0_sensitivity: bool = True
    Gamma_diag: tuple = TUNED_ADAPTIVE["Gamma_diag"]
    lambda1: float = 0.0
    lambda2: float = 0.0
    Gamma_trace_max: Optional[float] = None
    mu: float = 1.0
    observer_gain_L: float = TUNED_ADAPTIVE["observer_gain_L"]
    delta: float = TUNED_ADAPTIVE["delta"]
    # robust modifications of the gradient law (off at these values)
    dead_zone_N: float = TUNED_ADAPTIVE["dead_zone_N"]
    leakage_per_s: float = TUNED_ADAPTIVE["leakage_per_s"]
    gain_margin: float = TUNED_ADAPTIVE["gain_margin"]
    # clipped-optimal
    nominal_mass_matrix: tuple = _NOMINAL_MATRICES[0]
    nominal_damping_matrix: tuple = _NOMINAL_MATRICES[1]
    nominal_stiffness_matrix: tuple = _NOMINAL_MATRICES[2]
    lqg_accel_weight_s4_per_m2: float = TUNED_CLIPPED_OPTIMAL["lqg_accel_weight_s4_per_m2"]
    lqg_force_weight_per_N2: float = 1.0
    lqg_ground_accel_intensity_m2_per_s3: float = TUNED_CLIPPED_OPTIMAL["lqg_ground_accel_intensity_m2_per_s3"]
    lqg_accel_noise_intensity_m2_per_s3: float = TUNED_CLIPPED_OPTIMAL["lqg_accel_noise_intensity_m2_per_s3"]
    lqg_disp_noise_intensity_m2_s: float = TUNED_CLIPPED_OPTIMAL["lqg_disp_noise_intensity_m2_s"]
    lqg_regulated_floor: int = 0
    # lyapunov, decentralized bang-bang, modulated homogeneous friction
    lyapunov_displacement_weight: float = 1.0
    ground_velocity_cutoff_rad_per_s: float = 1.0
    friction_gain_N_per_m: float = 2e5
    # sensor ranges
    max_abs_displacement_m: float = 1.0
    max_abs_velocity_m_per_s: float = 10.0
    max_abs_accel_m_per_s2: float = 1000.0
    max_abs_force_N: float = 1e6
    # the damper's story and the system's damper stories (issue 23)
    damper_story: int = 1
    damper_stories: tuple = (1,)

    def __post_init__(self) -> None:  # noqa: C901 (one rule per field, read top to bottom)
        c = "ControllerConfig."
        st = self.strategy
        if (isinstance(st, bool) or not isinstance(st, (int, np.integer))
                or int(st) not in STRATEGY_NAMES):
            raise _fail(c + "strategy", st, "",
                        f"must be one of {sorted(STRATEGY_NAMES)} ({STRATEGY_NAMES})")
        object.__setattr__(self, "strategy", int(st))

        def pos(name, unit, strict=True):
            v = _real(c + name, getattr(self, name), unit)
            if strict and not v > 0.0:
                raise _fail(c + name, v, unit, "must be finite and > 0")
            if not strict and not v >= 0.0:
                raise _fail(c + name, v, unit, "must be finite and >= 0")
            object.__setattr__(self, name, v)
            return v

        if not isinstance(self.a0_sensitivity, (bool, np.bool_)):
            raise _fail(c + "a0_sensitivity", self.a0_sensitivity, "", "must be True or False")
        object.__setattr__(self, "a0_sensitivity", bool(self.a0_sensitivity))
        pos("passive_voltage_V", "V", strict=False)
        pos("v_max_V", "V")
        pos("zeta", "")
        pos("omega_rad_per_s", "rad/s")
        pos("kappa_N_s_per_m", "N s/m")
        s1 = pos("sigma_1_N_s_per_m", "N s/m")
        pos("mu", "N^2")
        pos("delta", "N/V")
        pos("lambda1", "1/s", strict=False)
        l2 = pos("lambda2", "", strict=False)
        if not l2 < 2.0:
            raise _fail(c + "lambda2", l2, "", "must satisfy 0 <= lambda2 < 2 (paper eq 6)")
        L = pos("observer_gain_L", "m/(N s)", strict=False)
        if not L <= 1.0 / s1:
            raise _fail(c + "observer_gain_L", L, "m/(N s)",
                        f"must satisfy 0 <= L <= 1/sigma_1 = {1.0 / s1!r} (paper eq 4: the "
                        "observer error rate a0|x'|(1 - L s1) + L(sa + s0 v) must stay >= 0)")
        pos("dead_zone_N", "N", strict=False)
        pos("leakage_per_s", "1/s", strict=False)
        gm = _real(c + "gain_margin", self.gain_margin, "")
        if not 0.0 < gm <= 1.0:
            raise _fail(c + "gain_margin", gm, "", "must satisfy 0 < gain_margin <= 1 (a "
                        "fraction of the largest stable per-step gain of eq 5)")
        object.__setattr__(self, "gain_margin", gm)
        for name, unit in (("max_abs_displacement_m", "m"), ("max_abs_velocity_m_per_s", "m/s"),
                           ("max_abs_accel_m_per_s2", "m/s^2"), ("max_abs_force_N", "N")):
            v = pos(name, unit)
            if not v <= 1e12:
                raise _fail(c + name, v, unit, "must be <= 1e12 (a sensor range, kept far "
                            "from float overflow)")

        # ---- Gamma
        G = _vector(c + "Gamma_diag", self.Gamma_diag, 5, "1/s")
        for i, v in enumerate(G):
            if not v >= 0.0:
                raise _fail(f"{c}Gamma_diag[{i}]", v, "1/s", "must be finite and >= 0")
        object.__setattr__(self, "Gamma_diag", G)
        if self.Gamma_trace_max is not None:
            tm = pos("Gamma_trace_max", "1/s")
            if not tm >= sum(G):
                raise _fail(c + "Gamma_trace_max", tm, "1/s",
                            f"must be >= sum(Gamma_diag) = {sum(G)!r} (the initial trace)")

        # ---- damper estimates and bounds (physical)
        dest = _vector(c + "damper_initial_estimates", self.damper_initial_estimates, 5)
        dlo = _vector(c + "damper_lower_bounds", self.damper_lower_bounds, 5)
        dhi = _vector(c + "damper_upper_bounds", self.damper_upper_bounds, 5)
        for i in range(5):
            nm = f"{c}damper_lower_bounds[{i}] ({_DAMPER_NAMES[i]})"
            if i == 2:
                if not dlo[i] > 0.0:
                    raise _fail(nm, dlo[i], _DAMPER_UNITS[i], "must be > 0 (a0_hat > 0 keeps the "
                                "observer stable and bounds |z_hat| by 1/a0_min)")
            elif not dlo[i] >= 0.0:
                raise _fail(nm, dlo[i], _DAMPER_UNITS[i], "must be >= 0 (a passive device)")
            if not dlo[i] <= dest[i] <= dhi[i]:
                raise _fail(f"{c}damper_initial_estimates[{i}] ({_DAMPER_NAMES[i]})", dest[i],
                            _DAMPER_UNITS[i],
                            f"must lie within the bounds [{dlo[i]!r}, {dhi[i]!r}]")
        object.__setattr__(self, "damper_initial_estimates", dest)
        object.__setattr__(self, "damper_lower_bounds", dlo)
        object.__setattr__(self, "damper_upper_bounds", dhi)
        if self.damper_coordinate_nominal is None:
            for i, v in enumerate(dest):
                if not v > 0.0:
                    raise _fail(f"{c}damper_initial_estimates[{i}] ({_DAMPER_NAMES[i]})", v,
                                _DAMPER_UNITS[i], "must be > 0 when damper_coordinate_nominal "
                                "is None (it then defines the identification coordinates); "
                                "give damper_coordinate_nominal")
        else:
            sc = _vector(c + "damper_coordinate_nominal", self.damper_coordinate_nominal, 5)
            for i, v in enumerate(sc):
                if not v > 0.0:
                    raise _fail(f"{c}damper_coordinate_nominal[{i}] ({_DAMPER_NAMES[i]})", v,
                                _DAMPER_UNITS[i], "must be finite and > 0")
            object.__setattr__(self, "damper_coordinate_nominal", sc)

        # ---- nominal building, the damper's story, the system's damper stories
        mats = check_building_matrices(self.nominal_mass_matrix, self.nominal_damping_matrix,
                                       self.nominal_stiffness_matrix,
                                       (c + "nominal_mass_matrix", c + "nominal_damping_matrix",
                                        c + "nominal_stiffness_matrix"))
        for name, a in zip(("nominal_mass_matrix", "nominal_damping_matrix", "nominal_stiffness_matrix"), mats):
            object.__setattr__(self, name, _tuple_matrix(a))
        n = mats[0].shape[0]
        js = self.damper_story
        if isinstance(js, bool) or not isinstance(js, (int, np.integer)) or not 1 <= int(js) <= n:
            raise _fail(c + "damper_story", js, "", f"must be an integer from 1 to {n} (the number of stories)")
        js = int(js)
        object.__setattr__(self, "damper_story", js)
        try:
            ds = tuple(self.damper_stories)
        except TypeError:
            raise _fail(c + "damper_stories", self.damper_stories, "", "must be a sequence of stories") from None
        for d in ds:
            if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 1 <= int(d) <= n:
                raise _fail(c + "damper_stories", ds, "", f"every entry must be an integer from 1 to {n}")
        ds = tuple(sorted(int(d) for d in ds))
        if len(set(ds)) != len(ds):
            raise _fail(c + "damper_stories", ds, "", "must not list a story twice")
        if js not in ds:
            raise _fail(c + "damper_stories", ds, "", f"must contain damper_story = {js} (this damper's story)")
        object.__setattr__(self, "damper_stories", ds)
        if self.strategy == STRATEGY_ADAPTIVE:
            row = mats[0][js - 1]
            for k in range(n):
                if k != js - 1 and row[k] != 0.0:
                    raise _fail(f"{c}nominal_mass_matrix[{js - 1}][{k}]", float(row[k]), "kg",
                                f"must be 0 for the adaptive strategy (the reference controller of "
                                f"story {js} needs a diagonal mass row {js}; fmus/controller/README.md section 6)")

        # ---- adaptation gains, structure estimates and bounds (2N + 1 entries, theta_S of the story)
        ns = 2 * n + 1
        theta0 = structure_theta(mats, js)
        if self.P_diag is None:
            object.__setattr__(self, "P_diag", default_adaptation_gains(theta0, js, TUNED_P_ROLE_GAINS))
        P = _vector(c + "P_diag", self.P_diag, ns)
        for i, v in enumerate(P):
            if not v >= 0.0:
                raise _fail(f"{c}P_diag[{i}]", v, "", "must be finite and >= 0")
        object.__setattr__(self, "P_diag", P)
        band = projection_band(theta0, STRUCTURE_BAND)
        for name, default in (("structure_initial_estimates", theta0), ("structure_lower_bounds", band[0]),
                              ("structure_upper_bounds", band[1])):
            if getattr(self, name) is None:
                object.__setattr__(self, name, default)
        est = _vector(c + "structure_initial_estimates", self.structure_initial_estimates, ns)
        lo = _vector(c + "structure_lower_bounds", self.structure_lower_bounds, ns)
        hi = _vector(c + "structure_upper_bounds", self.structure_upper_bounds, ns)
        names, units = structure_theta_names(n, js)
        for i in range(ns):
            if not lo[i] <= est[i] <= hi[i]:
                raise _fail(f"{c}structure_initial_estimates[{i}] ({names[i]})", est[i], units[i],
                            f"must lie within the bounds [{lo[i]!r}, {hi[i]!r}]")
        if not lo[ns - 1] > 0.0:
            raise _fail(f"{c}structure_lower_bounds[{ns - 1}] ({names[ns - 1]})", lo[ns - 1], "kg",
                        f"must be > 0 (a floor mass; it also sets the limit h kappa < 2 m{js}{js})")
        object.__setattr__(self, "structure_initial_estimates", est)
        object.__setattr__(self, "structure_lower_bounds", lo)
        object.__setattr__(self, "structure_upper_bounds", hi)

        # ---- LQG weights
        pos("lqg_accel_weight_s4_per_m2", "s^4/m^2", strict=False)
        pos("lqg_force_weight_per_N2", "1/N^2")
        pos("lqg_ground_accel_intensity_m2_per_s3", "m^2/s^3")
        pos("lqg_accel_noise_intensity_m2_per_s3", "m^2/s^3")
        pos("lqg_disp_noise_intensity_m2_s", "m^2 s")
        rf = self.lqg_regulated_floor
        if isinstance(rf, bool) or not isinstance(rf, (int, np.integer)) or not 0 <= int(rf) <= n:
            raise _fail(c + "lqg_regulated_floor", rf, "",
                        f"must be an integer from 0 (every floor) to {n} (the number of stories)")
        object.__setattr__(self, "lqg_regulated_floor", int(rf))
        pos("lyapunov_displacement_weight", "")
        pos("ground_velocity_cutoff_rad_per_s", "rad/s")
        pos("friction_gain_N_per_m", "N/m")

    # ---- derived quantities (construction time only)
    def theta_M0(self) -> tuple:
        """Initial ``theta_M`` (paper eq 3) from the physical initial estimates.

        Returns
        -------
        tuple of float
        """
        return theta_from_physical(self.damper_initial_estimates, self.sigma_1_N_s_per_m)

    def theta_M_bounds(self) -> tuple:
        """``(lower, upper)`` projection bounds in ``theta_M`` coordinates.

        Returns
        -------
        tuple
            ``(lower, upper)``, five floats each.
        """
        s1 = self.sigma_1_N_s_per_m
        return (theta_from_physical(self.damper_lower_bounds, s1),
                theta_from_physical(self.damper_upper_bounds, s1))

    def coordinate_nominal(self) -> tuple:
        """Physical ``(sa, s0, a0, s2, sb)`` that fixes the balanced coordinates.

        Returns
        -------
        tuple of float
        """
        return tuple(self.damper_initial_estimates if self.damper_coordinate_nominal is None
                     else self.damper_coordinate_nominal)

    def theta_M_scale(self) -> tuple:
        """Scale ``S`` of the balanced coordinates ``theta_M = S vartheta`` [theta_i / 1].

        Returns
        -------
        tuple of float
        """
        sa, s0, a0, s2, sb = self.coordinate_nominal()
        p = dm.LuGreParams(sa, s0, self.sigma_1_N_s_per_m, s2, sb, a0)
        return balanced_coordinate_scale(p, self.v_max_V)

    def eq6_active(self) -> bool:
        """True when eq 6 makes Gamma time-varying (lambda1 > 0 or lambda2 > 0).

        Returns
        -------
        bool
        """
        return self.lambda1 > 0.0 or self.lambda2 > 0.0

    def gamma_trace_max(self) -> float:
        """The trace cap of Gamma under eq 6 [1/s].

        Returns
        -------
        float
        """
        return sum(self.Gamma_diag) if self.Gamma_trace_max is None else self.Gamma_trace_max

    @property
    def n_stories(self) -> int:
        """N, the floors of the nominal building."""
        return len(self.nominal_mass_matrix)

    def nominal_structure(self) -> tuple:
        """The nominal building ``(M, C, K)`` (arrays) of the reference controller and the
        clipped-optimal and Lyapunov designs.

        Returns
        -------
        tuple of ndarray
        """
        return building_matrices((self.nominal_mass_matrix, self.nominal_damping_matrix,
                                  self.nominal_stiffness_matrix))


# --------------------------------------------------------------------------------------------
# discrete step-size limits (README "Gain limit", "Observer", "Reference controller")
# --------------------------------------------------------------------------------------------
def step_size_limits(config: ControllerConfig) -> dict:
    """Largest admissible communication steps [s] (strict limits: ``h`` must stay below).

    Keys:

    ``"gradient"``: ``2 / lambda_max(Gamma)``: for a matched plant the explicit-Euler gradient
    law gives ``e_k+1 = (I - h Gamma psi_N psi_N^T) e_k`` and
    ``V = e^T Gamma^-1 e`` changes by ``-h eps_N^2 (2 - h psi_N^T Gamma psi_N)``; since
    ``|psi_N| < 1``, ``h lambda_max(Gamma) < 2`` suffices. With eq 6 active
    ``lambda_max <= trace <= Gamma_trace_max``.

    ``"leakage"``: ``1 / leakage_per_s`` (inf when the leakage is off): with the regressor
    zero the leakage alone gives ``theta_k+1 - theta0 = (1 - h sigma)(theta_k - theta0)``,
    which decays monotonically toward theta0 iff ``h sigma < 1`` (README "Leakage").

    ``"reference"``: ``2 m1_min / kappa``: the sampled reference error obeys
    ``m1 xi_k+1 = (m1 - h kappa) xi_k + ...`` to first order.

    Parameters
    ----------
    config : ControllerConfig
        The law's configuration.

    Returns
    -------
    dict
        ``{"gradient", "leakage", "reference"}`` -> limit [s].
    """
    G = config.Gamma_diag
    lam = config.gamma_trace_max() if config.eq6_active() else max(G)
    out = {}
    out["gradient"] = math.inf if lam == 0.0 else 2.0 / lam
    if config.eq6_active() and config.lambda2 > 0.5:
        # a posteriori gain: h psi_N^T Gamma_k+1 psi_N < 1 / (lambda2 phi1(lambda1 h)), < 2
        # while lambda2 phi1(lambda1 h) > 1/2, phi1(y) = (1 - e^-y)/y decreasing from 1.
        l1, l2 = config.lambda1, config.lambda2
        if l1 == 0.0:
            out["gradient"] = math.inf
        else:
            target = 0.5 / l2
            lo_y, hi_y = 0.0, 1.0
            while -math.expm1(-hi_y) / hi_y > target:
                hi_y *= 2.0
            for _ in range(200):
                mid = 0.5 * (lo_y + hi_y)
                if -math.expm1(-mid) / mid > target:
                    lo_y = mid
                else:
                    hi_y = mid
            out["gradient"] = max(out["gradient"], lo_y / l1)
    sigma = config.leakage_per_s
    out["leakage"] = math.inf if sigma == 0.0 else 1.0 / sigma
    out["reference"] = 2.0 * config.structure_lower_bounds[-1] / config.kappa_N_s_per_m
    return out


def validate_step_size(config: ControllerConfig, dt_s: float) -> None:
    """Raise ValueError unless ``dt_s`` is below every discrete limit of :func:`step_size_limits`.

    The limits are enforced here, once per distinct step size (:meth:`MRControllerLaw.step`
    calls this when ``dt_s`` changes); the gradient law itself is the raw discretisation and is
    not rescaled at run time. (The observer needs no step limit: its gain is capped at run time,
    README "Observer".)

    Parameters
    ----------
    config : ControllerConfig
        The law's configuration.
    dt_s : float
        Communication step [s].
    """
    try:
        h = float(dt_s)
    except (TypeError, ValueError):
        raise _fail("dt_s", dt_s, "s", "must be a real number") from None
    if not (math.isfinite(h) and h > 0.0):
        raise _fail("dt_s", dt_s, "s", "must be finite and > 0")
    lim = step_size_limits(config)
    if not h < lim["gradient"]:
        if config.eq6_active():
            what = f"dt_s * Gamma_trace_max = {h * config.gamma_trace_max()!r}"
        else:
            what = f"dt_s * max(Gamma_diag) = {h * max(config.Gamma_diag)!r}"
        raise _fail("dt_s", h, "s", f"too large for the normalised gradient law: {what} must be "
                    f"< 2 (discrete stability of eq 5; limit dt_s < {lim['gradient']!r} s). "
                    "Reduce Gamma_diag or the step")
    if not h < lim["leakage"]:
        raise _fail("dt_s", h, "s", "too large for the leakage: dt_s * leakage_per_s = "
                    f"{h * config.leakage_per_s!r} must be < 1 (the leakage factor 1 - h sigma "
                    f"must stay in (0, 1]; limit dt_s < {lim['leakage']!r} s). Reduce "
                    "identification.leakage or the step")
    if not h < lim["reference"]:
        raise _fail("dt_s", h, "s", "too large for the reference controller: dt_s * kappa must "
                    f"be < 2 m1_min (limit dt_s < {lim['reference']!r} s). Reduce kappa or the "
                    "step")


# --------------------------------------------------------------------------------------------
# pure per-step functions (also used by the tests)
# --------------------------------------------------------------------------------------------
def observer_z_step(z_hat_m: float, velocity_m_per_s: float, a0_hat_per_m: float,
                    L_eps_m_per_s: float, dt_s: float) -> float:
    """Observer eq 4 over one step with held inputs: ``z' = (x' - L eps) - a0 |x'| z``.

    ``x'`` and ``L eps`` are held over the step (sampled at ``t_k``), so the equation is linear
    with the exact solution ``z(h) = zs + (z0 - zs) exp(-c h)``, ``c = a0 |x'|``,
    ``zs = (x' - L eps)/c`` (``lugre_z_step`` with the constant forcing ``x' - L eps``); for
    ``c h < 1e-8`` the series ``z0 + (u - c z0) h (1 - c h / 2)`` (relative error < 1e-16).
    With ``L eps = 0`` this is the plant's exact update (paper eq 2).

    Parameters
    ----------
    z_hat_m : float
        Observer state [m].
    velocity_m_per_s : float
        Piston velocity [m/s].
    a0_hat_per_m : float
        Estimated a0 [1/m].
    L_eps_m_per_s : float
        The correction ``L eps`` [m/s].
    dt_s : float
        Step [s].

    Returns
    -------
    float
        The new state [m].
    """
    u = velocity_m_per_s - L_eps_m_per_s
    c = a0_hat_per_m * abs(velocity_m_per_s)
    y = c * dt_s
    if y > 1e-8:
        return z_hat_m + (u / c - z_hat_m) * -math.expm1(-y)
    return z_hat_m + (u - c * z_hat_m) * dt_s * (1.0 - 0.5 * y)


def observer_sensitivity_step(w_m2: float, z_hat_m: float, velocity_m_per_s: float,
                              a0_hat_per_m: float, L_eps_m_per_s: float, dt_s: float) -> float:
    """``w = d z_hat / d a0_hat`` propagated through one :func:`observer_z_step` [m^2].

    Differentiates the exact update ``z+ = z + (zs - z)(1 - E)``, ``zs = u/c``,
    ``E = exp(-c h)``, ``c = a0 |x'|`` with respect to ``a0`` (``x'``, ``L eps`` held):
    ``w+ = w E - (zs/a0)(1 - E) + (zs - z) h |x'| E``; for ``c h < 1e-8`` the derivative of
    the series branch, ``w+ = w (1 - c h) - |x'| z h``. Exact for L = 0 (README "Why the a0
    sensitivity").
    """
    ax = abs(velocity_m_per_s)
    c = a0_hat_per_m * ax
    y = c * dt_s
    if y > 1e-8:
        e = math.exp(-y)
        zs = (velocity_m_per_s - L_eps_m_per_s) / c
        return w_m2 * e - zs / a0_hat_per_m * (1.0 - e) + (zs - z_hat_m) * dt_s * ax * e
    return w_m2 * (1.0 - y) - ax * z_hat_m * dt_s


def inverse_voltage(fc_N: float, z_hat_m: float, velocity_m_per_s: float, theta: Sequence[float],
                    sigma_1_N_s_per_m: float, L_eps_m_per_s: float, delta_N_per_V: float,
                    v_max_V: float) -> tuple:
    """Adaptive inverse controller, paper eq 7 corrected (DESIGN.md sec 2; README derivation).

    With ``theta = (sa, s0, s1 a0, s1 + s2, sb)``::

        f0  = sa z - s1 a0 |x'| z + (s1 + s2) x' - s1 L eps     (force at v = 0)
        q   = s0 z + sb x'                                       (d f / d v)
        v_c = (fc - f0) / d(q),  d(q) = q if |q| >= delta else delta sign(q), sign(0) = +1
        v   = clip(v_c, 0, v_max)

    The identified force (eq 1 with the observer's ``z_hat'`` for ``z'``) is ``f0 + q v``,
    affine in ``v``; when ``|q| >= delta`` ``v`` is the exact minimiser of ``|f0 + q v - fc|``
    over ``[0, v_max]``. Keeping the sign of ``q`` in the regularisation keeps the saturated
    choice (0 or v_max) on the side that moves the force towards ``fc``.

    Returns ``(v, v_c)`` [V].

    Parameters
    ----------
    fc_N : float
        Commanded force [N].
    z_hat_m : float
        Observer state [m].
    velocity_m_per_s : float
        Piston velocity [m/s].
    theta : sequence of float
        Current ``theta_M`` estimate.
    sigma_1_N_s_per_m : float
        The fixed s1 [N s/m].
    L_eps_m_per_s : float
        The observer's correction ``L eps`` [m/s].
    delta_N_per_V : float
        Regularisation delta [N/V].
    v_max_V : float
        Maximum voltage [V].

    Returns
    -------
    tuple
        The clipped voltage [V] and the unclipped one.
    """
    t1, t2, t3, t4, t5 = theta
    axz = abs(velocity_m_per_s) * z_hat_m
    f0 = t1 * z_hat_m - t3 * axz + t4 * velocity_m_per_s - sigma_1_N_s_per_m * L_eps_m_per_s
    q = t2 * z_hat_m + t5 * velocity_m_per_s
    if q >= delta_N_per_V or q <= -delta_N_per_V:
        d = q
    else:
        d = -delta_N_per_V if q < 0.0 else delta_N_per_V
    vc = (fc_N - f0) / d
    if vc <= 0.0:
        return 0.0, vc
    if vc >= v_max_V:
        return v_max_V, vc
    return vc, vc


def clipped_optimal_voltage(fc_N: float, f_N: float, v_max_V: float) -> float:
    """Dyke et al. (1996): ``v = v_max H((fc - f) f)``, H the unit step with ``H(0) = 0``.

    Full voltage when the measured force ``f`` has the sign of the command and is smaller in
    magnitude (more field raises |f|); else 0. At a tie (``f = 0`` or ``f = fc``) 0 V.

    Parameters
    ----------
    fc_N : float
        Desired force [N].
    f_N : float
        Measured force [N].
    v_max_V : float
        Maximum voltage [V].

    Returns
    -------
    float
        0 or ``v_max_V``.
    """
    return v_max_V if (fc_N - f_N) * f_N > 0.0 else 0.0


def prior_peak_step(peak_m: float, x1_m: float, v1_m_per_s: float, v1_prev_m_per_s: float) -> float:
    """The sampled prior-local-peak operator ``P[x1]`` of Inaudi (1997).

    ``P[x](t) = x(t - s)``, ``s = min {s >= 0: x'(t - s) = 0}``: the displacement at the last
    instant the velocity vanished. Sampled: when the measured velocity changes sign between
    ``t_k-1`` and ``t_k`` or is zero (``v1 v1_prev <= 0``), the extremum lies in
    ``(t_k-1, t_k]`` and ``P = x1_k``; otherwise ``P`` is kept.

    Parameters
    ----------
    peak_m : float
        ``P`` after the previous sample [m].
    x1_m : float
        Stroke at ``t_k`` [m].
    v1_m_per_s, v1_prev_m_per_s : float
        Stroke velocity at ``t_k`` and ``t_k-1`` [m/s].

    Returns
    -------
    float
        ``P`` at ``t_k`` [m].
    """
    return x1_m if v1_m_per_s * v1_prev_m_per_s <= 0.0 else peak_m


def lyapunov_matrix(params, displacement_weight: float) -> np.ndarray:
    """``P`` of ``A^T P + P A = -Q``, ``Q = blockdiag(w K, M)``, on the nominal structure.

    The Lyapunov function of the Lyapunov strategy is ``V = s^T P s / 2`` (Jansen & Dyke 2000,
    after Leitmann 1994); ``A`` the structure's state matrix (:func:`sfm.state_space`), K and M
    its stiffness and mass matrices. ``A`` must be Hurwitz (every mode damped), else no
    positive definite ``P`` exists. Solved with ``scipy.linalg.solve_continuous_lyapunov``.

    Parameters
    ----------
    params : ShearFrameParams or tuple
        The nominal structure (:func:`building_matrices`).
    displacement_weight : float
        w > 0.

    Returns
    -------
    ndarray, shape (2n, 2n)
        The symmetric positive definite P.

    Raises
    ------
    ValueError
        When the nominal structure has an undamped mode.
    """
    m, c, k = building_matrices(params)
    n = m.shape[0]
    A, _, _ = building_state_space((m, c, k))
    if not np.all(np.linalg.eigvals(A).real < 0.0):
        raise ValueError("nominal structure: every mode must be damped (A Hurwitz) for the Lyapunov "
                         "strategy's A^T P + P A = -Q to have a positive definite solution")
    Q = np.zeros((2 * n, 2 * n))
    Q[:n, :n] = float(displacement_weight) * np.asarray(k, dtype=float)
    Q[n:, n:] = np.asarray(m, dtype=float)
    P = linalg.solve_continuous_lyapunov(A.T, -Q)
    return 0.5 * (P + P.T)


# --------------------------------------------------------------------------------------------
# clipped-optimal: H2/LQG design (construction time)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LQGDesign:
    """Continuous H2/LQG design on the nominal structure (README "Clipped-optimal").

    State ``s = [x; x']`` (2n), control ``f`` (the nd damper forces, columns ``Gamma[:, j]``),
    disturbance ``xg''``; measurement ``y = [xa''_1..xa''_n, d_j1..] = Cy s + Dy f + noise``
    (the drift of every damper story); regulated output ``xa'' = Ca s + Da f``.

    Attributes
    ----------
    A, Bu, Bw : state matrices (``Bu`` (2n, nd), ``Bw`` (2n, 1))
    Cy, Dy : measurement map (n+nd, 2n), (n+nd, nd)
    Qxx, Qxu, Ruu : LQR weights ``s^T Qxx s + 2 s^T Qxu f + f^T Ruu f``
    K : LQR gain (nd, 2n), ``fc = -K s_hat``
    P_lqr : stabilising solution of the control CARE
    W : process noise intensity (1, 1)
    V : measurement noise intensity (n+1, n+1)
    L_kf : continuous Kalman gain (2n, n+1)
    P_kf : stabilising solution of the filter CARE
    """

    A: np.ndarray
    Bu: np.ndarray
    Bw: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    Qxx: np.ndarray
    Qxu: np.ndarray
    Ruu: np.ndarray
    K: np.ndarray
    P_lqr: np.ndarray
    W: np.ndarray
    V: np.ndarray
    L_kf: np.ndarray
    P_kf: np.ndarray


def story_input_columns(n_stories: int, stories: Sequence[int]) -> np.ndarray:
    """``Gamma[:, j]`` for each damper story j: ``-e_j + e_{j-1}`` (``e_0 = 0``), shape (N, nd).

    Parameters
    ----------
    n_stories : int
        N.
    stories : sequence of int
        The damper stories (1-based).

    Returns
    -------
    ndarray
    """
    g = np.zeros((int(n_stories), len(stories)))
    for col, j in enumerate(stories):
        g[j - 1, col] = -1.0
        if j > 1:
            g[j - 2, col] = 1.0
    return g


def building_state_space(params, stories: Sequence[int] = (1,)) -> tuple:
    """``s' = A s + Bw xg'' + Bu f`` of ``M x'' + C x' + K x = Gamma f - M 1 xg''``, ``s = [x; x']``.

    ``A = [[0, I], [-M^-1 K, -M^-1 C]]``, ``Bw = [0; -1]``, ``Bu = [0; M^-1 Gamma]`` with the
    columns of the damper ``stories`` (:func:`story_input_columns`). A diagonal M is inverted
    entry by entry (``sfm.state_space``'s arithmetic, so that a shear frame gives the same bits).

    Parameters
    ----------
    params : ShearFrameParams or tuple
        The building (:func:`building_matrices`).
    stories : sequence of int
        The damper stories.

    Returns
    -------
    tuple of ndarray
        ``(A (2N, 2N), Bw (2N, 1), Bu (2N, nd))``.
    """
    m, c, k = building_matrices(params)
    n = m.shape[0]
    g = story_input_columns(n, stories)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    bu = np.zeros((2 * n, g.shape[1]))
    if np.count_nonzero(m - np.diag(np.diag(m))) == 0:
        inv_m = 1.0 / np.diag(m)
        a[n:, :n] = -inv_m[:, None] * k
        a[n:, n:] = -inv_m[:, None] * c
        bu[n:, :] = inv_m[:, None] * g
    else:
        a[n:, :n] = -np.linalg.solve(m, k)
        a[n:, n:] = -np.linalg.solve(m, c)
        bu[n:, :] = np.linalg.solve(m, g)
    bw = np.zeros((2 * n, 1))
    bw[n:, 0] = -1.0
    return a, bw, bu


def design_lqg(params, accel_weight_s4_per_m2: float,
               force_weight_per_N2: float, ground_accel_intensity: float,
               accel_noise_intensity: float, disp_noise_intensity: float,
               regulated_floor: int = 0, stories: Sequence[int] = (1,)) -> LQGDesign:
    """H2/LQG design of Dyke et al. (1996) on the nominal structure (continuous time).

    LQR: minimise ``E[q |Wa xa''|^2 + r f^2]`` with ``xa'' = Ca s + Da f`` and ``Wa`` the
    regulated floors (``regulated_floor = 0``: every floor, ``Wa = I``; ``k``: floor k only,
    ``Wa = e_k e_k^T``), i.e. weights ``Qxx = q Ca^T Wa Ca``, ``Qxu = q Ca^T Wa Da``, ``Ruu = r
    + q Da^T Wa Da``; ``K = Ruu^-1 (Bu^T P + Qxu^T)`` from ``scipy.linalg.solve_continuous_are``
    with the cross term.
    Kalman filter: process noise ``xg''`` (intensity W) through ``Bw``; noise on each
    accelerometer and on the displacement sensor (intensities V); the measured force is a known
    input. ``L_kf = P C^T V^-1`` from the dual CARE.

    Several dampers (``stories``): ``f`` is the vector of their forces (``Bu`` one column
    ``M^-1 Gamma[:, j]`` per story j), ``K`` has one row per damper, ``Ruu = r I + q Da^T Wa Da``;
    the filter measures every floor's absolute acceleration and the drift of every damper
    story, ``y = [xa''_1..xa''_N, d_j1, d_j2, ..]``, every damper force a known input.

    Parameters
    ----------
    params : ShearFrameParams or tuple
        The nominal structure (:func:`building_matrices`).
    accel_weight_s4_per_m2 : float
        Weight q on each absolute floor acceleration.
    force_weight_per_N2 : float
        Weight r on the control force.
    ground_accel_intensity : float
        Intensity W of the white ground acceleration [m^2/s^3].
    accel_noise_intensity : float
        Intensity of each accelerometer's noise [m^2/s^3].
    disp_noise_intensity : float
        Intensity of the displacement sensor's noise [m^2 s].
    regulated_floor : int
        0: every floor's absolute acceleration is weighted by q; k in 1..n: floor k's only.
    stories : sequence of int
        The damper stories (ascending), default ``(1,)``.

    Returns
    -------
    LQGDesign
    """
    stories = tuple(int(j) for j in stories)
    A, Bw, Bu = building_state_space(params, stories)
    n = A.shape[0] // 2
    nd = len(stories)
    Ca = A[n:, :]
    Da = Bu[n:, :]
    q = float(accel_weight_s4_per_m2)
    r = float(force_weight_per_N2)
    wa = np.ones(n) if regulated_floor == 0 else (np.arange(1, n + 1) == regulated_floor).astype(float)
    Qxx = q * Ca.T @ (wa[:, None] * Ca)
    Qxu = q * Ca.T @ (wa[:, None] * Da)
    Ruu = r * np.eye(nd) + q * Da.T @ (wa[:, None] * Da)
    P = linalg.solve_continuous_are(A, Bu, Qxx, Ruu, s=Qxu)
    K = np.linalg.solve(Ruu, Bu.T @ P + Qxu.T)
    Cy = np.zeros((n + nd, 2 * n))
    Cy[:n, :] = Ca
    for row, j in enumerate(stories):  # the drift x_j - x_j-1 of each damper story
        Cy[n + row, j - 1] = 1.0
        if j > 1:
            Cy[n + row, j - 2] = -1.0
    Dy = np.zeros((n + nd, nd))
    Dy[:n, :] = Da
    W = np.array([[float(ground_accel_intensity)]])
    V = np.diag([float(accel_noise_intensity)] * n + [float(disp_noise_intensity)] * nd)
    Pf = linalg.solve_continuous_are(A.T, Cy.T, Bw @ W @ Bw.T, V)
    Lk = Pf @ Cy.T @ np.linalg.inv(V)
    return LQGDesign(A=A, Bu=Bu, Bw=Bw, Cy=Cy, Dy=Dy, Qxx=Qxx, Qxu=Qxu, Ruu=Ruu, K=K, P_lqr=P,
                     W=W, V=V, L_kf=Lk, P_kf=Pf)


def discretize_kalman(design: LQGDesign, dt_s: float, row: int = 0) -> dict:
    """Sampled Kalman filter of the design at step ``dt_s`` (README "Clipped-optimal").

    Plant sampled with a zero-order hold on the measured force: ``s_k+1 = Phi s_k + Gu f_k +
    w_k``, ``Phi = e^(A h)``, ``Gu = int_0^h e^(A t) dt Bu``, ``E[w w^T] = Qd =
    int_0^h e^(A t) Bw W Bw^T e^(A^T t) dt`` (Van Loan 1978, one matrix exponential);
    measurement noise of a continuous intensity V averaged over the step: ``Rd = V / h``.
    Predicted covariance ``Pp`` from ``scipy.linalg.solve_discrete_are``; measurement-update
    gain ``M = Pp Cy^T (Cy Pp Cy^T + Rd)^-1`` (current estimator: the command at ``t_k`` uses
    ``y_k``). As ``h -> 0``, ``M / h -> L_kf``.

    Returns a dict with ``Phi, Gu, Qd, Rd, Pp, M`` and ``G``, the fused per-step matrix:
    ``[fc; s_hat_k+1|k] = G [s_hat_k|k-1; y_k; f_k]`` (``f_k`` every damper's force, ``fc``
    the command of the damper ``row``).

    Parameters
    ----------
    design : LQGDesign
        The continuous design.
    dt_s : float
        Sample step [s].
    row : int
        Which damper's command is the first row of ``G`` (0-based, in the design's stories).

    Returns
    -------
    dict
        The sampled filter's matrices.
    """
    h = float(dt_s)
    A, Bu, Bw = design.A, design.Bu, design.Bw
    n2 = A.shape[0]
    # Van Loan: expm([[-A, Bw W Bw^T], [0, A^T]] h) = [[., F12], [0, F22]]; Phi = F22^T,
    # Qd = Phi F12.
    vl = np.zeros((2 * n2, 2 * n2))
    vl[:n2, :n2] = -A
    vl[:n2, n2:] = Bw @ design.W @ Bw.T
    vl[n2:, n2:] = A.T
    F = linalg.expm(vl * h)
    Phi = F[n2:, n2:].T
    Qd = Phi @ F[:n2, n2:]
    Qd = 0.5 * (Qd + Qd.T)
    nd = Bu.shape[1]
    aug = np.zeros((n2 + nd, n2 + nd))
    aug[:n2, :n2] = A
    aug[:n2, n2:] = Bu
    Gu = linalg.expm(aug * h)[:n2, n2:]
    Cy, Dy = design.Cy, design.Dy
    Rd = design.V / h
    Pp = linalg.solve_discrete_are(Phi.T, Cy.T, Qd, Rd)
    S = Cy @ Pp @ Cy.T + Rd
    M = np.linalg.solve(S.T, (Pp @ Cy.T).T).T
    ny = Cy.shape[0]
    # s_hat_k|k = (I - M Cy) s_hat_k|k-1 + M y_k - M Dy f_k
    E = np.zeros((n2, n2 + ny + nd))
    E[:, :n2] = np.eye(n2) - M @ Cy
    E[:, n2:n2 + ny] = M
    E[:, n2 + ny:] = -M @ Dy
    G = np.zeros((1 + n2, n2 + ny + nd))
    G[0, :] = -(design.K @ E)[row]
    G[1:, :] = Phi @ E
    G[1:, n2 + ny:] += Gu
    return {"Phi": Phi, "Gu": Gu, "Qd": Qd, "Rd": Rd, "Pp": Pp, "M": M, "G": G}


# --------------------------------------------------------------------------------------------
# the controller
# --------------------------------------------------------------------------------------------
#: A step within this relative distance of the step the clipped-optimal / Lyapunov gain was
#: designed for reuses that design: a master's clock jitter (libcosim's steps are differences of
#: integer nanoseconds, 1e-3 s +- 1e-16 s) is not a new step size. The gain's change over such a
#: step is of the order of the jitter (1e-13 relative), far below the design's own accuracy, and
#: a redesign per jittered step would cost a Riccati solve per step (and can fail on an
#: ill-conditioned filter of several dampers). The same rule in the C build (mrc_law.c).
DESIGN_STEP_RTOL = 1e-9


#: Bound of the design cache (:func:`_cached_design`): designs and sampled gains kept.
DESIGN_CACHE_SIZE = 64
_DESIGN_CACHE: dict = {}


def _remember(key, value) -> None:
    while _DESIGN_CACHE and len(_DESIGN_CACHE) >= DESIGN_CACHE_SIZE:
        del _DESIGN_CACHE[next(iter(_DESIGN_CACHE))]
    _DESIGN_CACHE[key] = value


def _cached_design(cfg: "ControllerConfig", strategy: int, stories: tuple) -> tuple:
    """``(key, design)``: the clipped-optimal (or Lyapunov) :class:`LQGDesign` of ``cfg`` for the
    damper ``stories``, made once per distinct input and shared (its arrays read-only).

    The key holds every input of the design, exactly: the strategy, the bytes of the nominal
    M, C, K, the LQG weights and intensities (and the Lyapunov weight), the regulated floor
    and the stories; the same inputs give the identical arrays. The sampled gains of
    :meth:`MRControllerLaw.kalman_gain_matrix` are cached under ``(key, dt, row)``. At most
    :data:`DESIGN_CACHE_SIZE` entries, the oldest dropped first (a design study that visits
    many designs recomputes, it never grows the memory).
    """
    ns = cfg.nominal_structure()
    lyapunov = strategy == STRATEGY_LYAPUNOV
    key = ("design", lyapunov, tuple(a.tobytes() for a in ns), tuple(a.shape for a in ns),
           float(cfg.lqg_accel_weight_s4_per_m2), float(cfg.lqg_force_weight_per_N2),
           float(cfg.lqg_ground_accel_intensity_m2_per_s3), float(cfg.lqg_accel_noise_intensity_m2_per_s3),
           float(cfg.lqg_disp_noise_intensity_m2_s), int(cfg.lqg_regulated_floor), tuple(stories),
           float(cfg.lyapunov_displacement_weight) if lyapunov else None)
    design = _DESIGN_CACHE.get(key)
    if design is None:
        design = design_lqg(ns, cfg.lqg_accel_weight_s4_per_m2, cfg.lqg_force_weight_per_N2,
                            cfg.lqg_ground_accel_intensity_m2_per_s3, cfg.lqg_accel_noise_intensity_m2_per_s3,
                            cfg.lqg_disp_noise_intensity_m2_s, regulated_floor=cfg.lqg_regulated_floor,
                            stories=stories)
        if lyapunov:
            # the same sampled Kalman filter; the first row of G gives -B^T P s_hat_k|k
            P = lyapunov_matrix(ns, cfg.lyapunov_displacement_weight)
            design = dataclasses.replace(design, K=design.Bu.T @ P)
        for field in dataclasses.fields(design):
            value = getattr(design, field.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        _remember(key, design)
    return key, design


def same_design_step(designed_s: Optional[float], dt_s: float) -> bool:
    """True if a gain designed for ``designed_s`` serves the step ``dt_s`` (:data:`DESIGN_STEP_RTOL`).

    Parameters
    ----------
    designed_s : float or None
        The step of the design [s]; None: no design yet.
    dt_s : float
        The step [s].

    Returns
    -------
    bool
    """
    return designed_s is not None and abs(dt_s - designed_s) <= DESIGN_STEP_RTOL * designed_s


class MRControllerLaw:
    """Sampled MR-damper controller (DESIGN.md sec 4): one :meth:`step` per communication step.

    Parameters
    ----------
    config : ControllerConfig
    n_stories : int
        Number of floors (length of the absolute-acceleration measurement). The clipped-optimal
        strategy requires the nominal structure to have this many stories.

    Diagnostics (plain floats, valid after :meth:`step`). Signals at the sample ``t_k`` of the
    last step: ``voltage_V`` (= the return value), ``command_force_N`` (fc of the adaptive and
    clipped-optimal strategies, the friction level ``g |P[x1]|`` of modulated homogeneous
    friction; 0.0 in the others), ``estimated_force_N`` (``f_hat = theta_hat . phi_hat`` with ``v_k-1``),
    ``identification_error_N`` (``eps = f_hat - f``), ``z_hat_m`` (the observer state used),
    ``xi_m_per_s`` (reference error ``x1' + q``, computed in every strategy). Estimates
    (already updated to ``t_k+1``): :attr:`damper_estimates` ``(sa, s0, a0, s2, sb)``,
    :attr:`theta_M_hat`, :attr:`theta_S_hat`. ``saturation_count``: measurements clipped to the
    sensor ranges so far.
    """

    def __init__(self, config: ControllerConfig, n_stories: int):
        if not isinstance(config, ControllerConfig):
            raise _fail("config", config, "", "must be a ControllerConfig")
        if (isinstance(n_stories, bool) or not isinstance(n_stories, (int, np.integer))
                or n_stories < 1):
            raise _fail("n_stories", n_stories, "", "must be an integer >= 1")
        self.config = cfg = config
        self.n_stories = n = int(n_stories)
        if n != cfg.n_stories:
            raise _fail("n_stories", n, "", f"must equal the nominal building's {cfg.n_stories} stories")
        self._strategy = cfg.strategy
        # the damper's story j (0-based jj) and the system's damper stories
        self._j = cfg.damper_story - 1
        self._stories = cfg.damper_stories
        self._own = cfg.damper_stories.index(cfg.damper_story)
        self._vmax = cfg.v_max_V
        self._v_passive = min(cfg.passive_voltage_V, cfg.v_max_V)
        # identification constants
        self._s1 = cfg.sigma_1_N_s_per_m
        self._inv_s1 = 1.0 / cfg.sigma_1_N_s_per_m
        self._L = cfg.observer_gain_L
        self._s1L = cfg.sigma_1_N_s_per_m * cfg.observer_gain_L
        self._mu = cfg.mu
        self._delta = cfg.delta
        self._S = cfg.theta_M_scale()
        self._sens = cfg.a0_sensitivity
        self._wmax = 2.0 / (cfg.damper_lower_bounds[2] * cfg.damper_lower_bounds[2])
        self._lo, self._hi = cfg.theta_M_bounds()
        self._zmax = 1.0 / cfg.damper_lower_bounds[2]
        self._eq6 = cfg.eq6_active()
        self._l1 = cfg.lambda1
        self._l2 = cfg.lambda2
        self._trace_max = cfg.gamma_trace_max()
        # robust modifications (README section 4.6); each off at its default
        self._d0 = cfg.dead_zone_N
        self._sigma = cfg.leakage_per_s
        self._th0 = cfg.theta_M0()
        self._gm = cfg.gain_margin
        self._g_cap = 2.0 * cfg.gain_margin
        # reference controller constants
        self._a_ref = 2.0 * cfg.zeta * cfg.omega_rad_per_s
        self._w2 = cfg.omega_rad_per_s * cfg.omega_rad_per_s
        self._kappa = cfg.kappa_N_s_per_m
        self._P = cfg.P_diag
        self._slo = cfg.structure_lower_bounds
        self._shi = cfg.structure_upper_bounds
        # sensor ranges
        self._xr = cfg.max_abs_displacement_m
        self._vr = cfg.max_abs_velocity_m_per_s
        self._ar = cfg.max_abs_accel_m_per_s2
        self._fr = cfg.max_abs_force_N
        self._wc = cfg.ground_velocity_cutoff_rad_per_s
        self._g_fr = cfg.friction_gain_N_per_m
        # clipped-optimal design
        self._lqg = None
        self._kf_cache: dict = {}
        if self._strategy in KALMAN_STRATEGIES:
            self._design_key, self._lqg = _cached_design(cfg, self._strategy, self._stories)
            nd = len(self._stories)
            self._w_vec = np.zeros(3 * n + 2 * nd)
            self._out_vec = np.zeros(2 * n + 1)
        # per-dt cache
        self._dt = None
        self._E_ref = 0.0
        self._G_ref = 0.0
        self._G_kf = None
        self._G_dt = None  # the step the Kalman/LQR gain was designed for
        self._E_g = 0.0
        self._G_g = 0.0
        self._init_state()

    # ---- state ---------------------------------------------------------------------------
    def _init_state(self) -> None:
        cfg = self.config
        self._v_prev = 0.0  # the damper is assumed at 0 V before the first sample
        self._z = 0.0
        self._w = 0.0
        self._th = list(cfg.theta_M0())
        self._gam = [[0.0] * 5 for _ in range(5)]
        for i in range(5):
            self._gam[i][i] = cfg.Gamma_diag[i]
        self._gdiag = list(cfg.Gamma_diag)
        self._q = 0.0
        self._ths = list(cfg.structure_initial_estimates)
        self._xhat = [0.0] * (2 * self.n_stories)
        self._ug = 0.0  # ground-velocity estimate (decentralized bang-bang)
        self._peak = 0.0  # P[x1] (modulated homogeneous friction)
        self._xd_prev = 0.0  # stroke velocity of the previous sample
        self.command_force_N = 0.0
        self.estimated_force_N = 0.0
        self.identification_error_N = 0.0
        self.z_hat_m = 0.0
        self.xi_m_per_s = 0.0
        self.voltage_V = 0.0
        self.saturation_count = 0

    def state_names(self) -> tuple:
        """Names of the entries of :meth:`get_state`.

        Returns
        -------
        tuple of str
        """
        n2 = 2 * self.n_stories
        return (("v_prev_V", "z_hat_m", "w_m2") + tuple(f"theta_M[{i}]" for i in range(5))
                + tuple(f"Gamma[{i}][{j}]" for i in range(5) for j in range(5))
                + ("q_m_per_s",) + tuple(f"theta_S[{i}]" for i in range(n2 + 1))
                + tuple(f"s_hat[{i}]" for i in range(n2))
                + ("command_force_N", "estimated_force_N", "identification_error_N",
                   "z_hat_diag_m", "xi_m_per_s", "voltage_V", "saturation_count",
                   "ground_velocity_m_per_s", "friction_peak_m", "v1_prev_m_per_s"))

    def get_state(self) -> tuple:
        """Every internal state and diagnostic as a tuple of floats (:meth:`state_names`).

        Returns
        -------
        tuple of float
        """
        gam = tuple(self._gam[i][j] for i in range(5) for j in range(5)) if self._eq6 else \
            tuple(self._gdiag[i] if i == j else 0.0 for i in range(5) for j in range(5))
        return ((self._v_prev, self._z, self._w) + tuple(self._th) + gam + (self._q,)
                + tuple(self._ths)
                + tuple(self._xhat)
                + (self.command_force_N, self.estimated_force_N, self.identification_error_N,
                   self.z_hat_m, self.xi_m_per_s, self.voltage_V, float(self.saturation_count),
                   self._ug, self._peak, self._xd_prev))

    def set_state(self, state: Sequence[float]) -> None:
        """Restore a tuple from :meth:`get_state` (length and finiteness checked): the next
        steps then reproduce bit for bit.

        Parameters
        ----------
        state : sequence of float
            What :meth:`get_state` returned.
        """
        names = self.state_names()
        try:
            s = tuple(state)
        except TypeError:
            raise _fail("state", state, "", "must be a sequence of floats") from None
        if len(s) != len(names):
            raise _fail("len(state)", len(s), "", f"must be {len(names)} ({names[0]}..)")
        vals = tuple(_real(f"state[{i}] ({names[i]})", v) for i, v in enumerate(s))
        self._v_prev, self._z, self._w = vals[0], vals[1], vals[2]
        self._th = list(vals[3:8])
        g = vals[8:33]
        self._gam = [list(g[5 * i:5 * i + 5]) for i in range(5)]
        self._gdiag = [g[6 * i] for i in range(5)]
        self._q = vals[33]
        n2 = 2 * self.n_stories
        b = 34 + n2 + 1
        self._ths = list(vals[34:b])
        self._xhat = list(vals[b:b + n2])
        (self.command_force_N, self.estimated_force_N, self.identification_error_N,
         self.z_hat_m, self.xi_m_per_s, self.voltage_V) = vals[b + n2:b + n2 + 6]
        self.saturation_count = int(vals[b + n2 + 6])
        self._ug, self._peak, self._xd_prev = vals[b + n2 + 7:b + n2 + 10]

    # ---- estimates -----------------------------------------------------------------------
    @property
    def theta_M_hat(self) -> tuple:
        """Current ``theta_M_hat = (sa, s0, s1 a0, s1 + s2, sb)`` (paper eq 3)."""
        return tuple(self._th)

    @property
    def damper_estimates(self) -> tuple:
        """Current physical estimates ``(sa, s0, a0, s2, sb)`` (s1 fixed)."""
        return physical_from_theta(self._th, self._s1)

    @property
    def theta_S_hat(self) -> tuple:
        """Current ``theta_S_hat = (K_j1..K_jN, C_j1..C_jN, M_jj)`` of the damper's story j."""
        return tuple(self._ths)

    @property
    def Gamma(self) -> tuple:
        """Current identification gain (5x5, balanced coordinates) as nested tuples."""
        if self._eq6:
            return tuple(tuple(r) for r in self._gam)
        return tuple(tuple(self._gdiag[i] if i == j else 0.0 for j in range(5)) for i in range(5))

    @property
    def state_estimate(self) -> tuple:
        """Kalman estimate ``s_hat_k+1|k`` of the clipped-optimal strategy (zeros otherwise)."""
        return tuple(self._xhat)

    def kalman_gain_matrix(self, dt_s: float):
        """The clipped-optimal strategy's fused per-step matrix ``G`` for the step ``dt_s``
        (``discretize_kalman(design, dt_s)["G"]``, the array :meth:`step` uses), or None for the
        other strategies.

        Parameters
        ----------
        dt_s : float
            Step [s].

        Returns
        -------
        ndarray
        """
        if self._lqg is None:
            return None
        G = self._kf_cache.get(dt_s)
        if G is None:
            key = (self._design_key, float(dt_s), self._own)
            G = _DESIGN_CACHE.get(key)
            if G is None:
                G = discretize_kalman(self._lqg, dt_s, self._own)["G"]
                G.flags.writeable = False
                _remember(key, G)
            self._kf_cache[dt_s] = G
        return G

    # ---- per-dt cache --------------------------------------------------------------------
    def _set_dt(self, h: float) -> None:
        validate_step_size(self.config, h)
        a = self._a_ref
        self._E_ref = math.exp(-a * h)
        self._G_ref = -math.expm1(-a * h) / a
        if self._lqg is not None and not same_design_step(self._G_dt, h):
            self._G_kf = self.kalman_gain_matrix(h)
            self._G_dt = h
        wc = self._wc
        self._E_g = math.exp(-wc * h)
        self._G_g = -math.expm1(-wc * h) / wc
        self._dt = h

    # ---- input conditioning --------------------------------------------------------------
    def _meas(self, name: str, value, rng: float, unit: str) -> float:
        """Slow path of the input check: non-finite -> ValueError; out of range -> saturate."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise _fail(name, value, unit, "must be a real number") from None
        if not math.isfinite(v):
            raise _fail(name, value, unit, "must be finite")
        if -rng <= v <= rng:
            return v
        self.saturation_count += 1
        return rng if v > 0.0 else -rng

    # ---- the step ------------------------------------------------------------------------
    def step(self, displacement_m: Sequence[float], velocity_m_per_s: Sequence[float],
             ground_accel_m_per_s2: float, damper_force_N: float,
             abs_accel_m_per_s2: Sequence[float], dt_s: float,
             other_damper_force_N: Optional[Sequence[float]] = None) -> float:
        """One sample: measurements at ``t_k`` -> voltage held over ``[t_k, t_k+1)``.

        The damper's stroke and stroke velocity are the drift and drift velocity of its story
        j (``x_j - x_j-1``, ``x_j' - x_j-1'``; for j = 1 ``x_1`` and ``x_1'``).

        Raises ValueError naming the input for a non-finite measurement, a wrong number of
        entries, or a step size beyond the discrete limits (:func:`validate_step_size`).

        Parameters
        ----------
        displacement_m : sequence of float
            Displacement of every floor relative to the ground [m] (n_stories values).
        velocity_m_per_s : sequence of float
            Their velocities [m/s].
        ground_accel_m_per_s2 : float
            Ground acceleration [m/s^2].
        damper_force_N : float
            Measured force of this controller's damper [N] (produced with the previous voltage).
        abs_accel_m_per_s2 : sequence of float
            Absolute acceleration of every floor [m/s^2].
        dt_s : float
            The step [s].
        other_damper_force_N : sequence of float, optional
            The force of the damper in story i when that is another controller's damper [N]
            (n_stories values; None: all 0). The adaptive law uses story j+1's, the Kalman
            filter every damper story's.

        Returns
        -------
        float
            The voltage [V] held over the step.
        """
        xr, vr = self._xr, self._vr
        n = self.n_stories
        xg, f = ground_accel_m_per_s2, damper_force_N
        if len(displacement_m) != n:
            raise _fail("displacement_m", displacement_m, "m", f"must have n_stories = {n} entries")
        if len(velocity_m_per_s) != n:
            raise _fail("velocity_m_per_s", velocity_m_per_s, "m/s", f"must have n_stories = {n} entries")
        x = list(displacement_m)
        v = list(velocity_m_per_s)
        if not _within(x, xr):  # else every entry is finite and in range: nothing to do
            for i in range(n):
                if not -xr <= x[i] <= xr:
                    x[i] = self._meas(f"displacement_m[{i}]", x[i], xr, "m")
        if not _within(v, vr):
            for i in range(n):
                if not -vr <= v[i] <= vr:
                    v[i] = self._meas(f"velocity_m_per_s[{i}]", v[i], vr, "m/s")
        ar = self._ar
        if not -ar <= xg <= ar:
            xg = self._meas("ground_accel_m_per_s2", xg, ar, "m/s^2")
        fr = self._fr
        if not -fr <= f <= fr:
            f = self._meas("damper_force_N", f, fr, "N")
        if other_damper_force_N is None:
            fo = [0.0] * n
        else:
            if len(other_damper_force_N) != n:
                raise _fail("other_damper_force_N", other_damper_force_N, "N",
                            f"must have n_stories = {n} entries")
            fo = list(other_damper_force_N)
            if not _within(fo, fr):
                for i in range(n):
                    if not -fr <= fo[i] <= fr:
                        fo[i] = self._meas(f"other_damper_force_N[{i}]", fo[i], fr, "N")
        strategy = self._strategy
        if len(abs_accel_m_per_s2) != n:
            raise _fail("abs_accel_m_per_s2", abs_accel_m_per_s2, "m/s^2",
                        f"must have n_stories = {n} entries")
        if strategy in KALMAN_STRATEGIES:
            acc = [float(a) for a in abs_accel_m_per_s2]
            for i in range(n):
                a = acc[i]
                if not -ar <= a <= ar:
                    acc[i] = self._meas(f"abs_accel_m_per_s2[{i}]", a, ar, "m/s^2")
        elif not _within(abs_accel_m_per_s2, ar):
            for i in range(n):
                a = abs_accel_m_per_s2[i]
                if not -ar <= a <= ar:  # checked (and counted) though unused here
                    self._meas(f"abs_accel_m_per_s2[{i}]", a, ar, "m/s^2")
        # the damper's story j: floor j's motion, the stroke (drift) and its velocity
        j = self._j
        xj, vj = x[j], v[j]
        if j == 0:
            x1, xd = xj, vj
        else:
            x1, xd = xj - x[j - 1], vj - v[j - 1]
        h = dt_s
        if h != self._dt:
            self._set_dt(h)

        # ---- identification error at t_k (paper eqs 3-5), with v_k-1
        z = self._z
        th = self._th
        fhat, eps = self._id_error(xd, f)
        L_eps = self._L_eff(h) * eps

        # ---- reference controller of floor j (paper eqs 9-13 generalised; README section 6)
        q = self._q
        xi = vj + q
        ph5 = self._a_ref * q - self._w2 * xj
        ths = self._ths
        if strategy == STRATEGY_ADAPTIVE:
            # phi_S = (x_1..x_N, x_1'..x_N', 2 zeta w q - w^2 x_j); theta_S . phi_S summed left to
            # right, each product rounded, then added in order (functools.reduce: the loop
            # acc = p_1; acc += p_2; ... in C)
            phi_s = x + v
            phi_s.append(ph5)
            acc_s = functools.reduce(operator.add, map(operator.mul, ths, phi_s))
            f_next = fo[j + 1] if j + 1 < n else 0.0
            fc = self._kappa * xi - acc_s + f_next
            volt, _ = inverse_voltage(fc, z, xd, th, self._s1, L_eps, self._delta, self._vmax)
            # adaptation eq 13 (explicit Euler) + projection: t_i = theta_i - (h xi P_i) phi_i
            c = h * xi
            ths[:] = [lo if t < lo else (hi if t > hi else t)
                      for t, lo, hi in zip([t - c * p * f for t, p, f in zip(ths, self._P, phi_s)],
                                           self._slo, self._shi)]
        elif strategy in KALMAN_STRATEGIES:
            w = self._w_vec
            n2 = 2 * n
            w[:n2] = self._xhat
            w[n2:n2 + n] = acc
            b = n2 + n
            nd = len(self._stories)
            for r, s_ in enumerate(self._stories):  # the drift of every damper story
                w[b + r] = x[0] if s_ == 1 else x[s_ - 1] - x[s_ - 2]
                w[b + nd + r] = f if s_ - 1 == j else fo[s_ - 1]
            out = np.dot(self._G_kf, w, out=self._out_vec)
            vals = out.tolist()
            fc = vals[0]
            self._xhat = vals[1:]
            if strategy == STRATEGY_CLIPPED_OPTIMAL:
                volt = self._vmax if (fc - f) * f > 0.0 else 0.0
            else:  # Lyapunov: fc = -B^T P s_hat_k|k
                volt = self._vmax if fc * f > 0.0 else 0.0
                fc = 0.0
        elif strategy == STRATEGY_DECENTRALIZED_BANG_BANG:
            fc = 0.0  # the absolute velocity of the damper's floor j
            volt = self._vmax if (vj + self._ug) * f > 0.0 else 0.0
        elif strategy == STRATEGY_MAXIMUM_ENERGY_DISSIPATION:
            fc = 0.0
            volt = self._vmax if xd * f > 0.0 else 0.0
        elif strategy == STRATEGY_MODULATED_HOMOGENEOUS_FRICTION:
            self._peak = prior_peak_step(self._peak, x1, xd, self._xd_prev)
            fc = self._g_fr * abs(self._peak)
            volt = self._vmax if fc > abs(f) else 0.0
        else:
            fc = 0.0
            volt = self._v_passive
        self._q = q * self._E_ref + (self._w2 * xj + xg) * self._G_ref
        self._ug = self._ug * self._E_g + xg * self._G_g
        self._xd_prev = xd

        self._id_advance(xd, eps, h)

        # ---- diagnostics and hold
        self._v_prev = volt
        self.voltage_V = volt
        self.command_force_N = fc
        self.estimated_force_N = fhat
        self.identification_error_N = eps
        self.z_hat_m = z
        self.xi_m_per_s = xi
        return volt

    # ---- identification (paper eqs 3-6), shared by step and step_identification ----------
    def _id_error(self, xd: float, f: float) -> tuple:
        """``(f_hat, eps)`` at ``t_k``: ``f_hat = theta_hat . phi(z_hat, x', v_k-1)``."""
        z = self._z
        v0 = self._v_prev
        t1, t2, t3, t4, t5 = self._th
        fhat = (t1 + t2 * v0) * z - t3 * abs(xd) * z + (t4 + t5 * v0) * xd
        return fhat, fhat - f

    def _L_eff(self, h: float) -> float:
        """Observer gain of this step: ``min(L, 1 / (h (sa_hat + s0_hat v_k-1)))``."""
        L = self._L
        if L > 0.0:
            g0h = (self._th[0] + self._th[1] * self._v_prev) * h
            if L * g0h > 1.0:
                return 1.0 / g0h
        return L

    def _id_advance(self, xd: float, eps: float, h: float) -> None:
        """Observer (eq 4) and gradient law (eq 5, optional eq 6) from ``t_k`` to ``t_k+1``,
        with the robust modifications that are switched on (dead zone, gain margin, leakage;
        README section 4.6)."""
        z = self._z
        v0 = self._v_prev
        th = self._th
        t1, t2, t3 = th[0], th[1], th[2]
        a0 = t3 * self._inv_s1
        axd = abs(xd)
        # regressor at t_k (paper eq 3 with z_hat), theta3 entry optionally with the a0
        # sensitivity: d f_hat/d theta3 = -|x'| z_hat + (df_hat/dz_hat) w / s1
        p1 = z
        p2 = z * v0
        p3 = -axd * z
        if self._sens:
            p3 += (t1 + t2 * v0 - t3 * axd) * self._w * self._inv_s1
        p4 = xd
        p5 = xd * v0
        # ---- observer eq 4 over [t_k, t_k+1) with held x' and eps (a0_hat at t_k); the gain
        # is capped so that h L_eff (sa_hat + s0_hat v) <= 1 (README "Observer")
        L_eps = self._L_eff(h) * eps
        if self._sens:
            wn = observer_sensitivity_step(self._w, z, xd, a0, L_eps, h)
            wm = self._wmax
            self._w = wm if wn > wm else (-wm if wn < -wm else wn)
        zn = observer_z_step(z, xd, a0, L_eps, h)
        zm = self._zmax
        self._z = zm if zn > zm else (-zm if zn < -zm else zn)

        # ---- normalised gradient law eq 5 in the balanced coordinates theta = S vartheta:
        # psi = S phi, vartheta -= h Gamma psi eps / N^2, N^2 = mu + psi.psi; explicit Euler,
        # then projection onto the bounds.
        S1, S2, S3, S4, S5 = self._S
        a1 = S1 * p1
        a2 = S2 * p2
        a3 = S3 * p3
        a4 = S4 * p4
        a5 = S5 * p5
        N2 = self._mu + (a1 * a1 + a2 * a2 + a3 * a3 + a4 * a4 + a5 * a5)
        # dead zone (README "Dead zone"): the update is driven by eps_d; the observer above used
        # the raw eps
        d0 = self._d0
        if d0 > 0.0:
            e = eps - d0 if eps > d0 else (eps + d0 if eps < -d0 else 0.0)
        else:
            e = eps
        k = h * e / N2
        lo, hi = self._lo, self._hi
        if not self._eq6:
            g = self._gdiag
            g1 = g[0] * a1
            g2 = g[1] * a2
            g3 = g[2] * a3
            g4 = g[3] * a4
            g5 = g[4] * a5
        else:
            G = self._gam
            gp = [G[i][0] * a1 + G[i][1] * a2 + G[i][2] * a3 + G[i][3] * a4 + G[i][4] * a5
                  for i in range(5)]
            # a posteriori gain Gamma_k+1 psi (README "Eq 6"): per-step gain < 1/lambda2
            g1, g2, g3, g4, g5 = self._update_gamma(gp, (a1, a2, a3, a4, a5), N2, h)
        if self._gm < 1.0:
            # gain margin (README "Gain margin"): the per-step normalised gain
            # g = h psi^T Gamma psi / N^2 (a posteriori Gamma with eq 6) capped at 2 gain_margin
            gk = h * (a1 * g1 + a2 * g2 + a3 * g3 + a4 * g4 + a5 * g5) / N2
            cap = self._g_cap
            if gk > cap:
                k *= cap / gk
        d1 = S1 * g1
        d2 = S2 * g2
        d3 = S3 * g3
        d4 = S4 * g4
        d5 = S5 * g5
        if self._sigma > 0.0:
            # leakage toward theta_M0 (README "Leakage"), before the projection
            hs = h * self._sigma
            th0 = self._th0
            for i, d in enumerate((d1, d2, d3, d4, d5)):
                t = th[i] - k * d - hs * (th[i] - th0[i])
                th[i] = lo[i] if t < lo[i] else (hi[i] if t > hi[i] else t)
            return
        for i, d in enumerate((d1, d2, d3, d4, d5)):
            t = th[i] - k * d
            th[i] = lo[i] if t < lo[i] else (hi[i] if t > hi[i] else t)

    def step_identification(self, v1_m_per_s: float, damper_force_N: float,
                            applied_voltage_V: float, dt_s: float) -> float:
        """Advance only the identification over one step, with an externally chosen voltage.

        For identification experiments (the paper's Fig. 3: sinusoidal strokes at constant
        voltages): ``damper_force_N`` is the force measured at ``t_k`` (produced with the
        previous step's ``applied_voltage_V``); ``applied_voltage_V`` (clipped to
        ``[0, v_max_V]``) is the voltage held over ``[t_k, t_k+1)``. Exactly the observer and
        gradient updates of :meth:`step`; the reference filter and the Kalman filter are not
        advanced. Returns the identification error ``eps`` [N] at ``t_k``.

        Parameters
        ----------
        v1_m_per_s : float
            Piston (floor-1) velocity [m/s].
        damper_force_N : float
            Measured damper force [N].
        applied_voltage_V : float
            The voltage applied over the step [V].
        dt_s : float
            The step [s].

        Returns
        -------
        float
            The estimated force [N].
        """
        xd, f = v1_m_per_s, damper_force_N
        if not -self._vr <= xd <= self._vr:
            xd = self._meas("v1_m_per_s", xd, self._vr, "m/s")
        if not -self._fr <= f <= self._fr:
            f = self._meas("damper_force_N", f, self._fr, "N")
        v = self._meas("applied_voltage_V", applied_voltage_V, math.inf, "V")
        v = 0.0 if v < 0.0 else (self._vmax if v > self._vmax else v)
        if dt_s != self._dt:
            self._set_dt(dt_s)
        fhat, eps = self._id_error(xd, f)
        self._id_advance(xd, eps, dt_s)
        self._v_prev = v
        self.voltage_V = v
        self.estimated_force_N = fhat
        self.identification_error_N = eps
        return eps

    def _update_gamma(self, gp: list, psi: tuple, N2: float, h: float) -> list:
        """Eq 6 over one step, in the form that keeps Gamma symmetric positive definite.

        ``d(Gamma^-1)/dt = -l1 Gamma^-1 + l2 psi_N psi_N^T`` is eq 6 written for the inverse;
        held over the step: ``Gamma^-1_k+1 = e^(-l1 h) Gamma^-1_k + l2 h1 psi_N psi_N^T``,
        ``h1 = (1 - e^(-l1 h))/l1`` (= h at l1 = 0); Sherman-Morrison gives
        ``Gamma_k+1 = e^(l1 h) [Gamma - b Gp Gp^T / (1 + b psi_N^T Gamma psi_N)]`` with
        ``b = l2 h1 e^(l1 h)`` and ``Gp = Gamma psi_N``. Then the trace cap. Returns the a
        posteriori ``Gamma_k+1 psi = e^(l1 h) Gp / (1 + b psi_N^T Gamma psi_N)`` (times the cap
        factor) used by the parameter update.
        """
        l1, l2 = self._l1, self._l2
        G = self._gam
        h1 = h if l1 == 0.0 else -math.expm1(-l1 * h) / l1
        grow = math.exp(l1 * h)
        b = l2 * h1 * grow / N2  # psi_N = psi / N: fold 1/N^2 into b
        pgp = gp[0] * psi[0] + gp[1] * psi[1] + gp[2] * psi[2] + gp[3] * psi[3] + gp[4] * psi[4]
        den = 1.0 + b * pgp
        coef = b / den
        tr = 0.0
        for i in range(5):
            gi = gp[i]
            row = G[i]
            for j in range(5):
                row[j] = grow * (row[j] - coef * gi * gp[j])
            tr += row[i]
        post = grow / den
        if tr > self._trace_max:
            sc = self._trace_max / tr
            post *= sc
            for i in range(5):
                row = G[i]
                for j in range(5):
                    row[j] *= sc
        return [post * g for g in gp]
