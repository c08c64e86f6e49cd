"""``mr-cosim reproduce``: published results run again, each entry beside the published value.

``dyke1996``: Table 2 of Dyke, Spencer, Sain & Carlson (1996), *Modeling and control of
magnetorheological dampers for seismic response reduction*, Smart Mater. Struct. 5:565-575:
peak floor displacements, story drifts, absolute accelerations and damper force of the 3-story
frame under El Centro NS compressed five times, uncontrolled, passive-off (0 V), passive-on
(2.25 V) and clipped-optimal. The record is the USGS digitisation (``elcentro-usgs``, as
recorded), the plant the default benchmark (DESIGN.md section 3), the clipped-optimal design
``mr_controller_laws.LQG_DESIGNS["dyke1996"]``; the published values are package data
(``data/published/dyke1996_table2.json``). What the design assumes, and why the rows differ
where they do: docs/validation.md.

Besides the table, the command measures how the clipped-optimal row depends on the one weight
the paper's text does not establish (q/r, :data:`SENSITIVITY_WEIGHTS`).
"""

from __future__ import annotations

import importlib.resources
import json
from pathlib import Path
from typing import Optional

from . import experiments as ex
from .. import metrics
from ..scenarios import scenario as sc

__all__ = ["REPRODUCTIONS", "ROWS", "SENSITIVITY_WEIGHTS", "EVERY_FLOOR_WEIGHTS", "NOISE_FACTORS", "published", "dyke1996_scenario", "case_rows",
           "relative_differences", "table_markdown", "sensitivity_markdown", "reproduce"]

#: What ``mr-cosim reproduce`` knows.
REPRODUCTIONS = ("dyke1996",)
#: Table 2's rows: name -> scenario changes (the cases of ``mr-cosim compare``, passive-on at v_max).
ROWS = {
    "uncontrolled": {"damper": {"enabled": False}},
    "passive-off": {"controller": {"strategy": "passive", "passive_voltage_V": 0.0}},
    "passive-on": {"controller": {"strategy": "passive", "passive_voltage_V": None}},
    "clipped-optimal": {"controller": {"strategy": "clipped-optimal"}},
}
#: The control weights q/r of the sensitivity of the clipped-optimal row (the design's own: 1e15).
SENSITIVITY_WEIGHTS = (1e9, 1e11, 1e13, 1e14, 1e15, 1e16, 1e17)
#: The weights q/r of the every-floor form (every floor's acceleration weighted), the paper's noise model.
EVERY_FLOOR_WEIGHTS = (1e2, 1e4, 1e6, 1e8, 1e10, 1e12)
#: The assumed parts of the noise model, each scaled by these factors (the displacement sensor's intensity,
#: and gamma = W / Va through W).
NOISE_FACTORS = (1e-2, 1e2)
_QUANTITIES = (("x_cm", "x", 3), ("drift_cm", "d", 3), ("a_cm_per_s2", "a", 0))


def published(name: str = "dyke1996") -> dict:
    """The published table (package data ``data/published/<name>_table2.json``).

    Parameters
    ----------
    name : str
        A key of :data:`REPRODUCTIONS`.

    Returns
    -------
    dict
        ``{"source": str, "units": {...}, "rows": {row: {"x_cm": [..], "drift_cm": [..],
        "a_cm_per_s2": [..], "force_N": float or None}}}``.
    """
    if name not in REPRODUCTIONS:
        raise ValueError(f"reproduction = {name!r}: must be one of {', '.join(map(repr, REPRODUCTIONS))}")
    res = importlib.resources.files("cosim").joinpath("data", "published", f"{name}_table2.json")
    return json.loads(res.read_text(encoding="utf-8"))


def dyke1996_scenario(backend: Optional[str] = None, design: Optional[dict] = None,
                      motion: Optional[dict] = None) -> sc.Scenario:
    """The benchmark of Table 2: the default plant, the USGS El Centro compressed 5x, clipped-optimal
    with the design of Dyke et al. (``LQG_DESIGNS["dyke1996"]``, or ``design``: ControllerConfig fields).

    Parameters
    ----------
    backend : str, optional
        Backend (default ``compiled``: the fastest; every backend gives the same numbers).
    design : dict, optional
        ControllerConfig fields of the clipped-optimal design, over the paper's.
    motion : dict, optional
        ``[ground_motion]`` keys over the USGS record's.

    Returns
    -------
    Scenario
    """
    from fmus.controller import mr_controller_fmu as ctl
    from fmus.controller import mr_controller_laws as law

    fields = {**law.LQG_DESIGNS["dyke1996"], **(design or {})}
    base = sc.Scenario(name="dyke1996").replace(
        simulation={"backend": backend or "compiled"},
        ground_motion={"source": "elcentro-usgs", "time_scale": 0.2, "amplitude_scale": 1.0, **(motion or {})},
        controller={"strategy": "clipped-optimal", "parameters": ctl.fmu_parameters(fields)})
    return sc.validate(base, "reproduce dyke1996")


def _row(response: metrics.Response) -> dict:
    s = metrics.summary(response)
    return {"x_cm": [100.0 * v for v in s["peak_displacement_m"]], "drift_cm": [100.0 * v for v in s["peak_drift_m"]],
            "a_cm_per_s2": [100.0 * v for v in s["peak_abs_accel_m_per_s2"]], "force_N": s["peak_damper_force_N"]}


def case_rows(base: sc.Scenario, rows=tuple(ROWS)) -> dict:
    """Table 2's peak responses of ``base``'s cases, in the table's units.

    Parameters
    ----------
    base : Scenario
        :func:`dyke1996_scenario`.
    rows : sequence of str
        Keys of :data:`ROWS`.

    Returns
    -------
    dict
        Row -> ``{"x_cm", "drift_cm", "a_cm_per_s2", "force_N"}`` (force None without a damper).
    """
    scenarios = [ex.case_scenario(base, ROWS[r]) for r in rows]
    out = {}
    for r, s, res in zip(rows, scenarios, ex.run_scenarios(scenarios)):
        if isinstance(res, Exception):
            raise res
        out[r] = _row(res[1])
    return out


def relative_differences(rows: dict, reference: dict) -> dict:
    """``value / published - 1`` of every entry (None where the table has no value).

    Parameters
    ----------
    rows : dict
        :func:`case_rows`.
    reference : dict
        The published rows (``published()["rows"]``).

    Returns
    -------
    dict
        The same shape as ``rows``.
    """
    out = {}
    for r, row in rows.items():
        ref = reference[r]
        out[r] = {k: [v / p - 1.0 for v, p in zip(row[k], ref[k])] for k, _, _ in _QUANTITIES}
        f, pf = row["force_N"], ref["force_N"]
        out[r]["force_N"] = None if f is None or pf is None else f / pf - 1.0
    return out


def _cells(row: dict, digits_force=0) -> list:
    cells = [f"{v:.{d}f}" for k, _, d in _QUANTITIES for v in row[k]]
    return cells + ["-" if row["force_N"] is None else f"{row['force_N']:.{digits_force}f}"]


def table_markdown(rows: dict, reference: dict, diff: dict) -> str:
    """Table 2 with this run, the published value and the relative difference of every entry.

    Parameters
    ----------
    rows, reference, diff : dict
        :func:`case_rows`, the published rows, :func:`relative_differences`.

    Returns
    -------
    str
        A Markdown table (x, d in cm; a in cm/s^2; f in N; differences in %).
    """
    head = ["case", ""] + [f"{s}{i}" for _, s, _ in _QUANTITIES for i in (1, 2, 3)] + ["f"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for r, row in rows.items():
        d = diff[r]
        rel = [f"{100 * v:+.1f} %" for k, _, _ in _QUANTITIES for v in d[k]]
        rel.append("-" if d["force_N"] is None else f"{100 * d['force_N']:+.1f} %")
        lines.append("| " + " | ".join([r, "this run"] + _cells(row)) + " |")
        lines.append("| " + " | ".join(["", "Table 2"] + _cells(reference[r])) + " |")
        lines.append("| " + " | ".join(["", "difference"] + rel) + " |")
    return "\n".join(lines) + "\n"


def sensitivity_markdown(by_weight: dict, reference: dict, label: str = "q/r", rows_from_label: bool = False) -> str:
    """The clipped-optimal row against q/r: each entry's difference from Table 2, and the largest.

    Parameters
    ----------
    by_weight : dict
        q/r (or a design's name) -> the clipped-optimal row (:func:`case_rows`).
    reference : dict
        The published rows.
    label : str
        Title of the first column.
    rows_from_label : bool
        Compare each entry with the published row its label starts with (``"passive-on, ..."``)
        instead of the clipped-optimal row.

    Returns
    -------
    str
        A Markdown table.
    """
    head = [label] + [f"{s}{i}" for _, s, _ in _QUANTITIES for i in (1, 2, 3)] + ["f", "largest |difference|"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for w, row in by_weight.items():
        case = w.split(",")[0] if rows_from_label else "clipped-optimal"
        d = relative_differences({case: row}, reference)[case]
        vals = [v for k, _, _ in _QUANTITIES for v in d[k]] + [d["force_N"]]
        cells = ["-" if v is None else f"{100 * v:+.1f} %" for v in vals]
        lines.append("| " + " | ".join([w if isinstance(w, str) else f"{w:.0e}"] + cells
                                       + [f"{100 * max(abs(v) for v in vals if v is not None):.1f} %"]) + " |")
    return "\n".join(lines) + "\n"


def reproduce(name: str, out_dir: Path, backend: Optional[str] = None, sensitivity: bool = True) -> dict:
    """Run a published table again; write ``table.md``, ``table.json`` (and ``sensitivity.md``).

    ``table.json``: ``{"rows": {row: {"x_cm": [..], "drift_cm": [..], "a_cm_per_s2": [..],
    "force_N": float or null}}, "published": {same shape}, "relative_difference": {same shape},
    "source": str, "scenario": {...}}``.

    Parameters
    ----------
    name : str
        A key of :data:`REPRODUCTIONS`.
    out_dir : Path
        Destination folder.
    backend : str, optional
        Backend of the runs (default ``compiled``).
    sensitivity : bool
        Also run the clipped-optimal row at every q/r of :data:`SENSITIVITY_WEIGHTS`, and two other
        designs: the every-floor form at :data:`EVERY_FLOOR_WEIGHTS` and the project's default, and the
        paper's design with its assumed noise intensities scaled by :data:`NOISE_FACTORS`
        (``sensitivity.md``, three tables); and the uncontrolled and passive rows on the project's
        default record, Chopra's digitisation scaled to the USGS record's peak (a fourth table).

    Returns
    -------
    dict
        ``{"rows", "published", "relative_difference", "table", "sensitivity", "files"}``.
    """
    ref = published(name)
    base = dyke1996_scenario(backend)
    rows = case_rows(base)
    diff = relative_differences(rows, ref["rows"])
    table = table_markdown(rows, ref["rows"], diff)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    payload = {"rows": rows, "published": ref["rows"], "relative_difference": diff, "source": ref["source"],
               "scenario": base.to_dict()}
    files = [out_dir / "table.md", out_dir / "table.json"]
    files[0].write_text(table, encoding="utf-8")
    files[1].write_text(json.dumps(payload, indent=2, default=ex.jsonable) + "\n", encoding="utf-8")
    sens = None
    if sensitivity:
        from fmus.controller import mr_controller_laws as law

        r = law.LQG_DESIGNS["dyke1996"]["lqg_force_weight_per_N2"]
        def co_row(design):
            return case_rows(dyke1996_scenario(backend, design), ("clipped-optimal",))["clipped-optimal"]

        by_weight = {w: co_row({"lqg_accel_weight_s4_per_m2": w * r}) for w in SENSITIVITY_WEIGHTS}
        others = {f"every floor, q/r = {w:.0e}": co_row({"lqg_regulated_floor": 0, "lqg_accel_weight_s4_per_m2": w * r})
                  for w in EVERY_FLOOR_WEIGHTS}
        others["the project's default (every floor, tuned)"] = co_row(
            {**law.TUNED_CLIPPED_OPTIMAL, "lqg_regulated_floor": 0, "lqg_force_weight_per_N2": 1.0})
        paper = law.LQG_DESIGNS["dyke1996"]
        noise = {}
        for k in NOISE_FACTORS:
            noise[f"Vd x {k:g}"] = co_row({"lqg_disp_noise_intensity_m2_s": k * paper["lqg_disp_noise_intensity_m2_s"]})
        for k in NOISE_FACTORS:
            noise[f"gamma = W/Va x {k:g}"] = co_row(
                {"lqg_ground_accel_intensity_m2_per_s3": k * paper["lqg_ground_accel_intensity_m2_per_s3"]})
        sens = (sensitivity_markdown(by_weight, ref["rows"]) + "\n"
                + sensitivity_markdown(others, ref["rows"], "design") + "\n"
                + sensitivity_markdown(noise, ref["rows"], "noise model"))
        from ..scenarios import ground_motions as gm

        pga_g = gm.elcentro("usgs").pga_m_per_s2 / gm.STANDARD_GRAVITY_M_PER_S2
        chopra = case_rows(dyke1996_scenario(backend, motion={"source": "elcentro", "pga_g": pga_g}),
                           ("uncontrolled", "passive-off", "passive-on"))
        sens += "\n" + sensitivity_markdown({f"{r}, Chopra's record at {pga_g:.4f} g": row for r, row in chopra.items()},
                                             ref["rows"], "row", rows_from_label=True)
        files.append(out_dir / "sensitivity.md")
        files[-1].write_text(sens, encoding="utf-8")
    return {"rows": rows, "published": ref["rows"], "relative_difference": diff, "table": table,
            "sensitivity": sens, "files": files}

