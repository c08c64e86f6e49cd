"""Native C99 clipped-optimal design (fmus/controller_native/src/mrc_lqg.c) against Python.

``mrc_lqg_gain_matrix`` must return the fused per-step matrix
``G = discretize_kalman(design_lqg(...), h)["G"]`` of fmus/controller/mr_controller_laws.py.
The comparison is between two independent implementations: the C code (Hamiltonian sign
function + Newton-Kleinman for the control CARE, SDA + Newton-Hewer for the filter DARE, its
own Pade expm) and the Python reference (scipy's LAPACK-based QZ/Schur Riccati solvers and
scipy.linalg.expm). The library is compiled from source into a temporary folder with the
project's flags (skipped without a C compiler) and loaded with ctypes.

Accuracy measure: row-wise relative difference ``max_j |G_c - G_py|_ij / max_j |G_py|_ij``,
maximised over the rows (row 0, the LQR gain row, is ~1e5 times larger than the filter rows,
so one global scale would hide the filter).
"""

import ctypes
import math
import subprocess
import sys

import numpy as np
import pytest

from cosim import native
from fmus.controller import mr_controller_laws as law
from fmus.structure import shear_frame_models as sfm

SRC = native.NATIVE_DIR / "src" / "mrc_lqg.c"
CFLAGS = [*native.CFLAGS, "-fPIC"]  # the flags of the shipped binaries
CC = native.c_compiler()
if CC is None:
    pytest.skip("no C compiler (CC, gcc, cc or clang) on PATH: the native LQG design "
                "(fmus/controller_native/src/mrc_lqg.c) cannot be built", allow_module_level=True)

CFG = law.ControllerConfig(**law.HAND_TUNED_DEFAULTS)  # the hand-set weights and intensities (Dyke et al.)
DEFAULTS = {"q": CFG.lqg_accel_weight_s4_per_m2, "r": CFG.lqg_force_weight_per_N2,
            "W": CFG.lqg_ground_accel_intensity_m2_per_s3,
            "Va": CFG.lqg_accel_noise_intensity_m2_per_s3,
            "Vd": CFG.lqg_disp_noise_intensity_m2_s, "h": law.DESIGN_STEP_S}

# return codes of mrc_lqg.h
EINPUT, ENONFINITE = 1, 6

_DP = ctypes.POINTER(ctypes.c_double)


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    """Compile mrc_lqg.c into a shared library; returns (ctypes function, compiler stderr)."""
    out = tmp_path_factory.mktemp("mrc_lqg") / ("mrc_lqg.dll" if sys.platform == "win32"
                                                else "libmrc_lqg.so")
    res = subprocess.run([CC, *CFLAGS, "-shared", "-o", str(out), str(SRC), "-lm"],
                         check=False, capture_output=True, text=True, timeout=120)
    if res.returncode != 0:
        pytest.fail(f"compiling {SRC.name} failed:\n{res.stderr}")
    fn = ctypes.CDLL(str(out)).mrc_lqg_gain_matrix
    fn.argtypes = [ctypes.c_int, _DP, _DP, _DP] + [ctypes.c_double] * 6 + [
        _DP, ctypes.c_char_p, ctypes.c_size_t]
    fn.restype = ctypes.c_int
    return fn, res.stderr, out


@pytest.fixture(scope="module")
def native(build):
    return build[0]


def _call(fn, n, m, k, c, q, r, W, Va, Vd, h, G=None, msg_len=256, msg=True):
    """Call mrc_lqg_gain_matrix; returns (rc, message, G)."""
    arrs = [np.ascontiguousarray(v, dtype=float) for v in (m, k, c)]
    if G is None:
        G = np.zeros((2 * n + 1, 3 * n + 2))
    buf = ctypes.create_string_buffer(max(msg_len, 1)) if msg else None
    rc = fn(n, *(a.ctypes.data_as(_DP) for a in arrs), q, r, W, Va, Vd, h,
            G.ctypes.data_as(_DP) if G is not None and G.size else None, buf,
            msg_len if msg else 0)
    return rc, (buf.value.decode() if msg else ""), G


def native_G(fn, p, q, r, W, Va, Vd, h):
    rc, msg, G = _call(fn, p.n_stories, p.masses_kg, p.stiffnesses_N_per_m,
                       p.damping_N_s_per_m, q, r, W, Va, Vd, h)
    if rc != 0:
        pytest.fail(f"mrc_lqg_gain_matrix returned {rc}: {msg}")
    return G


def python_G(p, q, r, W, Va, Vd, h):
    return law.discretize_kalman(law.design_lqg(p, q, r, W, Va, Vd), h)["G"]


def rowwise_rel_diff(Gc, Gp):
    """max over rows of max_j |Gc - Gp| / max_j |Gp|; a row that is exactly zero in Gp must be
    exactly zero in Gc (it then contributes 0, else inf)."""
    num = np.max(np.abs(Gc - Gp), axis=1)
    den = np.max(np.abs(Gp), axis=1)
    out = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.where(num == 0, 0.0, np.inf))
    return float(np.max(out))


def _perturbed(base, seed):
    """+-30 % on every mass, stiffness and damping (seeded)."""
    rng = np.random.default_rng(seed)
    n = base.n_stories
    return sfm.ShearFrameParams(*(tuple(np.asarray(v) * rng.uniform(0.7, 1.3, n))
                                  for v in (base.masses_kg, base.stiffnesses_N_per_m,
                                            base.damping_N_s_per_m)))


# Tolerances. Both implementations are backward stable, so they differ by about
# (condition number of the design) x eps. The condition grows with n: the sampled filter's
# closed-loop spectral radius is 0.92 at n = 3 but 0.999 at n = 50 (Stein condition ~ 1/(1 -
# rho^2)), and the modal range widens. During development each implementation was compared
# with an 80-bit long-double Newton refinement of both Riccati equations: both lie within
# 5e-12 of it for n <= 10 (scipy's own error dominates at h = 1e-4: 4e-12) and within 1e-10
# for n = 50. TOL_SMALL and TOL_N50 therefore leave a margin of >= 10 over what two correct
# solvers can disagree by, while a wrong formula (a transposed block, a missing term) shows up
# at O(1e-3 .. 1).
TOL_SMALL = 1e-10
TOL_N50 = 1e-9

D = DEFAULTS
DYKE = sfm.dyke1996_params()
CASES = [
    # id, structure, q, h, tolerance
    ("n3-default-h1e-3", DYKE, D["q"], 1e-3, TOL_SMALL),
    ("n3-h1e-4", DYKE, D["q"], 1e-4, TOL_SMALL),
    ("n3-h5e-3", DYKE, D["q"], 5e-3, TOL_SMALL),
    ("n1", sfm.default_params(1), D["q"], 1e-3, TOL_SMALL),
    ("n2", sfm.default_params(2), D["q"], 1e-3, TOL_SMALL),
    ("n5", sfm.default_params(5), D["q"], 1e-3, TOL_SMALL),
    ("n10", sfm.default_params(10), D["q"], 1e-3, TOL_SMALL),
    ("n50", sfm.default_params(50), D["q"], 1e-3, TOL_N50),
    ("rand-n3-a", _perturbed(DYKE, 1), D["q"], 1e-3, TOL_SMALL),
    ("rand-n3-b", _perturbed(DYKE, 2), D["q"], 1e-3, TOL_SMALL),
    ("rand-n5-a", _perturbed(sfm.default_params(5), 3), D["q"], 1e-3, TOL_SMALL),
    ("rand-n5-b", _perturbed(sfm.default_params(5), 4), D["q"], 1e-3, TOL_SMALL),
    ("q1", DYKE, 1.0, 1e-3, TOL_SMALL),
    ("q1e2", DYKE, 1e2, 1e-3, TOL_SMALL),
    ("q1e4", DYKE, 1e4, 1e-3, TOL_SMALL),
    ("q1e8", DYKE, 1e8, 1e-3, TOL_SMALL),
    ("rand-n3-q1e8-h5e-3", _perturbed(DYKE, 5), 1e8, 5e-3, TOL_SMALL),
]


@pytest.mark.parametrize("p, q, h, tol", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_G_matches_python_reference(native, p, q, h, tol):
    args = (p, q, D["r"], D["W"], D["Va"], D["Vd"], h)
    Gc = native_G(native, *args)
    Gp = python_G(*args)
    assert Gc.shape == Gp.shape == (2 * p.n_stories + 1, 3 * p.n_stories + 2)
    assert rowwise_rel_diff(Gc, Gp) <= tol


@pytest.fixture(scope="module")
def native_floor(build):
    """mrc_lqg_gain_matrix_floor of the same library (the regulated floor of the LQR cost)."""
    f = ctypes.CDLL(str(build[2])).mrc_lqg_gain_matrix_floor
    f.argtypes = [ctypes.c_int, _DP, _DP, _DP] + [ctypes.c_double] * 6 + [
        ctypes.c_int, _DP, ctypes.c_char_p, ctypes.c_size_t]
    f.restype = ctypes.c_int
    return f


def _call_floor(f, p, q, r, W, Va, Vd, h, floor):
    arrs = [np.ascontiguousarray(v, dtype=float) for v in (p.masses_kg, p.stiffnesses_N_per_m, p.damping_N_s_per_m)]
    n = p.n_stories
    G = np.zeros((2 * n + 1, 3 * n + 2))
    buf = ctypes.create_string_buffer(256)
    rc = f(n, *(a.ctypes.data_as(_DP) for a in arrs), q, r, W, Va, Vd, h, floor, G.ctypes.data_as(_DP), buf, 256)
    return rc, buf.value.decode(), G


@pytest.mark.parametrize("floor, q, r", [(0, D["q"], D["r"]), (1, 1e8, 1.0), (2, 1e8, 1.0), (3, 1e8, 1.0),
                                         (3, 1e15, 1.0)],
                         ids=["every-floor", "floor1", "floor2", "floor3", "dyke1996-floor3-q1e15"])
def test_regulated_floor_matches_python_reference(native, native_floor, floor, q, r):
    # design_lqg(..., regulated_floor=k): the same two implementations, the same row-wise measure.
    # The cheap-control design of Dyke et al. (q/r = 1e15, no direct feedthrough from the force
    # to the top floor's acceleration) is the worst conditioned: 1e-8 there (the gain row is
    # 3e11 N/m; both CARE solvers are backward stable and the condition grows with q/r); the
    # others hold TOL_SMALL.
    args = (DYKE, q, r, D["W"], D["Va"], D["Vd"], D["h"])
    rc, msg, Gc = _call_floor(native_floor, *args, floor)
    assert rc == 0, msg
    Gp = law.discretize_kalman(law.design_lqg(*args[:-1], regulated_floor=floor), D["h"])["G"]
    assert rowwise_rel_diff(Gc, Gp) <= (1e-8 if q / r > 1e12 else TOL_SMALL)
    if floor == 0:  # the plain function is the every-floor design, bit for bit
        assert np.array_equal(Gc, native_G(native, *args))


@pytest.mark.parametrize("floor", [-1, 4])
def test_regulated_floor_out_of_range_rejected(native_floor, floor):
    rc, msg, _ = _call_floor(native_floor, DYKE, 1.0, 1.0, 1.0, 1.0, 1.0, 1e-3, floor)
    assert rc == EINPUT and msg == f"regulated_floor = {floor}: must be an integer from 0 (every floor) to n = 3"


def test_noise_intensities_varied(native):
    # the filter side over decades of the intensities (tolerance: TOL_SMALL, as above)
    for W, Va, Vd in ((1e2, 1e-3, 1e-9), (1e-2, 1.0, 1e-5)):
        args = (DYKE, D["q"], D["r"], W, Va, Vd, D["h"])
        assert rowwise_rel_diff(native_G(native, *args), python_G(*args)) <= TOL_SMALL


def test_q_zero_gives_exactly_zero_gain(native):
    # q = 0: no weight, P = 0 and K = 0 exactly (the Python design returns P = 0 too), so the
    # command row of G is exactly 0; the filter rows still match the reference (TOL_SMALL).
    args = (DYKE, 0.0, D["r"], D["W"], D["Va"], D["Vd"], D["h"])
    Gc = native_G(native, *args)
    Gp = python_G(*args)
    assert np.all(Gc[0] == 0.0)
    assert rowwise_rel_diff(Gc[1:], Gp[1:]) <= TOL_SMALL


def test_compiles_without_warnings(build):
    assert "warning" not in build[1].lower()


def test_success_clears_message(native):
    p = DYKE
    buf_G = np.zeros((7, 11))
    rc, msg, _ = _call(native, 3, p.masses_kg, p.stiffnesses_N_per_m, p.damping_N_s_per_m,
                       D["q"], D["r"], D["W"], D["Va"], D["Vd"], D["h"], G=buf_G)
    assert rc == 0
    assert msg == ""
    assert np.all(np.isfinite(buf_G))


# ---- failure paths: nonzero code, one-line message naming the parameter, G untouched ------
M3, K3, C3 = list(DYKE.masses_kg), list(DYKE.stiffnesses_N_per_m), list(DYKE.damping_N_s_per_m)
BAD = [
    # id, overrides, substring the message must contain
    ("mass-nan", {"m": [M3[0], math.nan, M3[2]]}, "mass[2] = nan kg: must be finite and > 0"),
    ("mass-zero", {"m": [M3[0], M3[1], 0.0]}, "mass[3] = 0 kg: must be finite and > 0"),
    ("stiffness-neg", {"k": [-1.0, K3[1], K3[2]]}, "stiffness[1] = -1 N/m"),
    ("damping-neg", {"c": [C3[0], -5.0, C3[2]]}, "damping[2] = -5 N s/m: must be finite and >= 0"),
    ("q-neg", {"q": -1.0}, "accel_weight_q = -1"),
    ("q-inf", {"q": math.inf}, "accel_weight_q = inf"),
    ("r-zero", {"r": 0.0}, "force_weight_r = 0"),
    ("W-nan", {"W": math.nan}, "ground_accel_intensity_W = nan"),
    ("Va-zero", {"Va": 0.0}, "accel_noise_intensity = 0"),
    ("Vd-neg", {"Vd": -1e-9}, "disp_noise_intensity = -1e-9"),
    ("h-zero", {"h": 0.0}, "h_s = 0 s: must be finite and > 0"),
    ("h-inf", {"h": math.inf}, "h_s = inf"),
    ("n-zero", {"n": 0}, "n = 0"),
]


@pytest.mark.parametrize("over, text", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_rejected(native, over, text):
    a = {"n": 3, "m": M3, "k": K3, "c": C3, "q": D["q"], "r": D["r"], "W": D["W"],
         "Va": D["Va"], "Vd": D["Vd"], "h": D["h"]}
    a.update(over)
    G = np.full((7, 11), 7.0)
    rc, msg, _ = _call(native, a["n"], a["m"], a["k"], a["c"], a["q"], a["r"], a["W"], a["Va"],
                       a["Vd"], a["h"], G=G)
    assert rc == EINPUT
    assert text in msg
    assert "\n" not in msg
    assert np.all(G == 7.0)  # G_out is written only on success


def test_null_output_rejected(native):
    p = DYKE
    rc, msg, _ = _call(native, 3, p.masses_kg, p.stiffnesses_N_per_m, p.damping_N_s_per_m,
                       D["q"], D["r"], D["W"], D["Va"], D["Vd"], D["h"], G=np.zeros(0))
    assert rc == EINPUT
    assert "G_out" in msg


def test_overflow_is_reported_not_crashed(native):
    # k/m = 1e600 overflows the state matrix: a numerical failure, reported as such
    rc, msg, _ = _call(native, 2, [1e-300, 1e-300], [1e300, 1e300], [1.0, 1.0], D["q"], D["r"],
                       D["W"], D["Va"], D["Vd"], D["h"])
    assert rc == ENONFINITE
    assert "not finite" in msg


def test_message_truncated_and_optional(native):
    m = [M3[0], 0.0, M3[2]]
    rc, msg, _ = _call(native, 3, m, K3, C3, D["q"], D["r"], D["W"], D["Va"], D["Vd"], D["h"],
                       msg_len=8)
    assert rc == EINPUT
    assert msg == "mass[2]"  # 7 characters + NUL
    rc, _, _ = _call(native, 3, m, K3, C3, D["q"], D["r"], D["W"], D["Va"], D["Vd"], D["h"],
                     msg=False)
    assert rc == EINPUT


def test_extreme_inputs_return_cleanly(native):
    # Absurd but finite inputs (values over +-300 decades, seeded): every call must come back
    # (all iterations are capped) with either 0 and a finite G, or a nonzero code and a
    # non-empty message. Exercises the singular / non-convergent / overflow paths.
    rng = np.random.default_rng(2024)

    def wild(lo, hi, size=None):
        return 10.0 ** rng.uniform(lo, hi, size)

    outcomes = set()
    for trial in range(40):
        n = int(rng.integers(1, 4))
        m = wild(-300, 300, n) if trial % 3 == 0 else wild(-3, 6, n)
        k = wild(-300, 300, n) if trial % 3 == 1 else wild(-2, 10, n)
        c = wild(-10, 8, n) * (rng.random(n) < 0.8)
        q = 0.0 if trial % 7 == 0 else wild(-5, 14)
        h = wild(-300, 300) if trial % 5 == 0 else wild(-8, 2)
        rc, msg, G = _call(native, n, m, k, c, q, wild(-12, 12), wild(-10, 10), wild(-12, 6),
                           wild(-20, 2), h)
        outcomes.add(rc)
        if rc == 0:
            assert np.all(np.isfinite(G))
        else:
            assert msg != ""
    assert 0 in outcomes and len(outcomes) > 1  # both paths were exercised
