"""MRController.fmu through fmpy against the control laws called directly."""

import dataclasses
import math

import numpy as np
import pytest

from cosim.builds import build
from cosim.builds.fmi_host import FmuCallError, FmuInstance
from fmus.controller import mr_controller_fmu as wiring
from fmus.controller import mr_controller_laws as law

H = 1e-3
DIAGNOSTICS = (["voltage", "command_force", "estimated_force", "identification_error", "observer_state"]
               + [f"damper_estimate.{n}" for n in wiring.DAMPER_NAMES]
               + [f"structure_estimate[{i}]" for i in range(1, 8)] + ["reference_error"])


def measurements(k, n=3):
    """Structure-like motion at 3 and 7 Hz and a force following the velocity."""
    t = k * H
    x1 = 2e-3 * math.sin(2 * math.pi * 3 * t) + 5e-4 * math.sin(2 * math.pi * 7 * t)
    v1 = 2e-3 * 2 * math.pi * 3 * math.cos(2 * math.pi * 3 * t) + 5e-4 * 2 * math.pi * 7 * math.cos(2 * math.pi * 7 * t)
    x2, v2 = 1.6 * x1, 1.6 * v1
    xg = 1.5 * math.sin(2 * math.pi * 2.5 * t)
    f = 400.0 * math.tanh(v1 / 0.01) + 3e4 * x1
    acc = [-(2 * math.pi * 3) ** 2 * x1 * (1 + 0.3 * i) for i in range(n)]
    return x1, x2, v1, v2, xg, f, acc


def inputs_dict(m, n=3):
    x1, x2, v1, v2, xg, f, acc = m
    d = {"displacement[1]": x1, "displacement[2]": x2, "velocity[1]": v1, "velocity[2]": v2,
         "ground_acceleration": xg, "damper_force": f}
    d.update({f"absolute_acceleration[{i + 1}]": a for i, a in enumerate(acc)})
    return d


def law_step(ctl, m, n=3):
    """The law's step on the inputs of :func:`inputs_dict` (floors above 2 and the other dampers' forces
    at their start value 0)."""
    x1, x2, v1, v2, xg, f, acc = m
    pad = [0.0] * (n - 2)
    return ctl.step([x1, x2] + pad, [v1, v2] + pad, xg, f, acc, H, [0.0] * n)


def law_outputs(ctl):
    return ([ctl.voltage_V, ctl.command_force_N, ctl.estimated_force_N, ctl.identification_error_N, ctl.z_hat_m]
            + list(ctl.damper_estimates) + list(ctl.theta_S_hat) + [ctl.xi_m_per_s])


@pytest.mark.parametrize("strategy", [law.STRATEGY_PASSIVE, law.STRATEGY_ADAPTIVE, law.STRATEGY_CLIPPED_OPTIMAL])
def test_fmu_matches_control_law(fmu_paths, strategy):
    """The FMU only wires: every output equals the law's, to 1e-12 relative (same code)."""
    ctl = law.MRControllerLaw(law.ControllerConfig(strategy=strategy), 3)
    with FmuInstance(fmu_paths["MRController"], "controller") as fmu:
        fmu.setup(parameters={"strategy": strategy})
        worst = 0.0
        for k in range(1500):
            m = measurements(k)
            fmu.set(inputs_dict(m))
            fmu.do_step(k * H, H)
            v = law_step(ctl, m)
            got = fmu.get(DIAGNOSTICS)
            want = law_outputs(ctl)
            assert 0.0 <= got[0] <= law.ControllerConfig().v_max_V
            assert got[0] == v
            for g, w in zip(got, want):
                worst = max(worst, abs(g - w) / max(abs(w), 1e-12))
    assert worst <= 1e-12


def test_zero_gains_freeze_the_estimates(fmu_paths):
    """The ablation: with every adaptation gain at zero the estimates stay at their initial
    values exactly, while the controller still runs."""
    params = {f"identification.Gamma[{i}]": 0.0 for i in range(1, 6)}
    params.update({f"adaptation.P[{i}]": 0.0 for i in range(1, 8)})
    cfg = law.ControllerConfig()
    with FmuInstance(fmu_paths["MRController"], "controller") as fmu:
        fmu.setup(parameters=params)
        volts = []
        for k in range(1000):
            fmu.set(inputs_dict(measurements(k)))
            fmu.do_step(k * H, H)
            volts.append(fmu.get(["voltage"])[0])
        est = fmu.get([f"damper_estimate.{n}" for n in wiring.DAMPER_NAMES])
        sest = fmu.get([f"structure_estimate[{i}]" for i in range(1, 8)])
    np.testing.assert_allclose(est, cfg.damper_initial_estimates, rtol=1e-14)  # a0 = theta3/s1 round trip
    assert sest == list(cfg.structure_initial_estimates)
    assert max(volts) > 0.0


@pytest.mark.parametrize("name, value", [("strategy", 8), ("strategy", 0), ("reference.zeta", 0.0),
                                         ("reference.omega", -1.0), ("v_max", 0.0),
                                         ("identification.Gamma[2]", -1.0), ("identification.mu", math.nan)])
def test_invalid_parameter_rejected_with_message(fmu_paths, name, value):
    fmu = FmuInstance(fmu_paths["MRController"], "controller")
    try:
        fmu.setup(parameters={name: value})
        with pytest.raises(FmuCallError) as err:
            fmu.do_step(0.0, H)
        assert err.value.status == 2
        assert repr(value) in " ".join(fmu.messages_text())
    finally:
        fmu.free()


def test_step_beyond_gain_limit_rejected(fmu_paths):
    """h max(Gamma) < 2 is the discrete stability limit of the gradient law: a step that
    breaks it is rejected with a message saying so."""
    gamma = law.ControllerConfig().Gamma_diag[0]
    h = 2.5 / gamma
    with FmuInstance(fmu_paths["MRController"], "controller") as fmu:
        fmu.setup()
        fmu.set(inputs_dict(measurements(0)))
        with pytest.raises(FmuCallError):
            fmu.do_step(0.0, h)
        assert "gradient" in fmu.messages_text()[-1]


def test_five_story_build(tmp_path):
    path = build.build_fmu("MRController", tmp_path, n_stories=5)
    assert build.validate([path])[str(path)] == []
    cfg = wiring.default_config(5)
    ctl = law.MRControllerLaw(dataclasses.replace(cfg, strategy=law.STRATEGY_CLIPPED_OPTIMAL), 5)
    with FmuInstance(path, "controller5") as fmu:
        fmu.setup(parameters={"strategy": law.STRATEGY_CLIPPED_OPTIMAL})
        for k in range(300):
            m = measurements(k, 5)
            fmu.set(inputs_dict(m, 5))
            fmu.do_step(k * H, H)
            law_step(ctl, m, 5)
        np.testing.assert_allclose(fmu.get(wiring.output_names(5)), law_outputs(ctl), rtol=1e-12, atol=1e-15)

