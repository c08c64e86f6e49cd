"""A yielding version of the Dyke et al. (1996) frame: bilinear (Steel01) story springs, OpenSees.

The elastic model is ``dyke1996_elastic.py`` (the published M, K, C exactly: story springs 5.16e5,
6.84e5, 6.84e5 N/m, 2000 N/m from floor 2 to the ground, story dashpots 125, 50, 50 N.s/m). Here
each story spring is a Steel01 (bilinear, kinematic hardening) material of the same initial
stiffness k_i, yield force k_i * dy_i and post-yield stiffness ratio ``POST_YIELD_RATIO``; the
dashpots and the small floor-2 ground spring stay elastic. Below yield the model is the elastic
one.

Yield drifts ``YIELD_DRIFT_M`` (story 1..3; 6.7, 3.8, 2.4 mm): 1.25 times the story's peak drift of the elastic frame,
uncontrolled (5.37, 3.07, 1.90 mm, rounded up to two digits), under the benchmark record (El Centro 1940 NS compressed five times in time, PGA
3.42 m/s2) as it is, so the frame stays elastic under that record and yields when it is scaled
up: at amplitude x2 the peak ductilities are above 1 in every story (docs/opensees.md has the
numbers, from tests/master/test_opensees_nonlinear.py). ``PARAMETERS`` may override
``yield_drift_m`` (three values) and ``post_yield_ratio``.

Convention of the OpenSees structure (docs/opensees.md): FLOOR_NODES bottom to top, DOF 1, the
damper of story j between floor j-1 and floor j (the default DAMPER_NODES).
"""

import openseespy.opensees as ops

PARAMETERS = globals().get("PARAMETERS", {})
MASS_KG = 98.3
STORY_STIFFNESS_N_PER_M = (5.16e5, 6.84e5, 6.84e5)
STORY_DAMPING_N_S_PER_M = (125.0, 50.0, 50.0)
FLOOR2_GROUND_STIFFNESS_N_PER_M = 2000.0
YIELD_DRIFT_M = tuple(PARAMETERS.get("yield_drift_m", (6.7e-3, 3.8e-3, 2.4e-3)))
POST_YIELD_RATIO = float(PARAMETERS.get("post_yield_ratio", 0.1))

ops.model("basic", "-ndm", 1, "-ndf", 1)
ops.node(0, 0.0)
ops.fix(0, 1)
for floor in (1, 2, 3):
    ops.node(floor, 0.0)
    ops.mass(floor, MASS_KG)
for story, (k, c, dy) in enumerate(zip(STORY_STIFFNESS_N_PER_M, STORY_DAMPING_N_S_PER_M, YIELD_DRIFT_M), start=1):
    ops.uniaxialMaterial("Steel01", story, k * dy, k, POST_YIELD_RATIO)
    ops.element("zeroLength", story, story - 1, story, "-mat", story, "-dir", 1)
    ops.uniaxialMaterial("Elastic", 10 + story, 0.0, c)
    ops.element("zeroLength", 10 + story, story - 1, story, "-mat", 10 + story, "-dir", 1)
ops.uniaxialMaterial("Elastic", 4, FLOOR2_GROUND_STIFFNESS_N_PER_M, 0.0)
ops.element("zeroLength", 4, 0, 2, "-mat", 4, "-dir", 1)

FLOOR_NODES = [1, 2, 3]
LATERAL_DOF = 1
#: the story springs (element tags, story 1..3): their forces give the dissipated energy
STORY_ELEMENTS = [1, 2, 3]
