"""The Dyke et al. (1996) three-story frame as an OpenSees model (elastic), for the OpenSees structure.

Source: S. J. Dyke, B. F. Spencer Jr., M. K. Sain, J. D. Carlson (1996), "Modeling and control of
magnetorheological dampers for seismic response reduction", Smart Materials and Structures 5,
565-575: the published model of the scaled three-story test frame,

    M = 98.3 I kg,
    K = 1e5 [[12.0, -6.84, 0], [-6.84, 13.7, -6.84], [0, -6.84, 6.84]] N/m,
    C = [[175, -50, 0], [-50, 100, -50], [0, -50, 50]] N.s/m.

K22 = 13.7e5 N/m is not of shear-frame form (a shear frame has K22 = k2 + k3 = 6.84e5 + 6.84e5 =
13.68e5). Any symmetric K is a set of springs: one between floors i and j of stiffness -K_ij, and
one from floor i to the ground of stiffness sum_j K_ij (the row sum). For this K that is the three
story springs 5.16e5, 6.84e5, 6.84e5 N/m and one spring of 0.02e5 = 2000 N/m from floor 2 to the
ground; C (row sums 125, 0, 0) is of shear-frame form: story dashpots 125, 50, 50 N.s/m. Each is a
zeroLength element in the lateral direction with an Elastic material (E = the stiffness, eta = the
dashpot), so the model's K and C are the published ones exactly (tests/physics/test_opensees_frame.py
reads them back from OpenSees).

Convention of the OpenSees structure (docs/opensees.md): FLOOR_NODES bottom to top, DOF 1, the
damper of story j between floor j-1 and floor j (the default DAMPER_NODES).
"""

import openseespy.opensees as ops

MASS_KG = 98.3
STORY_STIFFNESS_N_PER_M = (5.16e5, 6.84e5, 6.84e5)
STORY_DAMPING_N_S_PER_M = (125.0, 50.0, 50.0)
FLOOR2_GROUND_STIFFNESS_N_PER_M = 2000.0  # K22 = 6.84e5 + 6.84e5 + 2000 = 13.7e5

ops.model("basic", "-ndm", 1, "-ndf", 1)
ops.node(0, 0.0)
ops.fix(0, 1)
for floor in (1, 2, 3):
    ops.node(floor, 0.0)
    ops.mass(floor, MASS_KG)
for story, (k, c) in enumerate(zip(STORY_STIFFNESS_N_PER_M, STORY_DAMPING_N_S_PER_M), start=1):
    ops.uniaxialMaterial("Elastic", story, k, c)
    ops.element("zeroLength", story, story - 1, story, "-mat", story, "-dir", 1)
ops.uniaxialMaterial("Elastic", 4, FLOOR2_GROUND_STIFFNESS_N_PER_M, 0.0)
ops.element("zeroLength", 4, 0, 2, "-mat", 4, "-dir", 1)

FLOOR_NODES = [1, 2, 3]
LATERAL_DOF = 1
