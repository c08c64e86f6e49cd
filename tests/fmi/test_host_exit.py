"""Regression test for the pythonfmu 0.7.0 use-after-free at process exit in a Python host (see
``cosim.builds.fmi_host.release_pythonfmu_state`` and, inside the FMUs,
``fmus.fmu_support.hook_interpreter_shutdown``): valgrind sees it deterministically. The C-host
side is tests/c/test_c_host.py."""

import os
import shutil
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import sys
    from cosim.builds import fmi_host
    if sys.argv[2] == "without":
        fmi_host.release_pythonfmu_state = lambda dll: None   # the negative control
    with fmi_host.FmuInstance(sys.argv[1], "damper") as fmu:
        fmu.setup()
        for k in range(20):
            fmu.set({"displacement": 0.0, "velocity": 0.01, "voltage": 1.0})
            fmu.get(["force"])
            fmu.do_step(k * 1e-3, 1e-3)
""")


@pytest.mark.slow
def test_no_use_after_free_at_exit(fmu_paths, tmp_path):
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind not installed (Debian package valgrind; .ci/run installs it when it can)")
    script = tmp_path / "host.py"
    script.write_text(SCRIPT)

    def invalid_accesses(mode):
        env = dict(os.environ)
        env.pop("MR_COSIM_NO_EXIT_HOOK", None)
        if mode == "without":
            env["MR_COSIM_NO_EXIT_HOOK"] = "1"  # the FMUs' own hook (C hosts only) off too
        run = subprocess.run(["valgrind", "--error-exitcode=0", sys.executable, str(script),
                              str(fmu_paths["MRDamper"]), mode], capture_output=True, text=True, timeout=600,
                             env=env)
        # only the reports that name the library's exit path count (the dynamic loader's
        # own reads of rpath strings are a known valgrind false positive)
        return run.stderr.count("finalizePythonInterpreter"), run.returncode

    with_fix, rc = invalid_accesses("with")
    assert rc == 0 and with_fix == 0
    without_fix, _ = invalid_accesses("without")
    assert without_fix > 0  # the bug is real: without the workaround valgrind reports it


MAPPED = textwrap.dedent("""
    import sys
    from cosim.builds import fmi_host
    for k in range(3):  # three instances, each from its own extracted copy of the FMU
        with fmi_host.FmuInstance(sys.argv[1], "damper") as fmu:
            fmu.setup()
            fmu.do_step(0.0, 1e-3)
    with open("/proc/self/maps") as maps:
        print(len({line.split()[-2 if line.rstrip().endswith("(deleted)") else -1] for line in maps
                   if "/binaries/linux64/MRDamper.so" in line}))
""")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps")
def test_python_host_still_unloads_the_fmu_libraries(fmu_paths, tmp_path):
    """The FMUs' exit hook (``fmus.fmu_support.hook_interpreter_shutdown``) pins the library
    in memory, which only a C host needs: in a Python host, copies that fmpy frees are unloaded
    as before (glibc keeps the first, for its unique symbols), so a process that runs many
    simulations from freshly extracted FMUs does not keep every copy mapped."""
    script = tmp_path / "mapped.py"
    script.write_text(MAPPED)
    run = subprocess.run([sys.executable, str(script), str(fmu_paths["MRDamper"])], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert int(run.stdout.strip()) <= 1
