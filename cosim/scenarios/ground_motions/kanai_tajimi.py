"""Kanai-Tajimi filtered white noise: its state space, its exact discretisation, the motion."""

from __future__ import annotations

import math

import numpy as np

from .motion import GroundMotion
from .checks import check_duration_dt, check_nonnegative, check_positive, check_seed, rms_factor

__all__ = ["kanai_tajimi", "kanai_tajimi_discrete_model", "kanai_tajimi_state_space"]


def kanai_tajimi_state_space(omega_g_rad_per_s, zeta_g):
    """State-space form (A, B, C) of the Kanai-Tajimi filter.

    ``H(s) = (2 zeta_g omega_g s + omega_g^2) / (s^2 + 2 zeta_g omega_g s + omega_g^2)``
    (Kanai 1957, Tajimi 1960): state ``x = (y, y')`` of the soil oscillator
    ``y'' + 2 zeta_g omega_g y' + omega_g^2 y = w(t)``, output the ground acceleration
    ``a = omega_g^2 y + 2 zeta_g omega_g y'``, i.e. ``A = [[0, 1], [-omega_g^2, -2 zeta_g
    omega_g]]``, ``B = [0, 1]^T``, ``C = [omega_g^2, 2 zeta_g omega_g]``, no feedthrough.

    Parameters
    ----------
    omega_g_rad_per_s : float
        Ground frequency [rad/s].
    zeta_g : float
        Ground damping ratio.

    Returns
    -------
    tuple of ndarray
        ``(A, B, C)``.
    """
    w = check_positive("omega_g_rad_per_s", omega_g_rad_per_s, "rad/s")
    z = check_positive("zeta_g", zeta_g, "")
    a = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
    b = np.array([[0.0], [1.0]])
    c = np.array([[w * w, 2.0 * z * w]])
    return a, b, c


def kanai_tajimi_discrete_model(omega_g_rad_per_s, zeta_g, dt_s):
    """Exact discretisation of the Kanai-Tajimi filter driven by unit-intensity white noise.

    For ``x' = A x + B w`` with ``E[w(t) w(s)] = delta(t - s)``, the samples ``x_k = x(k dt)``
    obey exactly ``x_(k+1) = Phi x_k + eta_k``, ``Phi = exp(A dt)``, ``eta_k ~ N(0, Q_d)``
    independent, ``Q_d = int_0^dt exp(A tau) B B^T exp(A^T tau) d tau``. Both come from one
    matrix exponential (Van Loan 1978, "Computing integrals involving the matrix
    exponential", IEEE TAC 23(3)): ``expm([[-A, B B^T], [0, A^T]] dt) = [[., F12], [0, F22]]``,
    ``Phi = F22^T``, ``Q_d = F22^T F12``.

    Returns
    -------
    phi : (2, 2) ndarray
    q_d : (2, 2) ndarray, symmetric positive definite
    c : (1, 2) ndarray, output row (``a_k = c x_k``)

    Parameters
    ----------
    omega_g_rad_per_s : float
        Ground frequency [rad/s].
    zeta_g : float
        Ground damping ratio.
    dt_s : float
        Sample step [s].
    """
    dt = check_positive("dt_s", dt_s, "s")
    a, b, c = kanai_tajimi_state_space(omega_g_rad_per_s, zeta_g)
    m = np.zeros((4, 4))
    m[:2, :2] = -a
    m[:2, 2:] = b @ b.T
    m[2:, 2:] = a.T
    import scipy.linalg  # here, not at import: only Kanai-Tajimi needs it

    f = scipy.linalg.expm(m * dt)
    phi = f[2:, 2:].T
    q_d = phi @ f[:2, 2:]
    q_d = 0.5 * (q_d + q_d.T)
    return phi, q_d, c


def kanai_tajimi(duration_s, dt_s, omega_g_rad_per_s, zeta_g, rms_m_per_s2,
                 seed) -> GroundMotion:
    """Kanai-Tajimi ground acceleration: white noise through the soil filter, exact RMS.

    The continuous white noise drives
    ``H(s) = (2 zeta_g omega_g s + omega_g^2) / (s^2 + 2 zeta_g omega_g s + omega_g^2)``
    (:func:`kanai_tajimi_state_space`), discretised exactly (:func:`kanai_tajimi_discrete_model`):
    the samples are those of the continuous-time process at ``t_k = k dt`` (no zero-order hold
    of the noise, no integration error), so their spectrum is the continuous
    ``|H(j omega)|^2`` folded at the Nyquist frequency. The filter starts at rest (a_0 = 0, a
    short build-up over ~1 / (zeta_g omega_g)). Finally the record is multiplied to the
    requested sample RMS exactly.

    Implementation: ``eta_k = L z_k`` with ``L`` the Cholesky factor of ``Q_d`` and
    ``z = default_rng(seed).standard_normal((n, 2))``; ``a = C (zI - Phi)^-1 eta`` evaluated
    with two second-order ``scipy.signal.lfilter`` calls (the same numbers as the state
    recurrence, to round-off).

    Parameters
    ----------
    duration_s, dt_s : float
        Duration [s] (>= dt_s) and sample interval [s] (> 0);
        ``n = floor(duration_s / dt_s) + 1`` samples.
    omega_g_rad_per_s : float
        Soil frequency [rad/s], > 0 and below the Nyquist frequency pi / dt_s (e.g. 15.6 rad/s,
        zeta 0.6 for firm soil, Kanai-Tajimi as quoted by Clough & Penzien).
    zeta_g : float
        Soil damping ratio, > 0.
    rms_m_per_s2 : float
        Requested RMS [m/s^2], >= 0.
    seed : int
        Seed >= 0 for ``numpy.random.default_rng``.

    Returns
    -------
    GroundMotion
    """
    duration_s, dt_s, n = check_duration_dt(duration_s, dt_s)
    w = check_positive("omega_g_rad_per_s", omega_g_rad_per_s, "rad/s")
    if w >= math.pi / dt_s:
        raise ValueError(f"omega_g_rad_per_s = {omega_g_rad_per_s!r} rad/s: must be below the "
                         f"Nyquist frequency pi/dt_s = {math.pi / dt_s:g} rad/s")
    z = check_positive("zeta_g", zeta_g, "")
    rms = check_nonnegative("rms_m_per_s2", rms_m_per_s2, "m/s^2")
    seed = check_seed(seed)

    phi, q_d, c = kanai_tajimi_discrete_model(w, z, dt_s)
    chol = np.linalg.cholesky(q_d)
    rng = np.random.default_rng(seed)
    eta = rng.standard_normal((n, 2)) @ chol.T
    # x_(k+1) = Phi x_k + eta_k, x_0 = 0, a_k = c x_k  <=>  a = c adj(zI - Phi) eta / det(zI - Phi)
    c1, c2 = float(c[0, 0]), float(c[0, 1])
    den = [1.0, -(phi[0, 0] + phi[1, 1]), phi[0, 0] * phi[1, 1] - phi[0, 1] * phi[1, 0]]
    num1 = [0.0, c1, c2 * phi[1, 0] - c1 * phi[1, 1]]
    num2 = [0.0, c2, c1 * phi[0, 1] - c2 * phi[0, 0]]
    import scipy.signal  # here, not at import: scipy.signal costs about a second to import

    x = scipy.signal.lfilter(num1, den, eta[:, 0]) + scipy.signal.lfilter(num2, den, eta[:, 1])
    x *= rms_factor(x, rms)
    return GroundMotion(
        name=f"Kanai-Tajimi noise omega_g {w:g} rad/s, zeta_g {z:g}, rms {rms:g} m/s^2",
        dt_s=dt_s,
        accel_m_per_s2=x,
        source=(f"kanai_tajimi(duration_s={duration_s!r}, dt_s={dt_s!r}, "
                f"omega_g_rad_per_s={w!r}, zeta_g={z!r}, rms_m_per_s2={rms!r}, seed={seed}): "
                "white noise through the exactly discretised Kanai-Tajimi filter"),
    )


