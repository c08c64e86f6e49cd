"""Ground-motion files: PEER AT2 and CSV read, a motion written as CSV."""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np

from .checks import CSV_TIME_STEP_REL_TOL, GroundMotionError, GroundMotionFileNotFoundError, STANDARD_GRAVITY_M_PER_S2, UNIT_FACTORS_TO_M_PER_S2, check_positive
from .motion import GroundMotion

__all__ = ["read_at2", "read_csv", "record_csv_text"]


def _file_error(path, line, problem, expected, cls=GroundMotionError):
    """Build a :class:`GroundMotionError` with the standard message and its parts attached."""
    where = f"{os.fspath(path)}:{line}" if line is not None else f"{os.fspath(path)}"
    err = cls(f"{where}: {problem}; expected {expected}")
    err.path = os.fspath(path)
    err.line = line
    err.problem = problem
    err.expected = expected
    return err


def _read_text(path, expected_what):
    """Read a text file; a missing or unreadable file becomes a GroundMotionError."""
    try:
        # errors="replace": a binary file then fails as non-numeric data at the right line,
        # instead of as a UnicodeDecodeError that names no line.
        with open(path, encoding="utf-8", errors="replace") as fh:
            return fh.read()
    except FileNotFoundError as exc:
        raise _file_error(path, None, "no such file", expected_what,
                          GroundMotionFileNotFoundError) from exc
    except IsADirectoryError as exc:
        raise _file_error(path, None, "is a directory", expected_what) from exc
    except OSError as exc:
        raise _file_error(path, None, f"cannot be read ({exc.strerror or exc})",
                          expected_what) from exc


def _parse_float(token):
    """float() that also accepts Fortran 'D' exponents; None if not a number."""
    try:
        return float(token)
    except ValueError:
        pass
    try:
        return float(token.replace("D", "E").replace("d", "e"))
    except ValueError:
        return None


def record_csv_text(ground_motion) -> str:
    """The GroundTable FMU's record file for a ground motion.

    Parameters
    ----------
    ground_motion : GroundMotion
        The record (its step, samples, name and source are written).

    Returns
    -------
    str
        The CSV text ``fmus.ground.ground_table.format_record_csv`` writes.
    """
    from fmus.ground import ground_table as gt

    return gt.format_record_csv(float(ground_motion.dt_s), [float(a) for a in ground_motion.accel_m_per_s2],
                                getattr(ground_motion, "name", ""), getattr(ground_motion, "source", ""))


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?"
# NGA-West2 header line 4: "NPTS=   5372, DT=   .0100 SEC"
_AT2_NPTS_DT_WEST2 = re.compile(
    rf"^\s*NPTS\s*=\s*(\d+)\s*,\s*DT\s*=\s*({_NUMBER})\s*SEC\b", re.IGNORECASE)
# older NGA(-West1) header line 4: "  3000    0.0050    NPTS, DT"
_AT2_NPTS_DT_WEST1 = re.compile(
    rf"^\s*(\d+)\s+({_NUMBER})\s+NPTS\s*,\s*DT\b", re.IGNORECASE)
_AT2_UNITS = re.compile(r"\bACCELERATION\b.*\bUNITS\s+OF\s+G\b", re.IGNORECASE)

_AT2_EXPECTED = "a PEER NGA .AT2 file (4 header lines, then NPTS accelerations in g)"


def read_at2(path) -> GroundMotion:
    """Read a PEER NGA strong-motion ``.AT2`` acceleration file.

    Format (PEER NGA-West2 flatfile records): line 1 a title, line 2 event, date, station and
    component, line 3 ``ACCELERATION TIME SERIES IN UNITS OF G``, line 4
    ``NPTS=   5372, DT=   .0100 SEC`` (the older NGA-West1 form ``5372  .0100  NPTS, DT`` is
    also accepted), then NPTS accelerations in g, any number per line, whitespace separated.
    The values are converted to m/s^2 with :data:`STANDARD_GRAVITY_M_PER_S2`.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    GroundMotion

    Raises
    ------
    GroundMotionError
        Naming file and line: empty or short header, units line not in g, a bad NPTS/DT line,
        a non-numeric or non-finite value, fewer or more values than NPTS.
        :class:`GroundMotionFileNotFoundError` if the file does not exist.
    """
    text = _read_text(path, _AT2_EXPECTED)
    lines = text.splitlines()
    if not text.strip():
        raise _file_error(path, 1, "empty file", _AT2_EXPECTED)
    if len(lines) < 4:
        raise _file_error(path, len(lines), f"header ends after {len(lines)} line(s)",
                          "4 header lines: title, event/station, units, NPTS and DT")
    if not _AT2_UNITS.search(lines[2]):
        raise _file_error(path, 3, f"units line {lines[2].strip()!r} is not acceleration in g",
                          "'ACCELERATION TIME SERIES IN UNITS OF G'")
    m = _AT2_NPTS_DT_WEST2.match(lines[3]) or _AT2_NPTS_DT_WEST1.match(lines[3])
    if m is None:
        raise _file_error(path, 4, f"cannot read NPTS and DT from {lines[3].strip()!r}",
                          "'NPTS=   5372, DT=   .0100 SEC'")
    npts = int(m.group(1))
    dt_s = _parse_float(m.group(2))
    if not (dt_s is not None and math.isfinite(dt_s) and dt_s > 0.0):
        raise _file_error(path, 4, f"DT = {m.group(2)!r} s", "a finite DT > 0 s")
    if npts < 2:
        raise _file_error(path, 4, f"NPTS = {npts}", "NPTS >= 2")

    values = []
    for lineno, line in enumerate(lines[4:], start=5):
        for token in line.split():
            v = _parse_float(token)
            if v is None:
                raise _file_error(path, lineno, f"non-numeric value {token!r}",
                                  "numbers (accelerations in g)")
            if not math.isfinite(v):
                raise _file_error(path, lineno, f"value {token!r} is not finite",
                                  "finite numbers (accelerations in g)")
            if len(values) == npts:
                raise _file_error(path, lineno, f"more values than NPTS = {npts}",
                                  "exactly NPTS values after the header")
            values.append(v)
    if len(values) < npts:
        raise _file_error(path, len(lines),
                          f"data ends after {len(values)} values (truncated file?)",
                          f"NPTS = {npts} values after the header")

    title = lines[0].strip()
    name = lines[1].strip() or Path(path).stem
    return GroundMotion(
        name=name,
        dt_s=dt_s,
        accel_m_per_s2=np.array(values) * STANDARD_GRAVITY_M_PER_S2,
        source=f"{os.fspath(path)} ({title}; PEER .AT2, units g)" if title
        else f"{os.fspath(path)} (PEER .AT2, units g)",
    )


def read_csv(path, units="g", time_column=True, *, dt_s=None) -> GroundMotion:
    """Read an acceleration history from a CSV text file.

    Layout: one sample per line, ``time, acceleration`` (``time_column=True``, time in s) or
    acceleration only (``time_column=False``, then ``dt_s`` is required). Fields are separated
    by commas, or by whitespace if a line has no comma. An optional header line (first
    non-comment line, no field numeric) is skipped; blank lines and lines starting with ``#``
    are ignored.

    The time column must be strictly increasing and uniform: every step within
    :data:`CSV_TIME_STEP_REL_TOL` (0.1 %) of the median step, and every time within 0.1 % of a
    step of the fitted grid ``t_0 + i dt``, ``dt = (t_last - t_0) / (n - 1)``. The motion is
    re-based to start at t = 0 (the first row becomes sample 0).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    units : {"g", "m/s2", "cm/s2"}
        Units of the acceleration column; converted once to m/s^2
        (:data:`UNIT_FACTORS_TO_M_PER_S2`).
    time_column : bool
        Whether the first column is time.
    dt_s : float, optional (keyword)
        Sample interval [s] when ``time_column=False``; not allowed otherwise.

    Returns
    -------
    GroundMotion

    Raises
    ------
    GroundMotionError
        Naming file and line: empty file, wrong number of columns, a non-numeric or non-finite
        value, non-increasing or non-uniform times, fewer than 2 rows.
    ValueError
        Unknown ``units``, or ``dt_s`` missing / not allowed / not > 0.
    """
    if units not in UNIT_FACTORS_TO_M_PER_S2:
        raise ValueError(
            f"units = {units!r}: must be one of {', '.join(map(repr, UNIT_FACTORS_TO_M_PER_S2))}")
    if time_column:
        if dt_s is not None:
            raise ValueError(f"dt_s = {dt_s!r}: only allowed with time_column=False (the time "
                             "column gives the step)")
        ncol, layout = 2, "2 columns 'time [s], acceleration'"
    else:
        if dt_s is None:
            raise ValueError("dt_s = None: required (> 0 s) when time_column=False")
        dt_s = check_positive("dt_s", dt_s, "s")
        ncol, layout = 1, "1 column 'acceleration'"
    expected_file = f"a CSV file with {layout} in {units}"

    text = _read_text(path, expected_file)
    rows, row_lines = [], []
    seen_content = False
    last_lineno = 0
    for lineno, raw in enumerate(text.splitlines(), start=1):
        last_lineno = lineno
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = [f.strip() for f in line.split(",")] if "," in line else line.split()
        parsed = [_parse_float(f) for f in fields]
        if not seen_content:
            seen_content = True
            if all(p is None for p in parsed):
                continue  # header line
        if len(fields) != ncol:
            raise _file_error(path, lineno, f"found {len(fields)} column(s) in {line!r}", layout)
        for f, p in zip(fields, parsed):
            if p is None:
                raise _file_error(path, lineno, f"non-numeric value {f!r}", f"numbers ({layout})")
            if not math.isfinite(p):
                raise _file_error(path, lineno, f"value {f!r} is not finite",
                                  f"finite numbers ({layout})")
        rows.append(parsed)
        row_lines.append(lineno)

    if not rows:
        raise _file_error(path, max(last_lineno, 1),
                          "empty file (no data rows)" if not seen_content
                          else "no data rows after the header", expected_file)
    if len(rows) < 2:
        raise _file_error(path, row_lines[0], "only 1 data row", "at least 2 rows")

    data = np.array(rows, dtype=float)
    accel = data[:, -1] * UNIT_FACTORS_TO_M_PER_S2[units]
    if time_column:
        dt_s = _uniform_step(path, data[:, 0], row_lines)
        t0 = data[0, 0]
        shift = f", re-based from t0 = {t0:g} s" if t0 != 0.0 else ""
    else:
        shift = ""
    return GroundMotion(
        name=Path(path).stem,
        dt_s=dt_s,
        accel_m_per_s2=accel,
        source=f"{os.fspath(path)} (CSV, units {units}{shift})",
    )


def _uniform_step(path, t, row_lines):
    """Check that the times are strictly increasing and uniform; return the step [s]."""
    tol = CSV_TIME_STEP_REL_TOL
    rule = f"uniformly spaced times (within {tol:.1%} of a step)"
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0.0)
    if bad.size:
        i = int(bad[0]) + 1
        raise _file_error(path, row_lines[i],
                          f"time {t[i]!r} s is not after the previous time {t[i - 1]!r} s",
                          "strictly increasing times")
    typical = float(np.median(steps))
    bad = np.flatnonzero(np.abs(steps - typical) > tol * typical)
    if bad.size:
        i = int(bad[0]) + 1
        raise _file_error(
            path, row_lines[i],
            f"time step {steps[i - 1]:.6g} s (from t = {t[i - 1]!r} s to {t[i]!r} s) differs "
            f"from the typical step {typical:.6g} s (non-uniform time step)", rule)
    dt = float((t[-1] - t[0]) / (t.size - 1))
    drift = np.abs(t - (t[0] + np.arange(t.size) * dt))
    i = int(np.argmax(drift))
    if drift[i] > tol * dt:
        raise _file_error(
            path, row_lines[i],
            f"time {t[i]!r} s is {drift[i]:.3g} s off the uniform grid t0 + i*dt "
            f"(dt = {dt:.6g} s; the time step drifts)", rule)
    return dt


