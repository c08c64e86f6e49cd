"""The direct backend's MR damper adapter (:class:`DirectMRDamper`)."""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

from ...builds.fmi_host import FmuCallError
from .direct_unit import DirectUnit, is_finite

__all__ = ["DirectMRDamper"]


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
        if is_finite(x) and is_finite(xd) and is_finite(v):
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
                j = next(i for i in range(3) if not is_finite(inp[i]))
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

