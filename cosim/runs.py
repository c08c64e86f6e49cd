"""One scenario turned into a co-simulation and run: the scenario's instances and their
parameters, its :class:`~cosim.master.CoSimulation`, the run (in memory or streamed to a file)
and the :class:`~cosim.metrics.Response` of its result. :func:`cosim.run` is the public entry;
the command line, the experiments (:mod:`cosim.studies.experiments`), the studies and the benchmarks
all run scenarios through here.
"""

from __future__ import annotations

import functools
import json
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from . import metrics
from .scenarios import scenario as sc
from .master import CoSimulation, damper_instances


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
    from .builds import build as fmu_build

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

    :func:`cosim.scenarios.scenario.fmu_parameters` gives the structure's and one damper's and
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
    :func:`cosim.scenarios.scenario.structure_matrices`.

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
    ``OpenSeesStructure.fmu`` carrying its script and its ``[structure.opensees_parameters]``
    (built once per process for each, backends that run FMUs), else the script itself (the
    direct backend reads it), or with parameters a ``.json`` of the FMU's build options
    (:class:`cosim.master.backends.direct.DirectOpenSeesStructure`).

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
    parameters = s.structure.opensees_parameters
    if backends.get(s.simulation.backend).runs_fmus:
        paths["OpenSeesStructure"] = opensees_fmu(script, s.structure.stories, parameters)
    elif parameters:
        paths["OpenSeesStructure"] = _opensees_options(str(script), _canonical(parameters))
    else:
        paths["OpenSeesStructure"] = script
    return paths


def _canonical(parameters) -> str:
    """The parameters as canonical JSON (a cache key; lists for tuples)."""
    return json.dumps({str(k): list(v) if isinstance(v, (list, tuple)) else v for k, v in (parameters or {}).items()},
                      sort_keys=True)


def _process_folder(prefix: str) -> Path:
    """A new temporary folder, removed when the process ends."""
    import atexit
    import shutil

    folder = tempfile.mkdtemp(prefix=prefix)
    atexit.register(shutil.rmtree, folder, True)
    return Path(folder)


@functools.lru_cache(maxsize=256)
def _opensees_options(script: str, parameters: str) -> Path:
    """The build options of an OpenSees structure as a ``.json`` file (the direct backend's model file)."""
    path = _process_folder("mrcosim_opensees_options_") / "build_options.json"
    path.write_text(json.dumps({"opensees_script": script, "opensees_parameters": json.loads(parameters)}),
                    encoding="utf-8")
    return path


def opensees_fmu(script: Path, n_stories: int, parameters: Optional[dict] = None) -> Path:
    """``OpenSeesStructure.fmu`` carrying ``script`` and its ``PARAMETERS``, built once per
    process for each script content, N and parameters (into a folder removed when the process ends).

    Parameters
    ----------
    script : Path
        The model script.
    n_stories : int
        Floors.
    parameters : dict, optional
        The script's ``PARAMETERS`` (``[structure.opensees_parameters]``).

    Returns
    -------
    Path
    """
    import hashlib

    canonical = _canonical(parameters)
    digest = hashlib.sha256(Path(script).read_bytes() + canonical.encode()).hexdigest()
    return _opensees_fmu(str(Path(script).resolve()), digest, int(n_stories), canonical)


@functools.lru_cache(maxsize=64)
def _opensees_fmu(script: str, digest: str, n_stories: int, parameters: str) -> Path:
    from .builds import build as fmu_build

    return fmu_build.build_opensees_fmu(script, _process_folder("mrcosim_opensees_fmu_") / digest[:16],
                                        n_stories=n_stories, parameters=json.loads(parameters))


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
    stops (:class:`~cosim.master.failure.RunError`: a step refused, an output not finite) keeps
    the rows recorded before it in a complete file, named on the error
    (``error.time_histories``: the file, its format and rows); any other failure leaves no file.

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
    from .master.failure import RunError
    from .master.results import CHUNK_ROWS, TimeHistoryWriter

    sim, duration = simulation(s, fmu_paths, motion)
    record = list(s.simulation.outputs) or None
    with TimeHistoryWriter(path, None, fmt, sim.step_size_s) as writer:
        sink = _SummarySink(writer, s)
        try:
            result = sim.run(duration, record=record, decimation=s.simulation.decimation, progress=progress,
                             sink=sink, chunk_rows=chunk_rows or CHUNK_ROWS)
        except RunError as exc:  # nothing lost of what was recorded before the run stopped
            writer.keep()
            exc.time_histories = writer.describe()
            raise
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

    return osb.script_model(script, s.structure.stories, s.structure.opensees_parameters).yield_drift_m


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


def fmus_for(s: sc.Scenario, fmu_dir: Optional[Path] = None, native_controller: bool = False):
    """The FMUs a run of ``s`` loads: for a backend that runs FMUs, those in ``fmu_dir`` or freshly
    built (:func:`fmu_folder`); for the others, none.

    Parameters
    ----------
    s : Scenario
        The scenario (its backend and stories).
    fmu_dir : Path, optional
        A folder of prebuilt FMUs.
    native_controller : bool
        Run the controller from MRControllerNative.fmu (the FMU backend only).

    Returns
    -------
    contextmanager
        Entered, model name -> ``.fmu`` path (``{}`` for a backend that loads no FMU).
    """
    import contextlib

    from .master import backends

    if not backends.get(s.simulation.backend).runs_fmus:
        if native_controller:
            raise ValueError(f"--native-controller runs MRControllerNative.fmu: it needs backend 'fmu', not "
                             f"{s.simulation.backend!r} (the compiled backend already runs the C law)")
        return contextlib.nullcontext({})
    return fmu_folder(s.structure.stories, fmu_dir, native_controller)


def _scenario_of(scenario) -> sc.Scenario:
    if isinstance(scenario, sc.Scenario):
        return scenario
    return sc.load_referenced(str(scenario), ".")


def run(scenario, *, backend: Optional[str] = None, fmus=None, native_controller: bool = False, path=None,
        fmt: Optional[str] = None, progress: Optional[Callable] = None, motion=None) -> tuple:
    """Run one scenario: turn it into a :class:`~cosim.master.CoSimulation`, run it, return the result.

    The one way the project runs a scenario (``mr-cosim run``, :func:`cosim.studies.experiments.compare`
    through :func:`run_scenario`, the benchmarks):

    >>> import cosim
    >>> result, summary = cosim.run("default", backend="compiled")  # doctest: +SKIP
    >>> result["structure.absolute_acceleration[1]"]  # doctest: +SKIP

    Parameters
    ----------
    scenario : Scenario or str or Path
        A :class:`~cosim.scenarios.scenario.Scenario`, a scenario file (TOML) or a shipped scenario's name
        (``"default"``, ``"dyke1996"``, ...).
    backend : str, optional
        Instead of the scenario's ``[simulation] backend``: ``"fmu"``, ``"direct"`` or ``"compiled"``.
    fmus : dict or Path, optional
        The FMU backend's FMUs: model name -> ``.fmu``, or a folder of prebuilt FMUs (default:
        built into a temporary folder for the run). The other backends load none.
    native_controller : bool
        Run the controller from MRControllerNative.fmu (the C build; FMU backend only).
    path : str or Path, optional
        Stream the time histories to this file (Arrow or CSV) as the run goes, instead of keeping
        them in memory (:func:`run_scenario_to_file`).
    fmt : str, optional
        With ``path``: ``"arrow"`` or ``"csv"`` (default: from the suffix).
    progress : callable, optional
        ``progress(k, n_steps)``.
    motion : GroundMotion, optional
        The scenario's ground motion, if the caller made it already.

    Returns
    -------
    tuple
        ``(result, summary)``: the :class:`~cosim.master.CoSimResult` (streamed to ``path``: without
        rows, its ``info["time_histories"]`` naming the file) and the metrics summary
        (:func:`cosim.metrics.summary`), or None if the scenario's outputs leave out signals the
        metrics need.
    """
    s = _scenario_of(scenario)
    if backend:
        s = s.replace(simulation={"backend": backend})
    import contextlib

    fmu_files = contextlib.nullcontext(fmus) if isinstance(fmus, dict) else fmus_for(s, fmus, native_controller)
    with fmu_files as paths:
        if path is not None:
            return run_scenario_to_file(s, paths, path, fmt, progress, motion)
        sim, duration = simulation(s, paths, motion)
        result = sim.run(duration, record=list(s.simulation.outputs) or None, decimation=s.simulation.decimation,
                         progress=progress)
        result, response = _with_response(result, s)
        return result, (metrics.summary(response) if response is not None else None)
