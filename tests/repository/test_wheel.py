"""The wheel users install holds every data file and every FMU source of the checkout.

The wheel is built from a copy of the source tree (``python -m build --wheel --no-isolation``:
the build tools come with the test extras, nothing is downloaded), and its file list is compared
with the files of the checkout, so that a data folder or source file added later and forgotten
in ``pyproject.toml``'s package data fails here. Compiled caches (``__pycache__``, ``*.pyc``) are
not sources.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: folders of the checkout whose every file must be in the wheel, at the same path
SHIPPED_TREES = ("cosim/data", "cosim/csrc", "fmus")
NOT_SOURCES = ("__pycache__",)


def checkout_files(tree: str) -> set[str]:
    base = ROOT / tree
    return {p.relative_to(ROOT).as_posix() for p in base.rglob("*")
            if p.is_file() and not any(part in NOT_SOURCES for part in p.parts) and p.suffix != ".pyc"}


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory):
    if importlib.util.find_spec("build") is None:
        pytest.skip("the 'build' package is not installed (pip install '.[test]' installs it)")
    src = tmp_path_factory.mktemp("src") / "mr-cosim"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".venv", ".ci-venv", "build", "dist",
                                                             "results", "*.egg-info", "__pycache__", "*.pyc"))
    out = tmp_path_factory.mktemp("dist")
    run = subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(out), str(src)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    wheels = list(out.glob("mr_cosim-*.whl"))
    assert len(wheels) == 1
    with zipfile.ZipFile(wheels[0]) as zf:
        return set(zf.namelist())


@pytest.mark.parametrize("tree", SHIPPED_TREES)
def test_every_file_of_the_tree_is_in_the_wheel(wheel_names, tree):
    files = checkout_files(tree)
    assert files  # the tree is there (a renamed folder must not make this pass)
    missing = sorted(files - wheel_names)
    assert not missing, f"not in the wheel (pyproject.toml package data?): {missing}"

