"""A fuzzer of the FMI 2.0 co-simulation interface of one FMU (Hypothesis, seeded, no database).

Run as a program, in a process of its own (a crash of the FMU then takes down only this
process, and the sanitizer build runs with libasan preloaded)::

    python tests/fmi/fmi_fuzz.py FMU [--examples N] [--seed S] [--steps K]

Each example is one instance of the FMU driven by a random sequence of FMI calls: parameters
set to values inside and outside their declared range (defaults, scaled defaults, extreme
finite magnitudes, denormals, 0, -0, NaN, +-inf; integer codes outside the declared range),
inputs set to random values (plausible, huge, NaN, inf), steps of random size (the default,
tiny, huge, 0, negative, NaN, inf), fmi2GetFMUstate / fmi2SetFMUstate / fmi2FreeFMUstate,
fmi2Reset, fmi2Terminate, fmi2EnterInitializationMode / fmi2ExitInitializationMode, in any
order, legal or not. The invariants checked after every call:

* the process survives (a crash is the subprocess's exit status; the sequence being run is
  printed before it runs, with ``--trace``);
* no call returns fmi2Fatal;
* a call that returns fmi2OK or fmi2Warning leaves every output finite (all outputs are read,
  with fmi2GetReal / fmi2GetInteger, after each such call once the instance is initialised);
* an illegal call (fmi2DoStep before initialisation; setting a fixed parameter after it)
  returns a status other than fmi2OK, or logs a line with status Error or Discard.

The recovery after fmi2Discard (restore a saved state, or fmi2Reset) is checked by
tests/fmi/test_fuzz_fmi.py, where a reference run is at hand.

A broken invariant makes Hypothesis shrink the sequence and print the smallest one it found
(``Falsifying example: ...``) with the broken invariant; the program then exits 1. Otherwise it
prints one line of JSON: examples, calls, steps and statuses counted.
"""

from __future__ import annotations

import argparse
import collections
import ctypes
import json
import math
import os
import shutil
import sys
import tempfile
import time
import traceback

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2FMUstate,
    fmi2Real,
    fmi2Integer,
    fmi2ValueReference,
)
from fmpy import calloc, free

from cosim.builds.fmi_host import release_pythonfmu_state
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
DEFAULT_STEP = 1e-3

#: extreme values a parameter or an input may receive, whatever its rule
EXTREMES = (0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300, 1e300, -1e300, 1e308, -1e308,
            1.7976931348623157e308, math.nan, math.inf, -math.inf)
STEP_SIZES = (DEFAULT_STEP, DEFAULT_STEP, DEFAULT_STEP, 1e-6, 5e-324, 0.05, 1.0, 1e3, 1e300, 0.0, -1e-3,
              math.nan, math.inf)


#: a plausible amplitude of an input, by unit
_AMPLITUDE = {"m": 1e-2, "m/s": 1e-1, "m/s2": 5.0, "N": 1e3, "V": 2.0}


class InvariantBroken(AssertionError):
    """An invariant of the FMI interface does not hold."""


class Harness:
    """One FMU extracted once, its library loaded once; each example instantiates it afresh.

    Parameters
    ----------
    path : str
        The ``.fmu`` file, or a folder holding an extracted one.
    """

    def __init__(self, path: str):
        self._own_dir = not os.path.isdir(path)  # an extracted FMU is used where it is
        if self._own_dir:
            self.dir = tempfile.mkdtemp(prefix="fmi-fuzz-")
            extract(path, self.dir)
        else:
            self.dir = path
        self.md = read_model_description(os.path.join(self.dir, "modelDescription.xml"))
        self.vars = self.md.modelVariables
        self.params = [v for v in self.vars if v.causality == "parameter"]
        self.inputs = [v for v in self.vars if v.causality == "input"]
        self.outputs = [v for v in self.vars if v.causality == "output"]
        self.real_out = [v.valueReference for v in self.outputs if v.type == "Real"]
        self.int_out = [v.valueReference for v in self.outputs if v.type == "Integer"]
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="fuzzed")
        self.log: list[tuple[int, str]] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.raw = {name: getattr(self.fmu.dll, name) for name in (
            "fmi2DoStep", "fmi2SetReal", "fmi2SetInteger", "fmi2GetReal", "fmi2GetInteger", "fmi2Reset",
            "fmi2Terminate", "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
            "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate")}
        self.counts: collections.Counter = collections.Counter()
        self.scale = [_AMPLITUDE.get(v.unit or "", 1.0) if v.type == "Real" else 1.0 for v in self.inputs]

    def _on_log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.log.append((status, text))

    def close(self):
        # what a Python host of pythonfmu 0.7.0 FMUs must do once their instances are freed (a
        # use-after-free at process exit in its library, which aborts the host at random:
        # cosim.builds.fmi_host.release_pythonfmu_state, as the master's own host does)
        release_pythonfmu_state(self.fmu.dll)
        self.fmu.freeLibrary()
        if self._own_dir:
            shutil.rmtree(self.dir, ignore_errors=True)

    # -- raw calls (statuses, never exceptions) ------------------------------------------------
    def call(self, name, *args) -> int:
        status = int(self.raw[name](self.fmu.component, *args))
        self.counts[f"{name}:{STATUS[status] if 0 <= status < 6 else status}"] += 1
        if status == FATAL:
            raise InvariantBroken(f"{name}{args!r} returned Fatal; log: {self.log[-3:]}")
        return status

    def set_value(self, var, value) -> int:
        vr = (fmi2ValueReference * 1)(var.valueReference)
        if var.type == "Integer":
            return self.call("fmi2SetInteger", vr, 1, (fmi2Integer * 1)(int(value)))
        return self.call("fmi2SetReal", vr, 1, (fmi2Real * 1)(float(value)))

    def check_outputs(self, after: str) -> None:
        """Every output finite (reads that fail are themselves not OK: not checked further)."""
        if self.real_out:
            n = len(self.real_out)
            vr = (fmi2ValueReference * n)(*self.real_out)
            values = (fmi2Real * n)()
            if self.call("fmi2GetReal", vr, n, values) <= WARNING:
                for ref, value in zip(self.real_out, values):
                    if not math.isfinite(value):
                        name = next(v.name for v in self.outputs if v.valueReference == ref)
                        raise InvariantBroken(f"after {after} returned OK: output {name} = {value!r} is not finite; "
                                              f"log: {self.log[-3:]}")
        if self.int_out:
            n = len(self.int_out)
            vr = (fmi2ValueReference * n)(*self.int_out)
            values = (fmi2Integer * n)()
            self.call("fmi2GetInteger", vr, n, values)

    # -- one example --------------------------------------------------------------------------
    def run(self, ops) -> None:
        """Instantiate, play ``ops``, free: raise InvariantBroken when an invariant breaks."""
        self.log.clear()
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        states = []
        phase = "instantiated"  # -> "init" (setup + enter) -> "ready" or "failed" (exit) -> "terminated"
        try:
            for op in ops:
                kind = op[0]
                self.counts[f"op:{kind}"] += 1
                n_log = len(self.log)
                if kind == "param":
                    _, j, value = op
                    var = self.params[j % len(self.params)]
                    status = self.set_value(var, value)
                    if phase in ("ready", "terminated") and status <= WARNING:
                        if not any(s >= DISCARD for s, _ in self.log[n_log:]):
                            raise InvariantBroken(f"setting fixed parameter {var.name} = {value!r} after "
                                                  "initialisation returned OK and logged no error")
                elif kind == "input" and self.inputs:
                    _, j, value = op
                    self.set_value(self.inputs[j % len(self.inputs)], value)
                elif kind == "init":
                    status = max(self.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0),
                                 self.call("fmi2EnterInitializationMode"))
                    if phase == "instantiated":
                        phase = "init"
                    elif phase != "init" and status <= WARNING and not any(s >= ERROR for s, _ in self.log[n_log:]):
                        raise InvariantBroken(f"fmi2SetupExperiment + fmi2EnterInitializationMode in phase {phase!r} "
                                              f"returned {STATUS[status]} and logged no error")
                elif kind == "exit":
                    status = self.call("fmi2ExitInitializationMode")
                    refused = status > WARNING or any(s >= ERROR for s, _ in self.log[n_log:])
                    if phase != "init" and not refused:
                        raise InvariantBroken(f"fmi2ExitInitializationMode in phase {phase!r} returned "
                                              f"{STATUS[status]} and logged no error")
                    if phase == "init":
                        # pythonfmu cannot return fmi2Error here: a refusal is an error logged
                        phase = "failed" if refused else "ready"
                elif kind == "step":
                    _, h, t = op
                    status = self.call("fmi2DoStep", ctypes.c_double(t), ctypes.c_double(h), 1)
                    self.counts["steps"] += 1
                    if phase != "ready" and status <= WARNING:
                        if not any(s >= DISCARD for s, _ in self.log[n_log:]):
                            raise InvariantBroken(f"fmi2DoStep(t = {t!r}, h = {h!r}) in phase {phase!r} returned "
                                                  f"{STATUS[status]} and logged no error")
                    if status <= WARNING and phase == "ready":
                        self.counts["ok_steps"] += 1
                        self.check_outputs(f"fmi2DoStep(t = {t!r}, h = {h!r})")
                    continue
                elif kind == "run":  # a stretch of ordinary steps with plausible inputs
                    _, k, amplitude = op
                    for i in range(k):
                        for j, var in enumerate(self.inputs):
                            self.set_value(var, amplitude * self.scale[j] * math.sin(0.05 * i * (j + 1)))
                        status = self.call("fmi2DoStep", ctypes.c_double(i * DEFAULT_STEP), ctypes.c_double(DEFAULT_STEP), 1)
                        self.counts["steps"] += 1
                        if status > WARNING:
                            break
                        if phase == "ready":
                            self.counts["ok_steps"] += 1
                            self.check_outputs(f"fmi2DoStep number {i + 1} of {op!r}")
                        elif not any(s >= DISCARD for s, _ in self.log[n_log:]):
                            raise InvariantBroken(f"fmi2DoStep in phase {phase!r} returned OK and logged no error")
                elif kind == "get_state":
                    state = fmi2FMUstate()
                    if self.call("fmi2GetFMUstate", ctypes.byref(state)) <= WARNING:
                        states.append((state, phase))
                elif kind == "set_state" and states:
                    state, saved_phase = states[op[1] % len(states)]
                    if self.call("fmi2SetFMUstate", state) <= WARNING and phase != "init":
                        phase = saved_phase  # (initialisation mode is not part of a saved state)
                elif kind == "free_state" and states:
                    state, _ = states.pop(op[1] % len(states))
                    self.call("fmi2FreeFMUstate", ctypes.byref(state))
                elif kind == "reset":
                    if self.call("fmi2Reset") <= WARNING:
                        phase = "instantiated"
                elif kind == "terminate":
                    if self.call("fmi2Terminate") <= WARNING and phase == "ready":
                        phase = "terminated"
                if phase == "ready":
                    self.check_outputs(repr(op))
        finally:
            for state, _ in states:
                self.call("fmi2FreeFMUstate", ctypes.byref(state))
            self.fmu.fmi2FreeInstance(self.fmu.component)


def _value_for(var) -> st.SearchStrategy:
    """Values for one parameter or input: its start, scaled starts, declared bounds, extremes."""
    if var.type == "Integer":
        lo = int(var.min) if var.min is not None else -3
        hi = int(var.max) if var.max is not None else 3
        start = int(var.start or 0)
        keep = st.just(start)
        return st.one_of(keep, keep, keep, st.integers(lo, hi), st.sampled_from([lo - 1, hi + 1, -2 ** 31, 2 ** 31 - 1]))
    start = float(var.start) if var.start is not None else 0.0
    bounds = [float(b) for b in (var.min, var.max) if b is not None]
    scaled = st.builds(lambda k, s: start * 10.0 ** k * s, st.integers(-30, 30), st.sampled_from([1.0, -1.0]))
    near = st.builds(lambda f: start * f, st.floats(0.5, 2.0))
    keep = st.just(start)
    return st.one_of(keep, keep, keep, near, near, scaled, st.sampled_from(EXTREMES + tuple(bounds) or (0.0,)),
                     st.floats(allow_nan=True, allow_infinity=True))


def _input_value(var) -> st.SearchStrategy:
    """Values for an input: mostly plausible for its unit, sometimes absurd."""
    amplitude = _AMPLITUDE.get(getattr(var, "unit", None) or "", 1.0)
    plausible = st.floats(-amplitude, amplitude)
    return st.one_of(plausible, plausible, plausible, plausible, st.floats(-1e6 * amplitude, 1e6 * amplitude),
                     st.sampled_from(EXTREMES), st.floats(allow_nan=True, allow_infinity=True))


def operations(h: Harness, max_steps: int) -> st.SearchStrategy:
    """Random FMI call sequences for ``h``'s FMU: mostly a legal life cycle, with every kind of
    illegal or absurd call mixed in."""
    param = (st.integers(0, max(len(h.params) - 1, 0)).flatmap(
        lambda j: st.tuples(st.just("param"), st.just(j), _value_for(h.params[j]))) if h.params else st.nothing())
    inp = (st.integers(0, len(h.inputs) - 1).flatmap(
        lambda j: st.tuples(st.just("input"), st.just(j), _input_value(h.inputs[j]))) if h.inputs else st.nothing())
    usual = st.tuples(st.just("step"), st.just(DEFAULT_STEP), st.just(0.0))
    odd = st.tuples(st.just("step"), st.one_of(st.sampled_from(STEP_SIZES), st.floats(1e-9, 10.0)),
                    st.sampled_from([0.0, 0.5, 1e300, -1.0, math.nan]))
    stretch = st.tuples(st.just("run"), st.integers(1, 300), st.sampled_from([0.0, 0.3, 1.0, 3.0, 1e3, 1e150]))
    step = st.one_of(usual, usual, stretch, odd)
    misc = st.one_of(st.tuples(st.just("get_state")), st.tuples(st.just("set_state"), st.integers(0, 3)),
                     st.tuples(st.just("free_state"), st.integers(0, 3)), st.tuples(st.just("reset")),
                     st.tuples(st.just("terminate")), st.tuples(st.just("init")), st.tuples(st.just("exit")))
    setup = st.lists(param, max_size=3) if h.params else st.just([])
    calls = [step, step, step, step, step] + ([inp, inp, inp] if h.inputs else []) + [misc] + ([param] if h.params else [])
    body = st.lists(st.one_of(*calls), max_size=max_steps)
    # the usual order first (parameters, init, exit), then anything; sometimes no order at all
    ordered = st.builds(lambda a, b: a + [("init",)] + [("exit",)] + b, setup, body)
    # and a legal run with the default parameters: long stretches of OK steps to check
    legal = st.builds(lambda b: [("init",), ("exit",)] + b,
                      st.lists(st.one_of(stretch, usual, *([inp] if h.inputs else [])), max_size=8))
    return st.one_of(legal, ordered, ordered, ordered, body)


def fuzz(path: str, examples: int, seed_value: int, max_steps: int) -> dict:
    """Run the fuzzer on one FMU; raise InvariantBroken (after shrinking) if an invariant breaks.

    Parameters
    ----------
    path : str
        The ``.fmu``.
    examples : int
        Hypothesis examples (each a fresh instance).
    seed_value : int
        Hypothesis seed.
    max_steps : int
        Longest call sequence after initialisation.

    Returns
    -------
    dict
        Counts: examples, calls by function and status, steps, OK steps, wall time.
    """
    h = Harness(path)
    t0 = time.perf_counter()
    n = [0]

    @seed(seed_value)
    @settings(max_examples=examples, database=None, deadline=None, derandomize=False, print_blob=False,
              suppress_health_check=list(HealthCheck), phases=[Phase.generate, Phase.shrink])
    @given(operations(h, max_steps))
    def check(ops):
        n[0] += 1
        h.run(ops)

    try:
        check()
    finally:
        h.close()
    counts = dict(sorted(h.counts.items()))
    return {"fmu": h.md.coSimulation.modelIdentifier, "examples": n[0], "steps": counts.get("steps", 0),
            "ok_steps": counts.get("ok_steps", 0), "seconds": round(time.perf_counter() - t0, 1), "counts": counts}


def main(argv=None) -> int:
    """The program: fuzz one FMU, print the counts as one JSON line (exit 0) or the smallest
    falsifying sequence (exit 1).

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments.

    Returns
    -------
    int
        Exit status.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmu")
    parser.add_argument("--examples", type=int, default=100)
    parser.add_argument("--seed", type=int, default=22)
    parser.add_argument("--steps", type=int, default=40, help="longest call sequence after initialisation")
    args = parser.parse_args(argv)
    try:
        summary = fuzz(args.fmu, args.examples, args.seed, args.steps)
    except Exception as exc:  # noqa: BLE001 - InvariantBroken, or Hypothesis's group of several
        print("INVARIANT BROKEN (the smallest failing call sequences Hypothesis found follow)", flush=True)
        print("".join(traceback.format_exception(exc)), flush=True)
        return 1
    print(json.dumps(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
