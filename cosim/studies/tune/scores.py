"""A strategy's parameters from a point of its space, and the score of an evaluation."""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np

from .. import design
from ...scenarios import scenario as sc
from .spec import PENALTY, StudySpec, controller_parameters

__all__ = []


def objective_of(spec: StudySpec, motions: dict) -> float:
    """The objective without the constraints' penalty (mean over the motions)."""
    parts = [case_score(spec, m) for m in motions.values()]
    return sum(parts) / len(parts) if parts else math.inf


def phase_row(row: dict, spec: StudySpec) -> dict:
    """One design's row of a phase: score, objective, percentiles over the motions, mean peaks."""
    out = {"score": row["score"], "objective": objective_of(spec, row["motions"]) if not row["error"] else math.inf,
           "motions": row["motions"], "error": row["error"], "parameters": row["parameters"]}
    out["constraints_met"] = out["score"] == out["objective"]
    if row["motions"]:
        per = [case_score(spec, m) for m in row["motions"].values()]
        out["percentiles_5_50_95"] = [float(v) for v in np.percentile(per, [5.0, 50.0, 95.0])]
        for key in ("peak_force_N", "peak_drift_m"):  # mean over the motions
            out[key] = float(np.mean([m[key] for m in row["motions"].values()]))
    return out


def case_score(spec: StudySpec, m: dict) -> float:
    """The study's objective on one motion: the floors' mean peak and/or RMS ratio."""
    n = len(m["peak"])
    peak, rms = sum(m["peak"]) / n, sum(m["rms"]) / n
    return {"peak+rms": (peak + rms) / 2.0, "peak": peak, "rms": rms}[spec.objective]


def parameters_of(spec: StudySpec, label: str, x: Optional[Sequence[float]]) -> dict:
    """MRController.fmu parameters of design ``label`` at the optimizer point ``x`` (None: its
    defaults: the shipped defaults with the design's fixed parameters). A ``group[*]`` dimension
    is a factor on each entry's default (the fixed value, else the base scenario's, else the
    FMU's start value)."""
    fixed = spec.fixed(label)
    if x is None:
        return fixed
    known = {**controller_parameters(spec.base.structure.stories), **spec.base.controller.parameters, **fixed}
    out = dict(fixed)
    for dim, u in zip(spec.space(label), x):
        value = dim.value(float(u))
        if dim.name.endswith("[*]"):
            stem = dim.name[:-3] + "["
            for k in sorted(known):
                if k.startswith(stem):
                    out[k] = value * float(known[k])
        else:
            out[dim.name] = value
    return out


def score_of(spec: StudySpec, ev: "design.Evaluation", label: str = "") -> float:
    """The spec's objective of one evaluation of design ``label`` (module docstring): the mean
    over motions, or ``PENALTY`` plus the relative excess over a constraint it breaks."""
    if ev.error:
        return PENALTY + 1.0
    parts = []
    excess = 0.0
    for motion, m in ev.motions.items():
        parts.append(case_score(spec, m))
        if spec.max_peak_force_N > 0 and m["peak_force_N"] > spec.max_peak_force_N:
            excess += m["peak_force_N"] / spec.max_peak_force_N - 1.0
        if motion == spec.settle_motion and spec.strategy_of(label) == "adaptive":
            if spec.max_variation_per_s > 0 and m["variation_per_s"] > spec.max_variation_per_s:
                excess += m["variation_per_s"] / spec.max_variation_per_s - 1.0
            if spec.max_time_at_bound > 0 and m["at_bound"] > spec.max_time_at_bound:
                excess += m["at_bound"] / spec.max_time_at_bound - 1.0
        if motion == spec.target_motion and spec.strategy_of(label) == "adaptive":
            rms = sum(m["rms"]) / len(m["rms"])
            if spec.max_J2 > 0 and m["J2"] > spec.max_J2:
                excess += m["J2"] / spec.max_J2 - 1.0
            if spec.max_rms_ratio > 0 and rms > spec.max_rms_ratio:
                excess += rms / spec.max_rms_ratio - 1.0
    value = sum(parts) / len(parts)
    return PENALTY + excess if excess > 0 else value


def evaluate_chunk(base: sc.Scenario, strategy: str, param_sets: list, motions: tuple) -> list:
    """Worker side: evaluations as JSON-ready dicts (what a Dask task returns)."""
    return [dataclasses.asdict(e) for e in design.evaluate_many(base, strategy, param_sets, motions)]


