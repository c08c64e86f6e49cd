"""The direct backend's structure adapters: one base (:class:`DirectStructure`) for the
linear building (:class:`DirectShearFrame`) and an OpenSees model (:class:`DirectOpenSeesStructure`).
"""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

from .direct_unit import DirectUnit, is_finite, picker

__all__ = ["DirectStructure", "DirectShearFrame", "DirectOpenSeesStructure"]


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
        if self.frame is not None and all(is_finite(f) for f in forces):
            out = self.frame.outputs(forces)
            if all(-math.inf < y < math.inf for y in out):  # else kept, as the FMU keeps them
                self._out = out
        self._dirty = False

    def reader(self, names: Sequence[str]) -> Callable[[], list]:
        if all(n in self._out_index for n in names):
            pick = picker([self._out_index[n] for n in names])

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


