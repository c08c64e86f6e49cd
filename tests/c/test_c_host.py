"""Every FMU that ``mr-cosim build --native`` writes, in a C host (tests/c/fmi2_cs_harness.c).

The pythonfmu FMUs run with libpython preloaded, as the README tells a C tool's user. Each run
is a subprocess and must exit with status 0: pythonfmu 0.7.0's export library corrupts the heap
at process exit in such a host (``fmus.fmu_support.hook_interpreter_shutdown`` works around
it, the valgrind test below shows the bug with the workaround off). Outputs are compared with
an independent host, fmpy in this Python process, fed the inputs the C host printed (%.17g:
every double exactly): the same Python code on the same numpy, so they must be bit-identical.

Cases: each FMU alone; every FMU at once in one process (the controller twice); each FMU
instantiated, freed and instantiated again in one process (library unloaded and loaded again
in between). MRControllerNative.fmu's win64 DLL under wine, in the same host built for win64:
tests/c/test_native_controller.py.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from cosim import native
from cosim.builds.fmi_host import FmuInstance
from fmus.fmu_support import NO_EXIT_HOOK_ENV

HARNESS_SRC = Path(__file__).parent / "fmi2_cs_harness.c"
H = 1e-3
STEPS = 400
#: every FMU the command writes; a new one must be added here (test_the_build_writes_these)
MODELS = ["GroundTable", "MRController", "MRControllerNative", "MRDamper", "ShearFrame"]

#: inputs as OFFSET + AMP sin(...): the size each quantity has in the benchmark; the voltage
#: stays inside the damper's 0..2.25 V command range
AMPLITUDE = {"displacement": (5e-3, 0.0), "velocity": (0.1, 0.0), "voltage": (1.0, 1.1),
             "ground_acceleration": (3.0, 0.0), "damper_force": (500.0, 0.0),
             "absolute_acceleration": (3.0, 0.0), "other_damper_force": (300.0, 0.0)}


def libpython() -> Path:
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    path = Path(sysconfig.get_config_var("LIBDIR") or "") / (name or "")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not path.is_file():
        pytest.skip(f"this Python ({sys.executable}) has no shared libpython to preload into a C host "
                    "(Debian package libpython3-dev, or a Python built with --enable-shared)")
    return path


def host_env() -> dict:
    """A C host's environment for pythonfmu FMUs: libpython preloaded, and the site-packages of
    this environment (numpy, scipy, pythonfmu) on the embedded interpreter's path."""
    env = dict(os.environ)
    env.pop(NO_EXIT_HOOK_ENV, None)
    env["LD_PRELOAD"] = str(libpython())
    paths = dict.fromkeys([sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    env["PYTHONPATH"] = os.pathsep.join([*paths, *filter(None, [os.environ.get("PYTHONPATH")])])
    return env


def io_spec(md):
    """The harness's IN and OUT arguments for one FMU, and the names they stand for."""
    ins, outs, spec = [], [], []
    for v in md.modelVariables:
        if v.causality == "input" and v.type == "Real":
            amp, off = AMPLITUDE[v.name.split("[")[0]]
            spec.append(f"{v.valueReference}:{amp!r}:{off!r}")
            ins.append(v.name)
        elif v.causality == "output" and v.type == "Real":
            outs.append(v)
    return ins, [v.name for v in outs], ",".join(spec) or "-", ",".join(str(v.valueReference) for v in outs) or "-"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The FMUs as the command writes them, each unzipped once."""
    if native.c_compiler() is None:
        pytest.skip("no C compiler (CC, cc or gcc on PATH): neither the C host nor MRControllerNative.fmu can be built")
    out = tmp_path_factory.mktemp("cli_build")
    run = subprocess.run([sys.executable, "-m", "cosim", "build", "--native", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    fmus = {p.stem: p for p in sorted(out.glob("*.fmu"))}
    return {name: (path, Path(extract(str(path), unzipdir=str(out / "unzipped" / name))))
            for name, path in fmus.items()}


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    cc = native.c_compiler()
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_cs_harness"
    proc = subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-I", str(native.NATIVE_DIR / "include"),
                           str(HARNESS_SRC), "-o", str(exe), "-ldl", "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr
    return exe


def run_host(harness, built, names, rounds=1, env=None, steps=STEPS, wrapper=()):
    """Run the C host on the named FMUs; return the process and, per (round, position), the
    rows (inputs, outputs) it printed."""
    args = [*wrapper, str(harness), str(steps), repr(H), str(rounds)]
    layout = []
    for name in names:
        md = read_model_description(str(built[name][0]))
        ins, outs, in_arg, out_arg = io_spec(md)
        args += [str(built[name][1]), "-", in_arg, out_arg]
        layout.append((len(ins), len(outs)))
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env or host_env())
    blocks: dict = {}
    for line in proc.stdout.splitlines():
        r, j, _k, *vals = line.split(",")
        blocks.setdefault((int(r), int(j)), []).append([float(x) for x in vals])
    parsed = {}
    for key, rows in blocks.items():
        n_in, _ = layout[key[1]]
        a = np.array(rows)
        parsed[key] = (a[:, :n_in], a[:, n_in:])
    return proc, parsed


def fmpy_run(built, name, inputs):
    """The reference: the same FMU file in fmpy (this process), fed the same input rows."""
    md = read_model_description(str(built[name][0]))
    ins, outs, _, _ = io_spec(md)
    rows = []
    with FmuInstance(built[name][0], "reference") as fmu:
        fmu.setup()
        for k in range(inputs.shape[0]):
            if ins:
                fmu.set(dict(zip(ins, inputs[k])))
            fmu.do_step(k * H, H)
            rows.append(fmu.get(outs))
    return np.array(rows, dtype=float)


@pytest.fixture(scope="module")
def references(built, harness):
    """Per FMU: the C host's single run (inputs, outputs) and fmpy's outputs on those inputs."""
    out = {}
    for name in MODELS:
        proc, parsed = run_host(harness, built, [name])
        assert proc.returncode == 0, f"{name}: exit status {proc.returncode}\n{proc.stderr[-3000:]}"
        inputs, outputs = parsed[(0, 0)]
        out[name] = (proc, inputs, outputs, fmpy_run(built, name, inputs))
    return out


def test_the_build_writes_these(built):
    assert sorted(built) == MODELS


@pytest.mark.parametrize("name", MODELS)
def test_each_fmu_exits_cleanly_with_the_fmpy_outputs(references, name):
    proc, inputs, outputs, reference = references[name]
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert outputs.shape == reference.shape and outputs.shape[0] == STEPS
    assert np.all(np.isfinite(outputs)) and np.max(np.abs(outputs)) > 0  # a real run, not zeros
    assert np.array_equal(outputs, reference)


def test_every_fmu_at_once_in_one_process(harness, built, references):
    names = [*MODELS, "MRController"]  # and a second instance of one FMU
    proc, parsed = run_host(harness, built, names)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for j, name in enumerate(names):
        _, inputs, _, reference = references[name]
        assert np.array_equal(parsed[(0, j)][0], inputs)
        assert np.array_equal(parsed[(0, j)][1], reference), name


@pytest.mark.parametrize("name", MODELS)
def test_instantiate_free_and_instantiate_again(harness, built, references, name):
    proc, parsed = run_host(harness, built, [name], rounds=2)
    assert proc.returncode == 0, proc.stderr[-3000:]
    reference = references[name][3]
    assert np.array_equal(parsed[(0, 0)][1], reference)
    assert np.array_equal(parsed[(1, 0)][1], reference)  # the second run starts from scratch too


@pytest.mark.slow
def test_the_exit_bug_is_real_and_the_hook_removes_it(harness, built):
    """valgrind (deterministic, unlike the abort itself): with the FMU's exit hook off, the
    library's destructor reads the freed block in finalizePythonInterpreter; with it, not. The
    bug is pythonfmu's, not scipy's: GroundTable, which imports neither numpy nor scipy (and
    exits 0 without the hook), shows the same invalid access."""
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind not installed (Debian package valgrind; .ci/run installs it when it can)")
    env = host_env()

    def reports(name: str, hook: bool):
        e = dict(env)
        if not hook:
            e[NO_EXIT_HOOK_ENV] = "1"
        proc, _ = run_host(harness, built, [name], env=e, steps=20, wrapper=("valgrind", "--error-exitcode=0"))
        return proc.returncode, proc.stderr.count("finalizePythonInterpreter")

    rc, with_hook = reports("ShearFrame", True)
    assert rc == 0 and with_hook == 0
    assert reports("ShearFrame", False)[1] > 0
    assert reports("GroundTable", False)[1] > 0
