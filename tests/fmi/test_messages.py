"""Messages in the user's names: a rule broken by parameters the user set through an FMU (or a
scenario's ``[controller.parameters]`` / ``[damper.parameters]``, which use the FMU names)
names those FMU variables, never the physics' dataclass fields. The C build's texts are the
same (tests/c/test_native_controller.py compares them)."""

from __future__ import annotations

import pytest

from cosim.builds.fmi_host import FmuCallError, FmuInstance
from cosim.master.backends.direct import make_direct_unit

CASES = [
    # (model, parameters, fragments the message must hold, a dataclass name it must not)
    ("MRController", {"identification.L": 1.0},
     ["identification.L = 1.0", "identification.L <= 1/identification.sigma_1"], "observer_gain_L"),
    ("MRController", {"damper_initial.a0": 1e9},
     ["damper_initial.a0 = 1000000000.0", "the bounds damper_lower.a0 .. damper_upper.a0 = ["], "damper_initial_estimates"),
    ("MRController", {"structure_initial[5]": 1e6},
     ["structure_initial[5] = 1000000.0", "the bounds structure_lower[5] .. structure_upper[5] = ["], "structure_initial_estimates"),
    ("MRDamper", {"boucwen.beta": 1e12},
     ["boucwen.beta = 1000000000000.0", "-boucwen.gamma < boucwen.beta <= boucwen.gamma"], "BoucWenParams"),
]
STEP_CASES = [
    ({"identification.Gamma[1]": 1e9},
     ["communication step h = 0.001 s", "h * max(identification.Gamma)", "Reduce identification.Gamma"], "Gamma_diag"),
    ({"identification.leakage": 2000.0}, ["h * identification.leakage"], "leakage_per_s"),
]


def _assert_names(text, fragments, field):
    for f in fragments:
        assert f in text, text
    assert field not in text and "ControllerConfig" not in text and "dt_s" not in text, text


@pytest.mark.parametrize("model,parameters,fragments,field", CASES)
def test_direct_backend_names_fmu_variables(model, parameters, fragments, field):
    unit = make_direct_unit(model, "dut")
    unit.enter_initialization(0.0, parameters)
    with pytest.raises(FmuCallError) as err:
        unit.exit_initialization()
    _assert_names(str(err.value), fragments, field)


@pytest.mark.parametrize("parameters,fragments,field", STEP_CASES)
def test_step_limits_name_fmu_variables(parameters, fragments, field):
    unit = make_direct_unit("MRController", "dut")
    unit.enter_initialization(0.0, parameters)
    unit.exit_initialization()
    with pytest.raises(FmuCallError) as err:
        unit.stepper()(0.0, 1e-3)
    _assert_names(str(err.value), fragments, field)


@pytest.mark.parametrize("model,parameters,fragments,field", CASES[:2] + CASES[3:])
def test_fmu_logs_name_fmu_variables(fmu_paths, model, parameters, fragments, field):
    """The pythonfmu build latches the error at initialisation and logs it; the first step
    is discarded with the same message."""
    with FmuInstance(fmu_paths[model], "dut") as fmu:
        fmu.setup(parameters=parameters)
        with pytest.raises(FmuCallError):
            fmu.do_step(0.0, 1e-3)
        _assert_names("\n".join(fmu.messages_text()), fragments, field)
