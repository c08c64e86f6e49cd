"""The paper's experiments, each one function: run a scenario, compare the strategies, and the
damper hysteresis test. The command line (``cosim.cli``) only parses arguments and prints.
"""

from __future__ import annotations

import csv
import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .. import metrics
from ..scenarios import scenario as sc
from ..runs import (  # noqa: F401  (the scenario runs, re-exported where callers found them)
    frozen_gains,
    fmu_folder,
    instances,
    instance_parameters,
    structure_params,
    duration_of,
    simulation,
    run_scenario,
    run_scenario_to_file,
    run_scenarios,
    scenario_dampers,
    response_of,
    RESIDUAL_WINDOW_S,
    yield_drift_of,
    nonlinear_summary,
    run_summary,
    with_structure_files,
    opensees_fmu,
)
from ..master.results import time_history_format

ProgressFactory = Callable[[str, int], Callable[[int, int], None]]

# The cases of `mr-cosim compare`: (key, label, scenario changes). Passive-on at 1.0 V is the
# paper's fixed-voltage comparison (Fig 5); at v_max it is Dyke et al.'s (1996) passive-on.
COMPARE_CASES = (
    ("uncontrolled", "uncontrolled", {"damper": {"enabled": False}}),
    ("passive-off", "passive-off (0 V)", {"controller": {"strategy": "passive", "passive_voltage_V": 0.0}}),
    ("passive-1V", "passive-on 1.0 V", {"controller": {"strategy": "passive", "passive_voltage_V": 1.0}}),
    ("passive-vmax", "passive-on v_max", {"controller": {"strategy": "passive", "passive_voltage_V": None}}),
    ("clipped-optimal", "clipped-optimal", {"controller": {"strategy": "clipped-optimal"}}),
    ("lyapunov", "Lyapunov", {"controller": {"strategy": "lyapunov"}}),
    ("decentralized-bang-bang", "decentralized bang-bang", {"controller": {"strategy": "decentralized-bang-bang"}}),
    ("maximum-energy-dissipation", "maximum energy dissipation",
     {"controller": {"strategy": "maximum-energy-dissipation"}}),
    ("modulated-homogeneous-friction", "modulated homogeneous friction",
     {"controller": {"strategy": "modulated-homogeneous-friction"}}),
    ("adaptive", "adaptive", {"controller": {"strategy": "adaptive"}}),
    ("adaptive-frozen", "adaptive, gains 0", {"controller": {"strategy": "adaptive", "frozen": True}}),
)

# The random excitation of `compare` (the paper's Fig 5a: stationary band-limited white noise).
RANDOM_MOTION = {"source": "band-limited", "duration_s": 10.0, "dt_s": 1e-3, "f_low_hz": 0.5,
                 "f_high_hz": 30.0, "rms_m_per_s2": 0.5, "seed": 1}


def case_scenario(base: sc.Scenario, changes: dict) -> sc.Scenario:
    """The scenario of one comparison case: ``base`` with the case's changes.

    ``passive_voltage_V = None`` stands for the damper's ``v_max_V``; ``frozen`` sets every
    adaptation gain to 0 (:func:`frozen_gains`).

    Parameters
    ----------
    base : Scenario
        The base scenario.
    changes : dict
        Section -> field changes (``COMPARE_CASES``).

    Returns
    -------
    Scenario
    """
    changes = {k: dict(v) for k, v in changes.items()}
    ctl = changes.get("controller", {})
    if ctl.get("passive_voltage_V", 0.0) is None:
        ctl["passive_voltage_V"] = base.damper.v_max_V
    if ctl.pop("frozen", False):
        ctl["parameters"] = {**base.controller.parameters, **frozen_gains(base.structure.stories)}
    elif "controller" in changes:
        ctl.setdefault("parameters", dict(base.controller.parameters))
    s = base.replace(**changes)
    return sc.validate(s, f"case of {base.name}")


@dataclass
class CaseResult:
    """One strategy on one motion, as ``mr-cosim compare`` reports it.

    Attributes
    ----------
    key : str
        Case key (``COMPARE_CASES``).
    label : str
        Its label in the tables.
    motion : str
        ``"El Centro"`` or ``"random"``.
    summary : dict
        :func:`cosim.metrics.summary` of the run.
    criteria : dict
        The Ohtori et al. (2004) criteria against the uncontrolled run.
    result : CoSimResult, optional
        The recorded signals.
    response : Response, optional
        The run's response.
    """
    key: str
    label: str
    motion: str
    summary: dict
    criteria: dict
    result: object = None
    response: object = None


#: Up to this many floors the comparison table has a column per floor (today's 3-story table);
#: above, one column per quantity (the largest over the floors, with the floor where it is).
TABLE_PER_FLOOR_UP_TO = 3
#: The widest the terminal table of more floors than :data:`TABLE_PER_FLOOR_UP_TO` may be
#: [characters], whatever the number of floors (tests/studies/test_metrics_n_floors.py holds it there).
TABLE_MAX_WIDTH = 200


def _cell(v, fmt):
    return "-" if v is None else format(v, fmt)


def _largest(values, scale=1.0):
    """``"value (floor)"`` of the largest of a per-floor list."""
    k = int(np.argmax(values))
    return f"{scale * values[k]:.3f} ({k + 1})"


def _table_rows(cases: list, n: int) -> tuple[list, list]:
    """The comparison table, one row per case: per-floor columns up to
    :data:`TABLE_PER_FLOOR_UP_TO` floors, else the largest over the floors (the per-floor
    detail is in :func:`_floor_rows`)."""
    if n <= TABLE_PER_FLOOR_UP_TO:
        header = (["motion", "strategy"] + [f"peak a{i} [m/s2]" for i in range(1, n + 1)]
                  + [f"rms a{i} [m/s2]" for i in range(1, n + 1)]
                  + ["peak drift [mm]", "peak force [N]"] + list(metrics.CRITERIA))
    else:
        header = (["motion", "strategy", "peak a [m/s2] (floor)", "rms a [m/s2] (floor)",
                   "peak drift [mm] (story)", "peak force [N]"] + list(metrics.CRITERIA))
    nonlinear = [c for c in cases if "residual_drift_m" in c.summary]
    ductile = [c for c in nonlinear if "peak_ductility" in c.summary]
    if nonlinear:
        header += ["residual drift [mm]"]
    if ductile:
        header += ["peak ductility", "plastic stories"] + list(NONLINEAR_TABLE_CRITERIA)
    rows = []
    for c in cases:
        s = c.summary
        force = s.get("peak_damper_force_N")
        if n <= TABLE_PER_FLOOR_UP_TO:
            row = ([c.motion, c.label] + [f"{v:.3f}" for v in s["peak_abs_accel_m_per_s2"]]
                   + [f"{v:.3f}" for v in s["rms_abs_accel_m_per_s2"]]
                   + [f"{1e3 * max(s['peak_drift_m']):.3f}"])
        else:
            row = [c.motion, c.label, _largest(s["peak_abs_accel_m_per_s2"]), _largest(s["rms_abs_accel_m_per_s2"]),
                   _largest(s["peak_drift_m"], 1e3)]
        row += [_cell(force, ".0f")] + [_cell(c.criteria.get(j), ".3f") for j in metrics.CRITERIA]
        if nonlinear:
            row.append(f"{1e3 * max(s['residual_drift_m']):.3f}" if "residual_drift_m" in s else "-")
        if ductile:
            row += ([f"{max(s['peak_ductility']):.3f}", str(s["plastic_connections"])] if "peak_ductility" in s
                    else ["-", "-"])
            row += [_cell(c.criteria.get(j), ".3f") for j in NONLINEAR_TABLE_CRITERIA]
        rows.append(row)
    return header, rows


def _floor_rows(cases: list) -> tuple[list, list]:
    """The per-floor detail of the comparison, one row per case and floor (``summary_floors.csv``)."""
    header = ["motion", "strategy", "floor", "peak a [m/s2]", "rms a [m/s2]", "peak drift [mm]", "rms drift [mm]",
              "peak displacement [mm]", "rms displacement [mm]", "peak velocity [m/s]", "rms velocity [m/s]"]
    keys = (("peak_abs_accel_m_per_s2", 1.0), ("rms_abs_accel_m_per_s2", 1.0), ("peak_drift_m", 1e3),
            ("rms_drift_m", 1e3), ("peak_displacement_m", 1e3), ("rms_displacement_m", 1e3),
            ("peak_velocity_m_per_s", 1.0), ("rms_velocity_m_per_s", 1.0))
    rows = []
    for c in cases:
        s = c.summary
        for i in range(s["n_floors"]):
            rows.append([c.motion, c.label, str(i + 1)] + [f"{scale * s[k][i]:.6g}" for k, scale in keys])
    return header, rows


def _damper_rows(cases: list) -> tuple[list, list]:
    """Per damper of each case with dampers (``summary_dampers.csv``)."""
    header = ["motion", "strategy", "damper", "peak force [N]", "rms force [N]", "peak stroke [mm]",
              "peak velocity [m/s]", "peak power [W]", "rms power [W]"]
    keys = (("peak_force_N", 1.0), ("rms_force_N", 1.0), ("peak_stroke_m", 1e3), ("peak_velocity_m_per_s", 1.0),
            ("peak_power_W", 1.0), ("rms_power_W", 1.0))
    rows = []
    for c in cases:
        for name, d in (c.summary.get("dampers") or {}).items():
            rows.append([c.motion, c.label, name] + [f"{scale * d[k]:.6g}" for k, scale in keys])
    return header, rows


def format_table(header, rows) -> str:
    """A plain-text table with aligned columns (the terminal's).

    Parameters
    ----------
    header : sequence of str
        Column titles.
    rows : sequence of sequence of str
        The cells.

    Returns
    -------
    str
    """
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    line = "  ".join(h.ljust(w) for h, w in zip(header, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


def markdown_table(header, rows) -> str:
    """A Markdown table (``summary.md``).

    Parameters
    ----------
    header : sequence of str
        Column titles.
    rows : sequence of sequence of str
        The cells.

    Returns
    -------
    str
    """
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def compare(base: sc.Scenario, out_dir: Path, fmu_paths: dict, progress: Optional[ProgressFactory] = None,
            cases=COMPARE_CASES, motions=("El Centro", "random"), fmt: str = "arrow") -> dict:
    """Every strategy on El Centro and on band-limited random ground acceleration.

    Writes into ``out_dir``: ``summary.csv`` and ``summary.md`` (one row per case),
    ``summary_floors.csv`` (one row per case and floor), ``summary_dampers.csv`` (one row per case
    and damper), ``compare.json``, one file of time histories per run under ``runs/`` (format
    ``fmt``), and the PNG figures. Returns
    ``{"cases": [CaseResult], "files": [...], "table": str}``.

    Parameters
    ----------
    base : Scenario
        The base scenario (El Centro); the random motion is :data:`RANDOM_MOTION`.
    out_dir : Path
        Destination folder.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend).
    progress : callable, optional
        ``progress(desc, total)`` -> a progress callback per run.
    cases : sequence
        The strategies (``COMPARE_CASES``).
    motions : sequence of str
        Which of ``"El Centro"``, ``"random"``.
    fmt : str
        Format of the time histories, ``"arrow"`` or ``"csv"``.

    Returns
    -------
    dict
        ``{"cases": [CaseResult], "files": [...], "table": str}``.
    """
    from ..master.results import SUFFIXES

    time_history_format("runs", fmt)  # a bad format fails here, before anything is written
    out_dir = Path(out_dir)
    bases = {"El Centro": base, "random": base.replace(ground_motion=RANDOM_MOTION)}
    for motion in motions:  # a bad record fails here, before anything is written
        sc.ground_motion(bases[motion])
    (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    results = []
    for motion in motions:
        b = bases[motion]
        uncontrolled = None
        for key, label, changes in cases:
            s = case_scenario(b, changes)
            steps = int(round(duration_of(s, sc.ground_motion(s)) / s.simulation.step_s))
            cb = progress(f"{motion}: {label}", steps) if progress else None
            result, resp = run_scenario(s, fmu_paths, cb)
            if key == "uncontrolled":
                uncontrolled = resp
            crit = metrics.benchmark_criteria(resp, uncontrolled) if uncontrolled is not None else {}
            if uncontrolled is not None:
                crit.update(_nonlinear_criteria(s, resp, uncontrolled))
            slug = f"{'elcentro' if motion == 'El Centro' else 'random'}_{key}"
            result.write(out_dir / "runs" / f"{slug}{SUFFIXES[fmt]}", fmt)
            results.append(CaseResult(key, label, motion, run_summary(s, resp), crit, result, resp))
    n = base.structure.stories
    header, rows = _table_rows(results, n)
    files = []
    for name, (h, r) in (("summary.csv", (header, rows)), ("summary_floors.csv", _floor_rows(results)),
                         ("summary_dampers.csv", _damper_rows(results))):
        with open(out_dir / name, "w", newline="", encoding="utf-8") as fh:
            csv.writer(fh).writerows([h] + r)
        files.append(out_dir / name)
    (out_dir / "summary.md").write_text(markdown_table(header, rows) + "\n", encoding="utf-8")
    files.append(out_dir / "summary.md")
    from ..master import package_versions

    payload = {"scenario": base.to_dict(), "random_motion": RANDOM_MOTION, "versions": package_versions(),
               "cases": [{"motion": c.motion, "case": c.key, "label": c.label, "summary": c.summary,
                          "criteria": c.criteria} for c in results]}
    (out_dir / "compare.json").write_text(json.dumps(payload, indent=2, default=jsonable), encoding="utf-8")
    files.append(out_dir / "compare.json")
    files += _compare_figures(results, out_dir, n)
    return {"cases": results, "files": files, "table": format_table(header, rows)}


def _nonlinear_criteria(s: sc.Scenario, controlled, uncontrolled) -> dict:
    """J7, J9, J10 of Ohtori et al. (2004) (:func:`cosim.nonlinear_criteria.nonlinear_criteria`)
    for an OpenSees structure whose script gives ``YIELD_DRIFT_M`` (the story drifts as the
    connections' deformations); J8 needs the story springs' forces, which the structure does not
    output, so it is left out. Empty otherwise."""
    dy = yield_drift_of(s)
    if dy is None:
        return {}
    from .. import nonlinear_criteria as nc

    crit = nc.nonlinear_criteria(controlled.time_s, controlled.drift_m, uncontrolled.drift_m, dy)
    return {k: crit[k] for k in NONLINEAR_TABLE_CRITERIA}


#: The nonlinear criteria of the comparison (J8 needs the springs' forces: not output).
NONLINEAR_TABLE_CRITERIA = ("J7", "J9", "J10")


def jsonable(obj):
    """The JSON value of a numpy scalar, array or tuple (``json.dumps(..., default=jsonable)``).

    Parameters
    ----------
    obj : object
        What ``json`` cannot write itself.

    Returns
    -------
    object
        A Python number or list.

    Raises
    ------
    TypeError
        For any other type (a bug to see, not to hide as a string).
    """
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


#: Up to this many floors compare draws the paper's Fig 5 as bars; the profiles are drawn always.
FIG5_BARS_UP_TO = 6
#: Up to this many floors the time histories show every floor; above, :func:`shown_floors`.
HISTORIES_EVERY_FLOOR_UP_TO = 4


def shown_floors(n: int, count: int = HISTORIES_EVERY_FLOOR_UP_TO) -> list:
    """The floors a figure of time histories shows for a building of ``n`` floors: every floor
    up to ``count``, else ``count`` floors evenly over the height, floor 1 and the top included.

    Parameters
    ----------
    n : int
        Floors of the building.
    count : int
        At most this many floors.

    Returns
    -------
    list of int
    """
    if n <= count:
        return list(range(1, n + 1))
    return sorted({int(round(v)) for v in np.linspace(1, n, count)})


def _compare_figures(results, out_dir: Path, n: int) -> list:
    from .. import figures  # matplotlib: imported by the commands that draw

    files = []
    for motion in dict.fromkeys(c.motion for c in results):
        slug = "elcentro" if motion == "El Centro" else "random"
        here = [c for c in results if c.motion == motion]
        if n <= FIG5_BARS_UP_TO:
            files.append(figures.fig5_bars({c.label: c.summary for c in here}, out_dir / f"fig5_{slug}.png",
                                           f"Floor accelerations, {motion} (paper Fig 5)"))
        files.append(figures.floor_profiles({c.label: c.summary for c in here}, out_dir / f"profiles_{slug}.png",
                                            f"Peak and RMS floor accelerations and peak drifts, {motion}"))
        shown = [c for c in here if c.key in ("uncontrolled", "passive-1V", "clipped-optimal", "adaptive")]
        floors = shown_floors(n)
        which = "" if len(floors) == n else f" (floors {', '.join(map(str, floors))})"
        files.append(figures.time_histories(
            {c.label: c.response.time_s for c in shown}, {c.label: c.response.abs_accel_m_per_s2 for c in shown},
            out_dir / f"accelerations_{slug}.png", f"Absolute floor accelerations, {motion}{which}",
            "absolute acceleration [m/s2]", floors=floors))
        with_damper = [c for c in here if c.response.has_damper]
        names = list(dict.fromkeys(name for c in with_damper for name in c.response.damper_names))
        for name in names:
            loops = []
            for c in with_damper:
                if name in c.response.damper_names:
                    k = c.response.damper_names.index(name)
                    loops.append((c.label, c.response.damper_columns("damper_velocity_m_per_s")[:, k],
                                  c.response.damper_columns("damper_force_N")[:, k]))
            suffix, of = ("", "") if len(names) == 1 else (f"_{name}", f" {name}")
            files.append(figures.force_velocity_loops(loops, out_dir / f"force_velocity_{slug}{suffix}.png",
                                                      f"Damper{of} force-velocity, {motion}"))
        adaptive = next((c for c in here if c.key == "adaptive"), None)
        if adaptive is not None:
            files.append(parameter_figure(adaptive.result, out_dir / f"parameter_convergence_{slug}.png",
                                          f"Adaptive controller estimates, {motion} (paper Fig 4)"))
    return files


def parameter_figure(result, path: Path, title: str, controller: Optional[str] = None) -> Path:
    """The controller's estimates over time, relative to their initial values (the paper's Fig 4).

    Structure estimates that start at 0 (the entries of theta_S whose nominal value is 0, which
    stay there by design) have no ratio to their initial value and are left out.

    Parameters
    ----------
    result : CoSimResult
        A run with the controller's outputs recorded.
    path : Path
        The PNG to write.
    title : str
        Figure title.
    controller : str, optional
        The controller instance (default: ``controller``, else the first ``controller_{j}``).

    Returns
    -------
    Path
        The PNG written.
    """
    from fmus.controller.mr_controller_fmu import DAMPER_NAMES

    from .. import figures

    probe = f"damper_estimate.{DAMPER_NAMES[0]}"
    if controller is None:
        found = [c.rpartition(".")[0].rpartition(".")[0] for c in result.columns if c.endswith("." + probe)]
        controller = "controller" if "controller" in found else (found or ["controller"])[0]
    est = {f"damper.{n}": result[f"{controller}.damper_estimate.{n}"] for n in DAMPER_NAMES}
    i = 1
    while f"{controller}.structure_estimate[{i}]" in result:
        values = np.asarray(result[f"{controller}.structure_estimate[{i}]"])
        if values[0] != 0.0:  # a ratio to the initial value needs one
            est[f"structure.theta_S[{i}]"] = values
        i += 1
    return figures.parameter_convergence(np.asarray(result.time), est, None, path, title=title)


# -- hysteresis (paper Fig 3) ----------------------------------------------------------------------
def identification_parameters() -> dict:
    """MRController.fmu parameters of an identification experiment: the plain normalised
    gradient law (``mr_controller_laws.IDENTIFICATION_EXPERIMENT``) instead of the tuned control
    design's slow, settled identification.

    Returns
    -------
    dict
        MRController.fmu name -> value.
    """
    from fmus.controller import mr_controller_fmu, mr_controller_laws

    return mr_controller_fmu.fmu_parameters(mr_controller_laws.IDENTIFICATION_EXPERIMENT)


HYSTERESIS_VOLTAGES_V = (0.0, 1.125, 2.25)


def hysteresis(out_dir: Path, fmu_paths: dict, amplitude_m: float = 0.015, frequency_hz: float = 2.5,
               voltages=HYSTERESIS_VOLTAGES_V, duration_s: float = 4.0, step_s: float = 1e-3,
               preset: str = "spencer1997", progress: Optional[ProgressFactory] = None) -> dict:
    """The paper's Fig 3: the plant damper (MRDamper.fmu, preset ``preset``) driven by sinusoids
    at constant voltages, with the controller FMU's identification running on the applied
    voltage (passive strategy at that voltage, :func:`identification_parameters`); its
    ``estimated_force`` is the force predicted by the adaptively identified LuGre model. Plots
    the last period of each.

    Parameters
    ----------
    out_dir : Path
        Destination folder.
    fmu_paths : dict
        Model name -> ``.fmu``.
    amplitude_m, frequency_hz : float
        The sinusoid [m, Hz] (the paper's test: 1.5 cm, 2.5 Hz).
    voltages : sequence of float
        Constant voltages [V].
    duration_s, step_s : float
        Each run's length and communication step [s].
    preset : str
        The plant damper's preset.
    progress : callable, optional
        ``progress(desc, total)`` -> a progress callback per run.

    Returns
    -------
    dict
        The loops and the files written.
    """
    from .. import figures
    from ..builds.fmi_host import FmuInstance

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    damper_params = sc.fmu_parameters(sc.Scenario().replace(damper={"preset": preset}))["damper"]
    w = 2 * math.pi * frequency_hz
    n = int(round(duration_s / step_s))
    per = int(round(1.0 / (frequency_hz * step_s)))
    measured, predicted, rows = [], [], []
    for volt in voltages:
        cb = progress(f"hysteresis {volt:g} V", n) if progress else None
        v_hist, f_hist, fhat_hist = np.empty(n), np.empty(n), np.empty(n)
        with FmuInstance(fmu_paths["MRDamper"], "damper") as damper, \
                FmuInstance(fmu_paths["MRController"], "controller") as ctl:
            damper.setup(parameters=damper_params)
            ctl.setup(parameters={"strategy": 1, "passive_voltage": volt, **identification_parameters()})
            for k in range(n):
                t = k * step_s
                x, xd = amplitude_m * math.sin(w * t), amplitude_m * w * math.cos(w * t)
                damper.set({"displacement": x, "velocity": xd})
                f = damper.get(["force"])[0]
                ctl.set({"displacement[1]": x, "velocity[1]": xd, "damper_force": f})
                ctl.do_step(t, step_s)
                volt_k, fhat = ctl.get(["voltage", "estimated_force"])
                damper.set({"voltage": volt_k})
                f = damper.get(["force"])[0]
                damper.do_step(t, step_s)
                v_hist[k], f_hist[k], fhat_hist[k] = xd, f, fhat
                if cb and (k % 1000 == 0 or k == n - 1):
                    cb(k + 1, n)
        last = slice(n - per, n)
        err = f_hist[last] - fhat_hist[last]
        nrmse = float(np.sqrt(np.mean(err ** 2)) / np.sqrt(np.mean(f_hist[last] ** 2)))
        rows.append({"voltage_V": volt, "nrmse_last_period": nrmse,
                     "peak_force_N": float(np.max(np.abs(f_hist[last])))})
        measured.append((f"{volt:g} V", v_hist[last], f_hist[last]))
        predicted.append((f"{volt:g} V", v_hist[last], fhat_hist[last]))
    fig = figures.force_velocity_loops(measured, out_dir / "hysteresis.png",
                                       f"{amplitude_m * 100:g} cm / {frequency_hz:g} Hz sinusoids (paper Fig 3)",
                                       predicted=predicted)
    (out_dir / "hysteresis.json").write_text(json.dumps({"amplitude_m": amplitude_m, "frequency_hz": frequency_hz,
                                                         "preset": preset, "results": rows}, indent=2),
                                             encoding="utf-8")
    return {"rows": rows, "files": [fig, out_dir / "hysteresis.json"]}
