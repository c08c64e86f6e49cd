"""Bad input, tried systematically (issue 5), generated from each FMU's modelDescription.xml.

Every case is derived from the model description, so a new parameter or input is covered
automatically:

* every parameter, set out of its declared range (below ``min``, above ``max``; Real also NaN,
  +Inf, -Inf): a message naming the parameter, the value and the rule, and the instance is then
  freed without trouble. The C build (MRControllerNative) refuses at
  fmi2ExitInitializationMode with fmi2Error, as FMI 2.0 asks; the pythonfmu builds cannot
  return an error there, so their first fmi2DoStep returns fmi2Discard;
* every input, absurdly large finite values: accepted with finite outputs, or rejected with
  fmi2Discard and a message naming the input; never a non-finite output, never a crash;
* calls out of the FMI sequence: fmi2DoStep before initialisation, fmi2Reset and a rerun,
  fmi2Terminate and fmi2FreeInstance after a discarded step (setting a fixed parameter after
  initialisation: every parameter, in test_fmus_generic.py).

The outcome of every case that ran is counted per FMU and printed as a table after the module
(a report; no test depends on it).
"""

import collections
import math

import pytest
from fmpy import extract, read_model_description

from cosim.builds.fmi_host import FmuCallError, FmuInstance
from fmus.controller import mr_controller_fmu
from fmus.damper import mr_damper_fmu
from fmus.ground import ground_table_fmu
from fmus.structure import shear_frame_fmu

MODELS = ["MRDamper", "ShearFrame", "MRController", "GroundTable", "MRControllerNative"]
#: FMUs written in C (issue 7): an invalid parameter is refused by fmi2ExitInitializationMode
#: with fmi2Error, as FMI 2.0 asks; pythonfmu cannot return an error there, so its FMUs latch it
#: and discard the first step instead
NATIVE = {"MRControllerNative"}
H = 1e-3
DISCARD = 2
ERROR = 3
LARGE_INPUTS = (1e300, -1e300, 1e30)
# A plausible, smooth input signal per unit (amplitude, frequency), as in test_fmus_generic.
SIGNALS = {"m": (2e-3, 2.0), "m/s": (2e-2, 2.0), "m/s2": (1.0, 3.0), "N": (200.0, 1.5), "V": (1.0, 1.0)}

#: the variable table each FMU is built from (the FMUs of the session fixture have 3 stories)
TABLES = {
    "MRDamper": mr_damper_fmu.variable_table,
    "ShearFrame": lambda: shear_frame_fmu.variable_table(3),
    "MRController": lambda: mr_controller_fmu.variable_table(3),
    "GroundTable": ground_table_fmu.variable_table,
    "MRControllerNative": lambda: mr_controller_fmu.variable_table(3),  # the same table
}

#: (FMU, kind of case, outcome) -> number of cases
SUMMARY: collections.Counter = collections.Counter()


@pytest.fixture(scope="module")
def all_paths(every_fmu_paths):
    """Every FMU of the session, the native controller included."""
    return every_fmu_paths


def first_step(fmu, name, parameters):
    """Set ``parameters`` in initialisation mode and take one step: ``(accepted, status, message)``.
    The C build refuses invalid parameters at fmi2ExitInitializationMode (fmi2Error), the
    pythonfmu builds at the first fmi2DoStep (fmi2Discard)."""
    try:
        fmu.setup(parameters=parameters)
        fmu.do_step(0.0, H)
    except FmuCallError as err:
        return False, err.status, (err.messages[-1] if err.messages else "")
    return True, None, ""


def rejection_status(name):
    return ERROR if name in NATIVE else DISCARD


@pytest.fixture(scope="module")
def unzipped(all_paths, tmp_path_factory):
    """Each FMU extracted once (instances share the folder: extraction is most of the cost)."""
    root = tmp_path_factory.mktemp("unzipped")
    return {name: extract(str(path), unzipdir=str(root / name)) for name, path in all_paths.items()}


def model_path(fmu_paths, name):
    if name not in fmu_paths:
        pytest.skip(f"{name}.fmu is not built by this version")
    return fmu_paths[name]


def variables(md, causality):
    return [v for v in md.modelVariables if v.causality == causality]


def out_of_range_values(var):
    """(label, value) pairs outside the declared range of ``var``, from its min/max attributes."""
    cases = []
    if var.type == "Integer":
        if var.min is not None:
            cases.append(("below min", int(var.min) - 1))
        if var.max is not None:
            cases.append(("above max", int(var.max) + 1))
        return cases
    if var.min is not None:
        lo = float(var.min)
        cases.append(("below min", lo - max(1.0, abs(lo))))
    if var.max is not None:
        hi = float(var.max)
        cases.append(("above max", hi + max(1.0, abs(hi))))
    return cases + [("NaN", math.nan), ("+Inf", math.inf), ("-Inf", -math.inf)]


def drive(fmu, md, k):
    values = {}
    for v in variables(md, "input"):
        amp, freq = SIGNALS[v.unit]
        offset = amp if v.unit == "V" else 0.0
        values[v.name] = offset + amp * math.sin(2 * math.pi * freq * k * H + 0.1 * len(v.name))
    fmu.set(values)


def run(fmu, md, outputs, steps):
    """``steps`` driven steps; the outputs after each, as one list."""
    record = []
    for k in range(steps):
        drive(fmu, md, k)
        fmu.do_step(k * H, H)
        record.append(fmu.get(outputs))
    return record


# -- 1. every parameter out of its declared range -----------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_out_of_range_parameter_discards_first_step_and_frees(all_paths, unzipped, name):
    path = model_path(all_paths, name)
    md = read_model_description(str(path))
    params = variables(md, "parameter")
    assert params, f"{name} has no parameter"
    failures = []
    for var in params:
        for label, bad in out_of_range_values(var):
            with FmuInstance(path, "dut", unzip_dir=unzipped[name]) as fmu:
                accepted, status, text = first_step(fmu, name, {var.name: bad})
                if accepted:
                    failures.append(f"{var.name} {label} ({bad!r}): step accepted")
                    SUMMARY[name, "parameter out of range", "ACCEPTED"] += 1
                else:
                    value_txt = repr(bad) if var.type == "Real" else str(bad)
                    ok = (status == rejection_status(name) and f"{var.name} = {value_txt}" in text
                          and "must be" in text)
                    if not ok:
                        failures.append(f"{var.name} {label} ({bad!r}): status {status}, message {text!r}")
                    outcome = ("error" if name in NATIVE else "discard") if ok else "WRONG"
                    SUMMARY[name, "parameter out of range", outcome] += 1
            # leaving the with-block terminated and freed the instance: reaching here is the check
    assert failures == []


@pytest.mark.parametrize("name", MODELS)
def test_declared_bounds_agree_with_the_physics_at_the_bound(all_paths, unzipped, name):
    """At each declared bound itself: an inclusive bound (FMI 2.0 min/max) is accepted by the
    physics (the first step succeeds), an exclusive one ("> 0") is rejected. Checks that the
    table's ranges say what the physics modules' own validation says, and that the model
    description carries the table's min/max."""
    path = model_path(all_paths, name)
    md_vars = {v.name: v for v in read_model_description(str(path)).modelVariables}
    failures = []
    for spec in TABLES[name]():
        if spec.causality != "parameter":
            continue
        var = md_vars[spec.name]
        for attribute, bound, exclusive in (("min", spec.min, spec.min_exclusive),
                                            ("max", spec.max, spec.max_exclusive)):
            declared = getattr(var, attribute)
            if (declared is None) != (bound is None) or (bound is not None and float(declared) != bound):
                failures.append(f"{spec.name}: modelDescription {attribute} = {declared!r}, table {bound!r}")
            if bound is None:
                continue
            value = int(bound) if spec.type == "Integer" else float(bound)
            with FmuInstance(path, "dut", unzip_dir=unzipped[name]) as fmu:
                accepted, _, text = first_step(fmu, name, {spec.name: value})
            if accepted == exclusive:
                failures.append(f"{spec.name} = {value!r} ({'exclusive' if exclusive else 'inclusive'} {attribute}): "
                                f"{'accepted' if accepted else 'rejected: ' + text}")
            outcome = "accepted" if accepted else ("error" if name in NATIVE else "discard")
            SUMMARY[name, f"at {'exclusive' if exclusive else 'inclusive'} bound", outcome] += 1
    assert failures == []


# -- 2. absurdly large finite inputs ---------------------------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_huge_finite_inputs_accepted_finite_or_discarded_naming_the_input(all_paths, unzipped, name):
    path = model_path(all_paths, name)
    md = read_model_description(str(path))
    outputs = [v.name for v in variables(md, "output")]
    failures = []
    for var in variables(md, "input"):
        for bad in LARGE_INPUTS:
            with FmuInstance(path, "dut", unzip_dir=unzipped[name]) as fmu:
                fmu.setup()
                run(fmu, md, outputs, 2)
                fmu.set({var.name: bad})
                try:
                    fmu.do_step(2 * H, H)
                    outcome = "accepted"
                except FmuCallError as err:
                    text = err.messages[-1] if err.messages else ""
                    outcome = "discard"
                    if err.status != DISCARD or var.name not in text:
                        failures.append(f"{var.name} = {bad!r}: status {err.status}, message {text!r}")
                        outcome = "WRONG"
                values = fmu.get(outputs)  # after a discard too: no output may be non-finite
                bad_out = [o for o, x in zip(outputs, values) if not math.isfinite(x)]
                if bad_out:
                    failures.append(f"{var.name} = {bad!r} ({outcome}): non-finite outputs {bad_out}")
                    outcome = "NON-FINITE"
                SUMMARY[name, "huge finite input", outcome] += 1
    assert failures == []


# -- 3. calls out of the FMI sequence --------------------------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_do_step_before_initialisation_rejected_with_message(all_paths, unzipped, name):
    """fmi2DoStep straight after fmi2Instantiate is illegal (FMI 2.0 state machine): the
    standard asks for fmi2Error, which the C build returns; pythonfmu can only give
    fmi2Discard (do_step returns False)."""
    path = model_path(all_paths, name)
    with FmuInstance(path, "dut", unzip_dir=unzipped[name]) as fmu:
        with pytest.raises(FmuCallError) as err:
            fmu.do_step(0.0, H)
        assert err.value.status == rejection_status(name)
        assert "before initialisation" in err.value.messages[-1]
    SUMMARY[name, "doStep before init", "error" if name in NATIVE else "discard"] += 1


@pytest.mark.parametrize("name", MODELS)
def test_reset_then_rerun_is_bit_for_bit(all_paths, unzipped, name):
    """fmi2Reset returns the instance to the state after fmi2Instantiate (pythonfmu builds a new
    Python slave): a second run, with the same non-default parameter, equals the first (==)."""
    path = model_path(all_paths, name)
    md = read_model_description(str(path))
    outputs = [v.name for v in variables(md, "output")]
    real_param = next(v for v in variables(md, "parameter") if v.type == "Real" and v.min is not None)
    value = float(real_param.start) * 1.25 + 0.5  # moves away from min
    runs = []
    with FmuInstance(path, "dut", unzip_dir=unzipped[name]) as fmu:
        for _ in range(2):
            fmu.setup(parameters={real_param.name: value})
            runs.append(run(fmu, md, outputs, 40))
            fmu.call("fmi2Reset", fmu.fmu.reset)
        # after the reset the parameter is back at its start value
        if name in NATIVE:  # FMI 2.0: no fmi2GetReal in state "instantiated"
            fmu.fmu.setupExperiment(startTime=0.0)
            fmu.fmu.enterInitializationMode()
        assert fmu.get([real_param.name]) == [float(real_param.start)]
    assert runs[0] == runs[1]
    SUMMARY[name, "reset + rerun", "bit-for-bit"] += 1


@pytest.mark.parametrize("name", MODELS)
def test_terminate_and_free_after_discarded_step(all_paths, unzipped, name):
    path = model_path(all_paths, name)
    md = read_model_description(str(path))
    bad_param = next(v for v in variables(md, "parameter") if v.type == "Real")
    fmu = FmuInstance(path, "dut", unzip_dir=unzipped[name])
    try:
        if name in NATIVE:  # refused at fmi2ExitInitializationMode: state "error", only free/reset
            with pytest.raises(FmuCallError) as err:
                fmu.setup(parameters={bad_param.name: math.nan})
            assert err.value.status == ERROR
            with pytest.raises(FmuCallError) as err:  # illegal in state "error"
                fmu.call("fmi2Terminate", fmu.fmu.terminate)
            assert err.value.status == ERROR and "illegal call sequence" in err.value.messages[-1]
        else:
            fmu.setup(parameters={bad_param.name: math.nan})
            with pytest.raises(FmuCallError) as err:
                fmu.do_step(0.0, H)
            assert err.value.status == DISCARD
            fmu.call("fmi2Terminate", fmu.fmu.terminate)  # raises unless fmi2OK
        fmu.fmu.terminate = lambda: None  # free() below must not terminate a second time
    finally:
        fmu.free()
    assert fmu.freed
    SUMMARY[name, "terminate + free after discard", "ok"] += 1


@pytest.mark.parametrize("name", MODELS)
def test_reset_clears_a_latched_parameter_error(all_paths, unzipped, name):
    """After a step discarded for an invalid parameter, fmi2Reset and a valid setup give the
    same run as a fresh instance (==)."""
    path = model_path(all_paths, name)
    md = read_model_description(str(path))
    outputs = [v.name for v in variables(md, "output")]
    bad_param = next(v for v in variables(md, "parameter") if v.type == "Real")
    with FmuInstance(path, "reference", unzip_dir=unzipped[name]) as ref:
        ref.setup()
        expected = run(ref, md, outputs, 5)
    with FmuInstance(path, "dut", unzip_dir=unzipped[name]) as fmu:
        accepted, status, text = first_step(fmu, name, {bad_param.name: math.inf})
        assert not accepted and status == rejection_status(name) and bad_param.name in text
        fmu.call("fmi2Reset", fmu.fmu.reset)
        fmu.setup()
        assert run(fmu, md, outputs, 5) == expected
    SUMMARY[name, "reset after latched error", "recovered"] += 1


# -- summary ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_out_of_range_cases_cover_every_parameter(all_paths, name):
    """The cases of test 1 cover every parameter of the model description: each Real one
    (NaN, +-Inf, and its bounds) and each Integer one with a declared bound. Self-contained:
    it reads only the model description, whatever other tests ran."""
    md = read_model_description(str(model_path(all_paths, name)))
    params = variables(md, "parameter")
    covered = {v.name for v in params if out_of_range_values(v)}
    expected = {v.name for v in params if v.type == "Real" or v.min is not None or v.max is not None}
    assert covered == expected
    for v in params:
        labels = [label for label, _ in out_of_range_values(v)]
        assert ("below min" in labels) == (v.min is not None) and ("above max" in labels) == (v.max is not None)


@pytest.fixture(scope="module", autouse=True)
def _summary_report(request):
    """After this module: the outcome counts of the cases that ran, as a table (a report, not
    a test: it asserts nothing and prints only what ran)."""
    yield
    reporter = request.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None or not SUMMARY:
        return
    reporter.write_line("")
    reporter.write_line("Bad-input cases per FMU and outcome (tests/fmi/test_bad_input.py)")
    reporter.write_line(f"{'FMU':<20}{'case':<34}{'outcome':<16}{'count':>6}")
    for (fmu, kind, outcome), n in sorted(SUMMARY.items()):
        reporter.write_line(f"{fmu:<20}{kind:<34}{outcome:<16}{n:>6}")
    reporter.write_line(f"{'total':<70}{sum(SUMMARY.values()):>6}")
