"""The installed `mr-cosim` command, run as a user runs it: the entry point of the environment's
installed package, from a folder outside the checkout (pytest itself imports the source tree).

What each case checks against: the files the command says it wrote exist and parse, and the
package it ran is the installed one (not the checkout), so that package data (scenarios,
records, ensemble and study specs, the C sources of the compiled loop) missing from the wheel
fail here.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import cli
from cosim.studies import ensemble, experiments, tune
from cosim.scenarios import ground_motions

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = Path(sys.executable).with_name("mr-cosim")
DATA = ROOT / "cosim" / "data"
#: what the checkout ships, read from its data folders (a file added there is run here too)
SCENARIOS = sorted(p.stem for p in (DATA / "scenarios").glob("*.toml"))
#: the shipped scenarios whose structure is an OpenSees model (they run on fmu and direct only)
OPENSEES_SCENARIOS = sorted(p.stem for p in (DATA / "scenarios").glob("*.toml")
                            if "opensees_script" in p.read_text(encoding="utf-8"))
LINEAR_SCENARIOS = [name for name in SCENARIOS if name not in OPENSEES_SCENARIOS]
ENSEMBLES = sorted(p.stem for p in (DATA / "ensembles").glob("*.toml"))
STUDIES = sorted(p.stem for p in (DATA / "studies").glob("*.toml"))
RECORDS = ["elcentro", "elcentro-peer", "elcentro-usgs", *ground_motions.RECORDS]
#: every command of mr-cosim, each run below (test_every_command_is_covered)
COMMANDS = {"build", "validate", "run", "compare", "hysteresis", "ssp", "ensemble", "tune", "identify", "docs",
            "reproduce"}


def installed_package_dir():
    """Where `import cosim` resolves from outside the checkout (None: not installed)."""
    proc = subprocess.run([sys.executable, "-c", "import cosim, os; print(os.path.dirname(cosim.__file__))"],
                          capture_output=True, text=True, cwd="/", env={**os.environ, "PYTHONPATH": ""})
    return Path(proc.stdout.strip()) if proc.returncode == 0 else None


PKG = installed_package_dir()
pytestmark = [pytest.mark.skipif(not SCRIPT.is_file() or PKG is None or PKG.resolve() == (ROOT / "cosim").resolve(),
                                 reason="the package is not installed (non-editable) in this environment"),
              pytest.mark.slow]  # about three minutes: each case starts the command afresh


def mr_cosim(*args, cwd: Path, timeout=300):
    env = {**os.environ, "PYTHONPATH": ""}
    proc = subprocess.run([str(SCRIPT), *args], capture_output=True, text=True, cwd=cwd, timeout=timeout, env=env)
    assert proc.returncode == 0, f"mr-cosim {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def test_it_is_the_installed_package():
    assert "site-packages" in str(PKG) or "dist-packages" in str(PKG)


def test_every_command_is_covered():
    sub = next(a for a in cli.make_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(sub.choices) == COMMANDS


def test_the_shipped_lists_are_there():
    assert "default" in SCENARIOS and ENSEMBLES == ["default", "held-out", "six_story"] and STUDIES == ["default", "quick"]


@pytest.mark.parametrize("name", LINEAR_SCENARIOS)
def test_every_shipped_scenario_runs_on_the_compiled_backend(name, tmp_path):
    out = mr_cosim("run", name, "--backend", "compiled", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert "wrote" in out
    data = json.loads((tmp_path / "out" / f"{name}.json").read_text(encoding="utf-8"))
    assert data["run"]["backend"] == "compiled"


def test_the_opensees_scenarios_are_shipped():
    assert OPENSEES_SCENARIOS == ["asce3_nonlinear", "opensees_elastic", "opensees_nonlinear"]


@pytest.mark.parametrize("name", OPENSEES_SCENARIOS)
def test_every_shipped_opensees_scenario_runs_on_the_direct_backend_and_not_the_compiled_one(name, tmp_path):
    # the scripts are package data, found relative to the installed scenario file
    out = mr_cosim("run", name, "--backend", "direct", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert "residual drift [mm]" in out
    data = json.loads((tmp_path / "out" / f"{name}.json").read_text(encoding="utf-8"))
    assert data["run"]["backend"] == "direct" and "residual_drift_m" in data["metrics"]
    proc = subprocess.run([str(SCRIPT), "run", name, "--backend", "compiled", "--out", str(tmp_path / "c")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120, env={**os.environ, "PYTHONPATH": ""})
    assert proc.returncode != 0 and "not 'compiled'" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


STOPS_WHEN_IT_MOVES = """exec(open(__file__.replace("stops.py", "frame.py")).read())


def setup_analysis(ops):
    # a convergence test that only a step in which nothing moves passes
    ops.constraints('Plain'); ops.numberer('Plain'); ops.system('FullGeneral')
    ops.test('NormDispIncr', 1e-300, 1); ops.algorithm('Newton'); ops.integrator('Newmark', 0.5, 0.25)
    ops.analysis('Transient')
"""


@pytest.mark.parametrize("fmt", ["arrow", "csv"])
def test_a_run_that_stops_keeps_what_it_recorded(fmt, tmp_path):
    # the "nothing lost of what was recorded before": 0.3 s at rest (every step converges,
    # nothing moves), then a pulse the model cannot follow: the run stops at the first step of the
    # pulse, t = 0.3 s, and the rows of t = 0 to 0.3 s are in a complete, readable file
    from cosim.master.results import read_time_histories

    (tmp_path / "frame.py").write_text((DATA / "opensees" / "dyke1996_elastic.py").read_text(encoding="utf-8"),
                                       encoding="utf-8")
    (tmp_path / "stops.py").write_text(STOPS_WHEN_IT_MOVES, encoding="utf-8")
    rows = [f"{k * 0.001:.3f}, {0.0 if k < 300 else 0.1}" for k in range(601)]
    (tmp_path / "pulse.csv").write_text("time, acceleration\n" + "\n".join(rows) + "\n", encoding="utf-8")
    (tmp_path / "stops.toml").write_text('name = "stops"\n[simulation]\nbackend = "direct"\n'
                                         '[ground_motion]\nsource = "csv"\npath = "pulse.csv"\nunits = "g"\n'
                                         'time_scale = 1.0\n'
                                         '[damper]\nenabled = false\n[structure]\nopensees_script = "stops.py"\n',
                                         encoding="utf-8")
    out = tmp_path / "out"
    proc = subprocess.run([str(SCRIPT), "run", "stops.toml", "--format", fmt, "--out", str(out)], capture_output=True,
                          text=True, cwd=tmp_path, timeout=300, env={**os.environ, "PYTHONPATH": ""})
    assert proc.returncode == 2, proc.stdout + proc.stderr
    line = proc.stderr.strip()
    assert len(line.splitlines()) == 1 and "did not converge" in line and "t = 0.3" in line, line
    data = out / ("stops.arrow" if fmt == "arrow" else "stops.csv")
    assert "kept the 301 rows recorded before it (t = 0 to 0.3 s)" in line and str(data) in line, line
    table = read_time_histories(data)
    time = np.asarray(table.time)
    # the rows of the steps that were made, to the bit of the grid k h (h = 1 ms)
    assert len(time) == 301 and np.array_equal(time, np.arange(301) * 0.001)
    assert np.all(np.asarray(table["structure.displacement[1]"]) == 0.0)  # at rest: exactly zero
    record = json.loads((out / "stops.json").read_text(encoding="utf-8"))
    assert record["run"]["stopped"] is True and "did not converge" in record["run"]["error"]
    assert record["time_histories"]["rows"] == 301 and record["metrics"] is None


def test_an_opensees_scenario_runs_on_the_fmu_backend(tmp_path):
    out = mr_cosim("run", "opensees_nonlinear", "--backend", "fmu", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert "peak ductility" in out
    data = json.loads((tmp_path / "out" / "opensees_nonlinear.json").read_text(encoding="utf-8"))
    assert data["run"]["backend"] == "fmu"


def test_compare_ensemble_tune_and_ssp_on_an_opensees_scenario(tmp_path):
    # a short copy of opensees_nonlinear next to its own copy of the script
    (tmp_path / "frame.py").write_text((DATA / "opensees" / "dyke1996_bilinear.py").read_text(encoding="utf-8"),
                                       encoding="utf-8")
    scen = tmp_path / "os.toml"
    scen.write_text('[simulation]\nbackend = "direct"\nduration_s = 1.5\n[structure]\nopensees_script = "frame.py"\n'
                    '[ground_motion]\namplitude_scale = 2.0\n', encoding="utf-8")
    out = mr_cosim("compare", str(scen), "--out", str(tmp_path / "c"), cwd=tmp_path)
    assert "peak ductility" in out and "residual drift [mm]" in out
    data = json.loads((tmp_path / "c" / "compare.json").read_text(encoding="utf-8"))
    assert {c["case"] for c in data["cases"]} == {key for key, _, _ in experiments.COMPARE_CASES}
    assert all("J7" in c["criteria"] for c in data["cases"] if c["case"] != "uncontrolled")
    spec = tmp_path / "e.toml"
    spec.write_text('samples = 2\nstrategies = ["uncontrolled", "adaptive"]\nscenario = "os.toml"\nduration_s = 1.0\n'
                    '[damper.scatter]\nc0a = 0.2\n', encoding="utf-8")
    out = mr_cosim("ensemble", str(spec), "--workers", "1", "--out", str(tmp_path / "e"), cwd=tmp_path)
    assert "2 samples (2 new)" in out
    study = tmp_path / "t.toml"
    study.write_text(textwrap.dedent("""
        budget = 10
        population = 5
        candidates = 1
        strategies = ["passive"]
        scenario = "os.toml"
        [[train]]
        label = "noise"
        source = "band-limited"
        duration_s = 0.5
        rms_m_per_s2 = 0.5
        [[validation]]
        label = "El Centro"
        source = "elcentro"
        [[test]]
        label = "Kanai-Tajimi"
        source = "kanai-tajimi"
        duration_s = 0.5
        rms_m_per_s2 = 0.5
        seed = 2
        [space.passive]
        "passive_voltage" = [0.0, 2.25, "linear"]
    """), encoding="utf-8")
    out = mr_cosim("tune", str(study), "--workers", "1", "--out", str(tmp_path / "t"), cwd=tmp_path)
    assert "| passive | tuned |" in out
    mr_cosim("ssp", str(tmp_path / "os.ssp"), "--scenario", str(scen), cwd=tmp_path)
    with zipfile.ZipFile(tmp_path / "os.ssp") as zf:
        assert "resources/OpenSeesStructure.fmu" in zf.namelist()


@pytest.mark.parametrize("record", RECORDS)
def test_every_shipped_record_runs(record, tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(textwrap.dedent(f"""
        [simulation]
        backend = "compiled"
        duration_s = 2.0
        [ground_motion]
        source = "{record}"
        pga_g = 0.3188
    """), encoding="utf-8")
    mr_cosim("run", str(scen), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert (tmp_path / "out" / "s.arrow").stat().st_size > 1000


@pytest.fixture(scope="module")
def installed_fmus(tmp_path_factory):
    """The FMUs the installed command builds, --native included (the C sources are package data)."""
    tmp = tmp_path_factory.mktemp("installed_build")
    mr_cosim("build", "--native", "--out", str(tmp / "fmus"), cwd=tmp)
    return tmp / "fmus"


def test_build_and_validate(installed_fmus, tmp_path):
    assert sorted(p.stem for p in installed_fmus.glob("*.fmu")) == [
        "GroundTable", "MRController", "MRControllerNative", "MRDamper", "ShearFrame"]
    out = mr_cosim("validate", str(installed_fmus), cwd=tmp_path)
    assert out.count("0 problems") == 5


def test_compare_on_a_short_scenario(tmp_path):
    scen = tmp_path / "short.toml"
    scen.write_text('[simulation]\nbackend = "compiled"\nduration_s = 2.0\n', encoding="utf-8")
    mr_cosim("compare", str(scen), "--out", str(tmp_path / "c"), cwd=tmp_path)
    data = json.loads((tmp_path / "c" / "compare.json").read_text(encoding="utf-8"))
    assert data
    assert (tmp_path / "c" / "fig5_elcentro.png").stat().st_size > 1000


def test_identify_then_run_with_the_identified_damper(tmp_path):
    # a 4 s synthetic LuGre record at 3 kHz, stroke in mm, written by the installed package
    code = textwrap.dedent("""
        import sys
        from cosim import identification as identify
        from fmus.damper import mr_damper_models as dm
        syn = identify.synthetic_record(dm.PRESETS["lugre_fit_spencer"], duration_s=4.0, rate_hz=3000.0)
        identify.write_csv(sys.argv[1], {"t": syn["time_s"], "D": syn["displacement_m"], "Y": syn["voltage_V"],
                                         "F": syn["force_N"]}, {"D": 1e-3})
    """)
    data = tmp_path / "rig.csv"
    subprocess.run([sys.executable, "-c", code, str(data)], check=True, cwd=tmp_path,
                   env={**os.environ, "PYTHONPATH": ""}, timeout=120)
    out = tmp_path / "id"
    mr_cosim("identify", str(data), "--model", "lugre", "--out", str(out),
             "--columns", "time=t,displacement=D:mm,voltage=Y:V,force=F:N", cwd=tmp_path)
    result = json.loads((out / "identified.json").read_text(encoding="utf-8"))
    assert result["model"] == "lugre"
    scen = out / "mine.toml"
    scen.write_text('[simulation]\nbackend = "compiled"\nduration_s = 1.0\n[damper]\nparameters_file = "damper.toml"\n'
                    '[controller]\nparameters_file = "controller_initial.toml"\n', encoding="utf-8")
    mr_cosim("run", str(scen), "--out", str(tmp_path / "r"), cwd=tmp_path)
    assert any((tmp_path / "r").iterdir())


def test_docs_refuses_an_installed_package(tmp_path):
    # a developer's command: it rewrites the checkout's documentation, which an install does not have
    proc = subprocess.run([str(SCRIPT), "docs", "--check"], capture_output=True, text=True, cwd=tmp_path, timeout=120,
                          env={**os.environ, "PYTHONPATH": ""})
    assert proc.returncode != 0
    assert "not a checkout of mr-cosim" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_hysteresis(installed_fmus, tmp_path):
    mr_cosim("hysteresis", "--fmus", str(installed_fmus), "--out", str(tmp_path / "h"), cwd=tmp_path)
    assert json.loads((tmp_path / "h" / "hysteresis.json").read_text(encoding="utf-8"))
    assert (tmp_path / "h" / "hysteresis.png").stat().st_size > 1000


def test_ssp(installed_fmus, tmp_path):
    mr_cosim("ssp", str(tmp_path / "b.ssp"), "--fmus", str(installed_fmus), cwd=tmp_path)
    with zipfile.ZipFile(tmp_path / "b.ssp") as zf:
        names = set(zf.namelist())
    assert "SystemStructure.ssd" in names
    assert sum(n.endswith(".fmu") for n in names) == 4


@pytest.mark.parametrize("name", ENSEMBLES)
def test_the_shipped_ensemble_spec(name, tmp_path):
    # the shipped spec by name (package data): default, 40 samples x 7 strategies on the compiled loop
    samples = ensemble.load_spec(name).samples
    out = mr_cosim("ensemble", name, "--backend", "compiled", "--workers", "1", "--out", str(tmp_path / "e"),
                   cwd=tmp_path, timeout=600)
    assert f"{samples} samples ({samples} new)" in out
    assert (tmp_path / "e" / "summary.md").is_file()


def test_tune_on_a_tiny_spec(tmp_path):
    spec = tmp_path / "tiny.toml"
    spec.write_text(textwrap.dedent("""
        budget = 10
        population = 5
        candidates = 1
        strategies = ["passive"]
        [[train]]
        label = "noise"
        source = "band-limited"
        duration_s = 1.0
        rms_m_per_s2 = 0.5
        [[validation]]
        label = "Taft"
        source = "taft1952"
        pga_g = 0.3188
        [[test]]
        label = "Kanai-Tajimi"
        source = "kanai-tajimi"
        duration_s = 1.0
        rms_m_per_s2 = 0.5
        seed = 2
        [space.passive]
        "passive_voltage" = [0.0, 2.25, "linear"]
    """), encoding="utf-8")
    out = mr_cosim("tune", str(spec), "--workers", "1", "--out", str(tmp_path / "t"), cwd=tmp_path)
    assert "| passive | tuned |" in out
    assert (tmp_path / "t" / "best_parameters.toml").is_file()


@pytest.mark.parametrize("name", ["quick"])
def test_the_shipped_study_spec_runs_on_a_tiny_budget(name, tmp_path):
    # the smallest budget the spec allows (2 x its population): every phase, held-out ensemble included
    # (the quick spec: the default one's machinery on a few motions; the default spec's five seeds x nine
    # designs x 22 test motions take minutes even on this budget)
    budget = 2 * tune.load_study(name).population
    out = mr_cosim("tune", name, "--budget", str(budget), "--workers", "1", "--out", str(tmp_path / "t"), cwd=tmp_path,
                   timeout=600)
    for strategy in ("passive", "clipped-optimal", "adaptive"):
        assert f"| {strategy} | tuned |" in out
    assert (tmp_path / "t" / "best_parameters.toml").is_file()


def test_the_shipped_study_spec_loads_from_the_installed_package(tmp_path):
    proc = subprocess.run([sys.executable, "-c", "from cosim.studies import tune; s = tune.load_study('default'); "
                           "print(len(s.strategies), len(s.test), len(s.ensemble))"],
                          capture_output=True, text=True, cwd=tmp_path, env={**os.environ, "PYTHONPATH": ""})
    assert proc.returncode == 0, proc.stderr
    # the installed copy of the spec is the checkout's (nine designs, 22 test motions, 40 samples)
    spec = tune.load_study("default")
    assert proc.stdout.split() == [str(len(spec.strategies)), str(len(spec.test)), str(len(spec.ensemble))]
    assert proc.stdout.split() == ["9", "22", "40"]


def test_reproduce(tmp_path):
    out = mr_cosim("reproduce", "dyke1996", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert "wrote" in out and "| difference |" in out
    data = json.loads((tmp_path / "out" / "table.json").read_text(encoding="utf-8"))
    assert list(data["rows"]) == ["uncontrolled", "passive-off", "passive-on", "clipped-optimal"]
    assert (tmp_path / "out" / "table.md").is_file() and (tmp_path / "out" / "sensitivity.md").is_file()
