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
import math
from pathlib import Path
from typing import Any

from fmus.controller.mr_controller_laws import STRATEGIES

from . import ground_motions as gm
from . import strict_toml
from . import stochastic_motions as stm
from ..master import BACKENDS, ORDERS
from .scenario_model import (  # noqa: F401  (the scenario's data, named here as before)
    MATRIX_KEYS, NOISE_SOURCES, NPZ_ARRAYS, SHEAR_FRAME_KEYS, SOURCES, STOCHASTIC_KEYS, STOCHASTIC_SOURCES, Controller,
    Damper, GroundMotionSpec, Scenario, ScenarioError, Simulation, Structure, checked_matrix, fail)
from .scenario_inputs import (  # noqa: F401  (what a scenario gives a run, named here as before)
    automatic_backend, fastest_backend, fmu_parameters, ground_motion, opensees_script_path, structure_matrices)
from .strict_toml import read_spec_file  # noqa: F401  (shared by the ensemble and study specs)

_SECTIONS = {"simulation": Simulation, "structure": Structure, "damper": Damper, "controller": Controller,
             "ground_motion": GroundMotionSpec}


#: keys whose values are lists of integers
_INTEGER_LISTS = ("stories", "rayleigh_modes")


def _typed(where, key, value, default):
    """Check ``value`` against the type of the field's default."""
    if key in MATRIX_KEYS:
        return checked_matrix(where, key, value)
    if key in _INTEGER_LISTS and isinstance(default, tuple):
        if not isinstance(value, list):
            raise fail(where, key, value, "expected a list of integers")
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int):
                raise fail(where, key, value, "expected a list of integers")
        return tuple(value)
    if key == "opensees_parameters":
        return _opensees_parameters(where, value)
    if key == "story_parameters":
        if not isinstance(value, dict):
            raise fail(where, key, value, 'expected tables [story_parameters."j"] of name = value')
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
            raise fail(where, key, value, "expected a list")
        return tuple(value)
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise fail(where, key, value, "expected a table of name = value")
        for k, v in value.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise fail(where, f"{key}.{k}", v, "expected a finite number")
        return dict(value)
    raise AssertionError(f"unhandled default type for {key}")  # pragma: no cover


def _opensees_parameters(where, value) -> dict:
    """``[structure.opensees_parameters]``: name -> a finite number or a non-empty list of them
    (a list as a tuple)."""
    if not isinstance(value, dict):
        raise fail(where, "opensees_parameters", value, "expected a table of name = a number or a list of numbers")
    out = {}
    for name, v in value.items():
        items = v if isinstance(v, list) else [v]
        if not items or not all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)
                                for x in items):
            raise fail(where, f"opensees_parameters.{name}", v, "expected a finite number or a non-empty list of "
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
        raise fail(where, key, value, "must be > 0" if strict else "must be >= 0")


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
        raise fail(w, "step_s", sim.step_s, "must be <= 0.1 s (the structure's modes are above 5 Hz)")
    _positive(w, "duration_s", sim.duration_s, strict=False)
    if sim.order not in ORDERS:
        raise fail(w, "order", sim.order, f"expected one of {list(ORDERS)}")
    if sim.backend not in BACKENDS:
        raise fail(w, "backend", sim.backend, f"expected one of {list(BACKENDS)}")
    if sim.decimation < 1:
        raise fail(w, "decimation", sim.decimation, "must be >= 1")
    for name in sim.outputs:
        if not isinstance(name, str) or "." not in name:
            raise fail(w, "outputs", name, "expected names of the form 'instance.variable'")
    st = s.structure
    w = f"{origin} [structure]"
    if not 2 <= st.stories <= 50:
        raise fail(w, "stories", st.stories, "must be between 2 and 50")
    ways = [name for name, given in (("the shear-frame keys", any(getattr(st, k) for k in SHEAR_FRAME_KEYS)),
                                     ("the matrices", any(getattr(st, k) for k in MATRIX_KEYS)),
                                     ("matrices_file", bool(st.matrices_file)),
                                     ("opensees_script", bool(st.opensees_script))) if given]
    if len(ways) > 1:
        raise ScenarioError(f"{w}: the building is given by {' and by '.join(ways)}: give it one way (the "
                            f"shear-frame keys {list(SHEAR_FRAME_KEYS)}, the matrices {list(MATRIX_KEYS)}, "
                            "matrices_file or opensees_script)")
    if st.opensees_substeps < 1:
        raise fail(w, "opensees_substeps", st.opensees_substeps, "must be an integer >= 1")
    if st.opensees_substeps != 1 and not st.opensees_script:
        raise fail(w, "opensees_substeps", st.opensees_substeps, "goes with opensees_script (an OpenSees model)")
    if st.opensees_parameters and not st.opensees_script:
        raise fail(w, "opensees_parameters", dict(st.opensees_parameters), "goes with opensees_script (the "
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
        raise fail(w, "rayleigh_modes", [], "expected [i, j], the two modes of rayleigh_damping_ratio")
    if rayleigh and st.damping_matrix_N_s_per_m:
        raise ScenarioError(f"{w}: damping_matrix_N_s_per_m and rayleigh_damping_ratio: give C one way")
    if ways == ["the matrices"]:
        for key in MATRIX_KEYS[:2] + (() if rayleigh else MATRIX_KEYS[2:]):
            if not getattr(st, key):
                raise fail(w, key, [], "expected the matrix (with the matrices, give "
                            + ", ".join(MATRIX_KEYS[:2]) + " and " + MATRIX_KEYS[2]
                            + " or Rayleigh damping: rayleigh_damping_ratio with rayleigh_modes)")
    if ways == ["matrices_file"]:
        path = Path(s.base_dir) / st.matrices_file
        if path.suffix not in (".toml", ".npz"):
            raise fail(w, "matrices_file", st.matrices_file, "expected a .toml or a .npz file")
        if not path.is_file():
            raise fail(w, "matrices_file", st.matrices_file, f"no such file ({path})")
    for key in ("masses_kg", "stiffnesses_N_per_m", "damping_N_s_per_m"):
        values = getattr(st, key)
        if values and len(values) != st.stories:
            raise fail(w, key, list(values), f"expected {st.stories} values (one per story) or none")
        for i, v in enumerate(values, start=1):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise fail(w, f"{key}[{i}]", v, "expected a finite number")
            if v < 0 or (v == 0 and key != "damping_N_s_per_m"):
                raise fail(w, f"{key}[{i}]", v, "must be > 0" if key != "damping_N_s_per_m" else "must be >= 0")
    if ways and ways[0] not in ("the shear-frame keys", "opensees_script"):
        try:
            structure_matrices(s)
        except ValueError as exc:  # the matrix and file checks name the key (and the file) and the entry
            raise ScenarioError(f"{w}: {exc}") from None
    d = s.damper
    w = f"{origin} [damper]"
    if not d.stories:
        raise fail(w, "stories", [], "expected at least one story (the stories with a damper)")
    seen = set()
    for j in d.stories:
        if not 1 <= j <= st.stories:
            raise fail(w, "stories", list(d.stories), f"story {j} is not a story of the building: each must be in "
                        f"1..{st.stories} ([structure] stories = {st.stories})")
        if j in seen:
            raise fail(w, "stories", list(d.stories), f"story {j} is listed twice: one damper per story")
        seen.add(j)
    for section, where in ((d, w), (s.controller, f"{origin} [controller]")):
        for story in section.story_parameters:
            if story not in {str(j) for j in d.stories}:
                raise ScenarioError(f'{where}: story_parameters."{story}": not a damper story; the damper stories '
                                    f"are {list(d.stories)} ([damper] stories)")
    from fmus.damper import mr_damper_models as dm

    if d.preset not in dm.PRESETS:
        raise fail(w, "preset", d.preset, f"expected one of {sorted(dm.PRESETS)}")
    _positive(w, "v_max_V", d.v_max_V)
    c = s.controller
    w = f"{origin} [controller]"
    if c.strategy not in STRATEGIES:
        raise fail(w, "strategy", c.strategy, f"expected one of {list(STRATEGIES)}")
    _positive(w, "passive_voltage_V", c.passive_voltage_V, strict=False)
    g = s.ground_motion
    w = f"{origin} [ground_motion]"
    if g.source not in SOURCES:
        raise fail(w, "source", g.source, f"expected one of {list(SOURCES)}")
    if g.source in ("at2", "csv") and not g.path:
        raise fail(w, "path", g.path, f"a file is needed for source = {g.source!r}")
    if g.units not in gm.UNIT_FACTORS_TO_M_PER_S2:
        raise fail(w, "units", g.units, f"expected one of {sorted(gm.UNIT_FACTORS_TO_M_PER_S2)}")
    for key in ("time_scale", "amplitude_scale", "duration_s", "dt_s", "rms_m_per_s2", "omega_g_rad_per_s", "zeta_g"):
        _positive(w, key, getattr(g, key), strict=(key != "amplitude_scale"))
    _positive(w, "pga_g", g.pga_g, strict=False)
    if g.pga_g > 0 and g.source in NOISE_SOURCES:
        raise fail(w, "pga_g", g.pga_g, f"scales a record; a random motion is scaled by rms_m_per_s2 "
                    f"(source = {g.source!r})")
    _positive(w, "f_low_hz", g.f_low_hz, strict=False)
    if not g.f_low_hz < g.f_high_hz:
        raise fail(w, "f_high_hz", g.f_high_hz, f"must be > f_low_hz = {g.f_low_hz!r}")
    if g.source in STOCHASTIC_SOURCES:
        try:  # the model's own rules (ranges, D5-95 / t_mid, the record holding t_95, the filter frequency)
            stm.check_parameters(g.duration_s, g.dt_s, *(getattr(g, key) for key in STOCHASTIC_KEYS))
        except ValueError as exc:
            raise ScenarioError(f"{w}: {exc}") from None
    return s


def _check_opensees(s: Scenario, w: str) -> None:
    """``[structure] opensees_script``: a ``.py`` file that runs as a model of ``stories`` floors, on
    a backend that can run it. The script runs once here (cached), so that a broken one fails
    before anything runs."""
    st = s.structure
    path = opensees_script_path(s)
    if path.suffix != ".py":
        raise fail(w, "opensees_script", st.opensees_script, "expected an openseespy script, a .py file")
    if not path.is_file():
        raise fail(w, "opensees_script", st.opensees_script, f"no such file ({path})")
    from ..master import backends

    if not backends.get(s.simulation.backend).runs_any_structure:
        able = [name for name, cls in backends.BACKEND_TYPES.items() if cls.runs_any_structure]
        raise fail(w, "opensees_script", st.opensees_script, f"runs on backend {' or '.join(map(repr, able))}, not "
                    f"{s.simulation.backend!r} (the compiled loop is the linear structure's exact step in C; an "
                    "OpenSees model is stepped by OpenSees)")
    from ..buildings import opensees as osb
    from fmus.structure.opensees_frame import OpenSeesParameterError

    try:
        osb.script_model(path, st.stories, st.opensees_parameters)
    except OpenSeesParameterError as exc:
        value = st.opensees_parameters[exc.name]
        raise fail(w, f"opensees_parameters.{exc.name}", list(value) if isinstance(value, tuple) else value,
                    f"a name the script {path.name} reads ({', '.join(exc.reads) or 'none'})") from None
    except (ValueError, ImportError) as exc:
        raise ScenarioError(f"{w}: opensees_script = {st.opensees_script!r}: {exc}") from None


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
        raise fail(where, "parameters_file", ref, "expected a string (a path relative to the scenario file)")
    path = Path(base_dir) / ref
    if not path.is_file():
        raise fail(where, "parameters_file", ref, f"no such file ({path})")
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
                raise fail(origin, "name", value, "expected a string")
            name = value
            continue
        if key not in _SECTIONS:
            raise ScenarioError(f"{origin}: unknown section [{key}]; expected one of {sorted(_SECTIONS)} or 'name'")
        if key in ("damper", "controller"):
            value = _with_parameters_file(f"{origin} [{key}]", key, value, base_dir)
        sections[key] = _section(f"{origin} [{key}]", _SECTIONS[key], value)
    return validate(Scenario(name=name, base_dir=base_dir, **sections), origin)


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
