"""Shared fixtures: the FMUs are built once per test session, from the working tree."""

import pytest

from cosim import build, native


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
        pytest.skip("no C compiler: MRControllerNative.fmu cannot be built here")
    return native.build_native_fmu(tmp_path_factory.mktemp("native"), n_stories=3)


@pytest.fixture(scope="session")
def every_fmu_paths(fmu_paths, native_fmu):
    """The pythonfmu FMUs and MRControllerNative.fmu, by model name."""
    return {**fmu_paths, native.MODEL_IDENTIFIER: native_fmu}
