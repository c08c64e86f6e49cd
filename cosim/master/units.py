"""Units: one protocol that every backend's instance implements, and the FMU backend's unit.

:class:`Unit` is what the master asks of an instance, whatever runs it: the FMU backend's
:class:`FmuUnit` (an FMU through fmpy) and the direct backend's adapters
(:mod:`cosim.master.backends.direct`) both implement it. The master builds its per-step operation lists from
the closures a unit hands out (``reader``, ``writer``, ``stepper``) once per run, so that the
loop calls them without any per-step lookup.

This module is the one place that touches fmpy's internals: :func:`raw_function` takes the
ctypes function behind fmpy's wrapper (``FMU2Slave._functions``, tested with the fmpy range
pinned in ``pyproject.toml``), and falls back to the public wrapper where it is absent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Mapping, NamedTuple, Optional, Protocol, Sequence, runtime_checkable

from ..builds.fmi_host import FmuCallError, FmuInstance

__all__ = ["Var", "Unit", "FmuUnit", "raw_function"]


class Var(NamedTuple):
    """One variable of an instance, as the master sees it (both backends).

    Attributes
    ----------
    name : str
        Variable name.
    causality : str
        ``"input"``, ``"output"``, ``"parameter"``, ``"local"``, ...
    type : str
        ``"Real"`` or ``"Integer"``.
    start : float or None
        Start value, if any.
    """

    name: str
    causality: str  # "input", "output", "parameter", "local", ...
    type: str  # "Real" or "Integer"
    start: Optional[float]


@runtime_checkable
class Unit(Protocol):
    """What the master asks of an instance (both backends).

    Attributes
    ----------
    name : str
        Instance name (in every error message).
    model : str
        Model name (``"ShearFrame"``, ``"MRDamper"``, ``"MRController"``, ...).
    variables : dict of str to Var
        Every variable: name, causality, type, start value.
    dependencies : dict of str to tuple of str
        Output name -> the inputs with direct feedthrough to it.
    freed : bool
        True once :meth:`free` has run.
    """

    name: str
    model: str
    variables: dict
    dependencies: dict
    freed: bool

    def enter_initialization(self, start_time: float = 0.0, parameters: Optional[Mapping] = None) -> None:
        """Set up the experiment at ``start_time``, enter initialisation mode, set ``parameters``.

        Parameters
        ----------
        start_time : float
            Start time [s].
        parameters : mapping, optional
            Parameter name -> value.
        """

    def exit_initialization(self) -> None:
        """Leave initialisation mode (parameters are checked here at the latest)."""

    def reader(self, names: Sequence[str]) -> Callable[[], list]:
        """A function returning the current values of ``names``, in order.

        Parameters
        ----------
        names : sequence of str
            Variable names.

        Returns
        -------
        callable
            ``read() -> list`` of the values.
        """

    def value(self, name: str) -> float:
        """The current value of one variable (off the hot path: a parameter, say).

        Parameters
        ----------
        name : str
            Variable name (Real or Integer).

        Returns
        -------
        float
        """

    def writer(self, names: Sequence[str]) -> Callable[[Sequence[float]], None]:
        """A function setting the inputs ``names`` to the values it is given, in order.

        Parameters
        ----------
        names : sequence of str
            Input names (Real).

        Returns
        -------
        callable
            ``write(values)``.
        """

    def stepper(self) -> Callable[[float, float], None]:
        """A function making one step.

        Returns
        -------
        callable
            ``step(t, h)``: advance from ``t`` by ``h`` [s]; raises FmuCallError on a failed step.
        """

    def free(self) -> None:
        """Terminate and free the instance (idempotent)."""


def _start_value(v):
    if v.start is None:
        return None
    try:
        return int(v.start) if v.type == "Integer" else float(v.start)
    except (TypeError, ValueError):
        return None


_FMI2_WARNING = 1


def raw_function(fmu, name: str):
    """The ctypes function behind fmpy's wrapper (argument types set by fmpy).

    The hot loop calls it directly and checks the status itself, saving fmpy's per-call
    bookkeeping.

    Parameters
    ----------
    fmu : fmpy.fmi2.FMU2Slave
        The instance's fmpy object.
    name : str
        FMI function name, e.g. ``"fmi2DoStep"``.

    Returns
    -------
    callable
        The raw function (status as an int), or fmpy's wrapper if fmpy keeps no raw table.
    """
    functions = getattr(fmu, "_functions", {})
    return functions[name] if name in functions else getattr(fmu, name)


def _status_error(function: str, status: int) -> Exception:
    from fmpy.fmi1 import FMICallException

    return FMICallException(function=function, status=status)


class FmuUnit(Unit):
    """An FMU instance behind the master's unit interface (see :mod:`cosim.master.backends.direct`).

    Readers, writers and the stepper call fmpy's ``fmi2GetReal`` / ``fmi2SetReal`` /
    ``fmi2DoStep`` directly on value-reference and value arrays allocated once. A failed call
    raises :class:`FmuCallError` naming the instance, the FMI function, the time (the master's
    current communication point, ``clock[0]``) and the FMU's last log messages.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file.
    name : str
        Instance name.
    clock : list, optional
        One element: the master's current communication time (quoted in errors).
    logging_on : bool
        FMU logging.
    shared_log : list, optional
        The run's log, shared by its units (arrival order).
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
        """True once the instance has been freed."""
        return self.inst.freed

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
        """fmi2SetupExperiment (no stop time), fmi2EnterInitializationMode, parameters.

        Parameters
        ----------
        start_time, parameters
            As for :meth:`Unit.enter_initialization`.
        """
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
        get, comp = raw_function(fmu, fname), fmu.component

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

    def value(self, name: str) -> float:
        """The current value of one variable, read through :meth:`reader`.

        Parameters
        ----------
        name : str
            Variable name (Real or Integer).

        Returns
        -------
        float
        """
        return self.reader([name])()[0]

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
        set_, comp = raw_function(fmu, "fmi2SetReal"), fmu.component

        def write(values):
            buf[:] = values
            status = set_(comp, vr, n, buf)
            if status > _FMI2_WARNING:
                raise self._error("fmi2SetReal", _status_error("fmi2SetReal", status))

        return write

    def stepper(self) -> Callable[[float, float], None]:
        fmu = self.inst.fmu
        do, comp, true = raw_function(fmu, "fmi2DoStep"), fmu.component, self._true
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
