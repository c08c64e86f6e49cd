"""The co-simulation master's front: :class:`CoSimulation` assembles a system and runs it.

:class:`CoSimulation` checks its inputs once and hands the run to its backend, chosen by name
from :data:`cosim.master.backends.BACKEND_TYPES`. The FMU and direct backends make the units
(:mod:`cosim.master.backends.fmu`, :mod:`cosim.master.backends.direct`), and
:meth:`CoSimulation.step_units` orders the transfers (:mod:`cosim.master.system`) and hands them
to an algorithm (:mod:`cosim.master.algorithms`) with its manipulators
(:mod:`cosim.master.manipulators`) and observers (:mod:`cosim.master.observers`). The compiled
backend (:mod:`cosim.master.backends.compiled`) runs the benchmark system's whole loop in C
instead and uses :meth:`CoSimulation.ground_samples`, :meth:`CoSimulation.record_names` and
:meth:`CoSimulation.make_result` for what it shares with the others.
"""

from __future__ import annotations

import datetime
import math
import platform
import time as _time
from collections import OrderedDict
from pathlib import Path
from typing import Callable, Mapping, Optional, Sequence, Union

import numpy as np

from fmus.constants import DEFAULT_STEP_S

from ..builds.fmi_host import FmuCallError
from .algorithms import ALGORITHMS
from .backends import BACKEND_TYPES
from .failure import FiniteCheckedSink, RunError, non_finite_error, output_columns, run_error, start_sink
from .grid import count_steps
from .manipulators import INPUT_NOISE_BAND_HZ, InputManipulator, check_noise_spec
from .observers import PROGRESS_EVERY_STEPS, ProgressObserver, TimeSeriesObserver
from .results import CHUNK_ROWS, CoSimResult
from .system import (GROUND, GROUND_ACCELERATION, INTERCHANGEABLE_MODELS, SAMPLED_MODELS, Connection,
                     default_connections, propagation_levels, select_connections, split_port)

__all__ = ["ORDERS", "BACKENDS", "CoSimulation"]

#: Coupling orders (:mod:`cosim.master.algorithms`).
ORDERS = tuple(ALGORITHMS)
#: Backends (:mod:`cosim.master.backends`): FMUs through fmpy, the same physics in-process, or
#: the whole loop in C.
BACKENDS = tuple(BACKEND_TYPES)


class CoSimulation:
    """A coupled system and how to run it.

    Parameters
    ----------
    models : mapping
        Instance name -> model name (``"ShearFrame"``, ``"MRDamper"``, ``"MRController"``), in
        declaration order (the order instances are stepped and recorded).
    connections : sequence of Connection, optional
        Default: :func:`default_connections` filtered to the instances present.
    ground : GroundMotion, callable, array or None
        Ground acceleration [m/s^2]: a :class:`~cosim.scenarios.ground_motions.GroundMotion` (sampled with
        ``at(k h)``), a vectorised callable ``a(t_array)``, or the samples on the grid
        (``len >= n_steps + 1``); None: zero.
    parameters : mapping, optional
        ``{instance: {parameter name: value}}``, set in initialisation mode (FMU names).
    fixed_inputs : mapping, optional
        ``{"instance.input": value}`` for inputs that no connection drives; set once, in
        initialisation mode. Other unconnected inputs keep their start values.
    backend : "fmu", "direct" or "compiled"
        ``"compiled"`` runs only the benchmark system
        (:func:`cosim.master.backends.compiled.check_system` says why not otherwise); without a
        C compiler it warns once and runs ``"direct"``.
    fmu_paths : mapping, optional
        Model name -> ``.fmu`` path (FMU backend), e.g. ``{"ShearFrame": ".../ShearFrame.fmu"}``.
    n_stories : int, optional
        Stories of the direct backend's models and of the default connections; default: read
        from the ShearFrame FMU (FMU backend) or 3.
    damper_stories : sequence of int
        The stories with a damper, for the default connections (:func:`damper_instances` names
        their instances: ``damper``/``controller`` for one damper, ``damper_{j}``/``controller_{j}``
        for several); default: story 1 only.
    step_size_s : float
        Communication step h [s], default 1e-3.
    order : "gauss-seidel" or "jacobi"
    sampled : sequence of str, optional
        Gauss-Seidel only: the sampled controllers, stepped at ``t_k`` before the plant; default
        the instances of model ``MRController``.
    logging_on : bool
        FMU logging (messages are collected and quoted in errors).
    input_noise : mapping, optional
        Measurement noise on connected inputs: ``{"instance.input": (rms, seed)}`` or
        ``(rms, seed, f_low_hz, f_high_hz)``. At every transfer into that input at ``t_k`` the
        master writes ``value + n_k`` instead of the value, with ``n`` the samples on the
        communication grid ``t_k = k h, k = 0..n_steps`` of
        :func:`~cosim.scenarios.ground_motions.band_limited_white_noise` (Gaussian, ideal band-pass,
        sample RMS exactly ``rms``, in the input's unit; band default
        :data:`INPUT_NOISE_BAND_HZ`, the upper edge capped at ``1/(2h)``). Deterministic: the
        same spec, step and number of steps give the same bits; the sequence depends on the
        run's number of steps (the filter is circular over the run), so a longer run does not
        extend a shorter one's noise. The source's own value (and every other input it feeds)
        is unchanged; a recorded noisy input shows the noisy value. Use distinct seeds for
        independent noises.

    Notes
    -----
    **Orders.**

    **Gauss-Seidel** (default; sensors -> controller -> damper -> structure within a step, no
    added delay; DESIGN.md section 4). At each ``t_k``:

    1. ground sample ``a_g(t_k)``; every connected output is read and every input written in
       topological order of the feedthrough graph (:func:`propagation_levels`): structure
       displacements and velocities -> damper inputs -> damper force -> structure damper_force
       -> absolute accelerations -> controller inputs. The damper voltage is still ``v_k-1``,
       so the force the controller measures at ``t_k`` is the force with the previous
       voltage (``v_-1`` = the controller's start value, 0 V).
    2. each sampled controller steps ``doStep(t_k, h)``: its output ``v_k`` is computed from
       the inputs of ``t_k`` and holds over ``[t_k, t_k+1)``.
    3. the connections downstream of the controllers' outputs are propagated again (voltage ->
       damper voltage -> damper force -> structure damper_force). The controllers' own inputs
       are not rewritten: they keep the samples of ``t_k`` and are rewritten at ``t_k+1``.
    4. the row of ``t_k`` is recorded: every recorded value is consistent at ``t_k`` with
       ``v_k`` applied (for a LuGre damper the recorded force includes ``v_k``'s feedthrough).
    5. every other instance steps ``doStep(t_k, h)`` with these inputs held.

    The controller's voltage therefore acts within the step in which it was computed (no
    delay beyond the sampling itself); inputs are zero-order held. The controller also steps
    at the last point ``t_n`` so that the last row is consistent like the others (the plant is
    not stepped past ``t_n``). Fewer FMI calls, same values: an input is written at the latest
    level before an output depending on it is read (so an instance's inputs go in as few
    ``fmi2SetReal`` calls as possible), and at ``t_k > 0`` the transfers out of the controllers
    made in 3. at ``t_k-1`` are not repeated in 1.

    **Jacobi** (what libcosim's fixed-step algorithm does; one step of delay). At
    initialisation (in FMI initialisation mode, after the parameters) the master transfers
    values as many times as there are instances: read every connected output of every
    instance first, then write every connected input (so that initial values settle through
    chains of feedthrough). Row 0 is recorded from the last transfer's readings. Then for each
    step k: every instance, controllers included, steps ``doStep(t_k, h)`` on the inputs
    written at the end of the previous step; then ALL outputs are read (a feedthrough output is
    the value the FMU computes after its step with its pre-step inputs, as libcosim transfers
    cached outputs), the row of ``t_k+1`` is recorded from these readings, and only then are
    all inputs written. Consequences: the voltage computed from the samples at ``t_k`` acts over
    ``[t_k+1, t_k+2)`` (one step of delay against Gauss-Seidel), and every feedthrough path
    lags one step too: the force applied to the structure over ``[t_k, t_k+1)`` is the
    damper's force at state ``k`` with the displacement and velocity of ``t_k-1``, and the
    recorded absolute accelerations at ``t_k`` use the force applied over the previous step.
    Both lags are first-order coupling errors (O(h)), like the zero-order holds, but larger:
    against the monolithic solution of the benchmark plant at constant voltage (smooth input,
    h = 0.5 ms) the largest floor-1 absolute-acceleration error is 2.7x (Bouc-Wen, 0 and 1 V)
    to 5.5x (LuGre, 1 V) that of Gauss-Seidel; the other floors and the displacements are
    hardly affected (tests/master/test_master.py).
    """

    def __init__(self, models: Mapping[str, str], connections: Optional[Sequence[Connection]] = None, *,
                 ground=None, parameters: Optional[Mapping[str, Mapping[str, float]]] = None,
                 fixed_inputs: Optional[Mapping[str, float]] = None, backend: str = "fmu",
                 fmu_paths: Optional[Mapping[str, Union[str, Path]]] = None, n_stories: Optional[int] = None,
                 step_size_s: float = DEFAULT_STEP_S, order: str = "gauss-seidel",
                 sampled: Optional[Sequence[str]] = None, logging_on: bool = True,
                 input_noise: Optional[Mapping[str, Sequence]] = None,
                 damper_stories: Sequence[int] = (1,)):
        if not models:
            raise ValueError("models: at least one instance is needed")
        self.models = OrderedDict((str(k), str(v)) for k, v in models.items())
        if GROUND in self.models:
            raise ValueError(f"instance name {GROUND!r} is reserved for the master's ground motion")
        for name in self.models:
            if "." in name or not name:
                raise ValueError(f"instance name {name!r}: must be non-empty and contain no '.'")
        if backend not in BACKENDS:
            raise ValueError(f"backend = {backend!r}: must be one of {BACKENDS}")
        if order not in ORDERS:
            raise ValueError(f"order = {order!r}: must be one of {ORDERS}")
        h = step_size_s
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step_size_s = {step_size_s!r} s: must be finite and > 0")
        self.backend = backend
        self.order = order
        self.step_size_s = float(h)
        self.fmu_paths = {str(k): Path(v) for k, v in (fmu_paths or {}).items()}
        self._backend = BACKEND_TYPES[backend]()
        self._backend.check_models(self)
        self.n_stories = self._resolve_stories(n_stories)
        self.damper_stories = tuple(damper_stories)
        if connections is None:
            with_controller = any(m in SAMPLED_MODELS or INTERCHANGEABLE_MODELS.get(m) in SAMPLED_MODELS
                                  for m in self.models.values())
            connections = select_connections(
                default_connections(self.n_stories, with_controller=with_controller,
                                    damper_stories=self.damper_stories), self.models)
        self.connections = tuple(connections)
        for c in self.connections:
            if not isinstance(c, Connection):
                raise ValueError(f"connections: {c!r} is not a Connection")
            for inst, what in ((c.source_instance, "source"), (c.target_instance, "target")):
                if inst not in self.models and not (inst == GROUND and what == "source"):
                    raise ValueError(f"connection {c}: {what} instance {inst!r} is not in models {list(self.models)}")
            if c.source_instance == GROUND and c.source != GROUND_ACCELERATION:
                raise ValueError(f"connection {c}: the ground's only output is {GROUND_ACCELERATION!r}")
        targets = [c.target for c in self.connections]
        dup = sorted({t for t in targets if targets.count(t) > 1})
        if dup:
            raise ValueError(f"inputs driven by more than one connection: {dup}")
        self.parameters = {str(k): dict(v) for k, v in (parameters or {}).items()}
        for inst in self.parameters:
            if inst not in self.models:
                raise ValueError(f"parameters: instance {inst!r} is not in models {list(self.models)}")
        self.fixed_inputs = {str(k): float(v) for k, v in (fixed_inputs or {}).items()}
        for port in self.fixed_inputs:
            inst, _ = split_port(port, "fixed_inputs key")
            if inst not in self.models:
                raise ValueError(f"fixed_inputs: instance {inst!r} of {port!r} is not in models {list(self.models)}")
            if port in targets:
                raise ValueError(f"fixed_inputs: {port!r} is also driven by a connection")
        if sampled is None:
            sampled = [n for n, m in self.models.items() if m in SAMPLED_MODELS]
        for s in sampled:
            if s not in self.models:
                raise ValueError(f"sampled: instance {s!r} is not in models {list(self.models)}")
        self.sampled = tuple(sampled)
        self.input_noise = {}
        for port, spec in (input_noise or {}).items():
            split_port(port, "input_noise key")
            if port not in targets:
                raise ValueError(f"input_noise: {port!r} is not the target of a connection "
                                 "(noise is added to transferred values)")
            self.input_noise[str(port)] = check_noise_spec(port, spec, self.step_size_s)
        self.ground = ground
        self.logging_on = logging_on
        self._backend = self._backend.resolved(self)
        self.backend = self._backend.name
        #: the units of the last run (kept after it for inspection: ``.freed``, ``.messages``)
        self.last_units: list = []

    def _resolve_stories(self, n_stories):
        if n_stories is not None:
            if isinstance(n_stories, bool) or not isinstance(n_stories, int) or n_stories < 1:
                raise ValueError(f"n_stories = {n_stories!r}: must be an integer >= 1")
            return n_stories
        return self._backend.default_stories(self)

    # -- units ---------------------------------------------------------------------------------
    def _make_units(self, clock) -> "OrderedDict[str, object]":
        units = OrderedDict()
        self.last_units = []
        shared_log: list = []
        for name, model in self.models.items():
            unit = self._backend.make_unit(self, name, model, clock, shared_log)
            units[name] = unit
            self.last_units.append(unit)
            if INTERCHANGEABLE_MODELS.get(unit.model, unit.model) != model:
                raise ValueError(f"{name}: {self.fmu_paths.get(model)} holds model {unit.model!r}, not {model!r}")
        return units

    def _check_ports(self, units):
        for c in self.connections:
            if c.source_instance != GROUND:
                var = units[c.source_instance].variables.get(c.source_variable)
                if var is None or var.causality != "output":
                    raise ValueError(f"connection {c}: {c.source!r} is not an output of {units[c.source_instance].model}")
                if var.type != "Real":
                    raise ValueError(f"connection {c}: {c.source!r} is {var.type}; connections carry Real values")
            var = units[c.target_instance].variables.get(c.target_variable)
            if var is None or var.causality != "input":
                raise ValueError(f"connection {c}: {c.target!r} is not an input of {units[c.target_instance].model}")
        for port in self.fixed_inputs:
            inst, var_name = split_port(port, "fixed_inputs key")
            var = units[inst].variables.get(var_name)
            if var is None or var.causality != "input":
                raise ValueError(f"fixed_inputs: {port!r} is not an input of {units[inst].model}")

    def record_names(self, units, record):
        """The recorded columns, checked against the system's variables.

        Parameters
        ----------
        units : mapping
            Instance name -> unit.
        record : sequence of str or None
            ``instance.variable`` names; None: ``ground.acceleration`` and every output.

        Returns
        -------
        list of str
        """
        if record is None:
            names = [GROUND_ACCELERATION]
            for inst, unit in units.items():
                names += [f"{inst}.{v}" for v, var in unit.variables.items()
                          if var.causality == "output" and var.type in ("Real", "Integer")]
            return names
        names = list(record)
        for port in names:
            inst, var_name = split_port(port, "record entry")
            if port == GROUND_ACCELERATION:
                continue
            if inst not in units or var_name not in units[inst].variables:
                raise ValueError(f"record: {port!r} is not a variable of the system")
        if len(set(names)) != len(names):
            raise ValueError("record: a variable is listed twice")
        return names

    def ground_samples(self, n_steps: int) -> list:
        """The ground acceleration on the communication grid.

        Parameters
        ----------
        n_steps : int
            Steps of the run.

        Returns
        -------
        list of float
            ``a_g(t_k)`` [m/s^2], ``k = 0..n_steps``.
        """
        return self.ground_array(n_steps).tolist()

    def ground_array(self, n_steps: int) -> np.ndarray:
        """:meth:`ground_samples` as an array (the compiled backend's, without a list between).

        Parameters
        ----------
        n_steps : int
            Steps of the run.

        Returns
        -------
        ndarray
            ``a_g(t_k)`` [m/s^2], ``k = 0..n_steps``.
        """
        h, g = self.step_size_s, self.ground
        if g is None:
            return np.zeros(n_steps + 1)
        if hasattr(g, "at") and hasattr(g, "dt_s"):  # sampled a chunk of times at a time: the memory of
            values = np.empty(n_steps + 1)            # the result, not of the interpolation's temporaries
            for a in range(0, n_steps + 1, _GROUND_CHUNK):
                b = min(a + _GROUND_CHUNK, n_steps + 1)
                values[a:b] = g.at(np.arange(a, b, dtype=float) * h)  # k h: the same products as in one go
            return values
        times = np.arange(n_steps + 1, dtype=float) * h
        if callable(g):
            values = np.asarray(g(times), dtype=float)
            if values.shape != times.shape:
                raise ValueError(f"ground: the callable returned shape {values.shape} for {times.shape} times")
        else:
            values = np.asarray(g, dtype=float)
            if values.ndim != 1 or values.size < n_steps + 1:
                raise ValueError(f"ground: {values.size} samples given, {n_steps + 1} needed (t = k h, k = 0..{n_steps})")
            values = values[: n_steps + 1]
        return values

    # -- run -------------------------------------------------------------------------------------
    def run(self, duration_s: float, record: Optional[Sequence[str]] = None, decimation: int = 1,
            progress: Optional[Callable[[int, int], None]] = None, sink=None,
            chunk_rows: int = CHUNK_ROWS) -> CoSimResult:
        """Simulate ``[0, duration_s]`` and return the recorded signals.

        Parameters
        ----------
        duration_s : float
            End time [s]; ``n = floor(duration_s / h)`` steps (a ratio within 1e-9 of an integer
            counts as that integer); rows at ``t_k = k h`` for ``k = 0, d, 2d, ... <= n``.
        record : sequence of str, optional
            ``instance.variable`` names to record (outputs, inputs or parameters; and
            ``ground.acceleration``). Default: ``ground.acceleration`` and every output.
        decimation : int
            Record every ``decimation``-th step (>= 1).
        progress : callable, optional
            ``progress(k, n_steps)`` every :data:`PROGRESS_EVERY_STEPS` steps and at the end.
        sink : object, optional
            Receives the rows as the run goes: ``sink.start(names)`` (if it has it) once the
            recorded columns are known, then ``sink.write(time, data)`` with ``data`` in their
            order, in chunks of about ``chunk_rows`` rows (a
            :class:`~cosim.master.results.TimeHistoryWriter`): the run then keeps one chunk in
            memory, not all of it, and the result holds no rows.
        chunk_rows : int
            Rows per chunk handed to ``sink`` (the direct and FMU backends hand them over at
            the next progress report, every :data:`PROGRESS_EVERY_STEPS` steps).

        Returns
        -------
        CoSimResult
            The recorded signals (none with a ``sink``) and the run information.

        Notes
        -----
        A recorded input holds the value set when its row is read: in Gauss-Seidel order the
        value the instance uses over ``[t_k, t_k+1)`` (a sampled controller's inputs: the
        samples of ``t_k``); in Jacobi order the value used over the step just made,
        ``[t_k-1, t_k)`` (rows are read before the inputs are written).
        """
        if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
            raise ValueError(f"decimation = {decimation!r}: must be an integer >= 1")
        return self._backend.run(self, duration_s, record, decimation, progress, sink, chunk_rows)

    def step_units(self, duration_s: float, record: Optional[Sequence[str]], decimation: int,
                   progress: Optional[Callable[[int, int], None]], sink, chunk_rows: int) -> CoSimResult:
        """:meth:`run` on the backend's units, stepped by the coupling algorithm (what the
        backends that make units run; the arguments as :meth:`run`, checked).

        Parameters
        ----------
        duration_s : float
            End time [s].
        record : sequence of str or None
            Columns to record.
        decimation : int
            Record every n-th step.
        progress : callable or None
            ``progress(k, n_steps)``.
        sink : object or None
            Receives the rows in chunks.
        chunk_rows : int
            Rows per chunk handed to ``sink``.

        Returns
        -------
        CoSimResult
        """
        h = self.step_size_s
        n_steps = count_steps(duration_s, h)
        started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        t_total = _time.perf_counter()
        ground = self.ground_samples(n_steps)
        inputs = InputManipulator(self.fixed_inputs, self.input_noise, h)
        inputs.prepare(n_steps)
        algorithm = ALGORITHMS[self.order](self.sampled)
        clock = [0.0]
        units = OrderedDict()
        try:
            units = self._make_units(clock)
            self._check_ports(units)
            names = self.record_names(units, record)
            recorder = TimeSeriesObserver(names, decimation)
            if sink is not None:
                sink = FiniteCheckedSink(sink, units)
                start_sink(sink, names)
                recorder.stream_to(sink, h, chunk_rows)
            progress_observer = ProgressObserver(progress, n_steps, recorder)
            deps = {inst: u.dependencies for inst, u in units.items()}
            deps[GROUND] = {"acceleration": ()}
            depth = propagation_levels(deps, self.connections)
            for inst, unit in units.items():
                unit.enter_initialization(0.0, self.parameters.get(inst))
            inputs.apply_fixed(units)
            try:
                wall = algorithm.run(units, self.connections, depth, h, ground, n_steps, inputs, recorder,
                                     progress_observer, clock)
            except RunError:  # already names its source (a chunk with a non-finite output)
                raise
            except FmuCallError as exc:
                if sink is not None:  # the rows recorded before the run stopped go to the file too
                    try:
                        recorder.flush_complete()
                    except Exception:  # noqa: BLE001 - keeping the record must never hide the run's error
                        pass
                raise run_error(exc, units, self.connections,
                                        self._partial_result(recorder, decimation, started, units)) from exc
        finally:
            for unit in self.last_units:  # every unit created, even if creating the next failed
                try:
                    unit.free()
                except Exception:  # freeing must not hide the original error
                    pass
        if sink is not None:
            wall -= recorder.flush_s  # the loop's own time, as the compiled backend's
            recorder.flush(n_steps, final=True)
        total = _time.perf_counter() - t_total
        data = recorder.table(n_steps) if sink is None else np.zeros((0, len(names)))
        return self.checked(self.make_result(names, data, n_steps, decimation, started, wall, total, units,
                                              streamed=sink is not None), units)

    def checked(self, result: CoSimResult, units) -> CoSimResult:
        """``result``, or :class:`~cosim.master.failure.RunError` if a recorded output is not finite.

        Parameters
        ----------
        result : CoSimResult
            A run's result.
        units : mapping
            Instance name -> unit of the run (empty: every recorded column is an output).

        Returns
        -------
        CoSimResult
            ``result`` itself.

        Raises
        ------
        RunError
            Naming the first non-finite output.
        """
        error = non_finite_error(result, output_columns(result.columns, units))
        if error is not None:
            raise error
        return result

    def _partial_result(self, recorder, decimation, started, units) -> Optional[CoSimResult]:
        """The rows recorded before a run stopped (complete rows only), or None."""
        try:
            width = len(recorder.layout)
            rows = len(recorder.rows) // width if width else 0
            del recorder.rows[rows * width:]
            data = recorder.table(0) if width else np.zeros((0, 0))
            steps = np.arange(0, rows * decimation, decimation, dtype=np.int64)
            return CoSimResult(steps.astype(float) * self.step_size_s, recorder.names, data[:rows], steps,
                               {"backend": self.backend, "order": self.order, "step_size_s": self.step_size_s,
                                "started_utc": started, "stopped": True})
        except Exception:  # noqa: BLE001 - the partial record must never hide the run's error
            return None

    def make_result(self, names, data, n_steps, decimation, started, wall, total, units,
                    streamed: bool = False) -> CoSimResult:
        """The :class:`CoSimResult` of a run of this system (used by every backend).

        Parameters
        ----------
        names : sequence of str
            Recorded columns.
        data : ndarray
            Recorded values, one row per recorded step.
        n_steps, decimation : int
            Steps of the run, recording decimation.
        started : str
            ISO start time (UTC).
        wall, total : float
            Wall time of the stepping loop and of the whole run [s].
        units : mapping
            Instance name -> unit (for the FMUs' GUIDs; empty for the in-process backends).
        streamed : bool
            The rows went to a sink: ``data`` has none, and neither has the result.

        Returns
        -------
        CoSimResult
        """
        h = self.step_size_s
        steps = np.arange(0, n_steps + 1 if not streamed else 0, decimation, dtype=np.int64)
        times = steps.astype(float) * h
        if data.shape[0] != steps.size:  # pragma: no cover - a bug, not a user error
            raise RuntimeError(f"recorded {data.shape[0]} rows for {steps.size} recorded steps")
        info = {
            "backend": self.backend,
            "order": self.order,
            "step_size_s": h,
            "n_steps": n_steps,
            "duration_s": n_steps * h,
            "decimation": decimation,
            "started_utc": started,
            "wall_time_s": wall,
            "wall_time_per_step_us": wall / max(n_steps, 1) * 1e6,
            "wall_time_total_s": total,
            "instances": {n: {"model": m, **self._backend.instance_info(self, n, m, units.get(n))}
                          for n, m in self.models.items()},
            "n_stories": self.n_stories,
            "parameters": self.parameters,
            "fixed_inputs": self.fixed_inputs,
            "input_noise": {p: {"rms": r, "seed": sd, "band_hz": [lo, hi]}
                            for p, (r, sd, lo, hi) in self.input_noise.items()},
            "connections": [[c.source, c.target] for c in self.connections],
            "sampled": list(self.sampled) if self.order == "gauss-seidel" else [],
            "ground": _ground_info(self.ground),
            "platform": platform.platform(),
        }
        info.update(self._backend.run_info(self))
        return CoSimResult(times, names, data, steps, info)


#: Times per call of a ground motion's ``at`` in :meth:`CoSimulation.ground_array`.
_GROUND_CHUNK = 1 << 18


def _ground_info(g):
    if g is None:
        return {"kind": "zero"}
    if hasattr(g, "dt_s") and hasattr(g, "name"):
        return {"kind": "GroundMotion", "name": g.name, "source": getattr(g, "source", ""), "dt_s": g.dt_s,
                "n_samples": getattr(g, "n_samples", None)}
    if callable(g):
        return {"kind": "callable", "name": getattr(g, "__name__", repr(g))}
    return {"kind": "samples", "n": int(np.asarray(g).size)}
