"""A sampled ground motion (:class:`GroundMotion`): its samples, its scaling and its reading between samples."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .checks import EPS, SNAP_ABS_TOL, check_finite, check_nonnegative, check_positive, count_on_grid

__all__ = ["GroundMotion"]


@dataclass(frozen=True)
class GroundMotion:
    """A uniformly sampled ground-acceleration history, starting at t = 0.

    Sample k is the acceleration at ``t_k = k * dt_s`` (k = 0 .. n-1). Between samples the
    motion is linear (the usual reading of a digitised accelerogram); before t = 0 and after the
    last sample it is zero (the ground is at rest).

    Attributes
    ----------
    name : str
        Short human-readable name, e.g. ``"El Centro 1940 NS"``.
    dt_s : float
        Sample interval [s], finite and > 0.
    accel_m_per_s2 : numpy.ndarray
        Ground acceleration [m/s^2], 1-D, finite, at least 2 samples. Stored as a read-only copy:
        the motion cannot change after it is made.
    source : str
        Where the data came from (file, generator and its arguments), for reports.
    """

    name: str
    dt_s: float
    accel_m_per_s2: np.ndarray
    source: str = ""

    def __post_init__(self):
        dt = check_positive("dt_s", self.dt_s, "s")
        accel = np.array(self.accel_m_per_s2, dtype=float, copy=True)
        if accel.ndim != 1 or accel.size < 2:
            raise ValueError(
                f"accel_m_per_s2 with shape {accel.shape}: must be 1-D with at least 2 samples")
        if not np.all(np.isfinite(accel)):
            k = int(np.flatnonzero(~np.isfinite(accel))[0])
            raise ValueError(f"accel_m_per_s2[{k}] = {float(accel[k])!r} m/s^2: must be finite")
        accel.setflags(write=False)
        object.__setattr__(self, "dt_s", dt)
        object.__setattr__(self, "accel_m_per_s2", accel)
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "source", str(self.source))

    # dataclass equality would compare arrays with ==, whose truth value is ambiguous.
    def __eq__(self, other):
        if not isinstance(other, GroundMotion):
            return NotImplemented
        return (self.name == other.name and self.dt_s == other.dt_s
                and self.source == other.source
                and np.array_equal(self.accel_m_per_s2, other.accel_m_per_s2))

    def __hash__(self):
        return hash((self.name, self.dt_s, self.source, self.accel_m_per_s2.tobytes()))

    def __repr__(self):
        return (f"GroundMotion(name={self.name!r}, dt_s={self.dt_s!r}, "
                f"n_samples={self.n_samples}, duration_s={self.duration_s:.6g}, "
                f"pga_m_per_s2={self.pga_m_per_s2:.6g}, source={self.source!r})")

    # -- derived quantities ------------------------------------------------------------------

    @property
    def n_samples(self) -> int:
        """Number of samples n."""
        return int(self.accel_m_per_s2.size)

    @property
    def duration_s(self) -> float:
        """Duration (n - 1) dt [s]: the time of the last sample."""
        return (self.n_samples - 1) * self.dt_s

    @property
    def pga_m_per_s2(self) -> float:
        """Peak ground acceleration max_k |a_k| [m/s^2]."""
        return float(np.max(np.abs(self.accel_m_per_s2)))

    @property
    def times_s(self) -> np.ndarray:
        """Sample times k * dt [s], k = 0 .. n-1 (one rounding each, no accumulation)."""
        return np.arange(self.n_samples, dtype=float) * self.dt_s

    # -- transformations ---------------------------------------------------------------------

    def scaled(self, time_scale=1.0, amplitude_scale=1.0) -> GroundMotion:
        """The same samples on a stretched time axis and with scaled amplitude.

        ``dt_new = dt * time_scale`` and ``a_new = a * amplitude_scale``. ``time_scale = 0.2``
        compresses the record five times, as for the scaled laboratory model of DESIGN.md
        section 3 (similitude with length scale lambda: time scale sqrt(lambda), accelerations
        unchanged, hence amplitude_scale 1 by default).

        Parameters
        ----------
        time_scale : float
            Factor on the time axis, finite and > 0.
        amplitude_scale : float
            Factor on the accelerations, finite (negative flips the polarity).

        Returns
        -------
        GroundMotion
        """
        ts = check_positive("time_scale", time_scale, "")
        amp = check_finite("amplitude_scale", amplitude_scale)
        return GroundMotion(
            name=f"{self.name} (time x{ts:g}, amplitude x{amp:g})",
            dt_s=self.dt_s * ts,
            accel_m_per_s2=self.accel_m_per_s2 * amp,
            source=self.source,
        )

    # -- sampling ----------------------------------------------------------------------------

    @functools.cached_property
    def _samples_list(self):
        # Python floats: scalar indexing of a list is ~10x cheaper than of an ndarray, and
        # at() on a scalar may be called once per communication step.
        return self.accel_m_per_s2.tolist()

    def at(self, t_s):
        """Ground acceleration at time(s) ``t_s`` [s] by linear interpolation [m/s^2].

        ``a(t) = (1 - f) a_k + f a_(k+1)`` with ``u = t / dt``, ``k = floor(u)``, ``f = u - k``;
        zero outside ``[0, duration_s]``. A time within ~1e-9 samples of a sample time returns
        that sample exactly (see ``SNAP_ABS_TOL``). A scalar gives a float (pure-Python path,
        cheap enough to call per step), an array gives an array of the same shape; both paths
        give the same bits.

        Parameters
        ----------
        t_s : float or array_like
            Time(s) [s].

        Returns
        -------
        float or ndarray
            Acceleration(s) [m/s^2]; 0 outside the record.
        """
        if isinstance(t_s, (float, int)) and not isinstance(t_s, bool):
            t = float(t_s)
            if not math.isfinite(t):
                raise ValueError(f"t_s = {t_s!r} s: must be finite")
            u = t / self.dt_s
            r = round(u)
            if abs(u - r) <= SNAP_ABS_TOL + 8.0 * EPS * abs(u):
                u = float(r)
            last = self.n_samples - 1
            if u < 0.0 or u > last:
                return 0.0
            k = int(u)
            if k >= last:
                k = last - 1
            f = u - k
            a = self._samples_list
            return (1.0 - f) * a[k] + f * a[k + 1]

        t = np.asarray(t_s, dtype=float)
        if not np.all(np.isfinite(t)):
            bad = t[~np.isfinite(t)].ravel()[0]
            raise ValueError(f"t_s contains {bad!r} s: every time must be finite")
        u = t / self.dt_s
        r = np.rint(u)
        u = np.where(np.abs(u - r) <= SNAP_ABS_TOL + 8.0 * EPS * np.abs(u), r, u)
        last = self.n_samples - 1
        inside = (u >= 0.0) & (u <= last)
        k = np.clip(np.floor(np.where(inside, u, 0.0)), 0, last - 1).astype(np.intp)
        f = np.where(inside, u, 0.0) - k
        a = self.accel_m_per_s2
        value = np.where(inside, (1.0 - f) * a[k] + f * a[k + 1], 0.0)
        if value.ndim == 0:
            return float(value)
        return value

    def on_grid(self, dt_s, duration_s=None) -> np.ndarray:
        """Accelerations at ``t_k = k * dt_s`` for ``0 <= t_k <= duration_s`` [m/s^2].

        ``t_k`` is computed as an integer times ``dt_s`` (no accumulated sum), so the grid is the
        master's integer-counter grid ``t = k h`` (DESIGN.md section 4). Values are :meth:`at`
        (linear interpolation, exact at the record's samples, zero after the record).

        Parameters
        ----------
        dt_s : float
            Grid step [s], finite and > 0, e.g. the communication step h.
        duration_s : float, optional
            Last time [s] to cover, finite and >= 0; default the record's duration. Points
            beyond the record are zero. The number of points is ``floor(duration_s/dt_s) + 1``
            (a ratio within rounding of an integer counts as that integer).

        Returns
        -------
        ndarray
        """
        dt = check_positive("dt_s", dt_s, "s")
        duration = (self.duration_s if duration_s is None
                    else check_nonnegative("duration_s", duration_s, "s"))
        n = count_on_grid(duration, dt)
        return self.at(np.arange(n, dtype=float) * dt)


