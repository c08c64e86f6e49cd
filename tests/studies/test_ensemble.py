"""Monte Carlo ensembles on Dask (cosim/studies/ensemble/).

The reference for every Dask run is the plain serial loop (``ensemble.run_serial``) on the same
samples: the results must be equal bit for bit (``==`` on every float), whatever worker ran a
sample, after a worker was killed, or after an interrupted and resumed run.
"""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cosim import cli
from cosim.studies import ensemble, experiments

SMALL_SPEC = """
    samples = 8
    seed = 11
    strategies = ["adaptive", "uncontrolled"]
    duration_s = 1.0

    [structure]
    masses = 0.3
    stiffnesses = 0.3
    damping = 0.3

    [damper.scatter]
    c0a = 0.2
    alpha_a = 0.2

    [[motion]]
    source = "elcentro"
    amplitude_scale = [0.7, 1.3]

    [[motion]]
    label = "noise"
    source = "band-limited"
    rms_m_per_s2 = [0.3, 0.7]
    duration_s = 1.0
"""


def write_spec(folder: Path, text: str = SMALL_SPEC, name: str = "small") -> Path:
    path = folder / f"{name}.toml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def comparable(row: dict) -> dict:
    """A row as stored (through JSON, whose float repr round-trips exactly) without its wall time."""
    row = json.loads(json.dumps(row))
    row.pop("wall_time_s")
    return row


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ensemble_spec")
    return ensemble.load_spec(write_spec(folder))


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    from cosim.builds import build

    folder = tmp_path_factory.mktemp("ensemble_fmus")
    build.build_all(folder, n_stories=3)
    return folder


@pytest.fixture(scope="module")
def serial(small, fmu_dir):
    with experiments.fmu_folder(3, fmu_dir) as paths:
        return {r["sample"]: comparable(r) for r in ensemble.run_serial(small, range(small.samples), paths)}


@pytest.fixture(scope="module")
def cluster():
    import logging

    from distributed import LocalCluster

    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                     silence_logs=logging.ERROR)
    yield c
    c.close()


def stored(path: Path) -> tuple[dict, list]:
    """(header, rows in file order) read independently of ensemble.read_results."""
    lines = path.read_text(encoding="utf-8").splitlines()
    return json.loads(lines[0]), [json.loads(line) for line in lines[1:]]


# -- the spec -----------------------------------------------------------------------------------
@pytest.mark.parametrize("change, key", [
    ("samples = 8", "samples = 0"),
    ('strategies = ["adaptive", "uncontrolled"]', 'strategies = ["adaptive", "fuzzy"]'),
    ("masses = 0.3", "masses = 1.5"),          # uniform scatter must stay < 1 (factors > 0)
    ("c0a = 0.2", "c0 = 0.2"),                 # not a Bouc-Wen parameter
    ("c0a = 0.2", "sigma_a = 0.2"),            # a LuGre parameter, the plant is Bouc-Wen
    ("duration_s = 1.0\n", "duration_s = 1.0\nwhatever = 1\n"),
    ('source = "elcentro"', 'source = "elcentro"\n    rms_m_per_s2 = 0.5'),  # not used by a record
    ("amplitude_scale = [0.7, 1.3]", "amplitude_scale = [1.3, 0.7]"),
])
def test_malformed_spec_is_one_line_error_naming_file_and_key(tmp_path, change, key):
    text = textwrap.dedent(SMALL_SPEC)
    old, new = textwrap.dedent(change), textwrap.dedent(key)
    assert old in text
    path = write_spec(tmp_path, text.replace(old, new, 1))
    with pytest.raises(ensemble.EnsembleError) as info:
        ensemble.load_spec(path)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    bad_key = new.strip().splitlines()[-1].split("=")[0].strip()
    assert bad_key in message


def test_cli_malformed_spec_writes_nothing(tmp_path, capsys):
    path = write_spec(tmp_path, SMALL_SPEC.replace("samples = 8", "samples = -1"))
    out = tmp_path / "out"
    assert cli.main(["ensemble", str(path), "--out", str(out)]) == 2
    assert "samples" in capsys.readouterr().err
    assert not out.exists()


def test_bad_scheduler_address_fails_before_any_output(small, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ensemble.EnsembleError, match="tcp://127.0.0.1:9"):
        ensemble.run_ensemble(small, out, scheduler="tcp://127.0.0.1:9", connect_timeout_s=2.0)
    assert not out.exists()


def test_shipped_spec_loads_with_the_frozen_ablation():
    spec = ensemble.load_spec("default")
    assert {"uncontrolled", "adaptive", "adaptive-frozen", "clipped-optimal"} <= set(spec.strategies)
    assert spec.plant == "spencer1997"


# -- sampling -----------------------------------------------------------------------------------
def test_uniform_and_lognormal_factors_have_the_stated_moments(tmp_path):
    """Uniform 1 + r U(-1, 1): within [1 - r, 1 + r], mean 1, sd r / sqrt(3); lognormal: mean 1,
    cv r. 4000 draws (12000 per story set): the sample-mean tolerance is 5 standard errors."""
    n = 4000
    for dist, r in (("uniform", 0.3), ("lognormal", 0.3)):
        text = SMALL_SPEC.replace("[structure]", f'[structure]\n    distribution = "{dist}"')
        spec = ensemble.load_spec(write_spec(tmp_path, text.replace("samples = 8", f"samples = {n}")))
        nominal = experiments.structure_params(spec.base).stiffnesses_N_per_m
        f = np.array([[ensemble.sample_parameters(spec, i)["parameters"][f"structure.stiffness[{k}]"] / nominal[k - 1]
                       for k in (1, 2, 3)] for i in range(n)]).ravel()
        sd = r / math.sqrt(3) if dist == "uniform" else r
        assert abs(f.mean() - 1.0) < 5 * sd / math.sqrt(f.size)
        assert abs(f.std() / sd - 1.0) < 0.05  # sd of a sample sd ~ 1/sqrt(2N) = 0.6 %; 0.05 is 8 of those
        if dist == "uniform":
            assert f.min() >= 1 - r and f.max() <= 1 + r


def test_sampling_depends_only_on_seed_and_sample_id(small):
    forward = [ensemble.sample_parameters(small, i) for i in range(small.samples)]
    backward = [ensemble.sample_parameters(small, i) for i in reversed(range(small.samples))][::-1]
    assert forward == backward
    assert forward[0]["parameters"] != forward[1]["parameters"]
    # sample i uses motion family i mod 2
    assert [p["motion"] for p in forward[:2]] == ["elcentro", "noise"]


def test_only_the_plant_changes(small):
    """The ShearFrame and the MRDamper get the sampled values; the controller keeps its nominal
    model: its nominal.* matrices are the base scenario's building, not the sample's (and no
    structure_initial / damper_initial override)."""
    from cosim.scenarios import scenario as sc
    from fmus.structure import shear_frame_fmu

    drawn = ensemble.sample_parameters(small, 3)["parameters"]
    s = ensemble.sample_scenarios(small, 3)["adaptive"]
    params = experiments.instance_parameters(s)
    # the sampled story values, written as the structure FMU's matrices: K33 = k3
    assert params["structure"]["stiffness_matrix[3,3]"] == drawn["structure.stiffness[3]"]
    assert params["damper"]["boucwen.c0a"] == drawn["damper.boucwen.c0a"]
    base = shear_frame_fmu.matrix_parameters(sc.structure_matrices(small.base))
    nominal = {k[len("nominal."):]: v for k, v in params["controller"].items() if k.startswith("nominal.")}
    assert nominal == base
    assert nominal["stiffness_matrix[3,3]"] != drawn["structure.stiffness[3]"]
    assert not any(k.startswith(("structure_initial", "damper_initial")) for k in params["controller"])


# -- Dask ---------------------------------------------------------------------------------------
def test_local_cluster_equals_serial_loop_bit_for_bit(small, serial, fmu_dir, tmp_path):
    assert small.resolved_backend() == "compiled"  # a C compiler is here: "auto" runs the C loop
    report = ensemble.run_ensemble(small, tmp_path, workers=2, fmu_dir=fmu_dir)
    header, rows = stored(report["path"])
    assert header["spec_hash"] == small.spec_hash()
    assert header["backend"] == "compiled"
    assert sorted(r["sample"] for r in rows) == list(range(8))
    assert {r["sample"]: comparable(r) for r in rows} == serial


def test_fmu_backend_on_the_cluster_equals_the_compiled_rows(small, serial, fmu_dir, tmp_path):
    """The FMUs on Dask workers (the worker plugin path) give the rows of the compiled loop,
    bit for bit: the compiled loop is bit-identical to the direct backend, and the direct
    backend to the FMUs (tests/master/test_compiled.py, tests/master/test_master.py)."""
    import dataclasses

    on_fmus = dataclasses.replace(small, backend="fmu")
    assert on_fmus.spec_hash() != small.spec_hash()  # results of two backends never share a file
    report = ensemble.run_ensemble(on_fmus, tmp_path, workers=2, fmu_dir=fmu_dir)
    header, rows = stored(report["path"])
    assert header["backend"] == "fmu"
    assert {r["sample"]: comparable(r) for r in rows} == serial


def test_compiled_chunks_are_four_per_worker_and_cover_every_sample():
    assert ensemble.chunks(range(40), "compiled", 2) == [list(range(k, k + 5)) for k in range(0, 40, 5)]
    assert ensemble.chunks([3, 1, 2], "fmu", 2) == [[3], [1], [2]]
    assert sum(ensemble.chunks(range(7), "compiled", 3), []) == list(range(7))


def test_killed_worker_is_retried_without_loss_or_duplicate(small, serial, fmu_dir, cluster, tmp_path):
    marker = tmp_path / "crashed"
    out = tmp_path / "out"
    ensemble.run_ensemble(small, out, scheduler=cluster.scheduler_address, fmu_dir=fmu_dir,
                          _crash_marker=str(marker), _crash_sample=2)
    assert marker.is_file()  # the first attempt at sample 2 did kill its worker
    _, rows = stored(out / ensemble.RESULTS_FILE)
    assert sorted(r["sample"] for r in rows) == list(range(8))
    assert {r["sample"]: comparable(r) for r in rows} == serial


def test_interrupted_run_resumes_to_the_uninterrupted_result(small, serial, fmu_dir, cluster, tmp_path):
    seen = []

    def stop_after_three(row):
        seen.append(row["sample"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ensemble.run_ensemble(small, tmp_path, scheduler=cluster.scheduler_address, fmu_dir=fmu_dir,
                              on_row=stop_after_three)
    path = tmp_path / ensemble.RESULTS_FILE
    _, rows = stored(path)
    assert [r["sample"] for r in rows] == seen
    with open(path, "a", encoding="utf-8") as fh:  # a crash in the middle of writing a row
        fh.write('{"sample": 7, "results": {"adapt')
    # a changed spec must not mix with these results, and must leave the file alone
    before = path.read_bytes()
    changed = ensemble.load_spec(write_spec(tmp_path, SMALL_SPEC.replace("seed = 11", "seed = 12"), "changed"))
    with pytest.raises(ensemble.EnsembleError, match="another spec"):
        ensemble.run_ensemble(changed, tmp_path, scheduler=cluster.scheduler_address, fmu_dir=fmu_dir)
    assert path.read_bytes() == before
    report = ensemble.run_ensemble(small, tmp_path, scheduler=cluster.scheduler_address, fmu_dir=fmu_dir)
    assert report["new"] == 5
    _, rows = stored(path)
    assert sorted(r["sample"] for r in rows) == list(range(8))
    assert {r["sample"]: comparable(r) for r in rows} == serial

    # everything done: the command only summarises; the medians are those of the stored rows
    assert cli.main(["ensemble", str(write_spec(tmp_path)), "--out", str(tmp_path),
                     "--scheduler", cluster.scheduler_address, "--fmus", str(fmu_dir)]) == 0
    _, rows = stored(path)
    assert len(rows) == 8
    lines = (tmp_path / "summary.csv").read_text(encoding="utf-8").splitlines()
    cell = next(line.split(",") for line in lines if line.startswith("all,adaptive,rms_a3_m_per_s2,value,"))
    assert float(cell[6]) == float(np.median([r["results"]["adaptive"]["rms_abs_accel_m_per_s2"][2] for r in rows]))
    for name in ("summary.md", "boxplot_peak_accel.png", "boxplot_rms_accel.png"):
        assert (tmp_path / name).stat().st_size > 0
