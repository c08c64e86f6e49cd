"""An ensemble spec (TOML): its motion families, scatters and strategies, strictly checked."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

from .. import experiments as ex
from ...scenarios import scenario as sc, strict_toml
from ...master import backends

__all__ = ["EnsembleError", "EnsembleSpec", "MotionFamily", "RESULTS_FILE", "load_spec", "shipped_specs"]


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
STRUCTURE_KEYS = (("masses", "mass", "masses_kg"), ("stiffnesses", "stiffness", "stiffnesses_N_per_m"),
                   ("damping", "damping", "damping_N_s_per_m"))
SEED_LIMIT = 2 ** 31  # seeds drawn for the random motions: [0, 2^31)


class EnsembleError(ValueError):
    """An ensemble that cannot run: names the file, the key, the value and what was expected."""


def _fail(where, key, value, expected) -> EnsembleError:
    return strict_toml.fail(EnsembleError, where, key, value, expected)


def _damper_short_names(plant: str) -> tuple:
    from fmus.damper import mr_damper_fmu as dfmu

    table = dfmu.BOUC_WEN_PARAMETERS if plant == "spencer1997" else dfmu.LUGRE_PARAMETERS
    return tuple(name.split(".", 1)[1] for name, _, _, _ in table)


def damper_prefix(plant: str) -> str:
    """The MRDamper parameter prefix of a plant (``boucwen.`` or ``lugre.``)."""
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
    opensees_scatter : tuple
        ``((name, relative scatter), ...)``, by name: the OpenSees script's parameters scattered
        (with ``structure_distribution``) around the base scenario's
        ``[structure.opensees_parameters]``.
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
    opensees_scatter: tuple = ()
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
        from ...builds import build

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
    strict_toml.check_keys(EnsembleError, where, table, allowed)


def _int(where, key, value, low):
    return strict_toml.integer(EnsembleError, where, key, value, low)


def _number(where, key, value, rule="> 0", ok=lambda v: v > 0):
    return strict_toml.number(EnsembleError, where, key, value, rule, ok)


def _string(where, key, value, choices=None):
    return strict_toml.string(EnsembleError, where, key, value, choices)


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
    _keys(ws, st, {"distribution", "masses", "stiffnesses", "damping", "opensees_parameters"})
    st_dist = _string(ws, "distribution", st.get("distribution", "uniform"), DISTRIBUTIONS)
    st_scatter = tuple(_scatter(ws, key, st.get(key, 0.0), st_dist) for key, _, _ in STRUCTURE_KEYS)
    if base.structure.opensees_script and any(st_scatter):
        raise EnsembleError(f"{ws}: scenario = {base_ref!r} is an OpenSees model (opensees_script): its story values "
                            "are not scattered; give no masses, stiffnesses, damping (scatter the script's parameters "
                            "in [structure.opensees_parameters], the damper and the motion)")
    os_scatter = _opensees_scatter(ws, st.get("opensees_parameters", {}), st_dist, base, base_ref)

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
                        damper_scatter=d_scatter, motions=tuple(motions), backend=backend,
                        opensees_scatter=os_scatter, origin=origin)
    _check_runnable(spec)
    return spec


def _opensees_scatter(where, table, distribution, base, base_ref) -> tuple:
    """``[structure.opensees_parameters]``: name -> relative scatter of a parameter the base
    scenario gives (its nominal value; the base's checks made sure the script reads it)."""
    if not isinstance(table, dict):
        raise _fail(where, "opensees_parameters", table, "expected a table of name = relative scatter")
    if table and not base.structure.opensees_script:
        raise _fail(where, "opensees_parameters", table, f"scatters an OpenSees script's parameters; scenario = "
                    f"{base_ref!r} is not an OpenSees model (no opensees_script)")
    nominal = base.structure.opensees_parameters
    out = []
    for name in sorted(table):
        key = f"opensees_parameters.{name}"
        if name not in nominal:
            raise _fail(where, key, table[name], f"the base scenario {base_ref!r} gives no {name} (its "
                        f"[structure.opensees_parameters] has {sorted(nominal) or 'none'}): give the nominal value "
                        "there, the scatter is relative to it")
        out.append((name, _scatter(where, key, table[name], distribution)))
    return tuple(out)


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


