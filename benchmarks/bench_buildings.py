"""Speed on a tall building with several dampers against the 3-story default (issue 23's targets).

Usage: python benchmarks/bench_buildings.py [--repeats R] [--duration S] [--scenario NAME]

The two systems, run back to back in each repeat so that their figures are measured under the
same load:

* ``default``: the Dyke et al. (1996) 3-story frame with one damper (the default benchmark);
* ``asce20`` (or ``--scenario``): the 20-floor linear ASCE benchmark building with its MR
  dampers in the lower stories (cosim/data/scenarios/asce20.toml).

Each on the compiled backend and through the FMUs (fmpy), the adaptive controller, every output
recorded (as ``mr-cosim run`` does), the first ``--duration`` simulated seconds of the
scenario's motion. The wall time is that of ``CoSimulation.run`` (the compiled backend's
parameter checks and preparation included). Real-time factor per core = simulated seconds /
wall seconds on one core. Targets (issue 23): the 20-floor building with four dampers at RTF
>= 100 on the compiled backend and >= 2 through the FMUs.

Medians over the repeats (the machines are shared and noisy).
"""

import argparse
import contextlib
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cosim.studies import experiments  # noqa: E402
from cosim import runs
from cosim.scenarios import scenario as sc  # noqa: E402


def one_run(s, paths, backend, duration):
    sim, whole = runs.simulation(s.replace(simulation={"backend": backend}), paths)
    duration = min(duration, whole)
    t0 = time.perf_counter()
    sim.run(duration)
    return time.perf_counter() - t0, duration


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--scenario", default="asce20", help="the tall building's scenario")
    args = ap.parse_args()
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    if load is not None:
        print(f"load average (1, 5, 15 min) at the start: {load[0]:.1f}, {load[1]:.1f}, {load[2]:.1f} on "
              f"{os.cpu_count()} cores (other work on the machine slows every figure)")
    adaptive = {"strategy": "adaptive"}  # the shipped asce20 runs passive: time the adaptive controllers in both
    systems = {"default": sc.load("default").replace(controller=adaptive),
               args.scenario: sc.load(args.scenario).replace(controller=adaptive)}
    backends = ("compiled", "fmu")
    times = {(name, b): [] for name in systems for b in backends}
    durations = {}
    with contextlib.ExitStack() as stack:
        paths = {name: stack.enter_context(experiments.fmu_folder(s.structure.stories)) for name, s in systems.items()}
        for name, s in systems.items():
            for b in backends:
                one_run(s, paths[name], b, 0.2)  # warm-up: imports, FMU extraction, the library
        for _ in range(args.repeats):
            for name, s in systems.items():
                for b in backends:
                    wall, durations[name] = one_run(s, paths[name], b, args.duration)
                    times[(name, b)].append(wall)
    print(f"{args.repeats} repeats, medians; every output recorded, adaptive controller")
    print(f"{'system':<12}{'floors':>7}{'dampers':>8}{'backend':>10}{'simulated [s]':>15}{'wall [s]':>10}"
          f"{'RTF/core':>10}")
    for (name, b), ts in times.items():
        s = systems[name]
        m = statistics.median(ts)
        print(f"{name:<12}{s.structure.stories:>7}{len(s.damper.stories):>8}{b:>10}{durations[name]:>15.2f}"
              f"{m:>10.3f}{durations[name] / m:>10.1f}")
    print("targets: the 20-floor building with four dampers at RTF >= 100 (compiled) and >= 2 (fmu)")
    if load is not None:
        end = os.getloadavg()
        print(f"load average at the end: {end[0]:.1f}, {end[1]:.1f}, {end[2]:.1f}")


if __name__ == "__main__":
    main()
