"""The OpenSees structure in the master: direct unit and OpenSeesStructure.fmu, closed loop.

References: the two backends (the same physics through FMI and in-process), and ShearFrame (the
exact zero-order-hold solution) on an OpenSees model of the very same matrices.
"""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("openseespy.opensees")

import cosim  # noqa: E402
from cosim.builds import build  # noqa: E402
from cosim.scenarios.ground_motions import elcentro  # noqa: E402
from cosim.master import CoSimulation, Connection  # noqa: E402
from cosim.master.failure import RunError  # noqa: E402
from fmus.structure import shear_frame_models as sfm  # noqa: E402

DYKE = Path(cosim.__file__).parent / "data" / "opensees" / "dyke1996_elastic.py"
MODELS = {"structure": "OpenSeesStructure", "damper": "MRDamper", "controller": "MRController"}
N = 3


def spec_connections(n=N):
    """The issue 23 connection table for one damper in story 1 (the structure FMU's new names)."""
    C = Connection
    table = [C("ground.acceleration", "structure.ground_acceleration"),
             C("ground.acceleration", "controller.ground_acceleration"),
             C("structure.drift[1]", "damper.displacement"),
             C("structure.drift_velocity[1]", "damper.velocity"),
             C("damper.force", "structure.damper_force[1]"),
             C("damper.force", "controller.damper_force")]
    table += [C(f"structure.{v}[{i}]", f"controller.{v}[{i}]") for v in ("displacement", "velocity") for i in (1, 2)]
    table += [C(f"structure.absolute_acceleration[{i}]", f"controller.absolute_acceleration[{i}]")
              for i in range(1, n + 1)]
    table.append(C("controller.voltage", "damper.voltage"))
    return table


def spring_script(path, m, k, c):
    """An OpenSees model of the matrices M (diagonal), K, C: a zeroLength spring-dashpot between
    floors i < j of -K_ij, -C_ij and from floor i to the ground of the row sums."""
    n = len(m)
    lines = ["import openseespy.opensees as ops", "ops.model('basic', '-ndm', 1, '-ndf', 1)",
             "ops.node(0, 0.0)", "ops.fix(0, 1)"]
    lines += [f"ops.node({i}, 0.0); ops.mass({i}, {float(m[i - 1, i - 1])!r})" for i in range(1, n + 1)]
    tag = 0
    for i in range(n):
        for j in range(-1, i):
            ks = float(k[i].sum() if j < 0 else -k[i, j])
            cs = float(c[i].sum() if j < 0 else -c[i, j])
            if ks == 0.0 and cs == 0.0:
                continue
            tag += 1
            lines.append(f"ops.uniaxialMaterial('Elastic', {tag}, {ks!r}, {cs!r})")
            lines.append(f"ops.element('zeroLength', {tag}, {j + 1}, {i + 1}, '-mat', {tag}, '-dir', 1)")
    lines.append(f"FLOOR_NODES = list(range(1, {n + 1}))")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def quake():
    """The default benchmark excitation: El Centro 1940 NS compressed five times in time."""
    return elcentro().scaled(time_scale=0.2)


@pytest.fixture(scope="module")
def opensees_fmu(tmp_path_factory):
    return build.build_opensees_fmu(DYKE, tmp_path_factory.mktemp("opensees"), n_stories=N)


def test_the_fmu_validates(opensees_fmu):
    assert build.validate([opensees_fmu]) == {str(opensees_fmu): []}
    from fmpy import read_model_description

    md = read_model_description(str(opensees_fmu))
    assert not md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canBeInstantiatedOnlyOncePerProcess
    for v in md.modelVariables:
        assert v.description and (v.type != "Real" or v.unit), v.name


def test_closed_loop_direct_equals_fmu(fmu_paths, opensees_fmu, quake):
    runs = {}
    for backend in ("direct", "fmu"):
        paths = dict(fmu_paths, OpenSeesStructure=opensees_fmu)
        sim = CoSimulation(MODELS, spec_connections(), ground=quake, backend=backend, fmu_paths=paths, n_stories=N)
        runs[backend] = sim.run(2.0)
    a, b = runs["fmu"], runs["direct"]
    assert a.columns == b.columns
    assert np.max(np.abs(b["damper.force"])) > 100.0 and np.max(b["controller.voltage"]) > 0.0
    assert np.array_equal(a.data, b.data)  # the same physics: bit for bit


def test_elastic_opensees_plant_agrees_with_shear_frame(tmp_path, quake):
    # ShearFrame's own matrices (its default building: the published Dyke frame) written as an OpenSees model
    m, c, k = sfm.mck_matrices(sfm.default_matrices(N))
    script = spring_script(tmp_path / "same_matrices.py", m, k, c)
    ref = CoSimulation({"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"},
                       ground=quake, backend="direct", n_stories=N).run(10.0)
    got = CoSimulation(MODELS, spec_connections(), ground=quake, backend="direct", n_stories=N,
                       fmu_paths={"OpenSeesStructure": script}).run(10.0)
    for i in range(1, N + 1):
        a, r = got[f"structure.absolute_acceleration[{i}]"], ref[f"structure.absolute_acceleration[{i}]"]
        peak = abs(np.max(np.abs(a)) / np.max(np.abs(r)) - 1)
        rms = abs(np.sqrt(np.mean(a ** 2)) / np.sqrt(np.mean(r ** 2)) - 1)
        # the 1 %: Newmark (average acceleration) against the exact ZOH, docs/opensees.md
        assert peak < 0.01 and rms < 0.01, (i, peak, rms)
    assert np.max(np.abs(got["damper.force"])) > 100.0


NOT_CONVERGING = """import openseespy.opensees as ops
exec(open({dyke!r}).read())


def setup_analysis(ops):
    # a convergence test no step can pass once the frame moves
    ops.constraints('Plain'); ops.numberer('Plain'); ops.system('FullGeneral')
    ops.test('NormDispIncr', 1e-300, 1); ops.algorithm('Newton'); ops.integrator('Newmark', 0.5, 0.25)
    ops.analysis('Transient')
"""


@pytest.mark.parametrize("backend", ["direct", "fmu"])
def test_a_step_that_does_not_converge_stops_the_run_and_keeps_the_record(backend, fmu_paths, tmp_path, quake):
    script = tmp_path / "not_converging.py"
    script.write_text(NOT_CONVERGING.format(dyke=str(DYKE)))
    path = script if backend == "direct" else build.build_opensees_fmu(script, tmp_path / "fmu", n_stories=N)
    sim = CoSimulation(MODELS, spec_connections(), ground=quake, backend=backend, n_stories=N,
                       fmu_paths=dict(fmu_paths, OpenSeesStructure=path))
    with pytest.raises(RunError) as info:
        sim.run(1.0)
    err = info.value
    assert err.instance == "structure" and err.status == 2  # fmi2Discard
    text = str(err) + " ".join(err.messages)
    assert "did not converge" in text and "OpenSees:" in text
    assert err.result is not None and len(err.result.time) >= 1
