"""`mr-cosim reproduce dyke1996` against the published Table 2 of Dyke et al. (1996).

Reference: tests/studies/reference/dyke1996_table2.json (source, units and tolerances in the README
there). The runs are the compiled backend's (the direct backend's bits: tests/master/test_compiled.py);
about 0.1 s for the four cases after the library is built.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cosim.scenarios import ground_motions as gm
from cosim.studies import reproduce
from fmus.controller import mr_controller_fmu as ctl
from fmus.controller import mr_controller_laws as law

REF = json.loads((Path(__file__).parent / "reference" / "dyke1996_table2.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def table():
    rows = reproduce.case_rows(reproduce.dyke1996_scenario("compiled"))
    return rows, reproduce.relative_differences(rows, REF["rows"])


def _entries(d):
    return [v for k in ("x_cm", "drift_cm", "a_cm_per_s2") for v in d[k]] + (
        [] if d["force_N"] is None else [d["force_N"]])


def test_package_copy_is_the_reference():
    assert reproduce.published("dyke1996") == REF


@pytest.mark.parametrize("row", ["uncontrolled", "passive-off", "passive-on"])
def test_uncontrolled_and_passive_rows_within_5_percent(table, row):
    # 5 %: the issue's bound for the plant and the record (measured: 4.2 % at most, floor 1 passive-on)
    diffs = _entries(table[1][row])
    assert len(diffs) == (9 if row == "uncontrolled" else 10)
    assert max(abs(v) for v in diffs) < 0.05, diffs


def test_validation_page_statements_on_the_passive_rows(table):
    # docs/validation.md: "every entry of the uncontrolled and passive-off rows is 0-4.0 % high, none low";
    # the largest of the three rows is passive-on's floor 1 (x1 = d1), 4.1 %
    for row in ("uncontrolled", "passive-off"):
        assert all(0.0 <= round(100 * v, 1) <= 4.0 for v in _entries(table[1][row]))  # as the page rounds
    d = table[1]["passive-on"]
    assert 0.04 < d["x_cm"][0] == d["drift_cm"][0] < 0.045
    assert max(abs(v) for r in ("uncontrolled", "passive-off", "passive-on") for v in _entries(table[1][r])) == d["x_cm"][0]


def test_clipped_optimal_row_with_the_papers_design_within_10_percent(table):
    # 10 %: the issue's bound for a bang-bang law (its peak accelerations depend on where the
    # switches fall); measured 6.4 % (a1). The sensitivity to the unknown weight: docs/validation.md.
    diffs = _entries(table[1]["clipped-optimal"])
    assert len(diffs) == 10 and max(abs(v) for v in diffs) < 0.10, diffs


def test_uncontrolled_row_has_no_force(table):
    assert table[0]["uncontrolled"]["force_N"] is None and table[1]["uncontrolled"]["force_N"] is None


def test_the_design_is_the_one_named(table):
    s = reproduce.dyke1996_scenario()
    p = s.controller.parameters
    assert s.controller.strategy == "clipped-optimal"
    assert p == ctl.fmu_parameters(law.LQG_DESIGNS["dyke1996"])
    assert p["lqg.regulated_floor"] == 3 and s.ground_motion.source == "elcentro-usgs"
    assert s.ground_motion.time_scale == 0.2 and s.ground_motion.amplitude_scale == 1.0


def test_the_shipped_scenario_is_the_reproduction():
    # cosim/data/scenarios/dyke1996.toml repeats the design's numbers for `mr-cosim run/compare dyke1996`
    from cosim.scenarios import scenario as sc

    shipped, built = sc.load("dyke1996"), reproduce.dyke1996_scenario("fmu")
    assert shipped.controller == built.controller and shipped.ground_motion == built.ground_motion
    assert shipped.damper == built.damper and shipped.structure == built.structure


def test_the_usgs_record_as_recorded():
    # the provenance row of cosim/data/ground_motions/README.md: 5375 samples, dt 0.01 s, 0.3487 g
    m = gm.elcentro("usgs")
    assert m.n_samples == 5375 and m.dt_s == pytest.approx(0.01, rel=1e-9)
    assert m.pga_m_per_s2 / gm.STANDARD_GRAVITY_M_PER_S2 == pytest.approx(0.3487, abs=5e-5)


def test_command_writes_the_issue_schema(tmp_path):
    out = reproduce.reproduce("dyke1996", tmp_path, sensitivity=False)
    data = json.loads((tmp_path / "table.json").read_text(encoding="utf-8"))
    assert list(data["rows"]) == ["uncontrolled", "passive-off", "passive-on", "clipped-optimal"]
    for row in data["rows"].values():
        assert set(row) == {"x_cm", "drift_cm", "a_cm_per_s2", "force_N"}
        assert all(len(row[k]) == 3 for k in ("x_cm", "drift_cm", "a_cm_per_s2"))
    assert data["published"] == REF["rows"]
    assert data["rows"]["uncontrolled"]["force_N"] is None
    # the Markdown table carries the same numbers: this run, Table 2, the difference, per case
    md = (tmp_path / "table.md").read_text(encoding="utf-8")
    assert md == out["table"] and md.count("| difference |") == 4
    f = data["rows"]["clipped-optimal"]["force_N"]
    assert f"| {f:.0f} |" in md and f"{100 * data['relative_difference']['passive-on']['x_cm'][0]:+.1f} %" in md


def test_committed_validation_table_is_what_the_command_writes(tmp_path):
    # docs/data/validation/ is the command's output, committed: a changed plant or design must be rerun
    root = Path(__file__).resolve().parents[2] / "docs" / "data" / "validation"
    out = reproduce.reproduce("dyke1996", tmp_path)
    assert (root / "table.md").read_text(encoding="utf-8") == out["table"]
    assert (root / "sensitivity.md").read_text(encoding="utf-8") == out["sensitivity"]


def test_unknown_reproduction_is_one_line():
    with pytest.raises(ValueError, match=r"^reproduction = 'x': must be one of 'dyke1996'$"):
        reproduce.published("x")


@pytest.mark.parametrize("backend", ["direct", "compiled"])
@pytest.mark.parametrize("value", [-1, 4])
def test_regulated_floor_out_of_range_names_the_fmu_variable(backend, value):
    # the fmu and native builds: tests/fmi/test_bad_input.py (every declared bound, from the model description)
    from cosim.studies import experiments as ex

    s = reproduce.dyke1996_scenario(backend).replace(simulation={"duration_s": 0.01, "backend": backend})
    s = s.replace(controller={"strategy": "clipped-optimal",
                              "parameters": {**s.controller.parameters, "lqg.regulated_floor": value}})
    with pytest.raises(Exception) as err:
        ex.run_scenario(s, {})
    msg = str(err.value)
    assert "\n" not in msg and f"lqg.regulated_floor = {value}" in msg and "from 0 (every floor) to 3" in msg


@pytest.mark.slow  # about 20 s: two FMU runs of 10.75 s at 1 ms
def test_fmu_and_native_controller_give_the_compiled_row(table, fmu_paths, native_fmu):
    # the clipped-optimal row of the paper's design through the FMUs, with MRController.fmu and
    # with MRControllerNative.fmu (its own C design of the regulated-floor LQG): the same peaks
    # as the compiled backend, bit for bit (measured; the compiled loop takes the Python design's
    # gain, and the C design's is within 5e-9 of it, tests/c/test_native_lqg.py, too little to move
    # a switch of the clipped law on this record)
    from cosim.studies import experiments as ex

    s = ex.case_scenario(reproduce.dyke1996_scenario("fmu"), reproduce.ROWS["clipped-optimal"])
    for ctl_path in (fmu_paths["MRController"], native_fmu):
        _, response = ex.run_scenario(s, {**fmu_paths, "MRController": ctl_path})
        assert reproduce._row(response) == table[0]["clipped-optimal"]


def _sensitivity_tables():
    text = (Path(__file__).resolve().parents[2] / "docs" / "data" / "validation" / "sensitivity.md").read_text(encoding="utf-8")
    tables = []
    for block in text.strip().split("\n\n"):
        rows = [[c.strip() for c in line.strip("|").split("|")] for line in block.splitlines()[2:]]
        tables.append({r[0]: [float(c.rstrip(" %")) if c != "-" else 0.0 for c in r[1:]] for r in rows})
    return tables


def test_validation_page_statements_hold_for_the_committed_tables():
    # docs/validation.md states these in prose; they are checked here against the tables the command wrote
    by_weight, designs, noise, record = _sensitivity_tables()
    for w, vals in by_weight.items():  # "within 10 % of Table 2 only from q/r = 1e15 on"
        assert (vals[-1] < 10.0) == (float(w) >= 1e15), (w, vals[-1])
    for w in ("1e+13", "1e+14"):  # "at 1e13 and 1e14 the floor-1 acceleration is 13-14 % high"
        assert 13 <= round(by_weight[w][6]) <= 14 and by_weight[w][6] == by_weight[w][-1]
    assert 28.5 <= by_weight["1e+09"][-1] <= 29.5 and by_weight["1e+09"][4] == by_weight["1e+09"][-1]
    every = {k: v for k, v in designs.items() if k.startswith("every floor")}
    assert len(every) == len(reproduce.EVERY_FLOOR_WEIGHTS)
    assert all(55 <= round(x) <= 115 for v in every.values() for x in v[0:3])  # displacements 55-115 % high
    assert all(-43 <= round(a) <= -30 for v in every.values() for a in v[6:8])  # a1, a2 30-43 % low
    default = designs["the project's default (every floor, tuned)"]
    assert -51.0 < default[9] < -49.0  # "its peak force half the table's"
    # the noise model: "the displacement sensor's intensity hardly matters (within 10 % either way)";
    # "a hundred times less (gamma = 2500) changes nothing"; "gamma = 0.25 puts the row more than 20 % off"
    assert noise["Vd x 0.01"][-1] < 10.0 and noise["Vd x 100"][-1] < 10.0
    assert noise["gamma = W/Va x 100"] == by_weight["1e+15"]
    assert noise["gamma = W/Va x 0.01"][-1] > 20.0
    # the record: "up to 30 % off, in both directions" with Chopra's record at the same peak
    assert 29.5 <= max(v[-1] for v in record.values()) <= 30.5
    assert min(min(v[:-1]) for v in record.values()) < -10.0 < 10.0 < max(max(v[:-1]) for v in record.values())
