"""The structure FMUs' outputs: one mixin for ShearFrame and OpenSeesStructure (wiring only).

Both FMUs hold a physics object ``self.frame`` with ``outputs(damper_forces)`` (every output, in
the FMU's output order) and ``step(xg, damper_forces, h)``; their outputs are the values of one
``frame.outputs`` call, recomputed on the first get after an input was set or a step was made.
"""

from ..fmu_support import finite


class StructureOutputs:
    """Mixin of a structure FMU (a pythonfmu ``Fmi2Slave`` with ``self.w``, its ``fmu_support.Wiring``).

    Call :meth:`_output_getters` before making the wiring, then set ``self._in`` (the value
    indices of ``ground_acceleration`` and ``damper_force[1..N]``) and ``self.frame``.
    """

    def _output_getters(self, table) -> dict:
        """Output name -> getter, for ``fmu_support.Wiring(getters=...)``; the outputs start at 0.

        Parameters
        ----------
        table : sequence of VarSpec
            The FMU's variables.

        Returns
        -------
        dict
        """
        outputs = {}
        self._out = []
        for spec in table:
            if spec.causality == "output":
                outputs[spec.name] = self._output_getter(len(outputs))
                self._out.append(0.0)
        self._out_names = list(outputs)
        self.frame = None
        return outputs

    def _output_getter(self, j):
        out = self._out

        def get():
            if self.w.inputs_changed:
                self._refresh()
            return out[j]

        return get

    def _refresh(self):
        """Outputs from the state and the damper forces currently set; a non-finite force, or
        outputs that would not be finite, keep the previous values (the latter logged)."""
        w = self.w
        v = w.values
        forces = [v[i] for i in self._in[1:]]
        if self.frame is not None and all(finite(f) for f in forces):
            out = self.frame.outputs(forces)
            bad = next((j for j, y in enumerate(out) if not finite(y)), None)
            if bad is None:
                self._out[:] = out
            else:  # the next step with these forces is refused (the frame's step)
                given = ", ".join(f"damper_force[{j}] = {f!r} N" for j, f in enumerate(forces, start=1) if f != 0.0)
                w.log_error(f"{given or 'damper forces 0'}: {self._out_names[bad]} = {out[bad]!r} at the current "
                            "state, not finite; the outputs keep their previous values")
        w.inputs_changed = False
