"""Design studies: every strategy tuned by one optimizer on equal terms, judged on held-out motions.

``mr-cosim tune SPEC [--budget N] [--out DIR] [--scheduler ADDR] [--workers N]`` tunes each
strategy of a study spec with the same optimizer and the same number of evaluations, then
chooses each strategy's design by its score on validation motions and reports it, beside the
shipped defaults, on training, validation and test motions.

The optimizer: ``scipy.optimize.differential_evolution`` (well kept, derivative-free, global,
bounded, seeded; it takes a whole population per generation, which is what a batch of compiled
closed-loop runs wants: ``vectorized=True`` hands each generation to :func:`_Evaluator`, which
runs it in chunks on Dask or in-process). Every design is tuned from each of the spec's
``seeds`` (at least one; the shipped study has five) with the same population size ``P`` and
the same number of generations, ``budget // P - 1``, so exactly ``P * (budget // P)``
evaluations per seed (an initial Latin hypercube of ``P`` points, seeded; no polishing step and
no early stop: scipy stops a run whose population energies have a standard deviation of at most
``atol + tol * |mean|``, which with ``tol = atol = 0`` still stops a population that has
collapsed to one score, so ``atol = -inf`` here; the count is asserted and recorded per seed).
Parameters spanning decades are searched in log10 coordinates.

One evaluation = one parameter set of one strategy on every training motion, scored by
:mod:`cosim.design` (``objective = "peak+rms"``, the default: the mean over motions of (mean
over floors of peak / uncontrolled peak + mean over floors of RMS / uncontrolled RMS) / 2;
``"peak"`` or ``"rms"`` alone). An optional constraint ``max_peak_force_N``: a design whose peak
damper force exceeds it on a training motion scores ``PENALTY`` plus the relative excess; so
does an adaptive design whose damper estimates do not settle on ``settle_motion``
(:func:`cosim.design.identification_diagnostics`: total variation of log10(estimate) per second
after 2 s above ``max_variation_per_s``, or at a projection bound more than ``max_time_at_bound``
of the time), or that misses the targets on ``target_motion`` (a [[train]] label: J2, the peak
floor acceleration over the uncontrolled one, above ``max_J2``, or the mean over floors of the RMS
ratio above ``max_rms_ratio``). These adaptive-only constraints can only handicap the adaptive
designs against the others, never favour them. A run that fails (e.g. a parameter set the
controller refuses) scores ``PENALTY`` + 1. A motion's ``window_s`` runs it for that long (a
record's free vibration after its end counted).

Guard against over-fitting: the optimizer sees only the training motions. The validation
motions choose among the defaults and the best training design at ``candidates`` evenly spaced
points of each seed's optimization (early stopping, :func:`candidates`), over all seeds, among
those of them that meet the training constraints where any does: that is the design shipped.
Each seed's own choice (by validation among its checkpoints) is scored on the test motions too:
the spread over seeds of the training, validation and test scores. The test motions and the
ensemble are scored only for these choices and the defaults, and no choice looks at them.

Independent sets (:mod:`cosim.motion_sets`): the training, validation and test motions share no
record (no station and component, no seed of a synthetic motion in two sets, none twice in one
set), and the ensemble draws no training or validation motion; a spec that breaks this is a
one-line :class:`StudyError` naming the file, the sets and the shared record.

Verdicts (:mod:`cosim.paired`): the tuned ``adaptive`` design against every other tuned design,
on the test motions and on the ensemble samples: per case the difference of the objective
(adaptive minus other), its mean, a seeded bootstrap 95 % interval, the adaptive design's wins
and the Wilcoxon signed-rank p-value; beside them the mean peak damper force and the mean peak
inter-story drift of both.

Output (``--out DIR``, default ``results/tune_<name>``): ``evaluations.jsonl`` (a header with the
spec and its hash, then one line per evaluation, appended and fsynced as they finish; a rerun of
the same spec replays the optimizer from these lines without re-running them and goes on, so an
interrupted study resumes to the result of an uninterrupted one; another spec in the same folder
is refused), ``best_parameters.toml`` (one table per design keyed by MRController.fmu
parameter names: paste one into a scenario's ``[controller.parameters]``), ``summary.md`` and
``summary.json`` (default against tuned, per phase and per motion; on the ensemble the median
and the 5 and 95 % percentiles of the per-sample objective; ``designs``: the seeds and the
evaluations per seed of each design; ``motions``: the motion labels of each set; ``records``:
the record each motion is; ``comparisons``: the paired verdicts), ``convergence.png`` and
``force.png`` (the objective against the peak damper force on each test motion, per design).

Spec file (TOML; unknown keys and bad values are one-line :class:`StudyError` naming the file
and the key, before anything is written)::

    name = "default"
    seeds = [1, 2, 3, 4, 5]     # the optimizer's seeds: each design is tuned once from each
    budget = 1200               # evaluations per design and seed (--budget overrides)
    population = 40             # the optimizer's population, the same for every strategy
    candidates = 5              # checkpoints of each seed's optimization scored on the validation motions
    scenario = "default"        # base scenario (shipped name or path); backend "compiled" is used
                                # ("direct" for an OpenSees structure: cosim.scenario.fastest_backend)
    controller_defaults = "shipped"   # or "hand-tuned": the reference design (see CONTROLLER_DEFAULTS)
    objective = "peak+rms"      # or "peak", "rms"
    max_peak_force_N = 0.0      # > 0: the constraint above
    settle_motion = ""          # a [[train]] label: there the estimates of every adaptive design
    max_variation_per_s = 0.0   #   must settle: total variation of log10(estimate) per second after
    max_time_at_bound = 0.0     #   2 s at most this (> 0), at a projection bound at most this fraction
    target_motion = ""          # a [[train]] label: there every adaptive design must reach
    max_J2 = 0.0                #   J2 at most this (> 0) and the mean RMS ratio over floors at
    max_rms_ratio = 0.0         #   most this (> 0)
    strategies = ["passive", "clipped-optimal", "adaptive"]   # or labels of [designs]
    ensemble = ""               # an ensemble spec (name or path): its sampled plants and motions
    ensemble_samples = 40       #   held out too, scored like the test motions (default: its samples)

    [[train]]                   # motions: a label and [ground_motion] keys of a scenario
    label = "El Centro"
    source = "elcentro"
    [[validation]]
    ...
    [[test]]
    ...

    [designs.adaptive-frozen]   # optional: a design of its own, tuned like the strategies
    strategy = "adaptive"
    fixed = { "identification.Gamma[1]" = 0.0 }   # parameters it holds

    [space.adaptive]            # MRController.fmu parameter = [low, high, "log" or "linear"];
    "reference.omega" = [0.1, 300.0, "log"]
    "identification.Gamma[*]" = [1e-4, 1.9, "log"]   # [*]: every entry, as a factor on its default
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from . import design
from . import scenario as sc
from .ensemble import append_jsonl, read_jsonl

__all__ = ["StudyError", "Dimension", "StudySpec", "load_study", "study_from_dict", "shipped_studies",
           "optimize", "run_study", "candidates", "comparisons", "motion_labels", "PENALTY", "EVALUATIONS_FILE",
           "REFERENCE_DESIGN"]

EVALUATIONS_FILE = "evaluations.jsonl"
OBJECTIVES = ("peak+rms", "peak", "rms")
#: ``controller_defaults``: the reference design of every strategy (its "default" rows, and the
#: value a ``group[*]`` factor multiplies): the FMU's shipped defaults, or the hand-tuned ones
#: from before the design study (``mr_controller_laws.HAND_TUNED_DEFAULTS``), which keep the
#: shipped study reproducible after its results became the shipped defaults
CONTROLLER_DEFAULTS = ("shipped", "hand-tuned")
PENALTY = 10.0
_SCALES = ("log", "linear")
_PHASES = ("train", "validation", "test", "ensemble")


class StudyError(ValueError):
    """A study spec that cannot run: names the file, the key, the value and what was expected."""


def _fail(where, key, value, expected) -> StudyError:
    return StudyError(f"{where}: {key} = {value!r}: {expected}")


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: an MRController.fmu parameter, or ``group[*]`` (every entry of a
    vector parameter, as a factor on its default), between ``low`` and ``high``.

    Attributes
    ----------
    name : str
        An MRController.fmu parameter, or ``group[*]``.
    low, high : float
        The searched range (in decades when ``log``).
    log : bool
        Search ``log10`` of the value.
    """

    name: str
    low: float
    high: float
    log: bool

    @property
    def bounds(self) -> tuple:
        """The optimizer's coordinates: log10 of the value for a log dimension."""
        return (math.log10(self.low), math.log10(self.high)) if self.log else (self.low, self.high)

    def value(self, u: float) -> float:
        """The parameter value of the optimizer's coordinate ``u``.

        Parameters
        ----------
        u : float
            The coordinate (``log10`` of the value when ``log``).

        Returns
        -------
        float
        """
        return 10.0 ** u if self.log else float(u)


@dataclass(frozen=True)
class StudySpec:
    """A checked design-study spec (keys in the module docstring).

    Attributes
    ----------
    name, seeds, budget, population, candidates, objective, strategies
        The ``[study]`` keys.
    base, base_name
        The base scenario and the name it was given by.
    max_peak_force_N, settle_motion, max_variation_per_s, max_time_at_bound
        The constraints on designs.
    target_motion, max_J2, max_rms_ratio
        The targets every adaptive design must reach on one training motion.
    train, validation, test
        The motions of each phase.
    spaces
        Design label -> its search space (Dimensions).
    ensemble, ensemble_name
        The held-out uncertainty ensemble.
    designs
        The designs of their own (ablations) and what they hold fixed.
    records : dict
        Set name (``train``, ``validation``, ``test``, ``ensemble``) -> the record of each motion
        (:func:`cosim.motion_sets.record_identity`).
    origin : str
        Where the spec came from (in messages).
    """
    name: str
    seeds: tuple
    budget: int
    population: int
    candidates: int
    base: sc.Scenario
    base_name: str
    objective: str
    max_peak_force_N: float
    settle_motion: str      # a training motion's label: the adaptive designs' estimates must settle there
    max_variation_per_s: float
    max_time_at_bound: float
    target_motion: str      # a training motion's label: the adaptive designs must reach the targets there
    max_J2: float
    max_rms_ratio: float
    strategies: tuple   # design labels: a strategy name, or a label of [designs]
    train: tuple        # ((label, {ground_motion changes}), ...)
    validation: tuple
    test: tuple
    spaces: tuple       # ((label, (Dimension, ...)), ...)
    ensemble: tuple = ()  # (("sample i", {scenario sections}), ...): the sampled plants and motions
    ensemble_name: str = ""
    designs: tuple = ()  # ((label, strategy, ((fixed parameter, value), ...)), ...)
    records: dict = dataclasses.field(default_factory=dict, compare=False)
    origin: str = "spec"

    def space(self, label: str) -> tuple:
        """The search space of a design.

        Parameters
        ----------
        label : str
            Design label.

        Returns
        -------
        tuple of Dimension
        """
        return dict(self.spaces)[label]

    def strategy_of(self, label: str) -> str:
        """The controller strategy of a design label.

        Parameters
        ----------
        label : str
            Design label.

        Returns
        -------
        str
        """
        for name, strategy, _ in self.designs:
            if name == label:
                return strategy
        return label

    def fixed(self, label: str) -> dict:
        """The parameters a design holds fixed (its ``[designs.<label>] fixed`` table).

        Parameters
        ----------
        label : str
            Design label.

        Returns
        -------
        dict
        """
        for name, _, fixed in self.designs:
            if name == label:
                return dict(fixed)
        return {}

    def motions(self, phase: str) -> tuple:
        """The motions of a phase.

        Parameters
        ----------
        phase : {"train", "validation", "test"}
            The phase.

        Returns
        -------
        tuple
        """
        return getattr(self, phase)

    def to_dict(self) -> dict:
        """The spec as nested dicts (the evaluations file's header; ``origin`` left out).

        Returns
        -------
        dict
        """
        d = dataclasses.asdict(self)
        d["base"] = self.base.to_dict()
        d.pop("origin")
        d.pop("records")
        return d

    def spec_hash(self) -> str:
        """sha256 of the canonical spec and of the package's physics (``build.package_hash``).

        Returns
        -------
        str
        """
        from . import build

        text = json.dumps({"spec": self.to_dict(), "fmus": build.package_hash()}, sort_keys=True, default=list)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------------
# The spec
# ---------------------------------------------------------------------------------------------
def shipped_studies() -> dict:
    """Name -> path of the study specs shipped with the package (``cosim/data/studies``).

    Returns
    -------
    dict
        Name -> path.
    """
    return sc.shipped_files("studies")


def load_study(path) -> StudySpec:
    """Read and check a study spec, or a shipped one by name (``default``).

    Parameters
    ----------
    path : str or Path
        A file, or the name of a shipped spec.

    Returns
    -------
    StudySpec
    """
    p, data = sc.read_spec_file(path, shipped_studies(), StudyError, "study spec")
    return study_from_dict(data, origin=str(p), name=p.stem, base_dir=str(p.parent))


def _int(where, key, value, low):
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise _fail(where, key, value, f"expected an integer >= {low}")
    return value


def _keys(where, table, allowed):
    if not isinstance(table, dict):
        raise _fail(where, "table", table, "expected a table")
    for k in table:
        if k not in allowed:
            raise StudyError(f"{where}: unknown key {k!r}; expected one of {sorted(allowed)}")


def _controller_parameters(n: int) -> dict:
    """MRController.fmu parameter name -> start value."""
    from fmus.controller import mr_controller_fmu as ctl

    return {v.name: v.start for v in ctl.variable_table(n) if v.causality == "parameter"}


def _dimension(where, name, value, known: dict) -> Dimension:
    key = f"{name!r}"
    if name.endswith("[*]"):
        stem = name[:-3]
        if not any(k.startswith(stem + "[") for k in known):
            raise StudyError(f"{where}: unknown parameter group {key}: no MRController.fmu parameter {stem}[i]")
    elif name not in known:
        close = sorted(k for k in known if k.split(".")[-1] == name.split(".")[-1])
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise StudyError(f"{where}: unknown parameter {key}{hint}")
    if (not isinstance(value, list) or len(value) != 3 or not isinstance(value[2], str)
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value[:2])):
        raise _fail(where, key, value, 'expected [low, high, "log" or "linear"]')
    low, high, scale = float(value[0]), float(value[1]), value[2]
    if scale not in _SCALES:
        raise _fail(where, key, value, f"the scale must be one of {list(_SCALES)}")
    if not (math.isfinite(low) and math.isfinite(high)):
        raise _fail(where, key, value, "the bounds must be finite")
    if not low < high:
        raise _fail(where, key, value, "an empty or inverted range: expected low < high")
    if scale == "log" and low <= 0.0:
        raise _fail(where, key, value, "a log range must lie above 0 (low > 0)")
    return Dimension(name, low, high, scale == "log")


def _motions(where, raw, base: sc.Scenario, base_dir: str) -> tuple:
    if not isinstance(raw, list) or not raw:
        raise _fail(where, "motions", raw, "expected one or more tables")
    out, labels = [], []
    fields = {f.name for f in dataclasses.fields(sc.GroundMotionSpec)}
    for k, m in enumerate(raw, start=1):
        w = f"{where} {k}"
        _keys(w, m, fields | {"label", "window_s"})
        label = m.get("label")
        if not isinstance(label, str) or not label:
            raise _fail(w, "label", label, "expected a non-empty string")
        changes = {key: v for key, v in m.items() if key not in ("label", "window_s")}
        if "path" in changes:
            changes["path"] = str(Path(base_dir) / changes["path"])
        window = m.get("window_s")
        if window is not None and (isinstance(window, bool) or not isinstance(window, (int, float))
                                   or not (math.isfinite(window) and window > 0)):
            raise _fail(w, "window_s", window, "expected a finite number of seconds > 0")
        try:
            s = sc.validate(sc.Scenario().replace(ground_motion=changes), w)
            sc.ground_motion(s)
        except (sc.ScenarioError, ValueError, OSError) as exc:
            raise StudyError(f"{w}: {exc}") from None
        labels.append(label)
        if window is not None:  # scenario sections (cosim.design), the run's length among them
            changes = {"ground_motion": changes, "simulation": {"duration_s": float(window)}}
        out.append((label, changes))
    if len(set(labels)) != len(labels):
        raise _fail(where, "label", labels, "labels must differ")
    return tuple(out)


def _same_building(a: sc.Scenario, b: sc.Scenario) -> bool:
    """True if two scenarios have the same building (the same M, K, C) and damper stories."""
    import numpy as np

    if a.structure.stories != b.structure.stories or tuple(a.damper.stories) != tuple(b.damper.stories):
        return False
    ma, mb = sc.structure_matrices(a), sc.structure_matrices(b)
    return all(np.array_equal(x, y) for x, y in ((ma.M, mb.M), (ma.K, mb.K), (ma.C, mb.C)))


def study_from_dict(data: dict, origin: str = "spec", name: str = "study", base_dir: str = ".") -> StudySpec:
    """Check a parsed spec (module docstring); raise StudyError on the first problem.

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
    StudySpec
    """
    w = origin
    _keys(w, data, {"name", "seeds", "budget", "population", "candidates", "scenario", "objective",
                    "max_peak_force_N", "strategies", "designs", "train", "validation", "test", "space",
                    "ensemble", "ensemble_samples", "settle_motion", "max_variation_per_s", "max_time_at_bound",
                    "target_motion", "max_J2", "max_rms_ratio",
                    "controller_defaults"})
    name = data.get("name", name)
    if not isinstance(name, str) or not name:
        raise _fail(w, "name", name, "expected a non-empty string")
    seeds = data.get("seeds", [0])
    if (not isinstance(seeds, list) or not seeds or len(set(map(repr, seeds))) != len(seeds)
            or any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in seeds)):
        raise _fail(w, "seeds", seeds, "expected a list of distinct integers >= 0 (the optimizer's seeds)")
    population = _int(w, "population", data.get("population", 40), 5)  # differential evolution needs 5
    budget = _int(w, "budget", data.get("budget", 1200), 1)
    if budget < 2 * population:
        raise _fail(w, "budget", budget, f"expected at least 2 * population = {2 * population} "
                                         "(one generation after the initial population)")
    candidates = _int(w, "candidates", data.get("candidates", 5), 1)
    objective = data.get("objective", "peak+rms")
    if objective not in OBJECTIVES:
        raise _fail(w, "objective", objective, f"expected one of {list(OBJECTIVES)}")
    force = data.get("max_peak_force_N", 0.0)
    if isinstance(force, bool) or not isinstance(force, (int, float)) or not (math.isfinite(force) and force >= 0):
        raise _fail(w, "max_peak_force_N", force, "expected a finite number >= 0 (0: no constraint)")
    limits = {}
    for key in ("max_variation_per_s", "max_time_at_bound", "max_J2", "max_rms_ratio"):
        v = data.get(key, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
            raise _fail(w, key, v, "expected a finite number >= 0 (0: no constraint)")
        limits[key] = float(v)
    settle = data.get("settle_motion", "")
    target = data.get("target_motion", "")
    base_ref = data.get("scenario", "default")
    if not isinstance(base_ref, str):
        raise _fail(w, "scenario", base_ref, "expected a scenario name or path")
    try:
        base = sc.load_referenced(base_ref, base_dir)
    except sc.ScenarioError as exc:
        raise StudyError(f"{w}: scenario = {base_ref!r}: {exc}") from None
    base = base.replace(simulation={"backend": sc.fastest_backend(base)})
    reference = data.get("controller_defaults", "shipped")
    if reference not in CONTROLLER_DEFAULTS:
        raise _fail(w, "controller_defaults", reference, f"expected one of {list(CONTROLLER_DEFAULTS)}")
    if reference == "hand-tuned":
        from fmus.controller import mr_controller_fmu, mr_controller_laws

        pinned = mr_controller_fmu.fmu_parameters(mr_controller_laws.HAND_TUNED_DEFAULTS)
        base = base.replace(controller={"parameters": {**pinned, **base.controller.parameters}})
    known = _controller_parameters(base.structure.stories)
    designs_raw = data.get("designs", {})
    _keys(f"{w} [designs]", designs_raw, set(designs_raw) if isinstance(designs_raw, dict) else set())
    designs = []
    for label, d in designs_raw.items():
        wd = f"{w} [designs.{label}]"
        _keys(wd, d, {"strategy", "fixed"})
        strategy = d.get("strategy")
        if strategy not in sc.STRATEGIES:
            raise _fail(wd, "strategy", strategy, f"expected one of {list(sc.STRATEGIES)}")
        fixed = d.get("fixed", {})
        _keys(f"{wd} fixed", fixed, set(known))
        for k, v in fixed.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _fail(f"{wd} fixed", k, v, "expected a finite number")
        designs.append((label, strategy, tuple(sorted((k, float(v)) for k, v in fixed.items()))))
    labels = set(sc.STRATEGIES) | {d[0] for d in designs}
    strategies = data.get("strategies", list(sc.STRATEGIES))
    if (not isinstance(strategies, list) or not strategies or len(set(strategies)) != len(strategies)
            or any(s not in labels for s in strategies)):
        raise _fail(w, "strategies", strategies, f"expected distinct entries of {sorted(labels)} (strategies, "
                                                 "or labels of [designs])")
    motions = {phase: _motions(f"{w} [[{phase}]]", data.get(phase), base, base_dir) for phase in _PHASES[:3]}
    for key, value in (("settle_motion", settle), ("target_motion", target)):
        if value and value not in [label for label, _ in motions["train"]]:
            raise _fail(w, key, value, f"expected the label of a [[train]] motion "
                                       f"{[label for label, _ in motions['train']]}")
    ens_ref = data.get("ensemble", "")
    ensemble_cases = ()
    if ens_ref:
        from . import ensemble as ens

        if not isinstance(ens_ref, str):
            raise _fail(w, "ensemble", ens_ref, "expected an ensemble spec name or path")
        ens_path = Path(base_dir) / ens_ref
        try:
            espec = ens.load_spec(ens_path if ens_path.is_file() else ens_ref)
        except ens.EnsembleError as exc:
            raise StudyError(f"{w}: ensemble = {ens_ref!r}: {exc}") from None
        if not _same_building(espec.base, base):
            raise _fail(w, "ensemble", ens_ref, f"an ensemble whose scenario has the study's building "
                        f"({base.structure.stories} floors, scenario {base_ref!r}): its samples scatter the "
                        f"plant around its own building ({espec.base.structure.stories} floors)")
        n_samples = _int(w, "ensemble_samples", data.get("ensemble_samples", espec.samples), 1)
        ensemble_cases = tuple((f"sample {i} ({ens.sample_parameters(espec, i)['motion']})",
                                ens.sample_parameters(espec, i)["scenario_changes"]) for i in range(n_samples))
    from . import motion_sets

    try:
        records = motion_sets.check_independent({**motions, "ensemble": ensemble_cases}, w,
                                                ensemble_excludes=("train", "validation"))
    except (motion_sets.MotionSetError, OSError) as exc:
        raise StudyError(str(exc)) from None
    space_raw = data.get("space", {})
    _keys(f"{w} [space]", space_raw, labels)
    spaces = []
    for strategy in strategies:
        table = space_raw.get(strategy)
        ws = f"{w} [space.{strategy}]"
        if not isinstance(table, dict) or not table:
            raise _fail(ws, "table", table, "expected one or more parameters to search")
        spaces.append((strategy, tuple(_dimension(ws, k, v, known) for k, v in table.items())))
    return StudySpec(name=name, seeds=tuple(seeds), budget=budget, population=population, candidates=candidates,
                     base=base, base_name=base_ref, objective=objective, max_peak_force_N=float(force),
                     settle_motion=settle, target_motion=target, **limits,
                     strategies=tuple(strategies), train=motions["train"], validation=motions["validation"],
                     test=motions["test"], spaces=tuple(spaces), designs=tuple(designs), ensemble=ensemble_cases,
                     ensemble_name=ens_ref, records=records, origin=origin)


# ---------------------------------------------------------------------------------------------
# Parameters and scores
# ---------------------------------------------------------------------------------------------
def parameters_of(spec: StudySpec, label: str, x: Optional[Sequence[float]]) -> dict:
    """MRController.fmu parameters of design ``label`` at the optimizer point ``x`` (None: its
    defaults: the shipped defaults with the design's fixed parameters). A ``group[*]`` dimension
    is a factor on each entry's default (the fixed value, else the base scenario's, else the
    FMU's start value)."""
    fixed = spec.fixed(label)
    if x is None:
        return fixed
    known = {**_controller_parameters(spec.base.structure.stories), **spec.base.controller.parameters, **fixed}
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
        parts.append(_case_score(spec, m))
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


def _evaluate_chunk(base: sc.Scenario, strategy: str, param_sets: list, motions: tuple) -> list:
    """Worker side: evaluations as JSON-ready dicts (what a Dask task returns)."""
    return [dataclasses.asdict(e) for e in design.evaluate_many(base, strategy, param_sets, motions)]


# ---------------------------------------------------------------------------------------------
# The evaluations file (resume)
# ---------------------------------------------------------------------------------------------
def _key(strategy: str, phase: str, x) -> str:
    return json.dumps([strategy, phase, None if x is None else [float(u) for u in x]])


def _read(path: Path) -> tuple:
    """(header or None, {key: row}) of the evaluations file; a last line cut short by a crash
    is ignored and cut off."""
    return read_jsonl(path, lambda obj: _key(obj["strategy"], obj["phase"], obj["x"]), repair=True)


class _Evaluator:
    """Evaluates batches of optimizer points, from the file where done, else on the workers, and
    appends what it ran to the file."""

    def __init__(self, spec: StudySpec, fh, rows: dict, client=None, n_workers: int = 1,
                 progress: Optional[Callable[[int], None]] = None, on_row: Optional[Callable] = None):
        self.spec, self.fh, self.rows, self.client = spec, fh, rows, client
        self.n_workers = max(n_workers, 1)
        self.progress, self.on_row = progress, on_row

    def run(self, strategy: str, phase: str, points: list) -> list:
        """Rows (dicts with "score") of ``points`` (optimizer coordinates, or None: defaults)."""
        keys = [_key(strategy, phase, x) for x in points]
        todo = list({k: x for k, x in zip(keys, points) if k not in self.rows}.items())  # each new key once
        if todo:
            motions = self.spec.motions(phase)
            sets = [parameters_of(self.spec, strategy, x) for _, x in todo]
            size = max(1, math.ceil(len(sets) / (2 * self.n_workers)))
            chunks = [list(range(i, min(i + size, len(sets)))) for i in range(0, len(sets), size)]
            kind = self.spec.strategy_of(strategy)
            if self.client is None:
                results = [_evaluate_chunk(self.spec.base, kind, [sets[i] for i in c], motions) for c in chunks]
            else:
                futures = [self.client.submit(_evaluate_chunk, self.spec.base, kind, [sets[i] for i in c],
                                              motions, pure=False) for c in chunks]
                results = self.client.gather(futures)
            evs = [e for chunk in results for e in chunk]
            for (k, x), params, ev in zip(todo, sets, evs):
                row = {"strategy": strategy, "phase": phase, "x": None if x is None else [float(u) for u in x],
                       "parameters": params, "score": score_of(self.spec, design.Evaluation(**ev), strategy),
                       "motions": ev["motions"], "error": ev["error"]}
                append_jsonl(self.fh, row)
                self.rows[k] = row
                if self.progress:
                    self.progress(1)
                if self.on_row:
                    self.on_row(row)
        return [self.rows[k] for k in keys]


# ---------------------------------------------------------------------------------------------
# The optimizer
# ---------------------------------------------------------------------------------------------
def optimize(bounds: Sequence[tuple], evaluate_batch: Callable[[list], list], budget: int, population: int,
             seed: int) -> dict:
    """Differential evolution of ``evaluate_batch`` (points -> scores, a whole generation per
    call) over ``bounds``, with exactly ``population * (budget // population)`` evaluations:
    a seeded Latin hypercube of ``population`` points, then ``budget // population - 1``
    generations; no polishing, no early stop (module docstring: ``atol = -inf``, so that scipy's
    convergence test never holds; the count is checked). Returns ``{"x", "score", "evaluations"}``.

    Parameters
    ----------
    bounds : sequence of tuple
        ``(low, high)`` per coordinate.
    evaluate_batch : callable
        Points -> scores, a whole generation per call.
    budget : int
        Evaluations.
    population : int
        Population size (>= 5).
    seed : int
        The optimizer's seed.

    Returns
    -------
    dict
        ``{"x": best point, "score": float, "evaluations": int}``.

    Raises
    ------
    RuntimeError
        If the optimizer made another number of evaluations than ``population * (budget // population)``.
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    dim = len(bounds)
    lo = np.array([b[0] for b in bounds], dtype=float)
    hi = np.array([b[1] for b in bounds], dtype=float)
    init = lo + qmc.LatinHypercube(d=dim, rng=np.random.default_rng([seed, 1])).random(population) * (hi - lo)
    count = [0]

    def func(xs):
        pts = [list(map(float, col)) for col in np.atleast_2d(xs).T] if np.ndim(xs) == 2 else [list(map(float, xs))]
        count[0] += len(pts)
        return np.asarray(evaluate_batch(pts), dtype=float)

    generations = budget // population - 1
    # tol = 0 and atol = -inf: the convergence test std(energies) <= atol + tol |mean| never holds,
    # also for a population collapsed to one score (std 0), which tol = atol = 0 would stop
    res = differential_evolution(func, list(zip(lo, hi)), maxiter=generations, init=init, tol=0.0, atol=-math.inf,
                                 polish=False, updating="deferred", vectorized=True, rng=np.random.default_rng(seed))
    expected = population * (budget // population)
    if count[0] != expected or res.nit != generations:
        raise RuntimeError(f"differential evolution made {count[0]} evaluations in {res.nit} generations "
                           f"({res.message}); expected exactly {expected} in {generations}")
    return {"x": [float(u) for u in res.x], "score": float(res.fun), "evaluations": count[0]}


# ---------------------------------------------------------------------------------------------
# The study
# ---------------------------------------------------------------------------------------------
def _connect(scheduler, workers):
    from .ensemble import connect

    return connect(scheduler, workers, 10.0)


def run_study(spec: StudySpec, out_dir, *, scheduler: Optional[str] = None, workers: Optional[int] = None,
              progress: Optional[Callable[[int, int], None]] = None, on_row: Optional[Callable] = None) -> dict:
    """Tune every strategy of ``spec``, choose by validation, score on the test motions, write
    the outputs (module docstring). ``workers=1`` without ``scheduler``: in-process, no Dask.
    ``progress(done, total)`` after each evaluation; ``on_row(row)`` after each is on disk (a
    test hook). Returns the summary dict.

    Parameters
    ----------
    spec : StudySpec
        The spec.
    out_dir : str or Path
        Results folder.
    scheduler : str, optional
        A Dask scheduler's address.
    workers : int, optional
        Local workers (1: no Dask).
    progress : callable, optional
        ``progress(done, total)``.
    on_row : callable, optional
        Test hook, after each evaluation is on disk.

    Returns
    -------
    dict
        The summary.
    """
    out_dir = Path(out_dir)
    path = out_dir / EVALUATIONS_FILE
    spec_hash = spec.spec_hash()
    header, rows = _read(path)
    if header is not None and header.get("spec_hash") != spec_hash:
        raise StudyError(f"{path}: holds evaluations of another spec or physics (spec hash "
                         f"{header.get('spec_hash')!r}, this one {spec_hash!r}): use another --out folder or "
                         "remove the file")
    per = spec.population * (spec.budget // spec.population)
    n_seeds = len(spec.seeds)
    # training, checkpoints (validation and training), each seed's test, defaults and tuned
    total = len(spec.strategies) * n_seeds * (per + 2 * spec.candidates + 1) + len(spec.strategies) * 10
    done = [0]

    def tick(k):
        done[0] += k
        if progress:
            progress(min(done[0], total), total)

    client, cluster = (None, None) if (scheduler is None and workers == 1) else _connect(scheduler, workers)
    n_workers = 1 if client is None else max(len(client.scheduler_info().get("workers", {})), 1)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = {"spec": spec.name, "spec_hash": spec_hash, "objective": spec.objective,
               "designs": {}, "motions": motion_labels(spec), "records": dict(spec.records), "strategies": {}}
    try:
        with open(path, "a", encoding="utf-8") as fh:
            if header is None:
                from .master import package_versions

                append_jsonl(fh, {"kind": "mr-cosim tune", "spec_hash": spec_hash, "spec": spec.to_dict(),
                                  "versions": package_versions()})
            ev = _Evaluator(spec, fh, rows, client, n_workers, tick, on_row)
            t0 = time.perf_counter()
            for strategy in spec.strategies:
                summary["strategies"][strategy] = entry = _tune_design(spec, strategy, ev)
                summary["designs"][strategy] = {"seeds": [s["seed"] for s in entry["seeds"]],
                                                "evaluations": [s["evaluations"] for s in entry["seeds"]]}
            summary["comparisons"] = comparisons(spec, summary)
            summary["wall_time_s"] = time.perf_counter() - t0
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    if progress:
        progress(total, total)
    summary["files"] = [str(p) for p in write_outputs(spec, summary, rows, out_dir)]
    return summary


def identification_report(spec: StudySpec, label: str, phases: dict) -> dict:
    """The damper estimates of a design on each training motion (variation per second, time at
    a bound, force prediction NRMSE after 2 s) and, for an adaptive design with adaptation, the
    force prediction NRMSE of the same design with every adaptation gain 0 (the frozen prior):
    the identification must predict no worse than that."""
    from .experiments import frozen_gains

    out = {motion: {k: m[k] for k in ("variation_per_s", "at_bound", "force_nrmse")}
           for motion, m in phases["train"]["motions"].items()}
    if spec.strategy_of(label) != "adaptive":
        return out
    params = phases["train"]["parameters"]
    frozen = design.evaluate(spec.base, "adaptive", {**params, **frozen_gains(spec.base.structure.stories)}, spec.train)
    for motion, m in frozen.motions.items():
        out[motion]["force_nrmse_frozen"] = m["force_nrmse"]
    return out


def _tune_design(spec: StudySpec, label: str, ev: "_Evaluator") -> dict:
    """One design: tuned from every seed, chosen by validation over all seeds' checkpoints (and
    each seed's own choice, for the spread), scored on every phase."""
    dims = spec.space(label)
    seeds, pool, keys = [], [None], {_key(label, "", None): 0}
    for seed in spec.seeds:
        history = []

        def batch(points, h=history):
            scores = [r["score"] for r in ev.run(label, "train", points)]
            h.extend(zip(points, scores))
            return scores

        res = optimize([d.bounds for d in dims], batch, spec.budget, spec.population, seed)
        mine = []
        for x in candidates(spec, history):
            k = _key(label, "", x)
            if k not in keys:
                keys[k] = len(pool)
                pool.append(x)
            mine.append(keys[k])
        seeds.append({"seed": seed, "evaluations": res["evaluations"], "optimizer_best": res, "checkpoints": mine})
    val = [r["score"] for r in ev.run(label, "validation", pool)]
    train = [r["score"] for r in ev.run(label, "train", pool)]

    def choose(indices):
        meets = [i for i in indices if train[i] < PENALTY] or list(indices)
        return min(meets, key=lambda i: (val[i], i))  # among those meeting the constraints

    best = choose(range(len(pool)))
    chosen = pool[best]
    entry = {"dimensions": [d.name for d in dims],
             "candidates": [{"x": x, "train": t, "validation": v,
                             "seeds": [s["seed"] for s in seeds if i in s["checkpoints"]]}
                            for i, (x, t, v) in enumerate(zip(pool, train, val))],
             "chosen": {"x": chosen, "parameters": parameters_of(spec, label, chosen), "candidate": best,
                        "is_default": chosen is None}}
    for s in seeds:  # each seed's own design: validation chooses among its checkpoints
        s["chosen"] = i = choose(s["checkpoints"])
        for phase in ("train", "validation", "test"):
            if spec.motions(phase):
                row = ev.run(label, phase, [pool[i]])[0]
                s[phase] = objective_of(spec, row["motions"]) if not row["error"] else math.inf
    entry["seeds"] = seeds
    entry["spread"] = {phase: _spread([s[phase] for s in seeds]) for phase in ("train", "validation", "test")
                       if spec.motions(phase)}
    for which, x in (("default", None), ("tuned", chosen)):
        entry[which] = {phase: _phase_row(ev.run(label, phase, [x])[0], spec)
                        for phase in _PHASES if spec.motions(phase)}
        entry[which]["identification"] = identification_report(spec, label, entry[which])
    return entry


def _spread(values: list) -> dict:
    v = np.asarray(values, dtype=float)
    return {"min": float(v.min()), "median": float(np.median(v)), "max": float(v.max()),
            "std": float(v.std(ddof=1)) if v.size > 1 else 0.0}


def motion_labels(spec: StudySpec) -> dict:
    """The motion labels of each set (``summary.json``'s ``motions``).

    Parameters
    ----------
    spec : StudySpec
        The spec.

    Returns
    -------
    dict
        ``{"training": [...], "validation": [...], "test": [...], "ensemble": [...]}``.
    """
    return {"training": [m[0] for m in spec.train], "validation": [m[0] for m in spec.validation],
            "test": [m[0] for m in spec.test], "ensemble": [m[0] for m in spec.ensemble]}


#: the design every other one is compared with (when the study has it)
REFERENCE_DESIGN = "adaptive"


def comparisons(spec: StudySpec, summary: dict) -> list:
    """The paired verdicts (:mod:`cosim.paired`): the tuned :data:`REFERENCE_DESIGN` against
    every other tuned design, on the test motions and on the ensemble samples; the objective
    per case, and beside it the mean over the cases of the peak damper force and of the peak
    inter-story drift of both designs.

    Parameters
    ----------
    spec : StudySpec
        The spec.
    summary : dict
        The study's summary (its ``strategies``).

    Returns
    -------
    list of dict
        ``{"a", "b", "motions", "n", "mean_difference", "ci95", "wins_a", "ties", "p_value",
        "significant", "differences", "peak_force_N": [a, b], "peak_drift_m": [a, b]}``.
    """
    from .paired import paired

    designs = summary["strategies"]
    if REFERENCE_DESIGN not in designs:
        return []
    out = []
    for phase, cases in (("test", spec.test), ("ensemble", spec.ensemble)):
        if len(cases) < 2:
            continue
        labels = [c[0] for c in cases]
        a = designs[REFERENCE_DESIGN]["tuned"][phase]["motions"]
        for other, e in designs.items():
            b = e["tuned"][phase]["motions"]
            if other == REFERENCE_DESIGN or any(k not in a or k not in b for k in labels):
                continue  # a failed run has no score to pair
            stats = paired([_case_score(spec, a[k]) for k in labels], [_case_score(spec, b[k]) for k in labels],
                           seed=spec.seeds[0])
            out.append({"a": REFERENCE_DESIGN, "b": other, "motions": phase, **stats,
                        "peak_force_N": [float(np.mean([m[k]["peak_force_N"] for k in labels])) for m in (a, b)],
                        "peak_drift_m": [float(np.mean([m[k]["peak_drift_m"] for k in labels])) for m in (a, b)]})
    return out


def candidates(spec: StudySpec, history: list) -> list:
    """The checkpoints of one optimization that the validation motions choose from: the best
    training design so far at ``candidates`` evenly spaced points of it (after 1/K, 2/K, ...,
    all of its evaluations; repeats dropped). Early stopping by validation: a design the
    optimizer kept refining on the training motions is chosen only if the held-out validation
    motions agree (the defaults are added by the caller: they win if no tuned design beats
    them there).

    Parameters
    ----------
    spec : StudySpec
        The spec (``candidates``).
    history : list
        ``(x, training score)`` of every evaluation of the optimization, in order.

    Returns
    -------
    list
        Optimizer points.
    """
    out, seen = [], set()
    n = len(history)
    for k in range(1, spec.candidates + 1):
        upto = history[:max(1, round(k * n / spec.candidates))]
        best = min(upto, key=lambda r: r[1])[0]
        if json.dumps(best) not in seen:
            seen.add(json.dumps(best))
            out.append(best)
    return out


def objective_of(spec: StudySpec, motions: dict) -> float:
    """The objective without the constraints' penalty (mean over the motions)."""
    parts = [_case_score(spec, m) for m in motions.values()]
    return sum(parts) / len(parts) if parts else math.inf


def _phase_row(row: dict, spec: StudySpec) -> dict:
    out = {"score": row["score"], "objective": objective_of(spec, row["motions"]) if not row["error"] else math.inf,
           "motions": row["motions"], "error": row["error"], "parameters": row["parameters"]}
    out["constraints_met"] = out["score"] == out["objective"]
    if row["motions"]:
        per = [_case_score(spec, m) for m in row["motions"].values()]
        out["percentiles_5_50_95"] = [float(v) for v in np.percentile(per, [5.0, 50.0, 95.0])]
        for key in ("peak_force_N", "peak_drift_m"):  # mean over the motions
            out[key] = float(np.mean([m[key] for m in row["motions"].values()]))
    return out


def _case_score(spec: StudySpec, m: dict) -> float:
    n = len(m["peak"])
    peak, rms = sum(m["peak"]) / n, sum(m["rms"]) / n
    return {"peak+rms": (peak + rms) / 2.0, "peak": peak, "rms": rms}[spec.objective]


def _toml_value(v: float) -> str:
    r = repr(float(v))
    return r if ("e" in r or "." in r) else r + ".0"


def write_outputs(spec: StudySpec, summary: dict, rows: dict, out_dir: Path) -> list:
    """best_parameters.toml, summary.json, summary.md, convergence.png."""
    files = []
    lines = [f"# Chosen designs of study {spec.name!r} (mr-cosim tune; spec hash {summary['spec_hash']}).",
             "# Each table is a [controller.parameters] table for its strategy."]
    for strategy, e in summary["strategies"].items():
        t = e["tuned"]
        note = " (the defaults won on the validation motions)" if e["chosen"]["is_default"] else ""
        d = e["default"]
        scores = ", ".join(f"{ph} {t[ph]['objective']:.4f}" for ph in ("train", "validation", "test"))
        defaults = ", ".join(f"{d[ph]['objective']:.4f}" for ph in ("train", "validation", "test"))
        lines += ["", f"# {strategy}{note}: {scores} (defaults: {defaults})", f'["{strategy}"]']
        lines += [f'"{k}" = {_toml_value(v)}' for k, v in sorted(e["chosen"]["parameters"].items())]
    p = out_dir / "best_parameters.toml"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    files.append(p)
    p = out_dir / "summary.json"
    p.write_text(json.dumps(summary, indent=2, default=list), encoding="utf-8")
    files.append(p)
    p = out_dir / "summary.md"
    p.write_text(summary_markdown(spec, summary), encoding="utf-8")
    files.append(p)
    files.append(convergence_figure(spec, rows, out_dir / "convergence.png"))
    files.append(force_figure(spec, summary, out_dir / "force.png"))
    return files


def summary_markdown(spec: StudySpec, summary: dict) -> str:
    """The study's tables: per strategy, default and tuned, per phase; then per motion."""
    phases = [ph for ph in _PHASES if spec.motions(ph)]
    per = spec.population * (spec.budget // spec.population)
    out = [f"Objective `{spec.objective}` (lower is better; 1 = uncontrolled), {per} evaluations per design and "
           f"seed, {len(spec.seeds)} seeds ({', '.join(map(str, spec.seeds))}); motions: {len(spec.train)} training, "
           f"{len(spec.validation)} validation, {len(spec.test)} test, {len(spec.ensemble)} ensemble samples.", ""]
    head = ["train", "validation", "test"]
    if "ensemble" in phases:
        head.append(f"ensemble `{spec.ensemble_name}` ({len(spec.ensemble)} samples): median [5 %, 95 %]")
    out += ["| design | parameters | " + " | ".join(head) + " |", "|---|---|" + "---|" * len(head)]
    for strategy, e in summary["strategies"].items():
        for label in ("default", "tuned"):
            cells = [f"{e[label][ph]['objective']:.4f}" + ("" if e[label][ph]["constraints_met"] else " *")
                     for ph in ("train", "validation", "test")]
            if "ensemble" in phases:
                p5, p50, p95 = e[label]["ensemble"]["percentiles_5_50_95"]
                cells.append(f"{p50:.4f} [{p5:.4f}, {p95:.4f}]")
            out.append(f"| {strategy} | {label} | " + " | ".join(cells) + " |")
    if any(not e[d][ph]["constraints_met"] for e in summary["strategies"].values() for d in ("default", "tuned")
           for ph in ("train", "validation", "test")):
        out += ["", "\\* breaks a constraint of the study (the objective is shown without the penalty the optimizer "
                "saw)."]
    out += ["", "Spread over the optimizer's seeds: each seed's own design (validation's choice among its "
            "checkpoints), min / median / max of the objective, and the evaluations each seed made:", "",
            "| design | evaluations per seed | train | validation | test |", "|---|---|---|---|---|"]
    for strategy, e in summary["strategies"].items():
        cells = [" / ".join(f"{e['spread'][ph][k]:.4f}" for k in ("min", "median", "max")) if ph in e["spread"]
                 else "-" for ph in ("train", "validation", "test")]
        out.append(f"| {strategy} | {', '.join(str(s['evaluations']) for s in e['seeds'])} | " + " | ".join(cells)
                   + " |")
    out += ["", "Force and drift beside the objective, tuned designs: mean over the motions of the peak damper force "
            "[N] and of the peak inter-story drift [mm]:", "",
            "| design | " + " | ".join(f"{ph} force / drift" for ph in phases) + " |", "|---|" + "---|" * len(phases)]
    for strategy, e in summary["strategies"].items():
        cells = [f"{e['tuned'][ph]['peak_force_N']:.0f} / {1e3 * e['tuned'][ph]['peak_drift_m']:.2f}"
                 if "peak_force_N" in e["tuned"][ph] else "-" for ph in phases]
        out.append(f"| {strategy} | " + " | ".join(cells) + " |")
    if summary.get("comparisons"):
        out += ["", f"Paired verdicts, tuned designs: {REFERENCE_DESIGN} minus the other, per motion or sample, of the "
                "objective (negative: the adaptive design is better); mean, bootstrap 95 % interval, wins of the "
                "adaptive design, Wilcoxon signed-rank p; 'no significant difference' unless the interval excludes "
                "0 and p < 0.05; mean peak force of both:", "",
                "| against | motions | n | mean difference | 95 % interval | wins | p | verdict | peak force [N] |",
                "|---|---|---|---|---|---|---|---|---|"]
        for c in summary["comparisons"]:
            verdict = ("no significant difference" if not c["significant"] else
                       f"{c['a'] if c['mean_difference'] < 0 else c['b']} better")
            out.append(f"| {c['b']} | {c['motions']} | {c['n']} | {c['mean_difference']:+.4f} | "
                       f"[{c['ci95'][0]:+.4f}, {c['ci95'][1]:+.4f}] | {c['wins_a']} of {c['n']} | {c['p_value']:.3g} | "
                       f"{verdict} | {c['peak_force_N'][0]:.0f} vs {c['peak_force_N'][1]:.0f} |")
    out += ["", "Per motion: mean over floors of peak / uncontrolled peak and of RMS / uncontrolled RMS.", "",
            "| phase | motion | " + " | ".join(f"{s} {d}" for s in summary["strategies"] for d in ("default", "tuned"))
            + " |", "|---|---|" + "---|" * (2 * len(summary["strategies"]))]
    for phase in ("train", "validation", "test"):
        for label, _ in spec.motions(phase):
            cells = []
            for e in summary["strategies"].values():
                for d in ("default", "tuned"):
                    m = e[d][phase]["motions"].get(label)
                    cells.append("-" if m is None else f"{np.mean(m['peak']):.3f} / {np.mean(m['rms']):.3f}")
            out.append(f"| {phase} | {label} | " + " | ".join(cells) + " |")
    names = list(summary["strategies"])
    out += ["", "Per floor on the held-out test motions, tuned designs: peak / uncontrolled peak and RMS / "
            "uncontrolled RMS of floors 1, 2, 3, ...:", "",
            "| motion | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, _ in spec.motions("test"):
        cells = []
        for e in summary["strategies"].values():
            m = e["tuned"]["test"]["motions"].get(label)
            cells.append("-" if m is None else " ".join(f"{v:.3f}" for v in m["peak"]) + " / "
                         + " ".join(f"{v:.3f}" for v in m["rms"]))
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    out += ["", "The damper estimates after 2 s of each training motion (variation: total variation of "
            "log10(estimate) per second, the largest of the five; at bound: the largest fraction of the time "
            "an estimate sits at a projection bound; NRMSE: force prediction error, with adaptation and with "
            "every adaptation gain 0):", "",
            "| design | parameters | motion | variation [1/s] | at bound | NRMSE | NRMSE frozen |",
            "|---|---|---|---|---|---|---|"]
    for strategy, e in summary["strategies"].items():
        if spec.strategy_of(strategy) != "adaptive":
            continue
        for label in ("default", "tuned"):
            for motion, d in e[label]["identification"].items():
                frozen = d.get("force_nrmse_frozen")
                out.append(f"| {strategy} | {label} | {motion} | {d['variation_per_s']:.2f} | {d['at_bound']:.2f} | "
                           f"{d['force_nrmse']:.3f} | {'-' if frozen is None else f'{frozen:.3f}'} |")
    out += ["", "Chosen parameters (MRController.fmu names):", ""]
    for strategy, e in summary["strategies"].items():
        params = ", ".join(f"`{k}` = {v:.6g}" for k, v in sorted(e["chosen"]["parameters"].items())) or "-"
        which = ("the defaults won on the validation motions" if e["chosen"]["is_default"] else
                 f"checkpoint {e['chosen']['candidate']} of {len(e['candidates']) - 1}, of seed "
                 + ", ".join(map(str, e["candidates"][e["chosen"]["candidate"]]["seeds"])))
        out.append(f"- {strategy} ({which}): {params}")
    return "\n".join(out) + "\n"


def force_figure(spec: StudySpec, summary: dict, path: Path) -> Path:
    """The objective against the peak damper force on each test motion, one colour per tuned
    design, its mean over the motions as a large marker: a design that buys acceleration with
    force is seen doing it.

    Parameters
    ----------
    spec : StudySpec
        The spec.
    summary : dict
        The study's summary.
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.6), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    phase = "test" if spec.test else "train"
    for k, (strategy, e) in enumerate(summary["strategies"].items()):
        motions = e["tuned"][phase]["motions"].values()
        force = [m["peak_force_N"] for m in motions]
        score = [_case_score(spec, m) for m in motions]
        color = f"C{k % 10}"
        ax.scatter(force, score, s=12, color=color, alpha=0.5)
        if force:
            ax.scatter([np.mean(force)], [np.mean(score)], s=90, color=color, edgecolor="k", marker="D",
                       label=strategy)
    ax.set_xlabel("peak damper force [N]")
    ax.set_ylabel(f"objective ({spec.objective}; 1 = uncontrolled)")
    ax.set_title(f"Design study {spec.name!r}: {phase} motions, tuned designs (diamond: mean)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path


def convergence_figure(spec: StudySpec, rows: dict, path: Path) -> Path:
    """Best training objective so far (of the designs meeting every constraint) against
    evaluations, one line per design; the axis shows the range after the first 5 %."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    tops, lows = [], []
    for strategy in spec.strategies:
        scores = np.array([r["score"] for r in rows.values() if r["strategy"] == strategy and r["phase"] == "train"
                           and r["x"] is not None])
        feasible = np.flatnonzero(scores < PENALTY)  # designs that meet every constraint
        if feasible.size:
            best = np.minimum.accumulate(np.where(scores < PENALTY, scores, np.inf)[feasible[0]:])
            x = np.arange(feasible[0] + 1, scores.size + 1)
            ax.plot(x, best, label=f"{strategy} ({scores.size} distinct designs)")
            tops.append(best[min(best.size - 1, max(1, best.size // 20))])
            lows.append(best[-1])
    if lows:
        span = max(tops) - min(lows)
        ax.set_ylim(min(lows) - 0.1 * span, max(tops) + 0.1 * span)
    ax.set_xlabel("evaluations, the seeds one after the other (distinct designs; a design proposed again is not "
                  "run again)")
    ax.set_ylabel(f"best training objective ({spec.objective})")
    ax.set_title(f"Design study {spec.name!r}: differential evolution, equal budgets")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    return path
