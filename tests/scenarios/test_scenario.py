"""Scenario files: defaults, strict checking with messages naming the key, ground motions."""

import math

import numpy as np

import pytest

from cosim.scenarios import ground_motions as gm
from cosim.scenarios import scenario as sc


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_empty_file_is_the_default_benchmark(tmp_path):
    s = sc.load(write(tmp_path, ""))
    assert s.simulation.step_s == 1e-3 and s.simulation.order == "gauss-seidel"
    assert s.structure.stories == 3 and s.damper.preset == "spencer1997"
    assert s.controller.strategy == "adaptive"
    motion = sc.ground_motion(s)
    record = gm.elcentro("chopra")
    assert motion.dt_s == pytest.approx(record.dt_s * 0.2, rel=1e-15)  # compressed five times
    assert motion.pga_m_per_s2 == record.pga_m_per_s2


def test_full_file_round_trip(tmp_path):
    s = sc.load(write(tmp_path, """
name = "lugre plant"
[simulation]
step_s = 0.0005
duration_s = 2.0
order = "jacobi"
decimation = 2
outputs = ["structure.absolute_acceleration[1]"]
[structure]
stories = 3
masses_kg = [100.0, 100.0, 100.0]
stiffnesses_N_per_m = [5e5, 6e5, 6e5]
damping_N_s_per_m = [100, 50, 50]
[damper]
preset = "lugre_fit_spencer"
[damper.parameters]
"lugre.a0" = 500.0
[controller]
strategy = "passive"
passive_voltage_V = 0.5
[ground_motion]
source = "band-limited"
duration_s = 3.0
seed = 7
"""))
    assert s.name == "lugre plant" and s.simulation.order == "jacobi"
    params = sc.fmu_parameters(s)
    # the shear frame written as the structure FMU's matrices (story 1 + story 2 on the diagonal)
    assert params["structure"]["mass_matrix[1,1]"] == 100.0 and params["structure"]["mass_matrix[1,2]"] == 0.0
    assert params["structure"]["stiffness_matrix[1,1]"] == 11e5 and params["structure"]["stiffness_matrix[2,3]"] == -6e5
    assert params["structure"]["damping_matrix[3,3]"] == 50.0
    assert params["damper"]["model"] == 1 and params["damper"]["lugre.a0"] == 500.0
    assert params["controller"]["strategy"] == 1 and params["controller"]["passive_voltage"] == 0.5
    motion = sc.ground_motion(s)
    assert motion.duration_s == pytest.approx(3.0, abs=1e-3)
    assert math.isclose(float((motion.accel_m_per_s2 ** 2).mean()) ** 0.5, 1.0, rel_tol=1e-9)


@pytest.mark.parametrize("text, words", [
    ("[simulaton]\nstep_s = 0.001", ["unknown section", "simulaton"]),
    ("[simulation]\nstep = 0.001", ["[simulation]", "unknown key 'step'"]),
    ("[simulation]\nstep_s = '1ms'", ["step_s", "'1ms'", "expected a number"]),
    ("[simulation]\nstep_s = -0.001", ["step_s", "-0.001", "> 0"]),
    ("[simulation]\norder = 'parallel'", ["order", "parallel", "gauss-seidel"]),
    ("[structure]\nstories = 3\nmasses_kg = [1.0, 2.0]", ["masses_kg", "3 values"]),
    ("[structure]\nmasses_kg = [1.0, -2.0, 3.0]", ["masses_kg[2]", "-2.0", "> 0"]),
    ("[damper]\npreset = 'spencer'", ["preset", "spencer1997"]),
    ("[controller]\nstrategy = 'lqr'", ["strategy", "'lqr'", "clipped-optimal"]),
    ("[controller.parameters]\n'reference.zeta' = 'x'", ["parameters.reference.zeta", "finite number"]),
    ("[ground_motion]\nsource = 'at2'", ["path", "a file is needed"]),
    ("[ground_motion]\nf_low_hz = 40.0\nf_high_hz = 30.0", ["f_high_hz", "f_low_hz"]),
    ("[simulation\nstep_s = 1", ["not valid TOML"]),
])
def test_bad_files_name_the_key(tmp_path, text, words):
    p = write(tmp_path, text)
    with pytest.raises(sc.ScenarioError) as err:
        sc.load(p)
    msg = str(err.value)
    assert str(p) in msg
    for w in words:
        assert w in msg, msg


def test_missing_file(tmp_path):
    with pytest.raises(sc.ScenarioError, match="no such scenario file"):
        sc.load(tmp_path / "nope.toml")


def test_unknown_fmu_parameter_is_an_error(tmp_path):
    s = sc.load(write(tmp_path, "[controller.parameters]\n'zeta' = 0.4"))
    with pytest.raises(sc.ScenarioError, match="did you mean 'reference.zeta'"):
        sc.check_parameter_names(s, {"controller": {"reference.zeta", "reference.omega"}, "damper": set()})


def test_at2_path_relative_to_the_scenario(tmp_path):
    import shutil
    from importlib import resources

    src = resources.files("cosim") / "data" / "ground_motions" / "RSN6_IMPVALL.I_I-ELC180-hor1.AT2"
    with resources.as_file(src) as f:
        shutil.copy(f, tmp_path / "rec.AT2")
    s = sc.load(write(tmp_path, "[ground_motion]\nsource = 'at2'\npath = 'rec.AT2'\ntime_scale = 1.0"))
    assert sc.ground_motion(s).n_samples == 5372


@pytest.mark.parametrize("name", sorted(sc.shipped_scenarios()))
def test_shipped_scenarios_load_and_run(name, fmu_paths):
    """Every shipped scenario is valid and runs (0.3 s of it, through the FMUs)."""
    from cosim.studies import experiments

    s = sc.load(name)
    assert s.name == name
    short = s.replace(simulation={"duration_s": 0.3, "backend": "fmu"})
    if s.structure.stories == 3:
        result, response = experiments.run_scenario(short, fmu_paths)
    else:  # FMUs built for its number of floors
        with experiments.fmu_folder(s.structure.stories) as paths:
            result, response = experiments.run_scenario(short, paths)
    assert result.time[-1] == pytest.approx(0.3, abs=1e-12)
    assert response is not None and np.all(np.isfinite(response.abs_accel_m_per_s2))


def _selects_jacobi(result):
    assert result.info["order"] == "jacobi" and result.info["sampled"] == []


def _selects_lugre(result):
    from fmus.damper import mr_damper_fmu, mr_damper_models

    damper = result.info["parameters"]["damper"]
    assert damper["model"] == mr_damper_fmu.MODEL_LUGRE
    fit = mr_damper_models.params_to_dict(mr_damper_models.PRESETS["lugre_fit_spencer"])
    assert {n: damper[n] for n, _, _, _ in mr_damper_fmu.LUGRE_PARAMETERS} == {
        n: fit[f] for n, f, _, _ in mr_damper_fmu.LUGRE_PARAMETERS}


def _selects_peer_record(result):
    record = gm.elcentro("peer").scaled(time_scale=0.2)
    assert result.info["ground"]["name"] == record.name and "PEER" in record.name
    # the master samples exactly this record on its grid (not Chopra's digitisation)
    assert np.array_equal(result["ground.acceleration"], record.at(result.time))
    assert not np.array_equal(result["ground.acceleration"], gm.elcentro("chopra").scaled(time_scale=0.2).at(result.time))
    assert result.info["parameters"]["controller"]["strategy"] == sc.STRATEGIES["clipped-optimal"]


#: What each named shipped scenario selects, checked on its run (not only that it runs).
SELECTS = {"jacobi": _selects_jacobi, "lugre_plant": _selects_lugre, "peer_record": _selects_peer_record}


@pytest.mark.parametrize("name", sorted(SELECTS))
def test_shipped_scenario_runs_what_it_names(name, fmu_paths):
    """``jacobi`` runs the Jacobi order, ``lugre_plant`` the LuGre plant (the fitted preset),
    ``peer_record`` the PEER El Centro record under clipped-optimal control (0.3 s, FMUs)."""
    from cosim.studies import experiments

    assert set(SELECTS) <= set(sc.shipped_scenarios())
    short = sc.load(name).replace(simulation={"duration_s": 0.3})
    result, _ = experiments.run_scenario(short, fmu_paths)
    SELECTS[name](result)


def test_default_file_equals_the_built_in_default():
    assert sc.load("default").to_dict() == sc.Scenario(name="default").to_dict()


# -- the building: shear frame, matrices, matrices file, Rayleigh damping (issue 23) ----------------
BRACED_K = [[16e5, -6.84e5, -2e5], [-6.84e5, 13.7e5, -6.84e5], [-2e5, -6.84e5, 8.84e5]]
M3 = [[98.3, 0.0, 0.0], [0.0, 98.3, 0.0], [0.0, 0.0, 98.3]]
C3 = [[175.0, -50.0, 0.0], [-50.0, 100.0, -50.0], [0.0, -50.0, 50.0]]


def _toml_matrix(a):
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in a) + "]"


def _matrix_lines(m=M3, k=BRACED_K, c=C3):
    lines = [f"mass_matrix_kg = {_toml_matrix(m)}", f"stiffness_matrix_N_per_m = {_toml_matrix(k)}"]
    if c is not None:
        lines.append(f"damping_matrix_N_s_per_m = {_toml_matrix(c)}")
    return "\n".join(lines)


def test_default_building_is_the_published_dyke_matrices():
    from fmus.structure import shear_frame_models as sfm

    b = sc.structure_matrices(sc.Scenario())
    np.testing.assert_array_equal(b.K, sfm.dyke1996_published().K)
    assert b.K[1, 1] == 13.7e5
    assert sc.fmu_parameters(sc.Scenario())["structure"] == {}  # the FMU's own default


def test_matrices_in_the_scenario_reach_the_structure_fmu(tmp_path):
    s = sc.load(write(tmp_path, f"[structure]\nstories = 3\n{_matrix_lines()}\n"))
    p = sc.fmu_parameters(s)["structure"]
    assert p["stiffness_matrix[1,3]"] == -2e5 and p["stiffness_matrix[3,1]"] == -2e5
    assert p["damping_matrix[1,1]"] == 175.0 and p["mass_matrix[2,2]"] == 98.3
    assert len(p) == 27


@pytest.mark.parametrize("suffix", [".toml", ".npz"])
def test_matrices_file_relative_to_the_scenario(tmp_path, suffix):
    sub = tmp_path / "model"
    sub.mkdir()
    if suffix == ".toml":
        (sub / "building.toml").write_text(f"[structure]\n{_matrix_lines(c=None)}\n", encoding="utf-8")
    else:
        np.savez(sub / "building.npz", M=np.array(M3), K=np.array(BRACED_K))
    s = sc.load(write(tmp_path, f"[structure]\nstories = 3\nmatrices_file = 'model/building{suffix}'\n"
                                "rayleigh_damping_ratio = 0.02\nrayleigh_modes = [1, 3]\n"))
    b = sc.structure_matrices(s)
    np.testing.assert_array_equal(b.K, np.array(BRACED_K))
    # Rayleigh: C = a0 M + a1 K with the ratio in modes 1 and 3 (checked on the damped modes of the state matrix)
    from fmus.structure import shear_frame_models as sfm

    lam = np.linalg.eigvals(sfm.state_space(b)[0])
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    zeta = -lam.real / np.abs(lam)
    assert zeta[0] == pytest.approx(0.02, rel=1e-9) and zeta[2] == pytest.approx(0.02, rel=1e-9)
    assert sc.fmu_parameters(s)["structure"]["damping_matrix[1,3]"] == pytest.approx(b.C[0, 2], rel=0)


def test_npz_with_its_damping_matrix(tmp_path):
    np.savez(tmp_path / "b.npz", M=np.array(M3), K=np.array(BRACED_K), C=np.array(C3))
    s = sc.load(write(tmp_path, "[structure]\nmatrices_file = 'b.npz'\n"))
    np.testing.assert_array_equal(sc.structure_matrices(s).C, np.array(C3))


def test_damper_stories_and_story_parameters_parse(tmp_path):
    s = sc.load(write(tmp_path, "[structure]\nstories = 5\n[damper]\nstories = [1, 3]\n"
                                "[damper.story_parameters.\"3\"]\n\"boucwen.c0a\" = 2000.0\n"
                                "[controller.story_parameters.\"1\"]\n\"reference.zeta\" = 0.5\n"))
    assert s.damper.stories == (1, 3)
    assert s.damper.story_parameters == {"3": {"boucwen.c0a": 2000.0}}
    assert s.controller.story_parameters == {"1": {"reference.zeta": 0.5}}
    # each story's instances get the common parameters with the story's own on top, and each
    # controller its story, the system's damper stories and the building as its nominal model
    from cosim.studies import experiments

    p = experiments.instance_parameters(s)
    assert p["damper_3"]["boucwen.c0a"] == 2000.0 and sc.fmu_parameters(s)["damper"]["boucwen.c0a"] == 2100.0
    assert p["damper_1"].get("boucwen.c0a", 2100.0) == 2100.0
    assert p["controller_1"]["reference.zeta"] == 0.5 and "reference.zeta" not in p["controller_3"]
    assert (p["controller_1"]["damper_story"], p["controller_3"]["damper_story"]) == (1, 3)
    assert [p["controller_3"][f"system.damper[{i}]"] for i in range(1, 6)] == [1, 0, 1, 0, 0]
    # the default building of 5 floors: no matrices written, the FMUs' defaults, the same building
    from fmus.controller import mr_controller_fmu
    from fmus.structure import shear_frame_fmu

    assert p["structure"] == {} and not any(k.startswith("nominal.") for k in p["controller_3"])
    ctl = {v.name: v.start for v in mr_controller_fmu.variable_table(5)}
    frame = {v.name: v.start for v in shear_frame_fmu.variable_table(5) if v.causality == "parameter"}
    assert {k: ctl[f"nominal.{k}"] for k in frame} == frame


def test_story_parameters_of_the_one_damper_override_the_common_ones(tmp_path):
    s = sc.load(write(tmp_path, "[damper.parameters]\n\"boucwen.c0a\" = 2100.0\n\"boucwen.c0b\" = 300.0\n"
                                "[damper.story_parameters.\"1\"]\n\"boucwen.c0a\" = 2000.0\n"))
    from cosim.studies import experiments

    p = experiments.instance_parameters(s)["damper"]
    assert p["boucwen.c0a"] == 2000.0 and p["boucwen.c0b"] == 300.0
    with pytest.raises(sc.ScenarioError, match=r'\[damper.story_parameters."1"\]: unknown parameter \'c0a\''):
        sc.check_parameter_names(sc.load(write(tmp_path, "[damper.story_parameters.\"1\"]\nc0a = 1.0\n", "t.toml")),
                                 {"damper": {"boucwen.c0a"}, "controller": set()})


def _bad_building_cases():
    non_symmetric = [row[:] for row in BRACED_K]
    non_symmetric[0][2] = -1e5
    k_indefinite = [row[:] for row in BRACED_K]
    k_indefinite[2][2] = -1e5
    m_indefinite = [[98.3, 200.0, 0.0], [200.0, 98.3, 0.0], [0.0, 0.0, 98.3]]
    return [
        ("non-square", "[structure]\n" + _matrix_lines(k=[[1e5, 0.0], [0.0, 1e5, 0.0], [0.0, 0.0, 1e5]]),
         ["[structure]", "stiffness_matrix_N_per_m[1]", "expected 3 numbers"]),
        ("wrong-size", "[structure]\nstories = 3\n" + _matrix_lines(m=[[98.3, 0.0], [0.0, 98.3]]),
         ["mass_matrix_kg", "2 x 2", "must be 3 x 3 (stories = 3)"]),
        ("non-symmetric", "[structure]\n" + _matrix_lines(k=non_symmetric),
         ["stiffness_matrix_N_per_m[1,3] = -100000.0 N/m", "must equal stiffness_matrix_N_per_m[3,1] = -200000.0 N/m",
          "symmetric"]),
        ("m-not-positive-definite", "[structure]\n" + _matrix_lines(m=m_indefinite),
         ["mass_matrix_kg: eigenvalue 1 of 3 = -101.7", "must be > 0", "positive definite"]),
        ("k-not-semi-definite", "[structure]\n" + _matrix_lines(k=k_indefinite),
         ["stiffness_matrix_N_per_m: eigenvalue 1 of 3 = -", "must be >= 0", "positive semi-definite"]),
        ("missing-file", "[structure]\nmatrices_file = 'nope.npz'", ["matrices_file", "'nope.npz'", "no such file"]),
        ("two-ways", "[structure]\nmasses_kg = [1.0, 1.0, 1.0]\n" + _matrix_lines(),
         ["given by the shear-frame keys and by the matrices", "one way"]),
        ("no-damping", "[structure]\n" + _matrix_lines(c=None),
         ["damping_matrix_N_s_per_m", "Rayleigh damping"]),
        ("story-outside", "[damper]\nstories = [1, 4]", ["[damper]", "stories = [1, 4]", "story 4", "1..3"]),
        ("story-twice", "[damper]\nstories = [2, 2]", ["[damper]", "stories = [2, 2]", "story 2 is listed twice"]),
        ("story-zero", "[damper]\nstories = [0]", ["stories = [0]", "story 0", "1..3"]),
        ("story-parameters-elsewhere", "[damper.story_parameters.\"2\"]\n\"boucwen.c0a\" = 1.0",
         ['story_parameters."2"', "not a damper story", "[1]"]),
        ("rayleigh-mode-twice", "[structure]\n" + _matrix_lines(c=None) + "\nrayleigh_damping_ratio = 0.02\n"
         "rayleigh_modes = [2, 2]", ["rayleigh_modes = [2, 2]", "two distinct mode numbers in 1..3"]),
    ]


@pytest.mark.parametrize("text, words", [c[1:] for c in _bad_building_cases()], ids=[c[0] for c in _bad_building_cases()])
def test_bad_building_names_the_file_key_and_entry(tmp_path, text, words):
    p = write(tmp_path, text)
    with pytest.raises(sc.ScenarioError) as err:
        sc.load(p)
    msg = str(err.value)
    assert str(p) in msg and "\n" not in msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("content, words", [
    ("npz-wrong-arrays", ["holds arrays ['K', 'X']", "expected M and K"]),
    ("npz-wrong-shape", ["b.npz: M: 2 x 2: must be 3 x 3"]),
    ("toml-missing-key", ["b.toml [structure]: stiffness_matrix_N_per_m missing"]),
    ("toml-non-symmetric", ["b.toml: stiffness_matrix_N_per_m[1,2] =", "must equal stiffness_matrix_N_per_m[2,1]"]),
])
def test_bad_matrices_file_names_the_file_and_entry(tmp_path, content, words):
    if content == "npz-wrong-arrays":
        np.savez(tmp_path / "b.npz", K=np.eye(3), X=np.eye(3))
    elif content == "npz-wrong-shape":
        np.savez(tmp_path / "b.npz", M=np.eye(2), K=np.eye(2), C=np.eye(2))
    elif content == "toml-missing-key":
        (tmp_path / "b.toml").write_text(f"[structure]\nmass_matrix_kg = {_toml_matrix(M3)}\n", encoding="utf-8")
    else:
        k = [row[:] for row in BRACED_K]
        k[0][1] = -6e5
        (tmp_path / "b.toml").write_text(f"[structure]\n{_matrix_lines(k=k)}\n", encoding="utf-8")
    name = "b.npz" if content.startswith("npz") else "b.toml"
    p = write(tmp_path, f"[structure]\nmatrices_file = '{name}'\n")
    with pytest.raises(sc.ScenarioError) as err:
        sc.load(p)
    msg = str(err.value)
    assert str(p) in msg and str(tmp_path / name) in msg and "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_mr_cosim_run_on_a_bad_building_writes_nothing(tmp_path, capsys):
    from cosim import cli

    k = [row[:] for row in BRACED_K]
    k[2][2] = -1e5  # K not positive semi-definite
    spec = write(tmp_path, f"[structure]\n{_matrix_lines(k=k)}\n[simulation]\nbackend = 'direct'\n")
    out = tmp_path / "out"
    assert cli.main(["run", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "stiffness_matrix_N_per_m: eigenvalue 1 of 3" in err and str(spec) in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
