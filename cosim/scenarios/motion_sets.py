"""Which record a ground motion is, so that motion sets can be proven independent.

A design study judges designs on motions that no choice looked at. That holds only if the
training, validation and test sets share no record, and if the held-out ensemble draws no
motion that training or validation saw. Two motions are *the same record* here when:

* both are recorded motions from the same **station and component** (read from the record's
  own metadata: line 2 of a PEER AT2 file is ``event, date, station, component``), whatever
  the digitisation, the processing, the time scale or the amplitude: the three El Centro 1940
  N-S files (``elcentro`` = Chopra's digitisation, ``elcentro-usgs``, ``elcentro-peer`` = PEER
  RSN 6, El Centro Array #9, component 180) are one record (``data/ground_motions/README.md``:
  "two digitisations of the same record", and the USGS file is a third); the Chopra and USGS
  files carry no station header, so they are given the PEER file's;
* both are seeded synthetic motions (band-limited or Kanai-Tajimi noise, the Rezaeian & Der
  Kiureghian model) with the **same seed**, whatever the source: the seeds of every set must be
  disjoint, so that no two sets draw the same random numbers;
* both are the same user file (``at2``: its header's station and component; ``csv``: the
  resolved path).

:func:`check_independent` raises a one-line :class:`MotionSetError` naming the spec file, the two
sets and the shared record.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path
from typing import Mapping, Sequence

from . import ground_motions as gm
from . import scenario as sc

__all__ = ["MotionSetError", "record_identity", "identities", "check_independent", "is_pulse_like", "PULSE_LIKE"]

#: The shipped records classified pulse-like by Baker (2007) (``data/ground_motions/README.md``,
#: column "pulse-like (source)"); the near-fault motions that favour passive-on in the literature.
#: Sylmar Converter Station 142 (``northridge1994``) is not listed there and is not counted.
PULSE_LIKE = ("sanfernando1971_pacoimadam", "imperialvalley1979_elcentro6", "imperialvalley1979_meloland",
              "landers1992_lucerne", "northridge1994_rinaldi")

#: The El Centro digitisations without a station header, and the file whose header they share.
_ELCENTRO_HEADER = "RSN6_IMPVALL.I_I-ELC180-hor1.AT2"
_ELCENTRO_SOURCES = ("elcentro", "elcentro-peer", "elcentro-usgs")


class MotionSetError(ValueError):
    """Two motion sets of a spec share a record (or a set lists one twice)."""


def _at2_station_component(text: str, where: str) -> str:
    lines = text.splitlines()
    if len(lines) < 2 or lines[1].count(",") < 3:
        raise MotionSetError(f"{where}: line 2 = {lines[1] if len(lines) > 1 else ''!r}: expected "
                             "'event, date, station, component' (a PEER AT2 header)")
    fields = [f.strip() for f in lines[1].split(",")]
    station, component = ", ".join(fields[2:-1]), fields[-1]
    return f"record {station} / {component}"


def _packaged_header(file: str) -> str:
    resource = importlib.resources.files("cosim").joinpath("data", "ground_motions", file)
    return _at2_station_component(resource.read_text(encoding="utf-8", errors="replace"), file)


def record_identity(motion: Mapping) -> str:
    """The record a ``[ground_motion]`` table is: ``"record <station> / <component>"``, ``"seed <n>"``
    for a seeded synthetic motion, or ``"file <path>"`` for a CSV file.

    Parameters
    ----------
    motion : mapping
        ``[ground_motion]`` keys of a scenario (``source``, ``seed``, ``path``, ...), or scenario
        sections with a ``ground_motion`` table (a windowed study motion, an ensemble sample).

    Returns
    -------
    str
        The identity; equal strings are the same record.
    """
    g = dict(motion.get("ground_motion", motion))
    source = g.get("source", sc.GroundMotionSpec().source)
    if source in sc.NOISE_SOURCES + sc.STOCHASTIC_SOURCES:
        return f"seed {int(g.get('seed', sc.GroundMotionSpec().seed))}"
    if source in _ELCENTRO_SOURCES:
        return _packaged_header(_ELCENTRO_HEADER)
    if source in gm.RECORDS:
        return _packaged_header(gm.RECORDS[source]["file"])
    path = Path(str(g.get("path", ""))).resolve()
    if source == "at2":
        return _at2_station_component(path.read_text(encoding="utf-8", errors="replace"), str(path))
    return f"file {path}"


def identities(motions: Sequence) -> list:
    """``(label, identity)`` of each ``(label, motion)`` pair (:func:`record_identity`).

    Parameters
    ----------
    motions : sequence
        ``(label, [ground_motion] table or scenario sections)`` pairs.

    Returns
    -------
    list of tuple
    """
    return [(label, record_identity(m)) for label, m in motions]


def check_independent(sets: Mapping[str, Sequence], origin: str, ensemble_excludes: Sequence[str] = ()) -> dict:
    """Refuse motion sets that share a record: every set against every other one, and no set
    lists a record twice (a repeated record would count twice in a paired test). The set named
    ``"ensemble"`` is checked only against the sets named in ``ensemble_excludes`` (its samples
    may repeat a record at other levels: they are samples of a distribution, not a list).

    Parameters
    ----------
    sets : mapping
        Set name (``"train"``, ``"validation"``, ``"test"``, ``"ensemble"``) -> ``(label,
        motion)`` pairs.
    origin : str
        The spec file (in the message).
    ensemble_excludes : sequence of str
        The sets the ensemble must not draw from.

    Returns
    -------
    dict
        Set name -> list of identities, in order.

    Raises
    ------
    MotionSetError
        ``"<origin>: [[test]] 'a' and [[train]] 'b' are the same record <identity>; ..."``.
    """
    ids = {name: identities(motions) for name, motions in sets.items()}
    names = list(ids)
    for i, name in enumerate(names):
        if name != "ensemble":
            seen = {}
            for label, ident in ids[name]:
                if ident in seen:
                    raise MotionSetError(f"{origin}: [[{name}]] {seen[ident]!r} and {label!r} are the same {ident}; "
                                         "expected each record once per set")
                seen[ident] = label
        for other in names[i + 1:]:
            if "ensemble" in (name, other) and ({name, other} - {"ensemble"}).pop() not in ensemble_excludes:
                continue
            theirs = {}
            for label, ident in ids[other]:
                theirs.setdefault(ident, label)  # the first motion of the other set that is this record
            for label, ident in ids[name]:
                if ident in theirs:
                    a = "the ensemble" if name == "ensemble" else f"[[{name}]]"
                    b = "the ensemble" if other == "ensemble" else f"[[{other}]]"
                    raise MotionSetError(f"{origin}: {a} {label!r} and {b} {theirs[ident]!r} are the same {ident}; "
                                         "expected independent motion sets (no station and component, no seed in "
                                         "two sets)")
    return {name: [ident for _, ident in v] for name, v in ids.items()}


def is_pulse_like(motion: Mapping) -> bool:
    """Whether a ``[ground_motion]`` table is one of the shipped pulse-like records (:data:`PULSE_LIKE`).

    Parameters
    ----------
    motion : mapping
        ``[ground_motion]`` keys, or scenario sections with a ``ground_motion`` table.

    Returns
    -------
    bool
    """
    return dict(motion.get("ground_motion", motion)).get("source") in PULSE_LIKE
