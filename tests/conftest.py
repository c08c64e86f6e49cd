"""Shared fixtures: the FMUs are built once per test session, from the working tree.

Also the rule that CI cannot pass by skipping: with ``CI=true`` in the environment (``.ci/run``
installs every tool the suite uses), a test or a test module that skips fails instead, with the
skip's reason, which names the missing tool. Outside CI a skip stays a skip.
"""

import os

import pytest

#: CI=true: a skip is a failure (see the module docstring)
STRICT = os.environ.get("CI", "").strip().lower() == "true"


def _strict(report):
    if STRICT and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"CI=true, so a skip fails the run: {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _strict(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    _strict(outcome.get_result())

from cosim.builds import build
from cosim import native


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """Folder holding every available pythonfmu FMU, built for 3 stories."""
    out = tmp_path_factory.mktemp("fmus")
    build.build_all(out, n_stories=3)
    return out


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir):
    return {p.stem: p for p in sorted(fmu_dir.glob("*.fmu"))}


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory):
    """MRControllerNative.fmu (the controller compiled from C), built for 3 stories."""
    if native.c_compiler() is None:
        pytest.skip("no C compiler (CC, cc or gcc on PATH): MRControllerNative.fmu cannot be built here")
    return native.build_native_fmu(tmp_path_factory.mktemp("native"), n_stories=3)


@pytest.fixture(scope="session")
def every_fmu_paths(fmu_paths, native_fmu):
    """The pythonfmu FMUs and MRControllerNative.fmu, by model name."""
    return {**fmu_paths, native.MODEL_IDENTIFIER: native_fmu}
