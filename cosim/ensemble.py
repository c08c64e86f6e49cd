"""Monte Carlo ensembles on Dask: how robust is each strategy when the models are wrong?

``mr-cosim ensemble SPEC.toml`` runs many *samples*. A sample is one sampled plant (story
masses, stiffnesses and damping of a shear frame scattered around the nominal structure; for a
building given by its matrices, M, K and C scaled floor by floor, ``A' = D A D`` with ``D =
diag(sqrt(f_i))``, which keeps them symmetric and definite; the plant damper's parameters
scattered around their preset) and one sampled ground motion, and it
is run for every strategy of the spec: on the compiled closed loop (a chunk of samples per Dask
task, one batch call each) or through the three FMUs (a sample per task), as ``backend`` says.
The controllers keep their nominal model (the base scenario's structure, the LuGre fit of the
damper; the sample's ``[controller.parameters]`` pin the ``nominal.*`` matrices): only the plant changes, so the ensemble measures what each strategy loses when its model is
wrong. Every strategy sees the identical samples (paired comparison).

Determinism: sample ``i`` draws everything from ``numpy.random.default_rng([seed, i])`` in a
fixed order (structure factors, damper factors, motion), so its results do not depend on which
worker ran it, in which order, or whether Dask ran it at all (:func:`run_serial` is the plain
loop; the test compares the two bit for bit).

Spec file (TOML, every key below; unknown keys and bad values are one-line
:class:`EnsembleError` naming the file and the key, raised before any work)::

    name = "default"            # the output's name (default: the file's stem)
    samples = 32                # number of samples (>= 1)
    seed = 2026                 # master seed (integer >= 0)
    strategies = ["uncontrolled", "adaptive"]   # keys of experiments.COMPARE_CASES;
                                # "uncontrolled" is always run (the J criteria need it)
    scenario = "default"        # base scenario: shipped name or path relative to this file
    duration_s = 0.0            # > 0: simulate only this long; 0: the whole motion
    backend = "auto"            # "compiled" (the C closed loop), "fmu" (the FMUs), "direct";
                                # "auto": compiled where a C compiler is found, else fmu

    [structure]                 # relative scatter of every story's parameters (0: none)
    distribution = "uniform"    # "uniform": factor 1 + r U(-1, 1), r < 1;
                                # "lognormal": mean 1, coefficient of variation r
    masses = 0.3
    stiffnesses = 0.3
    damping = 0.3

    [damper]
    plant = "spencer1997"       # the plant damper preset: "spencer1997" (Bouc-Wen: model
                                # mismatch with the controller's LuGre model) or
                                # "lugre_fit_spencer" (LuGre: the matched case)
    distribution = "uniform"    # as for [structure]
    [damper.scatter]            # relative scatter per parameter, short MRDamper names:
    c0a = 0.2                   # Bouc-Wen c0a c0b k0 c1a c1b k1 x0 alpha_a alpha_b gamma beta
                                # A n eta; LuGre sigma_a sigma_0 sigma_1 sigma_2 sigma_b a0

    [[motion]]                  # one table per motion family; sample i uses family i mod n
    label = "El Centro"         # name in the summary
    source = "elcentro"         # "elcentro", "elcentro-peer", "at2", "csv" (records),
                                # "band-limited", "kanai-tajimi" (seeded random motions) or
                                # "rezaeian-dk" (seeded stochastic earthquakes, scaled like records)
    amplitude_scale = [0.7, 1.3]  # records and "rezaeian-dk": uniform range (or one number)
    time_scale = 0.2            # records and "rezaeian-dk" (default 0.2, the benchmark's compression)
    path = ""                   # "at2" / "csv": relative to this file; units = "g" for csv
    rms_m_per_s2 = [0.3, 0.7]   # random motions: uniform range (or one number); its seed is
    duration_s = 10.0           #   drawn from the sample's generator
    dt_s = 0.001
    f_low_hz = 0.5              # band-limited
    f_high_hz = 30.0
    omega_g_rad_per_s = 94.2    # Kanai-Tajimi
    zeta_g = 0.6
    arias_m_per_s = 1.0         # "rezaeian-dk", as in a scenario (also duration_s, dt_s: these defaults
    d5_95_s = 15.0              #   need duration_s >= 19.8 s; its seed is drawn from the sample's generator)
    t_mid_s = 10.0
    f_mid_hz = 5.0
    f_slope_hz_per_s = -0.1
    zeta_f = 0.3
    f_c_hz = 0.2

Output (``--out DIR``, default ``results/ensemble_<name>``): ``samples.jsonl``, its first line
a header with the spec, its hash (spec + FMU package hash) and the versions, then one JSON line
per finished sample (all its strategies), appended with flush + fsync as each sample finishes:
an interrupted run loses nothing already written and a rerun skips what is done. A different
spec (or FMU code) in the same folder is an error, never a silent mix. Once every sample is
done: ``summary.csv`` (long format), ``summary.md``, ``boxplot_peak_accel.png``,
``boxplot_rms_accel.png``.

Dask: default a ``LocalCluster`` of ``n_workers`` = cores, one thread each, processes (the FMUs
hold the GIL); ``scheduler="tcp://host:port"`` uses an existing cluster (its workers need this
package installed). The client builds the FMUs once and sends their bytes in a worker plugin;
each worker process unpacks them once, when it joins (a restarted worker too), into a temporary
folder (:func:`_worker_fmus`), not per task.
"""

from __future__ import annotations

import atexit
import csv
import dataclasses
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import experiments as ex
from . import metrics
from . import scenario as sc
from .master import backends, damper_instances

__all__ = [
    "connect",
    "RESULTS_FILE",
    "EnsembleError",
    "EnsembleSpec",
    "MotionFamily",
    "load_spec",
    "read_results",
    "run_ensemble",
    "run_sample",
    "run_samples",
    "run_serial",
    "sample_parameters",
    "sample_scenarios",
    "shipped_specs",
    "summarise",
    "write_summary",
]

RESULTS_FILE = "samples.jsonl"
DISTRIBUTIONS = ("uniform", "lognormal")
PLANTS = ("spencer1997", "lugre_fit_spencer")
#: seeded sources: a seed is drawn per sample (the noises are scaled by rms, the stochastic
#: earthquakes like records, by amplitude_scale)
RANDOM_SOURCES = sc.NOISE_SOURCES + sc.STOCHASTIC_SOURCES
RECORD_SOURCES = tuple(s for s in sc.SOURCES if s not in RANDOM_SOURCES)
_RECORD_KEYS = ("amplitude_scale", "time_scale", "path", "units")
_NOISE_KEYS = ("rms_m_per_s2", "duration_s", "dt_s", "f_low_hz", "f_high_hz", "omega_g_rad_per_s", "zeta_g")
_USED_KEYS = {"record": _RECORD_KEYS, "noise": _NOISE_KEYS,
              "stochastic": ("amplitude_scale", "time_scale", "duration_s", "dt_s") + sc.STOCHASTIC_KEYS}
STRATEGY_KEYS = tuple(key for key, _, _ in ex.COMPARE_CASES)
#: ``backend`` of a spec: "auto" is "compiled" where a C compiler is found, else "fmu"
ENSEMBLE_BACKENDS = ("auto",) + sc.BACKENDS
_STRUCTURE_KEYS = (("masses", "mass", "masses_kg"), ("stiffnesses", "stiffness", "stiffnesses_N_per_m"),
                   ("damping", "damping", "damping_N_s_per_m"))
_SEED_LIMIT = 2 ** 31  # seeds drawn for the random motions: [0, 2^31)


class EnsembleError(ValueError):
    """An ensemble that cannot run: names the file, the key, the value and what was expected."""


def _fail(where, key, value, expected) -> EnsembleError:
    return EnsembleError(f"{where}: {key} = {value!r}: {expected}")


def _damper_short_names(plant: str) -> tuple:
    from fmus.damper import mr_damper_fmu as dfmu

    table = dfmu.BOUC_WEN_PARAMETERS if plant == "spencer1997" else dfmu.LUGRE_PARAMETERS
    return tuple(name.split(".", 1)[1] for name, _, _, _ in table)


def _damper_prefix(plant: str) -> str:
    return "boucwen." if plant == "spencer1997" else "lugre."


# -- the spec ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class MotionFamily:
    """One family of ground motions; ranges are ``(low, high)``, sampled uniformly.

    Attributes
    ----------
    label : str
        The family's label in the tables.
    source : str
        A scenario ``[ground_motion]`` source.
    amplitude_scale : tuple of float
        ``(low, high)`` for records.
    time_scale : float
        Time scaling of records.
    path, units : str
        Record file and its units.
    rms_m_per_s2 : tuple of float
        ``(low, high)`` for random motions.
    duration_s, dt_s, f_low_hz, f_high_hz, omega_g_rad_per_s, zeta_g : float
        Random motions (as in a scenario).
    arias_m_per_s, d5_95_s, t_mid_s, f_mid_hz, f_slope_hz_per_s, zeta_f, f_c_hz : float
        The stochastic earthquake model (as in a scenario).
    """

    label: str
    source: str
    amplitude_scale: tuple = (1.0, 1.0)
    time_scale: float = 0.2
    path: str = ""
    units: str = "g"
    rms_m_per_s2: tuple = (0.5, 0.5)
    duration_s: float = 10.0
    dt_s: float = 1e-3
    f_low_hz: float = 0.5
    f_high_hz: float = 30.0
    omega_g_rad_per_s: float = 2 * math.pi * 15.0
    zeta_g: float = 0.6
    arias_m_per_s: float = 1.0
    d5_95_s: float = 15.0
    t_mid_s: float = 10.0
    f_mid_hz: float = 5.0
    f_slope_hz_per_s: float = -0.1
    zeta_f: float = 0.3
    f_c_hz: float = 0.2

    @property
    def is_random(self) -> bool:
        """True for a seeded (generated) motion, False for a record.

        Returns
        -------
        bool
        """
        return self.source in RANDOM_SOURCES

    @property
    def kind(self) -> str:
        """``"record"``, ``"noise"`` (scaled by its RMS) or ``"stochastic"`` (a seeded earthquake
        model, scaled like a record).

        Returns
        -------
        str
        """
        if self.source in sc.NOISE_SOURCES:
            return "noise"
        return "stochastic" if self.source in sc.STOCHASTIC_SOURCES else "record"

    @property
    def level_key(self) -> str:
        """The key a sample's drawn level sets: ``rms_m_per_s2`` (noise) or ``amplitude_scale``.

        Returns
        -------
        str
        """
        return "rms_m_per_s2" if self.kind == "noise" else "amplitude_scale"

    @property
    def level_range(self) -> tuple:
        """``(low, high)`` of the drawn level.

        Returns
        -------
        tuple of float
        """
        return self.rms_m_per_s2 if self.kind == "noise" else self.amplitude_scale

    def ground_motion(self, amplitude_or_rms: float, seed: int) -> dict:
        """The scenario's ``[ground_motion]`` changes for one draw.

        Parameters
        ----------
        amplitude_or_rms : float
            The drawn amplitude scale (records, stochastic earthquakes) or RMS (noises).
        seed : int
            The draw's seed (random motions).

        Returns
        -------
        dict
        """
        g = {"source": self.source, "path": self.path, "units": self.units, "time_scale": self.time_scale,
             "duration_s": self.duration_s, "dt_s": self.dt_s, "f_low_hz": self.f_low_hz,
             "f_high_hz": self.f_high_hz, "omega_g_rad_per_s": self.omega_g_rad_per_s, "zeta_g": self.zeta_g,
             "amplitude_scale": 1.0, "seed": int(seed)}
        g.update({key: getattr(self, key) for key in sc.STOCHASTIC_KEYS})
        g[self.level_key] = float(amplitude_or_rms)
        return g


@dataclass(frozen=True)
class EnsembleSpec:
    """A checked ensemble spec (module docstring). ``base`` is the base scenario.

    Attributes
    ----------
    name, samples, seed, strategies, duration_s, backend
        The ``[ensemble]`` keys of the spec (module docstring).
    base, base_name
        The base scenario and the name it was given by.
    structure_distribution, structure_scatter, plant, damper_distribution, damper_scatter
        How the plant is sampled (module docstring).
    motions : tuple of MotionFamily
        The motion families.
    origin : str
        Where the spec came from (in messages).
    """

    name: str
    samples: int
    seed: int
    strategies: tuple
    base: sc.Scenario
    base_name: str
    duration_s: float
    structure_distribution: str
    structure_scatter: tuple  # (masses, stiffnesses, damping) relative scatter
    plant: str
    damper_distribution: str
    damper_scatter: tuple  # ((short name, relative scatter), ...) in the FMU's parameter order
    motions: tuple
    backend: str = "auto"
    origin: str = "spec"

    def resolved_backend(self) -> str:
        """The backend the samples run on: ``auto`` is ``compiled`` where a C compiler can build
        the closed loop, else ``fmu``.

        Returns
        -------
        str
        """
        if self.backend != "auto":
            return self.backend
        return sc.automatic_backend(self.base)

    def to_dict(self) -> dict:
        """The spec as nested dicts (the results file's header; ``origin`` left out).

        Returns
        -------
        dict
        """
        d = dataclasses.asdict(self)
        d["base"] = self.base.to_dict()
        d.pop("origin")
        return d

    def spec_hash(self) -> str:
        """sha256 of the canonical spec and of the FMU package (``build.package_hash``): results
        of another spec or of other FMU code never share a file.

        Returns
        -------
        str
        """
        from . import build

        text = json.dumps({"spec": self.to_dict(), "fmus": build.package_hash(), "backend": self.resolved_backend()},
                          sort_keys=True, default=list)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def shipped_specs() -> dict:
    """Name -> path of the specs shipped with the package (``cosim/data/ensembles``).

    Returns
    -------
    dict
        Name -> path.
    """
    return sc.shipped_files("ensembles")


def _keys(where, table, allowed):
    if not isinstance(table, dict):
        raise EnsembleError(f"{where}: expected a table, got {table!r}")
    for key in table:
        if key not in allowed:
            raise EnsembleError(f"{where}: unknown key {key!r}; expected one of {sorted(allowed)}")


def _int(where, key, value, low):
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise _fail(where, key, value, f"expected an integer >= {low}")
    return value


def _number(where, key, value, rule="> 0", ok=lambda v: v > 0):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(where, key, value, "expected a finite number")
    if not ok(value):
        raise _fail(where, key, value, f"must be {rule}")
    return float(value)


def _string(where, key, value, choices=None):
    if not isinstance(value, str):
        raise _fail(where, key, value, "expected a string")
    if choices is not None and value not in choices:
        raise _fail(where, key, value, f"expected one of {list(choices)}")
    return value


def _range(where, key, value):
    """A number or ``[low, high]`` with ``0 < low <= high``."""
    if isinstance(value, list):
        if len(value) != 2:
            raise _fail(where, key, value, "expected a number or [low, high]")
        lo, hi = (_number(where, key, v) for v in value)
        if lo > hi:
            raise _fail(where, key, value, "expected low <= high")
        return (lo, hi)
    v = _number(where, key, value)
    return (v, v)


def _scatter(where, key, value, distribution):
    if distribution == "uniform":
        return _number(where, key, value, "in [0, 1) for a uniform scatter (factors 1 +- r stay > 0)",
                       lambda v: 0 <= v < 1)
    return _number(where, key, value, ">= 0", lambda v: v >= 0)


def load_spec(path) -> EnsembleSpec:
    """Read and check an ensemble spec (a TOML file, or a shipped one by name: ``default``).

    Parameters
    ----------
    path : str or Path
        A file, or the name of a shipped spec.

    Returns
    -------
    EnsembleSpec
    """
    path, data = sc.read_spec_file(path, shipped_specs(), EnsembleError, "ensemble spec")
    return spec_from_dict(data, origin=str(path), name=path.stem, base_dir=str(path.parent))


def spec_from_dict(data: dict, origin: str = "spec", name: str = "ensemble", base_dir: str = ".") -> EnsembleSpec:
    """Check a parsed spec (see the module docstring); raise EnsembleError on the first problem."""
    w = origin
    _keys(w, data, {"name", "samples", "seed", "strategies", "scenario", "duration_s", "structure", "damper",
                    "motion", "backend"})
    name = _string(w, "name", data.get("name", name))
    samples = _int(w, "samples", data.get("samples", 32), 1)
    seed = _int(w, "seed", data.get("seed", 0), 0)
    strategies = data.get("strategies", list(STRATEGY_KEYS))
    if not isinstance(strategies, list) or not strategies:
        raise _fail(w, "strategies", strategies, f"expected a non-empty list of {list(STRATEGY_KEYS)}")
    for s in strategies:
        _string(w, "strategies", s, STRATEGY_KEYS)
    if len(set(strategies)) != len(strategies):
        raise _fail(w, "strategies", strategies, "each strategy at most once")
    # uncontrolled first: the J criteria of every other strategy are normalised by it
    strategies = ("uncontrolled",) + tuple(s for s in STRATEGY_KEYS if s in strategies and s != "uncontrolled")
    duration_s = _number(w, "duration_s", data.get("duration_s", 0.0), ">= 0", lambda v: v >= 0)
    base_ref = _string(w, "scenario", data.get("scenario", "default"))
    try:
        base = sc.load_referenced(base_ref, base_dir)
    except sc.ScenarioError as exc:
        raise EnsembleError(f"{w}: scenario = {base_ref!r}: {exc}") from None
    backend = _string(w, "backend", data.get("backend", "auto"), ENSEMBLE_BACKENDS)

    st = data.get("structure", {})
    ws = f"{w} [structure]"
    _keys(ws, st, {"distribution", "masses", "stiffnesses", "damping"})
    st_dist = _string(ws, "distribution", st.get("distribution", "uniform"), DISTRIBUTIONS)
    st_scatter = tuple(_scatter(ws, key, st.get(key, 0.0), st_dist) for key, _, _ in _STRUCTURE_KEYS)
    if base.structure.opensees_script and any(st_scatter):
        raise EnsembleError(f"{ws}: scenario = {base_ref!r} is an OpenSees model (opensees_script): its structure is "
                            "not scattered here; give no masses, stiffnesses, damping (the damper and the motion are)")

    dp = data.get("damper", {})
    wd = f"{w} [damper]"
    _keys(wd, dp, {"plant", "distribution", "scatter"})
    plant = _string(wd, "plant", dp.get("plant", "spencer1997"), PLANTS)
    d_dist = _string(wd, "distribution", dp.get("distribution", "uniform"), DISTRIBUTIONS)
    scatter = dp.get("scatter", {})
    short = _damper_short_names(plant)
    _keys(f"{wd} scatter (plant {plant!r})", scatter, set(short))
    d_scatter = tuple((n, _scatter(f"{wd} scatter", n, scatter[n], d_dist)) for n in short if n in scatter)

    motions_raw = data.get("motion", [{"label": "El Centro", "source": "elcentro"}])
    if not isinstance(motions_raw, list) or not motions_raw:
        raise _fail(w, "motion", motions_raw, "expected one or more [[motion]] tables")
    motions = []
    for k, m in enumerate(motions_raw, start=1):
        motions.append(_motion(f"{w} [[motion]] {k}", m, base_dir))
    labels = [m.label for m in motions]
    if len(set(labels)) != len(labels):
        raise _fail(w, "motion label", labels, "labels must differ")
    spec = EnsembleSpec(name=name, samples=samples, seed=seed, strategies=strategies, base=base,
                        base_name=base_ref, duration_s=duration_s, structure_distribution=st_dist,
                        structure_scatter=st_scatter, plant=plant, damper_distribution=d_dist,
                        damper_scatter=d_scatter, motions=tuple(motions), backend=backend, origin=origin)
    _check_runnable(spec)
    return spec


def _motion(where, m, base_dir) -> MotionFamily:
    fields = {f.name: f.default for f in dataclasses.fields(MotionFamily)}
    _keys(where, m, set(fields))
    source = _string(where, "source", m.get("source", ""), RECORD_SOURCES + RANDOM_SOURCES)
    kw = {"source": source, "label": _string(where, "label", m.get("label", source))}
    kind = MotionFamily(label="", source=source).kind
    for key in m:
        if key not in ("label", "source") and key not in _USED_KEYS[kind]:
            raise _fail(where, key, m[key], f"not used by source = {source!r}")
    for key in ("amplitude_scale", "rms_m_per_s2"):
        if key in m:
            kw[key] = _range(where, key, m[key])
    for key in ("time_scale", "duration_s", "dt_s", "f_high_hz", "omega_g_rad_per_s", "zeta_g"):
        if key in m:
            kw[key] = _number(where, key, m[key])
    for key in sc.STOCHASTIC_KEYS:  # the model's own rules are checked with the scenario (_check_runnable)
        if key in m:
            kw[key] = _number(where, key, m[key], "finite", lambda v: True)
    if "f_low_hz" in m:
        kw["f_low_hz"] = _number(where, "f_low_hz", m["f_low_hz"], ">= 0", lambda v: v >= 0)
    if "units" in m:
        kw["units"] = _string(where, "units", m["units"])
    if source in ("at2", "csv"):
        if not m.get("path"):
            raise _fail(where, "path", m.get("path", ""), f"a file is needed for source = {source!r}")
        kw["path"] = str((Path(base_dir) / _string(where, "path", m["path"])).resolve())
    elif "path" in m:
        raise _fail(where, "path", m["path"], f"not used by source = {source!r}")
    return MotionFamily(**kw)


def _check_runnable(spec: EnsembleSpec) -> None:
    """Build the scenarios of the extreme draws and load each motion once: a bad record file, a
    band limit or a parameter rejected by the scenario checks fails here, before any work."""
    for k, fam in enumerate(spec.motions, start=1):
        lo, hi = fam.level_range
        for value in (lo, hi):
            s = spec.base.replace(ground_motion=fam.ground_motion(value, 0))
            if spec.backend != "auto":  # a backend may not run the base's structure
                s = s.replace(simulation={"backend": spec.backend})
            try:
                sc.validate(s, f"{spec.origin} [[motion]] {k}")
                if value == lo:
                    sc.ground_motion(s)
            except (sc.ScenarioError, ValueError, OSError) as exc:
                raise EnsembleError(str(exc)) from None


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
    FMU names (``structure.mass[1]``, ``damper.boucwen.c0a``) and ``motion.amplitude_scale`` or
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
    if spec.base.structure.opensees_script:  # the model is its script: not scattered (spec_from_dict)
        pass
    elif _is_shear_frame(spec.base):
        nominal = ex.structure_params(spec.base)
        for (key, fmu_name, field), r in zip(_STRUCTURE_KEYS, spec.structure_scatter):
            values = np.asarray(getattr(nominal, field), dtype=float) * _factors(rng, n, r, spec.structure_distribution)
            structure[field] = tuple(float(v) for v in values)
            params.update({f"structure.{fmu_name}[{i}]": float(v) for i, v in enumerate(values, start=1)})
    else:  # a building given by its matrices: A' = D A D, D = diag(sqrt(factor_i)), per floor
        matrices = sc.structure_matrices(spec.base)
        for (key, fmu_name, field), r, (mkey, a) in zip(_STRUCTURE_KEYS, spec.structure_scatter,
                                                        zip(sc.MATRIX_KEYS, (matrices.M, matrices.K, matrices.C))):
            f = _factors(rng, n, r, spec.structure_distribution)
            d = np.sqrt(f)
            structure[mkey] = tuple(tuple(float(v) for v in row) for row in (d[:, None] * a * d[None, :]))
            params.update({f"structure.{fmu_name}_factor[{i}]": float(v) for i, v in enumerate(f, start=1)})
        structure.update(matrices_file="", rayleigh_damping_ratio=0.0, rayleigh_modes=())
    plant_base = spec.base.replace(damper={"preset": spec.plant})
    damper_nominal = sc.fmu_parameters(plant_base)["damper"]
    prefix = _damper_prefix(spec.plant)
    damper = dict(plant_base.damper.parameters)
    for short, r in spec.damper_scatter:  # one draw each, in the FMU's parameter order
        name = prefix + short
        f = _factors(rng, 1, r, spec.damper_distribution)[0]
        damper[name] = float(damper_nominal[name] * f)
        params[f"damper.{name}"] = damper[name]
    fam = spec.motions[sample_id % len(spec.motions)]
    lo, hi = fam.level_range
    level = float(rng.uniform(lo, hi))
    motion_seed = int(rng.integers(0, _SEED_LIMIT))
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


def _row_start(spec: EnsembleSpec, sample_id: int) -> dict:
    drawn = sample_parameters(spec, sample_id)
    return {"sample": int(sample_id), "seed": [spec.seed, int(sample_id)], "motion": drawn["motion"],
            "parameters": drawn["parameters"]}


def _row_results(runs: dict) -> dict:
    """{strategy: summary + criteria} from {strategy: Response} (uncontrolled first)."""
    results, uncontrolled = {}, None
    for key, resp in runs.items():
        if key == "uncontrolled":
            uncontrolled = resp
        entry = metrics.summary(resp)
        entry["criteria"] = metrics.benchmark_criteria(resp, uncontrolled)
        results[key] = entry
    return results


def run_samples(spec: EnsembleSpec, sample_ids: Sequence[int], fmu_paths: dict) -> list:
    """The rows of several samples: every strategy of the spec on each sample.

    Row: ``{"sample", "seed": [seed, id], "motion", "parameters", "results": {strategy: {summary
    keys..., "criteria": {J1..}}}, "wall_time_s"}``; a run that fails (an FMU rejecting a step,
    a diverging plant) gives ``"error": message`` (the first failed strategy's) instead of
    ``"results"``: a deterministic failure is recorded once, not retried for ever. All runs go
    through :func:`cosim.experiments.run_scenarios`: on the compiled backend every run of every
    sample in one batch call of the compiled loop, on the others one after another; a sample's
    row does not depend on which samples it was run with. ``wall_time_s``: the call's wall time
    shared out over its samples.

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    sample_ids : sequence of int
        The samples.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend).

    Returns
    -------
    list of dict
        One row per sample.
    """
    t0 = time.perf_counter()
    backend = spec.resolved_backend()
    rows, jobs = [], []
    for i in sample_ids:
        row = _row_start(spec, i)
        rows.append(row)
        try:
            jobs.append((row, sample_scenarios(spec, i, backend)))
        except Exception as exc:  # noqa: BLE001 - recorded in the row, see the docstring
            row["error"] = f"{type(exc).__name__}: {exc}"
    flat = [s for _, scen in jobs for s in scen.values()]
    outcomes = iter(ex.run_scenarios(flat, fmu_paths))
    for row, scen in jobs:
        got = {key: next(outcomes) for key in scen}
        failed = next((v for v in got.values() if isinstance(v, Exception)), None)
        if failed is not None:
            row["error"] = f"{type(failed).__name__}: {failed}"
            continue
        try:
            row["results"] = _row_results({key: resp for key, (_, resp) in got.items()})
        except Exception as exc:  # noqa: BLE001 - recorded in the row, see the docstring
            row["error"] = f"{type(exc).__name__}: {exc}"
    wall = (time.perf_counter() - t0) / max(len(rows), 1)
    for row in rows:
        row["wall_time_s"] = wall
    return rows


def run_sample(spec: EnsembleSpec, sample_id: int, fmu_paths: dict) -> dict:
    """The row of one sample (:func:`run_samples`).

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    sample_id : int
        The sample.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend).

    Returns
    -------
    dict
    """
    return run_samples(spec, [sample_id], fmu_paths)[0]


def run_serial(spec: EnsembleSpec, sample_ids: Iterable[int], fmu_paths: dict) -> Iterable[dict]:
    """The plain loop, no Dask: the reference the Dask run must equal bit for bit.

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    sample_ids : iterable of int
        The samples.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend).

    Yields
    ------
    dict
        One row per sample, in order.
    """
    for i in sample_ids:
        yield run_sample(spec, i, fmu_paths)


# -- worker side --------------------------------------------------------------------------------
_WORKER_FMUS: dict = {}
"""Per worker process: bundle key -> {model: path} of the FMUs unpacked there (once)."""


def _fmu_bundle(fmu_paths: dict, n_stories: int) -> dict:
    from . import build

    files = {m: Path(fmu_paths[m]).read_bytes() for m in ("ShearFrame", "MRDamper", "MRController")}
    digest = hashlib.sha256(b"".join(files[m] for m in sorted(files))).hexdigest()[:12]
    return {"key": f"{build.package_hash()}-{n_stories}-{digest}", "files": files}


def _worker_fmus(bundle: dict) -> dict:
    """Unpack the FMUs of a bundle once per worker process (cached by the bundle key)."""
    paths = _WORKER_FMUS.get(bundle["key"])
    if paths is None:
        folder = Path(tempfile.mkdtemp(prefix=f"mrcosim_worker_fmus_{os.getpid()}_"))
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        paths = {}
        for model, data in bundle["files"].items():
            p = folder / f"{model}.fmu"
            p.write_bytes(data)
            paths[model] = p
        _WORKER_FMUS[bundle["key"]] = paths
    return paths


def _fmu_plugin(bundle: dict):
    """A Dask worker plugin that unpacks the FMUs on every worker, once, when the worker joins
    (also a worker restarted after a crash): the tasks carry only the bundle's key. Data
    scattered to the workers instead can be lost with a worker, which cancels the tasks that
    depend on it ("lost dependencies")."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class FmuBundle(WorkerPlugin):
        name = f"mr-cosim-fmus-{bundle['key']}"

        def __init__(self):
            self.bundle = bundle

        def setup(self, worker):
            _worker_fmus(self.bundle)

    return FmuBundle()


def _sample_task(spec: EnsembleSpec, sample_ids: Sequence[int], bundle_key: str | None,
                 crash_marker: str | None = None, crash_sample: int | None = None) -> list:
    """One Dask task: the rows of a chunk of samples. ``bundle_key`` None: no FMUs (the
    compiled or direct backend). ``crash_marker`` / ``crash_sample`` are a test hook: the first
    attempt at ``crash_sample`` creates the marker file and kills its worker process
    (``os._exit``)."""
    if crash_marker is not None and crash_sample in sample_ids and not os.path.exists(crash_marker):
        Path(crash_marker).write_text(str(os.getpid()), encoding="utf-8")
        os._exit(1)
    paths = {}
    if bundle_key is not None:
        paths = _WORKER_FMUS.get(bundle_key)
        if paths is None:  # the plugin has not run here: Dask retries the task elsewhere
            raise RuntimeError(f"worker {os.getpid()}: FMU bundle {bundle_key} not installed")
    return run_samples(spec, list(sample_ids), paths)


def chunks(todo: Sequence[int], backend: str, n_workers: int) -> list:
    """The samples of each Dask task: one per task on the FMU and direct backends (a sample
    takes seconds there); on the compiled backend about four tasks per worker, so that each
    task is one batch call of the compiled loop large enough that the scheduler's cost is
    small, and the workers still share the work evenly."""
    todo = list(todo)
    if not backends.get(backend).batches or not todo:
        return [[i] for i in todo]
    size = max(1, math.ceil(len(todo) / (4 * max(n_workers, 1))))
    return [todo[k:k + size] for k in range(0, len(todo), size)]


# -- the results file ---------------------------------------------------------------------------
def read_jsonl(path: Path, key: Callable[[dict], object], repair: bool = False) -> tuple[dict | None, dict]:
    """(header or None, {key(row): row}) of a file of a header line and then one JSON row per
    line, appended as work finishes (ensemble results, design-study evaluations). A last line
    cut short by a crash is ignored (and cut off with ``repair``); the first row of a key wins."""
    path = Path(path)
    if not path.is_file():
        return None, {}
    header, rows, good = None, {}, 0
    with open(path, "rb") as fh:
        data = fh.read()
    offset = 0
    for line in data.splitlines(keepends=True):
        end = offset + len(line)
        if not line.endswith(b"\n"):
            break
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            break
        if header is None:
            header = obj
        else:
            rows.setdefault(key(obj), obj)
        good = offset = end
    if repair and good < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(good)
    return header, rows


def read_results(path: Path, repair: bool = False) -> tuple[dict | None, dict]:
    """(header or None, {sample id: row}) of a results file (:func:`read_jsonl`).

    Parameters
    ----------
    path : Path
        ``samples.jsonl``.
    repair : bool
        Drop a torn last line (a crash while writing).

    Returns
    -------
    tuple
        ``(header or None, {sample id: row})``.
    """
    return read_jsonl(path, lambda row: row["sample"], repair)


def append_jsonl(fh, obj) -> None:
    """Append one JSON line to an open results file and make it durable (flush + fsync): what
    :func:`read_jsonl` reads back after a crash."""
    fh.write(json.dumps(obj, separators=(",", ":"), default=ex.jsonable) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def _check_header(path: Path, header: dict | None, spec_hash: str) -> None:
    if header is not None and header.get("spec_hash") != spec_hash:
        raise EnsembleError(
            f"{path}: holds results of another spec or FMU version (spec hash {header.get('spec_hash')!r}, "
            f"this one {spec_hash!r}): use another --out folder or remove the file")


# -- the run --------------------------------------------------------------------------------------
def connect(scheduler: str | None, workers: int | None, connect_timeout_s: float):
    """A Dask client: to a running scheduler, or to a local cluster started here.

    Parameters
    ----------
    scheduler : str or None
        Scheduler address; None: a local cluster.
    workers : int or None
        Workers of the local cluster (default: the number of CPUs); not with ``scheduler``.
    connect_timeout_s : float
        How long to wait for a scheduler [s].

    Returns
    -------
    tuple
        ``(client, cluster)``; ``cluster`` is None for a remote scheduler.

    Raises
    ------
    EnsembleError
        Naming the command-line option for a bad value or a failed connection.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise EnsembleError(f"--workers {workers}: not with --scheduler (the cluster has its own workers)")
        try:
            return Client(scheduler, timeout=f"{connect_timeout_s}s"), None
        except Exception as exc:  # noqa: BLE001 - any failure to connect is the same error to the user
            raise EnsembleError(f"--scheduler {scheduler}: cannot connect ({type(exc).__name__}: {exc})") from None
    n = workers if workers is not None else (os.cpu_count() or 1)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise EnsembleError(f"--workers {workers!r}: must be an integer >= 1")
    import logging

    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_ensemble(spec: EnsembleSpec, out_dir, *, scheduler: str | None = None, workers: int | None = None,
                 fmu_dir: Path | None = None, progress: Callable[[int, int], None] | None = None,
                 on_row: Callable[[dict], None] | None = None, retries: int = 2,
                 connect_timeout_s: float = 10.0, _crash_marker: str | None = None,
                 _crash_sample: int | None = None) -> dict:
    """Run the samples not yet in ``out_dir/samples.jsonl`` on Dask, appending each as it ends.

    ``progress(done, total)`` after each sample (and once at the start); ``on_row(row)`` after
    each row is on disk (a test hook: raising KeyboardInterrupt there is a Ctrl-C). Every
    check (spec hash against an existing file, the scheduler connection) happens before the
    file is created. Returns ``{"path", "done", "new", "rows": {id: row}}``.

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    out_dir : str or Path
        Results folder.
    scheduler : str, optional
        A Dask scheduler's address; default a local cluster.
    workers : int, optional
        Local cluster size.
    fmu_dir : Path, optional
        Built FMUs (FMU backend).
    progress : callable, optional
        ``progress(done, total)``.
    on_row : callable, optional
        ``on_row(row)`` after each row is on disk.
    retries : int
        Retries of a failed task.
    connect_timeout_s : float
        How long to wait for the scheduler [s].
    _crash_marker, _crash_sample
        Test hooks (a worker crash on a sample).

    Returns
    -------
    dict
        ``{"path", "done", "new", "rows": {id: row}}``.
    """
    out_dir = Path(out_dir)
    path = out_dir / RESULTS_FILE
    spec_hash = spec.spec_hash()
    header, rows = read_results(path)
    _check_header(path, header, spec_hash)
    todo = [i for i in range(spec.samples) if i not in rows]
    total = spec.samples
    if progress:
        progress(total - len(todo), total)
    if not todo:
        return {"path": path, "done": len(rows), "new": 0, "rows": rows}
    backend = spec.resolved_backend()
    client, cluster = connect(scheduler, workers, connect_timeout_s)
    futures = []
    try:
        bundle_key = None
        if backends.get(backend).runs_fmus:
            with ex.fmu_folder(spec.base.structure.stories, fmu_dir) as fmu_paths:
                bundle = _fmu_bundle(fmu_paths, spec.base.structure.stories)
            client.register_plugin(_fmu_plugin(bundle))
            bundle_key = bundle["key"]
        out_dir.mkdir(parents=True, exist_ok=True)
        header, rows = read_results(path, repair=True)  # again: another run may have written meanwhile
        _check_header(path, header, spec_hash)
        from distributed import as_completed

        from .master import package_versions

        n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
        futures = [client.submit(_sample_task, spec, chunk, bundle_key, _crash_marker, _crash_sample, pure=False,
                                 retries=retries)
                   for chunk in chunks([i for i in todo if i not in rows], backend, n_workers)]
        new = 0
        with open(path, "a", encoding="utf-8") as fh:
            if header is None:
                append_jsonl(fh, {"kind": "mr-cosim ensemble", "spec_hash": spec_hash, "spec": spec.to_dict(),
                             "backend": backend, "versions": package_versions()})
            for fut in as_completed(futures):
                for row in fut.result():
                    if row["sample"] in rows:  # cannot happen with one writer; never write a sample twice
                        continue
                    append_jsonl(fh, row)
                    rows[row["sample"]] = row
                    new += 1
                    if progress:
                        progress(len(rows), total)
                    if on_row:
                        on_row(row)
    finally:
        for fut in futures:
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
    return {"path": path, "done": len(rows), "new": new, "rows": rows}


# -- the summary ------------------------------------------------------------------------------------
PERCENTILES = (5.0, 50.0, 95.0)


def _metric_values(entry: dict, n: int) -> dict:
    """The scalar metrics of one run (name -> float or None)."""
    out = {}
    for i in range(n):
        out[f"peak_a{i + 1}_m_per_s2"] = entry["peak_abs_accel_m_per_s2"][i]
    for i in range(n):
        out[f"rms_a{i + 1}_m_per_s2"] = entry["rms_abs_accel_m_per_s2"][i]
    out["peak_drift_mm"] = 1e3 * max(entry["peak_drift_m"])
    out["peak_force_N"] = entry.get("peak_damper_force_N")
    for j in metrics.CRITERIA:
        out[j] = entry["criteria"].get(j)
    return out


def _reduction_keys(n):
    return [f"peak_a{i}_m_per_s2" for i in range(1, n + 1)] + [f"rms_a{i}_m_per_s2" for i in range(1, n + 1)] + [
        "peak_drift_mm"]


def summarise(spec: EnsembleSpec, rows: dict) -> dict:
    """Per group ("all" and each motion label) and strategy: (p5, median, p95) of each metric
    and of its reduction relative to uncontrolled on the same sample (``1 - x / x_unc``).

    Returns ``{"stats": [{"group", "strategy", "metric", "kind", "n", "p5", "median", "p95"}],
    "paired": [{"group", "strategy", "metric", "kind", "n", "share"}] (see :func:`_paired`),
    "failed": [sample ids with an error], "n": samples used}``; percentiles by numpy's linear rule.

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    rows : dict
        Sample id -> row.

    Returns
    -------
    dict
        ``{"stats": [...], "paired": [...], "failed": [...], "n": int}`` as described above.
    """
    n = spec.base.structure.stories
    ok = [rows[i] for i in sorted(rows) if "results" in rows[i]]
    failed = sorted(i for i, r in rows.items() if "results" not in r)
    groups = {"all": ok}
    if len(spec.motions) > 1:
        groups.update({m.label: [r for r in ok if r["motion"] == m.label] for m in spec.motions})
    stats = []
    for group, grows in groups.items():
        if not grows:
            continue
        for strategy in spec.strategies:
            values, reductions = {}, {}
            for r in grows:
                mine = _metric_values(r["results"][strategy], n)
                unc = _metric_values(r["results"]["uncontrolled"], n)
                for k, v in mine.items():
                    if v is not None:
                        values.setdefault(k, []).append(v)
                for k in _reduction_keys(n):
                    reductions.setdefault(k, []).append(1.0 - mine[k] / unc[k])
            for kind, table in (("value", values), ("reduction", reductions)):
                if kind == "reduction" and strategy == "uncontrolled":
                    continue
                for k, vs in table.items():
                    p5, p50, p95 = (float(v) for v in np.percentile(vs, PERCENTILES))
                    stats.append({"group": group, "strategy": strategy, "metric": k, "kind": kind, "n": len(vs),
                                  "p5": p5, "median": p50, "p95": p95})
    return {"stats": stats, "paired": _paired(spec, groups, n), "failed": failed, "n": len(ok)}


def _paired(spec: EnsembleSpec, groups: dict, n: int) -> list:
    """Paired comparisons on the same samples, per group and acceleration metric:
    ``lowest``: share of samples in which a strategy has the lowest value of the controlled
    strategies (ties: the first in the spec's order); ``adaptive_lower``: share of samples in
    which "adaptive" is strictly lower than the strategy."""
    controlled = [s for s in spec.strategies if s != "uncontrolled"]
    keys = _reduction_keys(n)[:2 * n]
    out = []
    for group, grows in groups.items():
        if not grows or not controlled:
            continue
        for k in keys:
            vals = np.array([[_metric_values(r["results"][s], n)[k] for s in controlled] for r in grows])
            best = np.argmin(vals, axis=1)
            for j, strategy in enumerate(controlled):
                out.append({"group": group, "strategy": strategy, "metric": k, "kind": "lowest", "n": len(grows),
                            "share": float(np.mean(best == j))})
                if "adaptive" in controlled and strategy != "adaptive":
                    a = controlled.index("adaptive")
                    out.append({"group": group, "strategy": strategy, "metric": k, "kind": "adaptive_lower",
                                "n": len(grows), "share": float(np.mean(vals[:, a] < vals[:, j]))})
    return out


def _labels():
    return {key: label for key, label, _ in ex.COMPARE_CASES}


def _tables(spec: EnsembleSpec, summary: dict, group: str) -> tuple[tuple, tuple]:
    """(header, rows) of the value table and of the reduction table of one group."""
    n = spec.base.structure.stories
    labels = _labels()
    index = {(s["strategy"], s["metric"], s["kind"]): s for s in summary["stats"] if s["group"] == group}
    cols = ([f"peak_a{i}_m_per_s2" for i in range(1, n + 1)] + [f"rms_a{i}_m_per_s2" for i in range(1, n + 1)]
            + ["peak_drift_mm", "peak_force_N", "J1", "J2", "J4", "J5"])
    names = ([f"peak a{i} [m/s2]" for i in range(1, n + 1)] + [f"rms a{i} [m/s2]" for i in range(1, n + 1)]
             + ["peak drift [mm]", "peak force [N]", "J1", "J2", "J4", "J5"])

    def cell(st, fmt, scale=1.0):
        if st is None:
            return "-"
        return f"{fmt.format(scale * st['median'])} [{fmt.format(scale * st['p5'])}, {fmt.format(scale * st['p95'])}]"

    values = []
    for strategy in spec.strategies:
        values.append([labels[strategy]] + [cell(index.get((strategy, c, "value")), "{:.0f}" if c == "peak_force_N"
                                                 else "{:.2f}") for c in cols])
    rcols = _reduction_keys(n)
    rnames = [nm.split(" [")[0] for nm in names[:2 * n]] + ["peak drift"]
    reductions = []
    for strategy in spec.strategies[1:]:
        reductions.append([labels[strategy]] + [cell(index.get((strategy, c, "reduction")), "{:.0f}", 100.0)
                                                for c in rcols])
    return (["strategy"] + names, values), (["strategy"] + [f"{nm} [%]" for nm in rnames], reductions)


def _paired_tables(spec: EnsembleSpec, summary: dict, group: str) -> list:
    """[(title, header, rows)] of the paired shares of one group, in percent of the samples."""
    n = spec.base.structure.stories
    labels = _labels()
    keys = _reduction_keys(n)[:2 * n]
    header = ["strategy"] + [f"peak a{i}" for i in range(1, n + 1)] + [f"rms a{i}" for i in range(1, n + 1)]
    index = {(p["strategy"], p["metric"], p["kind"]): p["share"] for p in summary["paired"] if p["group"] == group}
    out = []
    for kind, title in (("lowest", "lowest of the controlled strategies [% of samples]"),
                        ("adaptive_lower", "adaptive lower than this strategy [% of samples]")):
        rows = [[labels[s]] + [f"{100 * index[(s, k, kind)]:.0f}" for k in keys]
                for s in spec.strategies if (s, keys[0], kind) in index]
        if rows:
            out.append((title, header, rows))
    return out


def write_summary(spec: EnsembleSpec, rows: dict, out_dir) -> dict:
    """``summary.csv`` (long format), ``summary.md``, box plots; returns ``{"files", "text"}``
    with ``text`` the terminal tables (cells: median [5 %, 95 %]).

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    rows : dict
        Sample id -> row.
    out_dir : str or Path
        Destination folder.

    Returns
    -------
    dict
        ``{"files": [...], "text": str}``.
    """
    from .experiments import format_table, markdown_table

    out_dir = Path(out_dir)
    summary = summarise(spec, rows)
    files = []
    keys = ("group", "strategy", "metric", "kind", "n", "p5", "median", "p95")
    with open(out_dir / "summary.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        w.writerows([[s[k] for k in keys] for s in summary["stats"]])
        # paired shares: the share of the samples in the median column, no percentiles
        w.writerows([[p["group"], p["strategy"], p["metric"], p["kind"], p["n"], "", p["share"], ""]
                     for p in summary["paired"]])
    files.append(out_dir / "summary.csv")
    groups = list(dict.fromkeys(s["group"] for s in summary["stats"]))
    text, md = [], [f"# Ensemble {spec.name}: {summary['n']} samples, plant {spec.plant}, seed {spec.seed}", "",
                    ("Cells: median [5 %, 95 % percentiles] over the samples; reductions relative to the "
                     "uncontrolled run of the same sample, 1 - x / x_uncontrolled."), ""]
    for group in groups:
        (vh, vr), (rh, rr) = _tables(spec, summary, group)
        n_group = next(s["n"] for s in summary["stats"] if s["group"] == group)
        title = f"{group} ({n_group} samples)"
        text += [f"{title}: values", format_table(vh, vr), "", f"{title}: reduction relative to uncontrolled",
                 format_table(rh, rr), ""]
        md += [f"## {title}", "", markdown_table(vh, vr), "", "Reduction relative to uncontrolled [%]:", "",
               markdown_table(rh, rr), ""]
        for ptitle, ph, pr in _paired_tables(spec, summary, group):
            text += [f"{title}: {ptitle}", format_table(ph, pr), ""]
            md += [f"Paired, {ptitle}:", "", markdown_table(ph, pr), ""]
    if summary["failed"]:
        line = f"failed samples (no results, see 'error' in {RESULTS_FILE}): {summary['failed']}"
        text.append(line)
        md.append(line)
    (out_dir / "summary.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    files.append(out_dir / "summary.md")
    files += boxplots(spec, rows, out_dir)
    return {"files": files, "text": "\n".join(text), "summary": summary}


def boxplots(spec: EnsembleSpec, rows: dict, out_dir) -> list:
    """One PNG per quantity (peak, RMS absolute acceleration): a panel per floor, a box per
    controlled strategy (the uncontrolled median, several times larger, in the panel title so
    that it does not flatten the boxes); box = quartiles, line = median, whiskers = 5 and 95 %
    percentiles, dots = samples beyond them."""
    from . import figures

    n = spec.base.structure.stories
    labels = _labels()
    ok = [rows[i] for i in sorted(rows) if "results" in rows[i]]
    files = []
    if not ok:
        return files
    for key, title, fname in (("peak_abs_accel_m_per_s2", "Peak absolute acceleration", "boxplot_peak_accel.png"),
                              ("rms_abs_accel_m_per_s2", "RMS absolute acceleration", "boxplot_rms_accel.png")):
        fig = figures.new_figure((4.0 * n, 4.8), figures.DPI)
        axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
        shown = [s for s in spec.strategies if s != "uncontrolled"] or list(spec.strategies)
        for i, ax in enumerate(axes):
            data = [[r["results"][s][key][i] for r in ok] for s in shown]
            ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops={"markersize": 3})
            ax.set_xticks(range(1, len(shown) + 1), [labels[s] for s in shown], rotation=45, ha="right", fontsize=8)
            unc = float(np.median([r["results"]["uncontrolled"][key][i] for r in ok]))
            ax.set_title(f"floor {i + 1} (uncontrolled: median {unc:.2f} m/s2)", fontsize=10)
            ax.grid(True, axis="y", alpha=0.3)
        axes[0].set_ylabel(f"{title.lower()} [m/s2]")
        fig.suptitle(f"{title}, ensemble {spec.name} ({len(ok)} samples, plant {spec.plant})")
        files.append(figures.save_figure(fig, out_dir / fname))
    return files
