"""The result of a run: recorded signals keyed ``instance.variable``, and its JSON record."""

from __future__ import annotations

import json
import platform
from collections import OrderedDict
from pathlib import Path

import numpy as np

__all__ = ["CoSimResult", "package_versions"]


def package_versions() -> dict[str, str]:
    """Versions of the packages a result depends on (for the JSON record).

    Returns
    -------
    dict of str to str
        ``{"python": ..., "numpy": ..., ...}``; ``"not installed"`` for a missing package.
    """
    from importlib import metadata

    out = {"python": platform.python_version()}
    for dist in ("numpy", "scipy", "fmpy", "pythonfmu", "mr-cosim"):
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
        path = Path(path)
        table = np.column_stack([self.time, self.data]) if self.columns else self.time[:, None]
        np.savetxt(path, table, delimiter=",", header=",".join(self.names), comments="", fmt="%.17g")
        return path

    def write_json(self, path, scenario=None, metrics=None) -> Path:
        """JSON record of the run: scenario, metrics, run info, package versions and columns.

        The signals themselves go to :meth:`write_csv`; this file says how they were made.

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
        doc = {
            "format": "mr-cosim run record 1",
            "scenario": scenario,
            "metrics": metrics,
            "run": self.info,
            "versions": package_versions(),
            "columns": list(self.names),
            "rows": len(self),
        }
        path.write_text(json.dumps(doc, indent=2, default=_json_default) + "\n", encoding="utf-8")
        return path
