"""A shipped building with several dampers through `compare` and `ensemble` (issue 23, "Must show").

The building is the shipped six-story model with dampers in stories 1 and 2
(cosim/data/scenarios/six_story.toml). What is checked against an independent reference:

* compare: every case of the comparison runs on it; the per-damper table has a row per case and
  damper, and its peak forces are the peaks of the recorded force of that damper (read back from
  the case's time histories); a passive damper at 0 V and at v_max differ (the voltage acts);
* ensemble: every sample runs every strategy on the compiled loop and gives the rows the FMUs
  give through the direct backend (bit for bit: tests/master/test_multi_damper.py holds the backends
  equal for several dampers); the controllers keep the base building as their nominal model.
"""

from __future__ import annotations

import csv
import dataclasses
import textwrap

import numpy as np
import pytest

from cosim.studies import ensemble, experiments
from cosim import native
from cosim.scenarios import scenario as sc
from cosim.master.backends import compiled
from cosim.master.results import read_time_histories

pytestmark = pytest.mark.skipif(native.c_compiler() is None and not compiled.available(),
                                reason="no C compiler: the comparison runs on the compiled backend")


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare_six")
    base = sc.load("six_story").replace(simulation={"backend": "compiled"})
    report = experiments.compare(sc.validate(base), out, {})
    return out, report


LABELS = {label: key for key, label, _ in experiments.COMPARE_CASES}
MOTIONS = {"El Centro": "elcentro", "random": "random"}


def damper_rows(out):
    with open(out / "summary_dampers.csv", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_compare_runs_every_case_on_a_building_with_two_dampers(compared):
    out, _ = compared
    rows = damper_rows(out)
    assert {r["damper"] for r in rows} == {"damper_1", "damper_2"}
    with_damper = {key for key, _, changes in experiments.COMPARE_CASES
                   if changes.get("damper", {}).get("enabled", True)}
    for motion in MOTIONS:  # a row per case with dampers and damper, on both motions
        got = [(LABELS[r["strategy"]], r["damper"]) for r in rows if r["motion"] == motion]
        assert sorted(got) == sorted((k, d) for k in with_damper for d in ("damper_1", "damper_2"))
    with open(out / "summary_floors.csv", encoding="utf-8") as f:
        floors = {int(r["floor"]) for r in csv.DictReader(f)}
    assert floors == set(range(1, 7))
    for name in ("force_velocity_elcentro_damper_1.png", "force_velocity_elcentro_damper_2.png",
                 "profiles_elcentro.png"):
        assert (out / name).stat().st_size > 0


def test_compare_damper_table_is_the_recorded_force(compared):
    """Each peak force printed is the peak of that damper's recorded force, read back from the
    case's time histories (6 significant digits: the table's format)."""
    out, _ = compared
    rows = damper_rows(out)
    for r in rows:
        table = read_time_histories(out / "runs" / f"{MOTIONS[r['motion']]}_{LABELS[r['strategy']]}.arrow")
        peak = float(np.max(np.abs(np.asarray(table[f"{r['damper']}.force"]))))
        assert float(r["peak force [N]"]) == pytest.approx(peak, rel=1e-5)
    # the voltage acts: passive at v_max gives a larger force than at 0 V in each damper
    by = {(r["motion"], LABELS[r["strategy"]], r["damper"]): float(r["peak force [N]"]) for r in rows}
    for d in ("damper_1", "damper_2"):
        assert by[("El Centro", "passive-vmax", d)] > 2 * by[("El Centro", "passive-off", d)]


SPEC = """
    name = "six"
    samples = 3
    seed = 5
    strategies = ["uncontrolled", "passive-vmax", "clipped-optimal", "adaptive"]
    scenario = "six_story"
    duration_s = 2.0
    backend = "compiled"

    [structure]
    distribution = "uniform"
    masses = 0.1
    stiffnesses = 0.2
    damping = 0.2

    [damper]
    plant = "spencer1997"
    distribution = "uniform"

    [damper.scatter]
    c0a = 0.2

    [[motion]]
    label = "El Centro"
    source = "elcentro"
    time_scale = 0.2
    amplitude_scale = [0.7, 1.3]
"""


def test_ensemble_on_a_building_with_two_dampers(tmp_path):
    path = tmp_path / "six.toml"
    path.write_text(textwrap.dedent(SPEC), encoding="utf-8")
    spec = ensemble.load_spec(path)
    drawn = ensemble.sample_parameters(spec, 1)
    # a building given by its matrices: scaled floor by floor, the factors recorded within the scatter
    factors = [v for k, v in drawn["parameters"].items() if k.startswith("structure.stiffness_factor[")]
    assert len(factors) == 6 and all(0.8 <= f <= 1.2 for f in factors)
    s = ensemble.sample_scenarios(spec, 1)["adaptive"]
    params = experiments.instance_parameters(s)
    base = sc.structure_matrices(spec.base)
    sampled = sc.structure_matrices(s)
    d = np.sqrt(np.array(factors))
    assert np.allclose(sampled.K, d[:, None] * base.K * d[None, :], rtol=1e-15, atol=0.0)
    for ct in ("controller_1", "controller_2"):  # the nominal model stays the base building
        assert params[ct]["nominal.stiffness_matrix[1,1]"] == base.K[0, 0]
    rows = list(ensemble.run_serial(spec, range(spec.samples), {}))
    assert len(rows) == spec.samples
    for row in rows:
        assert "error" not in row, row.get("error")
        for key in spec.strategies:
            assert np.isfinite(row["results"][key]["peak_abs_accel_m_per_s2"]).all()
    # the same row through the direct backend (the FMUs' own classes, no C)
    direct = dataclasses.replace(spec, backend="direct")
    again = next(iter(ensemble.run_serial(direct, [0], {})))
    assert again["results"] == rows[0]["results"]


@pytest.mark.skipif(__import__("importlib").util.find_spec("libcosimpy") is None, reason="libcosimpy not installed")
def test_ssp_of_two_dampers_runs_in_libcosim_as_in_our_jacobi_master(tmp_path):
    """The SSP of the six-story building with its two dampers and controllers (clipped-optimal,
    which takes both forces), run by libcosim, against our master in Jacobi order on the same
    FMUs: the same scheme, differing only in the clock's last bits (libcosim counts integer
    nanoseconds), as for one damper (tests/master/test_ssp.py: measured <= 4e-14 of the peak there;
    required 1e-9 here as there)."""
    from cosim.builds import build, ssp
    from cosim.master import CoSimulation

    s = sc.validate(sc.load("six_story").replace(controller={"strategy": "clipped-optimal"}))
    paths = {p.stem: p for p in build.build_all(tmp_path / "fmus", n_stories=6)}
    kw = ssp.scenario_ssp_inputs(s)
    path = ssp.write_ssp(tmp_path / "six.ssp", paths, **kw)
    record = ["structure.absolute_acceleration[6]", "structure.drift[2]", "damper_1.force", "damper_2.force",
              "controller_2.voltage"]
    t_end = 1.0
    lc = ssp.run_libcosim_isolated(path, record, stop_time_s=t_end)
    params = {k: v for k, v in kw["parameters"].items() if k != "ground"}
    sim = CoSimulation(experiments.instances(s), ground=kw["ground_motion"], parameters=params, fmu_paths=paths,
                       n_stories=6, step_size_s=1e-3, order="jacobi", damper_stories=s.damper.stories)
    ours = sim.run(t_end, record=record)
    for name in record:
        a, b = np.asarray(lc[name]), np.asarray(ours[name][1:])
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b)), name
    assert np.max(np.abs(ours["damper_2.force"])) > 1.0


def test_a_jittered_clock_reuses_the_clipped_optimal_design():
    """libcosim's steps are differences of integer nanoseconds (1e-3 s +- 1e-16 s). The
    controller of the six-story building's story-2 damper, stepped on that clock, designs its
    Kalman/LQR gain once (a redesign per jittered step would cost a Riccati solve each, and
    scipy's discrete Riccati solver refuses this filter at h = 0.0009999999999999731 s: checked
    below), and a step 1 % longer is designed anew."""
    import scipy.linalg

    from cosim.master.backends.direct import make_direct_unit
    from fmus.controller import mr_controller_laws as law

    s = sc.validate(sc.load("six_story").replace(controller={"strategy": "clipped-optimal"}))
    unit = make_direct_unit("MRController", "controller_2", 6, [0.0])
    unit.enter_initialization(0.0, experiments.instance_parameters(s)["controller_2"])
    unit.exit_initialization()
    step = unit.stepper()
    designs = []
    real = unit.law.kalman_gain_matrix

    def counted(h):
        designs.append(h)
        return real(h)

    unit.law.kalman_gain_matrix = counted
    for k in range(300):
        t = (k * 1_000_000) / 1e9
        step(t, ((k + 1) * 1_000_000) / 1e9 - t)
    assert designs == [1e-3]
    step(0.3, 1.01e-3)
    assert designs == [1e-3, 1.01e-3]
    assert law.same_design_step(1e-3, 1e-3 + 1e-12) and not law.same_design_step(1e-3, 1e-3 + 1e-11)
    with pytest.raises((ValueError, np.linalg.LinAlgError, scipy.linalg.LinAlgError)):
        real(0.0009999999999999731)


TUNE = """
    name = "tiny6"
    seeds = [3]
    budget = 16
    population = 8
    candidates = 2
    strategies = ["passive", "clipped-optimal"]
    scenario = "six_story"
    ensemble = "six_story"
    ensemble_samples = 2

    [[train]]
    label = "noise 1"
    source = "band-limited"
    duration_s = 1.5
    rms_m_per_s2 = 0.5
    seed = 1

    [[validation]]
    label = "noise 2"
    source = "band-limited"
    duration_s = 1.5
    rms_m_per_s2 = 0.5
    seed = 2

    [[test]]
    label = "Kanai-Tajimi"
    source = "kanai-tajimi"
    duration_s = 1.5
    rms_m_per_s2 = 0.5
    seed = 3

    [space.passive]
    "passive_voltage" = [0.0, 2.25, "linear"]

    [space.clipped-optimal]
    "lqg.accel_weight" = [1.0, 1e4, "log"]
"""


def test_tune_on_a_building_with_two_dampers(tmp_path):
    """A design study on the six-story building with two dampers, on a tiny budget: exactly
    population * (budget // population) training evaluations per strategy (the equal-budget
    rule), every one a finite score below the penalty (no run failed: both controllers of each
    evaluation ran), and an ensemble of another building is refused."""
    import json
    import math

    from cosim.studies import tune

    path = tmp_path / "tiny6.toml"
    path.write_text(textwrap.dedent(TUNE), encoding="utf-8")
    spec = tune.load_study(path)
    summary = tune.run_study(spec, tmp_path / "out", workers=1)
    lines = (tmp_path / "out" / tune.EVALUATIONS_FILE).read_text(encoding="utf-8").splitlines()[1:]
    train = [r for r in map(json.loads, lines) if r["phase"] == "train" and r["x"] is not None]
    for label in ("passive", "clipped-optimal"):
        scores = [r["score"] for r in train if r["strategy"] == label]
        assert len(scores) == 16 and all(math.isfinite(s) and s < tune.PENALTY for s in scores), label
        assert summary["strategies"][label]["chosen"]["parameters"] is not None
    path.write_text(textwrap.dedent(TUNE).replace('ensemble = "six_story"', 'ensemble = "default"'), encoding="utf-8")
    with pytest.raises(tune.StudyError, match="ensemble = 'default'.*study's building"):
        tune.load_study(path)
