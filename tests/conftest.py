"""Shared fixtures: the FMUs are built once per test session, from the working tree."""

import pytest

from cosim import build


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """Folder holding every available FMU, built for 3 stories."""
    out = tmp_path_factory.mktemp("fmus")
    build.build_all(out, n_stories=3)
    return out


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir):
    return {p.stem: p for p in sorted(fmu_dir.glob("*.fmu"))}
