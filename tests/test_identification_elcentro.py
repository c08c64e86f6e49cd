"""Damper identification in the closed loop under El Centro (issue: force prediction error of the
identified LuGre model on the Spencer plant, after 2 s).

The plant (Spencer Bouc-Wen) is outside the LuGre family (fit error 0.43 NRMSE over 0.5-15 mm
strokes), so the estimates need not converge and the prediction error cannot vanish. What the
identification must do is predict the measured force clearly better than the same controller
with its estimates frozen at the nominal fit. Run with the direct backend (bit-identical to the
FMUs, tests/test_master.py).
"""

import numpy as np
import pytest

from cosim import experiments
from cosim import scenario as sc


def nrmse_after(strategy, extra, frozen, t0=2.0):
    params = experiments.FROZEN_GAINS if frozen else {}
    s = sc.Scenario(name="elcentro").replace(simulation={"backend": "direct"},
                                              controller={"strategy": strategy, **extra, "parameters": params})
    result, _ = experiments.run_scenario(s, {})
    t = np.asarray(result.time)
    eps = result["controller.identification_error"]  # f_hat - f
    f = result["controller.estimated_force"] - eps   # the measured force the controller saw
    late = t >= t0
    return float(np.sqrt(np.mean(eps[late] ** 2)) / np.sqrt(np.mean(f[late] ** 2)))


@pytest.mark.parametrize("strategy, extra", [("adaptive", {}), ("passive", {"passive_voltage_V": 1.0})])
def test_identification_beats_the_frozen_model_under_el_centro(strategy, extra, capsys):
    adaptive = nrmse_after(strategy, extra, frozen=False)
    frozen = nrmse_after(strategy, extra, frozen=True)
    with capsys.disabled():
        print(f"\n{strategy}: force prediction NRMSE after 2 s of El Centro: identified {adaptive:.3f}, "
              f"frozen nominal fit {frozen:.3f}")
    # measured 0.19 / 0.42 (adaptive) and 0.13 / 0.54 (passive 1 V). Required: below 3/4 of the
    # frozen model's error (a clear gain, with room for tuning changes) and below 0.3 (the
    # nominal fit's own error at these ~1 mm strokes is 0.4-0.5, DESIGN.md section 7)
    assert adaptive < 0.75 * frozen
    assert adaptive < 0.3
