"""``cosim.run``: the one public way to run a scenario (cosim/runs.py), which ``mr-cosim run``
uses. Checked against the step it wraps (the scenario's CoSimulation run by hand), bit for bit,
and for what it accepts."""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim import metrics, runs
from cosim.scenarios import scenario as sc

SHORT = {"simulation": {"duration_s": 0.3, "backend": "direct"}}


def _short(name="default"):
    return sc.load(name).replace(**SHORT)


def test_run_equals_the_co_simulation_built_by_hand():
    s = _short()
    result, summary = cosim.run(s)
    sim, duration = runs.simulation(s, {})
    by_hand = sim.run(duration)
    assert result.columns == by_hand.columns
    assert np.array_equal(result.data, by_hand.data)  # the same run: bit for bit
    assert summary == metrics.summary(runs.response_of(by_hand, s))  # the summary of that run


def test_run_takes_a_name_and_a_backend(tmp_path):
    s = _short()
    path = tmp_path / "s.toml"
    path.write_text('[simulation]\nduration_s = 0.3\nbackend = "fmu"\n', encoding="utf-8")
    by_file, _ = cosim.run(path, backend="direct")
    by_object, _ = cosim.run(s)
    assert np.array_equal(by_file.data, by_object.data)


def test_run_streams_to_a_file(tmp_path):
    s = _short()
    in_memory, _ = cosim.run(s)
    streamed, summary = cosim.run(s, path=tmp_path / "run.csv")
    assert streamed.info["time_histories"]["rows"] == len(in_memory.time)
    assert summary is not None


def test_native_controller_needs_the_fmu_backend():
    with pytest.raises(ValueError, match="needs backend 'fmu', not 'direct'"):
        cosim.run(_short(), native_controller=True)
