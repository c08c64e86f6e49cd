"""MRControllerNative.fmu (the controller compiled from C99) against MRController.fmu (Python).

The Python build is the reference: an independent implementation of the same law (the C code
is a port, written separately; the clipped-optimal Riccati design is a second implementation,
checked against scipy's LAPACK solvers in test_native_lqg.py). These tests keep the two in step:

* recorded input sequences (the controller's inputs in closed loops of every strategy under
  El Centro, and random inputs that drive the sensor saturations) fed to both FMUs: every output
  agrees to 1e-9 of its peak (the issue's requirement), for every strategy and for parameter
  sets that switch on every branch of the law (eq 6, the observer gain, the literal a0
  regressor);
* the full closed loop through our master with either controller;
* the native FMU in libcosim, in fmpy compiled from its sources alone, and in a C program
  with no Python in the process;
* FMI behaviour the C build does in full (fmi2Error on illegal calls, GUID check, state
  serialisation). The bad-input tests of test_bad_input.py and test_fmus_generic.py run on
  it too.
"""

from __future__ import annotations

import importlib.util
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

from cosim import master, native
from cosim.builds import ssp
from cosim.scenarios import scenario as sc
from cosim.builds.fmi_host import FmuCallError, FmuInstance
from cosim.scenarios.ground_motions import elcentro
from fmus.controller import mr_controller_fmu as ctl_fmu
from fmus.controller import mr_controller_laws as ctl_law

H = 1e-3
CLOSED_LOOP = {"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"}
#: the issue's requirement: every output within 1e-9 of its peak over the run
REL_TOL = 1e-9


def quake():
    return elcentro().scaled(time_scale=0.2)


def outputs_of(md):
    return [v.name for v in md.modelVariables if v.causality == "output"]


def inputs_of(md):
    return [v.name for v in md.modelVariables if v.causality == "input"]


def rel_error(a, b):
    """max |a - b| per column over max |b| per column (0/0 = 0): the worst column."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.max(np.abs(b), axis=0)
    diff = np.max(np.abs(a - b), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(scale > 0, diff / np.where(scale > 0, scale, 1.0), diff)
    return float(np.max(rel))


def replay(path, inputs, parameters, h=H):
    """Feed the rows of ``inputs`` ({name: array}) to one instance; outputs after each step."""
    with FmuInstance(path, "replay") as fmu:
        md = fmu.model_description
        outs = outputs_of(md)
        fmu.setup(parameters=parameters)
        names = list(inputs)
        cols = [np.asarray(inputs[n], dtype=float) for n in names]
        rows = []
        for k in range(len(cols[0])):
            fmu.set({n: float(c[k]) for n, c in zip(names, cols)})
            fmu.do_step(k * h, h)
            rows.append(fmu.get(outs))
    return outs, np.array(rows, dtype=float)


@pytest.fixture(scope="module")
def recorded_inputs():
    """The controller's inputs at every t_k in closed loops (direct backend, Python law) under
    the compressed El Centro, one per strategy: the input sequences the two builds replay."""
    names = [f"controller.{n}" for n in ["displacement[1]", "displacement[2]", "velocity[1]", "velocity[2]",
                                         "ground_acceleration", "damper_force"]
             + [f"absolute_acceleration[{i}]" for i in (1, 2, 3)]]
    out = {}
    for strategy, code in ctl_law.STRATEGIES.items():
        sim = master.CoSimulation(CLOSED_LOOP, ground=quake(), backend="direct",
                                  parameters={"controller": {"strategy": code}})
        res = sim.run(3.0, record=names)
        # Gauss-Seidel: a recorded controller input is the sample used over [t_k, t_k+1)
        out[strategy] = {n.split(".", 1)[1]: res[n][:-1] for n in names}
    return out


def random_inputs(n_steps, seed, scale=1.0):
    """Smooth random inputs with occasional spikes (sensor saturation), every input."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_steps) * H
    amp = {"displacement": 5e-3, "velocity": 0.1, "ground_acceleration": 3.0, "damper_force": 800.0,
           "absolute_acceleration": 5.0, "other_damper_force": 500.0}
    out = {}
    # every input of the three-story build (the issue-23 inputs last, so that the earlier ones keep
    # their random draws)
    names = ["displacement[1]", "displacement[2]", "velocity[1]", "velocity[2]", "ground_acceleration",
             "damper_force", "absolute_acceleration[1]", "absolute_acceleration[2]", "absolute_acceleration[3]",
             "displacement[3]", "velocity[3]", "other_damper_force[1]", "other_damper_force[2]",
             "other_damper_force[3]"]
    for i, name in enumerate(names):
        a = scale * amp[name.split("[")[0]]
        x = a * np.sin(2 * np.pi * (1.3 + 0.4 * i) * t + i) + 0.2 * a * rng.standard_normal(n_steps)
        spikes = rng.random(n_steps) < 0.01
        x[spikes] *= 50.0
        out[name] = x
    return out


# ---------------------------------------------------------------------------------------------
# equivalence on recorded input sequences
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("strategy", list(ctl_law.STRATEGIES))
def test_recorded_closed_loop_inputs_give_the_same_outputs(recorded_inputs, fmu_paths, native_fmu, strategy):
    params = {"strategy": ctl_law.STRATEGIES[strategy]}
    inputs = recorded_inputs[strategy]
    outs_py, py = replay(fmu_paths["MRController"], inputs, params)
    outs_c, c = replay(native_fmu, inputs, params)
    assert outs_py == outs_c
    assert rel_error(c, py) <= REL_TOL
    if ctl_law.STRATEGIES[strategy] not in ctl_law.KALMAN_STRATEGIES:
        # passive, adaptive and the three laws on measured signals: the C code repeats the Python
        # arithmetic operation for operation (same libm exp/expm1, no fused multiply-add):
        # measured bit-identical
        assert np.array_equal(c, py)
    if strategy == "lyapunov":
        # its outputs are the voltage, a sign decision on an estimate the two designs give to
        # ~1e-13, and the identification's (command_force is 0): measured bit-identical here
        assert np.array_equal(c, py)
    volts = py[:, outs_py.index("voltage")]
    assert volts.max() > 0.5  # the sequences did drive the controller


VARIANTS = {
    # eq 6 time-varying gain with the a posteriori form (lambda2 > 0.5), observer gain L > 0,
    # the paper's literal a0 regressor, a passive voltage above v_max (clipped)
    "eq6+observer+literal-a0": {"identification.lambda1": 0.5, "identification.lambda2": 1.2,
                                "identification.L": 5e-5, "identification.a0_sensitivity": 0,
                                "passive_voltage": 3.0},
    # sensor ranges small enough that the random inputs saturate them often
    "saturating sensors": {"range.displacement": 4e-3, "range.velocity": 0.08, "range.force": 600.0,
                           "range.acceleration": 4.0},
}


@pytest.mark.parametrize("strategy", list(ctl_law.STRATEGIES))
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_random_inputs_and_parameter_variants_give_the_same_outputs(fmu_paths, native_fmu, strategy, variant):
    params = {"strategy": ctl_law.STRATEGIES[strategy], **VARIANTS[variant]}
    inputs = random_inputs(1500, seed=7)
    outs, py = replay(fmu_paths["MRController"], inputs, params)
    _, c = replay(native_fmu, inputs, params)
    assert rel_error(c, py) <= REL_TOL
    if variant == "saturating sensors":
        count = outs.index("sensor_saturation_count")
        assert py[-1, count] > 50 and c[-1, count] == py[-1, count]


def test_step_size_changes_and_limits_agree(fmu_paths, native_fmu):
    """Variable communication steps (new per-dt caches, a new Kalman design) and a step beyond
    the gradient limit h max(Gamma) < 2: the same outputs, the same rejection."""
    inputs = random_inputs(400, seed=3)
    steps = [1e-3] * 100 + [5e-4] * 100 + [1.5e-3] * 100 + [1e-3] * 100
    runs = []
    for path in (fmu_paths["MRController"], native_fmu):
        with FmuInstance(path, "dut") as fmu:
            fmu.setup(parameters={"strategy": 3, **HAND_TUNED})
            t, rows = 0.0, []
            for k, h in enumerate(steps):
                fmu.set({n: float(v[k]) for n, v in inputs.items()})
                fmu.do_step(t, h)
                t += h
                rows.append(fmu.get(outputs_of(fmu.model_description)))
            with pytest.raises(FmuCallError) as err:
                fmu.do_step(t, 2.5e-3)  # 2.5e-3 s * 1000 1/s = 2.5 >= 2
            assert err.value.status == 2 and "Gamma" in err.value.messages[-1]
            runs.append((np.array(rows), err.value.messages[-1]))
    assert rel_error(runs[1][0], runs[0][0]) <= REL_TOL
    # the same message, word for word (the C build formats numbers as Python's repr does)
    assert runs[1][1].split("step rejected: ")[-1] == runs[0][1].split("step rejected: ")[-1]


#: the defaults before the design study, with FMU names: the robust terms off and h Gamma = 1
#: (the tests below switch one term on at a time against this baseline)
HAND_TUNED = ctl_fmu.fmu_parameters(ctl_law.HAND_TUNED_DEFAULTS)

ROBUST_VARIANTS = {
    # each robust modification of the gradient law alone (fmus/controller/README.md section 4.6),
    # at values where it acts on these inputs, then all three with eq 6 and the observer gain
    "dead zone": {"identification.dead_zone": 25.0},
    "leakage": {"identification.leakage": 5.0},
    "gain margin": {"identification.gain_margin": 0.3},
    "all three+eq6+observer": {"identification.dead_zone": 10.0, "identification.leakage": 20.0,
                               "identification.gain_margin": 0.2, "identification.lambda1": 0.5,
                               "identification.lambda2": 1.2, "identification.L": 5e-5},
}
ROBUST_NAMES = ("identification.dead_zone", "identification.leakage", "identification.gain_margin")


@pytest.mark.parametrize("strategy", list(ctl_law.STRATEGIES))
@pytest.mark.parametrize("variant", list(ROBUST_VARIANTS))
def test_robust_modifications_give_the_same_outputs(recorded_inputs, fmu_paths, native_fmu, strategy, variant):
    """Dead zone, leakage and gain margin in C and Python, on the recorded closed-loop inputs
    and on random inputs: bit-identical for passive and adaptive (the C code repeats the Python
    arithmetic), within 1e-9 for clipped-optimal (its Kalman design is a second implementation);
    and each variant did change the outputs (the term acted)."""
    params = {"strategy": ctl_law.STRATEGIES[strategy], **HAND_TUNED, **ROBUST_VARIANTS[variant]}
    plain = {k: v for k, v in params.items() if k not in ROBUST_NAMES}
    for inputs in (recorded_inputs[strategy], random_inputs(1500, seed=11)):
        outs, py = replay(fmu_paths["MRController"], inputs, params)
        _, c = replay(native_fmu, inputs, params)
        assert rel_error(c, py) <= REL_TOL
        if ctl_law.STRATEGIES[strategy] not in ctl_law.KALMAN_STRATEGIES:
            assert np.array_equal(c, py)
        _, off = replay(fmu_paths["MRController"], inputs, plain)
        est = [outs.index(f"damper_estimate.{n}") for n in ("sigma_a", "sigma_0", "a0", "sigma_2", "sigma_b")]
        assert not np.array_equal(py[:, est], off[:, est])
        if variant == "dead zone":  # errors on both sides of the bound: the dead zone switched
            eps = np.abs(py[:, outs.index("identification_error")])
            assert 0.01 < np.mean(eps <= 25.0) < 0.99


def test_leakage_step_limit_agrees(fmu_paths, native_fmu):
    """h sigma < 1: at sigma = 600 1/s a 1 ms step passes, 1.8 ms (1.08; the gradient limit, 2 ms,
    still holds) is rejected by both builds with the same message, word for word."""
    inputs = random_inputs(50, seed=5)
    messages = []
    for path in (fmu_paths["MRController"], native_fmu):
        with FmuInstance(path, "dut") as fmu:
            fmu.setup(parameters={**HAND_TUNED, "identification.leakage": 600.0})
            for k in range(50):
                fmu.set({n: float(v[k]) for n, v in inputs.items()})
                fmu.do_step(k * H, H)
            with pytest.raises(FmuCallError) as err:
                fmu.do_step(50 * H, 1.8e-3)
            assert err.value.status == 2
            messages.append(err.value.messages[-1].split("step rejected: ")[-1])
    assert "too large for the leakage" in messages[0] and "identification.leakage" in messages[0]
    assert messages[1] == messages[0]


def test_robust_modifications_in_the_compiled_closed_loop():
    """The compiled closed loop (cosim/csrc/mrc_loop.c with the C law, its configuration filled
    from the FMU parameters through cosim/native.py's _C_SCALARS) against the direct backend
    (the Python law), El Centro with all three terms on: bit-identical on every signal."""
    from cosim.studies import experiments
    from cosim.master.backends import compiled

    if not compiled.available():
        pytest.skip("no C compiler (CC, cc or gcc on PATH): the compiled backend cannot be built")
    s = sc.Scenario().replace(simulation={"duration_s": 6.0}, controller={"parameters": {**HAND_TUNED,
        "identification.dead_zone": 20.0, "identification.leakage": 0.5, "identification.gain_margin": 0.25}})
    direct, _ = experiments.run_scenario(s.replace(simulation={"backend": "direct"}), {})
    comp, _ = experiments.run_scenario(s.replace(simulation={"backend": "compiled"}), {})
    assert comp.names == direct.names and len(direct.time) > 5000
    assert all(np.array_equal(comp[n], direct[n]) for n in direct.names)
    base, _ = experiments.run_scenario(sc.Scenario().replace(simulation={"duration_s": 6.0, "backend": "compiled"},
                                                             controller={"parameters": HAND_TUNED}), {})
    assert not np.array_equal(base["controller.damper_estimate.a0"], comp["controller.damper_estimate.a0"])


# ---------------------------------------------------------------------------------------------
# the closed loop through our master
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("strategy", list(ctl_law.STRATEGIES))
def test_closed_loop_through_the_master_is_the_same(fmu_paths, native_fmu, strategy):
    record = ["structure.absolute_acceleration[1]", "structure.absolute_acceleration[3]", "damper.force",
              "controller.voltage", "controller.command_force", "controller.damper_estimate.a0",
              "controller.structure_estimate[1]"]
    runs = []
    for ctl in (fmu_paths["MRController"], native_fmu):
        paths = {**fmu_paths, "MRController": ctl}
        sim = master.CoSimulation(CLOSED_LOOP, ground=quake(), fmu_paths=paths,
                                  parameters={"controller": {"strategy": ctl_law.STRATEGIES[strategy]}})
        res = sim.run(3.0, record=record)
        runs.append(np.column_stack([res[n] for n in record]))
    # the adaptive loop amplifies a last-bit difference ~tenfold every 0.25 s (test_ssp.py):
    # passing 1e-9 over 3 s therefore needs the bit-identical arithmetic shown above
    assert rel_error(runs[1], runs[0]) <= REL_TOL
    assert np.max(np.abs(runs[0][:, 2])) > 100.0  # the damper did work


# ---------------------------------------------------------------------------------------------
# the native FMU as FMUs are shipped and imported
# ---------------------------------------------------------------------------------------------
def test_sources_compile_without_warnings(tmp_path):
    """-std=c99 -Wall -Wextra -pedantic (native.CFLAGS), warnings as errors, for Linux."""
    src = tmp_path / "sources"
    native.write_sources(src, 3)
    native.compile_shared_library(src, tmp_path / "linux.so", warnings_as_errors=True)


def test_sources_compile_without_warnings_for_win64(tmp_path):
    """The same flags, warnings as errors, with the mingw-w64 cross compiler."""
    mingw = shutil.which(native.MINGW_CC)
    if mingw is None:
        pytest.skip(f"{native.MINGW_CC} not installed (Debian package gcc-mingw-w64-x86-64; "
                    ".ci/run installs it when it can)")
    src = tmp_path / "sources"
    native.write_sources(src, 3)
    native.compile_shared_library(src, tmp_path / "win64.dll", mingw, warnings_as_errors=True)


def test_fmu_layout_and_model_description(native_fmu, fmu_paths):
    with zipfile.ZipFile(native_fmu) as zf:
        names = set(zf.namelist())
    assert f"binaries/linux64/{native.MODEL_IDENTIFIER}.so" in names
    for f in native.SOURCE_FILES + native.HEADER_FILES + native.FMI_HEADERS + ("mrc_model.h",):
        assert f"sources/{f}" in names
    assert not any(n.startswith("resources/") and n.endswith(".py") for n in names)  # no Python inside
    md = read_model_description(str(native_fmu))
    py = read_model_description(str(fmu_paths["MRController"]))
    assert md.coSimulation.needsExecutionTool is False
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    sources = [f for bc in md.buildConfigurations for fs in bc.sourceFileSets for f in fs.sourceFiles]
    assert sources == list(native.SOURCE_FILES)
    # the same interface: names, value references, causality, types, units, start values, ranges
    key = lambda v: (v.name, v.valueReference, v.causality, v.type, v.unit, v.min, v.max,  # noqa: E731
                     v.description)
    assert [key(v) for v in md.modelVariables] == [key(v) for v in py.modelVariables]
    for a, b in zip(md.modelVariables, py.modelVariables):
        if a.causality != "output":
            # pythonfmu writes 16 significant digits; ours are exact (repr): equal to 1e-15
            assert math.isclose(float(a.start), float(b.start), rel_tol=1e-15, abs_tol=0.0), a.name
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [u.variable.name for u in md.initialUnknowns] == [v.name for v in outputs]
    assert all(u.dependencies == [] for u in md.outputs)  # a sampled controller: no feedthrough
    a0 = next(u for u in md.initialUnknowns if u.variable.name == "damper_estimate.a0")
    assert {d.name for d in a0.dependencies} == {"damper_initial.a0", "identification.sigma_1"}


def test_initial_outputs_are_the_initial_estimates(native_fmu):
    with FmuInstance(native_fmu, "dut") as fmu:
        a0, m1 = (1.1 * float(fmu.variables[n].start) for n in ("damper_initial.a0", "structure_initial[5]"))
        fmu.fmu.setupExperiment(startTime=0.0)
        fmu.fmu.enterInitializationMode()
        fmu.set({"damper_initial.a0": a0, "structure_initial[5]": m1})
        in_init = fmu.get(["damper_estimate.a0", "structure_estimate[5]", "voltage"])
        fmu.fmu.exitInitializationMode()
        after = fmu.get(["damper_estimate.a0", "structure_estimate[5]", "voltage"])
    # a0 goes through theta3 = s1 a0 and back (a0 = theta3 / s1): within 1 ulp
    assert math.isclose(in_init[0], a0, rel_tol=2.3e-16) and in_init[1:] == [m1, 0.0]
    assert after == in_init


def test_source_only_copy_compiles_with_fmpy_and_runs_the_same(native_fmu, tmp_path, monkeypatch):
    # cmake comes with the test extras (the cmake wheel) into the environment's bin folder
    monkeypatch.setenv("PATH", os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    if shutil.which("cmake") is None:
        pytest.skip("fmpy compile needs cmake (pip install '.[test]' installs it)")
    src_only = tmp_path / "src_only.fmu"
    with zipfile.ZipFile(native_fmu) as zin, zipfile.ZipFile(src_only, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))
    # the command itself, with every compiler warning on and warnings as errors
    run = subprocess.run([sys.executable, "-m", "fmpy.cli", "compile", "--all-warnings", "--warning-as-error",
                          str(src_only)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    with zipfile.ZipFile(src_only) as zf:
        assert f"binaries/linux64/{native.MODEL_IDENTIFIER}.so" in zf.namelist()
    unzipped = Path(extract(str(src_only), unzipdir=str(tmp_path / "unzipped")))
    inputs = random_inputs(600, seed=11)
    _, compiled = replay(unzipped, inputs, {"strategy": 2})
    _, shipped = replay(native_fmu, inputs, {"strategy": 2})
    # other flags (CMake Release: -O3) but the same IEEE operations: bit-identical here; 1e-12
    # would still admit a compiler that contracts a multiply-add somewhere
    assert rel_error(compiled, shipped) <= 1e-12


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    cc = native.c_compiler()
    exe = tmp_path_factory.mktemp("harness") / "fmi2_cs_harness"
    src = Path(__file__).parent / "fmi2_cs_harness.c"
    proc = subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-I", str(native.NATIVE_DIR / "include"),
                           str(src), "-o", str(exe), "-ldl", "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr
    return exe


def harness_amplitude(name):
    """The C host's input amplitude per controller input: displacements ~ mm, velocities ~
    0.1 m/s, the damper force ~ 500 N, accelerations ~ m/s2."""
    return {"displacement": 5e-3, "velocity": 0.1, "damper_force": 500.0}.get(name.split("[")[0], 3.0)


def harness_inputs(md):
    """The harness's IN argument: every input of the controller, VR:AMP."""
    return ",".join(f"{v.valueReference}:{harness_amplitude(v.name)!r}" for v in md.modelVariables
                    if v.causality == "input")


@pytest.mark.parametrize("strategy", [2, 3])
def test_runs_in_a_c_host_without_python(harness, native_fmu, fmu_paths, tmp_path, strategy):
    """A C program (tests/c/fmi2_cs_harness.c: dlopen, the FMI 2.0 calls, nothing else) runs the
    native FMU; it links no libpython. Its inputs and outputs, read back, agree with the
    Python build fed the same inputs."""
    ldd = subprocess.run(["ldd", str(harness)], capture_output=True, text=True).stdout
    assert "python" not in ldd.lower()
    unzipped = extract(str(native_fmu), unzipdir=str(tmp_path / "u"))
    md = read_model_description(str(native_fmu))
    outs = outputs_of(md)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n_in = len(inputs_of(md))
    real_outs = [o for o in outs if md.modelVariables[vr[o]].type == "Real"]
    proc = subprocess.run([str(harness), "1500", repr(H), "1", unzipped, f"{vr['strategy']}={strategy}",
                           harness_inputs(md), ",".join(str(vr[o]) for o in real_outs)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    rows = np.array([[float(x) for x in line.split(",")[3:]] for line in proc.stdout.splitlines()])
    assert rows.shape == (1500, n_in + len(outs) - 1)
    inputs = {name: rows[:, i] for i, name in enumerate(inputs_of(md))}
    names_py, py = replay(fmu_paths["MRController"], inputs, {"strategy": strategy})
    py_real = py[:, [names_py.index(o) for o in real_outs]]
    assert rel_error(rows[:, n_in:], py_real) <= REL_TOL
    if strategy == 2:
        assert np.array_equal(rows[:, n_in:], py_real)


# ---------------------------------------------------------------------------------------------
# libcosim
# ---------------------------------------------------------------------------------------------
libcosim = pytest.mark.skipif(importlib.util.find_spec("libcosimpy") is None, reason="libcosimpy not installed")


@libcosim
@pytest.mark.slow
def test_runs_in_libcosim_like_the_python_build(fmu_paths, native_fmu, tmp_path):
    """The default benchmark as an SSP, run by libcosim once with each controller build: the
    same clock, the same algorithm, so the adaptive loop must agree over the whole run (with
    the Python build in our master libcosim only agrees over the first second, test_ssp.py)."""
    record = ["structure.absolute_acceleration[1]", "structure.absolute_acceleration[3]", "damper.force",
              "controller.voltage"]
    ground = ssp.build_ground_table_fmu(tmp_path / "ground")
    kw = ssp.scenario_ssp_inputs(sc.validate(sc.Scenario().replace(controller={"strategy": "adaptive"})))
    runs = []
    for ctl in (fmu_paths["MRController"], native_fmu):
        paths = {"ShearFrame": fmu_paths["ShearFrame"], "MRDamper": fmu_paths["MRDamper"], "MRController": ctl,
                 "GroundTable": ground}
        path = ssp.write_ssp(tmp_path / f"{Path(ctl).stem}.ssp", paths, **kw)
        runs.append(ssp.run_libcosim_isolated(path, record, stop_time_s=2.0))
    for name in record:
        assert rel_error(runs[1][name], runs[0][name]) <= REL_TOL, name
    assert np.max(np.abs(runs[1]["controller.voltage"])) > 1.0


# ---------------------------------------------------------------------------------------------
# FMI behaviour of the C build
# ---------------------------------------------------------------------------------------------
def test_wrong_guid_and_model_exchange_are_refused(native_fmu, tmp_path):
    from fmpy import calloc, free
    from fmpy.fmi2 import (FMU2Model, FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    messages = []
    callbacks = fmi2CallbackFunctions()  # our own logger: fmpy's default one goes through its proxy
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: messages.append(msg.decode()))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    md = read_model_description(str(native_fmu))
    unzipped = extract(str(native_fmu), unzipdir=str(tmp_path / "u"))
    slave = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipped,
                      modelIdentifier=native.MODEL_IDENTIFIER, instanceName="wrong")
    with pytest.raises(Exception, match="instantiate|Failed"):
        slave.instantiate(callbacks=callbacks)
    slave.freeLibrary()
    assert "wrong GUID {00000000-0000-0000-0000-000000000000}" in messages[-1] and md.guid in messages[-1]
    model = FMU2Model(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=native.MODEL_IDENTIFIER,
                      instanceName="me")
    with pytest.raises(Exception, match="instantiate|Failed"):
        model.instantiate(callbacks=callbacks)
    model.freeLibrary()
    assert "co-simulation only" in messages[-1]


def expect_error(fmu, what, fn, text):
    with pytest.raises(FmuCallError) as err:
        fmu.call(what, fn)
    assert err.value.status == 3, what
    assert text in err.value.messages[-1], err.value.messages[-1]


def test_illegal_calls_return_fmi2error_with_a_message(native_fmu):
    from ctypes import byref, c_double, c_int, c_void_p

    with FmuInstance(native_fmu, "dut") as fmu:
        f = fmu.fmu
        expect_error(fmu, "getReal", lambda: f.getReal([0]), "illegal call sequence")  # before init mode
        expect_error(fmu, "exitInit", f.exitInitializationMode, "illegal call sequence")
        fmu.setup()
        expect_error(fmu, "setupExperiment", lambda: f.setupExperiment(startTime=0.0), "illegal call sequence")
        vr = fmu.vrs(["voltage"])[0]
        expect_error(fmu, "setReal output", lambda: f.setReal([vr], [1.0]), "is an output")
        expect_error(fmu, "getReal bad vr", lambda: f.getReal([100000]), "does not exist")
        expect_error(fmu, "getInteger of a Real", lambda: f.getInteger([vr]), "not of type Integer")
        expect_error(fmu, "getBoolean", lambda: f.getBoolean([0]), "no Boolean variables")
        expect_error(fmu, "setString", lambda: f.setString([0], ["x"]), "no String variables")
        expect_error(fmu, "directional derivative",
                     lambda: f.getDirectionalDerivative([vr], [0], [1.0]), "not supported")
        expect_error(fmu, "setRealInputDerivatives",
                     lambda: f.setRealInputDerivatives([0], [1], [0.0]), "canInterpolateInputs")
        expect_error(fmu, "cancelStep", f.cancelStep, "not supported")
        set_time = f.dll.fmi2SetTime  # a model-exchange function: present, refuses
        set_time.argtypes, set_time.restype = [c_void_p, c_double], c_int
        assert set_time(f.component, 0.0) == 3 and "co-simulation FMU only" in fmu.messages[-1].message
        expect_error(fmu, "debug logging", lambda: f.setDebugLogging(True, ["noSuchCategory"]),
                     "unknown log category")
        fmu.do_step(0.0, H)
        value = c_double(-1.0)
        assert f.dll.fmi2GetRealStatus(f.component, 2, byref(value)) == 0  # fmi2LastSuccessfulTime
        assert value.value == H
        f.terminate()
        expect_error(fmu, "doStep after terminate", lambda: f.doStep(H, H), "illegal call sequence")
        f.terminate = lambda: None


def test_discard_messages_follow_the_log_categories(native_fmu):
    with FmuInstance(native_fmu, "dut") as fmu:
        fmu.setup()
        fmu.fmu.setDebugLogging(False, ["logStatusDiscard"])
        saved = fmu.fmu.getFMUstate()
        fmu.set({"velocity[1]": math.nan})
        before = len(fmu.messages)
        with pytest.raises(FmuCallError) as err:
            fmu.do_step(0.0, H)
        assert err.value.status == 2 and len(fmu.messages) == before  # category off: no message
        fmu.fmu.setFMUstate(saved)
        fmu.fmu.setDebugLogging(True, ["logStatusDiscard"])
        fmu.set({"velocity[1]": math.nan})
        with pytest.raises(FmuCallError):
            fmu.do_step(0.0, H)
        assert "velocity[1] = nan" in fmu.messages[-1].message
        fmu.fmu.freeFMUstate(saved)


@pytest.mark.parametrize("strategy", [2, 3])
def test_serialized_state_restores_bit_for_bit_in_another_instance(native_fmu, strategy):
    """fmi2SerializeFMUstate -> bytes -> fmi2DeSerializeFMUstate + fmi2SetFMUstate in a second,
    freshly instantiated instance (its controller is rebuilt from the saved parameters): the
    next steps are the same (==) as the first instance's."""
    inputs = random_inputs(260, seed=5)
    params = {"strategy": strategy, "reference.kappa": 250.0}

    def steps(fmu, ks):
        rows = []
        for k in ks:
            fmu.set({n: float(v[k]) for n, v in inputs.items()})
            fmu.do_step(k * H, H)
            rows.append(fmu.get(outputs_of(fmu.model_description)))
        return rows

    with FmuInstance(native_fmu, "first") as a:
        a.setup(parameters=params)
        steps(a, range(200))
        state = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(state)
        a.fmu.freeFMUstate(state)
        expected = steps(a, range(200, 260))
    with FmuInstance(native_fmu, "second") as b:
        restored = b.fmu.deSerializeFMUstate(blob)
        b.fmu.setFMUstate(restored)
        b.fmu.freeFMUstate(restored)
        assert b.get(["reference.kappa"]) == [250.0]
        assert steps(b, range(200, 260)) == expected
        with pytest.raises(FMICallException) as err:
            b.fmu.deSerializeFMUstate(blob[:-8])  # wrong size: refused, not read past the end
        assert err.value.status == 3 and "size" in b.messages[-1].message
        bad = bytearray(blob)
        bad[8:12] = (12345).to_bytes(4, "little")  # the machine-state field after the 8-byte tag
        corrupted = b.fmu.deSerializeFMUstate(bytes(bad))
        with pytest.raises(FMICallException) as err:
            b.fmu.setFMUstate(corrupted)
        assert err.value.status == 3
        b.fmu.freeFMUstate(corrupted)
        assert "corrupted" in b.messages[-1].message
        b.do_step(260 * H, H)  # the instance is as it was: it goes on


def test_interleaved_instances_are_independent(native_fmu):
    """Two instances with different parameters, stepped call by call in turn, each equal its
    own run alone (==): no global state in the C code."""
    inputs = random_inputs(300, seed=9)
    params = ({"strategy": 2}, {"strategy": 3, "reference.kappa": 200.0})

    def alone(p):
        return replay(native_fmu, inputs, p)[1]

    expected = [alone(p) for p in params]
    with FmuInstance(native_fmu, "a") as a, FmuInstance(native_fmu, "b") as b:
        outs = outputs_of(a.model_description)
        for fmu, p in zip((a, b), params):
            fmu.setup(parameters=p)
        rows = ([], [])
        for k in range(300):
            for j, fmu in enumerate((a, b)):
                fmu.set({n: float(v[k]) for n, v in inputs.items()})
                fmu.do_step(k * H, H)
                rows[j].append(fmu.get(outs))
    for j in range(2):
        assert np.array_equal(np.array(rows[j], dtype=float), expected[j])


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed (Debian package valgrind)")
@pytest.mark.slow
def test_no_memory_errors_or_leaks_under_valgrind(harness, native_fmu, tmp_path):
    """The C host runs the clipped-optimal controller (the strategy that allocates) under
    valgrind: no invalid read or write, no use of uninitialised memory, nothing leaked."""
    unzipped = extract(str(native_fmu), unzipdir=str(tmp_path / "u"))
    md = read_model_description(str(native_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    run = subprocess.run(["valgrind", "--leak-check=full", "--error-exitcode=9", str(harness), "200", repr(H), "1",
                          unzipped, f"{vr['strategy']}=3", harness_inputs(md), str(vr["voltage"])],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in run.stderr
    assert "definitely lost" not in run.stderr or "definitely lost: 0 bytes" in run.stderr


def test_win64_binary_exports_every_fmi2_function(native_fmu, tmp_path):
    """With the mingw-w64 cross compiler installed, the FMU also carries binaries/win64: a DLL
    that exports every function of fmi2Functions.h and imports nothing beyond Windows' own
    KERNEL32 and msvcrt (no libgcc or libwinpthread DLL to ship)."""
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    with zipfile.ZipFile(native_fmu) as zf:
        name = f"binaries/win64/{native.MODEL_IDENTIFIER}.dll"
        if name not in zf.namelist():
            pytest.skip(f"{native.MINGW_CC} not installed: no win64 binary built")
        dll = tmp_path / "x.dll"
        dll.write_bytes(zf.read(name))
    if objdump is None:
        pytest.skip("x86_64-w64-mingw32-objdump not installed")
    import re

    header = (native.NATIVE_DIR / "include" / "fmi2Functions.h").read_text()
    declared = set(re.findall(r"FMI2_Export\s+\w+TYPE\s+(fmi2\w+);", header))
    assert len(declared) == 44  # FMI 2.0: 44 functions (model exchange and co-simulation)
    table = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    exported = set(re.findall(r"\]\s+(fmi2\w+)", table))
    assert declared <= exported
    imports = set(re.findall(r"DLL Name: (\S+)", table))
    assert imports <= {"KERNEL32.dll", "msvcrt.dll"}


def wine_command():
    """wine's loader: Debian's wine package puts ``wine`` on PATH; wine64 alone only its loader
    in /usr/lib/wine."""
    for candidate in ("wine", "wine64", "/usr/lib/wine/wine64"):
        found = shutil.which(candidate)
        if found:
            return found
    return None


@pytest.mark.slow
def test_win64_binary_under_wine_agrees_with_the_linux_binary(native_fmu, harness, tmp_path):
    """The C host cross-compiled for win64 runs the FMU's win64 DLL under wine; the linux64
    build of the same host runs the linux64 binary; both read the same input bits from a file
    (random inputs with spikes into the sensor saturations, every strategy, 3 s). Every output
    agrees within 1e-9 of its peak (the issue's requirement; the DLL's libm, msvcrt's, may round
    exp/expm1 differently in the last bit, so bit identity is not required)."""
    mingw = shutil.which(native.MINGW_CC)
    if mingw is None:
        pytest.skip(f"{native.MINGW_CC} not installed (Debian package gcc-mingw-w64-x86-64): "
                    "no win64 binary and no win64 host")
    wine = wine_command()
    if wine is None:
        pytest.skip("wine not installed (Debian packages wine and wine64; .ci/run installs them when it can)")
    with zipfile.ZipFile(native_fmu) as zf:
        assert f"binaries/win64/{native.MODEL_IDENTIFIER}.dll" in zf.namelist()  # mingw was there at build
    exe = tmp_path / "fmi2_cs_harness.exe"
    proc = subprocess.run([mingw, "-std=c99", "-O2", "-Wall", "-Wextra", "-I", str(native.NATIVE_DIR / "include"),
                           str(Path(__file__).parent / "fmi2_cs_harness.c"), "-o", str(exe)],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr
    unzipped = extract(str(native_fmu), unzipdir=str(tmp_path / "u"))
    md = read_model_description(str(native_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    real_outs = [o for o in outputs_of(md) if md.modelVariables[vr[o]].type == "Real"]
    n_steps = 3000
    inputs = random_inputs(n_steps, seed=5)
    table = tmp_path / "inputs.bin"
    np.column_stack([inputs[n] for n in inputs_of(md)]).astype("<f8").tofile(table)
    in_arg = ",".join(str(vr[n]) for n in inputs_of(md)) + "@" + table.name
    out_arg = ",".join(str(vr[o]) for o in real_outs)
    env = {**os.environ, "WINEPREFIX": str(tmp_path / "wineprefix"), "WINEDEBUG": "-all"}
    worst = {}
    for strategy in ctl_law.STRATEGIES.values():
        args = [str(n_steps), repr(H), "1", unzipped, f"{vr['strategy']}={strategy}", in_arg, out_arg]
        runs = []
        for cmd in ([str(harness)], [wine, str(exe)]):
            run = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=600, cwd=tmp_path,
                                 env=env)
            assert run.returncode == 0, f"{cmd[0]}: exit status {run.returncode}\n{run.stderr[-3000:]}"
            rows = np.array([[float(x) for x in line.split(",")[3:]] for line in run.stdout.splitlines()])
            assert rows.shape == (n_steps, len(inputs) + len(real_outs))
            runs.append(rows)
        linux, win = runs
        assert np.array_equal(win[:, :len(inputs)], linux[:, :len(inputs)])  # the same inputs, bit for bit
        worst[strategy] = rel_error(win[:, len(inputs):], linux[:, len(inputs):])
        assert np.max(np.abs(linux[:, len(inputs) + real_outs.index("voltage")])) > 0  # the law acted
    print(f"win64 under wine vs linux64, worst output error / peak per strategy: {worst}")
    assert max(worst.values()) <= REL_TOL
    # the Limits page quotes the figure CI measured, to its printed digits
    import re

    readme = (Path(__file__).resolve().parents[2] / "docs" / "limits.md").read_text(encoding="utf-8")
    quoted = re.search(r"not\s+bit-identical,\s+every\s+output\s+within\s+(\S+)\s+of\s+its\s+peak", readme)
    assert quoted and max(worst.values()) > 0
    assert quoted.group(1) == f"{max(worst.values()):.1e}"


def test_linux_binary_exports_every_fmi2_function_and_nothing_else(native_fmu, tmp_path):
    import re

    with zipfile.ZipFile(native_fmu) as zf:
        so = tmp_path / "x.so"
        so.write_bytes(zf.read(f"binaries/linux64/{native.MODEL_IDENTIFIER}.so"))
    header = (native.NATIVE_DIR / "include" / "fmi2Functions.h").read_text()
    declared = set(re.findall(r"FMI2_Export\s+\w+TYPE\s+(fmi2\w+);", header))
    syms = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    exported = {line.split()[-1] for line in syms.splitlines() if line.strip()}
    assert exported == declared  # the law's mrc_* functions stay hidden (-fvisibility=hidden)
    needed = subprocess.run(["objdump", "-p", str(so)], capture_output=True, text=True, check=True).stdout
    assert set(re.findall(r"NEEDED\s+(\S+)", needed)) <= {"libm.so.6", "libc.so.6"}


# ---------------------------------------------------------------------------------------------
# a general building: five floors, not of shear-frame form, the damper in story 3 of two
# ---------------------------------------------------------------------------------------------
def _braced_five_story():
    """M, C, K of a five-story building with braces between floors 1-3 and 2-4 (K13, K24 != 0;
    tests/physics/test_controller_laws.py has the same building)."""
    k = np.array([6e5, 5.5e5, 5e5, 4.5e5, 4e5])
    K = np.zeros((5, 5))
    for i, ki in enumerate(k):
        K[i, i] += ki
        if i > 0:
            K[i - 1, i - 1] += ki
            K[i - 1, i] -= ki
            K[i, i - 1] -= ki
    for a, b, kb in ((0, 2, 2e5), (1, 3, 1.5e5)):
        K[a, a] += kb
        K[b, b] += kb
        K[a, b] -= kb
        K[b, a] -= kb
    M = np.diag([100.0, 95.0, 90.0, 85.0, 80.0])
    return M, 0.4 * M + 2e-4 * K, K


@pytest.fixture(scope="module")
def five_story_fmus(tmp_path_factory):
    from cosim.builds import build

    out = tmp_path_factory.mktemp("five")
    return build.build_fmu("MRController", out, n_stories=5), native.build_native_fmu(out, n_stories=5)


@pytest.mark.parametrize("strategy", list(ctl_law.STRATEGIES))
def test_five_story_braced_building_damper_in_story_3_of_two(five_story_fmus, strategy):
    """The controller of the damper in story 3 of a system with dampers in stories 1 and 3, on a
    non-shear five-story nominal building: random inputs on every floor, the story-1 damper's
    force as other_damper_force[1] (the Kalman filter's known input) and a force in story 4
    (other_damper_force[4], the adaptive law's f_j+1). The two builds agree as on the default
    system: passive, adaptive and the three laws on measured signals bit for bit (the same
    arithmetic); clipped-optimal and Lyapunov to 1e-9 of each output's peak (two Riccati
    designs, agreeing to ~1e-13). The LQG weights and intensities are those of
    test_controller_laws.test_lqg_over_two_damper_stories_against_an_independent_design: with the
    tuned defaults (a displacement noise intensity of 4e-7 m^2 s for two drifts) scipy's discrete
    Riccati solver refuses this building's filter as too ill-conditioned."""
    py_path, c_path = five_story_fmus
    M, C, K = _braced_five_story()
    params = {"strategy": ctl_law.STRATEGIES[strategy], "damper_story": 3, "system.damper[1]": 1,
              "lqg.accel_weight": 1e6, "lqg.ground_accel_intensity": 1.0, "lqg.accel_noise_intensity": 0.04,
              "lqg.disp_noise_intensity": 1e-8,
              "system.damper[2]": 0, "system.damper[3]": 1, "system.damper[4]": 0, "system.damper[5]": 0}
    cfg = ctl_law.ControllerConfig(nominal_mass_matrix=M, nominal_damping_matrix=C, nominal_stiffness_matrix=K,
                                   damper_story=3, damper_stories=(1, 3))
    for stem, mat in (("nominal.mass_matrix", M), ("nominal.damping_matrix", C), ("nominal.stiffness_matrix", K)):
        params.update({f"{stem}[{i + 1},{j + 1}]": float(mat[i, j]) for i in range(5) for j in range(5)})
    for names, field, _, _ in ctl_fmu.vector_parameters(5):
        if len(names) == 11:  # theta_S of story 3 of this building
            params.update({n: float(v) for n, v in zip(names, getattr(cfg, field))})
    rng = np.random.default_rng(11)
    n_steps = 1500
    t = np.arange(n_steps) * H
    inputs = {}
    for i, name in enumerate(ctl_fmu.input_names(5)):
        kind = name.split("[")[0]
        amp = {"displacement": 5e-3, "velocity": 0.1, "ground_acceleration": 3.0, "damper_force": 800.0,
               "absolute_acceleration": 5.0, "other_damper_force": 500.0}[kind]
        x = amp * np.sin(2 * np.pi * (1.1 + 0.37 * i) * t + i) + 0.1 * amp * rng.standard_normal(n_steps)
        if name in ("other_damper_force[2]", "other_damper_force[3]", "other_damper_force[5]"):
            x = 0.0 * x  # story 3 is this damper's, stories 2 and 5 have none
        inputs[name] = x
    outs_py, py = replay(py_path, inputs, params)
    outs_c, c = replay(c_path, inputs, params)
    assert outs_py == outs_c
    assert "structure_estimate[11]" in outs_py
    assert rel_error(c, py) <= REL_TOL
    if ctl_law.STRATEGIES[strategy] not in ctl_law.KALMAN_STRATEGIES:
        assert np.array_equal(c, py)
    if strategy == "adaptive":  # the estimates moved: the comparison is not of constants
        j = outs_py.index("structure_estimate[3]")
        assert np.ptp(py[:, j]) > 0.0
