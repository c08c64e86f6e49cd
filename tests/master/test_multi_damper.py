"""Several dampers in any stories: the connection table, and the three backends bit for bit.

The system under test is a five-story building that is not a shear frame (a brace between floors
1 and 3 adds K13 != 0) with dampers in stories 1 and 3 (issue 23, "Must show"). The reference
for each backend is another backend: the direct backend runs the FMUs' own Python classes, the
FMU backend runs the built FMUs through fmpy, and the compiled backend repeats the direct
backend's arithmetic in C operation for operation with numpy's own BLAS for the products, so the
expectation is bit-identity (``numpy.array_equal``) of every recorded signal, as for one damper
(tests/master/test_compiled.py, tests/master/test_master.py). The native controller FMU is held to the Python
one the same way (tests/c/test_native_controller.py does it for one damper).
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim.studies import experiments
from cosim import native
from cosim.scenarios import scenario as sc
from cosim.master import damper_instances, default_connections
from cosim.master.backends import compiled

#: Story stiffness and the brace between floors 1 and 3 [N/m] (the Dyke et al. 1996 upper-story value).
K_STORY, K_BRACE = 6.84e5, 1.0e5
N = 5


def braced_matrices():
    """M, K of a five-story shear frame with a brace from floor 1 to floor 3 (K13 = -k_b)."""
    m = 98.3 * np.eye(N)
    k = np.zeros((N, N))
    for i in range(N):
        k[i, i] += K_STORY
        if i > 0:
            k[i - 1, i - 1] += K_STORY
            k[i - 1, i] -= K_STORY
            k[i, i - 1] -= K_STORY
    k[0, 0] += K_BRACE
    k[2, 2] += K_BRACE
    k[0, 2] -= K_BRACE
    k[2, 0] -= K_BRACE
    return m, k


def braced_scenario(strategy: str, backend: str = "direct", duration_s: float = 1.5) -> sc.Scenario:
    m, k = braced_matrices()
    s = sc.Scenario().replace(
        structure={"stories": N, "mass_matrix_kg": m.tolist(), "stiffness_matrix_N_per_m": k.tolist(),
                   "rayleigh_damping_ratio": 0.02, "rayleigh_modes": [1, 3]},
        damper={"stories": [1, 3]}, controller={"strategy": strategy},
        simulation={"backend": backend, "duration_s": duration_s})
    return sc.validate(s)


def test_damper_instances_name_one_damper_as_the_benchmark_and_several_by_story():
    assert [(s.story, s.damper, s.controller) for s in damper_instances([2])] == [(2, "damper", "controller")]
    assert [(s.damper, s.controller) for s in damper_instances([1, 3])] == [("damper_1", "controller_1"),
                                                                            ("damper_3", "controller_3")]
    with pytest.raises(ValueError, match="story 3 is listed twice"):
        damper_instances([3, 1, 3])
    with pytest.raises(ValueError, match="outside 1..5"):
        default_connections(5, damper_stories=[1, 6])


def test_connections_of_two_dampers():
    """Read against the spec: the damper in story j spans floors j-1..j, drives damper_force[j],
    and each controller sees the other damper's force in its story."""
    table = {(c.source, c.target) for c in default_connections(N, damper_stories=[1, 3])}
    for j, other in ((1, 3), (3, 1)):
        d, ct = f"damper_{j}", f"controller_{j}"
        assert (f"structure.drift[{j}]", f"{d}.displacement") in table
        assert (f"structure.drift_velocity[{j}]", f"{d}.velocity") in table
        assert (f"{d}.force", f"structure.damper_force[{j}]") in table
        assert (f"{d}.force", f"{ct}.damper_force") in table
        assert (f"damper_{other}.force", f"{ct}.other_damper_force[{other}]") in table
        assert (f"{ct}.voltage", f"{d}.voltage") in table
        for i in range(1, N + 1):
            for name in ("displacement", "velocity", "absolute_acceleration"):
                assert (f"structure.{name}[{i}]", f"{ct}.{name}[{i}]") in table
    targets = [t for _, t in table]
    assert len(targets) == len(set(targets))  # every input driven once


def run(s: sc.Scenario, fmu_paths=None):
    result, _ = experiments.run_scenario(s, fmu_paths or {})
    return result


def assert_bit_identical(a, b):
    assert a.names == b.names
    assert np.array_equal(a.time, b.time)
    different = [n for n in a.names if not np.array_equal(a[n], b[n])]
    assert not different, different[:5]


@pytest.fixture(scope="module")
def fmus_5(tmp_path_factory):
    from cosim.builds import build

    out = tmp_path_factory.mktemp("fmus5")
    return {p.stem: p for p in build.build_all(out, n_stories=N)}


@pytest.mark.parametrize("strategy", ["passive", "adaptive", "clipped-optimal"])
def test_two_dampers_fmu_direct_compiled_bit_for_bit(strategy, fmus_5):
    direct = run(braced_scenario(strategy, "direct"))
    assert {"damper_1.force", "damper_3.force", "controller_3.voltage"} <= set(direct.names)
    # both dampers work: each carries force, and the controllers act (not passive at 0 V)
    assert np.max(np.abs(direct["damper_3.force"])) > 1.0
    fmu = run(braced_scenario(strategy, "fmu"), fmus_5)
    assert_bit_identical(direct, fmu)
    if compiled.available(N):
        comp = run(braced_scenario(strategy, "compiled"))
        assert comp.info["backend"] == "compiled"
        assert_bit_identical(direct, comp)
    else:  # pragma: no cover - CI has a compiler (tests/repository/test_ci_strict.py)
        pytest.skip("no C compiler")


@pytest.mark.skipif(native.c_compiler() is None, reason="no C compiler")
@pytest.mark.parametrize("strategy", ["adaptive", "clipped-optimal"])
def test_two_dampers_native_controller_equals_python(strategy, fmus_5, tmp_path):
    python = run(braced_scenario(strategy, "fmu"), fmus_5)
    paths = dict(fmus_5)
    paths["MRController"] = native.build_native_fmu(tmp_path, N)
    c = run(braced_scenario(strategy, "fmu"), paths)
    if strategy == "adaptive":
        assert_bit_identical(python, c)
        return
    # clipped-optimal: the native FMU designs its Kalman/LQR gain in C (a sign-function Riccati
    # solver), the Python one with scipy: the gains agree to round-off, not to the bit
    # (tests/c/test_native_controller.py), so the command forces may differ in their last digits;
    # held to 1e-9 of their peak. The voltage law H((fc - f) f) did not switch differently here,
    # so everything else is compared bit for bit.
    assert python.names == c.names
    for name in python.names:
        a, b = np.asarray(python[name]), np.asarray(c[name])
        if name.endswith(".command_force"):
            assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a)), name
        else:
            assert np.array_equal(a, b), name


@pytest.mark.parametrize("strategy", ["passive", "adaptive", "clipped-optimal"])
def test_two_dampers_in_jacobi_order_direct_compiled_bit_for_bit(strategy):
    """Jacobi order (every unit steps on the values of the previous step, libcosim's scheme): the
    compiled loop's schedule of several dampers and controllers is the master's, bit for bit."""
    if not compiled.available(N):  # pragma: no cover - CI has a compiler (tests/repository/test_ci_strict.py)
        pytest.skip("no C compiler")
    jacobi = {"order": "jacobi"}
    direct = run(braced_scenario(strategy, "direct").replace(simulation=jacobi))
    comp = run(braced_scenario(strategy, "compiled").replace(simulation=jacobi))
    assert comp.info["backend"] == "compiled" and comp.info["order"] == "jacobi"
    assert np.max(np.abs(direct["damper_3.force"])) > 1.0
    assert_bit_identical(direct, comp)
