"""The native controller FMU against the Python one: doStep cost and closed-loop speed-up (issue 7).

Usage: python benchmarks/bench_native_controller.py [--steps N] [--repeats R] [--fmus DIR]

1. fmi2DoStep through fmpy, per strategy, for MRController.fmu (pythonfmu) and
   MRControllerNative.fmu (C): R repeats of N steps of 1 ms with plausible inputs, the two
   builds alternating repeat by repeat; printed: the median over repeats of the per-step median
   [us], of doStep alone and of set + doStep + get (one master step), and their ratio.
2. The default scenario (El Centro compressed 5x, Bouc-Wen damper, 1 ms, Gauss-Seidel) in our
   master with either controller, alternating run by run; printed: the median wall time per
   run, the real-time factor and the median per-pair speed-up (Python controller time / native
   controller time, each pair measured back to back under the same machine load), and the FMU
   path with the C controller over the direct backend (all physics in-process, no FMI).
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_cosim import one_run  # noqa: E402
from bench_fmu_dostep import bench  # noqa: E402

from cosim.builds import build  # noqa: E402
from cosim import native
from cosim.scenarios import scenario as sc  # noqa: E402



def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fmus", type=Path, default=None, help="folder with built FMUs, the native one included "
                    "(default: build fresh)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.fmus or Path(tmp)
        if args.fmus is None:
            build.build_all(folder)
            native.build_native_fmu(folder)
        py, c = folder / "MRController.fmu", folder / f"{native.MODEL_IDENTIFIER}.fmu"

        print("1. fmi2DoStep through fmpy [us] (median over repeats of the per-step median)")
        print(f"{'strategy':<17}{'Python doStep':>14}{'C doStep':>10}{'ratio':>7}{'Python step':>13}"
              f"{'C step':>8}{'ratio':>7}")
        for label, code in sc.STRATEGIES.items():
            per = {"py": ([], []), "c": ([], [])}
            for _ in range(args.repeats):
                for key, path in (("py", py), ("c", c)):
                    step_us, full_us, _, _ = bench(path, args.steps, 1, {"strategy": code})
                    per[key][0].append(step_us)
                    per[key][1].append(full_us)
            ps, pf = statistics.median(per["py"][0]), statistics.median(per["py"][1])
            cs, cf = statistics.median(per["c"][0]), statistics.median(per["c"][1])
            print(f"{label:<17}{ps:>14.2f}{cs:>10.2f}{ps / cs:>7.1f}{pf:>13.2f}{cf:>8.2f}{pf / cf:>7.1f}")
        print("(step = fmi2SetReal of the inputs + fmi2DoStep + fmi2GetReal of the outputs)")

        print("\n2. Closed loop, default scenario, FMU backend, recording every output")
        base = sc.Scenario(name="default")
        print(f"{'strategy':<17}{'Python ctl [s]':>15}{'C ctl [s]':>11}{'RTF Python':>12}{'RTF C':>7}{'speed-up':>10}"
              f"{'C/direct':>10}")
        for label, _ in sc.STRATEGIES.items():
            s = base.replace(controller={"strategy": label})
            paths_py = {p.stem: p for p in folder.glob("*.fmu")}
            paths_c = {**paths_py, "MRController": c}
            one_run(s, paths_py, "fmu", None)  # warm-up
            one_run(s, paths_c, "fmu", None)
            tp, tc, ratios, direct = [], [], [], []
            for _ in range(args.repeats):
                a, dur = one_run(s, paths_py, "fmu", None)
                b, _ = one_run(s, paths_c, "fmu", None)
                d, _ = one_run(s, paths_py, "direct", None)
                tp.append(a)
                tc.append(b)
                ratios.append(a / b)
                direct.append(b / d)
            mp, mc = statistics.median(tp), statistics.median(tc)
            print(f"{label:<17}{mp:>15.3f}{mc:>11.3f}{dur / mp:>12.1f}{dur / mc:>7.1f}{statistics.median(ratios):>10.2f}"
                  f"{statistics.median(direct):>10.2f}   (speed-up per pair {min(ratios):.2f}-{max(ratios):.2f})")
        print(f"(simulated {dur:.2f} s per run; speed-up = median over pairs of Python time / C time; C/direct = "
              "the FMU path with the C controller over the direct backend, issue 4's ratio)")


if __name__ == "__main__":
    main()
