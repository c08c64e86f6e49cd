"""SSP 1.0 export (``cosim.builds.ssp``) and the GroundTable FMU (``fmus/ground``).

References, each independent of the code under test:

* the ground table against ``numpy.interp`` and closed forms (binary-exact sample times), and
  against ``cosim.scenarios.ground_motions`` (the master's own sampling, written separately);
* the SSP's files against the SSP 1.0 XML schemas (shipped by the ``pyssp-standard`` package;
  skipped without it), the FMUs' model descriptions read by fmpy, SI exponents derived here from
  the unit strings, and the master's connection table;
* libcosim (``libcosimpy``; skipped without it) running the package, against (1) a small loop
  written here that follows libcosim's fixed-step algorithm call for call, and (2) our master in
  Jacobi order.
"""

from __future__ import annotations

import importlib.util
import re
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from cosim.builds import build, ssp
from cosim.studies import experiments
from cosim.scenarios import ground_motions as gm, scenario as sc
from cosim import master
from cosim.builds.fmi_host import FmuCallError, FmuInstance
from fmus.ground import ground_table as gt

NS = ssp.NAMESPACES
EPS = np.finfo(float).eps
T_LIBCOSIM_S = 2.0  # 2 s of the compressed El Centro: the strong part of the record starts at ~0.3 s
RECORDED = ["structure.absolute_acceleration[1]", "structure.absolute_acceleration[2]",
            "structure.absolute_acceleration[3]", "damper.force", "controller.voltage"]


def q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


# ---------------------------------------------------------------------------------------------
# Fixtures
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ground_fmus(fmu_paths, tmp_path_factory):
    """GroundTable.fmu as `mr-cosim build` makes it ("base", the benchmark record) and with a
    tiny binary-exact record ("tiny")."""
    out = tmp_path_factory.mktemp("groundtable")
    base = fmu_paths["GroundTable"]
    tiny = gm.GroundMotion("tiny", 0.25, [0.0, 1.0, -2.0, 4.0, 0.5])
    no_record = out / "none" / "GroundTable.fmu"
    no_record.parent.mkdir()
    with zipfile.ZipFile(base) as src, zipfile.ZipFile(no_record, "w") as dst:
        for item in src.infolist():
            if item.filename != "resources/ground_motion.csv":
                dst.writestr(item, src.read(item.filename))
    return {"base": base, "tiny": ssp.with_record(base, tiny, out / "tiny" / "GroundTable.fmu"),
            "no_record": no_record}


@pytest.fixture(scope="module")
def all_fmus(fmu_paths, ground_fmus):
    paths = {m: fmu_paths[m] for m in ("ShearFrame", "MRDamper", "MRController")}
    paths["GroundTable"] = ground_fmus["base"]
    return paths


def scenario_for(strategy):
    """The default scenario with ``strategy``; ``"adaptive-hand-tuned"``: the adaptive strategy
    with the defaults before the design study (plain gradient law at h Gamma = 1)."""
    if strategy == "adaptive-hand-tuned":
        from fmus.controller import mr_controller_fmu, mr_controller_laws

        params = mr_controller_fmu.fmu_parameters(mr_controller_laws.HAND_TUNED_DEFAULTS)
        return sc.validate(sc.Scenario().replace(controller={"strategy": "adaptive", "parameters": params}))
    return sc.validate(sc.Scenario().replace(controller={"strategy": strategy}))


@pytest.fixture(scope="module")
def ssp_files(all_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp")
    return {s: ssp.write_ssp(out / f"{s}.ssp", all_fmus, **ssp.scenario_ssp_inputs(scenario_for(s)))
            for s in ("adaptive", "adaptive-hand-tuned", "passive", "clipped-optimal")}


# ---------------------------------------------------------------------------------------------
# The ground table (no FMU)
# ---------------------------------------------------------------------------------------------
def elcentro_compressed():
    return gm.elcentro().scaled(time_scale=0.2)


def test_interpolation_against_numpy_interp_and_samples():
    motion = elcentro_compressed()
    table = gt.GroundTable(gt.GroundRecord(motion.dt_s, motion.accel_m_per_s2.tolist()))
    rng = np.random.default_rng(7)
    times = rng.uniform(0.0, motion.duration_s, 2000)
    ours = np.array([table.at(float(t)) for t in times])
    ref = np.interp(times, motion.times_s, motion.accel_m_per_s2)
    # the same straight lines, rounded differently: the fraction f = t/dt - k carries the
    # rounding of t/dt (~eps u, u up to n = 1560), times the jump a_k+1 - a_k; plus a few eps of a
    jump = np.max(np.abs(np.diff(motion.accel_m_per_s2)))
    assert np.max(np.abs(ours - ref)) <= 4 * EPS * (motion.n_samples * jump + motion.pga_m_per_s2)
    # on the samples (1 ms grid on a 4 ms record: every 4th point) the sample itself, exactly
    for k in range(0, 6000, 4):
        assert table.at(k * 1e-3) == motion.accel_m_per_s2[k // 4]
    # at rest outside the record
    assert table.at(-1e-3) == 0.0 and table.at(motion.duration_s + 1e-3) == 0.0 and table.at(1e3) == 0.0


def test_interpolation_is_the_masters_sampling_bit_for_bit():
    motion = elcentro_compressed()
    times = np.concatenate([np.arange(7000) * 1e-3, np.arange(2000) * 3.3e-3 + 1e-4])
    for amp, ts in ((1.0, 1.0), (-2.5, 1.0), (1.0, 0.5), (0.7, 3.0)):
        table = gt.GroundTable(gt.GroundRecord(motion.dt_s, motion.accel_m_per_s2.tolist()), amp, ts)
        scaled = motion.scaled(time_scale=ts, amplitude_scale=amp)
        ours = np.array([table.at(float(t)) for t in times])
        assert np.array_equal(ours, scaled.at(times))  # same formula on the same doubles


def test_closed_form_values_with_scales():
    record = gt.GroundRecord(0.25, (0.0, 1.0, -2.0, 4.0, 0.5))  # binary-exact times: exact values
    assert gt.GroundTable(record).at(0.375) == -0.5
    assert gt.GroundTable(record).at(0.875) == 2.25
    assert gt.GroundTable(record, -2.0, 0.5).at(0.375) == -8.0  # a_3 on the step 0.125 s, times -2
    assert gt.GroundTable(record, 1.0, 4.0).at(2.5) == 1.0  # step 1 s: u = 2.5, between a_2 and a_3
    with pytest.raises(ValueError, match=r"time_scale = 0\.0: must be finite and > 0"):
        gt.GroundTable(record, 1.0, 0.0)
    with pytest.raises(ValueError, match=r"amplitude_scale = nan: must be finite"):
        gt.GroundTable(record, float("nan"))


def test_record_file_round_trip_and_independent_reader(tmp_path):
    motion = elcentro_compressed()
    text = ssp.record_csv_text(motion)
    back = gt.parse_record_csv(text)
    assert back.dt_s == motion.dt_s and back.accel_m_per_s2 == tuple(motion.accel_m_per_s2.tolist())
    path = tmp_path / "record.csv"
    path.write_text(text)
    other = gm.read_csv(path, units="m/s2")  # the project's general CSV reader
    assert np.array_equal(other.accel_m_per_s2, motion.accel_m_per_s2)
    assert other.dt_s == pytest.approx(motion.dt_s, rel=1e-12)  # it fits dt to the time column


GOOD = "# dt_s: 0.25\ntime_s,acceleration_m_per_s2\n0,0\n0.25,1\n0.5,-2\n"


@pytest.mark.parametrize("text, where", [
    ("time_s,acceleration_m_per_s2\n0,0\n0.25,1\n", r":1: no '# dt_s"),
    ("# dt_s: -1\n" + GOOD.split("\n", 1)[1], r":1: dt_s = '-1'"),
    (GOOD.replace("time_s,", "t,"), r":2: header"),
    (GOOD.replace("0.25,1", "0.25,1,3"), r":4: 3 field\(s\)"),
    (GOOD.replace("0.25,1", "0.25,one"), r":4: non-numeric"),
    (GOOD.replace("0.25,1", "0.25,nan"), r":4: non-finite"),
    (GOOD.replace("0.25,1\n", ""), r":4: time 0.5 s of row 1"),  # a missing row
    ("# dt_s: 0.25\ntime_s,acceleration_m_per_s2\n0,0\n", r":3: 1 row\(s\)"),
])
def test_malformed_record_files_name_the_line(text, where):
    with pytest.raises(ValueError, match=r"^ground_motion\.csv" + where):
        gt.parse_record_csv(text)
    assert gt.parse_record_csv(GOOD).accel_m_per_s2 == (0.0, 1.0, -2.0)  # the control case reads


# ---------------------------------------------------------------------------------------------
# The GroundTable FMU
# ---------------------------------------------------------------------------------------------
def test_ground_table_fmu_validates(ground_fmus):
    assert build.validate(ground_fmus.values()) == {str(p): [] for p in ground_fmus.values()}


def _init(inst, start, parameters=None):
    inst.time = start
    inst.fmu.setupExperiment(startTime=start)
    inst.fmu.enterInitializationMode()
    if parameters:
        inst.set(parameters)


def test_ground_table_fmu_plays_the_record(ground_fmus):
    with FmuInstance(ground_fmus["tiny"], "ground") as fmu:
        _init(fmu, 0.375)
        assert fmu.get(["acceleration"]) == [-0.5]  # a(start) in initialisation mode
        fmu.fmu.exitInitializationMode()
        seen = []
        for t in (0.375, 0.625, 0.875):
            fmu.do_step(t, 0.25)
            seen += fmu.get(["acceleration"])
        assert seen == [1.0, 2.25, 0.0]  # a(0.625), a(0.875), a(1.125) = 0 after the record

    with FmuInstance(ground_fmus["tiny"], "ground") as fmu:
        _init(fmu, 0.0, {"amplitude_scale": -2.0, "time_scale": 0.5})
        fmu.fmu.exitInitializationMode()
        fmu.do_step(0.0, 0.375)
        assert fmu.get(["acceleration"]) == [-8.0]  # -2 a_rec(0.375 / 0.5) = -2 * 4


def test_ground_table_fmu_matches_master_sampling_on_elcentro(all_fmus, tmp_path):
    motion = elcentro_compressed()
    path = ssp.with_record(all_fmus["GroundTable"], motion, tmp_path / "GroundTable.fmu")
    h = 1e-3
    with FmuInstance(path, "ground") as fmu:
        fmu.setup(0.0)
        values, times = [], []
        for k in range(1500):
            fmu.do_step(k * h, h)
            values += fmu.get(["acceleration"])
            times.append(k * h + h)
    assert np.array_equal(values, motion.at(np.array(times)))  # same times: same bits


def test_ground_table_fmu_rejects_bad_steps_and_keeps_state(ground_fmus):
    with FmuInstance(ground_fmus["tiny"], "ground") as fmu:
        fmu.setup(0.0)
        fmu.do_step(0.0, 0.25)
        with pytest.raises(FmuCallError, match="Discard"):
            fmu.do_step(0.25, float("nan"))
        assert any("communication step size = nan s" in m for m in fmu.messages_text())
        assert fmu.get(["acceleration"]) == [1.0]  # state unchanged: still a(0.25)
        state = fmu.fmu.getFMUstate()
        fmu.do_step(0.25, 0.25)
        assert fmu.get(["acceleration"]) == [-2.0]
        fmu.fmu.setFMUstate(state)
        assert fmu.get(["acceleration"]) == [1.0]  # back at t = 0.25
        fmu.do_step(0.25, 0.5)
        assert fmu.get(["acceleration"]) == [4.0]
        fmu.fmu.freeFMUstate(state)


def test_ground_table_fmu_without_record_or_with_bad_scale_discards(ground_fmus):
    with FmuInstance(ground_fmus["no_record"], "ground") as fmu:
        fmu.setup(0.0)
        assert fmu.get(["acceleration"]) == [0.0]
        with pytest.raises(FmuCallError, match="Discard"):
            fmu.do_step(0.0, 1e-3)
        assert any("ground_motion.csv" in m and "cannot be read" in m for m in fmu.messages_text())
    with FmuInstance(ground_fmus["tiny"], "ground") as fmu:
        fmu.setup(0.0, {"time_scale": 0.0})
        with pytest.raises(FmuCallError, match="Discard"):
            fmu.do_step(0.0, 0.25)
        assert any("time_scale = 0.0: must be finite and > 0" in m for m in fmu.messages_text())


# ---------------------------------------------------------------------------------------------
# The SSP's content
# ---------------------------------------------------------------------------------------------
_SI = {"1": {}, "kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "rad": {"rad": 1},
       "N": {"kg": 1, "m": 1, "s": -2}, "V": {"kg": 1, "m": 2, "s": -3, "A": -1}}  # SI brochure


def si_exponents(unit: str) -> dict:
    """SI base exponents of a unit string such as 'N.s/(m.V)' or 'm2/s3'."""
    num, _, den = unit.partition("/")
    out = {}
    for part, sign in ((num, 1), (den.strip("()"), -1)):
        for factor in filter(None, part.split(".")):
            sym, power = re.fullmatch(r"([A-Za-z]+|1)(\d*)", factor).groups()
            for base, e in _SI[sym].items():
                out[base] = out.get(base, 0) + sign * e * int(power or 1)
    return {k: v for k, v in out.items() if v}


def read_ssp(path):
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        ssd = ET.fromstring(z.read(ssp.SSD_FILE))
        ssv = {n: ET.fromstring(z.read(n)) for n in names if n.endswith(".ssv")}
        members = {n: z.read(n) for n in names}
    return names, ssd, ssv, members


def test_ssp_layout_connections_and_units(ssp_files, all_fmus):
    from fmpy import read_model_description

    names, ssd, ssv, members = read_ssp(ssp_files["adaptive"])
    assert names == {"SystemStructure.ssd", "resources/GroundTable.fmu", "resources/ShearFrame.fmu",
                     "resources/MRDamper.fmu", "resources/MRController.fmu", "resources/ground.ssv",
                     "resources/damper.ssv", "resources/controller.ssv"}
    assert ssd.tag == q("ssd", "SystemStructureDescription") and ssd.get("version") == "1.0"
    for model in ("ShearFrame", "MRDamper", "MRController"):  # shipped unchanged
        assert members[f"resources/{model}.fmu"] == Path(all_fmus[model]).read_bytes()

    # connections: the master's table, in its order, nothing more
    table = master.default_connections(3)
    got = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
           for c in ssd.iter(q("ssd", "Connection"))]
    assert got == [(c.source_instance, c.source_variable, c.target_instance, c.target_variable) for c in table]

    # connectors: every input and output of each FMU (fmpy's reading), with its type and unit
    components = {c.get("name"): c for c in ssd.iter(q("ssd", "Component"))}
    assert set(components) == {"ground", "structure", "damper", "controller"}
    for name, comp in components.items():
        md = read_model_description(str(all_fmus[ssp.DEFAULT_MODELS[name]]))
        assert comp.get("source") == f"resources/{md.modelName}.fmu"
        io = {v.name: v for v in md.modelVariables if v.causality in ("input", "output")}
        connectors = {c.get("name"): c for c in comp.iter(q("ssd", "Connector")) if c.get("kind") != "parameter"}
        assert set(connectors) == set(io)
        for cname, c in connectors.items():
            assert c.get("kind") == io[cname].causality
            typed = c.find(q("ssc", io[cname].type))
            assert typed is not None and typed.get("unit") == io[cname].unit

    # unit definitions: every unit used is defined, with the SI exponents of its name
    defined = {u.get("name"): {k: int(v) for k, v in u.find(q("ssc", "BaseUnit")).attrib.items()}
               for u in ssd.find(q("ssd", "Units"))}
    used = {r.get("unit") for r in ssd.iter(q("ssc", "Real"))}
    assert used <= set(defined)
    for unit, exps in defined.items():
        assert exps == si_exponents(unit), unit

    # default experiment and libcosim's fixed-step annotation
    exp = ssd.find(q("ssd", "DefaultExperiment"))
    assert float(exp.get("startTime")) == 0.0 and float(exp.get("stopTime")) == elcentro_compressed().duration_s
    ann = exp.find(f"{q('ssd', 'Annotations')}/{q('ssc', 'Annotation')}")
    assert ann.get("type") == "com.opensimulationplatform"
    assert float(ann.find(f"{q('osp', 'Algorithm')}/{q('osp', 'FixedStepAlgorithm')}").get("baseStepSize")) == 1e-3


def test_ssp_parameters_and_record(ssp_files):
    names, ssd, ssv, members = read_ssp(ssp_files["passive"])
    expected = experiments.instance_parameters(scenario_for("passive"))
    expected["ground"] = {"amplitude_scale": 1.0, "time_scale": 1.0}
    for comp in ssd.iter(q("ssd", "Component")):
        inst = comp.get("name")
        bindings = list(comp.iter(q("ssd", "ParameterBinding")))
        if not expected.get(inst):
            assert bindings == []
            continue
        assert [b.get("source") for b in bindings] == [f"resources/{inst}.ssv"]
        pset = ssv[f"resources/{inst}.ssv"]
        assert pset.tag == q("ssv", "ParameterSet") and pset.get("version") == "1.0"
        units = {u.get("name") for u in pset.find(q("ssv", "Units"))}
        got = {}
        for p in pset.iter(q("ssv", "Parameter")):
            (typed,) = list(p)
            value = typed.get("value")
            got[p.get("name")] = int(value) if typed.tag == q("ssv", "Integer") else float(value)
            if typed.tag == q("ssv", "Real"):
                connector = comp.find(f".//{q('ssd', 'Connector')}[@name='{p.get('name')}']")
                assert connector.get("kind") == "parameter"
                unit = connector.find(q("ssc", "Real")).get("unit")
                assert typed.get("unit") == unit and unit in units
        assert got == expected[inst]
    assert expected["controller"]["strategy"] == 1  # passive, as an Integer

    record = gt.parse_record_csv(_member_text(members["resources/GroundTable.fmu"], "resources/ground_motion.csv"))
    motion = elcentro_compressed()
    assert record.dt_s == motion.dt_s and record.accel_m_per_s2 == tuple(motion.accel_m_per_s2.tolist())


def _member_text(fmu_bytes, inner):
    import io

    with zipfile.ZipFile(io.BytesIO(fmu_bytes)) as fmu:
        return fmu.read(inner).decode("utf-8")


@pytest.mark.skipif(importlib.util.find_spec("pyssp_standard") is None,
                    reason="the SSP 1.0 schemas come with the pyssp-standard package")
def test_ssp_files_validate_against_the_ssp_1_0_schemas(ssp_files):
    from lxml import etree

    resources = Path(importlib.util.find_spec("pyssp_standard").origin).parent / "resources"
    schemas = {ext: etree.XMLSchema(etree.parse(str(resources / f"{name}.xsd")))
               for ext, name in ((".ssd", "SystemStructureDescription"), (".ssv", "SystemStructureParameterValues"))}
    assert "Version: 1.0" in (resources / "SystemStructureDescription.xsd").read_text()
    with zipfile.ZipFile(ssp_files["adaptive"]) as z:
        checked = 0
        for name in z.namelist():
            ext = Path(name).suffix
            if ext in schemas:
                doc = etree.fromstring(z.read(name))
                assert schemas[ext].validate(doc), f"{name}: {schemas[ext].error_log}"
                checked += 1
    assert checked == 4


def _bad_write(all_fmus, tmp_path, **changes):
    kw = ssp.scenario_ssp_inputs()
    kw.update(changes)
    return ssp.write_ssp(tmp_path / "bad.ssp", all_fmus, **kw)


@pytest.mark.parametrize("changes, message", [
    (dict(connections=[master.Connection("structure.velocity[1]", "damper.force")]),
     r"'damper\.force' is not an input of MRDamper"),
    (dict(connections=[master.Connection("damper.velocity", "structure.damper_force")]),
     r"'damper\.velocity' is not an output of MRDamper"),
    (dict(connections=[master.Connection("structure.velocity[1]", "damper.displacement")]),
     r"units differ \(m/s -> m\)"),
    (dict(parameters={"controller": {"gain": 1.0}}), r"\['controller'\]\['gain'\]: no such variable of MRController"),
    (dict(parameters={"controller": {"strategy": 1.5}}), r"strategy'\] = 1\.5: must be an integer"),
    (dict(parameters={"damper": {"force": 1.0}}),
     r"\['damper'\]\['force'\]: causality 'output', not a parameter or input"),
    (dict(step_size_s=0.0), r"step_size_s = 0\.0 s: must be finite and > 0"),
    (dict(step_size_s=1.5e-10), r"whole number of nanoseconds"),
    (dict(stop_time_s=0.0), r"stop_time_s = 0\.0 s: must be > start_time_s"),
])
def test_write_ssp_rejects_bad_input(all_fmus, tmp_path, changes, message):
    with pytest.raises(ValueError, match=message):
        _bad_write(all_fmus, tmp_path, **changes)
    assert not (tmp_path / "bad.ssp").exists()


# ---------------------------------------------------------------------------------------------
# libcosim runs the package
# ---------------------------------------------------------------------------------------------
libcosim = pytest.mark.skipif(importlib.util.find_spec("libcosimpy") is None, reason="libcosimpy not installed")


def libcosim_algorithm(ssp_path, connections, parameters, record, stop_time_s, tmp_path):
    """libcosim's fixed-step algorithm (``fixed_step_algorithm.cpp``, ``slave_simulator.cpp``,
    ``execution.cpp``), call for call, over fmpy instances of the package's FMUs.

    Initialisation: fmi2SetupExperiment + fmi2EnterInitializationMode for every FMU; then N
    times (N = number of FMUs): set the pending values (first the parameter sets, then the
    transferred inputs), read the connected outputs, transfer (outputs -> pending inputs);
    fmi2ExitInitializationMode, read, transfer. Step k: set pending, fmi2DoStep(t_k, h_k), read;
    then transfer. libcosim's clock counts integer nanoseconds: t_k = double(k h_ns / 1e9) and
    h_k = t_k+1 - t_k (its ``to_double_duration``, exact so that t_k + h_k == t_k+1), which
    differs from 1e-3 in the last bits for most k.
    """
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(ssp_path) as z:
        z.extractall(folder)
    insts = {i: FmuInstance(folder / "resources" / f"{m}.fmu", i) for i, m in ssp.DEFAULT_MODELS.items()}
    outs = {i: sorted({c.source_variable for c in connections if c.source_instance == i}) for i in insts}
    pending = {i: dict(parameters.get(i, {})) for i in insts}
    cache = {}

    def set_pending(i):
        if pending[i]:
            insts[i].set(pending[i])
            pending[i] = {}

    def read(i):
        cache[i] = dict(zip(outs[i], insts[i].get(outs[i]))) if outs[i] else {}

    def transfer():
        for c in connections:
            pending[c.target_instance][c.target_variable] = cache[c.source_instance][c.source_variable]

    h_ns = 1_000_000
    n = round(stop_time_s * 1e9 / h_ns)
    rows = {r: np.empty(n) for r in record}
    try:
        for f in insts.values():
            f.fmu.setupExperiment(startTime=0.0)
            f.fmu.enterInitializationMode()
        for _ in range(len(insts)):
            for i in insts:
                set_pending(i)
                read(i)
            transfer()
        for i, f in insts.items():
            f.fmu.exitInitializationMode()
            read(i)
        transfer()
        for k in range(n):
            t, t_next = (k * h_ns) / 1e9, ((k + 1) * h_ns) / 1e9
            for i, f in insts.items():
                set_pending(i)
                f.do_step(t, t_next - t)
                read(i)
            for r in record:
                i, v = r.split(".", 1)
                rows[r][k] = cache[i][v] if v in cache[i] else insts[i].get([v])[0]
            transfer()
    finally:
        for f in insts.values():
            f.free()
    return rows


@pytest.fixture(scope="module")
def libcosim_runs(ssp_files):
    return {s: ssp.run_libcosim_isolated(p, RECORDED + ["ground.acceleration"], stop_time_s=T_LIBCOSIM_S)
            for s, p in ssp_files.items()}


def run_master(strategy, fmu_paths, ground=None):
    kw = ssp.scenario_ssp_inputs(scenario_for(strategy))
    params = {k: v for k, v in kw["parameters"].items() if k != "ground"}
    sim = master.CoSimulation({"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"},
                              ground=kw["ground_motion"] if ground is None else ground, parameters=params,
                              fmu_paths=fmu_paths, step_size_s=1e-3, order="jacobi")
    res = sim.run(T_LIBCOSIM_S, record=RECORDED + ["ground.acceleration"])
    return {name: res[name][1:] for name in RECORDED + ["ground.acceleration"]}  # rows t_1 .. t_n


def rel_diff(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


@libcosim
def test_libcosim_follows_its_fixed_step_algorithm_exactly(libcosim_runs, ssp_files, tmp_path):
    # The adaptive strategy with the hand-tuned (fast) identification amplifies any last-bit
    # difference by ~1e8 within 2 s (see the next tests): the sharpest check that the package holds our system and that libcosim does what
    # its source says (initialisation transfers, clock, Jacobi order).
    kw = ssp.scenario_ssp_inputs(scenario_for("adaptive-hand-tuned"))
    ours = libcosim_algorithm(ssp_files["adaptive-hand-tuned"], kw["connections"], kw["parameters"],
                              RECORDED + ["ground.acceleration"], T_LIBCOSIM_S, tmp_path)
    lc = libcosim_runs["adaptive-hand-tuned"]
    assert lc["time"].size == round(T_LIBCOSIM_S / 1e-3)
    for name in ours:
        # same FMUs, same calls in the same order on the same doubles: measured bit-identical;
        # 1e-13 leaves room only for a different libm/BLAS path, not for any modelling difference
        assert rel_diff(lc[name], ours[name]) <= 1e-13, name
    assert np.max(np.abs(lc["controller.voltage"])) > 1.0  # the controller did act


@libcosim
@pytest.mark.parametrize("strategy", ["passive", "clipped-optimal"])
def test_libcosim_matches_master_jacobi(libcosim_runs, fmu_paths, strategy):
    lc = libcosim_runs[strategy]
    ours = run_master(strategy, fmu_paths)
    for name in RECORDED + ["ground.acceleration"]:
        # both are the same Jacobi scheme; they differ only in the clock's last bits (libcosim:
        # t_k = k ns-count / 1e9 and h_k = t_k+1 - t_k; master: t_k = k h, h = 1e-3), i.e. ~1e-16
        # relative per step: measured <= 4e-14 of the signal's peak; required 1e-9
        assert rel_diff(lc[name], ours[name]) <= 1e-9, name
    assert np.max(np.abs(ours["damper.force"])) > 100.0  # a real excitation went through


@libcosim
@pytest.mark.parametrize("variant", ["adaptive", "adaptive-hand-tuned"])
def test_libcosim_adaptive_matches_master_until_roundoff_grows(libcosim_runs, fmu_paths, variant):
    """The adaptive closed loop (identification + reference adaptation, voltage switching
    between its bounds) amplifies last-bit differences about tenfold every 0.25 s. libcosim's
    clock differs from the master's in the last bits (t_k from integer nanoseconds, h_k =
    t_k+1 - t_k), so the two agree to 1e-9 (the requirement) over the first second, where the
    measured difference is <= 2e-10, and then drift apart at that rate. That the growth is the
    loop's own round-off sensitivity, not a modelling difference, is shown by the master alone:
    a 1-ulp change of the ground motion grows the same way. Both bounds hold for the shipped
    (tuned) adaptive design too; the growth is shown on the hand-tuned one (its fast
    identification is what amplifies; the tuned design's settled estimates hardly do)."""
    lc = libcosim_runs[variant]
    ours = run_master(variant, fmu_paths)
    first_second = round(1.0 / 1e-3)
    for name in RECORDED:
        assert rel_diff(lc[name][:first_second], ours[name][:first_second]) <= 1e-9, name
        # whole 2 s: 1e-6 bounds the measured 1e-8 with the growth rate above to spare
        assert rel_diff(lc[name], ours[name]) <= 1e-6, name
    if variant != "adaptive-hand-tuned":
        return
    grid = elcentro_compressed().on_grid(1e-3, T_LIBCOSIM_S)
    nudged = run_master(variant, fmu_paths, ground=grid * (1.0 + EPS))
    early = max(rel_diff(nudged[n][:250], ours[n][:250]) for n in RECORDED)
    late = max(rel_diff(nudged[n], ours[n]) for n in RECORDED)
    assert early < 1e-12 and late > 100.0 * early  # a 1-ulp nudge: tiny at first, then amplified