"""The shipped buildings (``cosim/data/buildings``) and how each is made.

* ``asce20.npz``: the linear model of the ASCE 20-story benchmark building (Ohtori, Christenson,
  Spencer & Dyke 2004), its N-S moment-resisting frame built as our own openseespy plane frame
  (:func:`build_asce20`) and condensed onto its 20 floor lateral degrees of freedom
  (:func:`cosim.buildings.opensees.floor_matrices`); provenance in ``asce20.txt``.
* ``six_story.toml``: the six-story shear building of Jansen & Dyke (2000), floor masses
  0.227 N.s2/cm, story stiffnesses 297 N/cm, 0.5 % damping in every mode (:func:`six_story`);
  provenance in ``six_story.txt``.

The provenance texts end with numbers generated from the shipped matrices (the frequencies
beside the paper's), as does a block of docs/buildings.md.

Rebuild and compare with the shipped files: ``python -m cosim.buildings.shipped --check``;
write them: ``python -m cosim.buildings.shipped --write`` (openseespy needed for asce20:
the optional extra ``opensees``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from cosim.buildings import frames
from cosim.buildings.matrices import (FloorMatrices, modal_damping,
                                      rayleigh_coefficients, read_matrices, shear_building,
                                      write_matrices)

__all__ = [
    "ASCE20_DAMPING",
    "ASCE20_E_PA",
    "DATA_DIR",
    "OHTORI2004_FREQUENCIES_HZ",
    "SIX_STORY_DAMPING_RATIO",
    "asce20",
    "build_asce20",
    "asce20_report",
    "check_shipped",
    "check_texts",
    "main",
    "six_story",
    "write_shipped",
]

#: Where the shipped buildings are.
DATA_DIR = Path(__file__).resolve().parent.parent / "data" / "buildings"

#: The first ten natural frequencies [Hz] of the 20-story benchmark's linear evaluation model,
#: as printed in Ohtori et al. (2004), ASCE J. Eng. Mech. 130(4):366-385.
OHTORI2004_FREQUENCIES_HZ = (0.261, 0.753, 1.30, 1.83, 2.40, 2.44, 2.92, 3.01, 3.63, 3.68)

_IN = 0.0254
_FT = 12 * _IN

#: Young's modulus of the steel [Pa], as in the public OpenSees model of the benchmark
#: (github.com/siwalan/BenchmarkControlProblems, twentystory/py/modelPy.py).
ASCE20_E_PA = 204e9

#: Rayleigh damping of asce20.npz: (ratio, [mode i, mode j]) of the condensed model, as in the
#: public OpenSees model of the benchmark (2 % in modes 1 and 6).
ASCE20_DAMPING = (0.02, (1, 6))

# wide-flange shapes: d, tw, bf, tf [in] (the public model's section data; W27x84's flange width
# is AISC's 9.96 in, where the public model has 10.99)
_W = {
    "W24x335": (27.5, 1.38, 13.5, 2.48),
    "W24x279": (26.7, 1.16, 13.3, 2.09),
    "W24x229": (26.0, 0.96, 13.1, 1.73),
    "W24x162": (25.0, 0.705, 13.0, 1.22),
    "W24x117": (24.3, 0.55, 12.8, 0.85),
    "W24x94": (24.3, 0.515, 9.07, 0.875),
    "W30x99": (29.7, 0.52, 10.5, 0.67),
    "W30x108": (29.8, 0.545, 10.5, 0.76),
    "W27x84": (26.7, 0.46, 9.96, 0.64),
    "W24x62": (23.7, 0.43, 7.04, 0.59),
    "W21x50": (20.8, 0.375, 6.53, 0.535),
    "W14x22": (13.7, 0.23, 5.0, 0.335),  # defined in the public model, used there by no member
}
# box columns 15 x 15 in, wall thickness [in]
_BOX_T = {"15x15x2.00": 2.0, "15x15x1.25": 1.25, "15x15x1.00": 1.0, "15x15x0.75": 0.75, "15x15x0.50": 0.5}

# member schedule per story (1 = B-2 to B-1, 2 = B-1 to ground, 3 = ground to floor 1, ...,
# 22 = floor 19 to floor 20), and beams per level (1 = B-1, 2 = ground, 3 = floor 1, ...)
_INTERIOR = ["W24x335"] * 6 + ["W24x279"] * 6 + ["W24x229"] * 3 + ["W24x162"] * 3 + ["W24x117"] * 2 + ["W24x94"] * 2
_EXTERIOR = (["15x15x2.00"] * 3 + ["15x15x1.25"] * 3 + ["15x15x1.00"] * 9 + ["15x15x0.75"] * 5
             + ["15x15x0.50"] * 2)
_BEAMS = [None] + ["W30x99"] * 5 + ["W30x108"] * 6 + ["W30x99"] * 6 + ["W27x84"] * 2 + ["W24x62", "W21x50"]
# level heights: two basements of 12 ft, the ground story of 18 ft, 19 stories of 13 ft
_HEIGHTS_FT = [0.0, 12.0, 24.0] + [24.0 + 18.0 + 13.0 * k for k in range(20)]
# seismic masses of the whole building [kg] (Ohtori et al. 2004): floor 1, floors 2-19, floor 20;
# the N-S frame carries half
_MASSES_KG = [5.63e5] + [5.52e5] * 18 + [5.84e5]
_BAY_FT = 20.0
_N_BAYS = 5

#: The six-story building: damping ratio of every mode (Jansen & Dyke 2000).
SIX_STORY_DAMPING_RATIO = 0.005


def _wide(name):
    d, tw, bf, tf = (v * _IN for v in _W[name])
    return frames.wide_flange(d, tw, bf, tf)


def _box(name):
    return frames.box_section(15 * _IN, 15 * _IN, _BOX_T[name] * _IN)


def build_asce20(basement_floor: bool = False) -> list:
    """Build the linear N-S moment frame of the ASCE 20-story benchmark building in openseespy.

    Five bays of 20 ft; 22 stories of columns from the pinned base at B-2 (two basements of
    12 ft, the ground story of 18 ft, 19 stories of 13 ft); box corner columns and W24 interior
    columns, W21-W30 beams (schedule in this module, from the public OpenSees model of the
    benchmark); elastic members (A, I from the plate dimensions, E = :data:`ASCE20_E_PA`),
    rigid joints; the ground level restrained horizontally (the benchmark's foundation walls);
    floors 1-20 tied horizontally, half of each floor's seismic mass (Ohtori et al. 2004) lumped
    on the frame's floor. The B-1 level is free, not tied, and carries no mass: it is condensed
    out with the rotations and vertical displacements.

    Parameters
    ----------
    basement_floor : bool
        True: the variant with a floor at B-1 (W14x22 beams, its nodes tied), still massless and
        condensed out; the shipped model is False. (The first five frequencies differ by less
        than 0.1 %: tests/scenarios/test_buildings.py.)

    Returns
    -------
    list
        The 20 floor nodes, floor 1 to floor 20.
    """
    columns = []
    for story in range(22):
        ext, inner = _box(_EXTERIOR[story]), _wide(_INTERIOR[story])
        columns.append([ext] + [inner] * (_N_BAYS - 1) + [ext])
    beams = [None if name is None else _wide(name) for name in _BEAMS]
    if basement_floor:
        beams[0] = _wide("W14x22")
    return frames.plane_frame([h * _FT for h in _HEIGHTS_FT], [_BAY_FT * _FT] * _N_BAYS, columns, beams,
                              [m / 2.0 for m in _MASSES_KG], ASCE20_E_PA,
                              supports={0: (1, 1, 0), 2: (1, 0, 0)}, first_floor=3,
                              tied_levels=[1] if basement_floor else [])


def asce20() -> tuple:
    """The floor matrices of the ASCE 20-story benchmark building, made as shipped.

    :func:`build_asce20`; the condensed M and K (:func:`cosim.buildings.opensees.floor_matrices`);
    Rayleigh damping :data:`ASCE20_DAMPING` of the condensed model set in OpenSees
    (``rayleigh a0 a1 0 0``) and taken from the model with M and K.

    Returns
    -------
    tuple
        ``(matrices, full_model_hz)``: the :class:`FloorMatrices`, and the lowest 20 natural
        frequencies [Hz] of the whole OpenSees model by its own ``eigen``.
    """
    from cosim.buildings import opensees

    floors = build_asce20()
    undamped = opensees.floor_matrices(floors).matrices
    zeta, modes = ASCE20_DAMPING
    a0, a1 = rayleigh_coefficients(undamped.M, undamped.K, zeta, modes)
    ops = opensees.openseespy()
    ops.rayleigh(a0, a1, 0.0, 0.0)
    damped = opensees.floor_matrices(floors).matrices
    full_hz = opensees.model_frequencies_hz(20)
    ops.wipe()
    return damped, full_hz


def six_story() -> FloorMatrices:
    """The six-story shear building of Jansen & Dyke (2000).

    Floor masses 0.227 N.s2/cm (22.7 kg), story stiffnesses 297 N/cm (29 700 N/m), damping
    ratio :data:`SIX_STORY_DAMPING_RATIO` in every mode (:func:`modal_damping`).

    Returns
    -------
    FloorMatrices
        M, K, C of the six floors.
    """
    M, K = shear_building([22.7] * 6, [29700.0] * 6)
    return FloorMatrices(M, K, modal_damping(M, K, SIX_STORY_DAMPING_RATIO))


def asce20_report(matrices: FloorMatrices) -> str:
    """The frequencies and damping of the 20-story building beside Ohtori et al. (2004), as Markdown.

    Parameters
    ----------
    matrices : FloorMatrices
        The building's floor matrices (the shipped ``asce20.npz``).

    Returns
    -------
    str
        A table of modes 1-10 (this model, the paper's value of the same rank, the paper's value
        nearest to this model's, differences) and the modal damping ratios; the text of the
        generated block of docs/buildings.md and of ``asce20.txt``.
    """
    hz = matrices.frequencies_hz()
    ref = np.array(OHTORI2004_FREQUENCIES_HZ)
    zeta = matrices.damping_ratios()
    rows = ["| mode | this model [Hz] | Ohtori et al. (2004), same mode [Hz] | difference "
            "| Ohtori et al. (2004), nearest [Hz] | difference | damping ratio |",
            "|---|---|---|---|---|---|---|"]
    for i in range(len(ref)):
        near = ref[np.argmin(np.abs(ref - hz[i]))]
        rows.append(f"| {i + 1} | {hz[i]:.4f} | {ref[i]:.3f} | {100 * (hz[i] / ref[i] - 1):+.1f} % "
                    f"| {near:.3f} | {100 * (hz[i] / near - 1):+.1f} % | {100 * zeta[i]:.2f} % |")
    below = int(np.sum(hz < ref[-1] * 1.05))
    rows.append("")
    rows.append(f"This model has {below} modes below {ref[-1] * 1.05:.2f} Hz (5 % above the paper's tenth); "
                f"the paper lists {len(ref)} up to {ref[-1]:.2f} Hz.")
    return "\n".join(rows) + "\n"


_BEGIN = "<!-- BEGIN GENERATED: asce20 (python -m cosim.buildings.shipped --write) -->"
_END = "<!-- END GENERATED: asce20 -->"
_DOC = DATA_DIR.parent.parent.parent / "docs" / "buildings.md"

_ASCE20_TXT = """\
asce20.npz: the ASCE 20-story benchmark building, linear, condensed to its 20 floor lateral DOFs
================================================================================================

Written by: python -m cosim.buildings.shipped --write (cosim/buildings/shipped.py: build_asce20,
asce20); checked against a rebuild by tests/scenarios/test_buildings.py. Arrays M [kg], K [N/m], C [N.s/m],
20 x 20, floors 1 (bottom) to 20 (roof).

Building: the 20-story benchmark building of Ohtori Y., Christenson R.E., Spencer B.F. Jr.,
Dyke S.J. (2004), Benchmark control problems for seismically excited nonlinear buildings, ASCE
Journal of Engineering Mechanics 130(4), 366-385, doi:10.1061/(ASCE)0733-9399(2004)130:4(366):
the SAC Los Angeles 20-story steel building, its N-S moment-resisting frame (one of two).

What is taken from where:
- geometry (five bays of 20 ft; two basements of 12 ft, a ground story of 18 ft, 19 stories of
  13 ft; pinned column bases at B-2; the ground level restrained horizontally by the foundation
  walls) and the seismic masses (floor 1: 5.63e5 kg, floors 2-19: 5.52e5 kg, floor 20: 5.84e5 kg
  for the whole building, half of each on this frame): Ohtori et al. (2004), as printed;
- the member schedule (box corner columns 15x15 in, W24 interior columns, W21-W30 beams, story by
  story), the plate dimensions of the shapes and E = 204 GPa: the public OpenSees model of the
  benchmark, github.com/siwalan/BenchmarkControlProblems, twentystory/py/modelPy.py @ 35762f0
  (the W27x84 flange width is AISC's 9.96 in where that file has 10.99 in);
- the damping, Rayleigh 2 % in modes 1 and 6 of the condensed model: as in that public model
  (not checked against the paper).

Our own model (not the benchmark's nor the public one's code): a linear plane frame of elastic
beam-column elements, A and I from the plate dimensions (no fillets), rigid joints (no panel
zones), column splices at the floors (the benchmark has them 1.83 m above floors 5, 8, 11, 14,
17), no P-Delta, no composite action of the slabs. Each floor's nodes are tied horizontally
(equalDOF), its mass lumped at the left column line.

Basements: the ground level is restrained horizontally and carries no dynamic DOF. The B-1
level (between the pinned base and the ground level) has no beams in the public model and none
here, is not tied and carries no mass: its DOFs are condensed out with the rotations and
vertical displacements. Its mass (and the ground level's) moves with the ground and does not
enter the floor model.

Condensation: static (Guyan) onto the 20 floor DOFs (cosim/buildings/opensees.py): exact,
since only the floor DOFs carry mass; the condensed model's frequencies equal OpenSees' own
eigen on the whole model (test_asce20_rebuilds_to_the_shipped_file_and_matches_opensees_eigen).

Frequencies against the paper (generated from this file):

"""

_SIX_TXT = """\
six_story.toml: the six-story building of Jansen & Dyke (2000)
==============================================================

Written by: python -m cosim.buildings.shipped --write (cosim/buildings/shipped.py: six_story);
checked against a rebuild by tests/scenarios/test_buildings.py. Floors 1 (bottom) to 6.

Building: the six-story laboratory-scale shear building of Jansen L.M., Dyke S.J. (2000),
Semiactive control strategies for MR dampers: comparative study, ASCE Journal of Engineering
Mechanics 126(8), 795-803, doi:10.1061/(ASCE)0733-9399(2000)126:8(795), with four MR dampers:
two between the ground and floor 1, two between floors 1 and 2.

Data: floor masses 0.227 N.s2/cm = 22.7 kg, story stiffnesses 297 N/cm = 29 700 N/m, 0.5 %
damping in every mode (C = M Phi diag(2 zeta w) Phi' M). These values and the damper layout
were read in secondary sources that attribute them to Jansen & Dyke (2000) (later papers and
course slides that reuse the model); the original paper was not available here and they are
not checked against it.

Frequencies of this model [Hz] (a uniform shear building: the closed form
w_r = 2 sqrt(k/m) sin((2r - 1) pi / 26), checked by the tests): {hz}.

The dampers (cosim/data/scenarios/six_story.toml): a scenario has one damper per story, so each
pair of identical devices in a story is written as one damper of the summed parameters, exactly
equivalent (both see the story's drift and one controller's voltage).
"""


def _texts(m20: FloorMatrices, six: FloorMatrices) -> dict:
    return {"asce20.txt": _ASCE20_TXT + asce20_report(m20),
            "six_story.txt": _SIX_TXT.format(hz=", ".join(f"{f:.3f}" for f in six.frequencies_hz()))}


def _doc_with_block(doc: str, block: str) -> str:
    a, b = doc.index(_BEGIN) + len(_BEGIN) + 1, doc.index(_END)
    return doc[:a] + block + doc[b:]


def write_shipped(folder=DATA_DIR) -> list:
    """Build the shipped buildings and write their matrices files and provenance texts.

    Also the generated block of docs/buildings.md when the checkout's docs are there.

    Parameters
    ----------
    folder : str or os.PathLike
        Where (default :data:`DATA_DIR`).

    Returns
    -------
    list
        The files written.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    m20, _ = asce20()
    six = six_story()
    header = ("The six-story building of Jansen & Dyke (2000): written by python -m cosim.buildings.shipped --write\n"
              "(provenance: six_story.txt). Floors bottom to top; M [kg], K [N/m], C [N.s/m].")
    out = [write_matrices(folder / "asce20.npz", m20.M, m20.K, m20.C),
           write_matrices(folder / "six_story.toml", six.M, six.K, six.C, header=header)]
    for name, text in _texts(read_matrices(out[0]), six).items():
        (folder / name).write_text(text, encoding="utf-8")
        out.append(folder / name)
    if folder == DATA_DIR and _DOC.is_file():
        _DOC.write_text(_doc_with_block(_DOC.read_text(encoding="utf-8"), asce20_report(read_matrices(out[0]))),
                        encoding="utf-8")
        out.append(_DOC)
    return out


def check_shipped(folder=DATA_DIR, rtol: float = 1e-9) -> list:
    """Rebuild the shipped buildings and compare them with the shipped files.

    Parameters
    ----------
    folder : str or os.PathLike
        Where the shipped files are (default :data:`DATA_DIR`).
    rtol : float
        Relative tolerance of each matrix (of its largest entry).

    Returns
    -------
    list
        One line per matrix or text that differs (empty: all agree).
    """
    folder = Path(folder)
    m20, _ = asce20()
    out = []
    for name, built in (("asce20.npz", m20), ("six_story.toml", six_story())):
        shipped = read_matrices(folder / name)
        for key in ("M", "K", "C"):
            a, b = getattr(built, key), getattr(shipped, key)
            err = float(np.abs(a - b).max() / np.abs(b).max())
            if a.shape != b.shape or err > rtol:
                out.append(f"{name}: {key} differs from the rebuilt one by {err:.3g} of its largest entry")
    out += check_texts(folder)
    return out


def check_texts(folder=DATA_DIR) -> list:
    """Compare the provenance texts (and the block of docs/buildings.md) with the shipped matrices.

    Numpy only (no rebuild): the texts are generated from the shipped files.

    Parameters
    ----------
    folder : str or os.PathLike
        Where the shipped files are (default :data:`DATA_DIR`).

    Returns
    -------
    list
        One line per stale text (empty: all agree).
    """
    folder = Path(folder)
    m20 = read_matrices(folder / "asce20.npz")
    out = []
    for name, text in _texts(m20, read_matrices(folder / "six_story.toml")).items():
        path = folder / name
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            out.append(f"{path}: stale (python -m cosim.buildings.shipped --write)")
    if folder == DATA_DIR and _DOC.is_file():
        doc = _DOC.read_text(encoding="utf-8")
        if _BEGIN not in doc or _END not in doc or _doc_with_block(doc, asce20_report(m20)) != doc:
            out.append(f"{_DOC}: generated block asce20 stale (python -m cosim.buildings.shipped --write)")
    return out


def main(argv=None) -> int:
    """Command line: ``python -m cosim.buildings.shipped [--write | --check]``.

    Parameters
    ----------
    argv : list of str or None
        Arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0, or 1 when ``--check`` finds a difference.
    """
    parser = argparse.ArgumentParser(prog="python -m cosim.buildings.shipped", description=__doc__.split("\n")[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help="write the shipped files")
    group.add_argument("--check", action="store_true", help="rebuild and compare with the shipped files")
    args = parser.parse_args(argv)
    if args.write:
        for path in write_shipped():
            print(f"wrote {path}")
    if args.check:
        problems = check_shipped()
        for line in problems:
            print(line)
        if problems:
            return 1
        print("the shipped buildings agree with their rebuild")
    m20, full_hz = asce20()
    print("ASCE 20-story benchmark building, condensed to its 20 floors:")
    print(asce20_report(m20), end="")
    print("the whole OpenSees model (eigen), first 10 [Hz]: " + ", ".join(f"{f:.4f}" for f in full_hz[:10]))
    print("six-story building [Hz]: " + ", ".join(f"{f:.3f}" for f in six_story().frequencies_hz()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
