"""A design study run: each strategy tuned on the training motions, scored on the held-out ones."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable, Optional

from .. import design
from ..ensemble import append_jsonl
from .spec import EVALUATIONS_FILE, PENALTY, PHASES, StudyError, StudySpec
from .evaluations import Evaluator, evaluation_key, read_evaluations
from .summary import candidates, comparisons, motion_labels, spread
from .scores import objective_of, parameters_of, phase_row
from .optimizer import optimize
from .report import write_outputs

__all__ = ["run_study"]


def _connect(scheduler, workers):
    from ..ensemble import connect

    return connect(scheduler, workers, 10.0)


def run_study(spec: StudySpec, out_dir, *, scheduler: Optional[str] = None, workers: Optional[int] = None,
              progress: Optional[Callable[[int, int], None]] = None, on_row: Optional[Callable] = None) -> dict:
    """Tune every strategy of ``spec``, choose by validation, score on the test motions, write
    the outputs (module docstring). ``workers=1`` without ``scheduler``: in-process, no Dask.
    ``progress(done, total)`` after each evaluation; ``on_row(row)`` after each is on disk (a
    test hook). Returns the summary dict.

    Parameters
    ----------
    spec : StudySpec
        The spec.
    out_dir : str or Path
        Results folder.
    scheduler : str, optional
        A Dask scheduler's address.
    workers : int, optional
        Local workers (1: no Dask).
    progress : callable, optional
        ``progress(done, total)``.
    on_row : callable, optional
        Test hook, after each evaluation is on disk.

    Returns
    -------
    dict
        The summary.
    """
    out_dir = Path(out_dir)
    path = out_dir / EVALUATIONS_FILE
    spec_hash = spec.spec_hash()
    header, rows = read_evaluations(path)
    if header is not None and header.get("spec_hash") != spec_hash:
        raise StudyError(f"{path}: holds evaluations of another spec or physics (spec hash "
                         f"{header.get('spec_hash')!r}, this one {spec_hash!r}): use another --out folder or "
                         "remove the file")
    per = spec.population * (spec.budget // spec.population)
    n_seeds = len(spec.seeds)
    # training, checkpoints (validation and training), each seed's test, defaults and tuned
    total = len(spec.strategies) * n_seeds * (per + 2 * spec.candidates + 1) + len(spec.strategies) * 10
    done = [0]

    def tick(k):
        done[0] += k
        if progress:
            progress(min(done[0], total), total)

    client, cluster = (None, None) if (scheduler is None and workers == 1) else _connect(scheduler, workers)
    n_workers = 1 if client is None else max(len(client.scheduler_info().get("workers", {})), 1)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = {"spec": spec.name, "spec_hash": spec_hash, "objective": spec.objective,
               "designs": {}, "motions": motion_labels(spec), "records": dict(spec.records), "strategies": {}}
    try:
        with open(path, "a", encoding="utf-8") as fh:
            if header is None:
                from ...master import package_versions

                append_jsonl(fh, {"kind": "mr-cosim tune", "spec_hash": spec_hash, "spec": spec.to_dict(),
                                  "versions": package_versions()})
            ev = Evaluator(spec, fh, rows, client, n_workers, tick, on_row)
            t0 = time.perf_counter()
            for strategy in spec.strategies:
                summary["strategies"][strategy] = entry = _tune_design(spec, strategy, ev)
                summary["designs"][strategy] = {"seeds": [s["seed"] for s in entry["seeds"]],
                                                "evaluations": [s["evaluations"] for s in entry["seeds"]]}
            summary["comparisons"] = comparisons(spec, summary)
            summary["wall_time_s"] = time.perf_counter() - t0
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    if progress:
        progress(total, total)
    summary["files"] = [str(p) for p in write_outputs(spec, summary, rows, out_dir)]
    return summary


def identification_report(spec: StudySpec, label: str, phases: dict) -> dict:
    """The damper estimates of a design on each training motion (variation per second, time at
    a bound, force prediction NRMSE after 2 s) and, for an adaptive design with adaptation, the
    force prediction NRMSE of the same design with every adaptation gain 0 (the frozen prior):
    the identification must predict no worse than that."""
    from ..experiments import frozen_gains

    out = {motion: {k: m[k] for k in ("variation_per_s", "at_bound", "force_nrmse")}
           for motion, m in phases["train"]["motions"].items()}
    if spec.strategy_of(label) != "adaptive":
        return out
    params = phases["train"]["parameters"]
    frozen = design.evaluate(spec.base, "adaptive", {**params, **frozen_gains(spec.base.structure.stories)}, spec.train)
    for motion, m in frozen.motions.items():
        out[motion]["force_nrmse_frozen"] = m["force_nrmse"]
    return out


def _tune_design(spec: StudySpec, label: str, ev: "Evaluator") -> dict:
    """One design: tuned from every seed, chosen by validation over all seeds' checkpoints (and
    each seed's own choice, for the spread), scored on every phase."""
    dims = spec.space(label)
    seeds, pool, keys = [], [None], {evaluation_key(label, "", None): 0}
    for seed in spec.seeds:
        history = []

        def batch(points, h=history):
            scores = [r["score"] for r in ev.run(label, "train", points)]
            h.extend(zip(points, scores))
            return scores

        res = optimize([d.bounds for d in dims], batch, spec.budget, spec.population, seed)
        mine = []
        for x in candidates(spec, history):
            k = evaluation_key(label, "", x)
            if k not in keys:
                keys[k] = len(pool)
                pool.append(x)
            mine.append(keys[k])
        seeds.append({"seed": seed, "evaluations": res["evaluations"], "optimizer_best": res, "checkpoints": mine})
    val = [r["score"] for r in ev.run(label, "validation", pool)]
    train = [r["score"] for r in ev.run(label, "train", pool)]

    def choose(indices):
        meets = [i for i in indices if train[i] < PENALTY] or list(indices)
        return min(meets, key=lambda i: (val[i], i))  # among those meeting the constraints

    best = choose(range(len(pool)))
    chosen = pool[best]
    entry = {"dimensions": [d.name for d in dims],
             "candidates": [{"x": x, "train": t, "validation": v,
                             "seeds": [s["seed"] for s in seeds if i in s["checkpoints"]]}
                            for i, (x, t, v) in enumerate(zip(pool, train, val))],
             "chosen": {"x": chosen, "parameters": parameters_of(spec, label, chosen), "candidate": best,
                        "is_default": chosen is None}}
    for s in seeds:  # each seed's own design: validation chooses among its checkpoints
        s["chosen"] = i = choose(s["checkpoints"])
        for phase in ("train", "validation", "test"):
            if spec.motions(phase):
                row = ev.run(label, phase, [pool[i]])[0]
                s[phase] = objective_of(spec, row["motions"]) if not row["error"] else math.inf
    entry["seeds"] = seeds
    entry["spread"] = {phase: spread([s[phase] for s in seeds]) for phase in ("train", "validation", "test")
                       if spec.motions(phase)}
    for which, x in (("default", None), ("tuned", chosen)):
        entry[which] = {phase: phase_row(ev.run(label, phase, [x])[0], spec)
                        for phase in PHASES if spec.motions(phase)}
        entry[which]["identification"] = identification_report(spec, label, entry[which])
    return entry


