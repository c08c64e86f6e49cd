"""The scenario's data (:class:`Scenario` and its sections, with their defaults and units),
its error (:class:`ScenarioError`) and the names its checks share; the checks and the loading are
:mod:`cosim.scenarios.scenario`, what a scenario gives a run :mod:`cosim.scenarios.scenario_inputs`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from fmus.constants import DEFAULT_STEP_S
from fmus.damper.mr_damper_models import V_MAX_SPENCER_V

from . import ground_motions as gm
from . import strict_toml

#: the seeded noise sources: scaled by ``rms_m_per_s2``, on their own time scale
NOISE_SOURCES = ("band-limited", "kanai-tajimi")
#: the seeded earthquake model (Rezaeian & Der Kiureghian): scaled and compressed like a record
STOCHASTIC_SOURCES = ("rezaeian-dk",)
SOURCES = (("elcentro", "elcentro-peer", "elcentro-usgs") + tuple(gm.RECORDS) + ("at2", "csv") + NOISE_SOURCES
           + STOCHASTIC_SOURCES)
#: the ``[ground_motion]`` keys of the stochastic earthquake model, in its argument order
STOCHASTIC_KEYS = ("arias_m_per_s", "d5_95_s", "t_mid_s", "f_mid_hz", "f_slope_hz_per_s", "zeta_f", "f_c_hz")


class ScenarioError(ValueError):
    """A scenario that cannot run: names the file, the key, the value and what was expected."""


@dataclass(frozen=True)
class Simulation:
    """The ``[simulation]`` section.

    Attributes
    ----------
    step_s : float
        Communication step [s].
    duration_s : float
        0: the length of the ground motion.
    order : str
        A key of ``ORDERS``.
    backend : str
        A key of ``BACKENDS``.
    decimation : int
        Record every n-th step.
    outputs : tuple of str
        Recorded ``instance.variable`` names; empty: every output.
    """
    step_s: float = DEFAULT_STEP_S
    duration_s: float = 0.0
    order: str = "gauss-seidel"
    backend: str = "fmu"
    decimation: int = 1
    outputs: tuple = ()


@dataclass(frozen=True)
class Structure:
    """The ``[structure]`` section.

    At most one way to give the building: the shear-frame keys, the matrices, or a matrices
    file (none: the default building for ``stories``, :func:`structure_matrices`).

    Attributes
    ----------
    stories : int
        Number of stories N (floors).
    masses_kg, stiffnesses_N_per_m, damping_N_s_per_m : tuple of float
        A shear frame: per story; a missing key takes the default story values.
    mass_matrix_kg, stiffness_matrix_N_per_m, damping_matrix_N_s_per_m : tuple of tuple of float
        The matrices of the floor degrees of freedom (N rows of N numbers).
    matrices_file : str
        A ``.toml`` file with a ``[structure]`` table of the matrix keys, or a ``.npz`` file with
        arrays ``M``, ``K``, ``C``, relative to the scenario file.
    rayleigh_damping_ratio : float
        With the matrices: Rayleigh damping of this ratio in ``rayleigh_modes`` instead of C.
    rayleigh_modes : tuple of int
        ``(i, j)``, 1-based mode numbers; empty: no Rayleigh damping.
    opensees_script : str
        An openseespy model script (docs/opensees.md), relative to the scenario file: the
        structure is that model (``OpenSeesStructure``); empty: a linear building.
    opensees_substeps : int
        With ``opensees_script``: OpenSees analysis steps per communication step.
    opensees_parameters : dict
        With ``opensees_script``: the script's ``PARAMETERS``, name -> a number or a tuple of
        numbers (each a name the script reads).
    """
    stories: int = 3
    masses_kg: tuple = ()
    stiffnesses_N_per_m: tuple = ()
    damping_N_s_per_m: tuple = ()
    mass_matrix_kg: tuple = ()
    stiffness_matrix_N_per_m: tuple = ()
    damping_matrix_N_s_per_m: tuple = ()
    matrices_file: str = ""
    rayleigh_damping_ratio: float = 0.0
    rayleigh_modes: tuple = ()
    opensees_script: str = ""
    opensees_substeps: int = 1
    opensees_parameters: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Damper:
    """The ``[damper]`` section.

    Attributes
    ----------
    enabled : bool
        False: the uncontrolled structure.
    stories : tuple of int
        The stories with a damper (distinct, in 1..N); story j: between floor j-1 and floor j.
    preset : str
        A key of ``mr_damper_models.PRESETS``.
    v_max_V : float
        Maximum voltage [V].
    parameters : dict
        MRDamper.fmu parameters by FMU name.
    parameters_file : str
        A TOML file with a ``[damper]`` section (e.g. the ``damper.toml`` of ``mr-cosim
        identify``), relative to the scenario file, merged under this section's own keys.
    story_parameters : dict
        Story (a string, ``"3"``) -> MRDamper.fmu parameters of that story's damper, over
        ``parameters``.
    """
    enabled: bool = True
    stories: tuple = (1,)
    preset: str = "spencer1997"
    v_max_V: float = V_MAX_SPENCER_V
    parameters: dict = field(default_factory=dict)
    parameters_file: str = ""
    story_parameters: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Controller:
    """The ``[controller]`` section.

    Attributes
    ----------
    strategy : str
        A key of :data:`STRATEGIES`.
    passive_voltage_V : float
        Voltage of the passive strategy [V].
    parameters : dict
        MRController.fmu parameters by FMU name.
    parameters_file : str
        A TOML file with a ``[controller]`` section (e.g. the ``controller_initial.toml`` of
        ``mr-cosim identify``), relative to the scenario file, merged under this section's own keys.
    story_parameters : dict
        Story (a string, ``"3"``) -> MRController.fmu parameters of the controller of that story's
        damper, over ``parameters``.
    """
    strategy: str = "adaptive"
    passive_voltage_V: float = 1.0
    parameters: dict = field(default_factory=dict)
    parameters_file: str = ""
    story_parameters: dict = field(default_factory=dict)


@dataclass(frozen=True)
class GroundMotionSpec:
    """The ``[ground_motion]`` section (keys and defaults in the module docstring).

    Attributes
    ----------
    source : str
        A key of :data:`SOURCES`.
    path, units : str
        File and its units (``at2``, ``csv``).
    time_scale, pga_g, amplitude_scale : float
        Scaling of records.
    duration_s, dt_s, f_low_hz, f_high_hz, rms_m_per_s2 : float
        Random motions.
    seed : int
        Random motions.
    omega_g_rad_per_s, zeta_g : float
        Kanai-Tajimi filter.
    arias_m_per_s, d5_95_s, t_mid_s, f_mid_hz, f_slope_hz_per_s, zeta_f, f_c_hz : float
        The Rezaeian & Der Kiureghian model (:func:`cosim.scenarios.stochastic_motions.rezaeian_der_kiureghian`).
    """
    source: str = "elcentro"
    path: str = ""
    units: str = "g"
    time_scale: float = 0.2
    pga_g: float = 0.0
    amplitude_scale: float = 1.0
    duration_s: float = 30.0
    dt_s: float = 1e-3
    f_low_hz: float = 0.5
    f_high_hz: float = 30.0
    rms_m_per_s2: float = 1.0
    seed: int = 1
    omega_g_rad_per_s: float = 2 * math.pi * 15.0
    zeta_g: float = 0.6
    arias_m_per_s: float = 1.0
    d5_95_s: float = 15.0
    t_mid_s: float = 10.0
    f_mid_hz: float = 5.0
    f_slope_hz_per_s: float = -0.1
    zeta_f: float = 0.3
    f_c_hz: float = 0.2


@dataclass(frozen=True)
class Scenario:
    """A whole scenario: one section per table of the file.

    Attributes
    ----------
    name : str
        The scenario's name.
    simulation, structure, damper, controller, ground_motion
        The sections.
    base_dir : str
        Folder that relative paths are relative to.
    """
    name: str = "default"
    simulation: Simulation = Simulation()
    structure: Structure = Structure()
    damper: Damper = Damper()
    controller: Controller = Controller()
    ground_motion: GroundMotionSpec = GroundMotionSpec()
    base_dir: str = "."

    def replace(self, **sections) -> "Scenario":
        """A copy with sections replaced; keyword values may be dicts of field changes.

        Returns
        -------
        Scenario
        """
        changes = {}
        for name, value in sections.items():
            current = getattr(self, name)
            changes[name] = dataclasses.replace(current, **value) if isinstance(value, dict) else value
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The scenario as nested dicts (for the JSON records; ``base_dir`` left out).

        Returns
        -------
        dict
        """
        d = dataclasses.asdict(self)
        d.pop("base_dir")
        return d


def fail(where: str, key: str, value: Any, expected: str) -> ScenarioError:
    """The :class:`ScenarioError` of a bad value (:func:`cosim.scenarios.strict_toml.fail`).

    Parameters
    ----------
    where : str
        The file and its table.
    key : str
        The key.
    value : object
        The value given.
    expected : str
        The rule.

    Returns
    -------
    ScenarioError
    """
    return strict_toml.fail(ScenarioError, where, key, value, expected)


#: the matrix keys of ``[structure]`` (mass, stiffness, damping), as in a matrices file
MATRIX_KEYS = ("mass_matrix_kg", "stiffness_matrix_N_per_m", "damping_matrix_N_s_per_m")
#: the shear-frame keys of ``[structure]``
SHEAR_FRAME_KEYS = ("masses_kg", "stiffnesses_N_per_m", "damping_N_s_per_m")
#: the arrays of a ``.npz`` matrices file
NPZ_ARRAYS = ("M", "K", "C")
def checked_matrix(where, key, value):
    """A list of lists of finite numbers as a tuple of tuples of floats (the shape is checked later).

    Parameters
    ----------
    where : str
        The file and its table.
    key : str
        The key.
    value : object
        The value given.

    Returns
    -------
    tuple of tuple of float
    """
    if not isinstance(value, list) or not all(isinstance(row, list) for row in value):
        raise fail(where, key, value, "expected a matrix: a list of rows, each a list of numbers")
    for i, row in enumerate(value, start=1):
        if len(row) != len(value):
            raise fail(where, f"{key}[{i}]", row, f"expected {len(value)} numbers (a square matrix: {len(value)} "
                        f"rows of {len(value)} numbers)")
        for j, v in enumerate(row, start=1):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise fail(where, f"{key}[{i},{j}]", v, "expected a finite number")
    return tuple(tuple(float(v) for v in row) for row in value)


