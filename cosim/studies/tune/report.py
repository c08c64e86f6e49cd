"""What a study writes: the chosen parameters (TOML), its summary.md and its figures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .spec import PENALTY, PHASES, REFERENCE_DESIGN, StudySpec
from .scores import case_score

__all__ = []


def _toml_value(v: float) -> str:
    r = repr(float(v))
    return r if ("e" in r or "." in r) else r + ".0"


def write_outputs(spec: StudySpec, summary: dict, rows: dict, out_dir: Path) -> list:
    """best_parameters.toml, summary.json, summary.md, convergence.png."""
    files = []
    lines = [f"# Chosen designs of study {spec.name!r} (mr-cosim tune; spec hash {summary['spec_hash']}).",
             "# Each table is a [controller.parameters] table for its strategy."]
    for strategy, e in summary["strategies"].items():
        t = e["tuned"]
        note = " (the defaults won on the validation motions)" if e["chosen"]["is_default"] else ""
        d = e["default"]
        scores = ", ".join(f"{ph} {t[ph]['objective']:.4f}" for ph in ("train", "validation", "test"))
        defaults = ", ".join(f"{d[ph]['objective']:.4f}" for ph in ("train", "validation", "test"))
        lines += ["", f"# {strategy}{note}: {scores} (defaults: {defaults})", f'["{strategy}"]']
        lines += [f'"{k}" = {_toml_value(v)}' for k, v in sorted(e["chosen"]["parameters"].items())]
    p = out_dir / "best_parameters.toml"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    files.append(p)
    p = out_dir / "summary.json"
    p.write_text(json.dumps(summary, indent=2, default=list), encoding="utf-8")
    files.append(p)
    p = out_dir / "summary.md"
    p.write_text(summary_markdown(spec, summary), encoding="utf-8")
    files.append(p)
    files.append(convergence_figure(spec, rows, out_dir / "convergence.png"))
    files.append(force_figure(spec, summary, out_dir / "force.png"))
    return files


def summary_markdown(spec: StudySpec, summary: dict) -> str:
    """The study's tables: per strategy, default and tuned, per phase; then per motion."""
    phases = [ph for ph in PHASES if spec.motions(ph)]
    per = spec.population * (spec.budget // spec.population)
    out = [f"Objective `{spec.objective}` (lower is better; 1 = uncontrolled), {per} evaluations per design and "
           f"seed, {len(spec.seeds)} seeds ({', '.join(map(str, spec.seeds))}); motions: {len(spec.train)} training, "
           f"{len(spec.validation)} validation, {len(spec.test)} test, {len(spec.ensemble)} ensemble samples.", ""]
    head = ["train", "validation", "test"]
    if "ensemble" in phases:
        head.append(f"ensemble `{spec.ensemble_name}` ({len(spec.ensemble)} samples): median [5 %, 95 %]")
    out += ["| design | parameters | " + " | ".join(head) + " |", "|---|---|" + "---|" * len(head)]
    for strategy, e in summary["strategies"].items():
        for label in ("default", "tuned"):
            cells = [f"{e[label][ph]['objective']:.4f}" + ("" if e[label][ph]["constraints_met"] else " *")
                     for ph in ("train", "validation", "test")]
            if "ensemble" in phases:
                p5, p50, p95 = e[label]["ensemble"]["percentiles_5_50_95"]
                cells.append(f"{p50:.4f} [{p5:.4f}, {p95:.4f}]")
            out.append(f"| {strategy} | {label} | " + " | ".join(cells) + " |")
    if any(not e[d][ph]["constraints_met"] for e in summary["strategies"].values() for d in ("default", "tuned")
           for ph in ("train", "validation", "test")):
        out += ["", "\\* breaks a constraint of the study (the objective is shown without the penalty the optimizer "
                "saw)."]
    out += ["", "Spread over the optimizer's seeds: each seed's own design (validation's choice among its "
            "checkpoints), min / median / max of the objective, and the evaluations each seed made:", "",
            "| design | evaluations per seed | train | validation | test |", "|---|---|---|---|---|"]
    for strategy, e in summary["strategies"].items():
        cells = [" / ".join(f"{e['spread'][ph][k]:.4f}" for k in ("min", "median", "max")) if ph in e["spread"]
                 else "-" for ph in ("train", "validation", "test")]
        out.append(f"| {strategy} | {', '.join(str(s['evaluations']) for s in e['seeds'])} | " + " | ".join(cells)
                   + " |")
    out += ["", "Force and drift beside the objective, tuned designs: mean over the motions of the peak damper force "
            "[N] and of the peak inter-story drift [mm]:", "",
            "| design | " + " | ".join(f"{ph} force / drift" for ph in phases) + " |", "|---|" + "---|" * len(phases)]
    for strategy, e in summary["strategies"].items():
        cells = [f"{e['tuned'][ph]['peak_force_N']:.0f} / {1e3 * e['tuned'][ph]['peak_drift_m']:.2f}"
                 if "peak_force_N" in e["tuned"][ph] else "-" for ph in phases]
        out.append(f"| {strategy} | " + " | ".join(cells) + " |")
    if summary.get("comparisons"):
        out += ["", f"Paired verdicts, tuned designs: {REFERENCE_DESIGN} minus the other, per motion or sample, of the "
                "objective (negative: the adaptive design is better); mean, bootstrap 95 % interval, wins of the "
                "adaptive design, Wilcoxon signed-rank p; 'no significant difference' unless the interval excludes "
                "0 and p < 0.05; mean peak force of both:", "",
                "| against | motions | n | mean difference | 95 % interval | wins | p | verdict | peak force [N] |",
                "|---|---|---|---|---|---|---|---|---|"]
        for c in summary["comparisons"]:
            verdict = ("no significant difference" if not c["significant"] else
                       f"{c['a'] if c['mean_difference'] < 0 else c['b']} better")
            out.append(f"| {c['b']} | {c['motions']} | {c['n']} | {c['mean_difference']:+.4f} | "
                       f"[{c['ci95'][0]:+.4f}, {c['ci95'][1]:+.4f}] | {c['wins_a']} of {c['n']} | {c['p_value']:.3g} | "
                       f"{verdict} | {c['peak_force_N'][0]:.0f} vs {c['peak_force_N'][1]:.0f} |")
    out += ["", "Per motion: mean over floors of peak / uncontrolled peak and of RMS / uncontrolled RMS.", "",
            "| phase | motion | " + " | ".join(f"{s} {d}" for s in summary["strategies"] for d in ("default", "tuned"))
            + " |", "|---|---|" + "---|" * (2 * len(summary["strategies"]))]
    for phase in ("train", "validation", "test"):
        for label, _ in spec.motions(phase):
            cells = []
            for e in summary["strategies"].values():
                for d in ("default", "tuned"):
                    m = e[d][phase]["motions"].get(label)
                    cells.append("-" if m is None else f"{np.mean(m['peak']):.3f} / {np.mean(m['rms']):.3f}")
            out.append(f"| {phase} | {label} | " + " | ".join(cells) + " |")
    names = list(summary["strategies"])
    out += ["", "Per floor on the held-out test motions, tuned designs: peak / uncontrolled peak and RMS / "
            "uncontrolled RMS of floors 1, 2, 3, ...:", "",
            "| motion | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, _ in spec.motions("test"):
        cells = []
        for e in summary["strategies"].values():
            m = e["tuned"]["test"]["motions"].get(label)
            cells.append("-" if m is None else " ".join(f"{v:.3f}" for v in m["peak"]) + " / "
                         + " ".join(f"{v:.3f}" for v in m["rms"]))
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    out += ["", "The damper estimates after 2 s of each training motion (variation: total variation of "
            "log10(estimate) per second, the largest of the five; at bound: the largest fraction of the time "
            "an estimate sits at a projection bound; NRMSE: force prediction error, with adaptation and with "
            "every adaptation gain 0):", "",
            "| design | parameters | motion | variation [1/s] | at bound | NRMSE | NRMSE frozen |",
            "|---|---|---|---|---|---|---|"]
    for strategy, e in summary["strategies"].items():
        if spec.strategy_of(strategy) != "adaptive":
            continue
        for label in ("default", "tuned"):
            for motion, d in e[label]["identification"].items():
                frozen = d.get("force_nrmse_frozen")
                out.append(f"| {strategy} | {label} | {motion} | {d['variation_per_s']:.2f} | {d['at_bound']:.2f} | "
                           f"{d['force_nrmse']:.3f} | {'-' if frozen is None else f'{frozen:.3f}'} |")
    out += ["", "Chosen parameters (MRController.fmu names):", ""]
    for strategy, e in summary["strategies"].items():
        params = ", ".join(f"`{k}` = {v:.6g}" for k, v in sorted(e["chosen"]["parameters"].items())) or "-"
        which = ("the defaults won on the validation motions" if e["chosen"]["is_default"] else
                 f"checkpoint {e['chosen']['candidate']} of {len(e['candidates']) - 1}, of seed "
                 + ", ".join(map(str, e["candidates"][e["chosen"]["candidate"]]["seeds"])))
        out.append(f"- {strategy} ({which}): {params}")
    return "\n".join(out) + "\n"


def force_figure(spec: StudySpec, summary: dict, path: Path) -> Path:
    """The objective against the peak damper force on each test motion, one colour per tuned
    design, its mean over the motions as a large marker: a design that buys acceleration with
    force is seen doing it.

    Parameters
    ----------
    spec : StudySpec
        The spec.
    summary : dict
        The study's summary.
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.6), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    phase = "test" if spec.test else "train"
    for k, (strategy, e) in enumerate(summary["strategies"].items()):
        motions = e["tuned"][phase]["motions"].values()
        force = [m["peak_force_N"] for m in motions]
        score = [case_score(spec, m) for m in motions]
        color = f"C{k % 10}"
        ax.scatter(force, score, s=12, color=color, alpha=0.5)
        if force:
            ax.scatter([np.mean(force)], [np.mean(score)], s=90, color=color, edgecolor="k", marker="D",
                       label=strategy)
    ax.set_xlabel("peak damper force [N]")
    ax.set_ylabel(f"objective ({spec.objective}; 1 = uncontrolled)")
    ax.set_title(f"Design study {spec.name!r}: {phase} motions, tuned designs (diamond: mean)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path


def convergence_figure(spec: StudySpec, rows: dict, path: Path) -> Path:
    """Best training objective so far (of the designs meeting every constraint) against
    evaluations, one line per design; the axis shows the range after the first 5 %."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    tops, lows = [], []
    for strategy in spec.strategies:
        scores = np.array([r["score"] for r in rows.values() if r["strategy"] == strategy and r["phase"] == "train"
                           and r["x"] is not None])
        feasible = np.flatnonzero(scores < PENALTY)  # designs that meet every constraint
        if feasible.size:
            best = np.minimum.accumulate(np.where(scores < PENALTY, scores, np.inf)[feasible[0]:])
            x = np.arange(feasible[0] + 1, scores.size + 1)
            ax.plot(x, best, label=f"{strategy} ({scores.size} distinct designs)")
            tops.append(best[min(best.size - 1, max(1, best.size // 20))])
            lows.append(best[-1])
    if lows:
        span = max(tops) - min(lows)
        ax.set_ylim(min(lows) - 0.1 * span, max(tops) + 0.1 * span)
    ax.set_xlabel("evaluations, the seeds one after the other (distinct designs; a design proposed again is not "
                  "run again)")
    ax.set_ylabel(f"best training objective ({spec.objective})")
    ax.set_title(f"Design study {spec.name!r}: differential evolution, equal budgets")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    return path
