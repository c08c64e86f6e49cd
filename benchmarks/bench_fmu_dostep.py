"""Cost of one fmi2DoStep of each FMU through fmpy (median, microseconds).

Usage: python benchmarks/bench_fmu_dostep.py [--steps N] [--repeats R] [--fmus DIR]

For each FMU: R repeats of N communication steps of 1 ms with plausible inputs. Printed per FMU:
the median over repeats of the per-step median of (a) fmi2DoStep alone and (b) one full step
as a master makes it (fmi2SetReal of all inputs, fmi2DoStep, fmi2GetReal of all outputs), and
of the physics module's own step for comparison. The machine is shared and noisy: medians.
"""

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cosim.builds import build  # noqa: E402
from cosim.builds.fmi_host import FmuInstance  # noqa: E402

SIGNALS = {"m": (2e-3, 2.0), "m/s": (2e-2, 2.0), "m/s2": (1.0, 3.0), "N": (200.0, 1.5), "V": (1.0, 1.0)}


def inputs_at(names_units, k, h):
    out = []
    for name, unit in names_units:
        amp, freq = SIGNALS[unit]
        out.append((amp if unit == "V" else 0.0) + amp * math.sin(2 * math.pi * freq * k * h))
    return out


# Variants benchmarked per FMU: (label, parameters)
VARIANTS = {
    "MRController": [("passive", {"strategy": 1}), ("adaptive", {"strategy": 2}),
                     ("clipped-optimal", {"strategy": 3})],
    "MRDamper": [("Bouc-Wen", {"model": 2}), ("LuGre", {"model": 1})],
}
VARIANTS["MRControllerNative"] = VARIANTS["MRController"]  # in --fmus DIR if built with --native


def bench(path, steps, repeats, parameters=None, h=1e-3):
    do_step, full = [], []
    with FmuInstance(path, path.stem) as fmu:
        md = fmu.model_description
        ins = [(v.name, v.unit) for v in md.modelVariables if v.causality == "input"]
        in_vr = fmu.vrs([n for n, _ in ins])
        out_vr = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        raw = fmu.fmu
        fmu.setup(parameters=parameters)
        k = 0
        for _ in range(repeats):
            t_step, t_full = [], []
            for _ in range(steps):
                u = inputs_at(ins, k, h)
                t0 = time.perf_counter()
                raw.setReal(in_vr, u)
                t1 = time.perf_counter()
                raw.doStep(k * h, h)
                t2 = time.perf_counter()
                raw.getReal(out_vr)
                t3 = time.perf_counter()
                t_step.append(t2 - t1)
                t_full.append(t3 - t0)
                k += 1
            do_step.append(statistics.median(t_step))
            full.append(statistics.median(t_full))
    return statistics.median(do_step) * 1e6, statistics.median(full) * 1e6, len(in_vr), len(out_vr)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fmus", type=Path, default=None, help="folder with built FMUs (default: build fresh)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.fmus or Path(tmp)
        if args.fmus is None:
            build.build_all(folder)
        print(f"{'FMU':<30}{'doStep [us]':>13}{'set+doStep+get [us]':>22}{'inputs':>8}{'outputs':>9}")
        for path in sorted(folder.glob("*.fmu")):
            for label, params in VARIANTS.get(path.stem, [("", None)]):
                step_us, full_us, n_in, n_out = bench(path, args.steps, args.repeats, params)
                name = f"{path.stem} ({label})" if label else path.stem
                print(f"{name:<30}{step_us:>13.1f}{full_us:>22.1f}{n_in:>8}{n_out:>9}")
        print(f"(median over {args.repeats} repeats of the per-step median of {args.steps} steps of 1 ms)")


if __name__ == "__main__":
    main()
