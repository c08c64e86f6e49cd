"""A design study spec (TOML): the strategies' search spaces, the motions of each phase, strictly checked."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...scenarios import scenario as sc, strict_toml

__all__ = ["Dimension", "EVALUATIONS_FILE", "PENALTY", "REFERENCE_DESIGN", "StudyError", "StudySpec", "load_study", "shipped_studies", "study_from_dict"]


#: the design every other one is compared with (when the study has it)
REFERENCE_DESIGN = "adaptive"


EVALUATIONS_FILE = "evaluations.jsonl"
OBJECTIVES = ("peak+rms", "peak", "rms")
#: ``controller_defaults``: the reference design of every strategy (its "default" rows, and the
#: value a ``group[*]`` factor multiplies): the FMU's shipped defaults, or the hand-tuned ones
#: from before the design study (``mr_controller_laws.HAND_TUNED_DEFAULTS``), which keep the
#: shipped study reproducible after its results became the shipped defaults
CONTROLLER_DEFAULTS = ("shipped", "hand-tuned")
PENALTY = 10.0
_SCALES = ("log", "linear")
PHASES = ("train", "validation", "test", "ensemble")


class StudyError(ValueError):
    """A study spec that cannot run: names the file, the key, the value and what was expected."""


def _fail(where, key, value, expected) -> StudyError:
    return strict_toml.fail(StudyError, where, key, value, expected)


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
        (:func:`cosim.scenarios.motion_sets.record_identity`).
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
        from ...builds import build

        text = json.dumps({"spec": self.to_dict(), "fmus": build.package_hash()}, sort_keys=True, default=list)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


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
    return strict_toml.integer(StudyError, where, key, value, low)


def _keys(where, table, allowed):
    strict_toml.check_keys(StudyError, where, table, allowed)


def controller_parameters(n: int) -> dict:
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
        if window is not None:  # scenario sections (cosim.studies.design), the run's length among them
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
    known = controller_parameters(base.structure.stories)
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
    motions = {phase: _motions(f"{w} [[{phase}]]", data.get(phase), base, base_dir) for phase in PHASES[:3]}
    for key, value in (("settle_motion", settle), ("target_motion", target)):
        if value and value not in [label for label, _ in motions["train"]]:
            raise _fail(w, key, value, f"expected the label of a [[train]] motion "
                                       f"{[label for label, _ in motions['train']]}")
    ens_ref = data.get("ensemble", "")
    ensemble_cases = ()
    if ens_ref:
        from .. import ensemble as ens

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
    from ...scenarios import motion_sets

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


