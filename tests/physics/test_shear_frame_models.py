"""Tests of the N-story shear-frame physics (fmus/structure/shear_frame_models.py).

Each test compares against something independent of the code under test: a closed form, the
published Dyke et al. (1996) matrices and frequencies, the exact recurrence, an
eigen-decomposition formula and scipy's cont2discrete for the ZOH, solve_ivp of the continuous
system, energy conservation/dissipation, the static solution K^-1 (gamma f - M 1 xg'').
"""

import math
import struct

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from fmus.structure import shear_frame_models as sfm

EPS = np.finfo(float).eps
DT_S = 1e-3  # the project's default communication step


def _energy_J(frame, m, k):
    x = np.asarray(frame.displacement_m)
    v = np.asarray(frame.velocity_m)
    return 0.5 * v @ m @ v + 0.5 * x @ k @ x


def _undamped(p):
    return sfm.ShearFrameParams(p.masses_kg, p.stiffnesses_N_per_m, (0.0,) * p.n_stories)


# --------------------------------------------------------------------------- parameters


def test_dyke_matrices_match_published_except_k22():
    # DESIGN.md section 3: the story values reproduce every published entry but K22.
    m, c, k = sfm.mck_matrices(sfm.dyke1996_params())
    m_pub, c_pub, k_pub = sfm.dyke1996_published_matrices()
    # sums of two decimal story values: exact up to one rounding of the addition
    np.testing.assert_allclose(m, m_pub, rtol=2 * EPS, atol=0)
    np.testing.assert_allclose(c, c_pub, rtol=2 * EPS, atol=0)
    mask = np.ones((3, 3), dtype=bool)
    mask[1, 1] = False
    np.testing.assert_allclose(k[mask], k_pub[mask], rtol=2 * EPS, atol=0)
    # K22 = k2 + k3 = 13.68e5 against the published 13.7e5: 0.146 % low (stated in docs/fmus.md and fmus/structure/README.md)
    assert k[1, 1] == pytest.approx(13.68e5, rel=2 * EPS)
    assert (k_pub[1, 1] - k[1, 1]) / k_pub[1, 1] == pytest.approx(0.02 / 13.7, rel=1e-12)


def test_mck_shear_form_nonuniform():
    # hand-written shear-frame matrices of a 3-story frame with distinct values
    p = sfm.ShearFrameParams((1.0, 2.0, 3.0), (10.0, 20.0, 30.0), (0.1, 0.2, 0.3))
    m, c, k = sfm.mck_matrices(p)
    np.testing.assert_array_equal(m, np.diag([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(k, [[30.0, -20.0, 0.0], [-20.0, 50.0, -30.0], [0.0, -30.0, 30.0]])
    # 0.1 + 0.2 is not exactly 0.3 in binary: one rounding of the addition
    np.testing.assert_allclose(
        c, [[0.3, -0.2, 0.0], [-0.2, 0.5, -0.3], [0.0, -0.3, 0.3]], rtol=2 * EPS, atol=0
    )


def test_single_story_matrices():
    m, c, k = sfm.mck_matrices(sfm.uniform_params(1, 2.0, 8.0, 0.5))
    np.testing.assert_array_equal(m, [[2.0]])
    np.testing.assert_array_equal(c, [[0.5]])
    np.testing.assert_array_equal(k, [[8.0]])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(masses_kg=(1.0, -1.0), stiffnesses_N_per_m=(1.0, 1.0), damping_N_s_per_m=(0.0, 0.0)),
         r"^mass\[2\] = -1\.0 kg: must be finite and > 0$"),
        (dict(masses_kg=(1.0, 0.0), stiffnesses_N_per_m=(1.0, 1.0), damping_N_s_per_m=(0.0, 0.0)),
         r"^mass\[2\] = 0\.0 kg: must be finite and > 0$"),
        (dict(masses_kg=(math.inf,), stiffnesses_N_per_m=(1.0,), damping_N_s_per_m=(0.0,)),
         r"^mass\[1\] = inf kg: must be finite and > 0$"),
        (dict(masses_kg=(1.0,), stiffnesses_N_per_m=(0.0,), damping_N_s_per_m=(0.0,)),
         r"^stiffness\[1\] = 0\.0 N/m: must be finite and > 0$"),
        (dict(masses_kg=(1.0, 1.0), stiffnesses_N_per_m=(1.0, math.nan), damping_N_s_per_m=(0.0, 0.0)),
         r"^stiffness\[2\] = nan N/m: must be finite and > 0$"),
        (dict(masses_kg=(1.0,) * 3, stiffnesses_N_per_m=(1.0,) * 3, damping_N_s_per_m=(0.0, 0.0, -2.5)),
         r"^damping\[3\] = -2\.5 N s/m: must be finite and >= 0$"),
        (dict(masses_kg=(1.0,), stiffnesses_N_per_m=(1.0,), damping_N_s_per_m=(math.inf,)),
         r"^damping\[1\] = inf N s/m: must be finite and >= 0$"),
        (dict(masses_kg=(1.0, 1.0), stiffnesses_N_per_m=(1.0,), damping_N_s_per_m=(0.0, 0.0)),
         r"^len\(masses_kg\), len\(stiffnesses_N_per_m\), len\(damping_N_s_per_m\) = 2, 1, 2: must be equal and >= 1$"),
        (dict(masses_kg=(), stiffnesses_N_per_m=(), damping_N_s_per_m=()),
         r"^len\(masses_kg\), .* = 0, 0, 0: must be equal and >= 1$"),
        (dict(masses_kg=(1.0, "heavy"), stiffnesses_N_per_m=(1.0, 1.0), damping_N_s_per_m=(0.0, 0.0)),
         r"^mass\[2\] = 'heavy': must be a real number$"),
    ],
)
def test_parameter_validation_messages(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sfm.ShearFrameParams(**kwargs)


def test_params_normalised_to_float_tuples_and_frozen():
    p = sfm.ShearFrameParams([1, 2], [3, 4], [0, 1])
    assert p.masses_kg == (1.0, 2.0) and all(type(v) is float for v in p.masses_kg)
    assert p.n_stories == 2
    with pytest.raises(AttributeError):
        p.masses_kg = (5.0, 5.0)


@pytest.mark.parametrize("n", [0, -3, 2.5, True])
def test_uniform_params_rejects_bad_story_count(n):
    with pytest.raises(ValueError, match=r"^n_stories = .*: must be an integer >= 1$"):
        sfm.uniform_params(n, 1.0, 1.0, 0.0)


# --------------------------------------------------------------------------- eigenfrequencies


@pytest.mark.parametrize("n", [1, 3, 5, 10])
@pytest.mark.parametrize(("m_kg", "k_N_per_m"), [(1.0, 1.0), (98.3, 6.84e5)])
def test_uniform_frequencies_closed_form(n, m_kg, k_N_per_m):
    # Closed form for N identical stories (fixed base, free top):
    # w_j = 2 sqrt(k/m) sin((2j-1) pi / (2(2N+1))).
    j = np.arange(1, n + 1)
    w = 2.0 * math.sqrt(k_N_per_m / m_kg) * np.sin((2 * j - 1) * math.pi / (2 * (2 * n + 1)))
    f_closed = w / (2 * math.pi)
    f = sfm.natural_frequencies_hz(sfm.uniform_params(n, m_kg, k_N_per_m, 0.0))
    # A symmetric eigensolver returns w^2 to an absolute error of a few eps * lambda_max, so the
    # relative error of w_1^2 is ~ eps * lambda_max/lambda_1 (~180 for N = 10), i.e. ~1e-13;
    # 1e-12 leaves a margin of ~10 and still catches any formulation error.
    np.testing.assert_allclose(f, f_closed, rtol=1e-12, atol=0)
    assert np.all(np.diff(f) > 0)  # ascending


def test_dyke_frequencies_against_published():
    # Published modes of the Dyke et al. (1996) model, rounded to 0.1 Hz (DESIGN.md section 3).
    published_hz = np.array([5.5, 15.8, 23.6])
    rounding_hz = 0.05  # half a unit of the last published digit
    m_pub, _, k_pub = sfm.dyke1996_published_matrices()
    w2_pub = np.linalg.eigvalsh(k_pub / m_pub[0, 0])  # M = m I
    f_pub = np.sqrt(w2_pub) / (2 * math.pi)
    # 1) the transcribed published K reproduces the published modes within the rounding
    assert np.all(np.abs(f_pub - published_hz) <= rounding_hz)

    # 2) the shear-frame fit differs from the published K only in K22 by dK = 2000 N/m. By Weyl's
    # inequality |d(w_j^2)| <= ||dK||_2 / m, so |df_j| <= (dK/m) / (2 w_j) / (2 pi). Tolerance:
    # the published rounding plus this bound (mode 1: 5.440 Hz is 0.06 Hz below the rounded 5.5).
    f = sfm.natural_frequencies_hz(sfm.dyke1996_params())
    dk_N_per_m = k_pub[1, 1] - 13.68e5
    weyl_hz = (dk_N_per_m / m_pub[0, 0]) / (2 * 2 * math.pi * f_pub) / (2 * math.pi)
    assert np.all(np.abs(f - f_pub) <= weyl_hz)
    assert np.all(np.abs(f - published_hz) <= rounding_hz + weyl_hz)


# --------------------------------------------------------------------------- state space


def test_state_space_equals_equation_8():
    # Second formulation: x'' solved directly from M x'' = gamma f - M 1 xg'' - C x' - K x.
    rng = np.random.default_rng(8)
    p = sfm.ShearFrameParams((98.3, 80.0, 120.0, 60.0), (5e5, 6e5, 4e5, 3e5), (120.0, 40.0, 60.0, 0.0))
    m, c, k = sfm.mck_matrices(p)
    a, b = sfm.state_space(p)
    # Gamma written out by hand: the damper of story j pushes floor j by -f_j, floor j-1 by +f_j
    gamma = np.array([[-1.0, 1.0, 0.0, 0.0], [0.0, -1.0, 1.0, 0.0], [0.0, 0.0, -1.0, 1.0], [0.0, 0.0, 0.0, -1.0]])
    assert b.shape == (8, 5)
    for _ in range(5):
        x, v = rng.normal(size=4) * 1e-3, rng.normal(size=4) * 0.05
        xg, f = rng.normal() * 3.0, rng.normal(size=4) * 50.0
        xdd = np.linalg.solve(m, gamma @ f - m @ np.ones(4) * xg - c @ v - k @ x)
        sdot = a @ np.r_[x, v] + b @ np.r_[xg, f]
        # both are sums of a handful of products: agreement to round-off of the largest term
        scale = np.max(np.abs(k @ x / m.diagonal()))
        np.testing.assert_allclose(sdot[:4], v, rtol=0, atol=0)
        np.testing.assert_allclose(sdot[4:], xdd, rtol=0, atol=1e-13 * scale)


# --------------------------------------------------------------------------- discretisation


def _random_inputs(rng, n_steps):
    # xg'' ~ 3 m/s^2 (0.3 g) and f ~ 50 N: the size of the default benchmark's inputs
    return rng.normal(size=n_steps) * 3.0, rng.normal(size=n_steps) * 50.0


def test_step_equals_exact_recurrence():
    p = sfm.dyke1996_params()
    ad, bd = sfm.discretize_zoh(p, DT_S)
    frame = sfm.ShearFrame(p)
    rng = np.random.default_rng(1)
    xg, f = _random_inputs(rng, 2000)
    s = np.zeros(6)
    got, ref = [], []
    for i in range(xg.size):
        s = ad @ s + bd[:, :2] @ np.array([xg[i], f[i]])  # columns xg'', f_1
        frame.step(float(xg[i]), float(f[i]), DT_S)
        got.append(frame.get_state())
        ref.append(s)
    got, ref = np.array(got), np.array(ref)
    # Same matrices, only the summation order differs ([Ad|Bd] z fused vs Ad s + Bd u): round-off
    # of a few eps per step, not amplified (|eig(Ad)| < 1), so ~1e-12 of each signal's peak.
    for sl in (slice(0, 3), slice(3, 6)):
        np.testing.assert_allclose(got[:, sl], ref[:, sl], rtol=0, atol=1e-12 * np.max(np.abs(ref[:, sl])))


def test_zoh_against_eigendecomposition_and_cont2discrete():
    # Independent ZOH formulas: A = V diag(l) V^-1 gives Ad = V e^{l dt} V^-1 and
    # Bd = V diag((e^{l dt} - 1)/l) V^-1 B; scipy.signal.cont2discrete is a separate implementation.
    for p in (sfm.dyke1996_params(), sfm.uniform_params(5, 50.0, 2e5, 20.0)):
        a, b = sfm.state_space(p)
        for dt in (1e-4, DT_S, 1e-2):
            ad, bd = sfm.discretize_zoh(p, dt)
            lam, v = np.linalg.eig(a)
            vinv = np.linalg.inv(v)
            ad_eig = ((v * np.exp(lam * dt)) @ vinv).real
            bd_eig = ((v * (np.expm1(lam * dt) / lam)) @ vinv @ b).real
            # the eigen-route loses ~eps * cond(V) (cond(V) ~ 150 for the Dyke frame, stated below)
            kappa = np.linalg.cond(v)
            assert kappa < 1e4  # lightly damped, well separated modes: well conditioned
            tol = 100 * EPS * kappa
            assert np.max(np.abs(ad_eig - ad)) <= tol * np.max(np.abs(ad))
            for col in range(b.shape[1]):
                assert np.max(np.abs(bd_eig[:, col] - bd[:, col])) <= tol * np.max(np.abs(bd[:, col]))
            ad_c, bd_c, *_ = cont2discrete((a, b, np.eye(a.shape[0]), np.zeros_like(b)), dt, method="zoh")
            # same mathematics, different code: agreement to a few eps of the entries
            np.testing.assert_allclose(ad_c, ad, rtol=0, atol=1e-13 * np.max(np.abs(ad)))
            np.testing.assert_allclose(bd_c, bd, rtol=0, atol=1e-13 * np.max(np.abs(bd)))


def test_zoh_semigroup_property():
    # Exact flow maps compose: Ad(2h) = Ad(h)^2 and Bd(2h) = Ad(h) Bd(h) + Bd(h).
    p = sfm.dyke1996_params()
    ad1, bd1 = sfm.discretize_zoh(p, DT_S)
    ad2, bd2 = sfm.discretize_zoh(p, 2 * DT_S)
    # two independent expm calls, each accurate to a few eps relative to its norm
    np.testing.assert_allclose(ad1 @ ad1, ad2, rtol=0, atol=1e-13 * np.max(np.abs(ad2)))
    np.testing.assert_allclose(ad1 @ bd1 + bd1, bd2, rtol=0, atol=1e-13 * np.max(np.abs(bd2)))


@pytest.mark.parametrize(
    "p",
    [sfm.dyke1996_params(), sfm.ShearFrameParams((50.0, 70.0, 40.0, 60.0, 30.0),
                                                  (3e5, 2e5, 2.5e5, 1e5, 1.5e5),
                                                  (300.0, 0.0, 80.0, 20.0, 10.0))],
    ids=["dyke1996", "nonuniform5"],
)
def test_step_against_solve_ivp_piecewise_constant(p):
    n = p.n_stories
    m, c, k = sfm.mck_matrices(p)
    gamma = np.zeros(n)
    gamma[0] = -1.0
    minv = 1.0 / m.diagonal()

    def rhs(_t, s, xg, f):  # eq. (8) written out, independent of state_space()
        x, v = s[:n], s[n:]
        return np.r_[v, minv * (gamma * f - c @ v - k @ x) - xg]

    rng = np.random.default_rng(2)
    n_steps = 150
    xg, f = _random_inputs(rng, n_steps)
    frame = sfm.ShearFrame(p)
    s_ref = np.zeros(2 * n)
    ref, got = [], []
    for i in range(n_steps):
        # restart the integrator at each step boundary: the inputs jump there
        sol = solve_ivp(rhs, (0.0, DT_S), s_ref, method="DOP853", rtol=1e-10, atol=1e-16,
                        args=(xg[i], f[i]))
        s_ref = sol.y[:, -1]
        frame.step(float(xg[i]), float(f[i]), DT_S)
        ref.append(s_ref)
        got.append(frame.get_state())
    ref, got = np.array(ref), np.array(got)
    # ZOH is exact for piecewise-constant inputs, so the difference is solve_ivp's own error:
    # rtol 1e-10 per step, accumulated over 150 steps: 1e-8 of each signal's peak bounds it.
    for sl in (slice(0, n), slice(n, 2 * n)):
        np.testing.assert_allclose(got[:, sl], ref[:, sl], rtol=0, atol=1e-8 * np.max(np.abs(ref[:, sl])))


# --------------------------------------------------------------------------- energy


def test_free_vibration_energy_conserved_without_damping():
    p = _undamped(sfm.dyke1996_params())
    m, _, k = sfm.mck_matrices(p)
    frame = sfm.ShearFrame(p)
    rng = np.random.default_rng(3)
    frame.set_state(np.r_[rng.normal(size=3) * 1e-3, rng.normal(size=3) * 0.05])
    e0 = _energy_J(frame, m, k)
    n_steps = 20000  # 20 s, ~110 periods of mode 1
    worst = 0.0
    for _ in range(n_steps):
        frame.step(0.0, 0.0, DT_S)
        worst = max(worst, abs(_energy_J(frame, m, k) / e0 - 1.0))
    # Ad is the exact flow (an energy isometry); its rounding, a few eps per step, accumulates at
    # most linearly: 20000 * ~2 eps ~ 1e-11. 1e-10 bounds it; a non-exact scheme (e.g. forward
    # Euler) would drift by ~(w h)^2 per step, orders of magnitude more.
    assert worst <= 1e-10


def test_energy_with_constant_loads_conserved_without_damping():
    # With C = 0 and constant f, xg'': H = v'Mv/2 + x'Kx/2 - x'(gamma f - M 1 xg'') is conserved.
    # Checks Bd independently of the free-vibration case.
    p = _undamped(sfm.uniform_params(4, 80.0, 3e5, 0.0))
    m, _, k = sfm.mck_matrices(p)
    load = np.array([-1.0, 0.0, 0.0, 0.0]) * 120.0 - m @ np.ones(4) * 2.0
    frame = sfm.ShearFrame(p)

    def hamiltonian():
        x = np.asarray(frame.displacement_m)
        return _energy_J(frame, m, k) - x @ load

    h0 = hamiltonian()  # = 0 at rest: compare against the energy scale of the motion
    scale = 0.5 * load @ np.linalg.solve(k, load)
    worst = 0.0
    for _ in range(5000):
        frame.step(2.0, 120.0, DT_S)
        worst = max(worst, abs(hamiltonian() - h0))
    # same reasoning as the free-vibration case: a few eps per step, 5000 steps
    assert worst <= 1e-10 * scale


def test_free_vibration_energy_never_increases_with_damping():
    p = sfm.dyke1996_params()
    m, _, k = sfm.mck_matrices(p)
    frame = sfm.ShearFrame(p)
    rng = np.random.default_rng(4)
    frame.set_state(np.r_[rng.normal(size=3) * 1e-3, rng.normal(size=3) * 0.05])
    e_prev = e0 = _energy_J(frame, m, k)
    for _ in range(5000):
        frame.step(0.0, 0.0, DT_S)
        e = _energy_J(frame, m, k)
        # dE/dt = -x'^T C x' <= 0. The energy evaluation itself rounds at ~N eps relative, so
        # allow 10 eps of E (needed where x' ~ 0 makes the true decrease tiny).
        assert e <= e_prev * (1.0 + 10 * EPS)
        e_prev = e
    # and it did dissipate: modal damping ratios 0.3-0.6 % over 5 s decay the energy by far more
    # than half (mode 1: exp(-2 * 0.0031 * 34.2 * 5) = 0.35)
    assert e_prev < 0.5 * e0


# --------------------------------------------------------------------------- statics


def test_static_solution_is_fixed_point():
    p = sfm.dyke1996_params()
    m, _, k = sfm.mck_matrices(p)
    f_N, xg = 100.0, 0.5
    x_static = np.linalg.solve(k, np.array([-f_N, 0.0, 0.0]) - m @ np.ones(3) * xg)
    frame = sfm.ShearFrame(p)
    frame.set_state(np.r_[x_static, 0.0, 0.0, 0.0])
    for _ in range(100):
        frame.step(xg, f_N, DT_S)
    # a fixed point of the exact flow: only round-off of ||Ad|| ~ 1 per step
    np.testing.assert_allclose(frame.displacement_m, x_static, rtol=0, atol=1e-12 * np.max(np.abs(x_static)))
    np.testing.assert_allclose(frame.velocity_m, 0.0, rtol=0, atol=1e-10 * np.max(np.abs(x_static)))


def test_static_steady_state_from_rest():
    # Constant f (and separately constant xg'') from rest converges to x = K^-1 (gamma f - M 1 xg'').
    # Exact ZOH allows 1 s steps: 300 s decay the slowest mode by exp(-0.0031 * 34.2 * 300) ~ 1e-14.
    p = sfm.dyke1996_params()
    m, _, k = sfm.mck_matrices(p)
    for f_N, xg in ((100.0, 0.0), (0.0, -0.8)):
        x_static = np.linalg.solve(k, np.array([-f_N, 0.0, 0.0]) - m @ np.ones(3) * xg)
        frame = sfm.ShearFrame(p)
        for _ in range(300):
            frame.step(xg, f_N, 1.0)
        # residual transient ~1e-14 plus expm round-off at ||A dt|| ~ 1e4 (scaling and squaring
        # loses ~eps * ||A dt||, ~1e-12): 1e-10 relative
        np.testing.assert_allclose(frame.displacement_m, x_static, rtol=0, atol=1e-10 * np.max(np.abs(x_static)))
        assert frame.displacement_m[0] * (-f_N - m[0, 0] * xg) > 0  # pushes floor 1 the way it should


# --------------------------------------------------------------------------- outputs


def _drive(frame, rng, n_steps, dt=DT_S):
    xg, f = _random_inputs(rng, n_steps)
    for i in range(n_steps):
        frame.step(float(xg[i]), float(f[i]), dt)


def test_absolute_acceleration_against_finite_difference():
    p = sfm.dyke1996_params()
    frame = sfm.ShearFrame(p)
    rng = np.random.default_rng(5)
    _drive(frame, rng, 300)
    h = 1e-5
    xg, f_N = 2.3, -40.0
    v0 = np.array(frame.velocity_m)
    frame.step(xg, f_N, h)
    a = frame.absolute_acceleration_m_per_s2(f_N)
    frame.step(xg, f_N, h)
    v2 = np.array(frame.velocity_m)
    a_fd = (v2 - v0) / (2 * h) + xg  # central difference of x' plus xg'' (inputs constant)
    # central-difference error h^2/6 x'''' <= (w_max h)^2 / 6 ||x''|| with w_max = 2 pi 23.6 Hz:
    # 4e-7 relative; round-off eps |v| / h ~ 1e-11 relative. 1e-5 leaves a margin of ~25.
    assert np.max(np.abs(a - a_fd)) <= 1e-5 * np.max(np.abs(a))


def test_absolute_acceleration_formula_and_feedthrough():
    p = sfm.ShearFrameParams((98.3, 80.0, 120.0), (5e5, 6e5, 4e5), (120.0, 40.0, 60.0))
    m, c, k = sfm.mck_matrices(p)
    frame = sfm.ShearFrame(p)
    rng = np.random.default_rng(6)
    _drive(frame, rng, 200)
    x, v = np.array(frame.displacement_m), np.array(frame.velocity_m)
    for f_N in (0.0, 75.0, -30.0):
        expected = np.linalg.solve(m, np.array([-f_N, 0.0, 0.0]) - c @ v - k @ x)
        # a few products and one division: round-off of the largest term
        scale = np.max(np.abs(k @ x) / m.diagonal())
        np.testing.assert_allclose(frame.absolute_acceleration_m_per_s2(f_N), expected, rtol=0, atol=1e-13 * scale)
    # direct feedthrough of f enters floor 1 only, as -f / m1
    da = frame.absolute_acceleration_m_per_s2(10.0) - frame.absolute_acceleration_m_per_s2(0.0)
    np.testing.assert_allclose(da, [-10.0 / 98.3, 0.0, 0.0], rtol=1e-12, atol=1e-15)
    # no xg'' feedthrough: two frames in the same state whose last steps held different xg''
    # (the step stores xg'' in its work vector) give identical outputs
    frame2 = sfm.ShearFrame(p)
    frame2.set_state(frame.get_state())
    frame.step(5.0, 1.0, 1e-9)
    frame2.step(-5.0, 1.0, 1e-9)
    frame.set_state(frame2.get_state())
    assert frame.outputs(3.0) == frame2.outputs(3.0)


def test_outputs_layout_and_drift():
    p = sfm.uniform_params(4, 10.0, 1e4, 2.0)
    frame = sfm.ShearFrame(p)
    _drive(frame, np.random.default_rng(7), 100)
    x = np.array(frame.displacement_m)
    v = np.array(frame.velocity_m)
    drift = np.array([x[0], x[1] - x[0], x[2] - x[1], x[3] - x[2]])  # d_i = x_i - x_{i-1}, x_0 = 0
    np.testing.assert_array_equal(frame.drift_m(), drift)
    y = frame.outputs(12.0)
    assert isinstance(y, list) and len(y) == 20 and all(type(val) is float for val in y)
    assert y[:4] == x.tolist() and y[4:8] == v.tolist()
    np.testing.assert_allclose(y[8:12], frame.absolute_acceleration_m_per_s2(12.0), rtol=1e-15, atol=0)
    # drift via the output matrix: one subtraction, exact up to one rounding
    np.testing.assert_allclose(y[12:16], drift, rtol=0, atol=2 * EPS * np.max(np.abs(x)))
    drift_velocity = np.array([v[0], v[1] - v[0], v[2] - v[1], v[3] - v[2]])
    np.testing.assert_allclose(y[16:], drift_velocity, rtol=0, atol=2 * EPS * np.max(np.abs(v)))
    assert sfm.output_names(2) == ["displacement[1]", "displacement[2]", "velocity[1]", "velocity[2]",
                                   "absolute_acceleration[1]", "absolute_acceleration[2]", "drift[1]", "drift[2]",
                                   "drift_velocity[1]", "drift_velocity[2]"]


def test_state_views_track_state_and_are_read_only():
    frame = sfm.ShearFrame(sfm.dyke1996_params())
    x_view = frame.displacement_m
    assert np.all(x_view == 0.0) and np.all(frame.velocity_m == 0.0)  # initial state zero
    frame.step(1.0, 0.0, DT_S)
    assert x_view[0] == frame.get_state()[0] != 0.0  # same memory as the state
    with pytest.raises(ValueError):
        x_view[0] = 1.0


# --------------------------------------------------------------------------- state, inputs, cache


def test_get_set_state_round_trip_bit_for_bit():
    p = sfm.dyke1996_params()
    frame = sfm.ShearFrame(p)
    rng = np.random.default_rng(9)
    _drive(frame, rng, 250)
    saved = frame.get_state()
    assert len(saved) == 6 and all(type(val) is float for val in saved)
    xg, f = _random_inputs(rng, 50)
    first = []
    for i in range(50):
        frame.step(float(xg[i]), float(f[i]), DT_S)
        first.append(frame.outputs(float(f[i])))
    frame.set_state(saved)
    assert struct.pack("6d", *frame.get_state()) == struct.pack("6d", *saved)
    second = []
    for i in range(50):
        frame.step(float(xg[i]), float(f[i]), DT_S)
        second.append(frame.outputs(float(f[i])))
    assert first == second  # exact: deterministic replay from the restored state


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((math.nan, 0.0, DT_S), r"^ground_accel_m_per_s2 = nan m/s\^2: must be finite$"),
        ((math.inf, 0.0, DT_S), r"^ground_accel_m_per_s2 = inf m/s\^2: must be finite$"),
        ((0.0, -math.inf, DT_S), r"^damper_force\[1\] = -inf N: must be finite$"),
        ((0.0, [0.0, math.nan, 0.0], DT_S), r"^damper_force\[2\] = nan N: must be finite$"),
        ((0.0, [0.0, 1.0], DT_S), r"^len\(damper_forces\) = 2: must be n_stories = 3 "),
        ((0.0, 0.0, 0.0), r"^dt_s = 0\.0 s: must be finite and > 0$"),
        ((0.0, 0.0, -1e-3), r"^dt_s = -0\.001 s: must be finite and > 0$"),
        ((0.0, 0.0, math.nan), r"^dt_s = nan s: must be finite and > 0$"),
        ((0.0, 0.0, math.inf), r"^dt_s = inf s: must be finite and > 0$"),
    ],
)
def test_step_rejects_bad_input_and_keeps_state(args, message):
    frame = sfm.ShearFrame(sfm.dyke1996_params())
    _drive(frame, np.random.default_rng(10), 20)
    before = frame.get_state()
    with pytest.raises(ValueError, match=message):
        frame.step(*args)
    assert frame.get_state() == before


def test_set_state_and_outputs_reject_bad_input():
    frame = sfm.ShearFrame(sfm.dyke1996_params())
    with pytest.raises(ValueError, match=r"^len\(state\) = 5: must be 2 \* n_stories = 6$"):
        frame.set_state((0.0,) * 5)
    with pytest.raises(ValueError, match=r"^state\[4\] = nan: must be finite$"):
        frame.set_state((0.0, 0.0, 0.0, math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"^damper_force\[1\] = nan N: must be finite$"):
        frame.outputs(math.nan)
    assert frame.get_state() == (0.0,) * 6
    with pytest.raises(ValueError, match=r"^dt_s = -1\.0 s: must be finite and > 0$"):
        sfm.discretize_zoh(sfm.dyke1996_params(), -1.0)
    with pytest.raises(ValueError, match=r"^dt_s = 0\.0 s"):
        sfm.ShearFrame(sfm.dyke1996_params(), dt_s=0.0)


def test_discrete_matrices_computed_once_per_step_size(monkeypatch):
    calls = []
    real_expm = sfm.expm

    def counting_expm(a):
        calls.append(a.shape)
        return real_expm(a)

    monkeypatch.setattr(sfm, "expm", counting_expm)
    monkeypatch.setattr(sfm, "_DISCRETISATION_CACHE", {})  # empty: what this process discretised before
    p = sfm.dyke1996_params()
    frame = sfm.ShearFrame(p, dt_s=DT_S)
    # precomputed in __init__: one discretisation, two exponentials (the xg'', f1 columns and those
    # of f2..fN, discretize_zoh)
    assert len(calls) == 2
    # a second frame of the same building and step reuses it (the module cache), the very array
    again = sfm.ShearFrame(sfm.BuildingMatrices.from_shear_frame(p), dt_s=DT_S)
    assert len(calls) == 2
    assert again._abd(DT_S)[-1].tobytes() == frame._abd(DT_S)[-1].tobytes()
    for _ in range(100):
        frame.step(0.1, 1.0, DT_S)
    assert len(calls) == 2
    for _ in range(50):
        frame.step(0.1, 1.0, DT_S / 2)
    assert len(calls) == 4
    for _ in range(50):
        frame.step(0.1, 1.0, DT_S)
        frame.step(0.1, 1.0, np.float64(DT_S / 2))  # numpy scalar hashes like the float
        frame.outputs(1.0)
    assert len(calls) == 4
    # the cached matrices are the ZOH ones
    ad, bd = frame.discrete_matrices(DT_S)
    ad_ref, bd_ref = sfm.discretize_zoh(p, DT_S)
    np.testing.assert_array_equal(ad, ad_ref)
    np.testing.assert_array_equal(bd, bd_ref)


# --------------------------------------------------------------------------- general linear building


def _braced_five_story():
    """A five-floor building that no shear frame writes: a diagonal brace between floors 1 and 3
    (stiffness kb adds kb (e1 - e3)(e1 - e3)^T to the shear frame's K, so K13 = -kb != 0),
    Rayleigh damping of 2 % in modes 1 and 3."""
    shear = sfm.BuildingMatrices.from_shear_frame(
        sfm.ShearFrameParams((120.0, 110.0, 100.0, 90.0, 80.0), (6e5, 5.5e5, 5e5, 4.5e5, 4e5), (0.0,) * 5))
    e = np.zeros(5)
    e[0], e[2] = 1.0, -1.0
    k = shear.K + 2.0e5 * np.outer(e, e)
    return sfm.BuildingMatrices.with_rayleigh_damping(shear.M, k, 0.02, (1, 3))


def _lsim_reference(b, xg, forces, dt):
    """The floor responses from scipy.signal.lsim (its own ZOH discretisation) of the
    continuous system written out here from M, C, K (not from state_space)."""
    from scipy.signal import lsim

    n = b.n_stories
    minv = np.linalg.inv(b.M)
    gamma = -np.eye(n) + np.eye(n, k=1)  # column j: -e_j + e_{j-1}
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ b.K, -minv @ b.C]])
    bb = np.block([[np.zeros((n, 1)), np.zeros((n, n))], [-np.ones((n, 1)), minv @ gamma]])
    t = np.arange(xg.size + 1) * dt
    u = np.vstack([np.c_[xg, forces], np.zeros((1, n + 1))])  # the last sample is not used by a ZOH step
    _, _, states = lsim((a, bb, np.eye(2 * n), np.zeros((2 * n, n + 1))), u, t, interp=False)
    return states[1:]


@pytest.mark.parametrize("with_forces", [False, True], ids=["uncontrolled", "story-forces"])
def test_braced_five_story_against_lsim(with_forces):
    # Must-show of issue 23: on a non-shear five-story building the floor responses equal an
    # independent solution of the same matrices within 0.1 %. Both are exact ZOH solutions, so
    # they agree to round-off (measured ~1e-13 of the peak); the assertion is the 0.1 %.
    b = _braced_five_story()
    assert b.K[0, 2] == -2.0e5 and b.K[2, 0] == -2.0e5
    rng = np.random.default_rng(23)
    n_steps = 3000
    xg = rng.normal(size=n_steps) * 3.0
    forces = np.zeros((n_steps, 5))
    if with_forces:  # prescribed dampers in stories 1 and 3 (and a small one in story 5)
        forces[:, 0] = rng.normal(size=n_steps) * 80.0
        forces[:, 2] = rng.normal(size=n_steps) * 60.0
        forces[:, 4] = np.sin(np.arange(n_steps) * 0.01) * 20.0
    frame = sfm.ShearFrame(b)
    got = []
    for i in range(n_steps):
        frame.step(float(xg[i]), forces[i].tolist(), DT_S)
        got.append(frame.get_state())
    got = np.array(got)
    ref = _lsim_reference(b, xg, forces, DT_S)
    for sl in (slice(0, 5), slice(5, 10)):
        peak = np.max(np.abs(ref[:, sl]))
        assert np.max(np.abs(got[:, sl] - ref[:, sl])) <= 1e-3 * peak


def test_braced_outputs_against_equation_of_motion():
    # absolute acceleration M^-1 (Gamma f - C x' - K x), drift and drift velocity, written out here
    b = _braced_five_story()
    frame = sfm.ShearFrame(b)
    rng = np.random.default_rng(24)
    for _ in range(200):
        frame.step(float(rng.normal() * 3.0), (rng.normal(size=5) * 50.0).tolist(), DT_S)
    x, v = np.array(frame.displacement_m), np.array(frame.velocity_m)
    f = np.array([30.0, 0.0, -45.0, 0.0, 10.0])
    gamma_f = np.array([-f[0] + f[1], -f[1] + f[2], -f[2] + f[3], -f[3] + f[4], -f[4]])
    expected = np.linalg.solve(b.M, gamma_f - b.C @ v - b.K @ x)
    y = np.array(frame.outputs(f.tolist()))
    scale = np.max(np.abs(np.linalg.solve(b.M, b.K @ x)))
    np.testing.assert_allclose(y[10:15], expected, rtol=0, atol=1e-12 * scale)  # round-off of a few products
    np.testing.assert_array_equal(y[:10], np.r_[x, v])
    np.testing.assert_allclose(y[15:20], np.diff(x, prepend=0.0), rtol=0, atol=2 * EPS * np.max(np.abs(x)))
    np.testing.assert_allclose(y[20:25], np.diff(v, prepend=0.0), rtol=0, atol=2 * EPS * np.max(np.abs(v)))


def test_story_force_static_solution():
    # A constant force in story 3 only, from rest, settles at x = K^-1 Gamma[:, 3] f (Gamma by hand):
    # the force pushes floor 3 by -f and floor 2 by +f.
    b = _braced_five_story()
    f = 150.0
    load = np.array([0.0, f, -f, 0.0, 0.0])
    x_static = np.linalg.solve(b.K, load)
    frame = sfm.ShearFrame(b)
    for _ in range(400):
        frame.step(0.0, [0.0, 0.0, f, 0.0, 0.0], 1.0)
    # 2 % damping decays the slowest mode by exp(-0.02 * w1 * 400) < 1e-30 in 400 s; expm round-off
    # at ||A dt|| ~ 1e4 is ~1e-12 relative: 1e-10 relative
    np.testing.assert_allclose(frame.displacement_m, x_static, rtol=0, atol=1e-10 * np.max(np.abs(x_static)))


def test_non_diagonal_mass_state_space():
    # a consistent (non-diagonal) mass matrix: x'' from M x'' = Gamma f - M 1 xg'' - C x' - K x
    m = np.array([[2.0, 0.5, 0.0], [0.5, 2.0, 0.5], [0.0, 0.5, 1.0]]) * 50.0
    k = 1e5 * np.array([[3.0, -1.5, 0.2], [-1.5, 2.5, -1.0], [0.2, -1.0, 1.0]])
    c = 1e-3 * k + 0.5 * m
    b = sfm.BuildingMatrices(m, k, c)
    assert not b.diagonal_mass
    a, bb = sfm.state_space(b)
    gamma = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])
    rng = np.random.default_rng(25)
    x, v, f, xg = rng.normal(size=3) * 1e-3, rng.normal(size=3) * 0.05, rng.normal(size=3) * 40.0, 1.7
    xdd = np.linalg.solve(m, gamma @ f - m @ np.ones(3) * xg - c @ v - k @ x)
    sdot = a @ np.r_[x, v] + bb @ np.r_[xg, f]
    np.testing.assert_allclose(sdot[3:], xdd, rtol=0, atol=1e-12 * np.max(np.abs(k @ x)) / 25.0)
    # frequencies of the generalized problem against the characteristic polynomial det(K - w^2 M) = 0
    f_hz = sfm.natural_frequencies_hz(b)
    for w in 2 * math.pi * f_hz:
        d = np.linalg.det(k - w**2 * m)
        assert abs(d) <= 1e-9 * np.prod(np.abs(np.linalg.eigvalsh(k)))


def test_dyke_published_modes_to_the_printed_digits():
    # Issue 23: the Dyke et al. (1996) published matrices give 5.457, 15.811, 23.638 Hz (as printed
    # in DESIGN.md section 3 and the structure README): the computed modes round to them.
    b = sfm.dyke1996_published()
    f = sfm.natural_frequencies_hz(b)
    assert np.round(f, 3).tolist() == [5.457, 15.811, 23.638]
    m_pub, c_pub, k_pub = sfm.dyke1996_published_matrices()
    np.testing.assert_array_equal(b.M, m_pub)
    np.testing.assert_array_equal(b.K, k_pub)
    np.testing.assert_array_equal(b.C, c_pub)
    assert b.K[1, 1] == 13.7e5
    assert sfm.default_matrices(3).K[1, 1] == 13.7e5  # the FMU's default


def test_shear_frame_as_matrices_gives_the_same_bits():
    # The same shear frame given as story values and as matrices steps and outputs bit for bit the
    # same, and both equal the fused 2N + 2 column product [Ad | Bd_xg | Bd_f1] [s; xg''; f1] that
    # the shear frame with its one damper computed (so today's results keep their bits).
    for p in (sfm.dyke1996_params(), sfm.default_params(10)):
        n = p.n_stories
        a = sfm.ShearFrame(p)
        b = sfm.ShearFrame(sfm.BuildingMatrices.from_shear_frame(p))
        ad, bd = sfm.discretize_zoh(p, DT_S)
        fused = np.ascontiguousarray(np.hstack([ad, bd[:, :2]]))
        z = np.zeros(2 * n + 2)
        rng = np.random.default_rng(26)
        for _ in range(500):
            xg, f = float(rng.normal() * 3.0), float(rng.normal() * 50.0)
            a.step(xg, f, DT_S)
            b.step(xg, [f] + [0.0] * (n - 1), DT_S)
            z[2 * n], z[2 * n + 1] = xg, f
            z[: 2 * n] = np.dot(fused, z)
            assert a.get_state() == b.get_state() == tuple(z[: 2 * n].tolist())
            assert a.outputs(f) == b.outputs([f] + [0.0] * (n - 1))


def test_rayleigh_damping_ratios():
    # the damping ratios of the damped modes (-Re(l) / |l| of the state matrix's eigenvalues),
    # an independent route, equal zeta in the two chosen modes
    b = _braced_five_story()
    lam = np.linalg.eigvals(sfm.state_space(b)[0])
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    zeta = -lam.real / np.abs(lam)
    assert zeta[0] == pytest.approx(0.02, rel=1e-9) and zeta[2] == pytest.approx(0.02, rel=1e-9)
    assert zeta[1] < 0.02 and zeta[3] > 0.02  # between the two modes below zeta, above it beyond
    with pytest.raises(ValueError, match=r"^rayleigh_modes = \[2, 2\]: must be two distinct mode numbers in 1\.\.5$"):
        sfm.rayleigh_damping(b.M, b.K, 0.02, (2, 2))
    with pytest.raises(ValueError, match=r"^rayleigh_damping_ratio = -0\.1: must be finite and >= 0$"):
        sfm.rayleigh_damping(b.M, b.K, -0.1, (1, 2))


@pytest.mark.parametrize(("change", "message"), [
    (lambda m, k, c: (m, k[:2], c), r"^stiffness_matrix: 2 x 3: must be a square N x N matrix"),
    (lambda m, k, c: (m, k[:2, :2], c), r"^stiffness_matrix: 2 x 2: must be 3 x 3 \(N = 3 floors\)$"),
    (lambda m, k, c: (m, _set(k, 0, 2, 1e3), c),
     r"^stiffness_matrix\[1,3\] = 1000\.0 N/m: must equal stiffness_matrix\[3,1\] = 0\.0 N/m \(the matrix must be "
     r"symmetric"),
    (lambda m, k, c: (_set(m, 1, 1, -5.0), k, c),
     r"^mass_matrix: eigenvalue 1 of 3 = -5\.0 kg: must be > 0 \(the mass matrix must be positive definite\)$"),
    (lambda m, k, c: (m, _set(k, 2, 2, -1e5), c),
     r"^stiffness_matrix: eigenvalue 1 of 3 = -[0-9.e+]+ N/m: must be >= 0 \(the matrix must be positive "
     r"semi-definite"),
    (lambda m, k, c: (m, k, _set(c, 0, 0, -500.0)), r"^damping_matrix: eigenvalue 1 of 3 = -[0-9.e+]+ N s/m: must be >= 0"),
    (lambda m, k, c: (m, _set(k, 1, 1, math.nan), c), r"^stiffness_matrix\[2,2\] = nan N/m: must be finite$"),
])
def test_building_matrices_reject_bad_input(change, message):
    m, c, k = sfm.dyke1996_published_matrices()
    with pytest.raises(ValueError, match=message):
        sfm.BuildingMatrices(*change(m, k, c))


def _set(a, i, j, value):
    a = np.array(a, dtype=float)
    a[i, j] = value
    return a


def test_singular_stiffness_is_semi_definite():
    # a free-free K (rigid-body mode, eigenvalue 0 up to round-off) is positive semi-definite
    k = 1e5 * np.array([[1.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])
    b = sfm.BuildingMatrices(np.eye(3) * 10.0, k, np.zeros((3, 3)))
    assert sfm.natural_frequencies_hz(b)[0] == pytest.approx(0.0, abs=1e-4)
