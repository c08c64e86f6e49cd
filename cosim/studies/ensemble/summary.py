"""An ensemble's summary: percentiles and paired reductions of each metric, its tables and boxplots."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .. import experiments as ex
from ... import metrics
from .spec import EnsembleSpec, RESULTS_FILE

__all__ = ["summarise", "write_summary"]


# -- the summary ------------------------------------------------------------------------------------
PERCENTILES = (5.0, 50.0, 95.0)


def _metric_values(entry: dict, n: int) -> dict:
    """The scalar metrics of one run (name -> float or None)."""
    out = {}
    for i in range(n):
        out[f"peak_a{i + 1}_m_per_s2"] = entry["peak_abs_accel_m_per_s2"][i]
    for i in range(n):
        out[f"rms_a{i + 1}_m_per_s2"] = entry["rms_abs_accel_m_per_s2"][i]
    out["peak_drift_mm"] = 1e3 * max(entry["peak_drift_m"])
    out["peak_force_N"] = entry.get("peak_damper_force_N")
    for j in metrics.CRITERIA:
        out[j] = entry["criteria"].get(j)
    return out


def _reduction_keys(n):
    return [f"peak_a{i}_m_per_s2" for i in range(1, n + 1)] + [f"rms_a{i}_m_per_s2" for i in range(1, n + 1)] + [
        "peak_drift_mm"]


def summarise(spec: EnsembleSpec, rows: dict) -> dict:
    """Per group ("all" and each motion label) and strategy: (p5, median, p95) of each metric
    and of its reduction relative to uncontrolled on the same sample (``1 - x / x_unc``).

    Returns ``{"stats": [{"group", "strategy", "metric", "kind", "n", "p5", "median", "p95"}],
    "paired": [{"group", "strategy", "metric", "kind", "n", "share"}] (see :func:`_paired`),
    "failed": [sample ids with an error], "n": samples used}``; percentiles by numpy's linear rule.

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    rows : dict
        Sample id -> row.

    Returns
    -------
    dict
        ``{"stats": [...], "paired": [...], "failed": [...], "n": int}`` as described above.
    """
    n = spec.base.structure.stories
    ok = [rows[i] for i in sorted(rows) if "results" in rows[i]]
    failed = sorted(i for i, r in rows.items() if "results" not in r)
    groups = {"all": ok}
    if len(spec.motions) > 1:
        groups.update({m.label: [r for r in ok if r["motion"] == m.label] for m in spec.motions})
    stats = []
    for group, grows in groups.items():
        if not grows:
            continue
        for strategy in spec.strategies:
            values, reductions = {}, {}
            for r in grows:
                mine = _metric_values(r["results"][strategy], n)
                unc = _metric_values(r["results"]["uncontrolled"], n)
                for k, v in mine.items():
                    if v is not None:
                        values.setdefault(k, []).append(v)
                for k in _reduction_keys(n):
                    reductions.setdefault(k, []).append(1.0 - mine[k] / unc[k])
            for kind, table in (("value", values), ("reduction", reductions)):
                if kind == "reduction" and strategy == "uncontrolled":
                    continue
                for k, vs in table.items():
                    p5, p50, p95 = (float(v) for v in np.percentile(vs, PERCENTILES))
                    stats.append({"group": group, "strategy": strategy, "metric": k, "kind": kind, "n": len(vs),
                                  "p5": p5, "median": p50, "p95": p95})
    return {"stats": stats, "paired": _paired(spec, groups, n), "failed": failed, "n": len(ok)}


def _paired(spec: EnsembleSpec, groups: dict, n: int) -> list:
    """Paired comparisons on the same samples, per group and acceleration metric:
    ``lowest``: share of samples in which a strategy has the lowest value of the controlled
    strategies (ties: the first in the spec's order); ``adaptive_lower``: share of samples in
    which "adaptive" is strictly lower than the strategy."""
    controlled = [s for s in spec.strategies if s != "uncontrolled"]
    keys = _reduction_keys(n)[:2 * n]
    out = []
    for group, grows in groups.items():
        if not grows or not controlled:
            continue
        for k in keys:
            vals = np.array([[_metric_values(r["results"][s], n)[k] for s in controlled] for r in grows])
            best = np.argmin(vals, axis=1)
            for j, strategy in enumerate(controlled):
                out.append({"group": group, "strategy": strategy, "metric": k, "kind": "lowest", "n": len(grows),
                            "share": float(np.mean(best == j))})
                if "adaptive" in controlled and strategy != "adaptive":
                    a = controlled.index("adaptive")
                    out.append({"group": group, "strategy": strategy, "metric": k, "kind": "adaptive_lower",
                                "n": len(grows), "share": float(np.mean(vals[:, a] < vals[:, j]))})
    return out


def _labels():
    return {key: label for key, label, _ in ex.COMPARE_CASES}


def _tables(spec: EnsembleSpec, summary: dict, group: str) -> tuple[tuple, tuple]:
    """(header, rows) of the value table and of the reduction table of one group."""
    n = spec.base.structure.stories
    labels = _labels()
    index = {(s["strategy"], s["metric"], s["kind"]): s for s in summary["stats"] if s["group"] == group}
    cols = ([f"peak_a{i}_m_per_s2" for i in range(1, n + 1)] + [f"rms_a{i}_m_per_s2" for i in range(1, n + 1)]
            + ["peak_drift_mm", "peak_force_N", "J1", "J2", "J4", "J5"])
    names = ([f"peak a{i} [m/s2]" for i in range(1, n + 1)] + [f"rms a{i} [m/s2]" for i in range(1, n + 1)]
             + ["peak drift [mm]", "peak force [N]", "J1", "J2", "J4", "J5"])

    def cell(st, fmt, scale=1.0):
        if st is None:
            return "-"
        return f"{fmt.format(scale * st['median'])} [{fmt.format(scale * st['p5'])}, {fmt.format(scale * st['p95'])}]"

    values = []
    for strategy in spec.strategies:
        values.append([labels[strategy]] + [cell(index.get((strategy, c, "value")), "{:.0f}" if c == "peak_force_N"
                                                 else "{:.2f}") for c in cols])
    rcols = _reduction_keys(n)
    rnames = [nm.split(" [")[0] for nm in names[:2 * n]] + ["peak drift"]
    reductions = []
    for strategy in spec.strategies[1:]:
        reductions.append([labels[strategy]] + [cell(index.get((strategy, c, "reduction")), "{:.0f}", 100.0)
                                                for c in rcols])
    return (["strategy"] + names, values), (["strategy"] + [f"{nm} [%]" for nm in rnames], reductions)


def _paired_tables(spec: EnsembleSpec, summary: dict, group: str) -> list:
    """[(title, header, rows)] of the paired shares of one group, in percent of the samples."""
    n = spec.base.structure.stories
    labels = _labels()
    keys = _reduction_keys(n)[:2 * n]
    header = ["strategy"] + [f"peak a{i}" for i in range(1, n + 1)] + [f"rms a{i}" for i in range(1, n + 1)]
    index = {(p["strategy"], p["metric"], p["kind"]): p["share"] for p in summary["paired"] if p["group"] == group}
    out = []
    for kind, title in (("lowest", "lowest of the controlled strategies [% of samples]"),
                        ("adaptive_lower", "adaptive lower than this strategy [% of samples]")):
        rows = [[labels[s]] + [f"{100 * index[(s, k, kind)]:.0f}" for k in keys]
                for s in spec.strategies if (s, keys[0], kind) in index]
        if rows:
            out.append((title, header, rows))
    return out


def write_summary(spec: EnsembleSpec, rows: dict, out_dir) -> dict:
    """``summary.csv`` (long format), ``summary.md``, box plots; returns ``{"files", "text"}``
    with ``text`` the terminal tables (cells: median [5 %, 95 %]).

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    rows : dict
        Sample id -> row.
    out_dir : str or Path
        Destination folder.

    Returns
    -------
    dict
        ``{"files": [...], "text": str}``.
    """
    from ..experiments import format_table, markdown_table

    out_dir = Path(out_dir)
    summary = summarise(spec, rows)
    files = []
    keys = ("group", "strategy", "metric", "kind", "n", "p5", "median", "p95")
    with open(out_dir / "summary.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        w.writerows([[s[k] for k in keys] for s in summary["stats"]])
        # paired shares: the share of the samples in the median column, no percentiles
        w.writerows([[p["group"], p["strategy"], p["metric"], p["kind"], p["n"], "", p["share"], ""]
                     for p in summary["paired"]])
    files.append(out_dir / "summary.csv")
    groups = list(dict.fromkeys(s["group"] for s in summary["stats"]))
    text, md = [], [f"# Ensemble {spec.name}: {summary['n']} samples, plant {spec.plant}, seed {spec.seed}", "",
                    ("Cells: median [5 %, 95 % percentiles] over the samples; reductions relative to the "
                     "uncontrolled run of the same sample, 1 - x / x_uncontrolled."), ""]
    for group in groups:
        (vh, vr), (rh, rr) = _tables(spec, summary, group)
        n_group = next(s["n"] for s in summary["stats"] if s["group"] == group)
        title = f"{group} ({n_group} samples)"
        text += [f"{title}: values", format_table(vh, vr), "", f"{title}: reduction relative to uncontrolled",
                 format_table(rh, rr), ""]
        md += [f"## {title}", "", markdown_table(vh, vr), "", "Reduction relative to uncontrolled [%]:", "",
               markdown_table(rh, rr), ""]
        for ptitle, ph, pr in _paired_tables(spec, summary, group):
            text += [f"{title}: {ptitle}", format_table(ph, pr), ""]
            md += [f"Paired, {ptitle}:", "", markdown_table(ph, pr), ""]
    if summary["failed"]:
        line = f"failed samples (no results, see 'error' in {RESULTS_FILE}): {summary['failed']}"
        text.append(line)
        md.append(line)
    (out_dir / "summary.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    files.append(out_dir / "summary.md")
    files += boxplots(spec, rows, out_dir)
    return {"files": files, "text": "\n".join(text), "summary": summary}


def boxplots(spec: EnsembleSpec, rows: dict, out_dir) -> list:
    """One PNG per quantity (peak, RMS absolute acceleration): a panel per floor, a box per
    controlled strategy (the uncontrolled median, several times larger, in the panel title so
    that it does not flatten the boxes); box = quartiles, line = median, whiskers = 5 and 95 %
    percentiles, dots = samples beyond them."""
    from ... import figures

    n = spec.base.structure.stories
    labels = _labels()
    ok = [rows[i] for i in sorted(rows) if "results" in rows[i]]
    files = []
    if not ok:
        return files
    for key, title, fname in (("peak_abs_accel_m_per_s2", "Peak absolute acceleration", "boxplot_peak_accel.png"),
                              ("rms_abs_accel_m_per_s2", "RMS absolute acceleration", "boxplot_rms_accel.png")):
        fig = figures.new_figure((4.0 * n, 4.8), figures.DPI)
        axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
        shown = [s for s in spec.strategies if s != "uncontrolled"] or list(spec.strategies)
        for i, ax in enumerate(axes):
            data = [[r["results"][s][key][i] for r in ok] for s in shown]
            ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops={"markersize": 3})
            ax.set_xticks(range(1, len(shown) + 1), [labels[s] for s in shown], rotation=45, ha="right", fontsize=8)
            unc = float(np.median([r["results"]["uncontrolled"][key][i] for r in ok]))
            ax.set_title(f"floor {i + 1} (uncontrolled: median {unc:.2f} m/s2)", fontsize=10)
            ax.grid(True, axis="y", alpha=0.3)
        axes[0].set_ylabel(f"{title.lower()} [m/s2]")
        fig.suptitle(f"{title}, ensemble {spec.name} ({len(ok)} samples, plant {spec.plant})")
        files.append(figures.save_figure(fig, out_dir / fname))
    return files
