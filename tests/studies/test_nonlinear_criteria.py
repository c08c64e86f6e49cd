"""The nonlinear criteria (cosim/nonlinear_criteria.py) on hand-checked histories."""

import numpy as np
import pytest

from cosim import nonlinear_criteria as nc


def epp_cycle(dy, fy, u_max, samples_per_leg=7):
    """One full cycle of an elastic-perfectly-plastic spring (yield drift dy, force fy) between
    +-u_max, starting and ending at rest, sampled along straight legs (corners included)."""
    k = fy / dy
    # corners of the path in the (drift, force) plane
    corners = [(0, 0), (dy, fy), (u_max, fy), (u_max - 2 * dy, -fy), (-u_max, -fy), (-u_max + 2 * dy, fy),
               (u_max, fy)]
    d, f = [], []
    for (d0, f0), (d1, f1) in zip(corners[:-1], corners[1:]):
        s = np.linspace(0.0, 1.0, samples_per_leg)[:-1]
        d += list(d0 + s * (d1 - d0))
        f += list(f0 + s * (f1 - f0))
    d.append(corners[-1][0])
    f.append(corners[-1][1])
    return np.array(d), np.array(f), k


def test_dissipated_energy_of_an_epp_loop():
    dy, fy, u = 0.01, 100.0, 0.03
    d, f, k = epp_cycle(dy, fy, u)
    # by hand: first loading to u_max (work fy dy / 2 + fy (u - dy)), then one closed loop of area
    # 4 fy (u - dy)... less the elastic energy fy^2 / (2k) = fy dy / 2 given back on unloading:
    # the plastic work of the path, fy (u - dy) + 2 fy (2 u - 2 dy) = 5 fy (u - dy) = 10 J
    e = nc.dissipated_energy(d, f, k)
    assert e == pytest.approx([5 * fy * (u - dy)], rel=1e-12)
    assert e[0] == pytest.approx(10.0)


def test_elastic_spring_dissipates_nothing():
    t = np.linspace(0.0, 2.0, 401)
    d = 0.004 * np.sin(2 * np.pi * 1.3 * t)
    k = 5e5
    # F = k d along the path: the work is k d(t_f)^2 / 2 exactly on a linear path, given back
    assert nc.dissipated_energy(d, k * d, k) == pytest.approx([0.0], abs=1e-12)


def test_ductility_residual_and_plastic_connections():
    drift = np.array([[0.0, 0.0], [0.004, -0.001], [-0.012, 0.002], [0.003, 0.0005]])
    dy = [0.006, 0.004]
    np.testing.assert_allclose(nc.ductility(drift, dy), [2.0, 0.5])
    assert nc.plastic_connections(drift, dy) == 1


def test_normed_ductility_of_a_sinusoid():
    t = np.linspace(0.0, 1.0, 1001)
    d = 0.01 * np.sin(2 * np.pi * 2.0 * t)  # whole periods: RMS A / sqrt(2) exactly (trapezoid)
    assert nc.normed_ductility(t, d, 0.005)[0] == pytest.approx(2.0 / np.sqrt(2.0), rel=1e-12)


def test_criteria_of_a_run_against_itself_and_a_halved_one():
    t = np.linspace(0.0, 1.0, 1001)
    du = np.column_stack([0.01 * np.sin(2 * np.pi * 2.0 * t), 0.003 * np.sin(2 * np.pi * 3.0 * t)])
    dy = [0.005, 0.002]
    same = nc.nonlinear_criteria(t, du, du, dy)
    assert same["J7"] == same["J9"] == same["J10"] == 1.0 and np.isnan(same["J8"])
    # uncontrolled ductilities 2.0 and 1.5 (both plastic); at 0.6 of it 1.2 and 0.9 (one plastic)
    less = nc.nonlinear_criteria(t, 0.6 * du, du, dy)
    assert less["J7"] == pytest.approx(0.6, rel=1e-12) and less["J10"] == pytest.approx(0.6, rel=1e-12)
    assert less["J9"] == 0.5


def test_j8_from_spring_forces():
    d, f, k = epp_cycle(0.01, 100.0, 0.03)
    d2, f2, _ = epp_cycle(0.01, 100.0, 0.02)  # a smaller cycle: 5 fy (u - dy) = 5 J
    t = np.linspace(0.0, 1.0, d.size)
    j = nc.nonlinear_criteria(t, d2, d, 0.01, force_N=f2, force_uncontrolled_N=f, yield_force_N=100.0,
                              stiffness_N_per_m=k)
    assert j["J8"] == pytest.approx(0.5, rel=1e-12)


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match=r"yield_drift_m\[2\] = 0.0: must be finite and > 0"):
        nc.ductility(np.zeros((3, 2)), [0.01, 0.0])
    with pytest.raises(ValueError, match="drift_m: must be a finite"):
        nc.ductility([[np.nan]], 0.01)


def test_residual_drift_averages_the_vibration_out():
    t = np.linspace(0.0, 4.0, 4001)
    # a permanent set of 2 mm and 3 mm with a vibration of 5 Hz on it: over the last 1 s (five whole
    # periods) the trapezoid mean of the sine is zero to rounding
    d = np.column_stack([0.002 + 0.004 * np.sin(2 * np.pi * 5.0 * t), -0.003 + 0.001 * np.cos(2 * np.pi * 5.0 * t)])
    np.testing.assert_allclose(nc.residual_drift(t, d, 1.0), [0.002, 0.003], rtol=1e-10)
    with pytest.raises(ValueError, match="window_s = 9.0 s"):
        nc.residual_drift(t, d, 9.0)
