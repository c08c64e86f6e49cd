"""The whole identification of ``mr-cosim identify``: read, check, fit, score."""

from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from .record import CONSTANT_VOLTAGE_FRACTION, DEFAULT_TRAIN_FRACTION, IdentifyError, MIN_SAMPLES_PER_PARAMETER, MODELS, Record, parse_column_map, read_record
from .velocity import VELOCITY_WINDOW_S, is_uniform
from .fit import adaptive_identification, fit_damper, fitted_parameter_names, force_scale, scaled_parameters, window_scores
from .simulation import simulate

__all__ = ["identify"]


def _fmu_parameters(params) -> dict:
    from fmus.damper import mr_damper_fmu as fmu
    from fmus.damper import mr_damper_models as dm

    d = dm.params_to_dict(params)
    table = fmu.LUGRE_PARAMETERS if dm.params_kind(params) == "lugre" else fmu.BOUC_WEN_PARAMETERS
    return {name: d[field] for name, field, _, _ in table}


def _check_fit_window(rec: Record, model: str, n_fit: int, train_until: float) -> None:
    kind = MODELS[model]
    n_par = len(fitted_parameter_names(kind)) + 1
    need = MIN_SAMPLES_PER_PARAMETER * n_par
    if n_fit < need:
        last = f", lines {rec.lines[0]}-{rec.lines[n_fit - 1]}" if n_fit else ""
        raise IdentifyError(f"{rec.path}: the fit window t < {train_until:g} s has {n_fit} samples{last}; "
                            f"--model {model} fits {n_par} parameters (with the offset) and needs at least {need} "
                            f"({MIN_SAMPLES_PER_PARAMETER} per parameter)")
    n_held = len(rec) - n_fit
    if n_held < MIN_SAMPLES_PER_PARAMETER:
        raise IdentifyError(f"{rec.path}: {n_held} held-out samples after t = {train_until:g} s (the record ends at "
                            f"line {rec.lines[-1]}, t = {rec.time_s[-1]:g} s); at least {MIN_SAMPLES_PER_PARAMETER} "
                            "are needed to score the fit: lower --train-until")
    f = rec.force_N[:n_fit]
    if float(np.ptp(f)) == 0.0:
        col = rec.columns["force"].split(":")[0]
        raise IdentifyError(f"{rec.path} column {col!r} (force): constant at {float(f[0]):g} N over the fit window "
                            f"t < {train_until:g} s: nothing to fit")
    v = rec.voltage_V[:n_fit]
    vmax = float(np.max(np.abs(v)))
    if vmax == 0.0 or float(np.ptp(v)) <= CONSTANT_VOLTAGE_FRACTION * vmax:
        col = rec.columns["voltage"].split(":")[0]
        terms = ("sigma_0 and sigma_b" if kind == "lugre" else "c0b, c1b, alpha_b and the filter rate eta")
        raise IdentifyError(f"{rec.path} column {col!r} (voltage): constant at {float(np.mean(v)):g} V over the fit "
                            f"window t < {train_until:g} s: the voltage terms ({terms}) cannot be identified from it; "
                            "record with the voltage varying (e.g. switching between 0 and v_max)")


def identify(data_path, model: str, train_until: Optional[float] = None, columns: Optional[str] = None,
             backend: str = "auto", log: Optional[Callable[[str], None]] = None) -> dict:
    """Read, check and identify; nothing is written (see :func:`write_outputs`).

    Parameters
    ----------
    data_path : str or Path
        The CSV record.
    model : {"lugre", "bouc-wen"}
    train_until : float, optional
        Fit on ``t < train_until`` [s, the file's time axis]; default: the first 70 % of the
        record's duration.
    columns : str, optional
        The column map (:func:`parse_column_map`).
    backend : str
        Of :func:`simulate`.
    log : callable, optional
        Receives progress lines.

    Returns
    -------
    dict
        The report written as ``identified.json`` plus ``_record``, ``_fit``, ``_lugre``,
        ``_paper`` (objects for :func:`write_outputs`).

    Raises
    ------
    IdentifyError
        For every input the fit cannot use (see :func:`read_record` and the checks of the fit
        window: too few samples, no held-out samples, a constant voltage).
    """
    import time as _time

    from fmus.damper import mr_damper_models as dm

    if model not in MODELS:
        raise IdentifyError(f"--model {model!r}: expected one of {', '.join(MODELS)}")
    cmap = parse_column_map(columns, origin=f"{data_path} (--columns)")
    rec = read_record(data_path, cmap if columns is not None else None)
    t = rec.time_s
    if train_until is None:
        train_until = float(t[0] + DEFAULT_TRAIN_FRACTION * (t[-1] - t[0]))
    elif not (math.isfinite(train_until) and t[0] < train_until <= t[-1]):
        raise IdentifyError(f"--train-until {train_until!r}: must lie within the record's time, {t[0]:g} s < T <= "
                            f"{t[-1]:g} s ({rec.path})")
    n_fit = int(np.searchsorted(t, train_until, side="left"))
    _check_fit_window(rec, model, n_fit, train_until)
    v_max = float(np.max(rec.voltage_V))
    say = log or (lambda s: None)
    started = _time.perf_counter()
    say(f"{rec.path}: {len(rec)} samples, {t[-1] - t[0]:g} s, median step {np.median(np.diff(t)) * 1e3:.4g} ms; "
        f"fit on t < {train_until:g} s ({n_fit} samples)")
    fit = fit_damper(rec, model, n_fit, v_max, backend, log=say)
    kind = MODELS[model]
    if kind == "lugre":
        lugre_fit = fit
    else:
        say("LuGre fit for the controller's initial estimates:")
        lugre_fit = fit_damper(rec, "lugre", n_fit, v_max, backend, log=say)

    def scores(params, offset):
        try:
            f = simulate(params, v_max, t, rec.displacement_m, rec.velocity_m_per_s, rec.voltage_V, fit["backend"])
        except ValueError as exc:
            raise IdentifyError(f"{rec.path}: the fitted damper cannot be simulated over the whole record: {exc}") from None
        pred = f + offset
        return pred, {"fit": window_scores(rec.force_N[:n_fit], pred[:n_fit]),
                      "held_out": window_scores(rec.force_N[n_fit:], pred[n_fit:])}

    pred, model_scores = scores(fit["params"], fit["offset_N"])
    lugre_pred, lugre_scores = (pred, model_scores) if kind == "lugre" else scores(lugre_fit["params"],
                                                                                   lugre_fit["offset_N"])
    # the paper's route (LuGre): from the best-scaled preset prior, s1 from the least-squares fit
    prior_label = lugre_fit["best_start"].split(" x")[0]
    prior = dm.PRESETS[prior_label]
    f_prior = simulate(prior, v_max, t[:n_fit], rec.displacement_m[:n_fit], rec.velocity_m_per_s[:n_fit],
                       rec.voltage_V[:n_fit], fit["backend"])
    k_prior, _ = force_scale(f_prior, rec.force_N[:n_fit])
    prior = scaled_parameters(dm, prior, "lugre", k_prior, {})
    try:
        paper = adaptive_identification(rec, n_fit, prior, lugre_fit["params"].sigma_1_N_s_per_m,
                                        lugre_fit["offset_N"], v_max)
    except ValueError as exc:  # a law setting the record cannot meet: reported, the fit stands
        paper = {"error": str(exc), "estimates": None, "initial": None, "at_bounds": None, "params": None,
                 "sigma_1_fixed": lugre_fit["params"].sigma_1_N_s_per_m, "settings": None}
    paper_scores = scores(paper["params"], lugre_fit["offset_N"])[1] if paper["params"] is not None else None
    elapsed = _time.perf_counter() - started

    def block(f, sc):
        return {"parameters": _fmu_parameters(f["params"]), "force_offset_N": f["offset_N"], "scores": sc,
                "best_start": f["best_start"], "at_fit_bounds": f["at_bounds"],
                "starts": [{"label": s["label"], "initial_cost": s["cost"], "short_fit_cost": s.get("short_fit_cost"),
                            "fitted_cost": s.get("fitted_cost")} for s in f["starts"]],
                "cost_definition": "half the sum of squared residuals (f_model + offset - f) / std(f) over the fit window",
                "simulations": f["evaluations"], "least_squares_status": f["status"]}

    report = {
        "model": model,
        "fmu_model": 1 if kind == "lugre" else 2,
        "data": {"path": rec.path, "sha256": rec.sha256, "samples": len(rec), "columns": rec.columns,
                 "velocity": ("derived from the displacement (cubic Savitzky-Golay, "
                              f"{VELOCITY_WINDOW_S * 1e3:g} ms window)") if rec.velocity_derived else "measured",
                 "time_s": [float(t[0]), float(t[-1])], "median_step_s": float(np.median(np.diff(t))),
                 "uniform_steps": is_uniform(t), "v_max_V": v_max},
        "train_until_s": float(train_until),
        "fit": block(fit, model_scores),
        "nrmse_definition": "rms(measured - predicted) / std(measured) over the window; predicted includes the offset",
        "controller_lugre_fit": None if kind == "lugre" else block(lugre_fit, lugre_scores),
        "paper_route": {
            "what": "the controller's adaptive identification (observer + normalised gradient law, paper eqs 4-6) run "
                    "offline over the fit window, from the preset prior scaled to the data, sigma_1 fixed at the "
                    "least-squares value; scores: the LuGre model with its end estimates, frozen",
            "prior": f"{prior_label} x{k_prior:.4g}",
            "sigma_1_fixed": paper["sigma_1_fixed"], "initial": paper["initial"], "end_estimates": paper["estimates"],
            "at_projection_bounds": paper["at_bounds"], "settings": paper["settings"], "scores": paper_scores,
            "error": paper.get("error"),
        },
        "wall_time_s": elapsed,
    }
    report["_record"] = rec
    report["_n_fit"] = n_fit
    report["_fit"] = fit
    report["_lugre"] = lugre_fit
    report["_pred"] = pred
    return report


