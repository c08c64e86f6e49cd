"""The result of a run: recorded signals keyed ``instance.variable``, and its JSON record; the
files of time histories, written chunk by chunk as a run goes, and read back.

Two formats, one layout (``time`` first, then one column per ``instance.variable``, float64):

* ``"arrow"`` (default, ``.arrow``): an Arrow IPC file (Feather v2) written with pyarrow, one
  record batch per chunk of rows. Exact float64, smaller than the CSV and written many times
  faster (docs/performance.md); read by pyarrow, pandas (``read_feather``), polars
  (``read_ipc``), R's arrow and DuckDB. Its index is a footer written when the run ends; the
  batches before it are a plain Arrow stream, so the rows of a run that was killed can still
  be read (:func:`read_time_histories` says so, ``partial=True`` returns them).
* ``"csv"`` (``.csv``): the FMI cross-check layout, header ``time,instance.variable,...``, 17
  significant digits (round-trip exact); the bytes ``numpy.savetxt`` writes for the whole table.

:func:`read_time_histories` reads either (told apart by their first bytes, not by the name) and
refuses any other file in one line.
"""

from __future__ import annotations

import json
import platform
from collections import OrderedDict
from pathlib import Path
from typing import Optional

import numpy as np

__all__ = ["CoSimResult", "package_versions", "FORMATS", "SUFFIXES", "CHUNK_ROWS", "ResultsFileError",
           "CutShortError", "TimeHistoryWriter", "read_time_histories", "time_history_format"]

#: Formats of the time histories (:class:`TimeHistoryWriter`); the first is the default.
FORMATS = ("arrow", "csv")
#: File name suffix of each format.
SUFFIXES = {"arrow": ".arrow", "csv": ".csv"}
#: Rows per chunk written (4.6 MB for every output of the 3-story benchmark system).
CHUNK_ROWS = 16384
#: ``format`` of an Arrow file's schema metadata.
ARROW_FORMAT_TAG = "mr-cosim time histories 1"
_ARROW_MAGIC = b"ARROW1"
_CSV_FMT = "%.17g"


def package_versions() -> dict[str, str]:
    """Versions of the packages a result depends on (for the JSON record).

    Returns
    -------
    dict of str to str
        ``{"python": ..., "numpy": ..., ...}``; ``"not installed"`` for a missing package.
    """
    from importlib import metadata

    out = {"python": platform.python_version()}
    for dist in ("numpy", "scipy", "fmpy", "pythonfmu", "pyarrow", "mr-cosim"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _json_default(obj):
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    return str(obj)


class CoSimResult:
    """Recorded signals of one run: ``time`` and one column per ``instance.variable``.

    Attributes
    ----------
    time : ndarray
        Recorded times [s], ``k h`` for the recorded step numbers k (exact products).
    columns : tuple of str
        Column names ``instance.variable`` in recording order (``time`` not included).
    data : ndarray, shape (len(time), len(columns))
        Values (Integer variables as floats).
    steps : ndarray of int
        The recorded step numbers k.
    info : dict
        Run information (backend, order, step, instances, parameters, connections, timing).

    Parameters
    ----------
    time : array_like
        Recorded times [s].
    columns : sequence of str
        Column names ``instance.variable``.
    data : array_like, shape (len(time), len(columns))
        Recorded values.
    steps : array_like of int
        Recorded step numbers.
    info : dict
        Run information.
    """

    def __init__(self, time, columns, data, steps, info):
        self.time = np.asarray(time, dtype=float)
        self.columns = tuple(columns)
        self.data = np.asarray(data, dtype=float)
        self.steps = np.asarray(steps, dtype=np.int64)
        self.info = dict(info)
        self._index = {c: i for i, c in enumerate(self.columns)}

    @property
    def names(self) -> tuple[str, ...]:
        """``("time",) + columns``."""
        return ("time",) + self.columns

    def __len__(self):
        return self.time.size

    def __contains__(self, name):
        return name == "time" or name in self._index

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.data[:, self._index[name]]
        except KeyError:
            raise KeyError(f"{name!r}: not recorded; columns are {list(self.columns)}") from None

    def as_dict(self) -> "OrderedDict[str, np.ndarray]":
        """``{"time": ..., "instance.variable": ...}`` (views of :attr:`data`).

        Returns
        -------
        OrderedDict
            ``time`` first, then one array per column.
        """
        out = OrderedDict(time=self.time)
        for c in self.columns:
            out[c] = self[c]
        return out

    def to_structured(self) -> np.ndarray:
        """A numpy structured array with fields ``time`` then the columns (float64).

        Returns
        -------
        ndarray
            One record per recorded time.
        """
        arr = np.empty(len(self), dtype=[(n, "f8") for n in self.names])
        arr["time"] = self.time
        for c in self.columns:
            arr[c] = self[c]
        return arr

    def write(self, path, fmt: Optional[str] = None) -> Path:
        """The time histories to a file of format ``fmt`` (:data:`FORMATS`), chunk by chunk.

        Parameters
        ----------
        path : str or Path
            Destination file.
        fmt : str, optional
            ``"arrow"`` or ``"csv"``; default: from the suffix of ``path`` (``.csv``: csv).

        Returns
        -------
        Path
            ``path``.
        """
        with TimeHistoryWriter(path, self.columns, fmt, self.info.get("step_size_s")) as writer:
            for a in range(0, max(len(self), 1), CHUNK_ROWS):
                writer.write(self.time[a:a + CHUNK_ROWS], self.data[a:a + CHUNK_ROWS])
        return writer.path

    def write_csv(self, path) -> Path:
        """CSV in the FMI cross-check layout: header ``time,instance.variable,...``, then one
        row per recorded time, values with 17 significant digits (round-trip exact).

        Parameters
        ----------
        path : str or Path
            Destination file.

        Returns
        -------
        Path
            ``path``.
        """
        return self.write(path, "csv")

    def write_json(self, path, scenario=None, metrics=None) -> Path:
        """JSON record of the run: scenario, metrics, run info, package versions and columns.

        The signals themselves go to :meth:`write` (or were streamed by a
        :class:`TimeHistoryWriter`: then ``info["time_histories"]`` names the file, its format
        and rows, and the record says so under ``time_histories``); this file says how they
        were made.

        Parameters
        ----------
        path : str or Path
            Destination file.
        scenario : dict, optional
            The scenario the run came from (``Scenario.to_dict()``).
        metrics : dict, optional
            The run's metrics.

        Returns
        -------
        Path
            ``path``.
        """
        path = Path(path)
        run = dict(self.info)
        histories = run.pop("time_histories", None)
        doc = {
            "format": "mr-cosim run record 1",
            "scenario": scenario,
            "metrics": metrics,
            "run": run,
            "versions": package_versions(),
            "columns": list(self.names),
            "rows": histories["rows"] if histories else len(self),
        }
        if histories:
            doc["time_histories"] = histories
        path.write_text(json.dumps(doc, indent=2, default=_json_default) + "\n", encoding="utf-8")
        return path


# ---------------------------------------------------------------------------------------------
# Files of time histories
# ---------------------------------------------------------------------------------------------
class ResultsFileError(ValueError):
    """A file of time histories that cannot be read (the message is one line naming the file)."""


class CutShortError(ResultsFileError):
    """A file of time histories that ends before its run did (e.g. the run was killed).

    Parameters
    ----------
    message : str
        What it holds, in one line.
    path : Path
        The file.
    rows : int
        The complete rows it holds.

    Attributes
    ----------
    path : Path
        The file.
    rows : int
        The complete rows it holds.
    """

    def __init__(self, message: str, path: Path, rows: int):
        super().__init__(message)
        self.path = path
        self.rows = rows


def time_history_format(path, fmt: Optional[str] = None) -> str:
    """The format a file of time histories is written in: ``fmt``, else from the suffix.

    Parameters
    ----------
    path : str or Path
        The file.
    fmt : str, optional
        ``"arrow"`` or ``"csv"``.

    Returns
    -------
    str
        One of :data:`FORMATS` (a suffix other than ``.csv`` means ``"arrow"``).
    """
    if fmt is None:
        return "csv" if Path(path).suffix.lower() == ".csv" else FORMATS[0]
    if fmt not in FORMATS:
        raise ValueError(f"format = {fmt!r}: must be one of {', '.join(FORMATS)}")
    return fmt


class TimeHistoryWriter:
    """Writes time histories chunk by chunk (:meth:`write`), so that a run of any length needs
    the memory of one chunk; :meth:`close` finishes the file. Used as a context manager, an
    exception inside removes the unfinished file, unless :meth:`keep` finished it (a run that
    stopped keeps the rows it recorded before the failure).

    Parameters
    ----------
    path : str or Path
        Destination file.
    columns : sequence of str, optional
        Column names ``instance.variable`` (``time`` is written first, not named here); None:
        given later to :meth:`start` (by the master, when the run's columns are known).
    fmt : str, optional
        ``"arrow"`` or ``"csv"``; default from the suffix (:func:`time_history_format`).
    step_size_s : float, optional
        The run's communication step, kept in an Arrow file's metadata.

    Attributes
    ----------
    path : Path
        The file.
    format : str
        Its format.
    rows : int
        Rows written so far.
    """

    def __init__(self, path, columns=None, fmt: Optional[str] = None, step_size_s: Optional[float] = None):
        self.path = Path(path)
        self.format = time_history_format(self.path, fmt)
        self.step_size_s = step_size_s
        self.columns: Optional[tuple] = None
        self.rows = 0
        self._closed = False
        self._kept = False
        self._fh = self._writer = None
        if columns is not None:
            self.start(columns)

    def start(self, columns) -> None:
        """Open the file for these columns, making its folder if needed (the master calls it
        once the run's columns are known, when the writer was made without them).

        Parameters
        ----------
        columns : sequence of str
            Column names ``instance.variable``.
        """
        columns = tuple(columns)
        if self.columns is not None:
            if columns != self.columns:
                raise ValueError(f"{self.path}: opened for columns {list(self.columns)}, not {list(columns)}")
            return
        self.columns = columns
        names = ("time",) + columns
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.format == "csv":
            self._fh = open(self.path, "w", encoding="utf-8", newline="")
            self._fh.write(",".join(names) + "\n")
        else:
            import pyarrow as pa

            meta = {"format": ARROW_FORMAT_TAG}
            if self.step_size_s is not None:
                meta["step_size_s"] = repr(float(self.step_size_s))
            self._schema = pa.schema([pa.field(n, pa.float64()) for n in names], metadata=meta)
            self._fh = pa.OSFile(str(self.path), "wb")
            self._writer = pa.ipc.new_file(self._fh, self._schema)

    def write(self, time, data) -> None:
        """Append rows.

        Parameters
        ----------
        time : array_like, shape (rows,)
            Their times [s].
        data : array_like, shape (rows, len(columns))
            Their values.
        """
        if self.columns is None:
            raise ValueError(f"{self.path}: write before start (the columns are not known yet)")
        time = np.asarray(time, dtype=float)
        data = np.asarray(data, dtype=float).reshape(time.size, len(self.columns))
        if not time.size:
            return
        if self._writer is None:
            table = np.column_stack([time, data]) if self.columns else time[:, None]
            np.savetxt(self._fh, table, delimiter=",", fmt=_CSV_FMT)
        else:
            import pyarrow as pa

            cols = np.ascontiguousarray(data.T)
            self._writer.write_batch(pa.record_batch([pa.array(time)] + [pa.array(c) for c in cols],
                                                     schema=self._schema))
        self.rows += time.size

    def close(self) -> Path:
        """Finish the file (the Arrow footer, or the last CSV bytes).

        Returns
        -------
        Path
            The file.
        """
        if not self._closed:
            self._closed = True
            if self._writer is not None:
                self._writer.close()
            if self._fh is not None:
                self._fh.close()
        return self.path

    def keep(self) -> Path:
        """Finish the file of a run that stopped, so that it holds the rows written before the
        failure (a complete, readable file); leaving the context with the error keeps it.

        Returns
        -------
        Path
            The file.
        """
        self._kept = True
        return self.close()

    def abort(self) -> None:
        """Close and remove the unfinished file (if it was opened)."""
        opened = self._fh is not None
        try:
            self.close()
        finally:
            if opened:
                self.path.unlink(missing_ok=True)

    def describe(self) -> dict:
        """What the run's JSON record says about this file.

        Returns
        -------
        dict
            ``{"file": name, "format": ..., "rows": ...}``.
        """
        return {"file": self.path.name, "format": self.format, "rows": self.rows}

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None or self._kept:
            self.close()
        else:
            self.abort()
        return False


def _sniff(path: Path) -> str:
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
    except FileNotFoundError:
        raise ResultsFileError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ResultsFileError(f"{path}: a folder, not a file of time histories") from None
    if head.startswith(_ARROW_MAGIC):
        return "arrow"
    if head.startswith(b"time,") or head.strip() == b"time":
        return "csv"
    what = "empty" if not head else f"it starts with {head[:16]!r}"
    raise ResultsFileError(f"{path}: not a file of time histories of mr-cosim (an Arrow IPC file, or a CSV "
                           f"whose header starts with 'time'): {what}")


def _steps(time: np.ndarray, h: Optional[float]) -> np.ndarray:
    if h and time.size:
        return np.rint(time / h).astype(np.int64)
    return np.arange(time.size, dtype=np.int64)


def _cut_short(path: Path, fmt: str, names, time: np.ndarray) -> CutShortError:
    held = (f"{time.size} complete rows, t = {time[0]:.6g} .. {time[-1]:.6g} s" if time.size
            else "no complete row")
    return CutShortError(f"{path}: cut short ({fmt} file without its end: the run that wrote it did not "
                         f"finish, e.g. it was killed); it holds {held} of {len(names) - 1} columns; "
                         "read_time_histories(path, partial=True) returns them", path, int(time.size))


def _read_arrow(path: Path):
    import pyarrow as pa

    try:
        with pa.OSFile(str(path), "rb") as fh:
            table = pa.ipc.open_file(fh).read_all()
        complete = True
    except (pa.ArrowInvalid, OSError):  # no footer: read the stream of batches before it
        complete = False
        with open(path, "rb") as fh:
            raw = fh.read()
        batches, schema = [], None
        try:
            reader = pa.ipc.open_stream(pa.py_buffer(raw)[8:])
            schema = reader.schema
            while True:
                try:
                    batches.append(reader.read_next_batch())
                except StopIteration:
                    break
        except (pa.ArrowInvalid, OSError):
            pass  # the first incomplete message: what came before it is what the file holds
        if schema is None:
            raise ResultsFileError(f"{path}: cut short before its first row (an Arrow file without its schema)") \
                from None
        table = pa.Table.from_batches(batches, schema=schema)
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    if meta.get("format") != ARROW_FORMAT_TAG:
        raise ResultsFileError(f"{path}: an Arrow file, but not time histories of mr-cosim "
                               f"(schema metadata format = {meta.get('format')!r}, expected {ARROW_FORMAT_TAG!r})")
    names = tuple(table.column_names)
    if not names or names[0] != "time":
        raise ResultsFileError(f"{path}: its first column is {names[:1]}, expected 'time'")
    cols = [table.column(i).to_numpy() for i in range(len(names))]
    data = np.column_stack(cols[1:]) if len(cols) > 1 else np.zeros((cols[0].size, 0))
    h = float(meta["step_size_s"]) if "step_size_s" in meta else None
    return names, cols[0], data, h, complete


def _read_csv(path: Path):
    with open(path, "r", encoding="utf-8", newline="") as fh:
        header = fh.readline()
        names = tuple(header.rstrip("\r\n").split(","))
        text = fh.read()
    complete = not text or text.endswith("\n")
    lines = text.splitlines()
    if not complete:
        lines = lines[:-1]  # the row being written when the run stopped
    width = len(names)
    for i, line in enumerate(lines):
        if line.count(",") != width - 1:
            if i == len(lines) - 1 and not complete:
                break
            raise ResultsFileError(f"{path}: line {i + 2} has {line.count(',') + 1} fields, the header {width}")
    try:
        table = np.loadtxt(lines, delimiter=",", ndmin=2) if lines else np.zeros((0, width))
    except ValueError as exc:
        raise ResultsFileError(f"{path}: not numbers: {str(exc).splitlines()[0]}") from None
    table = table.reshape(-1, width)
    return names, np.ascontiguousarray(table[:, 0]), np.ascontiguousarray(table[:, 1:]), None, complete


def read_time_histories(path, partial: bool = False) -> CoSimResult:
    """Read a file of time histories of either format (:data:`FORMATS`, told by its first bytes).

    Parameters
    ----------
    path : str or Path
        An Arrow IPC file or a CSV written by :class:`TimeHistoryWriter` (or
        :meth:`CoSimResult.write`, ``mr-cosim run``, ``mr-cosim compare``).
    partial : bool
        For a file cut short (the run was killed): return the complete rows it holds instead of
        raising :class:`CutShortError`.

    Returns
    -------
    CoSimResult
        The signals; ``info`` holds ``file``, ``format`` and, for a file cut short read with
        ``partial``, ``cut_short = True``.

    Raises
    ------
    ResultsFileError
        For a file of another format (one line naming the file and what it starts with).
    CutShortError
        For a file cut short, saying how many rows it holds up to which time.
    """
    path = Path(path)
    fmt = _sniff(path)
    names, time, data, h, complete = _read_arrow(path) if fmt == "arrow" else _read_csv(path)
    if not complete and not partial:
        raise _cut_short(path, fmt, names, time)
    info = {"file": str(path), "format": fmt}
    if h is not None:
        info["step_size_s"] = h
    if not complete:
        info["cut_short"] = True
    return CoSimResult(time, names[1:], data, _steps(time, h), info)
