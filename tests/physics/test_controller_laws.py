"""Tests of the controller physics (fmus/controller/mr_controller_laws.py).

Each test compares against something independent of the code under test: the damper plant of
fmus/damper (the identified model itself, or the Spencer Bouc-Wen model), the shear frame of
fmus/structure stepped exactly, closed forms (the clipping truth table, the exact z update, a
finite-difference sensitivity), a second formulation (Hamiltonian eigenvectors for the Riccati
equations, discrete against continuous Kalman filter), an independent re-implementation of the
raw gradient law, and the Lyapunov function of DESIGN.md sec 2 with the discretisation excess
derived in fmus/controller/README.md.
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy import linalg

from fmus.controller import mr_controller_laws as cl
from fmus.damper import mr_damper_models as dm
from fmus.structure import shear_frame_models as sfm

H = 1e-3  # the project's default communication step [s]
EPS = np.finfo(float).eps
NOMINAL = dm.PRESETS["lugre_fit_spencer"]
VMAX = dm.V_MAX_SPENCER_V


def _step(law, m, h):
    """One step of a three-story law from ``m = (x1, x2, v1, v2, xg, f, a1, a2, a3)`` (floor 3's
    displacement and velocity 0: the default theta_S of story 1 has no entry for floor 3)."""
    m = [float(v) for v in m]
    return law.step([m[0], m[1], 0.0], [m[2], m[3], 0.0], m[4], m[5], m[6:9], h)


def _cfg(**kw) -> cl.ControllerConfig:
    return dataclasses.replace(cl.ControllerConfig(**cl.HAND_TUNED_DEFAULTS), **kw)


def _physical(p: dm.LuGreParams) -> np.ndarray:
    return np.array([p.sigma_a_N_per_m, p.sigma_0_N_per_m_V, p.a0_per_m, p.sigma_2_N_s_per_m,
                     p.sigma_b_N_s_per_m_V])


def _pe_damper_input(a0_per_m, duration_s, seed, hold_s=0.02, segment_s=0.5, p_large=0.75):
    """Persistently exciting damper velocity and voltage (the identification test input).

    Segments of 0.5 s, each a windowed sum of three random sinusoids: with probability 0.75 a
    "large" segment (stroke amplitude 4..15 mm at 0.5..4 Hz: sliding at up to 0.3 m/s, where the
    viscous terms s2 x', sb x' v carry the force), else a "small" one (amplitude 10^U(-0.5, 1)
    / a0, i.e. 0.3 to 10 times the pre-sliding length 1/a0, at 2..15 Hz: slow velocity
    reversals whose z transitions take several steps, which is where a0 is seen separately from
    sa). Velocity clipped to 0.3 m/s. Voltage uniform in [0, Vmax], changed every 20 ms (it
    separates z v from z and x' v from x').
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration_s / H))
    t = np.arange(n) * H
    xd = np.zeros(n)
    ns = int(round(segment_s / H))
    for s0 in range(0, n, ns):
        tt = t[s0:s0 + ns] - t[s0]
        if rng.uniform() < p_large:
            amp, fr = rng.uniform(4e-3, 15e-3), rng.uniform(0.5, 4.0, 3)
        else:
            amp, fr = 10 ** rng.uniform(-0.5, 1.0) / a0_per_m, rng.uniform(2.0, 15.0, 3)
        ph = rng.uniform(0.0, 2 * np.pi, 3)
        win = np.sin(np.pi * tt / segment_s) ** 2
        vel = sum(2 * np.pi * f * np.cos(2 * np.pi * f * tt + p) for f, p in zip(fr, ph)) / 3
        xd[s0:s0 + ns] = (amp * vel * win)[: len(xd[s0:s0 + ns])]
    xd = np.clip(xd, -0.3, 0.3)
    nh = int(round(hold_s / H))
    volt = np.repeat(rng.uniform(0.0, VMAX, n // nh + 1), nh)[:n]
    return xd, volt


def _run_identification(cfg, plant, xd, volt):
    """Drive ``step_identification`` with a plant: force at t_k from the previous voltage."""
    law = cl.MRControllerLaw(cfg, 3)
    v_prev = 0.0
    est = np.empty((len(xd), 5))
    fhat = np.empty(len(xd))
    f = np.empty(len(xd))
    x = 0.0
    for k in range(len(xd)):
        f[k] = plant.force_N(x, xd[k], v_prev)
        law.step_identification(xd[k], f[k], volt[k], H)
        fhat[k] = law.estimated_force_N
        plant.step(x, xd[k], volt[k], H)
        x += xd[k] * H
        v_prev = volt[k]
        est[k] = law.damper_estimates
    return law, est, fhat, f


# ------------------------------------------------------------------------------ pure functions


def test_observer_step_is_the_exact_lugre_update_when_L_eps_is_zero():
    # With L eps = 0 the observer is eq (2): the damper module's exact update (an independent
    # implementation). Both are a few roundings of the same exponential: 1e-13 relative.
    rng = np.random.default_rng(1)
    a0 = NOMINAL.a0_per_m
    for _ in range(2000):
        z = rng.uniform(-1, 1) / a0
        xd = rng.choice([0.0, 1e-9, 1e-4, 0.3]) * rng.uniform(-1, 1)
        got = cl.observer_z_step(z, xd, a0, 0.0, H)
        ref = dm.lugre_z_step(z, xd, a0, H)
        assert abs(got - ref) <= 1e-13 / a0


def test_observer_step_matches_closed_form_with_forcing():
    # z' = u - c z with u = x' - L eps constant: z(h) = u/c + (z0 - u/c) exp(-c h), evaluated
    # in 50-digit decimal arithmetic (the float form cancels badly for small c h); agreement to
    # 1e-14 relative (a few roundings of the expm1 form).
    from decimal import Decimal, getcontext
    getcontext().prec = 50
    for z0, xd, a0, le in [(1e-5, 0.1, 3e4, 0.02), (-2e-5, -0.01, 3e4, -0.003),
                           (0.0, 1e-6, 100.0, 1e-7), (3e-6, 2e-3, 3.7e4, 1e-4)]:
        c = Decimal(a0) * abs(Decimal(xd))
        u = Decimal(xd) - Decimal(le)
        ref = float(u / c + (Decimal(z0) - u / c) * (-c * Decimal(H)).exp())
        assert cl.observer_z_step(z0, xd, a0, le, H) == pytest.approx(ref, rel=1e-14)


def test_observer_sensitivity_matches_finite_difference():
    # w = dz_hat/da0_hat propagated analytically against a central difference of the whole
    # observer trajectory (step 1e-4 a0): truncation O(1e-8) relative, so 1e-5 relative.
    xd, _ = _pe_damper_input(NOMINAL.a0_per_m, 2.0, seed=3)
    a0 = NOMINAL.a0_per_m

    def traj(a):
        z, out = 0.0, []
        for v in xd:
            out.append(z)
            z = cl.observer_z_step(z, v, a, 0.0, H)
        return np.array(out)

    d = 1e-4 * a0
    fd = (traj(a0 + d) - traj(a0 - d)) / (2 * d)
    z, w, ws = 0.0, 0.0, []
    for v in xd:
        ws.append(w)
        w = cl.observer_sensitivity_step(w, z, v, a0, 0.0, H)
        z = cl.observer_z_step(z, v, a0, 0.0, H)
    assert np.max(np.abs(np.array(ws) - fd)) <= 1e-5 * np.max(np.abs(fd))


def test_inverse_controller_exact_on_the_identified_model():
    """Eq 7 (corrected) against the damper module's LuGre model with the same parameters.

    With z_hat = z and L eps = 0 the achieved force f(v) = damper.force_N at the plant's state
    must equal fc whenever the required voltage is in [0, Vmax] (and |q| >= delta); otherwise v
    is exactly 0 or Vmax, and it is the end of [0, Vmax] whose force is closer to fc (f is
    affine in v).
    """
    p = NOMINAL
    theta = tuple(p.theta())
    s1 = p.sigma_1_N_s_per_m
    delta = 1.0
    plant = dm.LuGreDamper(p, VMAX)
    rng = np.random.default_rng(7)
    n_exact = n_clipped = 0
    for _ in range(20000):
        z = rng.uniform(-1.0, 1.0) / p.a0_per_m
        xd = rng.choice([1e-4, 1e-2, 0.3]) * rng.uniform(-1.0, 1.0)
        plant.z_m = z
        f_lo, f_hi = plant.force_N(0.0, xd, 0.0), plant.force_N(0.0, xd, VMAX)
        # half inside-ish the achievable range (exact branch), half anywhere (clipped branch)
        if rng.uniform() < 0.5:
            fc = f_lo + (f_hi - f_lo) * rng.uniform(-0.3, 1.3)
        else:
            fc = rng.choice([30.0, 300.0, 3000.0]) * rng.uniform(-1.0, 1.0)
        if abs(fc) < 1.0:
            continue
        plant.z_m = z
        v, vc = cl.inverse_voltage(fc, z, xd, theta, s1, 0.0, delta, VMAX)
        f = plant.force_N(0.0, xd, v)
        q = theta[1] * z + theta[4] * xd
        assert 0.0 <= v <= VMAX
        if abs(q) < delta:
            continue  # regularised division: only the range is promised (next test: the sign)
        if 0.0 <= vc <= VMAX:
            # rounding of an affine solve with terms up to ~5 kN: ~1e-12 N << 1e-6 |fc|
            assert abs(f - fc) <= 1e-6 * abs(fc)
            n_exact += 1
        else:
            assert v in (0.0, VMAX)
            f_other = plant.force_N(0.0, xd, VMAX if v == 0.0 else 0.0)
            assert abs(f - fc) <= abs(f_other - fc) + 1e-9 * abs(fc)
            n_clipped += 1
    assert n_exact > 1000 and n_clipped > 1000  # both branches really exercised


def test_inverse_controller_sign_of_regularised_divisor():
    # |q| < delta: d = delta sign(q) keeps the direction of the voltage change that moves the
    # force towards fc (here q < 0: raising v lowers f, so a lower force needs full voltage).
    theta = (1e6, 1e5, 1e8, 1e4, 1e3)
    z, xd = -1e-6, 5e-5  # q = 1e5 * -1e-6 + 1e3 * 5e-5 = -0.05 N/V
    q = theta[1] * z + theta[4] * xd
    assert -1.0 < q < 0.0
    f0 = theta[0] * z - theta[2] * abs(xd) * z + theta[3] * xd
    v_low, _ = cl.inverse_voltage(f0 - 100.0, z, xd, theta, 1e4, 0.0, 1.0, VMAX)
    v_high, _ = cl.inverse_voltage(f0 + 100.0, z, xd, theta, 1e4, 0.0, 1.0, VMAX)
    assert v_low == VMAX and v_high == 0.0


def test_inverse_controller_closed_loop_through_the_law():
    """End to end: MRControllerLaw (adaptive strategy, adaptation off, L = 0) on a LuGre
    plant with exactly the controller's parameters, driven by the shear frame under a random
    ground acceleration. The force the plant produces at t_k with v_k equals fc_k whenever the
    law did not have to saturate."""
    cfg = _cfg(Gamma_diag=(0.0,) * 5, observer_gain_L=0.0)
    law = cl.MRControllerLaw(cfg, 3)
    plant = dm.LuGreDamper(NOMINAL, VMAX)
    frame = sfm.ShearFrame(sfm.dyke1996_params())
    rng = np.random.default_rng(11)
    xg = np.repeat(rng.normal(0.0, 3.0, 400), 10)
    n_exact = 0
    for k in range(len(xg)):
        x, v = frame.displacement_m, frame.velocity_m
        x1, x2, v1, v2 = float(x[0]), float(x[1]), float(v[0]), float(v[1])
        f_meas = plant.force_N(x1, v1, law.voltage_V)
        acc = frame.absolute_acceleration_m_per_s2(f_meas).tolist()
        volt = law.step([x1, x2, 0.0], [v1, v2, 0.0], float(xg[k]), f_meas, acc, H)
        f_new = plant.force_N(x1, v1, volt)
        fc = law.command_force_N
        if 0.0 < volt < VMAX and abs(fc) > 1.0:
            # z_hat tracks z to rounding (same exact update): 1e-6 |fc| as in the pure test
            assert abs(f_new - fc) <= 1e-6 * abs(fc)
            n_exact += 1
        plant.step(x1, v1, volt, H)
        frame.step(float(xg[k]), f_new, H)
    assert n_exact > 100


def test_clipped_optimal_truth_table():
    # Dyke et al. (1996): v = Vmax H((fc - f) f), H(0) = 0.
    cases = [  # (fc, f, expected)
        (100.0, 50.0, VMAX),    # same sign, |f| < |fc|: more field
        (100.0, 150.0, 0.0),    # same sign, |f| > |fc|: less field
        (-100.0, -50.0, VMAX),
        (-100.0, -150.0, 0.0),
        (100.0, -50.0, 0.0),    # opposite signs: the damper cannot push
        (-100.0, 50.0, 0.0),
        (100.0, 0.0, 0.0),      # tie: H(0) = 0
        (0.0, 50.0, 0.0),
        (100.0, 100.0, 0.0),
    ]
    for fc, f, expected in cases:
        assert cl.clipped_optimal_voltage(fc, f, VMAX) == expected


# ------------------------------------------------------------------------------ reference model


def test_reference_regressor_derivation():
    """m1 xi' = -f - theta_S . phi_S (DESIGN.md sec 2), checked with the structure's own
    equation of motion at random states: x1'' from M^-1(gamma f - C x' - K x) - xg'' and
    q' = -2 zeta w q + w^2 x1 + xg''. Agreement to rounding of ~1e4 N terms (1e-9 relative)."""
    p = sfm.dyke1996_params()
    m, c, k = sfm.mck_matrices(p)
    theta_s = np.array(cl.structure_theta(p))
    zeta, w = 0.5, 30.0
    rng = np.random.default_rng(5)
    for _ in range(200):
        x = rng.normal(0, 1e-3, 3)
        xd = rng.normal(0, 3e-2, 3)
        q, xg, f = rng.normal(0, 0.05), rng.normal(0, 3.0), rng.normal(0, 500.0)
        gamma = np.array([-1.0, 0.0, 0.0])
        xdd = np.linalg.solve(m, gamma * f - c @ xd - k @ x) - xg
        qd = -2 * zeta * w * q + w ** 2 * x[0] + xg
        lhs = p.masses_kg[0] * (xdd[0] + qd)
        phi = np.concatenate([x, xd, [2 * zeta * w * q - w ** 2 * x[0]]])
        rhs = -f - theta_s @ phi
        assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-9 * (abs(f) + 1e4))


def _reference_model_response(xg, zeta, w, h):
    """x1 of x'' + 2 zeta w x' + w^2 x = -xg'' with xg'' held over each step (exact ZOH)."""
    a = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
    b = np.array([[0.0], [-1.0]])
    aug = np.zeros((3, 3))
    aug[:2, :2] = a
    aug[:2, 2:] = b
    e = linalg.expm(aug * h)
    ad, bd = e[:2, :2], e[:2, 2]
    s = np.zeros(2)
    out = np.empty(len(xg))
    for k, g in enumerate(xg):
        out[k] = s[0]
        s = ad @ s + bd * g
    return out


def _step_integral_matrix(params, zeta, w, h):
    """Matrix J with int_0^h [s(t); q(t)] dt = J [s_k; q_k; xg_k; f_k; x1_k] for the shear
    frame (state s = [x; x']) and the law's reference filter q' = -2 zeta w q + w^2 x1_k + xg,
    all inputs held over the step: one matrix exponential of the system augmented with its
    integral (Van Loan 1978), independent of the code under test."""
    A, B = sfm.state_space(params)
    n2 = A.shape[0]
    nz = n2 + 1
    F = np.zeros((nz, nz))
    F[:n2, :n2] = A
    F[n2, n2] = -2 * zeta * w
    Gm = np.zeros((nz, 3))  # inputs (xg, f, x1_k)
    Gm[:n2, 0:2] = B[:, :2]  # xg'' and the story-1 force
    Gm[n2, 0] = 1.0
    Gm[n2, 2] = w * w
    M = np.zeros((2 * nz + 3, 2 * nz + 3))
    M[:nz, :nz] = F
    M[:nz, nz:nz + 3] = Gm
    M[nz + 3:, :nz] = np.eye(nz)
    E = linalg.expm(M * h)
    return E[nz + 3:, :nz + 3]


def test_reference_controller_with_ideal_actuator():
    """Adaptive reference control with f = fc (ideal active actuator, ZOH) on a structure
    whose parameters differ from the nominal ones by +-30 %.

    fmus/controller/README.md section 6, "Lyapunov function, sampled": with V = m1 xi^2/2 + e^T P^-1 e/2 the sampled loop
    satisfies exactly (projection inactive)
    ``V_k+1 - V_k = -h kappa xi_k^2 + E_k``,
    ``E_k = xi_k R_k + m1 (xi_k+1 - xi_k)^2/2 + h^2 xi_k^2 phi_k^T P phi_k / 2``,
    ``R_k = -int_0^h theta_S . (phi(t) - phi_k) dt`` (phi's 5th entry with the held x1_k).
    Checks: (1) that identity, with R_k from an independent exact integral over the step, to
    rounding; (2) E_k is the discretisation excess: summed over the run it is small against
    V_1 and halves with h (first order); (3) int kappa xi^2 <= V_1 + sum E_k, so xi -> 0 in the
    mean square; (4) floor 1 follows the reference model driven by the same xg''.
    """
    true = sfm.ShearFrameParams(masses_kg=(98.3 * 1.3, 98.3 * 0.7, 98.3 * 1.2),
                                stiffnesses_N_per_m=(5.16e5 * 0.7, 6.84e5 * 1.3, 6.84e5 * 0.8),
                                damping_N_s_per_m=(125.0 * 1.3, 50.0 * 0.7, 50.0 * 1.3))
    # Estimates start at the Dyke (1996) nominal values. Tracking needs an error bandwidth
    # kappa/m1 well above the first mode (34 rad/s) and adaptation faster than the default
    # (tuned for the semi-active damper, fmus/controller/README.md section 6,
    # "Reference controller defaults"):
    # kappa = 3e4 N s/m (300 1/s; h kappa = 0.3 m1_min, 7x below the limit 2 m1_min),
    # P = 0.1 theta_S0^2.
    th0 = np.array(cl.ControllerConfig(**cl.HAND_TUNED_DEFAULTS).structure_initial_estimates)
    cfg = _cfg(kappa_N_s_per_m=3e4, P_diag=tuple(0.1 * th0 ** 2))
    theta_true = np.array(cl.structure_theta(true))
    m1 = true.masses_kg[0]
    P = np.array(cfg.P_diag)
    adapts = P > 0.0
    kappa = cfg.kappa_N_s_per_m
    a, w2 = 2 * cfg.zeta * cfg.omega_rad_per_s, cfg.omega_rad_per_s ** 2
    duration = 8.0
    rng = np.random.default_rng(2)
    # band-limited random ground acceleration: white noise held 5 ms, RMS 2 m/s^2
    xg_5ms = rng.normal(0.0, 2.0, int(duration / 5e-3) + 1)

    def run(h):
        n = int(round(duration / h))
        xg = xg_5ms[(np.arange(n) * h / 5e-3 + 1e-9).astype(int)]
        law = cl.MRControllerLaw(cfg, 3)
        frame = sfm.ShearFrame(true)
        J = _step_integral_matrix(true, cfg.zeta, cfg.omega_rad_per_s, h)
        f = 0.0
        V, xi, x1, R, phis = (np.empty(n + 1), np.empty(n + 1), np.empty(n + 1), np.empty(n),
                              np.empty((n + 1, 7)))
        assert law.state_names()[33] == "q_m_per_s"
        for k in range(n + 1):
            s = np.concatenate([frame.displacement_m, frame.velocity_m])
            q = law.get_state()[33]  # the reference filter state at t_k
            xi[k] = s[3] + q
            x1[k] = s[0]
            e = np.array(law.theta_S_hat) - theta_true
            assert np.all(e[~adapts] == 0.0)  # the entries with nominal 0 (K13, C13) stay exact
            V[k] = 0.5 * m1 * xi[k] ** 2 + 0.5 * np.sum(e[adapts] ** 2 / P[adapts])
            phis[k] = (*s, a * q - w2 * s[0])
            if k == n:
                break
            law.step(s[:3].tolist(), s[3:].tolist(), float(xg[k]), f, [0.0] * 3, h)
            assert law.xi_m_per_s == xi[k]
            f = law.command_force_N  # ideal actuator: the command, held over the step
            integ = J @ np.concatenate([s, [q, xg[k], f, s[0]]])  # int [s; q] dt
            int_phi = np.array([*integ[:6], a * integ[6] - w2 * s[0] * h])
            R[k] = -(theta_true @ int_phi - h * theta_true @ phis[k])
            frame.step(float(xg[k]), f, h)
        E = xi[:n] * R + 0.5 * m1 * np.diff(xi) ** 2 + 0.5 * h * h * xi[:n] ** 2 * (
            phis[:n] ** 2 @ P)
        return V, xi, x1, E, xg

    V, xi, x1, E, xg = run(H)
    n = len(E)
    dV = np.diff(V)
    # (1) the identity: both sides are sums of terms ~1e-3 of V; rounding 1e-12 of V
    np.testing.assert_allclose(dV, -H * kappa * xi[:n] ** 2 + E, rtol=0, atol=1e-12 * V.max())
    # (2) the excess is a discretisation effect: first order in h
    _, _, _, E2, _ = run(H / 2)
    ratio = np.sum(np.abs(E)) / np.sum(np.abs(E2))
    # (3) energy balance, exact consequence of (1) summed (V_n >= 0)
    assert kappa * H * np.sum(xi[:n] ** 2) <= V[0] + np.sum(E) + 1e-12 * V.max()
    # (4) floor 1 follows the reference model: x1 - x_ref = G(s)(s + 2 zeta w) xi, small once
    # the estimates have adapted. Compared over the second half; 10 % of the reference RMS.
    x_ref = _reference_model_response(xg, cfg.zeta, cfg.omega_rad_per_s, H)
    half = slice(n // 2, n)
    err = np.sqrt(np.mean((x1[:n][half] - x_ref[half]) ** 2))
    ref = np.sqrt(np.mean(x_ref[half] ** 2))
    print(f"\nreference tracking: rms(x1 - x_ref)/rms(x_ref) = {err / ref:.3g}; "
          f"rms xi first/second half = {np.sqrt(np.mean(xi[:n // 2] ** 2)):.3g} / "
          f"{np.sqrt(np.mean(xi[half] ** 2)):.3g} m/s; sum|E_k|/V_0 = "
          f"{np.sum(np.abs(E)) / V[0]:.3g} (h), ratio h/(h/2) = {ratio:.3g}; "
          f"max increase of V = {max(dV.max(), 0.0) / V[0]:.3g} V_0")
    assert np.sum(np.abs(E)) < 0.1 * V[0]  # the excess is a small fraction of V_0 ...
    assert 1.6 < ratio < 2.4  # ... and first order in h
    assert err <= 0.1 * ref


# ------------------------------------------------------------------------------ identification


def _balanced_regressor_history(p, xd, volt):
    """psi_N = S phi_N (balanced coordinates, with the a0 sensitivity column) along the TRUE
    state of a LuGre plant p: the regression vector of the matched problem."""
    S = np.array(cl.balanced_coordinate_scale(p, VMAX))
    s1, a0 = p.sigma_1_N_s_per_m, p.a0_per_m
    th = p.theta()
    z = w = 0.0
    out = np.empty((len(xd), 5))
    v_prev = 0.0
    for k, x in enumerate(xd):
        ax = abs(x)
        g = th[0] + th[1] * v_prev - th[2] * ax
        phi = np.array([z, z * v_prev, -ax * z + g * w / s1, x, x * v_prev]) * S
        out[k] = phi / math.sqrt(1.0 + phi @ phi)
        w = cl.observer_sensitivity_step(w, z, x, a0, 0.0, H)
        z = dm.lugre_z_step(z, x, a0, H)
        v_prev = volt[k]
    return out


def test_identification_input_is_persistently_exciting():
    # PE: the smallest eigenvalue of the information matrix sum psi_N psi_N^T h over every
    # 5 s window is bounded away from 0. 1e-4 s per 5 s window corresponds to a convergence
    # rate Gamma * lambda_min / 5 s >= 0.02 1/s at Gamma = 1000 1/s in the weakest direction.
    xd, volt = _pe_damper_input(NOMINAL.a0_per_m, 40.0, seed=1)
    psi = _balanced_regressor_history(NOMINAL, xd, volt)
    win = int(5.0 / H)
    lams = []
    for s0 in range(0, len(xd) - win + 1, win // 2):
        m = psi[s0:s0 + win].T @ psi[s0:s0 + win] * H
        lams.append(np.linalg.eigvalsh(m)[0])
    print(f"\nPE: min over 5 s windows of lambda_min(sum psi_N psi_N^T h) = {min(lams):.3g} s "
          f"(max {max(lams):.3g} s)")
    assert min(lams) > 1e-4


@pytest.mark.parametrize("seed, quoted_s", [(1, 17.9), (3, 34.2), (4, 13.0)])
def test_identification_converges_on_matched_lugre_plant(seed, quoted_s):
    """All five physical estimates reach the true parameters within 2 % from +-30 % and stay
    there, on the PE input, with the default gains and the default nominal damper as truth.

    The time to enter (and stay in) the 2 % band is printed: compare with the paper's
    "within two seconds" (fmus/controller/README.md sections 9 and 10: this damper's z transitions are
    faster than the 1 ms sample, so a0 is only seen in the slow segments).
    """
    true = NOMINAL
    phys = _physical(true)
    init = phys * np.array([1.3, 0.7, 1.3, 0.7, 1.3])
    cfg = _cfg(strategy=cl.STRATEGY_PASSIVE, damper_initial_estimates=tuple(init),
               damper_coordinate_nominal=tuple(phys))
    xd, volt = _pe_damper_input(true.a0_per_m, 45.0, seed=seed)
    _, est, fhat, f = _run_identification(cfg, dm.LuGreDamper(true, VMAX), xd, volt)
    rel = np.abs(est / phys - 1.0)
    inside = np.all(rel < 0.02, axis=1)
    last_out = np.nonzero(~inside)[0]
    t_conv = 0.0 if len(last_out) == 0 else (last_out[-1] + 1) * H
    print(f"\nmatched LuGre: all five estimates within 2 % from t = {t_conv:.2f} s "
          f"(paper: within 2 s); final relative errors {np.round(rel[-1], 5)}")
    assert np.all(rel[-int(5.0 / H):] < 0.02)  # the last 5 s inside the band
    # the figures the READMEs quote per seed (17.9, 34.2, 13.0 s; seed 2 does not converge within
    # the 45 s input): 0.5 s, room for a libm that rounds differently, not for a weaker gain
    # (10x smaller Gamma: 29.4 s instead of 17.9 s for seed 1)
    assert abs(t_conv - quoted_s) <= 0.5


def test_gain_limit_of_the_discrete_gradient_law():
    """h psi_N^T Gamma psi_N < 2 is the stability limit of the explicit-Euler gradient law.

    On a matched linear regression (the true z, so e_k+1 = (I - h Gamma psi_N psi_N^T) e_k
    exactly) the raw law - re-implemented here - with Gamma = gamma I and mu tiny (|psi_N| ~ 1)
    converges just below h gamma = 2 (V = e^T Gamma^-1 e never increases) and diverges just
    above (V never decreases and grows by orders of magnitude). validate_step_size accepts the
    first and rejects the second.
    """
    xd, volt = _pe_damper_input(NOMINAL.a0_per_m, 4.0, seed=4)
    S = np.array(cl.balanced_coordinate_scale(NOMINAL, VMAX))
    z = 0.0
    rows = []
    v_prev = 0.0
    for k, x in enumerate(xd):
        rows.append(np.array(dm.lugre_regressor(z, x, v_prev)) * S)
        z = dm.lugre_z_step(z, x, NOMINAL.a0_per_m, H)
        v_prev = volt[k]
    psi = np.array(rows)
    mu = 1e-6  # N^2: |psi_N|^2 = 1 - mu/|psi|^2 within 1e-6 of 1 whenever |psi| > 1 N
    e0 = np.array([0.3, -0.3, 0.3, -0.3, 0.3])  # relative errors in balanced coordinates
    results = {}
    for hg in (1.98, 2.02):
        gamma = hg / H
        e = e0.copy()
        V = [e @ e / gamma]
        g = []
        for ps in psi:
            n2 = mu + ps @ ps
            eps = ps @ e  # matched: eps = psi . (vartheta_hat - vartheta)
            e = e - H * gamma * ps * eps / n2
            V.append(e @ e / gamma)
            g.append(H * gamma * (ps @ ps) / n2)  # the per-step gain h psi_N^T Gamma psi_N
        results[hg] = (np.array(V), np.array(g))
    # derived: V_k+1 - V_k = -h eps_N^2 (2 - g_k) / ... has the sign of g_k - 2 (rounding 1e-12)
    for V, g in results.values():
        dV = np.diff(V)
        assert np.all(dV[g < 2.0] <= 1e-12 * V[:-1][g < 2.0])
        assert np.all(dV[g > 2.0] >= -1e-12 * V[:-1][g > 2.0])
    (v_lo, g_lo), (v_hi, g_hi) = results[1.98], results[2.02]
    assert np.all(g_lo < 2.0) and np.mean(g_hi > 2.0) > 0.9
    assert v_lo[-1] < 0.5 * v_lo[0]  # slow (the error along psi flips sign each step) but sure
    assert v_hi[-1] > 1e3 * v_hi[0]
    # the law's own step-size check, at the same products h * Gamma
    cfg = _cfg(Gamma_diag=(1000.0,) * 5)
    cl.validate_step_size(cfg, 1.98e-3)
    with pytest.raises(ValueError, match="gradient") as err:
        cl.validate_step_size(cfg, 2.02e-3)
    assert "2.02" in str(err.value) and "< 2" in str(err.value)


def test_law_gradient_step_equals_the_raw_law():
    # One identification step of the law against the formula of eq 5 in balanced coordinates,
    # re-implemented here: theta+ = theta - h S Gamma S phi eps / (mu + |S phi|^2). a0
    # sensitivity off (its w is 0 at the start anyway), no projection active. 1e-13 relative.
    init = _physical(NOMINAL) * np.array([1.1, 0.9, 1.05, 0.95, 1.1])
    cfg = _cfg(strategy=cl.STRATEGY_PASSIVE, damper_initial_estimates=tuple(init),
               damper_coordinate_nominal=tuple(_physical(NOMINAL)), a0_sensitivity=False,
               Gamma_diag=(100.0, 200.0, 300.0, 400.0, 500.0), mu=3.0)
    law = cl.MRControllerLaw(cfg, 3)
    law.set_state((1.2, 1.5e-5) + law.get_state()[2:])  # v_prev = 1.2 V, z_hat = 15 um
    th0 = np.array(law.theta_M_hat)
    xd = 0.12
    phi = np.array(dm.lugre_regressor(1.5e-5, xd, 1.2))
    f = th0 @ phi - 3.0  # a 3 N error: the step stays far inside the projection box
    eps = th0 @ phi - f
    S = np.array(cfg.theta_M_scale())
    G = np.array(cfg.Gamma_diag)
    expected = th0 - H * S * G * S * phi * eps / (cfg.mu + np.sum((S * phi) ** 2))
    assert law.step_identification(xd, f, 0.5, H) == pytest.approx(eps, rel=1e-13)
    np.testing.assert_allclose(law.theta_M_hat, expected, rtol=1e-13)


def test_spencer_plant_prediction_error():
    """Model mismatch: identification on the Spencer Bouc-Wen plant in the paper's test
    (1.5 cm sinusoid at 2.5 Hz; constant 0, 1.125, 2.25 V), from the default estimates.

    Parameters need not converge (the plant is not a LuGre model). The force prediction NRMSE
    after 2 s (one period, 2.0-2.4 s) is printed next to that of the fixed nominal model
    (Gamma = 0). Loose bound with its reason: the adaptive prediction may not be worse than
    the fixed fit (it starts from it and follows the gradient of the same error), with 10 %
    slack for the lag of a gradient law on a periodic signal, and below 0.5 (the nominal
    model's fit error over its own sinusoid set is LUGRE_FIT_SPENCER_NRMSE ~ 0.43).
    """
    t = np.arange(int(2.4 / H)) * H
    w = 2 * np.pi * 2.5
    xd = 0.015 * w * np.cos(w * t)
    window = slice(int(2.0 / H), len(t))
    lines = []
    for volt in (0.0, 1.125, 2.25):
        nrmse = {}
        for name, gam in (("adaptive", cl.ControllerConfig(**cl.HAND_TUNED_DEFAULTS).Gamma_diag), ("fixed", (0.0,) * 5)):
            cfg = _cfg(strategy=cl.STRATEGY_PASSIVE, Gamma_diag=gam)
            plant = dm.SpencerBoucWenDamper(dm.PRESETS["spencer1997"], VMAX)
            _, _, fhat, f = _run_identification(cfg, plant, xd, np.full(len(t), volt))
            r = fhat[window] - f[window]
            nrmse[name] = np.sqrt(np.mean(r ** 2)) / np.sqrt(np.mean(f[window] ** 2))
        lines.append(f"{volt:5.3f} V: NRMSE adaptive {nrmse['adaptive']:.3f}, "
                     f"fixed nominal {nrmse['fixed']:.3f}")
        assert nrmse["adaptive"] <= 1.1 * nrmse["fixed"]
        assert nrmse["adaptive"] < 0.5
    print("\nSpencer plant, force prediction after 2 s:\n  " + "\n  ".join(lines))


def test_eq6_keeps_gamma_symmetric_positive_definite_and_capped():
    # Eq 6 with forgetting: Gamma stays symmetric positive definite (Sherman-Morrison form of
    # the inverse update) and its trace never exceeds the cap; the a posteriori per-step gain
    # h psi_N^T Gamma_k+1 psi_N stays below 1/lambda2 (fmus/controller/README.md section 4.4).
    cfg = _cfg(strategy=cl.STRATEGY_PASSIVE, lambda1=2.0, lambda2=1.0, Gamma_trace_max=8000.0,
               Gamma_diag=(400.0,) * 5)
    xd, volt = _pe_damper_input(NOMINAL.a0_per_m, 3.0, seed=8)
    law, est, _, _ = _run_identification(cfg, dm.LuGreDamper(NOMINAL, VMAX), xd, volt)
    G = np.array(law.Gamma)
    assert np.allclose(G, G.T, rtol=0, atol=1e-12 * np.abs(G).max())
    assert np.linalg.eigvalsh(G)[0] > 0.0
    assert np.trace(G) <= 8000.0 * (1 + 1e-12)
    assert np.all(np.isfinite(est))


# ------------------------------------------------------------------------------ clipped-optimal


def _care_by_hamiltonian(A, B, Q, R, N):
    """Stabilising solution of A'P + PA - (PB + N) R^-1 (B'P + N') + Q = 0 from the stable
    invariant subspace of the Hamiltonian (Laub 1979), written independently of scipy's CARE."""
    Ri = np.linalg.inv(R)
    Ah = A - B @ Ri @ N.T
    Qh = Q - N @ Ri @ N.T
    Hm = np.block([[Ah, -B @ Ri @ B.T], [-Qh, -Ah.T]])
    vals, vecs = np.linalg.eig(Hm)
    stable = vecs[:, vals.real < 0]
    n = A.shape[0]
    assert stable.shape[1] == n
    X1, X2 = stable[:n], stable[n:]
    return np.real(X2 @ np.linalg.inv(X1))


def test_lqr_and_kalman_gains_against_hamiltonian_method():
    cfg = cl.ControllerConfig(**cl.HAND_TUNED_DEFAULTS, strategy=cl.STRATEGY_CLIPPED_OPTIMAL)
    d = cl.design_lqg(cfg.nominal_structure(), cfg.lqg_accel_weight_s4_per_m2,
                      cfg.lqg_force_weight_per_N2, cfg.lqg_ground_accel_intensity_m2_per_s3,
                      cfg.lqg_accel_noise_intensity_m2_per_s3, cfg.lqg_disp_noise_intensity_m2_s)
    P = _care_by_hamiltonian(d.A, d.Bu, d.Qxx, d.Ruu, d.Qxu)
    K = np.linalg.solve(d.Ruu, d.Bu.T @ P + d.Qxu.T)
    # two solvers of a well-conditioned 6x6 Riccati equation: 1e-7 relative
    np.testing.assert_allclose(d.K, K, rtol=1e-7, atol=1e-7 * np.abs(K).max())
    assert np.all(np.linalg.eigvals(d.A - d.Bu @ d.K).real < 0)
    Pf = _care_by_hamiltonian(d.A.T, d.Cy.T, d.Bw @ d.W @ d.Bw.T, d.V,
                              np.zeros((d.A.shape[0], d.Cy.shape[0])))
    Lk = Pf @ d.Cy.T @ np.linalg.inv(d.V)
    np.testing.assert_allclose(d.L_kf, Lk, rtol=1e-6, atol=1e-6 * np.abs(Lk).max())
    assert np.all(np.linalg.eigvals(d.A - d.L_kf @ d.Cy).real < 0)


@pytest.mark.parametrize("strategy", [cl.STRATEGY_CLIPPED_OPTIMAL, cl.STRATEGY_LYAPUNOV])
def test_design_cache_gives_the_uncached_design(monkeypatch, strategy):
    # The design cache of the law module: two laws of one configuration share one design and
    # one sampled gain, equal bit for bit to a design made directly (design_lqg, lyapunov_matrix,
    # discretize_kalman); another weight is another design; the cache stays within its bound.
    monkeypatch.setattr(cl, "_DESIGN_CACHE", {})
    cfg = cl.ControllerConfig(**cl.HAND_TUNED_DEFAULTS, strategy=strategy)
    a, b = cl.MRControllerLaw(cfg, 3), cl.MRControllerLaw(cfg, 3)
    assert a._lqg is b._lqg
    Ga = a.kalman_gain_matrix(H)
    assert b.kalman_gain_matrix(H) is Ga
    d = cl.design_lqg(cfg.nominal_structure(), cfg.lqg_accel_weight_s4_per_m2, cfg.lqg_force_weight_per_N2,
                      cfg.lqg_ground_accel_intensity_m2_per_s3, cfg.lqg_accel_noise_intensity_m2_per_s3,
                      cfg.lqg_disp_noise_intensity_m2_s, regulated_floor=cfg.lqg_regulated_floor,
                      stories=cfg.damper_stories)
    if strategy == cl.STRATEGY_LYAPUNOV:
        d = dataclasses.replace(d, K=d.Bu.T @ cl.lyapunov_matrix(cfg.nominal_structure(),
                                                                 cfg.lyapunov_displacement_weight))
    assert a._lqg.K.tobytes() == d.K.tobytes()
    assert Ga.tobytes() == cl.discretize_kalman(d, H, 0)["G"].tobytes()
    with pytest.raises(ValueError):
        Ga[0, 0] = 0.0  # shared: read-only
    other = cl.MRControllerLaw(dataclasses.replace(cfg, lqg_accel_noise_intensity_m2_per_s3=2.0 * cfg.lqg_accel_noise_intensity_m2_per_s3), 3)
    assert other._lqg is not a._lqg and not np.array_equal(other.kalman_gain_matrix(H), Ga)
    monkeypatch.setattr(cl, "DESIGN_CACHE_SIZE", 3)
    for k in range(4):
        cl.MRControllerLaw(dataclasses.replace(cfg, lqg_force_weight_per_N2=(3.0 + k) * cfg.lqg_force_weight_per_N2), 3)
    assert len(cl._DESIGN_CACHE) <= 3


def test_discrete_kalman_gain_tends_to_continuous():
    # The sampled filter's measurement gain over h tends to the continuous gain L_kf as h -> 0
    # with a first-order error: halving h (10 -> 5 us) roughly halves the difference (ratio in
    # [1.6, 2.4] for first order), and at 5 us it is below 5 % of |L_kf|.
    cfg = cl.ControllerConfig(**cl.HAND_TUNED_DEFAULTS, strategy=cl.STRATEGY_CLIPPED_OPTIMAL)
    d = cl.design_lqg(cfg.nominal_structure(), cfg.lqg_accel_weight_s4_per_m2,
                      cfg.lqg_force_weight_per_N2, cfg.lqg_ground_accel_intensity_m2_per_s3,
                      cfg.lqg_accel_noise_intensity_m2_per_s3, cfg.lqg_disp_noise_intensity_m2_s)
    errs = []
    for h in (1e-5, 5e-6):
        M = cl.discretize_kalman(d, h)["M"]
        errs.append(np.abs(M / h - d.L_kf).max())
    scale = np.abs(d.L_kf).max()
    print(f"\n|M/h - L_kf|/|L_kf| at 10, 5 us: {errs[0] / scale:.3g}, {errs[1] / scale:.3g}")
    assert 1.6 < errs[0] / errs[1] < 2.4
    assert errs[1] < 0.05 * scale


def test_discrete_kalman_matrices_against_expm():
    # Phi and Gu from the Van Loan exponential against scipy's expm of A and a quadrature of
    # e^(A t) Bu (Simpson, 200 panels: error ~1e-12 relative over 1 ms).
    cfg = cl.ControllerConfig(**cl.HAND_TUNED_DEFAULTS, strategy=cl.STRATEGY_CLIPPED_OPTIMAL)
    d = cl.design_lqg(cfg.nominal_structure(), 1e6, 1.0, 1.0, 0.04, 1e-8)
    r = cl.discretize_kalman(d, H)
    np.testing.assert_allclose(r["Phi"], linalg.expm(d.A * H), rtol=1e-12, atol=1e-14)
    ts = np.linspace(0.0, H, 401)
    vals = np.array([linalg.expm(d.A * t) @ d.Bu[:, 0] for t in ts])
    from scipy.integrate import simpson
    gu = simpson(vals, x=ts, axis=0)
    np.testing.assert_allclose(r["Gu"][:, 0], gu, rtol=1e-9, atol=1e-9 * np.abs(gu).max())


# ------------------------------------------------------------------------------ robustness, API


def _random_measurements(rng, n_stories, huge):
    scale = np.array([1e-3, 2e-3, 5e-2, 8e-2, 3.0, 800.0] + [5.0] * n_stories)
    m = rng.standard_normal(6 + n_stories) * scale
    if huge:
        pick = rng.random(6 + n_stories) < 0.3
        m[pick] = rng.choice([1e300, -1e300, 1e15, -1e15, 1e-300, 0.0], pick.sum())
    return m


@pytest.mark.parametrize("strategy", [cl.STRATEGY_PASSIVE, cl.STRATEGY_ADAPTIVE,
                                      cl.STRATEGY_CLIPPED_OPTIMAL])
def test_voltage_in_range_and_everything_finite_under_random_inputs(strategy):
    rng = np.random.default_rng(strategy)
    law = cl.MRControllerLaw(_cfg(strategy=strategy), 3)
    for k in range(3000):
        m = _random_measurements(rng, 3, huge=k % 3 == 0)
        v = _step(law, m, H)
        assert 0.0 <= v <= VMAX
        diag = (law.command_force_N, law.estimated_force_N, law.identification_error_N,
                law.z_hat_m, law.xi_m_per_s, law.voltage_V)
        assert all(math.isfinite(x) for x in diag)
        assert all(math.isfinite(x) for x in law.get_state())
    lo = np.array(law.config.theta_M_bounds()[0])
    hi = np.array(law.config.theta_M_bounds()[1])
    th = np.array(law.theta_M_hat)
    assert np.all((lo <= th) & (th <= hi))
    assert law.saturation_count > 0


@pytest.mark.parametrize("index,name", [(0, r"displacement_m\[0\]"), (1, r"displacement_m\[1\]"),
                                        (2, r"velocity_m_per_s\[0\]"), (3, r"velocity_m_per_s\[1\]"),
                                        (4, "ground_accel_m_per_s2"),
                                        (5, "damper_force_N")])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_measurement_rejected_by_name(index, name, bad):
    law = cl.MRControllerLaw(_cfg(), 3)
    m = [0.0] * 6
    m[index] = bad
    with pytest.raises(ValueError, match=name) as err:
        _step(law, list(m) + [0.0, 0.0, 0.0], H)
    assert "must be finite" in str(err.value)


def test_non_finite_acceleration_and_wrong_length_rejected():
    law = cl.MRControllerLaw(_cfg(strategy=cl.STRATEGY_CLIPPED_OPTIMAL), 3)
    with pytest.raises(ValueError, match=r"abs_accel_m_per_s2\[1\]"):
        law.step([0.0] * 3, [0.0] * 3, 0, 0, [0.0, math.nan, 0.0], H)
    with pytest.raises(ValueError, match="n_stories = 3 entries"):
        law.step([0.0] * 3, [0.0] * 3, 0, 0, [0.0, 0.0], H)
    with pytest.raises(ValueError, match="dt_s"):
        law.step([0.0] * 3, [0.0] * 3, 0, 0, [0.0] * 3, -1e-3)


@pytest.mark.parametrize("field,value,fragment", [
    ("strategy", 8, "must be one of"),
    ("v_max_V", 0.0, "must be finite and > 0"),
    ("passive_voltage_V", -1.0, "must be finite and >= 0"),
    ("zeta", math.nan, "must be finite"),
    ("lambda2", 2.0, "0 <= lambda2 < 2"),
    ("observer_gain_L", 1.0, "L <= 1/sigma_1"),
    ("mu", 0.0, "must be finite and > 0"),
    ("Gamma_diag", (1.0, 2.0), "must have 5 entries"),
    ("Gamma_diag", (1.0, -2.0, 1.0, 1.0, 1.0), "Gamma_diag[1]"),
    ("damper_initial_estimates", (1.0,) * 5, "must lie within the bounds"),
    ("structure_lower_bounds", cl.ControllerConfig(**cl.HAND_TUNED_DEFAULTS).structure_lower_bounds[:6] + (0.0,), "M1,1"),
    ("a0_sensitivity", 1, "True or False"),
    ("nominal_mass_matrix", ((98.3, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 98.3)), "positive definite"),
    ("nominal_stiffness_matrix", ((1.0, 2.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), "symmetric"),
    ("damper_story", 4, "from 1 to 3"),
    ("damper_stories", (2, 3), "must contain damper_story = 1"),
    ("damper_stories", (1, 1), "twice"),
    ("P_diag", (1.0,) * 5, "must have 7 entries"),
])
def test_config_validation_messages(field, value, fragment):
    with pytest.raises(ValueError) as err:
        _cfg(**{field: value})
    msg = str(err.value)
    assert f"ControllerConfig.{field}" in msg or "nominal structure" in msg
    assert fragment in msg
    if not isinstance(value, tuple):
        assert repr(value) in msg or repr(float(value)) in msg


def test_clipped_optimal_requires_matching_story_count():
    with pytest.raises(ValueError, match="n_stories"):
        cl.MRControllerLaw(_cfg(strategy=cl.STRATEGY_CLIPPED_OPTIMAL), 4)


@pytest.mark.parametrize("kw", [dict(strategy=cl.STRATEGY_PASSIVE),
                                dict(strategy=cl.STRATEGY_ADAPTIVE),
                                dict(strategy=cl.STRATEGY_ADAPTIVE, lambda1=1.0, lambda2=1.0,
                                     Gamma_diag=(300.0,) * 5, observer_gain_L=1e-5),
                                dict(strategy=cl.STRATEGY_CLIPPED_OPTIMAL)])
def test_state_round_trip_reproduces_bit_for_bit(kw):
    rng = np.random.default_rng(3)
    data = [_random_measurements(rng, 3, huge=False) for _ in range(700)]
    a = cl.MRControllerLaw(_cfg(**kw), 3)
    for m in data[:500]:
        _step(a, m, H)
    state = a.get_state()
    assert len(state) == len(a.state_names())
    b = cl.MRControllerLaw(_cfg(**kw), 3)
    b.set_state(state)
    assert b.get_state() == state
    for m in data[500:]:
        va = _step(a, m, H)
        vb = _step(b, m, H)
        assert va == vb
        assert a.get_state() == b.get_state()
    with pytest.raises(ValueError, match="len"):
        b.set_state(state[:-1])
    with pytest.raises(ValueError, match="must be finite"):
        b.set_state((math.nan,) + state[1:])


def test_passive_strategy_voltage_and_clip():
    law = cl.MRControllerLaw(_cfg(strategy=cl.STRATEGY_PASSIVE, passive_voltage_V=5.0), 3)
    assert law.step([0.0] * 3, [0.1, 0.0, 0.0], 0, 10.0, [0.0] * 3, H) == VMAX
    law = cl.MRControllerLaw(_cfg(strategy=cl.STRATEGY_PASSIVE, passive_voltage_V=1.0), 3)
    assert law.step([0.0] * 3, [0.1, 0.0, 0.0], 0, 10.0, [0.0] * 3, H) == 1.0


def test_balanced_scale_equalises_term_rms():
    # By construction every psi_i = S_i phi_i has the same RMS on the reference sinusoid;
    # recomputed here with numpy over the same motion (an independent loop): 1e-12 relative.
    S = np.array(cl.balanced_coordinate_scale(NOMINAL, VMAX))
    w = 2 * np.pi * cl.BALANCE_FREQUENCY_HZ
    n = int(round(1 / (cl.BALANCE_FREQUENCY_HZ * H)))
    z, rows = 0.0, []
    for k in range(2 * n):
        xd = cl.BALANCE_AMPLITUDE_M * w * math.cos(w * k * H)
        if k >= n:
            rows.append(dm.lugre_regressor(z, xd, VMAX / 2))
        z = dm.lugre_z_step(z, xd, NOMINAL.a0_per_m, H)
    rms = np.sqrt(np.mean((np.array(rows) * S) ** 2, axis=0))
    np.testing.assert_allclose(rms, rms.mean(), rtol=1e-12)


# ------------------------------------------------------------------------- robust modifications
# Dead zone, leakage and gain margin of the gradient law (fmus/controller/README.md section 4.6; Ioannou & Sun 1996,
# ch. 8). Each is off at its default.

_STATE_V, _STATE_Z, _STATE_W, _STATE_TH = 0, 1, 2, slice(3, 8)


def _with_state(law, v_prev=None, z=None, w=None, theta=None):
    """Overwrite entries of the law's state (layout: MRControllerLaw.state_names)."""
    s = list(law.get_state())
    if v_prev is not None:
        s[_STATE_V] = v_prev
    if z is not None:
        s[_STATE_Z] = z
    if w is not None:
        s[_STATE_W] = w
    if theta is not None:
        s[_STATE_TH] = list(theta)
    law.set_state(s)


def _predicted_force(law, xd):
    """f_hat = theta_hat . phi(z_hat, x', v_k-1) with the damper module's regressor (paper eq 3)."""
    s = law.get_state()
    phi = dm.lugre_regressor(s[_STATE_Z], xd, s[_STATE_V])
    return float(np.dot(law.theta_M_hat, phi))


def _sliding_velocity(n):
    """Damper velocity that never comes near 0 (|x'| >= 0.1 m/s, sign reversals at 2 Hz): the
    nominal model's force then has the sign of x' and a magnitude between ~290 N (sliding,
    sa/a0 + s2 x') and ~2.4 kN (just after a reversal), whatever z_hat."""
    s = np.sin(2 * np.pi * 2.0 * np.arange(n) * H)
    return np.sign(s + 1e-300) * (0.1 + 0.1 * np.abs(s))


def test_dead_zone_stops_adaptation_while_the_error_is_inside_the_bound():
    # |eps| <= d0 at every step: the estimates do not move at all (==), whatever the regressor;
    # the same forces without the dead zone do move them (the test has teeth).
    d0 = 40.0
    xd, volt = _pe_damper_input(NOMINAL.a0_per_m, 2.0, seed=2)
    rng = np.random.default_rng(5)
    law = cl.MRControllerLaw(_cfg(strategy=cl.STRATEGY_PASSIVE, dead_zone_N=d0), 3)
    th0 = law.theta_M_hat
    forces = []
    for k in range(len(xd)):
        # target error within 0.99 d0: the law's own rounding of f_hat (1e-12 N) cannot push it out
        f = _predicted_force(law, xd[k]) - rng.uniform(-0.99, 0.99) * d0
        forces.append(f)
        eps = law.step_identification(xd[k], f, volt[k], H)
        assert abs(eps) <= d0
        assert law.theta_M_hat == th0
    free = cl.MRControllerLaw(_cfg(strategy=cl.STRATEGY_PASSIVE), 3)
    for k in range(len(xd)):
        free.step_identification(xd[k], forces[k], volt[k], H)
    assert np.max(np.abs(np.array(free.theta_M_hat) / np.array(th0) - 1.0)) > 1e-3


def test_dead_zone_update_equals_the_shifted_error_without_dead_zone():
    """A constant error eps ~ 40 N > d0 = 25 N: the law with the dead zone takes exactly the
    steps of a law without it that sees the error eps - d0, bit for bit, over 1500 steps.

    Exactness (no tolerance): the forces are integers, so f and f + d0 are exact; with |f_hat|
    > 81 N (asserted; it stays above ~120 N here) the errors f_hat - f (~40 N) and
    f_hat - (f + d0) (~15 N) are exact differences of numbers within a factor 2 (Sterbenz), and
    so is eps - d0 inside the law (d0 <= eps <= 2 d0). The observer gain L is 0 (default), so
    the raw eps, which drives eq 4, does not enter z_hat.
    """
    d0 = 25.0
    n = 1500
    xd = _sliding_velocity(n)
    volt = np.repeat(np.random.default_rng(4).uniform(0.0, VMAX, n // 20 + 1), 20)[:n]
    a = cl.MRControllerLaw(_cfg(strategy=cl.STRATEGY_PASSIVE, dead_zone_N=d0), 3)
    b = cl.MRControllerLaw(_cfg(strategy=cl.STRATEGY_PASSIVE), 3)
    th0 = np.array(a.theta_M_hat)
    for k in range(n):
        fhat = _predicted_force(a, xd[k])
        assert abs(fhat) > 81.0
        f = float(round(fhat)) - 40.0
        ea = a.step_identification(xd[k], f, volt[k], H)
        eb = b.step_identification(xd[k], f + d0, volt[k], H)
        assert ea > d0 and eb == ea - d0
        assert a.get_state()[:8] == b.get_state()[:8]  # v_prev, z_hat, w, theta_M
    assert np.max(np.abs(np.array(a.theta_M_hat) / th0 - 1.0)) > 1e-2  # it did adapt


def test_leakage_decays_toward_the_initial_estimates_geometrically():
    """psi = 0 (x' = 0 and z_hat = 0, so every regressor entry and the a0 sensitivity vanish):
    only the leakage acts, theta_k - theta0 = (1 - h sigma)^k (theta_0 - theta0), here over
    2000 steps (h sigma = 2e-3, a decay to e^-4).

    Tolerance: each step rounds three operations on numbers of the size of theta (<= 1.5 ulp
    each), so after k steps the recurrence is within 4 (k + 1) eps max|theta| of the closed
    form (whose own power is accurate to a few eps).
    """
    sigma = 2.0
    cfg = _cfg(strategy=cl.STRATEGY_PASSIVE, leakage_per_s=sigma)
    law = cl.MRControllerLaw(cfg, 3)
    th0 = np.array(cfg.theta_M0())
    start = th0 * np.array([2.0, 0.5, 3.0, 1.5, 0.3])
    lo, hi = cfg.theta_M_bounds()
    assert np.all(start > lo) and np.all(start < hi)  # the projection stays inactive
    _with_state(law, z=0.0, w=0.0, theta=start)
    scale = np.max(np.abs(start))
    for k in range(1, 2001):
        law.step_identification(0.0, 0.0, 1.0, H)
        expected = th0 + (1.0 - H * sigma) ** k * (start - th0)
        np.testing.assert_allclose(law.theta_M_hat, expected, rtol=0,
                                   atol=4 * (k + 1) * EPS * scale)
    assert np.all(np.abs(np.array(law.theta_M_hat) - th0) < 0.02 * np.abs(start - th0))


def test_leakage_step_size_limit():
    # h sigma < 1: the limit 1/sigma, enforced by validate_step_size (and by step) with a message
    # naming the parameter; 1e-3 s * 1000 1/s = 1.0 exactly in floating point.
    cfg = _cfg(leakage_per_s=1000.0)
    assert cl.step_size_limits(cfg)["leakage"] == 1e-3
    assert cl.step_size_limits(cl.ControllerConfig(**cl.HAND_TUNED_DEFAULTS))["leakage"] == math.inf
    cl.validate_step_size(cfg, 0.999e-3)
    for h in (1e-3, 1.5e-3):
        with pytest.raises(ValueError) as err:
            cl.validate_step_size(cfg, h)
        msg = str(err.value)
        assert msg.startswith(f"dt_s = {h!r} s: too large for the leakage")
        assert "leakage_per_s" in msg and "identification.leakage" in msg and "must be < 1" in msg
        assert repr(h * 1000.0) in msg
    law = cl.MRControllerLaw(cfg, 3)
    with pytest.raises(ValueError, match="leakage"):
        law.step([0.0] * 3, [0.0] * 3, 0, 0, [0.0] * 3, 1e-3)
    assert law.get_state() == cl.MRControllerLaw(cfg, 3).get_state()  # rejected: nothing changed
    law.step([0.0] * 3, [0.0] * 3, 0, 0, [0.0] * 3, 0.5e-3)


@pytest.mark.parametrize("gain_margin", [0.1, 0.3, 0.5, 0.8])
def test_gain_margin_caps_the_normalised_step_gain(gain_margin):
    """On random regressors (sliding and pre-sliding states, random voltages, random Gamma up to
    h Gamma = 1.95) the step the law takes has the normalised gain g_eff = h psi^T Gamma_eff psi
    / N^2 = min(g, 2 gain_margin), g that of the plain law, recovered from the estimates: with
    Delta vartheta = Delta theta / S, g_eff = -psi . Delta vartheta / eps.

    Tolerance 1e-9 relative: Delta theta is a difference of estimates, each rounded to 1 ulp. The
    errors are 1e-4..5e-4 of |psi| (then even s0_hat, whose vartheta is only 3e-3 of the others,
    moves by < 10 %, so the projection stays inactive): the entries that carry psi . Delta
    vartheta change by >= ~1e-5 relative, which gives g_eff to ~1e-11.
    """
    rng = np.random.default_rng(int(gain_margin * 10))
    a0 = NOMINAL.a0_per_m
    capped = 0
    for _ in range(5):
        gam = tuple(rng.uniform(0.0, 1.95 / H, 5))
        cfg = _cfg(strategy=cl.STRATEGY_PASSIVE, Gamma_diag=gam, gain_margin=gain_margin)
        law = cl.MRControllerLaw(cfg, 3)
        S = np.array(cfg.theta_M_scale())
        th0 = np.array(cfg.theta_M0())
        lo, hi = cfg.theta_M_bounds()
        saved = law.get_state()
        for _ in range(40):
            law.set_state(saved)
            z = rng.uniform(-1.0, 1.0) / a0
            xd = rng.choice([-1.0, 1.0]) * rng.uniform(0.005, 0.3)
            v = rng.uniform(0.0, VMAX)
            _with_state(law, v_prev=v, z=z, w=0.0)  # w = 0: the theta3 entry is -|x'| z_hat
            psi = S * np.array(dm.lugre_regressor(z, xd, v))
            n2 = cfg.mu + psi @ psi
            e_target = rng.choice([-1.0, 1.0]) * rng.uniform(1e-4, 5e-4) * math.sqrt(n2)
            f = _predicted_force(law, xd) - e_target
            eps = law.step_identification(xd, f, 1.0, H)
            th = np.array(law.theta_M_hat)
            assert np.all(th > lo) and np.all(th < hi)
            g = H * np.sum(np.array(gam) * psi * psi) / n2
            g_eff = -(psi @ ((th - th0) / S)) / eps
            assert g_eff <= 2.0 * gain_margin * (1 + 1e-9)
            assert g_eff == pytest.approx(min(g, 2.0 * gain_margin), rel=1e-9)
            capped += g > 2.0 * gain_margin
    assert capped > 10  # the cap did act


def test_gain_margin_one_is_the_plain_law_bit_for_bit():
    # gain_margin = 1 (the default): the update is the plain eq 5, here with h Gamma = 1.98 where
    # the gain h psi^T Gamma psi / N^2 reaches ~2 (a cap at any g < 2 would act), written out in
    # the operation order of fmus/controller/README.md section 4.1: a = S phi, N2 = mu + a.a, k = h eps / N2,
    # theta_i - k S_i Gamma_i a_i. Compared with == on random states.
    rng = np.random.default_rng(12)
    gam = 1.98 / H
    cfg = _cfg(strategy=cl.STRATEGY_PASSIVE, Gamma_diag=(gam,) * 5, gain_margin=1.0,
               a0_sensitivity=False)
    law = cl.MRControllerLaw(cfg, 3)
    S = cfg.theta_M_scale()
    th0 = cfg.theta_M0()
    lo, hi = cfg.theta_M_bounds()
    saved = law.get_state()
    top = 0.0
    for _ in range(300):
        law.set_state(saved)
        z = rng.uniform(-1.0, 1.0) / NOMINAL.a0_per_m
        xd = rng.choice([-1.0, 1.0]) * rng.uniform(0.005, 0.3)
        v = rng.uniform(0.0, VMAX)
        _with_state(law, v_prev=v, z=z)
        f = _predicted_force(law, xd) - rng.uniform(-20.0, 20.0)
        eps = law.step_identification(xd, f, 1.0, H)
        phi = (z, z * v, -abs(xd) * z, xd, xd * v)
        a = [S[i] * phi[i] for i in range(5)]
        n2 = cfg.mu + (a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3] + a[4] * a[4])
        k = H * eps / n2
        expected = tuple(min(max(th0[i] - k * (S[i] * (gam * a[i])), lo[i]), hi[i])
                         for i in range(5))
        assert law.theta_M_hat == expected
        top = max(top, H * gam * sum(x * x for x in a) / n2)
    assert top > 1.9


def test_robust_step_equals_the_formula():
    # One step with all three terms active against the formula written with numpy:
    # theta+ = theta - c h S Gamma S phi eps_d / N^2 - h sigma (theta - theta0),
    # c = min(1, 2 gain_margin / g), eps_d = eps - d0 (eps > d0; eps_d = 3 N, small enough that
    # the projection stays inactive). 1e-13 relative (numpy's operation order differs from the
    # law's by a few roundings).
    init = _physical(NOMINAL)
    cfg = _cfg(strategy=cl.STRATEGY_PASSIVE, damper_initial_estimates=tuple(init),
               a0_sensitivity=False, Gamma_diag=(1500.0, 1600.0, 1700.0, 1800.0, 1900.0), mu=3.0,
               dead_zone_N=22.0, leakage_per_s=50.0, gain_margin=0.2)
    law = cl.MRControllerLaw(cfg, 3)
    th0 = np.array(cfg.theta_M0())
    th = th0 * np.array([1.1, 0.9, 1.05, 0.95, 1.1])
    _with_state(law, v_prev=1.2, z=1.5e-5, theta=th)
    xd = 0.12
    phi = np.array(dm.lugre_regressor(1.5e-5, xd, 1.2))
    f = th @ phi - 25.0  # eps = 25 N > d0 = 22 N
    eps = law.step_identification(xd, f, 0.5, H)
    assert eps == pytest.approx(25.0, rel=1e-12)
    S = np.array(cfg.theta_M_scale())
    G = np.array(cfg.Gamma_diag)
    psi = S * phi
    n2 = cfg.mu + psi @ psi
    g = H * np.sum(G * psi * psi) / n2
    assert g > 0.4  # the cap acts
    c = min(1.0, 0.4 / g)
    expected = th - c * H * S * G * psi * (eps - 22.0) / n2 - H * 50.0 * (th - th0)
    np.testing.assert_allclose(law.theta_M_hat, expected, rtol=1e-13)


@pytest.mark.parametrize("kw", [dict(strategy=cl.STRATEGY_ADAPTIVE),
                                dict(strategy=cl.STRATEGY_ADAPTIVE, lambda1=0.5, lambda2=1.2,
                                     observer_gain_L=5e-5),
                                dict(strategy=cl.STRATEGY_CLIPPED_OPTIMAL)])
def test_robust_terms_off_by_default_and_inert_when_negligible(kw):
    """The defaults are off: a law with the three parameters given explicitly at their defaults
    and a law with each switched on at a value too small to change any rounded result run bit
    for bit like the default law (the existing tests pin the default law's behaviour).

    Negligible, and why: d0 = 1e-300 N is below half an ulp of every non-zero |eps| of the run
    (asserted: |eps| > 1e-280 N), so eps - d0 rounds to eps; h sigma |theta - theta0| <= 1e-303
    x 1e9 is far below half an ulp of theta (>= the lower bounds, all > 1e2); with h Gamma = 1
    the gain is |psi_N|^2 < 1 (and < 1/lambda2 with eq 6), below the cap 2 (1 - 2^-53).
    """
    rng = np.random.default_rng(9)
    data = [_random_measurements(rng, 3, huge=False) for _ in range(1500)]
    base = _cfg(**kw)
    explicit = _cfg(**kw, dead_zone_N=0.0, leakage_per_s=0.0, gain_margin=1.0)
    assert base.dead_zone_N == 0.0 and base.leakage_per_s == 0.0 and base.gain_margin == 1.0
    tiny = _cfg(**kw, dead_zone_N=1e-300, leakage_per_s=1e-300, gain_margin=1.0 - 2.0 ** -53)
    laws = [cl.MRControllerLaw(c, 3) for c in (base, explicit, tiny)]
    assert laws[2]._d0 > 0.0 and laws[2]._sigma > 0.0 and laws[2]._gm < 1.0  # every branch taken
    for m in data:
        out = [_step(law, m, H) for law in laws]
        assert out[0] == out[1] == out[2]
        e = laws[0].identification_error_N
        assert e == 0.0 or abs(e) > 1e-280
        st = laws[0].get_state()
        assert laws[1].get_state() == st and laws[2].get_state() == st


@pytest.mark.parametrize("field,value,fragment", [
    ("dead_zone_N", -1.0, "must be finite and >= 0"),
    ("dead_zone_N", math.inf, "must be finite"),
    ("leakage_per_s", -0.5, "must be finite and >= 0"),
    ("leakage_per_s", math.nan, "must be finite"),
    ("gain_margin", 0.0, "0 < gain_margin <= 1"),
    ("gain_margin", 1.5, "0 < gain_margin <= 1"),
    ("gain_margin", "x", "must be a real number"),
])
def test_robust_parameter_validation_messages(field, value, fragment):
    with pytest.raises(ValueError) as err:
        _cfg(**{field: value})
    msg = str(err.value)
    assert msg.startswith(f"ControllerConfig.{field} = {value!r}")
    assert fragment in msg


# ------------------------------------------------------------------ general building (issue 23)


def _braced_five_story(scale=1.0):
    """A five-story building whose K is not of shear-frame form: story stiffnesses 6e5 .. 4e5 N/m
    plus braces between floors 1 and 3 (2e5 N/m) and between floors 2 and 4 (1.5e5 N/m), so that
    K13 and K24 are non-zero; masses 100 .. 80 kg (diagonal M); C = 0.4 M + 2e-4 K (Rayleigh)."""
    k = scale * np.array([6e5, 5.5e5, 5e5, 4.5e5, 4e5])
    K = np.zeros((5, 5))
    for i, ki in enumerate(k):  # story i+1 between floors i and i+1
        K[i, i] += ki
        if i > 0:
            K[i - 1, i - 1] += ki
            K[i - 1, i] -= ki
            K[i, i - 1] -= ki
    for a, b, kb in ((0, 2, 2e5), (1, 3, 1.5e5)):
        K[a, a] += scale * kb
        K[b, b] += scale * kb
        K[a, b] -= scale * kb
        K[b, a] -= scale * kb
    M = np.diag([100.0, 95.0, 90.0, 85.0, 80.0])
    C = 0.4 * M + 2e-4 * K
    return M, C, K


def _general_step_matrix(M, C, K, stories, j, zeta, w, h):
    """Written in the test, independently of the code: for the building M x'' + C x' + K x =
    Gamma f - M 1 xg'' (Gamma[:, s] = -e_s + e_s-1) with the state s = [x; x'], the law's filter
    q' = -2 zeta w q + w^2 x_j,k + xg'' and every input held over the step (xg, the forces of
    ``stories``, x_j,k), one matrix exponential (Van Loan 1978) gives both the exact ZOH update
    [s; q]_k+1 = T [s; q; u]_k and the integral int_0^h [s; q] dt = J [s; q; u]_k."""
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    Gam = np.zeros((n, len(stories)))
    for col, s in enumerate(stories):
        Gam[s - 1, col] = -1.0
        if s > 1:
            Gam[s - 2, col] = 1.0
    nu = 2 + len(stories)  # xg, the forces, x_j,k
    nz = 2 * n + 1
    F = np.zeros((nz, nz))
    F[:2 * n, :2 * n] = A
    F[2 * n, 2 * n] = -2 * zeta * w
    Gm = np.zeros((nz, nu))
    Gm[n:2 * n, 0] = -1.0
    Gm[n:2 * n, 1:1 + len(stories)] = np.linalg.solve(M, Gam)
    Gm[2 * n, 0] = 1.0
    Gm[2 * n, nu - 1] = w * w
    big = np.zeros((2 * nz + nu, 2 * nz + nu))
    big[:nz, :nz] = F
    big[:nz, nz:nz + nu] = Gm
    big[nz + nu:, :nz] = np.eye(nz)
    E = linalg.expm(big * h)
    return E[:nz, :nz + nu], E[nz + nu:, :nz + nu]


def test_reference_controller_story_2_of_a_braced_building_with_a_neighbour_force():
    """The adaptive reference controller of story j = 2 (README section 6, "Story j of a general
    building") with an ideal actuator (f_2 = fc, held) on a non-shear five-story building (K13,
    K24 != 0), a second force f_3 in story 3 (a known 300 N, 3 Hz signal, given to the law as
    other_damper_force[2]), estimates starting from a nominal model 25 % off, the plant advanced
    by an exact ZOH written in this test. With V = m22 xi^2/2 + e^T P^-1 e/2 (e over the entries
    that adapt; the others, nominal 0, must stay exactly 0 = their true value) the sampled loop
    satisfies exactly V_k+1 - V_k = -h kappa xi_k^2 + E_k with the discretisation excess E_k of
    test_reference_controller_with_ideal_actuator; checked to rounding (1e-12 of max V), then
    E_k is small against V_0 (sum |E_k| < 10 % of V_0) and first order in h (ratio 1.6..2.4 on
    halving h): the continuous V' = -kappa xi^2 <= 0, i.e. V is non-increasing up to E_k.
    Gains: kappa = 3e4 N s/m (h kappa = 0.32 m22), P = 1e-3 theta_S0^2: the excess
    h^2 xi^2 phi^T P phi / 2 grows with the eleven regressor entries of this building, and at the
    0.1 theta_S0^2 of the three-story test it dominated (the sampled adaptation loop gain
    h phi^T P phi / m22 far above 1)."""
    M, C, K = _braced_five_story()
    Mn, Cn, Kn = _braced_five_story(scale=0.75)  # the nominal model: stiffnesses 25 % low
    j, stories = 2, (2, 3)
    theta_true = np.concatenate([K[j - 1], C[j - 1], [M[j - 1, j - 1]]])
    base = cl.ControllerConfig(nominal_mass_matrix=Mn, nominal_damping_matrix=Cn, nominal_stiffness_matrix=Kn,
                               damper_story=j, damper_stories=stories)
    th0 = np.array(base.structure_initial_estimates)
    assert np.array_equal(th0 == 0.0, theta_true == 0.0)  # K25 = C25 = 0 in both
    # projection kept inactive (bounds a decade around the nominal; the mass's the default band,
    # which sets the step limit h kappa < 2 m22_min): the identity below is the unprojected law's
    lo, hi = cl.projection_band(th0, 10.0)
    lo = lo[:-1] + (base.structure_lower_bounds[-1],)
    hi = hi[:-1] + (base.structure_upper_bounds[-1],)
    cfg = dataclasses.replace(base, kappa_N_s_per_m=3e4, P_diag=tuple(1e-3 * th0 ** 2),
                              structure_lower_bounds=lo, structure_upper_bounds=hi)
    P = np.array(cfg.P_diag)
    adapts = P > 0.0
    assert adapts.sum() == 9  # 11 entries, K25 and C25 nominal 0
    m22, kappa = M[j - 1, j - 1], cfg.kappa_N_s_per_m
    a, w2 = 2 * cfg.zeta * cfg.omega_rad_per_s, cfg.omega_rad_per_s ** 2
    duration = 6.0
    rng = np.random.default_rng(7)
    xg_5ms = rng.normal(0.0, 2.0, int(duration / 5e-3) + 1)

    def run(h):
        n = int(round(duration / h))
        t = np.arange(n) * h
        xg = xg_5ms[(t / 5e-3 + 1e-9).astype(int)]
        f3 = 300.0 * np.sin(2 * np.pi * 3.0 * t)
        law = cl.MRControllerLaw(cfg, 5)
        T, J = _general_step_matrix(M, C, K, stories, j, cfg.zeta, cfg.omega_rad_per_s, h)
        s = np.zeros(10)
        V, xi, R, phis = np.empty(n + 1), np.empty(n + 1), np.empty(n), np.empty((n + 1, 11))
        for k in range(n + 1):
            q = law.get_state()[33]
            xi[k] = s[5 + j - 1] + q
            e = np.array(law.theta_S_hat) - theta_true
            assert np.all(e[~adapts] == 0.0)
            V[k] = 0.5 * m22 * xi[k] ** 2 + 0.5 * np.sum(e[adapts] ** 2 / P[adapts])
            phis[k] = (*s, a * q - w2 * s[j - 1])
            if k == n:
                break
            law.step(s[:5].tolist(), s[5:].tolist(), float(xg[k]), 0.0, [0.0] * 5, h,
                     other_damper_force_N=[0.0, 0.0, float(f3[k]), 0.0, 0.0])
            assert law.xi_m_per_s == xi[k]
            fc = law.command_force_N  # ideal actuator: the command, held over the step
            z = np.concatenate([s, [q, xg[k], fc, f3[k], s[j - 1]]])
            integ = J @ z
            int_phi = np.array([*integ[:10], a * integ[10] - w2 * s[j - 1] * h])
            R[k] = -(theta_true @ int_phi - h * theta_true @ phis[k])
            s = (T @ z)[:10]
        E = xi[:n] * R + 0.5 * m22 * np.diff(xi) ** 2 + 0.5 * h * h * xi[:n] ** 2 * (phis[:n] ** 2 @ P)
        return V, xi, E

    V, xi, E = run(H)
    n = len(E)
    dV = np.diff(V)
    np.testing.assert_allclose(dV, -H * kappa * xi[:n] ** 2 + E, rtol=0, atol=1e-12 * V.max())
    _, _, E2 = run(H / 2)
    ratio = np.sum(np.abs(E)) / np.sum(np.abs(E2))
    print(f"\nstory 2 of the braced building: sum|E_k|/V_0 = {np.sum(np.abs(E)) / V[0]:.3g}, ratio h/(h/2) = "
          f"{ratio:.3g}, V_n/V_0 = {V[-1] / V[0]:.3g}, max increase of V = {max(dV.max(), 0.0) / V[0]:.3g} V_0")
    assert np.sum(np.abs(E)) < 0.1 * V[0]
    assert 1.6 < ratio < 2.4
    assert V[-1] < V[0]


def test_lqg_over_two_damper_stories_against_an_independent_design():
    """Clipped-optimal over the dampers in stories 1 and 3 of the braced five-story building:
    the state space, the weights, the measurement (every floor's absolute acceleration, the
    drifts of stories 1 and 3) and the noise are written here from the matrices, and the LQR and
    Kalman gains solved by the Hamiltonian's stable subspace (independent of scipy's CARE); the
    design's K (2 x 10) and L_kf agree to 1e-7 relative (two solvers of a well-conditioned
    Riccati equation). Then the two controller instances (stories 1 and 3), fed the same
    measurements, keep the same Kalman estimate bit for bit and command -K[row] s_hat."""
    Mm, Cm, Km = _braced_five_story()
    n, stories = 5, (1, 3)
    q, r, W, Va, Vd = 1e6, 1.0, 1.0, 0.04, 1e-8
    d = cl.design_lqg((Mm, Cm, Km), q, r, W, Va, Vd, stories=stories)
    Minv = np.linalg.inv(Mm)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Km, -Minv @ Cm]])
    Gam = np.zeros((n, 2))
    Gam[0, 0] = -1.0
    Gam[2, 1], Gam[1, 1] = -1.0, 1.0
    Bu = np.vstack([np.zeros((n, 2)), Minv @ Gam])
    Bw = np.vstack([np.zeros((n, 1)), -np.ones((n, 1))])
    Ca, Da = A[n:], Bu[n:]
    Q, S, R = q * Ca.T @ Ca, q * Ca.T @ Da, r * np.eye(2) + q * Da.T @ Da
    P = _care_by_hamiltonian(A, Bu, Q, R, S)
    K = np.linalg.solve(R, Bu.T @ P + S.T)
    np.testing.assert_allclose(d.K, K, rtol=1e-7, atol=1e-7 * np.abs(K).max())
    Cy = np.vstack([Ca, np.eye(1, 2 * n, 0), np.eye(1, 2 * n, 2) - np.eye(1, 2 * n, 1)])
    V = np.diag([Va] * n + [Vd] * 2)
    np.testing.assert_array_equal(d.Cy, Cy)
    Pf = _care_by_hamiltonian(A.T, Cy.T, Bw @ Bw.T * W, V, np.zeros((2 * n, n + 2)))
    Lk = Pf @ Cy.T @ np.linalg.inv(V)
    np.testing.assert_allclose(d.L_kf, Lk, rtol=1e-6, atol=1e-6 * np.abs(Lk).max())
    # the two instances
    laws = [cl.MRControllerLaw(cl.ControllerConfig(
        strategy=cl.STRATEGY_CLIPPED_OPTIMAL, nominal_mass_matrix=Mm, nominal_damping_matrix=Cm,
        nominal_stiffness_matrix=Km, damper_story=s, damper_stories=stories, lqg_accel_weight_s4_per_m2=q,
        lqg_ground_accel_intensity_m2_per_s3=W, lqg_accel_noise_intensity_m2_per_s3=Va,
        lqg_disp_noise_intensity_m2_s=Vd), n) for s in stories]
    rng = np.random.default_rng(3)
    disc = cl.discretize_kalman(d, H)
    for k in range(50):
        x, v, acc = rng.normal(0, 1e-3, n), rng.normal(0, 1e-2, n), rng.normal(0, 1.0, n)
        f1, f3 = rng.normal(0, 100.0, 2)
        prior = np.array(laws[0].state_estimate)
        for law, own, other in ((laws[0], f1, [0.0, 0.0, f3, 0.0, 0.0]), (laws[1], f3, [f1, 0.0, 0.0, 0.0, 0.0])):
            law.step(x.tolist(), v.tolist(), 0.0, own, acc.tolist(), H, other_damper_force_N=other)
        assert laws[0].state_estimate == laws[1].state_estimate
        y = np.concatenate([acc, [x[0], x[2] - x[1]]])
        post = prior + disc["M"] @ (y - d.Cy @ prior - d.Dy @ np.array([f1, f3]))
        fc = -d.K @ post
        for law, c in zip(laws, fc):
            assert law.command_force_N == pytest.approx(c, rel=1e-9, abs=1e-9 * np.abs(fc).max())
