"""CI cannot pass by skipping (tests/conftest.py): with ``CI=true`` a test that skips because a
tool is missing fails the run, naming the tool; without it the skip stays a skip, naming it too.

Each case runs pytest in a subprocess on one of the suite's own tests with the tool hidden: PATH
holds an empty folder (the interpreter is started by its full path, so it needs no PATH) and CC
is unset. One case skips at collection (a module-level skip), one at set-up (a skipif marker).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]

CASES = {  # test id -> the tool its skip names
    "c/test_native_lqg.py": "no C compiler",                                             # collection
    "c/test_native_controller.py::test_no_memory_errors_or_leaks_under_valgrind": "valgrind",  # set-up
}


def run_hidden(test_id, tmp_path, ci):
    empty = tmp_path / "empty-path"
    empty.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k not in ("CC", "CI", "PYTEST_ADDOPTS")}
    env["PATH"] = str(empty)
    if ci:
        env["CI"] = "true"
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "-rs",
                           str(TESTS / test_id)], capture_output=True, text=True, timeout=300,
                          env=env, cwd=tmp_path)


@pytest.mark.parametrize("test_id", sorted(CASES))
def test_a_missing_tool_fails_under_ci_and_skips_outside(test_id, tmp_path):
    tool = CASES[test_id]
    strict = run_hidden(test_id, tmp_path, ci=True)
    assert strict.returncode != 0, strict.stdout
    assert "CI=true, so a skip fails the run" in strict.stdout and tool in strict.stdout, strict.stdout
    relaxed = run_hidden(test_id, tmp_path, ci=False)
    # 5: pytest's "no tests ran", what a module skipped whole ends with
    assert relaxed.returncode in (0, 5), relaxed.stdout + relaxed.stderr
    assert "1 skipped" in relaxed.stdout and "SKIPPED" in relaxed.stdout and tool in relaxed.stdout, relaxed.stdout
