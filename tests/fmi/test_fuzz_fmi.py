"""Every FMU fuzzed through its FMI interface (issue 22): tests/fmi/fmi_fuzz.py, one process per FMU.

The fuzzer (Hypothesis, no example database, a fixed seed: the same sequences every run) plays
random FMI call sequences on each FMU the project builds and checks, after every call, that the
host survives, that nothing returns fmi2Fatal, that a call returning fmi2OK leaves every output
finite and that an illegal call is refused or logged as an error (tests/fmi/fmi_fuzz.py says how).

Budget: ``MR_COSIM_FUZZ_EXAMPLES`` examples per FMU (default :data:`CI_EXAMPLES`, a few seconds
each on one core); ``MR_COSIM_FUZZ_SEED`` another seed. A longer hunt, e.g.::

    MR_COSIM_FUZZ_EXAMPLES=5000 .venv/bin/python -m pytest tests/fmi/test_fuzz_fmi.py -q

A broken invariant fails the test with the smallest call sequence Hypothesis found; it replays
with ``python tests/fmi/fmi_fuzz.py FMU --examples N --seed S`` (the test prints the command).
"""

import ctypes
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
FUZZER = HERE / "fmi_fuzz.py"
MODELS = ["ShearFrame", "MRDamper", "MRController", "GroundTable", "MRControllerNative"]
#: examples per FMU in CI
CI_EXAMPLES = 150
EXAMPLES = int(os.environ.get("MR_COSIM_FUZZ_EXAMPLES", CI_EXAMPLES))
SEED = int(os.environ.get("MR_COSIM_FUZZ_SEED", 22))


def run_fuzzer(path, examples=EXAMPLES, seed=SEED, env=None, timeout=900):
    """Run tests/fmi/fmi_fuzz.py on one FMU in a process of its own; (completed process, command)."""
    cmd = [sys.executable, str(FUZZER), str(path), "--examples", str(examples), "--seed", str(seed)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    return proc, " ".join(cmd)


def summary_of(proc) -> dict:
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("model", MODELS)
def test_fuzzed_fmu_keeps_every_invariant(every_fmu_paths, model):
    proc, cmd = run_fuzzer(every_fmu_paths[model])
    assert proc.returncode == 0, (f"{model}: the fuzzer broke an invariant (exit {proc.returncode}); replay: {cmd}\n"
                                  f"{proc.stdout[-6000:]}\n{proc.stderr[-6000:]}")
    s = summary_of(proc)
    print(f"\n{model}: {s['examples']} examples, {s['steps']} fmi2DoStep calls ({s['ok_steps']} OK), "
          f"{s['seconds']} s")
    assert s["examples"] == EXAMPLES
    # the sequences reach the model: OK steps whose outputs were checked, and refused ones
    assert s["ok_steps"] > 0 and s["steps"] > s["ok_steps"]


@pytest.fixture(scope="module")
def broken_fmu(tmp_path_factory):
    """A fixture FMU that returns fmi2OK with a NaN output from its second step on."""
    from pythonfmu.builder import FmuBuilder

    out = tmp_path_factory.mktemp("broken")
    return FmuBuilder.build_FMU(HERE / "fuzz_fixtures" / "broken_nan.py", dest=out)


def test_negative_control_a_broken_fmu_is_caught_with_a_minimal_reproducer(broken_fmu):
    proc, _ = run_fuzzer(broken_fmu, examples=50)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "output y = nan is not finite" in proc.stdout
    # Hypothesis prints the falsifying sequence it shrank to: initialise, then two steps
    text = proc.stdout + proc.stderr
    assert "Falsifying example" in text or "Failing test case" in text
    assert "('init',), ('exit',)" in text


# ---------------------------------------------------------------------------------------------
# After fmi2Discard, the documented recovery gives the run that never failed
# ---------------------------------------------------------------------------------------------
sys.path.insert(0, str(HERE))
import fmi_fuzz  # noqa: E402  (the fuzzer's raw-call harness)

#: a step each FMU discards, and how: (input name, value) or a step size
PROVOCATIONS = {
    "ShearFrame": [("damper_force[1]", math.nan), ("h", 1e300), ("h", -1.0)],
    "MRDamper": [("velocity", math.inf), ("h", -1.0)],
    "MRController": [("displacement[1]", math.nan), ("h", math.nan)],
    "MRControllerNative": [("displacement[1]", math.nan), ("h", 0.0)],
}


def _play(h, n, bad_at=None, provocation=None, recover="state"):
    """n steps with smooth inputs; at step ``bad_at`` a provoked discard, then the recovery.

    Returns the outputs after every step (a list of lists) and the status of the bad step."""
    inputs = [v for v in h.inputs if v.type == "Real"]
    outs = []
    bad_status = None
    state = fmi_fuzz.fmi2FMUstate()

    def set_inputs(k):
        for j, var in enumerate(inputs):
            h.set_value(var, h.scale[h.inputs.index(var)] * 0.3 * math.sin(0.05 * k * (j + 1)))

    def read():
        n_out = len(h.real_out)
        vr = (fmi_fuzz.fmi2ValueReference * n_out)(*h.real_out)
        values = (fmi_fuzz.fmi2Real * n_out)()
        h.call("fmi2GetReal", vr, n_out, values)
        return list(values)

    def start():
        h.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
        h.call("fmi2EnterInitializationMode")
        assert h.call("fmi2ExitInitializationMode") == fmi_fuzz.OK

    start()
    for k in range(n):
        set_inputs(k)
        if k == bad_at:
            name, value = provocation
            assert h.call("fmi2GetFMUstate", ctypes.byref(state)) == fmi_fuzz.OK
            step = fmi_fuzz.DEFAULT_STEP
            if name == "h":
                step = value
            else:
                h.set_value(next(v for v in h.inputs if v.name == name), value)
            bad_status = h.call("fmi2DoStep", ctypes.c_double(k * 1e-3), ctypes.c_double(step), 1)
            if recover == "state":
                assert h.call("fmi2SetFMUstate", state) == fmi_fuzz.OK
            else:  # fmi2Reset and the run again from its start
                assert h.call("fmi2Reset") == fmi_fuzz.OK
                start()
                for k2 in range(k):
                    set_inputs(k2)
                    assert h.call("fmi2DoStep", ctypes.c_double(k2 * 1e-3), ctypes.c_double(1e-3), 1) == 0
            h.call("fmi2FreeFMUstate", ctypes.byref(state))
            set_inputs(k)
        assert h.call("fmi2DoStep", ctypes.c_double(k * 1e-3), ctypes.c_double(1e-3), 1) == fmi_fuzz.OK
        outs.append(read())
    return outs, bad_status


@pytest.mark.parametrize("model", sorted(PROVOCATIONS))
def test_after_a_discard_the_documented_recovery_equals_a_run_that_never_failed(every_fmu_paths, model):
    """Set the state saved before the step (or fmi2Reset and start again): the rest of the run
    is bit-identical to a run without the failed step (the same operations on the same
    floating-point values, so no tolerance)."""
    h = fmi_fuzz.Harness(str(every_fmu_paths[model]))
    try:
        h.fmu.instantiate(callbacks=h._callbacks, loggingOn=True)
        reference, _ = _play(h, 60)
        h.fmu.fmi2FreeInstance(h.fmu.component)
        for provocation in PROVOCATIONS[model]:
            for recover in ("state", "reset"):
                h.log.clear()
                h.fmu.instantiate(callbacks=h._callbacks, loggingOn=True)
                got, status = _play(h, 60, bad_at=25, provocation=provocation, recover=recover)
                h.fmu.fmi2FreeInstance(h.fmu.component)
                assert status in (fmi_fuzz.DISCARD, fmi_fuzz.ERROR), (provocation, status)
                assert any(s >= fmi_fuzz.DISCARD for s, _ in h.log), (provocation, h.log)
                assert got == reference, (provocation, recover)
    finally:
        h.close()
