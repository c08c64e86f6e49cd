"""Buildings from elsewhere (cosim/buildings): matrices files, the OpenSees export, the shipped buildings.

Each check has an independent reference: the closed-form frequencies of a uniform shear building,
OpenSees' own ``eigen`` on the whole model, the flexibility identity of static condensation, the
frequencies printed by Ohtori et al. (2004), the rebuild of a shipped file.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.buildings import matrices as bm
from cosim.buildings import shipped

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "cosim" / "data"


def ops_or_skip():
    from cosim.buildings import opensees
    try:
        ops = opensees.openseespy()
    except ImportError as exc:
        pytest.skip(str(exc))
    ops.logFile("/dev/null", "-noEcho")  # OpenSees' own chatter (the singular-M solve, eigen's notice)
    return ops


# ---------------------------------------------------------------------------------------- numpy only
def uniform_shear_hz(n, m, k):
    """Closed form: w_r = 2 sqrt(k/m) sin((2r - 1) pi / (2 (2n + 1))), r = 1..n."""
    r = np.arange(1, n + 1)
    return 2.0 * math.sqrt(k / m) * np.sin((2 * r - 1) * math.pi / (2 * (2 * n + 1))) / (2 * math.pi)


def test_shear_building_frequencies_are_the_closed_form():
    M, K = bm.shear_building([3.0] * 7, [5.0e4] * 7)
    # eigh on a 7 x 7 well-conditioned pair: rounding only
    assert np.allclose(bm.natural_frequencies_hz(M, K), uniform_shear_hz(7, 3.0, 5.0e4), rtol=1e-12)


def test_condensed_flexibility_is_the_kept_block_of_the_full_flexibility():
    """Static condensation is exact statically: (K_c)^-1 = (K^-1)_kk (an identity independent of
    the Schur complement formula used)."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(9, 9))
    K = A @ A.T + 9 * np.eye(9)
    keep = [7, 2, 4]
    Kc, _, _ = bm.condense(K, keep)
    assert np.allclose(np.linalg.inv(Kc), np.linalg.inv(K)[np.ix_(keep, keep)], rtol=1e-12, atol=0)


def test_condensation_refuses_a_mechanism():
    K = np.diag([1.0, 2.0, 0.0])
    with pytest.raises(ValueError, match="singular"):
        bm.condense(K, [0, 1])
    with pytest.raises(ValueError, match="distinct"):
        bm.condense(K, [0, 0])


def test_rayleigh_coefficients_give_the_ratio_in_both_modes():
    M, K = bm.shear_building([2.0, 2.0, 1.5, 1.0], [4e4, 3e4, 3e4, 2e4])
    a0, a1 = bm.rayleigh_coefficients(M, K, 0.03, (1, 3))
    zeta = bm.FloorMatrices(M, K, a0 * M + a1 * K).damping_ratios()
    assert zeta[0] == pytest.approx(0.03, rel=1e-12) and zeta[2] == pytest.approx(0.03, rel=1e-12)
    # between the two modes Rayleigh damping is below the ratio (zeta(w) = a0/2w + a1 w/2 is convex)
    assert zeta[1] < 0.03 < zeta[3]


def test_modal_damping_gives_every_mode_its_ratio():
    M, K = bm.shear_building([1.0, 2.0, 3.0], [1e4, 2e4, 3e4])
    assert np.allclose(bm.FloorMatrices(M, K, bm.modal_damping(M, K, 0.05)).damping_ratios(), 0.05, rtol=1e-12)


@pytest.mark.parametrize("suffix", [".npz", ".toml"])
def test_matrices_file_round_trip_is_bit_for_bit(tmp_path, suffix):
    M, K = bm.shear_building([1.0 / 3.0, 2.5], [1e4 / 7.0, 3.3e3])
    C = bm.modal_damping(M, K, 0.02)
    back = bm.read_matrices(bm.write_matrices(tmp_path / f"b{suffix}", M, K, C, header="a building"))
    for a, b in zip((M, K, C), (back.M, back.K, back.C)):
        assert np.array_equal(a, b)


def test_toml_matrices_file_is_the_structure_table_of_the_spec(tmp_path):
    M, K = bm.shear_building([1.0, 1.0], [1e4, 1e4])
    path = bm.write_matrices(tmp_path / "b.toml", M, K, 0.01 * K)
    table = tomllib.loads(path.read_text())
    assert list(table) == ["structure"]
    assert list(table["structure"]) == ["mass_matrix_kg", "stiffness_matrix_N_per_m", "damping_matrix_N_s_per_m"]
    assert table["structure"]["stiffness_matrix_N_per_m"] == K.tolist()


@pytest.mark.parametrize("M, K, C, message", [
    ([[1.0, 0.0]], np.eye(2), np.eye(2), "mass matrix M has shape \\(1, 2\\)"),
    ([[1.0, 0.0], [0.0]], np.eye(2), np.eye(2), "mass matrix M is not a matrix of numbers"),
    (np.eye(2), [[2.0, -1.0], [-1.5, 2.0]], np.eye(2), "stiffness matrix K is not symmetric: K\\[1,2\\] = -1.0, K\\[2,1\\] = -1.5"),
    ([[1.0, 0.0], [0.0, -1.0]], np.eye(2), np.eye(2), "M is not positive definite: its lowest eigenvalue is -1.0"),
    (np.eye(2), [[1.0, 2.0], [2.0, 1.0]], np.eye(2), "K is not positive semi-definite: its lowest eigenvalue is -1.0"),
    (np.eye(2), np.eye(2), np.eye(3), "damping matrix C is 3 x 3; M is 2 x 2"),
    (np.eye(2), [[1.0, np.nan], [np.nan, 1.0]], np.eye(2), "K\\[1,2\\] = nan"),
])
def test_bad_matrices_are_refused_in_one_line(tmp_path, M, K, C, message):
    with pytest.raises(ValueError, match=message) as info:
        bm.write_matrices(tmp_path / "bad.npz", M, K, C)
    assert "\n" not in str(info.value) and str(tmp_path / "bad.npz") in str(info.value)
    assert not (tmp_path / "bad.npz").exists()


def test_bad_matrices_files_are_refused_in_one_line(tmp_path):
    np.savez(tmp_path / "two.npz", M=np.eye(2), K=np.eye(2))
    (tmp_path / "nokey.toml").write_text("[structure]\nmass_matrix_kg = [[1.0]]\n")
    (tmp_path / "b.csv").write_text("1\n")
    for name, message in (("two.npz", "missing array\\(s\\) \\['C'\\]"),
                          ("nokey.toml", "lacks \\['stiffness_matrix_N_per_m', 'damping_matrix_N_s_per_m'\\]"),
                          ("b.csv", "unknown suffix"), ("none.npz", "no such matrices file")):
        with pytest.raises(ValueError, match=message):
            bm.read_matrices(tmp_path / name)


def test_section_properties_reduce_to_a_solid_rectangle():
    """A wide flange whose web is as wide as its flanges, and a box whose walls meet in the middle,
    are the solid rectangle b x d: A = b d, I = b d^3 / 12."""
    from cosim.buildings import frames
    assert np.allclose(frames.wide_flange(0.6, 0.3, 0.3, 0.05), (0.18, 0.3 * 0.6 ** 3 / 12), rtol=1e-14)
    assert np.allclose(frames.box_section(0.3, 0.6, 0.15), (0.18, 0.3 * 0.6 ** 3 / 12), rtol=1e-14)


def test_missing_openseespy_names_the_extra(monkeypatch):
    from cosim.buildings import opensees
    monkeypatch.setitem(sys.modules, "openseespy", None)
    monkeypatch.setitem(sys.modules, "openseespy.opensees", None)
    with pytest.raises(ImportError, match="pip install 'mr-cosim\\[opensees\\]'") as info:
        opensees.openseespy()
    assert "\n" not in str(info.value)


# ---------------------------------------------------------------------------------------- OpenSees
def test_worked_example_of_the_docs_writes_its_building(tmp_path, monkeypatch):
    """The example of docs/buildings.md, run as printed: the file it writes has the frequencies of
    OpenSees' own eigen on the whole model (exact condensation: rounding only), 2 % in modes 1
    and 2, and a K that no shear frame has (floors 1 and 3 coupled)."""
    ops_or_skip()
    from cosim.buildings import opensees
    doc = (ROOT / "docs" / "buildings.md").read_text(encoding="utf-8")
    block = doc.split("<!-- BEGIN example -->")[1].split("<!-- END example -->")[0]
    code = block.split("```python")[1].split("```")[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/buildings.md", "exec"), {"__name__": "example"})
    b = bm.read_matrices(tmp_path / "frame.npz")
    assert np.allclose(b.frequencies_hz(), opensees.model_frequencies_hz(3), rtol=1e-9)
    assert np.allclose(b.damping_ratios()[:2], 0.02, rtol=1e-9)
    assert abs(b.K[0, 2]) > 1e-3 * b.K[0, 0]


def example_frame(beam_I=4.0e-4, column_A=1.2e-2, masses=(2.0e4, 2.0e4, 1.6e4)):
    """The frame of the worked example of docs/buildings.md (built with cosim.buildings.frames):
    three stories of 3.5 m, two bays of 6 m."""
    from cosim.buildings import frames
    column = (column_A, 2.0e-4)
    return frames.plane_frame([0.0, 3.5, 7.0, 10.5], [6.0, 6.0], [[column] * 3] * 3, [(1.0e-2, beam_I)] * 3,
                              list(masses), 2.0e11, supports={0: (1, 1, 1)})


def test_condensed_frame_has_the_frequencies_of_opensees_eigen_on_the_whole_model():
    ops_or_skip()
    from cosim.buildings import opensees
    floors = example_frame()
    got = opensees.floor_matrices(floors)
    full = opensees.model_frequencies_hz(3)
    # the rotations and vertical displacements carry no mass: condensation is exact, both solves
    # are dense LAPACK on well-conditioned problems (rounding only)
    assert np.allclose(got.matrices.frequencies_hz(), full, rtol=1e-9)
    assert got.n_equations == 3 * 3 * 3 - 2 * 3 and got.mass_outside_floors == 0.0
    assert np.array_equal(got.matrices.M, np.diag([2.0e4, 2.0e4, 1.6e4]))
    # a moment frame with flexible beams is no shear building: K couples floors 1 and 3
    assert abs(got.matrices.K[0, 2]) > 1e-3 * got.matrices.K[0, 0]


def test_condensed_frame_with_rigid_beams_is_the_shear_building_closed_form():
    ops_or_skip()
    from cosim.buildings import opensees
    floors = example_frame(beam_I=1.0e4, column_A=1.0e4, masses=(2.0e4,) * 3)
    got = opensees.floor_matrices(floors).matrices
    k = 3 * 12 * 2.0e11 * 2.0e-4 / 3.5 ** 3  # three fixed-fixed columns per story
    # beams 5e7 times stiffer than the columns, columns practically rigid axially: the residual
    # flexibility is of that order (1e-7)
    assert np.allclose(got.frequencies_hz(), uniform_shear_hz(3, 2.0e4, k), rtol=1e-6)
    assert np.allclose(got.K, bm.shear_building([2.0e4] * 3, [k] * 3)[1], rtol=0, atol=1e-6 * k)


def test_opensees_rayleigh_damping_is_rayleigh_damping_of_the_condensed_matrices():
    ops = ops_or_skip()
    from cosim.buildings import opensees
    floors = example_frame()
    ops.rayleigh(0.3, 0.002, 0.0, 0.0)
    got = opensees.floor_matrices(floors).matrices
    # C_c = T' (a0 M + a1 K) T = a0 M_c + a1 K_c: linear, exact up to rounding
    assert np.allclose(got.C, 0.3 * got.M + 0.002 * got.K, rtol=0, atol=1e-12 * np.abs(got.C).max())


def test_mass_off_the_floors_is_reported():
    ops = ops_or_skip()
    from cosim.buildings import frames, opensees
    floors = example_frame()
    ops.mass(frames.node_tag(1, 2), 5.0e3, 0.0, 0.0)  # a node tied to floor 1: its mass is the floor's
    assert opensees.floor_matrices(floors).mass_outside_floors == 0.0
    floors = frames.plane_frame([0.0, 3.5, 7.0], [6.0], [[(1e-2, 2e-4)] * 2] * 2, [(1e-2, 4e-4)] * 2,
                                [1.0e4], 2.0e11, supports={0: (1, 1, 1)}, first_floor=2)
    ops.mass(frames.node_tag(1, 1), 3.0e3, 0.0, 0.0)  # level 1 is not a floor: condensed with its mass
    got = opensees.floor_matrices(floors)
    assert got.mass_outside_floors == pytest.approx(3.0e3 / 1.3e4, rel=1e-12)


def test_bad_floor_nodes_are_refused():
    ops_or_skip()
    from cosim.buildings import frames, opensees
    floors = example_frame()
    for nodes, message in (([floors[0], 999], "floor_nodes\\[2\\] = 999: no such node"),
                           ([frames.node_tag(0, 1)], "is fixed"),
                           ([floors[0], frames.node_tag(1, 2)], "constrained to node 1001"),
                           ([floors[0], floors[0]], "the floor of floor_nodes\\[1\\]"),
                           ([], "empty")):
        with pytest.raises(ValueError, match=message):
            opensees.floor_matrices(nodes)


# ---------------------------------------------------------------------------------------- shipped
def test_asce20_file_is_a_valid_building():
    b = bm.read_matrices(DATA / "buildings" / "asce20.npz")
    assert b.n_floors == 20
    assert np.array_equal(b.M, np.diag(np.diag(b.M)))
    assert np.diag(b.M).sum() == pytest.approx((5.63e5 + 18 * 5.52e5 + 5.84e5) / 2, rel=1e-12)
    assert np.linalg.eigvalsh(b.K)[0] > 0  # the ground restrains it: K positive definite
    zeta, modes = shipped.ASCE20_DAMPING
    ratios = b.damping_ratios()
    assert ratios[modes[0] - 1] == pytest.approx(zeta, rel=1e-9)
    assert ratios[modes[1] - 1] == pytest.approx(zeta, rel=1e-9)


def test_asce20_first_five_modes_are_the_papers_within_2_5_percent():
    """Ohtori et al. (2004) print 0.261, 0.753, 1.30, 1.83, 2.40 Hz. Our frame differs from theirs
    (E from the public model, splices at the floors, no panel zones): measured +1.2 .. +2.0 %;
    2.5 % is that with room for nothing else. The paper's list goes on with modes a lateral floor
    model does not have (2.44 Hz beside 2.40 Hz): docs/buildings.md."""
    hz = bm.read_matrices(DATA / "buildings" / "asce20.npz").frequencies_hz()
    ref = np.array(shipped.OHTORI2004_FREQUENCIES_HZ[:5])
    assert np.all(np.abs(hz[:5] / ref - 1) < 0.025), hz[:5]


def test_asce20_rebuilds_to_the_shipped_file_and_matches_opensees_eigen():
    ops_or_skip()
    built, full_hz = shipped.asce20()
    # the lateral floor masses are all the model's mass: condensation exact, eigen agrees
    assert np.allclose(built.frequencies_hz(), full_hz, rtol=1e-8)
    assert shipped.check_shipped() == []


def test_asce20_basement_treatment_hardly_matters():
    """What is done with the B-1 level (free, no beams, condensed out) against the variant with a
    floor there (beams, tied): the ground level is restrained, so B-1 barely couples to the
    floors above; measured below 0.02 %, bounded at 0.1 % (docs/buildings.md says "below 0.1 %")."""
    ops_or_skip()
    from cosim.buildings import opensees
    shipped_hz = opensees.floor_matrices(shipped.build_asce20()).matrices.frequencies_hz()[:5]
    variant_hz = opensees.floor_matrices(shipped.build_asce20(basement_floor=True)).matrices.frequencies_hz()[:5]
    assert np.all(np.abs(variant_hz / shipped_hz - 1) < 1e-3)
    assert not np.allclose(variant_hz, shipped_hz, rtol=1e-12)  # the variant is another model


def test_provenance_texts_and_the_docs_block_are_those_of_the_shipped_files():
    assert shipped.check_texts() == []


def test_six_story_file_is_jansen_dyke():
    b = bm.read_matrices(DATA / "buildings" / "six_story.toml")
    assert np.allclose(b.frequencies_hz(), uniform_shear_hz(6, 22.7, 29700.0), rtol=1e-12)
    assert np.allclose(b.damping_ratios(), 0.005, rtol=1e-9)
    assert np.array_equal(b.M, shipped.six_story().M)


# ---------------------------------------------------------------------------------------- scenarios
def spencer_capacity_N(p, v):
    """Quasi-static sliding force alpha(v) z_ss of the Spencer model, z_ss = (A / (gamma + beta))^(1/n)."""
    return (p["boucwen.alpha_a"] + p["boucwen.alpha_b"] * v) * (p["boucwen.A"] / (
        p["boucwen.gamma"] + p["boucwen.beta"])) ** (1.0 / p["boucwen.n"])


FORCE_PARAMETERS = ("boucwen.c0a", "boucwen.c0b", "boucwen.k0", "boucwen.c1a", "boucwen.c1b", "boucwen.k1",
                    "boucwen.alpha_a", "boucwen.alpha_b")


@pytest.mark.parametrize("name, n, stories, scale, weight_N", [
    ("asce20", 20, [1, 2, 3, 4], 1000.0, (5.63e5 + 18 * 5.52e5 + 5.84e5) / 2 * 9.81),
    ("six_story", 6, [1, 2], 0.05, 6 * 22.7 * 9.81),
])
def test_scenario_files_name_their_building_and_scaled_dampers(name, n, stories, scale, weight_N):
    """The scenario files are written to the issue-23 interface (matrices_file, [damper] stories,
    damper parameter overrides); the scenario reader of that interface is tested with it."""
    from fmus.damper import mr_damper_fmu, mr_damper_models

    path = DATA / "scenarios" / f"{name}.toml"
    s = tomllib.loads(path.read_text())
    assert s["name"] == name and s["structure"]["stories"] == n
    b = bm.read_matrices((path.parent / s["structure"]["matrices_file"]).resolve())
    assert b.n_floors == n
    assert s["damper"]["stories"] == stories and len(set(stories)) == len(stories)
    over = s["damper"]["parameters"]
    base = mr_damper_models.params_to_dict(mr_damper_models.PRESETS[s["damper"]["preset"]])
    names = {fmu: field for fmu, field, _, _ in mr_damper_fmu.BOUC_WEN_PARAMETERS}
    assert set(over) == set(FORCE_PARAMETERS) <= set(names)
    for key in FORCE_PARAMETERS:  # exactly the preset's force parameters, scaled
        assert over[key] == pytest.approx(scale * base[names[key]], rel=1e-12), key
    full = {key: over.get(key, base[field]) for key, field in names.items()}
    per_device = spencer_capacity_N(full, s["damper"]["v_max_V"]) / (2 if name == "six_story" else 1)
    assert 0.015 < per_device / weight_N < 0.025  # the sizing rule: about 2 % of the weight per device


@pytest.mark.parametrize("name, scale", [("asce20", 1000.0), ("six_story", 0.05)])
def test_scaled_damper_of_a_scenario_is_scale_times_the_preset_damper(name, scale):
    """The claim of the scenario files and docs/buildings.md: scaling every force parameter of the
    Spencer model gives exactly ``scale`` times the force at the same motion and voltage (so a
    pair of identical dampers in one story is one damper of twice the parameters). Both stepped
    by the project's damper model over a sinusoid with a voltage switching on and off; equal up
    to rounding (1e-9 of the peak force)."""
    import dataclasses

    from fmus.damper import mr_damper_fmu, mr_damper_models

    s = tomllib.loads((DATA / "scenarios" / f"{name}.toml").read_text())
    base = mr_damper_models.PRESETS[s["damper"]["preset"]]
    fields = {fmu: field for fmu, field, _, _ in mr_damper_fmu.BOUC_WEN_PARAMETERS}
    scaled = dataclasses.replace(base, **{fields[k]: v for k, v in s["damper"]["parameters"].items()})
    one, many = mr_damper_models.SpencerBoucWenDamper(base), mr_damper_models.SpencerBoucWenDamper(scaled)
    t = np.arange(0.0, 4.0, 0.001)
    x = 0.02 * np.sin(2 * np.pi * 1.5 * t)
    v = 0.02 * 2 * np.pi * 1.5 * np.cos(2 * np.pi * 1.5 * t)
    volts = np.where(np.sin(2 * np.pi * 0.7 * t) > 0, s["damper"]["v_max_V"], 0.0)
    f1, fn = [], []
    for xi, vi, ui in zip(x, v, volts):
        one.step(xi, vi, ui, 0.001)
        many.step(xi, vi, ui, 0.001)
        f1.append(one.force_N(xi, vi, ui))
        fn.append(many.force_N(xi, vi, ui))
    f1, fn = np.array(f1), np.array(fn)
    assert np.abs(fn - scale * f1).max() <= 1e-9 * np.abs(fn).max()
