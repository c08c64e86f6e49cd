"""What a scenario gives a run: its ground motion, its building's matrices, the FMUs'
parameters and the backend that runs it (the scenario itself: :mod:`cosim.scenarios.scenario_model`).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Optional

import numpy as np

from fmus.controller.mr_controller_laws import STRATEGIES

from . import ground_motions as gm
from . import stochastic_motions as stm
from .strict_toml import read_spec_file
from .scenario_model import (MATRIX_KEYS, NOISE_SOURCES, NPZ_ARRAYS, SHEAR_FRAME_KEYS, STOCHASTIC_KEYS,
                             STOCHASTIC_SOURCES, GroundMotionSpec, Scenario, Structure, checked_matrix)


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
    return {key: np.array(checked_matrix(where, key, value)) for key, value in table.items()}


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


