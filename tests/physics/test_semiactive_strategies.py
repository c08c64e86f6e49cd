"""The four classic semi-active strategies of Jansen & Dyke (2000) in the controller law.

Lyapunov (Leitmann 1994), decentralized bang-bang and maximum energy dissipation (McClamroch &
Gavin 1995), modulated homogeneous friction (Inaudi 1997); fmus/controller/README.md section 7a.
Each law against its closed form on hand-made inputs (the voltage a one-line formula of the
inputs, or of a state estimate recomputed here from the sampled Kalman filter's matrices); the
Lyapunov matrix against the closed-form solution for one story; the three backends (FMU,
direct, compiled) bit for bit on the default scenario; each new parameter's rule as a one-line
error naming the FMU variable in every backend.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cosim.studies import experiments
from cosim import native
from cosim.master.backends import compiled
from cosim.scenarios import scenario as sc
from cosim.builds.fmi_host import FmuCallError
from fmus.controller import mr_controller_fmu as ctl_fmu
from fmus.controller import mr_controller_laws as cl
from fmus.structure import shear_frame_models as sfm

H = 1e-3
NEW = ("lyapunov", "decentralized-bang-bang", "maximum-energy-dissipation", "modulated-homogeneous-friction")
VMAX = 2.25


def _law(strategy: str, **kw) -> cl.MRControllerLaw:
    cfg = dataclasses.replace(cl.ControllerConfig(), strategy=cl.STRATEGIES[strategy], v_max_V=VMAX, **kw)
    return cl.MRControllerLaw(cfg, 3)


def _inputs(n: int, seed: int):
    """Hand-made measurement sequences: smooth sinusoids plus noise, forces of either sign."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * H
    x1 = 2e-3 * np.sin(2 * np.pi * 3.0 * t) + 2e-4 * rng.standard_normal(n)
    v1 = 2e-3 * 2 * np.pi * 3.0 * np.cos(2 * np.pi * 3.0 * t) + 5e-3 * rng.standard_normal(n)
    x2 = 1.5 * x1
    v2 = 1.5 * v1
    xg = 3.0 * np.sin(2 * np.pi * 1.7 * t + 0.3) + 0.3 * rng.standard_normal(n)
    f = 400.0 * np.sin(2 * np.pi * 3.0 * t + 0.4) + 50.0 * rng.standard_normal(n)
    acc = rng.standard_normal((n, 3)) * 3.0
    return x1, x2, v1, v2, xg, f, acc


def _run(law, inputs):
    x1, x2, v1, v2, xg, f, acc = inputs
    volts, fc = [], []
    for k in range(len(x1)):
        volts.append(law.step([x1[k], x2[k], 0.0], [v1[k], v2[k], 0.0], xg[k], f[k], acc[k].tolist(), H))
        fc.append(law.command_force_N)
    return np.array(volts), np.array(fc)


# -- each law against its closed form --------------------------------------------------------------
def test_maximum_energy_dissipation_is_on_exactly_when_the_damper_dissipates():
    """v = v_max H(x1' f): on iff force and stroke velocity have the same sign (H(0) = 0)."""
    inputs = _inputs(3000, 1)
    volts, fc = _run(_law("maximum-energy-dissipation"), inputs)
    v1, f = inputs[2], inputs[5]
    np.testing.assert_array_equal(volts, np.where(v1 * f > 0.0, VMAX, 0.0))
    assert 0.2 < np.mean(volts > 0) < 0.8 and not np.any(fc)
    tie = _law("maximum-energy-dissipation")  # H(0) = 0: no field at a zero velocity or force
    assert tie.step([0.0] * 3, [0.0] * 3, 0.0, 5.0, [0.0] * 3, H) == 0.0
    assert tie.step([0.0] * 3, [0.1, 0.0, 0.0], 0.0, 0.0, [0.0] * 3, H) == 0.0


@pytest.mark.parametrize("cutoff", [0.5, 5.0])
def test_decentralized_bang_bang_uses_the_absolute_velocity_from_a_leaky_integral(cutoff):
    """v = v_max H((x1' + u) f), u the ground velocity: ``u' = xg'' - wc u`` with xg'' held over
    each step, whose exact solution is recomputed here by a matrix exponential of the
    augmented system (independent of the law's scalar formula)."""
    from scipy import linalg

    inputs = _inputs(3000, 2)
    volts, _ = _run(_law("decentralized-bang-bang", ground_velocity_cutoff_rad_per_s=cutoff), inputs)
    v1, xg, f = inputs[2], inputs[4], inputs[5]
    e = linalg.expm(np.array([[-cutoff, 1.0], [0.0, 0.0]]) * H)  # [u; xg''] over one step
    u = np.zeros(len(xg))
    for k in range(1, len(xg)):
        u[k] = e[0, 0] * u[k - 1] + e[0, 1] * xg[k - 1]
    switch = (v1 + u) * f
    clear = np.abs(switch) > 1e-9 * np.max(np.abs(switch))  # away from rounding ties
    np.testing.assert_array_equal(volts[clear], np.where(switch[clear] > 0.0, VMAX, 0.0))
    # the ground velocity changed decisions: it is not the maximum energy dissipation law
    assert np.any((v1 * f > 0.0) != (volts > 0.0))


def test_modulated_homogeneous_friction_follows_the_prior_local_peak():
    """v = v_max H(g |P[x1]| - |f|), P[x1] the stroke at the last velocity reversal: a stroke
    x1 = A sin(w t) has its extrema at w t = pi/2 + j pi, where P jumps to +-A."""
    g = 2e5
    law = _law("modulated-homogeneous-friction", friction_gain_N_per_m=g)
    n = 2000
    t = np.arange(n) * H
    w = 2 * np.pi * 2.0
    A = 3e-3
    x1, v1 = A * np.sin(w * t), A * w * np.cos(w * t)
    f = 500.0 * np.sin(2 * np.pi * 5.3 * t)
    zeros = [0.0, 0.0, 0.0]
    peaks, volts = [], []
    for k in range(n):
        volts.append(law.step([x1[k], 0.0, 0.0], [v1[k], 0.0, 0.0], 0.0, f[k], zeros, H))
        peaks.append(law.command_force_N / g)
    peaks = np.array(peaks)
    # the closed form of the sampled operator: P = x1 at the last k with v1_k v1_k-1 <= 0
    expected = np.zeros(n)
    last = 0.0
    for k in range(n):
        if v1[k] * (v1[k - 1] if k else 0.0) <= 0.0:
            last = x1[k]
        expected[k] = abs(last)
    np.testing.assert_array_equal(peaks, expected)
    after = t > 0.13  # after the first extremum (t = 0.125 s) the level is the amplitude
    np.testing.assert_allclose(peaks[after], A, rtol=2e-4)  # within a 1 ms sample of the peak
    np.testing.assert_array_equal(np.array(volts), np.where(g * expected > np.abs(f), VMAX, 0.0))


def test_lyapunov_matrix_matches_the_closed_form_for_one_story():
    """One story: A = [[0, 1], [-k/m, -c/m]], Q = diag(w k, m) gives by hand
    P = [[k m (w+1)/(2c) + c w/2, w m/2], [w m/2, m^2 (w+1)/(2c)]]."""
    m, k, c, w = 98.3, 6.0e5, 175.0, 0.7
    P = cl.lyapunov_matrix(sfm.ShearFrameParams((m,), (k,), (c,)), w)
    expected = np.array([[k * m * (w + 1) / (2 * c) + c * w / 2, w * m / 2],
                         [w * m / 2, m * m * (w + 1) / (2 * c)]])
    np.testing.assert_allclose(P, expected, rtol=1e-10)


def test_lyapunov_matrix_solves_its_equation_and_refuses_undamped_structures():
    p = sfm.dyke1996_params()
    P = cl.lyapunov_matrix(p, 1.0)
    A, _ = sfm.state_space(p)
    m, _, k = sfm.mck_matrices(p)
    Q = np.block([[k, np.zeros((3, 3))], [np.zeros((3, 3)), m]])
    assert np.max(np.abs(A.T @ P + P @ A + Q)) <= 1e-9 * np.max(np.abs(Q))
    assert np.all(np.linalg.eigvalsh(P) > 0)
    with pytest.raises(ValueError, match="undamped|damped"):
        cl.lyapunov_matrix(sfm.ShearFrameParams((1.0,), (1.0,), (0.0,)), 1.0)


def test_lyapunov_is_on_when_the_force_decreases_the_lyapunov_function():
    """v = v_max H(-s_hat^T P B f), s_hat_k|k the current Kalman estimate recomputed here from
    the sampled filter's own matrices (``discretize_kalman``: M, Phi, Gu), not from the fused G
    the law multiplies."""
    law = _law("lyapunov", lyapunov_displacement_weight=2.0)
    cfg = law.config
    ns = cfg.nominal_structure()
    d = cl.design_lqg(ns, cfg.lqg_accel_weight_s4_per_m2, cfg.lqg_force_weight_per_N2,
                      cfg.lqg_ground_accel_intensity_m2_per_s3, cfg.lqg_accel_noise_intensity_m2_per_s3,
                      cfg.lqg_disp_noise_intensity_m2_s)
    kf = cl.discretize_kalman(d, H)
    P = cl.lyapunov_matrix(ns, 2.0)
    row = (d.Bu.T @ P)[0]
    inputs = _inputs(2000, 3)
    x1, _, _, _, _, f, acc = inputs
    volts, _ = _run(law, inputs)
    s = np.zeros(6)
    switch = np.zeros(len(x1))
    for k in range(len(x1)):
        y = np.concatenate([acc[k], [x1[k]]])
        s_kk = s + kf["M"] @ (y - d.Cy @ s - d.Dy[:, 0] * f[k])
        switch[k] = -(row @ s_kk) * f[k]
        s = kf["Phi"] @ s_kk + kf["Gu"][:, 0] * f[k]
    np.testing.assert_allclose(np.array(law.state_estimate), s, rtol=1e-9, atol=1e-12 * np.max(np.abs(s)))
    clear = np.abs(switch) > 1e-9 * np.max(np.abs(switch))
    np.testing.assert_array_equal(volts[clear], np.where(switch[clear] > 0.0, VMAX, 0.0))
    assert 0.1 < np.mean(volts > 0) < 0.9


@pytest.mark.parametrize("strategy", NEW)
def test_state_round_trip_reproduces_bit_for_bit(strategy):
    """get_state / set_state carry the new states (ground velocity, peak, previous velocity)."""
    inputs = _inputs(600, 4)
    a, b = _law(strategy), _law(strategy)
    first = [x[:300] for x in inputs]
    rest = [x[300:] for x in inputs]
    _run(a, first)
    b.set_state(a.get_state())
    np.testing.assert_array_equal(_run(a, rest)[0], _run(b, rest)[0])


# -- the backends -----------------------------------------------------------------------------------
@pytest.mark.parametrize("strategy", NEW)
def test_fmu_direct_and_compiled_agree_bit_for_bit_on_the_default_scenario(fmu_paths, strategy):
    """The default scenario (the whole compressed El Centro record, Bouc-Wen plant), each strategy:
    every recorded signal equal in the three backends (np.array_equal)."""
    s = sc.validate(sc.load("default").replace(controller={"strategy": strategy}))
    runs = {}
    for backend in ("fmu", "direct", "compiled"):
        if backend == "compiled" and not compiled.available():
            pytest.skip("the compiled backend is not available here")
        runs[backend], _ = experiments.run_scenario(s.replace(simulation={"backend": backend}), fmu_paths)
    a = runs["direct"]
    assert len(a.time) > 5000 and np.max(a["controller.voltage"]) == VMAX
    for backend in ("fmu", "compiled"):
        b = runs[backend]
        assert b.names == a.names and np.array_equal(b.time, a.time)
        assert all(np.array_equal(b[n], a[n]) for n in a.names), backend


BAD = [("lyapunov", "lyapunov.displacement_weight"),
       ("decentralized-bang-bang", "bang_bang.ground_velocity_cutoff"),
       ("modulated-homogeneous-friction", "friction.gain")]


@pytest.mark.parametrize("value", [0.0, -2.0])
@pytest.mark.parametrize("strategy,name", BAD)
def test_each_new_parameter_rule_is_one_line_naming_the_variable_in_every_backend(fmu_paths, native_fmu,
                                                                                  strategy, name, value):
    """``name = value: must be finite and > 0`` from the FMU (pythonfmu and C builds), the direct
    and the compiled backend."""
    s = sc.validate(sc.Scenario().replace(simulation={"duration_s": 0.5},
                                          controller={"strategy": strategy, "parameters": {name: value}}))
    messages = []
    for backend in ("fmu", "direct", "compiled", "native"):
        paths = fmu_paths
        if backend == "native":
            paths = {**fmu_paths, "MRController": native_fmu}
        with pytest.raises(FmuCallError) as info:
            experiments.run_scenario(s.replace(simulation={"backend": "fmu" if backend == "native" else backend}),
                                     paths)
        msg = info.value.messages[-1] if info.value.messages else str(info.value)
        assert f"{name} = {value!r}" in msg and "must be" in msg and "> 0" in msg, (backend, msg)
        assert "\n" not in msg
        messages.append(str(info.value))
    assert messages[1] == messages[2]  # direct and compiled: the same error, word for word


def test_native_lyapunov_design_matches_python():
    """mrc_lqg_lyapunov_gain_matrix (the sign-function Lyapunov solver of mrc_lqg.c) against
    scipy: the fused matrix of the Lyapunov strategy, row-wise relative 1e-9 (the tolerance of
    the clipped-optimal design's second implementation, tests/c/test_native_lqg.py)."""
    import ctypes
    import subprocess
    import sys

    cc = native.c_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / ("l.dll" if sys.platform == "win32" else "libl.so")
        subprocess.run([cc, *native.CFLAGS, "-fPIC", "-shared", "-o", str(out),
                        str(native.NATIVE_DIR / "src" / "mrc_lqg.c"), "-lm"], check=True, timeout=120)
        fn = ctypes.CDLL(str(out)).mrc_lqg_lyapunov_gain_matrix
        dp = ctypes.POINTER(ctypes.c_double)
        fn.argtypes = [ctypes.c_int, dp, dp, dp] + [ctypes.c_double] * 5 + [dp, ctypes.c_char_p, ctypes.c_size_t]
        fn.restype = ctypes.c_int
        for p, w in ((sfm.dyke1996_params(), 1.0), (sfm.dyke1996_params(), 0.05), (sfm.default_params(10), 3.0)):
            m, c, k = sfm.mck_matrices(p)
            cfg = cl.ControllerConfig(strategy=cl.STRATEGY_LYAPUNOV, lyapunov_displacement_weight=w,
                                      nominal_mass_matrix=m, nominal_damping_matrix=c, nominal_stiffness_matrix=k)
            G_py = cl.MRControllerLaw(cfg, p.n_stories).kalman_gain_matrix(H)
            n = p.n_stories
            G = np.zeros((2 * n + 1, 3 * n + 2))
            arrs = [np.ascontiguousarray(v, dtype=float) for v in (p.masses_kg, p.stiffnesses_N_per_m,
                                                                   p.damping_N_s_per_m)]
            buf = ctypes.create_string_buffer(256)
            rc = fn(n, *(a.ctypes.data_as(dp) for a in arrs), w, cfg.lqg_ground_accel_intensity_m2_per_s3,
                    cfg.lqg_accel_noise_intensity_m2_per_s3, cfg.lqg_disp_noise_intensity_m2_s, H,
                    G.ctypes.data_as(dp), buf, 256)
            assert rc == 0, buf.value
            rel = np.max(np.abs(G - G_py), axis=1) / np.max(np.abs(G_py), axis=1)
            assert np.max(rel) <= 1e-9, rel
        m = np.array([1.0])
        rc = fn(1, m.ctypes.data_as(dp), m.ctypes.data_as(dp), np.array([0.0]).ctypes.data_as(dp), 1.0, 1.0,
                1.0, 1.0, H, np.zeros((3, 5)).ctypes.data_as(dp), buf, 256)
        assert rc != 0 and b"undamped" in buf.value
