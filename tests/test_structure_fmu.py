"""ShearFrame.fmu through fmpy against the physics module called directly."""

import math

import numpy as np
import pytest

from cosim import build
from cosim.fmi_host import FmuCallError, FmuInstance
from fmus.structure import shear_frame_models as sfm


def names(prefix, n=3):
    return [f"{prefix}[{i}]" for i in range(1, n + 1)]


OUTPUTS = names("displacement") + names("velocity") + names("absolute_acceleration") + names("drift")


def ground_motion(k, h):
    # broadband deterministic excitation: two sines and a chirp-like term
    t = k * h
    return 2.0 * math.sin(2 * math.pi * 5.3 * t) + 1.5 * math.sin(2 * math.pi * 17.0 * t + 0.3 * t * t)


def damper_force(k, h):
    return 300.0 * math.sin(2 * math.pi * 3.1 * k * h)


def test_fmu_matches_physics_module(fmu_paths):
    """The FMU only wires: stepping it must reproduce the physics module to 1e-12 (same code,
    same floating-point operations; the tolerance only allows for a different summation order)."""
    h, n_steps = 1e-3, 1500
    frame = sfm.ShearFrame(sfm.dyke1996_params())
    with FmuInstance(fmu_paths["ShearFrame"], "structure") as fmu:
        fmu.setup()
        worst = 0.0
        for k in range(n_steps):
            xg, f = ground_motion(k, h), damper_force(k, h)
            fmu.set({"ground_acceleration": xg, "damper_force": f})
            got = np.array(fmu.get(OUTPUTS))
            want = np.array(frame.outputs(f))
            scale = np.maximum(np.abs(want), 1e-3)
            worst = max(worst, float(np.max(np.abs(got - want) / scale)))
            fmu.do_step(k * h, h)
            frame.step(xg, f, h)
    assert worst <= 1e-12


def test_parameters_reach_the_physics(fmu_paths):
    """Non-default story values set through FMI give the physics of those values."""
    params = sfm.uniform_params(3, 120.0, 4.0e5, 80.0)
    values = {}
    for i in range(1, 4):
        values[f"mass[{i}]"] = 120.0
        values[f"stiffness[{i}]"] = 4.0e5
        values[f"damping[{i}]"] = 80.0
    frame = sfm.ShearFrame(params)
    h = 1e-3
    with FmuInstance(fmu_paths["ShearFrame"], "structure") as fmu:
        fmu.setup(parameters=values)
        for k in range(300):
            xg = ground_motion(k, h)
            fmu.set({"ground_acceleration": xg, "damper_force": 0.0})
            fmu.do_step(k * h, h)
            frame.step(xg, 0.0, h)
        fmu.set({"damper_force": 0.0})
        np.testing.assert_allclose(fmu.get(OUTPUTS), frame.outputs(0.0), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name, value", [("mass[2]", -1.0), ("stiffness[1]", 0.0), ("damping[3]", -5.0),
                                         ("mass[1]", float("nan")), ("stiffness[3]", float("inf"))])
def test_invalid_parameter_rejected_with_message(fmu_paths, name, value):
    """An invalid parameter is rejected at initialisation: every step then discards, the log
    names the parameter and its value, and the instance can still be freed."""
    fmu = FmuInstance(fmu_paths["ShearFrame"], "structure")
    try:
        fmu.setup(parameters={name: value})
        with pytest.raises(FmuCallError) as err:
            fmu.do_step(0.0, 1e-3)
        assert err.value.status == 2  # fmi2Discard
        log = " ".join(fmu.messages_text())
        assert name in log and repr(value) in log
    finally:
        fmu.free()


def test_n_stories_fixed_at_build(tmp_path):
    path = build.build_fmu("ShearFrame", tmp_path, n_stories=5)
    assert build.validate([path])[str(path)] == []
    params = sfm.uniform_params(5, 98.3, 6.84e5, 50.0)
    frame = sfm.ShearFrame(params)
    h = 1e-3
    outs = (names("displacement", 5) + names("velocity", 5) + names("absolute_acceleration", 5)
            + names("drift", 5))
    with FmuInstance(path, "structure5") as fmu:
        assert fmu.output_names() == outs
        fmu.setup()
        for k in range(200):
            xg = ground_motion(k, h)
            fmu.set({"ground_acceleration": xg, "damper_force": 5.0})
            fmu.do_step(k * h, h)
            frame.step(xg, 5.0, h)
        np.testing.assert_allclose(fmu.get(outs), frame.outputs(5.0), rtol=1e-12, atol=1e-15)
