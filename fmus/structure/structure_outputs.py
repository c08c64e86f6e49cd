"""The structure FMUs' outputs: one mixin for ShearFrame and OpenSeesStructure (wiring only).

Both FMUs hold a physics object ``self.frame`` with ``outputs(damper_forces)`` (every output, in
the FMU's output order) and ``step(xg, damper_forces, h)``; their outputs are the values of one
``frame.outputs`` call, written into the wiring's values on the first get after an input was set
or a step was made, and read in one batch.
"""

import math

from ..fmu_support import finite


class StructureOutputs:
    """Mixin of a structure FMU (a pythonfmu ``Fmi2Slave`` with ``self.w``, its ``fmu_support.Wiring``).

    Make the wiring with ``fmu_support.Wiring(self, table, **self._output_wiring(table))``, set
    ``self._in`` (the value indices of ``ground_acceleration`` and ``damper_force[1..N]``), then
    call :meth:`_bind_outputs`; ``self.frame`` is set at exit of initialisation.
    """

    def _output_wiring(self, table) -> dict:
        """The keyword arguments of ``fmu_support.Wiring`` that refresh the outputs.

        Parameters
        ----------
        table : sequence of VarSpec
            The FMU's variables.

        Returns
        -------
        dict
            ``refresh`` and ``refreshed`` (the output names).
        """
        self._out_names = [spec.name for spec in table if spec.causality == "output"]
        self.frame = None
        return {"refresh": self._refresh, "refreshed": self._out_names}

    def _bind_outputs(self) -> None:
        """The outputs' value indices, one slice (the table lists them together)."""
        w = self.w
        first = w.index[self._out_names[0]]
        n_out = len(self._out_names)
        assert w.indices(self._out_names) == list(range(first, first + n_out))  # the table lists them together
        self._out = slice(first, first + n_out)

    def _refresh(self):
        """Outputs from the state and the damper forces currently set; a non-finite force, or
        outputs that would not be finite, keep the previous values (the latter logged)."""
        w = self.w
        v = w.values
        forces = [v[i] for i in self._in[1:]]
        # a finite sum: every term finite (one pass in C); otherwise the terms are looked at
        if self.frame is not None and (math.isfinite(sum(forces)) or all(finite(f) for f in forces)):
            out = self.frame.outputs(forces)
            bad = None if math.isfinite(sum(out)) else next((j for j, y in enumerate(out) if not finite(y)), None)
            if bad is None:
                v[self._out] = out
            else:  # the next step with these forces is refused (the frame's step)
                given = ", ".join(f"damper_force[{j}] = {f!r} N" for j, f in enumerate(forces, start=1) if f != 0.0)
                w.log_error(f"{given or 'damper forces 0'}: {self._out_names[bad]} = {out[bad]!r} at the current "
                            "state, not finite; the outputs keep their previous values")
        w.inputs_changed = False
