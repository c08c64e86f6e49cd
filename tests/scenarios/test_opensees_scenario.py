"""The OpenSees structure in scenarios: ``[structure] opensees_script``, the shipped scenarios, the
nonlinear metrics, compare, ensemble and SSP.

References: ShearFrame (the exact zero-order-hold solution) on the same published matrices; the
FMU backend against the direct one (the same physics through FMI); the nonlinear criteria from
the recorded histories (cosim.nonlinear_criteria, tested on hand-checked histories) against the
run's summary, which is made from peaks and streamed chunks.
"""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("openseespy.opensees")

import cosim  # noqa: E402
from cosim.studies import ensemble  # noqa: E402
from cosim.studies import experiments as ex  # noqa: E402
from cosim import nonlinear_criteria as nc  # noqa: E402
from cosim.scenarios import scenario as sc  # noqa: E402

DATA = Path(cosim.__file__).parent / "data" / "opensees"


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def scenario_file(tmp_path, structure: str, simulation: str = "") -> Path:
    return write(tmp_path / "s.toml", f"[simulation]\n{simulation}\n[structure]\n{structure}\n")


@pytest.mark.parametrize("structure, simulation, expected", [
    ('opensees_script = "frame.txt"', "", "expected an openseespy script, a .py file"),
    ('opensees_script = "missing.py"', "", "no such file"),
    ('opensees_script = "raises.py"', "", "line 2: the script raised ValueError: boom"),
    ('opensees_script = "nofloors.py"', "", "defines no FLOOR_NODES"),
    ('opensees_script = "nodamper.py"', "", "DAMPER_NODES[1]: node 99 does not exist"),
    (f'stories = 2\nopensees_script = "{DATA / "dyke1996_elastic.py"}"', "", "FLOOR_NODES has 3 floors; this "
     "structure has N = 2"),
    (f'opensees_script = "{DATA / "dyke1996_elastic.py"}"', 'backend = "compiled"', "runs on backend 'fmu' or "
     "'direct', not 'compiled'"),
    (f'opensees_script = "{DATA / "dyke1996_elastic.py"}"\nmasses_kg = [1.0, 1.0, 1.0]', "",
     "give it one way"),
    (f'opensees_script = "{DATA / "dyke1996_elastic.py"}"\nopensees_substeps = 0', "", "must be an integer >= 1"),
    ("opensees_substeps = 2", "", "goes with opensees_script"),
])
def test_a_bad_opensees_scenario_is_one_line_naming_file_key_and_rule(tmp_path, structure, simulation, expected):
    write(tmp_path / "frame.txt", "")
    write(tmp_path / "raises.py", "import openseespy.opensees as ops\nraise ValueError('boom')\n")
    write(tmp_path / "nofloors.py", "import openseespy.opensees as ops\nops.model('basic', '-ndm', 1, '-ndf', 1)\n")
    write(tmp_path / "nodamper.py", (DATA / "dyke1996_elastic.py").read_text(encoding="utf-8")
          + "\nDAMPER_NODES = {1: (None, 99)}\n")
    path = scenario_file(tmp_path, structure, simulation)
    with pytest.raises(sc.ScenarioError) as info:
        sc.load(path)
    text = str(info.value)
    assert "\n" not in text and str(path) in text and "[structure]" in text and expected in text
    if "opensees_script" in structure:
        assert "opensees_script" in text or "opensees_substeps" in text or "one way" in text


def test_the_script_is_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "models").mkdir()
    write(tmp_path / "models" / "frame.py", (DATA / "dyke1996_elastic.py").read_text(encoding="utf-8"))
    s = sc.load(scenario_file(tmp_path, 'opensees_script = "models/frame.py"'))
    assert sc.opensees_script_path(s) == (tmp_path / "models" / "frame.py").resolve()
    assert ex.instances(s)["structure"] == "OpenSeesStructure"
    # the controllers' nominal model is the script's floor model: here the published matrices
    np.testing.assert_array_equal(sc.structure_matrices(s).K, sc.structure_matrices(sc.Scenario()).K)


@pytest.mark.parametrize("structure, key, expected", [
    ('opensees_parameters = {yield_drift = 0.001}', "opensees_parameters.yield_drift",
     "a name the script dyke1996_bilinear.py reads (post_yield_ratio, yield_drift_m)"),
    ('opensees_parameters = {yield_drift_m = "a"}', "opensees_parameters.yield_drift_m",
     "expected a finite number or a non-empty list of finite numbers"),
    ('opensees_parameters = {yield_drift_m = []}', "opensees_parameters.yield_drift_m", "a non-empty list"),
    ('opensees_parameters = 2.0', "opensees_parameters", "expected a table"),
    ('opensees_parameters = {yield_drift_m = [0.001, 0.001]}', "opensees_script",
     "YIELD_DRIFT_M = (0.001, 0.001): must be 3 finite values > 0"),
])
def test_bad_opensees_parameters_are_one_line_naming_file_key_value_and_rule(tmp_path, structure, key, expected):
    path = scenario_file(tmp_path, f'opensees_script = "{DATA / "dyke1996_bilinear.py"}"\n{structure}')
    with pytest.raises(sc.ScenarioError) as info:
        sc.load(path)
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"{path} [structure]: {key}") and expected in text


def test_opensees_parameters_go_with_a_script(tmp_path):
    path = scenario_file(tmp_path, "[structure.opensees_parameters]\nyield_drift_m = 0.001")
    with pytest.raises(sc.ScenarioError, match=r"\[structure\]: opensees_parameters = \{'yield_drift_m': 0.001\}: "
                       "goes with opensees_script"):
        sc.load(path)


def test_the_nominal_model_is_the_scripts_with_the_scenarios_parameters(tmp_path):
    # a copy of the elastic Dyke frame whose floor mass is a parameter: the controllers' nominal
    # model (the script's floor model) must be the published matrices with M scaled, C and K kept
    text = (DATA / "dyke1996_elastic.py").read_text(encoding="utf-8")
    assert "\nMASS_KG = 98.3\n" in text
    write(tmp_path / "frame.py", text.replace("\nMASS_KG = 98.3\n", '\nMASS_KG = PARAMETERS.get("mass_kg", 98.3)\n'))
    s = sc.load(scenario_file(tmp_path, 'opensees_script = "frame.py"\nopensees_parameters = {mass_kg = 196.6}'))
    assert s.structure.opensees_parameters == {"mass_kg": 196.6}
    m, published = sc.structure_matrices(s), sc.structure_matrices(sc.Scenario())
    np.testing.assert_array_equal(m.M, 2 * published.M)
    np.testing.assert_array_equal(m.K, published.K)
    from fmus.structure import shear_frame_fmu

    want = shear_frame_fmu.matrix_parameters(m)
    controller = ex.instance_parameters(s)["controller"]
    assert {k: controller[f"nominal.{k}"] for k in want} == want


def bilinear_with(yield_drift_m, tmp_path):
    """The bilinear Dyke frame given ``yield_drift_m`` two ways: as a parameter of the shipped
    script, and as a copy of the script with that value as its default (the independent reference)."""
    text = (DATA / "dyke1996_bilinear.py").read_text(encoding="utf-8")
    default = "(6.7e-3, 3.8e-3, 2.4e-3)"
    assert text.count(default) == 1
    write(tmp_path / "fixed.py", text.replace(default, repr(tuple(yield_drift_m))))
    changes = dict(simulation={"duration_s": 1.5}, damper={"stories": (1, 3)})
    base = shipped("opensees_nonlinear", **changes)
    given = sc.validate(base.replace(structure={"opensees_parameters": {"yield_drift_m": tuple(yield_drift_m)}}))
    fixed = sc.validate(base.replace(structure={"opensees_script": str(tmp_path / "fixed.py")}))
    return base, given, fixed


def test_the_parameters_reach_the_script_on_the_direct_and_the_fmu_backends(tmp_path):
    dy = (1.5e-3, 1.2e-3, 0.4e-3)  # below the controlled frame's peak drifts (2.1, 1.9, 0.54 mm): it yields
    base, given, fixed = bilinear_with(dy, tmp_path)
    names = ("structure.absolute_acceleration[3]", "structure.drift[1]", "damper_1.force")
    runs = {}
    for label, s, backend in (("base", base, "direct"), ("given", given, "direct"), ("fixed", fixed, "direct"),
                              ("given-fmu", given, "fmu")):
        if backend == "fmu":
            with ex.fmu_folder(3) as paths:
                runs[label] = ex.run_scenario(s, paths)
        else:
            runs[label] = ex.run_scenario(s.replace(simulation={"backend": backend}), {})
    for name in names:  # the parameter is the script's value, on both backends
        want = np.asarray(runs["fixed"][0][name])
        np.testing.assert_array_equal(np.asarray(runs["given"][0][name]), want)
        np.testing.assert_array_equal(np.asarray(runs["given-fmu"][0][name]), want)
    assert runs["given-fmu"][0].info["backend"] == "fmu"
    # and it changes the response: the frame yields earlier
    assert np.max(np.abs(np.asarray(runs["given"][0]["structure.drift[1]"])
                         - np.asarray(runs["base"][0]["structure.drift[1]"]))) > 1e-4
    summary = ex.run_summary(given, runs["given"][1])
    assert summary["yield_drift_m"] == list(dy)  # the script's YIELD_DRIFT_M in the run's metrics
    np.testing.assert_allclose(summary["peak_ductility"], nc.ductility(runs["given"][1].drift_m, np.array(dy)),
                               rtol=1e-15)


def shipped(name, **changes):
    s = sc.load(name)
    return sc.validate(s.replace(**changes), name) if changes else s


def accel_stats(resp):
    a = resp.abs_accel_m_per_s2
    return np.max(np.abs(a), axis=0), np.sqrt(np.mean(a ** 2, axis=0))


def test_opensees_elastic_against_shearframe_within_one_percent():
    # the bar: every floor's peak and RMS absolute acceleration within 1 % of the exact
    # ZOH solution of the same building (the difference is Newmark's: a period error of
    # (omega h)^2 / 12 and a held load integrated to second order; docs/opensees.md)
    _, os_resp = ex.run_scenario(shipped("opensees_elastic", simulation={"backend": "direct"}), {})
    _, sf_resp = ex.run_scenario(shipped("default", simulation={"backend": "direct"}), {})
    (op, orms), (sp, srms) = accel_stats(os_resp), accel_stats(sf_resp)
    assert np.max(np.abs(op / sp - 1)) < 0.01 and np.max(np.abs(orms / srms - 1)) < 0.01


def test_the_fmu_backend_runs_the_same_physics_as_the_direct_one():
    s = shipped("opensees_elastic", simulation={"duration_s": 0.5})
    with ex.fmu_folder(3) as paths:
        fmu, _ = ex.run_scenario(s, paths)
    direct, _ = ex.run_scenario(s.replace(simulation={"backend": "direct"}), {})
    assert fmu.info["backend"] == "fmu" and direct.info["backend"] == "direct"
    for name in ("structure.absolute_acceleration[3]", "structure.drift[1]", "damper.force"):
        np.testing.assert_array_equal(np.asarray(fmu[name]), np.asarray(direct[name]))


@pytest.fixture(scope="module")
def uncontrolled_nonlinear():
    s = shipped("opensees_nonlinear", simulation={"backend": "direct"}, damper={"enabled": False})
    result, resp = ex.run_scenario(s, {})
    return s, result, resp


def test_opensees_nonlinear_yields_uncontrolled_and_its_summary_says_so(uncontrolled_nonlinear):
    s, _, resp = uncontrolled_nonlinear
    summary = ex.run_summary(s, resp)
    dy = np.array([6.7e-3, 3.8e-3, 2.4e-3])  # the script's YIELD_DRIFT_M (dyke1996_bilinear.py)
    assert summary["yield_drift_m"] == pytest.approx(dy.tolist(), rel=0, abs=0)
    # the summary (from its peaks) against the criteria module on the histories
    np.testing.assert_allclose(summary["peak_ductility"], nc.ductility(resp.drift_m, dy), rtol=1e-15)
    np.testing.assert_allclose(summary["normed_ductility"], nc.normed_ductility(resp.time_s, resp.drift_m, dy),
                               rtol=1e-12)
    np.testing.assert_allclose(summary["residual_drift_m"],
                               nc.residual_drift(resp.time_s, resp.drift_m, ex.RESIDUAL_WINDOW_S), rtol=1e-15)
    assert min(summary["peak_ductility"]) > 1.0  # every story yields under the record x2 (the must-show)
    assert summary["plastic_connections"] == nc.plastic_connections(resp.drift_m, dy) == 3


def test_the_streamed_summary_equals_the_in_memory_one(uncontrolled_nonlinear, tmp_path):
    # mr-cosim run summarises chunk by chunk and keeps only the last 2 s of drifts: small chunks
    # make the residual drift's window span many of them
    s, _, resp = uncontrolled_nonlinear
    _, streamed = ex.run_scenario_to_file(s, {}, tmp_path / "r.arrow", chunk_rows=700)
    whole = ex.run_summary(s, resp)
    for key in ("residual_drift_m", "peak_ductility", "plastic_connections"):
        np.testing.assert_allclose(streamed[key], whole[key], rtol=1e-12, atol=1e-18)


def test_compare_shows_drift_residual_drift_and_ductility_for_every_strategy(tmp_path):
    base = shipped("opensees_nonlinear", simulation={"backend": "direct", "duration_s": 2.5})
    cases = [c for c in ex.COMPARE_CASES if c[0] in ("uncontrolled", "passive-vmax", "clipped-optimal", "adaptive")]
    report = ex.compare(base, tmp_path, {}, cases=cases, motions=("El Centro",))
    header = report["table"].splitlines()[0]
    for column in ("peak drift [mm]", "residual drift [mm]", "peak ductility", "plastic stories", "J7", "J9", "J10"):
        assert column in header
    by_key = {c.key: c for c in report["cases"]}
    unc = by_key["uncontrolled"]
    for c in report["cases"]:
        want = nc.nonlinear_criteria(c.response.time_s, c.response.drift_m, unc.response.drift_m,
                                     c.summary["yield_drift_m"])
        assert c.criteria["J7"] == pytest.approx(want["J7"], rel=1e-14)
        assert c.criteria["J10"] == pytest.approx(want["J10"], rel=1e-14)
        # J7 from the summaries: the largest peak ductility over the uncontrolled one's
        assert c.criteria["J7"] == pytest.approx(max(c.summary["peak_ductility"])
                                                 / max(unc.summary["peak_ductility"]), rel=1e-14)


def test_a_linear_building_has_no_nonlinear_entries():
    s = sc.Scenario()
    assert ex.nonlinear_summary(s, {}, [0.0, 1.0], [[0.0] * 3] * 2) == {}


def test_an_ensemble_of_an_opensees_scenario_runs_on_the_direct_backend(tmp_path):
    spec_text = ('samples = 1\nstrategies = ["uncontrolled", "passive-vmax"]\nscenario = "opensees_nonlinear"\n'
                 'duration_s = 0.5\n[damper.scatter]\nc0a = 0.2\n')
    spec = ensemble.load_spec(write(tmp_path / "e.toml", spec_text))
    assert spec.resolved_backend() == "direct"
    row = ensemble.run_sample(spec, 0, {})
    assert set(row["results"]) == {"uncontrolled", "passive-vmax"}
    with pytest.raises(ensemble.EnsembleError, match="OpenSees model"):
        ensemble.load_spec(write(tmp_path / "bad.toml", spec_text + "[structure]\nmasses = 0.1\n"))
    with pytest.raises(ensemble.EnsembleError, match="not 'compiled'"):  # refused before any work
        ensemble.load_spec(write(tmp_path / "compiled.toml", 'backend = "compiled"\n' + spec_text))


@pytest.mark.slow
def test_the_ssp_carries_the_script_and_libcosim_runs_it_as_our_jacobi_master(tmp_path):
    pytest.importorskip("libcosimpy")
    import zipfile

    from cosim.builds import ssp

    s = shipped("opensees_elastic", simulation={"duration_s": 0.5, "order": "jacobi"})
    with ex.fmu_folder(3) as paths:
        path = ssp.export_scenario_ssp(tmp_path / "os.ssp", paths, s)
        with zipfile.ZipFile(path) as z:
            assert "resources/OpenSeesStructure.fmu" in z.namelist()
        names = ["structure.absolute_acceleration[1]", "structure.drift[3]", "damper.force"]
        theirs = ssp.run_libcosim_isolated(path, names)
        ours, _ = ex.run_scenario(s, paths)
    for name in names:
        a, b = np.asarray(theirs[name]), np.asarray(ours[name])[1:len(theirs[name]) + 1]
        # libcosim's integer-nanosecond clock differs from k h in the last bits (cosim/builds/ssp.py)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.max(np.abs(b)))


@pytest.mark.slow
def test_every_strategy_runs_on_the_asce_frame(tmp_path):
    # the shipped asce3_nonlinear's first second, every case of compare (the controllers' nominal
    # model is the frame's linear floor model: every strategy must accept it)
    base = shipped("asce3_nonlinear", simulation={"backend": "direct", "duration_s": 1.0})
    report = ex.compare(base, tmp_path, {}, motions=("El Centro",))
    assert [c.key for c in report["cases"]] == [key for key, _, _ in ex.COMPARE_CASES]
    for c in report["cases"]:
        assert c.result.time[-1] == pytest.approx(1.0, abs=1e-12)
        assert np.all(np.isfinite(c.response.abs_accel_m_per_s2)) and "residual_drift_m" in c.summary


def opensees_base(tmp_path, parameters='yield_drift_m = [6.7e-3, 3.8e-3, 2.4e-3]') -> Path:
    """A short copy of opensees_nonlinear (1.2 s: the record x2's largest drifts are in it) whose
    [structure.opensees_parameters] give the nominal yield drifts (the script's own defaults)."""
    text = (Path(cosim.__file__).parent / "data" / "scenarios" / "opensees_nonlinear.toml").read_text(encoding="utf-8")
    text = text.replace('"../opensees/dyke1996_bilinear.py"', repr(str(DATA / "dyke1996_bilinear.py")))
    text = text.replace("duration_s = 9.236", "duration_s = 1.2")
    return write(tmp_path / "base.toml", f"{text}\n[structure.opensees_parameters]\n{parameters}\n")


def test_an_ensemble_scatters_the_scripts_parameters_and_its_rows_are_single_runs(tmp_path):
    from cosim import metrics

    opensees_base(tmp_path)
    spec = ensemble.load_spec(write(tmp_path / "e.toml", (
        'samples = 2\nseed = 7\nstrategies = ["uncontrolled", "passive-vmax"]\nscenario = "base.toml"\n'
        "duration_s = 1.2\n[structure]\ndistribution = \"uniform\"\n[structure.opensees_parameters]\n"
        'yield_drift_m = 0.5\n[[motion]]\nlabel = "El Centro x2"\nsource = "elcentro"\namplitude_scale = 2.0\n')))
    assert spec.resolved_backend() == "direct" and spec.opensees_scatter == (("yield_drift_m", 0.5),)
    nominal = np.array([6.7e-3, 3.8e-3, 2.4e-3])
    drawn = []
    for i in range(2):
        row = ensemble.run_sample(spec, i, {})
        dy = np.array(row["parameters"]["structure.opensees_parameters.yield_drift_m"])
        factor = dy[0] / nominal[0]
        # one factor of the uniform scatter, 1 +- 0.5, on every story's value
        assert 0.5 < factor < 1.5 and np.allclose(dy / nominal, factor, rtol=1e-15, atol=0)
        drawn.append(dy)
        # the row is a single run of a scenario with those parameters and the drawn motion level
        level = row["parameters"]["motion.amplitude_scale"]
        single = sc.load(tmp_path / "base.toml")
        single = sc.validate(single.replace(structure={"opensees_parameters": {"yield_drift_m": tuple(dy)}},
                                            ground_motion={"amplitude_scale": level}, simulation={"backend": "direct"}))
        cases = {key: changes for key, _, changes in ex.COMPARE_CASES}
        for key in ("uncontrolled", "passive-vmax"):
            _, resp = ex.run_scenario(ex.case_scenario(single, cases[key]), {})
            want = metrics.summary(resp)
            for name in ("peak_drift_m", "peak_abs_accel_m_per_s2", "rms_abs_accel_m_per_s2"):
                np.testing.assert_array_equal(row["results"][key][name], want[name], err_msg=f"{i} {key} {name}")
    assert not np.array_equal(drawn[0], drawn[1])


@pytest.mark.parametrize("scenario, table, expected", [
    ("base.toml", "post_yield_ratio = 0.1", "opensees_parameters.post_yield_ratio = 0.1: the base scenario "
     "'base.toml' gives no post_yield_ratio (its [structure.opensees_parameters] has ['yield_drift_m'])"),
    ("base.toml", "yield_drift_m = 1.5", "opensees_parameters.yield_drift_m = 1.5: must be in [0, 1) for a uniform scatter"),
    ("default", "yield_drift_m = 0.1", "scatters an OpenSees script's parameters; scenario = 'default' is not an "
     "OpenSees model"),
])
def test_a_bad_opensees_parameter_scatter_is_one_line(tmp_path, scenario, table, expected):
    opensees_base(tmp_path)
    path = write(tmp_path / "e.toml", f'samples = 1\nscenario = "{scenario}"\n[structure.opensees_parameters]\n{table}\n')
    with pytest.raises(ensemble.EnsembleError) as info:
        ensemble.load_spec(path)
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"{path} [structure]: ") and expected in text
