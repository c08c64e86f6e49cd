"""Wall time of a full design study, estimated from a timed slice of it.

    python benchmarks/bench_study.py [--spec default] [--slice 20] [--repeats 3] [--workers 2]

A full study (``mr-cosim tune SPEC --workers 2``) is, per design, ``len(seeds)`` optimizations of
``population * (budget // population)`` training evaluations each, handed to the workers a
generation at a time, then the held-out scores: the validation motions for every checkpoint
(at most ``1 + len(seeds) * candidates`` designs, a batch on the workers), and, one design at a
time (one task: one worker), the test motions for each seed's choice, the shipped choice and
the defaults, the ensemble for the last two, the training motions for the defaults (and, for an
adaptive design, its frozen-gain copy: the identification report).

The slice: for every design of the spec, ``--slice`` points of its search space (a seeded
Latin hypercube, like the optimizer's first generation) evaluated on the training motions through
the study's own evaluator, in-process, after a warm-up (the compiled library, the uncontrolled
reference runs of every motion: the study makes them once per process); and each held-out phase
of the design's defaults, once each. Timed in CPU seconds of the process (``time.process_time``:
the machine's other load does not count; the wall time is printed beside it), medians of
``--repeats`` repeats. The estimate on ``--workers`` cores: the batched phases (training
generations, the checkpoints' validation) at CPU time / workers (the ideal split; the measured
scaling of the study's batches on 2 workers is in docs/performance.md, benchmarks/bench_compiled.py),
the one-task phases (test, ensemble, defaults) at their CPU time. Each design's counts are upper
bounds (the checkpoints of the seeds seldom all differ). It prints the estimate at the spec's
budget and the largest budget (a multiple of the population) whose estimate is at most
``--target`` minutes. The compiled backend is the study's (the spec's scenario is forced to it).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def _time_batch(spec, label, phase, points) -> tuple:
    """(CPU seconds, wall seconds) of one batch through the study's evaluator, in-process."""
    from cosim.studies.tune import evaluations

    with tempfile.TemporaryDirectory() as tmp, open(Path(tmp) / "rows.jsonl", "a", encoding="utf-8") as fh:
        ev = evaluations.Evaluator(spec, fh, {})
        c0, t0 = time.process_time(), time.perf_counter()
        ev.run(label, phase, points)
        return time.process_time() - c0, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="default", help="study spec (default: the shipped one)")
    ap.add_argument("--slice", type=int, default=20, help="training evaluations timed per design and repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2, help="cores of the estimate")
    ap.add_argument("--target", type=float, default=60.0, help="minutes")
    args = ap.parse_args(argv)
    from scipy.stats import qmc

    from cosim.studies import tune

    spec = tune.load_study(args.spec)
    per = spec.population * (spec.budget // spec.population)
    n_seeds = len(spec.seeds)
    med = statistics.median
    rows = []
    for k, label in enumerate(spec.strategies):
        dims = spec.space(label)
        lo = np.array([d.bounds[0] for d in dims])
        hi = np.array([d.bounds[1] for d in dims])
        draw = qmc.LatinHypercube(d=len(dims), rng=np.random.default_rng([k, 99]))
        _time_batch(spec, label, "train", [list(map(float, lo + u * (hi - lo))) for u in draw.random(2)])
        cpu, wall = [], []
        for _ in range(args.repeats):
            pts = [list(map(float, lo + u * (hi - lo))) for u in draw.random(args.slice)]
            c, w = _time_batch(spec, label, "train", pts)
            cpu.append(c / args.slice)
            wall.append(w / args.slice)
        held = {}
        for phase in ("validation", "test", "ensemble"):
            if spec.motions(phase):
                _time_batch(spec, label, phase, [None])  # warm-up: the uncontrolled references
                held[phase] = _time_batch(spec, label, phase, [None])[0]
        pool = 1 + n_seeds * spec.candidates
        n_train_extra = 2 if spec.strategy_of(label) == "adaptive" else 1  # defaults (+ the frozen-gain copy)
        batched = pool * held.get("validation", 0.0) / args.workers
        serial = ((n_seeds + 2) * held.get("test", 0.0) + 2 * held.get("ensemble", 0.0)
                  + n_train_extra * med(cpu))
        rows.append((label, med(cpu), batched + serial))
        print(f"{label:32s} training evaluation {1e3 * med(cpu):7.1f} ms CPU ({1e3 * med(wall):7.1f} ms wall); "
              f"held-out phases {batched + serial:6.1f} s on {args.workers} cores", flush=True)
    train_s = sum(n_seeds * r[1] for r in rows) / args.workers  # seconds per evaluation per seed, all designs
    heldout_s = sum(r[2] for r in rows)
    total = train_s * per + heldout_s
    print(f"\nfull study {spec.name!r}: {len(rows)} designs x {n_seeds} seeds x {per} evaluations, estimated on "
          f"{args.workers} cores: {total / 60:.1f} min ({train_s * per / 60:.1f} min training, "
          f"{heldout_s / 60:.1f} min "
          f"held out; medians of {args.repeats} repeats of {args.slice} evaluations per design, CPU time)")
    budget = int((args.target * 60 - heldout_s) / train_s) // spec.population * spec.population
    print(f"largest budget with an estimate of at most {args.target:g} min: {budget} evaluations per design and seed"
          f" ({budget // spec.population - 1} generations of {spec.population} after the first)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
