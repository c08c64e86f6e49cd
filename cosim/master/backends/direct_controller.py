"""The direct backend's controller adapter (:class:`DirectMRController`)."""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

from ...builds.fmi_host import FmuCallError
from .direct_unit import ERROR, DirectUnit, picker

__all__ = ["DirectMRController"]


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
                              ERROR) from exc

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
            pick = picker([self._diag_index[n] for n in names])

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

