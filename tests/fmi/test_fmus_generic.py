"""Checks every built FMU must pass, generated from its model description.

A new FMU or a new variable is covered automatically: inputs, parameters and outputs are read
from modelDescription.xml, not listed here.
"""

import math
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.builds.fmi_host import FmuCallError, FmuInstance

MODELS = ["MRDamper", "ShearFrame", "MRController", "GroundTable", "MRControllerNative"]
#: FMUs written in C (issue 7): the FMI 2.0 state machine holds in full there; pythonfmu cannot
#: return fmi2Error from a setter, so its FMUs log and ignore instead (see the tests below)
NATIVE = {"MRControllerNative"}

# A plausible, smooth input signal per unit (amplitude, frequency): any value the FMU must accept.
SIGNALS = {"m": (2e-3, 2.0), "m/s": (2e-2, 2.0), "m/s2": (1.0, 3.0), "N": (200.0, 1.5), "V": (1.0, 1.0)}


@pytest.fixture(scope="module")
def all_paths(every_fmu_paths):
    """Every FMU of the session, the native controller included."""
    return every_fmu_paths


def model_path(all_paths, name):
    if name not in all_paths:
        pytest.skip(f"{name}.fmu is not built by this version")
    return all_paths[name]


def inputs_of(md):
    return [v for v in md.modelVariables if v.causality == "input"]


def drive(fmu, md, k, h):
    values = {}
    for v in inputs_of(md):
        amp, freq = SIGNALS[v.unit]
        offset = amp if v.unit == "V" else 0.0
        values[v.name] = offset + amp * math.sin(2 * math.pi * freq * k * h + 0.1 * len(v.name))
    fmu.set(values)


@pytest.mark.parametrize("name", MODELS)
def test_validates_with_zero_problems(all_paths, name):
    assert validate_fmu(str(model_path(all_paths, name))) == []


@pytest.mark.parametrize("name", MODELS)
def test_every_variable_has_description_and_si_unit(all_paths, name):
    md = read_model_description(str(model_path(all_paths, name)))
    defined = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, f"{v.name} has no description"
        if v.type == "Real":
            assert v.unit in defined, f"{v.name}: unit {v.unit!r} not in UnitDefinitions"


@pytest.mark.parametrize("name", MODELS)
def test_outputs_declare_dependencies(all_paths, name):
    md = read_model_description(str(model_path(all_paths, name)))
    inputs = {v.name for v in inputs_of(md)}
    for unknown in md.outputs:
        assert unknown.dependencies is not None
        assert {d.name for d in unknown.dependencies} <= inputs


def test_bundled_module_names_unique_across_fmus(all_paths):
    all_paths = {k: v for k, v in all_paths.items() if k not in NATIVE}  # pythonfmu FMUs only
    """FMUs in one process share one module cache: apart from pythonfmu itself (the same
    files, bundled by pythonfmu's builder into every FMU), no two FMUs may bundle a top-level
    Python module or package of the same name."""
    seen = {}
    for name, path in all_paths.items():
        with zipfile.ZipFile(path) as zf:
            tops = {n.split("/")[1].removesuffix(".py") for n in zf.namelist()
                    if n.startswith("resources/") and n.count("/") >= 1 and (n.endswith(".py") or n.count("/") >= 2)}
        tops.discard("pythonfmu")
        for top in tops:
            assert top not in seen, f"{top} bundled by both {seen[top]} and {name}"
            seen[top] = name
    assert len(seen) >= 2 * len(all_paths)  # each FMU: its script and its package


@pytest.mark.parametrize("name", MODELS)
def test_non_finite_input_discards_with_message_and_host_survives(all_paths, name):
    """Every input, NaN and +-Inf: fmi2Discard, a message naming the input, its value and the
    rule, the state unchanged (the run continues exactly like a run that never saw the bad
    value), and the instance can be freed."""
    path = model_path(all_paths, name)
    md = read_model_description(str(path))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    h = 1e-3
    with FmuInstance(path, "reference") as ref:
        ref.setup()
        for k in range(3):
            drive(ref, md, k, h)
            ref.do_step(k * h, h)
        expected = ref.get(outputs)
    for var in inputs_of(md):
        for bad in (math.nan, math.inf, -math.inf):
            with FmuInstance(path, "dut") as fmu:
                fmu.setup()
                for k in range(2):
                    drive(fmu, md, k, h)
                    fmu.do_step(k * h, h)
                saved = fmu.fmu.getFMUstate() if name in NATIVE else None
                fmu.set({var.name: bad})
                with pytest.raises(FmuCallError) as err:
                    fmu.do_step(2 * h, h)
                assert err.value.status == 2, f"{var.name} = {bad}: not a discard"
                text = err.value.messages[-1]
                assert var.name in text and repr(bad) in text and "finite" in text
                if saved is not None:
                    # FMI 2.0: after fmi2Discard the slave is in stepFailed, where fmi2DoStep is
                    # illegal (fmi2Error); a master goes on from a saved state
                    with pytest.raises(FmuCallError) as again:
                        fmu.do_step(2 * h, h)
                    assert again.value.status == 3 and "stepFailed" in again.value.messages[-1]
                    fmu.fmu.setFMUstate(saved)
                    fmu.fmu.freeFMUstate(saved)
                drive(fmu, md, 2, h)
                fmu.do_step(2 * h, h)
                assert fmu.get(outputs) == expected, f"{var.name} = {bad} changed the state"


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan, math.inf])
def test_bad_step_size_discards(all_paths, name, h):
    with FmuInstance(model_path(all_paths, name), "dut") as fmu:
        fmu.setup()
        with pytest.raises(FmuCallError) as err:
            fmu.do_step(0.0, h)
        assert err.value.status == 2 and "step size" in err.value.messages[-1]


@pytest.mark.parametrize("name", MODELS)
def test_rollback_reproduces_steps_bit_for_bit(all_paths, name):
    """getFMUstate / setFMUstate include the hidden physics states: replaying 30 steps after a
    rollback gives the very same outputs (==, not approximately)."""
    path = model_path(all_paths, name)
    md = read_model_description(str(path))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    h = 1e-3
    with FmuInstance(path, "dut") as fmu:
        fmu.setup()
        for k in range(300):
            drive(fmu, md, k, h)
            fmu.do_step(k * h, h)
        state = fmu.fmu.getFMUstate()
        runs = []
        try:
            for _ in range(2):
                fmu.fmu.setFMUstate(state)
                run = []
                for k in range(300, 330):
                    drive(fmu, md, k, h)
                    run.append(fmu.get(outputs))
                    fmu.do_step(k * h, h)
                    run.append(fmu.get(outputs))
                runs.append(run)
        finally:
            fmu.fmu.freeFMUstate(state)
    assert runs[0] == runs[1]


@pytest.mark.parametrize("name", MODELS)
def test_fixed_parameter_after_initialisation_is_ignored_and_logged(all_paths, name):
    """Every parameter (generated from the model description), Real and Integer: setting it
    after initialisation is an illegal call (FMI 2.0 asks for fmi2Error, which the C build
    returns; pythonfmu's setters cannot return a status), so the FMU logs an error naming it and
    keeps the value: the run continues exactly like a run that never saw the calls (==)."""
    path = model_path(all_paths, name)
    md = read_model_description(str(path))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    h = 1e-3

    def run(fmu):
        record = []
        for k in range(3):
            drive(fmu, md, k, h)
            fmu.do_step(k * h, h)
            record.append(fmu.get(outputs))
        return record

    with FmuInstance(path, "reference") as ref:
        ref.setup()
        expected = run(ref)
    with FmuInstance(path, "dut") as fmu:
        fmu.setup()
        for param in params:
            before = fmu.get([param.name])
            new = before[0] + 1 if param.type == "Integer" else 2.0 * before[0] + 1.0
            try:
                fmu.set({param.name: new})
            except FmuCallError as err:  # the C build returns fmi2Error, as FMI 2.0 asks
                assert name in NATIVE and err.status == 3, param.name
            else:
                assert name not in NATIVE, f"{param.name}: set after initialisation returned fmi2OK"
            assert fmu.get([param.name]) == before, param.name
            last = fmu.messages_text()[-1]
            assert last.startswith("[Error]") and param.name in last and "fixed parameter" in last
        assert run(fmu) == expected


@pytest.mark.parametrize("name", MODELS)
def test_model_version_is_the_package_version(all_paths, name):
    from importlib.metadata import version

    md = read_model_description(str(model_path(all_paths, name)))
    assert md.version == version("mr-cosim")


@pytest.mark.parametrize("name", ["MRController", "MRControllerNative"])
def test_each_instance_gets_its_own_log_messages(all_paths, name):
    """Two instances of one FMU: a discard of the first is logged to the first's logger only,
    also after a third instance was created and freed (fmpy's logging proxy, which the host no
    longer uses, routed everything to the instance created last)."""
    path = model_path(all_paths, name)
    with FmuInstance(path, "first") as a, FmuInstance(path, "second") as b:
        a.setup()
        b.setup()
        with FmuInstance(path, "third") as c:
            c.setup()
        a.set({"velocity[1]": math.nan})
        with pytest.raises(FmuCallError):
            a.do_step(0.0, 1e-3)
        assert "velocity[1] = nan" in a.messages[-1].message
        assert not any("velocity[1]" in m.message for m in b.messages)
