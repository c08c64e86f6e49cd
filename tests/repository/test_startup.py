"""Start-up costs only what a command uses: importing the package, the command line and
``mr-cosim run --help`` load none of the heavy libraries (checked in a fresh interpreter, where
``sys.modules`` shows what an import pulled in), and the constants the command line keeps to
itself, so as not to import the master, agree with the master's."""

from __future__ import annotations

import subprocess
import sys

import pytest

from cosim.builds import build
from cosim import cli
from cosim.studies import reproduce
from cosim.master import BACKENDS
from cosim.master.results import FORMATS, SUFFIXES

#: What no command should pay for unless it uses it (each costs 0.2-1.4 s to import on 2 cores).
HEAVY = ("scipy.signal", "scipy.stats", "scipy.optimize", "matplotlib", "dask", "distributed", "numpydoc",
         "pythonfmu.builder", "pyarrow")

#: What the command line itself must not import (the run command imports it when it runs).
HEAVY_FOR_THE_COMMAND_LINE = HEAVY + ("numpy", "scipy", "fmpy", "pythonfmu")

RUN_HELP = "import sys\nfrom cosim.cli import main\ntry:\n    main(['run', '--help'])\nexcept SystemExit:\n    pass\n"


def _loaded(code: str) -> set:
    proc = subprocess.run([sys.executable, "-c", code + "\nimport sys\nprint('\\n'.join(sys.modules))"],
                          capture_output=True, text=True, timeout=120, check=True)
    return set(proc.stdout.split())


@pytest.mark.parametrize("code, heavy", [
    ("import cosim", HEAVY_FOR_THE_COMMAND_LINE),
    ("import cosim.cli", HEAVY_FOR_THE_COMMAND_LINE),
    (RUN_HELP, HEAVY_FOR_THE_COMMAND_LINE),
    ("import cosim.master", HEAVY + ("fmpy",)),  # the FMU host imports fmpy when it loads an FMU
    ("import cosim.studies.experiments", HEAVY + ("fmpy",)),
    ("import cosim.master.backends.compiled, cosim.metrics, cosim.scenarios.scenario, cosim.scenarios.ground_motions", HEAVY),
    ("import cosim.studies.ensemble, cosim.studies.tune, cosim.studies.design", HEAVY),  # what every ensemble or study worker imports
])
def test_imports_load_no_heavy_library(code, heavy):
    loaded = _loaded(code)
    pulled = sorted(m for m in heavy if m in loaded)
    assert not pulled, f"{code.splitlines()[-1]!r} imports {pulled}"


#: What a run of the compiled backend loads no FMU for, so does not import: fmpy (the FMU host),
#: xml.sax.saxutils (through it urllib.request: the native FMU's model description), and of scipy
#: only scipy.linalg (the structure's matrix exponential, the controller's designs): not
#: scipy.fft or scipy.special (the band-limited motion is made with numpy's FFT).
NOT_FOR_A_COMPILED_RUN = ("fmpy", "xml.sax.saxutils", "urllib.request", "scipy.fft", "scipy.special")
#: What a compiled run does import of HEAVY: pythonfmu.builder, because the run reads the FMU
#: modules' variable tables (the FMUs' parameter names and the controller's outputs), which
#: define the pythonfmu Fmi2Slave classes, and the pythonfmu package imports its builder.
_FOR_A_COMPILED_RUN = ("pythonfmu.builder",)

_SCENARIO = ('name = "startup"\n[ground_motion]\nsource = "band-limited"\nduration_s = 1.0\n'
             'f_low_hz = 0.5\nf_high_hz = 30.0\nrms_m_per_s2 = 0.5\nseed = 1\n')


@pytest.mark.parametrize("fmt, heavy", [
    ("csv", tuple(m for m in HEAVY if m not in _FOR_A_COMPILED_RUN) + NOT_FOR_A_COMPILED_RUN),
    ("arrow", tuple(m for m in HEAVY if m not in _FOR_A_COMPILED_RUN + ("pyarrow",)) + NOT_FOR_A_COMPILED_RUN),
])
def test_a_compiled_run_loads_only_what_it_uses(tmp_path, fmt, heavy):
    """``mr-cosim run`` of a band-limited scenario on the compiled backend, in a fresh
    interpreter: pyarrow only for an Arrow file, no FMU host, no scipy module beyond linalg."""
    scenario = tmp_path / "startup.toml"
    scenario.write_text(_SCENARIO, encoding="utf-8")
    loaded = _loaded(f"from cosim.cli import main\nmain(['run', {str(scenario)!r}, '--backend', 'compiled', "
                     f"'--format', {fmt!r}, '--out', {str(tmp_path / 'out')!r}])")
    assert (tmp_path / "out" / f"startup.{fmt}").is_file()  # the run ran
    pulled = sorted(m for m in heavy if m in loaded)
    assert not pulled, f"mr-cosim run --backend compiled --format {fmt} imports {pulled}"
    assert ("pyarrow" in loaded) == (fmt == "arrow")


def test_the_check_sees_a_heavy_import():
    """The check is not blind: importing the figures module does pull matplotlib in."""
    assert "matplotlib" in _loaded("import cosim.figures")


def test_command_line_constants_agree_with_the_package():
    assert cli.BACKEND_CHOICES == BACKENDS
    assert cli.DEFAULT_FMU_DIR == build.DEFAULT_OUT_DIR
    assert cli.TIME_HISTORY_SUFFIXES == SUFFIXES
    assert tuple(cli.TIME_HISTORY_SUFFIXES) == FORMATS
    assert cli.REPRODUCTIONS == reproduce.REPRODUCTIONS
