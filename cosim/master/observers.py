"""Observers: what reads the system during a run and never writes to it.

* :class:`TimeSeriesObserver`: the recorded rows, ``ground.acceleration`` first, then instance
  by instance, in one flat ``array('d')`` (reordered to the requested column order at the end);
  with a sink (:meth:`TimeSeriesObserver.stream_to`) the rows are handed over, in the requested
  order, whenever a chunk is full, so that the memory of a run is that of one chunk;
* :class:`ProgressObserver`: calls the user's ``progress(k, n_steps)`` every
  :data:`PROGRESS_EVERY_STEPS` steps and once at the end.

The algorithms call the observers' operations at the steps they are due; the checks of whether
one is due stay in the loops (an integer comparison a step), so observing costs nothing on the
steps where nothing is observed.
"""

from __future__ import annotations

import array
import time
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from .system import GROUND_ACCELERATION

__all__ = ["PROGRESS_EVERY_STEPS", "TimeSeriesObserver", "ProgressObserver"]

#: The progress callback is called every this many steps (and once at the end).
PROGRESS_EVERY_STEPS = 1000


class TimeSeriesObserver:
    """The recorded signals of one run.

    Parameters
    ----------
    names : sequence of str
        The columns asked for, ``instance.variable`` (``ground.acceleration`` included or not).
    decimation : int
        Record every ``decimation``-th step.

    Attributes
    ----------
    layout : list of str
        The columns in the order they are appended to :attr:`rows`.
    rows : array.array
        The recorded values, row after row.
    """

    def __init__(self, names: Sequence[str], decimation: int = 1):
        self.names = list(names)
        self.decimation = decimation
        self.record_ground = GROUND_ACCELERATION in self.names
        self.layout = [GROUND_ACCELERATION] if self.record_ground else []
        self.rows = array.array("d")
        self.sink = None
        self.rows_out = 0
        self.flush_s = 0.0  # time spent handing rows to the sink (not the loop's)

    def stream_to(self, sink, step_size_s: float, chunk_rows: int) -> None:
        """Hand the rows to ``sink.write(time, data)`` in chunks of ``chunk_rows`` (:meth:`flush`).

        Parameters
        ----------
        sink : object
            Has ``write(time, data)`` (a :class:`~cosim.master.results.TimeHistoryWriter`).
        step_size_s : float
            The communication step h (the rows' times are ``k h``).
        chunk_rows : int
            Rows per chunk (>= 1).
        """
        self.sink = sink
        self.step_size_s = step_size_s
        self.chunk_rows = chunk_rows

    def flush(self, k: int, final: bool = False) -> None:
        """Hand the rows recorded up to step ``k`` to the sink if a chunk is full (or ``final``).

        Called at the progress reports (every :data:`PROGRESS_EVERY_STEPS` steps, when every
        row up to step ``k`` is complete, in both orders) and at the end.

        Parameters
        ----------
        k : int
            The step reached.
        final : bool
            Hand over whatever is left.
        """
        if self.sink is None:
            return
        n_rows = k // self.decimation + 1 - self.rows_out
        if n_rows <= 0 or (n_rows < self.chunk_rows and not final):
            return
        t0 = time.perf_counter()
        data = self._ordered(n_rows)
        del self.rows[:]
        steps = np.arange(self.rows_out, self.rows_out + n_rows, dtype=np.int64) * self.decimation
        self.sink.write(steps.astype(float) * self.step_size_s, data)
        self.rows_out += n_rows
        self.flush_s += time.perf_counter() - t0

    def flush_complete(self) -> int:
        """For a run that stopped: hand the sink every complete row still held (a row the
        failed step left half recorded is dropped).

        Returns
        -------
        int
            The rows handed to the sink in all (0 without a sink).
        """
        if self.sink is None:
            return 0
        width = len(self.layout)
        n_rows = len(self.rows) // width if width else 0
        del self.rows[n_rows * width:]
        if n_rows:
            data = self._ordered(n_rows)
            del self.rows[:]
            steps = np.arange(self.rows_out, self.rows_out + n_rows, dtype=np.int64) * self.decimation
            self.sink.write(steps.astype(float) * self.step_size_s, data)
            self.rows_out += n_rows
        return self.rows_out

    def _ordered(self, n_rows: int) -> np.ndarray:
        width = len(self.layout)
        if not width:
            return np.zeros((n_rows, 0))
        view = np.frombuffer(self.rows, dtype=float).reshape(-1, width)
        try:
            return np.ascontiguousarray(view[:, [self.layout.index(n) for n in self.names]])
        finally:
            del view  # the array may be resized only when no view is left

    def instance_variables(self, inst: str) -> list:
        """The recorded variables of instance ``inst``, in the requested order.

        Parameters
        ----------
        inst : str
            Instance name.

        Returns
        -------
        list of str
            Variable names (without the instance).
        """
        return [n.split(".", 1)[1] for n in self.names if n.split(".", 1)[0] == inst]

    def readers(self, units: Mapping[str, object]) -> list:
        """One reader per instance with recorded variables (appending them adds to the layout).

        Parameters
        ----------
        units : mapping
            Instance name -> unit.

        Returns
        -------
        list of callable
            ``read() -> list`` per instance, in the layout's order.
        """
        out = []
        for inst, unit in units.items():
            vs = self.instance_variables(inst)
            if vs:
                out.append(unit.reader(vs))
                self.layout += [f"{inst}.{v}" for v in vs]
        return out

    def read_and_record_op(self, reader, slots, rec_idx, val, inst, union):
        """One instance's read of connected and recorded outputs in one call.

        The connected outputs (the first ``len(slots)`` values, contiguous cache slots) go to
        the value cache, the recorded ones are appended to the row. Used by the Jacobi order,
        whose recorded rows are its ordinary reads.

        Parameters
        ----------
        reader : callable
            A unit's reader of ``union``.
        slots : sequence of int
            Contiguous cache indices of the connected outputs.
        rec_idx : sequence of int
            Positions in ``union`` of the recorded variables.
        val : list
            The value cache.
        inst : str
            Instance name.
        union : sequence of str
            The variables ``reader`` reads.

        Returns
        -------
        callable
            ``op()``.
        """
        from .manipulators import gather

        a = slots[0] if slots else 0
        b = a + len(slots)
        pick = gather(rec_idx) if rec_idx else (lambda v: ())
        extend = self.rows.extend
        self.layout += [f"{inst}.{union[i]}" for i in rec_idx]

        def op():
            vals = reader()
            val[a:b] = vals[:b - a]
            extend(pick(vals))

        return op

    def table(self, n_steps: int) -> np.ndarray:
        """The recorded rows as a 2-D array in the requested column order.

        Parameters
        ----------
        n_steps : int
            Steps of the run (for the row count when nothing but time is recorded).

        Returns
        -------
        ndarray, shape (rows, len(names))
        """
        return self._ordered(len(range(0, n_steps + 1, self.decimation)))


class ProgressObserver:
    """Reports progress to a callback.

    Parameters
    ----------
    callback : callable or None
        ``callback(k, n_steps)``; None: no reports.
    n_steps : int
        Steps of the run.
    recorder : TimeSeriesObserver, optional
        Its rows are flushed to its sink at each report (:meth:`TimeSeriesObserver.flush`).
    """

    every = PROGRESS_EVERY_STEPS

    def __init__(self, callback: Optional[Callable[[int, int], None]], n_steps: int,
                 recorder: Optional[TimeSeriesObserver] = None):
        self.callback = callback
        self.n_steps = n_steps
        self.recorder = recorder

    def __call__(self, k: int) -> None:
        """Report step ``k``.

        Parameters
        ----------
        k : int
            The step just reached.
        """
        if self.recorder is not None:
            self.recorder.flush(k)
        if self.callback is not None:
            self.callback(k, self.n_steps)

    def done(self) -> None:
        """Report the end of the run."""
        if self.callback is not None:
            self.callback(self.n_steps, self.n_steps)
