"""The yielding frame (cosim/data/opensees/dyke1996_bilinear.py): it yields, and controlled runs finish.

References: the elastic model of the same frame (below yield the two are the same model), the
nonlinear criteria's own hand-checked tests (tests/studies/test_nonlinear_criteria.py).
"""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("openseespy.opensees")

import cosim  # noqa: E402
from cosim import nonlinear_criteria as nc  # noqa: E402
from cosim.scenarios.ground_motions import elcentro  # noqa: E402
from cosim.master import CoSimulation  # noqa: E402
from fmus.controller import mr_controller_laws as law  # noqa: E402
from fmus.structure.opensees_frame import OpenSeesFrame  # noqa: E402

DATA = Path(cosim.__file__).parent / "data" / "opensees"
BILINEAR, ELASTIC = DATA / "dyke1996_bilinear.py", DATA / "dyke1996_elastic.py"
YIELD_DRIFT_M = np.array([6.7e-3, 3.8e-3, 2.4e-3])  # the script's
STIFFNESS_N_PER_M = np.array([5.16e5, 6.84e5, 6.84e5])
H = 1e-3
FREE_S = 3.0  # free vibration after the record, for the residual drift


def motion(amplitude):
    return elcentro().scaled(time_scale=0.2, amplitude_scale=amplitude)


def uncontrolled(script, amplitude):
    """Drifts and story-spring forces of the frame alone, the record then FREE_S of rest."""
    ag = np.concatenate([motion(amplitude).on_grid(H), np.zeros(int(FREE_S / H))])
    frame = OpenSeesFrame(script)
    try:
        drift, force = [], []
        for a in ag:
            frame.step(a, [0.0, 0.0, 0.0], H)
            drift.append(frame.outputs([0.0, 0.0, 0.0])[9:12])
            force.append([frame.ops.eleForce(e)[1] for e in (1, 2, 3)])
    finally:
        frame.close()
    return np.array(drift), np.array(force)


def test_below_yield_it_is_the_elastic_frame_and_scaled_up_it_yields():
    d1, _ = uncontrolled(BILINEAR, 1.0)
    de, _ = uncontrolled(ELASTIC, 1.0)
    mu1 = nc.ductility(d1, YIELD_DRIFT_M)
    assert np.all(mu1 < 1.0), mu1  # the record as it is: elastic (yield drift 1.25 x its peak)
    # the same model below yield: Steel01 is linear there (round-off apart)
    np.testing.assert_allclose(d1, de, rtol=0, atol=1e-12 * np.max(np.abs(de)))
    d2, f2 = uncontrolled(BILINEAR, 2.0)
    mu2 = nc.ductility(d2, YIELD_DRIFT_M)
    assert np.all(mu2 > 1.0), mu2  # x2: every story yields
    energy = nc.dissipated_energy(d2, f2, STIFFNESS_N_PER_M)
    assert np.all(energy > 0.0), energy


@pytest.mark.slow
@pytest.mark.parametrize("strategy", [law.STRATEGY_PASSIVE, law.STRATEGY_ADAPTIVE, law.STRATEGY_CLIPPED_OPTIMAL,
                                      law.STRATEGY_LYAPUNOV, law.STRATEGY_DECENTRALIZED_BANG_BANG,
                                      law.STRATEGY_MAXIMUM_ENERGY_DISSIPATION,
                                      law.STRATEGY_MODULATED_HOMOGENEOUS_FRICTION])
def test_every_strategy_runs_to_the_end_on_the_yielding_frame(strategy):
    from test_opensees_cosim import MODELS, spec_connections

    quake = motion(2.0)
    duration = quake.duration_s
    sim = CoSimulation(MODELS, spec_connections(), ground=quake, backend="direct", n_stories=3,
                       parameters={"controller": {"strategy": strategy}}, fmu_paths={"OpenSeesStructure": BILINEAR})
    res = sim.run(duration)
    assert res.time[-1] == pytest.approx(duration, abs=H)
    drift = np.column_stack([res[f"structure.drift[{i}]"] for i in (1, 2, 3)])
    mu = nc.ductility(drift, YIELD_DRIFT_M)
    assert np.all(np.isfinite(mu)) and np.max(np.abs(res["damper.force"])) > 100.0
