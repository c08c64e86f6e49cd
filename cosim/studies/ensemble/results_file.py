"""The results file of an ensemble (JSON lines): read, repaired, appended."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

from .. import experiments as ex
from .spec import EnsembleError

__all__ = ["read_results"]


# -- the results file ---------------------------------------------------------------------------
def read_jsonl(path: Path, key: Callable[[dict], object], repair: bool = False) -> tuple[dict | None, dict]:
    """(header or None, {key(row): row}) of a file of a header line and then one JSON row per
    line, appended as work finishes (ensemble results, design-study evaluations). A last line
    cut short by a crash is ignored (and cut off with ``repair``); the first row of a key wins."""
    path = Path(path)
    if not path.is_file():
        return None, {}
    header, rows, good = None, {}, 0
    with open(path, "rb") as fh:
        data = fh.read()
    offset = 0
    for line in data.splitlines(keepends=True):
        end = offset + len(line)
        if not line.endswith(b"\n"):
            break
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            break
        if header is None:
            header = obj
        else:
            rows.setdefault(key(obj), obj)
        good = offset = end
    if repair and good < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(good)
    return header, rows


def read_results(path: Path, repair: bool = False) -> tuple[dict | None, dict]:
    """(header or None, {sample id: row}) of a results file (:func:`read_jsonl`).

    Parameters
    ----------
    path : Path
        ``samples.jsonl``.
    repair : bool
        Drop a torn last line (a crash while writing).

    Returns
    -------
    tuple
        ``(header or None, {sample id: row})``.
    """
    return read_jsonl(path, lambda row: row["sample"], repair)


def append_jsonl(fh, obj) -> None:
    """Append one JSON line to an open results file and make it durable (flush + fsync): what
    :func:`read_jsonl` reads back after a crash."""
    fh.write(json.dumps(obj, separators=(",", ":"), default=ex.jsonable) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def check_header(path: Path, header: dict | None, spec_hash: str) -> None:
    """Refuse a results file written for another spec (its header's spec hash)."""
    if header is not None and header.get("spec_hash") != spec_hash:
        raise EnsembleError(
            f"{path}: holds results of another spec or FMU version (spec hash {header.get('spec_hash')!r}, "
            f"this one {spec_hash!r}): use another --out folder or remove the file")


