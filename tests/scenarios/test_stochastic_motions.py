"""The Rezaeian & Der Kiureghian stochastic ground motions (cosim/scenarios/stochastic_motions.py), each
property against something computed another way: quadrature of the envelope, the spectral theory
of the filter, closed-form responses, the scenario and ensemble checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid, quad
from scipy.optimize import brentq

from cosim.studies import ensemble as ens
from cosim.scenarios import ground_motions as gm
from cosim.scenarios import scenario as sc
from cosim.scenarios import stochastic_motions as sm

G = gm.STANDARD_GRAVITY_M_PER_S2
# a prototype-scale motion: Ia, D5-95, t_mid, f_mid, f', zeta_f (short, so that many seeds are quick)
IA, D595, TMID, FMID, SLOPE, ZETA = 0.5, 8.0, 6.0, 4.0, -0.1, 0.3
DURATION, DT = 20.0, 0.01


def _motion(seed, f_c_hz=0.0, **kw):
    args = dict(duration_s=DURATION, dt_s=DT, arias_m_per_s=IA, d5_95_s=D595, t_mid_s=TMID, f_mid_hz=FMID,
                f_slope_hz_per_s=SLOPE, zeta_f=ZETA, f_c_hz=f_c_hz, seed=seed)
    args.update(kw)
    return sm.rezaeian_der_kiureghian(**args)


@pytest.mark.parametrize("ia, d, tm", [(0.5, 8.0, 6.0), (2.0, 30.0, 12.0), (0.01, 3.0, 10.0), (1.0, 20.0, 5.0)])
def test_envelope_matches_its_definitions_by_quadrature(ia, d, tm):
    """Ia, D5-95 and t_mid of the envelope, recomputed by adaptive quadrature of q^2 (not through
    the incomplete gamma function the module uses): quad's error estimate is below 1e-10 here, the
    root finder's xtol 1e-12 s; 1e-7 leaves room for both."""
    q = sm.modulating_function(ia, d, tm)
    total = quad(lambda t: float(q(t)) ** 2, 0.0, np.inf, limit=500, epsabs=0.0, epsrel=1e-12)[0]
    assert math.pi / (2 * G) * total == pytest.approx(ia, rel=1e-7)
    assert q.arias_m_per_s == pytest.approx(ia, rel=1e-12)  # the closed form agrees to round-off

    def time_of(p):
        return brentq(lambda t: quad(lambda s: float(q(s)) ** 2, 0.0, t, limit=500, epsabs=0.0,
                                     epsrel=1e-12)[0] / total - p, 1e-9, 50.0 * (d + tm), xtol=1e-12)

    t05, t45, t95 = (time_of(p) for p in (0.05, 0.45, 0.95))
    assert t95 - t05 == pytest.approx(d, rel=1e-7)
    assert t45 == pytest.approx(tm, rel=1e-7)
    assert q.alpha2 > 1.0 and float(q(0.0)) == 0.0  # the envelope starts at rest


def test_discrete_envelope_energy_is_the_truncated_integral():
    """sum q(t_k)^2 dt on the record's grid against the closed form times the fraction inside the
    record: the rectangle rule of a smooth function that starts at 0 is exact to O(dt^2) (here
    dt^2 q''-terms ~ 1e-5 of the total at most; measured 4e-7)."""
    q = sm.modulating_function(IA, D595, TMID)
    t = np.arange(int(round(DURATION / DT)) + 1) * DT
    discrete = sm.arias_intensity(q(t), DT)
    assert discrete == pytest.approx(IA * float(q.arias_fraction(DURATION)), rel=1e-5)


def test_expected_arias_intensity_over_seeds():
    """The mean over 40 seeds of the record's Arias intensity over its expectation
    pi/(2g) sum q_k^2 dt (unit-variance noise: E[a_k^2] = q_k^2 exactly): within 4 standard errors
    of 1, the standard error from the seeds' own spread (a false failure has probability 6e-5).
    Measured: 0.991, standard error 0.018."""
    q = sm.modulating_function(IA, D595, TMID)
    t = np.arange(int(round(DURATION / DT)) + 1) * DT
    expected = sm.arias_intensity(q(t), DT)
    ratios = np.array([sm.arias_intensity(_motion(s).accel_m_per_s2, DT) / expected for s in range(40)])
    se = ratios.std(ddof=1) / math.sqrt(ratios.size)
    assert abs(ratios.mean() - 1.0) < 4 * se
    assert 0.05 < ratios.std(ddof=1) < 0.5  # a random quantity: neither constant nor wild


def test_high_pass_removes_the_energy_the_spectra_predict():
    """With the 0.2 Hz high-pass: the mean Arias ratio over 40 seeds against the slowly-varying
    spectral prediction sum_k w_k int |H_k|^2 |HP|^2 / int |H_k|^2, w_k = q_k^2 / sum q^2, with
    ``H_k = w_k^2 / (w_k^2 - w^2 + 2 i zeta w_k w)`` the filter at t_k and
    ``HP = (i w)^2 / (i w + w_c)^2``: within 4 standard errors (prediction 0.951, measured 0.941,
    standard error 0.017)."""
    q = sm.modulating_function(IA, D595, TMID)
    t = np.arange(int(round(DURATION / DT)) + 1) * DT
    expected = sm.arias_intensity(q(t), DT)
    wc = 2 * math.pi * 0.2

    def kept(f0):
        w0 = 2 * math.pi * f0

        def h2(w):
            return w0 ** 4 / ((w0 ** 2 - w ** 2) ** 2 + (2 * ZETA * w0 * w) ** 2)

        return (quad(lambda w: h2(w) * w ** 4 / (w ** 2 + wc ** 2) ** 2, 0, np.inf, limit=200)[0]
                / quad(h2, 0, np.inf, limit=200)[0])

    tk = t[::50]  # the weights and frequencies vary smoothly: 40 points resolve them
    weights = q(tk) ** 2
    prediction = sum(w * kept(f) for w, f in zip(weights, sm.filter_frequency_hz(tk, TMID, FMID, SLOPE))) / weights.sum()
    ratios = np.array([sm.arias_intensity(_motion(s, f_c_hz=0.2).accel_m_per_s2, DT) / expected for s in range(40)])
    se = ratios.std(ddof=1) / math.sqrt(ratios.size)
    assert abs(ratios.mean() - prediction) < 4 * se
    assert prediction < 0.99  # the filter does remove energy: the comparison can fail


def test_filter_noise_is_unit_variance_at_every_sample():
    """The normalisation makes Var x_k = 1 exactly: over 400 seeds the sample variance at each
    time lies within 5 standard errors (sqrt(2/400) = 0.071 for a chi-square) of 1."""
    n = 400
    pulses = np.array([np.random.default_rng(s).standard_normal(n) for s in range(400)])
    x = sm.filtered_noise(pulses, DT, 2.0, FMID, SLOPE, ZETA)
    np.testing.assert_array_equal(x[3], sm.filtered_noise(pulses[3], DT, 2.0, FMID, SLOPE, ZETA))  # rows alike
    var = (x[:, 1:] ** 2).mean(axis=0)
    assert np.all(np.abs(var - 1.0) < 5 * math.sqrt(2.0 / 400))
    assert np.all(x[:, 0] == 0.0)


def test_predominant_frequency_follows_the_filter_line():
    """Zero-level up-crossings of the unmodulated noise per 5 s window, averaged over 30 seeds,
    against the mean filter frequency f(tau) over the window: for a stationary filter
    ``w^2 / (s^2 + 2 zeta w s + w^2)`` driven by white noise the up-crossing rate is
    sqrt(lambda_2 / lambda_0) / 2 pi = f exactly (Rice), and the drift here (0.1 Hz/s against a
    memory of 1 / (zeta w) <= 0.18 s) shifts it by < 0.02 Hz. Tolerance: 4 standard errors of
    the seeds' spread plus that 0.02 Hz (measured: within 2.6 % in every window, standard
    errors 0.06-0.12 Hz)."""
    n, dt, t_mid = 4001, 0.01, 20.0
    t = np.arange(n) * dt
    edges = np.arange(0.0, 40.0 + 1e-9, 5.0)
    rates = []
    pulses = np.array([np.random.default_rng(s).standard_normal(n) for s in range(30)])
    for x in sm.filtered_noise(pulses, dt, t_mid, 5.0, -0.1, ZETA):
        up = np.flatnonzero((x[:-1] <= 0.0) & (x[1:] > 0.0))
        rates.append(np.histogram(t[up], bins=edges)[0] / 5.0)
    rates = np.array(rates)
    mean_f = sm.filter_frequency_hz(0.5 * (edges[:-1] + edges[1:]), t_mid, 5.0, -0.1)  # linear: mean = middle
    se = rates.std(axis=0, ddof=1) / math.sqrt(rates.shape[0])
    assert np.all(np.abs(rates.mean(axis=0) - mean_f) < 4 * se + 0.02)
    assert mean_f[0] - mean_f[-1] > 10 * se.max()  # the drift is resolved, not lost in the noise


def test_high_pass_is_exact_for_a_ramp():
    """For a(t) = t (exact under the first-order hold) the corrected acceleration is
    L^-1[s^2 / (s + w_c)^2 * 1 / s^2] = t exp(-w_c t): to round-off of the matrix exponential."""
    dt, fc = 0.01, 0.3
    t = np.arange(3001) * dt
    wc = 2 * math.pi * fc
    np.testing.assert_allclose(sm.high_pass(t, dt, fc), t * np.exp(-wc * t), rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_baseline_correction_returns_to_rest(seed):
    """Velocity and displacement (trapezoid integrals of the samples) at the record's end, 45 s, when
    the envelope has fallen to 0.4 % of its peak: with the 0.2 Hz correction both below 3 % of their
    peaks (they are the shaking seen through s / (s + w_c)^2 and 1 / (s + w_c)^2, which forget it
    within a few 1 / w_c = 0.8 s; measured at most 0.7 % and 0.8 % on ten seeds);
    without it the displacement drifts away (its final value is its peak on these seeds: the
    check can fail). A record that ends while the envelope is still 8 % of its peak (30 s here)
    keeps residuals of that order (measured up to 14 %)."""
    args = dict(duration_s=45.0, dt_s=0.01, arias_m_per_s=1.0, d5_95_s=15.0, t_mid_s=10.0, f_mid_hz=5.0,
                f_slope_hz_per_s=-0.1, zeta_f=0.3, seed=seed)
    for fc, corrected in ((0.2, True), (0.0, False)):
        a = sm.rezaeian_der_kiureghian(f_c_hz=fc, **args).accel_m_per_s2
        v = cumulative_trapezoid(a, dx=0.01, initial=0.0)
        d = cumulative_trapezoid(v, dx=0.01, initial=0.0)
        if corrected:
            assert abs(v[-1]) < 0.03 * np.abs(v).max()
            assert abs(d[-1]) < 0.03 * np.abs(d).max()
        else:
            assert abs(d[-1]) > 0.5 * np.abs(d).max()


def test_same_seed_same_motion_other_seed_other_motion():
    a, b, c = _motion(7, f_c_hz=0.2), _motion(7, f_c_hz=0.2), _motion(8, f_c_hz=0.2)
    assert a == b and np.array_equal(a.accel_m_per_s2, b.accel_m_per_s2)
    assert not np.allclose(a.accel_m_per_s2, c.accel_m_per_s2)
    assert a.n_samples == int(round(DURATION / DT)) + 1 and a.dt_s == DT
    assert "seed=7" in a.source and "Rezaeian" in a.source
    # the pulses are default_rng(seed).standard_normal(n), as documented
    n = a.n_samples
    x = sm.filtered_noise(np.random.default_rng(7).standard_normal(n), DT, TMID, FMID, SLOPE, ZETA)
    q = sm.modulating_function(IA, D595, TMID)
    np.testing.assert_array_equal(_motion(7).accel_m_per_s2, q(np.arange(n) * DT) * x)


@pytest.mark.parametrize("change, words", [
    ({"arias_m_per_s": 0.0}, ["arias_m_per_s = 0.0", "> 0"]),
    ({"arias_m_per_s": float("nan")}, ["arias_m_per_s = nan", "finite"]),
    ({"d5_95_s": -1.0}, ["d5_95_s = -1.0", "> 0"]),
    ({"d5_95_s": 40.0, "t_mid_s": 5.0}, ["d5_95_s = 40.0", "t_mid_s = 5.0", "start at zero"]),
    ({"t_mid_s": "six"}, ["t_mid_s = 'six'", "finite number"]),
    ({"duration_s": 9.0}, ["duration_s = 9.0", "t_95"]),
    ({"f_mid_hz": 0.0}, ["f_mid_hz = 0.0", "> 0"]),
    ({"f_slope_hz_per_s": -0.5}, ["f_slope_hz_per_s = -0.5", "stay > 0 Hz"]),
    ({"f_mid_hz": 49.0, "f_slope_hz_per_s": 0.5}, ["f_mid_hz = 49.0", "Nyquist"]),
    ({"zeta_f": 1.0}, ["zeta_f = 1.0", "in (0, 1)"]),
    ({"zeta_f": True}, ["zeta_f = True"]),
    ({"f_c_hz": -0.1}, ["f_c_hz = -0.1", ">= 0"]),
    ({"dt_s": 0.0}, ["dt_s = 0.0", "> 0"]),
    ({"seed": -1}, ["seed = -1", "integer >= 0"]),
    ({"seed": 1.5}, ["seed = 1.5"]),
])
def test_bad_input_is_one_line_naming_parameter_value_and_rule(change, words):
    with pytest.raises(ValueError) as info:
        _motion(**{"seed": 1, **change})
    message = str(info.value)
    assert "\n" not in message
    for w in words:
        assert w in message


# -- scenarios, ensembles --------------------------------------------------------------------
def test_shipped_scenario_is_the_generator_compressed():
    s = sc.load("rezaeian_dk")
    g = s.ground_motion
    m = sc.ground_motion(s)
    raw = sm.rezaeian_der_kiureghian(g.duration_s, g.dt_s, g.arias_m_per_s, g.d5_95_s, g.t_mid_s, g.f_mid_hz,
                                     g.f_slope_hz_per_s, g.zeta_f, g.f_c_hz, g.seed)
    assert m == raw.scaled(time_scale=g.time_scale)
    assert m.dt_s == pytest.approx(1e-3)  # 5 ms compressed five times: the benchmark's step


def test_scenario_pga_and_amplitude_scale_like_a_record(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[ground_motion]\nsource = 'rezaeian-dk'\ndt_s = 0.01\npga_g = 0.3\namplitude_scale = 2.0\n")
    m = sc.ground_motion(sc.load(p))
    assert m.pga_m_per_s2 == pytest.approx(0.6 * G, rel=1e-12)


@pytest.mark.parametrize("lines, words", [
    ("t_mid_s = 0.0", ["t_mid_s = 0.0", "> 0"]),
    ("zeta_f = 1.5", ["zeta_f = 1.5", "in (0, 1)"]),
    ("d5_95_s = 50.0\nt_mid_s = 5.0", ["d5_95_s = 50.0", "start at zero"]),
    ("duration_s = 5.0", ["duration_s = 5.0", "t_95"]),
    ("f_slope_hz_per_s = 'fast'", ["f_slope_hz_per_s = 'fast'", "expected a number"]),
    ("f_c_hz = -1.0", ["f_c_hz = -1.0", ">= 0"]),
])
def test_scenario_errors_name_file_key_value_rule(tmp_path, lines, words):
    p = tmp_path / "bad.toml"
    p.write_text(f"[ground_motion]\nsource = 'rezaeian-dk'\n{lines}\n")
    with pytest.raises(sc.ScenarioError) as info:
        sc.load(p)
    message = str(info.value)
    assert "\n" not in message and str(p) in message and "[ground_motion]" in message
    for w in words:
        assert w in message


def test_ensemble_family_draws_amplitude_and_seed():
    spec = ens.spec_from_dict({"samples": 4, "seed": 3, "strategies": ["passive-1V"], "motion": [
        {"label": "RD", "source": "rezaeian-dk", "duration_s": 30.0, "dt_s": 0.01, "amplitude_scale": [0.5, 1.5],
         "f_mid_hz": 3.0}]})
    fam = spec.motions[0]
    assert (fam.kind, fam.level_key, fam.f_mid_hz) == ("stochastic", "amplitude_scale", 3.0)
    drawn = [ens.sample_parameters(spec, i) for i in range(4)]
    seeds = {d["parameters"]["motion.seed"] for d in drawn}
    assert len(seeds) == 4
    for d in drawn:
        g = d["scenario_changes"]["ground_motion"]
        assert 0.5 <= g["amplitude_scale"] <= 1.5 and g["source"] == "rezaeian-dk" and g["f_mid_hz"] == 3.0
        assert g["seed"] == d["parameters"]["motion.seed"]


@pytest.mark.parametrize("motion, words", [
    ({"rms_m_per_s2": 0.5}, ["rms_m_per_s2", "not used by source = 'rezaeian-dk'"]),
    ({"zeta_f": 2.0}, ["zeta_f = 2.0", "in (0, 1)"]),
    ({"d5_95_s": "long"}, ["d5_95_s = 'long'", "expected a number"]),
    ({}, ["duration_s = 10.0", "t_95 = 19.78 s"]),  # the families' default length is too short for the model's
])
def test_ensemble_family_bad_keys(motion, words):
    with pytest.raises(ens.EnsembleError) as info:
        ens.spec_from_dict({"samples": 1, "motion": [{"label": "RD", "source": "rezaeian-dk", "dt_s": 0.01,
                                                      **motion}]}, origin="spec.toml")
    message = str(info.value)
    assert "\n" not in message and "spec.toml" in message
    for w in words:
        assert w in message


def test_noise_family_refuses_the_model_keys():
    with pytest.raises(ens.EnsembleError, match="f_mid_hz.*not used by source = 'band-limited'"):
        ens.spec_from_dict({"samples": 1, "motion": [{"label": "n", "source": "band-limited", "f_mid_hz": 3.0}]})


def test_study_spec_takes_the_model_as_a_motion():
    from cosim.studies import tune

    def spec(test_motion):
        return tune.study_from_dict({
            "strategies": ["passive"], "train": [{"label": "E", "source": "elcentro"}],
            "validation": [{"label": "b", "source": "band-limited", "duration_s": 2.0}], "test": [test_motion],
            "space": {"passive": {"passive_voltage": [0.0, 2.25, "linear"]}}}, origin="s.toml")

    motion = {"label": "RD seed 9", "source": "rezaeian-dk", "dt_s": 0.01, "seed": 9}
    assert spec(motion).test == (("RD seed 9", {k: v for k, v in motion.items() if k != "label"}),)
    with pytest.raises(tune.StudyError, match=r"s\.toml \[\[test\]\] 1.*zeta_f = 0\.0: must be finite and in \(0, 1\)"):
        spec({**motion, "zeta_f": 0.0})
