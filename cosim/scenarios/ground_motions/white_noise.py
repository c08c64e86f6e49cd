"""Band-limited white noise: Gaussian, an ideal band-pass by FFT."""

from __future__ import annotations

import math

import numpy as np

from .motion import GroundMotion
from .checks import check_duration_dt, check_nonnegative, check_positive, check_seed, rms_factor

__all__ = ["band_limited_white_noise", "band_pass_kernel", "next_fast_length"]


def band_limited_white_noise(duration_s, dt_s, f_low_hz, f_high_hz, rms_m_per_s2,
                             seed) -> GroundMotion:
    """Gaussian white noise band-limited to ``[f_low_hz, f_high_hz]``, scaled to an exact RMS.

    Method (an ideal, zero-phase band-pass in the frequency domain): draw
    ``n = floor(duration_s / dt_s) + 1`` independent N(0, 1) samples ``z`` with
    ``numpy.random.default_rng(seed)``, keep of their n-point discrete Fourier transform only the
    bins at frequency ``f_j = j / (n dt)`` inside ``[f_low_hz, f_high_hz]`` (and their mirror
    images), transform back, then multiply by ``rms_m_per_s2 / sqrt(mean(x^2))`` so that the
    sample RMS is the requested value exactly.

    The filter is computed as what it is, the circular convolution of ``z`` with the filter's
    impulse response ``h = irfft(mask, n)`` (:func:`band_pass_kernel`, in closed form), through
    one zero-padded FFT convolution of a length with no prime factor above 5
    (:func:`next_fast_length`), not through n-point FFTs: an n with a large prime factor makes
    those slow (600 001 = 19 x 23 x 1373 samples, a 600 s record at 1 ms: about 0.5 s against
    0.05 s). The two give the same signal to round-off (relative 1e-15; tests/scenarios/test_ground_motions.py).

    Consequences: the periodogram of the whole record is zero outside the band (to round-off)
    and flat on average inside it; the signal is periodic over the record (the filter is
    circular), so it does not start or end at zero; the mean is zero if ``f_low_hz > 0``.
    The result is the same bit for bit for the same arguments and seed (on one platform).

    Parameters
    ----------
    duration_s : float
        Duration [s], finite, >= dt_s.
    dt_s : float
        Sample interval [s], finite, > 0.
    f_low_hz, f_high_hz : float
        Band edges [Hz]: 0 <= f_low_hz < f_high_hz <= 1 / (2 dt_s) (Nyquist); the band must hold
        at least one frequency bin (resolution 1 / (n dt_s)).
    rms_m_per_s2 : float
        Requested RMS [m/s^2], finite, >= 0 (0 gives a motion of zeros).
    seed : int
        Seed >= 0 for ``numpy.random.default_rng``.

    Returns
    -------
    GroundMotion
    """
    duration_s, dt_s, n = check_duration_dt(duration_s, dt_s)
    f_low = check_nonnegative("f_low_hz", f_low_hz, "Hz")
    f_high = check_positive("f_high_hz", f_high_hz, "Hz")
    if not f_low < f_high:
        raise ValueError(f"f_low_hz = {f_low_hz!r} Hz, f_high_hz = {f_high_hz!r} Hz: "
                         "must have f_low_hz < f_high_hz")
    nyquist = 0.5 / dt_s
    if f_high > nyquist:
        raise ValueError(f"f_high_hz = {f_high_hz!r} Hz: must be <= the Nyquist frequency "
                         f"1/(2 dt_s) = {nyquist:g} Hz")
    rms = check_nonnegative("rms_m_per_s2", rms_m_per_s2, "m/s^2")
    seed = check_seed(seed)

    freqs = np.fft.rfftfreq(n, d=dt_s)
    keep = (freqs >= f_low) & (freqs <= f_high)
    if not np.any(keep):
        raise ValueError(
            f"f_low_hz = {f_low_hz!r} Hz, f_high_hz = {f_high_hz!r} Hz: the band must contain "
            f"a frequency bin of the {n}-sample record (bins every 1/(n dt_s) = "
            f"{1.0 / (n * dt_s):g} Hz); widen the band or lengthen the record")
    bins = np.flatnonzero(keep)
    x = _circular_convolution(np.random.default_rng(seed).standard_normal(n),
                              band_pass_kernel(n, int(bins[0]), int(bins[-1])))
    x *= rms_factor(x, rms)
    return GroundMotion(
        name=f"band-limited white noise {f_low:g}-{f_high:g} Hz, rms {rms:g} m/s^2",
        dt_s=dt_s,
        accel_m_per_s2=x,
        source=(f"band_limited_white_noise(duration_s={duration_s!r}, dt_s={dt_s!r}, "
                f"f_low_hz={f_low!r}, f_high_hz={f_high!r}, rms_m_per_s2={rms!r}, "
                f"seed={seed}): ideal FFT band-pass of Gaussian white noise"),
    )


def next_fast_length(target) -> int:
    """The smallest integer ``>= target`` with no prime factor above 5 (``2^a 3^b 5^c``).

    numpy's FFTs are fastest on such lengths. (``scipy.fft.next_fast_len`` gives lengths of this
    kind too, but importing ``scipy.fft`` imports ``scipy.special``, 0.1-0.2 s, which a run on a
    band-limited motion otherwise does not need.)

    Parameters
    ----------
    target : int
        Required length, >= 1.

    Returns
    -------
    int
    """
    target = int(target)
    if target < 1:
        raise ValueError(f"target = {target!r}: must be an integer >= 1")
    best = 1 << max(target - 1, 0).bit_length()  # a power of two >= target
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            # the smallest power of two that brings p35 to >= target
            q = -(-target // p35)
            candidate = p35 * (1 << (q - 1).bit_length())
            best = min(best, candidate)
            p35 *= 3
        p5 *= 5
    return best


def band_pass_kernel(n, j_low, j_high) -> np.ndarray:
    """Impulse response of the ideal n-point band-pass on the bins ``j_low .. j_high``.

    ``h = numpy.fft.irfft(mask, n)`` with ``mask[j] = 1`` for ``j_low <= j <= j_high`` and 0
    elsewhere (``j = 0 .. n // 2``), in closed form: with ``a .. b`` the band's bins strictly
    between 0 and n/2,

    ``h[k] = (d0 + 2 sum_{j=a}^{b} cos(2 pi j k / n) + dN (-1)^k) / n``,
    ``sum_{j=a}^{b} cos(j theta) = cos((a + b) theta / 2) sin((b - a + 1) theta / 2) / sin(theta / 2)``

    (``d0`` = 1 if the band holds bin 0, ``dN`` = 1 if n is even and it holds bin n/2). The
    angles are reduced modulo 2 pi in integers (``k (a + b) mod 2n``) and only ``k <= n / 2`` is
    evaluated (``h[n - k] = h[k]``), so that every term is within a few ulps; the cost is O(n),
    where ``irfft`` would cost an n-point FFT.

    Parameters
    ----------
    n : int
        Length of the record, >= 2.
    j_low, j_high : int
        First and last bin of the band, ``0 <= j_low <= j_high <= n // 2``.

    Returns
    -------
    numpy.ndarray
        ``h``, shape (n,).
    """
    n, j_low, j_high = int(n), int(j_low), int(j_high)
    if n < 2:
        raise ValueError(f"n = {n!r}: must be an integer >= 2")
    if not 0 <= j_low <= j_high <= n // 2:
        raise ValueError(f"j_low = {j_low!r}, j_high = {j_high!r}: must have 0 <= j_low <= j_high <= "
                         f"n // 2 = {n // 2}")
    k = np.arange(n // 2 + 1, dtype=np.int64)
    half = np.zeros(k.size)
    if j_low == 0:
        half += 1.0
    if n % 2 == 0 and j_high == n // 2:
        half += np.where(k % 2 == 0, 1.0, -1.0)
    a, b = max(j_low, 1), min(j_high, (n - 1) // 2)
    if a <= b:
        unit = math.pi / n  # angle = unit * r, r reduced modulo 2n (int64: k (a + b) < n^2)
        kk = k[1:]
        s = (np.cos(unit * ((kk * (a + b)) % (2 * n))) * np.sin(unit * ((kk * (b - a + 1)) % (2 * n)))
             / np.sin(unit * kk))
        half[0] += 2.0 * (b - a + 1)
        half[1:] += 2.0 * s
    half /= n
    h = np.empty(n)
    h[:half.size] = half
    h[half.size:] = half[1:n - half.size + 1][::-1]
    return h


def _circular_convolution(z, h):
    """``y[k] = sum_i h[i] z[(k - i) mod n]``: the linear convolution by one FFT of a fast length
    >= 2n - 1, its tail folded back onto its head."""
    n = z.size
    m = next_fast_length(2 * n - 1)
    spectrum = np.fft.rfft(z, m)
    spectrum *= np.fft.rfft(h, m)
    c = np.fft.irfft(spectrum, m)
    del spectrum
    y = c[:n].copy()
    y[:n - 1] += c[n:2 * n - 1]
    return y


