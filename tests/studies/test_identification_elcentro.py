"""Damper identification in the closed loop under El Centro: force prediction error of the
identified LuGre model on the Spencer plant, after 2 s.

The plant (Spencer Bouc-Wen) is outside the LuGre family (fit error 0.43 NRMSE over 0.5-15 mm
strokes), so the estimates need not converge and the prediction error cannot vanish. Two
settings:

* the shipped (tuned) defaults: the design study required the estimates to settle; its
  identification is slow and leaks toward the prior, so it must predict *no worse* than the
  same controller with its estimates frozen (the issue's requirement), and its estimates must
  meet the settling bounds it was tuned under;
* the identification experiment's settings (``IDENTIFICATION_EXPERIMENT``: the plain gradient
  law at h Gamma = 1): it must predict clearly better than the frozen model.

Run with the direct backend (bit-identical to the FMUs, tests/master/test_master.py).
"""

import numpy as np
import pytest

from cosim.studies import design, experiments
from cosim.scenarios import scenario as sc
from fmus.controller import mr_controller_fmu, mr_controller_laws


def run(strategy, extra, params):
    s = sc.Scenario(name="elcentro").replace(simulation={"backend": "direct"},
                                              controller={"strategy": strategy, **extra, "parameters": params})
    result, _ = experiments.run_scenario(s, {})
    return result


def nrmse_after(result, t0=2.0):
    t = np.asarray(result.time)
    eps = result["controller.identification_error"]  # f_hat - f
    f = result["controller.estimated_force"] - eps   # the measured force the controller saw
    late = t >= t0
    return float(np.sqrt(np.mean(eps[late] ** 2)) / np.sqrt(np.mean(f[late] ** 2)))


EXPERIMENT = mr_controller_fmu.fmu_parameters(mr_controller_laws.IDENTIFICATION_EXPERIMENT)


@pytest.mark.parametrize("strategy, extra", [("adaptive", {}), ("passive", {"passive_voltage_V": 1.0})])
def test_shipped_identification_predicts_no_worse_than_frozen_and_settles(strategy, extra, capsys):
    identified = run(strategy, extra, {})
    frozen = run(strategy, extra, experiments.frozen_gains(3))
    a, f = nrmse_after(identified), nrmse_after(frozen)
    d = design.identification_diagnostics(identified, *design.bounds(sc.Scenario(), {}))
    with capsys.disabled():
        print(f"\n{strategy} (shipped defaults): force prediction NRMSE after 2 s of El Centro: identified "
              f"{a:.3f}, frozen {f:.3f}; estimate variation {d['variation_per_s']:.3f} 1/s, at a bound "
              f"{d['at_bound']:.3f}")
    # measured 0.355 / 0.622 (adaptive) and 0.310 / 0.702 (passive): no worse than frozen, with
    # 1e-3 for the rounding of a ratio of two RMS values over 4000 samples
    assert a <= f + 1e-3
    quoted = {"adaptive": (0.355, 0.622), "passive": (0.310, 0.702)}[strategy]  # docs/fmus.md's
    assert abs(a - quoted[0]) <= 0.005 and abs(f - quoted[1]) <= 0.005
    if strategy == "adaptive":
        # the settling bounds the design study held the adaptive designs to (cosim/data/studies/
        # default.toml); measured 0.16 1/s, 0.026. Under passive 1.0 V, which the study did not
        # constrain (the estimates do not act there), they vary more: 1.8 1/s, 0.12 at a bound.
        assert d["variation_per_s"] <= 0.5 and d["at_bound"] < 0.1
    else:
        assert abs(d["variation_per_s"] - 1.765) <= 0.01 and abs(d["at_bound"] - 0.119) <= 0.005


@pytest.mark.parametrize("strategy, extra", [("adaptive", {}), ("passive", {"passive_voltage_V": 1.0})])
def test_identification_experiment_beats_the_frozen_model_under_el_centro(strategy, extra, capsys):
    hand = mr_controller_fmu.fmu_parameters(mr_controller_laws.HAND_TUNED_DEFAULTS)
    adaptive = nrmse_after(run(strategy, extra, {**hand, **EXPERIMENT}))
    frozen = nrmse_after(run(strategy, extra, {**hand, **experiments.frozen_gains(3)}))
    with capsys.disabled():
        print(f"\n{strategy} (identification experiment): force prediction NRMSE after 2 s of El Centro: "
              f"identified {adaptive:.3f}, frozen nominal fit {frozen:.3f}")
    # measured 0.28 / 0.42 (adaptive) and 0.14 / 0.54 (passive 1 V) on the published Dyke frame. Required: below 3/4 of the
    # frozen model's error (a clear gain, with room for tuning changes) and below 0.3 (the
    # nominal fit's own error at these ~1 mm strokes is 0.4-0.5, DESIGN.md section 7)
    assert adaptive < 0.75 * frozen
    assert adaptive < 0.3
    # docs/fmus.md's figures (0.279 / 0.418 adaptive, 0.138 / 0.536 passive), to 0.005: a
    # deterministic run; the margin covers a libm that rounds differently, not a weaker gain.
    # The adaptive run at h Gamma = 1 amplifies round-off (docs/limits.md): on the shear frame of
    # before OpenBLAS's AVX2 and AVX-512 kernels gave 0.170 and 0.194; on the published frame both
    # give 0.279 (measured with OPENBLAS_CORETYPE=Haswell and the machine's own SkylakeX)
    quoted = {"adaptive": ((0.279,), 0.418), "passive": ((0.138,), 0.536)}[strategy]
    assert min(abs(adaptive - q) for q in quoted[0]) <= 0.005 and abs(frozen - quoted[1]) <= 0.005
