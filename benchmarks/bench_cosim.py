"""Speed of the three-FMU co-simulation on the default scenario (issue 4's targets).

Usage: python benchmarks/bench_cosim.py [--repeats R] [--order gauss-seidel|jacobi] [--fmus DIR]
                                        [--baseline REV]

Default scenario: El Centro 1940 NS compressed five times (6.24 s), Spencer Bouc-Wen damper,
adaptive controller, 1 ms steps. Each repeat runs the FMU backend and the direct backend (the
same physics in-process, no FMI) back to back, so each ratio FMU/direct is measured in one run
under the same machine load. Printed: the median real-time factor of the FMU path (simulated
time / wall time; target >= 10) and the median ratio FMU path / direct (target <= 1.5), for
recording every output (what `mr-cosim compare` does) and recording nothing but time.

``--baseline REV`` also times the master of git revision REV (its ``cosim`` package, exported
with ``git archive`` into a temporary folder and imported under another name) on the same FMUs,
paired with the current master repeat by repeat (which of the two runs first alternates), and
prints both medians, both best times and the median ratio current / baseline of the pairs: a
restructuring of the master is "no slower" when the ratio is <= 1 within the spread of the
repeats.
"""

import argparse
import importlib
import io
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cosim.builds import build  # noqa: E402
from cosim.studies import experiments
from cosim.scenarios import scenario as sc  # noqa: E402
from cosim.master import CoSimulation  # noqa: E402


ROOT = Path(__file__).resolve().parent.parent


def baseline_master(rev, folder):
    """The ``CoSimulation`` class of revision ``rev``: its ``cosim`` package as ``cosim_baseline``."""
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "cosim"], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(folder, filter="data")
    (Path(folder) / "cosim").rename(Path(folder) / "cosim_baseline")
    sys.path.insert(0, str(folder))
    return importlib.import_module("cosim_baseline.master").CoSimulation


def one_run(s, paths, backend, record, cls=CoSimulation):
    motion = sc.ground_motion(s)
    sim = cls(experiments.instances(s), ground=motion, parameters=experiments.instance_parameters(s), backend=backend,
                       fmu_paths=paths, n_stories=3, step_size_s=s.simulation.step_s, order=s.simulation.order)
    t0 = time.perf_counter()
    sim.run(motion.duration_s, record=record)
    return time.perf_counter() - t0, motion.duration_s


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--order", default="gauss-seidel", choices=["gauss-seidel", "jacobi"])
    ap.add_argument("--fmus", type=Path, default=None)
    ap.add_argument("--baseline", default=None, metavar="REV",
                    help="also time the master of this git revision, interleaved (e.g. main)")
    args = ap.parse_args()
    s = sc.Scenario(name="default").replace(simulation={"order": args.order})
    with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as old:
        base = baseline_master(args.baseline, old) if args.baseline else None
        folder = args.fmus or Path(tmp)
        if args.fmus is None:
            build.build_all(folder)
        paths = {p.stem: p for p in folder.glob("*.fmu")}
        print(f"default scenario, {args.order}, 1 ms, {args.repeats} repeats (medians)")
        print(f"{'recording':<14}{'FMU [s]':>9}{'direct [s]':>12}{'RTF FMU':>9}{'RTF direct':>12}{'FMU/direct':>12}"
              f"{'us/step FMU':>13}")
        results = []
        for label, record in (("all outputs", None), ("time only", [])):
            one_run(s, paths, "fmu", record)  # warm-up (imports, first extraction)
            fmu_t, dir_t, ratios, base_t, vs_base = [], [], [], [], []
            if base is not None:
                one_run(s, paths, "fmu", record, base)
            for i in range(args.repeats):
                if base is not None and i % 2:  # baseline first on odd repeats: drift cancels
                    tb, _ = one_run(s, paths, "fmu", record, base)
                tf, dur = one_run(s, paths, "fmu", record)
                if base is not None:
                    if not i % 2:
                        tb, _ = one_run(s, paths, "fmu", record, base)
                    base_t.append(tb)
                    vs_base.append(tf / tb)
                td, _ = one_run(s, paths, "direct", record)
                fmu_t.append(tf)
                dir_t.append(td)
                ratios.append(tf / td)
            mf, md = statistics.median(fmu_t), statistics.median(dir_t)
            print(f"{label:<14}{mf:>9.3f}{md:>12.3f}{dur / mf:>9.1f}{dur / md:>12.1f}{statistics.median(ratios):>12.2f}"
                  f"{1e6 * mf / round(dur / 1e-3):>13.1f}")
            if base is not None:
                mb = statistics.median(base_t)
                results.append((label, mf, mb, min(fmu_t), min(base_t), statistics.median(vs_base)))
        for label, mf, mb, bf, bb, r in results:
            print(f"{label:<14} FMU path: this master median {mf:.3f} s (best {bf:.3f}), {args.baseline} median "
                  f"{mb:.3f} s (best {bb:.3f}); median ratio of the paired runs {r:.3f}")
        print(f"(simulated {dur:.2f} s = {round(dur / 1e-3)} steps per run; targets: RTF >= 10, FMU/direct <= 1.5)")


if __name__ == "__main__":
    main()
