"""Speed of the compiled backend (issue 15's targets), every figure measured in this one run.

Usage: python benchmarks/bench_compiled.py [--repeats R] [--evaluations E] [--chunk C] [--fmus DIR]

1. Real-time factor per core on the default scenario (El Centro 1940 NS compressed five times,
   6.24 s, Spencer Bouc-Wen damper, adaptive controller, 1 ms, every output recorded as
   ``mr-cosim compare`` does), backends direct, FMU and compiled, run back to back in each
   repeat so that the ratios are measured under the same load; the wall time is that of
   ``CoSimulation.run`` (the compiled backend's parameter checks and preparation included).
   Target: compiled RTF >= 300.
2. Tuning-objective evaluations per second (:mod:`cosim.studies.design`: El Centro plus the 10 s random
   motion, 16.2 simulated seconds per evaluation; the adaptive strategy with varied reference
   damping) on a Dask LocalCluster of 1 and of 2 worker processes, chunks of C parameter sets
   per task (one batch call of the compiled loop each), after a warm-up task per worker.
   Targets: >= 30 evaluations per second on 2 cores; 2 workers >= 1.8x one worker.
3. The shipped ensemble spec (``mr-cosim ensemble default``: 40 samples x 7 strategies) on a
   fresh 2-worker LocalCluster, start of the cluster and the summary included. Target < 10 s.

Medians over the repeats (the machines are shared and noisy).
"""

import argparse
import logging
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cosim.builds import build  # noqa: E402
from cosim.studies import design, ensemble, experiments
from cosim import runs
from cosim.master.backends import compiled  # noqa: E402
from cosim.scenarios import scenario as sc  # noqa: E402


def one_run(s, paths, backend):
    sim, duration = runs.simulation(s.replace(simulation={"backend": backend}), paths)
    t0 = time.perf_counter()
    sim.run(duration)
    return time.perf_counter() - t0, duration


def rtf(paths, repeats):
    s = sc.Scenario(name="default")
    for b in ("direct", "fmu", "compiled"):
        one_run(s, paths, b)  # warm-up: imports, the first FMU extraction, the library
    times = {b: [] for b in ("direct", "fmu", "compiled")}
    ratios = []
    for _ in range(repeats):
        for b in times:
            wall, dur = one_run(s, paths, b)
            times[b].append(wall)
        ratios.append(times["direct"][-1] / times["compiled"][-1])
    print(f"1. default scenario ({dur:.2f} s simulated, every output recorded), {repeats} repeats, medians")
    print(f"   {'backend':<10}{'wall [s]':>10}{'RTF/core':>10}{'us/step':>10}")
    for b, ts in times.items():
        m = statistics.median(ts)
        print(f"   {b:<10}{m:>10.4f}{dur / m:>10.0f}{1e6 * m / round(dur / 1e-3):>10.2f}")
    print(f"   compiled over direct (pair by pair): {statistics.median(ratios):.0f}x; target RTF >= 300")


def _chunk_task(strategy, params):
    base = sc.Scenario().replace(simulation={"backend": "compiled"})
    return [e.score for e in design.evaluate_many(base, strategy, params)]


def evaluations_per_second(workers, n_evals, chunk):
    from distributed import Client, LocalCluster, wait

    sets = [{"reference.zeta": 0.2 + 0.8 * i / n_evals} for i in range(n_evals)]
    chunks = [sets[k:k + chunk] for k in range(0, n_evals, chunk)]
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        addresses = list(client.scheduler_info()["workers"])
        wait([client.submit(_chunk_task, "adaptive", sets[:2], workers=[a], pure=False) for a in addresses])
        t0 = time.perf_counter()
        futures = [client.submit(_chunk_task, "adaptive", c, pure=False) for c in chunks]
        scores = sum(client.gather(futures), [])
        wall = time.perf_counter() - t0
    assert len(scores) == n_evals and all(s < 1.0 for s in scores)
    return n_evals / wall


def tuning(repeats, n_evals, chunk):
    one, two, scale = [], [], []
    for _ in range(repeats):
        a = evaluations_per_second(1, n_evals, chunk)
        b = evaluations_per_second(2, n_evals, chunk)
        one.append(a)
        two.append(b)
        scale.append(b / a)
    print(f"2. tuning objective (16.2 simulated s per evaluation), {n_evals} evaluations in chunks of {chunk}, "
          f"{repeats} repeats, medians")
    print(f"   1 worker: {statistics.median(one):.1f} evaluations/s; 2 workers: {statistics.median(two):.1f} "
          f"evaluations/s; scaling 2 vs 1 (pair by pair): {statistics.median(scale):.2f}x")
    print("   targets: >= 30 evaluations/s on 2 cores, scaling >= 1.8x")


def shipped_ensemble(repeats):
    spec = ensemble.load_spec("default")
    walls = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            report = ensemble.run_ensemble(spec, tmp, workers=2)
            ensemble.write_summary(spec, report["rows"], tmp)
            walls.append(time.perf_counter() - t0)
            assert report["done"] == spec.samples
    print(f"3. shipped ensemble spec ({spec.samples} samples x {len(spec.strategies)} strategies, backend "
          f"{spec.resolved_backend()}), fresh 2-worker cluster and summary included, {repeats} repeats: "
          f"median {statistics.median(walls):.1f} s (min {min(walls):.1f}, max {max(walls):.1f}); target < 10 s")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--evaluations", type=int, default=480)
    ap.add_argument("--chunk", type=int, default=60)
    ap.add_argument("--fmus", type=Path, default=None)
    args = ap.parse_args()
    print(f"compiled loop products: {compiled.blas_source(3)}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.fmus or Path(tmp)
        if args.fmus is None:
            build.build_all(folder)
        rtf({p.stem: p for p in folder.glob("*.fmu")}, args.repeats)
    tuning(max(1, args.repeats // 2), args.evaluations, args.chunk)
    shipped_ensemble(max(1, args.repeats // 2))


if __name__ == "__main__":
    main()
