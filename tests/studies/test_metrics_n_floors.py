"""Metrics, compare tables and figures for any number of floors and of dampers.

Independent references: closed forms of sinusoidal damper histories (peak A, normed value
A/sqrt(2) over whole periods); every criterion J1-J6, J11-J14 of a small two-floor,
two-damper result computed here by hand in exact rational arithmetic (``fractions``) from the
definitions of the cosim.metrics docstring, trapezoid rule written out; the PNG pixel size from
its IHDR chunk (PNG specification, as tests/studies/test_figures.py). No expected value comes from the
code under test.
"""

import math
import struct
from fractions import Fraction
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.studies import experiments as ex
from cosim import figures
from cosim import metrics
from cosim.scenarios import scenario as sc
from cosim.scenarios.ground_motions import STANDARD_GRAVITY_M_PER_S2 as G
from cosim.master import CoSimResult

# One period of 1 s with 800 steps, 3 periods: the grid hits the peaks of sin(w t) and
# sin(2 w t); the trapezoid rule integrates sin^2 exactly over whole periods (to rounding of
# ~2400 terms), so peaks and normed values are checked at rel 1e-12 (tests/studies/test_metrics.py).
T = np.arange(3 * 800 + 1) / 800.0
W = 2.0 * math.pi
S, C = np.sin(W * T), np.cos(W * T)
RTOL = 1e-12


def floors_response(n, scale=1.0, damper=None, names=None, masses=None):
    """A Response of n floors, floor i with amplitude (i + 1) * scale; damper: (force, velocity,
    stroke) arrays (T,) or (T, D)."""
    amp = scale * np.arange(1, n + 1, dtype=float)
    kw = {} if damper is None else dict(damper_force_N=damper[0], damper_velocity_m_per_s=damper[1],
                                        damper_stroke_m=damper[2], damper_names=names)
    return metrics.Response.from_floor_histories(
        T, np.outer(S, 1e-3 * amp), np.outer(C, 1e-2 * amp), np.outer(S, amp),
        masses or (1000.0,) * n, **kw)


# ---------------------------------------------------------------------------------------------
# Summary of several dampers: closed forms
# ---------------------------------------------------------------------------------------------


def test_summary_of_two_dampers_per_damper_and_totals():
    f = np.column_stack([300.0 * S, 500.0 * S])
    v = np.column_stack([0.2 * C, 0.1 * C])
    x = np.column_stack([0.004 * S, 0.002 * S])
    r = floors_response(4, damper=(f, v, x), names=("damper_1", "damper_3"))
    s = metrics.summary(r)
    d1, d3 = s["dampers"]["damper_1"], s["dampers"]["damper_3"]
    assert list(s["dampers"]) == ["damper_1", "damper_3"]
    assert d1["peak_force_N"] == pytest.approx(300.0, rel=RTOL)
    assert d3["peak_force_N"] == pytest.approx(500.0, rel=RTOL)
    assert d3["rms_force_N"] == pytest.approx(500.0 / math.sqrt(2), rel=RTOL)
    assert d1["peak_stroke_m"] == pytest.approx(0.004, rel=RTOL)
    assert d1["peak_velocity_m_per_s"] == pytest.approx(0.2, rel=RTOL)
    # P = F V sin cos = (F V / 2) sin(2 w t): peak F V / 2, normed F V / (2 sqrt 2)
    assert d1["peak_power_W"] == pytest.approx(30.0, rel=RTOL)
    assert d3["rms_power_W"] == pytest.approx(25.0 / math.sqrt(2), rel=RTOL)
    # the scalar keys: the largest over the dampers; the power: of the sum (in phase: 30 + 25)
    assert s["peak_damper_force_N"] == pytest.approx(500.0, rel=RTOL)
    assert s["peak_damper_stroke_m"] == pytest.approx(0.004, rel=RTOL)
    assert s["peak_damper_velocity_m_per_s"] == pytest.approx(0.2, rel=RTOL)
    assert s["peak_damper_power_W"] == pytest.approx(55.0, rel=RTOL)
    assert s["rms_damper_power_W"] == pytest.approx(55.0 / math.sqrt(2), rel=RTOL)
    # per floor: RMS of displacement and velocity (amplitude (i+1) 1e-3 and 1e-2)
    assert s["rms_displacement_m"] == pytest.approx([1e-3 * i / math.sqrt(2) for i in (1, 2, 3, 4)], rel=RTOL)
    assert s["rms_velocity_m_per_s"] == pytest.approx([1e-2 * i / math.sqrt(2) for i in (1, 2, 3, 4)], rel=RTOL)


def test_one_damper_summary_keeps_its_name_and_values():
    r = floors_response(3, damper=(300.0 * S, 0.2 * C, 0.004 * S))
    s = metrics.summary(r)
    assert r.n_dampers == 1 and r.damper_names == ("damper",)
    assert list(s["dampers"]) == ["damper"]
    assert s["peak_damper_force_N"] == s["dampers"]["damper"]["peak_force_N"]
    assert s["peak_damper_power_W"] == pytest.approx(30.0, rel=RTOL)


@pytest.mark.parametrize("kw, pattern", [
    (dict(damper_names=("a", "a")), r"damper_names = \('a', 'a'\): must be 2 distinct names"),
    (dict(damper_names=("a",)), r"must be 2 distinct names"),
    (dict(stroke=np.zeros((T.size, 3))), r"damper_stroke_m has shape \(2401, 3\): must be \(2401, 2\)"),
])
def test_bad_damper_columns_raise_naming_the_field(kw, pattern):
    f = np.zeros((T.size, 2))
    with pytest.raises(ValueError, match=pattern):
        floors_response(3, damper=(f, f, kw.get("stroke", f)), names=kw.get("damper_names"))


def test_damper_names_without_dampers_raise():
    with pytest.raises(ValueError, match=r"damper_names = \('damper',\) without damper histories"):
        metrics.Response.from_floor_histories(T, np.outer(S, [1.0]), np.outer(C, [1.0]), np.outer(S, [1.0]),
                                              (1.0,), damper_names=("damper",))


# ---------------------------------------------------------------------------------------------
# Every criterion by hand on a small result with two floors and two dampers
# ---------------------------------------------------------------------------------------------

TH = [0, 1, 2, 3, 4]  # s, t_f = 4
MASS = (Fraction(2), Fraction(3))
UNC = {"x": [[0, 0], [2, 3], [-4, -5], [1, 2], [0, 0]],  # displacement per floor [m]
       "v": [[0, 0], [5, 6], [-3, -8], [2, 1], [0, 0]],
       "a": [[0, 0], [6, -9], [-2, 4], [3, 1], [0, 0]]}
CTL = {"x": [[0, 0], [1, 1], [-2, -1], [1, 2], [0, 0]],
       "v": [[0, 0], [2, 3], [-1, -2], [1, 1], [0, 0]],
       "a": [[0, 0], [3, -4], [-1, 2], [2, 1], [0, 0]],
       # damper in story 1 and in story 2: force, and stroke/velocity = drift / drift velocity
       "f": [[0, 0], [4, -2], [-6, 3], [2, 1], [0, 0]]}


def frac_normed(values):
    """||y||^2 by the trapezoid rule on TH, exactly."""
    total = sum(Fraction(values[k] ** 2 + values[k + 1] ** 2, 2) * (TH[k + 1] - TH[k]) for k in range(len(TH) - 1))
    return total / (TH[-1] - TH[0])


def story(hist, k, j):
    return hist[k][0] if j == 1 else hist[k][1] - hist[k][0]


def response(h, dampers):
    arr = {k: np.array(v, dtype=float) for k, v in h.items()}
    kw = {}
    if dampers:
        kw = dict(damper_force_N=arr["f"],
                  damper_velocity_m_per_s=np.column_stack([[story(h["v"], k, j) for k in range(5)] for j in (1, 2)]),
                  damper_stroke_m=np.column_stack([[story(h["x"], k, j) for k in range(5)] for j in (1, 2)]),
                  damper_names=("damper_1", "damper_2"))
    return metrics.Response.from_floor_histories(np.array(TH, dtype=float), arr["x"], arr["v"], arr["a"],
                                                 tuple(float(m) for m in MASS), **kw)


def test_every_criterion_by_hand_two_floors_two_dampers():
    j = metrics.benchmark_criteria(response(CTL, True), response(UNC, False))
    n_t = len(TH)

    def drifts(h):
        return [[story(h["x"], k, s) for s in (1, 2)] for k in range(n_t)]

    def peak(rows):
        return max(abs(v) for row in rows for v in row)

    def col(rows, i):
        return [row[i] for row in rows]

    def shear(h):
        return [MASS[0] * h["a"][k][0] + MASS[1] * h["a"][k][1] for k in range(n_t)]

    dc, du = drifts(CTL), drifts(UNC)
    want = {
        "J1": Fraction(peak(dc), peak(du)),
        "J2": Fraction(peak(CTL["a"]), peak(UNC["a"])),
        "J3": max(abs(v) for v in shear(CTL)) / max(abs(v) for v in shear(UNC)),
        # normed values compared as squares, then rooted once
        "J4": math.sqrt(max(frac_normed(col(dc, i)) for i in (0, 1)) / max(frac_normed(col(du, i)) for i in (0, 1))),
        "J5": math.sqrt(max(frac_normed(col(CTL["a"], i)) for i in (0, 1))
                        / max(frac_normed(col(UNC["a"], i)) for i in (0, 1))),
        "J6": math.sqrt(frac_normed(shear(CTL)) / frac_normed(shear(UNC))),
    }
    weight = float(sum(MASS)) * G
    x_max, xdot_max = peak(UNC["x"]), peak(UNC["v"])  # 5 m and 8 m/s
    power = [sum(CTL["f"][k][l] * story(CTL["v"], k, l + 1) for l in (0, 1)) for k in range(n_t)]  # summed over devices
    stroke = [[story(CTL["x"], k, s) for s in (1, 2)] for k in range(n_t)]
    want["J11"] = peak(CTL["f"]) / weight  # 6 N, the larger device
    want["J12"] = Fraction(peak(stroke), x_max)
    want["J13"] = max(abs(p) for p in power) / (xdot_max * weight)
    want["J14"] = math.sqrt(frac_normed(power)) / (xdot_max * weight)
    assert list(j) == list(metrics.CRITERIA)
    for key, value in want.items():
        assert j[key] == pytest.approx(float(value), rel=1e-12), key  # rounding of a few float operations
    # the sum over the devices is not the largest device: the two differ here
    single = [max(abs(CTL["f"][k][l] * story(CTL["v"], k, l + 1)) for l in (0, 1)) for k in range(n_t)]
    assert max(abs(p) for p in power) != max(single)


# ---------------------------------------------------------------------------------------------
# The damper instances of a result, and response_of
# ---------------------------------------------------------------------------------------------


def test_damper_story_and_instances_in():
    assert metrics.damper_story("damper_12") == 12
    assert metrics.damper_story("damper", single_story=3) == 3
    with pytest.raises(ValueError, match=r"damper instance 'damper_x'"):
        metrics.damper_story("damper_x")
    cols = ["structure.drift[1]", "damper_1.force", "damper_3.force", "controller_3.voltage"]
    assert metrics.damper_instances_in(cols, ("damper_1", "damper_3")) == [("damper_1", 1), ("damper_3", 3)]
    assert metrics.damper_instances_in(cols) == []  # the default ("damper",): no such column
    assert metrics.damper_instances_in(["damper.force"], single_story=2) == [("damper", 2)]


def fake_result(n, dampers):
    """A CoSimResult of n floors: displacement i*sin, velocity i*cos, with forces per damper."""
    cols, data = [], []
    for name, scale in (("displacement", 1e-3), ("velocity", 1e-2), ("absolute_acceleration", 1.0), ("drift", 1e-3)):
        for i in range(1, n + 1):
            cols.append(f"structure.{name}[{i}]")
            data.append(scale * (i * i if name != "drift" else 2 * i - 1) * (C if name == "velocity" else S))
    for k, name in enumerate(dampers):
        cols.append(f"{name}.force")
        data.append((k + 1) * 100.0 * S)
    return CoSimResult(T, cols, np.column_stack(data), np.zeros(T.size, dtype=np.int64), {})


def test_response_of_two_dampers_takes_the_drift_of_each_story():
    base = sc.Scenario().replace(structure={"stories": 4})
    s = SimpleNamespace(structure=base.structure, damper=SimpleNamespace(enabled=True, stories=(1, 3)))
    r = ex.response_of(fake_result(4, ["damper_1", "damper_3"]), s)
    assert r.damper_names == ("damper_1", "damper_3")
    # displacement i^2 1e-3 sin: story 1 drift 1e-3 sin, story 3 drift (9 - 4) 1e-3 sin
    # (9e-3 sin - 4e-3 sin against 5e-3 sin: a difference of rounded products, a few ulps)
    np.testing.assert_allclose(r.damper_stroke_m, np.column_stack([1e-3 * S, 5e-3 * S]), rtol=1e-14, atol=0)
    np.testing.assert_allclose(r.damper_velocity_m_per_s, np.column_stack([1e-2 * C, 5e-2 * C]), rtol=1e-14,
                               atol=1e-18)
    np.testing.assert_array_equal(r.damper_force_N[:, 1], 200.0 * S)


def test_response_of_one_damper_is_todays():
    s = sc.Scenario()
    res = fake_result(3, ["damper"])
    r = ex.response_of(res, s)
    assert r.damper_names == ("damper",) and r.damper_force_N.shape == (T.size,)
    np.testing.assert_array_equal(r.damper_velocity_m_per_s, res["structure.velocity[1]"])
    np.testing.assert_array_equal(r.damper_stroke_m, res["structure.displacement[1]"])
    r0 = ex.response_of(res, s.replace(damper={"enabled": False}))
    assert not r0.has_damper


# ---------------------------------------------------------------------------------------------
# A 20-floor result through the compare tables and figures
# ---------------------------------------------------------------------------------------------

N20 = 20
DAMPERS20 = ("damper_1", "damper_2", "damper_3", "damper_4")
CASES20 = (("uncontrolled", "uncontrolled", 1.0), ("passive-1V", "passive-on 1.0 V", 0.6),
           ("clipped-optimal", "clipped-optimal", 0.45), ("modulated-homogeneous-friction",
                                                           "modulated homogeneous friction", 0.5))


def cases20():
    out = []
    unc = floors_response(N20, masses=(1e5,) * N20)
    for motion in ("El Centro", "random"):
        for key, label, scale in CASES20:
            if key == "uncontrolled":
                r = unc
            else:
                d = len(DAMPERS20)
                f = np.outer(S, 1e4 * scale * np.arange(1, d + 1))
                r = floors_response(N20, scale, (f, np.outer(C, 0.1 * np.ones(d)), np.outer(S, 0.01 * np.ones(d))),
                                    DAMPERS20, masses=(1e5,) * N20)
            out.append(ex.CaseResult(key, label, motion, metrics.summary(r), metrics.benchmark_criteria(r, unc),
                                     None, r))
    return out


def png_size(path):
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def test_twenty_floor_table_one_row_per_case_within_the_width():
    cases = cases20()
    header, rows = ex._table_rows(cases, N20)
    assert len(rows) == len(cases)  # one row per case, whatever N
    assert all(len(r) == len(header) for r in rows)
    text = ex.format_table(header, rows)
    assert max(len(line) for line in text.splitlines()) <= ex.TABLE_MAX_WIDTH
    # the same columns at 50 floors: the width does not grow with N
    assert ex._table_rows(cases, 50)[0] == header
    # the largest over the floors and where: floor 20 has the largest amplitude (20 m/s2 uncontrolled)
    assert rows[0][2] == "20.000 (20)"
    assert ex.markdown_table(header, rows).count("\n") == len(rows) + 1
    fh, fr = ex._floor_rows(cases)
    assert len(fr) == N20 * len(cases) and all(len(r) == len(fh) for r in fr)
    assert float(fr[N20 - 1][3]) == pytest.approx(20.0, rel=1e-6)  # floor 20 of the first case, 6 digits
    dh, dr = ex._damper_rows(cases)
    assert len(dr) == len(DAMPERS20) * (len(cases) - 2)  # not the two uncontrolled runs
    assert [r[2] for r in dr[:4]] == list(DAMPERS20)


def test_three_floor_table_keeps_todays_columns():
    r = floors_response(3)
    case = ex.CaseResult("uncontrolled", "uncontrolled", "El Centro", metrics.summary(r),
                         metrics.benchmark_criteria(r, r), None, r)
    header, rows = ex._table_rows([case], 3)
    assert header == (["motion", "strategy", "peak a1 [m/s2]", "peak a2 [m/s2]", "peak a3 [m/s2]", "rms a1 [m/s2]",
                       "rms a2 [m/s2]", "rms a3 [m/s2]", "peak drift [mm]", "peak force [N]"]
                      + list(metrics.CRITERIA))
    assert rows[0][2:5] == ["1.000", "2.000", "3.000"]


def test_twenty_floor_figures_are_written_readable_sizes(tmp_path):
    files = ex._compare_figures(cases20(), tmp_path, N20)
    names = {p.name for p in files}
    for slug in ("elcentro", "random"):
        assert f"profiles_{slug}.png" in names and f"accelerations_{slug}.png" in names
        assert f"fig5_{slug}.png" not in names  # 20 floors x 4 strategies of bars: left out
        for d in DAMPERS20:
            assert f"force_velocity_{slug}_{d}.png" in names
    w, h = figures.profiles_size_in(N20)
    assert png_size(tmp_path / "profiles_elcentro.png") == (round(w * figures.DPI), round(h * figures.DPI))
    # four floors of time histories, not twenty
    w, h = figures.time_histories_size_in(4)
    assert png_size(tmp_path / "accelerations_random.png") == (round(w * figures.DPI), round(h * figures.DPI))
    assert ex.shown_floors(N20) == [1, 7, 14, 20]
    assert ex.shown_floors(3) == [1, 2, 3]


def test_floor_profiles_and_chosen_floors_bad_input(tmp_path):
    summ = {c.label: c.summary for c in cases20()[:2]}
    with pytest.raises(ValueError, match=r"results\['x'\] has no 'peak_drift_m'"):
        figures.floor_profiles({"x": {"peak_abs_accel_m_per_s2": [1.0], "rms_abs_accel_m_per_s2": [1.0]}},
                               tmp_path / "p.png", "t")
    bad = {**summ, "short": {**summ["uncontrolled"], "peak_drift_m": [1.0] * 3}}
    with pytest.raises(ValueError, match=r"has 3 floors: must have 20"):
        figures.floor_profiles(bad, tmp_path / "p.png", "t")
    with pytest.raises(ValueError, match=r"floors = \[0, 2\]: must be distinct floors between 1 and 3"):
        figures.time_histories(T, {"a": np.zeros((T.size, 3))}, tmp_path / "h.png", "t", "y", floors=[0, 2])


def test_parameter_figure_of_a_controller_of_several_leaves_out_the_zero_entries(tmp_path):
    from fmus.controller.mr_controller_fmu import DAMPER_NAMES

    cols = [f"controller_3.damper_estimate.{n}" for n in DAMPER_NAMES]
    data = [1.0 + 0.1 * k + 0.01 * S for k in range(len(DAMPER_NAMES))]
    # 2N+1 = 9 structure estimates of a 4-floor building, four of them 0 (nominal 0: fixed)
    for i in range(1, 10):
        cols.append(f"controller_3.structure_estimate[{i}]")
        data.append(np.zeros(T.size) if i in (3, 4, 7, 8) else (1e5 * i) * (1.0 + 0.05 * S))
    res = CoSimResult(T, cols, np.column_stack(data), np.zeros(T.size, dtype=np.int64), {})
    path = ex.parameter_figure(res, tmp_path / "p.png", "t")
    assert png_size(path)[0] > 0
    # an entry that starts at 0 cannot be drawn as a ratio to its initial value: it must be left out
    with pytest.raises(ValueError, match=r"initial value is 0.0"):
        figures.parameter_convergence(T, {"structure.theta_S[3]": np.zeros(T.size)}, None, tmp_path / "q.png")
