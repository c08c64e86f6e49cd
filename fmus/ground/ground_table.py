"""Ground-acceleration table: the record file of the GroundTable FMU and its interpolation.

Plain Python (no numpy, no pythonfmu): the GroundTable FMU plays a recorded ground acceleration
into a co-simulation that another master (e.g. libcosim, from an SSP file) runs, where our own
master would sample a :class:`cosim.scenarios.ground_motions.GroundMotion` itself. Both must give the same
numbers, so :func:`interpolate` is the same formula, with the same snapping of times that lie on
a sample, as ``GroundMotion.at`` (DESIGN.md section 4: the record linearly interpolated between
its samples, zero before t = 0 and after the last sample).

The record travels inside the FMU as ``resources/ground_motion.csv`` (:data:`RECORD_FILE_NAME`),
written at build time by :func:`format_record_csv`::

    # mr-cosim ground-acceleration record (GroundTable FMU)
    # name: El Centro 1940 NS (time x0.2, amplitude x1)
    # dt_s: 0.004
    time_s,acceleration_m_per_s2
    0.0,0.0
    0.004,0.0617...

Times in s, accelerations in m/s^2, every value with 17 significant digits (``repr``: the
samples and the step read back bit for bit). The ``# dt_s:`` line gives the sample step exactly;
the time column must agree with ``k * dt_s`` (it is there for people and other tools).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

RECORD_FILE_NAME = "ground_motion.csv"
"""Name of the record file in the FMU's resources folder."""

HEADER = "time_s,acceleration_m_per_s2"
"""Column header line of the record file."""

SNAP_ABS_TOL = 1e-9
"""Sample-index distance [samples] below which a time counts as lying on a sample.

The same value as ``cosim.scenarios.ground_motions._SNAP_ABS_TOL``: ``t / dt`` is off an integer by a few
ulps when the communication grid and the record's grid are commensurate (1 ms on a record
compressed to 4 ms); snapping returns the record's samples bit for bit there, as the master's
own sampling does.
"""

TIME_COLUMN_REL_TOL = 1e-6
"""Tolerance on the time column, relative to dt: ``|t_k - k dt| <= 1e-6 dt``.

Times written by :func:`format_record_csv` are ``repr(k * dt)`` and agree exactly; the tolerance
only admits a column printed with fewer digits, and rejects a missing or doubled row (off by a
whole step).
"""

_EPS = sys.float_info.epsilon


@dataclass(frozen=True)
class GroundRecord:
    """A uniformly sampled ground-acceleration record starting at t = 0.

    Attributes
    ----------
    dt_s : float
        Sample step [s], finite and > 0.
    accel_m_per_s2 : tuple of float
        Accelerations [m/s^2] at ``t_k = k dt_s``, k = 0 .. n-1, finite, n >= 2.
    name : str
        Human-readable name (from the file's ``# name:`` line).
    """

    dt_s: float
    accel_m_per_s2: tuple
    name: str = ""

    def __post_init__(self):
        if isinstance(self.dt_s, bool) or not (_finite(self.dt_s) and self.dt_s > 0.0):
            raise ValueError(f"dt_s = {self.dt_s!r} s: must be finite and > 0")
        samples = tuple(float(a) for a in self.accel_m_per_s2)
        if len(samples) < 2:
            raise ValueError(f"accel_m_per_s2 has {len(samples)} sample(s): at least 2 are needed")
        for k, a in enumerate(samples):
            if not math.isfinite(a):
                raise ValueError(f"accel_m_per_s2[{k}] = {a!r} m/s2: must be finite")
        object.__setattr__(self, "dt_s", float(self.dt_s))
        object.__setattr__(self, "accel_m_per_s2", samples)

    @property
    def duration_s(self) -> float:
        """Time of the last sample, (n - 1) dt [s]."""
        return (len(self.accel_m_per_s2) - 1) * self.dt_s


def _finite(x) -> bool:
    try:
        return math.isfinite(x)
    except TypeError:
        return False


def interpolate(samples: Sequence[float], dt_s: float, t_s: float) -> float:
    """Record value at ``t_s`` by linear interpolation between samples [m/s^2].

    ``a(t) = (1 - f) a_k + f a_(k+1)``, ``u = t / dt``, ``k = floor(u)``, ``f = u - k``; zero for
    ``t < 0`` and ``t > (n - 1) dt``; a ``u`` within ``SNAP_ABS_TOL + 8 eps |u|`` of an integer is
    taken as that integer (the sample itself is returned). This is, operation for operation, the
    scalar path of ``cosim.scenarios.ground_motions.GroundMotion.at``, so the FMU and the master agree bit
    for bit at equal times.

    Parameters
    ----------
    samples : sequence of float
        The record [m/s^2], sample k at ``k dt_s``.
    dt_s : float
        Sample step [s].
    t_s : float
        Time [s].

    Returns
    -------
    float
        0 outside the record.

    Raises
    ------
    ValueError
        If ``t_s`` is not finite.
    """
    if not _finite(t_s):
        raise ValueError(f"time = {t_s!r} s: must be finite")
    u = t_s / dt_s
    r = round(u)
    if abs(u - r) <= SNAP_ABS_TOL + 8.0 * _EPS * abs(u):
        u = float(r)
    last = len(samples) - 1
    if u < 0.0 or u > last:
        return 0.0
    k = int(u)
    if k >= last:
        k = last - 1
    f = u - k
    return (1.0 - f) * samples[k] + f * samples[k + 1]


class GroundTable:
    """A record played with an amplitude and a time scale: ``a(t) = s_a a_rec(t / s_t)``.

    Implemented as the record with samples ``s_a a_k`` on the step ``s_t dt`` (one rounding per
    sample and one for the step), exactly what ``GroundMotion.scaled(time_scale=s_t,
    amplitude_scale=s_a)`` stores, so that a table played with scales and a motion scaled
    before it is written give the same bits.

    Parameters
    ----------
    record : GroundRecord
    amplitude_scale : float
        ``s_a`` [1], finite (negative flips the polarity).
    time_scale : float
        ``s_t`` [1], finite and > 0 (0.2 compresses the record five times).
    """

    __slots__ = ("record", "amplitude_scale", "time_scale", "dt_s", "samples")

    def __init__(self, record: GroundRecord, amplitude_scale: float = 1.0, time_scale: float = 1.0):
        if isinstance(amplitude_scale, bool) or not _finite(amplitude_scale):
            raise ValueError(f"amplitude_scale = {amplitude_scale!r}: must be finite")
        if isinstance(time_scale, bool) or not (_finite(time_scale) and time_scale > 0.0):
            raise ValueError(f"time_scale = {time_scale!r}: must be finite and > 0")
        self.record = record
        self.amplitude_scale = float(amplitude_scale)
        self.time_scale = float(time_scale)
        self.dt_s = record.dt_s * self.time_scale
        self.samples = [a * self.amplitude_scale for a in record.accel_m_per_s2]

    @property
    def duration_s(self) -> float:
        """Time of the last sample of the scaled record [s]."""
        return (len(self.samples) - 1) * self.dt_s

    def at(self, t_s: float) -> float:
        """Scaled ground acceleration at ``t_s`` [m/s^2] (:func:`interpolate`).

        Parameters
        ----------
        t_s : float
            Time [s].

        Returns
        -------
        float
        """
        return interpolate(self.samples, self.dt_s, t_s)


# ---------------------------------------------------------------------------------------------
# The record file
# ---------------------------------------------------------------------------------------------
_EXPECTED = f"a GroundTable record: '# dt_s: <step>' line, header '{HEADER}', then rows 'time, acceleration'"


def _clean(text: str) -> str:
    return " ".join(str(text).split())


def format_record_csv(dt_s: float, accel_m_per_s2: Sequence[float], name: str = "", source: str = "") -> str:
    """The text of a record file (see the module docstring); round-trips through
    :func:`parse_record_csv` bit for bit.

    Parameters
    ----------
    dt_s : float
        Sample step [s].
    accel_m_per_s2 : sequence of float
        Samples [m/s^2].
    name, source : str
        Written into the header.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        For a bad step or bad samples (as :class:`GroundRecord`).
    """
    record = GroundRecord(dt_s, tuple(accel_m_per_s2), _clean(name))
    lines = ["# mr-cosim ground-acceleration record (GroundTable FMU)"]
    if record.name:
        lines.append(f"# name: {record.name}")
    if source:
        lines.append(f"# source: {_clean(source)}")
    lines.append(f"# dt_s: {record.dt_s!r}")
    lines.append(HEADER)
    dt = record.dt_s
    lines += [f"{k * dt!r},{a!r}" for k, a in enumerate(record.accel_m_per_s2)]
    return "\n".join(lines) + "\n"


def parse_record_csv(text: str, where: str = RECORD_FILE_NAME) -> GroundRecord:
    """Read the text of a record file.

    Parameters
    ----------
    text : str
        The file's text.
    where : str
        The file's name, for messages.

    Returns
    -------
    GroundRecord

    Raises
    ------
    ValueError
        ``"<where>:<line>: <what was wrong>; expected <what>"``: no ``# dt_s:`` line, a missing or
        wrong header, a row that is not two finite numbers, a time off ``k dt``, fewer than two
        rows.
    """
    dt_s = None
    name = ""
    header_seen = False
    samples = []
    last_line = 0
    for lineno, raw in enumerate(text.splitlines(), start=1):
        last_line = lineno
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line[1:].strip()
            key, sep, value = body.partition(":")
            if sep and key.strip() == "dt_s":
                try:
                    dt_s = float(value)
                except ValueError:
                    dt_s = None
                if dt_s is None or not (math.isfinite(dt_s) and dt_s > 0.0):
                    raise ValueError(f"{where}:{lineno}: dt_s = {value.strip()!r}; expected a finite step > 0 s")
            elif sep and key.strip() == "name":
                name = value.strip()
            continue
        if not header_seen:
            if line.replace(" ", "") != HEADER:
                raise ValueError(f"{where}:{lineno}: header {line!r}; expected {HEADER!r}")
            if dt_s is None:
                raise ValueError(f"{where}:{lineno}: no '# dt_s: <step>' line before the header; expected {_EXPECTED}")
            header_seen = True
            continue
        fields = line.split(",")
        if len(fields) != 2:
            raise ValueError(f"{where}:{lineno}: {len(fields)} field(s); expected 2: time [s], acceleration [m/s2]")
        try:
            t, a = float(fields[0]), float(fields[1])
        except ValueError:
            raise ValueError(f"{where}:{lineno}: non-numeric row {line!r}; expected two numbers") from None
        if not (math.isfinite(t) and math.isfinite(a)):
            raise ValueError(f"{where}:{lineno}: non-finite value in {line!r}; expected finite numbers")
        k = len(samples)
        if abs(t - k * dt_s) > TIME_COLUMN_REL_TOL * dt_s:
            raise ValueError(f"{where}:{lineno}: time {t!r} s of row {k}; expected {k * dt_s!r} s "
                             f"(row k at k * dt_s, dt_s = {dt_s!r} s)")
        samples.append(a)
    if not header_seen:
        raise ValueError(f"{where}:{last_line}: no header line; expected {_EXPECTED}")
    if len(samples) < 2:
        raise ValueError(f"{where}:{last_line}: {len(samples)} row(s); expected at least 2")
    return GroundRecord(dt_s, tuple(samples), name)


def read_record(path) -> GroundRecord:
    """Read a record file (:func:`parse_record_csv`); a missing file is a ValueError too.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    GroundRecord
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read ({exc.strerror or exc}); expected {_EXPECTED}") from None
    return parse_record_csv(text, str(path))
