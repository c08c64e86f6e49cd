"""Property-based tests (hypothesis) of the physics: what must hold for any input in range."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.controller import mr_controller_laws as law
from fmus.damper import mr_damper_models as dm

finite = st.floats(allow_nan=False, allow_infinity=False)
H = 1e-3


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.05, 0.05), st.floats(-1.0, 1.0), st.floats(-10.0, 10.0)),
                min_size=1, max_size=40))
def test_bouc_wen_force_and_state_finite_voltage_filter_in_range(steps):
    """Any piston motion within +-5 cm and +-1 m/s and any commanded voltage: the Spencer
    damper's force and states stay finite, and its filtered voltage inside [0, v_max] (the
    filter is a convex combination of clipped commands)."""
    d = dm.make_damper("spencer1997")
    for x, xd, v in steps:
        assert math.isfinite(d.force_N(x, xd, v))
        d.step(x, xd, v, H)
        assert all(math.isfinite(s) for s in d.get_state())
        assert 0.0 <= d.filtered_voltage_V <= d.v_max_V


@given(finite, st.floats(1e-3, 1e3))
def test_sat_output_always_in_range(v, v_max):
    clipped, was_clipped = dm.clip_voltage(v, v_max)
    assert 0.0 <= clipped <= v_max
    assert was_clipped == (not 0.0 <= v <= v_max)


@given(finite, finite, finite, st.floats(-1.0, 1.0))
def test_inverse_controller_voltage_in_range(fc, z_scale, velocity, eps_scale):
    """Whatever the command and the state, the inverse controller's voltage lies in [0, v_max]."""
    cfg = law.ControllerConfig()
    theta = cfg.theta_M0()
    z = max(min(z_scale, 1.0), -1.0) / cfg.damper_initial_estimates[2]
    v, v_c = law.inverse_voltage(max(min(fc, 1e6), -1e6), z, max(min(velocity, 10.0), -10.0), theta,
                                 cfg.sigma_1_N_s_per_m, eps_scale * 1e-3, cfg.delta, cfg.v_max_V)
    assert 0.0 <= v <= cfg.v_max_V
    assert v == min(max(v_c, 0.0), cfg.v_max_V)  # SAT of the unsaturated command


measurement = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from([law.STRATEGY_PASSIVE, law.STRATEGY_ADAPTIVE, law.STRATEGY_CLIPPED_OPTIMAL]),
       st.lists(st.tuples(*[measurement] * 9), min_size=1, max_size=30))
def test_controller_voltage_and_estimates_stay_in_bounds(strategy, samples):
    """Any finite measurements, however absurd: the voltage stays in [0, v_max] and every
    estimate inside its projection bounds (slack 1e-14 relative: the projection works in scaled
    coordinates, so a bound can be missed by a rounding error), nothing becomes non-finite."""
    cfg = law.ControllerConfig(strategy=strategy)
    ctl = law.MRControllerLaw(cfg, 3)
    lo_d, hi_d = cfg.damper_lower_bounds, cfg.damper_upper_bounds
    lo_s, hi_s = cfg.structure_lower_bounds, cfg.structure_upper_bounds
    for m in samples:
        v = ctl.step([m[0], m[1], 0.0], [m[2], m[3], 0.0], m[4], m[5], list(m[6:9]), H)
        assert 0.0 <= v <= cfg.v_max_V
        for est, lo, hi in zip(ctl.damper_estimates, lo_d, hi_d):
            assert lo * (1 - 1e-14) <= est <= hi * (1 + 1e-14)
        for est, lo, hi in zip(ctl.theta_S_hat, lo_s, hi_s):
            assert lo - 1e-14 * abs(lo) <= est <= hi + 1e-14 * abs(hi)
        assert all(math.isfinite(x) for x in (ctl.command_force_N, ctl.estimated_force_N,
                                              ctl.identification_error_N, ctl.z_hat_m, ctl.xi_m_per_s))
