"""Files of time histories (cosim/master/results.py): both formats hold the values bit for bit,
a run streamed to a file chunk by chunk writes what the same run holds in memory (every
backend, both orders, any chunk size, decimation), the chunked summary is the summary, and bad
files (another format, cut short by a killed run) are one-line errors saying what they hold."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cosim.studies import experiments
from cosim import metrics, native
from cosim.master.backends import compiled
from cosim.scenarios import scenario as sc
from cosim.master import CoSimResult
from cosim.master.results import (CHUNK_ROWS, CutShortError, ResultsFileError, TimeHistoryWriter,
                                  read_time_histories)

needs_compiled = pytest.mark.skipif(native.c_compiler() is None and not compiled.available(),
                                    reason="no C compiler: the compiled backend is not available")


def _awkward_values(rows: int, cols: int, seed: int = 3) -> np.ndarray:
    """Doubles over the whole range, with subnormals, signed zeros and infinities: what a
    17-digit CSV and a binary file must both give back exactly."""
    rng = np.random.default_rng(seed)
    data = rng.standard_normal((rows, cols)) * 10.0 ** rng.integers(-307, 307, (rows, cols))
    data.flat[:6] = [5e-324, -0.0, 0.0, np.inf, -np.inf, np.finfo(float).max]
    return data


def _result(rows=2500, cols=4):
    time = np.arange(rows) * 1e-3
    return CoSimResult(time, [f"u.v[{j}]" for j in range(cols)], _awkward_values(rows, cols), np.arange(rows),
                       {"step_size_s": 1e-3})


@pytest.mark.parametrize("fmt", ["arrow", "csv"])
def test_both_formats_give_the_values_back_bit_for_bit(tmp_path, fmt):
    res = _result(rows=CHUNK_ROWS + 7)  # more than one chunk
    back = read_time_histories(res.write(tmp_path / f"r.{fmt}", fmt))
    assert back.names == res.names
    assert np.array_equal(back.data.view(np.int64), res.data.view(np.int64))  # -0.0 too
    assert np.array_equal(back.time, res.time)
    assert back.info["format"] == fmt


def test_the_csv_is_the_bytes_numpy_savetxt_writes_for_the_whole_table(tmp_path):
    """The CSV written chunk by chunk is the file the project wrote before, in one call."""
    res = _result(rows=CHUNK_ROWS + 3, cols=2)
    old = tmp_path / "old.csv"
    np.savetxt(old, np.column_stack([res.time, res.data]), delimiter=",", header=",".join(res.names),
               comments="", fmt="%.17g")
    assert res.write_csv(tmp_path / "new.csv").read_bytes() == old.read_bytes()


def test_the_format_is_told_by_the_content_not_the_name(tmp_path):
    res = _result(rows=10)
    path = res.write(tmp_path / "named.csv", "arrow")  # an Arrow file behind a .csv name
    assert read_time_histories(path).info["format"] == "arrow"


@pytest.mark.parametrize("content", [b"", b"PAR1\x15\x04", b"t,a\n0,1\n", b"\x89PNG\r\n\x1a\n", b"{\"rows\": 3}"])
def test_a_file_of_another_format_is_refused_in_one_line(tmp_path, content):
    path = tmp_path / "other.arrow"
    path.write_bytes(content)
    with pytest.raises(ResultsFileError) as err:
        read_time_histories(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    assert "not a file of time histories" in str(err.value)


def test_an_arrow_file_of_someone_else_is_refused(tmp_path):
    import pyarrow as pa

    path = tmp_path / "foreign.arrow"
    with pa.ipc.new_file(str(path), pa.schema([("time", pa.float64())])) as w:
        w.write_batch(pa.record_batch([pa.array([0.0, 1.0])], names=["time"]))
    with pytest.raises(ResultsFileError, match="not time histories of mr-cosim"):
        read_time_histories(path)


@pytest.mark.parametrize("fmt", ["arrow", "csv"])
def test_a_file_cut_short_says_what_it_holds(tmp_path, fmt):
    """A killed run leaves the file without its end: the reader says so, how many complete rows
    it holds and up to which time, and ``partial=True`` returns exactly those rows."""
    res = _result(rows=3 * CHUNK_ROWS + 11, cols=3)
    raw = res.write(tmp_path / f"full.{fmt}", fmt).read_bytes()
    for cut in (len(raw) // 2, len(raw) - 5):
        path = tmp_path / f"cut.{fmt}"
        path.write_bytes(raw[:cut])
        with pytest.raises(CutShortError) as err:
            read_time_histories(path)
        msg = str(err.value)
        rows = err.value.rows
        assert "\n" not in msg and "cut short" in msg and f"{rows} complete rows" in msg
        assert 0 < rows <= len(res)  # a cut in the Arrow footer leaves every batch
        assert f"t = 0 .. {res.time[rows - 1]:.6g} s" in msg
        part = read_time_histories(path, partial=True)
        assert len(part) == rows and part.info["cut_short"]
        assert np.array_equal(part.data.view(np.int64), res.data[:rows].view(np.int64))
    if fmt == "arrow":  # the batches are whole chunks: a cut inside the second keeps the first
        path.write_bytes(raw[:len(raw) // 2])
        assert len(read_time_histories(path, partial=True)) == CHUNK_ROWS


def test_a_file_cut_before_its_first_row(tmp_path):
    raw = _result(rows=10).write(tmp_path / "full.arrow").read_bytes()
    path = tmp_path / "cut.arrow"
    path.write_bytes(raw[:12])
    with pytest.raises(ResultsFileError, match="cut short before its first row"):
        read_time_histories(path)


def test_a_failing_run_leaves_no_file(tmp_path):
    path = tmp_path / "r.arrow"
    with pytest.raises(RuntimeError):
        with TimeHistoryWriter(path, ["a"]) as w:
            w.write([0.0], [[1.0]])
            raise RuntimeError("the run failed")
    assert not path.exists()


def _scenario(backend, order="gauss-seidel", duration=2.0):
    return sc.load("random").replace(simulation={"backend": backend, "duration_s": duration, "order": order})


@pytest.mark.parametrize("backend, order", [
    pytest.param("compiled", "gauss-seidel", marks=needs_compiled),
    pytest.param("compiled", "jacobi", marks=needs_compiled),
    ("direct", "gauss-seidel"),
    ("direct", "jacobi"),
])
@pytest.mark.parametrize("chunk_rows, decimation", [(1, 1), (333, 1), (100_000, 1), (50, 7)])
def test_a_streamed_run_writes_what_the_run_holds_in_memory(tmp_path, backend, order, chunk_rows, decimation):
    """The second implementation is the in-memory run of the same system: the file streamed
    chunk by chunk (the compiled loop's flush callback and second thread, the recorder's
    flushes at the progress reports) holds the same bits, rows and times."""
    s = _scenario(backend, order, duration=0.5 if backend == "direct" else 2.0)
    sim, duration = experiments.simulation(s, {})
    ref = sim.run(duration, decimation=decimation)
    with TimeHistoryWriter(tmp_path / "r.arrow", None, "arrow", sim.step_size_s) as w:
        streamed = sim.run(duration, decimation=decimation, sink=w, chunk_rows=chunk_rows)
    assert len(streamed) == 0 and w.rows == len(ref)
    back = read_time_histories(tmp_path / "r.arrow")
    assert back.columns == ref.columns
    assert np.array_equal(back.data, ref.data) and np.array_equal(back.time, ref.time)
    assert np.array_equal(back.steps, ref.steps)


@needs_compiled
def test_a_sink_that_fails_stops_the_compiled_loop_with_its_error():
    sim, duration = experiments.simulation(_scenario("compiled"), {})

    class Full:
        calls = 0

        def write(self, time, data):
            Full.calls += 1
            if Full.calls == 2:
                raise OSError("No space left on device")

    with pytest.raises(OSError, match="No space left"):
        sim.run(duration, sink=Full(), chunk_rows=100)
    assert Full.calls == 2  # the loop stopped at the next chunk: no more writes after the failure


@needs_compiled
def test_the_summary_made_chunk_by_chunk_is_the_summary(tmp_path):
    """run_scenario_to_file sums the metrics a chunk at a time; against metrics.summary of the
    whole run in memory: equal to 1e-12 relative (the integrals are added in another order:
    round-off of a few ulps per chunk), and with one chunk equal bit for bit."""
    import pyarrow as pa

    s = _scenario("compiled", duration=3.0)
    result, response = experiments.run_scenario(s, {})
    whole = metrics.summary(response)
    one, summary_one = experiments.run_scenario_to_file(s, {}, tmp_path / "one.arrow")
    assert summary_one == whole
    many, summary_many = experiments.run_scenario_to_file(s, {}, tmp_path / "many.arrow", chunk_rows=97)
    assert many.info["time_histories"]["rows"] == len(result)
    assert pa.ipc.open_file(str(tmp_path / "many.arrow")).num_record_batches == math.ceil(len(result) / 97)
    def same(got, want, key):
        if isinstance(want, dict):  # per damper: the same rule for each of its entries
            assert set(got) == set(want), key
            for k in want:
                same(got[k], want[k], f"{key}.{k}")
        elif isinstance(want, (list, float)):
            assert got == pytest.approx(want, rel=1e-12), key
        else:
            assert got == want, key

    for key, value in whole.items():
        same(summary_many[key], value, key)
    assert np.array_equal(read_time_histories(tmp_path / "many.arrow").data, result.data)


def test_summary_of_parts_rejects_an_empty_span():
    t = np.array([0.0, 1.0])
    ones = np.ones((2, 1))
    part = metrics.summary_parts(metrics.Response(t, ones, ones, ones, ones, None, None, None, (1.0,)))
    part["t1"] = part["t0"]
    with pytest.raises(ValueError, match="spans 0.0 s"):
        metrics.summary_of_parts([part])


def test_the_json_record_names_the_file(tmp_path):
    s = _scenario("direct", duration=0.2)
    result, summary = experiments.run_scenario_to_file(s, {}, tmp_path / "r.csv")
    doc = json.loads(result.write_json(tmp_path / "r.json", metrics=summary).read_text())
    assert doc["time_histories"] == {"file": "r.csv", "format": "csv", "rows": 201}
    assert doc["rows"] == 201 and "time_histories" not in doc["run"]
    assert math.isclose(doc["metrics"]["duration_s"], 0.2)


@needs_compiled
@pytest.mark.slow
def test_a_killed_run_leaves_a_file_that_says_what_it_holds(tmp_path):
    """``mr-cosim run`` killed (SIGKILL) while it writes an hour at 1 ms: the file it leaves is
    reported as cut short with the rows it holds, and those rows are the run's first rows (the
    same scenario run for 2 s in memory is the independent reference)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    scen = tmp_path / "hour.toml"
    scen.write_text('[simulation]\nbackend = "compiled"\nduration_s = 3600.0\n', encoding="utf-8")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cosim", "run", str(scen), "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    path = out / "hour.arrow"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and path.stat().st_size > 20e6:  # a few chunks written
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be killed: " + proc.stderr.read().decode()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    with pytest.raises(CutShortError) as err:
        read_time_histories(path)
    rows = err.value.rows
    assert rows >= CHUNK_ROWS and f"{rows} complete rows" in str(err.value)
    assert not (out / "hour.json").exists()  # the record is written when the run ends
    part = read_time_histories(path, partial=True)
    s = sc.load(scen).replace(simulation={"duration_s": 2.0})
    ref, _ = experiments.run_scenario(s, {})
    assert np.array_equal(part.data[:len(ref)], ref.data)


def test_the_ground_sampled_in_chunks_is_the_ground_sampled_at_once():
    """CoSimulation.ground_array samples a long motion a chunk of times at a time (bounded
    temporaries); the same bits as one call of the motion's ``at`` on the whole grid."""
    from cosim.master import simulation

    s = sc.load("random").replace(ground_motion={"duration_s": 2.0}, simulation={"backend": "direct"})
    sim, _ = experiments.simulation(s, {})
    n = 2 * simulation._GROUND_CHUNK + 17
    whole = sim.ground.at(np.arange(n + 1, dtype=float) * sim.step_size_s)
    assert np.array_equal(sim.ground_array(n), whole)
