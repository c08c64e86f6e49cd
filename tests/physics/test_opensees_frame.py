"""The OpenSees structure's physics (fmus/structure/opensees_frame.py) on its own.

References: OpenSees' own transient analysis of the same script (a plain ``analyze`` loop over a
Path series of the whole record), the model's matrices read back from OpenSees, and an exact
zero-order-hold solution of the published Dyke et al. (1996) matrices built here from
scipy.linalg.expm.
"""

import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

pytest.importorskip("openseespy.opensees")

import cosim  # noqa: E402
from cosim.scenarios.ground_motions import elcentro  # noqa: E402
from fmus.structure import opensees_frame as osf  # noqa: E402

DYKE = Path(cosim.__file__).parent / "data" / "opensees" / "dyke1996_elastic.py"
H = 1e-3  # the benchmark's communication step [s]

M_PUB = 98.3 * np.eye(3)
K_PUB = 1e5 * np.array([[12.0, -6.84, 0.0], [-6.84, 13.7, -6.84], [0.0, -6.84, 6.84]])
C_PUB = np.array([[175.0, -50.0, 0.0], [-50.0, 100.0, -50.0], [0.0, -50.0, 50.0]])


def record(duration_s=10.0):
    """The benchmark record (El Centro 1940 NS, time compressed five times) on the step grid."""
    return elcentro().scaled(time_scale=0.2).on_grid(H, duration_s)


@pytest.fixture
def ops():
    """openseespy with no OpenSees structure open, wiped before and after."""
    mod = osf.import_opensees()
    mod.wipe()
    yield mod
    mod.wipe()


def run_unit(script, ag, forces=None, substeps=1):
    """Step an OpenSeesFrame over ``ag``; rows of outputs at t_1..t_n (forces(t) of story 1)."""
    frame = osf.OpenSeesFrame(script, substeps=substeps)
    try:
        rows = []
        for k, a in enumerate(ag):
            f = [forces(k * H) if forces else 0.0, 0.0, 0.0]
            frame.step(a, f, H)
            f_now = [forces((k + 1) * H) if forces else 0.0, 0.0, 0.0]
            rows.append(frame.outputs(f_now))
        return np.array(rows)
    finally:
        frame.close()


def test_model_matrices_are_the_published_ones(ops):
    # the model's M, K and C as OpenSees assembles them (GimmeMCK: A = m M + c C + k K)
    ns = {}
    exec(compile(DYKE.read_text(), str(DYKE), "exec"), ns)
    ops.constraints("Plain")
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.algorithm("Linear")
    got = {}
    for name, (m, c, k) in {"M": (1.0, 0.0, 0.0), "C": (0.0, 1.0, 0.0), "K": (0.0, 0.0, 1.0)}.items():
        ops.integrator("GimmeMCK", m, c, k)
        ops.analysis("Transient")
        ops.analyze(1, 0.0)
        got[name] = np.array(ops.printA("-ret")).reshape(3, 3)
        ops.wipeAnalysis()
        ops.constraints("Plain")
        ops.numberer("Plain")
        ops.system("FullGeneral")
        ops.algorithm("Linear")
    # exact up to the last bit of the sums (2000 + 6.84e5 + 6.84e5 = 13.7e5)
    np.testing.assert_allclose(got["M"], M_PUB, rtol=1e-14, atol=0)
    np.testing.assert_allclose(got["K"], K_PUB, rtol=1e-14, atol=1e-9)
    np.testing.assert_allclose(got["C"], C_PUB, rtol=1e-14, atol=1e-12)


def test_unit_against_opensees_own_transient_analysis(ops):
    ag = record(10.0)
    unit = run_unit(DYKE, ag)[:, [0, 1, 2, 6, 7, 8]]  # displacements, absolute accelerations
    # OpenSees alone: the same script, one Path series of the whole record (linear between the
    # samples), the unit's analysis settings, a plain analyze loop with the same step
    ops.wipe()
    exec(compile(DYKE.read_text(), str(DYKE), "exec"), {})
    # (zeros after the record: the domain's time, a sum of steps, may pass its last point)
    ops.timeSeries("Path", 1, "-dt", H, "-values", *ag.tolist(), 0.0, 0.0)
    ops.pattern("UniformExcitation", 1, 1, "-accel", 1)
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", 1e-10, 50)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")
    ref = []
    for k in range(1, ag.size + 1):
        assert ops.analyze(1, H) == 0
        g = ag[k] if k < ag.size else 0.0
        ref.append([ops.nodeDisp(n, 1) for n in (1, 2, 3)] + [ops.nodeAccel(n, 1) + g for n in (1, 2, 3)])
    ref = np.array(ref)
    peak_err = np.abs(np.max(np.abs(unit), axis=0) / np.max(np.abs(ref), axis=0) - 1)
    rms_err = np.abs(np.sqrt(np.mean(unit ** 2, axis=0) / np.mean(ref ** 2, axis=0)) - 1)
    # the 0.1 % (measured <= 0.05 %): the unit holds each sample over its step and starts
    # the step from the acceleration of the held load; OpenSees alone interpolates the record and
    # starts from the previous equilibrium. The forcing differs by about half a step in time, which
    # the peaks and RMS hardly see (pointwise it is omega h / 2 = 1.7 % at the first mode)
    assert np.all(peak_err < 1e-3), peak_err
    assert np.all(rms_err < 1e-3), rms_err


def zoh_reference(ag, forces):
    """Exact ZOH of M x'' + C x' + K x = Gamma f - M 1 xg'' (published matrices), outputs at t_1..t_n."""
    n = 3
    minv = np.linalg.inv(M_PUB)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ K_PUB, -minv @ C_PUB]])
    gamma = np.array([-1.0, 0.0, 0.0])
    b = np.zeros((2 * n, 2))
    b[n:, 0] = -1.0  # xg''
    b[n:, 1] = minv @ gamma  # f_1
    aug = np.zeros((2 * n + 2, 2 * n + 2))
    aug[:2 * n, :2 * n] = a
    aug[:2 * n, 2 * n:] = b
    e = expm(aug * H)
    ad, bd = e[:2 * n, :2 * n], e[:2 * n, 2 * n:]
    s = np.zeros(2 * n)
    acc = []
    for k, g in enumerate(ag):
        s = ad @ s + bd @ np.array([g, forces(k * H)])
        f_now = forces((k + 1) * H)
        acc.append(minv @ (gamma * f_now - C_PUB @ s[n:] - K_PUB @ s[:n]))  # absolute acceleration
    return np.array(acc)


def test_unit_against_exact_zoh_of_the_published_matrices():
    ag = record(10.0)

    def force(t):  # a damper-like force history through damper_force[1] [N]
        return 300.0 * np.sin(2 * np.pi * 3.0 * t) * np.exp(-0.2 * t)

    unit = run_unit(DYKE, ag, force)[:, 6:9]
    ref = zoh_reference(ag, force)
    peak_err = np.abs(np.max(np.abs(unit), axis=0) / np.max(np.abs(ref), axis=0) - 1)
    rms_err = np.abs(np.sqrt(np.mean(unit ** 2, axis=0)) / np.sqrt(np.mean(ref ** 2, axis=0)) - 1)
    # the 1 %: Newmark's period error at h = 1 ms is (w h)^2/12 = 0.18 % at 23.6 Hz, and the
    # trapezoidal rule spreads each jump of the held input over one step (docs/opensees.md)
    assert np.all(peak_err < 0.01), peak_err
    assert np.all(rms_err < 0.01), rms_err


def test_second_instance_refused_and_close_releases():
    first = osf.OpenSeesFrame(DYKE)
    with pytest.raises(RuntimeError, match="one model per process"):
        osf.OpenSeesFrame(DYKE)
    first.close()
    second = osf.OpenSeesFrame(DYKE)
    assert second.n_stories == 3
    second.close()


def write(tmp_path, text, name="frame.py"):
    path = tmp_path / name
    path.write_text("import openseespy.opensees as ops\n" + text)
    return path


def test_script_that_raises_names_file_and_line(tmp_path):
    path = write(tmp_path, "ops.model('basic', '-ndm', 1, '-ndf', 1)\nops.node(1, 0.0)\nraise ValueError('bad idea')\n")
    with pytest.raises(osf.OpenSeesScriptError) as info:
        osf.OpenSeesFrame(path)
    msg = str(info.value)
    assert str(path) in msg and "line 4" in msg and "bad idea" in msg and "\n" not in msg


def test_script_without_floor_nodes(tmp_path):
    path = write(tmp_path, "ops.model('basic', '-ndm', 1, '-ndf', 1)\nops.node(1, 0.0)\n")
    with pytest.raises(osf.OpenSeesScriptError, match="defines no FLOOR_NODES"):
        osf.OpenSeesFrame(path)


ONE_FLOOR = ("ops.model('basic', '-ndm', 1, '-ndf', 1)\nops.node(0, 0.0)\nops.fix(0, 1)\nops.node(1, 0.0)\n"
             "ops.mass(1, 1.0)\nops.uniaxialMaterial('Elastic', 1, K)\n"
             "ops.element('zeroLength', 1, 0, 1, '-mat', 1, '-dir', 1)\nFLOOR_NODES = [1]\n")


@pytest.mark.parametrize("reads, ok", [
    ("K = PARAMETERS.get('k', 100.0)\n", True),
    ("K = PARAMETERS['k'] if 'k' in PARAMETERS else 100.0\n", True),
    ("K = dict(PARAMETERS).get('k', 100.0)\n", True),  # going over the keys reads them all
    ("K = PARAMETERS.get('stiffness', 100.0)\n", False),
    ("K = 100.0\n", False),
])
def test_a_parameter_the_script_does_not_read_is_refused(tmp_path, reads, ok):
    path = write(tmp_path, reads + ONE_FLOOR)
    if ok:
        frame = osf.OpenSeesFrame(path, parameters={"k": 400.0})
        try:  # the value reached the model: K = 400 N/m with m = 1 kg
            frame.step(0.0, [1.0], 1e-4)
            # equilibrium of the committed state, m a = -f - K u (the damper load -f on node 1)
            u = frame.displacement_m[0]
            assert u < 0 and frame.absolute_acceleration_m_per_s2([1.0])[0] == pytest.approx(-1.0 - 400.0 * u, rel=1e-9)
        finally:
            frame.close()
        return
    with pytest.raises(osf.OpenSeesParameterError) as info:
        osf.OpenSeesFrame(path, parameters={"k": 400.0})
    assert info.value.name == "k" and "the script does not read it" in str(info.value) and "\n" not in str(info.value)


def test_damper_node_that_does_not_exist(tmp_path):
    path = write(tmp_path, "ops.model('basic', '-ndm', 1, '-ndf', 1)\nops.node(0, 0.0)\nops.fix(0, 1)\n"
                           "ops.node(1, 0.0)\nops.mass(1, 1.0)\nFLOOR_NODES = [1]\nDAMPER_NODES = {1: (7, 1)}\n")
    with pytest.raises(osf.OpenSeesScriptError, match=r"DAMPER_NODES\[1\]: node 7 does not exist"):
        osf.OpenSeesFrame(path)


def test_step_that_does_not_converge_reports_time_and_opensees_message(tmp_path):
    # a massless floor on an elastic-perfectly-plastic spring: a load above its yield force has no
    # equilibrium, so Newton cannot converge
    path = write(tmp_path, "ops.model('basic', '-ndm', 1, '-ndf', 1)\nops.node(0, 0.0)\nops.fix(0, 1)\n"
                           "ops.node(1, 0.0)\nops.uniaxialMaterial('ElasticPP', 1, 1000.0, 0.01)\n"
                           "ops.element('zeroLength', 1, 0, 1, '-mat', 1, '-dir', 1)\n"
                           "FLOOR_NODES = [1]\nFLOOR_MASSES = [1.0]\n")
    frame = osf.OpenSeesFrame(path)
    try:
        frame.step(0.0, [1.0], H)  # 1 N < 10 N yield force: fine
        x_before = frame.displacement_m[0]
        assert x_before == pytest.approx(-1.0 / 1000.0)
        with pytest.raises(osf.OpenSeesStepError) as info:
            frame.step(0.0, [50.0], H)
        msg = str(info.value)
        assert str(path) in msg and "t = 0.001 s" in msg and "did not converge" in msg and "OpenSees:" in msg and "\n" not in msg
        assert frame.displacement_m[0] == x_before  # nothing recorded is lost
    finally:
        frame.close()


def test_without_openseespy_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "openseespy.opensees", None)
    with pytest.raises(ModuleNotFoundError, match=r"pip install 'mr-cosim\[opensees\]'"):
        osf.import_opensees()


@pytest.mark.parametrize("model, amplitude", [("dyke1996_elastic.py", 1.0), ("dyke1996_bilinear.py", 3.0)])
@pytest.mark.parametrize("substeps", [1, 4])
def test_the_jump_carried_by_loads_is_the_jump_of_the_committed_accelerations(tmp_path, model, amplitude, substeps):
    # two implementations of the same held-input Newmark step: the default analysis carries the
    # acceleration jump at each t_k by loads (no domainChange); a script's own setup_analysis
    # (here the very same Newmark average acceleration) moves OpenSees' committed accelerations
    # instead. Equal to round-off, elastic and yielding (x3: every story beyond yield), with a
    # rough damper force in story 1 and a smooth one in story 3
    script = Path(cosim.__file__).parent / "data" / "opensees" / model
    own = tmp_path / f"own_{model}"
    own.write_text(script.read_text(encoding="utf-8") + textwrap.dedent("""
        def setup_analysis(ops):
            ops.constraints("Transformation")
            ops.numberer("RCM")
            ops.system("BandGeneral")
            ops.test("NormDispIncr", 1e-10, 50)
            ops.algorithm("Newton")
            ops.integrator("Newmark", 0.5, 0.25)
            ops.analysis("Transient")
    """), encoding="utf-8")
    ag = amplitude * record(2.0)
    rng = np.random.default_rng(3)
    forces = np.column_stack([rng.uniform(-300.0, 300.0, ag.size), np.zeros(ag.size),
                              100.0 * np.sin(np.arange(ag.size) * 0.02)])
    out = []
    for path in (script, own):
        frame = osf.OpenSeesFrame(path, substeps=substeps)
        try:
            rows = []
            for a, f in zip(ag, forces):
                frame.step(a, f, H)
                rows.append(frame.outputs(f))
            out.append(np.array(rows))
        finally:
            frame.close()
    carried, moved = out
    scale = np.max(np.abs(moved), axis=0)
    # round-off (measured 2e-14 to 5e-14): the two differ in the order of their additions, and
    # where Newton iterates its test stops them at the same iterate
    assert np.max(np.abs(carried - moved) / scale) < 1e-11
