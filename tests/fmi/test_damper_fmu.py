"""MRDamper.fmu through fmpy against the physics module called directly."""

import math

import pytest

from cosim.builds.fmi_host import FmuCallError, FmuInstance
from fmus.damper import mr_damper_fmu as wiring
from fmus.damper import mr_damper_models as dm

H = 1e-3


def motion(k):
    """1 mm / 2 Hz plus 4 mm / 0.7 Hz piston motion and a voltage sweeping 0 .. 2.6 V (past
    v_max, so clipping happens too)."""
    t = k * H
    x = 1e-3 * math.sin(2 * math.pi * 2.0 * t) + 4e-3 * math.sin(2 * math.pi * 0.7 * t)
    xd = 1e-3 * 2 * math.pi * 2.0 * math.cos(2 * math.pi * 2.0 * t) + 4e-3 * 2 * math.pi * 0.7 * math.cos(
        2 * math.pi * 0.7 * t)
    v = 1.3 + 1.3 * math.sin(2 * math.pi * 0.9 * t)
    return x, xd, v


def fmu_parameters(model, preset):
    params = dm.params_to_dict(dm.PRESETS[preset])
    table = wiring.LUGRE_PARAMETERS if model == wiring.MODEL_LUGRE else wiring.BOUC_WEN_PARAMETERS
    values = {name: params[field] for name, field, _, _ in table}
    values["model"] = model
    return values


@pytest.mark.parametrize("model, preset", [(wiring.MODEL_BOUC_WEN, "spencer1997"),
                                           (wiring.MODEL_LUGRE, "lugre_fit_spencer"),
                                           (wiring.MODEL_LUGRE, "seed")])
def test_fmu_matches_physics_module(fmu_paths, model, preset):
    """The FMU only wires: same force, states and clip count as the physics module, to 1e-12
    relative (the same operations in the same order: the bound only absorbs nothing)."""
    damper = dm.make_damper(preset)
    outputs = ["force", "z", "y", "filtered_voltage"]
    with FmuInstance(fmu_paths["MRDamper"], "damper") as fmu:
        fmu.setup(parameters=fmu_parameters(model, preset))
        worst = 0.0
        for k in range(2000):
            x, xd, v = motion(k)
            fmu.set({"displacement": x, "velocity": xd, "voltage": v})
            got = fmu.get(outputs)
            want = [damper.force_N(x, xd, v), damper.z_m, damper.y_m, damper.filtered_voltage_V]
            for g, w in zip(got, want):
                worst = max(worst, abs(g - w) / max(abs(w), 1e-9))
            fmu.do_step(k * H, H)
            damper.step(x, xd, v, H)
        assert fmu.get(["voltage_clip_count"]) == [damper.clip_count]
    assert damper.clip_count > 0  # the sweep did exceed v_max
    assert worst <= 1e-12


def test_voltage_is_clipped_and_counted(fmu_paths):
    with FmuInstance(fmu_paths["MRDamper"], "damper") as fmu:
        fmu.setup(parameters={"model": wiring.MODEL_LUGRE})
        for k, v in enumerate([-1.0, 0.5, 3.0, 2.25, 10.0]):
            fmu.set({"displacement": 0.0, "velocity": 0.01, "voltage": v})
            fmu.do_step(k * H, H)
            assert fmu.get(["filtered_voltage"]) == [min(max(v, 0.0), dm.V_MAX_SPENCER_V)]
        assert fmu.get(["voltage_clip_count"]) == [3]


@pytest.mark.parametrize("name, value, rule_word", [
    ("model", 3, "model"), ("v_max", -1.0, "v_max"), ("lugre.a0", 0.0, "a0"),
    ("boucwen.eta", -5.0, "eta"), ("boucwen.c0a", math.nan, "c0a")])
def test_invalid_parameter_rejected_with_message(fmu_paths, name, value, rule_word):
    params = {name: value}
    if name.startswith("lugre."):
        params["model"] = wiring.MODEL_LUGRE
    fmu = FmuInstance(fmu_paths["MRDamper"], "damper")
    try:
        fmu.setup(parameters=params)
        with pytest.raises(FmuCallError) as err:
            fmu.do_step(0.0, H)
        assert err.value.status == 2
        log = " ".join(fmu.messages_text())
        assert rule_word in log and repr(value) in log
    finally:
        fmu.free()
