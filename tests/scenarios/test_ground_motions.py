"""Tests of cosim.scenarios.ground_motions: readers, the shipped El Centro records, sampling, generators.

Independent references used here: the published record properties of DESIGN.md section 6
(NPTS, DT and PGA of each digitisation), numpy's ``np.interp`` for the linear interpolation,
the closed-form Kanai-Tajimi |H(j omega)|^2 (folded at Nyquist) and its closed-form stationary
variance, the continuous Lyapunov equation, direct quadrature of the noise covariance, numpy's
n-point FFTs for the band-limited filter (and its kernel), a search for 5-smooth lengths, and an
explicit state recurrence.
"""

import math
import re

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

from cosim.scenarios.ground_motions import (
    STANDARD_GRAVITY_M_PER_S2,
    GroundMotion,
    GroundMotionError,
    GroundMotionFileNotFoundError,
    band_limited_white_noise,
    band_pass_kernel,
    elcentro,
    kanai_tajimi,
    kanai_tajimi_discrete_model,
    kanai_tajimi_state_space,
    next_fast_length,
    read_at2,
    read_csv,
)

G = STANDARD_GRAVITY_M_PER_S2


def _shipped(name):
    import importlib.resources

    return importlib.resources.files("cosim").joinpath("data", "ground_motions", name)


AT2_TEXT = _shipped("RSN6_IMPVALL.I_I-ELC180-hor1.AT2").read_text()
CSV_TEXT = _shipped("elcentro_chopra.csv").read_text()


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


# ---------------------------------------------------------------------------------------------
# The shipped records against their published properties (DESIGN.md section 6)
# ---------------------------------------------------------------------------------------------


def test_at2_reader_on_shipped_peer_record():
    gm = read_at2(_shipped("RSN6_IMPVALL.I_I-ELC180-hor1.AT2"))
    assert gm.n_samples == 5372  # NPTS of the header and of PEER's flatfile
    assert gm.dt_s == 0.01  # ".0100" parses to the same double as 0.01
    # Published PGA 0.2808 g is rounded to 4 digits: half a unit of the last digit.
    assert abs(gm.pga_m_per_s2 / G - 0.2808) <= 0.5e-4
    assert gm.name == "Imperial Valley-02, 5/19/1940, El Centro Array #9, 180"
    # g converted once with the named constant: first value of the file times g_n, exactly.
    first_token = AT2_TEXT.splitlines()[4].split()[0]
    assert gm.accel_m_per_s2[0] == float(first_token) * G
    assert gm.duration_s == pytest.approx(5371 * 0.01, rel=1e-12)  # (n-1) dt, round-off only


def test_elcentro_peer_is_the_at2_file():
    via_reader = read_at2(_shipped("RSN6_IMPVALL.I_I-ELC180-hor1.AT2"))
    gm = elcentro("peer")
    assert np.array_equal(gm.accel_m_per_s2, via_reader.accel_m_per_s2)
    assert "Ancheta" in gm.source  # PEER asks users to cite Ancheta et al. 2014


def test_csv_elcentro_chopra():
    gm = elcentro("chopra")
    assert gm.n_samples == 1560  # 1559 points + the leading 0
    assert gm.accel_m_per_s2[0] == 0.0
    assert gm.dt_s == pytest.approx(0.02, rel=1e-12)  # (31.18 - 0) / 1559, round-off only
    # Published PGA 0.3188 g, rounded to 4 digits: half a unit of the last digit.
    assert abs(gm.pga_m_per_s2 / G - 0.3188) <= 0.5e-4
    assert gm is elcentro()  # default source; cached, which is safe as the motion is immutable


def test_two_digitisations_of_el_centro_agree_roughly():
    """Same station and component, different digitisation and processing.

    Loose on purpose: the Chopra/Penzien version is an older hand digitisation resampled at
    0.02 s; PEER re-digitised, baseline-corrected and band-pass filtered it, which lowers the
    peak (published 0.3188 g vs 0.2808 g, 13.5 % apart). What must agree is what identifies the
    record: the strong pulse near 2 s with the same polarity and a similar size. A wrong record
    or a misread time step (factor 2) would move the peak time by more than 1 s.
    """
    chopra, peer = elcentro("chopra"), elcentro("peer")
    assert abs(chopra.pga_m_per_s2 / peer.pga_m_per_s2 - 1.0) < 0.15  # processing, see above
    k_c = int(np.argmax(np.abs(chopra.accel_m_per_s2)))
    k_p = int(np.argmax(np.abs(peer.accel_m_per_s2)))
    assert abs(chopra.times_s[k_c] - peer.times_s[k_p]) < 0.25  # s; triggers differ slightly
    assert np.sign(chopra.accel_m_per_s2[k_c]) == np.sign(peer.accel_m_per_s2[k_p])


def test_elcentro_usgs_as_recorded():
    """The USGS digitisation (provenance row of cosim/data/ground_motions/README.md): the file's
    sha256, 5375 samples at 0.01 s, PGA 0.3487 g (4 digits: half a unit of the last), the peak
    at 2.12 s; the same record as Chopra's with the opposite polarity (correlation -0.53 at zero
    lag on a common 0.01 s grid; a wrong record correlates near 0, a misread step shifts the peak)."""
    import hashlib

    data = _shipped("elcentro_NS_usgs.dat").read_bytes()
    assert hashlib.sha256(data).hexdigest() == "42d5786a9586c780cf7d54f0e0e3235d491c6580bdd472db5209105421cd2350"
    gm = elcentro("usgs")
    assert gm.n_samples == 5375 and gm.dt_s == pytest.approx(0.01, rel=1e-9)
    assert abs(gm.pga_m_per_s2 / G - 0.3487) <= 0.5e-4
    k = int(np.argmax(np.abs(gm.accel_m_per_s2)))
    assert gm.times_s[k] == pytest.approx(2.12) and gm.accel_m_per_s2[k] > 0
    a, b = elcentro("chopra").on_grid(0.01, 29.99), gm.on_grid(0.01, 29.99)
    assert np.corrcoef(a, b)[0, 1] < -0.5


def test_elcentro_unknown_source():
    with pytest.raises(ValueError, match=r"source = 'nope': must be one of 'chopra', 'peer', 'usgs'"):
        elcentro("nope")


# ---------------------------------------------------------------------------------------------
# GroundMotion: scaling and sampling
# ---------------------------------------------------------------------------------------------


def test_scaled_keeps_samples_and_divides_dt():
    gm = elcentro()
    fast = gm.scaled(time_scale=0.2)
    assert np.array_equal(fast.accel_m_per_s2, gm.accel_m_per_s2)  # amplitude x1.0 is exact
    assert fast.dt_s == gm.dt_s * 0.2
    assert fast.duration_s == pytest.approx(gm.duration_s / 5.0, rel=1e-12)  # round-off only
    loud = gm.scaled(amplitude_scale=-2.0)
    assert np.array_equal(loud.accel_m_per_s2, -2.0 * gm.accel_m_per_s2)  # x2: exact in binary
    assert loud.dt_s == gm.dt_s
    with pytest.raises(ValueError, match=r"time_scale = 0: must be finite and > 0"):
        gm.scaled(time_scale=0)
    with pytest.raises(ValueError, match=r"amplitude_scale = nan: must be finite"):
        gm.scaled(amplitude_scale=float("nan"))


def test_motion_is_immutable_copy():
    data = np.array([0.0, 1.0, -1.0])
    gm = GroundMotion("x", 0.1, data)
    data[1] = 5.0
    assert gm.accel_m_per_s2[1] == 1.0  # a copy, not a view of the caller's array
    with pytest.raises(ValueError):
        gm.accel_m_per_s2[0] = 1.0  # read-only
    with pytest.raises(AttributeError):
        gm.dt_s = 0.2  # frozen dataclass
    assert gm == GroundMotion("x", 0.1, [0.0, 1.0, -1.0])
    assert hash(gm) == hash(GroundMotion("x", 0.1, [0.0, 1.0, -1.0]))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(dt_s=0.0), r"dt_s = 0.0 s: must be finite and > 0"),
        (dict(dt_s=float("inf")), r"dt_s = inf s: must be finite and > 0"),
        (dict(accel_m_per_s2=[1.0]), r"at least 2 samples"),
        (dict(accel_m_per_s2=[[0.0, 1.0]]), r"must be 1-D"),
        (dict(accel_m_per_s2=[0.0, float("nan")]),
         r"accel_m_per_s2\[1\] = nan m/s\^2: must be finite"),
    ],
)
def test_motion_rejects_bad_fields(kwargs, message):
    fields = dict(name="x", dt_s=0.1, accel_m_per_s2=[0.0, 1.0])
    fields.update(kwargs)
    with pytest.raises(ValueError, match=message):
        GroundMotion(**fields)


def test_on_grid_exact_at_samples_and_linear_between():
    gm = elcentro().scaled(time_scale=0.2)  # dt 0.004 s, the default benchmark input
    h = 0.001
    grid = gm.on_grid(h)
    assert grid.size == 6237  # floor(6.236 s / 1 ms) + 1
    # Commensurate grid: every 4th point is a record sample, exactly (not just to round-off).
    assert np.array_equal(grid[::4], gm.accel_m_per_s2)
    # Between samples: linear interpolation, compared with numpy's independent implementation.
    # 1e-12 of the PGA: the two formulas round differently, at the 1e-16 level per operation.
    ref = np.interp(np.arange(grid.size) * h, gm.times_s, gm.accel_m_per_s2, left=0.0, right=0.0)
    assert np.max(np.abs(grid - ref)) <= 1e-12 * gm.pga_m_per_s2
    # Same step as the record: the samples themselves.
    assert np.array_equal(gm.on_grid(gm.dt_s), gm.accel_m_per_s2)


def test_on_grid_incommensurate_and_beyond_the_record():
    gm = elcentro("peer")
    h = 0.0073  # not a divisor of 0.01 s
    grid = gm.on_grid(h, duration_s=60.0)
    assert grid.size == math.floor(60.0 / h) + 1
    t = np.arange(grid.size) * h
    ref = np.interp(t, gm.times_s, gm.accel_m_per_s2, left=0.0, right=0.0)
    assert np.max(np.abs(grid - ref)) <= 1e-12 * gm.pga_m_per_s2  # round-off, see above
    assert np.all(grid[t > gm.duration_s + 1e-9] == 0.0)  # ground at rest after the record
    assert np.any(grid[t > gm.duration_s - 1.0] != 0.0)  # but not zeroed early
    with pytest.raises(ValueError, match=r"dt_s = -0.001 s: must be finite and > 0"):
        gm.on_grid(-0.001)
    with pytest.raises(ValueError, match=r"duration_s = -1.0 s: must be finite and >= 0"):
        gm.on_grid(0.001, duration_s=-1.0)


def test_at_scalar_equals_vector_and_zero_outside():
    gm = elcentro()
    rng = np.random.default_rng(7)
    t = rng.uniform(-1.0, gm.duration_s + 1.0, 200)
    vec = gm.at(t)
    scal = np.array([gm.at(float(x)) for x in t])
    assert np.array_equal(vec, scal)  # same formula, same IEEE operations: same bits
    ref = np.interp(t, gm.times_s, gm.accel_m_per_s2, left=0.0, right=0.0)
    assert np.max(np.abs(vec - ref)) <= 1e-12 * gm.pga_m_per_s2  # round-off, see above
    assert gm.at(-1e-6) == 0.0
    assert gm.at(gm.duration_s + 1e-6) == 0.0
    assert gm.at(gm.duration_s) == gm.accel_m_per_s2[-1]
    assert gm.at(7 * gm.dt_s) == gm.accel_m_per_s2[7]
    assert isinstance(gm.at(0.5), float)
    with pytest.raises(ValueError, match=r"t_s = nan s: must be finite"):
        gm.at(float("nan"))


# ---------------------------------------------------------------------------------------------
# Readers: other valid files and malformed files
# ---------------------------------------------------------------------------------------------


def test_csv_units_header_and_layouts(tmp_path):
    rows = "0.0,0.0\n0.01,150.0\n0.02,-50.0\n"
    with_header = read_csv(_write(tmp_path, "a.csv", "time,acc (cm/s2)\n" + rows), units="cm/s2")
    without = read_csv(_write(tmp_path, "b.csv", rows), units="cm/s2")
    expected = np.array([0.0, 150.0, -50.0]) * 0.01  # 1 cm/s^2 = 0.01 m/s^2
    assert np.array_equal(with_header.accel_m_per_s2, expected)
    assert np.array_equal(without.accel_m_per_s2, expected)
    assert with_header.dt_s == pytest.approx(0.01, rel=1e-12)  # round-off of (0.02 - 0)/2
    si = read_csv(_write(tmp_path, "c.txt", "# comment\n1.0 0.5\n1.5 -0.5\n2.0 0.25\n"),
                  units="m/s2")
    assert np.array_equal(si.accel_m_per_s2, [0.5, -0.5, 0.25])
    assert si.dt_s == 0.5  # re-based: the first row is t = 0
    only_accel = read_csv(_write(tmp_path, "d.csv", "0.1\n0.2\n"), time_column=False, dt_s=0.005)
    assert np.array_equal(only_accel.accel_m_per_s2, np.array([0.1, 0.2]) * G)
    assert only_accel.dt_s == 0.005


def test_csv_bad_arguments(tmp_path):
    p = _write(tmp_path, "a.csv", "0,0\n0.1,1\n")
    with pytest.raises(ValueError, match=r"units = 'gal': must be one of 'g', 'm/s2', 'cm/s2'"):
        read_csv(p, units="gal")
    with pytest.raises(ValueError, match=r"dt_s = None: required"):
        read_csv(p, time_column=False)
    with pytest.raises(ValueError, match=r"dt_s = 0.1: only allowed with time_column=False"):
        read_csv(p, dt_s=0.1)


def _at2_lines():
    return AT2_TEXT.splitlines()


def _check_error(excinfo, path, line, *fragments):
    msg = str(excinfo.value)
    prefix = f"{path}:{line}: " if line is not None else f"{path}: "
    assert msg.startswith(prefix)
    assert "; expected " in msg
    for fragment in fragments:
        assert re.search(fragment, msg)
    assert excinfo.value.line == line


def test_at2_non_numeric_value(tmp_path):
    lines = _at2_lines()
    lines[9] = lines[9].replace(lines[9].split()[2], "abc", 1)  # line 10 of the file
    p = _write(tmp_path, "bad.AT2", "\n".join(lines) + "\n")
    with pytest.raises(GroundMotionError) as excinfo:
        read_at2(p)
    _check_error(excinfo, p, 10, r"non-numeric value 'abc'", r"expected numbers")


def test_at2_non_finite_value(tmp_path):
    lines = _at2_lines()
    lines[6] = "  nan " + lines[6]
    p = _write(tmp_path, "nan.AT2", "\n".join(lines))
    with pytest.raises(GroundMotionError) as excinfo:
        read_at2(p)
    _check_error(excinfo, p, 7, r"'nan' is not finite")


def test_at2_truncated_data(tmp_path):
    lines = _at2_lines()[:-2]  # drop the last two data lines (2 + 5 values): 5365 of 5372
    p = _write(tmp_path, "short.AT2", "\n".join(lines) + "\n")
    with pytest.raises(GroundMotionError) as excinfo:
        read_at2(p)
    _check_error(excinfo, p, len(lines), r"data ends after 5365 values", r"NPTS = 5372 values")


def test_at2_more_values_than_npts(tmp_path):
    lines = _at2_lines()
    lines[3] = lines[3].replace("5372", "5370")
    p = _write(tmp_path, "long.AT2", "\n".join(lines))
    with pytest.raises(GroundMotionError) as excinfo:
        read_at2(p)
    # value 5371 is the 1st of the last line (1074 full lines of 5, then 2): line 4 + 1075
    _check_error(excinfo, p, 1079, r"more values than NPTS = 5370")


@pytest.mark.parametrize(
    "line4",
    ["NPTS 5372 DT .0100 SEC", "NPTS=   5372, DT=   abc SEC", "NPTS=   5372, DT=   0.0 SEC", ""],
)
def test_at2_bad_npts_dt_line(tmp_path, line4):
    lines = _at2_lines()
    lines[3] = line4
    p = _write(tmp_path, "hdr.AT2", "\n".join(lines))
    with pytest.raises(GroundMotionError) as excinfo:
        read_at2(p)
    _check_error(excinfo, p, 4, r"NPTS|DT")


def test_at2_old_npts_dt_form_is_accepted(tmp_path):
    lines = _at2_lines()
    lines[3] = "  5372    .0100    NPTS, DT"  # NGA-West1 layout
    gm = read_at2(_write(tmp_path, "old.AT2", "\n".join(lines)))
    assert gm.n_samples == 5372 and gm.dt_s == 0.01


def test_at2_units_not_g(tmp_path):
    lines = _at2_lines()
    lines[2] = "ACCELERATION TIME SERIES IN UNITS OF GAL"
    p = _write(tmp_path, "gal.AT2", "\n".join(lines))
    with pytest.raises(GroundMotionError) as excinfo:
        read_at2(p)
    _check_error(excinfo, p, 3, r"not acceleration in g", r"UNITS OF G'")


def test_at2_empty_and_short_header(tmp_path):
    p = _write(tmp_path, "empty.AT2", "")
    with pytest.raises(GroundMotionError) as excinfo:
        read_at2(p)
    _check_error(excinfo, p, 1, r"empty file")
    p = _write(tmp_path, "hdr2.AT2", "\n".join(_at2_lines()[:2]))
    with pytest.raises(GroundMotionError) as excinfo:
        read_at2(p)
    _check_error(excinfo, p, 2, r"header ends after 2 line", r"4 header lines")


@pytest.mark.parametrize("reader", [read_at2, read_csv])
def test_missing_file(tmp_path, reader):
    p = tmp_path / "nowhere" / "record.txt"
    with pytest.raises(GroundMotionFileNotFoundError) as excinfo:
        reader(p)
    _check_error(excinfo, p, None, r"no such file")
    assert isinstance(excinfo.value, FileNotFoundError)  # also catchable as the OS error
    assert isinstance(excinfo.value, ValueError)


def test_csv_non_numeric_value(tmp_path):
    lines = CSV_TEXT.splitlines()
    lines[41] = "0.80,0.01x"  # file line 42
    p = _write(tmp_path, "bad.csv", "\n".join(lines))
    with pytest.raises(GroundMotionError) as excinfo:
        read_csv(p)
    _check_error(excinfo, p, 42, r"non-numeric value '0.01x'")


def test_csv_non_finite_value(tmp_path):
    p = _write(tmp_path, "inf.csv", "t,a\n0,0\n0.02,inf\n0.04,0\n")
    with pytest.raises(GroundMotionError) as excinfo:
        read_csv(p)
    _check_error(excinfo, p, 3, r"'inf' is not finite")


def test_csv_missing_sample_non_uniform(tmp_path):
    lines = CSV_TEXT.splitlines()
    del lines[100]  # removes the row of t = 1.98 s; the next row (t = 2.00 s) is file line 101
    p = _write(tmp_path, "gap.csv", "\n".join(lines))
    with pytest.raises(GroundMotionError) as excinfo:
        read_csv(p)
    _check_error(excinfo, p, 101, r"time step 0.04 s", r"non-uniform", r"within 0.1% of a step")


def test_csv_drifting_time_step(tmp_path):
    # every step within 0.1 % of the median (0.075 % apart), but the second half of the
    # record drifts off the fitted grid by ~0.1 steps
    t = np.concatenate([np.arange(500) * 0.02, 499 * 0.02 + np.arange(1, 501) * 0.020015])
    text = "".join(f"{x:.7f},0.0\n" for x in t)
    p = _write(tmp_path, "drift.csv", text)
    with pytest.raises(GroundMotionError) as excinfo:
        read_csv(p)
    assert re.match(rf"{re.escape(str(p))}:\d+: .*off the uniform grid", str(excinfo.value))


def test_csv_rounded_times_are_accepted(tmp_path):
    # dt = 1/300 s printed with 6 decimals: errors up to 5e-7 s = 1.5e-4 of a step, below 0.1 %
    text = "".join(f"{k / 300:.6f},{k}\n" for k in range(400))
    gm = read_csv(_write(tmp_path, "rounded.csv", text), units="m/s2")
    assert gm.dt_s == pytest.approx(1 / 300, rel=1e-6)  # 5e-7 s over 133 s of record


def test_csv_non_increasing_time(tmp_path):
    p = _write(tmp_path, "back.csv", "0,0\n0.02,1\n0.02,2\n0.04,3\n")
    with pytest.raises(GroundMotionError) as excinfo:
        read_csv(p)
    _check_error(excinfo, p, 3, r"not after the previous time", r"strictly increasing")


def test_csv_wrong_column_count(tmp_path):
    p = _write(tmp_path, "cols.csv", "time,acc\n0,0\n0.02,1,5\n")
    with pytest.raises(GroundMotionError) as excinfo:
        read_csv(p)
    _check_error(excinfo, p, 3, r"found 3 column", r"2 columns")


@pytest.mark.parametrize("text, line, what", [
    ("", 1, r"empty file"),
    ("\n\n", 2, r"empty file"),
    ("time,acc (g)\n", 1, r"no data rows after the header"),
    ("time,acc\n0,0\n", 2, r"only 1 data row"),
])
def test_csv_empty(tmp_path, text, line, what):
    p = _write(tmp_path, "e.csv", text)
    with pytest.raises(GroundMotionError) as excinfo:
        read_csv(p)
    _check_error(excinfo, p, line, what)


# ---------------------------------------------------------------------------------------------
# Band-limited white noise
# ---------------------------------------------------------------------------------------------


def test_band_limited_noise_spectrum_rms_and_seed():
    f_low, f_high, rms, dt = 0.5, 20.0, 1.3, 0.01
    gm = band_limited_white_noise(600.0, dt, f_low, f_high, rms, seed=11)
    x = gm.accel_m_per_s2
    assert x.size == 60001
    assert math.sqrt(np.mean(x**2)) == pytest.approx(rms, rel=1e-12)  # scaled exactly
    # Periodogram of the whole record: the FFT filter is ideal on these very bins, so the
    # power outside the band is round-off only: ~(1e-16)^2 of the in-band power per bin;
    # 1e-20 of the total leaves ample margin and still fails for any real leakage.
    power = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(x.size, dt)
    band = (f >= f_low) & (f <= f_high)
    assert power[~band].sum() <= 1e-20 * power.sum()
    # Flat inside the band: each tenth of the band holds ~1170 bins of a chi^2_2 periodogram,
    # relative std 1/sqrt(1170) = 2.9 %; 15 % is 5 sigma.
    chunks = np.array_split(power[band], 10)
    means = np.array([c.mean() for c in chunks])
    assert np.max(np.abs(means / power[band].mean() - 1.0)) < 0.15


def test_band_limited_noise_is_deterministic_per_seed():
    a = band_limited_white_noise(20.0, 0.005, 1.0, 30.0, 0.5, seed=3)
    b = band_limited_white_noise(20.0, 0.005, 1.0, 30.0, 0.5, seed=3)
    c = band_limited_white_noise(20.0, 0.005, 1.0, 30.0, 0.5, seed=4)
    assert np.array_equal(a.accel_m_per_s2, b.accel_m_per_s2)  # bit for bit
    assert not np.array_equal(a.accel_m_per_s2, c.accel_m_per_s2)
    assert np.array_equal(band_limited_white_noise(2.0, 0.01, 1.0, 10.0, 0.0, 1).accel_m_per_s2,
                          np.zeros(201))  # rms 0 is allowed: the ground at rest


def _band_limited_by_n_point_fft(duration_s, dt_s, f_low, f_high, rms, seed):
    """The same definition computed the direct way: numpy's n-point rfft, bins outside the band
    zeroed, n-point irfft, scaled to the RMS (how the generator computed it until it was made
    fast; slow for an n with a large prime factor)."""
    n = int(round(duration_s / dt_s)) + 1
    keep = (np.fft.rfftfreq(n, dt_s) >= f_low) & (np.fft.rfftfreq(n, dt_s) <= f_high)
    spectrum = np.fft.rfft(np.random.default_rng(seed).standard_normal(n))
    spectrum[~keep] = 0.0
    x = np.fft.irfft(spectrum, n)
    return x * (rms / math.sqrt(np.mean(x * x)))


@pytest.mark.parametrize("args", [
    (10.0, 0.001, 0.5, 30.0, 0.5, 1),     # the shipped random scenario, n = 10001 = 73 x 137
    (600.0, 0.01, 0.5, 20.0, 1.3, 11),    # n = 60001
    (4.0, 0.001, 0.0, 500.0, 0.01, 3),    # n = 4001, a prime; the band holds bin 0 (input_noise's band)
    (3.999, 0.001, 0.0, 500.0, 1.0, 5),   # n = 4000, even: the band holds the Nyquist bin
    (20.0, 0.005, 1.0, 30.0, 0.5, 3),
    (0.01, 0.001, 100.0, 300.0, 2.0, 8),  # n = 11: a handful of bins
])
def test_band_limited_noise_equals_the_n_point_fft_filter(args):
    """The fast convolution gives the n-point FFT filter's signal to round-off: two FFT
    algorithms of up to ~1e5 points differ by a few 1e-16 of the peak; 1e-13 leaves margin and
    still fails for one bin too many or too few (a change of order 1e-3 of the peak or more)."""
    got = band_limited_white_noise(*args).accel_m_per_s2
    want = _band_limited_by_n_point_fft(*args)
    assert got.shape == want.shape
    assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))


@pytest.mark.parametrize("n", [2, 3, 4, 7, 10, 11, 100, 101, 4001, 10000])
def test_band_pass_kernel_is_the_inverse_fft_of_the_mask(n):
    """The closed form against numpy's irfft of the 0/1 mask, every kind of band: with and
    without bin 0 and bin n/2, one bin, all bins. Values are of order 1 at most (h[0] is the
    band's share of the bins); 1e-14 absolute is many ulps of margin for an O(n) sum."""
    half = n // 2
    for lo, hi in {(0, half), (0, 0), (half, half), (1, max(1, half // 2)), (0, n // 3), (n // 5, half),
                   (1, half), (min(2, half), min(2, half))}:
        mask = np.zeros(half + 1)
        mask[lo:hi + 1] = 1.0
        assert np.max(np.abs(band_pass_kernel(n, lo, hi) - np.fft.irfft(mask, n))) <= 1e-14, (n, lo, hi)


def test_band_pass_kernel_and_fast_length_bad_arguments():
    with pytest.raises(ValueError, match=r"j_low = 3, j_high = 2: must have 0 <= j_low <= j_high <= n // 2 = 5"):
        band_pass_kernel(10, 3, 2)
    with pytest.raises(ValueError, match=r"n = 1: must be an integer >= 2"):
        band_pass_kernel(1, 0, 0)
    with pytest.raises(ValueError, match=r"target = 0: must be an integer >= 1"):
        next_fast_length(0)


def test_next_fast_length_is_the_next_5_smooth_number():
    """Against a search upwards for the first integer whose only prime factors are 2, 3 and 5."""
    def smooth(x):
        for p in (2, 3, 5):
            while x % p == 0:
                x //= p
        return x == 1

    for target in list(range(1, 3000)) + [1200001, 7200001, 12345679]:
        want = target
        while not smooth(want):
            want += 1
        assert next_fast_length(target) == want, target


@pytest.mark.parametrize("args, message", [
    ((10.0, 0.0, 1.0, 20.0, 1.0, 1), r"dt_s = 0.0 s: must be finite and > 0"),
    ((10.0, 0.01, 1.0, 20.0, -1.0, 1), r"rms_m_per_s2 = -1.0 m/s\^2: must be finite and >= 0"),
    ((10.0, 0.01, 20.0, 20.0, 1.0, 1),
     r"f_low_hz = 20.0 Hz, f_high_hz = 20.0 Hz: must have f_low_hz < f_high_hz"),
    ((10.0, 0.01, 1.0, 60.0, 1.0, 1),
     r"f_high_hz = 60.0 Hz: must be <= the Nyquist frequency 1/\(2 dt_s\) = 50 Hz"),
    ((10.0, 0.01, -1.0, 20.0, 1.0, 1), r"f_low_hz = -1.0 Hz: must be finite and >= 0"),
    ((10.0, 0.01, 1.01, 1.02, 1.0, 1), r"must contain a frequency bin"),
    ((0.001, 0.01, 1.0, 20.0, 1.0, 1), r"duration_s = 0.001 s: must be >= dt_s"),
    ((10.0, 0.01, 1.0, 20.0, 1.0, -2), r"seed = -2: must be an integer >= 0"),
    ((10.0, 0.01, 1.0, 20.0, 1.0, None), r"seed = None: must be an integer >= 0"),
])
def test_band_limited_noise_bad_arguments(args, message):
    with pytest.raises(ValueError, match=message):
        band_limited_white_noise(*args)


# ---------------------------------------------------------------------------------------------
# Kanai-Tajimi
# ---------------------------------------------------------------------------------------------

OMEGA_G, ZETA_G = 15.6, 0.6  # rad/s; firm soil (Kanai-Tajimi values quoted by Clough & Penzien)


def _kt_h2(omega):
    s = 1j * omega
    return np.abs((2 * ZETA_G * OMEGA_G * s + OMEGA_G**2)
                  / (s**2 + 2 * ZETA_G * OMEGA_G * s + OMEGA_G**2)) ** 2


def _kt_folded(f_hz, dt):
    """Closed-form |H|^2 folded at Nyquist: the spectrum of the sampled continuous process.

    Sum over +-2000 aliases: the tail of |H|^2 falls as 1/omega^2, the truncated rest is below
    1e-6 of the sum.
    """
    m = np.arange(-2000, 2001)[:, None]
    return _kt_h2(2 * np.pi * (np.asarray(f_hz)[None, :] + m / dt)).sum(axis=0)


def test_kanai_tajimi_spectrum_matches_closed_form():
    dt, rms = 0.01, 0.8
    gm = kanai_tajimi(3000.0, dt, OMEGA_G, ZETA_G, rms, seed=5)
    x = gm.accel_m_per_s2
    assert math.sqrt(np.mean(x**2)) == pytest.approx(rms, rel=1e-12)  # scaled exactly
    f, pxx = scipy.signal.welch(x, fs=1.0 / dt, nperseg=512, detrend=False)
    # Model one-sided PSD with the record's power: integral over [0, Nyquist] = rms^2. The
    # folded |H|^2 over [0, Nyquist] integrates to half the integral of |H(j 2 pi f)|^2 over
    # all f, i.e. to var/2 with the closed form var = omega_g (1 + 4 zeta_g^2) / (4 zeta_g).
    folded_integral = OMEGA_G * (1 + 4 * ZETA_G**2) / (8 * ZETA_G)
    model = _kt_folded(f, dt) * (rms**2 / folded_integral)
    edges = [0.25, 0.5, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 40, 50]
    # Tolerance: Welch over 1170 Hann segments (50 % overlap) averaged over each band; the
    # relative std of a band mean is at most ~2.6 % (0.25-0.5 Hz: 1-2 bins), window leakage
    # bias below 1 % on this smooth spectrum; 12 % is > 4.5 sigma. The folding matters: at
    # 40-50 Hz the aliases double the spectrum, so the unfolded |H|^2 would fail there.
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f >= lo) & (f < hi)
        ratio = pxx[sel].mean() / model[sel].mean()
        assert abs(ratio - 1.0) < 0.12


def test_kanai_tajimi_exact_discretisation():
    dt = 0.01
    phi, q_d, c = kanai_tajimi_discrete_model(OMEGA_G, ZETA_G, dt)
    a, b, c_ct = kanai_tajimi_state_space(OMEGA_G, ZETA_G)
    assert np.array_equal(c, c_ct)
    # Phi = expm(A dt); Q_d against direct quadrature of exp(A t) B B^T exp(A^T t).
    assert np.allclose(phi, scipy.linalg.expm(a * dt), rtol=1e-13, atol=0)  # same expm, round-off
    q_quad, _ = scipy.integrate.quad_vec(
        lambda t: scipy.linalg.expm(a * t) @ b @ b.T @ scipy.linalg.expm(a.T * t), 0.0, dt,
        epsabs=0, epsrel=1e-13)
    assert np.allclose(q_d, q_quad, rtol=1e-10, atol=0)  # quadrature tolerance 1e-13 + expm
    # An exact discretisation has the continuous stationary covariance as its own:
    p_disc = scipy.linalg.solve_discrete_lyapunov(phi, q_d)
    p_cont = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
    assert np.allclose(p_disc, p_cont, rtol=1e-9, atol=1e-12 * np.abs(p_cont).max())  # cond(Lyap)
    # and that gives the closed-form variance of the KT acceleration, unit-intensity noise:
    # var(a) = omega_g (1 + 4 zeta_g^2) / (4 zeta_g)
    var_closed = OMEGA_G * (1 + 4 * ZETA_G**2) / (4 * ZETA_G)
    assert (c @ p_disc @ c.T).item() == pytest.approx(var_closed, rel=1e-9)  # as above


def test_kanai_tajimi_equals_state_recurrence():
    """The lfilter form against the plain recurrence x_(k+1) = Phi x_k + L z_k, a_k = C x_k."""
    dt, n, seed = 0.002, 2001, 9
    gm = kanai_tajimi((n - 1) * dt, dt, OMEGA_G, ZETA_G, 1.0, seed)
    phi, q_d, c = kanai_tajimi_discrete_model(OMEGA_G, ZETA_G, dt)
    z = np.random.default_rng(seed).standard_normal((n, 2))  # draw order documented in kanai_tajimi
    eta = z @ np.linalg.cholesky(q_d).T
    x, out = np.zeros(2), np.empty(n)
    for k in range(n):
        out[k] = c[0] @ x
        x = phi @ x + eta[k]
    out *= 1.0 / math.sqrt(np.mean(out**2))
    assert out[0] == 0.0 and gm.accel_m_per_s2[0] == 0.0  # starts at rest
    # lfilter's second-order recursion with poles near z = 1 amplifies round-off by
    # ~1/(omega_g dt)^2 ~ 1e3: 1e-10 of the RMS is far above that and far below any real error.
    assert np.max(np.abs(gm.accel_m_per_s2 - out)) < 1e-10


def test_kanai_tajimi_deterministic_and_bad_arguments():
    a = kanai_tajimi(10.0, 0.01, OMEGA_G, ZETA_G, 1.0, seed=1)
    b = kanai_tajimi(10.0, 0.01, OMEGA_G, ZETA_G, 1.0, seed=1)
    c = kanai_tajimi(10.0, 0.01, OMEGA_G, ZETA_G, 1.0, seed=2)
    assert np.array_equal(a.accel_m_per_s2, b.accel_m_per_s2)  # bit for bit
    assert not np.array_equal(a.accel_m_per_s2, c.accel_m_per_s2)
    for args, message in [
        ((10.0, 0.01, -1.0, 0.6, 1.0, 1),
         r"omega_g_rad_per_s = -1.0 rad/s: must be finite and > 0"),
        ((10.0, 0.01, 400.0, 0.6, 1.0, 1),
         r"omega_g_rad_per_s = 400.0 rad/s: must be below the Nyquist"),
        ((10.0, 0.01, 15.6, 0.0, 1.0, 1), r"zeta_g = 0.0: must be finite and > 0"),
        ((10.0, 0.01, 15.6, 0.6, -0.1, 1), r"rms_m_per_s2 = -0.1 m/s\^2: must be finite and >= 0"),
        ((10.0, -0.01, 15.6, 0.6, 1.0, 1), r"dt_s = -0.01 s: must be finite and > 0"),
        ((10.0, 0.01, 15.6, 0.6, 1.0, 1.5), r"seed = 1.5: must be an integer >= 0"),
    ]:
        with pytest.raises(ValueError, match=message):
            kanai_tajimi(*args)


# -- the further shipped PEER records ---------------------------------------------------------------
@pytest.mark.parametrize("name, npts, dt, pga_g", [
    ("taft1952", 5435, 0.01, 0.1589),
    ("lomaprieta1989", 7930, 0.005, 0.2771),
    ("chichi1999", 18000, 0.005, 0.4473),
    ("northridge1994", 8773, 0.005, 0.9234),
])
def test_shipped_peer_records_match_their_provenance_table(name, npts, dt, pga_g):
    """NPTS, DT and PGA as listed in cosim/data/ground_motions/README.md (from the records'
    source table); the PGA is published to 4 digits: half a unit of the last digit."""
    from cosim.scenarios import ground_motions as gmod

    rec = gmod.record(name)
    assert rec.n_samples == npts
    assert rec.dt_s == dt
    assert abs(rec.pga_m_per_s2 / gmod.STANDARD_GRAVITY_M_PER_S2 - pga_g) <= 0.5e-4
    assert "PEER NGA-West2" in rec.source and "Ancheta" in rec.source


def test_a_scenario_scales_a_record_to_a_peak_and_compresses_it():
    from cosim.scenarios import ground_motions as gmod
    from cosim.scenarios import scenario as scn

    s = scn.validate(scn.Scenario().replace(ground_motion={"source": "northridge1994", "pga_g": 0.3188,
                                                           "amplitude_scale": 0.5}))
    m = scn.ground_motion(s)
    rec = gmod.record("northridge1994")
    assert m.dt_s == pytest.approx(0.2 * rec.dt_s, rel=1e-15)  # one rounding of dt * 0.2
    # scaled exactly to 0.5 * 0.3188 g: one product per sample, a few ulps
    assert m.pga_m_per_s2 == pytest.approx(0.5 * 0.3188 * gmod.STANDARD_GRAVITY_M_PER_S2, rel=1e-14)
    with pytest.raises(scn.ScenarioError, match="pga_g"):
        scn.validate(scn.Scenario().replace(ground_motion={"source": "band-limited", "pga_g": 0.3}))


# -- the records from distinct stations (near-fault pulse-like and far-field) ---------------------
# Their provenance table in cosim/data/ground_motions/README.md is the reference: each shipped
# file is checked against it (sha256, header, NPTS, DT, PGA, PGV) and against its own header,
# read here with a regular expression of its own rather than with read_at2.

def _station_table():
    text = _shipped("README.md").read_text(encoding="utf-8")
    section = text[text.index("## Sixteen more records"):]
    rows = []
    for line in section.splitlines():
        if line.startswith("| `"):
            cells = [c.strip().strip("`") for c in line.strip("|").split(" | ")]
            file, key, event, station, component, rsn, npts, dt, pga, pgv, pulse, path, sha = cells
            rows.append(dict(file=file, key=key.strip('"'), event=event, station=station,
                             component=component, rsn=int(rsn), npts=int(npts),
                             dt=float(dt.removesuffix(" s")), pga_g=float(pga.removesuffix(" g")),
                             pgv_cm_s=float(pgv.removesuffix(" cm/s")), pulse=pulse, path=path, sha256=sha))
        elif rows:
            break  # the table has ended
    return rows


STATION_TABLE = _station_table()
BAKER_PGV_MIN_CM_S = 30.0
"""Baker (2007), BSSA 97(5): a pulse-like record has PGV >= 30 cm/s (one of the three criteria)."""


def _at2_header(path):
    lines = path.read_text(encoding="utf-8").splitlines()
    m = re.fullmatch(r"NPTS=\s*(\d+),\s*DT=\s*(\.\d+)\s*SEC.*", lines[3].strip())
    values = [float(tok) for line in lines[4:] for tok in line.split()]
    return lines, int(m.group(1)), float(m.group(2)), np.array(values)


def test_the_station_table_lists_at_least_14_records_five_of_them_pulse_like():
    """What the motion sets need from this table (issue: independent held-out motions)."""
    from cosim.scenarios import ground_motions as gmod

    assert len(STATION_TABLE) >= 14
    assert sum(row["pulse"].startswith("yes") for row in STATION_TABLE) >= 5
    for row in STATION_TABLE:
        assert gmod.RECORDS[row["key"]]["file"] == row["file"]


@pytest.mark.parametrize("row", STATION_TABLE, ids=[r["key"] for r in STATION_TABLE])
def test_each_station_record_matches_its_header_and_the_provenance_table(row):
    import hashlib

    from cosim.scenarios import ground_motions as gmod

    path = _shipped(row["file"])
    assert hashlib.sha256(path.read_bytes()).hexdigest() == row["sha256"]  # the file as imported
    lines, npts, dt, values = _at2_header(path)
    assert lines[0].strip() == "PEER NGA STRONG MOTION DATABASE RECORD"
    assert lines[2].strip() == "ACCELERATION TIME SERIES IN UNITS OF G"
    station_part, component = lines[1].strip().rsplit(",", 1)
    assert component.strip() == row["component"] and station_part.endswith(", " + row["station"])
    assert (npts, dt) == (row["npts"], row["dt"])
    assert values.size == npts and np.all(np.isfinite(values))  # complete: NPTS numbers, no more
    rec = gmod.record(row["key"])
    assert rec.n_samples == npts and rec.dt_s == dt
    np.testing.assert_array_equal(rec.accel_m_per_s2, values * G)  # one product per sample
    # the table prints PGA to 4 digits and PGV to 0.1 cm/s: half a unit of the last digit
    assert abs(rec.pga_m_per_s2 / G - row["pga_g"]) <= 0.5e-4
    a = rec.accel_m_per_s2
    velocity_cm_s = 100.0 * np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * rec.dt_s)])
    pgv = float(np.max(np.abs(velocity_cm_s)))
    assert abs(pgv - row["pgv_cm_s"]) <= 0.05 + 1e-9
    assert "NHERI-SimCenter/EE-UQ" in rec.source and row["path"] in rec.source
    assert f"RSN{row['rsn']}" in rec.name and "Ancheta" in rec.source
    if row["pulse"].startswith("yes:"):
        assert pgv >= BAKER_PGV_MIN_CM_S  # a necessary condition of Baker's (2007) definition
    elif row["pulse"].startswith("no:"):
        vector_peak = float(re.search(r"peaks at ([\d.]+) cm/s", row["pulse"]).group(1))
        # one component's PGV cannot exceed the peak of the two-component vector
        assert pgv <= vector_peak + 0.05 and vector_peak < BAKER_PGV_MIN_CM_S


def test_no_two_shipped_records_share_a_station():
    """Each record of the table is the only shipped record from its station (header line 2)."""
    folder = _shipped("README.md").parent
    stations = [p.read_text(encoding="utf-8").splitlines()[1].strip().rsplit(",", 1)[0].split(", ", 2)[2]
                for p in sorted(folder.iterdir()) if p.name.endswith(".AT2")]
    for row in STATION_TABLE:
        assert stations.count(row["station"]) == 1, row["station"]
    assert len(set(row["station"] for row in STATION_TABLE)) == len(STATION_TABLE)
