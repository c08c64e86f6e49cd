"""Tests of cosim.figures: each function writes a PNG of the expected pixel size.

Independent checks: the PNG file signature and IHDR chunk (PNG specification, ISO/IEC
15948:2004, sections 5.2 and 11.2.2: 8 signature bytes, then the IHDR chunk whose data starts
with width and height as big-endian uint32), the pixel size ``figsize * dpi`` asked for, and the
decoded image (Pillow, through matplotlib.image) not being a blank canvas. Whether the figures
are *readable* was judged by eye (the report of the change that added this file says what was
seen); a test cannot.
"""

import struct
import subprocess
import sys

import numpy as np
import pytest

from cosim import figures
from cosim.metrics import Response, summary

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DPI = 40  # small images keep the tests cheap; the pixel arithmetic is the same at any dpi


def png_size(path):
    """(width, height) from the IHDR chunk, checking the signature and chunk type."""
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_SIGNATURE
    assert head[12:16] == b"IHDR"  # the first chunk must be IHDR
    return struct.unpack(">II", head[16:24])


def assert_png(path, figsize, dpi):
    assert path.is_file() and path.stat().st_size > 1000  # a real image, not a stub
    # matplotlib sizes the canvas as figsize * dpi, rounded to whole pixels
    assert png_size(path) == (round(figsize[0] * dpi), round(figsize[1] * dpi))
    import matplotlib.image

    img = matplotlib.image.imread(path)
    # something was drawn: a blank canvas has a single colour (std 0)
    assert float(np.std(img[..., :3])) > 0.01


T = np.linspace(0.0, 2.0, 401)
N = 3


def fake_response(scale):
    a = scale * np.sin(np.outer(T, [5.0, 11.0, 17.0])) * np.array([1.0, 1.5, 2.0])
    return Response.from_floor_histories(T, a * 1e-3, a * 1e-2, a, (98.3,) * N)


RESULTS = {"uncontrolled": summary(fake_response(1.0)),
           "passive-on 1 V": summary(fake_response(0.7)),
           "fully adaptive": summary(fake_response(0.5))}


def loops(gain=1.0):
    t = np.linspace(0.0, 0.5, 300)
    v = 0.19 * np.cos(4.0 * np.pi * t)
    return [(f"{volt:g} V", v, gain * (200 + 800 * volt) * np.tanh(v / 0.02))
            for volt in (0.0, 1.0, 1.25)]


# ---------------------------------------------------------------------------------------------
# Each function writes a PNG of the expected size
# ---------------------------------------------------------------------------------------------


def test_fig5_bars_default_size(tmp_path):
    path = figures.fig5_bars(RESULTS, tmp_path / "fig5.png", "El Centro")
    assert path == tmp_path / "fig5.png"
    assert_png(path, figures.FIG5_SIZE_IN, figures.DPI)


def test_fig5_bars_custom_size(tmp_path):
    path = figures.fig5_bars(RESULTS, str(tmp_path / "sub" / "f.png"), "t", figsize=(8, 3),
                             dpi=DPI)
    assert_png(path, (8, 3), DPI)  # also: the parent folder was created


def test_time_histories(tmp_path):
    series = {name: fake_response(s).abs_accel_m_per_s2
              for name, s in (("uncontrolled", 1.0), ("fully adaptive", 0.5))}
    path = figures.time_histories(T, series, tmp_path / "th.png", "accelerations",
                                  "absolute acceleration [m/s²]", dpi=DPI)
    assert_png(path, figures.time_histories_size_in(N), DPI)


def test_time_histories_per_strategy_times_and_one_floor(tmp_path):
    t2 = np.linspace(0.0, 1.0, 50)
    path = figures.time_histories({"a": T, "b": t2}, {"a": np.sin(T), "b": np.cos(t2)},
                                  tmp_path / "one.png", "", "y [m]", dpi=DPI)
    assert_png(path, figures.time_histories_size_in(1), DPI)


def test_parameter_convergence(tmp_path):
    est = {"damper.sa": 15e3 * (1 + 0.5 * np.exp(-3 * T)), "damper.s0": 39e3 * (1 - 0.3 * T),
           "structure.m1": 50 + 48 * (1 - np.exp(-2 * T))}
    path = figures.parameter_convergence(T, est, {"structure.m1": 98.3}, tmp_path / "conv.png",
                                         dpi=DPI)
    w, h = figures.CONVERGENCE_SIZE_IN
    assert_png(path, (w, 0.8 + h * 2), DPI)  # two groups (damper, structure): two panel rows


def test_parameter_convergence_without_references(tmp_path):
    path = figures.parameter_convergence(T, {"theta1": 1 + T, "theta2": 2 - T}, None,
                                         tmp_path / "c.png", figsize=(6, 3), dpi=DPI)
    assert_png(path, (6, 3), DPI)


def test_force_velocity_loops_two_panels(tmp_path):
    path = figures.force_velocity_loops(loops(), tmp_path / "loops.png", "hysteresis",
                                        predicted=loops(1.05), dpi=DPI)
    assert_png(path, figures.LOOPS_SIZE_IN, DPI)


def test_force_velocity_loops_one_panel(tmp_path):
    path = figures.force_velocity_loops(loops(), tmp_path / "loops1.png", "measured", dpi=DPI)
    assert_png(path, (7.2, figures.LOOPS_SIZE_IN[1]), DPI)


def test_figures_module_does_not_touch_pyplot_or_the_backend():
    # the module docstring promises no pyplot (no backend switch in the caller's process)
    code = ("import cosim.figures, sys, numpy as np, tempfile, os;"
            "d = tempfile.mkdtemp();"
            "cosim.figures.force_velocity_loops([('a', np.arange(3.), np.arange(3.))],"
            " os.path.join(d, 'x.png'), 't', dpi=20);"
            "print('matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------


def test_bad_input_raises_naming_the_argument(tmp_path):
    p = tmp_path / "x.png"
    with pytest.raises(ValueError, match="must end in .png"):
        figures.fig5_bars(RESULTS, tmp_path / "x.pdf", "t")
    with pytest.raises(ValueError, match="results: must be a non-empty dict"):
        figures.fig5_bars({}, p, "t")
    with pytest.raises(ValueError, match=r"results\['a'\] has no 'rms_abs_accel_m_per_s2'"):
        figures.fig5_bars({"a": {"peak_abs_accel_m_per_s2": [1.0]}}, p, "t")
    bad = dict(RESULTS, other={"peak_abs_accel_m_per_s2": [1.0, 2.0],
                               "rms_abs_accel_m_per_s2": [1.0, 2.0]})
    with pytest.raises(ValueError, match=r"results\['other'\].*2 floors: must have 3"):
        figures.fig5_bars(bad, p, "t")
    with pytest.raises(ValueError, match=r"series\['a'\] has 400 samples: must have 401"):
        figures.time_histories(T, {"a": np.zeros((400, 3))}, p, "t", "y")
    with pytest.raises(ValueError, match=r"series\['a'\] has a non-finite value at sample 2"):
        figures.time_histories(T, {"a": np.where(np.arange(T.size) == 2, np.nan, 0.0)}, p, "t", "y")
    with pytest.raises(ValueError, match=r"times has no entry for series\['b'\]"):
        figures.time_histories({"a": T}, {"a": T, "b": T}, p, "t", "y")
    with pytest.raises(ValueError, match=r"estimates\['s'\]: the initial value is 0.0"):
        figures.parameter_convergence(T, {"s": T}, None, p)
    with pytest.raises(ValueError, match=r"estimates\['s'\]: the reference value is 0.0"):
        figures.parameter_convergence(T, {"s": 1 + T}, {"s": 0.0}, p)
    with pytest.raises(ValueError, match=r"true_or_nominal names \['q'\] not in estimates"):
        figures.parameter_convergence(T, {"s": 1 + T}, {"q": 1.0}, p)
    with pytest.raises(ValueError, match="predicted has 2 loops: must have 3"):
        figures.force_velocity_loops(loops(), p, "t", predicted=loops()[:2])
    with pytest.raises(ValueError, match=r"loops\[0\] force has 3 samples: must have 300"):
        figures.force_velocity_loops([("a", loops()[0][1], [1.0, 2.0, 3.0])], p, "t")
    with pytest.raises(ValueError, match="figsize"):
        figures.fig5_bars(RESULTS, p, "t", figsize=(0, 3))
    assert not p.exists()  # nothing half-written by a rejected call


def test_envelope_keeps_each_bins_extremes_and_the_ends():
    """Against a plain loop over the bins: the vectorised envelope keeps exactly each bin's
    smallest and largest sample (at their own times), the first and the last, in time order."""
    from cosim.figures import envelope

    rng = np.random.default_rng(5)
    n, bins = 10_007, 100
    t = np.arange(n) * 1e-3
    y = np.cumsum(rng.standard_normal(n))
    width = -(-n // bins)
    expected = {0, n - 1}
    for a in range(0, n, width):
        piece = y[a:a + width]
        expected |= {a + int(np.argmin(piece)), a + int(np.argmax(piece))}
    te, ye = envelope(t, y, bins)
    keep = np.rint(te / 1e-3).astype(int)
    assert set(keep.tolist()) == expected and np.all(np.diff(te) > 0)
    assert np.array_equal(ye, y[keep])
    assert envelope(t[:150], y[:150], bins)[0].size == 150  # short: as it is
    cols = envelope(t, np.column_stack([y, -y]), bins)
    assert np.array_equal(cols[0][1], ye) and cols[1][1].max() == (-y).max()


def test_a_long_history_is_drawn_as_its_envelope(tmp_path, monkeypatch):
    from cosim import figures

    drawn = []
    real = figures._drawn
    monkeypatch.setattr(figures, "_drawn", lambda t, y: drawn.append(real(t, y)) or drawn[-1])
    n = figures.ENVELOPE_ABOVE_POINTS + 1
    t = np.arange(n) * 1e-3
    figures.time_histories(t, {"a": np.sin(t)[:, None]}, tmp_path / "long.png", "long", "y [-]")
    assert drawn[0][0].size <= 2 * figures.ENVELOPE_BINS + 2
    assert (tmp_path / "long.png").stat().st_size > 0
