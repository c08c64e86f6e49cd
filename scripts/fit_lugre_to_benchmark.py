#!/usr/bin/env python3
"""Least-squares fit of the six LuGre parameters to the Spencer damper *as the benchmark drives it*.

Produces the ``"lugre_fit_benchmark"`` preset of ``fmus/damper/mr_damper_models.py``: the best
offline identification for the strokes, velocities and voltages of the benchmark's own
responses, the reference of the design study's second ablation (the adaptive controller with its
estimates frozen at this fit: what online adaptation adds over careful offline identification).

The data: the default benchmark (Dyke 1996 frame, Spencer 1997 plant, 1 ms) on the design
study's *training* motions only (El Centro compressed five times, the band-limited motion of
seed 1; ``cosim/data/studies/default.toml``), each run with the passive strategy at 0, 0.75,
1.5 and 2.25 V and with clipped-optimal control (the voltage switching between its bounds; the
LQG weights of Dyke et al., ``HAND_TUNED_DEFAULTS``: the controller settings before the design
study, which the fit must not depend on), on the compiled backend; recorded at every step: floor-1 velocity (the piston velocity), the
voltage applied over the step and the plant force. The ``lugre_fit_spencer`` preset, by
contrast, was fitted to sinusoids of 0.5-15 mm, while the benchmark's stroke is about 1 mm.

The model is stepped as the co-simulation steps it (``LuGreDamper``: force at the sample with
the applied voltage, then the exact constant-velocity ``z`` update), and each run counts the
same (its residual normalised by its RMS force: the objective is ``sqrt(mean_i NRMSE_i^2)``).
Method: the a0 scan with non-negative linear least squares, then ``least_squares`` on all six,
as in ``scripts/fit_lugre_to_spencer.py`` (whose batch model this script reuses).

Usage::

    python scripts/fit_lugre_to_benchmark.py            # fit, print the per-run table
    python scripts/fit_lugre_to_benchmark.py --write    # ... and write the preset
"""
from __future__ import annotations

import argparse
import math
import pathlib
import re
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import fit_lugre_to_spencer as base  # noqa: E402

from cosim.studies import experiments as ex  # noqa: E402
from cosim.scenarios import scenario as sc  # noqa: E402
from cosim.studies import tune  # noqa: E402

MODULE_PATH = ROOT / "fmus" / "damper" / "mr_damper_models.py"
POLICIES = (("passive 0 V", "passive", 0.0), ("passive 0.75 V", "passive", 0.75), ("passive 1.5 V", "passive", 1.5),
            ("passive 2.25 V", "passive", 2.25), ("clipped-optimal", "clipped-optimal", None))
RECORD = ("structure.velocity[1]", "damper.force", "controller.voltage")


def benchmark_runs() -> list:
    """[(label, velocity, voltage, force)] of every training motion x policy (each motion over its
    record's length: the study's 8 s window for El Centro came after the preset was fitted)."""
    from fmus.controller import mr_controller_fmu, mr_controller_laws

    study = tune.load_study("default")
    # the controller settings the preset was fitted with: the defaults before the design study
    # (for clipped-optimal its LQG weights; the passive runs do not depend on them)
    hand = mr_controller_fmu.fmu_parameters(mr_controller_laws.HAND_TUNED_DEFAULTS)
    # and the building it was fitted on: the shear-frame fit of the Dyke et al. (1996) frame (the
    # default building then; the published matrices, the default since, differ in K22 by 0.15 %)
    from fmus.structure import shear_frame_models as sfm

    frame = sfm.dyke1996_params()
    structure = {"stories": 3, "masses_kg": frame.masses_kg, "stiffnesses_N_per_m": frame.stiffnesses_N_per_m,
                 "damping_N_s_per_m": frame.damping_N_s_per_m}
    runs = []
    for motion_label, motion in study.train:
        for label, strategy, volt in POLICIES:
            s = sc.Scenario().replace(simulation={"backend": "compiled", "outputs": RECORD}, structure=structure,
                                      controller={"strategy": strategy, "parameters": hand,
                                                  "passive_voltage_V": volt if volt is not None else 1.0},
                                      ground_motion=motion.get("ground_motion", motion))
            result, _ = ex.run_scenario(sc.validate(s), {})
            runs.append((f"{motion_label}, {label}", np.asarray(result["structure.velocity[1]"]),
                         np.asarray(result["controller.voltage"]), np.asarray(result["damper.force"])))
    return runs


class RecordedBatch(base.LuGreBatch):
    """:class:`LuGreBatch` on recorded histories: velocity and voltage per sample, every sample
    scored (the runs start from rest, as the plant does)."""

    def __init__(self, runs):
        self.cases = [r[0] for r in runs]
        n = max(len(r[1]) for r in runs)
        m = len(runs)
        self.xd = np.zeros((m, n))
        self.v = np.zeros((m, n))
        self.f_ref = np.zeros((m, n))
        self.mask = np.zeros((m, n), dtype=bool)
        self.weight = np.zeros(m)
        for i, (_, xd, v, f) in enumerate(runs):
            k = len(xd)
            self.xd[i, :k], self.v[i, :k], self.f_ref[i, :k] = xd, v, f
            self.mask[i, :k] = True
            self.weight[i] = 1.0 / (math.sqrt(np.mean(f ** 2)) * math.sqrt(k))
        self.axd = np.abs(self.xd)
        self.sgn = np.sign(self.xd)
        self.w_full = np.broadcast_to(self.weight[:, None], self.xd.shape)[self.mask]


def preset_block(p6, nrmse_overall: float, worst: float, worst_label: str, spencer_nrmse: float) -> str:
    vals = "\n".join(f"    {name}={float(v)!r}," for name, v in zip(base.FIELDS, p6))
    return f"""# BEGIN lugre_fit_benchmark (written by scripts/fit_lugre_to_benchmark.py --write; do not edit)
#: Least-squares fit of all six LuGre parameters to the "spencer1997" plant as the default
#: benchmark drives it: the design study's training motions (El Centro x5, band-limited seed 1)
#: under passive 0 / 0.75 / 1.5 / 2.25 V and clipped-optimal control, 1 ms, every sample scored.
#: Fit error: overall NRMSE {nrmse_overall:.4f}; worst run {worst:.4f} ({worst_label}); the
#: lugre_fit_spencer preset on the same runs: {spencer_nrmse:.4f}.
_LUGRE_FIT_BENCHMARK = LuGreParams(
{vals}
)
#: Fit error reported by the script: sqrt(mean over the runs of NRMSE_i^2).
LUGRE_FIT_BENCHMARK_NRMSE = {nrmse_overall:.6g}
# END lugre_fit_benchmark"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--write", action="store_true", help="write the preset into fmus/damper/mr_damper_models.py")
    args = ap.parse_args(argv)
    batch = RecordedBatch(benchmark_runs())
    p6 = base.round_params(base.fit(batch))
    nrmse = batch.per_case_nrmse(p6)
    from fmus.damper import mr_damper_models as mdm

    old = mdm.PRESETS["lugre_fit_spencer"]
    old_nrmse = batch.per_case_nrmse(np.array([getattr(old, f) for f in base.FIELDS]))
    print(f"{'run':<40}{'NRMSE fit':>10}{'NRMSE lugre_fit_spencer':>26}")
    for label, a, b in zip(batch.cases, nrmse, old_nrmse):
        print(f"{label:<40}{a:>10.4f}{b:>26.4f}")
    print(f"overall: {base.overall(nrmse):.4f} (lugre_fit_spencer: {base.overall(old_nrmse):.4f})")
    print("parameters: " + ", ".join(f"{n} = {v:.7g}" for n, v in zip(base.FIELDS, p6)))
    if args.write:
        i = int(np.argmax(nrmse))
        block = preset_block(p6, base.overall(nrmse), float(nrmse[i]), batch.cases[i], base.overall(old_nrmse))
        text = MODULE_PATH.read_text()
        pat = re.compile(r"# BEGIN lugre_fit_benchmark.*?# END lugre_fit_benchmark", re.S)
        if len(pat.findall(text)) != 1:
            raise RuntimeError(f"{MODULE_PATH}: expected exactly one BEGIN/END lugre_fit_benchmark block")
        MODULE_PATH.write_text(pat.sub(lambda _: block, text))
        print(f"wrote the lugre_fit_benchmark preset into {MODULE_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
