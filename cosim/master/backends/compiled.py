"""The "compiled" backend of the master: the whole benchmark closed loop in one C step loop.

What runs in C (``cosim/csrc/mrc_loop.c``, one call per run or per batch of runs):

* the ShearFrame step ``s+ = [Ad | Bd] [s; xg''; f]`` and its outputs (the state, its
  differences and the accelerations ``A_acc [s; xg''; f]``, as ShearFrame computes them);
* the MRDamper, LuGre (exact z update) or Spencer Bouc-Wen (RK4 with the per-step sub-step
  rule and the linear velocity hold), ported from ``fmus/damper/mr_damper_models.py`` line for
  line;
* the MRController: the C99 law of ``MRControllerNative.fmu`` (``fmus/controller_native/src``),
  every strategy;
* the coupling, in Gauss-Seidel or Jacobi order, exactly as :class:`~cosim.master.CoSimulation`
  schedules the direct backend, and the recording at a chosen decimation.

What Python does once per run, with the direct backend's own code so that the two cannot
disagree on it: every parameter check (the direct adapters' ``exit_initialization`` and
``ControllerConfig``, hence the same error messages), the discrete structure matrices (scipy's
``expm``, :func:`fmus.structure.shear_frame_models.discretize_zoh`), the clipped-optimal gain
(scipy's Riccati solvers, :meth:`MRControllerLaw.kalman_gain_matrix`) and the ground samples.

Same bits as the direct backend: the C code repeats the Python arithmetic operation for
operation (``-ffp-contract=off``), and the matrix-vector products go through the very BLAS
function numpy calls for ``numpy.dot`` (``cblas_dgemv`` of numpy's bundled OpenBLAS), found at
load time and checked bit for bit against ``numpy.dot`` on random matrices; where that check
fails or numpy has no such BLAS, plain C loops are used and the products can differ from
numpy's in the last bit (:func:`blas_source` says which).

The modules of the backend, one job each: this one checks a system, lays it out for the C loop,
runs it and reads its errors; :mod:`.compiled_library` builds, caches and loads the library
(compiled on first use; without a C compiler :func:`available` is False and the master falls
back to the direct backend with one warning) and holds its binary interface;
:mod:`.compiled_blas` finds and checks numpy's BLAS; :mod:`.compiled_errors` turns the loop's
failures into the direct backend's errors; :mod:`.compiled_series` is the damper-only
entry point, :func:`damper_series`, one MRDamper over a sampled record (at each sample's own
step) in one C call, for the least-squares fits of ``mr-cosim identify`` (:mod:`cosim.identification`).
Their public functions are also names of this module.

Batch entry point: :func:`run_batch` runs many prepared systems in one C call (one process, no
Python per step or between runs); ctypes releases the GIL for it, so threads may run batches
side by side.
"""

from __future__ import annotations

import ctypes
import dataclasses
import threading
import time as _time
import warnings
from typing import Callable, Optional, Sequence

import numpy as np

from ...builds.fmi_host import FmuCallError
from ..failure import FiniteCheckedSink, RunError, run_error, start_sink
from ..grid import count_steps
from .compiled_blas import blas_source, gemv_address
from .compiled_errors import raise_error
from .compiled_library import (BOUC_WEN, DAMPER_OUTPUTS, FLUSH, LUGRE, SRC_CONST, SRC_FORCE, SRC_GROUND, SRC_OUTPUT,
                               SRC_VOLTAGE, Device, Run, Source, available, cache_dir, library, library_path,
                               unavailable_reason)
from .compiled_series import SERIES_STORIES, damper_series
from .direct import DirectBackend, make_direct_unit

__all__ = [
    "CompiledBackend",
    "available",
    "unavailable_reason",
    "blas_source",
    "library",
    "cache_dir",
    "check_system",
    "PreparedRun",
    "prepare",
    "run_prepared",
    "run_batch",
]

# ---------------------------------------------------------------------------------------------
# The system
# ---------------------------------------------------------------------------------------------
_STRUCTURE_FEEDTHROUGH = "absolute_acceleration"


def _slots(sim) -> tuple:
    """The damper slots of ``sim`` present in its models (:func:`~cosim.master.damper_instances`)."""
    from ..system import damper_instances

    return tuple(slot for slot in damper_instances(sim.damper_stories) if slot.damper in sim.models)


def check_system(sim) -> None:
    """Refuse what the C loop does not run, naming the reason.

    The C loop runs a building (instance ``structure``, ShearFrame) alone or with one damper
    per damper story (MRDamper), each with or without its controller (MRController), named as
    :func:`~cosim.master.damper_instances` names them, with the default connections
    (:func:`~cosim.master.default_connections` for ``sim.damper_stories``), no input noise, the
    controllers as the sampled instances, and fixed inputs only where no connection drives them.

    Parameters
    ----------
    sim : CoSimulation
        The system.

    Raises
    ------
    ValueError
        With the reason and the backend to use instead.
    """
    from ..system import default_connections, select_connections

    slots = _slots(sim)
    with_damper = bool(slots)
    with_controller = with_damper and all(slot.controller in sim.models for slot in slots)
    expected_models = {"structure": "ShearFrame"}
    for slot in slots:
        expected_models[slot.damper] = "MRDamper"
        if with_controller:
            expected_models[slot.controller] = "MRController"
    if dict(sim.models) != expected_models:
        raise ValueError(f"backend 'compiled' runs a building (structure: ShearFrame) with a damper (MRDamper) in each "
                         f"damper story {list(sim.damper_stories)}, each with or without its controller "
                         f"(MRController), named as master.damper_instances names them; not {dict(sim.models)}; "
                         "use backend 'direct'")
    expected = select_connections(default_connections(sim.n_stories, with_controller=with_controller,
                                                      damper_stories=sim.damper_stories), list(sim.models))
    if tuple(sim.connections) != tuple(expected):
        raise ValueError("backend 'compiled' runs the default connections of the benchmark system "
                         "(master.default_connections); use backend 'direct' for other connections")
    if sim.input_noise:
        raise ValueError("backend 'compiled' adds no input noise; use backend 'direct' for input_noise")
    driven = {c.target for c in sim.connections}
    fixable = {f"{slot.damper}.voltage" for slot in slots} | {
        f"structure.damper_force[{i}]" for i in range(1, sim.n_stories + 1)}
    bad = sorted(p for p in sim.fixed_inputs if p not in fixable or p in driven)
    if bad:
        raise ValueError(f"backend 'compiled': fixed_inputs {bad} are not supported here "
                         f"(supported: the inputs no connection drives among {sorted(fixable - driven) or 'none'}); "
                         "use backend 'direct'")
    controllers = tuple(slot.controller for slot in slots) if with_controller else ()
    if sim.order == "gauss-seidel" and tuple(sim.sampled) != controllers:
        raise ValueError(f"backend 'compiled': the sampled instances are the controllers {list(controllers)}; "
                         f"use backend 'direct' for sampled = {list(sim.sampled)}")


_MATRICES_CACHE: dict = {}


def _structure_matrices(frame, h: float) -> tuple:
    """[Ad | Bd] and the acceleration rows A_acc of the building's output map, as ShearFrame
    multiplies them (read-only arrays, cached by the matrices and the step)."""
    from fmus.structure import shear_frame_models as sfm

    b = frame.matrices
    key = (b.M.tobytes(), b.K.tobytes(), b.C.tobytes(), h)
    hit = _MATRICES_CACHE.get(key)
    if hit is not None:
        return hit
    full = frame._abd(h)[-1]  # the frame's own [Ad | Bd] for h (one discretisation per building and step)
    out = sfm.acceleration_matrix(b)
    n = b.n_stories
    n2 = 2 * n
    # the column prefixes of [x; x'; xg''; f_1..f_m], m = 1..n, one after another (mrc_loop.h)
    abd = np.ascontiguousarray(np.concatenate([full[:, :n2 + 1 + m].ravel() for m in range(1, n + 1)]))
    y = np.ascontiguousarray(np.concatenate([out[:, :n2 + 1 + m].ravel() for m in range(1, n + 1)]))
    abd.flags.writeable = False
    y.flags.writeable = False
    if len(_MATRICES_CACHE) > 256:
        _MATRICES_CACHE.clear()
    _MATRICES_CACHE[key] = (abd, y)
    return abd, y


class PreparedRun:
    """One system ready for the C loop: the ctypes structure and the arrays it points to.

    Made by :func:`prepare`; run by :func:`run_prepared` or :func:`run_batch`. ``names`` are the
    recorded columns, ``units`` the direct adapters that checked the parameters (their
    messages name the instance in errors).

    Parameters
    ----------
    sim : CoSimulation
        The system.
    units : dict
        Its direct adapters, parameters set.
    names : list of str
        The recorded columns.
    n_steps, decimation : int
        Steps and recording decimation.
    ground : ndarray
        The ground samples on the grid.
    """

    def __init__(self, sim, units: dict, names: list, n_steps: int, decimation: int, ground: np.ndarray):
        self.sim = sim
        self.units = units
        self.names = names
        self.n_steps = n_steps
        self.decimation = decimation
        self.ground = ground
        self.keep: list = []  # arrays the structure points to
        self.slots: tuple = ()  # the damper slots, in the order of the C loop's devices
        self.struct = Run()
        self.constants: dict = {}  # recorded parameters: column -> value
        self.columns: list = []    # C channel of each recorded column (or -1: a constant)
        self.data: Optional[np.ndarray] = None
        self.wall_s = 0.0
        self.flush_error: Optional[BaseException] = None  # what the sink raised (recording in chunks)
        self.flush_s = 0.0  # time spent handing chunks to the sink (not the loop's)

    def _ptr(self, array: np.ndarray) -> int:
        self.keep.append(array)
        return array.ctypes.data


def _controller_outputs(n: int) -> list:
    """MRController's outputs in the order of the C loop's controller channels (mrc_loop.h)."""
    from fmus.controller import mr_controller_fmu as ctl

    return ctl.output_names(n) + ["sensor_saturation_count"]


def _structure_outputs(n: int) -> list:
    """The ShearFrame outputs in the order of the rows of its output map Y."""
    from fmus.structure import shear_frame_models as sfm

    fmu_names = {"acceleration": "absolute_acceleration"}
    out = []
    for name in sfm.output_names(n):
        base, _, idx = name.partition("[")
        out.append(f"{fmu_names.get(base, base)}[{idx}")
    return out


def _channels(n: int, slots: Sequence, with_controller: bool) -> dict:
    """Recordable output ``instance.variable`` -> C channel (mrc_loop.h)."""
    ch = {"ground.acceleration": 0}
    outputs = _structure_outputs(n)
    for j, name in enumerate(outputs):
        ch[f"structure.{name}"] = 1 + j
    controller = _controller_outputs(n)
    per_device = len(DAMPER_OUTPUTS) + len(controller)
    for d, slot in enumerate(slots):
        base = 1 + len(outputs) + d * per_device
        for j, name in enumerate(DAMPER_OUTPUTS):
            ch[f"{slot.damper}.{name}"] = base + j
        if with_controller:
            for j, name in enumerate(controller):
                ch[f"{slot.controller}.{name}"] = base + len(DAMPER_OUTPUTS) + j
    return ch


def _source(sim, port: str, units: dict, slots: Sequence, rows: dict, feeds: dict) -> tuple:
    """(kind, index, value) of the C loop's source of input ``port`` (mrc_loop.h MRC_SRC_*);
    ``feeds``: input port -> the first connection that drives it."""
    feeding = feeds.get(port)
    if feeding is None:
        inst, var = port.split(".", 1)
        value = sim.fixed_inputs.get(port, units[inst].variables[var].start)
        return SRC_CONST, 0, float(value)
    src = feeding.source
    if src == "ground.acceleration":
        return SRC_GROUND, 0, 0.0
    inst, var = feeding.source_instance, feeding.source_variable
    if inst == "structure":
        return SRC_OUTPUT, rows[var], 0.0
    for d, slot in enumerate(slots):
        if inst == slot.damper and var == "force":
            return SRC_FORCE, d, 0.0
        if inst == slot.controller and var == "voltage":
            return SRC_VOLTAGE, d, 0.0
    raise ValueError(f"backend 'compiled': connection {feeding} is not one the C loop runs; use backend 'direct'")


def _set_source(target: Source, spec: tuple) -> None:
    target.kind, target.index, target.value = spec


def prepare(sim, duration_s: float, record: Optional[Sequence[str]] = None, decimation: int = 1,
            numpy_blas: bool = True, chunk_rows: int = 0) -> PreparedRun:
    """Check ``sim``'s parameters with the direct adapters and lay the run out for C.

    ``numpy_blas=False``: plain C loops for the matrix-vector products even where numpy's BLAS
    was found (what the loop does on a numpy without a usable CBLAS).

    Raises what the direct backend raises for the same system: ValueError for a bad record
    list, :class:`~cosim.builds.fmi_host.FmuCallError` (``fmi2ExitInitializationMode``) for invalid
    parameters, and for a step size the controller rejects (``fmi2DoStep`` at t = 0).

    Parameters
    ----------
    sim : CoSimulation
        The system (backend ``compiled``).
    duration_s : float
        End time [s].
    record : sequence of str, optional
        Columns to record (as :meth:`CoSimulation.run`).
    decimation : int
        Record every n-th step.
    numpy_blas : bool
        Use numpy's BLAS for the products where it was found.
    chunk_rows : int
        0: the output array holds the whole run; > 0: it holds this many rows and the run is
        recorded in chunks (:func:`run_prepared` with a sink).

    Returns
    -------
    PreparedRun
    """
    from fmus.controller import mr_controller_fmu as ctl_fmu
    from fmus.controller import mr_controller_laws as law
    from fmus.damper import mr_damper_models as dm

    check_system(sim)
    if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
        raise ValueError(f"decimation = {decimation!r}: must be an integer >= 1")
    h = sim.step_size_s
    n = sim.n_stories
    n_steps = count_steps(duration_s, h)
    ground = np.ascontiguousarray(sim.ground_array(n_steps), dtype=float)
    clock = [0.0]
    units = {name: make_direct_unit(model, name, n, clock) for name, model in sim.models.items()}
    names = sim.record_names(units, record)
    run = PreparedRun(sim, units, names, n_steps, decimation, ground)
    r = run.struct
    for inst, unit in units.items():
        unit.enter_initialization(0.0, sim.parameters.get(inst))
    structure = units["structure"]
    structure.exit_initialization()
    try:  # what the direct backend's first step says for a step with non-finite matrices
        structure.frame.discrete_matrices(h)
    except ValueError as exc:
        raise structure.failed_step_error(0.0, exc) from exc
    abd, amat = _structure_matrices(structure.frame, h)
    slots = _slots(sim)
    with_controller = bool(slots) and all(slot.controller in units for slot in slots)
    run.slots = slots
    r.n, r.n_steps, r.h = n, n_steps, h
    r.abd, r.amat, r.ground = run._ptr(abd), run._ptr(amat), run._ptr(ground)
    r.jacobi = 1 if sim.order == "jacobi" else 0
    r.with_controller = int(with_controller)
    fixed = np.array([float(sim.fixed_inputs.get(f"structure.damper_force[{i}]",
                                                 structure.variables[f"damper_force[{i}]"].start))
                      for i in range(1, n + 1)])
    r.fixed_force = run._ptr(fixed)
    structure_outputs = _structure_outputs(n)
    rows = {name: j for j, name in enumerate(structure_outputs)}
    feeds: dict = {}
    for c in sim.connections:
        feeds.setdefault(c.target, c)
    devices = (Device * max(len(slots), 1))()
    run.keep.append(devices)
    ctl_inputs = ctl_fmu.input_names(n)
    starts_names = _controller_outputs(n)
    for d, slot in enumerate(slots):
        dev = devices[d]
        dev.force_column = slot.story - 1
        damper_unit = units[slot.damper]
        damper_unit.exit_initialization()
        damper = damper_unit.damper
        p = damper.params
        values = [float(getattr(p, f.name)) for f in dataclasses.fields(p)]
        lugre = isinstance(p, dm.LuGreParams)
        dev.damper_model = LUGRE if lugre else BOUC_WEN
        for i, v in enumerate(values):
            dev.damper_p[i] = v
        dev.damper_vmax = damper.v_max_V
        dev.bw_zbound = 0.0 if lugre else p.z_bound_m()
        dev.bw_linear_hold = 0 if lugre else int(damper.velocity_hold == "linear")
        for field, var in (("displacement", "displacement"), ("velocity", "velocity"), ("voltage", "voltage")):
            spec = _source(sim, f"{slot.damper}.{var}", units, slots, rows, feeds)
            if spec[0] == SRC_OUTPUT and _STRUCTURE_FEEDTHROUGH in structure_outputs[spec[1]]:
                raise ValueError(f"backend 'compiled': {slot.damper}.{var} is fed by a feedthrough output; "
                                 "use backend 'direct'")
            _set_source(getattr(dev, field), spec)
        if not with_controller:
            continue
        cu = units[slot.controller]
        config = cu.checked_config()
        try:
            ctl_fmu.check_step_size(config, h, n)
        except ValueError as exc:
            raise cu.step_error(0.0, f"step rejected: {exc}") from exc
        table = ctl_fmu.variable_table(n)
        pvalues = cu.parameter_values
        real = np.array([float(pvalues.get(v.name, v.start)) for v in table])
        ints = np.array([int(pvalues.get(v.name, v.start)) if v.type == "Integer" else 0 for v in table],
                        dtype=np.intc)
        dev.ctl_real, dev.ctl_int = run._ptr(real), run._ptr(ints)
        if config.strategy in law.KALMAN_STRATEGIES:
            cu.exit_initialization()  # the Python law: the same design checks and messages
            G = np.ascontiguousarray(cu.law.kalman_gain_matrix(h), dtype=float)
            dev.ctl_G, dev.ctl_G_size = run._ptr(G), G.size
        starts = np.array([cu.variables[name].start for name in starts_names], dtype=float)
        dev.ctl_start = run._ptr(starts)
        sources = (Source * len(ctl_inputs))()
        for j, name in enumerate(ctl_inputs):
            _set_source(sources[j], _source(sim, f"{slot.controller}.{name}", units, slots, rows, feeds))
        run.keep.append(sources)
        dev.ctl_in = ctypes.addressof(sources)
    r.n_dev = len(slots)
    r.dev = ctypes.addressof(devices)
    r.n_ctl_inputs = len(ctl_inputs)
    r.gemv = gemv_address(n)[0] if numpy_blas else None
    # recording
    channels = _channels(n, slots, with_controller)
    cols = []
    for j, name in enumerate(names):
        if name in channels:
            cols.append(channels[name])
            continue
        inst, var = name.split(".", 1)
        causality = units[inst].variables[var].causality
        if causality == "parameter":
            run.constants[j] = float(units[inst].value(var))
            cols.append(0)
        else:
            raise ValueError(f"record: {name!r} is an {causality}; backend 'compiled' records outputs, parameters "
                             "and ground.acceleration (use backend 'direct' to record inputs)")
    run.columns = cols
    rec = np.array(cols, dtype=np.intc)
    n_rows = len(range(0, n_steps + 1, decimation))
    if chunk_rows > 0:
        n_rows = min(n_rows, chunk_rows)
        r.chunk_rows = n_rows
    out = np.empty((n_rows, max(len(cols), 1)))  # every row is written before it is read
    r.decimation, r.n_rec, r.rec, r.out = decimation, len(cols), run._ptr(rec), run._ptr(out)
    run.data = out
    return run


def _finish(run: PreparedRun, rows: Optional[int] = None, out: Optional[np.ndarray] = None) -> np.ndarray:
    full = (run.data if out is None else out)[:rows]
    data = full[:, :len(run.columns)]
    for j, value in run.constants.items():
        data[:, j] = value
    return np.ascontiguousarray(data)


class _Pipeline:
    """The recording in chunks: the C loop's flush callback hands a full chunk to a second
    thread, which passes it to ``sink.write(time, data)``, and goes on filling the other of two
    buffers; so writing the file and summarising it run beside the loop (on another core), and
    the memory is two chunks."""

    def __init__(self, run: PreparedRun, sink, progress: Optional[Callable[[int, int], None]]):
        import queue

        self.run, self.sink, self.progress = run, sink, progress
        self.buffers = [run.data, np.zeros_like(run.data)]
        self.current = 0
        self.done_rows = 0
        self.free: "queue.Queue[int]" = queue.Queue()
        self.free.put(1)
        self.todo: "queue.Queue" = queue.Queue()
        self.error: Optional[BaseException] = None
        self.thread = threading.Thread(target=self._work, name="mr-cosim recording", daemon=True)
        self.thread.start()
        self.callback = FLUSH(self._flush)

    def _flush(self, rows: int) -> int:  # in the loop's thread, between two steps
        t0 = _time.perf_counter()
        try:
            self.todo.put((self.current, rows, self.done_rows))
            self.done_rows += rows
            nxt = self.free.get()
            if self.error is not None:
                return 1
            self.current = nxt
            self.run.struct.out = self.buffers[nxt].ctypes.data
            if self.progress is not None:
                k = (self.done_rows - 1) * self.run.decimation
                self.progress(min(k, self.run.n_steps), self.run.n_steps)
            return 0
        except BaseException as exc:  # noqa: BLE001 - raised again when the loop has stopped
            self.error = self.error or exc
            return 1
        finally:
            self.run.flush_s += _time.perf_counter() - t0

    def _work(self) -> None:
        h, dec = self.run.sim.step_size_s, self.run.decimation
        while True:
            item = self.todo.get()
            if item is None:
                return
            buf, rows, start = item
            try:
                if self.error is None:
                    steps = np.arange(start, start + rows, dtype=np.int64) * dec
                    self.sink.write(steps.astype(float) * h, _finish(self.run, rows, self.buffers[buf]))
            except BaseException as exc:  # noqa: BLE001 - handed to the loop's thread
                self.error = exc
            self.free.put(buf)

    def finish(self) -> None:
        """Wait for the last chunk; raise what the sink raised."""
        self.todo.put(None)
        self.thread.join()
        self.run.struct.out = self.buffers[0].ctypes.data
        if self.error is not None:
            self.run.flush_error = self.error
            raise self.error


def run_prepared(run: PreparedRun, sink=None, progress: Optional[Callable[[int, int], None]] = None) -> np.ndarray:
    """Run one prepared system; the recorded data (rows x columns, ``run.names`` order).

    With ``sink`` (the run prepared with ``chunk_rows``): the rows go to ``sink.write(time,
    data)`` a chunk at a time as the loop runs (a C callback hands each full chunk to a second
    thread and goes on in the other of two buffers; ``progress(k, n_steps)`` after each), and
    the data returned has no rows. ``run.wall_s`` is the loop's own time, without the waits
    for a free buffer.

    Parameters
    ----------
    run : PreparedRun
        The prepared run.
    sink : object, optional
        Receives the rows in chunks.
    progress : callable, optional
        ``progress(k, n_steps)`` after each chunk handed to ``sink``.

    Returns
    -------
    ndarray
    """
    lib = library(run.struct.n)
    pipeline = None
    if sink is not None:
        if not run.struct.chunk_rows:
            raise ValueError("run_prepared: a sink needs a run prepared with chunk_rows > 0")
        pipeline = _Pipeline(run, sink, progress)
        run.struct.flush = ctypes.cast(pipeline.callback, ctypes.c_void_p)
    t0 = _time.perf_counter()
    try:
        rc = lib.mrc_run_one(ctypes.byref(run.struct))
    finally:
        run.struct.flush = None
        run.wall_s = _time.perf_counter() - t0 - run.flush_s  # the loop's own time, waits for the writer excluded
        if pipeline is not None:
            pipeline.finish()  # raises what the sink raised
    if rc:
        raise_error(run)
    return _finish(run, 0) if sink is not None else _finish(run)


def run_batch(runs: Sequence[PreparedRun], errors: str = "raise") -> list:
    """Run many prepared systems in one C call; their recorded data in order.

    All runs must have the same number of stories (one library). ``errors="raise"``: the first
    failed run's error is raised (after all have run); ``"return"``: a failed run's entry is
    its exception instead of its data.

    Parameters
    ----------
    runs : sequence of PreparedRun
        The systems.
    errors : {"raise", "return"}
        Raise the first failure, or return it in place of that run's data.

    Returns
    -------
    list
        Per run, its data (or its exception).
    """
    if errors not in ("raise", "return"):
        raise ValueError(f"errors = {errors!r}: must be 'raise' or 'return'")
    if not runs:
        return []
    n = runs[0].struct.n
    if any(r.struct.n != n for r in runs):
        raise ValueError("run_batch: every run must have the same number of stories")
    lib = library(n)
    array = (Run * len(runs))()
    for i, r in enumerate(runs):
        ctypes.memmove(ctypes.byref(array[i]), ctypes.byref(r.struct), ctypes.sizeof(Run))
    t0 = _time.perf_counter()
    lib.mrc_run_batch(array, len(runs))
    wall = _time.perf_counter() - t0
    out = []
    first = None
    for i, r in enumerate(runs):
        ctypes.memmove(ctypes.byref(r.struct), ctypes.byref(array[i]), ctypes.sizeof(Run))
        r.wall_s = wall / len(runs)
        if r.struct.err_kind:
            try:
                raise_error(r)
            except Exception as exc:  # noqa: BLE001 - handed back or re-raised below
                out.append(exc)
                first = first or exc
            continue
        out.append(_finish(r))
    if first is not None and errors == "raise":
        raise first
    return out


def run_system(sim, duration_s: float, record: Optional[Sequence[str]], decimation: int,
               progress: Optional[Callable[[int, int], None]], sink=None, chunk_rows: int = 16384) -> tuple:
    """What :meth:`CoSimulation.run` needs from this backend: (names, data, wall seconds).

    Parameters
    ----------
    sim : CoSimulation
        The system.
    duration_s : float
        End time [s].
    record : sequence of str or None
        Columns to record.
    decimation : int
        Record every n-th step.
    progress : callable or None
        ``progress(k, n_steps)``: called at the end (the loop runs in one call), and with a
        sink after each chunk.
    sink : object, optional
        Receives the rows in chunks of ``chunk_rows`` as the loop runs (:func:`run_prepared`).
    chunk_rows : int
        Rows per chunk with a sink.

    Returns
    -------
    tuple
        ``(names, data, wall_s)``.
    """
    run = prepare(sim, duration_s, record, decimation, chunk_rows=chunk_rows if sink is not None else 0)
    sim.last_units = list(run.units.values())
    if sink is not None:
        start_sink(sink, run.names)
    try:
        data = run_prepared(run, sink, progress)
    finally:
        for unit in run.units.values():
            unit.free()
    if progress is not None:
        progress(run.n_steps, run.n_steps)
    return run.names, data, run.wall_s


def result_of(run: PreparedRun, data: np.ndarray):
    """The :class:`~cosim.master.CoSimResult` of a prepared run from its recorded data.

    Parameters
    ----------
    run : PreparedRun
        The prepared run.
    data : ndarray
        What the loop recorded.

    Returns
    -------
    CoSimResult
    """
    import datetime

    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    return run.sim.make_result(run.names, data, run.n_steps, run.decimation, started, run.wall_s, run.wall_s, {})


def fallback_warning() -> str:
    """The one line said when backend 'compiled' falls back to 'direct'.

    Returns
    -------
    str
    """
    return f"backend 'compiled' is not available ({unavailable_reason()}); running backend 'direct' instead"


__all__ += ["run_system", "result_of", "fallback_warning", "library_path", "damper_series"]

#: The number of stories of the library the damper-only entry point loads (:mod:`.compiled_series`).
_SERIES_STORIES = SERIES_STORIES


class CompiledBackend(DirectBackend):
    """The benchmark system's whole loop in C (:func:`run_system`); the direct adapters check
    its parameters and name its instances in errors. Without a C compiler it falls back to the
    direct backend with one warning (:func:`fallback_warning`)."""

    name = "compiled"
    batches = True
    runs_any_structure = False  # the loop in C is the linear structure's exact step

    def resolved(self, sim) -> DirectBackend:
        check_system(sim)
        if not available(sim.n_stories):
            warnings.warn(fallback_warning(), RuntimeWarning, stacklevel=3)
            return DirectBackend()
        return self

    def run(self, sim, duration_s: float, record: Optional[Sequence[str]], decimation: int,
            progress: Optional[Callable[[int, int], None]], sink, chunk_rows: int):
        import datetime

        n_steps = count_steps(duration_s, sim.step_size_s)
        started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        t_total = _time.perf_counter()
        if sink is not None:  # samples its ground motion itself (prepare)
            sink = FiniteCheckedSink(sink, {})
        try:
            names, data, wall = run_system(sim, duration_s, record, decimation, progress, sink, chunk_rows)
        except RunError:  # already names its source (a chunk with a non-finite output)
            raise
        except FmuCallError as exc:  # the loop's units are gone: their variables named, nothing read
            named = {n: make_direct_unit(m, n, sim.n_stories) for n, m in sim.models.items()}
            raise run_error(exc, named, ()) from exc
        result = sim.make_result(names, data, n_steps, decimation, started, wall, _time.perf_counter() - t_total,
                                 {}, streamed=sink is not None)
        return sim.checked(result, {})

    def run_info(self, sim) -> dict:
        return {"compiled_products": blas_source(sim.n_stories)}

    def prepare(self, sim, duration_s: float, record: Optional[Sequence[str]] = None,
                decimation: int = 1) -> PreparedRun:
        """:func:`prepare` (one system of a batch).

        Parameters
        ----------
        sim : CoSimulation
            The system.
        duration_s : float
            End time [s].
        record : sequence of str, optional
            Columns to record.
        decimation : int
            Record every n-th step.

        Returns
        -------
        PreparedRun
        """
        return prepare(sim, duration_s, record, decimation)

    def run_batch(self, runs: Sequence[PreparedRun], errors: str = "raise") -> list:
        """:func:`run_batch`.

        Parameters
        ----------
        runs : sequence of PreparedRun
            Prepared systems of one number of stories.
        errors : "raise" or "return"
            As :func:`run_batch`.

        Returns
        -------
        list
        """
        return run_batch(runs, errors)

    def result_of(self, run: PreparedRun, data: np.ndarray):
        """:func:`result_of`.

        Parameters
        ----------
        run : PreparedRun
            The prepared run.
        data : ndarray
            What the loop recorded.

        Returns
        -------
        CoSimResult
        """
        return result_of(run, data)
