"""The mr-cosim commands end to end, on short runs with the session's FMUs."""

import csv
import json
import math

import numpy as np
import pytest

from fmpy import read_model_description

from cosim.builds import build as fmu_build
from cosim import cli, native
from cosim.master.results import read_time_histories


def test_build_and_validate(tmp_path, capsys):
    assert cli.main(["build", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.fmu")) == ["GroundTable.fmu", "MRController.fmu", "MRDamper.fmu",
                                                             "ShearFrame.fmu"]
    assert cli.main(["validate", str(tmp_path)]) == 0
    assert "0 problems" in capsys.readouterr().out


def test_build_native_and_validate(tmp_path, capsys):
    if native.c_compiler() is None:
        pytest.skip("no C compiler (CC, cc or gcc on PATH)")
    assert cli.main(["build", "--out", str(tmp_path), "--native", "--stories", "4"]) == 0
    assert (tmp_path / "MRControllerNative.fmu").is_file()
    assert cli.main(["validate", str(tmp_path)]) == 0
    assert capsys.readouterr().out.count("0 problems") == 5
    md = read_model_description(str(tmp_path / "MRControllerNative.fmu"))
    assert [v.name for v in md.modelVariables if v.name.startswith("absolute_acceleration[")][-1] == \
        "absolute_acceleration[4]"


def test_build_native_without_a_compiler_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(native, "c_compiler", lambda: None)
    monkeypatch.setattr(fmu_build, "available_models", lambda: [])  # the native part only
    assert cli.main(["build", "--out", str(tmp_path), "--native"]) == 2
    err = capsys.readouterr().err
    assert "no C compiler found" in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.fmu"))


def test_run_with_the_native_controller_equals_the_python_one(tmp_path, fmu_dir, native_fmu, capsys):
    scen = tmp_path / "short.toml"
    scen.write_text("[simulation]\nduration_s = 0.6\n[controller]\nstrategy = 'adaptive'\n")
    both = tmp_path / "fmus"
    both.mkdir()
    for p in list(fmu_dir.glob("*.fmu")) + [native_fmu]:
        (both / p.name).write_bytes(p.read_bytes())
    assert cli.main(["run", str(scen), "--out", str(tmp_path / "py"), "--fmus", str(both)]) == 0
    assert cli.main(["run", str(scen), "--out", str(tmp_path / "c"), "--fmus", str(both), "--native-controller"]) == 0
    py = read_time_histories(tmp_path / "py" / "short.arrow")
    c = read_time_histories(tmp_path / "c" / "short.arrow")
    assert py.columns == c.columns
    assert np.array_equal(py.data, c.data)  # the adaptive law in C repeats the Python arithmetic: the same bits
    info = json.loads((tmp_path / "c" / "short.json").read_text())
    assert "MRControllerNative.fmu" in json.dumps(info)  # the run says which build it used


def test_validate_missing_folder_fails(tmp_path, capsys):
    assert cli.main(["validate", str(tmp_path / "none")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_run_scenario_writes_csv_and_json(tmp_path, fmu_dir, capsys):
    """--format csv: the CSV layout (read here with the csv module, not the project's reader),
    the same values as the default Arrow file of the same run, and a JSON record naming it."""
    scen = tmp_path / "short.toml"
    scen.write_text("[simulation]\nduration_s = 0.5\n[controller]\nstrategy = 'passive'\n")
    assert cli.main(["run", str(scen), "--out", str(tmp_path / "out"), "--fmus", str(fmu_dir), "--format", "csv"]) == 0
    rows = list(csv.reader(open(tmp_path / "out" / "short.csv")))
    assert rows[0][0] == "time" and "structure.absolute_acceleration[3]" in rows[0]
    assert len(rows) == 1 + 501 and float(rows[-1][0]) == pytest.approx(0.5, abs=1e-12)
    info = json.loads((tmp_path / "out" / "short.json").read_text())
    assert info["scenario"]["controller"]["strategy"] == "passive"
    assert info["time_histories"] == {"file": "short.csv", "format": "csv", "rows": 501}
    assert cli.main(["run", str(scen), "--out", str(tmp_path / "arrow"), "--fmus", str(fmu_dir)]) == 0
    arrow = read_time_histories(tmp_path / "arrow" / "short.arrow")
    assert list(arrow.names) == rows[0]
    assert np.array_equal(arrow.data, np.array(rows[1:], dtype=float)[:, 1:])  # 17 digits: exact
    info = json.loads((tmp_path / "arrow" / "short.json").read_text())
    assert info["time_histories"] == {"file": "short.arrow", "format": "arrow", "rows": 501}


def test_bad_scenario_is_one_line_error(tmp_path, capsys):
    scen = tmp_path / "bad.toml"
    scen.write_text("[controller]\nstrategy = 'lqr'\n")
    assert cli.main(["run", str(scen), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "strategy" in err and "lqr" in err
    assert not (tmp_path / "out").exists()  # nothing written for a scenario that cannot run


def test_compare_table_matches_the_recorded_runs(tmp_path, fmu_dir, monkeypatch, capsys):
    """The summary table is recomputed here from the time histories compare wrote (CSV, read
    with numpy's own CSV reader), an independent path through the numbers: peak and RMS
    accelerations and J2."""
    from cosim.studies import experiments

    monkeypatch.setattr(experiments, "RANDOM_MOTION", {**experiments.RANDOM_MOTION, "duration_s": 0.6})
    scen = tmp_path / "base.toml"
    scen.write_text("[simulation]\nduration_s = 0.6\n")
    out = tmp_path / "cmp"
    assert cli.main(["compare", str(scen), "--out", str(out), "--fmus", str(fmu_dir), "--format", "csv"]) == 0
    printed = capsys.readouterr().out
    assert "adaptive, gains 0" in printed and "J14" in printed
    table = list(csv.DictReader(open(out / "summary.csv")))
    assert len(table) == 2 * len(experiments.COMPARE_CASES)
    peaks = {}
    for row in table:
        slug = ("elcentro" if row["motion"] == "El Centro" else "random") + "_" + next(
            k for k, label, _ in experiments.COMPARE_CASES if label == row["strategy"])
        data = np.genfromtxt(out / "runs" / f"{slug}.csv", delimiter=",", names=True, deletechars="")
        t = data["time"]
        for i in (1, 2, 3):
            a = data[f"structure.absolute_acceleration[{i}]"]
            assert float(row[f"peak a{i} [m/s2]"]) == pytest.approx(np.max(np.abs(a)), abs=6e-4)  # 3 decimals
            rms = math.sqrt(np.trapezoid(a * a, t) / (t[-1] - t[0]))
            assert float(row[f"rms a{i} [m/s2]"]) == pytest.approx(rms, abs=6e-4)
        peaks[slug] = max(np.max(np.abs(data[f"structure.absolute_acceleration[{i}]"])) for i in (1, 2, 3))
    j2 = next(r for r in table if r["motion"] == "El Centro" and r["strategy"] == "adaptive")["J2"]
    assert float(j2) == pytest.approx(peaks["elcentro_adaptive"] / peaks["elcentro_uncontrolled"], abs=6e-4)
    for name in ("fig5_elcentro.png", "fig5_random.png", "accelerations_elcentro.png",
                 "parameter_convergence_elcentro.png", "force_velocity_random.png", "summary.md", "compare.json"):
        assert (out / name).stat().st_size > 0


def test_hysteresis(tmp_path, fmu_dir, capsys, monkeypatch):
    from cosim.studies import experiments

    out = tmp_path / "hys"
    report = experiments.hysteresis(out, {p.stem: p for p in fmu_dir.glob("*.fmu")}, duration_s=1.2)
    assert [r["voltage_V"] for r in report["rows"]] == list(experiments.HYSTERESIS_VOLTAGES_V)
    # more voltage, more force: the MR effect the loops show
    forces = [r["peak_force_N"] for r in report["rows"]]
    assert forces == sorted(forces) and forces[-1] > 2 * forces[0]
    assert (out / "hysteresis.png").stat().st_size > 0


@pytest.mark.parametrize("command", ["run", "compare"])
def test_malformed_record_is_one_line_error_and_writes_nothing(tmp_path, capsys, command):
    record = tmp_path / "short.AT2"
    record.write_text("PEER NGA STRONG MOTION DATABASE RECORD\nx\nACCELERATION TIME SERIES IN UNITS OF G\n"
                      "NPTS=   10, DT=   .0100 SEC\n  .1E-02  .2E-02  .3E-02\n")  # 3 values, NPTS says 10
    scen = tmp_path / "s.toml"
    scen.write_text("[ground_motion]\nsource = 'at2'\npath = 'short.AT2'\n")
    out = tmp_path / "out"
    assert cli.main([command, str(scen), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "short.AT2" in err and "NPTS" in err
    assert not out.exists()
