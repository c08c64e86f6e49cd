"""Ensemble throughput on Dask: samples per second on 1 and 2 workers, and Dask's overhead.

    python benchmarks/bench_ensemble.py [--samples 12] [--duration 2.0] [--spec default]

The same samples of the spec (shortened to ``--duration`` seconds of motion) are run three
ways, back to back in one process: a plain loop (``ensemble.run_serial``, no Dask), then
``ensemble.run_ensemble`` on a fresh LocalCluster of 1 and of 2 worker processes (one thread
each). The Dask times include connecting, building and broadcasting the FMUs, each worker's
first import and unpacking, and writing the results file with fsync per row; the cluster's
start-up is measured apart. Per-sample overhead = (1-worker time - loop time) / samples.
Target: 2 workers >= 1.8x the samples per second of 1 worker.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from pathlib import Path

from distributed import LocalCluster

from cosim import build, ensemble, experiments


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="default", help="ensemble spec (default: the shipped one)")
    ap.add_argument("--samples", type=int, default=12)
    ap.add_argument("--duration", type=float, default=2.0, help="seconds of motion per run (0: whole motion)")
    args = ap.parse_args(argv)
    import dataclasses

    spec = ensemble.load_spec(args.spec)
    spec = dataclasses.replace(spec, samples=args.samples, duration_s=args.duration)
    n = spec.samples
    with tempfile.TemporaryDirectory(prefix="bench_ensemble_") as tmp:
        tmp = Path(tmp)
        fmu_dir = tmp / "fmus"
        build.build_all(fmu_dir, n_stories=spec.base.structure.stories)
        with experiments.fmu_folder(spec.base.structure.stories, fmu_dir) as paths:
            t0 = time.perf_counter()
            serial = {r["sample"]: r for r in ensemble.run_serial(spec, range(n), paths)}
            t_loop = time.perf_counter() - t0
        times, starts = {}, {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
            starts[workers] = time.perf_counter() - t0
            try:
                t0 = time.perf_counter()
                report = ensemble.run_ensemble(spec, tmp / f"out{workers}", scheduler=cluster.scheduler_address,
                                               fmu_dir=fmu_dir)
                times[workers] = time.perf_counter() - t0
            finally:
                cluster.close()
            same = all({k: v for k, v in report["rows"][i].items() if k != "wall_time_s"}
                       == {k: v for k, v in serial[i].items() if k != "wall_time_s"} for i in range(n))
            if not same:
                print(f"WARNING: {workers} worker(s): results differ from the plain loop")
    runs = n * len(spec.strategies)
    print(f"ensemble {spec.name}: {n} samples x {len(spec.strategies)} strategies = {runs} co-simulations of "
          f"{args.duration:g} s (0 = whole motion)")
    print(f"{'how':<22}{'time [s]':>10}{'samples/s':>12}{'speed-up':>10}")
    print(f"{'plain loop (no Dask)':<22}{t_loop:>10.2f}{n / t_loop:>12.3f}{'':>10}")
    for w in (1, 2):
        print(f"{f'Dask, {w} worker(s)':<22}{times[w]:>10.2f}{n / times[w]:>12.3f}{times[1] / times[w]:>9.2f}x")
    print(f"LocalCluster start-up: {starts[1]:.2f} s (1 worker), {starts[2]:.2f} s (2 workers), not included above")
    print(f"Dask overhead per sample (1 worker vs plain loop): {1e3 * (times[1] - t_loop) / n:.0f} ms "
          f"({100 * (times[1] / t_loop - 1):.1f} % of the loop time)")
    print(f"target: 2 workers >= 1.8x of 1 worker: {'met' if times[1] / times[2] >= 1.8 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
