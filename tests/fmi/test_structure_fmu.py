"""ShearFrame.fmu (the N-floor linear building) through fmpy against the physics module called directly."""

import math

import numpy as np
import pytest

from cosim.builds import build
from cosim.builds.fmi_host import FmuCallError, FmuInstance
from fmus.structure import shear_frame_fmu as wiring
from fmus.structure import shear_frame_models as sfm


def names(prefix, n=3):
    return [f"{prefix}[{i}]" for i in range(1, n + 1)]


def outputs(n=3):
    return (names("displacement", n) + names("velocity", n) + names("absolute_acceleration", n) + names("drift", n)
            + names("drift_velocity", n))


OUTPUTS = outputs()


def ground_motion(k, h):
    # broadband deterministic excitation: two sines and a chirp-like term
    t = k * h
    return 2.0 * math.sin(2 * math.pi * 5.3 * t) + 1.5 * math.sin(2 * math.pi * 17.0 * t + 0.3 * t * t)


def damper_force(k, h):
    return 300.0 * math.sin(2 * math.pi * 3.1 * k * h)


def test_fmu_matches_physics_module(fmu_paths):
    """The FMU only wires: stepping it with forces in stories 1 and 3 reproduces the physics module
    on its default (the published Dyke et al. 1996 matrices) bit for bit (same code, same
    floating-point operations)."""
    h, n_steps = 1e-3, 1500
    frame = sfm.ShearFrame(sfm.dyke1996_published())
    with FmuInstance(fmu_paths["ShearFrame"], "structure") as fmu:
        fmu.setup()
        for k in range(n_steps):
            xg, f = ground_motion(k, h), damper_force(k, h)
            forces = [f, 0.0, -0.5 * f]
            fmu.set({"ground_acceleration": xg, **dict(zip(names("damper_force"), forces))})
            assert fmu.get(OUTPUTS) == frame.outputs(forces)
            fmu.do_step(k * h, h)
            frame.step(xg, forces, h)


def test_default_parameters_are_the_published_matrices(fmu_paths):
    defaults = {s.name: s.start for s in wiring.variable_table(3) if s.causality == "parameter"}
    assert defaults == wiring.matrix_parameters(sfm.dyke1996_published())
    assert defaults["stiffness_matrix[2,2]"] == 13.7e5
    with FmuInstance(fmu_paths["ShearFrame"], "structure") as fmu:
        assert fmu.output_names() == OUTPUTS


def test_matrix_parameters_reach_the_physics(fmu_paths):
    """A braced (non-shear) stiffness matrix and a damping matrix set through FMI give the physics
    of those matrices."""
    m, c, k = sfm.dyke1996_published_matrices()
    k = k.copy()
    k[0, 2] = k[2, 0] = -1.5e5  # a brace between floors 1 and 3
    k[0, 0] += 1.5e5
    k[2, 2] += 1.5e5
    b = sfm.BuildingMatrices(m * 1.2, k, c * 2.0)
    frame = sfm.ShearFrame(b)
    h = 1e-3
    with FmuInstance(fmu_paths["ShearFrame"], "structure") as fmu:
        fmu.setup(parameters=wiring.matrix_parameters(b))
        for step in range(300):
            xg = ground_motion(step, h)
            fmu.set({"ground_acceleration": xg, "damper_force[2]": 40.0})
            fmu.do_step(step * h, h)
            frame.step(xg, [0.0, 40.0, 0.0], h)
        assert fmu.get(OUTPUTS) == frame.outputs([0.0, 40.0, 0.0])


@pytest.mark.parametrize("values, text", [
    ({"mass_matrix[2,2]": -1.0}, "mass_matrix[2,2] = -1.0 kg: must be finite and > 0"),  # the declared range
    ({"mass_matrix[1,2]": 200.0, "mass_matrix[2,1]": 200.0}, "mass_matrix: eigenvalue 1 of 3 = -101.7"),
    ({"stiffness_matrix[1,3]": 1e4}, "stiffness_matrix[1,3] = 10000.0 N/m: must equal stiffness_matrix[3,1] = 0.0 N/m"),
    ({"stiffness_matrix[3,3]": 0.0}, "stiffness_matrix: eigenvalue 1 of 3 = -"),
    ({"damping_matrix[1,1]": -500.0}, "damping_matrix: eigenvalue 1 of 3 = -"),
    ({"mass_matrix[1,1]": float("nan")}, "mass_matrix[1,1] = nan kg: must be finite"),
    ({"stiffness_matrix[3,3]": float("inf")}, "stiffness_matrix[3,3] = inf N/m: must be finite"),
])
def test_invalid_parameter_rejected_with_message(fmu_paths, values, text):
    """Invalid matrices are rejected at initialisation: every step then discards, the log names the
    entry or eigenvalue, and the instance can still be freed."""
    fmu = FmuInstance(fmu_paths["ShearFrame"], "structure")
    try:
        fmu.setup(parameters=values)
        with pytest.raises(FmuCallError) as err:
            fmu.do_step(0.0, 1e-3)
        assert err.value.status == 2  # fmi2Discard
        log = " ".join(fmu.messages_text())
        assert text in log
    finally:
        fmu.free()


def test_n_stories_fixed_at_build(tmp_path):
    path = build.build_fmu("ShearFrame", tmp_path, n_stories=5)
    assert build.validate([path])[str(path)] == []
    frame = sfm.ShearFrame(sfm.default_matrices(5))
    h = 1e-3
    outs = outputs(5)
    with FmuInstance(path, "structure5") as fmu:
        assert fmu.output_names() == outs
        fmu.setup()
        for k in range(200):
            xg = ground_motion(k, h)
            fmu.set({"ground_acceleration": xg, "damper_force[1]": 5.0, "damper_force[4]": -3.0})
            fmu.do_step(k * h, h)
            frame.step(xg, [5.0, 0.0, 0.0, -3.0, 0.0], h)
        assert fmu.get(outs) == frame.outputs([5.0, 0.0, 0.0, -3.0, 0.0])
