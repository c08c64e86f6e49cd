"""Ensemble throughput on Dask: samples per second on 1 and 2 workers, and Dask's overhead.

    python benchmarks/bench_ensemble.py [--samples 12] [--duration 2.0] [--spec default]

The same samples of the spec (shortened to ``--duration`` seconds of motion) are run three
ways, back to back in one process: a plain loop (``ensemble.run_serial``, no Dask), then
``ensemble.run_ensemble`` on a fresh LocalCluster of 1 and of 2 worker processes (one thread
each). Each cluster is warmed up first by a short ensemble of other samples (the workers'
first imports and FMU loads, paid once per worker, as the plain loop's process has paid them
too); the timed Dask runs include connecting, sending the FMUs, and writing the results file
with fsync per row. The cluster's start-up and warm-up are printed apart. Per-sample overhead
= (1-worker time - loop time) / samples.
Target: 2 workers >= 1.8x the samples per second of 1 worker. The spec runs on the FMU backend
whatever its ``backend`` says (the compiled one: benchmarks/bench_compiled.py).
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from pathlib import Path

from distributed import LocalCluster

from cosim.builds import build
from cosim.studies import ensemble, experiments


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="default", help="ensemble spec (default: the shipped one)")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--duration", type=float, default=2.0, help="seconds of motion per run (0: whole motion)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    import dataclasses

    spec = ensemble.load_spec(args.spec)
    # the FMU path on Dask (what this benchmark measures; the compiled backend, now the default
    # where a C compiler is found, is measured by benchmarks/bench_compiled.py)
    spec = dataclasses.replace(spec, samples=args.samples, duration_s=args.duration, backend="fmu")
    n = spec.samples
    with tempfile.TemporaryDirectory(prefix="bench_ensemble_") as tmp:
        tmp = Path(tmp)
        fmu_dir = tmp / "fmus"
        build.build_all(fmu_dir, n_stories=spec.base.structure.stories)
        with experiments.fmu_folder(spec.base.structure.stories, fmu_dir) as paths:
            # the reference results (and the plain loop's warm-up: imports, first FMU loads)
            serial = {r["sample"]: r for r in ensemble.run_serial(spec, range(n), paths)}
            t0 = time.perf_counter()  # the plain loop alone on the machine, before any cluster exists
            list(ensemble.run_serial(spec, range(n), paths))
            t_alone = time.perf_counter() - t0
        starts, warmups, clusters = {}, {}, {}
        loop_t, times = [], {1: [], 2: []}
        try:
            for workers in (1, 2):
                t0 = time.perf_counter()
                clusters[workers] = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                 dashboard_address=None, silence_logs=logging.ERROR)
                starts[workers] = time.perf_counter() - t0
                t0 = time.perf_counter()
                warm = dataclasses.replace(spec, samples=2 * workers, seed=spec.seed + 1)
                ensemble.run_ensemble(warm, tmp / f"warm{workers}", scheduler=clusters[workers].scheduler_address,
                                      fmu_dir=fmu_dir)
                warmups[workers] = time.perf_counter() - t0
            for r in range(args.repeats):  # the three ways back to back in each repeat: same load
                with experiments.fmu_folder(spec.base.structure.stories, fmu_dir) as paths:
                    t0 = time.perf_counter()
                    list(ensemble.run_serial(spec, range(n), paths))
                    loop_t.append(time.perf_counter() - t0)
                for workers in (1, 2):
                    t0 = time.perf_counter()
                    report = ensemble.run_ensemble(spec, tmp / f"out{workers}_{r}",
                                                   scheduler=clusters[workers].scheduler_address, fmu_dir=fmu_dir)
                    times[workers].append(time.perf_counter() - t0)
                    same = all({k: v for k, v in report["rows"][i].items() if k != "wall_time_s"}
                               == {k: v for k, v in serial[i].items() if k != "wall_time_s"} for i in range(n))
                    if not same:
                        print(f"WARNING: {workers} worker(s): results differ from the plain loop")
        finally:
            for c in clusters.values():
                c.close()
    import statistics

    med = statistics.median
    t_loop = med(loop_t)
    speedups = [a / b for a, b in zip(times[1], times[2])]
    overhead = (med(times[1]) - t_alone) / n
    runs = n * len(spec.strategies)
    print(f"ensemble {spec.name}: {n} samples x {len(spec.strategies)} strategies = {runs} co-simulations of "
          f"{args.duration:g} s (0 = whole motion); medians of {args.repeats} repeats")
    print(f"{'how':<22}{'time [s]':>10}{'samples/s':>12}{'speed-up':>10}")
    print(f"{'plain loop (no Dask)':<22}{t_alone:>10.2f}{n / t_alone:>12.3f}{'':>10}  (before any cluster)")
    print(f"{'plain loop, clusters up':<22}{t_loop:>10.2f}{n / t_loop:>12.3f}{'':>10}  (the schedulers' threads "
          "share this process)")
    print(f"{'Dask, 1 worker':<22}{med(times[1]):>10.2f}{n / med(times[1]):>12.3f}{1.0:>9.2f}x")
    print(f"{'Dask, 2 workers':<22}{med(times[2]):>10.2f}{n / med(times[2]):>12.3f}{med(speedups):>9.2f}x"
          f"  (per repeat: {', '.join(f'{x:.2f}' for x in speedups)})")
    print(f"LocalCluster start-up: {starts[1]:.2f} s (1 worker), {starts[2]:.2f} s (2 workers); warm-up "
          f"ensembles {warmups[1]:.2f} s and {warmups[2]:.2f} s: not included above")
    print(f"Dask overhead per sample (1 worker vs the plain loop alone): {1e3 * overhead:.0f} ms "
          f"({100 * overhead * n / t_alone:.1f} % of the loop time)")
    print(f"target: 2 workers >= 1.8x of 1 worker: {'met' if med(speedups) >= 1.8 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
