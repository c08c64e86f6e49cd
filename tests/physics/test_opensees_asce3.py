"""The ASCE nonlinear benchmark's 3-story building (cosim/data/opensees/asce3_sac_la.py).

References: the frequencies Ohtori et al. (2004) give for it (0.99, 3.06, 5.83 Hz), and the
first-yield curvature of each member's section (2 Fy / (E d)).
"""

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("openseespy.opensees")

import cosim  # noqa: E402
from cosim.scenarios.ground_motions import elcentro  # noqa: E402
from fmus.structure import opensees_frame as osf  # noqa: E402

SCRIPT = Path(cosim.__file__).parent / "data" / "opensees" / "asce3_sac_la.py"
PUBLISHED_HZ = (0.99, 3.06, 5.83)  # Ohtori et al. (2004), the 3-story building


def test_first_three_frequencies_within_2_percent_of_the_paper():
    ops = osf.import_opensees()
    ops.wipe()
    exec(compile(SCRIPT.read_text(), str(SCRIPT), "exec"), {})
    ops.wipeAnalysis()
    got = [math.sqrt(w2) / (2 * math.pi) for w2 in ops.eigen(3)]
    ops.wipe()
    # the issue's 2 %: the members' stiffness from handbook dimensions (fibre sections), the
    # masses from the paper; measured 0.984, 3.040, 5.809 Hz (-0.7 %, -0.7 %, -0.4 %)
    np.testing.assert_allclose(got, PUBLISHED_HZ, rtol=0.02)


@pytest.mark.slow
def test_it_yields_under_the_el_centro_record():
    # the benchmark's El Centro at full scale (Ohtori et al. run 0.5, 1.0 and 1.5 of it), 12 s
    h = 0.01
    frame = osf.OpenSeesFrame(SCRIPT, substeps=2)
    try:
        hinges = frame.script_names["HINGE_ELEMENTS"]
        peak = dict.fromkeys(hinges, 0.0)
        for a in elcentro().on_grid(h, 12.0):
            frame.step(a, [0.0, 0.0, 0.0], h)
            for e in hinges:
                for section in (1, 5):  # the element's ends
                    peak[e] = max(peak[e], abs(frame.ops.eleResponse(e, "section", section, "deformation")[1]))
    finally:
        frame.close()
    ductility = {e: peak[e] / hinges[e] for e in hinges}
    assert max(ductility.values()) > 1.0, ductility
