"""The evaluations file of a study (JSON lines): every evaluation once, resumable."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable, Optional

from .. import design
from ..ensemble import append_jsonl, read_jsonl
from .spec import StudySpec
from .scores import evaluate_chunk, parameters_of, score_of

__all__ = []


def evaluation_key(strategy: str, phase: str, x) -> str:
    """The key of one evaluation in the evaluations file."""
    return json.dumps([strategy, phase, None if x is None else [float(u) for u in x]])


def read_evaluations(path: Path) -> tuple:
    """(header or None, {key: row}) of the evaluations file; a last line cut short by a crash
    is ignored and cut off."""
    return read_jsonl(path, lambda obj: evaluation_key(obj["strategy"], obj["phase"], obj["x"]), repair=True)


class Evaluator:
    """Evaluates batches of optimizer points, from the file where done, else on the workers, and
    appends what it ran to the file."""

    def __init__(self, spec: StudySpec, fh, rows: dict, client=None, n_workers: int = 1,
                 progress: Optional[Callable[[int], None]] = None, on_row: Optional[Callable] = None):
        self.spec, self.fh, self.rows, self.client = spec, fh, rows, client
        self.n_workers = max(n_workers, 1)
        self.progress, self.on_row = progress, on_row

    def run(self, strategy: str, phase: str, points: list) -> list:
        """Rows (dicts with "score") of ``points`` (optimizer coordinates, or None: defaults)."""
        keys = [evaluation_key(strategy, phase, x) for x in points]
        todo = list({k: x for k, x in zip(keys, points) if k not in self.rows}.items())  # each new key once
        if todo:
            motions = self.spec.motions(phase)
            sets = [parameters_of(self.spec, strategy, x) for _, x in todo]
            size = max(1, math.ceil(len(sets) / (2 * self.n_workers)))
            chunks = [list(range(i, min(i + size, len(sets)))) for i in range(0, len(sets), size)]
            kind = self.spec.strategy_of(strategy)
            if self.client is None:
                results = [evaluate_chunk(self.spec.base, kind, [sets[i] for i in c], motions) for c in chunks]
            else:
                futures = [self.client.submit(evaluate_chunk, self.spec.base, kind, [sets[i] for i in c],
                                              motions, pure=False) for c in chunks]
                results = self.client.gather(futures)
            evs = [e for chunk in results for e in chunk]
            for (k, x), params, ev in zip(todo, sets, evs):
                row = {"strategy": strategy, "phase": phase, "x": None if x is None else [float(u) for u in x],
                       "parameters": params, "score": score_of(self.spec, design.Evaluation(**ev), strategy),
                       "motions": ev["motions"], "error": ev["error"]}
                append_jsonl(self.fh, row)
                self.rows[k] = row
                if self.progress:
                    self.progress(1)
                if self.on_row:
                    self.on_row(row)
        return [self.rows[k] for k in keys]


