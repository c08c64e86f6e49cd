"""The least-squares fit of a damper model to a record, and the paper's adaptive identification
run offline."""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Optional

import numpy as np
from scipy import optimize

from .record import IdentifyError, MODELS, Record
from .simulation import compiled_available, nrmse, simulate

__all__ = ["adaptive_identification", "fit_damper", "fitted_parameter_names"]


#: Relative finite-difference step of the Jacobian in the log-parameters.
_FD_STEP = 1e-6
#: Fit bounds: each log-parameter within this many decades of the data-scaled preset.
_BOUND_DECADES = 5.0
#: Bouc-Wen beta / gamma: -gamma < beta <= gamma (bounded z); kept off -1.
_BETA_RATIO_BOUNDS = (-0.95, 1.0)

_LUGRE_LOG = ("sigma_a_N_per_m", "sigma_0_N_per_m_V", "sigma_1_N_s_per_m", "sigma_2_N_s_per_m",
              "sigma_b_N_s_per_m_V", "a0_per_m")
_BW_LOG = ("c0a_N_s_per_m", "c0b_N_s_per_m_V", "k0_N_per_m", "c1a_N_s_per_m", "c1b_N_s_per_m_V", "k1_N_per_m",
           "alpha_a_N_per_m", "alpha_b_N_per_m_V", "gamma_per_m2", "eta_per_s")
#: Parameters that carry force: scaling them all by k scales the model's force by k exactly
#: (LuGre: z does not depend on them; Bouc-Wen: y' is invariant, f = c1 y' + k1 x scales).
_FORCE_SCALED = {
    "lugre": ("sigma_a_N_per_m", "sigma_0_N_per_m_V", "sigma_1_N_s_per_m", "sigma_2_N_s_per_m",
              "sigma_b_N_s_per_m_V"),
    "bouc_wen": ("c0a_N_s_per_m", "c0b_N_s_per_m_V", "k0_N_per_m", "c1a_N_s_per_m", "c1b_N_s_per_m_V",
                 "k1_N_per_m", "alpha_a_N_per_m", "alpha_b_N_per_m_V"),
}
#: Scaled versions of each preset tried as starts (after the force scale fitted to the data):
#: LuGre a0 (the pre-sliding displacement 1/a0); Bouc-Wen gamma = beta scale (the stroke at which z
#: saturates) and eta (the voltage filter's bandwidth).
_VARIANTS = {
    "lugre": tuple({"a0_per_m": f} for f in (0.2, 1.0, 5.0)),
    "bouc_wen": tuple({"gamma_per_m2": g, "beta_per_m2": g, "eta_per_s": e}
                      for g in (0.25, 1.0, 4.0) for e in (0.5, 1.0, 2.0)),
}
#: The best starts (by their cost) each get a short fit of at most _SHORT_NFEV evaluations; the
#: best of those goes on to convergence.
_SHORT_FITS = 3
_SHORT_NFEV = 15


def _one_blas_thread():
    """BLAS on one thread while fitting: the least-squares steps are SVDs of a tall, thin
    Jacobian, which OpenBLAS's threads slow down many times on a loaded machine (measured 80 ms
    against 2 ms for 12600 x 7 on 2 busy cores); the Jacobian's columns run in threads instead."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency; without it only slower
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(1, user_api="blas")


def fitted_parameter_names(kind: str) -> tuple:
    """Fields of the parameter dataclass that the fit moves (it also fits the force offset).

    Parameters
    ----------
    kind : {"lugre", "bouc_wen"}

    Returns
    -------
    tuple of str
    """
    return _LUGRE_LOG if kind == "lugre" else _BW_LOG + ("beta_per_m2",)


class _Problem:
    """The least-squares problem of one model over the fit window of one record."""

    def __init__(self, kind: str, reference, rec: Record, n_fit: int, v_max_V: float, backend: str,
                 threads: int):
        from fmus.damper import mr_damper_models as dm

        self.dm = dm
        self.kind = kind
        self.reference = reference
        self.v_max = v_max_V
        self.backend = backend
        self.threads = threads
        sl = slice(0, n_fit)
        self.t, self.x, self.xd, self.v = (rec.time_s[sl], rec.displacement_m[sl], rec.velocity_m_per_s[sl],
                                           rec.voltage_V[sl])
        self.f = rec.force_N[sl]
        self.scale = float(np.std(self.f)) or 1.0
        self.log_names = _LUGRE_LOG if kind == "lugre" else _BW_LOG
        ref = dm.params_to_dict(reference)
        self.ref_log = np.array([math.log(ref[k]) for k in self.log_names])
        span = _BOUND_DECADES * math.log(10.0)
        lo = list(self.ref_log - span)
        hi = list(self.ref_log + span)
        if kind == "bouc_wen":
            lo.append(_BETA_RATIO_BOUNDS[0])
            hi.append(_BETA_RATIO_BOUNDS[1])
        lo.append(-np.inf)  # offset / scale
        hi.append(np.inf)
        self.lower = np.array(lo)
        self.upper = np.array(hi)
        self.n_nonlinear = len(lo) - 1
        self._cache_key = None
        self._cache = None
        self.evaluations = 0

    # u <-> parameters
    def params(self, u: np.ndarray):
        d = self.dm.params_to_dict(self.reference)
        for k, name in enumerate(self.log_names):
            d[name] = math.exp(u[k])
        if self.kind == "bouc_wen":
            d["beta_per_m2"] = u[len(self.log_names)] * d["gamma_per_m2"]
        return self.dm.params_from_dict(self.kind, d)

    def offset(self, u: np.ndarray) -> float:
        return float(u[-1] * self.scale)

    def vector(self, params, offset_N: float) -> np.ndarray:
        d = self.dm.params_to_dict(params)
        u = [math.log(max(d[k], 1e-300)) for k in self.log_names]
        if self.kind == "bouc_wen":
            u.append(d["beta_per_m2"] / d["gamma_per_m2"])
        u.append(offset_N / self.scale)
        u = np.array(u)
        eps = 1e-9 * np.where(np.isfinite(self.upper - self.lower), self.upper - self.lower, 1.0)
        return np.clip(u, self.lower + eps, self.upper - eps)

    def _force(self, params, substeps=None, use=False) -> Optional[np.ndarray]:
        self.evaluations += 1
        try:
            f = simulate(params, self.v_max, self.t, self.x, self.xd, self.v, self.backend, substeps, use)
        except ValueError:
            return None
        return f if np.all(np.isfinite(f)) else None

    def _base(self, u: np.ndarray):
        key = u.tobytes()
        if key != self._cache_key:
            sub = np.zeros(len(self.t) - 1, dtype=np.int64) if self.backend == "compiled" else None
            try:
                p = self.params(u)
            except ValueError:
                f = None
            else:
                f = self._force(p, sub)
            self._cache_key, self._cache = key, (f, sub)
        return self._cache

    def residual(self, u: np.ndarray) -> np.ndarray:
        f, _ = self._base(u)
        if f is None:  # a trial point the damper cannot be stepped at: a large, flat penalty
            return np.full(len(self.t), 10.0)
        return (f + self.offset(u) - self.f) / self.scale

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        f0, sub = self._base(u)
        J = np.zeros((len(self.t), len(u)))
        J[:, -1] = 1.0
        if f0 is None:
            return J
        use = sub is not None

        def column(j):
            for sign in (1.0, -1.0):
                w = u.copy()
                w[j] += sign * _FD_STEP
                if not (self.lower[j] <= w[j] <= self.upper[j]):
                    continue
                try:
                    p = self.params(w)
                except ValueError:
                    continue
                fj = self._force(p, sub, use)
                if fj is not None:
                    return j, (fj - f0) / (w[j] - u[j]) / self.scale
            return j, np.zeros(len(self.t))

        cols = range(self.n_nonlinear)
        if self.threads > 1:
            with ThreadPoolExecutor(self.threads) as pool:
                results = list(pool.map(column, cols))
        else:
            results = [column(j) for j in cols]
        for j, c in results:
            J[:, j] = c
        return J

    def cost(self, u: np.ndarray) -> float:
        r = self.residual(u)
        return float(0.5 * r @ r)

    def solve(self, u0: np.ndarray, max_nfev: Optional[int]):
        return optimize.least_squares(self.residual, u0, jac=self.jacobian, bounds=(self.lower, self.upper),
                                      method="trf", x_scale=1.0, ftol=1e-12, xtol=1e-10, gtol=1e-10,
                                      max_nfev=max_nfev)


def scaled_parameters(dm, params, kind: str, factor: float, changes: dict):
    """``params`` with its force-scaled parameters times ``factor`` and each of ``changes`` applied."""
    d = dm.params_to_dict(params)
    for name in _FORCE_SCALED[kind]:
        d[name] *= factor
    for name, f in changes.items():
        d[name] *= f
    return dm.params_from_dict(kind, d)


def force_scale(f_pred: np.ndarray, f_meas: np.ndarray) -> tuple:
    """Least-squares ``(k, offset)`` of ``f_meas ~ k f_pred + offset`` (k > 0)."""
    A = np.column_stack([f_pred, np.ones_like(f_pred)])
    (k, off), *_ = np.linalg.lstsq(A, f_meas, rcond=None)
    if not (k > 0 and math.isfinite(k)):
        k = float(np.std(f_meas) / max(np.std(f_pred), 1e-300))
        off = float(np.mean(f_meas) - k * np.mean(f_pred))
    return float(k), float(off)


def _starts(problem: _Problem) -> list:
    """Every start: each preset of the model, scaled to the data's force, and its variants."""
    dm = problem.dm
    starts = []
    for name, preset in dm.PRESETS.items():
        if dm.params_kind(preset) != problem.kind:
            continue
        f = problem._force(preset)
        if f is None:
            continue
        k, off = force_scale(f, problem.f)
        for changes in _VARIANTS[problem.kind]:
            try:
                p = scaled_parameters(dm, preset, problem.kind, k, changes)
            except ValueError:
                continue
            label = f"{name} x{k:.3g}" + "".join(f", {n.split('_')[0]} x{v:g}" for n, v in changes.items() if v != 1.0)
            u = problem.vector(p, off)
            starts.append({"label": label, "u": u, "cost": problem.cost(u)})
    starts.sort(key=lambda s: s["cost"])
    return starts


def window_scores(measured: np.ndarray, predicted: np.ndarray) -> dict:
    """The scores of a prediction over one window: NRMSE, largest error, peak-force error."""
    err = measured - predicted
    peak_m = float(np.max(np.abs(measured - np.mean(measured))))
    peak_p = float(np.max(np.abs(predicted - np.mean(measured))))
    return {"nrmse": nrmse(measured, predicted), "max_abs_error_N": float(np.max(np.abs(err))),
            "peak_force_error": (peak_p - peak_m) / peak_m if peak_m > 0 else float("nan"),
            "samples": int(len(measured))}


def fit_damper(rec: Record, model: str, n_fit: int, v_max_V: float, backend: str = "auto",
               threads: Optional[int] = None, log: Optional[Callable[[str], None]] = None) -> dict:
    """Least-squares fit of one damper model to a record's fit window (samples ``0..n_fit-1``).

    Unknowns: LuGre, all six parameters; Bouc-Wen, c0a, c0b, k0, c1a, c1b, k1, alpha_a, alpha_b,
    gamma, beta and the filter rate eta (A is held at the preset's value: ``(alpha, A, gamma,
    beta) -> (s alpha, A / s, s gamma, s beta)`` gives the same force for any s > 0, so one of
    them must be fixed; n = 2 and x0, which the zeroed force does not see, stay at the preset's);
    both plus a constant force offset. Positive parameters are fitted as logarithms, bounded
    within five decades of the preset scaled to the data; Bouc-Wen's ``beta / gamma`` within
    [-0.95, 1]. Starts: every preset of the model with its force scaled to the data (an exact
    scaling: see ``_FORCE_SCALED``) and scaled variants (LuGre a0 x 0.2, 1, 5; Bouc-Wen gamma =
    beta x 0.25, 1, 4 and eta x 0.5, 1, 2); each start's cost is evaluated, the best three get
    a short fit (15 evaluations) and the best of those goes on to convergence. Residual ``(f_model + offset - f) / std(f)``; Jacobian by
    forward differences in the log-parameters, with the Bouc-Wen sub-step counts of the base
    point held (so that a change of sub-step count cannot masquerade as a derivative), columns
    computed in threads.

    Parameters
    ----------
    rec : Record
    model : {"lugre", "bouc-wen"}
    n_fit : int
        Samples of the fit window.
    v_max_V : float
        The damper's voltage limit.
    backend : str
        Of :func:`simulate`.
    threads : int, optional
        Threads for the Jacobian (default: the machine's cores, at most 8).
    log : callable, optional
        Receives progress lines.

    Returns
    -------
    dict
        ``params`` (the dataclass), ``offset_N``, ``starts`` (label, initial cost, final cost),
        ``at_bounds`` (fields at a fit bound), ``evaluations``, ``status`` (of least_squares).
    """
    from fmus.damper import mr_damper_models as dm

    kind = MODELS[model]
    if backend == "auto":
        backend = "compiled" if compiled_available() else "python"
    if threads is None:  # the Python classes hold the GIL: threads would only add overhead
        threads = 1 if backend == "python" else max(1, min(8, os.cpu_count() or 1))
    ref_name = "lugre_fit_spencer" if kind == "lugre" else "spencer1997"
    reference = dm.PRESETS[ref_name]
    tmp = _Problem(kind, reference, rec, n_fit, v_max_V, backend, 1)
    f_ref = tmp._force(reference)
    k_ref, _ = force_scale(f_ref, tmp.f) if f_ref is not None else (1.0, 0.0)
    reference = scaled_parameters(dm, reference, kind, k_ref, {})
    problem = _Problem(kind, reference, rec, n_fit, v_max_V, backend, threads)
    starts = _starts(problem)
    if not starts:
        raise IdentifyError(f"{rec.path}: no preset of the {model} model can be simulated on this record (the "
                            "damper cannot be stepped: a velocity too fast for the sample steps?)")
    say = log or (lambda s: None)
    results = []
    with _one_blas_thread():
        for s in starts[:_SHORT_FITS]:
            res = problem.solve(s["u"], _SHORT_NFEV)
            s["short_fit_cost"] = float(res.cost)
            results.append((res.cost, res, s))
            say(f"  start {s['label']}: cost {s['cost']:.4g} -> {res.cost:.4g} ({_SHORT_NFEV} evaluations at most)")
        results.sort(key=lambda r: r[0])
        best_cost, best, best_start = results[0]
        best = problem.solve(best.x, None)
    best_start["fitted_cost"] = float(best.cost)
    say(f"  best start {best_start['label']} to convergence: cost {best.cost:.4g}")
    u = best.x
    params = problem.params(u)
    span = problem.upper - problem.lower
    names = list(problem.log_names) + (["beta_per_m2"] if kind == "bouc_wen" else [])
    at_bounds = [names[j] for j in range(problem.n_nonlinear)
                 if min(u[j] - problem.lower[j], problem.upper[j] - u[j]) < 1e-6 * span[j]]
    return {"params": params, "offset_N": problem.offset(u), "starts": starts, "best_start": best_start["label"],
            "at_bounds": at_bounds, "evaluations": problem.evaluations, "status": best.message,
            "reference": ref_name, "backend": backend}


# ---------------------------------------------------------------------------------------------
# the paper's route: the controller's adaptive identification, offline
# ---------------------------------------------------------------------------------------------
def adaptive_identification(rec: Record, n_fit: int, prior, sigma_1_N_s_per_m: float, offset_N: float,
                            v_max_V: float) -> dict:
    """Run the controller's adaptive identification (paper eqs 4-6) over the fit window.

    :class:`fmus.controller.mr_controller_laws.MRControllerLaw` in its identification-only step
    (``step_identification``) with the plain normalised gradient law of the identification
    experiments (``IDENTIFICATION_EXPERIMENT``: h Gamma = 1 at 1 ms, capped so that h Gamma <= 1
    at the record's longest step; no dead zone, leakage or gain margin), the observer gain L = 0, starting from ``prior`` (the LuGre preset scaled to the
    data, not the least-squares fit) with its projection band (x 1/5 .. x 5), and ``s1`` fixed at
    ``sigma_1_N_s_per_m`` (the law identifies five combinations only; s1 is its known design
    constant: here the least-squares value). The force it sees is the measured force minus the
    least-squares offset (the law has no offset term). At sample ``k`` the law's regressor uses
    the voltage of sample ``k`` with the force of sample ``k`` (the data's alignment: the LuGre
    force has direct feedthrough of the voltage).

    Parameters
    ----------
    rec : Record
    n_fit : int
        Samples of the fit window.
    prior : LuGreParams
        Initial estimates (five of them; its s1 is replaced by ``sigma_1_N_s_per_m``).
    sigma_1_N_s_per_m : float
        The fixed s1.
    offset_N : float
        Subtracted from the measured force.
    v_max_V : float

    Returns
    -------
    dict
        ``estimates`` (physical ``sigma_a, sigma_0, a0, sigma_2, sigma_b`` where the run ends),
        ``initial``, ``at_bounds`` (names at a projection bound), ``params`` (the LuGreParams of the
        end estimates, or None if they are not a passive damper: sigma_2 < 0).
    """
    from fmus.controller import mr_controller_laws as law
    from fmus.damper import mr_damper_models as dm

    initial = (prior.sigma_a_N_per_m, prior.sigma_0_N_per_m_V, prior.a0_per_m, prior.sigma_2_N_s_per_m,
               prior.sigma_b_N_s_per_m_V)
    initial = tuple(max(v, 1e-12) for v in initial)
    lo, hi = law.projection_band(initial, law.DAMPER_BAND)
    fields = dict(law.IDENTIFICATION_EXPERIMENT)
    # h Gamma <= 1 at the record's longest step (1000 1/s is h Gamma = 1 at 1 ms; records are faster)
    h_max = float(np.max(np.diff(rec.time_s[:n_fit])))
    fields["Gamma_diag"] = tuple(min(g, 1.0 / h_max) for g in fields["Gamma_diag"])
    config = law.ControllerConfig(strategy=law.STRATEGY_PASSIVE, v_max_V=v_max_V,
                                  sigma_1_N_s_per_m=sigma_1_N_s_per_m, damper_initial_estimates=initial,
                                  damper_lower_bounds=lo, damper_upper_bounds=hi, observer_gain_L=0.0,
                                  max_abs_force_N=1e12, max_abs_velocity_m_per_s=1e12, **fields)
    ctl = law.MRControllerLaw(config, len(config.nominal_mass_matrix))  # identification only: any building
    t = rec.time_s
    xd = rec.velocity_m_per_s.tolist()
    f = (rec.force_N - offset_N).tolist()
    v = rec.voltage_V.tolist()
    dt = np.diff(t).tolist()
    n = n_fit
    for k in range(n - 1):
        ctl.step_identification(xd[k], f[k], v[k + 1], dt[k])
    est = ctl.damper_estimates
    names = ("sigma_a", "sigma_0", "a0", "sigma_2", "sigma_b")
    th, tlo, thi = ctl.theta_M_hat, config.theta_M_bounds()[0], config.theta_M_bounds()[1]
    at = [names[i] for i in range(5) if th[i] <= tlo[i] * (1 + 1e-9) or th[i] >= thi[i] * (1 - 1e-9)]
    try:
        params = dm.LuGreParams(est[0], est[1], sigma_1_N_s_per_m, est[3], est[4], est[2])
    except ValueError:
        params = None
    return {"estimates": dict(zip(names, est)), "initial": dict(zip(names, initial)), "at_bounds": at,
            "params": params, "sigma_1_fixed": sigma_1_N_s_per_m,
            "settings": {"Gamma_diag": list(config.Gamma_diag), "observer_gain_L": 0.0, "mu": config.mu}}


