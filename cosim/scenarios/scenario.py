"""Scenario files (TOML): what to simulate, checked strictly before anything runs.

A scenario names the structure, the damper (model and preset), the controller strategy and its
parameters, the ground motion, the communication step, the duration, the coupling order and
the outputs. Unknown keys, wrong types and out-of-range values are errors naming the file and
the key (``ScenarioError``). Every section and key is optional: the defaults are the default
benchmark (DESIGN.md section 3): the Dyke et al. (1996) 3-story frame, the Spencer et al. (1997)
damper, the adaptive controller, El Centro 1940 NS compressed five times in time, 1 ms steps.

Example (all keys, with their defaults)::

    [simulation]
    step_s = 0.001              # communication step
    duration_s = 0.0            # 0: the length of the ground motion
    order = "gauss-seidel"      # or "jacobi" (one step of delay on the voltage)
    backend = "fmu"             # or "direct" (same physics in-process, no FMI), or "compiled"
                                # (the whole closed loop in C: bit-identical to "direct")
    decimation = 1              # record every n-th step
    outputs = []                # "instance.variable" names; empty: every output

    [structure]
    stories = 3                 # N, the floors (lateral degrees of freedom, bottom to top)
                                # then at most one way to give the building (none: the default
                                # for N, for 3 the Dyke et al. (1996) published matrices):
    masses_kg = []              # (a) a shear frame: story values (missing ones: the defaults)
    stiffnesses_N_per_m = []
    damping_N_s_per_m = []
    mass_matrix_kg = []         # (b) the matrices, N lists of N numbers each [kg, N/m, N s/m]
    stiffness_matrix_N_per_m = []
    damping_matrix_N_s_per_m = []
    matrices_file = ""          # (c) a file holding them, relative to the scenario file: .toml with a
                                # [structure] table of the (b) keys, or .npz with arrays M, K, C
    rayleigh_damping_ratio = 0.0  # (b), (c): C = a0 M + a1 K with this ratio in the two modes
    rayleigh_modes = []         #   [i, j] (1-based) instead of the damping matrix
    opensees_script = ""        # (d) an openseespy model script (docs/opensees.md), relative to the
                                # scenario file: the structure is that OpenSees model (linear or
                                # not), backends fmu and direct; stories = len(FLOOR_NODES)
    opensees_substeps = 1       # (d): analysis steps per communication step
    [structure.opensees_parameters]  # (d): the script's PARAMETERS, name = a number or a list of
                                # numbers (only names the script reads): yield_drift_m = [...]

    [damper]
    enabled = true              # false: the uncontrolled structure (no damper, no controller)
    stories = [1]               # the stories with a damper (story j: between floor j-1 and floor j)
    preset = "spencer1997"      # "spencer1997" (Bouc-Wen), "lugre_fit_spencer" or "seed" (LuGre)
    v_max_V = 2.25
    parameters_file = ""        # a TOML file with a [damper] section (e.g. the damper.toml of
                                # mr-cosim identify), relative to the scenario file: its keys are
                                # taken first, this section's keys override them
    [damper.parameters]         # optional overrides, MRDamper.fmu names: "boucwen.c0a" = 2100.0
                                # [damper.story_parameters."3"]: overrides for the damper of story 3
                                # only (over [damper.parameters]), one table per story

    [controller]
    strategy = "adaptive"       # "passive", "adaptive", "clipped-optimal", "lyapunov",
                                # "decentralized-bang-bang", "maximum-energy-dissipation",
                                # "modulated-homogeneous-friction" (fmus/controller/README.md)
    passive_voltage_V = 1.0
    parameters_file = ""        # a TOML file with a [controller] section (e.g. controller_initial.toml
                                # of mr-cosim identify), as for [damper]
    [controller.parameters]     # optional overrides, MRController.fmu names: "reference.zeta" = 0.5
                                # [controller.story_parameters."3"]: for the controller of story 3's damper

    [ground_motion]
    source = "elcentro"         # "elcentro", "elcentro-peer", "elcentro-usgs", the shipped PEER records "taft1952",
                                # "lomaprieta1989", "chichi1999", "northridge1994", "at2", "csv",
                                # "band-limited", "kanai-tajimi", "rezaeian-dk" (the stochastic
                                # earthquake model of Rezaeian & Der Kiureghian 2008/2010)
    path = ""                   # for "at2" / "csv" (relative to the scenario file)
    units = "g"                 # for "csv": "g", "m/s2", "cm/s2"
    time_scale = 0.2            # 0.2 = compressed five times (the benchmark's time scaling); records
                                # and "rezaeian-dk"
    pga_g = 0.0                 # records and "rezaeian-dk": > 0 scales the motion to this peak [g]
                                # first; 0: as recorded / generated
    amplitude_scale = 1.0       # times this
    duration_s = 30.0           # random motions ("rezaeian-dk": before time_scale)
    dt_s = 0.001                # random motions: sample step ("rezaeian-dk": before time_scale)
    f_low_hz = 0.5              # band-limited
    f_high_hz = 30.0
    rms_m_per_s2 = 1.0          # random motions
    seed = 1
    omega_g_rad_per_s = 94.2    # Kanai-Tajimi ground frequency (15 Hz: the compressed record's band)
    zeta_g = 0.6
    arias_m_per_s = 1.0         # "rezaeian-dk" (before time_scale): Arias intensity of the envelope
    d5_95_s = 15.0              #   5-95 % significant duration
    t_mid_s = 10.0              #   time of 45 % of the Arias intensity
    f_mid_hz = 5.0              #   filter frequency at t_mid
    f_slope_hz_per_s = -0.1     #   its rate of change
    zeta_f = 0.3                #   filter damping ratio, in (0, 1)
    f_c_hz = 0.2                #   high-pass corner (baseline correction); 0: none
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

import numpy as np

from fmus.constants import DEFAULT_STEP_S
from fmus.controller.mr_controller_laws import STRATEGIES
from fmus.damper.mr_damper_models import V_MAX_SPENCER_V

from . import ground_motions as gm
from . import strict_toml
from . import stochastic_motions as stm
from ..master import BACKENDS, ORDERS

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


_SECTIONS = {"simulation": Simulation, "structure": Structure, "damper": Damper, "controller": Controller,
             "ground_motion": GroundMotionSpec}


def _fail(where: str, key: str, value: Any, expected: str) -> ScenarioError:
    return strict_toml.fail(ScenarioError, where, key, value, expected)


#: the matrix keys of ``[structure]`` (mass, stiffness, damping), as in a matrices file
MATRIX_KEYS = ("mass_matrix_kg", "stiffness_matrix_N_per_m", "damping_matrix_N_s_per_m")
#: the shear-frame keys of ``[structure]``
SHEAR_FRAME_KEYS = ("masses_kg", "stiffnesses_N_per_m", "damping_N_s_per_m")
#: the arrays of a ``.npz`` matrices file
NPZ_ARRAYS = ("M", "K", "C")
#: keys whose values are lists of integers
_INTEGER_LISTS = ("stories", "rayleigh_modes")


def _matrix(where, key, value):
    """A list of lists of finite numbers as a tuple of tuples of floats (the shape is checked later)."""
    if not isinstance(value, list) or not all(isinstance(row, list) for row in value):
        raise _fail(where, key, value, "expected a matrix: a list of rows, each a list of numbers")
    for i, row in enumerate(value, start=1):
        if len(row) != len(value):
            raise _fail(where, f"{key}[{i}]", row, f"expected {len(value)} numbers (a square matrix: {len(value)} "
                        f"rows of {len(value)} numbers)")
        for j, v in enumerate(row, start=1):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _fail(where, f"{key}[{i},{j}]", v, "expected a finite number")
    return tuple(tuple(float(v) for v in row) for row in value)


def _typed(where, key, value, default):
    """Check ``value`` against the type of the field's default."""
    if key in MATRIX_KEYS:
        return _matrix(where, key, value)
    if key in _INTEGER_LISTS and isinstance(default, tuple):
        if not isinstance(value, list):
            raise _fail(where, key, value, "expected a list of integers")
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int):
                raise _fail(where, key, value, "expected a list of integers")
        return tuple(value)
    if key == "opensees_parameters":
        return _opensees_parameters(where, value)
    if key == "story_parameters":
        if not isinstance(value, dict):
            raise _fail(where, key, value, 'expected tables [story_parameters."j"] of name = value')
        return {story: _typed(where, f'story_parameters."{story}"', table, {}) for story, table in value.items()}
    if isinstance(default, bool):
        return strict_toml.boolean(ScenarioError, where, key, value)
    if isinstance(default, int):
        return strict_toml.integer(ScenarioError, where, key, value)
    if isinstance(default, float):
        return strict_toml.number(ScenarioError, where, key, value)
    if isinstance(default, str):
        return strict_toml.string(ScenarioError, where, key, value)
    if isinstance(default, tuple):
        if not isinstance(value, list):
            raise _fail(where, key, value, "expected a list")
        return tuple(value)
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise _fail(where, key, value, "expected a table of name = value")
        for k, v in value.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _fail(where, f"{key}.{k}", v, "expected a finite number")
        return dict(value)
    raise AssertionError(f"unhandled default type for {key}")  # pragma: no cover


def _opensees_parameters(where, value) -> dict:
    """``[structure.opensees_parameters]``: name -> a finite number or a non-empty list of them
    (a list as a tuple)."""
    if not isinstance(value, dict):
        raise _fail(where, "opensees_parameters", value, "expected a table of name = a number or a list of numbers")
    out = {}
    for name, v in value.items():
        items = v if isinstance(v, list) else [v]
        if not items or not all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)
                                for x in items):
            raise _fail(where, f"opensees_parameters.{name}", v, "expected a finite number or a non-empty list of "
                        "finite numbers")
        out[name] = tuple(float(x) for x in v) if isinstance(v, list) else float(v)
    return out


def _section(where: str, cls, table) -> Any:
    defaults = {f.name: (f.default if f.default is not dataclasses.MISSING else f.default_factory())
                for f in dataclasses.fields(cls)}
    strict_toml.check_keys(ScenarioError, where, table, defaults, name=cls.__name__)
    values = {}
    for key, value in table.items():
        values[key] = _typed(where, key, value, defaults[key])
    return cls(**values)


def _positive(where, key, value, strict=True):
    if not (value > 0 if strict else value >= 0):
        raise _fail(where, key, value, "must be > 0" if strict else "must be >= 0")


def validate(s: Scenario, origin: str = "scenario") -> Scenario:
    """Check ranges and cross-field rules; return ``s`` unchanged or raise ScenarioError.

    Parameters
    ----------
    s : Scenario
        The scenario.
    origin : str
        Where it came from (in messages).

    Returns
    -------
    Scenario
        ``s``.
    """
    sim = s.simulation
    w = f"{origin} [simulation]"
    _positive(w, "step_s", sim.step_s)
    if sim.step_s > 0.1:
        raise _fail(w, "step_s", sim.step_s, "must be <= 0.1 s (the structure's modes are above 5 Hz)")
    _positive(w, "duration_s", sim.duration_s, strict=False)
    if sim.order not in ORDERS:
        raise _fail(w, "order", sim.order, f"expected one of {list(ORDERS)}")
    if sim.backend not in BACKENDS:
        raise _fail(w, "backend", sim.backend, f"expected one of {list(BACKENDS)}")
    if sim.decimation < 1:
        raise _fail(w, "decimation", sim.decimation, "must be >= 1")
    for name in sim.outputs:
        if not isinstance(name, str) or "." not in name:
            raise _fail(w, "outputs", name, "expected names of the form 'instance.variable'")
    st = s.structure
    w = f"{origin} [structure]"
    if not 2 <= st.stories <= 50:
        raise _fail(w, "stories", st.stories, "must be between 2 and 50")
    ways = [name for name, given in (("the shear-frame keys", any(getattr(st, k) for k in SHEAR_FRAME_KEYS)),
                                     ("the matrices", any(getattr(st, k) for k in MATRIX_KEYS)),
                                     ("matrices_file", bool(st.matrices_file)),
                                     ("opensees_script", bool(st.opensees_script))) if given]
    if len(ways) > 1:
        raise ScenarioError(f"{w}: the building is given by {' and by '.join(ways)}: give it one way (the "
                            f"shear-frame keys {list(SHEAR_FRAME_KEYS)}, the matrices {list(MATRIX_KEYS)}, "
                            "matrices_file or opensees_script)")
    if st.opensees_substeps < 1:
        raise _fail(w, "opensees_substeps", st.opensees_substeps, "must be an integer >= 1")
    if st.opensees_substeps != 1 and not st.opensees_script:
        raise _fail(w, "opensees_substeps", st.opensees_substeps, "goes with opensees_script (an OpenSees model)")
    if st.opensees_parameters and not st.opensees_script:
        raise _fail(w, "opensees_parameters", dict(st.opensees_parameters), "goes with opensees_script (the "
                    "PARAMETERS of an OpenSees model script)")
    if ways == ["opensees_script"]:
        _check_opensees(s, w)
    rayleigh = bool(st.rayleigh_modes) or st.rayleigh_damping_ratio != 0.0
    if rayleigh and ways and ways[0] == "opensees_script":
        raise ScenarioError(f"{w}: rayleigh_damping_ratio, rayleigh_modes: an OpenSees model has its own damping "
                            "(rayleigh in the script)")
    if rayleigh and ways and ways[0] == "the shear-frame keys":
        raise ScenarioError(f"{w}: rayleigh_damping_ratio, rayleigh_modes: Rayleigh damping goes with the matrices "
                            "or a matrices_file, not with the shear-frame keys (give damping_N_s_per_m)")
    if rayleigh and not ways:
        raise ScenarioError(f"{w}: rayleigh_damping_ratio, rayleigh_modes: Rayleigh damping needs the mass and "
                            f"stiffness matrices ({MATRIX_KEYS[0]}, {MATRIX_KEYS[1]} or matrices_file)")
    if rayleigh and not st.rayleigh_modes:
        raise _fail(w, "rayleigh_modes", [], "expected [i, j], the two modes of rayleigh_damping_ratio")
    if rayleigh and st.damping_matrix_N_s_per_m:
        raise ScenarioError(f"{w}: damping_matrix_N_s_per_m and rayleigh_damping_ratio: give C one way")
    if ways == ["the matrices"]:
        for key in MATRIX_KEYS[:2] + (() if rayleigh else MATRIX_KEYS[2:]):
            if not getattr(st, key):
                raise _fail(w, key, [], "expected the matrix (with the matrices, give "
                            + ", ".join(MATRIX_KEYS[:2]) + " and " + MATRIX_KEYS[2]
                            + " or Rayleigh damping: rayleigh_damping_ratio with rayleigh_modes)")
    if ways == ["matrices_file"]:
        path = Path(s.base_dir) / st.matrices_file
        if path.suffix not in (".toml", ".npz"):
            raise _fail(w, "matrices_file", st.matrices_file, "expected a .toml or a .npz file")
        if not path.is_file():
            raise _fail(w, "matrices_file", st.matrices_file, f"no such file ({path})")
    for key in ("masses_kg", "stiffnesses_N_per_m", "damping_N_s_per_m"):
        values = getattr(st, key)
        if values and len(values) != st.stories:
            raise _fail(w, key, list(values), f"expected {st.stories} values (one per story) or none")
        for i, v in enumerate(values, start=1):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _fail(w, f"{key}[{i}]", v, "expected a finite number")
            if v < 0 or (v == 0 and key != "damping_N_s_per_m"):
                raise _fail(w, f"{key}[{i}]", v, "must be > 0" if key != "damping_N_s_per_m" else "must be >= 0")
    if ways and ways[0] not in ("the shear-frame keys", "opensees_script"):
        try:
            structure_matrices(s)
        except ValueError as exc:  # the matrix and file checks name the key (and the file) and the entry
            raise ScenarioError(f"{w}: {exc}") from None
    d = s.damper
    w = f"{origin} [damper]"
    if not d.stories:
        raise _fail(w, "stories", [], "expected at least one story (the stories with a damper)")
    seen = set()
    for j in d.stories:
        if not 1 <= j <= st.stories:
            raise _fail(w, "stories", list(d.stories), f"story {j} is not a story of the building: each must be in "
                        f"1..{st.stories} ([structure] stories = {st.stories})")
        if j in seen:
            raise _fail(w, "stories", list(d.stories), f"story {j} is listed twice: one damper per story")
        seen.add(j)
    for section, where in ((d, w), (s.controller, f"{origin} [controller]")):
        for story in section.story_parameters:
            if story not in {str(j) for j in d.stories}:
                raise ScenarioError(f'{where}: story_parameters."{story}": not a damper story; the damper stories '
                                    f"are {list(d.stories)} ([damper] stories)")
    from fmus.damper import mr_damper_models as dm

    if d.preset not in dm.PRESETS:
        raise _fail(w, "preset", d.preset, f"expected one of {sorted(dm.PRESETS)}")
    _positive(w, "v_max_V", d.v_max_V)
    c = s.controller
    w = f"{origin} [controller]"
    if c.strategy not in STRATEGIES:
        raise _fail(w, "strategy", c.strategy, f"expected one of {list(STRATEGIES)}")
    _positive(w, "passive_voltage_V", c.passive_voltage_V, strict=False)
    g = s.ground_motion
    w = f"{origin} [ground_motion]"
    if g.source not in SOURCES:
        raise _fail(w, "source", g.source, f"expected one of {list(SOURCES)}")
    if g.source in ("at2", "csv") and not g.path:
        raise _fail(w, "path", g.path, f"a file is needed for source = {g.source!r}")
    if g.units not in gm.UNIT_FACTORS_TO_M_PER_S2:
        raise _fail(w, "units", g.units, f"expected one of {sorted(gm.UNIT_FACTORS_TO_M_PER_S2)}")
    for key in ("time_scale", "amplitude_scale", "duration_s", "dt_s", "rms_m_per_s2", "omega_g_rad_per_s", "zeta_g"):
        _positive(w, key, getattr(g, key), strict=(key != "amplitude_scale"))
    _positive(w, "pga_g", g.pga_g, strict=False)
    if g.pga_g > 0 and g.source in NOISE_SOURCES:
        raise _fail(w, "pga_g", g.pga_g, f"scales a record; a random motion is scaled by rms_m_per_s2 "
                    f"(source = {g.source!r})")
    _positive(w, "f_low_hz", g.f_low_hz, strict=False)
    if not g.f_low_hz < g.f_high_hz:
        raise _fail(w, "f_high_hz", g.f_high_hz, f"must be > f_low_hz = {g.f_low_hz!r}")
    if g.source in STOCHASTIC_SOURCES:
        try:  # the model's own rules (ranges, D5-95 / t_mid, the record holding t_95, the filter frequency)
            stm.check_parameters(g.duration_s, g.dt_s, *(getattr(g, key) for key in STOCHASTIC_KEYS))
        except ValueError as exc:
            raise ScenarioError(f"{w}: {exc}") from None
    return s


def opensees_script_path(s: Scenario) -> Optional[Path]:
    """The scenario's OpenSees model script (``[structure] opensees_script`` relative to the
    scenario file), or None for a linear building.

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    Path or None
    """
    if not s.structure.opensees_script:
        return None
    return (Path(s.base_dir) / s.structure.opensees_script).resolve()


def automatic_backend(s: Scenario) -> str:
    """The backend of choice for ``s`` where none is asked for:
    :func:`cosim.master.backends.automatic` (``compiled`` where a C compiler can build the loop,
    else ``fmu``) where that backend runs the scenario's structure, else :func:`fastest_backend`
    (an OpenSees structure: ``direct``).

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    str
    """
    from ..master import backends

    name = backends.automatic(s.structure.stories)
    return name if backends.get(name).runs_any_structure or not s.structure.opensees_script else fastest_backend(s)


def fastest_backend(s: Scenario) -> str:
    """The fastest backend that runs ``s``: one that batches runs (``compiled``, the whole loop in
    C; without a C compiler the master falls back to ``direct``) where it runs the structure,
    else the in-process one (``direct``, for an OpenSees structure).

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    str
    """
    from ..master import backends

    able = [cls for cls in backends.BACKEND_TYPES.values() if cls.runs_any_structure or not s.structure.opensees_script]
    return next((cls for cls in able if cls.batches), next(cls for cls in able if not cls.runs_fmus)).name


def _check_opensees(s: Scenario, w: str) -> None:
    """``[structure] opensees_script``: a ``.py`` file that runs as a model of ``stories`` floors, on
    a backend that can run it. The script runs once here (cached), so that a broken one fails
    before anything runs."""
    st = s.structure
    path = opensees_script_path(s)
    if path.suffix != ".py":
        raise _fail(w, "opensees_script", st.opensees_script, "expected an openseespy script, a .py file")
    if not path.is_file():
        raise _fail(w, "opensees_script", st.opensees_script, f"no such file ({path})")
    from ..master import backends

    if not backends.get(s.simulation.backend).runs_any_structure:
        able = [name for name, cls in backends.BACKEND_TYPES.items() if cls.runs_any_structure]
        raise _fail(w, "opensees_script", st.opensees_script, f"runs on backend {' or '.join(map(repr, able))}, not "
                    f"{s.simulation.backend!r} (the compiled loop is the linear structure's exact step in C; an "
                    "OpenSees model is stepped by OpenSees)")
    from ..buildings import opensees as osb
    from fmus.structure.opensees_frame import OpenSeesParameterError

    try:
        osb.script_model(path, st.stories, st.opensees_parameters)
    except OpenSeesParameterError as exc:
        value = st.opensees_parameters[exc.name]
        raise _fail(w, f"opensees_parameters.{exc.name}", list(value) if isinstance(value, tuple) else value,
                    f"a name the script {path.name} reads ({', '.join(exc.reads) or 'none'})") from None
    except (ValueError, ImportError) as exc:
        raise ScenarioError(f"{w}: opensees_script = {st.opensees_script!r}: {exc}") from None


def read_spec_file(path, shipped: dict, error: type, what: str) -> tuple:
    """``(path, parsed TOML)`` of a spec file, or of a shipped one by name (``shipped``: name ->
    path); ``error(message)`` naming the file for a missing, unreadable or malformed one.
    Shared by scenarios, ensemble specs and study specs.

    Parameters
    ----------
    path : str or Path
        A file, or the name of a shipped one.
    shipped : dict
        Name -> path of the shipped files.
    error : type
        The exception class to raise (names the file).
    what : str
        What the file is, for messages.

    Returns
    -------
    tuple
        ``(path, parsed TOML)``.
    """
    p = Path(path)
    if not p.is_file() and p.suffix == "" and str(p) in shipped:
        p = shipped[str(p)]
    if not p.is_file():
        raise error(f"{p}: no such {what} (shipped {what}s: {', '.join(shipped)})")
    try:
        return p, tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not a UTF-8 text file ({exc.reason})") from None


def load_referenced(ref: str, base_dir: str) -> "Scenario":
    """The scenario a spec names: a path relative to the spec's folder, or a shipped name.

    Parameters
    ----------
    ref : str
        Path or shipped name.
    base_dir : str
        The spec's folder.

    Returns
    -------
    Scenario
    """
    path = Path(base_dir) / ref
    return load(path if path.is_file() else ref)


def shipped_files(folder: str) -> dict:
    """Name -> path of the TOML files shipped in ``cosim/data/<folder>``.

    Parameters
    ----------
    folder : str
        ``scenarios``, ``ensembles`` or ``studies``.

    Returns
    -------
    dict
        Name (the file's stem) -> path, sorted by name.
    """
    return {p.stem: p for p in sorted((Path(__file__).resolve().parents[1] / "data" / folder).glob("*.toml"))}


def shipped_scenarios() -> dict:
    """Name -> path of the scenarios shipped with the package (``cosim/data/scenarios``).

    Returns
    -------
    dict
        Name -> path.
    """
    return shipped_files("scenarios")


def load(path) -> Scenario:
    """Read and check a scenario file, or a shipped scenario by name (``default``,
    ``random``, ...); ScenarioError names the file and the key.

    Parameters
    ----------
    path : str or Path
        A file, or the name of a shipped scenario.

    Returns
    -------
    Scenario
    """
    path, data = read_spec_file(path, shipped_scenarios(), ScenarioError, "scenario file")
    return from_dict(data, origin=str(path), name=path.stem, base_dir=str(path.parent))


def _with_parameters_file(where: str, key: str, table, base_dir: str):
    """The ``[damper]`` or ``[controller]`` table with its ``parameters_file`` merged in: the file's
    ``[key]`` section first, the scenario's own keys over it (``parameters`` merged name by name)."""
    if not isinstance(table, dict) or not table.get("parameters_file"):
        return table
    ref = table["parameters_file"]
    if not isinstance(ref, str):
        raise _fail(where, "parameters_file", ref, "expected a string (a path relative to the scenario file)")
    path = Path(base_dir) / ref
    if not path.is_file():
        raise _fail(where, "parameters_file", ref, f"no such file ({path})")
    _, data = read_spec_file(path, {}, ScenarioError, "parameters file")
    file_where = f"{path} [{key}]"
    section = data.get(key)
    if not isinstance(section, dict):
        raise ScenarioError(f"{path}: no [{key}] section (a parameters file for [{key}] holds one, as "
                            f"mr-cosim identify writes it)")
    other = sorted(k for k in data if k != key)
    if other:
        raise ScenarioError(f"{path}: unexpected section(s) {other}; a parameters file for [{key}] holds [{key}] only")
    if "parameters_file" in section:
        raise ScenarioError(f"{file_where}: parameters_file: a parameters file cannot name another one")
    _section(file_where, _SECTIONS[key], section)  # the file's own keys, types named in the file
    merged = {**section, **table}
    merged["parameters"] = {**section.get("parameters", {}), **table.get("parameters", {})}
    if key == "damper":
        from fmus.damper import mr_damper_models as dm

        preset = merged.get("preset", Damper.preset)
        if preset in dm.PRESETS:
            prefix = "lugre." if dm.params_kind(dm.PRESETS[preset]) == "lugre" else "boucwen."
            wrong = sorted(n for n in merged["parameters"] if not n.startswith(prefix))
            if wrong:
                raise ScenarioError(f"{where}: preset {preset!r} (from {'the scenario' if 'preset' in table else path}) "
                                    f"selects the {prefix[:-1]} model, but parameters {wrong} (with those of {path}) "
                                    f"belong to another model")
    return merged


def from_dict(data: dict, origin: str = "scenario", name: str = "scenario", base_dir: str = ".") -> Scenario:
    """A checked scenario from the parsed TOML of a file.

    Parameters
    ----------
    data : dict
        The parsed TOML.
    origin : str
        Where it came from (in messages).
    name : str
        Name unless the data gives one.
    base_dir : str
        Folder that relative paths are relative to.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Naming the file, the key and the rule.
    """
    sections = {}
    for key, value in data.items():
        if key == "name":
            if not isinstance(value, str):
                raise _fail(origin, "name", value, "expected a string")
            name = value
            continue
        if key not in _SECTIONS:
            raise ScenarioError(f"{origin}: unknown section [{key}]; expected one of {sorted(_SECTIONS)} or 'name'")
        if key in ("damper", "controller"):
            value = _with_parameters_file(f"{origin} [{key}]", key, value, base_dir)
        sections[key] = _section(f"{origin} [{key}]", _SECTIONS[key], value)
    return validate(Scenario(name=name, base_dir=base_dir, **sections), origin)


def ground_motion(s: Scenario) -> gm.GroundMotion:
    """The scenario's ground motion, scaled. A random motion is generated once per distinct
    ``[ground_motion]`` table and kept (GroundMotion is frozen): a study runs each motion for
    many strategies and parameter sets.

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    GroundMotion
    """
    g = s.ground_motion
    if g.source in NOISE_SOURCES:
        return _random_motion(g)
    if g.source in STOCHASTIC_SOURCES:
        record = _random_motion(g)
    elif g.source == "elcentro":
        record = gm.elcentro("chopra")
    elif g.source == "elcentro-peer":
        record = gm.elcentro("peer")
    elif g.source == "elcentro-usgs":
        record = gm.elcentro("usgs")
    elif g.source in gm.RECORDS:
        record = gm.record(g.source)
    elif g.source == "at2":
        record = gm.read_at2(Path(s.base_dir) / g.path)
    elif g.source == "csv":
        record = gm.read_csv(Path(s.base_dir) / g.path, units=g.units)
    factor = g.amplitude_scale
    if g.pga_g > 0:
        factor *= g.pga_g * gm.STANDARD_GRAVITY_M_PER_S2 / record.pga_m_per_s2
    return record.scaled(time_scale=g.time_scale, amplitude_scale=factor)


@functools.lru_cache(maxsize=256)
def _random_motion(g: GroundMotionSpec) -> gm.GroundMotion:
    if g.source in STOCHASTIC_SOURCES:  # scaled and compressed by the caller, like a record
        m = stm.rezaeian_der_kiureghian(g.duration_s, g.dt_s, *(getattr(g, key) for key in STOCHASTIC_KEYS),
                                        g.seed)
    elif g.source == "band-limited":
        m = gm.band_limited_white_noise(g.duration_s, g.dt_s, g.f_low_hz, g.f_high_hz,
                                        g.rms_m_per_s2 * g.amplitude_scale, g.seed)
    else:
        m = gm.kanai_tajimi(g.duration_s, g.dt_s, g.omega_g_rad_per_s, g.zeta_g,
                            g.rms_m_per_s2 * g.amplitude_scale, g.seed)
    if isinstance(m.accel_m_per_s2, np.ndarray):
        m.accel_m_per_s2.flags.writeable = False  # shared by every caller: read-only
    return m


def fmu_parameters(s: Scenario) -> dict:
    """Parameters of the structure and of one damper and its controller, with ShearFrame.fmu /
    MRDamper.fmu / MRController.fmu names: what every damper story shares (``[damper]``,
    ``[damper.parameters]``, ``[controller]``, ``[controller.parameters]``).
    :func:`cosim.studies.experiments.instance_parameters` gives each damper story its instances' own,
    with the story's overrides and the controller's story and nominal model.

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    dict
        Instance -> {FMU parameter name: value}.
    """
    from fmus.damper import mr_damper_fmu as damper_fmu
    from fmus.damper import mr_damper_models as dm

    from fmus.structure import shear_frame_fmu as structure_fmu

    st = s.structure
    structure = {}
    if any(getattr(st, k) for k in SHEAR_FRAME_KEYS + MATRIX_KEYS) or st.matrices_file:
        structure = structure_fmu.matrix_parameters(structure_matrices(s))
    elif st.opensees_script:  # OpenSeesStructure.fmu: the model is its script
        structure = {"substeps": st.opensees_substeps}
    params = {"structure": structure}
    if not s.damper.enabled:
        return params
    preset = dm.PRESETS[s.damper.preset]
    values = dm.params_to_dict(preset)
    if dm.params_kind(preset) == "lugre":
        damper = {"model": damper_fmu.MODEL_LUGRE}
        damper.update({name: values[f] for name, f, _, _ in damper_fmu.LUGRE_PARAMETERS})
    else:
        damper = {"model": damper_fmu.MODEL_BOUC_WEN}
        damper.update({name: values[f] for name, f, _, _ in damper_fmu.BOUC_WEN_PARAMETERS})
    damper["v_max"] = s.damper.v_max_V
    damper.update(s.damper.parameters)
    params["damper"] = damper
    controller = {"strategy": STRATEGIES[s.controller.strategy], "passive_voltage": s.controller.passive_voltage_V,
                  "v_max": s.damper.v_max_V}
    controller.update(s.controller.parameters)
    params["controller"] = controller
    return params


def _matrices_file(path: Path) -> dict:
    """The matrix keys -> arrays of a matrices file (``.toml`` ``[structure]`` table or ``.npz``);
    ValueError naming the file and what is wrong."""
    if path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {name: np.array(data[name]) for name in data.files}
        except (OSError, ValueError, EOFError) as exc:
            raise ValueError(f"matrices_file {path}: not a readable .npz file ({exc})") from None
        unknown = sorted(set(arrays) - set(NPZ_ARRAYS))
        if unknown or not {"M", "K"} <= set(arrays):
            raise ValueError(f"matrices_file {path}: holds arrays {sorted(arrays)}; expected M and K (and C unless "
                             "Rayleigh damping is given)")
        return {key: arrays[name] for key, name in zip(MATRIX_KEYS, NPZ_ARRAYS) if name in arrays}
    _, data = read_spec_file(path, {}, ValueError, "matrices file")
    table = data.get("structure")
    if not isinstance(table, dict) or sorted(data) != ["structure"]:
        raise ValueError(f"matrices_file {path}: expected one [structure] table holding {list(MATRIX_KEYS)}")
    where = f"matrices_file {path} [structure]"
    unknown = sorted(set(table) - set(MATRIX_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}; expected {list(MATRIX_KEYS)}")
    for key in MATRIX_KEYS[:2]:
        if key not in table:
            raise ValueError(f"{where}: {key} missing")
    return {key: np.array(_matrix(where, key, value)) for key, value in table.items()}


def structure_matrices(s: Scenario):
    """The scenario's building (:class:`~fmus.structure.shear_frame_models.BuildingMatrices`).

    The shear-frame keys (missing ones: the default story values of ``default_params``),
    the matrices, or the matrices file (relative to ``s.base_dir``), with C or Rayleigh damping;
    the linear floor model of the OpenSees script (its initial state, condensed onto the floors:
    :func:`cosim.buildings.opensees.script_model`), or
    none of them: the default building for ``stories`` (``default_matrices``: for 3 stories the
    Dyke et al. (1996) published matrices).

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    BuildingMatrices

    Raises
    ------
    ValueError
        Naming the key (and the file) and the offending entry or eigenvalue.
    """
    from fmus.structure import shear_frame_models as sfm

    st = s.structure
    if st.opensees_script:
        from ..buildings import opensees as osb

        fm = osb.script_model(opensees_script_path(s), st.stories, st.opensees_parameters).matrices
        return sfm.BuildingMatrices(fm.M, fm.K, fm.C)
    if st.matrices_file:
        path = Path(s.base_dir) / st.matrices_file
        try:
            return _building(st, _matrices_file(path), NPZ_ARRAYS if path.suffix == ".npz" else MATRIX_KEYS)
        except ValueError as exc:
            text = str(exc)
            raise ValueError(text if text.startswith("matrices_file ") else f"matrices_file {path}: {text}") from None
    return _building(st, None, MATRIX_KEYS)


def _building(st: Structure, given, names):
    from fmus.structure import shear_frame_models as sfm

    n = st.stories
    if any(getattr(st, k) for k in SHEAR_FRAME_KEYS):
        d = sfm.default_params(n)
        return sfm.BuildingMatrices.from_shear_frame(sfm.ShearFrameParams(
            st.masses_kg or d.masses_kg, st.stiffnesses_N_per_m or d.stiffnesses_N_per_m,
            st.damping_N_s_per_m or d.damping_N_s_per_m))
    if given is None and st.mass_matrix_kg:
        given = {key: np.array(getattr(st, key)) for key in MATRIX_KEYS if getattr(st, key)}
    elif given is None:
        return sfm.default_matrices(n)
    m = given[MATRIX_KEYS[0]]
    if m.ndim != 2 or m.shape != (n, n):
        raise ValueError(f"{names[0]}: {' x '.join(str(v) for v in m.shape)}: must be {n} x {n} (stories = {n})")
    rayleigh = bool(st.rayleigh_modes) or st.rayleigh_damping_ratio != 0.0
    if rayleigh:
        if MATRIX_KEYS[2] in given:
            raise ValueError(f"{names[2]} and rayleigh_damping_ratio: give C one way")
        return sfm.BuildingMatrices.with_rayleigh_damping(m, given[MATRIX_KEYS[1]], st.rayleigh_damping_ratio,
                                                          tuple(st.rayleigh_modes), names)
    if MATRIX_KEYS[2] not in given:
        raise ValueError(f"{names[2]}: missing; give the damping matrix or Rayleigh damping (rayleigh_damping_ratio "
                         "with rayleigh_modes in the scenario)")
    return sfm.BuildingMatrices(m, given[MATRIX_KEYS[1]], given[MATRIX_KEYS[2]], names)


def check_parameter_names(s: Scenario, fmu_variables: dict) -> None:
    """Every override must name a parameter of the FMU: a typo is an error, not ignored.

    ``fmu_variables``: {instance: set of parameter names} (from the model descriptions).

    Parameters
    ----------
    s : Scenario
        The scenario.
    fmu_variables : dict
        Instance -> the names of its FMU's parameters.

    Raises
    ------
    ScenarioError
        Naming the section and the unknown name.
    """
    tables = [("damper", "parameters", s.damper.parameters), ("controller", "parameters", s.controller.parameters)]
    tables += [("damper", f'story_parameters."{j}"', t) for j, t in s.damper.story_parameters.items()]
    tables += [("controller", f'story_parameters."{j}"', t) for j, t in s.controller.story_parameters.items()]
    for instance, table, section in tables:
        known = fmu_variables.get(instance, set())
        for name in section:
            if name not in known:
                close = sorted(n for n in known if n.split(".")[-1] == name.split(".")[-1])
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ScenarioError(f"[{instance}.{table}]: unknown parameter {name!r}{hint}")
