"""Algorithms: the Gauss-Seidel and Jacobi schedules of one run.

An algorithm turns the units, the connections and the propagation depths into per-step
operation lists (closures over preallocated readers, writers and a flat value cache, built once
a run) and runs them on an integer step counter ``t_k = k h``. It reads and writes signals only
through those operations: the values written come from the manipulators
(:class:`~cosim.master.manipulators.InputManipulator`), the recorded rows and progress reports
go to the observers (:mod:`cosim.master.observers`). The semantics of both orders are described
in :class:`~cosim.master.CoSimulation`.
"""

from __future__ import annotations

import time as _time
from typing import Mapping, Sequence

from .system import GROUND, GROUND_ACCELERATION, feedthrough_graph

__all__ = ["get_op", "GaussSeidel", "Jacobi", "ALGORITHMS"]


def get_op(reader, slots, val):
    """The read of some outputs of one unit into the value cache.

    Parameters
    ----------
    reader : callable
        What ``unit.reader(names)`` returned.
    slots : sequence of int
        Where each value read goes.
    val : list
        The cache the writes take their values from.

    Returns
    -------
    callable
        ``op()``: one read (a slice assignment where the slots are contiguous).
    """
    a, b = slots[0], slots[-1] + 1
    if list(slots) == list(range(a, b)):
        def op():
            val[a:b] = reader()
    else:
        def op():
            for s, x in zip(slots, reader()):
                val[s] = x
    return op


def _timed(loop, progress, *args) -> float:
    """Run ``loop(*args, progress)``, report the end of the run, return the loop's wall time [s]."""
    t_start = _time.perf_counter()
    loop(*args, progress)
    wall = _time.perf_counter() - t_start
    progress.done()
    return wall


class GaussSeidel:
    """Sensors -> sampled controllers -> plant within one step (no added delay).

    Parameters
    ----------
    sampled : sequence of str
        The sampled instances (stepped at ``t_k`` before the plant).
    """

    name = "gauss-seidel"

    def __init__(self, sampled: Sequence[str] = ()):
        self.sampled = tuple(sampled)

    def run(self, units: Mapping[str, object], connections, depth: Mapping[str, int], h: float, ground: list,
            n_steps: int, inputs, recorder, progress, clock: list) -> float:
        """Exit initialisation, then run ``n_steps`` steps.

        Parameters
        ----------
        units : mapping
            Instance name -> unit, in initialisation mode.
        connections : sequence of Connection
            The system.
        depth : mapping
            Connected output port -> propagation depth.
        h : float
            Communication step [s].
        ground : list
            Ground acceleration samples at ``t_k``, ``k = 0..n_steps``.
        n_steps : int
            Steps.
        inputs : InputManipulator
            Makes the writes (plain or noisy).
        recorder : TimeSeriesObserver
            Receives the rows.
        progress : ProgressObserver
            Receives the progress reports.
        clock : list
            One element, set to ``t_k`` (read by the units' error messages and the noise).

        Returns
        -------
        float
            Wall time of the stepping loop [s].
        """
        for unit in units.values():
            unit.exit_initialization()
        sampled = set(self.sampled)
        conns = connections
        # slots: one per connected output port (ground first)
        sources = [GROUND_ACCELERATION] + [c.source for c in conns if c.source != GROUND_ACCELERATION]
        slot = {}
        val = []
        max_depth = max(depth.values(), default=0)
        # allocate slots level by level, instance by instance: each read fills a contiguous range
        order = []
        for d in range(max_depth + 1):
            for inst in list(units) + [GROUND]:
                for p in dict.fromkeys(sources):
                    if p.split(".", 1)[0] == inst and depth.get(p) == d and p not in slot:
                        slot[p] = len(val)
                        val.append(0.0)
                        order.append(p)
        ground_slot = slot[GROUND_ACCELERATION] if GROUND_ACCELERATION in slot else None
        if ground_slot is None:
            ground_slot = len(val)
            val.append(0.0)
        # ports reachable from the sampled instances' outputs
        _, succ, _ = feedthrough_graph({i: u.dependencies for i, u in units.items()}, conns)
        reach = set()
        stack = [p for p in slot if p.split(".", 1)[0] in sampled]
        while stack:
            p = stack.pop()
            if p in reach:
                continue
            reach.add(p)
            stack.extend(succ.get(p, ()))

        def schedule(kept):
            """Read/write closures, level by level, for the connections in ``kept``.

            Level d reads the outputs of depth d, then writes inputs. An input is written at
            the latest level before the first output of its instance that depends on it is
            read (or at the end if none is read): the fewest writes per instance (a greedy
            interval cover), with every value the same as writing it as early as possible.
            """
            ops = []
            used = {c.source for c in kept}
            read_depth = {}  # (instance, input) -> depth of the first read output depending on it
            for p in used:
                inst, out = p.split(".", 1)
                for inp in units[inst].dependencies.get(out, ()) if inst in units else ():
                    key = (inst, inp)
                    read_depth[key] = min(read_depth.get(key, max_depth + 1), depth[p])
            point = {}
            for inst in units:
                cs = sorted((c for c in kept if c.target_instance == inst),
                            key=lambda c: read_depth.get((inst, c.target_variable), max_depth + 1) - 1)
                last = None
                for c in cs:
                    deadline = min(read_depth.get((inst, c.target_variable), max_depth + 1) - 1, max_depth)
                    if last is None or last < depth[c.source]:
                        last = deadline
                    point[c] = last
            for d in range(max_depth + 1):
                for inst, unit in units.items():
                    outs = [p for p in order if depth[p] == d and p.split(".", 1)[0] == inst and p in used]
                    if outs:
                        ops.append(get_op(unit.reader([p.split(".", 1)[1] for p in outs]), [slot[p] for p in outs], val))
                for inst, unit in units.items():
                    cs = [c for c in kept if c.target_instance == inst and point[c] == d]
                    if cs:
                        ops.append(inputs.set_op(unit, cs, slot, val, clock))
            return ops

        # at t_0 everything; at t_k > 0 not the transfers out of the sampled instances into the
        # plant: they were made after the controllers' step at t_k-1 and have not changed since
        full_first = schedule(conns)
        full = schedule([c for c in conns if not (c.source_instance in sampled and c.target_instance not in sampled)])
        # after the controllers' step: what their outputs change, except the inputs of the
        # sampled instances themselves (consumed only at the next sample, rewritten before it)
        down = schedule([c for c in conns if c.source in reach and c.target_instance not in sampled])
        samp_steps = [u.stepper() for i, u in units.items() if i in sampled]
        plant_steps = [u.stepper() for i, u in units.items() if i not in sampled]
        # recording: ground first, then instance by instance (reordered at the end)
        rec_ground = recorder.record_ground
        rec_readers = recorder.readers(units)
        ext = recorder.rows.extend
        app = recorder.rows.append
        dec = recorder.decimation
        return _timed(self._loop, progress, n_steps, h, ground, ground_slot, val, clock, full_first, full,
                      samp_steps, down, rec_ground, rec_readers, ext, app, dec, plant_steps, progress.every)

    @staticmethod
    def _loop(n_steps, h, ground, ground_slot, val, clock, full_first, full, samp_steps, down, rec_ground,
              rec_readers, ext, app, dec, plant_steps, every, progress):
        next_rec = 0
        next_prog = every
        for k in range(n_steps + 1):
            t = k * h
            clock[0] = t
            val[ground_slot] = ground[k]
            for op in (full if k else full_first):
                op()
            for st in samp_steps:
                st(t, h)
            for op in down:
                op()
            if k == next_rec:
                if rec_ground:
                    app(val[ground_slot])
                for rd in rec_readers:
                    ext(rd())
                next_rec += dec
            if k == n_steps:
                break
            for st in plant_steps:
                st(t, h)
            if k == next_prog:
                progress(k)
                next_prog += every


class Jacobi:
    """Every instance steps on the inputs of the previous step (libcosim's fixed-step scheme).

    Parameters
    ----------
    sampled : sequence of str
        Ignored (every instance is stepped alike); accepted so both algorithms take the same
        arguments.
    """

    name = "jacobi"

    def __init__(self, sampled: Sequence[str] = ()):
        self.sampled = ()

    def run(self, units: Mapping[str, object], connections, depth: Mapping[str, int], h: float, ground: list,
            n_steps: int, inputs, recorder, progress, clock: list) -> float:
        """Settle the initial values, exit initialisation, then run ``n_steps`` steps.

        Parameters
        ----------
        units, connections, depth, h, ground, n_steps, inputs, recorder, progress, clock
            As for :meth:`GaussSeidel.run` (``depth`` is not needed: every output is read
            after the steps).

        Returns
        -------
        float
            Wall time of the stepping loop [s].
        """
        conns = connections
        val = [0.0]
        slot = {GROUND_ACCELERATION: 0}
        rec_ground = recorder.record_ground
        reads, reads_rec = [], []
        for inst, unit in units.items():
            outs = list(dict.fromkeys(c.source_variable for c in conns if c.source_instance == inst))
            rec_vs = recorder.instance_variables(inst)
            slots = []
            for o in outs:
                slot[f"{inst}.{o}"] = len(val)
                slots.append(len(val))
                val.append(0.0)
            if outs:
                reads.append(get_op(unit.reader(outs), slots, val))
            union = outs + [v for v in rec_vs if v not in outs]
            if union:
                rec_idx = [union.index(v) for v in rec_vs]
                reads_rec.append(recorder.read_and_record_op(unit.reader(union), slots, rec_idx, val, inst, union))
        sets = []
        for inst, unit in units.items():
            cs = [c for c in conns if c.target_instance == inst]
            if cs:
                sets.append(inputs.set_op(unit, cs, slot, val, clock))
        app = recorder.rows.append
        dec = recorder.decimation
        # initialisation: read all, then write all, as many times as there are instances
        val[0] = ground[0]
        n_iter = len(units)
        for it in range(n_iter):
            if it == n_iter - 1:
                if rec_ground:
                    app(val[0])
                for op in reads_rec:
                    op()
            else:
                for op in reads:
                    op()
            for op in sets:
                op()
        for unit in units.values():
            unit.exit_initialization()
        steps = [u.stepper() for u in units.values()]
        return _timed(self._loop, progress, n_steps, h, ground, val, clock, steps, rec_ground, app, dec, reads_rec,
                      reads, sets, progress.every)

    @staticmethod
    def _loop(n_steps, h, ground, val, clock, steps, rec_ground, app, dec, reads_rec, reads, sets, every, progress):
        next_rec = dec
        next_prog = every
        for k in range(n_steps):
            t = k * h
            clock[0] = t
            for st in steps:
                st(t, h)
            k1 = k + 1
            clock[0] = k1 * h
            val[0] = ground[k1]
            if k1 == next_rec:
                if rec_ground:
                    app(val[0])
                for op in reads_rec:
                    op()
                next_rec += dec
            else:
                for op in reads:
                    op()
            for op in sets:
                op()
            if k1 == next_prog:
                progress(k1)
                next_prog += every


#: Order name -> algorithm class.
ALGORITHMS = {GaussSeidel.name: GaussSeidel, Jacobi.name: Jacobi}
