"""No reference to a file or section that is not in the repository.

Checked in every tracked source and documentation file (``.py``, ``.md``, ``.c``, ``.h``,
``.toml``):

* ``X.md section N`` (also ``sec N``, ``sections N and M``, ``sections N-M``): the file exists
  (a path from the repository root or from the citing file, or a name found once in the tree,
  e.g. ``DESIGN.md`` -> ``docs/DESIGN.md``) and has a heading numbered N;
* ``README "Heading"`` / ``README section "Heading"``: the nearest README.md up from the
  citing file (or the top README) has that heading or a paragraph with that bold title;
* in Markdown, every relative link ``[text](path)`` or ``[text](path#anchor)``: the path exists,
  and the anchor is a heading of the target (GitHub's slugs).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SUFFIXES = (".py", ".md", ".c", ".h", ".toml")
SEC = re.compile(r"([\w./-]*\w\.md),? (?:sections?|sec\.?)\s*(\d+(?:\.\d+)*)((?:\s*(?:,|and|-)\s*\d+(?:\.\d+)*)*)")
QUOTED = re.compile(r"\bREADME(?:\.md)? (?:section |sections )?[\"“]([^\"”]+)[\"”]")
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True, text=True, check=True).stdout
        names = out.split()
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: every file below the root
        names = [p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*") if p.is_file() and ".venv" not in p.parts]
    return [ROOT / n for n in names if n.endswith(SUFFIXES) and (ROOT / n).is_file()]


FILES = _tracked()
#: This file quotes the patterns it looks for; it cites nothing.
CHECKED = [p for p in FILES if p != Path(__file__).resolve()]
MARKDOWN = [p for p in FILES if p.suffix == ".md"]


def _headings(path: Path) -> list[str]:
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"^```.*?^```", "", text, flags=re.MULTILINE | re.DOTALL)  # not inside code blocks
    return [m.group(1).strip() for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, flags=re.MULTILINE)]


def _titles(path: Path) -> list[str]:
    """Headings and bold paragraph titles (``**Leakage** (...)``: a paragraph a text may cite)."""
    text = path.read_text(encoding="utf-8")
    return _headings(path) + [m.group(1).strip() for m in re.finditer(r"^\*\*(.+?)\*\*", text, flags=re.MULTILINE)]


def _bare(heading: str) -> str:
    """A heading without its number: ``4.3 Gain limit (discrete stability)`` -> ``Gain limit ...``."""
    return re.sub(r"^\d+(?:\.\d+)*\.?\s+", "", heading)


def _slug(heading: str) -> str:
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def _resolve(name: str, citing: Path) -> Path | None:
    for base in (citing.parent, ROOT):
        if (base / name).is_file():
            return base / name
    found = [p for p in FILES if p.name == Path(name).name and p.as_posix().endswith(name)]
    return found[0] if len(found) == 1 else None


def _nearest_readme(citing: Path) -> list[Path]:
    out = []
    d = citing.parent
    while True:
        if (d / "README.md").is_file():
            out.append(d / "README.md")
            break
        if d == ROOT or ROOT not in d.parents:
            break
        d = d.parent
    if (ROOT / "README.md") not in out:
        out.append(ROOT / "README.md")
    return out


def _section_numbers(path: Path) -> set[str]:
    return {m.group(1) for h in _headings(path) for m in [re.match(r"(\d+(?:\.\d+)*)\.?\s", h)] if m}


@pytest.mark.parametrize("path", CHECKED, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_cited_sections_exist(path):
    text = path.read_text(encoding="utf-8", errors="replace")
    bad = []
    for m in SEC.finditer(text):
        target = _resolve(m.group(1), path)
        if target is None:
            bad.append(f"{m.group(0)!r}: no file {m.group(1)}")
            continue
        numbers = [m.group(2)] + re.findall(r"\d+(?:\.\d+)*", m.group(3))
        have = _section_numbers(target)
        bad += [f"{m.group(0)!r}: {target.relative_to(ROOT)} has no section {n}" for n in numbers if n not in have]
    for m in QUOTED.finditer(text):
        title = " ".join(m.group(1).split())
        readmes = _nearest_readme(path)
        if not any(_bare(h).startswith(title) for r in readmes for h in _titles(r)):
            bad.append(f"README {title!r}: no such heading in {[str(r.relative_to(ROOT)) for r in readmes]}")
    assert bad == []


@pytest.mark.parametrize("path", MARKDOWN, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(path):
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"^```.*?^```", "", text, flags=re.MULTILINE | re.DOTALL)
    bad = []
    for m in LINK.finditer(text):
        link = m.group(1) or m.group(2)
        if re.match(r"^[a-z][a-z0-9+.-]*:", link):  # http:, https:, mailto:
            continue
        target, _, anchor = link.partition("#")
        dest = (path.parent / target).resolve() if target else path
        if not dest.exists():
            bad.append(f"{link}: no {target}")
            continue
        if anchor and dest.suffix == ".md" and anchor not in {_slug(h) for h in _headings(dest)}:
            bad.append(f"{link}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert bad == []
