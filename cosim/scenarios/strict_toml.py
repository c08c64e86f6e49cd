"""The strict checks every spec file of the project goes through: scenarios
(:mod:`cosim.scenarios.scenario`), ensembles (:mod:`cosim.studies.ensemble`) and design studies (:mod:`cosim.studies.tune`).
Unknown keys, wrong types and values out of range are refused with one line that names where
(the file and its table), the key, the value and the rule::

    <file> [<table>]: <key> = <value>: <rule>
    <file> [<table>]: unknown key '<key>'; expected one of [<the keys it knows>]

Each caller passes its own error class (a ``ValueError``: ``ScenarioError``, ``EnsembleError``,
``StudyError``), so that a command catches its own. (``mr-cosim identify`` reads a CSV record,
not a TOML file; the damper and controller TOML it writes are read back by the scenario checks.)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Optional

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

__all__ = ["fail", "check_keys", "boolean", "integer", "number", "string", "read_spec_file"]


def fail(error: type, where: str, key: str, value: Any, rule: str) -> Exception:
    """The one-line error of a refused value: ``<where>: <key> = <value>: <rule>``.

    Parameters
    ----------
    error : type
        The exception class (a ``ValueError``).
    where : str
        The file and its table.
    key : str
        The key.
    value : object
        The value found (shown with ``repr``).
    rule : str
        What was expected.

    Returns
    -------
    Exception
        The error, to be raised by the caller.
    """
    return error(f"{where}: {key} = {value!r}: {rule}")


def check_keys(error: type, where: str, table: Any, allowed, name: str = "table") -> None:
    """Refuse a value that is not a table, or a table with a key outside ``allowed``.

    Parameters
    ----------
    error : type
        The exception class.
    where : str
        The file and its table.
    table : object
        The parsed value.
    allowed : iterable of str
        The keys the table may hold.
    name : str
        What the value is called in the message when it is not a table.
    """
    if not isinstance(table, dict):
        raise fail(error, where, name, table, "expected a table")
    for key in table:
        if key not in allowed:
            raise error(f"{where}: unknown key {key!r}; expected one of {sorted(allowed)}")


def boolean(error: type, where: str, key: str, value: Any) -> bool:
    """A TOML boolean.

    Parameters
    ----------
    error : type
        The exception class.
    where, key : str
        The file and its table; the key.
    value : object
        The parsed value.

    Returns
    -------
    bool
    """
    if not isinstance(value, bool):
        raise fail(error, where, key, value, "expected true or false")
    return value


def integer(error: type, where: str, key: str, value: Any, low: Optional[int] = None) -> int:
    """A TOML integer (not a boolean), at least ``low`` if given.

    Parameters
    ----------
    error : type
        The exception class.
    where, key : str
        The file and its table; the key.
    value : object
        The parsed value.
    low : int, optional
        The smallest value allowed.

    Returns
    -------
    int
    """
    if isinstance(value, bool) or not isinstance(value, int) or (low is not None and value < low):
        raise fail(error, where, key, value, "expected an integer" + (f" >= {low}" if low is not None else ""))
    return value


def number(error: type, where: str, key: str, value: Any, rule: Optional[str] = None,
           ok: Optional[Callable[[float], bool]] = None) -> float:
    """A finite TOML number (an integer or a float, not a boolean) for which ``ok`` holds.

    Parameters
    ----------
    error : type
        The exception class.
    where, key : str
        The file and its table; the key.
    value : object
        The parsed value.
    rule : str, optional
        The range in words (``"> 0"``), shown as ``must be <rule>``.
    ok : callable, optional
        ``ok(value) -> bool``: the range (default: any finite number).

    Returns
    -------
    float
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(error, where, key, value, "expected a number")
    if not math.isfinite(value):
        raise fail(error, where, key, value, "expected a finite number")
    if ok is not None and not ok(value):
        raise fail(error, where, key, value, f"must be {rule}")
    return float(value)


def string(error: type, where: str, key: str, value: Any, choices=None) -> str:
    """A TOML string, one of ``choices`` if given.

    Parameters
    ----------
    error : type
        The exception class.
    where, key : str
        The file and its table; the key.
    value : object
        The parsed value.
    choices : sequence of str, optional
        The strings allowed.

    Returns
    -------
    str
    """
    if not isinstance(value, str):
        raise fail(error, where, key, value, "expected a string")
    if choices is not None and value not in choices:
        raise fail(error, where, key, value, f"expected one of {list(choices)}")
    return value


def read_spec_file(path, shipped: dict, error: type, what: str) -> tuple:
    """``(path, parsed TOML)`` of a spec file, or of a shipped one by name (``shipped``: name ->
    path); ``error(message)`` naming the file for a missing, unreadable or malformed one.
    Shared by scenarios, ensemble specs and study specs.

    Parameters
    ----------
    path : str or Path
        A file, or the name of a shipped one.
    shipped : dict
        Name -> path of the shipped files.
    error : type
        The exception class to raise (names the file).
    what : str
        What the file is, for messages.

    Returns
    -------
    tuple
        ``(path, parsed TOML)``.
    """
    p = Path(path)
    if not p.is_file() and p.suffix == "" and str(p) in shipped:
        p = shipped[str(p)]
    if not p.is_file():
        raise error(f"{p}: no such {what} (shipped {what}s: {', '.join(shipped)})")
    try:
        return p, tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not a UTF-8 text file ({exc.reason})") from None
