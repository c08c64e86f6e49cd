"""The compiled backend (cosim/master/backends/compiled.py, cosim/csrc/mrc_loop.c) against the direct backend.

The reference is the direct backend: the same physics in Python (the FMUs' own classes), which
tests/master/test_master.py holds to the FMU backend. The compiled loop repeats its arithmetic
operation for operation and takes its matrix-vector products from numpy's own BLAS, so the
expectation is bit-identity (``numpy.array_equal`` on every recorded signal). Where numpy's BLAS
is not usable (``numpy_blas=False`` here forces the plain C loops) the products may round
differently in the last bit, and the issue's tolerances apply instead: 1e-12 of each output's
peak for the passive and clipped-optimal strategies (a stable loop does not amplify a rounding
difference; the controller's identification outputs, an adaptive estimator that runs in every
strategy, are held to 1e-4), 1e-9 over the first 0.5 s for the adaptive one, then 0.5 % on each
floor's peak and RMS acceleration (the adaptive loop amplifies a last-bit difference about
tenfold every 0.25 s, README "Limits").
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from cosim.studies import experiments
from cosim import metrics, native
from cosim.master.backends import compiled, compiled_library
from cosim.scenarios import scenario as sc
from cosim.builds.fmi_host import FmuCallError
from cosim.master import CoSimulation

pytestmark = pytest.mark.skipif(native.c_compiler() is None and not compiled.available(),
                                reason="no C compiler (CC, cc or gcc on PATH): the compiled backend cannot be built here")

#: the controller's outputs that come from its online identification (eqs 4-6)
IDENTIFICATION = ("damper_estimate", "estimated_force", "identification_error", "observer_state")


def both(s: sc.Scenario, numpy_blas: bool = True):
    """(direct result, compiled result) of one scenario."""
    direct, _ = experiments.run_scenario(s.replace(simulation={"backend": "direct"}), {})
    s_c = s.replace(simulation={"backend": "compiled"})
    sim, duration = experiments.simulation(s_c, {})
    assert sim.backend == "compiled"
    run = compiled.prepare(sim, duration, list(s_c.simulation.outputs) or None, s_c.simulation.decimation,
                           numpy_blas=numpy_blas)
    return direct, compiled.result_of(run, compiled.run_prepared(run))


def bit_identical(a, b) -> bool:
    assert a.names == b.names
    assert np.array_equal(a.time, b.time)
    return all(np.array_equal(a[n], b[n]) for n in a.names)


def uses_numpy_blas() -> bool:
    return compiled.blas_source(3).startswith("numpy's BLAS")


def scenario(strategy="adaptive", preset="spencer1997", stories=3, duration=None, order="gauss-seidel", **gm):
    s = sc.Scenario().replace(controller={"strategy": strategy}, damper={"preset": preset},
                              structure={"stories": stories}, simulation={"order": order})
    if duration is not None:
        s = s.replace(simulation={"duration_s": duration})
    if gm:
        s = s.replace(ground_motion=gm)
    return sc.validate(s)


# -- equivalence ------------------------------------------------------------------------------------
def test_numpy_blas_is_found_here():
    """On this project's platform (numpy's wheels bundle OpenBLAS with a 64-bit CBLAS) the loop
    uses numpy's own cblas_dgemv: a numpy without one would silently lose bit-identity."""
    assert uses_numpy_blas(), compiled.blas_source(3)


def _linear_shipped_scenarios():
    """The shipped scenarios the compiled loop runs (not those of an OpenSees structure)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python < 3.11
        import tomli as tomllib
    return [name for name, path in sorted(sc.shipped_scenarios().items())
            if "opensees_script" not in tomllib.loads(path.read_text(encoding="utf-8")).get("structure", {})]


@pytest.mark.parametrize("name", _linear_shipped_scenarios())
def test_every_shipped_scenario_is_bit_identical_to_direct(name):
    direct, comp = both(sc.load(name))
    assert direct.info["n_steps"] == comp.info["n_steps"] > 5000  # whole records, not a prefix
    assert bit_identical(direct, comp)


@pytest.mark.parametrize("stories", [3, 10])
@pytest.mark.parametrize("preset", ["spencer1997", "lugre_fit_spencer"])
@pytest.mark.parametrize("strategy", list(sc.STRATEGIES))
def test_bit_identical_for_every_strategy_plant_and_size(strategy, preset, stories):
    direct, comp = both(scenario(strategy, preset, stories, duration=3.0))
    assert bit_identical(direct, comp)


@pytest.mark.parametrize("strategy", list(sc.STRATEGIES))
def test_jacobi_order_is_bit_identical(strategy):
    direct, comp = both(scenario(strategy, "lugre_fit_spencer", order="jacobi", duration=3.0))
    assert bit_identical(direct, comp)


def test_uncontrolled_and_decimated_recording():
    s = scenario(duration=3.0).replace(damper={"enabled": False}, simulation={"decimation": 7})
    direct, comp = both(s)
    assert len(comp) == len(range(0, 3001, 7))
    assert bit_identical(direct, comp)


def _peak_rel(a, b, names, upto=None):
    """Largest difference of the signals ``names`` relative to each one's peak. The
    identification error ``f_hat - f`` is a force error, scaled by the peak damper force: with
    the LuGre plant matched to the controller's model it is rounding noise, whose own peak is no
    scale."""
    worst = 0.0
    for n in names:
        x, y = a[n][:upto], b[n][:upto]
        scale = np.max(np.abs(a["damper.force"][:upto] if n == "controller.identification_error" else x))
        if scale > 0:
            worst = max(worst, float(np.max(np.abs(x - y)) / scale))
    return worst


@pytest.mark.parametrize("preset", ["spencer1997", "lugre_fit_spencer"])
@pytest.mark.parametrize("stories", [3, 10])
@pytest.mark.parametrize("strategy", list(sc.STRATEGIES))
def test_plain_c_products_meet_the_issue_tolerances(strategy, preset, stories):
    """Without numpy's BLAS the products round differently; the issue's bounds still hold."""
    s = scenario(strategy, preset, stories)  # the whole El Centro record
    direct, comp = both(s, numpy_blas=False)
    names = [n for n in direct.names if n not in ("time", "ground.acceleration")]
    identification = [n for n in names if n.split(".", 1)[1].split(".")[0].split("[")[0] in IDENTIFICATION]
    if strategy != "adaptive":
        assert _peak_rel(direct, comp, [n for n in names if n not in identification]) <= 1e-12
        # the identification runs in every strategy and is itself adaptive: it amplifies a
        # last-bit difference of its inputs (measured at worst: 2e-9 passive, 1.3e-5
        # clipped-optimal with 10 stories)
        assert _peak_rel(direct, comp, identification) <= 1e-4
        return
    first = int(round(0.5 / s.simulation.step_s)) + 1
    assert _peak_rel(direct, comp, names, first) <= 1e-9
    ra, rb = experiments.response_of(direct, s), experiments.response_of(comp, s)
    sa, sb = metrics.summary(ra), metrics.summary(rb)
    for key in ("peak_abs_accel_m_per_s2", "rms_abs_accel_m_per_s2"):
        np.testing.assert_allclose(sb[key], sa[key], rtol=5e-3, atol=0)


# -- the batch entry point --------------------------------------------------------------------------
def test_batch_equals_single_runs_and_hands_back_failures():
    good = [scenario(st, duration=1.0).replace(simulation={"backend": "compiled"}) for st in sc.STRATEGIES]
    bad = good[1].replace(ground_motion={"amplitude_scale": 1e9})  # drives the Bouc-Wen damper too fast
    out = experiments.run_scenarios(good[:2] + [bad] + good[2:])
    assert isinstance(out[2], FmuCallError)
    for s, got in zip(good, out[:2] + out[3:]):
        single, _ = experiments.run_scenario(s, {})
        assert bit_identical(single, got[0])


# -- bad input: the direct backend's errors ------------------------------------------------------------
def _errors(s: sc.Scenario):
    msgs = []
    for backend in ("direct", "compiled"):
        with pytest.raises(FmuCallError) as info:
            experiments.run_scenario(s.replace(simulation={"backend": backend}), {})
        msgs.append((str(info.value), info.value.instance, info.value.function, info.value.time))
    return msgs


@pytest.mark.parametrize("case", [
    {"controller": {"parameters": {"reference.zeta": -1.0}}},
    {"controller": {"parameters": {"damper_initial.a0": 1e9}}},
    {"damper": {"parameters": {"boucwen.A": 0.0}}},
    {"damper": {"preset": "lugre_fit_spencer", "parameters": {"lugre.a0": -1.0}}},
    {"controller": {"strategy": "clipped-optimal", "parameters": {"lqg.disp_noise_intensity": 1e-300}}},
    {"simulation": {"step_s": 0.05}, "controller": {"parameters": {"reference.kappa": 5000.0}}},
    # h kappa = 250 N s/kg > 2 m1_min: the controller rejects the step
    {"ground_motion": {"amplitude_scale": 1e9}},  # Bouc-Wen: more RK4 sub-steps than allowed
    {"damper": {"preset": "lugre_fit_spencer"}, "ground_motion": {"amplitude_scale": 1e307}},  # overflow
], ids=["zeta", "a0-initial", "boucwen-A", "lugre-a0", "lqg", "step", "too-fast", "overflow"])
def test_bad_input_gives_the_direct_backends_error(case):
    s = sc.validate(sc.Scenario().replace(simulation={"duration_s": 2.0}).replace(**case))
    (d, *d_where), (c, *c_where) = _errors(s)
    assert c == d
    assert c_where == d_where


def test_invalid_structure_parameter_gives_the_direct_backends_error():
    errors = []
    for backend in ("direct", "compiled"):
        sim = CoSimulation({"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"},
                           backend=backend, parameters={"structure": {"stiffness_matrix[1,3]": 1e4}})
        with pytest.raises(FmuCallError) as info:
            sim.run(0.1)
        errors.append(str(info.value))
    assert errors[0] == errors[1]
    assert ("structure.stiffness_matrix[1,3] = 10000.0 N/m: must equal structure.stiffness_matrix[3,1] = 0.0 N/m (the "
            "matrix must be symmetric") in errors[1]


def test_non_finite_ground_sample_names_the_input_and_the_time():
    n = 1001
    ground = np.zeros(n)
    ground[500] = math.nan
    errors = []
    for backend in ("direct", "compiled"):
        sim = CoSimulation({"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"},
                           ground=ground, backend=backend)
        with pytest.raises(FmuCallError) as info:
            sim.run(1.0)
        errors.append(str(info.value))
    assert errors[0] == errors[1]
    assert "ground_acceleration = nan" in errors[1] and "t = 0.5 s" in errors[1]


def test_systems_it_does_not_run_are_refused_with_the_reason():
    with pytest.raises(ValueError, match="input_noise"):
        CoSimulation({"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"},
                     backend="compiled", input_noise={"controller.damper_force": (1.0, 1)})
    with pytest.raises(ValueError, match=r"runs a building \(structure: ShearFrame\).*not \{'frame': 'ShearFrame'\}"):
        CoSimulation({"frame": "ShearFrame"}, backend="compiled")
    sim = CoSimulation({"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"},
                       backend="compiled")
    with pytest.raises(ValueError, match="records outputs, parameters"):
        sim.run(0.01, record=["damper.voltage"])


def test_recorded_parameters_and_fixed_voltage_match_direct():
    record = ["structure.absolute_acceleration[1]", "damper.force", "damper.boucwen.c0a", "ground.acceleration"]
    out = []
    for backend in ("direct", "compiled"):
        sim = CoSimulation({"structure": "ShearFrame", "damper": "MRDamper"}, backend=backend,
                           ground=lambda t: np.sin(30.0 * t), fixed_inputs={"damper.voltage": 1.5})
        out.append(sim.run(1.0, record=record))
    assert bit_identical(*out)
    assert np.all(out[1]["damper.boucwen.c0a"] == 2100.0)


def test_without_a_compiler_it_says_so_once_and_runs_direct(monkeypatch, tmp_path):
    monkeypatch.setenv("MR_COSIM_CACHE", str(tmp_path))  # no library cached there
    monkeypatch.setattr(native, "c_compiler", lambda: None)
    monkeypatch.setattr(compiled_library, "_LIBS", {})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = CoSimulation({"structure": "ShearFrame"}, backend="compiled")
    said = [str(w.message) for w in caught]
    assert said == [compiled.fallback_warning()]
    assert "no C compiler" in said[0] and "\n" not in said[0]
    assert sim.run(0.01).info["backend"] == "direct"


def test_drift_velocity_recorded_alone_equals_the_direct_backends():
    """The C loop has no drift-velocity channels: ``structure.drift_velocity[i]`` is derived from
    recorded velocity channels it does not return (velocity[i] - velocity[i-1], the output map's
    one rounding). Recorded without the velocities: the direct backend's values, bit for bit."""
    from cosim.scenarios import ground_motions as gm

    quake = gm.elcentro("chopra").scaled(time_scale=0.2)
    models = {"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"}
    record = ["structure.drift_velocity[3]", "damper.force", "structure.drift_velocity[1]"]
    runs = [CoSimulation(models, ground=quake, backend=b).run(1.0, record=record) for b in ("direct", "compiled")]
    assert list(runs[1].columns) == list(runs[0].columns)
    for name in record:
        assert np.array_equal(runs[0][name], runs[1][name]), name
    assert np.max(np.abs(runs[1]["structure.drift_velocity[3]"])) > 1e-3  # the frame moves
