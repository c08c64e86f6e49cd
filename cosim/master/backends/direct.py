"""The "direct" backend of the master: the FMUs' physics in-process, without FMI.

One small adapter per FMU type (:class:`DirectShearFrame`, :class:`DirectMRDamper`,
:class:`DirectMRController`) exposes the same variables as the FMU (names, causality, type,
start value, declared output dependencies: taken from the FMU's own variable table, the one
place each variable is described) and reproduces the FMU's semantics by calling the physics
classes directly:

* inputs are stored when set; a setter marks the outputs stale;
* outputs with direct feedthrough are evaluated lazily, at the current state with the inputs
  currently set (ShearFrame ``absolute_acceleration[i]`` of ``damper_force[j]``; MRDamper ``force``
  of ``displacement``, ``velocity``, ``voltage``), exactly like the FMU getters;
* state outputs are functions of the state (``displacement[i]``, ``z``, ...);
* the controller's outputs are computed in its step from the inputs of ``t_k`` and held (a
  sampled controller, no feedthrough); before the first step they are the start values;
* a rejected step (non-finite input, physics error, non-finite new state) raises
  :class:`~cosim.builds.fmi_host.FmuCallError` naming the instance, ``fmi2DoStep`` (the FMI call it
  stands for), the time, status Discard and the reason, as the FMU backend does.

It is a second implementation of the FMU wiring (a test runs both backends on the same system
and compares every recorded signal), and the baseline of the master's speed benchmark: the
per-step paths use precomputed index lists and plain floats, no per-step dict building.

Differences from the FMUs, on error paths only: invalid parameters raise at
``exit_initialization`` (the FMU latches the error and rejects every step, so the error surfaces
at the first ``fmi2DoStep``); a rejected step is not rolled back (the master stops the run).

Every adapter implements the interface the master uses for both backends:

``name``, ``model``, ``variables`` (name -> :class:`Var`), ``dependencies`` (output -> inputs
with direct feedthrough), ``enter_initialization(t0, parameters)``, ``exit_initialization()``,
``reader(names) -> f()`` returning the values in order, ``value(name)``,
``writer(names) -> f(values)``, ``stepper() -> f(t, h)``, ``free()``, ``freed``.
"""

from __future__ import annotations

import math
from typing import Callable, Mapping, Optional, Sequence

from ...builds.fmi_host import FmuCallError
from ..units import Unit, Var
from .base import Backend

__all__ = [
    "DirectBackend",
    "Var",
    "DirectUnit",
    "DirectShearFrame",
    "DirectStructure",
    "DirectMRDamper",
    "DirectMRController",
    "DirectOpenSeesStructure",
    "DIRECT_MODELS",
    "make_direct_unit",
]

_DISCARD = 2  # fmi2Discard: what the FMUs return for a rejected step
_ERROR = 3


def _isfinite(x) -> bool:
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

    def _error(self, function: str, time: Optional[float], detail: str, status: int = _DISCARD) -> FmuCallError:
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
                              _ERROR) from exc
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


def _picker(indices: Sequence[int]) -> Callable[[Sequence[float]], list]:
    """f(seq) -> [seq[i] for i in indices], specialised for contiguous ranges."""
    idx = list(indices)
    if idx and idx == list(range(idx[0], idx[0] + len(idx))):
        a, b = idx[0], idx[0] + len(idx)
        return lambda seq: seq[a:b]
    return lambda seq: [seq[i] for i in idx]


# ---------------------------------------------------------------------------------------------
# ShearFrame
# ---------------------------------------------------------------------------------------------
class DirectStructure(DirectUnit):
    """The structure units' common adapter: a physics object with ``outputs(forces)`` and
    ``step(xg, forces, h)`` behind the structure FMUs' interface (``ground_acceleration``,
    ``damper_force[j]`` in; the floor outputs out).

    Outputs come from one ``frame.outputs(damper_forces)`` call, recomputed on the first read
    after an input was set or a step was made (the FMU getter's rule); a non-finite force, or
    outputs that would not be finite, keep the previous values. Subclasses set ``self.frame`` in
    :meth:`_build`.

    Parameters
    ----------
    name : str
        Instance name.
    n_stories : int
        Floors.
    clock : list, optional
        One element: the master's current communication time.
    table : sequence of VarSpec
        The FMU's variables.
    output_names : sequence of str
        The outputs in the order ``frame.outputs`` returns them.
    """

    def __init__(self, name: str, n_stories: int, clock: Optional[list], table, output_names):
        self.n_stories = n = int(n_stories)
        super().__init__(name, table, clock)
        self._inputs = ["ground_acceleration"] + [f"damper_force[{j}]" for j in range(1, n + 1)]
        self.INPUT_UNITS = ("m/s2",) + ("N",) * n
        self._in = [self.variables[k].start for k in self._inputs]
        self._out_names = list(output_names)
        self._out_index = {nm: j for j, nm in enumerate(self._out_names)}
        self._out = [0.0] * len(self._out_names)
        self._dirty = True
        self.frame = None

    def _refresh(self) -> None:
        forces = self._in[1:]
        if self.frame is not None and all(_isfinite(f) for f in forces):
            out = self.frame.outputs(forces)
            if all(-math.inf < y < math.inf for y in out):  # else kept, as the FMU keeps them
                self._out = out
        self._dirty = False

    def reader(self, names: Sequence[str]) -> Callable[[], list]:
        if all(n in self._out_index for n in names):
            pick = _picker([self._out_index[n] for n in names])

            def read():
                if self._dirty:
                    self._refresh()
                return pick(self._out)

            return read
        return self._generic_reader(names)

    def _value_getter(self, name):
        if name in self._out_index:
            j = self._out_index[name]

            def get():
                if self._dirty:
                    self._refresh()
                return self._out[j]

            return get
        return super()._value_getter(name)

    def writer(self, names: Sequence[str]) -> Callable[[Sequence[float]], None]:
        self._check_names(names, ("input",), "set")
        idx = [self._inputs.index(n) for n in names]
        inp = self._in

        def write(values):
            for i, v in zip(idx, values):
                inp[i] = v
            self._dirty = True

        return write

    def stepper(self) -> Callable[[float, float], None]:
        inp = self._in

        def step(t, h):
            for j, value in enumerate(inp):
                if not -math.inf < value < math.inf:
                    raise self.input_error(t, j, value)
            try:
                self.frame.step(inp[0], inp[1:], h)
            except Exception as exc:
                raise self.failed_step_error(t, exc) from exc
            self._dirty = True

        return step


class DirectShearFrame(DirectStructure):
    """ShearFrame.fmu semantics on :class:`fmus.structure.shear_frame_models.ShearFrame`.

    Outputs ``[x_1..x_N, x'_1..x'_N, xa''_1..xa''_N, d_1..d_N, d'_1..d'_N]`` come from one
    ``ShearFrame.outputs(damper_forces)`` call (:class:`DirectStructure`).

    Parameters
    ----------
    name : str
        Instance name.
    n_stories : int
        Stories of the frame.
    clock : list, optional
        One element: the master's current communication time.
    """

    model = "ShearFrame"

    def __init__(self, name: str, n_stories: int = 3, clock: Optional[list] = None):
        from fmus.structure import shear_frame_fmu as wiring
        from fmus.structure import shear_frame_models as sfm

        self._sfm = sfm
        self._wiring = wiring
        super().__init__(name, n_stories, clock, wiring.variable_table(int(n_stories)),
                         sfm.output_names(int(n_stories)))

    def _build(self) -> None:
        n, p = self.n_stories, self._param_values
        mats = []
        for base, _, _, _ in self._wiring.MATRIX_PARAMETERS:
            names = self._wiring.matrix_parameter_names(base, n)
            mats.append([[p[names[i * n + j]] for j in range(n)] for i in range(n)])
        self.frame = self._sfm.ShearFrame(self._sfm.BuildingMatrices(*mats))
        self._dirty = True


# ---------------------------------------------------------------------------------------------
# MRDamper
# ---------------------------------------------------------------------------------------------
class DirectMRDamper(DirectUnit):
    """MRDamper.fmu semantics on ``mr_damper_models.LuGreDamper`` / ``SpencerBoucWenDamper``.

    ``force`` is ``damper.force_N(x, x', v)`` at the current state with the inputs currently
    set, re-evaluated on the first read after an input was set or a step was made; non-finite
    inputs (or a physics error) keep the previous value, as the FMU getter does.

    Parameters
    ----------
    name : str
        Instance name.
    n_stories : int
        Accepted for a common signature; the damper has no stories.
    clock : list, optional
        One element: the master's current communication time.
    """

    model = "MRDamper"
    INPUT_UNITS = ("m", "m/s", "V")

    def __init__(self, name: str, n_stories: int = 3, clock: Optional[list] = None):
        from fmus.damper import mr_damper_fmu as wiring
        from fmus.damper import mr_damper_models as dm

        self._wiring = wiring
        self._dm = dm
        super().__init__(name, wiring.variable_table(), clock)
        self._inputs = list(wiring.INPUTS)  # displacement, velocity, voltage
        self._in = [self.variables[k].start for k in self._inputs]
        self.damper = dm.make_damper("spencer1997")
        self._force = 0.0
        self._dirty = True
        d = self
        self._getters = {
            "force": self._force_value,
            "z": lambda: d.damper.z_m,
            "y": lambda: d.damper.y_m,
            "filtered_voltage": lambda: d.damper.filtered_voltage_V,
            "voltage_clip_count": lambda: d.damper.clip_count,
        }

    def _build(self) -> None:
        self.damper = self._wiring.damper_from_parameters(self._param_values.__getitem__)
        self._dirty = True

    def _eval_force(self) -> None:
        x, xd, v = self._in
        if _isfinite(x) and _isfinite(xd) and _isfinite(v):
            try:
                force = self.damper.force_N(x, xd, v)
                if -math.inf < force < math.inf:  # else kept, as the FMU keeps it
                    self._force = force
            except Exception as exc:  # the FMU logs it and keeps the previous value
                self.messages.append(f"force evaluation failed: {exc}")
        self._dirty = False

    def _force_value(self) -> float:
        if self._dirty:
            self._eval_force()
        return self._force

    def reader(self, names: Sequence[str]) -> Callable[[], list]:
        if list(names) == ["force"]:
            out = [0.0]

            def read():
                if self._dirty:
                    self._eval_force()
                out[0] = self._force
                return out

            return read
        return self._generic_reader(names)

    def _value_getter(self, name):
        if name in self._getters:
            return self._getters[name]
        return super()._value_getter(name)

    def writer(self, names: Sequence[str]) -> Callable[[Sequence[float]], None]:
        self._check_names(names, ("input",), "set")
        idx = [self._inputs.index(n) for n in names]
        inp = self._in
        if len(idx) == 1:
            i0 = idx[0]

            def write(values):
                inp[i0] = values[0]
                self._dirty = True

            return write

        def write(values):
            for i, v in zip(idx, values):
                inp[i] = v
            self._dirty = True

        return write

    def state_error(self, time: float, displacement: float, velocity: float) -> FmuCallError:
        """The rejected step whose inputs drove the damper state out of the finite range.

        Parameters
        ----------
        time : float
            The step's communication point [s].
        displacement, velocity : float
            The inputs of the step [m, m/s].

        Returns
        -------
        FmuCallError
            ``fmi2DoStep``, status Discard, with the FMU's text.
        """
        return self.step_error(time, f"step at t = {time!r} s: inputs displacement = {displacement!r} m, "
                                     f"velocity = {velocity!r} m/s drive the damper state out of the finite range")

    def stepper(self) -> Callable[[float, float], None]:
        inp = self._in

        def step(t, h):
            x, xd, v = inp
            if not (-math.inf < x < math.inf and -math.inf < xd < math.inf and -math.inf < v < math.inf):
                j = next(i for i in range(3) if not _isfinite(inp[i]))
                raise self.input_error(t, j, inp[j])
            damper = self.damper
            try:
                damper.step(x, xd, v, h)
            except Exception as exc:
                raise self.failed_step_error(t, exc) from exc
            if not (-math.inf < damper.z_m < math.inf and -math.inf < damper.y_m < math.inf):
                raise self.state_error(t, x, xd)
            self._dirty = True

        return step


# ---------------------------------------------------------------------------------------------
# MRController
# ---------------------------------------------------------------------------------------------
class DirectMRController(DirectUnit):
    """MRController.fmu semantics on ``mr_controller_laws.MRControllerLaw``.

    The step samples the inputs of ``t_k`` and computes the voltage (and diagnostics) held over
    ``[t_k, t_k+1)``; outputs are the start values until the first step. No output has direct
    feedthrough: setting an input changes no output.

    Parameters
    ----------
    name : str
        Instance name.
    n_stories : int
        Stories (the nominal structure and the acceleration inputs).
    clock : list, optional
        One element: the master's current communication time.
    """

    model = "MRController"

    def __init__(self, name: str, n_stories: int = 3, clock: Optional[list] = None):
        from fmus.controller import mr_controller_fmu as wiring
        from fmus.controller import mr_controller_laws as law

        self._wiring = wiring
        self._law_mod = law
        self.n_stories = n = int(n_stories)
        super().__init__(name, wiring.variable_table(n), clock)
        self._inputs = list(wiring.input_names(n))
        self._in = [self.variables[k].start for k in self._inputs]
        self._diag_names = (["voltage", "command_force", "estimated_force", "identification_error",
                             "observer_state"] + [f"damper_estimate.{d}" for d in wiring.DAMPER_NAMES]
                            + [f"structure_estimate[{i}]" for i in range(1, 2 * n + 2)]
                            + ["reference_error", "sensor_saturation_count"])
        self._diag_index = {nm: j for j, nm in enumerate(self._diag_names)}
        self._diag = [self.variables[nm].start for nm in self._diag_names]
        self._diag_stale = False
        self._voltage = self._diag[0]
        self.law = None
        self._checked_h = None

    def _config(self):
        return self._wiring.config_from_parameters(self._param_values.__getitem__, self.n_stories)

    def _build(self) -> None:
        self.law = self._law_mod.MRControllerLaw(self._config(), self.n_stories)

    def checked_config(self):
        """The controller's configuration from the parameters set, checked by
        ``ControllerConfig`` (what :meth:`exit_initialization` checks before it builds the law),
        without building the law; the same error as :meth:`exit_initialization` if a rule is
        broken.

        Returns
        -------
        ControllerConfig
            The checked configuration.
        """
        try:
            return self._config()
        except ValueError as exc:
            raise self._error("fmi2ExitInitializationMode", self._t0, f"parameter check failed: {exc}",
                              _ERROR) from exc

    def _refresh_diag(self) -> None:
        c = self.law
        self._diag = ([c.voltage_V, c.command_force_N, c.estimated_force_N, c.identification_error_N, c.z_hat_m]
                      + list(c.damper_estimates) + list(c.theta_S_hat) + [c.xi_m_per_s, c.saturation_count])
        self._diag_stale = False

    def reader(self, names: Sequence[str]) -> Callable[[], list]:
        if list(names) == ["voltage"]:
            out = [0.0]

            def read():
                out[0] = self._voltage
                return out

            return read
        if all(n in self._diag_index for n in names):
            pick = _picker([self._diag_index[n] for n in names])

            def read():
                if self._diag_stale:
                    self._refresh_diag()
                return pick(self._diag)

            return read
        return self._generic_reader(names)

    def _value_getter(self, name):
        if name in self._diag_index:
            j = self._diag_index[name]

            def get():
                if self._diag_stale:
                    self._refresh_diag()
                return self._diag[j]

            return get
        return super()._value_getter(name)

    def writer(self, names: Sequence[str]) -> Callable[[Sequence[float]], None]:
        self._check_names(names, ("input",), "set")
        idx = [self._inputs.index(n) for n in names]
        inp = self._in
        if len(idx) == 1:
            i0 = idx[0]

            def write(values):
                inp[i0] = values[0]

            return write

        def write(values):
            for i, v in zip(idx, values):
                inp[i] = v

        return write

    def output_error(self, time: float) -> FmuCallError:
        """The rejected step in which the law produced a non-finite voltage.

        Parameters
        ----------
        time : float
            The step's communication point [s].

        Returns
        -------
        FmuCallError
            ``fmi2DoStep``, status Discard.
        """
        return self.step_error(time, f"step at t = {time!r} s: the control law produced a non-finite value")

    def stepper(self) -> Callable[[float, float], None]:
        inp = self._in
        law = self._law_mod

        def step(t, h):
            for j, x in enumerate(inp):
                if not -math.inf < x < math.inf:
                    raise self.input_error(t, j, x)
            if h != self._checked_h:
                try:
                    self._wiring.check_step_size(self.law.config, h, self.n_stories)
                except ValueError as exc:
                    raise self._error("fmi2DoStep", t, f"step rejected: {exc}") from exc
                self._checked_h = h
            try:
                v = self._wiring.step_law(self.law, inp, h)
            except Exception as exc:
                raise self.failed_step_error(t, exc) from exc
            if not -math.inf < v < math.inf:
                raise self.output_error(t)
            self._voltage = v
            self._diag_stale = True

        return step


# ---------------------------------------------------------------------------------------------
# OpenSeesStructure
# ---------------------------------------------------------------------------------------------
class DirectOpenSeesStructure(DirectStructure):
    """OpenSeesStructure.fmu semantics on :class:`fmus.structure.opensees_frame.OpenSeesFrame`.

    The model script is the system's file of the model (``fmu_paths["OpenSeesStructure"]``): the
    ``.py`` script itself, an ``OpenSeesStructure.fmu``, whose script and ``PARAMETERS`` are read
    from its resources, or a ``.json`` file of the FMU's build options (``opensees_script``, an
    absolute path, and ``opensees_parameters``: :func:`cosim.runs.with_structure_files` writes
    one for a script with parameters). Outputs come from one ``OpenSeesFrame.outputs(forces)`` call
    (:class:`DirectStructure`). :meth:`free` releases the process's OpenSees model.

    Parameters
    ----------
    name : str
        Instance name.
    n_stories : int
        Floors of the model (``len(FLOOR_NODES)``).
    clock : list, optional
        One element: the master's current communication time.
    model_file : str or Path, optional
        The script, the FMU carrying it, or the ``.json`` of its build options.
    """

    model = "OpenSeesStructure"
    #: the unit needs the model's file (:meth:`DirectBackend.make_unit` passes it)
    needs_model_file = True

    def __init__(self, name: str, n_stories: int = 3, clock: Optional[list] = None, model_file=None):
        from fmus.structure import opensees_frame as osf
        from fmus.structure import opensees_structure_fmu as wiring

        super().__init__(name, n_stories, clock, wiring.variable_table(int(n_stories)),
                         osf.output_names(int(n_stories)))
        self._model_file = model_file
        self._tmp = None

    def _script(self) -> tuple:
        """``(script, parameters)`` of the model file."""
        import json
        import tempfile
        import zipfile
        from pathlib import Path

        if self._model_file is None:
            raise ValueError("no model script: give fmu_paths['OpenSeesStructure'] (the .py script or the .fmu)")
        path = Path(self._model_file)
        if path.suffix == ".json":
            options = json.loads(path.read_text(encoding="utf-8"))
            return Path(options["opensees_script"]), dict(options.get("opensees_parameters", {}))
        if path.suffix != ".fmu":
            return path, {}
        with zipfile.ZipFile(path) as z:
            options = json.loads(z.read("resources/build_options.json"))
            name = options.get("opensees_script", "")
            self._tmp = tempfile.TemporaryDirectory(prefix="mr_cosim_opensees_")
            script = Path(self._tmp.name) / name
            script.write_bytes(z.read(f"resources/{name}"))
        return script, dict(options.get("opensees_parameters", {}))

    def _build(self) -> None:
        from fmus.structure import opensees_frame as osf

        substeps = self._param_values["substeps"]
        if substeps < 1:
            raise ValueError(f"substeps = {substeps!r}: must be an integer >= 1")
        script, parameters = self._script()
        try:
            self.frame = osf.OpenSeesFrame(script, substeps=substeps, parameters=parameters,
                                           n_stories=self.n_stories)
        except (RuntimeError, ModuleNotFoundError) as exc:  # one line, as the FMU's
            raise ValueError(str(exc)) from None
        self._dirty = True

    def free(self) -> None:
        if self.frame is not None:
            self.frame.close()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
        super().free()


#: Model name (the FMU's modelName) -> direct adapter class.
DIRECT_MODELS = {
    "ShearFrame": DirectShearFrame,
    "MRDamper": DirectMRDamper,
    "MRController": DirectMRController,
    "OpenSeesStructure": DirectOpenSeesStructure,
}


def make_direct_unit(model: str, name: str, n_stories: int = 3, clock: Optional[list] = None) -> DirectUnit:
    """Direct adapter of ``model`` (a key of :data:`DIRECT_MODELS`) named ``name``.

    Parameters
    ----------
    model : str
        Model name (``"ShearFrame"``, ``"MRDamper"``, ``"MRController"``).
    name : str
        Instance name.
    n_stories : int
        Stories.
    clock : list, optional
        One element: the master's current communication time.

    Returns
    -------
    DirectUnit
    """
    if model not in DIRECT_MODELS:
        raise ValueError(f"model = {model!r}: the direct backend knows {sorted(DIRECT_MODELS)}")
    return DIRECT_MODELS[model](name, n_stories, clock)


class DirectBackend(Backend):
    """The FMUs' physics in-process: one :func:`make_direct_unit` adapter per instance."""

    name = "direct"

    def check_models(self, sim) -> None:
        unknown = sorted({m for m in sim.models.values() if m not in DIRECT_MODELS})
        if unknown:
            raise ValueError(f"models {unknown}: the {self.name} backend knows {sorted(DIRECT_MODELS)}")

    def make_unit(self, sim, name: str, model: str, clock: list, shared_log: list):
        if getattr(DIRECT_MODELS.get(model), "needs_model_file", False):
            return DIRECT_MODELS[model](name, sim.n_stories, clock, model_file=sim.fmu_paths.get(model))
        return make_direct_unit(model, name, sim.n_stories, clock)
