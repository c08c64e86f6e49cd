"""OpenSeesStructure FMU: wiring only; the physics is ``opensees_frame`` (an openseespy model script).

The model script and N are fixed when the FMU is built (``cosim.builds.build.build_opensees_fmu``): the
script is carried in the FMU's resources and named in ``resources/build_options.json``
(``opensees_script``), with the script's ``PARAMETERS`` (``opensees_parameters``, fixed when
built: a model with other parameters is another FMU). Variables are those of the linear structure FMU (issue 23 names):
inputs ``ground_acceleration``, ``damper_force[i]``; outputs ``displacement[i]``, ``velocity[i]``,
``absolute_acceleration[i]``, ``drift[i]``, ``drift_velocity[i]``. The FMU needs openseespy in the
host's Python (``pip install 'mr-cosim[opensees]'``); openseespy keeps one model per process, so
the FMU can be instantiated once per process, and it has no FMU state get/set.
"""

import functools
from pathlib import Path

from pythonfmu import Fmi2Slave

from fmus import fmu_support as fmi
from fmus.structure import opensees_frame as osf
from fmus.structure.structure_outputs import StructureOutputs


def variable_table(n_stories: int) -> list:
    """The FMU's variables, in value-reference order (the one place each is described).

    Parameters
    ----------
    n_stories : int
        Floors of the FMU's model.

    Returns
    -------
    list of VarSpec
    """
    return list(_variable_table(n_stories))


@functools.lru_cache(maxsize=None)
def _variable_table(n_stories: int) -> tuple:
    V = fmi.VarSpec
    floors = range(1, n_stories + 1)
    forces = tuple(f"damper_force[{i}]" for i in floors)
    table = [V("ground_acceleration", "input", "m/s2",
               "Ground acceleration xg'' (held over the step; uniform excitation in the lateral DOF)")]
    table += [V(f"damper_force[{i}]", "input", "N",
                f"Force of the damper in story {i} (between floor {i - 1} and floor {i}; 0 where none), positive "
                f"when it resists a positive drift velocity of story {i}") for i in floors]
    table.append(V("substeps", "parameter", "1",
                   "Analysis steps per communication step (an integer >= 1; the script's integrator, default "
                   "Newmark average acceleration)", 1, type="Integer", min=1))
    table += [V(f"displacement[{i}]", "output", "m", f"Displacement of floor {i} relative to the ground")
              for i in floors]
    table += [V(f"velocity[{i}]", "output", "m/s", f"Velocity of floor {i} relative to the ground")
              for i in floors]
    table += [V(f"absolute_acceleration[{i}]", "output", "m/s2",
                f"Absolute acceleration of floor {i} (relative acceleration + ground acceleration)",
                depends_on=forces) for i in floors]
    table += [V(f"drift[{i}]", "output", "m",
                f"Inter-story drift of story {i}: displacement[{i}] - displacement[{i - 1}] (floor 0 = ground)")
              for i in floors]
    table += [V(f"drift_velocity[{i}]", "output", "m/s",
                f"Drift velocity of story {i}: velocity[{i}] - velocity[{i - 1}] (floor 0 = ground)")
              for i in floors]
    return tuple(table)


class OpenSeesStructure(StructureOutputs, Fmi2Slave):
    """A user's OpenSees model (openseespy script in the resources) as the structure."""

    author = fmi.AUTHOR
    description = ("An openseespy model script as the structure: floors' responses to a held ground acceleration "
                   "and damper loads, advanced by OpenSees per communication step")
    version = fmi.VERSION
    license = fmi.LICENSE

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        resources = kwargs.get("resources")
        options = fmi.read_build_options(resources)
        self.n_stories = n = int(options.get("n_stories", 3))
        script = options.get("opensees_script", "")
        self.script = Path(resources) / script if resources and script else None
        self.parameters = dict(options.get("opensees_parameters", {}))
        self.table = variable_table(n)
        # outputs: StructureOutputs (osf.output_names order)
        self.w = fmi.Wiring(self, self.table, **self._output_wiring(self.table))
        self._in = self.w.indices(["ground_acceleration"] + [f"damper_force[{i}]" for i in range(1, n + 1)])
        self._bind_outputs()
        self._substeps = self.w.indices(["substeps"])[0]

    def _forces(self):
        v = self.w.values
        return [v[i] for i in self._in[1:]]

    def exit_initialization_mode(self):
        def build():
            if self.script is None or not self.script.is_file():
                raise ValueError(f"the model script {self.script} is not in the FMU's resources")
            try:
                self.frame = osf.OpenSeesFrame(self.script, substeps=self.w.values[self._substeps],
                                               parameters=self.parameters, n_stories=self.n_stories)
            except RuntimeError as exc:  # another OpenSees model in this process: a bad setup, one line
                raise ValueError(str(exc)) from None
            except ModuleNotFoundError as exc:
                raise ValueError(str(exc)) from None

        self.w.initialize(build)

    def do_step(self, current_time, step_size):
        w = self.w
        msg = w.step_rejection(step_size, self._in)
        if msg:
            return w.discard(msg)
        v = w.values
        try:
            self.frame.step(v[self._in[0]], self._forces(), step_size)
        except osf.OpenSeesStepError as exc:
            return w.discard(f"step at t = {current_time!r} s rejected: {exc}")
        except Exception as exc:  # noqa: BLE001 - the host must survive any failure
            return w.discard(f"step at t = {current_time!r} s failed: {type(exc).__name__}: {exc}")
        w.inputs_changed = True
        return True

    def terminate(self):
        if self.frame is not None:
            self.frame.close()

    def __del__(self):
        if getattr(self, "frame", None) is not None:
            self.frame.close()

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        return fmi.finish_model_description(root, self.table, fmi.DEFAULT_STEP_S)
