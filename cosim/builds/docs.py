"""``mr-cosim docs``: write every generated section of the repository, or check it.

Numbers that a command can write are not retyped into prose (STYLE of the Reference FMUs):

* each FMU's **variable table** in its ``fmus/<fmu>/README.md``, from the FMU's own variable
  table (the one that registers the variables and writes the model description);
* the **comparison table** of ``docs/results.md``, from ``docs/data/compare/summary.md`` (what
  ``mr-cosim compare`` writes, committed as it ran);
* the **design-study table** of ``docs/study.md``, from ``docs/data/study/summary.md`` (what
  ``mr-cosim tune default`` writes);
* the **ensemble tables** of ``docs/ensembles.md``, from ``docs/data/ensemble/summary.md`` (what
  ``mr-cosim ensemble default`` writes; its first four tables, over all samples);
* the **validation tables** of ``docs/validation.md``, from ``docs/data/validation/table.md`` and
  ``sensitivity.md`` (what ``mr-cosim reproduce dyke1996 --out docs/data/validation`` writes);
* the **strategy table** of ``docs/fmus.md``, from ``mr_controller_laws.STRATEGIES``;
* the **strategy codes and design constants** of ``fmus/controller_native/src/mrc_law.h``, from
  the Python law (:func:`cosim.native.law_constants`).

Each sits between markers (:mod:`cosim.builds.generated`). ``tests/repository/test_generated_docs.py`` fails when a
section differs from what this module would write now.
"""

from __future__ import annotations

from pathlib import Path

from . import generated
from .. import native

__all__ = ["ROOT", "FMU_READMES", "variable_table_markdown", "expected_files", "write_all"]

#: The checkout's root (the package's parent folder).
ROOT = Path(__file__).resolve().parents[2]
#: FMU model -> (README path from the root, how to get its variable table).
FMU_READMES = {
    "MRDamper": "fmus/damper/README.md",
    "MRController": "fmus/controller/README.md",
    "ShearFrame": "fmus/structure/README.md",
    "GroundTable": "fmus/ground/README.md",
}
#: Stories of the generated tables (the default benchmark's).
DOC_STORIES = 3


def _table(model: str) -> list:
    if model == "MRDamper":
        from fmus.damper import mr_damper_fmu as m

        return m.variable_table()
    if model == "MRController":
        from fmus.controller import mr_controller_fmu as m

        return m.variable_table(DOC_STORIES)
    if model == "ShearFrame":
        from fmus.structure import shear_frame_fmu as m

        return m.variable_table(DOC_STORIES)
    from fmus.ground import ground_table_fmu as m

    return m.variable_table()


def _number(x) -> str:
    if isinstance(x, bool):
        return str(int(x))
    if isinstance(x, int):
        return str(x)
    return f"{float(x):.6g}"


def _range(spec) -> str:
    parts = []
    if spec.min is not None:
        parts.append(f"{'>' if spec.min_exclusive else '>='} {_number(spec.min)}")
    if spec.max is not None:
        parts.append(f"{'<' if spec.max_exclusive else '<='} {_number(spec.max)}")
    if spec.rule:
        parts.append(spec.rule)
    return "; ".join(parts)


def variable_table_markdown(model: str) -> str:
    """The variable table of one FMU as Markdown.

    Parameters
    ----------
    model : str
        A key of :data:`FMU_READMES`.

    Returns
    -------
    str
        A Markdown table: name, causality, type, unit, start, range or rule, description
        (``depends on`` for outputs with direct feedthrough); 3 stories where the FMU has stories.
    """
    rows = ["| variable | causality | type | unit | start | range, rule | description |",
            "|---|---|---|---|---|---|---|"]
    for v in _table(model):
        desc = v.description.replace("|", "\\|")
        if v.causality == "output" and v.depends_on:
            desc += f" (direct feedthrough of {', '.join(v.depends_on)})"
        rows.append(f"| `{v.name}` | {v.causality} | {v.type} | {v.unit} | {_number(v.start)} | {_range(v)} | {desc} |")
    stories = f", {DOC_STORIES} stories" if model in ("MRController", "ShearFrame") else ""
    note = (f"{len(rows) - 2} variables{stories}, in value-reference order (the first row has value reference 0). "
            "Written by `mr-cosim docs` from the FMU's variable table, which also writes the model description.")
    return note + "\n\n" + "\n".join(rows) + "\n"


def _summary_table(path: Path, index: int = 0) -> str:
    """Table ``index`` of a ``summary.md`` (a paragraph of lines starting with ``|``)."""
    text = path.read_text(encoding="utf-8")
    tables = []
    for block in text.split("\n\n"):
        lines = block.strip().splitlines()
        if lines and all(line.startswith("|") for line in lines):
            tables.append("\n".join(lines) + "\n")
    if index >= len(tables):
        raise ValueError(f"{path}: no table {index + 1}")
    return tables[index]


#: What each strategy's voltage is (prose); the codes come from the law's table.
STRATEGY_TEXT = {
    "passive": ("passive", "`passive_voltage` (0 V = passive-off; the paper compares with 1.0 V, Dyke et al. 1996 "
                "with `v_max`)"),
    "adaptive": ("adaptive (the paper)", "adaptive reference controller (eqs 9-13, corrected regressor) gives `fc`; "
                 "adaptive inverse controller (eq 7, corrected) turns it into `v` through the identified LuGre "
                 "model; clipped to `[0, v_max]`"),
    "clipped-optimal": ("clipped-optimal (Dyke et al. 1996)", "H2/LQG on the nominal structure, measuring floor "
                        "absolute accelerations and the damper displacement; `v = v_max H((fc - f) f)`"),
    "lyapunov": ("Lyapunov (Leitmann 1994; Jansen & Dyke 2000)", "`v = v_max H(-s_hat^T P B f)`, `A^T P + P A = -Q`, "
                 "`Q = blockdiag(w K, M)` on the nominal structure, `s_hat` the clipped-optimal's Kalman estimate"),
    "decentralized-bang-bang": ("decentralized bang-bang (McClamroch & Gavin 1995)",
                                "`v = v_max H((x1' + xg') f)`: on when the force opposes floor 1's absolute velocity "
                                "(`xg'` a leaky integral of the measured `xg''`)"),
    "maximum-energy-dissipation": ("maximum energy dissipation (McClamroch & Gavin 1995)",
                                   "`v = v_max H(x1' f)`: on whenever the damper dissipates"),
    "modulated-homogeneous-friction": ("modulated homogeneous friction (Inaudi 1997)",
                                       "`v = v_max H(g |P[x1]| - abs(f))`, `P[x1]` the stroke at its last local "
                                       "extremum"),
}


def strategy_table_markdown() -> str:
    """The controller's strategies: code (``mr_controller_laws.STRATEGIES``), name, voltage.

    Returns
    -------
    str
        A Markdown table; the default strategy is marked.
    """
    from fmus.controller import mr_controller_laws as law

    default = law.ControllerConfig().strategy
    rows = ["| code | strategy | voltage |", "|---|---|---|"]
    for name, code in law.STRATEGIES.items():
        label, text = STRATEGY_TEXT[name]
        rows.append(f"| {code} | {label}{'; default' if code == default else ''} | {text} |")
    return "\n".join(rows) + "\n"


def expected_files(root: Path = ROOT) -> dict:
    """Every file with generated sections, as ``mr-cosim docs`` would write it now.

    Parameters
    ----------
    root : Path
        The checkout.

    Returns
    -------
    dict of Path to str
        Path -> full new text (unchanged parts kept).
    """
    out = {}
    for model, rel in FMU_READMES.items():
        path = root / rel
        out[path] = generated.replace_block(path.read_text(encoding="utf-8"), "variables",
                                            variable_table_markdown(model))
    results = root / "docs" / "results.md"
    out[results] = generated.replace_block(results.read_text(encoding="utf-8"), "compare table",
                                           _summary_table(root / "docs" / "data" / "compare" / "summary.md"))
    fmus_page = root / "docs" / "fmus.md"
    out[fmus_page] = generated.replace_block(fmus_page.read_text(encoding="utf-8"), "strategies",
                                             strategy_table_markdown())
    ensembles = root / "docs" / "ensembles.md"
    text = ensembles.read_text(encoding="utf-8")
    for i in range(4):
        text = generated.replace_block(text, f"ensemble table {i + 1}",
                                       _summary_table(root / "docs" / "data" / "ensemble" / "summary.md", i))
    out[ensembles] = text
    study = root / "docs" / "study.md"
    out[study] = generated.replace_block(study.read_text(encoding="utf-8"), "study table",
                                         _summary_table(root / "docs" / "data" / "study" / "summary.md"))
    validation = root / "docs" / "validation.md"
    text = validation.read_text(encoding="utf-8")
    for block, file, index in (("validation table", "table.md", 0), ("validation sensitivity", "sensitivity.md", 0),
                               ("validation designs", "sensitivity.md", 1), ("validation noise", "sensitivity.md", 2),
                               ("validation record", "sensitivity.md", 3)):
        text = generated.replace_block(text, block, _summary_table(root / "docs" / "data" / "validation" / file, index))
    out[validation] = text
    header = native.NATIVE_DIR / "src" / "mrc_law.h"
    out[header] = generated.replace_block(header.read_text(encoding="utf-8"), "law constants",
                                          native.law_constants(), style="c")
    return out


def write_all(check: bool = False, root: Path = ROOT) -> list:
    """Write every generated section (or, with ``check``, only say which are stale).

    Parameters
    ----------
    check : bool
        Write nothing.
    root : Path
        The checkout.

    Returns
    -------
    list of Path
        The files that changed (or would change).
    """
    changed = []
    for path, text in expected_files(root).items():
        if path.read_text(encoding="utf-8") != text:
            changed.append(path)
            if not check:
                path.write_text(text, encoding="utf-8")
    return changed
