"""ShearFrame FMU: wiring only; the physics is ``shear_frame_models``.

An N-floor linear building (DESIGN.md eq. (8) with full M, K, C matrices) with a damper force
input per story. The model name stays ``ShearFrame`` (a shear frame is one way to write the
matrices). N is fixed when the FMU is built (``mr-cosim build --stories N``, default 3) and read
from ``resources/build_options.json``.
"""

import functools

from pythonfmu import Fmi2Slave

from fmus import fmu_support as fmi
from fmus.structure import shear_frame_models as sfm
from fmus.structure.structure_outputs import StructureOutputs

#: (FMU parameter base name, unit, what, attribute of BuildingMatrices)
MATRIX_PARAMETERS = (("mass_matrix", "kg", "Mass matrix", "M"),
                     ("stiffness_matrix", "N/m", "Stiffness matrix", "K"),
                     ("damping_matrix", "N.s/m", "Damping matrix", "C"))


def matrix_parameter_names(base: str, n_stories: int) -> list:
    """``base[i,j]`` for i, j = 1..N, row by row (the FMU's order).

    Parameters
    ----------
    base : str
        ``mass_matrix``, ``stiffness_matrix`` or ``damping_matrix``.
    n_stories : int
        Floors N.

    Returns
    -------
    list of str
    """
    return [f"{base}[{i},{j}]" for i in range(1, n_stories + 1) for j in range(1, n_stories + 1)]


def matrix_parameters(matrices) -> dict:
    """The FMU parameters ``mass_matrix[i,j]``, ``stiffness_matrix[i,j]``, ``damping_matrix[i,j]``
    of a building.

    Parameters
    ----------
    matrices : BuildingMatrices or ShearFrameParams
        The building.

    Returns
    -------
    dict
        FMU parameter name -> value (Python floats).
    """
    b = sfm.as_matrices(matrices)
    n = b.n_stories
    out = {}
    for base, _, _, attr in MATRIX_PARAMETERS:
        a = getattr(b, attr)
        for i in range(n):
            for j in range(n):
                out[f"{base}[{i + 1},{j + 1}]"] = float(a[i, j])
    return out


def variable_table(n_stories: int) -> list:
    """The FMU's variables, in value-reference order (the one place each is described).

    Parameters
    ----------
    n_stories : int
        Stories of the FMU.

    Returns
    -------
    list of VarSpec
    """
    return list(_variable_table(n_stories))


@functools.lru_cache(maxsize=None)
def _variable_table(n_stories: int) -> tuple:
    """:func:`variable_table`, built once (per number of stories) and shared: VarSpec is frozen."""
    defaults = sfm.default_matrices(n_stories)
    source = ("Dyke et al. (1996) published matrices" if n_stories == 3
              else "uniform shear frame with the Dyke et al. (1996) upper-story values")
    V = fmi.VarSpec
    floors = range(1, n_stories + 1)
    forces = tuple(f"damper_force[{i}]" for i in floors)
    table = [V("ground_acceleration", "input", "m/s2", "Ground acceleration xg'' (held over the step)")]
    table += [V(f"damper_force[{j}]", "input", "N",
                f"Force of the damper in story {j} (between floor {j - 1} and floor {j}; floor 0 = ground), positive "
                f"when it resists a positive drift velocity of story {j}; 0 where there is no damper")
              for j in floors]
    for base, unit, what, attr in MATRIX_PARAMETERS:
        a = getattr(defaults, attr)
        kind = "positive definite" if attr == "M" else "positive semi-definite"
        for i in floors:
            for j in floors:
                # a diagonal entry of a positive definite matrix is > 0: declared as its range
                bound = {"min": 0.0, "min_exclusive": True} if i == j and attr == "M" else {}
                table.append(V(f"{base}[{i},{j}]", "parameter", unit,
                               f"{what}, row {i} (floor {i}), column {j} (floor {j}); default: {source}",
                               float(a[i - 1, j - 1]), rule=f"an entry of a symmetric, {kind} matrix", **bound))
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
                f"Inter-story drift velocity of story {i}: velocity[{i}] - velocity[{i - 1}] (floor 0 = ground)")
              for i in floors]
    return tuple(table)


class ShearFrame(StructureOutputs, Fmi2Slave):
    """N-floor linear building, exact zero-order-hold update (matrix exponential per step size)."""

    author = fmi.AUTHOR
    description = ("N-floor linear building (M x'' + C x' + K x = Gamma f - M 1 xg''), a damper force input per "
                   "story; exact discretisation for inputs held over the communication step")
    version = fmi.VERSION
    license = fmi.LICENSE

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        options = fmi.read_build_options(kwargs.get("resources"))
        self.n_stories = int(options.get("n_stories", 3))
        n = self.n_stories
        self.table = variable_table(n)
        # outputs [x, x', xa'', drift, drift velocity] (sfm.output_names order): StructureOutputs
        self.w = fmi.Wiring(self, self.table, **self._output_wiring(self.table))
        w = self.w
        self._in = w.indices(["ground_acceleration"] + [f"damper_force[{j}]" for j in range(1, n + 1)])
        self._par = [w.indices(matrix_parameter_names(base, n)) for base, _, _, _ in MATRIX_PARAMETERS]
        self._bind_outputs()

    # -- FMI ------------------------------------------------------------------------------------
    def exit_initialization_mode(self):
        def build():
            v = self.w.values
            n = self.n_stories
            mats = [[[v[idx[i * n + j]] for j in range(n)] for i in range(n)] for idx in self._par]
            self.frame = sfm.ShearFrame(sfm.BuildingMatrices(*mats))

        self.w.initialize(build)

    def do_step(self, current_time, step_size):
        w = self.w
        msg = w.step_rejection(step_size, self._in)
        if msg:
            return w.discard(msg)
        v = w.values

        def step():
            self.frame.step(v[self._in[0]], [v[i] for i in self._in[1:]], step_size)
            w.inputs_changed = True  # outputs are refreshed on the next get

        return w.guarded(f"step at t = {current_time!r} s", step)

    def _get_fmu_state(self):
        return self.w.get_state(self.frame.get_state() if self.frame is not None else ())

    def _set_fmu_state(self, state):
        self.w.restore(state, lambda hidden: self.frame is not None and self.frame.set_state(hidden))

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        return fmi.finish_model_description(root, self.table, fmi.DEFAULT_STEP_S)
