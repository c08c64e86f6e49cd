"""FMI wiring shared by the project's FMUs: variable tables, units, safe stepping, FMU state.

This module is FMU plumbing, not physics. The builder (``cosim.builds.build``) bundles it, with the
physics modules, inside every FMU under a package name unique to that FMU (FMUs loaded in one
host process share one Python module cache, DESIGN.md section 5).

Facts about pythonfmu 0.7.0 this module is built around (DESIGN.md section 5):

* A Python exception escaping any callback (``do_step``, a getter, a setter,
  ``exit_initialization_mode``) becomes ``fmi2Fatal`` and freeing the instance afterwards can
  crash the host. So nothing here may raise into pythonfmu: errors are logged and latched, and
  ``do_step`` returns ``False`` (``fmi2Discard``).
* ``log()`` passes the message to the host as a printf format: every ``%`` is escaped.
* pythonfmu writes no units and no output dependencies: :func:`finish_model_description`
  post-processes the XML that ``Fmi2Slave.to_xml()`` returns, from the same variable table that
  registers the variables, so each variable is described in exactly one place.
* FMU state get/set covers registered variables only: the slaves override it to include the
  hidden physics states (see :class:`Wiring`).
* Its export library writes freed memory at process exit in a host that is not Python (a C
  tool): :func:`hook_interpreter_shutdown` works around it from inside the FMU.

The FMU classes must be declared literally as ``class Name(Fmi2Slave):`` (pythonfmu's loader
finds the class with a regular expression), so shared behaviour lives in :class:`Wiring`, an
object each slave owns, rather than in a common base class.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from .constants import DEFAULT_STEP_S

#: Model metadata of every FMU (modelDescription.xml); VERSION follows the package's version.
AUTHOR = "mr-cosim developers"
VERSION = "0.1.0"
LICENSE = "MIT"

# SI base-unit exponents of every unit our FMUs use (FMI 2.0 <BaseUnit> attributes).
UNIT_BASE_EXPONENTS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "kg": {"kg": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "N/(m.V)": {"m": -2, "s": 1, "A": 1},
    "N.s/(m.V)": {"m": -2, "s": 2, "A": 1},
    "N/(m.s)": {"kg": 1, "s": -3},
    "N/(m.s.V)": {"m": -2, "A": 1},
    "m.V": {"kg": 1, "m": 3, "s": -3, "A": -1},
    "m.V/s": {"kg": 1, "m": 3, "s": -4, "A": -1},
    "1/m": {"m": -1},
    "1/m2": {"m": -2},
    "1/s": {"s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "1/(N.s)": {"kg": -1, "m": -1, "s": 1},
    "m/(N.s)": {"kg": -1, "s": 1},
    "m2/(N.s2)": {"kg": -1, "m": 1},
    "m2/(N2.s3)": {"kg": -2, "s": 1},
    "N2": {"kg": 2, "m": 2, "s": -4},
    "N/V": {"m": -1, "s": 1, "A": 1},
    "s4/m2": {"s": 4, "m": -2},
    "1/N2": {"kg": -2, "m": -2, "s": 4},
    "m2/s3": {"m": 2, "s": -3},
    "m2.s": {"m": 2, "s": 1},
    "N/m3": {"kg": 1, "m": -2, "s": -2},
    "N.s2/m3": {"kg": 1, "m": -2},
    "kg.s2/m2": {"kg": 1, "m": -2, "s": 2},
}

_CAUSALITY = {
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
    "parameter": Fmi2Causality.parameter,
    "local": Fmi2Causality.local,
}


@dataclass(frozen=True)
class VarSpec:
    """One FMU variable, described once: registration, units and dependencies derive from it.

    Attributes
    ----------
    name
        FMI variable name (structured convention, e.g. ``displacement[1]``).
    causality
        ``"input"``, ``"output"``, ``"parameter"`` or ``"local"``.
    unit
        key of :data:`UNIT_BASE_EXPONENTS` (``"1"`` for dimensionless). FMI 2.0 has no
        unit on Integer variables: for those the unit is stated in the description only.
    description
        what the variable is, for the tool's user.
    start
        start value (parameters: the default; inputs: the value before the host sets one).
    type
        ``"Real"`` or ``"Integer"``.
    depends_on
        outputs only: names of the inputs with direct feedthrough to this output;
        ``()`` means none (the output is a function of the FMU's states).
    min, max
        parameters only: the declared range, written as the FMI 2.0 ``min`` / ``max``
        attributes (inclusive bounds); ``None`` for no bound. A Real parameter must in any
        case be finite.
    min_exclusive, max_exclusive
        the bound itself is excluded (rule ``> min`` / ``< max``,
        which FMI 2.0's inclusive ``min`` / ``max`` cannot say; the attribute still holds
        the bound).
    rule
        what else the value must satisfy that one variable's range cannot say (a rule
        involving other parameters, e.g. ``"<= 1/identification.sigma_1"``); it is part of
        the message (:attr:`rule_text`), checked by the physics, not by :meth:`range_violation`.
    """

    name: str
    causality: str
    unit: str
    description: str
    start: float = 0.0
    type: str = "Real"
    depends_on: tuple[str, ...] = ()
    min: Optional[float] = None
    max: Optional[float] = None
    min_exclusive: bool = False
    max_exclusive: bool = False
    rule: str = ""

    def __post_init__(self):
        if self.causality not in _CAUSALITY:
            raise ValueError(f"{self.name}: causality {self.causality!r} is not one of {sorted(_CAUSALITY)}")
        if self.unit not in UNIT_BASE_EXPONENTS:
            raise ValueError(f"{self.name}: unit {self.unit!r} is not in UNIT_BASE_EXPONENTS")
        if self.type not in ("Real", "Integer"):
            raise ValueError(f"{self.name}: type {self.type!r} must be 'Real' or 'Integer'")
        if self.depends_on and self.causality != "output":
            raise ValueError(f"{self.name}: only outputs have dependencies")
        has_range = self.min is not None or self.max is not None or self.rule
        if has_range and self.causality != "parameter":
            raise ValueError(f"{self.name}: only parameters have a declared range")
        if (self.min_exclusive and self.min is None) or (self.max_exclusive and self.max is None):
            raise ValueError(f"{self.name}: an exclusive bound needs the bound")
        for bound in (self.min, self.max):
            if bound is not None and not (finite(bound) and (self.type == "Real" or bound == int(bound))):
                raise ValueError(f"{self.name}: bound {bound!r} must be finite (an integer for Integer)")
        if self.min is not None and self.max is not None and not self.min < self.max:
            raise ValueError(f"{self.name}: min = {self.min!r} must be < max = {self.max!r}")
        if self.causality == "parameter":
            violation = self.range_violation(int(self.start) if self.type == "Integer" else float(self.start))
            if violation:
                raise ValueError(f"start value out of the declared range: {violation}")

    @property
    def rule_text(self) -> str:
        """The rule a parameter value must satisfy, as it appears in messages ("finite and > 0")."""
        parts = []
        if self.min is not None:
            parts.append(f"{'>' if self.min_exclusive else '>='} {self._bound_text(self.min)}")
        if self.max is not None:
            parts.append(f"{'<' if self.max_exclusive else '<='} {self._bound_text(self.max)}")
        if self.rule:
            parts.append(self.rule)
        if self.type == "Integer":
            return " ".join(["an integer", " and ".join(parts)]).strip()
        return " and ".join(["finite"] + parts)

    def _bound_text(self, bound) -> str:
        return str(int(bound)) if self.type == "Integer" else repr(float(bound)).removesuffix(".0")

    def range_violation(self, value) -> Optional[str]:
        """``"<name> = <value> <unit>: must be <rule>"`` if ``value`` breaks the declared range (or is
        not finite / not an integer), else None. The cross-parameter ``rule`` is not checked here.

        Parameters
        ----------
        value : float or int
            A candidate value.

        Returns
        -------
        str or None
            The message, or None if the value is allowed.
        """
        if self.type == "Integer":
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = finite(value) and not isinstance(value, bool)
        if ok and self.min is not None:
            ok = value > self.min if self.min_exclusive else value >= self.min
        if ok and self.max is not None:
            ok = value < self.max if self.max_exclusive else value <= self.max
        unit = "" if self.unit == "1" else f" {self.unit}"
        return None if ok else f"{self.name} = {value!r}{unit}: must be {self.rule_text}"

    @property
    def variability(self) -> Fmi2Variability:
        """FMI variability: fixed for parameters, discrete for Integers, continuous otherwise.

        Returns
        -------
        Fmi2Variability
        """
        if self.causality == "parameter":
            return Fmi2Variability.fixed
        return Fmi2Variability.discrete if self.type == "Integer" else Fmi2Variability.continuous


def escape_log(msg: str) -> str:
    """Escape a message for pythonfmu's logger, which uses it as a printf format.

    Parameters
    ----------
    msg : str
        The message.

    Returns
    -------
    str
        ``msg`` with every ``%`` doubled.
    """
    return str(msg).replace("%", "%%")


def read_build_options(resources: Optional[str]) -> dict:
    """Options fixed when the FMU was built (e.g. the number of stories), from resources/.

    Parameters
    ----------
    resources : str or None
        The FMU's resources folder (pythonfmu passes it to the slave).

    Returns
    -------
    dict
        ``build_options.json``'s content; empty if there is none.
    """
    if resources:
        path = Path(resources) / "build_options.json"
        if path.is_file():
            return json.loads(path.read_text(encoding="utf-8"))
    return {}


#: the FMU libraries whose interpreter shutdown is already hooked (one exit handler per library)
_SHUTDOWN_HOOKED: set[str] = set()
#: set in the environment to leave the exit path as pythonfmu has it (the regression tests'
#: negative control, tests/fmi/test_host_exit.py)
NO_EXIT_HOOK_ENV = "MR_COSIM_NO_EXIT_HOOK"


def _loaded_fmu_library(slave) -> Optional[str]:
    """Path of this FMU's binary as loaded in the process (Linux), or None."""
    name = f"{type(slave).__name__}.so"  # pythonfmu: the model identifier is the class name
    resources = getattr(slave, "resources", None)
    if resources:
        beside = Path(resources).parent / "binaries" / "linux64" / name
        if beside.is_file():
            return str(beside)
    try:  # a host that loaded the binary from elsewhere: the process's own map of files
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            for line in maps:
                path = line.rstrip("\n").partition("/")[2]
                if path and ("/" + path).endswith("/" + name):
                    return "/" + path
    except OSError:
        pass
    return None


def embedded_interpreter() -> bool:
    """Whether this Python was initialised by a host's C code, not started as a program.

    Returns
    -------
    bool
        True when ``sys.orig_argv`` is empty: pythonfmu's library in a C tool, or a tool
        embedding Python (a ``python ...`` process has its command line there).
    """
    return not getattr(sys, "orig_argv", None)


def hook_interpreter_shutdown(slave) -> None:
    """Run pythonfmu's ``finalizePythonInterpreter()`` at process exit before its own broken exit path.

    pythonfmu 0.7.0's export library keeps its Python bookkeeping in a static
    ``std::shared_ptr``. At process exit an exit handler destroys it (finalising Python when the
    library started it, as in a C host), and then the library's ``__attribute__((destructor))``
    calls ``finalizePythonInterpreter()``, which assigns that destroyed pointer again: it
    decrements a count inside the freed block (valgrind: "Invalid read ... in
    finalizePythonInterpreter ... inside a block of size 128 free'd" by the exit handlers). The
    freed block's malloc links are corrupted and a later ``free`` aborts the host ("free():
    corrupted unsorted chunks"). In our C-host runs that ``free`` is in the ``libgfortran``
    that scipy bundles (its unit table, freed by its own destructor): the FMUs that import scipy
    (ShearFrame, MRController) aborted every time, the others exited 0 by luck, with the same
    invalid access.

    Exit handlers run in the reverse order of their registration: one registered here, while
    an instance is created, runs before the static destructor registered when the library was
    loaded. It calls ``finalizePythonInterpreter()`` itself while everything is alive, so the
    static destructor and the destructor both find an empty pointer. The library is made
    non-unloadable (``RTLD_NODELETE``; glibc keeps it loaded anyway, for its unique symbols), so
    the handler's address stays valid after the host's ``dlclose`` (and no later ``dlclose``
    runs the broken path early). Only in an embedded interpreter (a C host): a Python host keeps
    its ``dlclose`` (a process that loads hundreds of extracted copies, an ensemble, would keep
    each mapped) and calls ``finalizePythonInterpreter()`` itself after ``fmi2FreeInstance``
    (``cosim.builds.fmi_host.release_pythonfmu_state``). Linux only; never raises (a missing library
    or function leaves the exit path as it was).

    Parameters
    ----------
    slave : pythonfmu.Fmi2Slave
        The FMU instance being created (its resources folder locates the loaded library).
    """
    if not sys.platform.startswith("linux") or os.environ.get(NO_EXIT_HOOK_ENV) or not embedded_interpreter():
        return
    try:
        path = _loaded_fmu_library(slave)
        if path is None or path in _SHUTDOWN_HOOKED:
            return
        # RTLD_NOLOAD: only the copy the host loaded, never a second one
        lib = ctypes.CDLL(path, mode=os.RTLD_NOW | os.RTLD_NOLOAD | os.RTLD_NODELETE)
        finalize = ctypes.cast(lib.finalizePythonInterpreter, ctypes.c_void_p)
        register = getattr(ctypes.CDLL(None), "__cxa_atexit")  # glibc's atexit, callable by address
        register.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        register.restype = ctypes.c_int
        if register(finalize, None, None) == 0:
            _SHUTDOWN_HOOKED.add(path)
    except Exception:  # never into pythonfmu (it would turn this into fmi2Fatal)
        pass


def finite(value) -> bool:
    """True for a finite real number (bool and int included).

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    bool
    """
    try:
        return math.isfinite(value)
    except TypeError:
        return False


class Wiring:
    """Variable table, value storage and error handling of one FMU instance.

    Values live in the list :attr:`values`, indexed like the table (index == value reference).
    Setters store what the host gives (never raise); inputs are checked in :meth:`check_inputs`
    at the next ``do_step``. Setting a fixed parameter after initialisation is an illegal call:
    it is logged as an error and ignored.

    Parameters
    ----------
    slave : Fmi2Slave
        The FMU instance (for registration and logging).
    specs : sequence of VarSpec
        The FMU's variable table.
    getters : dict, optional
        Variable name -> function returning a value computed on demand (feedthrough outputs).
    refresh : callable, optional
        ``refresh()`` brings the outputs named in ``refreshed`` up to date in :attr:`values`
        (and clears :attr:`inputs_changed`); called before such an output is read while
        :attr:`inputs_changed` is set, once per ``fmi2GetReal`` call.
    refreshed : sequence of str
        The outputs ``refresh`` computes.

    Notes
    -----
    ``fmi2GetReal`` and ``fmi2SetReal`` take a batched path: one call reads or writes all its
    value references from :attr:`values` (one ``refresh`` at most, then a getter only for
    the variables that have one), instead of pythonfmu's dispatch through every variable's
    getter or setter. Calls that name anything else than Real variables (reads) or Real
    inputs (writes) go through pythonfmu's own methods, with their errors.
    """

    def __init__(self, slave, specs: Sequence[VarSpec], getters: Optional[dict[str, Callable[[], float]]] = None,
                 refresh: Optional[Callable[[], None]] = None, refreshed: Sequence[str] = ()):
        self.slave = slave
        hook_interpreter_shutdown(slave)
        self.specs = tuple(specs)
        self.index = {spec.name: i for i, spec in enumerate(self.specs)}
        if len(self.index) != len(self.specs):
            raise ValueError("duplicate variable names in the FMU table")
        self.values: list = [int(s.start) if s.type == "Integer" else float(s.start) for s in self.specs]
        self.initialized = False
        #: set by every input setter; FMUs with direct feedthrough recompute outputs lazily
        self.inputs_changed = True
        self.error: Optional[str] = None  # latched error: every do_step discards while set
        #: the FMI life cycle pythonfmu does not track: fmi2EnterInitializationMode called (and
        #: not yet left), fmi2Terminate called; illegal calls are logged and ignored
        self.entered = False
        self.terminated = False
        self._track_life_cycle(slave)
        self._parameter_indices = [i for i, s in enumerate(self.specs) if s.causality == "parameter"]
        getters = dict(getters or {})
        refreshed_set = set(refreshed)
        first_vr = len(slave.vars)
        custom: list = [None] * len(self.specs)
        for i, spec in enumerate(self.specs):
            cls = Real if spec.type == "Real" else Integer
            custom[i] = getters.pop(spec.name, None)
            if spec.name in refreshed_set:
                getter = self._refreshed_getter(i, refresh)
            else:
                getter = custom[i] or self._plain_getter(i)
            setter = None
            if spec.causality == "input":
                setter = self._input_setter(i)
            elif spec.causality == "parameter":
                setter = self._parameter_setter(i)
            kwargs = dict(
                causality=_CAUSALITY[spec.causality],
                variability=spec.variability,
                description=spec.description,
                getter=getter,
                setter=setter,
            )
            if spec.causality in ("output", "parameter", "local"):
                kwargs["initial"] = Fmi2Initial.exact
            slave.register_variable(cls(spec.name, **kwargs), nested=False)
        if getters:
            raise ValueError(f"getters for unknown variables: {sorted(getters)}")
        if refreshed_set - set(self.index):
            raise ValueError(f"refreshed outputs not in the table: {sorted(refreshed_set - set(self.index))}")
        if first_vr == 0:  # value reference == table index: the batched access (class Notes)
            self._install_batched_access(slave, custom, refresh, {self.index[n] for n in refreshed_set})

    def _refreshed_getter(self, i, refresh):
        values = self.values

        def get():
            if self.inputs_changed:
                refresh()
            return values[i]

        return get

    def _install_batched_access(self, slave, custom: list, refresh, refreshed: set) -> None:
        """fmi2GetReal / fmi2SetReal on :attr:`values` directly (see the class Notes)."""
        values = self.values
        real = frozenset(i for i, s in enumerate(self.specs) if s.type == "Real")
        real_inputs = frozenset(i for i in real if self.specs[i].causality == "input")
        computed = frozenset(i for i, g in enumerate(custom) if g is not None)
        refreshed = frozenset(refreshed)
        get_real, set_real = slave.get_real, slave.set_real  # pythonfmu's, for everything else

        def batched_get_real(vrs):
            if not real.issuperset(vrs):
                return get_real(vrs)
            if refreshed and self.inputs_changed and not refreshed.isdisjoint(vrs):
                refresh()
            if computed.isdisjoint(vrs):
                return [values[vr] for vr in vrs]
            return [values[vr] if custom[vr] is None else float(custom[vr]()) for vr in vrs]

        def batched_set_real(vrs, new):
            if not (vrs and real_inputs.issuperset(vrs)):
                return set_real(vrs, new)
            for vr, value in zip(vrs, new):
                values[vr] = value
            self.inputs_changed = True
            return None

        slave.get_real = batched_get_real
        slave.set_real = batched_set_real

    def _track_life_cycle(self, slave) -> None:
        """Wrap the slave's fmi2EnterInitializationMode and fmi2Terminate callbacks to record them."""
        enter, terminate = slave.enter_initialization_mode, slave.terminate

        def enter_initialization_mode():
            if self.initialized or self.terminated or self.error:
                self.log_error("fmi2EnterInitializationMode called after fmi2ExitInitializationMode: illegal "
                               "call, ignored")
                return None
            self.entered = True
            return enter()

        def terminate_():
            self.terminated = True
            return terminate()

        slave.enter_initialization_mode = enter_initialization_mode
        slave.terminate = terminate_

    # -- storage -----------------------------------------------------------------------------
    def _plain_getter(self, i):
        values = self.values
        return lambda: values[i]

    def _input_setter(self, i):
        values = self.values

        def set_input(value):
            values[i] = value
            self.inputs_changed = True

        return set_input

    def _parameter_setter(self, i):
        values = self.values
        spec = self.specs[i]

        def set_parameter(value):
            if self.initialized:
                self.log_error(
                    f"{spec.name} = {value!r}: fixed parameter, cannot be set after initialisation "
                    f"(value ignored, {spec.name} stays {values[i]!r})")
                return
            values[i] = value

        return set_parameter

    def get(self, name: str):
        """The stored value of a variable.

        Parameters
        ----------
        name : str
            Variable name.

        Returns
        -------
        float or int
        """
        return self.values[self.index[name]]

    def set(self, name: str, value) -> None:
        """Store the value of a variable.

        Parameters
        ----------
        name : str
            Variable name.
        value : float or int
            The value.
        """
        self.values[self.index[name]] = value

    def indices(self, names: Sequence[str]) -> list[int]:
        """Table indices of variables.

        Parameters
        ----------
        names : sequence of str
            Variable names.

        Returns
        -------
        list of int
        """
        return [self.index[n] for n in names]

    # -- logging and errors ---------------------------------------------------------------------
    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok) -> None:
        """Log a message through pythonfmu (escaped; never raises).

        Parameters
        ----------
        msg : str
            The text.
        status : Fmi2Status
            Its status.
        """
        try:
            self.slave.log(escape_log(msg), status)
        except Exception:  # logging must never take the host down
            pass

    def log_error(self, msg: str) -> None:
        """Log a message with status error.

        Parameters
        ----------
        msg : str
            The text.
        """
        self.log(msg, Fmi2Status.error)

    def discard(self, msg: str) -> bool:
        """Log why a step is rejected and return False (pythonfmu maps it to fmi2Discard).

        Parameters
        ----------
        msg : str
            Why.

        Returns
        -------
        bool
            False.
        """
        self.log(msg, Fmi2Status.discard)
        return False

    def latch(self, msg: str) -> None:
        """Record an error that makes every following step discard (e.g. invalid parameters).

        Parameters
        ----------
        msg : str
            The error, logged and kept.
        """
        self.error = msg
        self.log_error(msg)

    def check_inputs(self, input_indices: Sequence[int]) -> Optional[str]:
        """Return a message naming the first non-finite input, or None.

        Parameters
        ----------
        input_indices : sequence of int
            Indices of the inputs in the table.

        Returns
        -------
        str or None
        """
        values, specs = self.values, self.specs
        try:  # the sum of finite floats is finite unless it overflows; a non-finite one is not
            if math.isfinite(sum(map(values.__getitem__, input_indices))):
                return None
        except TypeError:
            pass
        for i in input_indices:
            v = values[i]
            if not finite(v):
                return (f"input {specs[i].name} = {v!r} {specs[i].unit}: must be finite "
                        f"(step rejected, state unchanged)")
        return None

    def check_step_size(self, step_size: float) -> Optional[str]:
        """Why a step size cannot be taken, or None.

        Parameters
        ----------
        step_size : float
            The communication step size [s].

        Returns
        -------
        str or None
            The message for a non-finite or non-positive step.
        """
        if not (finite(step_size) and step_size > 0.0):
            return f"communication step size = {step_size!r} s: must be finite and > 0 (step rejected)"
        return None

    def guarded(self, what: str, fn: Callable[[], Optional[bool]]) -> bool:
        """Run ``fn`` catching everything: an exception is logged (traceback included) and
        turned into False, so it never reaches pythonfmu (where it would become fmi2Fatal).

        Parameters
        ----------
        what : str
            What runs (in the message).
        fn : callable
            ``fn() -> bool or None`` (None counts as True).

        Returns
        -------
        bool
            ``fn``'s verdict, False on an exception.
        """
        try:
            result = fn()
            return True if result is None else bool(result)
        except ValueError as exc:  # our physics' way of naming a bad value: no traceback needed
            self.log_error(f"{what} failed: {exc}")
            return False
        except Exception as exc:  # noqa: BLE001 - the host must survive any failure
            self.log_error(f"{what} failed: {type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}")
            return False

    def initialize(self, build: Callable[[], None]) -> None:
        """Run ``build`` (check the parameters, make the physics objects) at
        fmi2ExitInitializationMode; on failure log why and latch the error, so that every
        following step is rejected (pythonfmu cannot return fmi2Error from here). A call without
        fmi2EnterInitializationMode before it, or a second one, is illegal: logged as an error
        and ignored.

        Parameters
        ----------
        build : callable
            ``build()`` checks the parameters and makes the physics objects; a ValueError names the
            broken rule.
        """
        if self.initialized or not self.entered:
            self.log_error("fmi2ExitInitializationMode called " + (
                "twice" if self.initialized else "without fmi2EnterInitializationMode")
                + ": illegal call, ignored")
            return
        self.entered = False

        def run():
            for i in self._parameter_indices:
                violation = self.specs[i].range_violation(self.values[i])
                if violation:
                    raise ValueError(violation)
            build()

        try:
            run()
        except ValueError as exc:  # our checks' and our physics' way of naming a bad value
            self.latch(f"invalid parameter: {exc}; every step will be rejected")
            return
        except Exception as exc:  # noqa: BLE001 - the host must survive any failure
            self.latch(f"parameter check failed: {type(exc).__name__}: {exc}; every step will be rejected\n"
                       f"{traceback.format_exc(limit=4)}")
            return
        self.initialized = True
        self.inputs_changed = True

    def step_rejection(self, step_size: float, input_indices: Sequence[int] = ()) -> Optional[str]:
        """Why a step cannot be taken (terminated, latched error, not initialised, bad step size,
        non-finite input), or None.

        Parameters
        ----------
        step_size : float
            The communication step size [s].
        input_indices : sequence of int
            Indices of the inputs to check for finiteness.

        Returns
        -------
        str or None
            The message, or None if the step can be taken.
        """
        if self.terminated:
            return "fmi2DoStep called after fmi2Terminate: illegal call (step rejected)"
        if self.error:
            return self.error
        if not self.initialized:
            return ("fmi2DoStep called before initialisation: call fmi2SetupExperiment, "
                    "fmi2EnterInitializationMode and fmi2ExitInitializationMode first (step rejected)")
        return self.check_step_size(step_size) or self.check_inputs(input_indices)

    # -- FMU state -------------------------------------------------------------------------------
    def get_state(self, hidden: Sequence) -> dict:
        """The instance's state for fmi2GetFMUstate.

        Parameters
        ----------
        hidden : sequence
            The physics' hidden state (what the variables do not hold).

        Returns
        -------
        dict
            Values, hidden state, initialisation flag and latched error.
        """
        return {"values": list(self.values), "hidden": list(hidden), "initialized": self.initialized,
                "error": self.error}

    def set_state(self, state: dict) -> list:
        """Restore the variables and flags of a saved state.

        Parameters
        ----------
        state : dict
            What :meth:`get_state` returned.

        Returns
        -------
        list
            The hidden physics state, for the caller to restore.
        """
        self.values[:] = list(state["values"])
        self.initialized = bool(state["initialized"])
        self.error = state["error"]
        self.inputs_changed = True
        return list(state["hidden"])

    def restore(self, state: dict, set_hidden: Callable[[list], None]) -> None:
        """fmi2SetFMUstate: the variables, then the hidden physics state through ``set_hidden``
        (skipped for a state saved before initialisation), never raising into pythonfmu.

        Parameters
        ----------
        state : dict
            What :meth:`get_state` returned.
        set_hidden : callable
            ``set_hidden(hidden)`` restores the physics' hidden state.
        """
        def run():
            hidden = self.set_state(state)
            if hidden:
                set_hidden(hidden)

        self.guarded("restoring the FMU state", run)


def finish_model_description(root: Element, specs: Sequence[VarSpec], step_size_s: float = 1e-3) -> Element:
    """Add what pythonfmu 0.7.0 leaves out of modelDescription.xml: UnitDefinitions, a unit on
    every Real variable, the parameters' ``min`` / ``max``, output dependencies, and a default
    experiment step size.

    The element order follows the FMI 2.0 schema (UnitDefinitions right after CoSimulation).

    Parameters
    ----------
    root : xml.etree.ElementTree.Element
        The ``fmiModelDescription`` element pythonfmu wrote.
    specs : sequence of VarSpec
        The FMU's variable table.
    step_size_s : float
        The ``DefaultExperiment`` step [s].

    Returns
    -------
    xml.etree.ElementTree.Element
        ``root``, completed.
    """
    by_name = {s.name: s for s in specs}
    used_units = sorted({s.unit for s in specs if s.type == "Real"})
    unit_defs = Element("UnitDefinitions")
    for unit in used_units:
        u = SubElement(unit_defs, "Unit", {"name": unit})
        SubElement(u, "BaseUnit", {k: str(v) for k, v in UNIT_BASE_EXPONENTS[unit].items()})
    children = list(root)
    cs_pos = next(i for i, c in enumerate(children) if c.tag == "CoSimulation")
    root.insert(cs_pos + 1, unit_defs)

    model_variables = root.find("ModelVariables")
    index_of = {}
    for i, sv in enumerate(model_variables.findall("ScalarVariable")):
        name = sv.get("name")
        index_of[name] = i + 1
        spec = by_name[name]
        element = sv.find(spec.type)
        if spec.type == "Real":
            element.set("unit", spec.unit)
        for attribute, bound in (("min", spec.min), ("max", spec.max)):
            if bound is not None:
                element.set(attribute, str(int(bound)) if spec.type == "Integer" else repr(float(bound)))

    outputs = root.find("ModelStructure/Outputs")
    if outputs is not None:
        for unknown in outputs.findall("Unknown"):
            idx = int(unknown.get("index"))
            spec = specs[idx - 1]
            deps = [str(index_of[d]) for d in spec.depends_on]
            unknown.set("dependencies", " ".join(deps))
            if deps:
                unknown.set("dependenciesKind", " ".join("dependent" for _ in deps))

    if root.find("DefaultExperiment") is None:
        default = Element("DefaultExperiment", {"startTime": "0.0", "stepSize": repr(step_size_s)})
        model_variables_pos = list(root).index(model_variables)
        root.insert(model_variables_pos, default)
    return root
