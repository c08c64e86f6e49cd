"""Grid search over the adaptive controller's main tuning knobs on the default benchmark.

Usage: python scripts/tune_adaptive.py [--out results/tuning.csv] [--quick]

Every configuration runs on El Centro (compressed five times) and on the band-limited random
motion of `mr-cosim compare`, with the direct backend (the same physics as the FMUs, bit for
bit, tests/test_master.py), and is scored by the mean over both motions and all floors of the
peak and RMS absolute accelerations, each divided by the best fixed-voltage or clipped-optimal
value of the same motion (score < 1: better on average than the best baseline). The table is
written as CSV and the best ten printed. The defaults of ControllerConfig were chosen from this
search (README, "Does the paper's claim hold?").
"""

import argparse
import csv
import itertools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cosim import experiments, metrics  # noqa: E402
from cosim import scenario as sc  # noqa: E402
from fmus.controller import mr_controller_laws as law  # noqa: E402

BASELINES = ("passive-off", "passive-1V", "passive-vmax", "clipped-optimal")


def run(s):
    s = s.replace(simulation={"backend": "direct", "outputs": [f"structure.absolute_acceleration[{i}]"
                                                               for i in (1, 2, 3)]})
    result, _ = experiments.run_scenario(s, {}, None)
    a = np.column_stack([result[f"structure.absolute_acceleration[{i}]"] for i in (1, 2, 3)])
    t = np.asarray(result.time)
    return np.max(np.abs(a), axis=0), metrics.normed_value(t, a)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/tuning.csv"))
    ap.add_argument("--quick", action="store_true", help="a small grid (for a smoke test)")
    args = ap.parse_args()
    base = sc.Scenario(name="default")
    motions = {"El Centro": base, "random": base.replace(ground_motion=experiments.RANDOM_MOTION)}
    best = {}
    for name, b in motions.items():
        peaks, rmss = [], []
        for key, _, changes in experiments.COMPARE_CASES:
            if key in BASELINES:
                p, r = run(experiments.case_scenario(b, changes))
                peaks.append(p)
                rmss.append(r)
        best[name] = (np.min(peaks, axis=0), np.min(rmss, axis=0))
    cfg = law.ControllerConfig()
    grid = dict(zeta=(0.3, 0.5, 1.0, 2.0), omega_factor=(0.5, 1.0, 2.0), kappa=(300.0, 1000.0, 3000.0, 10000.0),
                gamma=(1000.0, 100.0, 0.0), p_factor=(1.0, 100.0))
    if args.quick:
        grid = dict(zeta=(0.5,), omega_factor=(1.0,), kappa=(1000.0,), gamma=(1000.0,), p_factor=(1.0,))
    rows = []
    t0 = time.perf_counter()
    combos = list(itertools.product(*grid.values()))
    for n, (zeta, wf, kappa, gamma, pf) in enumerate(combos, 1):
        params = {"reference.zeta": zeta, "reference.omega": wf * cfg.omega_rad_per_s, "reference.kappa": kappa}
        params.update({f"identification.Gamma[{i}]": gamma for i in range(1, 6)})
        params.update({f"adaptation.P[{i}]": pf * cfg.P_diag[i - 1] for i in range(1, 6)})
        scores, detail = [], {}
        for name, b in motions.items():
            s = b.replace(controller={"strategy": "adaptive", "parameters": params})
            p, r = run(s)
            bp, br = best[name]
            scores.append(np.mean(np.concatenate([p / bp, r / br])))
            detail[name] = (p, r)
        rows.append(dict(zeta=zeta, omega_factor=wf, kappa=kappa, gamma=gamma, p_factor=pf,
                         score=float(np.mean(scores)), score_elcentro=float(scores[0]), score_random=float(scores[1])))
        if n % 20 == 0:
            print(f"{n}/{len(combos)} configurations, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    rows.sort(key=lambda r: r["score"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("score = mean of (peak, RMS per floor) / best baseline; < 1 beats the best baseline on average")
    for r in rows[:10]:
        print(r)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
