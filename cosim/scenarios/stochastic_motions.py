"""Site-based stochastic ground motions: Rezaeian & Der Kiureghian's modulated, filtered white noise.

The model (Rezaeian & Der Kiureghian 2008, "A stochastic ground motion model with separable
temporal and spectral nonstationarities", Earthquake Eng. Struct. Dyn. 37:1565-1584; with the
high-pass correction of Rezaeian & Der Kiureghian 2010, "Simulation of synthetic ground motions
for specified earthquake and site characteristics", EESD 39:1155-1180)::

    a(t) = q(t; alpha) x(t)                                   (modulated, unit-variance noise)

    q(t; alpha) = alpha1 t^(alpha2 - 1) exp(-alpha3 t),  t >= 0     (gamma-shaped envelope)

    x(t) = sum_{t_i < t} h(t - t_i; omega(t_i)) u_i / sqrt(sum_{t_i < t} h(t - t_i; omega(t_i))^2)

    h(s; omega) = omega / sqrt(1 - zeta_f^2) exp(-zeta_f omega s) sin(omega sqrt(1 - zeta_f^2) s)

    omega(tau) = omega_mid + omega' (tau - t_mid)             (the filter's frequency at tau)

with ``u_i`` independent standard normal pulses at ``t_i = i dt``: x(t_k) has variance 1 exactly
at every sample (the normalisation is the discrete sum itself), so ``E[a(t_k)^2] = q(t_k)^2`` and
the expected Arias intensity of the record is that of the envelope. The envelope's three
``alpha`` follow from the physical parameters Ia, D5-95 and t_mid (:func:`modulating_function`,
closed form through the regularised incomplete gamma function). Finally the record is passed
through the 2010 paper's high-pass filter, a critically damped oscillator of frequency
``omega_c``: ``u'' + 2 omega_c u' + omega_c^2 u = a(t)``, the corrected acceleration being
``u''`` (:func:`high_pass`), so that velocity and displacement return to zero after the motion.

Units: frequencies in Hz (``f = omega / 2 pi``, as the papers report them), times in s, the Arias
intensity ``Ia = pi / (2 g) int a^2 dt`` in m/s. Everything is plain numpy/scipy; scipy is imported
where it is used. The predictive equations of the 2010 paper (the six parameters from magnitude,
distance, Vs30 and fault type) are not included: docs/ground-motions.md says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .ground_motions import STANDARD_GRAVITY_M_PER_S2, GroundMotion
from .ground_motions import check_number as _number  # one rule text for every motion parameter

__all__ = [
    "ModulatingFunction",
    "modulating_function",
    "filter_frequency_hz",
    "filtered_noise",
    "high_pass",
    "check_parameters",
    "arias_intensity",
    "rezaeian_der_kiureghian",
]

#: Cumulative Arias-intensity fractions that define D5-95 (0.05 to 0.95) and t_mid (0.45).
FRACTIONS = (0.05, 0.45, 0.95)

#: Impulse-response terms below exp(-TRUNCATION) of their envelope's start are dropped (1.0e-8 of the
#: term's amplitude: a relative change of the filtered noise below 1e-8, far below any tolerance used).
TRUNCATION = 18.42

_K_MAX = 1e6  # largest shape 2 alpha2 - 1 searched (D5-95 / t_mid = 0.0033 there)


def _positive(name, value, unit):
    return _number(name, value, unit, "> 0", lambda v: v > 0.0)


def _seed(seed):
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed = {seed!r}: must be an integer >= 0 (a fixed seed makes the motion "
                         "reproducible bit for bit)")
    return int(seed)


def arias_intensity(accel_m_per_s2, dt_s) -> float:
    """Arias intensity ``pi / (2 g) * sum(a_k^2) * dt`` [m/s] of a sampled record.

    The rectangle rule on the samples: for a record that starts and ends near zero it equals the
    trapezoid rule, and it is the sum whose expectation is exactly that of the envelope here.

    Parameters
    ----------
    accel_m_per_s2 : array_like
        Acceleration samples [m/s^2].
    dt_s : float
        Sample step [s].

    Returns
    -------
    float
    """
    a = np.asarray(accel_m_per_s2, dtype=float)
    return float(math.pi / (2.0 * STANDARD_GRAVITY_M_PER_S2) * np.sum(a * a) * float(dt_s))


@dataclass(frozen=True)
class ModulatingFunction:
    """The gamma-shaped envelope ``q(t) = alpha1 t^(alpha2 - 1) exp(-alpha3 t)`` (t >= 0).

    ``q^2`` is, up to a factor, the gamma density of shape ``k = 2 alpha2 - 1`` and rate
    ``2 alpha3``, so the cumulative Arias intensity of the envelope is
    ``Ia(t) / Ia = P(k, 2 alpha3 t)`` (the regularised lower incomplete gamma function) and
    ``Ia = pi / (2 g) alpha1^2 Gamma(k) / (2 alpha3)^k``.

    Attributes
    ----------
    alpha1 : float
        Amplitude [m/s^(1 + alpha2)], > 0.
    alpha2 : float
        Shape, > 1 (the envelope starts at zero).
    alpha3 : float
        Decay rate [1/s], > 0.
    """

    alpha1: float
    alpha2: float
    alpha3: float

    def __call__(self, t_s) -> np.ndarray:
        """The envelope at times ``t_s`` (0 before t = 0).

        Parameters
        ----------
        t_s : array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            ``q(t)`` [m/s^2].
        """
        t = np.asarray(t_s, dtype=float)
        tp = np.where(t > 0.0, t, 1.0)
        return np.where(t > 0.0, self.alpha1 * tp ** (self.alpha2 - 1.0) * np.exp(-self.alpha3 * tp), 0.0)

    @property
    def shape(self) -> float:
        """The gamma shape ``k = 2 alpha2 - 1`` of ``q^2``.

        Returns
        -------
        float
        """
        return 2.0 * self.alpha2 - 1.0

    @property
    def arias_m_per_s(self) -> float:
        """The envelope's Arias intensity ``pi / (2 g) int_0^inf q^2 dt`` [m/s] (closed form).

        Returns
        -------
        float
        """
        k = self.shape
        log_int = 2.0 * math.log(self.alpha1) + math.lgamma(k) - k * math.log(2.0 * self.alpha3)
        return math.pi / (2.0 * STANDARD_GRAVITY_M_PER_S2) * math.exp(log_int)

    def arias_fraction(self, t_s) -> np.ndarray:
        """The fraction of the envelope's Arias intensity reached by time ``t_s``.

        Parameters
        ----------
        t_s : array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            ``P(k, 2 alpha3 t)``, 0 before t = 0.
        """
        from scipy.special import gammainc

        t = np.asarray(t_s, dtype=float)
        return gammainc(self.shape, 2.0 * self.alpha3 * np.maximum(t, 0.0))

    def time_of_fraction(self, fraction) -> float:
        """The time [s] at which the envelope has reached ``fraction`` of its Arias intensity.

        Parameters
        ----------
        fraction : float
            In (0, 1).

        Returns
        -------
        float
        """
        from scipy.special import gammaincinv

        p = _number("fraction", fraction, "", "in (0, 1)", lambda v: 0.0 < v < 1.0)
        return float(gammaincinv(self.shape, p)) / (2.0 * self.alpha3)


def _duration_ratio(k):
    """(t95 - t5) / t45 of a gamma distribution of shape k (does not depend on the rate)."""
    from scipy.special import gammaincinv

    q05, q45, q95 = (float(gammaincinv(k, p)) for p in FRACTIONS)
    return (q95 - q05) / q45


def modulating_function(arias_m_per_s, d5_95_s, t_mid_s) -> ModulatingFunction:
    """The envelope with Arias intensity Ia, 5-95 % significant duration D5-95 and middle time t_mid.

    t_mid is the time at which 45 % of Ia is reached and D5-95 the time from 5 % to 95 % of Ia
    (Rezaeian & Der Kiureghian 2010, section 3), all of the envelope ``q^2`` from t = 0. With
    ``k = 2 alpha2 - 1`` and ``Q_p = P^-1(k, p)`` the gamma quantiles of unit rate:
    ``D5-95 / t_mid = (Q_0.95 - Q_0.05) / Q_0.45`` fixes ``k`` (one equation, solved by Brent's
    method; the ratio falls monotonically with k), then ``alpha3 = Q_0.45 / (2 t_mid)`` and
    ``alpha1 = sqrt(Ia 2 g / pi (2 alpha3)^k / Gamma(k))``.

    Parameters
    ----------
    arias_m_per_s : float
        Arias intensity Ia [m/s], > 0.
    d5_95_s : float
        Significant duration D5-95 [s], > 0.
    t_mid_s : float
        Time of 45 % of Ia [s], > 0. ``D5-95 / t_mid`` must be below the value of an exponential
        envelope (alpha2 = 1), 4.92, so that the envelope starts at zero, and above 0.0033.

    Returns
    -------
    ModulatingFunction
    """
    from scipy.optimize import brentq

    ia = _positive("arias_m_per_s", arias_m_per_s, "m/s")
    d = _positive("d5_95_s", d5_95_s, "s")
    tm = _positive("t_mid_s", t_mid_s, "s")
    ratio = d / tm
    r_hi, r_lo = _duration_ratio(1.0), _duration_ratio(_K_MAX)
    if not r_lo < ratio < r_hi:
        raise ValueError(
            f"d5_95_s = {d5_95_s!r} s, t_mid_s = {t_mid_s!r} s: D5-95 / t_mid = {ratio:.4g} must lie in "
            f"({r_lo:.2g}, {r_hi:.4g}) (above: the gamma envelope would not start at zero, alpha2 <= 1; "
            "move t_mid later or shorten D5-95)")
    log_k = brentq(lambda lk: _duration_ratio(math.exp(lk)) - ratio, 0.0, math.log(_K_MAX), xtol=1e-14, rtol=1e-15)
    k = math.exp(log_k)
    from scipy.special import gammaincinv

    alpha3 = float(gammaincinv(k, FRACTIONS[1])) / (2.0 * tm)
    log_a1sq = (math.log(ia * 2.0 * STANDARD_GRAVITY_M_PER_S2 / math.pi) + k * math.log(2.0 * alpha3)
                - math.lgamma(k))
    return ModulatingFunction(alpha1=math.exp(0.5 * log_a1sq), alpha2=0.5 * (k + 1.0), alpha3=alpha3)


def filter_frequency_hz(t_s, t_mid_s, f_mid_hz, f_slope_hz_per_s) -> np.ndarray:
    """The filter's frequency ``f(tau) = f_mid + f' (tau - t_mid)`` [Hz] (``omega / 2 pi``).

    Parameters
    ----------
    t_s : array_like
        Times tau [s].
    t_mid_s : float
        The envelope's middle time [s].
    f_mid_hz : float
        ``omega_mid / 2 pi`` [Hz].
    f_slope_hz_per_s : float
        ``omega' / 2 pi`` [Hz/s].

    Returns
    -------
    numpy.ndarray
    """
    return float(f_mid_hz) + float(f_slope_hz_per_s) * (np.asarray(t_s, dtype=float) - float(t_mid_s))


def filtered_noise(pulses, dt_s, t_mid_s, f_mid_hz, f_slope_hz_per_s, zeta_f) -> np.ndarray:
    """The unit-variance filtered white noise x(t_k) of the model, from given pulses ``u_i``.

    ``x_k = sum_{i<k} h(t_k - t_i; omega_i) u_i / sqrt(sum_{i<k} h(t_k - t_i; omega_i)^2)``,
    ``t_i = i dt``, ``omega_i = 2 pi f(t_i)`` (module docstring); ``x_0 = 0`` (no pulse yet). For
    independent standard normal pulses each ``x_k`` (k >= 1) is standard normal exactly. Terms whose
    decay ``exp(-zeta_f omega_i (t_k - t_i))`` is below ``exp(-TRUNCATION)`` are dropped, from the
    sum and from the normalisation alike; the cost is ``O(n L)`` for ``L`` lags kept.

    Parameters
    ----------
    pulses : array_like
        The pulses ``u_i``: n values, or an array of shape (..., n) (one series per row, filtered
        alike).
    dt_s : float
        Sample step [s].
    t_mid_s, f_mid_hz, f_slope_hz_per_s : float
        The filter frequency line (:func:`filter_frequency_hz`); it must stay > 0 over the samples.
    zeta_f : float
        The filter's damping ratio, in (0, 1).

    Returns
    -------
    numpy.ndarray
        ``x``, the shape of ``pulses``.
    """
    u = np.asarray(pulses, dtype=float)
    n = u.shape[-1] if u.ndim else 0
    dt = _positive("dt_s", dt_s, "s")
    z = _number("zeta_f", zeta_f, "", "in (0, 1)", lambda v: 0.0 < v < 1.0)
    omega = 2.0 * math.pi * filter_frequency_hz(np.arange(n) * dt, t_mid_s, f_mid_hz, f_slope_hz_per_s)
    if n and not float(np.min(omega)) > 0.0:
        raise ValueError(f"f_slope_hz_per_s = {f_slope_hz_per_s!r} Hz/s: the filter frequency must stay > 0 Hz "
                         f"over the record (it reaches {float(np.min(omega)) / (2 * math.pi):.4g} Hz)")
    sq = math.sqrt(1.0 - z * z)
    amp, rate, wd = omega / sq, z * omega, omega * sq
    lags = int(min(n - 1, math.ceil(TRUNCATION / (z * float(np.min(omega)) * dt)))) if n else 0
    num, den = np.zeros(u.shape), np.zeros(n)
    for j in range(1, lags + 1):  # the pulse j steps back: i = k - j
        s = j * dt
        h = amp[:n - j] * np.exp(-rate[:n - j] * s) * np.sin(wd[:n - j] * s)
        h[rate[:n - j] * s > TRUNCATION] = 0.0
        num[..., j:] += h * u[..., :n - j]
        den[j:] += h * h
    x = np.zeros(u.shape)
    x[..., 1:] = num[..., 1:] / np.sqrt(den[1:])
    return x


def high_pass(accel_m_per_s2, dt_s, f_c_hz) -> np.ndarray:
    """The 2010 paper's baseline correction: the acceleration ``u''`` of a critically damped oscillator.

    ``u'' + 2 omega_c u' + omega_c^2 u = a(t)``, at rest at t = 0, ``omega_c = 2 pi f_c``; the
    corrected acceleration is ``u''`` (transfer function ``s^2 / (s + omega_c)^2``), and its
    velocity and displacement are ``u'`` and ``u``, which decay as ``(1 + omega_c t)
    exp(-omega_c t)`` once the excitation has ended. Solved exactly for the piecewise-linear input
    (the reading of a sampled record, :class:`cosim.scenarios.ground_motions.GroundMotion`) by
    ``scipy.signal.lsim`` (first-order hold, matrix exponential).

    Parameters
    ----------
    accel_m_per_s2 : array_like
        Samples ``a_k`` [m/s^2] at ``k dt``.
    dt_s : float
        Sample step [s].
    f_c_hz : float
        Corner frequency [Hz], > 0.

    Returns
    -------
    numpy.ndarray
        The corrected samples [m/s^2].
    """
    from scipy.signal import lsim

    a = np.asarray(accel_m_per_s2, dtype=float)
    dt = _positive("dt_s", dt_s, "s")
    wc = 2.0 * math.pi * _positive("f_c_hz", f_c_hz, "Hz")
    system = (np.array([[0.0, 1.0], [-wc * wc, -2.0 * wc]]), np.array([[0.0], [1.0]]),
              np.array([[-wc * wc, -2.0 * wc]]), np.array([[1.0]]))
    _, y, _ = lsim(system, U=a, T=np.arange(a.size) * dt, interp=True)
    return np.asarray(y, dtype=float).reshape(-1)


def _sample_count(duration_s, dt_s):
    ratio = duration_s / dt_s
    return int(math.floor(ratio + 1e-9 + 8.0 * np.finfo(float).eps * ratio)) + 1


def check_parameters(duration_s, dt_s, arias_m_per_s, d5_95_s, t_mid_s, f_mid_hz, f_slope_hz_per_s, zeta_f,
                     f_c_hz) -> ModulatingFunction:
    """Check the model's parameters (ValueError naming the parameter, its value and the rule).

    Rules besides the ranges: ``D5-95 / t_mid`` as :func:`modulating_function` says; the record
    holds the strong phase (``duration_s >= t_95``, the time of 95 % of Ia); the filter frequency
    stays in (0, Nyquist) over the record.

    Parameters
    ----------
    duration_s, dt_s, arias_m_per_s, d5_95_s, t_mid_s, f_mid_hz, f_slope_hz_per_s, zeta_f, f_c_hz : float
        As :func:`rezaeian_der_kiureghian`.

    Returns
    -------
    ModulatingFunction
        The envelope.
    """
    dt = _positive("dt_s", dt_s, "s")
    duration = _positive("duration_s", duration_s, "s")
    if _sample_count(duration, dt) < 2:
        raise ValueError(f"duration_s = {duration_s!r} s: must be >= dt_s = {dt_s!r} s (at least 2 samples)")
    for name, value, unit in (("arias_m_per_s", arias_m_per_s, "m/s"), ("d5_95_s", d5_95_s, "s"),
                              ("t_mid_s", t_mid_s, "s")):
        _positive(name, value, unit)
    f_mid = _positive("f_mid_hz", f_mid_hz, "Hz")
    slope = _number("f_slope_hz_per_s", f_slope_hz_per_s, "Hz/s", "(any sign)", lambda v: True)
    _number("zeta_f", zeta_f, "", "in (0, 1)", lambda v: 0.0 < v < 1.0)
    _number("f_c_hz", f_c_hz, "Hz", ">= 0 (0: no high-pass filter)", lambda v: v >= 0.0)
    q = modulating_function(arias_m_per_s, d5_95_s, t_mid_s)
    t95 = q.time_of_fraction(FRACTIONS[2])
    if duration < t95:
        raise ValueError(f"duration_s = {duration_s!r} s: must be >= t_95 = {t95:.4g} s, the time at which the "
                         "envelope reaches 95 % of its Arias intensity")
    ends = filter_frequency_hz(np.array([0.0, duration]), t_mid_s, f_mid, slope)
    nyquist = 0.5 / dt
    if not float(ends.min()) > 0.0:
        raise ValueError(f"f_slope_hz_per_s = {f_slope_hz_per_s!r} Hz/s: the filter frequency f_mid_hz + "
                         f"f_slope_hz_per_s (t - t_mid_s) must stay > 0 Hz over the record (it is "
                         f"{float(ends.min()):.4g} Hz at t = {0.0 if ends[0] <= ends[1] else duration:g} s)")
    if not float(ends.max()) < nyquist:
        raise ValueError(f"f_mid_hz = {f_mid_hz!r} Hz, f_slope_hz_per_s = {f_slope_hz_per_s!r} Hz/s: the filter "
                         f"frequency must stay below the Nyquist frequency 1/(2 dt_s) = {nyquist:g} Hz over the "
                         f"record (it reaches {float(ends.max()):.4g} Hz)")
    return q


def rezaeian_der_kiureghian(duration_s, dt_s, arias_m_per_s, d5_95_s, t_mid_s, f_mid_hz, f_slope_hz_per_s,
                            zeta_f, f_c_hz, seed) -> GroundMotion:
    """A synthetic ground acceleration of the Rezaeian & Der Kiureghian model (module docstring).

    ``n = floor(duration_s / dt_s) + 1`` samples at ``t_k = k dt``: pulses
    ``u = default_rng(seed).standard_normal(n)``, the unit-variance filtered noise
    (:func:`filtered_noise`), times the envelope of Ia, D5-95 and t_mid
    (:func:`modulating_function`), then high-passed at ``f_c_hz`` (:func:`high_pass`; 0: not
    filtered). Before the high-pass filter the expected Arias intensity of the record is
    ``pi / (2 g) sum q(t_k)^2 dt``, the envelope's Ia to the discretisation of the integral and the
    part of the envelope after the record; the high-pass filter removes a little more (the
    lowest frequencies). The same arguments and seed give the same motion bit for bit.

    Parameters
    ----------
    duration_s : float
        Record length [s], >= t_95 of the envelope.
    dt_s : float
        Sample step [s], > 0.
    arias_m_per_s : float
        Arias intensity Ia of the envelope [m/s], > 0.
    d5_95_s : float
        Significant duration D5-95 [s], > 0.
    t_mid_s : float
        Time of 45 % of Ia [s], > 0.
    f_mid_hz : float
        Filter frequency at t_mid, ``omega_mid / 2 pi`` [Hz], > 0.
    f_slope_hz_per_s : float
        Rate of change of the filter frequency, ``omega' / 2 pi`` [Hz/s] (usually < 0).
    zeta_f : float
        Filter damping ratio, in (0, 1).
    f_c_hz : float
        High-pass corner ``omega_c / 2 pi`` [Hz], >= 0 (0: no baseline correction).
    seed : int
        Seed >= 0 for ``numpy.random.default_rng``.

    Returns
    -------
    GroundMotion
    """
    q = check_parameters(duration_s, dt_s, arias_m_per_s, d5_95_s, t_mid_s, f_mid_hz, f_slope_hz_per_s, zeta_f,
                         f_c_hz)
    seed = _seed(seed)
    dt = float(dt_s)
    n = _sample_count(float(duration_s), dt)
    rng = np.random.default_rng(seed)
    x = filtered_noise(rng.standard_normal(n), dt, t_mid_s, f_mid_hz, f_slope_hz_per_s, zeta_f)
    a = q(np.arange(n) * dt) * x
    if float(f_c_hz) > 0.0:
        a = high_pass(a, dt, f_c_hz)
    args = (f"duration_s={float(duration_s)!r}, dt_s={dt!r}, arias_m_per_s={float(arias_m_per_s)!r}, "
            f"d5_95_s={float(d5_95_s)!r}, t_mid_s={float(t_mid_s)!r}, f_mid_hz={float(f_mid_hz)!r}, "
            f"f_slope_hz_per_s={float(f_slope_hz_per_s)!r}, zeta_f={float(zeta_f)!r}, f_c_hz={float(f_c_hz)!r}, "
            f"seed={seed}")
    return GroundMotion(
        name=(f"Rezaeian-Der Kiureghian motion Ia {float(arias_m_per_s):g} m/s, D5-95 {float(d5_95_s):g} s, "
              f"t_mid {float(t_mid_s):g} s, f_mid {float(f_mid_hz):g} Hz, seed {seed}"),
        dt_s=dt,
        accel_m_per_s2=a,
        source=(f"rezaeian_der_kiureghian({args}): modulated filtered white noise with a time-varying filter, "
                "Rezaeian & Der Kiureghian (2008, 2010)"),
    )
