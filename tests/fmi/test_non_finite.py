"""Never fmi2OK with a non-finite output (issue 22): the structure cases the fuzzer found, refused
in the physics, the FMU, the direct and the compiled backends and from ``mr-cosim run``; the
master names the source of a failure, not its victim, and keeps what was recorded.

Each case is checked against what it must say: the parameter (``structure.<variable>``), its
value, and the rule (the discretised matrices must be finite); the refusal happens before any
step, so nothing non-finite is ever handed over.
"""

import math
import re
import textwrap

import numpy as np
import pytest

from cosim import cli
from cosim.builds.fmi_host import FmuCallError, FmuInstance
from cosim.master import CoSimulation
from cosim.master.failure import RunError, prefix_variables
from fmus.structure import shear_frame_models as sfm

#: (FMU variable, value, unit as the message writes it): each keeps the matrices' own rules
#: (finite, symmetric, M positive definite, K and C positive semi-definite)
CASES = [("stiffness_matrix[1,1]", 1e308, "N/m"), ("damping_matrix[2,2]", 1e308, "N s/m"),
         ("mass_matrix[1,1]", 5e-324, "kg")]
#: FMU matrix parameter -> scenario key
SCENARIO_KEYS = {"mass_matrix": "mass_matrix_kg", "stiffness_matrix": "stiffness_matrix_N_per_m",
                 "damping_matrix": "damping_matrix_N_s_per_m"}
IDS = [c[0] for c in CASES]
RULE = "must keep the structure's discretised matrices (zero-order hold over 0.001 s) finite"
SYSTEMS = {
    "closed-loop": {"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"},
    "uncontrolled": {"structure": "ShearFrame"},
}


def _matrices(name, value):
    """The default matrices (M, K, C) with the diagonal entry ``name`` set to ``value``."""
    d = sfm.dyke1996_published()
    mats = {"mass_matrix": d.M.copy(), "stiffness_matrix": d.K.copy(), "damping_matrix": d.C.copy()}
    base, idx = name.split("[")
    i = int(idx.split(",")[0]) - 1
    mats[base][i, i] = value
    return mats["mass_matrix"], mats["stiffness_matrix"], mats["damping_matrix"]


def _params(name, value):
    return sfm.BuildingMatrices(*_matrices(name, value))


@pytest.mark.parametrize("name, value, unit", CASES, ids=IDS)
def test_physics_refuses_a_frame_whose_discretisation_is_not_finite(name, value, unit):
    p = _params(name, value)  # each value keeps its own rule (finite, > 0)
    with np.errstate(all="ignore"):  # what happened before: the exponential is NaN
        ad, bd = sfm.discretize_zoh(p, 1e-3)
    assert not (np.isfinite(ad).all() and np.isfinite(bd).all())
    with pytest.raises(ValueError) as err:
        sfm.ShearFrame(p)
    msg = str(err.value)
    assert msg.startswith(f"{name} = {value!r} {unit}: {RULE}") and "\n" not in msg


def test_a_step_that_would_leave_the_finite_range_is_refused_and_the_state_kept():
    frame = sfm.ShearFrame(sfm.dyke1996_params())
    frame.set_state((1e306,) * 3 + (0.0,) * 3)  # finite, but K x overflows in the outputs
    before = frame.get_state()
    with pytest.raises(ValueError, match=r"^absolute_acceleration\[\d\] = (-?inf|nan) m/s2 after the step: not finite; "
                                         r"the inputs drive the frame out of the finite range"):
        frame.step(0.0, 0.0, 1e-3)
    assert frame.get_state() == before
    with pytest.raises(ValueError, match=r"^step size = 1e\+300 s: the structure's discretised matrices"):
        frame.step(0.0, 0.0, 1e300)
    assert frame.get_state() == before


@pytest.mark.parametrize("name, value, unit", CASES, ids=IDS)
def test_fmu_refuses_the_parameter_and_never_steps_ok(fmu_paths, name, value, unit):
    with FmuInstance(fmu_paths["ShearFrame"], "structure") as fmu:
        fmu.setup(parameters={name: value})  # pythonfmu cannot return fmi2Error at exit: it logs and latches
        assert any(f"invalid parameter: {name} = {value!r} {unit}: {RULE}" in m for m in fmu.messages_text())
        for _ in range(2):  # fmi2Discard, and every step after it
            with pytest.raises(FmuCallError) as err:
                fmu.do_step(0.0, 1e-3)
            assert err.value.status == 2


@pytest.mark.parametrize("name, value, unit", CASES, ids=IDS)
@pytest.mark.parametrize("system", sorted(SYSTEMS))
def test_every_backend_names_structure_variable_with_the_same_rule(fmu_paths, name, value, unit, system):
    texts = {}
    for backend in ("fmu", "direct", "compiled"):
        models = SYSTEMS[system]
        sim = CoSimulation(models, backend=backend, parameters={"structure": {name: value}},
                           fmu_paths=fmu_paths if backend == "fmu" else None)
        with pytest.raises(FmuCallError) as err:
            sim.run(0.01)
        e = err.value
        assert isinstance(e, RunError) and e.instance == "structure" and e.time == 0.0
        texts[backend] = str(e)
        assert "\n" not in texts[backend]
        assert f"structure.{name} = {value!r} {unit}: {RULE}" in texts[backend]
    # direct and compiled: the same error, word for word (the FMU says it at its first step)
    assert texts["direct"] == texts["compiled"]


@pytest.mark.parametrize("name, value, unit", CASES, ids=IDS)
@pytest.mark.parametrize("controlled", [True, False], ids=["closed-loop", "uncontrolled"])
def test_mr_cosim_run_refuses_in_one_line_naming_structure_variable(tmp_path, capsys, name, value, unit,
                                                                   controlled):
    matrices = dict(zip(SCENARIO_KEYS.values(), _matrices(name, value)))
    rows = "\n".join(f"{key} = {[[float(v) for v in row] for row in a]!r}" for key, a in matrices.items())
    spec = tmp_path / "bad.toml"
    spec.write_text(textwrap.dedent(f"""\
        name = "bad"
        [simulation]
        backend = "direct"
        duration_s = 0.05
        [structure]
        stories = 3
        {{rows}}
        [damper]
        enabled = {"true" if controlled else "false"}
        """).replace("{rows}", rows), encoding="utf-8")
    assert cli.main(["run", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert f"structure.{name} = {value!r} {unit}: {RULE}" in err


# ---------------------------------------------------------------------------------------------
# The master names the source, not the victim, and keeps what was recorded
# ---------------------------------------------------------------------------------------------
def test_prefix_variables_names_only_whole_variables_of_the_instance():
    text = "invalid parameter: stiffness[1] = 1e+308 N/m (with mass[1] = 98.3 kg; x.stiffness[1] = 2)"
    got = prefix_variables("structure", ["stiffness[1]", "mass[1]"], text)
    assert got == ("invalid parameter: structure.stiffness[1] = 1e+308 N/m (with structure.mass[1] = 98.3 kg; "
                   "x.stiffness[1] = 2)")


def _break_structure(monkeypatch, after_s):
    """Make the direct structure hand over NaN outputs from the step after ``after_s`` on, its
    steps still returning normally: the defect of an FMU that returns fmi2OK with NaN outputs."""
    from cosim.master.backends import direct

    real_stepper, real_reader = direct.DirectShearFrame.stepper, direct.DirectShearFrame.reader

    def stepper(self):
        step = real_stepper(self)

        def stepped(t, h):
            step(t, h)
            if t >= after_s:
                self.broken = True

        return stepped

    def reader(self, names):
        read = real_reader(self, names)
        return lambda: [math.nan] * len(names) if getattr(self, "broken", False) else read()

    monkeypatch.setattr(direct.DirectShearFrame, "stepper", stepper)
    monkeypatch.setattr(direct.DirectShearFrame, "reader", reader)


def test_a_victim_refusing_a_non_finite_input_is_not_blamed(monkeypatch):
    """The structure's step returns OK with NaN outputs: the controller refuses its input, the
    master names the structure, the time and the controller's refusal."""
    _break_structure(monkeypatch, 0.0045)
    sim = CoSimulation(SYSTEMS["closed-loop"], backend="direct")
    with pytest.raises(RunError) as err:
        sim.run(0.05)
    e = err.value
    assert e.instance == "structure" and e.cause.instance == "controller"
    assert re.match(r"^structure\.drift\[1\] = nan at t = 0\.006 s: an output of structure is not finite", str(e))
    assert "then controller: fmi2DoStep at t = 0.006 s returned Discard" in str(e)
    assert "input controller.displacement[1] = nan" in str(e)
    # what was recorded before the failure is kept: rows t = 0 .. 0.005 s, all finite
    assert e.result is not None and np.allclose(e.result.time, np.arange(6) * 1e-3)
    assert np.isfinite(e.result.data).all()


def test_a_run_whose_calls_all_returned_ok_but_recorded_nan_names_the_output(monkeypatch):
    _break_structure(monkeypatch, 0.0025)
    sim = CoSimulation(SYSTEMS["uncontrolled"], backend="direct")
    with pytest.raises(RunError, match=r"^structure\.displacement\[1\] = nan at t = 0\.004 s: an output of structure "
                                       r"is not finite although every FMI call returned OK") as err:
        sim.run(0.01)
    assert err.value.result is not None and len(err.value.result) == 11  # every row, kept


def test_a_streamed_run_is_checked_chunk_by_chunk(monkeypatch):
    """The same defect in a run whose rows go to a sink (as ``mr-cosim run`` streams them): the
    chunk holding the NaN is refused with the same message, and only finite chunks came before."""
    _break_structure(monkeypatch, 0.0025)

    class Sink:
        chunks = []

        def write(self, time, data):
            self.chunks.append(np.array(data))

    sim = CoSimulation(SYSTEMS["uncontrolled"], backend="direct")
    with pytest.raises(RunError, match=r"^structure\.displacement\[1\] = nan at t = 0\.004 s: an output of structure "
                                       r"is not finite although every FMI call returned OK"):
        sim.run(0.01, sink=Sink(), chunk_rows=2)
    assert all(np.isfinite(c).all() for c in Sink.chunks)


def test_a_structure_step_leaving_the_finite_range_gives_the_same_error_in_direct_and_compiled():
    """Ground acceleration 1e308 m/s2 (finite) held for many steps: the displacements grow until
    K x overflows in the absolute accelerations; both backends refuse that step, same text."""
    texts = []
    for backend in ("direct", "compiled"):
        sim = CoSimulation(SYSTEMS["uncontrolled"], backend=backend, ground=np.full(201, 1e308))
        with pytest.raises(FmuCallError) as err:
            sim.run(0.2)
        texts.append((str(err.value), err.value.instance, err.value.time))
    assert texts[0] == texts[1]
    assert re.search(r"structure\.absolute_acceleration\[\d\] = (-?inf|nan) m/s2 after the step: not finite; the "
                     r"inputs drive the frame out of the finite range \(step rejected, state unchanged\)", texts[0][0])
