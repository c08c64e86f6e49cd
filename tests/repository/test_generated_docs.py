"""Docs that write themselves: every generated section is what ``mr-cosim docs`` writes now,
and the committed summaries it writes them from are what the commands produce.

* each FMU's variable table in its README, from the FMU's variable table;
* the results, study and ensemble pages' tables, from ``docs/data/compare/summary.md``,
  ``docs/data/study/summary.md``, ``docs/data/ensemble/summary.md``;
* the strategy table (docs/fmus.md) and the native header's constants, from the Python law;
* slow: a fresh ``mr-cosim compare`` (compiled backend) writes ``docs/data/compare/summary.md``
  again, every cell at its printed digits, and the orderings docs/results.md states hold in it.
"""

from __future__ import annotations

import re

import pytest

from cosim.builds import docs
from cosim import native
from cosim.master.backends import compiled
from cosim.scenarios import scenario as sc


def test_every_generated_section_is_current():
    stale = [str(p.relative_to(docs.ROOT)) for p in docs.write_all(check=True)]
    assert stale == [], f"stale generated sections (run `mr-cosim docs`): {stale}"


def test_mr_cosim_docs_check_exit_status(capsys):
    from cosim import cli

    assert cli.main(["docs", "--check"]) == 0
    assert "up to date" in capsys.readouterr().out


def test_variable_tables_list_every_variable_of_the_fmu():
    from fmus.controller import mr_controller_fmu

    text = (docs.ROOT / docs.FMU_READMES["MRController"]).read_text(encoding="utf-8")
    for v in mr_controller_fmu.variable_table(docs.DOC_STORIES):
        assert f"| `{v.name}` | {v.causality} |" in text


def _cells(path):
    rows = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("| El Centro |") or line.startswith("| random |"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[(cells[0], cells[1])] = cells[2:]
    return rows


@pytest.mark.slow
@pytest.mark.skipif(native.c_compiler() is None and not compiled.available(),
                    reason="no C compiler (CC, cc or gcc on PATH): the comparison is rerun on the compiled backend")
def test_fresh_compare_writes_the_committed_summary(tmp_path):
    from cosim.studies import experiments

    base = sc.Scenario().replace(simulation={"backend": "compiled"})
    experiments.compare(base, tmp_path, {})
    fresh, committed = _cells(tmp_path / "summary.md"), _cells(docs.ROOT / "docs" / "data" / "compare" / "summary.md")
    assert fresh.keys() == committed.keys() and len(committed) == 2 * len(experiments.COMPARE_CASES)
    for key, want in committed.items():
        for got_cell, want_cell in zip(fresh[key], want):
            if want_cell == "-":
                assert got_cell == "-"
                continue
            digits = len(want_cell.split(".")[1]) if "." in want_cell else 0
            # one unit of the last printed digit: a rerun on another libm may round the other way
            assert float(got_cell) == pytest.approx(float(want_cell), abs=10.0 ** -digits), (key, want_cell)
    # the orderings docs/results.md states, in the fresh run
    col = {name: i for i, name in enumerate(["pa1", "pa2", "pa3", "ra1", "ra2", "ra3"])}
    el = {k[1]: [float(x) for x in v[:6]] for k, v in fresh.items() if k[0] == "El Centro"}
    rnd = {k[1]: [float(x) for x in v[:6]] for k, v in fresh.items() if k[0] == "random"}
    # El Centro: adaptive below passive-on 1.0 V in the peak and the RMS of floors 2 and 3, above
    # it on floor 1 (peak and RMS)
    one_volt = el["passive-on 1.0 V"]
    assert all(el["adaptive"][col[c]] < one_volt[col[c]] for c in ("pa2", "pa3", "ra2", "ra3"))
    assert all(el["adaptive"][col[c]] > one_volt[col[c]] for c in ("pa1", "ra1"))
    # random: clipped-optimal's peaks below the adaptive ones on floors 2 and 3 (not improved),
    # above on floor 1
    assert all(rnd["clipped-optimal"][col[c]] < rnd["adaptive"][col[c]] for c in ("pa2", "pa3"))
    assert rnd["clipped-optimal"][col["pa1"]] > rnd["adaptive"][col["pa1"]]
    # the frozen ablation ("gains 0") has the higher peak on every floor of El Centro, on floors 2
    # and 3 of the random motion (floor 1: lower)
    assert all(el["adaptive"][col[c]] < el["adaptive, gains 0"][col[c]] for c in ("pa1", "pa2", "pa3"))
    assert all(rnd["adaptive"][col[c]] < rnd["adaptive, gains 0"][col[c]] for c in ("pa2", "pa3"))
    assert rnd["adaptive"][col["pa1"]] > rnd["adaptive, gains 0"][col["pa1"]]
    text = (docs.ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert re.search(r"3\.29 / 3\.37 / 3\.89 against 3\.25 /\s+3\.65 / 6\.45 m/s2", text)
    assert re.search(r"0\.565 against 0\.558", text)
