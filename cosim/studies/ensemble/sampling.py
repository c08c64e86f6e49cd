"""One sample of an ensemble: its drawn parameters and the scenarios they make."""

from __future__ import annotations

import math

import numpy as np

from .. import experiments as ex
from ...scenarios import scenario as sc
from ...master import damper_instances
from .spec import EnsembleSpec, SEED_LIMIT, STRUCTURE_KEYS, damper_prefix

__all__ = ["sample_parameters", "sample_scenarios"]


# -- sampling ---------------------------------------------------------------------------------
def _factors(rng, n: int, scatter: float, distribution: str) -> np.ndarray:
    """``n`` multiplicative factors: uniform ``1 + r U(-1, 1)`` or lognormal of mean 1, cv r.

    Always draws ``n`` numbers, whatever ``r`` (also 0): the draws of later parameters do not
    depend on whether an earlier one is scattered."""
    if distribution == "uniform":
        return 1.0 + scatter * rng.uniform(-1.0, 1.0, n)
    sigma2 = math.log1p(scatter * scatter)
    return np.exp(rng.normal(-0.5 * sigma2, math.sqrt(sigma2), n))


def _is_shear_frame(s: sc.Scenario) -> bool:
    """True unless the scenario gives its building by matrices (inline or a matrices file): its
    story values are scattered, those of the default building's nearest shear frame for a
    scenario that gives none (for 3 stories the Dyke et al. (1996) story fit, whose K22 is 0.15 %
    below the published matrices')."""
    st = s.structure
    return not (st.matrices_file or any(getattr(st, k) for k in sc.MATRIX_KEYS))


def sample_parameters(spec: EnsembleSpec, sample_id: int) -> dict:
    """The sampled plant and motion of sample ``sample_id``, from ``default_rng([seed, id])``.

    Returns ``{"motion": label, "parameters": {name: value}, "scenario_changes": {...}}`` with
    FMU names (``structure.mass[1]``, ``damper.boucwen.c0a``), an OpenSees script's scattered
    parameters (``structure.opensees_parameters.yield_stress_scale``: a number, or a list for a
    list, every entry times the one factor) and ``motion.amplitude_scale`` or
    ``motion.rms_m_per_s2``, ``motion.seed``.

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    sample_id : int
        The sample.

    Returns
    -------
    dict
    """
    rng = np.random.default_rng([spec.seed, sample_id])
    n = spec.base.structure.stories
    params, structure = {}, {}
    if spec.base.structure.opensees_script:  # the model is its script: its parameters are scattered
        given = dict(spec.base.structure.opensees_parameters)
        for name, r in spec.opensees_scatter:  # one draw each, by name
            f = _factors(rng, 1, r, spec.structure_distribution)[0]
            v = given[name]
            given[name] = tuple(float(x * f) for x in v) if isinstance(v, tuple) else float(v * f)
            params[f"structure.opensees_parameters.{name}"] = list(given[name]) if isinstance(v, tuple) else given[name]
        if spec.opensees_scatter:
            structure["opensees_parameters"] = given
    elif _is_shear_frame(spec.base):
        nominal = ex.structure_params(spec.base)
        for (key, fmu_name, field), r in zip(STRUCTURE_KEYS, spec.structure_scatter):
            values = np.asarray(getattr(nominal, field), dtype=float) * _factors(rng, n, r, spec.structure_distribution)
            structure[field] = tuple(float(v) for v in values)
            params.update({f"structure.{fmu_name}[{i}]": float(v) for i, v in enumerate(values, start=1)})
    else:  # a building given by its matrices: A' = D A D, D = diag(sqrt(factor_i)), per floor
        matrices = sc.structure_matrices(spec.base)
        for (key, fmu_name, field), r, (mkey, a) in zip(STRUCTURE_KEYS, spec.structure_scatter,
                                                        zip(sc.MATRIX_KEYS, (matrices.M, matrices.K, matrices.C))):
            f = _factors(rng, n, r, spec.structure_distribution)
            d = np.sqrt(f)
            structure[mkey] = tuple(tuple(float(v) for v in row) for row in (d[:, None] * a * d[None, :]))
            params.update({f"structure.{fmu_name}_factor[{i}]": float(v) for i, v in enumerate(f, start=1)})
        structure.update(matrices_file="", rayleigh_damping_ratio=0.0, rayleigh_modes=())
    plant_base = spec.base.replace(damper={"preset": spec.plant})
    damper_nominal = sc.fmu_parameters(plant_base)["damper"]
    prefix = damper_prefix(spec.plant)
    damper = dict(plant_base.damper.parameters)
    for short, r in spec.damper_scatter:  # one draw each, in the FMU's parameter order
        name = prefix + short
        f = _factors(rng, 1, r, spec.damper_distribution)[0]
        damper[name] = float(damper_nominal[name] * f)
        params[f"damper.{name}"] = damper[name]
    fam = spec.motions[sample_id % len(spec.motions)]
    lo, hi = fam.level_range
    level = float(rng.uniform(lo, hi))
    motion_seed = int(rng.integers(0, SEED_LIMIT))
    params[f"motion.{fam.level_key}"] = level
    if fam.is_random:
        params["motion.seed"] = motion_seed
    # the controllers keep the base scenario's structure as their nominal model: only the plant is scattered
    from fmus.structure import shear_frame_fmu

    nominal = {f"nominal.{k}": v
               for k, v in shear_frame_fmu.matrix_parameters(sc.structure_matrices(spec.base)).items()}
    changes = {"structure": structure, "damper": {"preset": spec.plant, "parameters": damper},
               "controller": {"parameters": {**nominal, **spec.base.controller.parameters}},
               "ground_motion": fam.ground_motion(level, motion_seed),
               "simulation": {"duration_s": spec.duration_s}}
    return {"motion": fam.label, "parameters": params, "scenario_changes": changes}


def sample_scenarios(spec: EnsembleSpec, sample_id: int, backend: str | None = None) -> dict:
    """Strategy key -> the checked Scenario of that strategy on sample ``sample_id``, on
    ``backend`` (default: the spec's, resolved).

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    sample_id : int
        The sample.
    backend : str, optional
        Override of the spec's backend.

    Returns
    -------
    dict
        Strategy key -> Scenario.
    """
    backend = backend or spec.resolved_backend()
    drawn = sample_parameters(spec, sample_id)
    base = spec.base.replace(**drawn["scenario_changes"])
    base = sc.validate(base, f"{spec.origin} sample {sample_id}")
    n = base.structure.stories
    floors = [f"structure.{v}[{i}]" for v in ("absolute_acceleration", "drift", "displacement", "velocity")
              for i in range(1, n + 1)]
    cases = {key: changes for key, _, changes in ex.COMPARE_CASES}
    out = {}
    for key in spec.strategies:
        s = ex.case_scenario(base, cases[key])
        outputs = floors + ([f"{slot.damper}.force" for slot in damper_instances(s.damper.stories)]
                            if s.damper.enabled else [])
        out[key] = s.replace(simulation={"outputs": tuple(outputs), "backend": backend})
    return out


