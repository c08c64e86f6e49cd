"""The direct backend's common adapter (:class:`DirectUnit`): an FMU's variables, parameters,
errors and readers without FMI, for the adapters of each model (:mod:`.direct_structures`,
:mod:`.direct_damper`, :mod:`.direct_controller`; the semantics: :mod:`.direct`).
"""

from __future__ import annotations

import math
from typing import Callable, Mapping, Optional, Sequence

from ...builds.fmi_host import FmuCallError
from ..units import Unit, Var

__all__ = ["DirectUnit", "Var", "is_finite", "picker", "DISCARD", "ERROR"]

DISCARD = 2  # fmi2Discard: what the FMUs return for a rejected step
ERROR = 3  # fmi2Error


def is_finite(x) -> bool:
    """Whether ``x`` is a finite number (False for anything that is not a number).

    Parameters
    ----------
    x : object
        A value set or computed.

    Returns
    -------
    bool
    """
    try:
        return math.isfinite(x)
    except TypeError:
        return False


_TABLE_METADATA: dict = {}


def _table_metadata(table) -> tuple:
    """(variables, dependencies, parameter start values) of a variable table, made once per
    table: the tables are built once per model and number of stories and shared (their
    VarSpec entries are frozen), so a unit copies three dicts instead of reading thousands of
    entries. Keyed by the entries' identities (the cached entry keeps them alive); at most 64."""
    key = tuple(map(id, table))
    hit = _TABLE_METADATA.get(key)
    if hit is None:
        variables = {s.name: Var(s.name, s.causality, s.type, int(s.start) if s.type == "Integer" else float(s.start))
                     for s in table}
        hit = (variables, {s.name: tuple(s.depends_on) for s in table if s.causality == "output"},
               {s.name: variables[s.name].start for s in table if s.causality == "parameter"}, tuple(table))
        if len(_TABLE_METADATA) >= 64:
            del _TABLE_METADATA[next(iter(_TABLE_METADATA))]
        _TABLE_METADATA[key] = hit
    return hit[:3]


class DirectUnit(Unit):
    """Common part of the direct adapters: variable metadata, parameters, errors.

    Parameters
    ----------
    name
        instance name (used in every error message).
    table
        the FMU's variable table (``fmus.fmu_support.VarSpec`` list, value-reference
        order), read once for names, causality, type, start values and dependencies.
    clock
        one-element list holding the current communication time (set by the master);
        only read to name the time in error messages of getters and setters.
    """

    model = ""

    def __init__(self, name: str, table, clock: Optional[list] = None):
        self.name = name
        self.clock = clock if clock is not None else [0.0]
        variables, dependencies, param_values = _table_metadata(table)
        self.variables = dict(variables)
        self.dependencies = dict(dependencies)
        self._param_values = dict(param_values)
        self._t0 = 0.0
        self.initialized = False
        self.freed = False
        self.messages: list[str] = []

    # -- errors ------------------------------------------------------------------------------
    @property
    def parameter_values(self) -> dict:
        """The current parameter values, by FMU name (start values until set).

        Returns
        -------
        dict of str to float or int
        """
        return self._param_values

    def _error(self, function: str, time: Optional[float], detail: str, status: int = DISCARD) -> FmuCallError:
        self.messages.append(detail)
        return FmuCallError(self.name, function, time, status, self.messages[-3:])

    #: unit of each input in error messages, input order ("" for none)
    INPUT_UNITS: tuple = ()

    def step_error(self, time: float, detail: str) -> FmuCallError:
        """The error of a rejected step at ``time`` (``fmi2DoStep``, status Discard), with the
        message ``detail`` logged, as this adapter's own stepper raises it.

        Parameters
        ----------
        time : float
            The step's communication point [s].
        detail : str
            Why the step is rejected (the FMU's log text).

        Returns
        -------
        FmuCallError
        """
        return self._error("fmi2DoStep", time, detail)

    def input_error(self, time: float, j: int, value: float) -> FmuCallError:
        """The rejected step of a non-finite input ``j`` (its index in ``self._inputs``).

        Parameters
        ----------
        time : float
            The step's communication point [s].
        j : int
            Index of the input.
        value : float
            Its non-finite value.

        Returns
        -------
        FmuCallError
            ``fmi2DoStep``, status Discard, naming the input as the FMU does.
        """
        unit = self.INPUT_UNITS[j] if j < len(self.INPUT_UNITS) else ""
        return self.step_error(time, f"input {self._inputs[j]} = {value!r}{' ' + unit if unit else ''}: must be "
                                     "finite (step rejected, state unchanged)")

    def failed_step_error(self, time: float, reason) -> FmuCallError:
        """The rejected step whose physics raised ``reason``.

        Parameters
        ----------
        time : float
            The step's communication point [s].
        reason : Exception
            What the physics raised.

        Returns
        -------
        FmuCallError
            ``fmi2DoStep``, status Discard.
        """
        return self.step_error(time, f"step at t = {time!r} s failed: {reason}")

    def _check_names(self, names: Sequence[str], causalities: Sequence[str], what: str) -> None:
        for n in names:
            var = self.variables.get(n)
            if var is None:
                raise KeyError(f"{self.name}: no variable {n!r} in the {self.model} model")
            if var.causality not in causalities:
                raise ValueError(f"{self.name}.{n}: is a {var.causality}, cannot be {what}")

    # -- life cycle --------------------------------------------------------------------------
    def enter_initialization(self, start_time: float = 0.0, parameters: Optional[Mapping] = None) -> None:
        """Store the parameters (FMU names); the physics is built by :meth:`exit_initialization`.

        Parameters
        ----------
        start_time : float
            Start time [s] (the time of errors raised in initialisation).
        parameters : mapping, optional
            Parameter name (FMU names) -> value.
        """
        self._t0 = float(start_time)
        if parameters:
            self._check_names(list(parameters), ("parameter",), "set as a parameter")
            for n, v in parameters.items():
                self._param_values[n] = int(v) if self.variables[n].type == "Integer" else float(v)

    def exit_initialization(self) -> None:
        try:
            self._build()
        except ValueError as exc:
            raise self._error("fmi2ExitInitializationMode", self._t0, f"parameter check failed: {exc}",
                              ERROR) from exc
        self.initialized = True

    def _build(self) -> None:  # pragma: no cover - each adapter defines it
        raise NotImplementedError

    def free(self) -> None:
        self.freed = True

    def value(self, name: str) -> float:
        """The current value of one variable (off the hot path: a parameter, say).

        Parameters
        ----------
        name : str
            Variable name (an input, output or parameter).

        Returns
        -------
        float
        """
        return self._value_getter(name)()

    # -- generic (slow-path) access, used for recording and for variables off the hot path ---
    def _value_getter(self, name: str) -> Callable[[], float]:
        """Getter of one variable: the adapters handle their outputs, then call this for the
        inputs and parameters, which every adapter stores the same way."""
        self._check_names([name], ("input", "output", "parameter"), "read")
        if name in self._inputs:
            i = self._inputs.index(name)
            return lambda: self._in[i]
        return lambda: self._param_values[name]

    def _generic_reader(self, names: Sequence[str]) -> Callable[[], list]:
        fns = [self._value_getter(n) for n in names]
        return lambda: [f() for f in fns]



def picker(indices: Sequence[int]) -> Callable[[Sequence[float]], list]:
    """``f(seq) -> [seq[i] for i in indices]``, specialised for contiguous ranges.

    Parameters
    ----------
    indices : sequence of int
        Positions to pick.

    Returns
    -------
    callable
    """
    idx = list(indices)
    if idx and idx == list(range(idx[0], idx[0] + len(idx))):
        a, b = idx[0], idx[0] + len(idx)
        return lambda seq: seq[a:b]
    return lambda seq: [seq[i] for i in idx]

