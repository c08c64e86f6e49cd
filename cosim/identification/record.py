"""A laboratory record of an MR damper: the column map, the CSV reader and its checks."""

from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from .velocity import VELOCITY_WINDOW_S, velocity_from_displacement, velocity_window

__all__ = ["ColumnSpec", "DEFAULT_TRAIN_FRACTION", "IdentifyError", "MIN_SAMPLES_PER_PARAMETER", "MODELS", "Record", "SIGNALS", "UNITS", "parse_column_map", "read_record"]


#: Signals of a record, in the order of the column map; velocity is optional (derived from the
#: displacement when absent).
SIGNALS = ("time", "displacement", "velocity", "voltage", "force")
_REQUIRED = ("time", "displacement", "voltage", "force")

#: Accepted units per signal -> factor to SI (s, m, m/s, V, N). The first is the default.
UNITS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "displacement": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "velocity": {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3},
    "voltage": {"V": 1.0},
    "force": {"N": 1.0, "kN": 1e3},
}

#: ``--model`` choices -> the damper model kind of ``mr_damper_models``.
MODELS = {"lugre": "lugre", "bouc-wen": "bouc_wen"}

#: Default fit window: the first 70 % of the record's duration.
DEFAULT_TRAIN_FRACTION = 0.7

#: A fit window needs at least this many samples per fitted parameter (a heuristic margin of
#: data over unknowns; below it the fit is not asked for).
MIN_SAMPLES_PER_PARAMETER = 20

#: Constant-voltage rule: the voltage is taken as constant over the fit window when its range
#: (max - min) is below this fraction of its largest magnitude (or it is zero throughout).
CONSTANT_VOLTAGE_FRACTION = 0.01


class IdentifyError(ValueError):
    """Input that cannot be identified: one line naming the file and the line or column."""


@dataclass(frozen=True)
class ColumnSpec:
    """Where one signal is in the file.

    Attributes
    ----------
    signal : str
        The signal: ``time``, ``displacement``, ``velocity``, ``voltage`` or ``force``.
    column : str
        Its header name in the file.
    unit : str
        The file's unit (e.g. ``cm/s``).
    factor : float
        SI value = file value x ``factor``.
    """

    signal: str
    column: str
    unit: str
    factor: float


def parse_column_map(text: Optional[str], origin: str = "--columns") -> dict:
    """Parse ``time=t,displacement=D:cm,velocity=V:cm/s,voltage=Y:V,force=F:N``.

    Parameters
    ----------
    text : str or None
        Comma-separated ``signal=column[:unit]`` items; signals from :data:`SIGNALS`, units from
        :data:`UNITS` (default: the signal's SI unit). None: every signal in the column of its
        own name, in SI units (velocity only if the file has such a column).
    origin : str
        Named in error messages.

    Returns
    -------
    dict
        ``{signal: ColumnSpec}``; ``velocity`` may be absent.

    Raises
    ------
    IdentifyError
        For a malformed item, an unknown or repeated signal, a unit not in the list, or a
        required signal missing (time, displacement, voltage, force).
    """
    if text is None:
        return {s: ColumnSpec(s, s, next(iter(UNITS[s])), 1.0) for s in SIGNALS}
    out = {}
    for item in (p.strip() for p in str(text).split(",")):
        if not item:
            continue
        signal_name, eq, rest = item.partition("=")
        signal_name = signal_name.strip()
        if not eq or not rest.strip():
            raise IdentifyError(f"{origin}: {item!r}: expected signal=column or signal=column:unit")
        if signal_name not in SIGNALS:
            raise IdentifyError(f"{origin}: {item!r}: unknown signal {signal_name!r}; expected one of "
                                f"{', '.join(SIGNALS)}")
        if signal_name in out:
            raise IdentifyError(f"{origin}: signal {signal_name!r} is given twice")
        column, colon, unit = rest.partition(":")
        column, unit = column.strip(), unit.strip()
        if not column:
            raise IdentifyError(f"{origin}: {item!r}: empty column name")
        units = UNITS[signal_name]
        if not colon:
            unit = next(iter(units))
        if unit not in units:
            raise IdentifyError(f"{origin}: column {column!r} ({signal_name}): unit {unit!r} is not one of "
                                f"{', '.join(units)}")
        out[signal_name] = ColumnSpec(signal_name, column, unit, units[unit])
    missing = [s for s in _REQUIRED if s not in out]
    if missing:
        raise IdentifyError(f"{origin}: no column for {', '.join(missing)} (required: {', '.join(_REQUIRED)}; "
                            "velocity is optional)")
    return out


@dataclass(frozen=True)
class Record:
    """A measured record in SI units, checked (see :func:`read_record`).

    Attributes
    ----------
    path : str
    sha256 : str
        Of the file's bytes.
    columns : dict
        ``{signal: "column[:unit]"}`` as used (the column map).
    time_s, displacement_m, velocity_m_per_s, voltage_V, force_N : ndarray
        One value per sample.
    velocity_derived : bool
        True if the velocity was derived from the displacement (:func:`velocity_from_displacement`).
    lines : ndarray of int
        The file's line number of each sample (1-based).
    """

    path: str
    sha256: str
    columns: dict
    time_s: np.ndarray
    displacement_m: np.ndarray
    velocity_m_per_s: np.ndarray
    voltage_V: np.ndarray
    force_N: np.ndarray
    velocity_derived: bool
    lines: np.ndarray

    def __len__(self) -> int:
        return len(self.time_s)


def _read_lines(path: Path) -> tuple:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise IdentifyError(f"{path}: no such file") from None
    except OSError as exc:
        raise IdentifyError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise IdentifyError(f"{path}: not a UTF-8 text file (byte {exc.start})") from None
    return raw, text.splitlines()


def read_record(path, column_map: Optional[dict] = None) -> Record:
    """Read and check a measured record.

    The file: a header row of column names, then one row per sample, comma-separated (quotes
    as in any CSV). Blank lines and lines starting with ``#`` are skipped anywhere. Columns
    with an empty header name are allowed at the end of the header (trailing commas), and rows
    may stop short of them. Only the mapped columns are read.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    column_map : dict, optional
        From :func:`parse_column_map` (default: ``parse_column_map(None)``).

    Returns
    -------
    Record

    Raises
    ------
    IdentifyError
        Naming the file and the line or column: an empty file, a missing or repeated column, a
        short row, an empty, non-numeric, NaN or infinite cell, or a time not after the
        previous sample's.
    """
    path = Path(path)
    cmap = parse_column_map(None) if column_map is None else dict(column_map)
    raw, lines = _read_lines(path)
    kept = [(i, line) for i, line in enumerate(lines, 1) if line.strip() and not line.lstrip().startswith("#")]
    if not kept:
        raise IdentifyError(f"{path}: no header row (the file is empty)")
    rows = list(csv.reader([line for _, line in kept]))
    numbers = [i for i, _ in kept]
    if len(rows) != len(kept):  # a quoted cell that runs on over line ends
        raise IdentifyError(f"{path}: a quote is not closed on its line (line numbers can no longer be told): "
                            "every row must be one line")
    header = [h.strip() for h in rows[0]]
    header_line = numbers[0]
    while header and header[-1] == "":
        header.pop()
    for j, name in enumerate(header):
        if name == "":
            raise IdentifyError(f"{path} line {header_line}: column {j + 1} has no name (empty header names are "
                                "allowed only at the end of the header)")
    if column_map is None and "velocity" not in header:
        cmap.pop("velocity")
    index = {}
    for sig, spec in cmap.items():
        hits = [j for j, name in enumerate(header) if name == spec.column]
        if not hits:
            raise IdentifyError(f"{path} line {header_line}: no column {spec.column!r} ({sig}) in the header "
                                f"(columns: {', '.join(header)})")
        if len(hits) > 1:
            raise IdentifyError(f"{path} line {header_line}: column {spec.column!r} ({sig}) appears "
                                f"{len(hits)} times in the header")
        index[sig] = hits[0]
    data = {sig: np.empty(len(rows) - 1) for sig in cmap}
    for r, (row, line_no) in enumerate(zip(rows[1:], numbers[1:])):
        for sig, j in index.items():
            col = cmap[sig].column
            if j >= len(row):
                raise IdentifyError(f"{path} line {line_no}: no cell for column {col!r} ({sig}): the row has "
                                    f"{len(row)} cells")
            cell = row[j].strip()
            if not cell:
                raise IdentifyError(f"{path} line {line_no}, column {col!r} ({sig}): empty cell (a missing "
                                    "sample: remove the row or fill it)")
            try:
                value = float(cell)
            except ValueError:
                raise IdentifyError(f"{path} line {line_no}, column {col!r} ({sig}): {cell!r} is not a "
                                    "number") from None
            if math.isnan(value):
                raise IdentifyError(f"{path} line {line_no}, column {col!r} ({sig}): NaN (a missing sample: "
                                    "remove the row or fill it)")
            if math.isinf(value):
                raise IdentifyError(f"{path} line {line_no}, column {col!r} ({sig}): {cell!r} is not finite")
            data[sig][r] = value
    sample_lines = np.array(numbers[1:], dtype=int)
    if len(sample_lines) == 0:
        raise IdentifyError(f"{path}: a header (line {header_line}) but no samples")
    for sig, spec in cmap.items():
        data[sig] *= spec.factor
    t = data["time"]
    dt = np.diff(t)
    bad = np.flatnonzero(~(dt > 0.0))
    if bad.size:
        k = int(bad[0]) + 1
        col = cmap["time"].column
        raise IdentifyError(f"{path} line {sample_lines[k]}, column {col!r} (time): {t[k]!r} s is not after "
                            f"the previous sample's {t[k - 1]!r} s (line {sample_lines[k - 1]}): time must "
                            "increase")
    derived = "velocity" not in cmap
    if derived:
        window_n = velocity_window(t)
        if len(t) < window_n:
            raise IdentifyError(f"{path}: {len(t)} samples (lines {sample_lines[0]}-{sample_lines[-1]}); deriving "
                                f"the velocity from the displacement needs at least {window_n} "
                                f"({VELOCITY_WINDOW_S * 1e3:g} ms of samples)")
        velocity = velocity_from_displacement(t, data["displacement"])
    else:
        velocity = data["velocity"]
    columns = {sig: f"{spec.column}:{spec.unit}" for sig, spec in cmap.items()}
    return Record(str(path), hashlib.sha256(raw).hexdigest(), columns, t, data["displacement"], velocity,
                  data["voltage"], data["force"], derived, sample_lines)


