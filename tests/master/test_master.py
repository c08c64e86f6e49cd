"""The co-simulation master: connection table, both backends, both orders, recording, errors.

Independent references used here:

* the FMU backend against the direct backend (a second implementation of the FMU wiring);
* hand-written recurrences of the physics classes for each order (what the order means,
  written out step by step, independently of the master's scheduling code);
* the ShearFrame physics stepped directly (exact zero-order-hold recurrence);
* a monolithic ``solve_ivp`` solution of the same plant (convergence order, peak values).
"""

import json
import math

import numpy as np
import pytest

from cosim.builds.fmi_host import FmuCallError
from cosim.scenarios.ground_motions import elcentro
from cosim.master import (GROUND_ACCELERATION, AlgebraicLoopError, Connection, CoSimulation, FmuUnit,
                          default_connections, propagation_levels, select_connections)
from cosim.master.backends.direct import make_direct_unit
from cosim.monolithic import simulate_monolithic
from fmus.controller import mr_controller_laws as law
from fmus.damper import mr_damper_models as dm
from fmus.structure import shear_frame_models as sfm

H = 1e-3
PLANT = {"structure": "ShearFrame", "damper": "MRDamper"}
CLOSED_LOOP = {"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"}
LUGRE, BOUC_WEN = 1, 2  # MRDamper "model" parameter


@pytest.fixture(scope="module")
def quake():
    """The default benchmark excitation: El Centro 1940 NS compressed five times in time."""
    return elcentro().scaled(time_scale=0.2)


def smooth_ground(t):
    """Smooth analytic ground acceleration [m/s^2]: two sines under a sin^2 window of 2 s."""
    t = np.asarray(t, dtype=float)
    window = np.sin(np.pi * np.clip(t / 2.0, 0.0, 1.0)) ** 2
    return window * (3.0 * np.sin(2 * np.pi * 4.0 * t) + 2.0 * np.sin(2 * np.pi * 9.3 * t + 0.4))


def need(fmu_paths, *models):
    for m in models:
        if m not in fmu_paths:
            pytest.skip(f"{m}.fmu is not built by this version")
    return {m: fmu_paths[m] for m in models}


def max_rel_diff(a, b, columns):
    """max over columns of max|a - b| / max|b| (0/0 counts as 0)."""
    worst = 0.0
    for c in columns:
        scale = float(np.max(np.abs(b[c])))
        diff = float(np.max(np.abs(a[c] - b[c])))
        worst = max(worst, diff / scale if scale > 0.0 else diff)
    return worst


# ---------------------------------------------------------------------------------------------
# The connection table
# ---------------------------------------------------------------------------------------------
def test_default_connections_are_the_benchmark_wiring():
    """The table of the brief (DESIGN.md sec 2/4), written out here as pairs."""
    want = {
        ("ground.acceleration", "structure.ground_acceleration"),
        ("ground.acceleration", "controller.ground_acceleration"),
        ("structure.drift[1]", "damper.displacement"),
        ("structure.drift_velocity[1]", "damper.velocity"),
        ("damper.force", "structure.damper_force[1]"),
        ("damper.force", "controller.damper_force"),
        ("controller.voltage", "damper.voltage"),
    } | {(f"structure.{v}[{i}]", f"controller.{v}[{i}]") for i in (1, 2, 3, 4)
         for v in ("displacement", "velocity", "absolute_acceleration")}
    table = default_connections(4)
    assert {(c.source, c.target) for c in table} == want
    assert len(table) == len(want)
    assert all("controller" not in str(c) for c in default_connections(4, with_controller=False))
    uncontrolled = select_connections(table, ["structure"])
    assert [(c.source, c.target) for c in uncontrolled] == [("ground.acceleration", "structure.ground_acceleration")]
    assert Connection("damper.force", "structure.damper_force[1]").target_variable == "damper_force[1]"
    with pytest.raises(ValueError, match="instance.variable"):
        Connection("force", "structure.damper_force[1]")


def test_direct_adapters_declare_what_the_fmus_declare(fmu_paths):
    """Variables (causality, type, start) and output dependencies of the direct adapters equal
    the FMUs' model descriptions, so both backends get the same schedule."""
    for model in ("ShearFrame", "MRDamper", "MRController"):
        if model not in fmu_paths:
            continue
        fmu = FmuUnit(fmu_paths[model], "x")
        try:
            direct = make_direct_unit(model, "x", 3)
            assert direct.dependencies == fmu.dependencies, model
            assert list(direct.variables) == list(fmu.variables), model
            for name, var in direct.variables.items():
                other = fmu.variables[name]
                assert var[:3] == other[:3], name
                # start values: the XML prints 16 significant digits (10551.990000000002 ->
                # "10551.99"), hence 1e-15 relative, not equality
                assert math.isclose(var.start, other.start, rel_tol=1e-15, abs_tol=0.0), name
        finally:
            fmu.free()
        assert fmu.freed


def test_unit_value_of_a_parameter_is_the_fmus(fmu_paths):
    """``Unit.value`` (what the compiled backend records a parameter with): a direct adapter's
    value of every Real parameter equals the FMU's, with one of them set away from its start."""
    for model, path in need(fmu_paths, "ShearFrame", "MRDamper").items():
        fmu = FmuUnit(path, "x")
        try:
            direct = make_direct_unit(model, "x", 3)
            names = [n for n, v in direct.variables.items() if v.causality == "parameter" and v.type == "Real"]
            changed = {names[0]: 1.25 * direct.variables[names[0]].start}
            for unit in (fmu, direct):
                unit.enter_initialization(0.0, changed)
            assert direct.value(names[0]) == changed[names[0]]
            assert [direct.value(n) for n in names] == [fmu.value(n) for n in names], model
        finally:
            fmu.free()


def test_propagation_levels_of_the_benchmark_and_loops():
    deps = {"structure": make_direct_unit("ShearFrame", "s").dependencies,
            "damper": make_direct_unit("MRDamper", "d").dependencies,
            "controller": make_direct_unit("MRController", "c").dependencies, "ground": {"acceleration": ()}}
    depth = propagation_levels(deps, default_connections(3))
    # state outputs first, then the damper force (feedthrough of x, x', v), then the floor
    # accelerations (feedthrough of the force): the order of DESIGN.md sec 4
    assert depth["structure.velocity[1]"] == depth["controller.voltage"] == depth["ground.acceleration"] == 0
    assert depth["damper.force"] == 1
    assert depth["structure.absolute_acceleration[3]"] == 2
    loop = default_connections(3, with_controller=False) + (
        Connection("structure.absolute_acceleration[1]", "damper.voltage"),)
    with pytest.raises(AlgebraicLoopError) as err:
        propagation_levels(deps, loop)
    msg = str(err.value)
    for name in ("damper.force", "structure.damper_force[1]", "structure.absolute_acceleration[1]", "damper.voltage"):
        assert name in msg


def test_algebraic_loop_stops_the_fmu_run_and_frees(fmu_paths):
    paths = need(fmu_paths, "ShearFrame", "MRDamper")
    conns = default_connections(3, with_controller=False) + (
        Connection("structure.absolute_acceleration[2]", "damper.voltage"),)
    sim = CoSimulation(PLANT, conns, fmu_paths=paths)
    with pytest.raises(AlgebraicLoopError, match=r"structure.absolute_acceleration\[2\]"):
        sim.run(0.01)
    assert sim.last_units and all(u.freed for u in sim.last_units)


def test_bad_systems_are_rejected_with_the_variable_named(fmu_paths):
    with pytest.raises(ValueError, match="more than one connection"):
        CoSimulation(PLANT, [Connection("ground.acceleration", "damper.voltage"),
                             Connection("structure.velocity[1]", "damper.voltage")], backend="direct")
    with pytest.raises(ValueError, match="also driven by a connection"):
        CoSimulation(CLOSED_LOOP, fixed_inputs={"damper.voltage": 1.0}, backend="direct")
    sim = CoSimulation(PLANT, [Connection("structure.speed[1]", "damper.velocity")], backend="direct")
    with pytest.raises(ValueError, match=r"structure.speed\[1\]"):
        sim.run(0.01)


# ---------------------------------------------------------------------------------------------
# FMU backend == direct backend
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("damper_model", [BOUC_WEN, LUGRE])
def test_fmu_backend_equals_direct_backend(fmu_paths, quake, order, damper_model):
    """Same physics, same order of operations: every recorded signal is the same, bit for bit
    (the FMU only wires; values cross the FMI boundary as doubles, unchanged)."""
    paths = need(fmu_paths, "ShearFrame", "MRDamper")
    runs = {}
    for backend in ("fmu", "direct"):
        sim = CoSimulation(PLANT, ground=quake, parameters={"damper": {"model": damper_model}},
                           fixed_inputs={"damper.voltage": 1.0}, backend=backend, fmu_paths=paths, order=order)
        runs[backend] = sim.run(1.5)
    a, b = runs["fmu"], runs["direct"]
    assert a.columns == b.columns and len(a.columns) == 1 + 15 + 5
    assert np.array_equal(a.time, b.time)
    assert np.max(np.abs(b["damper.force"])) > 100.0  # the damper does work in this case
    assert np.array_equal(a.data, b.data)  # exact: what the documentation says


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("strategy", [law.STRATEGY_PASSIVE, law.STRATEGY_ADAPTIVE, law.STRATEGY_CLIPPED_OPTIMAL])
def test_fmu_backend_equals_direct_backend_with_controller(fmu_paths, quake, order, strategy):
    """Closed loop, every strategy: FMU and direct agree bit for bit (the FMUs only wire the
    same physics and control law; doubles cross FMI unchanged)."""
    paths = need(fmu_paths, "ShearFrame", "MRDamper", "MRController")
    runs = {}
    for backend in ("fmu", "direct"):
        sim = CoSimulation(CLOSED_LOOP, ground=quake, parameters={"controller": {"strategy": strategy}},
                           backend=backend, fmu_paths=paths, order=order)
        runs[backend] = sim.run(1.0)
    a, b = runs["fmu"], runs["direct"]
    assert a.columns == b.columns
    assert np.max(b["controller.voltage"]) > 0.0
    assert np.array_equal(a.data, b.data)  # exact: what the documentation says


def test_direct_backend_builds_other_story_counts():
    """The default table and the direct adapters follow n_stories (5 here): every floor's
    acceleration reaches the controller, whose clipped-optimal design is sized for 5 floors."""
    sim = CoSimulation(CLOSED_LOOP, ground=smooth_ground, backend="direct", n_stories=5,
                       parameters={"controller": {"strategy": law.STRATEGY_CLIPPED_OPTIMAL}})
    assert Connection("structure.absolute_acceleration[5]", "controller.absolute_acceleration[5]") in sim.connections
    res = sim.run(0.5, record=["structure.absolute_acceleration[5]", "controller.voltage"])
    assert np.max(np.abs(res["structure.absolute_acceleration[5]"])) > 0.1
    assert np.all(np.isfinite(res.data))


# ---------------------------------------------------------------------------------------------
# What each order means: hand-written recurrences of the physics classes
# ---------------------------------------------------------------------------------------------
def reference_gauss_seidel(xg, n_steps, h, strategy):
    """GS written out: at t_k the plant is consistent with v_k-1, the controller samples it,
    v_k acts at once (LuGre force feedthrough of v), then the plant steps over [t_k, t_k+1)."""
    frame = sfm.ShearFrame(sfm.dyke1996_published())  # the FMU's default
    damper = dm.make_damper("lugre_fit_spencer")
    ctl = law.MRControllerLaw(law.ControllerConfig(strategy=strategy), 3)
    v_prev = 0.0
    rows = []
    for k in range(n_steps + 1):
        x, xd = frame.displacement_m.tolist(), frame.velocity_m.tolist()
        f_measured = damper.force_N(x[0], xd[0], v_prev)
        acc_measured = frame.absolute_acceleration_m_per_s2(f_measured).tolist()
        volt = ctl.step(x, xd, xg[k], f_measured, acc_measured, h)
        f = damper.force_N(x[0], xd[0], volt)
        rows.append([x[0], xd[0], *frame.absolute_acceleration_m_per_s2(f).tolist(), f, volt])
        if k == n_steps:
            break
        frame.step(xg[k], f, h)
        damper.step(x[0], xd[0], volt, h)
        v_prev = volt
    return np.array(rows)


def reference_jacobi(xg, n_steps, h, strategy):
    """Jacobi written out (libcosim's fixed-step algorithm): everyone steps on the inputs set at
    the last transfer; then all outputs are read (feedthrough outputs with the pre-step
    inputs), then all inputs written. Equal to GS except that (1) the voltage computed from the
    samples at t_k acts one step later, over [t_k+1, t_k+2), and (2) every feedthrough output
    is transferred as evaluated with the previous step's inputs."""
    frame = sfm.ShearFrame(sfm.dyke1996_published())  # the FMU's default
    damper = dm.make_damper("lugre_fit_spencer")
    ctl = law.MRControllerLaw(law.ControllerConfig(strategy=strategy), 3)
    # inputs after the initial transfers: every state is zero, so every output is zero
    s_in = [xg[0], 0.0]                    # structure: ground_acceleration, damper_force[1]
    d_in = [0.0, 0.0, 0.0]                 # damper: displacement, velocity, voltage
    c_in = [0.0, 0.0, 0.0, 0.0, xg[0], 0.0, [0.0, 0.0, 0.0]]
    rows = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
    for k in range(n_steps):
        frame.step(s_in[0], s_in[1], h)
        damper.step(d_in[0], d_in[1], d_in[2], h)
        volt = ctl.step([c_in[0], c_in[1], 0.0], [c_in[2], c_in[3], 0.0], *c_in[4:], h)
        x, xd = frame.displacement_m.tolist(), frame.velocity_m.tolist()
        acc = frame.absolute_acceleration_m_per_s2(s_in[1]).tolist()  # force of the step just made
        f = damper.force_N(d_in[0], d_in[1], d_in[2])  # new state, pre-step inputs
        rows.append([x[0], xd[0], *acc, f, volt])
        s_in = [xg[k + 1], f]
        d_in = [x[0], xd[0], volt]
        c_in = [x[0], x[1], xd[0], xd[1], xg[k + 1], f, acc]
    return np.array(rows)


REF_COLUMNS = ["structure.displacement[1]", "structure.velocity[1]", "structure.absolute_acceleration[1]",
               "structure.absolute_acceleration[2]", "structure.absolute_acceleration[3]", "damper.force",
               "controller.voltage"]


@pytest.mark.parametrize("order, reference", [("gauss-seidel", reference_gauss_seidel), ("jacobi", reference_jacobi)])
@pytest.mark.parametrize("strategy", [law.STRATEGY_ADAPTIVE, law.STRATEGY_CLIPPED_OPTIMAL])
def test_orders_equal_their_written_out_recurrences(quake, order, reference, strategy):
    """LuGre plant (its force has feedthrough of the voltage, so the voltage timing shows at
    once) with the adaptive and clipped-optimal controllers, direct backend. Same physics calls
    with the same arguments: agreement to 1e-12 of each signal's scale (round-off only)."""
    n_steps = 1000
    xg = quake.at(np.arange(n_steps + 1) * H).tolist()
    sim = CoSimulation(CLOSED_LOOP, ground=quake, parameters={"damper": {"model": LUGRE},
                                                              "controller": {"strategy": strategy}},
                       backend="direct", order=order)
    res = sim.run(n_steps * H, record=REF_COLUMNS)
    want = reference(xg, n_steps, H, strategy)
    got = np.column_stack([res[c] for c in REF_COLUMNS])
    scale = np.max(np.abs(want), axis=0)
    assert np.all(scale > 0.0)
    assert np.max(np.abs(got - want) / scale) <= 1e-12
    # the controller output matters here: the voltage varies and switches
    assert np.ptp(res["controller.voltage"]) > 1.0


def test_jacobi_differs_from_gauss_seidel_by_first_order_terms(quake):
    """Constant voltage: the orders differ only by the feedthrough transfer lag (O(h)); the
    difference of the displacements must halve with h (first order, 0.8..1.3)."""
    diffs = []
    steps = (2e-3, 1e-3, 5e-4)
    for h in steps:
        runs = [CoSimulation(PLANT, ground=smooth_ground, fixed_inputs={"damper.voltage": 1.0}, backend="direct",
                             step_size_s=h, order=o).run(2.0, record=["structure.displacement[1]"])
                for o in ("gauss-seidel", "jacobi")]
        diffs.append(float(np.max(np.abs(runs[0]["structure.displacement[1]"] - runs[1]["structure.displacement[1]"]))))
    order = np.polyfit(np.log(steps), np.log(diffs), 1)[0]
    assert diffs[-1] > 0.0
    assert 0.8 <= order <= 1.3  # first-order term dominates; the window allows O(h^2) leftovers


# ---------------------------------------------------------------------------------------------
# Uncontrolled structure: exact ZOH recurrence
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
def test_uncontrolled_structure_equals_the_physics_stepped_directly(fmu_paths, quake, order):
    """Structure only (damper_force at its start value 0): the master must reproduce
    s_k+1 = Ad s_k + Bd [xg_k, 0] exactly, in both orders (no feedthrough path is connected).
    1e-12: same operations; only round-off could differ."""
    paths = need(fmu_paths, "ShearFrame")
    n_steps = 1500
    xg = quake.at(np.arange(n_steps + 1) * H).tolist()
    frame = sfm.ShearFrame(sfm.dyke1996_published())  # the FMU's default
    names = sfm.output_names(3)  # the FMU's output names
    want = []
    for k in range(n_steps + 1):
        want.append(frame.outputs(0.0))
        if k < n_steps:
            frame.step(xg[k], 0.0, H)
    want = np.array(want)
    res = CoSimulation({"structure": "ShearFrame"}, ground=quake, fmu_paths=paths, order=order).run(n_steps * H)
    got = np.column_stack([res[f"structure.{n}"] for n in names])
    assert np.max(np.abs(got - want) / np.max(np.abs(want), axis=0)) <= 1e-12
    assert np.array_equal(res[GROUND_ACCELERATION], np.array(xg))


# ---------------------------------------------------------------------------------------------
# Convergence against the monolithic reference
# ---------------------------------------------------------------------------------------------
def test_monolithic_reference_is_solver_independent():
    """Radau and LSODA at rtol 1e-10 agree to 1e-7 of each signal's peak: the reference is
    ~4 orders of magnitude more accurate than the smallest co-simulation error below (~2e-3)."""
    a = simulate_monolithic(lambda t: float(smooth_ground(t)), 0.5, H, voltage_V=1.0, method="Radau")
    b = simulate_monolithic(lambda t: float(smooth_ground(t)), 0.5, H, voltage_V=1.0, method="LSODA")
    cols = [c for c in a if c not in ("time", "ground.acceleration")]
    assert max_rel_diff(a, b, cols) <= 1e-7


CONV_COLUMNS = ["structure.absolute_acceleration[1]", "structure.absolute_acceleration[2]",
                "structure.absolute_acceleration[3]", "structure.displacement[1]"]


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("damper_model, voltage", [(BOUC_WEN, 0.0), (BOUC_WEN, 1.0), (LUGRE, 1.0)])
def test_coupling_error_is_first_order(order, damper_model, voltage):
    """Bouc-Wen plant at constant voltage (and the LuGre plant), smooth ground motion: max error
    against the monolithic solution, relative to the reference peak, for h = 0.5, 0.25, 0.125,
    0.0625 ms.

    The coupling is first order: the ground acceleration and the damper force are held over a
    step (a lag of h/2), and in Jacobi order feedthrough outputs lag one step. The fitted order
    must be in 0.8..1.3: 1 asymptotically, the window leaves room for the O(h^2) remainder and
    for the max norm picking its time on the grid, and excludes orders 0.5 and 2. Why not 4, 2,
    1 ms: larger steps are outside the asymptotic range. At 1 V the Bouc-Wen damper's pre-yield
    stiffness (A alpha ~ 2.5e7 N/m on 98.3 kg, ~80 Hz) gives omega h ~ 1 at 2 ms (measured
    order ~1.9 from 2 to 1 ms), and in Jacobi order the one-step lag of the LuGre force, whose
    z settles in ~1/(a0 |x'|) < 1 ms, gives floor 1 an order of 0.68 from 1 to 0.5 ms, then
    0.81, 0.97, 0.97 (measured). Direct backend (equal to the FMU backend, tested above) to keep
    the runtime low."""
    steps = (5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
    preset = "spencer1997" if damper_model == BOUC_WEN else "lugre_fit_spencer"  # the FMU's defaults
    ref = simulate_monolithic(lambda t: float(smooth_ground(t)), 2.0, steps[-1], damper=preset, voltage_V=voltage,
                              method="LSODA")
    errors = []
    for h in steps:
        res = CoSimulation(PLANT, ground=smooth_ground, parameters={"damper": {"model": damper_model}},
                           fixed_inputs={"damper.voltage": voltage}, backend="direct",
                           step_size_s=h, order=order).run(2.0, record=CONV_COLUMNS)
        stride = int(round(h / steps[-1]))
        errors.append([np.max(np.abs(res[c] - ref[c][::stride])) / np.max(np.abs(ref[c])) for c in CONV_COLUMNS])
    errors = np.array(errors)
    for j, c in enumerate(CONV_COLUMNS):
        p = np.polyfit(np.log(steps), np.log(errors[:, j]), 1)[0]
        assert 0.8 <= p <= 1.3, (c, p, errors[:, j])


@pytest.mark.parametrize("voltage", [0.0, 1.0])
def test_peak_accelerations_within_2_percent_at_1ms(fmu_paths, quake, voltage):
    """Compressed El Centro, FMU backend, Gauss-Seidel, h = 1 ms: every peak floor absolute
    acceleration within 2 % of the monolithic reference (measured: <= 1.3 %)."""
    paths = need(fmu_paths, "ShearFrame", "MRDamper")
    ref = simulate_monolithic(quake, 3.0, H, voltage_V=voltage, method="LSODA")
    res = CoSimulation(PLANT, ground=quake, fixed_inputs={"damper.voltage": voltage}, fmu_paths=paths).run(3.0)
    for i in (1, 2, 3):
        c = f"structure.absolute_acceleration[{i}]"
        peak_ref = np.max(np.abs(ref[c]))
        assert abs(np.max(np.abs(res[c])) / peak_ref - 1.0) <= 0.02


# ---------------------------------------------------------------------------------------------
# Errors: named, and every instance freed
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["fmu", "direct"])
def test_fmu_error_mid_run_names_instance_function_time_and_frees(fmu_paths, quake, backend):
    paths = need(fmu_paths, "ShearFrame", "MRDamper")
    xg = quake.at(np.arange(1001) * H)
    xg[500] = math.nan
    sim = CoSimulation(PLANT, ground=xg, fixed_inputs={"damper.voltage": 1.0}, fmu_paths=paths, backend=backend)
    with pytest.raises(FmuCallError) as err:
        sim.run(1.0)
    e = err.value
    assert (e.instance, e.function, e.time) == ("structure", "fmi2DoStep", 500 * H)
    assert e.status == 2  # fmi2Discard: the FMU rejected the step
    assert "ground_acceleration" in str(e) and "t = 0.5 s" in str(e)
    assert len(sim.last_units) == 2 and all(u.freed for u in sim.last_units)
    if backend == "fmu":
        assert all(u.inst.freed for u in sim.last_units)  # FmuInstance itself says freed
    # no leak or broken state: the same system runs again in this process
    sim.ground = quake
    res = sim.run(0.2)
    assert len(res) == 201 and np.all(np.isfinite(res.data))


@pytest.mark.parametrize("backend", ["fmu", "direct"])
def test_invalid_parameter_stops_the_run_naming_it(fmu_paths, backend):
    """The FMU latches the error at initialisation and rejects its first step; the direct
    backend raises at initialisation. Both name the parameter, value and rule, and free."""
    paths = need(fmu_paths, "ShearFrame", "MRDamper")
    sim = CoSimulation(PLANT, parameters={"structure": {"mass_matrix[1,2]": 200.0, "mass_matrix[2,1]": 200.0}},
                       fixed_inputs={"damper.voltage": 1.0}, fmu_paths=paths, backend=backend)
    # an indefinite M that no declared range of an entry catches: both backends check the matrix
    with pytest.raises(FmuCallError, match=r"mass_matrix: eigenvalue 1 of 3 = -101.7\d* kg: must be > 0 \(the mass "
                                           r"matrix must be positive definite\)") as err:
        sim.run(0.1)
    assert err.value.instance == "structure"
    assert all(u.freed for u in sim.last_units)
    with pytest.raises(KeyError, match="no_such_parameter"):
        CoSimulation(PLANT, parameters={"damper": {"no_such_parameter": 1.0}}, fmu_paths=paths,
                     backend=backend).run(0.1)


# ---------------------------------------------------------------------------------------------
# Recording
# ---------------------------------------------------------------------------------------------
def test_decimation_keeps_every_nth_step_on_exact_times(quake):
    full = CoSimulation(PLANT, ground=quake, fixed_inputs={"damper.voltage": 1.0}, backend="direct").run(1.0)
    for order in ("gauss-seidel", "jacobi"):
        a = CoSimulation(PLANT, ground=quake, fixed_inputs={"damper.voltage": 1.0}, backend="direct",
                         order=order).run(1.0)
        dec = CoSimulation(PLANT, ground=quake, fixed_inputs={"damper.voltage": 1.0}, backend="direct",
                           order=order).run(1.0, decimation=7)
        k = np.arange(0, 1001, 7)
        assert np.array_equal(dec.steps, k)
        assert np.array_equal(dec.time, np.array([j * H for j in k.tolist()]))  # k h, one rounding
        assert np.array_equal(dec.data, a.data[k])
    assert full.time[-1] == 1000 * H and len(full) == 1001


def test_csv_and_json_records(tmp_path, quake):
    cols = ["ground.acceleration", "damper.force", "structure.absolute_acceleration[3]", "damper.voltage_clip_count"]
    res = CoSimulation(PLANT, ground=quake, fixed_inputs={"damper.voltage": 1.0}, backend="direct").run(
        0.3, record=cols)
    assert res.columns == tuple(cols)
    path = res.write_csv(tmp_path / "run.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "time," + ",".join(cols)
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (301, 5)
    assert np.array_equal(table[:, 0], res.time)  # %.17g round-trips doubles exactly
    assert np.array_equal(table[:, 1:], res.data)
    structured = res.to_structured()
    assert structured.dtype.names == ("time", *cols)
    assert np.array_equal(structured["damper.force"], res["damper.force"])
    meta = json.loads(res.write_json(tmp_path / "run.json", scenario={"name": "test"}, metrics={"peak": 1.5})
                      .read_text())
    assert meta["scenario"] == {"name": "test"} and meta["metrics"] == {"peak": 1.5}
    assert meta["columns"] == ["time", *cols] and meta["rows"] == 301
    assert meta["run"]["order"] == "gauss-seidel" and meta["run"]["step_size_s"] == H
    assert {"numpy", "scipy", "fmpy", "pythonfmu", "mr-cosim"} <= set(meta["versions"])


def test_progress_callback():
    calls = []
    CoSimulation({"structure": "ShearFrame"}, ground=smooth_ground, backend="direct").run(
        2.5, record=[], progress=lambda k, n: calls.append((k, n)))
    assert calls == [(1000, 2500), (2000, 2500), (2500, 2500)]
