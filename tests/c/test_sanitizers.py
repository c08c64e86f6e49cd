"""MRControllerNative under AddressSanitizer and UndefinedBehaviorSanitizer (issue 22).

The controller FMU's shipped ``sources/`` are compiled again with gcc's
``-fsanitize=address,undefined`` (UBSan findings made fatal) and the FMI fuzzer
(tests/fmi/fmi_fuzz.py) drives that library in a Python process with libasan preloaded: zero
findings. The negative control plants an out-of-bounds read in a copy of the sources and
expects AddressSanitizer to stop the fuzzer with its report.

``MR_COSIM_FUZZ_EXAMPLES`` sets the fuzzer's budget as in tests/fmi/test_fuzz_fmi.py (here five
times it: the sanitized library is cheap to drive).
"""

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from cosim import native

HERE = Path(__file__).resolve().parent
FUZZER = HERE.parent / "fmi" / "fmi_fuzz.py"
#: the sanitized C library is cheap to drive (the Python host costs the time): five times the fuzzer's
#: per-FMU budget of tests/fmi/test_fuzz_fmi.py
EXAMPLES = 5 * int(os.environ.get("MR_COSIM_FUZZ_EXAMPLES", 150))
SEED = int(os.environ.get("MR_COSIM_FUZZ_SEED", 22))
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-fno-omit-frame-pointer", "-g", "-O1")
#: the lines of fmi2DoStep after which the negative control reads one element past a heap block
PLANT_AFTER = "double in[MRC_N_INPUTS];\n    char v[40];\n    int i;\n    (void)noSetFMUStatePriorToCurrentPoint;"
PLANT = ("{ volatile int past = 4; double *buf = (double *)calloc(4, sizeof *buf); "
         "volatile double leak = buf ? buf[past] : 0.0; free(buf); (void)leak; }")


def _runtime(name: str) -> str:
    """The sanitizer runtime gcc links, or skip naming what is missing."""
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("no C compiler (gcc): the sanitizer build needs gcc")
    path = subprocess.run([gcc, f"-print-file-name={name}"], capture_output=True, text=True).stdout.strip()
    if not os.path.isabs(path) or not os.path.exists(path):
        pytest.skip(f"no {name} (gcc's sanitizer runtime, Debian package libasan8/libubsan1 with gcc 12)")
    return path


def _sanitized_fmu(native_fmu: Path, dest: Path, plant: bool = False, flags=SANITIZE) -> Path:
    """The native FMU extracted into ``dest``, its library rebuilt from its own ``sources/``
    with the sanitizers (and, with ``plant``, the out-of-bounds read)."""
    with zipfile.ZipFile(native_fmu) as zf:
        zf.extractall(dest)
    src = dest / "sources"
    if plant:
        c_file = src / "fmi2_mrcontroller.c"
        text = c_file.read_text(encoding="utf-8")
        assert text.count(PLANT_AFTER) == 1
        c_file.write_text(text.replace(PLANT_AFTER, PLANT_AFTER + "\n    " + PLANT), encoding="utf-8")
    native.compile_shared_library(src, dest / "binaries" / "linux64" / f"{native.MODEL_IDENTIFIER}.so",
                                  compiler=shutil.which("gcc"), extra_flags=flags)
    return dest


def _fuzz_sanitized(folder: Path, libasan: str, examples: int):
    env = dict(os.environ, LD_PRELOAD=libasan,
               ASAN_OPTIONS="detect_leaks=0:halt_on_error=1:abort_on_error=0:exitcode=86",
               UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:exitcode=87")
    cmd = [sys.executable, str(FUZZER), str(folder), "--examples", str(examples), "--seed", str(SEED)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env), " ".join(cmd)


def test_native_controller_under_sanitizers_has_no_finding(native_fmu, tmp_path):
    libasan = _runtime("libasan.so")
    _runtime("libubsan.so")
    folder = _sanitized_fmu(native_fmu, tmp_path / "asan")
    proc, cmd = _fuzz_sanitized(folder, libasan, EXAMPLES)
    assert proc.returncode == 0, (f"exit {proc.returncode}; replay with LD_PRELOAD={libasan}: {cmd}\n"
                                  f"{proc.stdout[-4000:]}\n{proc.stderr[-8000:]}")
    assert "AddressSanitizer" not in proc.stderr and "runtime error" not in proc.stderr
    print(f"\nMRControllerNative (ASan + UBSan): {proc.stdout.strip().splitlines()[-1][:200]}")


@pytest.mark.parametrize("only_asan", [False, True], ids=["asan+ubsan", "asan-alone"])
def test_negative_control_a_planted_out_of_bounds_read_is_caught(native_fmu, tmp_path, only_asan):
    """The CI build (both sanitizers) stops at the planted read: UBSan's object-size check sees it
    first (exit 87); AddressSanitizer alone reports it as a heap-buffer-overflow (exit 86). Either
    report points at the planted line in fmi2DoStep."""
    libasan = _runtime("libasan.so")
    _runtime("libubsan.so")
    flags = tuple(f for f in SANITIZE if "undefined" not in f) + ("-fsanitize=address",) if only_asan else SANITIZE
    folder = _sanitized_fmu(native_fmu, tmp_path / "planted", plant=True, flags=flags)
    proc, _ = _fuzz_sanitized(folder, libasan, 20)
    line = next(i for i, text in enumerate((folder / "sources" / "fmi2_mrcontroller.c").read_text().splitlines(), 1)
                if "volatile double leak" in text)
    assert proc.returncode == (86 if only_asan else 87), (proc.returncode, proc.stdout[-2000:], proc.stderr[-4000:])
    if only_asan:
        assert "AddressSanitizer: heap-buffer-overflow" in proc.stderr and "READ of size 8" in proc.stderr
        assert "fmi2DoStep" in proc.stderr  # the report's stack names the function the read is in
    assert re.search(rf"fmi2_mrcontroller\.c:{line}\b", proc.stderr)
