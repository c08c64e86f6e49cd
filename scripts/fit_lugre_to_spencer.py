#!/usr/bin/env python3
"""Least-squares fit of the six modified-LuGre parameters to the Spencer et al. (1997) damper.

Produces the ``"lugre_fit_spencer"`` preset of ``fmus/damper/mr_damper_models.py``.

What is fitted (DESIGN.md sec 7: fit over the strokes the damper will see). Sinusoidal piston
motions ``x = X sin(2 pi f t)`` from rest, at every combination of

* amplitudes X = 0.5, 1, 2, 5, 15 mm (compressed El Centro gives ~1 mm; the paper's hysteresis
  test uses 1.5 cm),
* frequencies f = 1, 2.5, 5 Hz,
* constant commands v = 0, 0.75, 1.5, 2.25 V,

60 cases. Both models are stepped the way the co-simulation runs them: 1 ms steps, inputs
sampled at the step start, the force read at the sample times (``force_N`` then ``step``); the
Spencer plant with its default linear velocity hold, the LuGre model with its exact
constant-velocity ``z`` update. Each case runs two periods and is scored on the second.

Objective: the per-case normalised RMS error ``NRMSE_i = rms(f_LuGre - f_Spencer) /
rms(f_Spencer)`` (scored period), so each case counts the same whatever its force level and small
strokes are not drowned by large ones; the reported overall figure is
``sqrt(mean_i NRMSE_i^2)``, which the least squares minimises.

Method: ``z`` depends on ``a0`` only and the force is linear in the other five parameters, so a
start is found by a scan of ``a0`` with non-negative linear least squares for the rest; then
``scipy.optimize.least_squares`` (trf, bounds >= 0, analytic Jacobian with the sensitivity of
``z`` to ``a0``) refines all six together.

Usage::

    python scripts/fit_lugre_to_spencer.py            # fit, print the per-case table
    python scripts/fit_lugre_to_spencer.py --write    # ... and write the preset into the module
    python scripts/fit_lugre_to_spencer.py --amplitudes-mm 15   # fit on a subset (all scored)

Runs in about 3-7 s on one core.
"""
from __future__ import annotations

import argparse
import math
import pathlib
import re
import sys
import time
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
from scipy.optimize import least_squares, nnls

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from fmus.damper import mr_damper_models as mdm  # noqa: E402

MODULE_PATH = ROOT / "fmus" / "damper" / "mr_damper_models.py"

DT_S = 1e-3
AMPLITUDES_M = (0.5e-3, 1e-3, 2e-3, 5e-3, 15e-3)
FREQUENCIES_HZ = (1.0, 2.5, 5.0)
VOLTAGES_V = (0.0, 0.75, 1.5, 2.25)
N_PERIODS = 2  # run from rest for two periods, score the last one
MM_PER_M = 1e3

FIELDS = ("sigma_a_N_per_m", "sigma_0_N_per_m_V", "sigma_1_N_s_per_m", "sigma_2_N_s_per_m",
          "sigma_b_N_s_per_m_V", "a0_per_m")


@dataclass(frozen=True)
class Case:
    """One sinusoidal test: ``x = amplitude sin(2 pi frequency t)`` at constant voltage."""

    amplitude_m: float
    frequency_Hz: float
    voltage_V: float

    def steps_per_period(self) -> int:
        return int(round(1.0 / (self.frequency_Hz * DT_S)))

    def inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Sampled displacement [m] and velocity [m/s] at ``t_k = k DT_S``, N_PERIODS periods."""
        n = N_PERIODS * self.steps_per_period()
        t = np.arange(n) * DT_S
        w = 2.0 * math.pi * self.frequency_Hz
        return self.amplitude_m * np.sin(w * t), self.amplitude_m * w * np.cos(w * t)

    def scored(self) -> slice:
        """Samples that are scored: the last period."""
        p = self.steps_per_period()
        return slice((N_PERIODS - 1) * p, N_PERIODS * p)

    def label(self) -> str:
        return (f"{self.amplitude_m * MM_PER_M:5.1f} mm {self.frequency_Hz:4.1f} Hz "
                f"{self.voltage_V:4.2f} V")


def make_cases(amplitudes_m: Iterable[float] = AMPLITUDES_M,
               frequencies_Hz: Iterable[float] = FREQUENCIES_HZ,
               voltages_V: Iterable[float] = VOLTAGES_V) -> list[Case]:
    """All combinations, amplitude-major."""
    return [Case(a, f, v) for a in amplitudes_m for f in frequencies_Hz for v in voltages_V]


CASES = make_cases()


def spencer_force_history(case: Case, params: mdm.BoucWenParams = mdm.PRESETS["spencer1997"]
                          ) -> np.ndarray:
    """Force of the Spencer plant [N] at the sample times, stepped at DT_S (the class)."""
    x, xd = case.inputs()
    damper = mdm.SpencerBoucWenDamper(params)
    f = np.empty(len(x))
    v = case.voltage_V
    for k in range(len(x)):
        xk = float(x[k])
        xdk = float(xd[k])
        f[k] = damper.force_N(xk, xdk, v)
        damper.step(xk, xdk, v, DT_S)
    return f


class LuGreBatch:
    """The LuGre model over all cases at once (numpy over cases, a loop over time).

    Mirrors :class:`LuGreDamper` exactly: ``f_k = lugre_force(z_k, x'_k, v)``,
    ``z_{k+1} = z_k + (sign(x'_k)/a0 - z_k) (-expm1(-a0 |x'_k| h))``. Cases are padded to the
    longest with zero velocity (``z`` frozen) and masked out of the residual.
    """

    def __init__(self, cases: Sequence[Case], f_ref: Sequence[np.ndarray]):
        self.cases = list(cases)
        n = max(len(c.inputs()[0]) for c in cases)
        m = len(cases)
        self.xd = np.zeros((m, n))
        self.mask = np.zeros((m, n), dtype=bool)
        self.f_ref = np.zeros((m, n))
        self.weight = np.zeros(m)
        self.v = np.array([c.voltage_V for c in cases])[:, None]
        for i, (c, f) in enumerate(zip(cases, f_ref)):
            _, xd = c.inputs()
            self.xd[i, :len(xd)] = xd
            sl = c.scored()
            self.mask[i, sl] = True
            self.f_ref[i, :len(f)] = f
            fs = f[sl]
            # residual weight: sum of squares over the scored period = NRMSE_i^2
            self.weight[i] = 1.0 / (math.sqrt(np.mean(fs ** 2)) * math.sqrt(len(fs)))
        self.axd = np.abs(self.xd)
        self.sgn = np.sign(self.xd)
        self.w_full = np.broadcast_to(self.weight[:, None], self.xd.shape)[self.mask]

    def z_history(self, a0: float, with_sensitivity: bool = False):
        """``z`` [m] at the samples (and ``dz/da0``) for all cases."""
        m, n = self.xd.shape
        z = np.zeros((m, n))
        dz = np.zeros((m, n)) if with_sensitivity else None
        zk = np.zeros(m)
        dzk = np.zeros(m)
        inv_a0 = 1.0 / a0
        for k in range(n - 1):
            axd = self.axd[:, k]
            zs = self.sgn[:, k] * inv_a0
            g = -np.expm1(-a0 * axd * DT_S)  # 1 - E
            if with_sensitivity:
                e = 1.0 - g
                # d/da0 of zs + (z - zs) E, zs = s/a0, E = exp(-a0 |x'| h)
                dzk = (-zs * inv_a0) * g + e * dzk - (zk - zs) * axd * DT_S * e
                dz[:, k + 1] = dzk
            zk = zk + (zs - zk) * g
            z[:, k + 1] = zk
        return z, dz

    def regressors(self, a0: float, z: np.ndarray) -> np.ndarray:
        """Columns (z, z v, z', x', x' v) with z' = x' - a0 |x'| z, scored samples only."""
        zd = self.xd - a0 * self.axd * z
        cols = [z, z * self.v, zd, self.xd, self.xd * self.v]
        return np.stack([c[self.mask] for c in cols], axis=1)

    def residual(self, p6: np.ndarray) -> np.ndarray:
        """Weighted residual ``w_i (f_LuGre - f_Spencer)`` over the scored samples."""
        a0 = p6[5]
        z, _ = self.z_history(a0)
        phi = self.regressors(a0, z)
        return self.w_full * (phi @ p6[:5] - self.f_ref[self.mask])

    def jacobian(self, p6: np.ndarray) -> np.ndarray:
        a0 = p6[5]
        sa, s0, s1 = p6[0], p6[1], p6[2]
        z, dz = self.z_history(a0, with_sensitivity=True)
        phi = self.regressors(a0, z)
        dzd = -self.axd * z - a0 * self.axd * dz  # d z' / d a0
        col_a0 = ((sa + s0 * self.v) * dz + s1 * dzd)[self.mask]
        jac = np.empty((phi.shape[0], 6))
        jac[:, :5] = phi
        jac[:, 5] = col_a0
        return jac * self.w_full[:, None]

    def per_case_nrmse(self, p6: np.ndarray) -> np.ndarray:
        r = self.residual(p6)
        counts = self.mask.sum(axis=1)
        out = np.empty(len(self.cases))
        start = 0
        for i, c in enumerate(counts):
            out[i] = math.sqrt(float(np.sum(r[start:start + c] ** 2)))
            start += c
        return out

    def linear_fit(self, a0: float) -> tuple[np.ndarray, float]:
        """Best non-negative (sa, s0, s1, s2, sb) for a fixed a0, and the cost."""
        z, _ = self.z_history(a0)
        phi = self.regressors(a0, z) * self.w_full[:, None]
        b = self.f_ref[self.mask] * self.w_full
        scale = np.sqrt(np.sum(phi ** 2, axis=0))
        scale[scale == 0.0] = 1.0
        coef, rnorm = nnls(phi / scale, b)
        return coef / scale, rnorm


def overall(nrmse: np.ndarray) -> float:
    return float(math.sqrt(np.mean(np.asarray(nrmse) ** 2)))


def fit(batch: LuGreBatch, a0_grid: np.ndarray = np.logspace(2.0, 6.0, 33),
        start: np.ndarray | None = None, verbose: bool = True) -> np.ndarray:
    """Scan a0 (or use ``start``), then refine all six with ``least_squares``."""
    if start is None:
        best = None
        for a0 in a0_grid:
            coef, rnorm = batch.linear_fit(float(a0))
            if best is None or rnorm < best[0]:
                best = (rnorm, np.append(coef, a0))
        p0 = best[1]
        if verbose:
            print(f"a0 scan: best a0 = {p0[5]:.4g} 1/m, overall NRMSE "
                  f"{best[0] / math.sqrt(len(batch.cases)):.4f}")
    else:
        p0 = np.asarray(start, dtype=float)
    lower = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    p0 = np.maximum(p0, lower + np.array([1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 0.0]))
    res = least_squares(batch.residual, p0, jac=batch.jacobian, bounds=(lower, np.inf),
                        method="trf", x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                        max_nfev=500)
    if verbose:
        print(f"least_squares: status {res.status} ({res.message}), nfev {res.nfev}, "
              f"overall NRMSE {math.sqrt(2.0 * res.cost / len(batch.cases)):.5f}")
    return res.x


def round_params(p6: np.ndarray, digits: int = 7) -> np.ndarray:
    return np.array([float(f"{v:.{digits}g}") for v in p6])


def preset_block(p6: np.ndarray, nrmse_overall: float, nrmse_max: float, label_max: str) -> str:
    vals = "\n".join(f"    {name}={float(v)!r}," for name, v in zip(FIELDS, p6))
    return f"""# BEGIN lugre_fit_spencer (written by scripts/fit_lugre_to_spencer.py --write; do not edit)
#: Least-squares fit of all six LuGre parameters to the "spencer1997" plant by
#: scripts/fit_lugre_to_spencer.py: sinusoids of 0.5, 1, 2, 5, 15 mm at 1, 2.5, 5 Hz and
#: 0, 0.75, 1.5, 2.25 V, both models stepped at 1 ms, last of two periods scored. Reported fit
#: error: overall NRMSE {nrmse_overall:.4f}; worst case {nrmse_max:.4f} ({label_max.strip()}).
_LUGRE_FIT_SPENCER = LuGreParams(
{vals}
)
#: Fit error reported by the script: sqrt(mean over the cases of NRMSE_i^2), NRMSE_i =
#: rms(f_lugre - f_spencer) / rms(f_spencer) over the scored period of case i.
LUGRE_FIT_SPENCER_NRMSE = {nrmse_overall:.6g}
# END lugre_fit_spencer"""


def write_preset(block: str, path: pathlib.Path = MODULE_PATH) -> None:
    text = path.read_text()
    pat = re.compile(r"# BEGIN lugre_fit_spencer.*?# END lugre_fit_spencer", re.S)
    if len(pat.findall(text)) != 1:
        raise RuntimeError(f"{path}: expected exactly one BEGIN/END lugre_fit_spencer block")
    path.write_text(pat.sub(lambda _: block, text))


def build_batch(cases: Sequence[Case], verbose: bool = True) -> LuGreBatch:
    t0 = time.perf_counter()
    f_ref = [spencer_force_history(c) for c in cases]
    if verbose:
        print(f"Spencer reference: {len(cases)} cases in {time.perf_counter() - t0:.1f} s")
    return LuGreBatch(cases, f_ref)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--write", action="store_true",
                    help="write the fitted preset into fmus/damper/mr_damper_models.py")
    ap.add_argument("--amplitudes-mm", type=float, nargs="+", default=None,
                    help="fit on these amplitudes only (all cases are still scored)")
    args = ap.parse_args(argv)

    t_start = time.perf_counter()
    batch_all = build_batch(CASES)
    if args.amplitudes_mm is None:
        batch_fit = batch_all
    else:
        keep = [i for i, c in enumerate(CASES)
                if any(abs(c.amplitude_m * MM_PER_M - a) < 1e-9 for a in args.amplitudes_mm)]
        if not keep:
            ap.error(f"--amplitudes-mm {args.amplitudes_mm}: none of {AMPLITUDES_M} (in m)")
        batch_fit = LuGreBatch([CASES[i] for i in keep],
                               [batch_all.f_ref[i, :len(CASES[i].inputs()[0])] for i in keep])
    p6 = fit(batch_fit)
    p6 = round_params(p6)
    nr = batch_all.per_case_nrmse(p6)

    print("\nFitted parameters (rounded to 7 significant digits):")
    for name, v in zip(FIELDS, p6):
        print(f"  {name:22s} = {v:.7g}")
    print(f"\nper-case NRMSE (rows: amplitude, frequency; columns: voltage {VOLTAGES_V} V)")
    for a in AMPLITUDES_M:
        for f in FREQUENCIES_HZ:
            row = [nr[i] for i, c in enumerate(CASES) if c.amplitude_m == a and c.frequency_Hz == f]
            print(f"  {a * MM_PER_M:5.1f} mm {f:4.1f} Hz: " + "  ".join(f"{e:6.4f}" for e in row))
    for a in AMPLITUDES_M:
        sel = [nr[i] for i, c in enumerate(CASES) if c.amplitude_m == a]
        print(f"  amplitude {a * MM_PER_M:5.1f} mm: rms NRMSE {overall(np.array(sel)):.4f}")
    i_max = int(np.argmax(nr))
    tot = overall(nr)
    print(f"\noverall NRMSE (rms over {len(CASES)} cases) = {tot:.5f}; "
          f"worst {nr[i_max]:.4f} at {CASES[i_max].label().strip()}")
    print(f"total time {time.perf_counter() - t_start:.1f} s")

    if args.write:
        if args.amplitudes_mm is not None:
            ap.error("--write is only for the full case set")
        write_preset(preset_block(p6, tot, float(nr[i_max]), CASES[i_max].label()))
        print(f"wrote the preset into {MODULE_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
