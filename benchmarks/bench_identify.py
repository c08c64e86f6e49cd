"""Speed of ``mr-cosim identify`` (issue 12's target: a 20 s record at 3 kHz in under 2 min on 2 cores).

Usage: python benchmarks/bench_identify.py [--repeats R] [--duration S] [--rate HZ]

For each model (LuGre, Bouc-Wen): a synthetic record of S seconds at HZ (default 20 s, 3 kHz;
the tests' recipe: the project's own damper with perturbed preset parameters, a 0-50 Hz stroke of
1 mm rms, voltage switching between 0 and 2.25 V, 1 % noise on force and displacement, velocity
derived from the displacement) is written as CSV, then :func:`cosim.identification.identify` runs on it
R times (reading, checks, every start, the fit to convergence, the LuGre fit for the controller's
estimates, the paper's adaptive route; not the writing of the outputs). Prints the median and the
fastest wall time, and the held-out force NRMSE.

Also one simulation of the fit window (70 %; the fastest of 4) by each backend of :func:`cosim.identification.simulate`:
the C port (``mrc_damper_series``) and the Python damper classes, the reason the fit runs in C.
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cosim import identification as ident  # noqa: E402
from fmus.damper import mr_damper_models as dm  # noqa: E402

COLUMNS = "time=t,displacement=D:mm,voltage=Y:V,force=F:N"


def truth(kind: str) -> object:
    rng = np.random.default_rng(7)
    if kind == "lugre":
        bw = dm.PRESETS["spencer1997"]
        d = dm.params_to_dict(dm.PRESETS["lugre_fit_spencer"])
        d["sigma_a_N_per_m"] = bw.alpha_a_N_per_m * bw.z_bound_m() * d["a0_per_m"]
        d["sigma_0_N_per_m_V"] = bw.alpha_b_N_per_m_V * bw.z_bound_m() * d["a0_per_m"]
        return dm.params_from_dict("lugre", {k: v * float(np.exp(rng.uniform(-0.4, 0.4))) for k, v in d.items()})
    d = dm.params_to_dict(dm.PRESETS["spencer1997"])
    for k in ("c0a_N_s_per_m", "c0b_N_s_per_m_V", "k0_N_per_m", "c1a_N_s_per_m", "c1b_N_s_per_m_V",
              "alpha_a_N_per_m", "alpha_b_N_per_m_V", "gamma_per_m2", "A", "eta_per_s"):
        d[k] *= float(np.exp(rng.uniform(-0.4, 0.4)))
    d["beta_per_m2"] = 0.7 * d["gamma_per_m2"]
    return dm.params_from_dict("bouc_wen", d)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=3000.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for model, kind in (("lugre", "lugre"), ("bouc-wen", "bouc_wen")):
            p = truth(kind)
            syn = ident.synthetic_record(p, duration_s=args.duration, rate_hz=args.rate, seed=3, offset_N=25.0)
            path = Path(tmp) / f"{model}.csv"
            ident.write_csv(path, {"t": syn["time_s"], "D": syn["displacement_m"], "Y": syn["voltage_V"],
                                   "F": syn["force_N"]}, {"D": 1e-3})
            rec = ident.read_record(path, ident.parse_column_map(COLUMNS))
            n_fit = int(0.7 * len(rec))
            sims = {}
            for backend in ("compiled", "python"):
                runs = []
                for _ in range(4):  # the first C call loads (or compiles) the library: the fastest of 4
                    t0 = time.perf_counter()
                    ident.simulate(p, 2.25, rec.time_s[:n_fit], rec.displacement_m[:n_fit],
                                   rec.velocity_m_per_s[:n_fit], rec.voltage_V[:n_fit], backend=backend)
                    runs.append(time.perf_counter() - t0)
                sims[backend] = min(runs)
            times, report = [], None
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                report = ident.identify(path, model, columns=COLUMNS)
                times.append(time.perf_counter() - t0)
            held = report["fit"]["scores"]["held_out"]["nrmse"]
            print(f"{model:8s} {len(rec)} samples ({args.duration:g} s at {args.rate:g} Hz): identified in "
                  f"median {statistics.median(times):.1f} s, fastest {min(times):.1f} s over {args.repeats} runs "
                  f"(target < 120 s); held-out force NRMSE {held:.4f}; {report['fit']['simulations']} simulations")
            print(f"{'':8s} one simulation of the fit window ({n_fit} samples): C {1e3 * sims['compiled']:.1f} ms, "
                  f"Python {1e3 * sims['python']:.0f} ms ({sims['python'] / sims['compiled']:.0f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
