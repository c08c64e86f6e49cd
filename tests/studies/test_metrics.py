"""Tests of cosim.metrics: normed values, the run summary and the benchmark criteria.

Independent references: closed forms of sinusoidal histories (peak A, normed value A/sqrt(2)
over whole periods), the exact trapezoid error of a quadratic integrand and the trapezoid error
bound ``t_f h^2 max|g''| / 12``, and criteria computed by hand from the definitions of the module
docstring (Ohtori et al. 2004 as commonly reproduced) for histories whose peaks and normed values
are known in closed form. No expected value comes from the code under test.
"""

import math

import numpy as np
import pytest

from cosim.scenarios.ground_motions import STANDARD_GRAVITY_M_PER_S2 as G
from cosim.metrics import (
    CRITERIA,
    Response,
    base_shear_N,
    benchmark_criteria,
    normed_value,
    seismic_weight_N,
    summary,
)

# One period of 1 s sampled with 800 steps: divisible by 8, so the grid hits the peaks of
# sin(w t) (t = 1/4 s) and of sin(2 w t) (t = 1/8 s) exactly, up to rounding of t.
PERIOD_S = 1.0
STEPS_PER_PERIOD = 800
N_PERIODS = 3
W = 2.0 * math.pi / PERIOD_S
T = np.arange(N_PERIODS * STEPS_PER_PERIOD + 1) * (PERIOD_S / STEPS_PER_PERIOD)
S = np.sin(W * T)
C = np.cos(W * T)
MASSES = (100.0, 80.0, 60.0)  # kg, unequal so that the base shear weights floors differently

# Peaks sampled at t = k h with sin(w k h) computed in floating point: |sin| reaches 1 to
# within a few ulps, so peaks are checked at rel 1e-12 (far below any physical meaning, far
# above rounding).
PEAK_RTOL = 1e-12
# Trapezoid over whole periods of sin^2 on a uniform grid is exact (discrete orthogonality of
# cos(2 w t) when the steps per period do not divide 2), so only rounding of ~2400 summed terms
# remains: rel 1e-12.
NORMED_RTOL = 1e-12


def sine_response(accel_amp, disp_amp, vel_amp=None, damper=None, heights=None, masses=MASSES):
    """A Response whose floor i histories are amp_i sin(w t) (velocities amp_i cos(w t))."""
    accel_amp = np.asarray(accel_amp, dtype=float)
    disp_amp = np.asarray(disp_amp, dtype=float)
    vel_amp = disp_amp * W if vel_amp is None else np.asarray(vel_amp, dtype=float)
    x = np.outer(S, disp_amp)
    kw = {}
    if damper is not None:
        kw = dict(damper_force_N=damper[0], damper_velocity_m_per_s=damper[1],
                  damper_stroke_m=damper[2])
    return Response.from_floor_histories(
        time_s=T, displacement_m=x, velocity_m_per_s=np.outer(C, vel_amp),
        abs_accel_m_per_s2=np.outer(S, accel_amp), masses_kg=masses, story_heights_m=heights,
        **kw)


def damper_sines(force_amp, vel_amp, stroke_amp):
    """f = F sin, x_d' = V cos, x_d = X sin: power f x_d' = (F V / 2) sin(2 w t)."""
    return (force_amp * S, vel_amp * C, stroke_amp * S)


UNC = sine_response(accel_amp=[2.0, 3.0, 4.0], disp_amp=[0.010, 0.018, 0.022],
                    vel_amp=[0.05, 0.09, 0.11])


# ---------------------------------------------------------------------------------------------
# The normed value and its trapezoid rule
# ---------------------------------------------------------------------------------------------


def test_normed_value_of_a_sinusoid_over_whole_periods_is_amplitude_over_sqrt2():
    amp = 3.7
    assert normed_value(T, amp * S) == pytest.approx(amp / math.sqrt(2.0), rel=NORMED_RTOL)
    # the cosine too (different end values, same closed form)
    assert normed_value(T, amp * C) == pytest.approx(amp / math.sqrt(2.0), rel=NORMED_RTOL)


def test_normed_value_columns_of_a_2d_array():
    amps = np.array([1.0, 2.5, 0.3])
    got = normed_value(T, np.outer(S, amps))
    assert got.shape == (3,)
    np.testing.assert_allclose(got, amps / math.sqrt(2.0), rtol=NORMED_RTOL)


def test_trapezoid_error_of_a_quadratic_integrand_is_exactly_tf_h2_over_6():
    # y = t, so y^2 = t^2 with (y^2)'' = 2: the composite trapezoid error is exactly
    # t_f h^2 f'' / 12 = t_f h^2 / 6 (an overestimate). This pins the rule: Simpson would be
    # exact, a rectangle rule first order.
    t_f, n = 2.0, 50
    h = t_f / n
    t = np.linspace(0.0, t_f, n + 1)
    integral = normed_value(t, t) ** 2 * t_f
    assert integral - t_f**3 / 3.0 == pytest.approx(t_f * h * h / 6.0, rel=1e-10)
    # rel 1e-10: the error (1.3e-3) is a difference of O(1) numbers, rounding ~1e-16 each


@pytest.mark.parametrize("n_steps", [37, 150, 600])
def test_trapezoid_error_on_a_partial_period_is_within_the_bound(n_steps):
    # y = A sin(w t) over 0.3 of a period: no cancellation from periodicity. Closed form of
    # integral_0^tf sin^2 = tf/2 - sin(2 w tf)/(4 w); error bound t_f h^2 max|g''| / 12 with
    # g = A^2 sin^2(w t), g'' = 2 A^2 w^2 cos(2 w t).
    amp, t_f = 2.0, 0.3 * PERIOD_S
    t = np.linspace(0.0, t_f, n_steps + 1)
    h = t_f / n_steps
    exact = amp**2 * (t_f / 2.0 - math.sin(2.0 * W * t_f) / (4.0 * W))
    got = normed_value(t, amp * np.sin(W * t)) ** 2 * t_f
    bound = t_f * h * h * (2.0 * amp**2 * W**2) / 12.0
    assert abs(got - exact) <= bound
    # and the rule is second order, not better: the error is at least a tenth of the bound
    # (for this smooth g the leading term -(h^2/12)(g'(tf) - g'(0)) is 0.76 of the bound)
    assert abs(got - exact) >= 0.1 * bound


def test_normed_value_on_a_non_uniform_grid():
    # y^2 piecewise linear between samples when y^2 = a + b t: exact for the trapezoid rule on
    # any grid; y = sqrt(1 + t) has normed value sqrt(1 + t_f / 2) over [0, t_f].
    t = np.array([0.0, 0.1, 0.15, 0.6, 1.3, 2.0])
    got = normed_value(t, np.sqrt(1.0 + t))
    assert got == pytest.approx(math.sqrt(1.0 + 2.0 / 2.0), rel=1e-14)  # rounding only


def test_normed_value_bad_input():
    with pytest.raises(ValueError, match="time_s"):
        normed_value([0.0], [1.0])
    with pytest.raises(ValueError, match="values"):
        normed_value([0.0, 1.0, 2.0], [1.0, 2.0])


# ---------------------------------------------------------------------------------------------
# The summary of one run
# ---------------------------------------------------------------------------------------------


def test_summary_of_sinusoidal_histories():
    accel = np.array([2.0, 3.0, 4.0])
    disp = np.array([0.010, 0.018, 0.022])
    vel = np.array([0.05, 0.09, 0.11])
    force, dvel, stroke = 500.0, 0.05, 0.010
    heights = (3.0, 2.5, 2.5)
    r = sine_response(accel, disp, vel, damper=damper_sines(force, dvel, stroke), heights=heights)
    s = summary(r)

    assert s["n_floors"] == 3
    assert s["duration_s"] == pytest.approx(N_PERIODS * PERIOD_S, rel=1e-15)  # k h, rounding
    np.testing.assert_allclose(s["peak_abs_accel_m_per_s2"], accel, rtol=PEAK_RTOL)
    np.testing.assert_allclose(s["rms_abs_accel_m_per_s2"], accel / math.sqrt(2), rtol=NORMED_RTOL)
    drift = np.abs(np.diff(disp, prepend=0.0))  # d1 = x1, d_i = x_i - x_{i-1}: (10, 8, 4) mm
    np.testing.assert_allclose(s["peak_drift_m"], drift, rtol=PEAK_RTOL)
    np.testing.assert_allclose(s["rms_drift_m"], drift / math.sqrt(2), rtol=NORMED_RTOL)
    np.testing.assert_allclose(s["peak_drift_ratio"], drift / np.array(heights), rtol=PEAK_RTOL)
    np.testing.assert_allclose(s["peak_displacement_m"], disp, rtol=PEAK_RTOL)
    np.testing.assert_allclose(s["peak_velocity_m_per_s"], vel, rtol=PEAK_RTOL)
    shear_amp = 100.0 * 2.0 + 80.0 * 3.0 + 60.0 * 4.0  # sum m_i A_i, in phase: 680 N
    assert s["peak_base_shear_N"] == pytest.approx(shear_amp, rel=PEAK_RTOL)
    assert s["rms_base_shear_N"] == pytest.approx(shear_amp / math.sqrt(2), rel=NORMED_RTOL)
    assert s["seismic_weight_N"] == pytest.approx(G * 240.0, rel=1e-15)
    assert s["peak_damper_force_N"] == pytest.approx(force, rel=PEAK_RTOL)
    assert s["rms_damper_force_N"] == pytest.approx(force / math.sqrt(2), rel=NORMED_RTOL)
    assert s["peak_damper_stroke_m"] == pytest.approx(stroke, rel=PEAK_RTOL)
    assert s["peak_damper_velocity_m_per_s"] == pytest.approx(dvel, rel=PEAK_RTOL)
    # F sin * V cos = (F V / 2) sin(2 w t): peak F V / 2 (hit at t = 1/8 s), normed / sqrt 2
    assert s["peak_damper_power_W"] == pytest.approx(force * dvel / 2, rel=PEAK_RTOL)
    assert s["rms_damper_power_W"] == pytest.approx(force * dvel / 2 / math.sqrt(2),
                                                    rel=NORMED_RTOL)


def test_summary_without_damper_or_heights_gives_none_and_plain_types():
    s = summary(UNC)
    for key in ("peak_drift_ratio", "peak_damper_force_N", "rms_damper_force_N",
                "peak_damper_stroke_m", "peak_damper_velocity_m_per_s", "peak_damper_power_W",
                "rms_damper_power_W"):
        assert s[key] is None
    # JSON-ready: builtin floats and lists, no numpy scalars
    assert type(s["peak_base_shear_N"]) is float
    assert all(type(v) is float for v in s["peak_abs_accel_m_per_s2"])


def test_base_shear_and_seismic_weight_by_hand():
    # floor 1 and 3 in phase, floor 2 in antiphase: F_b = (100*1 - 80*2 + 60*3) sin = 120 sin
    r = sine_response([1.0, -2.0, 3.0], [0.01, 0.01, 0.01])
    np.testing.assert_allclose(base_shear_N(r), 120.0 * S, rtol=1e-13, atol=1e-12)
    # atol 1e-12 N: near the zeros of sin the relative error of a 3-term sum is unbounded
    assert seismic_weight_N(r) == pytest.approx(9.80665 * 240.0, rel=1e-15)


def test_from_floor_histories_computes_drifts():
    x = np.array([[0.0, 0.0], [1.0, 3.0], [2.0, 1.0]])
    r = Response.from_floor_histories([0.0, 0.1, 0.2], x, np.zeros((3, 2)), np.zeros((3, 2)),
                                      (1.0, 1.0))
    np.testing.assert_array_equal(r.drift_m, [[0.0, 0.0], [1.0, 2.0], [2.0, -1.0]])


def test_response_copies_and_freezes_its_arrays():
    a = np.outer(S, [1.0, 2.0, 3.0])
    r = Response.from_floor_histories(T, a.copy(), a.copy(), a, MASSES)
    a[0, 0] = 99.0
    assert r.abs_accel_m_per_s2[0, 0] == 0.0  # a copy: the caller's later writes do not leak in
    with pytest.raises(ValueError):
        r.abs_accel_m_per_s2[0, 0] = 1.0  # read-only
    assert r.masses_kg == MASSES and isinstance(r.masses_kg, tuple)


# ---------------------------------------------------------------------------------------------
# Benchmark criteria J1-J6
# ---------------------------------------------------------------------------------------------


def scaled(r, c, heights=None):
    """The same run with every history multiplied by c."""
    return Response(time_s=r.time_s, abs_accel_m_per_s2=c * r.abs_accel_m_per_s2,
                    drift_m=c * r.drift_m, displacement_m=c * r.displacement_m,
                    velocity_m_per_s=c * r.velocity_m_per_s, damper_force_N=None,
                    damper_velocity_m_per_s=None, damper_stroke_m=None, masses_kg=r.masses_kg,
                    story_heights_m=heights if heights is not None else r.story_heights_m)


def test_controlled_equal_to_uncontrolled_gives_exactly_one():
    same = scaled(UNC, 1.0)
    j = benchmark_criteria(same, UNC)
    assert list(j) == list(CRITERIA[:6])  # no damper: no J11-J14
    for k in CRITERIA[:6]:
        assert j[k] == 1.0  # x / x is exactly 1 in IEEE arithmetic


@pytest.mark.parametrize("c", [0.5, 0.3, 1.7])
def test_scaling_the_controlled_response_scales_j1_to_j6(c):
    j = benchmark_criteria(scaled(UNC, c), UNC)
    for k in CRITERIA[:6]:
        # rel 1e-14: max|c y| = c max|y| up to one rounding of the product; the normed values
        # up to the rounding of sums of c^2 y^2 (~1e-16 relative each)
        assert j[k] == pytest.approx(c, rel=1e-14), k


def test_j1_to_j6_by_hand_with_story_heights_and_unequal_masses():
    heights = (4.0, 2.0, 1.0)
    # uncontrolled drifts (20, 10, 5) mm: drift ratios 0.005 each; accelerations (2, 3, 4) in
    # phase: base shear amplitude 100*2 + 80*3 + 60*4 = 680 N
    unc = sine_response([2.0, 3.0, 4.0], [0.020, 0.030, 0.035], heights=heights)
    # controlled drifts (10, 8, 1) mm: ratios (0.0025, 0.004, 0.001), the peak at story 2;
    # accelerations (1.5, -1.0, 2.5): peak 2.5, base shear (150 - 80 + 150) = 220 N
    ctl = sine_response([1.5, -1.0, 2.5], [0.010, 0.018, 0.019], heights=heights)
    j = benchmark_criteria(ctl, unc)
    expected = {
        "J1": 0.004 / 0.005,
        "J2": 2.5 / 4.0,
        "J3": 220.0 / 680.0,
        # all histories are in-phase sinusoids: every normed value is its peak / sqrt(2),
        # so the normed ratios equal the peak ratios
        "J4": 0.004 / 0.005,
        "J5": 2.5 / 4.0,
        "J6": 220.0 / 680.0,
    }
    for k, v in expected.items():
        assert j[k] == pytest.approx(v, rel=1e-12), k  # PEAK_RTOL / NORMED_RTOL reasoning


def test_j1_without_story_heights_uses_drifts():
    # equal (unspecified) heights cancel: J1 = max|d| / max|d^u|, here 10 mm / 20 mm
    unc = sine_response([2.0, 3.0, 4.0], [0.020, 0.030, 0.035])
    ctl = sine_response([1.5, -1.0, 2.5], [0.010, 0.018, 0.019])
    j = benchmark_criteria(ctl, unc)
    assert j["J1"] == pytest.approx(0.010 / 0.020, rel=1e-12)  # PEAK_RTOL reasoning
    assert j["J4"] == pytest.approx(0.010 / 0.020, rel=1e-12)  # NORMED_RTOL reasoning


def test_normed_criteria_differ_from_peak_ones_for_a_transient():
    # controlled floor histories a sin(w t) only in the first period, zero after: same peak as
    # the uncontrolled a sin(w t) over 3 periods, normed value sqrt(1/3) of it.
    burst = np.where(T <= PERIOD_S, S, 0.0)
    unc = sine_response([1.0, 1.0, 1.0], [0.01, 0.02, 0.03])
    ctl = Response.from_floor_histories(
        T, np.outer(burst, [0.01, 0.02, 0.03]), np.outer(burst, [0.1, 0.1, 0.1]),
        np.outer(burst, [1.0, 1.0, 1.0]), MASSES)
    j = benchmark_criteria(ctl, unc)
    for k in ("J1", "J2", "J3"):
        assert j[k] == pytest.approx(1.0, rel=PEAK_RTOL), k
    for k in ("J4", "J5", "J6"):
        # burst: integral over the first whole period only (the grid hits t = 1 s exactly
        # since 800 h = 1 to rounding; the kink there is at a zero of sin^2): sqrt(1/3)
        assert j[k] == pytest.approx(math.sqrt(1.0 / 3.0), rel=1e-10), k
        # rel 1e-10: T[800] may differ from 1.0 by an ulp, moving the cut by one sample of
        # a value ~1e-16; rounding otherwise


# ---------------------------------------------------------------------------------------------
# Benchmark criteria J11-J14
# ---------------------------------------------------------------------------------------------


def with_damper(r, force, velocity, stroke):
    return Response(time_s=r.time_s, abs_accel_m_per_s2=r.abs_accel_m_per_s2, drift_m=r.drift_m,
                    displacement_m=r.displacement_m, velocity_m_per_s=r.velocity_m_per_s,
                    damper_force_N=force, damper_velocity_m_per_s=velocity,
                    damper_stroke_m=stroke, masses_kg=r.masses_kg,
                    story_heights_m=r.story_heights_m)


W_N = G * sum(MASSES)  # seismic weight, 240 kg * g
X_MAX = 0.022  # max uncontrolled floor displacement of UNC (floor 3)
XDOT_MAX = 0.11  # max uncontrolled floor velocity of UNC (floor 3)


@pytest.mark.parametrize("f0", [150.0, -150.0])
def test_j11_with_a_constant_force(f0):
    ctl = with_damper(scaled(UNC, 0.5), np.full(T.shape, f0), np.zeros(T.shape), 0.004 * S)
    j = benchmark_criteria(ctl, UNC)
    assert j["J11"] == pytest.approx(abs(f0) / (9.80665 * 240.0), rel=1e-15)  # one division
    assert j["J12"] == pytest.approx(0.004 / X_MAX, rel=PEAK_RTOL)
    assert j["J13"] == 0.0 and j["J14"] == 0.0  # zero velocity, zero power


def test_j13_j14_with_a_constant_force_and_sinusoidal_velocity():
    # f = F0, x_d' = V sin: power F0 V sin, peak F0 V, normed F0 V / sqrt(2)
    f0, v = 200.0, 0.04
    ctl = with_damper(scaled(UNC, 0.5), np.full(T.shape, f0), v * S, 0.003 * C)
    j = benchmark_criteria(ctl, UNC)
    assert j["J13"] == pytest.approx(f0 * v / (XDOT_MAX * W_N), rel=PEAK_RTOL)
    assert j["J14"] == pytest.approx(f0 * v / math.sqrt(2) / (XDOT_MAX * W_N), rel=NORMED_RTOL)
    assert j["J12"] == pytest.approx(0.003 / X_MAX, rel=PEAK_RTOL)  # |cos| peaks at t = 0


def test_j13_j14_with_sinusoidal_force_and_velocity_in_quadrature():
    # f = F sin, x_d' = V cos: power (F V / 2) sin(2 w t); the grid hits t = 1/8 s
    force, vel = 500.0, 0.05
    ctl = with_damper(scaled(UNC, 0.5), *damper_sines(force, vel, 0.005))
    j = benchmark_criteria(ctl, UNC)
    assert j["J11"] == pytest.approx(force / W_N, rel=PEAK_RTOL)
    assert j["J13"] == pytest.approx(force * vel / 2 / (XDOT_MAX * W_N), rel=PEAK_RTOL)
    assert j["J14"] == pytest.approx(force * vel / 2 / math.sqrt(2) / (XDOT_MAX * W_N),
                                     rel=NORMED_RTOL)
    assert list(j) == list(CRITERIA)


def test_damper_of_the_uncontrolled_run_is_ignored():
    unc_with = with_damper(UNC, 7.0 * S, 7.0 * C, 7.0 * S)
    ctl = with_damper(scaled(UNC, 0.5), *damper_sines(500.0, 0.05, 0.005))
    assert benchmark_criteria(ctl, unc_with) == benchmark_criteria(ctl, UNC)


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------


def fields(**over):
    base = dict(time_s=T, abs_accel_m_per_s2=UNC.abs_accel_m_per_s2, drift_m=UNC.drift_m,
                displacement_m=UNC.displacement_m, velocity_m_per_s=UNC.velocity_m_per_s,
                damper_force_N=None, damper_velocity_m_per_s=None, damper_stroke_m=None,
                masses_kg=MASSES)
    base.update(over)
    return base


def with_nan(a, idx):
    a = np.array(a, dtype=float)
    a[idx] = np.nan
    return a


@pytest.mark.parametrize("over, pattern", [
    (dict(drift_m=np.zeros((T.size, 2))), r"drift_m has shape \(2401, 2\).*\(2401, 3\)"),
    (dict(velocity_m_per_s=np.zeros((T.size - 1, 3))), r"velocity_m_per_s has shape \(2400, 3\)"),
    (dict(abs_accel_m_per_s2=np.zeros(T.size)), r"abs_accel_m_per_s2 has shape \(2401,\)"),
    (dict(time_s=T[:-1]), r"abs_accel_m_per_s2 has shape"),
    (dict(time_s=T[:1]), r"time_s has shape \(1,\)"),
    (dict(time_s=np.where(np.arange(T.size) == 5, T[4], T)), r"time_s\[5\].*strictly increasing"),
    (dict(time_s=with_nan(T, 7)), r"time_s\[7\] = nan: must be finite"),
    (dict(velocity_m_per_s=with_nan(UNC.velocity_m_per_s, (12, 2))),
     r"velocity_m_per_s\[12, 2\] = nan: must be finite"),
    (dict(displacement_m=np.full((T.size, 3), np.inf)), r"displacement_m\[0, 0\] = inf"),
    (dict(damper_force_N=np.zeros(T.size)),
     r"damper_velocity_m_per_s, damper_stroke_m = None while damper_force_N given"),
    (dict(damper_force_N=np.zeros(T.size), damper_velocity_m_per_s=np.zeros(T.size),
          damper_stroke_m=np.zeros(T.size - 3)), r"damper_stroke_m has shape \(2398,\)"),
    (dict(damper_force_N=with_nan(np.zeros(T.size), 3), damper_velocity_m_per_s=np.zeros(T.size),
          damper_stroke_m=np.zeros(T.size)), r"damper_force_N\[3\] = nan"),
    (dict(masses_kg=(1.0, 2.0)), r"masses_kg has shape \(2,\).*\(3,\)"),
    (dict(masses_kg=(1.0, -2.0, 3.0)), r"masses_kg\[1\] = -2.0 kg: must be finite and > 0"),
    (dict(story_heights_m=(3.0, 0.0, 3.0)),
     r"story_heights_m\[1\] = 0.0 m: must be finite and > 0"),
    (dict(drift_m="abc"), r"drift_m: must be an array of numbers"),
])
def test_bad_response_raises_naming_the_field(over, pattern):
    with pytest.raises(ValueError, match=pattern):
        Response(**fields(**over))


def test_incomparable_runs_raise():
    two_floors = Response.from_floor_histories(T, np.outer(S, [1, 2]), np.outer(C, [1, 2]),
                                               np.outer(S, [1, 2]), (1.0, 1.0))
    with pytest.raises(ValueError, match="controlled has 2 floors but uncontrolled has 3"):
        benchmark_criteria(two_floors, UNC)
    heavier = Response(**fields(masses_kg=(100.0, 80.0, 61.0)))
    with pytest.raises(ValueError, match=r"masses_kg\[2\] = 61.0 kg \(controlled\)"):
        benchmark_criteria(heavier, UNC)
    with pytest.raises(ValueError, match="story_heights_m"):
        benchmark_criteria(Response(**fields(story_heights_m=(3.0, 3.0, 3.0))), UNC)
    short = Response(time_s=T[:-100], abs_accel_m_per_s2=UNC.abs_accel_m_per_s2[:-100],
                     drift_m=UNC.drift_m[:-100], displacement_m=UNC.displacement_m[:-100],
                     velocity_m_per_s=UNC.velocity_m_per_s[:-100], damper_force_N=None,
                     damper_velocity_m_per_s=None, damper_stroke_m=None, masses_kg=MASSES)
    with pytest.raises(ValueError, match="time_s ends at .* the same span"):
        benchmark_criteria(short, UNC)


def test_unexcited_uncontrolled_run_raises_naming_the_criterion():
    z = np.zeros((T.size, 3))
    zero = Response(**fields(abs_accel_m_per_s2=z, drift_m=z, displacement_m=z,
                             velocity_m_per_s=z))
    with pytest.raises(ValueError, match="J1: the uncontrolled peak drift ratio is 0.0"):
        benchmark_criteria(UNC, zero)
