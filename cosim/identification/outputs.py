"""What an identification writes: the damper and controller TOML, the JSON report."""

from __future__ import annotations

import json
from pathlib import Path

from .record import MODELS
from .simulation import nrmse

__all__ = ["controller_toml", "damper_toml", "write_outputs"]


def _toml_value(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    return repr(float(v))


def damper_toml(report: dict) -> str:
    """``damper.toml``: a scenario's ``[damper]`` section for the identified damper.

    Parameters
    ----------
    report : dict
        From :func:`identify`.

    Returns
    -------
    str
        TOML text: ``preset`` (it selects the model), ``v_max_V`` and every parameter of the model
        under ``[damper.parameters]`` by its MRDamper.fmu name.
    """
    kind = MODELS[report["model"]]
    preset = "lugre_fit_spencer" if kind == "lugre" else "spencer1997"
    d = report["data"]
    s = report["fit"]["scores"]
    lines = [f"# MR damper identified by `mr-cosim identify --model {report['model']}` from {Path(d['path']).name}",
             f"# (sha256 {d['sha256']}); force NRMSE fit {s['fit']['nrmse']:.4f}, held out "
             f"{s['held_out']['nrmse']:.4f}; details in identified.json.",
             "# Use it as a scenario's damper: [damper] parameters_file = \"damper.toml\" (relative to the scenario),",
             "# or paste this section into the scenario. The preset only selects the model; every parameter of",
             "# that model is set below. The fitted force offset is the load cell's zero, not the damper's: not here.",
             "[damper]", f"preset = {_toml_value(preset)}", f"v_max_V = {_toml_value(d['v_max_V'])}",
             "", "[damper.parameters]"]
    lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in report["fit"]["parameters"].items()]
    return "\n".join(lines) + "\n"


def controller_toml(report: dict) -> str:
    """``controller_initial.toml``: MRController's initial damper estimates from the LuGre fit.

    Parameters
    ----------
    report : dict
        From :func:`identify` (its LuGre fit: the fit itself for ``--model lugre``, else the LuGre
        fit made for the controller).

    Returns
    -------
    str
        TOML text: ``[controller.parameters]`` with ``identification.sigma_1``,
        ``identification.L`` (the default's ``L sigma_1`` kept), ``damper_initial.*`` and the
        projection band ``damper_lower.*`` / ``damper_upper.*`` (x 1/5 .. x 5).
    """
    from fmus.controller import mr_controller_laws as law

    lugre = report["fit"] if report["controller_lugre_fit"] is None else report["controller_lugre_fit"]
    p = lugre["parameters"]
    s1 = p["lugre.sigma_1"]
    est = {"sigma_a": p["lugre.sigma_a"], "sigma_0": p["lugre.sigma_0"], "a0": p["lugre.a0"],
           "sigma_2": p["lugre.sigma_2"], "sigma_b": p["lugre.sigma_b"]}
    est = {k: max(v, 1e-12) for k, v in est.items()}
    default = law.ControllerConfig()
    L = default.observer_gain_L * default.sigma_1_N_s_per_m / s1
    lines = ["# MRController's initial damper estimates for the damper identified by `mr-cosim identify`",
             f"# ({Path(report['data']['path']).name}, sha256 {report['data']['sha256'][:16]}...): the LuGre least-"
             "squares fit,", f"# held-out force NRMSE {lugre['scores']['held_out']['nrmse']:.4f}. Projection band: "
             f"x 1/{law.DAMPER_BAND:g} .. x {law.DAMPER_BAND:g} of each",
             "# estimate (the controller's default band). identification.L keeps the default's L * sigma_1, its "
             "fraction", "# of the limit 1/sigma_1. Use: [controller] parameters_file = \"controller_initial.toml\", "
             "or paste", "# the table into the scenario's [controller.parameters].",
             "[controller.parameters]", f"\"identification.sigma_1\" = {_toml_value(s1)}",
             f"\"identification.L\" = {_toml_value(L)}"]
    for group, factor in (("damper_initial", 1.0), ("damper_lower", 1.0 / law.DAMPER_BAND),
                          ("damper_upper", law.DAMPER_BAND)):
        lines += [f"\"{group}.{k}\" = {_toml_value(v * factor)}" for k, v in est.items()]
    return "\n".join(lines) + "\n"


def _jsonable(report: dict) -> dict:
    return {k: v for k, v in report.items() if not k.startswith("_")}


def write_outputs(report: dict, out_dir) -> list:
    """Write ``identified.json``, ``damper.toml``, ``controller_initial.toml`` and
    ``identification.png`` into ``out_dir`` (created); their paths.

    Parameters
    ----------
    report : dict
        From :func:`identify`.
    out_dir : str or Path

    Returns
    -------
    list of Path
    """
    from .. import figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    path = out / "identified.json"
    path.write_text(json.dumps(_jsonable(report), indent=2) + "\n", encoding="utf-8")
    files.append(path)
    path = out / "damper.toml"
    path.write_text(damper_toml(report), encoding="utf-8")
    files.append(path)
    path = out / "controller_initial.toml"
    path.write_text(controller_toml(report), encoding="utf-8")
    files.append(path)
    rec, n_fit = report["_record"], report["_n_fit"]
    s = report["fit"]["scores"]
    files.append(figures.identification_loops(
        rec.time_s, rec.displacement_m, rec.velocity_m_per_s, rec.force_N, report["_pred"], n_fit,
        out / "identification.png",
        f"{Path(rec.path).name}: {report['model']} fit, force NRMSE {s['fit']['nrmse']:.3f} (fit), "
        f"{s['held_out']['nrmse']:.3f} (held out)"))
    return files


