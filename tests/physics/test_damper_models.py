"""Tests of fmus/damper/mr_damper_models.py (the MR damper physics, no FMU).

Every test compares against something independent of the code under test: a closed form,
``solve_ivp`` at tight tolerance of equations re-written here from the papers, a second
formulation, or a published value (DESIGN.md secs 2, 3, 7; the paper's "Experimental results").
"""
from __future__ import annotations

import importlib.util
import math
import pathlib
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from fmus.damper import mr_damper_models as mdm

ROOT = pathlib.Path(__file__).resolve().parents[2]
H_S = 1e-3  # the co-simulation communication step
SEED = mdm.PRESETS["seed"]
SPENCER = mdm.PRESETS["spencer1997"]
FIT = mdm.PRESETS["lugre_fit_spencer"]


# ------------------------------------------------------------------------------------------
# independent re-statement of the Spencer et al. (1997) equations (not the module's code)
# ------------------------------------------------------------------------------------------
def spencer_rhs(s, x, xd, v, p=SPENCER):
    """(y', z', u') of Spencer et al. 1997, eqs as published (f = c1 y' + k1 (x - x0))."""
    y, z, u = s
    alpha = p.alpha_a_N_per_m + p.alpha_b_N_per_m_V * u
    c1 = p.c1a_N_s_per_m + p.c1b_N_s_per_m_V * u
    c0 = p.c0a_N_s_per_m + p.c0b_N_s_per_m_V * u
    ydot = (alpha * z + c0 * xd + p.k0_N_per_m * (x - y)) / (c0 + c1)
    rel = xd - ydot
    zdot = (-p.gamma_per_m2 * abs(rel) * z * abs(z) ** (p.n - 1)
            - p.beta_per_m2 * rel * abs(z) ** p.n + p.A * rel)
    udot = -p.eta_per_s * (u - v)
    return np.array([ydot, zdot, udot])


def spencer_published_force(s, x, xd, p=SPENCER):
    """Published force c1 y' + k1 (x - x0), with the preload still in."""
    y, z, u = s
    ydot = spencer_rhs(s, x, xd, 0.0, p)[0]
    c1 = p.c1a_N_s_per_m + p.c1b_N_s_per_m_V * u
    return c1 * ydot + p.k1_N_per_m * (x - p.x0_m)


def nrmse(a, ref):
    a, ref = np.asarray(a), np.asarray(ref)
    return float(np.sqrt(np.mean((a - ref) ** 2)) / np.sqrt(np.mean(ref ** 2)))


def sinusoid(amplitude_m, freq_Hz, n_steps):
    t = np.arange(n_steps) * H_S
    w = 2.0 * math.pi * freq_Hz
    return t, amplitude_m * np.sin(w * t), amplitude_m * w * np.cos(w * t)


def run_class(damper, x, xd, v):
    """Force at the sample times, stepping the class the way the FMU does."""
    f = np.empty(len(x))
    for k in range(len(x)):
        f[k] = damper.force_N(float(x[k]), float(xd[k]), v)
        damper.step(float(x[k]), float(xd[k]), v, H_S)
    return f


def run_held_reference(x, xd, v, hold, rtol=1e-10):
    """solve_ivp over every step with the same held input as the class (linear or constant)."""
    s = np.zeros(3)
    f = np.empty(len(x))
    for k in range(len(x)):
        f[k] = spencer_published_force(s, x[k], xd[k]) + SPENCER.preload_N()
        if k == len(x) - 1:
            break
        slope = (xd[k] - xd[k - 1]) / H_S if (hold == "linear" and k > 0) else 0.0
        xk, xdk = float(x[k]), float(xd[k])
        sol = solve_ivp(lambda tau, S: spencer_rhs(S, xk + xdk * tau + 0.5 * slope * tau * tau,
                                                   xdk + slope * tau, v),
                        (0.0, H_S), s, method="Radau", rtol=rtol, atol=1e-14)
        s = sol.y[:, -1]
    return f


# ------------------------------------------------------------------------------------------
# published values
# ------------------------------------------------------------------------------------------
def test_seed_preset_equals_paper_values():
    # Paper, "Experimental results" (DESIGN.md sec 3): exact decimal values.
    assert SEED.sigma_0_N_per_m_V == 39.5e3
    assert SEED.sigma_1_N_s_per_m == 0.131
    assert SEED.sigma_2_N_s_per_m == 92.5
    assert SEED.sigma_a_N_per_m == 15.1e3
    assert SEED.sigma_b_N_s_per_m_V == 24.9
    assert SEED.a0_per_m == 2.85e3


def test_spencer_preset_equals_design_values():
    # DESIGN.md sec 3 (Spencer et al. 1997 in SI): exact decimal values.
    expected = dict(c0a_N_s_per_m=2100.0, c0b_N_s_per_m_V=350.0, k0_N_per_m=4690.0,
                    c1a_N_s_per_m=28300.0, c1b_N_s_per_m_V=295.0, k1_N_per_m=500.0, x0_m=0.143,
                    alpha_a_N_per_m=14000.0, alpha_b_N_per_m_V=69500.0, gamma_per_m2=3.63e6,
                    beta_per_m2=3.63e6, A=301.0, n=2.0, eta_per_s=190.0)
    assert mdm.params_to_dict(SPENCER) == expected
    assert mdm.V_MAX_SPENCER_V == 2.25
    # DESIGN.md sec 7: the accumulator preload is 71.5 N (k1 x0 = 500 * 0.143).
    assert SPENCER.preload_N() == pytest.approx(71.5, rel=1e-15)  # one rounding


def test_preset_keys():
    assert set(mdm.PRESETS) == {"seed", "spencer1997", "lugre_fit_spencer", "lugre_fit_benchmark"}
    assert set(mdm.PRESET_SOURCES) == set(mdm.PRESETS)


def test_benchmark_fit_reproduces_its_reported_error_with_the_damper_class():
    """lugre_fit_benchmark, re-scored with LuGreDamper (the FMU's class, not the fit script's
    vectorised model) on the runs it was fitted to: the reported NRMSE to 1e-3 (the preset's
    parameters are rounded to 7 digits), and better than lugre_fit_spencer on the same runs."""
    import sys
    from pathlib import Path

    from cosim import native
    from cosim.master.backends import compiled

    if native.c_compiler() is None and not compiled.available():
        pytest.skip("no C compiler (CC, cc or gcc on PATH): the benchmark runs use the compiled backend")
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
    import fit_lugre_to_benchmark as fit

    runs = fit.benchmark_runs()

    def overall(params):
        errs = []
        for _, xd, v, f in runs:
            d = mdm.LuGreDamper(params)
            pred = np.empty(len(xd))
            for k in range(len(xd)):
                pred[k] = d.force_N(0.0, float(xd[k]), float(v[k]))
                d.step(0.0, float(xd[k]), float(v[k]), 1e-3)
            errs.append(np.sqrt(np.mean((pred - f) ** 2) / np.mean(f ** 2)))
        return float(np.sqrt(np.mean(np.square(errs))))

    new = overall(mdm.PRESETS["lugre_fit_benchmark"])
    assert abs(new - mdm.LUGRE_FIT_BENCHMARK_NRMSE) <= 1e-3
    assert new < overall(mdm.PRESETS["lugre_fit_spencer"])


# ------------------------------------------------------------------------------------------
# LuGre
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("velocity", [1e-4, 0.02, 0.3, -1e-4, -0.02, -0.3])
def test_lugre_z_steady_state_is_sign_over_a0(velocity):
    a0 = SEED.a0_per_m
    dt = 60.0 / (a0 * abs(velocity))  # a0 |x'| dt = 60: exp(-60) ~ 1e-26 of the transient left
    for z0 in (0.0, 0.7 / a0, -0.9 / a0, 3.0 / a0):
        z = mdm.lugre_z_step(z0, velocity, a0, dt)
        # closed form sign(x')/a0; rel 1e-15: two roundings of values of size 1/a0
        assert z == pytest.approx(math.copysign(1.0 / a0, velocity), rel=1e-15, abs=0.0)


@settings(max_examples=60, deadline=None)
@given(z0_scaled=st.floats(-2.0, 2.0), velocity=st.floats(-0.5, 0.5),
       a0=st.floats(1e2, 1e5), dt=st.floats(1e-5, 5e-3))
def test_lugre_z_step_matches_closed_form(z0_scaled, velocity, a0, dt):
    z0 = z0_scaled / a0
    z = mdm.lugre_z_step(z0, velocity, a0, dt)
    if velocity == 0.0:
        assert z == z0
        return
    zs = math.copysign(1.0 / a0, velocity)
    expected = zs + (z0 - zs) * math.exp(-a0 * abs(velocity) * dt)  # written without expm1
    # abs 1e-14 / a0: a few roundings on values of size 1/a0 (the two forms differ there only)
    assert z == pytest.approx(expected, abs=1e-14 / a0, rel=0.0)


@pytest.mark.parametrize("z0_scaled,velocity,a0", [(0.0, 0.05, 2.85e3), (0.8, -0.2, 3.7e4),
                                                   (-1.5, 0.01, 1e3), (0.3, -0.003, 2.85e3)])
def test_lugre_z_step_matches_solve_ivp(z0_scaled, velocity, a0):
    z0 = z0_scaled / a0
    dt = 2.0e-3
    sol = solve_ivp(lambda t, z: [velocity - a0 * abs(velocity) * z[0]], (0.0, dt), [z0],
                    method="DOP853", rtol=1e-12, atol=1e-18)
    # rtol 1e-12 of solve_ivp plus its error estimate slack: agree to 1e-10 of 1/a0
    assert mdm.lugre_z_step(z0, velocity, a0, dt) == pytest.approx(sol.y[0, -1],
                                                                    abs=1e-10 / a0)


@settings(max_examples=40, deadline=None)
@given(steps=st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(1e-6, 1e-2)),
                      min_size=1, max_size=60),
       z0_scaled=st.floats(-1.0, 1.0))
def test_lugre_z_stays_within_one_over_a0(steps, z0_scaled):
    damper = mdm.LuGreDamper(SEED)
    zmax = 1.0 / SEED.a0_per_m
    damper.z_m = z0_scaled * zmax
    for velocity, dt in steps:
        damper.step(0.0, velocity, 1.0, dt)
        # exact bound: the update is a convex combination of z and +-1/a0 (module docstring);
        # one rounding of the last addition may land one ulp above
        assert abs(damper.z_m) <= zmax * (1.0 + 2.0 ** -52)


@settings(max_examples=80, deadline=None)
@given(z_scaled=st.floats(-1.2, 1.2), velocity=st.floats(-0.5, 0.5), voltage=st.floats(0, 2.25),
       preset=st.sampled_from(["seed", "lugre_fit_spencer"]))
def test_lugre_force_equals_theta_dot_phi_and_eq1(z_scaled, velocity, voltage, preset):
    p = mdm.PRESETS[preset]
    z = z_scaled / p.a0_per_m
    f = mdm.lugre_force(z, velocity, voltage, p)
    f_lin = float(np.dot(p.theta(), mdm.lugre_regressor(z, velocity, voltage)))  # eq 3
    zdot = velocity - p.a0_per_m * abs(velocity) * z  # eq 2
    f_eq1 = (p.sigma_a_N_per_m * z + p.sigma_0_N_per_m_V * z * voltage
             + p.sigma_1_N_s_per_m * zdot + p.sigma_2_N_s_per_m * velocity
             + p.sigma_b_N_s_per_m_V * velocity * voltage)  # eq 1
    scale = (abs(p.sigma_a_N_per_m * z) + abs(p.sigma_0_N_per_m_V * z * voltage)
             + abs(p.sigma_1_N_s_per_m) * (abs(velocity) * (1 + abs(p.a0_per_m * z)))
             + abs(p.sigma_2_N_s_per_m * velocity) + abs(p.sigma_b_N_s_per_m_V * velocity * voltage))
    # 1e-13 of the sum of term magnitudes: rounding of 5 terms summed in different orders
    assert f == pytest.approx(f_lin, abs=1e-13 * scale + 1e-300)
    assert f == pytest.approx(f_eq1, abs=1e-13 * scale + 1e-300)


def test_theta_round_trip_and_misprint_correction():
    th = SEED.theta()
    # DESIGN.md sec 2: theta = (sa, s0, s1 a0, s1 + s2, sb), computed here by hand
    expected = [15.1e3, 39.5e3, 0.131 * 2.85e3, 0.131 + 92.5, 24.9]
    assert th == pytest.approx(expected, rel=1e-15)  # one rounding each
    back = mdm.LuGreParams.from_theta(th, SEED.sigma_1_N_s_per_m)
    for name, val in mdm.params_to_dict(SEED).items():
        # a0 = (s1 a0)/s1 and s2 = (s1 + s2) - s1: two roundings (s2 loses s1's digits)
        assert getattr(back, name) == pytest.approx(val, rel=1e-14)


def test_lugre_damper_matches_pure_functions_and_has_voltage_feedthrough():
    damper = mdm.LuGreDamper(FIT)
    z = 0.0
    for k, (xd, v) in enumerate([(0.01, 0.5), (0.02, 3.0), (-0.03, -1.0), (0.0, 1.0)]):
        v_clip = min(max(v, 0.0), mdm.V_MAX_SPENCER_V)
        f = damper.force_N(0.0, xd, v)
        # same arithmetic as lugre_force up to term order: 1e-12 relative
        assert f == pytest.approx(mdm.lugre_force(z, xd, v_clip, FIT), rel=1e-12, abs=1e-12)
        damper.step(0.0, xd, v, H_S)
        z = mdm.lugre_z_step(z, xd, FIT.a0_per_m, H_S)
        assert damper.z_m == z  # identical update formula
        assert damper.filtered_voltage_V == v_clip
        assert damper.y_m == 0.0
    # direct feedthrough: df/dv = s0 z + sb x' (eq 1)
    xd = 0.02
    df = damper.force_N(0.0, xd, 1.5) - damper.force_N(0.0, xd, 0.5)
    expected = FIT.sigma_0_N_per_m_V * damper.z_m + FIT.sigma_b_N_s_per_m_V * xd
    assert df == pytest.approx(expected, rel=1e-9)  # difference of ~1e3 N forces: cancellation


# ------------------------------------------------------------------------------------------
# voltage clipping, input and parameter checks
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("v_in,v_out,clipped", [(-1.0, 0.0, True), (-1e-300, 0.0, True),
                                                (0.0, 0.0, False), (1.0, 1.0, False),
                                                (2.25, 2.25, False), (2.2500001, 2.25, True),
                                                (1e9, 2.25, True)])
def test_clip_voltage_truth_table(v_in, v_out, clipped):
    assert mdm.clip_voltage(v_in, 2.25) == (v_out, clipped)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_clip_voltage_rejects_nonfinite(bad):
    with pytest.raises(ValueError, match="voltage_V"):
        mdm.clip_voltage(bad, 2.25)


@pytest.mark.parametrize("preset", ["seed", "spencer1997"])
def test_clip_count(preset):
    damper = mdm.make_damper(preset, v_max_V=2.0)
    commands = [0.0, 1.0, 2.0, -0.5, 2.5, 1.0, 10.0, -3.0]  # 4 outside [0, 2]
    for v in commands:
        damper.force_N(0.0, 0.01, v)  # force_N clips but does not count
        damper.step(0.0, 0.01, v, H_S)
    assert damper.clip_count == 4
    assert isinstance(damper.clip_count, int)


@pytest.mark.parametrize("preset", ["seed", "spencer1997"])
@pytest.mark.parametrize("which", ["displacement_m", "velocity_m_per_s", "voltage_V"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_inputs_raise_naming_the_input(preset, which, bad):
    damper = mdm.make_damper(preset)
    args = {"displacement_m": 1e-3, "velocity_m_per_s": 0.01, "voltage_V": 1.0}
    args[which] = bad
    with pytest.raises(ValueError, match=which):
        damper.force_N(**args)
    with pytest.raises(ValueError, match=which):
        damper.step(**args, dt_s=H_S)
    assert damper.get_state()[0] == 0.0  # nothing was applied


@pytest.mark.parametrize("preset", ["seed", "spencer1997"])
@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_bad_dt_raises(preset, dt):
    with pytest.raises(ValueError, match="dt_s"):
        mdm.make_damper(preset).step(0.0, 0.01, 1.0, dt)


@pytest.mark.parametrize("field,value,rule", [
    ("a0_per_m", 0.0, "> 0"), ("a0_per_m", -2.0, "> 0"), ("sigma_1_N_s_per_m", -0.1, ">= 0"),
    ("sigma_a_N_per_m", math.nan, "finite"), ("sigma_b_N_s_per_m_V", math.inf, "finite")])
def test_invalid_lugre_params(field, value, rule):
    d = mdm.params_to_dict(SEED)
    d[field] = value
    with pytest.raises(ValueError) as err:
        mdm.params_from_dict("lugre", d)
    msg = str(err.value)
    assert field in msg and repr(value) in msg and rule in msg


@pytest.mark.parametrize("field,value,rule", [
    ("n", 0.5, ">= 1"), ("eta_per_s", 0.0, "> 0"), ("c0a_N_s_per_m", -1.0, "> 0"),
    ("beta_per_m2", 4e6, "beta <= gamma"), ("alpha_b_N_per_m_V", -1.0, ">= 0"),
    ("x0_m", math.nan, "finite"), ("A", 0.0, "> 0")])
def test_invalid_bouc_wen_params(field, value, rule):
    d = mdm.params_to_dict(SPENCER)
    d[field] = value
    with pytest.raises(ValueError) as err:
        mdm.params_from_dict("bouc_wen", d)
    msg = str(err.value)
    assert field in msg and repr(value) in msg and rule in msg


def test_other_invalid_arguments():
    with pytest.raises(ValueError, match="sigma_1_N_s_per_m"):
        mdm.LuGreParams.from_theta(SEED.theta(), 0.0)
    with pytest.raises(ValueError, match="theta"):
        mdm.LuGreParams.from_theta([1.0, 2.0], 0.1)
    with pytest.raises(ValueError, match="v_max_V"):
        mdm.make_damper("seed", v_max_V=0.0)
    with pytest.raises(ValueError, match="preset"):
        mdm.make_damper("no_such_preset")
    with pytest.raises(ValueError, match="kind"):
        mdm.params_from_dict("maxwell", {})
    d = mdm.params_to_dict(SEED)
    d["a0"] = 1.0  # a typo must not be ignored
    with pytest.raises(ValueError, match="unknown"):
        mdm.params_from_dict("lugre", d)
    with pytest.raises(ValueError, match="velocity_hold"):
        mdm.SpencerBoucWenDamper(SPENCER, velocity_hold="cubic")


def test_make_damper_and_params_round_trip():
    assert isinstance(mdm.make_damper("seed"), mdm.LuGreDamper)
    assert isinstance(mdm.make_damper("lugre_fit_spencer"), mdm.LuGreDamper)
    assert isinstance(mdm.make_damper("spencer1997"), mdm.SpencerBoucWenDamper)
    assert isinstance(mdm.make_damper(SPENCER, v_max_V=5.0), mdm.SpencerBoucWenDamper)
    for p in mdm.PRESETS.values():
        assert mdm.params_from_dict(mdm.params_kind(p), mdm.params_to_dict(p)) == p


# ------------------------------------------------------------------------------------------
# state round trip
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("preset", ["seed", "lugre_fit_spencer", "spencer1997"])
def test_state_round_trip_is_bit_for_bit(preset):
    _, x, xd = sinusoid(5e-3, 3.0, 60)
    volts = [0.3 * (k % 9) for k in range(60)]  # some clipped
    a = mdm.make_damper(preset)
    for k in range(40):
        a.step(float(x[k]), float(xd[k]), volts[k], H_S)
    saved = a.get_state()
    assert len(saved) == len(a.STATE_NAMES)
    forces_a = []
    for k in range(40, 60):
        forces_a.append(a.force_N(float(x[k]), float(xd[k]), volts[k]))
        a.step(float(x[k]), float(xd[k]), volts[k], H_S)
    b = mdm.make_damper(preset)
    b.set_state(saved)
    forces_b = []
    for k in range(40, 60):
        forces_b.append(b.force_N(float(x[k]), float(xd[k]), volts[k]))
        b.step(float(x[k]), float(xd[k]), volts[k], H_S)
    assert forces_a == forces_b  # bit for bit
    assert a.get_state() == b.get_state()
    with pytest.raises(ValueError, match="entries"):
        b.set_state(saved[:-1])


# ------------------------------------------------------------------------------------------
# Spencer modified Bouc-Wen
# ------------------------------------------------------------------------------------------
def test_spencer_derivative_and_force_match_published_equations():
    rng = np.random.default_rng(1)
    for _ in range(50):
        s = rng.normal(size=3) * np.array([5e-3, 5e-3, 1.0])
        x, xd, v = rng.normal() * 1e-2, rng.normal() * 0.1, rng.uniform(0, 2.25)
        ours = mdm.spencer_state_derivative(*s, x, xd, v, SPENCER)
        # 1e-12 relative to the largest term size: same formula, other operation order
        ref = spencer_rhs(s, x, xd, v)
        assert ours == pytest.approx(ref, rel=1e-12, abs=1e-12 * np.max(np.abs(ref)))
        # load cell zeroed at the pre-loaded equilibrium: published force + k1 x0 (DESIGN sec 7)
        f_ref = spencer_published_force(s, x, xd) + 500.0 * 0.143
        assert mdm.spencer_force(*s, x, xd, SPENCER) == pytest.approx(f_ref, rel=1e-12, abs=1e-9)


def test_spencer_force_no_voltage_feedthrough_and_zero_at_rest():
    damper = mdm.SpencerBoucWenDamper(SPENCER)
    assert damper.force_N(0.0, 0.0, 2.25) == 0.0  # preload removed: zero at the equilibrium
    damper.step(1e-3, 0.05, 2.25, H_S)
    f = [damper.force_N(1e-3, 0.05, v) for v in (0.0, 1.0, 2.25)]
    assert f[0] == f[1] == f[2]  # the voltage acts only through the filter state u
    # direct feedthrough of x and x': the force is that of the state with these inputs
    assert damper.force_N(2e-3, -0.01, 0.0) == pytest.approx(
        spencer_published_force((damper.y_m, damper.z_m, damper.filtered_voltage_V), 2e-3, -0.01)
        + SPENCER.preload_N(), rel=1e-12)  # same formula, other operation order


def test_spencer_voltage_filter_is_exact():
    damper = mdm.SpencerBoucWenDamper(SPENCER)
    u = 0.0
    for v, dt in [(2.25, 1e-3), (2.25, 3e-3), (0.4, 1e-3), (5.0, 0.5e-3)]:
        damper.step(0.0, 0.0, v, dt)
        vc = min(v, 2.25)
        u = vc + (u - vc) * math.exp(-190.0 * dt)  # closed form of u' = -eta (u - v)
        assert damper.filtered_voltage_V == pytest.approx(u, rel=1e-15, abs=1e-16)  # 1 rounding


def test_spencer_rejects_velocity_too_fast_for_the_step_without_side_effects():
    damper = mdm.SpencerBoucWenDamper(SPENCER)
    damper.step(1e-3, 0.02, 1.0, H_S)
    before = damper.get_state()
    # ~1e3 m/s needs ~6e4 RK4 sub-steps of 1 ms (> the 20000 cap): an unphysical input
    with pytest.raises(ValueError, match="velocity_m_per_s"):
        damper.step(1e-3, 1e3, 5.0, H_S)
    assert damper.get_state() == before  # not even the clip was counted


def test_linear_hold_first_step_equals_constant_hold():
    a = mdm.SpencerBoucWenDamper(SPENCER, velocity_hold="linear")
    b = mdm.SpencerBoucWenDamper(SPENCER, velocity_hold="constant")
    a.step(1e-3, 0.03, 1.0, H_S)
    b.step(1e-3, 0.03, 1.0, H_S)
    assert a.get_state()[:4] == b.get_state()[:4]  # no history yet: slope 0, same arithmetic
    a.step(1.03e-3, 0.031, 1.0, H_S)
    a.reset_input_history()
    assert a.get_state()[4:] == (0.0, 0.0)


def _held_reference_accuracy(voltage, hold, n_steps):
    _, x, xd = sinusoid(0.015, 2.5, n_steps)
    f_class = run_class(mdm.SpencerBoucWenDamper(SPENCER, velocity_hold=hold), x, xd, voltage)
    f_held = run_held_reference(x, xd, voltage, hold)
    return f_class, f_held


@pytest.mark.parametrize("voltage", [0.0, 1.125, 2.25])
def test_spencer_accuracy_vs_solve_ivp_of_exact_sinusoid(voltage):
    """The 1 % requirement: 1.5 cm / 2.5 Hz sinusoid, 1 ms steps, two periods from rest."""
    amp, freq, n = 0.015, 2.5, 801
    t, x, xd = sinusoid(amp, freq, n)
    w = 2.0 * math.pi * freq
    sol = solve_ivp(lambda tt, s: spencer_rhs(s, amp * math.sin(w * tt),
                                              amp * w * math.cos(w * tt), voltage),
                    (0.0, t[-1]), [0.0, 0.0, 0.0], method="Radau", t_eval=t,
                    rtol=1e-9, atol=1e-14)
    assert sol.success
    f_ref = np.array([spencer_published_force(sol.y[:, k], x[k], xd[k]) for k in range(n)])
    f_ref += SPENCER.preload_N()
    results = {}
    for hold in mdm.VELOCITY_HOLDS:
        damper = mdm.SpencerBoucWenDamper(SPENCER, velocity_hold=hold)
        costs, subs = [], []
        f = np.empty(n)
        for k in range(n):
            f[k] = damper.force_N(float(x[k]), float(xd[k]), voltage)
            t0 = time.perf_counter()
            damper.step(float(x[k]), float(xd[k]), voltage, H_S)
            costs.append(time.perf_counter() - t0)
            subs.append(damper.last_substeps)
        results[hold] = nrmse(f, f_ref)
        print(f"\n[spencer 1.5 cm 2.5 Hz {voltage} V, {hold} hold] NRMSE vs exact-input Radau "
              f"{results[hold]:.2e}; step median {1e6 * np.median(costs):.1f} us, "
              f"median {np.median(subs):.0f} RK4 sub-steps")
    # the requirement (brief): 1 % NRMSE with the default (linear) hold
    assert results["linear"] < 0.01
    # the constant hold is what made the linear hold necessary (~1.4 % measured at 1.125 V)
    assert results["constant"] > results["linear"]


@pytest.mark.parametrize("voltage", [0.0, 2.25])
def test_spencer_integrator_error_vs_held_input_solve_ivp(voltage):
    """Separate the integrator error from the input-hold error (one period, linear hold)."""
    f_class, f_held = _held_reference_accuracy(voltage, "linear", 401)
    err = nrmse(f_class, f_held)
    print(f"\n[spencer {voltage} V] integrator error (class vs held-input Radau) NRMSE {err:.2e}")
    # RK4 with h*lambda <= 1.5 measured ~1e-5..1e-4: 1e-3 leaves margin and is still 10x below
    # the 1 % budget of the whole step
    assert err < 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("voltage", [0.0, 1.125, 2.25])
def test_spencer_hold_error_constant_vs_linear(voltage):
    """Held-input references of both holds against the exact sinusoid (two periods)."""
    amp, freq, n = 0.015, 2.5, 801
    t, x, xd = sinusoid(amp, freq, n)
    w = 2.0 * math.pi * freq
    sol = solve_ivp(lambda tt, s: spencer_rhs(s, amp * math.sin(w * tt),
                                              amp * w * math.cos(w * tt), voltage),
                    (0.0, t[-1]), [0.0, 0.0, 0.0], method="Radau", t_eval=t,
                    rtol=1e-9, atol=1e-14)
    f_ref = np.array([spencer_published_force(sol.y[:, k], x[k], xd[k]) for k in range(n)])
    f_ref += SPENCER.preload_N()
    for hold in mdm.VELOCITY_HOLDS:
        f_class, f_held = _held_reference_accuracy(voltage, hold, n)
        hold_err, int_err = nrmse(f_held, f_ref), nrmse(f_class, f_held)
        print(f"\n[spencer {voltage} V {hold}] hold error {hold_err:.2e}, integrator error "
              f"{int_err:.2e}")
        assert int_err < 1e-3  # as in the fast test
        if hold == "linear":
            assert hold_err < 1e-3  # second-order hold: measured ~1e-6..1e-5


def test_spencer_general_n_branch_vs_solve_ivp():
    """The n != 2 code path (pow) against held-input Radau, n = 1.5 and 3."""
    for n_exp, gamma in [(1.5, 3.0e5), (3.0, 5.0e8)]:
        d = mdm.params_to_dict(SPENCER)
        d.update(n=n_exp, gamma_per_m2=gamma, beta_per_m2=0.5 * gamma)
        p = mdm.params_from_dict("bouc_wen", d)
        _, x, xd = sinusoid(5e-3, 4.0, 120)
        damper = mdm.SpencerBoucWenDamper(p)
        s = np.zeros(3)
        f, f_ref = [], []
        for k in range(len(x)):
            f.append(damper.force_N(float(x[k]), float(xd[k]), 1.0))
            f_ref.append(spencer_published_force(s, x[k], xd[k], p) + p.preload_N())
            damper.step(float(x[k]), float(xd[k]), 1.0, H_S)
            xk, xdk = float(x[k]), float(xd[k])
            slope = (xd[k] - xd[k - 1]) / H_S if k > 0 else 0.0
            s = solve_ivp(lambda tau, S: spencer_rhs(S, xk + xdk * tau + 0.5 * slope * tau ** 2,
                                                     xdk + slope * tau, 1.0, p),
                          (0.0, H_S), s, method="Radau", rtol=1e-10, atol=1e-14).y[:, -1]
        # integrator error measured ~1e-5 NRMSE; same 1e-3 bound as for n = 2
        assert nrmse(f, f_ref) < 1e-3


def test_spencer_general_branch_equals_n2_branch():
    """Second formulation: the generic pow() code path run with n = 2 equals the fast path."""
    _, x, xd = sinusoid(5e-3, 3.0, 200)
    fast = mdm.SpencerBoucWenDamper(SPENCER)
    generic = mdm.SpencerBoucWenDamper(SPENCER)
    generic._n_is_2 = False  # white-box switch to the general-n loop
    for k in range(len(x)):
        v = 0.2 * (k % 12)
        fast.step(float(x[k]), float(xd[k]), v, H_S)
        generic.step(float(x[k]), float(xd[k]), v, H_S)
    # |z|**1.0 vs |z|, z*z vs |z|*|z|**1: a few roundings per stage over 200 steps
    assert generic.z_m == pytest.approx(fast.z_m, rel=1e-12)
    assert generic.y_m == pytest.approx(fast.y_m, rel=1e-12)


def test_substep_count_stays_small_at_el_centro_like_velocities():
    """Cost proxy (deterministic): median RK4 sub-steps at piston velocities of 1-5 cm/s.

    ~3.5 us per sub-step plus ~5 us per call were measured; <= 3 sub-steps keeps the median
    step under the 15 us budget. The motion is a multi-sine of 1 mm peak stroke.
    """
    t = np.arange(4000) * H_S
    freqs = np.array([1.3, 3.1, 5.5, 8.2])
    phases = np.array([0.0, 1.0, 2.0, 3.0])
    x = np.sum(np.sin(2 * np.pi * freqs[:, None] * t + phases[:, None]), axis=0)
    xd = np.sum(2 * np.pi * freqs[:, None] * np.cos(2 * np.pi * freqs[:, None] * t
                                                     + phases[:, None]), axis=0)
    scale = 1e-3 / np.max(np.abs(x))
    x, xd = x * scale, xd * scale
    assert 0.01 < np.sqrt(np.mean(xd ** 2)) < 0.05  # the velocity range claimed
    for voltage in (0.0, 2.25):
        damper = mdm.SpencerBoucWenDamper(SPENCER)
        subs = []
        for k in range(len(t)):
            damper.step(float(x[k]), float(xd[k]), voltage, H_S)
            subs.append(damper.last_substeps)
        assert np.median(subs) <= 3


# ------------------------------------------------------------------------------------------
# the fitted LuGre preset
# ------------------------------------------------------------------------------------------
def _load_fit_script():
    spec = importlib.util.spec_from_file_location(
        "fit_lugre_to_spencer", ROOT / "scripts" / "fit_lugre_to_spencer.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses resolve annotations through sys.modules
    spec.loader.exec_module(mod)
    return mod


def test_fit_preset_reproduces_stated_fit_error():
    """Per-case NRMSE recomputed here with the two damper classes over the script's cases."""
    fit_script = _load_fit_script()
    per_case = []
    for case in fit_script.CASES:
        x, xd = case.inputs()
        f_sp = run_class(mdm.SpencerBoucWenDamper(SPENCER), x, xd, case.voltage_V)
        f_lu = run_class(mdm.LuGreDamper(FIT), x, xd, case.voltage_V)
        sl = case.scored()
        per_case.append(nrmse(f_lu[sl], f_sp[sl]))
    overall = math.sqrt(np.mean(np.square(per_case)))
    print(f"\n[lugre_fit_spencer] overall NRMSE {overall:.5f}, worst {max(per_case):.4f}")
    # the constant is written with 6 significant digits: rel 1e-5 covers that rounding
    assert overall == pytest.approx(mdm.LUGRE_FIT_SPENCER_NRMSE, rel=1e-5)
    readme = (ROOT / "fmus" / "damper" / "README.md").read_text()
    assert f"{mdm.LUGRE_FIT_SPENCER_NRMSE:.4f}" in readme  # the README states the same figure


@pytest.mark.slow
def test_fit_preset_is_a_converged_optimum():
    """Re-running the fit (from the a0 scan and from a far start) finds nothing better."""
    fit_script = _load_fit_script()
    batch = fit_script.build_batch(fit_script.CASES, verbose=False)
    preset = np.array([getattr(FIT, name) for name in fit_script.FIELDS])
    cost_preset = fit_script.overall(batch.per_case_nrmse(preset))
    starts = [None, np.append(batch.linear_fit(1e3)[0], 1e3)]
    for start in starts:
        p6 = fit_script.fit(batch, start=start, verbose=False)
        cost = fit_script.overall(batch.per_case_nrmse(p6))
        # "noticeably better": 1e-4 relative; the 7-digit rounding of the preset costs ~1e-9
        assert cost >= cost_preset * (1.0 - 1e-4)
