"""What the master says when a run stops: the source of the failure, not its victim.

A run stops on the first FMI call that fails (:class:`~cosim.builds.fmi_host.FmuCallError`). The
instance that refused is not always the cause: an instance whose step returned OK with a
non-finite output hands it on, and the next instance refuses its input. :func:`run_error`
names the first instance whose connected outputs are not finite when the run stopped (else the
one that refused), the time, and that instance's own last log line, with the variable names of
that line prefixed by the instance (``structure.stiffness_matrix[1,1]``, the FMU's name); the
rows recorded before the failure are kept on the error (:attr:`RunError.result`). A run whose
every call returned OK but whose recorded outputs are not finite is refused the same way
(:func:`non_finite_error`).
"""

from __future__ import annotations

import math
import re
from typing import Mapping, Optional, Sequence

from ..builds.fmi_host import STATUS_NAMES, FmuCallError

__all__ = ["RunError", "prefix_variables", "run_error", "non_finite_error", "output_columns", "FiniteCheckedSink",
           "start_sink"]


class RunError(FmuCallError):
    """A run that stopped, as the master reports it (an :class:`~cosim.builds.fmi_host.FmuCallError`).

    Parameters
    ----------
    cause : FmuCallError or None
        The failed call (None: every call returned OK, the recorded outputs are not finite).
    instance : str
        The source instance.
    time : float or None
        Simulated time [s].
    text : str
        The one-line message.
    result : CoSimResult or None
        What was recorded before the run stopped.
    """

    def __init__(self, cause: Optional[FmuCallError], instance: str, time: Optional[float], text: str,
                 result=None):
        RuntimeError.__init__(self, text)
        self.instance, self.time = instance, time
        self.function = cause.function if cause is not None else "fmi2DoStep"
        self.status = cause.status if cause is not None else 0
        self.messages = list(cause.messages) if cause is not None else []
        self.cause = cause
        self.result = result


def prefix_variables(instance: str, variables: Sequence[str], text: str) -> str:
    """``text`` with each ``<variable> = `` of ``instance`` written ``<instance>.<variable> = ``.

    Parameters
    ----------
    instance : str
        Instance name.
    variables : sequence of str
        Its variable names.
    text : str
        A log line of that instance.

    Returns
    -------
    str
    """
    names = sorted(variables, key=len, reverse=True)
    if not names:
        return text
    pattern = re.compile(r"(?<![\w.\[\]])(" + "|".join(re.escape(n) for n in names) + r") = ")
    return pattern.sub(lambda m: f"{instance}.{m.group(1)} = ", text)


def _when(time: Optional[float]) -> str:
    return f" at t = {time:.6g} s" if time is not None else ""


def run_error(exc: FmuCallError, units: Mapping[str, object], connections: Sequence, result=None) -> RunError:
    """The master's error for a run stopped by ``exc``.

    Parameters
    ----------
    exc : FmuCallError
        The failed call.
    units : mapping
        Instance name -> unit (not yet freed: their outputs are read).
    connections : sequence of Connection
        The system.
    result : CoSimResult, optional
        What was recorded.

    Returns
    -------
    RunError
    """
    status = f" returned {STATUS_NAMES[exc.status]}" if exc.status is not None and 0 <= exc.status < 6 else " failed"
    own = units.get(exc.instance)
    names = list(getattr(own, "variables", {}) or {})
    log = prefix_variables(exc.instance, names, exc.messages[-1]) if exc.messages else ""
    refusal = f"{exc.instance}: {exc.function}{_when(exc.time)}{status}" + (f"; FMU log: {log}" if log else "")
    for c in connections:
        src = c.source_instance
        if src == exc.instance or src not in units:
            continue
        try:
            value = units[src].reader([c.source_variable])()[0]
        except Exception:  # noqa: BLE001 - a unit that cannot be read is not named
            continue
        if not (-math.inf < value < math.inf):
            unit_log = getattr(units[src], "messages", [])
            own_log = prefix_variables(src, list(units[src].variables), unit_log[-1]) if unit_log else "none"
            text = (f"{c.source} = {value!r}{_when(exc.time)}: an output of {src} is not finite although its steps "
                    f"returned OK ({src}'s last log line: {own_log}); then {refusal}")
            return RunError(exc, src, exc.time, text, result)
    return RunError(exc, exc.instance, exc.time, refusal, result)


def non_finite_error(result, outputs: Sequence[str]) -> Optional[RunError]:
    """The error of a run whose calls all returned OK but whose recorded values are not finite.

    Parameters
    ----------
    result : CoSimResult
        The run's record.
    outputs : sequence of str
        The recorded columns that are instance outputs (``instance.variable``): they are
        preferred as the source over recorded inputs, which only carry a value on.

    Returns
    -------
    RunError or None
        Naming the first non-finite output (earliest row), or None if every value is finite.
    """
    import numpy as np

    data = result.data
    if data.size == 0 or np.isfinite(data).all():
        return None
    bad = ~np.isfinite(data)
    row = int(np.flatnonzero(bad.any(axis=1))[0])
    cols = [j for j in np.flatnonzero(bad[row]) if result.columns[j] in set(outputs)] or list(np.flatnonzero(bad[row]))
    name = result.columns[cols[0]]
    instance = name.split(".", 1)[0]
    t = float(result.time[row])
    text = (f"{name} = {float(data[row, cols[0]])!r}{_when(t)}: an output of {instance} is not finite although every "
            "FMI call returned OK (the FMU breaks its contract; nothing later in the run is meaningful)")
    return RunError(None, instance, t, text, result)


def output_columns(columns: Sequence[str], units) -> list:
    """The recorded ``columns`` that are outputs of ``units`` (all of them without units).

    Parameters
    ----------
    columns : sequence of str
        ``instance.variable`` names.
    units : mapping
        Instance name -> unit (empty: the compiled backend, whose columns are all outputs).

    Returns
    -------
    list of str
    """
    if not units:
        return list(columns)
    return [n for n in columns if "." in n and n.split(".", 1)[0] in units
            and units[n.split(".", 1)[0]].variables[n.split(".", 1)[1]].causality == "output"]


class FiniteCheckedSink:
    """A sink that makes, chunk by chunk, the check :meth:`CoSimulation.checked` makes of a
    record held in memory: a chunk with a non-finite output stops the run with the
    :func:`~cosim.master.failure.non_finite_error` naming it, before it reaches ``sink``.

    Parameters
    ----------
    sink : object
        The sink wrapped (``write(time, data)``, optionally ``start(names)``).
    units : mapping
        Instance name -> unit (empty: every recorded column is an output).
    """

    def __init__(self, sink, units):
        self.sink, self.units, self.names, self.outputs = sink, units, [], []

    def start(self, names):
        """Take the run's columns and pass them on.

        Parameters
        ----------
        names : sequence of str
            The recorded columns.
        """
        self.names = list(names)
        self.outputs = output_columns(self.names, self.units)
        start_sink(self.sink, names)

    def write(self, time, data):
        """Check one chunk and pass it on.

        Parameters
        ----------
        time : array
            The chunk's times [s].
        data : array
            Its rows, one column per recorded name.

        Raises
        ------
        RunError
            If an output of the chunk is not finite.
        """
        import numpy as np

        error = non_finite_error(_Chunk(self.names, np.asarray(data), np.asarray(time)), self.outputs)
        if error is not None:
            raise error
        self.sink.write(time, data)


class _Chunk:
    """The part of a :class:`CoSimResult` that :func:`~cosim.master.failure.non_finite_error` reads."""

    def __init__(self, columns, data, time):
        self.columns, self.data, self.time = columns, data, time


def start_sink(sink, names) -> None:
    """Tell a sink the run's columns before its first rows (if it wants them).

    Parameters
    ----------
    sink : object
        The sink.
    names : sequence of str
        The recorded columns.
    """
    start = getattr(sink, "start", None)
    if start is not None:
        start(names)
