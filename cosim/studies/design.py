"""The design objective: how well one controller parameter set does on a set of ground motions.

An *evaluation* runs one strategy with one set of MRController.fmu parameters on every motion of
a list (or every sampled plant and motion of an ensemble) and scores it against the uncontrolled
structure on the same motions (and plants)::

    score = mean over motions of ( mean over floors of peak |xa''_i| / uncontrolled peak
                                 + mean over floors of RMS xa''_i / uncontrolled RMS ) / 2

(peak and RMS of the absolute floor accelerations; RMS is the normed value of
:func:`cosim.metrics.normed_value`, trapezoid rule over the run, as in the summary tables).
Lower is better; 1 is the uncontrolled structure.

Every run of an evaluation goes to the compiled closed loop in one batch call
(:func:`cosim.studies.experiments.run_scenarios`), many evaluations in one call where given
together (:func:`evaluate_many`): what a design study or a Dask worker calls with a chunk of
parameter sets. The uncontrolled runs are made once per motion and kept (:func:`references`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from . import experiments as ex
from .. import metrics
from ..scenarios import scenario as sc

__all__ = ["TRAINING_MOTIONS", "Evaluation", "references", "evaluate_many", "evaluate"]

#: The default training motions: El Centro 1940 NS compressed five times (6.24 s) and the
#: band-limited random motion of ``mr-cosim compare`` (10 s, seed 1).
TRAINING_MOTIONS = (("El Centro", {"source": "elcentro"}), ("random", dict(ex.RANDOM_MOTION)))


@dataclass(frozen=True)
class Evaluation:
    """One parameter set's result.

    Attributes
    ----------
    score : float
        The objective (see the module docstring); ``inf`` if a run failed.
    motions : dict
        Per motion ``{label: {"peak": [ratio per floor], "rms": [...], "J2" (peak floor
        acceleration over the uncontrolled one, :data:`cosim.metrics.CRITERIA`), "peak_force_N",
        "peak_drift_m" (largest inter-story drift of any story), "variation_per_s", "at_bound",
        "force_nrmse"}}`` (the last three: :func:`identification_diagnostics`).
    error : str
        The first failed run's message, else "".
    """

    score: float
    motions: dict
    error: str = ""


_SECTIONS = ("structure", "damper", "ground_motion", "simulation")


def _motion_scenario(base: sc.Scenario, motion: Mapping) -> sc.Scenario:
    """The base scenario on one case: ``motion`` holds ``[ground_motion]`` keys, or scenario
    sections (``ground_motion``, ``structure``, ``damper``, ``simulation``: a sampled plant of an
    ensemble, :func:`cosim.studies.ensemble.sample_parameters`)."""
    m = dict(motion)
    if any(k in _SECTIONS for k in m):
        return base.replace(**m)
    return base.replace(ground_motion=m) if m else base


_DAMPER_NAMES = ("sigma_a", "sigma_0", "a0", "sigma_2", "sigma_b")
#: identification diagnostics are taken after this time [s] (the first seconds are the transient)
SETTLE_AFTER_S = 2.0


def _slots(s: sc.Scenario) -> tuple:
    from ..master import damper_instances

    return damper_instances(s.damper.stories) if s.damper.enabled else ()


def _accel_outputs(s: sc.Scenario, with_damper: bool) -> tuple:
    out = tuple(f"structure.absolute_acceleration[{i}]" for i in range(1, s.structure.stories + 1))
    if not with_damper:
        return out
    for slot in _slots(s):
        out += ((f"{slot.damper}.force", f"{slot.controller}.estimated_force")
                + tuple(f"{slot.controller}.damper_estimate.{d}" for d in _DAMPER_NAMES))
    return out


def _drift_outputs(n: int) -> tuple:
    return tuple(f"structure.drift[{i}]" for i in range(1, n + 1))


def identification_diagnostics(result, lower: Sequence[float], upper: Sequence[float],
                               after_s: float = SETTLE_AFTER_S, damper: str = "damper",
                               controller: str = "controller") -> dict:
    """How the damper estimates behave after ``after_s``: ``variation_per_s`` (largest over the
    five estimates of the total variation of log10(estimate) per second), ``at_bound`` (largest
    fraction of the samples an estimate sits at a projection bound, within 1e-9 relative) and
    ``force_nrmse`` (rms(estimated force - measured force) / rms(measured force)); the estimated
    force is the controller's prediction at the sample with the previous voltage, the measured
    one the plant's (for the Bouc-Wen plant, which has no voltage feedthrough, the force the
    controller measured). ``damper``, ``controller``: the instances (one pair of a system with
    several dampers)."""
    t = np.asarray(result.time)
    m = t >= after_s
    if m.sum() < 2:
        return {"variation_per_s": 0.0, "at_bound": 0.0, "force_nrmse": 0.0}
    span = float(t[m][-1] - t[m][0])
    tv, at = 0.0, 0.0
    for d, lo, hi in zip(_DAMPER_NAMES, lower, upper):
        est = np.asarray(result[f"{controller}.damper_estimate.{d}"])[m]
        with np.errstate(divide="ignore", invalid="ignore"):
            lg = np.log10(np.abs(est))
        tv = max(tv, float(np.sum(np.abs(np.diff(lg)))) / span if np.all(np.isfinite(lg)) else math.inf)
        at = max(at, float(np.mean((est <= lo * (1 + 1e-9)) | (est >= hi * (1 - 1e-9)))))
    f = np.asarray(result[f"{damper}.force"])[m]
    fhat = np.asarray(result[f"{controller}.estimated_force"])[m]
    nrmse = float(np.sqrt(np.mean((fhat - f) ** 2) / np.mean(f ** 2))) if np.any(f) else 0.0
    return {"variation_per_s": tv, "at_bound": at, "force_nrmse": nrmse}


def bounds(base: sc.Scenario, params: Mapping) -> tuple:
    """The projection bounds of the damper estimates of a design.

    Parameters
    ----------
    base : Scenario
        The scenario (its stories and controller parameters).
    params : mapping
        The design's MRController parameters (FMU names), over the scenario's.

    Returns
    -------
    tuple of list
        ``(lower, upper)``, five values each (``damper_lower.*``, ``damper_upper.*``).
    """
    from fmus.controller import mr_controller_fmu as ctl

    start = {v.name: v.start for v in ctl.variable_table(base.structure.stories) if v.causality == "parameter"}
    p = {**start, **base.controller.parameters, **params}
    return ([float(p[f"damper_lower.{d}"]) for d in _DAMPER_NAMES], [float(p[f"damper_upper.{d}"]) for d in _DAMPER_NAMES])


def _floor_stats(result, n: int) -> tuple:
    t = np.asarray(result.time)
    acc = [np.asarray(result[f"structure.absolute_acceleration[{i}]"]) for i in range(1, n + 1)]
    return [float(np.max(np.abs(a))) for a in acc], [float(metrics.normed_value(t, a)) for a in acc]


_REFERENCES: dict = {}


def _reference(base: sc.Scenario, motion: Mapping) -> tuple:
    key = json.dumps([base.replace(controller=sc.Controller()).to_dict(), dict(motion)], sort_keys=True, default=list)
    if key not in _REFERENCES:
        _REFERENCES[key] = _uncontrolled(base, motion)
    return _REFERENCES[key]


def _uncontrolled(base: sc.Scenario, motion: Mapping) -> tuple:
    s = _motion_scenario(base, motion)
    n = s.structure.stories
    s = s.replace(damper={"enabled": False},
                  simulation={"outputs": _accel_outputs(s, False), "backend": base.simulation.backend})
    (out,) = ex.run_scenarios([s])
    if isinstance(out, Exception):
        raise out
    return _floor_stats(out[0], n)


def references(base: sc.Scenario, motions: Sequence) -> dict:
    """{label: (peak per floor, RMS per floor)} of the uncontrolled structure (kept per motion).

    Parameters
    ----------
    base : Scenario
        The scenario (its structure and simulation).
    motions : sequence
        ``(label, [ground_motion] table)`` pairs.

    Returns
    -------
    dict
        ``{label: (peak per floor, RMS per floor)}``.
    """
    return {label: _reference(base, m) for label, m in motions}


def evaluate_many(base: sc.Scenario, strategy: str, parameter_sets: Sequence[Mapping[str, float]],
                  motions: Sequence = TRAINING_MOTIONS) -> list:
    """One :class:`Evaluation` per parameter set (MRController.fmu names, added to the base
    scenario's ``[controller.parameters]``), all runs in one batch of the compiled loop when the
    base scenario's backend is ``compiled`` (else one run at a time on its backend:
    :func:`cosim.studies.experiments.run_scenarios`).

    Parameters
    ----------
    base : Scenario
        The scenario the parameters are added to.
    strategy : str
        A key of ``scenario.STRATEGIES``.
    parameter_sets : sequence of mapping
        MRController.fmu parameter sets.
    motions : sequence
        ``(label, [ground_motion] table)`` pairs.

    Returns
    -------
    list of Evaluation
        One per parameter set, in order.
    """
    if strategy not in sc.STRATEGIES:
        raise ValueError(f"strategy = {strategy!r}: expected one of {list(sc.STRATEGIES)}")
    n = base.structure.stories
    refs = references(base, motions)
    scenarios = []
    for params in parameter_sets:
        for label, m in motions:
            s = _motion_scenario(base, m).replace(
                controller={"strategy": strategy, "parameters": {**base.controller.parameters, **params}},
                simulation={"outputs": _accel_outputs(base, True) + _drift_outputs(n)})
            scenarios.append(sc.validate(s, f"evaluation of {strategy}"))
    out = []
    it = iter(ex.run_scenarios(scenarios))  # a failed run is handed back: it scores inf
    for params in parameter_sets:
        lower, upper = bounds(base, params)
        per, total, error = {}, 0.0, ""
        for label, _m in motions:
            got = next(it)
            if isinstance(got, Exception):
                error = error or f"{label}: {type(got).__name__}: {got}"
                continue
            result = got[0]
            peaks, rms = _floor_stats(result, n)
            pu, ru = refs[label]
            pr = [p / q for p, q in zip(peaks, pu)]
            rr = [p / q for p, q in zip(rms, ru)]
            slots = _slots(base)
            diagnostics = [identification_diagnostics(result, lower, upper, damper=slot.damper,
                                                      controller=slot.controller) for slot in slots]
            per[label] = {"peak": pr, "rms": rr, "J2": max(peaks) / max(pu),
                          "peak_force_N": max(float(np.max(np.abs(np.asarray(result[f"{slot.damper}.force"]))))
                                              for slot in slots),
                          "peak_drift_m": max(float(np.max(np.abs(np.asarray(result[name]))))
                                              for name in _drift_outputs(n)),
                          **{k: max(d[k] for d in diagnostics) for k in diagnostics[0]}}
            total += (sum(pr) / n + sum(rr) / n) / 2.0
        score = math.inf if error else total / len(motions)
        out.append(Evaluation(score, per, error))
    return out


def evaluate(base: sc.Scenario, strategy: str, parameters: Optional[Mapping[str, float]] = None,
             motions: Sequence = TRAINING_MOTIONS) -> Evaluation:
    """One parameter set (see :func:`evaluate_many`).

    Parameters
    ----------
    base, strategy, motions
        As for :func:`evaluate_many`.
    parameters : mapping, optional
        One parameter set.

    Returns
    -------
    Evaluation
    """
    return evaluate_many(base, strategy, [dict(parameters or {})], motions)[0]
