"""MR damper physics: the paper's modified LuGre model and the Spencer et al. (1997) plant.

Two models of the same device, both driven by the piston displacement ``x`` and velocity ``x'``
(floor 1 relative to the ground) and the commanded voltage ``v``; the force is positive when it
resists positive ``x'`` (DESIGN.md sec 2, eq 8 sign convention).

* Modified LuGre, paper eqs (1)-(3), corrected in DESIGN.md sec 2::

      f  = sa z + s0 z v + s1 z' + s2 x' + sb x' v,      z' = x' - a0 |x'| z

  The force has direct feedthrough of the voltage. For constant ``x'`` over a step the ``z``
  equation is linear and is advanced exactly (:func:`lugre_z_step`).

* Modified Bouc-Wen of Spencer, Dyke, Sain & Carlson (1997), the "true" plant (DESIGN.md sec 3)::

      f  = c1 y' + k1 (x - x0)
      y' = [alpha z + c0 x' + k0 (x - y)] / (c0 + c1)
      z' = -gamma |x' - y'| z |z|^(n-1) - beta (x' - y') |z|^n + A (x' - y')
      u' = -eta (u - v)
      alpha = alpha_a + alpha_b u,  c1 = c1a + c1b u,  c0 = c0a + c0b u

  The force has no direct feedthrough of the voltage (it acts through the filter state ``u``),
  but has direct feedthrough of ``x`` and ``x'``. The constant preload ``-k1 x0`` (-71.5 N with
  the published values) is *not* reported or applied: a load cell is zeroed at the pre-loaded
  equilibrium (DESIGN.md sec 7), so this module uses ``f = c1 y' + k1 x``. ``x0`` stays in the
  parameters for the record (:meth:`BoucWenParams.preload_N`). Inside a step
  :class:`SpencerBoucWenDamper` integrates the stiff ``(y, z)`` by RK4 with a per-step sub-step
  count from a local stiffness estimate, ``u`` exactly, and by default extrapolates the velocity
  linearly from the previous sample (the constant hold alone costs ~1.4 % force NRMSE at 1 ms).

Per-step code (``force_N``, ``step``, :func:`lugre_z_step`, :func:`lugre_force`,
:func:`clip_voltage`) uses plain floats and :mod:`math` only: it runs once per 1 ms
communication step inside an FMU (a numpy scalar operation costs ~1 us).

This module never imports pythonfmu (it is bundled inside the FMU under another package name) and
imports nothing from the rest of the project.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping, Sequence, Union

import numpy as np

__all__ = [
    "V_MAX_SPENCER_V",
    "LuGreParams",
    "theta_from_physical",
    "physical_from_theta",
    "BoucWenParams",
    "PRESETS",
    "PRESET_SOURCES",
    "LUGRE_FIT_SPENCER_NRMSE",
    "LUGRE_FIT_BENCHMARK_NRMSE",
    "lugre_z_step",
    "lugre_z_derivative",
    "lugre_regressor",
    "lugre_force",
    "clip_voltage",
    "spencer_state_derivative",
    "VELOCITY_HOLDS",
    "too_fast_message",
    "spencer_force",
    "LuGreDamper",
    "SpencerBoucWenDamper",
    "make_damper",
    "params_kind",
    "params_to_dict",
    "params_from_dict",
]

#: Maximum command voltage of the Spencer et al. (1997) damper [V] (0 <= v <= 2.25 V,
#: DESIGN.md sec 3).
V_MAX_SPENCER_V = 2.25


# --------------------------------------------------------------------------------------------
# validation helpers (construction time only, never in the per-step path)
# --------------------------------------------------------------------------------------------
def _check(name: str, value: float, unit: str, ok: bool, rule: str) -> None:
    """Raise ``ValueError("name = value unit: rule")`` unless ``ok``."""
    if not ok:
        unit_txt = f" {unit}" if unit else ""
        raise ValueError(f"{name} = {value!r}{unit_txt}: {rule}")


def _check_real(name: str, value: float, unit: str) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a real number") from None
    _check(name, value, unit, math.isfinite(f), "must be finite")
    return f


def _nonfinite_input(name: str, value: float, unit: str) -> ValueError:
    return ValueError(f"{name} = {value!r} {unit}: must be finite")


# --------------------------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------------------------
# The LuGre model's linear parameters theta_M (paper eq 3) and the physical ones: the one map,
# used by LuGreParams and by the controller's identification (mr_controller_laws).
def theta_from_physical(physical: Sequence[float], sigma_1_N_s_per_m: float) -> tuple:
    """``theta_M = (sa, s0, s1 a0, s1 + s2, sb)`` from ``(sa, s0, a0, s2, sb)`` (paper eq 3).

    Parameters
    ----------
    physical : sequence of float
        ``(sa, s0, a0, s2, sb)``.
    sigma_1_N_s_per_m : float
        The fixed s1 [N s/m].

    Returns
    -------
    tuple of float
    """
    sa, s0, a0, s2, sb = (float(v) for v in physical)
    s1 = float(sigma_1_N_s_per_m)
    return (sa, s0, s1 * a0, s1 + s2, sb)


def physical_from_theta(theta: Sequence[float], sigma_1_N_s_per_m: float) -> tuple:
    """``(sa, s0, a0, s2, sb)`` from ``theta_M`` with s1 fixed: ``a0 = theta3/s1``,
    ``s2 = theta4 - s1`` (DESIGN.md sec 2).

    Parameters
    ----------
    theta : sequence of float
        ``theta_M``.
    sigma_1_N_s_per_m : float
        The fixed s1 [N s/m].

    Returns
    -------
    tuple of float
    """
    t1, t2, t3, t4, t5 = (float(v) for v in theta)
    s1 = float(sigma_1_N_s_per_m)
    return (t1, t2, t3 / s1, t4 - s1, t5)


@dataclass(frozen=True)
class LuGreParams:
    """Modified LuGre damper parameters, paper eqs (1)-(2), units of DESIGN.md sec 2.

    Fields (values of the paper's identified "seed" preset in brackets; source: the paper,
    "Experimental results"; other presets in ``fmus/damper/README.md``).

    Attributes
    ----------
    sigma_a_N_per_m : float
        sa, stiffness of z [N/m] (15.1e3).
    sigma_0_N_per_m_V : float
        s0, voltage-dependent stiffness of z [N/(m V)] (39.5e3).
    sigma_1_N_s_per_m : float
        s1, damping coefficient of z' [N s/m] (0.131). A fixed, known design constant for the
        adaptive identification (DESIGN.md sec 2).
    sigma_2_N_s_per_m : float
        s2, viscous damping [N s/m] (92.5).
    sigma_b_N_s_per_m_V : float
        sb, voltage-dependent viscous damping [N s/(m V)] (24.9).
    a0_per_m : float
        a0 [1/m] (2.85e3); the paper prints "V/N", a misprint (DESIGN.md sec 2). ``1/a0`` is the
        steady-state magnitude of z at constant velocity.

    Rules: every field finite; sa, s0, s1, s2, sb >= 0 (a passive device); a0 > 0.
    Estimates of an adaptive identifier may leave these bounds transiently: keep those as a
    ``theta`` vector, not as ``LuGreParams``.
    """

    sigma_a_N_per_m: float
    sigma_0_N_per_m_V: float
    sigma_1_N_s_per_m: float
    sigma_2_N_s_per_m: float
    sigma_b_N_s_per_m_V: float
    a0_per_m: float

    _UNITS = {
        "sigma_a_N_per_m": "N/m",
        "sigma_0_N_per_m_V": "N/(m V)",
        "sigma_1_N_s_per_m": "N s/m",
        "sigma_2_N_s_per_m": "N s/m",
        "sigma_b_N_s_per_m_V": "N s/(m V)",
        "a0_per_m": "1/m",
    }

    def __post_init__(self) -> None:
        for f in fields(self):
            name = f"LuGreParams.{f.name}"
            val = _check_real(name, getattr(self, f.name), self._UNITS[f.name])
            object.__setattr__(self, f.name, val)
            if f.name == "a0_per_m":
                _check(name, val, "1/m", val > 0.0, "must be finite and > 0")
            else:
                _check(name, val, self._UNITS[f.name], val >= 0.0, "must be finite and >= 0")

    def theta(self) -> np.ndarray:
        """Linear parameter vector of eq (3), DESIGN.md sec 2.

        ``theta_M = (sa, s0, s1 a0, s1 + s2, sb)``, so that ``f = theta_M . phi_M`` with
        ``phi_M`` from :func:`lugre_regressor`.

        Returns
        -------
        ndarray
        """
        physical = (self.sigma_a_N_per_m, self.sigma_0_N_per_m_V, self.a0_per_m, self.sigma_2_N_s_per_m,
                    self.sigma_b_N_s_per_m_V)
        return np.array(theta_from_physical(physical, self.sigma_1_N_s_per_m), dtype=float)

    @classmethod
    def from_theta(cls, theta: Sequence[float], sigma_1_N_s_per_m: float) -> "LuGreParams":
        """Physical parameters from ``theta_M`` and the known design constant ``s1``.

        Only five combinations of the six parameters are identifiable from eq (3); with ``s1``
        fixed: ``a0 = theta3 / s1``, ``s2 = theta4 - s1`` (DESIGN.md sec 2).

        Parameters
        ----------
        theta : sequence of float
            ``theta_M``.
        sigma_1_N_s_per_m : float
            The known s1 [N s/m].

        Returns
        -------
        LuGreParams
        """
        th = [float(t) for t in theta]
        _check("theta", list(theta), "", len(th) == 5, "must have 5 entries (theta_M of eq 3)")
        for i, t in enumerate(th):
            _check(f"theta[{i}]", t, "", math.isfinite(t), "must be finite")
        s1 = _check_real("sigma_1_N_s_per_m", sigma_1_N_s_per_m, "N s/m")
        _check("sigma_1_N_s_per_m", s1, "N s/m", s1 > 0.0,
               "must be finite and > 0 (a0 = theta3 / s1)")
        sa, s0, a0, s2, sb = physical_from_theta(th, s1)
        return cls(sigma_a_N_per_m=sa, sigma_0_N_per_m_V=s0, sigma_1_N_s_per_m=s1, sigma_2_N_s_per_m=s2,
                   sigma_b_N_s_per_m_V=sb, a0_per_m=a0)


@dataclass(frozen=True)
class BoucWenParams:
    """Spencer et al. (1997) modified Bouc-Wen damper parameters, SI.

    Values of the "spencer1997" preset in brackets, from DESIGN.md sec 3 ("as commonly
    reproduced" from Spencer, Dyke, Sain & Carlson, ASCE J. Eng. Mech. 123(3):230-238, 1997,
    converted from N, cm to N, m); see ``fmus/damper/README.md`` for which were checked.

    Attributes
    ----------
    c0a_N_s_per_m : float
        viscous damping at large velocity, voltage-independent part [N s/m] (2100).
    c0b_N_s_per_m_V : float
        voltage-dependent part of c0 [N s/(m V)] (350).
    k0_N_per_m : float
        stiffness at large velocity [N/m] (4690).
    c1a_N_s_per_m : float
        dashpot producing the roll-off at low velocity [N s/m] (28300).
    c1b_N_s_per_m_V : float
        voltage-dependent part of c1 [N s/(m V)] (295).
    k1_N_per_m : float
        accumulator stiffness [N/m] (500).
    x0_m : float
        initial displacement of the accumulator spring k1 [m] (0.143). Kept for the record; the
        preload ``k1 x0`` is removed from the force (load cell zeroed, DESIGN.md sec 7).
    alpha_a_N_per_m : float
        Bouc-Wen evolutionary stiffness, voltage-independent part [N/m] (14000).
    alpha_b_N_per_m_V : float
        voltage-dependent part of alpha [N/(m V)] (69500).
    gamma_per_m2 : float
        Bouc-Wen shape parameter multiplying ``|x'-y'| z |z|^(n-1)`` [1/m^2] (3.63e6).
    beta_per_m2 : float
        Bouc-Wen shape parameter multiplying ``(x'-y') |z|^n`` [1/m^2] (3.63e6).
    A : float
        Bouc-Wen scale [-] (301).
    n : float
        Bouc-Wen exponent [-] (2). The units of gamma and beta (1/m^n) are those of n = 2.
    eta_per_s : float
        bandwidth of the first-order voltage filter u' = -eta (u - v) [1/s] (190).

    Rules: all finite; c0a, c1a > 0; c0b, c1b, k0, k1, alpha_a, alpha_b >= 0; A > 0; n >= 1;
    gamma > 0 and -gamma < beta <= gamma (then z stays bounded by ``(A/(gamma+beta))^(1/n)``
    once there: Ikhouane & Rodellar's bounded class, in Spencer's naming of gamma and beta);
    eta > 0.
    """

    c0a_N_s_per_m: float
    c0b_N_s_per_m_V: float
    k0_N_per_m: float
    c1a_N_s_per_m: float
    c1b_N_s_per_m_V: float
    k1_N_per_m: float
    x0_m: float
    alpha_a_N_per_m: float
    alpha_b_N_per_m_V: float
    gamma_per_m2: float
    beta_per_m2: float
    A: float
    n: float
    eta_per_s: float

    _UNITS = {
        "c0a_N_s_per_m": "N s/m",
        "c0b_N_s_per_m_V": "N s/(m V)",
        "k0_N_per_m": "N/m",
        "c1a_N_s_per_m": "N s/m",
        "c1b_N_s_per_m_V": "N s/(m V)",
        "k1_N_per_m": "N/m",
        "x0_m": "m",
        "alpha_a_N_per_m": "N/m",
        "alpha_b_N_per_m_V": "N/(m V)",
        "gamma_per_m2": "1/m^2",
        "beta_per_m2": "1/m^2",
        "A": "",
        "n": "",
        "eta_per_s": "1/s",
    }

    def __post_init__(self) -> None:
        vals = {}
        for f in fields(self):
            val = _check_real(f"BoucWenParams.{f.name}", getattr(self, f.name),
                              self._UNITS[f.name])
            object.__setattr__(self, f.name, val)
            vals[f.name] = val

        def rule(name: str, ok: bool, text: str) -> None:
            _check(f"BoucWenParams.{name}", vals[name], self._UNITS[name], ok, text)

        for name in ("c0a_N_s_per_m", "c1a_N_s_per_m", "A", "eta_per_s", "gamma_per_m2"):
            rule(name, vals[name] > 0.0, "must be finite and > 0")
        for name in ("c0b_N_s_per_m_V", "c1b_N_s_per_m_V", "k0_N_per_m", "k1_N_per_m",
                     "alpha_a_N_per_m", "alpha_b_N_per_m_V"):
            rule(name, vals[name] >= 0.0, "must be finite and >= 0")
        rule("n", vals["n"] >= 1.0, "must be finite and >= 1")
        g = vals["gamma_per_m2"]
        rule("beta_per_m2", -g < vals["beta_per_m2"] <= g,
             f"must satisfy -gamma < beta <= gamma (gamma = {g!r} 1/m^2) for a bounded z")

    def preload_N(self) -> float:
        """Accumulator preload ``k1 x0`` [N] that the zeroed load cell removes (DESIGN sec 7).

        Returns
        -------
        float
        """
        return self.k1_N_per_m * self.x0_m

    def z_bound_m(self) -> float:
        """Bound ``(A / (gamma + beta))^(1/n)`` of |z| [m], reached at steady sliding.

        Returns
        -------
        float
        """
        return (self.A / (self.gamma_per_m2 + self.beta_per_m2)) ** (1.0 / self.n)


DamperParams = Union[LuGreParams, BoucWenParams]


# --------------------------------------------------------------------------------------------
# presets
# --------------------------------------------------------------------------------------------
#: The paper's identified parameters ("Experimental results" section; a0 unit corrected to 1/m,
#: DESIGN.md sec 3). Identified on a Lord RD-1097-01 damper, about a hundred times smaller than
#: the Spencer damper (DESIGN.md sec 7).
_SEED = LuGreParams(
    sigma_a_N_per_m=15.1e3,
    sigma_0_N_per_m_V=39.5e3,
    sigma_1_N_s_per_m=0.131,
    sigma_2_N_s_per_m=92.5,
    sigma_b_N_s_per_m_V=24.9,
    a0_per_m=2.85e3,
)

#: Spencer et al. (1997) as reproduced in DESIGN.md sec 3 (N, cm converted to SI).
_SPENCER1997 = BoucWenParams(
    c0a_N_s_per_m=2100.0,
    c0b_N_s_per_m_V=350.0,
    k0_N_per_m=4690.0,
    c1a_N_s_per_m=28300.0,
    c1b_N_s_per_m_V=295.0,
    k1_N_per_m=500.0,
    x0_m=0.143,
    alpha_a_N_per_m=14000.0,
    alpha_b_N_per_m_V=69500.0,
    gamma_per_m2=3.63e6,
    beta_per_m2=3.63e6,
    A=301.0,
    n=2.0,
    eta_per_s=190.0,
)

# BEGIN lugre_fit_spencer (written by scripts/fit_lugre_to_spencer.py --write; do not edit)
#: Least-squares fit of all six LuGre parameters to the "spencer1997" plant by
#: scripts/fit_lugre_to_spencer.py: sinusoids of 0.5, 1, 2, 5, 15 mm at 1, 2.5, 5 Hz and
#: 0, 0.75, 1.5, 2.25 V, both models stepped at 1 ms, last of two periods scored. Reported fit
#: error: overall NRMSE 0.4317; worst case 0.8648 (15.0 mm  5.0 Hz 2.25 V).
_LUGRE_FIT_SPENCER = LuGreParams(
    sigma_a_N_per_m=2870238.0,
    sigma_0_N_per_m_V=140768.4,
    sigma_1_N_s_per_m=11279.08,
    sigma_2_N_s_per_m=2110.398,
    sigma_b_N_s_per_m_V=3361.068,
    a0_per_m=37120.35,
)
#: Fit error reported by the script: sqrt(mean over the cases of NRMSE_i^2), NRMSE_i =
#: rms(f_lugre - f_spencer) / rms(f_spencer) over the scored period of case i.
LUGRE_FIT_SPENCER_NRMSE = 0.431669
# END lugre_fit_spencer

# BEGIN lugre_fit_benchmark (written by scripts/fit_lugre_to_benchmark.py --write; do not edit)
#: Least-squares fit of all six LuGre parameters to the "spencer1997" plant as the default
#: benchmark drives it: the design study's training motions (El Centro x5, band-limited seed 1)
#: under passive 0 / 0.75 / 1.5 / 2.25 V and clipped-optimal control, 1 ms, every sample scored.
#: Fit error: overall NRMSE 0.3482; worst run 0.5853 (El Centro, clipped-optimal); the
#: lugre_fit_spencer preset on the same runs: 0.4378.
_LUGRE_FIT_BENCHMARK = LuGreParams(
    sigma_a_N_per_m=553595.5,
    sigma_0_N_per_m_V=6.907277e-38,
    sigma_1_N_s_per_m=10880.38,
    sigma_2_N_s_per_m=3447.645,
    sigma_b_N_s_per_m_V=8085.746,
    a0_per_m=9623.973,
)
#: Fit error reported by the script: sqrt(mean over the runs of NRMSE_i^2).
LUGRE_FIT_BENCHMARK_NRMSE = 0.348216
# END lugre_fit_benchmark

#: Damper presets by name. Sources in :data:`PRESET_SOURCES` and ``fmus/damper/README.md``.
PRESETS: dict[str, DamperParams] = {
    "seed": _SEED,
    "spencer1997": _SPENCER1997,
    "lugre_fit_spencer": _LUGRE_FIT_SPENCER,
    "lugre_fit_benchmark": _LUGRE_FIT_BENCHMARK,
}

#: One-line source of each preset.
PRESET_SOURCES: dict[str, str] = {
    "seed": "paper, 'Experimental results' (identified LuGre parameters; a0 unit corrected "
            "to 1/m per DESIGN.md sec 2)",
    "spencer1997": "Spencer, Dyke, Sain & Carlson (1997), ASCE J. Eng. Mech. 123(3), as "
                   "reproduced in DESIGN.md sec 3",
    "lugre_fit_spencer": "least-squares fit to 'spencer1997' by scripts/fit_lugre_to_spencer.py",
    "lugre_fit_benchmark": "least-squares fit to 'spencer1997' as the default benchmark drives it (its "
                           "training motions) by scripts/fit_lugre_to_benchmark.py",
}


# --------------------------------------------------------------------------------------------
# LuGre: pure per-step functions
# --------------------------------------------------------------------------------------------
def lugre_z_step(z_m: float, velocity_m_per_s: float, a0_per_m: float, dt_s: float) -> float:
    """Exact update of the LuGre internal state over ``dt`` at constant velocity.

    Paper eq (2) / DESIGN.md sec 2: ``z' = x' - a0 |x'| z``. At constant ``x' != 0`` this is
    linear with solution ``z(t) = zs + (z0 - zs) exp(-a0 |x'| t)``, ``zs = sign(x') / a0``;
    written with ``expm1`` so that small ``a0 |x'| dt`` keeps full precision. At ``x' = 0`` z is
    frozen. If ``|z0| <= 1/a0`` the result is a convex combination of ``z0`` and ``zs``, so
    ``|z| <= 1/a0`` stays true. No input checks (hot path): the damper classes check.

    Parameters
    ----------
    z_m : float
        Internal state [m].
    velocity_m_per_s : float
        Piston velocity [m/s], held.
    a0_per_m : float
        a0 [1/m].
    dt_s : float
        Step [s].

    Returns
    -------
    float
        The new state [m].
    """
    if velocity_m_per_s == 0.0:
        return z_m
    zs = math.copysign(1.0 / a0_per_m, velocity_m_per_s)
    return z_m + (zs - z_m) * -math.expm1(-a0_per_m * abs(velocity_m_per_s) * dt_s)


def lugre_z_derivative(z_m: float, velocity_m_per_s: float, a0_per_m: float) -> float:
    """Right-hand side of paper eq (2), ``z' = x' - a0 |x'| z`` [m/s] (for monolithic solvers).

    Parameters
    ----------
    z_m : float
        Internal state [m].
    velocity_m_per_s : float
        Piston velocity [m/s].
    a0_per_m : float
        a0 [1/m].

    Returns
    -------
    float
    """
    return velocity_m_per_s - a0_per_m * abs(velocity_m_per_s) * z_m


def lugre_regressor(z_m: float, velocity_m_per_s: float, voltage_V: float) -> tuple:
    """Regressor of eq (3): ``phi_M = (z, z v, -|x'| z, x', x' v)`` (DESIGN.md sec 2).

    Parameters
    ----------
    z_m : float
        Internal state [m].
    velocity_m_per_s : float
        Piston velocity [m/s].
    voltage_V : float
        Voltage [V].

    Returns
    -------
    tuple of float
    """
    return (
        z_m,
        z_m * voltage_V,
        -abs(velocity_m_per_s) * z_m,
        velocity_m_per_s,
        velocity_m_per_s * voltage_V,
    )


def lugre_force(z_m: float, velocity_m_per_s: float, voltage_V: float, p: LuGreParams) -> float:
    """Damper force [N], paper eq (1) with eq (2) substituted for ``z'`` (= eq 3).

    ``f = sa z + s0 z v + s1 (x' - a0 |x'| z) + s2 x' + sb x' v``. Equal to
    ``p.theta() . lugre_regressor(z, x', v)``. No clipping of ``v`` here.

    Parameters
    ----------
    z_m : float
        Internal state [m].
    velocity_m_per_s : float
        Piston velocity [m/s].
    voltage_V : float
        Voltage [V].
    p : LuGreParams
        Parameters.

    Returns
    -------
    float
    """
    xd = velocity_m_per_s
    zd = xd - p.a0_per_m * abs(xd) * z_m
    return (
        (p.sigma_a_N_per_m + p.sigma_0_N_per_m_V * voltage_V) * z_m
        + p.sigma_1_N_s_per_m * zd
        + (p.sigma_2_N_s_per_m + p.sigma_b_N_s_per_m_V * voltage_V) * xd
    )


def clip_voltage(voltage_V: float, v_max_V: float) -> tuple:
    """Clip a command to the damper's range: ``(min(max(v, 0), v_max), was_clipped)``.

    The damper can only dissipate and its driver saturates (DESIGN.md sec 2, ``SAT``).
    ``v`` exactly 0 or ``v_max`` is not counted as clipped. Raises ValueError on a non-finite
    ``voltage_V``.

    Parameters
    ----------
    voltage_V : float
        The command [V].
    v_max_V : float
        Maximum voltage [V].

    Returns
    -------
    tuple
        ``(clipped voltage, was_clipped)``.
    """
    if 0.0 <= voltage_V <= v_max_V:
        return float(voltage_V), False
    if -math.inf < voltage_V < 0.0:
        return 0.0, True
    if v_max_V < voltage_V < math.inf:
        return float(v_max_V), True
    raise _nonfinite_input("voltage_V", voltage_V, "V")


# --------------------------------------------------------------------------------------------
# Spencer modified Bouc-Wen: pure functions (reference / monolithic solvers; not hot path)
# --------------------------------------------------------------------------------------------
def spencer_state_derivative(y_m: float, z_m: float, u_V: float, displacement_m: float,
                             velocity_m_per_s: float, voltage_V: float,
                             p: BoucWenParams) -> tuple:
    """``(y', z', u')`` of the Spencer et al. (1997) model (module docstring equations).

    ``voltage_V`` is the (already clipped) command ``v`` driving the filter. Plain floats; meant
    for monolithic reference solvers (e.g. ``solve_ivp``), not for the per-step path.

    Parameters
    ----------
    y_m, z_m : float
        Internal displacement and Bouc-Wen state [m].
    u_V : float
        Filtered voltage [V].
    displacement_m, velocity_m_per_s : float
        Piston displacement [m] and velocity [m/s].
    voltage_V : float
        Command voltage [V].
    p : BoucWenParams
        Parameters.

    Returns
    -------
    tuple of float
        ``(y', z', u')``.
    """
    u = u_V
    c0 = p.c0a_N_s_per_m + p.c0b_N_s_per_m_V * u
    c1 = p.c1a_N_s_per_m + p.c1b_N_s_per_m_V * u
    alpha = p.alpha_a_N_per_m + p.alpha_b_N_per_m_V * u
    yd = (alpha * z_m + c0 * velocity_m_per_s + p.k0_N_per_m * (displacement_m - y_m)) / (c0 + c1)
    d = velocity_m_per_s - yd
    az = abs(z_m)
    azn1 = az ** (p.n - 1.0)
    zd = -p.gamma_per_m2 * abs(d) * z_m * azn1 - p.beta_per_m2 * d * az * azn1 + p.A * d
    ud = -p.eta_per_s * (u - voltage_V)
    return yd, zd, ud


def spencer_force(y_m: float, z_m: float, u_V: float, displacement_m: float,
                  velocity_m_per_s: float, p: BoucWenParams) -> float:
    """Force [N] of the Spencer model with the load cell zeroed: ``f = c1 y' + k1 x``.

    The published ``f = c1 y' + k1 (x - x0)`` minus its constant preload ``-k1 x0``
    (DESIGN.md sec 7).

    Parameters
    ----------
    y_m, z_m : float
        Internal displacement and Bouc-Wen state [m].
    u_V : float
        Filtered voltage [V].
    displacement_m, velocity_m_per_s : float
        Piston displacement [m] and velocity [m/s].
    p : BoucWenParams
        Parameters.

    Returns
    -------
    float
    """
    u = u_V
    c0 = p.c0a_N_s_per_m + p.c0b_N_s_per_m_V * u
    c1 = p.c1a_N_s_per_m + p.c1b_N_s_per_m_V * u
    alpha = p.alpha_a_N_per_m + p.alpha_b_N_per_m_V * u
    yd = (alpha * z_m + c0 * velocity_m_per_s + p.k0_N_per_m * (displacement_m - y_m)) / (c0 + c1)
    return c1 * yd + p.k1_N_per_m * displacement_m


# --------------------------------------------------------------------------------------------
# damper classes (the FMU wraps these)
# --------------------------------------------------------------------------------------------
def _check_v_max(v_max_V: float) -> float:
    v = _check_real("v_max_V", v_max_V, "V")
    _check("v_max_V", v, "V", v > 0.0, "must be finite and > 0")
    return v


class LuGreDamper:
    """Modified LuGre damper (paper eqs 1-3) with the exact constant-velocity z update.

    State: ``z_m`` (0 at start). The force has direct feedthrough of the voltage:
    :meth:`force_N` evaluates eq (3) at the current ``z`` with the given (clipped) inputs.
    :meth:`step` holds ``x'`` and ``v`` constant over ``dt`` and applies :func:`lugre_z_step`
    (the voltage does not enter the z dynamics).

    Parameters
    ----------
    params : LuGreParams
        The model's parameters.
    v_max_V : float
        Maximum voltage [V]: commands are clipped to ``[0, v_max_V]``.

    Attributes
    ----------
    params : LuGreParams
    v_max_V : float
        Upper voltage limit [V].
    clip_count : int
        Number of :meth:`step` calls whose command voltage was outside ``[0, v_max_V]``.
    filtered_voltage_V : float
        Clipped voltage applied by the last :meth:`step` [V] (0 at start). LuGre has no voltage
        filter; the name matches :class:`SpencerBoucWenDamper`.
    """

    #: Names of the entries of :meth:`get_state`.
    STATE_NAMES = ("z_m", "filtered_voltage_V", "clip_count")

    def __init__(self, params: LuGreParams, v_max_V: float = V_MAX_SPENCER_V):
        if not isinstance(params, LuGreParams):
            raise ValueError(f"params = {params!r}: must be a LuGreParams")
        self.params = params
        self.v_max_V = _check_v_max(v_max_V)
        p = params
        self._sa = p.sigma_a_N_per_m
        self._s0 = p.sigma_0_N_per_m_V
        self._s1 = p.sigma_1_N_s_per_m
        self._s2 = p.sigma_2_N_s_per_m
        self._sb = p.sigma_b_N_s_per_m_V
        self._a0 = p.a0_per_m
        self._zmax = 1.0 / p.a0_per_m
        self.z_m = 0.0
        self.filtered_voltage_V = 0.0
        self.clip_count = 0

    @property
    def y_m(self) -> float:
        """No Bouc-Wen internal displacement in LuGre: always 0.0 [m]."""
        return 0.0

    def force_N(self, displacement_m: float, velocity_m_per_s: float, voltage_V: float) -> float:
        """Force [N] at the current state for these inputs, eq (3) (direct feedthrough of v).

        ``voltage_V`` is clipped to ``[0, v_max_V]`` (not counted: only :meth:`step` counts).
        ``displacement_m`` does not enter the LuGre force; it is checked for finiteness only.

        Parameters
        ----------
        displacement_m : float
            Piston displacement [m].
        velocity_m_per_s : float
            Piston velocity [m/s].
        voltage_V : float
            Command voltage [V] (clipped).

        Returns
        -------
        float
        """
        xd = velocity_m_per_s
        if not (math.isfinite(displacement_m)):
            raise _nonfinite_input("displacement_m", displacement_m, "m")
        if not (math.isfinite(xd)):
            raise _nonfinite_input("velocity_m_per_s", xd, "m/s")
        v = voltage_V
        if not (0.0 <= v <= self.v_max_V):
            if -math.inf < v < 0.0:
                v = 0.0
            elif self.v_max_V < v < math.inf:
                v = self.v_max_V
            else:
                raise _nonfinite_input("voltage_V", voltage_V, "V")
        z = self.z_m
        return ((self._sa + self._s0 * v) * z + self._s1 * (xd - self._a0 * abs(xd) * z)
                + (self._s2 + self._sb * v) * xd)

    def step(self, displacement_m: float, velocity_m_per_s: float, voltage_V: float,
             dt_s: float) -> None:
        """Advance ``z`` over ``dt_s`` holding the inputs (exact, :func:`lugre_z_step`).

        Parameters
        ----------
        displacement_m : float
            Piston displacement [m].
        velocity_m_per_s : float
            Piston velocity [m/s].
        voltage_V : float
            Command voltage [V] (clipped).
        dt_s : float
            Step [s].
        """
        xd = velocity_m_per_s
        if not (math.isfinite(displacement_m)):
            raise _nonfinite_input("displacement_m", displacement_m, "m")
        if not (math.isfinite(xd)):
            raise _nonfinite_input("velocity_m_per_s", xd, "m/s")
        if not (dt_s > 0.0 and dt_s < math.inf):
            raise ValueError(f"dt_s = {dt_s!r} s: must be finite and > 0")
        v = voltage_V
        if not (0.0 <= v <= self.v_max_V):
            if -math.inf < v < 0.0:
                v = 0.0
            elif self.v_max_V < v < math.inf:
                v = self.v_max_V
            else:
                raise _nonfinite_input("voltage_V", voltage_V, "V")
            self.clip_count += 1
        self.filtered_voltage_V = v
        if xd != 0.0:
            a0 = self._a0
            z = self.z_m
            zs = self._zmax if xd > 0.0 else -self._zmax
            self.z_m = z + (zs - z) * -math.expm1(-a0 * abs(xd) * dt_s)

    def get_state(self) -> tuple:
        """Full internal state, entries named by :attr:`STATE_NAMES`.

        Returns
        -------
        tuple of float
        """
        return (self.z_m, self.filtered_voltage_V, float(self.clip_count))

    def set_state(self, state: Sequence[float]) -> None:
        """Restore a tuple from :meth:`get_state` (length and finiteness checked).

        Parameters
        ----------
        state : sequence of float
            What :meth:`get_state` returned.
        """
        s = tuple(state)
        if len(s) != len(self.STATE_NAMES):
            raise ValueError(f"state = {s!r}: must have {len(self.STATE_NAMES)} entries "
                             f"{self.STATE_NAMES}")
        for name, val in zip(self.STATE_NAMES, s):
            _check_real(f"state.{name}", val, "")
        self.z_m = float(s[0])
        self.filtered_voltage_V = float(s[1])
        self.clip_count = int(s[2])


#: RK4 sub-step rule of :class:`SpencerBoucWenDamper`: the sub-steps of one step are chosen so
#: that ``h_sub * lambda_est <= _RK4_H_LAMBDA`` (lambda_est: local stiffness estimate, see the
#: class docstring). Classical RK4 is stable for real eigenvalues up to h*lambda = 2.785. With
#: 1.5 the integrator error (against solve_ivp of the same held input) is ~1e-5..1e-4 NRMSE at
#: the 1.5 cm / 2.5 Hz test, far below the 1 % budget (numbers in fmus/damper/README.md,
#: checked by tests/physics/test_damper_models.py); 2.0-2.7 gave ~1e-3 at 2.25 V.
_RK4_H_LAMBDA = 1.5
#: Upper limit of sub-steps per step; beyond it the inputs are unphysical for this device.
_RK4_MAX_SUBSTEPS = 20000

def too_fast_message(velocity_m_per_s: float, dt_s: float, substeps: int) -> str:
    """Why :meth:`SpencerBoucWenDamper.step` refuses a step needing ``substeps`` RK4 sub-steps
    (more than ``_RK4_MAX_SUBSTEPS``); also the compiled closed loop's message.

    Parameters
    ----------
    velocity_m_per_s : float
        Piston velocity [m/s].
    dt_s : float
        Step [s].
    substeps : int
        The RK4 sub-steps it would need.

    Returns
    -------
    str
    """
    return (f"velocity_m_per_s = {velocity_m_per_s!r} m/s: too fast for dt_s = {dt_s!r} s (needs {substeps} "
            f"RK4 sub-steps > {_RK4_MAX_SUBSTEPS})")


#: Velocity hold inside one step of :class:`SpencerBoucWenDamper`.
VELOCITY_HOLDS = ("linear", "constant")


class SpencerBoucWenDamper:
    """Spencer et al. (1997) modified Bouc-Wen damper, the "true" plant (DESIGN.md sec 3).

    State ``(y, z, u)``, all 0 at start (the pre-loaded equilibrium, load cell zeroed).

    Inputs inside one step of length ``h`` (``0 <= tau <= h``):

    * ``velocity_hold="linear"`` (default): the velocity is extrapolated linearly from the
      previous step's sample, ``x'(tau) = x'_k + s tau`` with ``s = (x'_k - x'_{k-1}) / h_{k-1}``,
      and ``x(tau) = x_k + x'_k tau + s tau^2 / 2``. Why: with the velocity held constant the
      hold alone costs ~1.4 % NRMSE in force at the 1.5 cm / 2.5 Hz, 1 ms test (the state lags
      by ~h/2); the extrapolation makes the hold error second order in h. ``s = 0`` on the first
      step (and after :meth:`reset_input_history`).
    * ``velocity_hold="constant"``: ``x'(tau) = x'_k``, ``x(tau) = x_k + x'_k tau``.

    The command is clipped, ``v = clip(v_k, 0, v_max)``, and held. Then ``u`` has the exact
    update ``u(tau) = v + (u_k - v) exp(-eta tau)``, evaluated at the RK4 stage times, and
    ``(y, z)`` are integrated by classical RK4 with a number of sub-steps chosen per step from a
    local stiffness estimate

        lambda = (A alpha + k0) / (c0 + c1) + n (gamma + |beta|) |z|^(n-1) |x' - y'|

    (the z-loop gain through ``y'`` plus ``|dz'/dz|`` of the Bouc-Wen equation), with
    ``alpha, c0 + c1`` at ``max(u_k, v)``, ``|x' - y'|`` at least the largest ``|x'|`` of the
    step, and ``|z|`` raised by its largest growth in the step (``A |x'-y'| h``, capped at the
    bound of |z|). Sub-steps: ``floor(h lambda / 1.5) + 1`` (RK4's real-axis stability limit is
    h lambda = 2.785). Pure ``math`` floats.

    Force (:meth:`force_N`): ``f = c1(u) y' + k1 x`` (preload ``k1 x0`` removed, DESIGN.md
    sec 7), direct feedthrough of ``x`` and ``x'`` (through ``y'``), none of the voltage.

    Parameters
    ----------
    params : BoucWenParams
        The model's parameters.
    v_max_V : float
        Maximum voltage [V]: commands are clipped to ``[0, v_max_V]``.
    velocity_hold : {"linear", "constant"}
        How the piston velocity is held over a step (see above).

    Attributes
    ----------
    params : BoucWenParams
    v_max_V : float
    velocity_hold : str
    clip_count : int
        Number of :meth:`step` calls whose command voltage was outside ``[0, v_max_V]``.
    y_m, z_m : float
        Bouc-Wen internal displacement [m] and evolutionary variable [m].
    filtered_voltage_V : float
        Filter state ``u`` [V].
    last_substeps : int
        RK4 sub-steps used by the last :meth:`step` (diagnostic, not part of the state).
    """

    #: Names of the entries of :meth:`get_state`. ``prev_velocity_m_per_s`` and ``prev_dt_s``
    #: are the input history of the linear velocity hold (``prev_dt_s = 0``: none).
    STATE_NAMES = ("y_m", "z_m", "u_V", "clip_count", "prev_velocity_m_per_s", "prev_dt_s")

    def __init__(self, params: BoucWenParams, v_max_V: float = V_MAX_SPENCER_V,
                 velocity_hold: str = "linear"):
        if not isinstance(params, BoucWenParams):
            raise ValueError(f"params = {params!r}: must be a BoucWenParams")
        if velocity_hold not in VELOCITY_HOLDS:
            raise ValueError(f"velocity_hold = {velocity_hold!r}: must be one of "
                             f"{VELOCITY_HOLDS}")
        self.params = params
        self.v_max_V = _check_v_max(v_max_V)
        self.velocity_hold = velocity_hold
        self._linear_hold = velocity_hold == "linear"
        p = params
        self._c0a, self._c0b = p.c0a_N_s_per_m, p.c0b_N_s_per_m_V
        self._c1a, self._c1b = p.c1a_N_s_per_m, p.c1b_N_s_per_m_V
        self._csa = p.c0a_N_s_per_m + p.c1a_N_s_per_m
        self._csb = p.c0b_N_s_per_m_V + p.c1b_N_s_per_m_V
        self._aa, self._ab = p.alpha_a_N_per_m, p.alpha_b_N_per_m_V
        self._k0, self._k1 = p.k0_N_per_m, p.k1_N_per_m
        self._gam, self._beta = p.gamma_per_m2, p.beta_per_m2
        self._A, self._n, self._eta = p.A, p.n, p.eta_per_s
        self._zbound = p.z_bound_m()
        self._n_is_2 = p.n == 2.0
        self.y_m = 0.0
        self.z_m = 0.0
        self.filtered_voltage_V = 0.0
        self.clip_count = 0
        self._xd_prev = 0.0
        self._dt_prev = 0.0
        self.last_substeps = 0

    def reset_input_history(self) -> None:
        """Forget the previous velocity sample (the next step uses a constant hold)."""
        self._xd_prev = 0.0
        self._dt_prev = 0.0

    # ---- force ---------------------------------------------------------------------------
    def force_N(self, displacement_m: float, velocity_m_per_s: float, voltage_V: float) -> float:
        """Force [N] at the current state for these inputs: ``c1(u) y' + k1 x``.

        ``voltage_V`` is checked for finiteness only: it acts through the filter state ``u``
        and so has no direct feedthrough (no algebraic loop, DESIGN.md sec 7).

        Parameters
        ----------
        displacement_m : float
            Piston displacement [m].
        velocity_m_per_s : float
            Piston velocity [m/s].
        voltage_V : float
            Command voltage [V] (the force depends on it through the filtered voltage only).

        Returns
        -------
        float
        """
        x = displacement_m
        xd = velocity_m_per_s
        if not (math.isfinite(x)):
            raise _nonfinite_input("displacement_m", x, "m")
        if not (math.isfinite(xd)):
            raise _nonfinite_input("velocity_m_per_s", xd, "m/s")
        if not (math.isfinite(voltage_V)):
            raise _nonfinite_input("voltage_V", voltage_V, "V")
        u = self.filtered_voltage_V
        c0 = self._c0a + self._c0b * u
        c1 = self._c1a + self._c1b * u
        yd = ((self._aa + self._ab * u) * self.z_m + c0 * xd + self._k0 * (x - self.y_m)) / (c0 + c1)
        return c1 * yd + self._k1 * x

    # ---- step ----------------------------------------------------------------------------
    def step(self, displacement_m: float, velocity_m_per_s: float, voltage_V: float,
             dt_s: float) -> None:
        """Advance ``(y, z, u)`` over ``dt_s`` with the inputs held (see class docstring).

        Parameters
        ----------
        displacement_m : float
            Piston displacement [m].
        velocity_m_per_s : float
            Piston velocity [m/s].
        voltage_V : float
            Command voltage [V] (clipped).
        dt_s : float
            Step [s].
        """
        x0 = displacement_m
        xd = velocity_m_per_s
        if not (math.isfinite(x0)):
            raise _nonfinite_input("displacement_m", x0, "m")
        if not (math.isfinite(xd)):
            raise _nonfinite_input("velocity_m_per_s", xd, "m/s")
        h = dt_s
        if not (h > 0.0 and h < math.inf):
            raise ValueError(f"dt_s = {h!r} s: must be finite and > 0")
        v = voltage_V
        clipped = False
        if not (0.0 <= v <= self.v_max_V):
            if -math.inf < v < 0.0:
                v = 0.0
            elif self.v_max_V < v < math.inf:
                v = self.v_max_V
            else:
                raise _nonfinite_input("voltage_V", voltage_V, "V")
            clipped = True

        # velocity slope inside the step (linear hold) from the previous sample
        if self._linear_hold and self._dt_prev > 0.0:
            sl = (xd - self._xd_prev) / self._dt_prev
        else:
            sl = 0.0

        y = self.y_m
        z = self.z_m
        u0 = self.filtered_voltage_V
        aa, ab = self._aa, self._ab
        c0a, c0b = self._c0a, self._c0b
        csa, csb = self._csa, self._csb
        k0 = self._k0
        gam, beta, A = self._gam, self._beta, self._A

        # --- local stiffness estimate -> number of RK4 sub-steps
        uh = u0 if u0 > v else v
        cs = csa + csb * uh
        al = aa + ab * uh
        yd = (al * z + (c0a + c0b * u0) * xd + k0 * (x0 - y)) / (csa + csb * u0)
        d = abs(xd - yd)
        axd = abs(xd)
        axe = abs(xd + sl * h)
        if axe > axd:
            axd = axe
        if axd > d:
            d = axd
        az = abs(z)
        zb = self._zbound
        az_hi = az + A * d * h
        if az_hi > zb:
            az_hi = az if az > zb else zb
        if self._n_is_2:
            lam = (A * al + k0) / cs + 2.0 * (gam + abs(beta)) * az_hi * d
        else:
            n = self._n
            lam = (A * al + k0) / cs + n * (gam + abs(beta)) * az_hi ** (n - 1.0) * d
        nsub = int(h * lam * (1.0 / _RK4_H_LAMBDA)) + 1
        if nsub > _RK4_MAX_SUBSTEPS:
            raise ValueError(too_fast_message(xd, h, nsub))
        self.last_substeps = nsub

        # --- RK4 on (y, z) with the exact u(tau) and the held x(tau), x'(tau) at stage times
        hs = h / nsub
        hs2 = 0.5 * hs
        hs6 = hs / 6.0
        dvm = sl * hs2  # velocity change over half a sub-step
        dxm = hs2 * 0.5 * dvm  # extra displacement over half a sub-step from the slope
        eh = math.exp(-self._eta * hs2)
        du = u0 - v  # u(tau) - v, decays by eh every half sub-step
        xa = x0
        va = xd
        n_is_2 = self._n_is_2
        nm1 = self._n - 1.0
        for _ in range(nsub):
            dm = du * eh
            de = dm * eh
            # inputs at tau0, tau0 + hs/2, tau0 + hs
            vm = va + dvm
            ve = vm + dvm
            xm = xa + hs2 * va + dxm
            xe = xa + hs * va + 4.0 * dxm
            u = v + du
            al1 = aa + ab * u; c01 = c0a + c0b * u; ic1 = 1.0 / (csa + csb * u)
            u = v + dm
            alm = aa + ab * u; c0m = c0a + c0b * u; icm = 1.0 / (csa + csb * u)
            u = v + de
            ale = aa + ab * u; c0e = c0a + c0b * u; ice = 1.0 / (csa + csb * u)
            if n_is_2:
                ky1 = (al1 * z + c01 * va + k0 * (xa - y)) * ic1
                dd = va - ky1
                kz1 = dd * (A - beta * z * z) - gam * abs(dd) * z * abs(z)
                z2 = z + hs2 * kz1
                ky2 = (alm * z2 + c0m * vm + k0 * (xm - y - hs2 * ky1)) * icm
                dd = vm - ky2
                kz2 = dd * (A - beta * z2 * z2) - gam * abs(dd) * z2 * abs(z2)
                z3 = z + hs2 * kz2
                ky3 = (alm * z3 + c0m * vm + k0 * (xm - y - hs2 * ky2)) * icm
                dd = vm - ky3
                kz3 = dd * (A - beta * z3 * z3) - gam * abs(dd) * z3 * abs(z3)
                z4 = z + hs * kz3
                ky4 = (ale * z4 + c0e * ve + k0 * (xe - y - hs * ky3)) * ice
                dd = ve - ky4
                kz4 = dd * (A - beta * z4 * z4) - gam * abs(dd) * z4 * abs(z4)
            else:
                ky1 = (al1 * z + c01 * va + k0 * (xa - y)) * ic1
                dd = va - ky1
                q = abs(z) ** nm1
                kz1 = dd * (A - beta * abs(z) * q) - gam * abs(dd) * z * q
                z2 = z + hs2 * kz1
                ky2 = (alm * z2 + c0m * vm + k0 * (xm - y - hs2 * ky1)) * icm
                dd = vm - ky2
                q = abs(z2) ** nm1
                kz2 = dd * (A - beta * abs(z2) * q) - gam * abs(dd) * z2 * q
                z3 = z + hs2 * kz2
                ky3 = (alm * z3 + c0m * vm + k0 * (xm - y - hs2 * ky2)) * icm
                dd = vm - ky3
                q = abs(z3) ** nm1
                kz3 = dd * (A - beta * abs(z3) * q) - gam * abs(dd) * z3 * q
                z4 = z + hs * kz3
                ky4 = (ale * z4 + c0e * ve + k0 * (xe - y - hs * ky3)) * ice
                dd = ve - ky4
                q = abs(z4) ** nm1
                kz4 = dd * (A - beta * abs(z4) * q) - gam * abs(dd) * z4 * q
            y += hs6 * (ky1 + 2.0 * (ky2 + ky3) + ky4)
            z += hs6 * (kz1 + 2.0 * (kz2 + kz3) + kz4)
            xa = xe
            va = ve
            du = de

        self.y_m = y
        self.z_m = z
        self.filtered_voltage_V = v + (u0 - v) * math.exp(-self._eta * h)
        self._xd_prev = xd
        self._dt_prev = h
        if clipped:
            self.clip_count += 1

    # ---- state ---------------------------------------------------------------------------
    def get_state(self) -> tuple:
        """Full internal state, entries named by :attr:`STATE_NAMES`.

        Returns
        -------
        tuple of float
        """
        return (self.y_m, self.z_m, self.filtered_voltage_V, float(self.clip_count),
                self._xd_prev, self._dt_prev)

    def set_state(self, state: Sequence[float]) -> None:
        """Restore a tuple from :meth:`get_state` (length and finiteness checked).

        Parameters
        ----------
        state : sequence of float
            What :meth:`get_state` returned.
        """
        s = tuple(state)
        if len(s) != len(self.STATE_NAMES):
            raise ValueError(f"state = {s!r}: must have {len(self.STATE_NAMES)} entries "
                             f"{self.STATE_NAMES}")
        for name, val in zip(self.STATE_NAMES, s):
            _check_real(f"state.{name}", val, "")
        _check("state.prev_dt_s", s[5], "s", float(s[5]) >= 0.0, "must be finite and >= 0")
        self.y_m = float(s[0])
        self.z_m = float(s[1])
        self.filtered_voltage_V = float(s[2])
        self.clip_count = int(s[3])
        self._xd_prev = float(s[4])
        self._dt_prev = float(s[5])


# --------------------------------------------------------------------------------------------
# construction and parameter round trip
# --------------------------------------------------------------------------------------------
_KINDS = {"lugre": LuGreParams, "bouc_wen": BoucWenParams}


def params_kind(params: DamperParams) -> str:
    """``"lugre"`` for :class:`LuGreParams`, ``"bouc_wen"`` for :class:`BoucWenParams`.

    Parameters
    ----------
    params : LuGreParams or BoucWenParams
        Parameters.

    Returns
    -------
    str
    """
    for kind, cls in _KINDS.items():
        if isinstance(params, cls):
            return kind
    raise ValueError(f"params = {params!r}: must be a LuGreParams or BoucWenParams")


def params_to_dict(params: DamperParams) -> dict:
    """Parameters as ``{field name: float}`` (round trip with :func:`params_from_dict`).

    Parameters
    ----------
    params : LuGreParams or BoucWenParams
        Parameters.

    Returns
    -------
    dict
    """
    params_kind(params)
    return {f.name: float(getattr(params, f.name)) for f in fields(params)}


def params_from_dict(kind: str, d: Mapping[str, float]) -> DamperParams:
    """Build parameters of ``kind`` (``"lugre"`` or ``"bouc_wen"``) from a field-name dict.

    Every field is required and no other key is accepted (a typo must not be ignored).

    Parameters
    ----------
    kind : {"lugre", "bouc_wen"}
        The model.
    d : mapping
        Field name -> value (every field, no other).

    Returns
    -------
    LuGreParams or BoucWenParams
    """
    if kind not in _KINDS:
        raise ValueError(f"kind = {kind!r}: must be one of {sorted(_KINDS)}")
    cls = _KINDS[kind]
    names = [f.name for f in fields(cls)]
    missing = [k for k in names if k not in d]
    extra = [k for k in d if k not in names]
    if missing or extra:
        raise ValueError(f"parameters for kind {kind!r}: missing {missing}, unknown {extra}; "
                         f"fields are {names}")
    return cls(**{k: d[k] for k in names})


def make_damper(preset_name_or_params: Union[str, DamperParams],
                v_max_V: float = V_MAX_SPENCER_V) -> Union[LuGreDamper, SpencerBoucWenDamper]:
    """Damper object from a preset name (key of :data:`PRESETS`) or a parameter object.

    :class:`LuGreParams` give a :class:`LuGreDamper`, :class:`BoucWenParams` a
    :class:`SpencerBoucWenDamper` (default linear velocity hold).

    Parameters
    ----------
    preset_name_or_params : str or LuGreParams or BoucWenParams
        A key of :data:`PRESETS`, or parameters.
    v_max_V : float
        Maximum voltage [V].

    Returns
    -------
    LuGreDamper or SpencerBoucWenDamper
    """
    p = preset_name_or_params
    if isinstance(p, str):
        if p not in PRESETS:
            raise ValueError(f"preset = {p!r}: must be one of {sorted(PRESETS)}")
        p = PRESETS[p]
    if isinstance(p, LuGreParams):
        return LuGreDamper(p, v_max_V)
    if isinstance(p, BoucWenParams):
        return SpencerBoucWenDamper(p, v_max_V)
    raise ValueError(f"preset_name_or_params = {preset_name_or_params!r}: must be a preset name "
                     f"{sorted(PRESETS)} or a LuGreParams / BoucWenParams")
