"""The paper's experiments, each one function: run a scenario, compare the strategies, and the
damper hysteresis test. The command line (``cosim.cli``) only parses arguments and prints.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from . import metrics
from . import scenario as sc
from .master import CoSimulation, damper_instances
from .master.results import time_history_format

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

def frozen_gains(n_stories: int) -> dict:
    """Every adaptation gain of the controller of an ``n_stories`` building set to 0: the
    identification's ``identification.Gamma[i]`` and the reference controller's
    ``adaptation.P[k]`` (one per entry of theta_S, whose length depends on the building).

    Parameters
    ----------
    n_stories : int
        Stories of the building.

    Returns
    -------
    dict
        MRController.fmu parameter name -> 0.0.
    """
    from fmus.controller import mr_controller_fmu

    return {v.name: 0.0 for v in mr_controller_fmu.variable_table(n_stories)
            if v.causality == "parameter" and v.name.startswith(("identification.Gamma[", "adaptation.P["))}

# The random excitation of `compare` (the paper's Fig 5a: stationary band-limited white noise).
RANDOM_MOTION = {"source": "band-limited", "duration_s": 10.0, "dt_s": 1e-3, "f_low_hz": 0.5,
                 "f_high_hz": 30.0, "rms_m_per_s2": 0.5, "seed": 1}


@contextmanager
def fmu_folder(n_stories: int, fmu_dir: Optional[Path] = None, native_controller: bool = False):
    """The FMUs to run: ``fmu_dir`` if given, else freshly built into a temporary folder.

    ``native_controller``: run the controller from ``MRControllerNative.fmu`` (the C build, same
    interface) instead of ``MRController.fmu``: taken from ``fmu_dir`` if it is there, else built.

    Parameters
    ----------
    n_stories : int
        Stories of the FMUs to build.
    fmu_dir : Path, optional
        Use the FMUs there instead.
    native_controller : bool
        Also build (or use) MRControllerNative.fmu, and run it as the controller.
    """
    from . import build as fmu_build

    with tempfile.TemporaryDirectory(prefix="mrcosim_fmus_") as tmp:
        if fmu_dir is not None:
            paths = {p.stem: p for p in Path(fmu_dir).glob("*.fmu")}
            missing = [m for m in fmu_build.FMU_SOURCES if m not in paths]
            if missing:
                raise ValueError(f"--fmus {fmu_dir}: missing {', '.join(m + '.fmu' for m in missing)}")
        else:
            paths = {p.stem: p for p in fmu_build.build_all(tmp, n_stories=n_stories)}
        if native_controller:
            from . import native

            if native.MODEL_IDENTIFIER not in paths:
                paths[native.MODEL_IDENTIFIER] = native.build_native_fmu(tmp, n_stories)
            paths["MRController"] = paths[native.MODEL_IDENTIFIER]
        yield paths


def instances(s: sc.Scenario) -> dict:
    """The instances of a scenario: the structure, and a damper and a controller per damper story
    unless the damper is disabled.

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    dict
        Instance name -> model name, in stepping (and recording) order: the structure, then each
        damper with its controller (:func:`cosim.master.damper_instances` names them).
    """
    out = {"structure": "OpenSeesStructure" if s.structure.opensees_script else "ShearFrame"}
    if not s.damper.enabled:
        return out
    for slot in damper_instances(s.damper.stories):
        out[slot.damper] = "MRDamper"
        out[slot.controller] = "MRController"
    return out


def instance_parameters(s: sc.Scenario, nominal: Optional[sc.Scenario] = None) -> dict:
    """Parameters per instance of :func:`instances`, with FMU names.

    :func:`cosim.scenario.fmu_parameters` gives the structure's and one damper's and
    controller's parameters; here they go to every damper story, with the story's own
    overrides (``[damper.story_parameters."j"]``, ``[controller.story_parameters."j"]``) on top,
    and each controller is told its story (``damper_story``), the stories of the system's
    dampers (``system.damper[i]``) and its nominal model: the matrices of ``nominal``'s structure
    (default: the scenario's own), unless ``[controller.parameters]`` sets the entries.

    Parameters
    ----------
    s : Scenario
        The scenario.
    nominal : Scenario, optional
        The scenario whose structure is the controllers' nominal model (an ensemble passes its
        base, so that a scattered structure is not known to the controller).

    Returns
    -------
    dict
        Instance -> {FMU parameter name: value}.
    """
    base = sc.fmu_parameters(s)
    params = {"structure": dict(base["structure"])}
    if not s.damper.enabled:
        return params
    stories = tuple(s.damper.stories)
    n = s.structure.stories
    structure_of_nominal = _nominal_structure(s if nominal is None else nominal)
    nominal_params = {f"nominal.{k}": v for k, v in structure_of_nominal.items()}
    for slot in damper_instances(stories):
        damper = dict(base["damper"])
        damper.update(_story_overrides(s.damper, slot.story))
        controller = dict(nominal_params)
        controller.update(base["controller"])
        controller["damper_story"] = slot.story
        controller.update({f"system.damper[{i}]": int(i in stories) for i in range(1, n + 1)})
        controller.update(_story_overrides(s.controller, slot.story))
        params[slot.damper] = damper
        params[slot.controller] = controller
    return params


def _nominal_structure(s: sc.Scenario) -> dict:
    """The structure parameters of the controllers' nominal model (ShearFrame.fmu names): the
    scenario's building; for an OpenSees model its linear floor model (initial state)."""
    if s.structure.opensees_script:
        from fmus.structure import shear_frame_fmu

        return shear_frame_fmu.matrix_parameters(sc.structure_matrices(s))
    return sc.fmu_parameters(s)["structure"]


def _story_overrides(section, story: int) -> dict:
    table = getattr(section, "story_parameters", None) or {}
    return dict(table.get(story, table.get(str(story), {})))


def structure_params(s: sc.Scenario):
    """The scenario's structure as shear-frame story values, the default values where it gives none.

    For a scenario that gives the shear-frame keys (or none: then the default story values,
    :func:`fmus.structure.shear_frame_models.default_params`, which for 3 stories are the
    shear frame nearest the default building). The building itself is
    :func:`cosim.scenario.structure_matrices`.

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    ShearFrameParams

    Raises
    ------
    ScenarioError
        If the scenario gives its building as matrices (no story values).
    """
    from fmus.structure import shear_frame_models as sfm

    st = s.structure
    if st.mass_matrix_kg or st.matrices_file:
        raise sc.ScenarioError(f"scenario {s.name!r} [structure]: gives the building as matrices; story values "
                               "(masses_kg, stiffnesses_N_per_m, damping_N_s_per_m) are needed here")
    d = sfm.default_params(st.stories)
    return sfm.ShearFrameParams(st.masses_kg or d.masses_kg, st.stiffnesses_N_per_m or d.stiffnesses_N_per_m,
                                st.damping_N_s_per_m or d.damping_N_s_per_m)


def duration_of(s: sc.Scenario, motion) -> float:
    """The simulated duration: the scenario's, or the motion's when the scenario says 0.

    Parameters
    ----------
    s : Scenario
        The scenario.
    motion : GroundMotion
        Its ground motion.

    Returns
    -------
    float
        Duration [s].
    """
    return s.simulation.duration_s if s.simulation.duration_s > 0 else motion.duration_s


def with_structure_files(s: sc.Scenario, fmu_paths: dict) -> dict:
    """``fmu_paths`` with the file of the scenario's OpenSees structure, if it has one: the
    ``OpenSeesStructure.fmu`` carrying its script (built once per process, backends that run
    FMUs), else the script itself (the direct backend reads it).

    Parameters
    ----------
    s : Scenario
        The scenario.
    fmu_paths : dict
        Model name -> ``.fmu``.

    Returns
    -------
    dict
        ``fmu_paths`` itself for a linear building, else a copy with ``OpenSeesStructure``.
    """
    from .master import backends

    script = sc.opensees_script_path(s)
    if script is None:
        return fmu_paths
    paths = dict(fmu_paths or {})
    if backends.get(s.simulation.backend).runs_fmus:
        paths["OpenSeesStructure"] = opensees_fmu(script, s.structure.stories)
    else:
        paths["OpenSeesStructure"] = script
    return paths


def opensees_fmu(script: Path, n_stories: int) -> Path:
    """``OpenSeesStructure.fmu`` carrying ``script``, built once per process for each script
    content and N (into a folder removed when the process ends).

    Parameters
    ----------
    script : Path
        The model script.
    n_stories : int
        Floors.

    Returns
    -------
    Path
    """
    import hashlib

    digest = hashlib.sha256(Path(script).read_bytes()).hexdigest()
    return _opensees_fmu(str(Path(script).resolve()), digest, int(n_stories))


@functools.lru_cache(maxsize=16)
def _opensees_fmu(script: str, digest: str, n_stories: int) -> Path:
    import atexit
    import shutil

    from . import build as fmu_build

    folder = tempfile.mkdtemp(prefix="mrcosim_opensees_fmu_")
    atexit.register(shutil.rmtree, folder, True)
    return fmu_build.build_opensees_fmu(script, Path(folder) / digest[:16], n_stories=n_stories)


def simulation(s: sc.Scenario, fmu_paths: dict, motion=None) -> tuple:
    """The scenario's system, not yet run: ``(CoSimulation, duration [s])``.

    Parameters
    ----------
    s : Scenario
        The scenario.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend).
    motion : GroundMotion, optional
        ``sc.ground_motion(s)`` if the caller has it already (a long random motion takes a
        while to make).

    Returns
    -------
    tuple
        ``(CoSimulation, duration_s)``.
    """
    motion = sc.ground_motion(s) if motion is None else motion
    fmu_paths = with_structure_files(s, fmu_paths)
    params = instance_parameters(s)
    if s.damper.enabled:
        from fmus.controller import mr_controller_fmu
        from fmus.damper import mr_damper_fmu

        tables = {"damper": mr_damper_fmu.variable_table(),
                  "controller": mr_controller_fmu.variable_table(s.structure.stories)}
        sc.check_parameter_names(s, {inst: {v.name for v in table if v.causality == "parameter"}
                                     for inst, table in tables.items()})
    sim = CoSimulation(instances(s), ground=motion, parameters=params, backend=s.simulation.backend,
                       fmu_paths=fmu_paths, n_stories=s.structure.stories, step_size_s=s.simulation.step_s,
                       order=s.simulation.order, damper_stories=s.damper.stories if s.damper.enabled else (1,))
    return sim, duration_of(s, motion)


def _with_response(result, s: sc.Scenario) -> tuple:
    try:
        response = response_of(result, s)
    except KeyError:  # the scenario recorded only some outputs: no metrics
        response = None
    return result, response


def run_scenario(s: sc.Scenario, fmu_paths: dict, progress: Optional[Callable] = None):
    """Run one scenario; return (CoSimResult, metrics.Response or None if the scenario's
    ``outputs`` leave out signals the metrics need).

    Parameters
    ----------
    s : Scenario
        The scenario.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend; ignored by the others).
    progress : callable, optional
        ``progress(k, n_steps)``.

    Returns
    -------
    tuple
        ``(CoSimResult, Response or None)``.
    """
    sim, duration = simulation(s, fmu_paths)
    record = list(s.simulation.outputs) or None
    result = sim.run(duration, record=record, decimation=s.simulation.decimation, progress=progress)
    return _with_response(result, s)


class _SummarySink:
    """Hands each chunk of rows to the writer and adds its :func:`cosim.metrics.summary_parts`
    (each piece starting with the last row of the one before, so that the parts cover the run)."""

    def __init__(self, writer, s: sc.Scenario):
        from .master import CoSimResult

        self.writer, self.scenario, self.make = writer, s, CoSimResult
        self.parts: Optional[list] = []
        self.last = None
        self.tail = None  # (time, drift) of the last RESIDUAL_WINDOW_S, for an OpenSees structure

    def start(self, names) -> None:
        self.writer.start(names)

    def write(self, time, data) -> None:
        self.writer.write(time, data)
        if self.parts is None or not len(time):
            return
        if self.last is not None:
            time, data = np.concatenate([self.last[0], time]), np.concatenate([self.last[1], data])
        self.last = (time[-1:].copy(), data[-1:].copy())
        if len(time) < 2:
            return
        chunk = self.make(time, self.writer.columns, data, np.zeros(len(time), dtype=np.int64), {})
        try:
            response = response_of(chunk, self.scenario)
            self.parts.append(metrics.summary_parts(response))
        except KeyError:  # the scenario recorded only some outputs: no metrics
            self.parts = None
            return
        if self.scenario.structure.opensees_script:
            tt, dd = response.time_s, response.drift_m
            if self.tail is not None:
                tt, dd = np.concatenate([self.tail[0][:-1], tt]), np.concatenate([self.tail[1][:-1], dd])
            keep = tt >= tt[-1] - RESIDUAL_WINDOW_S - 1e-6
            self.tail = (tt[keep], dd[keep])

    def summary(self) -> Optional[dict]:
        if not self.parts:
            return None
        out = metrics.summary_of_parts(self.parts)
        if self.tail is not None:
            out.update(nonlinear_summary(self.scenario, out, *self.tail))
        return out


def run_scenario_to_file(s: sc.Scenario, fmu_paths: dict, path, fmt: Optional[str] = None,
                         progress: Optional[Callable] = None, motion=None, chunk_rows: Optional[int] = None) -> tuple:
    """Run one scenario with its time histories streamed to ``path`` as the run goes (memory:
    one chunk of :data:`cosim.master.results.CHUNK_ROWS` rows, whatever the run's length) and
    its metrics summarised a chunk at a time (:func:`cosim.metrics.summary_parts`). A run that
    fails leaves no file.

    Parameters
    ----------
    s : Scenario
        The scenario.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend; ignored by the others).
    path : str or Path
        The file of time histories.
    fmt : str, optional
        ``"arrow"`` or ``"csv"`` (default: from the suffix).
    progress : callable, optional
        ``progress(k, n_steps)``.
    motion : GroundMotion, optional
        The scenario's ground motion, if the caller made it already.
    chunk_rows : int, optional
        Rows per chunk (default :data:`cosim.master.results.CHUNK_ROWS`).

    Returns
    -------
    tuple
        ``(result, summary)``: the CoSimResult without rows, its ``info["time_histories"]``
        naming the file, its format and rows; the summary dict, or None if the scenario's
        outputs leave out signals the metrics need.
    """
    from .master.results import CHUNK_ROWS, TimeHistoryWriter

    sim, duration = simulation(s, fmu_paths, motion)
    record = list(s.simulation.outputs) or None
    with TimeHistoryWriter(path, None, fmt, sim.step_size_s) as writer:
        sink = _SummarySink(writer, s)
        result = sim.run(duration, record=record, decimation=s.simulation.decimation, progress=progress, sink=sink,
                         chunk_rows=chunk_rows or CHUNK_ROWS)
    result.info["time_histories"] = writer.describe()
    return result, sink.summary()


def run_scenarios(scenarios, fmu_paths: Optional[dict] = None) -> list:
    """Run many scenarios; for each, ``(CoSimResult, Response or None)`` or the exception its
    run raised (the others still run). Those of backend ``compiled`` go to the compiled loop in
    one call (:func:`cosim.master.backends.compiled.run_batch`; one call per number of stories); the others run
    one after another on their backend (``fmu_paths``: the FMUs of the ``fmu`` backend).

    Parameters
    ----------
    scenarios : sequence of Scenario
        The runs (compiled ones are batched).
    fmu_paths : dict, optional
        Model name -> ``.fmu`` (FMU backend).

    Returns
    -------
    list
        Per scenario, ``(CoSimResult, Response or None)`` or the exception it raised.
    """
    from .master import backends

    prepared, out = {}, [None] * len(scenarios)
    for i, s in enumerate(scenarios):
        try:
            sim, duration = simulation(s, fmu_paths or {})
            record = list(s.simulation.outputs) or None
            backend = backends.get(sim.backend)  # the one that runs (no C compiler: the master fell back)
            if not backend.batches:
                out[i] = _with_response(sim.run(duration, record=record, decimation=s.simulation.decimation), s)
                continue
            run = backend.prepare(sim, duration, record, s.simulation.decimation)
        except Exception as exc:  # noqa: BLE001 - handed back, see the docstring
            out[i] = exc
            continue
        prepared.setdefault((sim.backend, sim.n_stories), []).append((i, run))
    for (name, _), group in prepared.items():
        backend = backends.get(name)
        results = backend.run_batch([run for _, run in group], errors="return")
        for (i, run), data in zip(group, results):
            out[i] = data if isinstance(data, Exception) else _with_response(backend.result_of(run, data),
                                                                             scenarios[i])
    return out


def scenario_dampers(s: sc.Scenario) -> tuple:
    """The damper instance names of a scenario and the story of each (the naming of the
    system: one damper is ``damper``, several are ``damper_{j}``, j the story).

    Reads the scenario's ``[damper] stories`` where it has them, else the one damper of story 1.

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    tuple
        ``(names, stories)``: tuples of str and int, empty when the damper is disabled.
    """
    if not s.damper.enabled:
        return (), ()
    stories = tuple(int(j) for j in (getattr(s.damper, "stories", None) or (1,)))
    names = ("damper",) if len(stories) == 1 else tuple(f"damper_{j}" for j in stories)
    return names, stories


def response_of(result, s: sc.Scenario) -> metrics.Response:
    """The :class:`~cosim.metrics.Response` of a run of scenario ``s``.

    Each damper's stroke and velocity are the drift and drift velocity of its story, from the
    floor displacements and velocities (for the damper in story 1: floor 1's, as before).

    Parameters
    ----------
    result : CoSimResult
        The run.
    s : Scenario
        Its scenario (stories, masses, its dampers).

    Returns
    -------
    Response
    """
    n = s.structure.stories

    def floors(name):
        return np.column_stack([result[f"structure.{name}[{i}]"] for i in range(1, n + 1)])

    x, v = floors("displacement"), floors("velocity")
    names, stories = scenario_dampers(s)
    found = metrics.damper_instances_in(result.columns, names, stories[0] if stories else 1)
    damper = {}
    if found:
        def story(values, j):
            return values[:, j - 1] if j == 1 else values[:, j - 1] - values[:, j - 2]

        def columns(cols):
            return cols[0] if len(cols) == 1 else np.column_stack(cols)

        damper = dict(damper_force_N=columns([np.asarray(result[f"{name}.force"]) for name, _ in found]),
                      damper_velocity_m_per_s=columns([story(v, j) for _, j in found]),
                      damper_stroke_m=columns([story(x, j) for _, j in found]),
                      damper_names=tuple(name for name, _ in found))
    return metrics.Response(
        time_s=np.asarray(result.time), abs_accel_m_per_s2=floors("absolute_acceleration"), drift_m=floors("drift"),
        displacement_m=x, velocity_m_per_s=v, masses_kg=tuple(sc.structure_matrices(s).M.sum(axis=1).tolist()),
        **({"damper_force_N": None, "damper_velocity_m_per_s": None, "damper_stroke_m": None} | damper))


#: The window of the residual drift [s]: the mean drift over the run's last this many seconds
#: (:func:`cosim.nonlinear_criteria.residual_drift`; the shipped nonlinear scenarios end with 3 s of rest).
RESIDUAL_WINDOW_S = 2.0


def yield_drift_of(s: sc.Scenario):
    """The yield drift of each story of an OpenSees scenario's model (its script's
    ``YIELD_DRIFT_M``), or None (a linear building, or a script that gives none).

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    tuple of float or None
    """
    script = sc.opensees_script_path(s)
    if script is None:
        return None
    from .buildings import opensees as osb

    return osb.script_model(script, s.structure.stories).yield_drift_m


def nonlinear_summary(s: sc.Scenario, summary: dict, time_s, drift_m) -> dict:
    """The nonlinear entries of a run's summary, for an OpenSees structure (else none).

    ``residual_drift_m`` (per story, :func:`cosim.nonlinear_criteria.residual_drift` over the
    last :data:`RESIDUAL_WINDOW_S`, or the whole run if shorter); where the script gives
    ``YIELD_DRIFT_M``: ``yield_drift_m``, ``peak_ductility`` (``peak_drift_m / yield_drift_m``),
    ``normed_ductility`` (``rms_drift_m / yield_drift_m``) and ``plastic_connections`` (the stories
    whose peak ductility exceeds 1), the quantities of Ohtori et al. (2004) J7, J10 and J9.

    Parameters
    ----------
    s : Scenario
        The scenario.
    summary : dict
        The run's :func:`cosim.metrics.summary`.
    time_s : array_like
        Times of at least the run's last :data:`RESIDUAL_WINDOW_S` [s].
    drift_m : array_like
        The drifts at those times (samples x stories) [m].

    Returns
    -------
    dict
        Empty for a linear building.
    """
    if not s.structure.opensees_script:
        return {}
    from . import nonlinear_criteria as nc

    t = np.asarray(time_s, dtype=float)
    window = min(RESIDUAL_WINDOW_S, float(t[-1] - t[0])) if len(t) > 1 else 0.0
    out = {"residual_drift_m": (nc.residual_drift(t, drift_m, window).tolist() if window > 0
                                else np.abs(np.asarray(drift_m, dtype=float)[-1]).tolist())}
    dy = yield_drift_of(s)
    if dy is not None:
        peak = np.asarray(summary["peak_drift_m"]) / np.asarray(dy)
        out.update(yield_drift_m=list(dy), peak_ductility=peak.tolist(),
                   normed_ductility=(np.asarray(summary["rms_drift_m"]) / np.asarray(dy)).tolist(),
                   plastic_connections=int(np.sum(peak > 1.0)))
    return out


def run_summary(s: sc.Scenario, response: metrics.Response) -> dict:
    """:func:`cosim.metrics.summary` of a run with its :func:`nonlinear_summary` entries.

    Parameters
    ----------
    s : Scenario
        The scenario.
    response : Response
        Its run.

    Returns
    -------
    dict
    """
    out = metrics.summary(response)
    out.update(nonlinear_summary(s, out, response.time_s, response.drift_m))
    return out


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
#: [characters], whatever the number of floors (tests/test_metrics_n_floors.py holds it there).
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
    from .master.results import SUFFIXES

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
    from .master import package_versions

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
    from . import nonlinear_criteria as nc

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
    from . import figures  # matplotlib: imported by the commands that draw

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

    from . import figures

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
    from . import figures
    from .fmi_host import FmuInstance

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
