"""The co-simulation master: a connection table, two backends, two orders, one loop.

The system is described once, by its **connection table** (STYLE.md section 4), read top to
bottom: each :class:`Connection` copies one output to one input at every communication point::

    Connection(source="structure.velocity[1]", target="damper.velocity")

``ground.acceleration`` is the master's own excitation source: a ground motion sampled on the
communication grid, the value at ``t_k`` held over ``[t_k, t_k+1)``. :func:`default_connections`
is the benchmark system (structure, damper, controller); a system without some instances is the
same table filtered to the instances present (:func:`select_connections`), the inputs left
unconnected keeping their start value or a value from ``fixed_inputs`` (e.g. the damper voltage
of a constant-voltage run: ``fixed_inputs={"damper.voltage": 1.0}``).

:class:`CoSimulation` runs such a system at a fixed communication step ``h`` (default 1 ms) on an
integer step counter, ``t_k = k h`` (never an accumulated sum), with

* backend ``"fmu"``: one :class:`~cosim.fmi_host.FmuInstance` (fmpy) per instance, parameters set
  in initialisation mode; or backend ``"direct"``: the same physics in-process, without FMI
  (:mod:`cosim.direct`), the baseline of the speed benchmark; or backend ``"compiled"``: the
  benchmark system's whole loop in C (:mod:`cosim.compiled`), bit-identical to ``"direct"``;
* order ``"gauss-seidel"`` (default) or ``"jacobi"``, see :class:`CoSimulation`.

The direct feedthrough of each output (``ModelStructure/Outputs`` of each modelDescription for
the FMU backend) and the connections define a graph on the outputs; a topological sort of it
gives the order in which outputs are read and inputs written within one communication point.
A cycle is an algebraic loop and an error (:class:`AlgebraicLoopError`, naming the variables).

Any failed FMI call stops the run with :class:`~cosim.fmi_host.FmuCallError` naming the instance,
the FMI function and the simulated time; every instance is terminated and freed in all cases.
"""

from __future__ import annotations

import array
import datetime
import json
import math
import operator
import platform
import sys
import time as _time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from .direct import DIRECT_MODELS, Var, make_direct_unit
from .fmi_host import FmuCallError, FmuInstance

__all__ = [
    "GROUND",
    "GROUND_ACCELERATION",
    "ORDERS",
    "BACKENDS",
    "DEFAULT_STEP_S",
    "INPUT_NOISE_BAND_HZ",
    "PROGRESS_EVERY_STEPS",
    "Connection",
    "AlgebraicLoopError",
    "default_connections",
    "select_connections",
    "propagation_levels",
    "CoSimulation",
    "CoSimResult",
    "FmuUnit",
    "package_versions",
]

#: Name of the master's excitation source and its one output.
GROUND = "ground"
GROUND_ACCELERATION = "ground.acceleration"
ORDERS = ("gauss-seidel", "jacobi")
BACKENDS = ("fmu", "direct", "compiled")
#: Default communication step [s] (DESIGN.md section 4).
DEFAULT_STEP_S = 1e-3
#: The progress callback is called every this many steps (and once at the end).
PROGRESS_EVERY_STEPS = 1000
#: Instances of these models are the sampled controllers of the Gauss-Seidel order by default.
SAMPLED_MODELS = ("MRController",)
#: Builds of one model with the same interface: an FMU of the key's model may stand in for the
#: value's (MRControllerNative.fmu is MRController compiled from C, cosim/native.py).
INTERCHANGEABLE_MODELS = {"MRControllerNative": "MRController"}

_SNAP = 1e-9  # steps: a duration within this of a whole number of steps counts as that number


# ---------------------------------------------------------------------------------------------
# The connection table
# ---------------------------------------------------------------------------------------------
def _split_port(port: str, what: str) -> tuple[str, str]:
    if not isinstance(port, str) or "." not in port:
        raise ValueError(f"{what} = {port!r}: must be 'instance.variable'")
    inst, var = port.split(".", 1)  # variable names may contain dots (lugre.sigma_a)
    if not inst or not var:
        raise ValueError(f"{what} = {port!r}: must be 'instance.variable'")
    return inst, var


@dataclass(frozen=True)
class Connection:
    """One arrow of the system: the value of output ``source`` is copied to input ``target``.

    Both are ``"instance.variable"`` (the variable part may contain dots). ``source`` may be
    ``"ground.acceleration"``, the master's ground motion.
    """

    source: str
    target: str

    def __post_init__(self):
        _split_port(self.source, "source")
        _split_port(self.target, "target")

    @property
    def source_instance(self) -> str:
        return self.source.split(".", 1)[0]

    @property
    def source_variable(self) -> str:
        return self.source.split(".", 1)[1]

    @property
    def target_instance(self) -> str:
        return self.target.split(".", 1)[0]

    @property
    def target_variable(self) -> str:
        return self.target.split(".", 1)[1]

    def __str__(self):
        return f"{self.source} -> {self.target}"


def default_connections(n_stories: int = 3, with_controller: bool = True) -> tuple[Connection, ...]:
    """The benchmark system: ground, structure (ShearFrame), damper (MRDamper), controller.

    Read top to bottom (DESIGN.md sections 2 and 4)::

        ground.acceleration            -> structure.ground_acceleration, controller.ground_acceleration
        structure.displacement[1]      -> damper.displacement      (the damper is under floor 1)
        structure.velocity[1]          -> damper.velocity
        damper.force                   -> structure.damper_force, controller.damper_force
        structure.displacement[1|2]    -> controller.displacement[1|2]
        structure.velocity[1|2]        -> controller.velocity[1|2]
        structure.absolute_acceleration[i] -> controller.absolute_acceleration[i], i = 1..N
        controller.voltage             -> damper.voltage

    ``with_controller=False`` leaves out every connection of the controller (then
    ``damper.voltage`` is a fixed input of the run).
    """
    if isinstance(n_stories, bool) or not isinstance(n_stories, int) or n_stories < 2:
        raise ValueError(f"n_stories = {n_stories!r}: must be an integer >= 2 (the controller measures floors 1 and 2)")
    C = Connection
    table = [
        C("ground.acceleration", "structure.ground_acceleration"),
        C("ground.acceleration", "controller.ground_acceleration"),
        C("structure.displacement[1]", "damper.displacement"),
        C("structure.velocity[1]", "damper.velocity"),
        C("damper.force", "structure.damper_force"),
        C("damper.force", "controller.damper_force"),
        C("structure.displacement[1]", "controller.displacement[1]"),
        C("structure.displacement[2]", "controller.displacement[2]"),
        C("structure.velocity[1]", "controller.velocity[1]"),
        C("structure.velocity[2]", "controller.velocity[2]"),
    ]
    table += [C(f"structure.absolute_acceleration[{i}]", f"controller.absolute_acceleration[{i}]")
              for i in range(1, n_stories + 1)]
    table += [C("controller.voltage", "damper.voltage")]
    if not with_controller:
        table = [c for c in table if "controller" not in (c.source_instance, c.target_instance)]
    return tuple(table)


def select_connections(connections: Iterable[Connection], instances: Iterable[str]) -> tuple[Connection, ...]:
    """The connections whose two ends are among ``instances`` (``ground`` always counts)."""
    present = set(instances) | {GROUND}
    return tuple(c for c in connections if c.source_instance in present and c.target_instance in present)


# ---------------------------------------------------------------------------------------------
# Propagation order: topological sort of the outputs over feedthrough + connections
# ---------------------------------------------------------------------------------------------
class AlgebraicLoopError(ValueError):
    """The connections close a loop through direct feedthrough: no explicit order exists."""


def _feedthrough_graph(dependencies, connections):
    """Edges between connected output ports: src -> inst.out when src feeds an input of
    ``inst`` that ``out`` depends on. Returns (nodes, succ, via) with ``via[(a, b)]`` the input
    port carrying the edge."""
    nodes = []
    seen = set()
    for c in connections:
        if c.source not in seen:
            seen.add(c.source)
            nodes.append(c.source)
    succ = {n: [] for n in nodes}
    via = {}
    for c in connections:
        inst, inp = c.target_instance, c.target_variable
        for out, deps in dependencies.get(inst, {}).items():
            port = f"{inst}.{out}"
            if inp in deps and port in succ:
                if port not in succ[c.source]:
                    succ[c.source].append(port)
                    via[(c.source, port)] = c.target
    return nodes, succ, via


def propagation_levels(dependencies: Mapping[str, Mapping[str, Sequence[str]]],
                       connections: Sequence[Connection]) -> dict[str, int]:
    """Depth of every connected output in the feedthrough graph (topological order).

    ``dependencies[instance][output]`` lists the inputs of ``instance`` with direct feedthrough
    to ``output``. An output whose value depends on no connected input has depth 0 (a function
    of its instance's state, or of fixed inputs); otherwise its depth is one more than the
    deepest output feeding one of those inputs. Reading the outputs of depth 0, writing what
    they feed, reading depth 1, and so on, makes every input consistent at one time point.

    Raises
    ------
    AlgebraicLoopError
        If the graph has a cycle; the message lists the loop, e.g. ``damper.force ->
        structure.damper_force => structure.absolute_acceleration[1] -> ...`` (``->`` a
        connection, ``=>`` a direct feedthrough inside an instance).
    """
    nodes, succ, via = _feedthrough_graph(dependencies, connections)
    indeg = {n: 0 for n in nodes}
    for n in nodes:
        for m in succ[n]:
            indeg[m] += 1
    depth = {n: 0 for n in nodes}
    ready = [n for n in nodes if indeg[n] == 0]
    done = []
    while ready:
        n = ready.pop(0)
        done.append(n)
        for m in succ[n]:
            depth[m] = max(depth[m], depth[n] + 1)
            indeg[m] -= 1
            if indeg[m] == 0:
                ready.append(m)
    if len(done) < len(nodes):
        left = [n for n in nodes if n not in set(done)]
        raise AlgebraicLoopError("algebraic loop (direct feedthrough around a cycle of connections): "
                                 + _describe_cycle(left, succ, via)
                                 + "; break it with a sampled instance (no feedthrough) in the loop")
    return depth


def _describe_cycle(left, succ, via) -> str:
    left_set = set(left)
    # walk inside the unsorted remainder until a node repeats: that closes a cycle
    path, pos = [left[0]], {left[0]: 0}
    while True:
        nxt = next(m for m in succ[path[-1]] if m in left_set)
        if nxt in pos:
            cycle = path[pos[nxt]:] + [nxt]
            break
        pos[nxt] = len(path)
        path.append(nxt)
    parts = [cycle[0]]
    for a, b in zip(cycle, cycle[1:]):
        parts.append(f" -> {via[(a, b)]} => {b}")
    return "".join(parts)


# ---------------------------------------------------------------------------------------------
# FMU backend: one FmuInstance per instance, fast fmpy calls on preallocated ctypes arrays
# ---------------------------------------------------------------------------------------------
def _start_value(v):
    if v.start is None:
        return None
    try:
        return int(v.start) if v.type == "Integer" else float(v.start)
    except (TypeError, ValueError):
        return None


_FMI2_WARNING = 1


def _raw_function(fmu, name: str):
    """The ctypes function behind fmpy's wrapper (argument types set by fmpy): the hot loop
    calls it directly and checks the status itself, saving fmpy's per-call bookkeeping."""
    functions = getattr(fmu, "_functions", {})
    return functions[name] if name in functions else getattr(fmu, name)


def _status_error(function: str, status: int) -> Exception:
    from fmpy.fmi1 import FMICallException

    return FMICallException(function=function, status=status)


class FmuUnit:
    """An FMU instance behind the master's unit interface (see :mod:`cosim.direct`).

    Readers, writers and the stepper call fmpy's ``fmi2GetReal`` / ``fmi2SetReal`` /
    ``fmi2DoStep`` directly on value-reference and value arrays allocated once. A failed call
    raises :class:`FmuCallError` naming the instance, the FMI function, the time (the master's
    current communication point, ``clock[0]``) and the FMU's last log messages.
    """

    def __init__(self, path, name: str, clock: Optional[list] = None, logging_on: bool = True,
                 shared_log: Optional[list] = None):
        from fmpy.fmi2 import fmi2True

        self._true = fmi2True
        self.clock = clock if clock is not None else [0.0]
        self.path = Path(path)
        self.name = name
        self.inst = FmuInstance(path, name, logging_on=logging_on)
        # Each message is also appended, in arrival order, to a log shared by the units of a
        # run; errors quote its latest lines (what led up to a failure may have been logged by
        # another unit).
        self.shared_log = shared_log if shared_log is not None else []
        self.inst.messages = _TeeList(self.shared_log)
        md = self.inst.model_description
        self.model = md.modelName
        self.guid = md.guid
        self.variables = {v.name: Var(v.name, v.causality, v.type, _start_value(v)) for v in md.modelVariables}
        inputs = tuple(v.name for v in md.modelVariables if v.causality == "input")
        listed = {}
        for u in md.outputs:
            if u.dependencies is None:  # FMI 2.0: no attribute = depends on every known
                listed[u.variable.name] = inputs
            else:
                listed[u.variable.name] = tuple(d.name for d in u.dependencies if d.causality == "input")
        self.dependencies = {v.name: listed.get(v.name, inputs)
                             for v in md.modelVariables if v.causality == "output"}

    @property
    def freed(self) -> bool:
        return bool(getattr(self.inst, "_freed", False))

    @property
    def messages(self) -> list[str]:
        """Messages that arrived at this instance's logger (see the note in ``__init__``)."""
        return self.inst.messages_text()

    def _error(self, function: str, exc: Exception, time: Optional[float] = None) -> FmuCallError:
        status = getattr(exc, "status", None)
        return FmuCallError(self.name, function, self.clock[0] if time is None else time, status,
                            [str(m) for m in self.shared_log[-3:]], "" if status is not None else str(exc))

    # -- life cycle --------------------------------------------------------------------------
    def _init_call(self, function: str, fn) -> None:
        try:
            fn()
        except Exception as exc:
            raise self._error(function, exc, self.inst.time) from exc

    def enter_initialization(self, start_time: float = 0.0, parameters: Optional[Mapping] = None) -> None:
        """fmi2SetupExperiment (no stop time), fmi2EnterInitializationMode, parameters."""
        inst = self.inst
        inst.time = start_time
        self._init_call("fmi2SetupExperiment", lambda: inst.fmu.setupExperiment(startTime=start_time))
        self._init_call("fmi2EnterInitializationMode", inst.fmu.enterInitializationMode)
        if parameters:
            self._check(list(parameters), ("parameter",), "set as a parameter")
            self._init_call("fmi2SetReal/fmi2SetInteger (parameters)", lambda: inst.set(dict(parameters)))

    def exit_initialization(self) -> None:
        self._init_call("fmi2ExitInitializationMode", self.inst.fmu.exitInitializationMode)

    def free(self) -> None:
        self.inst.free()

    # -- access --------------------------------------------------------------------------------
    def _check(self, names, causalities, what):
        for n in names:
            var = self.variables.get(n)
            if var is None:
                raise KeyError(f"{self.name}: no variable {n!r} in {self.path.name}")
            if var.causality not in causalities:
                raise ValueError(f"{self.name}.{n}: is a {var.causality}, cannot be {what}")

    def _typed_reader(self, names, typ):
        from fmpy.fmi2 import fmi2Integer, fmi2Real, fmi2ValueReference

        n = len(names)
        vr = (fmi2ValueReference * n)(*[self.inst.variables[x].valueReference for x in names])
        fmu = self.inst.fmu
        if typ == "Real":
            out, fname = (fmi2Real * n)(), "fmi2GetReal"
        else:
            out, fname = (fmi2Integer * n)(), "fmi2GetInteger"
        get, comp = _raw_function(fmu, fname), fmu.component

        def read():
            status = get(comp, vr, n, out)
            if status > _FMI2_WARNING:
                raise self._error(fname, _status_error(fname, status))
            return out[:]

        return read

    def reader(self, names: Sequence[str]) -> Callable[[], list]:
        names = list(names)
        self._check(names, ("input", "output", "parameter", "calculatedParameter", "local"), "read")
        types = [self.variables[n].type for n in names]
        bad = [n for n, t in zip(names, types) if t not in ("Real", "Integer")]
        if bad:
            raise ValueError(f"{self.name}: only Real and Integer variables can be read, not {bad}")
        if all(t == "Real" for t in types):
            return self._typed_reader(names, "Real")
        if all(t == "Integer" for t in types):
            return self._typed_reader(names, "Integer")
        reals = [n for n, t in zip(names, types) if t == "Real"]
        ints = [n for n, t in zip(names, types) if t == "Integer"]
        rr, ri = self._typed_reader(reals, "Real"), self._typed_reader(ints, "Integer")
        pos = {n: i for i, n in enumerate(reals)}
        pos.update({n: len(reals) + i for i, n in enumerate(ints)})
        order = [pos[n] for n in names]
        return lambda: _merge(rr(), ri(), order)

    def writer(self, names: Sequence[str]) -> Callable[[Sequence[float]], None]:
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference

        names = list(names)
        self._check(names, ("input",), "set")
        bad = [n for n in names if self.variables[n].type != "Real"]
        if bad:
            raise ValueError(f"{self.name}: connections carry Real values; {bad} are not Real")
        n = len(names)
        vr = (fmi2ValueReference * n)(*[self.inst.variables[x].valueReference for x in names])
        buf = (fmi2Real * n)()
        fmu = self.inst.fmu
        set_, comp = _raw_function(fmu, "fmi2SetReal"), fmu.component

        def write(values):
            buf[:] = values
            status = set_(comp, vr, n, buf)
            if status > _FMI2_WARNING:
                raise self._error("fmi2SetReal", _status_error("fmi2SetReal", status))

        return write

    def stepper(self) -> Callable[[float, float], None]:
        fmu = self.inst.fmu
        do, comp, true = _raw_function(fmu, "fmi2DoStep"), fmu.component, self._true
        inst = self.inst

        def step(t, h):
            status = do(comp, t, h, true)
            if status > _FMI2_WARNING:
                inst.time = t
                raise self._error("fmi2DoStep", _status_error("fmi2DoStep", status), t)

        return step


class _TeeList(list):
    """A list that also appends every item to a shared list (arrival order across units)."""

    def __init__(self, shared: list):
        super().__init__()
        self.shared = shared

    def append(self, item):
        super().append(item)
        self.shared.append(item)


def _merge(reals, ints, order):
    both = reals + ints
    return [both[i] for i in order]


# ---------------------------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------------------------
def package_versions() -> dict[str, str]:
    """Versions of the packages a result depends on (for the JSON record)."""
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
        """``{"time": ..., "instance.variable": ...}`` (views of :attr:`data`)."""
        out = OrderedDict(time=self.time)
        for c in self.columns:
            out[c] = self[c]
        return out

    def to_structured(self) -> np.ndarray:
        """A numpy structured array with fields ``time`` then the columns (float64)."""
        arr = np.empty(len(self), dtype=[(n, "f8") for n in self.names])
        arr["time"] = self.time
        for c in self.columns:
            arr[c] = self[c]
        return arr

    def write_csv(self, path) -> Path:
        """CSV in the FMI cross-check layout: header ``time,instance.variable,...``, then one
        row per recorded time, values with 17 significant digits (round-trip exact)."""
        path = Path(path)
        table = np.column_stack([self.time, self.data]) if self.columns else self.time[:, None]
        np.savetxt(path, table, delimiter=",", header=",".join(self.names), comments="", fmt="%.17g")
        return path

    def write_json(self, path, scenario=None, metrics=None) -> Path:
        """JSON record of the run: scenario, metrics, run info, package versions and columns.

        The signals themselves go to :meth:`write_csv`; this file says how they were made.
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


# ---------------------------------------------------------------------------------------------
# The master
# ---------------------------------------------------------------------------------------------
def _count_steps(duration_s: float, h: float) -> int:
    """Number of steps n = floor(duration / h), a ratio within 1e-9 of an integer counting as it."""
    try:
        d = float(duration_s)
    except (TypeError, ValueError):
        d = math.nan
    if isinstance(duration_s, bool) or not (math.isfinite(d) and d >= 0.0):
        raise ValueError(f"duration_s = {duration_s!r} s: must be finite and >= 0")
    ratio = d / h
    return int(math.floor(ratio + _SNAP + 8.0 * sys.float_info.epsilon * ratio))


def _gather(slots: Sequence[int]) -> Callable[[list], Sequence[float]]:
    if len(slots) == 1:
        s = slots[0]
        return lambda val: (val[s],)
    return operator.itemgetter(*slots)


def _get_op(reader, slots, val):
    a, b = slots[0], slots[-1] + 1
    if list(slots) == list(range(a, b)):
        def op():
            val[a:b] = reader()
    else:
        def op():
            for s, x in zip(slots, reader()):
                val[s] = x
    return op


def _set_op(writer, slots, val):
    g = _gather(slots)

    def op():
        writer(g(val))

    return op


def _noisy_set_op(writer, slots, val, noise, clock, h):
    """Like :func:`_set_op`, plus measurement noise: ``noise[i]`` (samples on the grid, or
    None) is added to the i-th value; the sample index is the current step ``k = t_k / h``
    (``clock[0] = k h`` exactly, so rounding recovers k)."""
    g = _gather(slots)
    noisy = [(i, n) for i, n in enumerate(noise) if n is not None]

    def op():
        values = list(g(val))
        k = round(clock[0] / h)
        for i, n in noisy:
            values[i] += n[k]
        writer(values)

    return op


#: Default band [Hz] of :class:`CoSimulation`'s ``input_noise`` (2-tuple specs).
INPUT_NOISE_BAND_HZ = (0.0, 100.0)


def _check_noise_spec(port: str, spec, h: float) -> tuple:
    what = f"input_noise[{port!r}]"
    if not isinstance(spec, (tuple, list)) or len(spec) not in (2, 4):
        raise ValueError(f"{what} = {spec!r}: must be (rms, seed) or (rms, seed, f_low_hz, f_high_hz)")
    rms, seed = spec[0], spec[1]
    f_low, f_high = (spec[2], spec[3]) if len(spec) == 4 else INPUT_NOISE_BAND_HZ
    for name, v in (("rms", rms), ("f_low_hz", f_low), ("f_high_hz", f_high)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f"{what}: {name} = {v!r}: must be finite and >= 0")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"{what}: seed = {seed!r}: must be an integer >= 0")
    f_high = min(float(f_high), 0.5 / h)  # never above the grid's Nyquist frequency
    if not f_low < f_high:
        raise ValueError(f"{what}: band [{f_low!r}, {f_high!r}] Hz: must have f_low_hz < f_high_hz <= 1/(2 h)")
    return float(rms), int(seed), float(f_low), f_high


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
        Ground acceleration [m/s^2]: a :class:`~cosim.ground_motions.GroundMotion` (sampled with
        ``at(k h)``), a vectorised callable ``a(t_array)``, or the samples on the grid
        (``len >= n_steps + 1``); None: zero.
    parameters : mapping, optional
        ``{instance: {parameter name: value}}``, set in initialisation mode (FMU names).
    fixed_inputs : mapping, optional
        ``{"instance.input": value}`` for inputs that no connection drives; set once, in
        initialisation mode. Other unconnected inputs keep their start values.
    backend : "fmu", "direct" or "compiled"
        ``"compiled"`` runs only the benchmark system (:func:`cosim.compiled.check_system` says
        why not otherwise); without a C compiler it warns once and runs ``"direct"``.
    fmu_paths : mapping, optional
        Model name -> ``.fmu`` path (FMU backend), e.g. ``{"ShearFrame": ".../ShearFrame.fmu"}``.
    n_stories : int, optional
        Stories of the direct backend's models and of the default connections; default: read
        from the ShearFrame FMU (FMU backend) or 3.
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
        :func:`~cosim.ground_motions.band_limited_white_noise` (Gaussian, ideal band-pass,
        sample RMS exactly ``rms``, in the input's unit; band default
        :data:`INPUT_NOISE_BAND_HZ`, the upper edge capped at ``1/(2h)``). Deterministic: the
        same spec, step and number of steps give the same bits; the sequence depends on the
        run's number of steps (the filter is circular over the run), so a longer run does not
        extend a shorter one's noise. The source's own value (and every other input it feeds)
        is unchanged; a recorded noisy input shows the noisy value. Use distinct seeds for
        independent noises.

    Orders
    ------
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
    hardly affected (tests/test_master.py).
    """

    def __init__(self, models: Mapping[str, str], connections: Optional[Sequence[Connection]] = None, *,
                 ground=None, parameters: Optional[Mapping[str, Mapping[str, float]]] = None,
                 fixed_inputs: Optional[Mapping[str, float]] = None, backend: str = "fmu",
                 fmu_paths: Optional[Mapping[str, Union[str, Path]]] = None, n_stories: Optional[int] = None,
                 step_size_s: float = DEFAULT_STEP_S, order: str = "gauss-seidel",
                 sampled: Optional[Sequence[str]] = None, logging_on: bool = True,
                 input_noise: Optional[Mapping[str, Sequence]] = None):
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
        if backend == "fmu":
            missing = sorted({m for m in self.models.values() if m not in self.fmu_paths})
            if missing:
                raise ValueError(f"fmu_paths: no .fmu given for model(s) {missing} (backend 'fmu')")
        else:
            unknown = sorted({m for m in self.models.values() if m not in DIRECT_MODELS})
            if unknown:
                raise ValueError(f"models {unknown}: the {backend} backend knows {sorted(DIRECT_MODELS)}")
        self.n_stories = self._resolve_stories(n_stories)
        if connections is None:
            connections = select_connections(
                default_connections(self.n_stories, with_controller="controller" in self.models), self.models)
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
            inst, _ = _split_port(port, "fixed_inputs key")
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
            _split_port(port, "input_noise key")
            if port not in targets:
                raise ValueError(f"input_noise: {port!r} is not the target of a connection "
                                 "(noise is added to transferred values)")
            self.input_noise[str(port)] = _check_noise_spec(port, spec, self.step_size_s)
        self._noise = {}
        self.ground = ground
        self.logging_on = logging_on
        if backend == "compiled":
            from . import compiled

            compiled.check_system(self)
            if not compiled.available(self.n_stories):
                import warnings

                warnings.warn(compiled.fallback_warning(), RuntimeWarning, stacklevel=2)
                self.backend = "direct"
        #: the units of the last run (kept after it for inspection: ``.freed``, ``.messages``)
        self.last_units: list = []

    def _resolve_stories(self, n_stories):
        if n_stories is not None:
            if isinstance(n_stories, bool) or not isinstance(n_stories, int) or n_stories < 1:
                raise ValueError(f"n_stories = {n_stories!r}: must be an integer >= 1")
            return n_stories
        if self.backend == "fmu" and "ShearFrame" in self.fmu_paths:
            from fmpy import read_model_description

            md = read_model_description(str(self.fmu_paths["ShearFrame"]))
            return sum(1 for v in md.modelVariables
                       if v.causality == "output" and v.name.startswith("displacement["))
        return 3

    # -- units ---------------------------------------------------------------------------------
    def _make_units(self, clock) -> "OrderedDict[str, object]":
        units = OrderedDict()
        self.last_units = []
        shared_log: list = []
        for name, model in self.models.items():
            if self.backend == "fmu":
                unit = FmuUnit(self.fmu_paths[model], name, clock, logging_on=self.logging_on,
                               shared_log=shared_log)
            else:
                unit = make_direct_unit(model, name, self.n_stories, clock)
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
            inst, var_name = _split_port(port, "fixed_inputs key")
            var = units[inst].variables.get(var_name)
            if var is None or var.causality != "input":
                raise ValueError(f"fixed_inputs: {port!r} is not an input of {units[inst].model}")

    def _record_names(self, units, record):
        if record is None:
            names = [GROUND_ACCELERATION]
            for inst, unit in units.items():
                names += [f"{inst}.{v}" for v, var in unit.variables.items()
                          if var.causality == "output" and var.type in ("Real", "Integer")]
            return names
        names = list(record)
        for port in names:
            inst, var_name = _split_port(port, "record entry")
            if port == GROUND_ACCELERATION:
                continue
            if inst not in units or var_name not in units[inst].variables:
                raise ValueError(f"record: {port!r} is not a variable of the system")
        if len(set(names)) != len(names):
            raise ValueError("record: a variable is listed twice")
        return names

    def _ground_samples(self, n_steps: int) -> list:
        h, g = self.step_size_s, self.ground
        times = np.arange(n_steps + 1, dtype=float) * h
        if g is None:
            return [0.0] * (n_steps + 1)
        if hasattr(g, "at") and hasattr(g, "dt_s"):
            values = np.asarray(g.at(times), dtype=float)
        elif callable(g):
            values = np.asarray(g(times), dtype=float)
            if values.shape != times.shape:
                raise ValueError(f"ground: the callable returned shape {values.shape} for {times.shape} times")
        else:
            values = np.asarray(g, dtype=float)
            if values.ndim != 1 or values.size < n_steps + 1:
                raise ValueError(f"ground: {values.size} samples given, {n_steps + 1} needed (t = k h, k = 0..{n_steps})")
            values = values[: n_steps + 1]
        return values.tolist()

    def _noise_samples(self, n_steps: int) -> dict:
        """``{target port: list of n_steps + 1 noise samples}`` for :attr:`input_noise`."""
        from .ground_motions import band_limited_white_noise

        out = {}
        h = self.step_size_s
        times = np.arange(n_steps + 1, dtype=float) * h
        for port, (rms, seed, f_low, f_high) in self.input_noise.items():
            if n_steps < 1:
                out[port] = [0.0] * (n_steps + 1)
                continue
            noise = band_limited_white_noise(n_steps * h, h, f_low, f_high, rms, seed)
            out[port] = np.asarray(noise.at(times), dtype=float).tolist()
        return out

    def _set_op(self, unit, cs, slot, val, clock):
        """The write of the connections ``cs`` (all into ``unit``): plain, or with noise."""
        writer = unit.writer([c.target_variable for c in cs])
        slots = [slot[c.source] for c in cs]
        noise = [self._noise.get(c.target) for c in cs]
        if all(n is None for n in noise):
            return _set_op(writer, slots, val)
        return _noisy_set_op(writer, slots, val, noise, clock, self.step_size_s)

    # -- run -------------------------------------------------------------------------------------
    def run(self, duration_s: float, record: Optional[Sequence[str]] = None, decimation: int = 1,
            progress: Optional[Callable[[int, int], None]] = None) -> CoSimResult:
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

        Notes
        -----
        A recorded input holds the value set when its row is read: in Gauss-Seidel order the
        value the instance uses over ``[t_k, t_k+1)`` (a sampled controller's inputs: the
        samples of ``t_k``); in Jacobi order the value used over the step just made,
        ``[t_k-1, t_k)`` (rows are read before the inputs are written).
        """
        if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
            raise ValueError(f"decimation = {decimation!r}: must be an integer >= 1")
        h = self.step_size_s
        n_steps = _count_steps(duration_s, h)
        started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        t_total = _time.perf_counter()
        if self.backend == "compiled":  # samples its ground motion itself (compiled.prepare)
            from . import compiled

            names, data, wall = compiled.run_system(self, duration_s, record, decimation, progress)
            return self._result(names, data, n_steps, decimation, started, wall, _time.perf_counter() - t_total, {})
        ground = self._ground_samples(n_steps)
        self._noise = self._noise_samples(n_steps)
        clock = [0.0]
        units = OrderedDict()
        try:
            units = self._make_units(clock)
            self._check_ports(units)
            names = self._record_names(units, record)
            deps = {inst: u.dependencies for inst, u in units.items()}
            deps[GROUND] = {"acceleration": ()}
            depth = propagation_levels(deps, self.connections)
            for inst, unit in units.items():
                unit.enter_initialization(0.0, self.parameters.get(inst))
            for inst, unit in units.items():
                fixed = {p.split(".", 1)[1]: v for p, v in self.fixed_inputs.items() if p.split(".", 1)[0] == inst}
                if fixed:
                    unit.writer(list(fixed))(list(fixed.values()))
            if self.order == "gauss-seidel":
                for unit in units.values():
                    unit.exit_initialization()
                layout, rows, wall = self._run_gauss_seidel(units, depth, names, ground, n_steps, decimation,
                                                            progress, clock)
            else:
                layout, rows, wall = self._run_jacobi(units, names, ground, n_steps, decimation, progress, clock)
        finally:
            for unit in self.last_units:  # every unit created, even if creating the next failed
                try:
                    unit.free()
                except Exception:  # freeing must not hide the original error
                    pass
        total = _time.perf_counter() - t_total
        width = len(layout)
        n_rows = len(range(0, n_steps + 1, decimation))
        data = np.frombuffer(rows, dtype=float).reshape(-1, width) if width else np.zeros((n_rows, 0))
        perm = [layout.index(n) for n in names]
        data = np.ascontiguousarray(data[:, perm])
        return self._result(names, data, n_steps, decimation, started, wall, total, units)

    def _result(self, names, data, n_steps, decimation, started, wall, total, units) -> CoSimResult:
        h = self.step_size_s
        steps = np.arange(0, n_steps + 1, decimation, dtype=np.int64)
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
            "instances": {n: {"model": m, **({"fmu": str(self.fmu_paths[m]), "guid": getattr(units.get(n), "guid", None)}
                                             if self.backend == "fmu" else {})}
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
        if self.backend == "compiled":
            from . import compiled

            info["compiled_products"] = compiled.blas_source(self.n_stories)
        return CoSimResult(times, names, data, steps, info)

    # -- Gauss-Seidel ------------------------------------------------------------------------------
    def _run_gauss_seidel(self, units, depth, names, ground, n_steps, dec, progress, clock):
        h = self.step_size_s
        sampled = set(self.sampled)
        conns = self.connections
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
        _, succ, _ = _feedthrough_graph({i: u.dependencies for i, u in units.items()}, conns)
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
                        ops.append(_get_op(unit.reader([p.split(".", 1)[1] for p in outs]), [slot[p] for p in outs], val))
                for inst, unit in units.items():
                    cs = [c for c in kept if c.target_instance == inst and point[c] == d]
                    if cs:
                        ops.append(self._set_op(unit, cs, slot, val, clock))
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
        rec_ground = GROUND_ACCELERATION in names
        layout = [GROUND_ACCELERATION] if rec_ground else []
        rec_readers = []
        for inst, unit in units.items():
            vs = [n.split(".", 1)[1] for n in names if n.split(".", 1)[0] == inst]
            if vs:
                rec_readers.append(unit.reader(vs))
                layout += [f"{inst}.{v}" for v in vs]
        rows = array.array("d")
        ext = rows.extend
        app = rows.append
        next_rec = 0
        next_prog = PROGRESS_EVERY_STEPS
        t_start = _time.perf_counter()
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
                if progress is not None:
                    progress(k, n_steps)
                next_prog += PROGRESS_EVERY_STEPS
        wall = _time.perf_counter() - t_start
        if progress is not None:
            progress(n_steps, n_steps)
        return layout, rows, wall

    # -- Jacobi --------------------------------------------------------------------------------------
    def _run_jacobi(self, units, names, ground, n_steps, dec, progress, clock):
        h = self.step_size_s
        conns = self.connections
        val = [0.0]
        slot = {GROUND_ACCELERATION: 0}
        rows = array.array("d")
        rec_ground = GROUND_ACCELERATION in names
        layout = [GROUND_ACCELERATION] if rec_ground else []
        reads, reads_rec = [], []
        for inst, unit in units.items():
            outs = list(dict.fromkeys(c.source_variable for c in conns if c.source_instance == inst))
            rec_vs = [n.split(".", 1)[1] for n in names if n.split(".", 1)[0] == inst]
            slots = []
            for o in outs:
                slot[f"{inst}.{o}"] = len(val)
                slots.append(len(val))
                val.append(0.0)
            if outs:
                reads.append(_get_op(unit.reader(outs), slots, val))
            union = outs + [v for v in rec_vs if v not in outs]
            if union:
                rec_idx = [union.index(v) for v in rec_vs]
                reads_rec.append(_read_and_record_op(unit.reader(union), slots, rec_idx, val, rows.extend))
                layout += [f"{inst}.{union[i]}" for i in rec_idx]
        sets = []
        for inst, unit in units.items():
            cs = [c for c in conns if c.target_instance == inst]
            if cs:
                sets.append(self._set_op(unit, cs, slot, val, clock))
        app = rows.append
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
        next_rec = dec
        next_prog = PROGRESS_EVERY_STEPS
        t_start = _time.perf_counter()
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
                if progress is not None:
                    progress(k1, n_steps)
                next_prog += PROGRESS_EVERY_STEPS
        wall = _time.perf_counter() - t_start
        if progress is not None:
            progress(n_steps, n_steps)
        return layout, rows, wall


def _read_and_record_op(reader, slots, rec_idx, val, extend):
    """Jacobi, recorded steps: read the connected + recorded outputs of one instance in one
    call, put the connected ones (the first ``len(slots)``, contiguous slots) in the cache and
    append the recorded ones to the row."""
    a = slots[0] if slots else 0
    b = a + len(slots)
    pick = _gather(rec_idx) if rec_idx else (lambda v: ())

    def op():
        vals = reader()
        val[a:b] = vals[:b - a]
        extend(pick(vals))

    return op


def _ground_info(g):
    if g is None:
        return {"kind": "zero"}
    if hasattr(g, "dt_s") and hasattr(g, "name"):
        return {"kind": "GroundMotion", "name": g.name, "source": getattr(g, "source", ""), "dt_s": g.dt_s,
                "n_samples": getattr(g, "n_samples", None)}
    if callable(g):
        return {"kind": "callable", "name": getattr(g, "__name__", repr(g))}
    return {"kind": "samples", "n": int(np.asarray(g).size)}
