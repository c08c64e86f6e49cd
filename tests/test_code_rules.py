"""Rules of the code base a newcomer can rely on, checked on the source text.

* no two modules of ``cosim`` import each other (anywhere in the file, lazily or not): the
  dependencies run one way (``build`` -> ``ground_motions``, ``ssp`` -> ``build``, ...);
* no module imports another project module's private name (``from x import _y``) or uses one
  through a module alias (``x._y``): what one module offers another is public, documented API.
  A dependency's private names (fmpy's raw functions, libcosimpy's last error) stay behind one
  module each (``cosim/master/units.py``, ``cosim/ssp.py``).
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("cosim", "fmus")


def _modules() -> dict:
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            name = p.relative_to(ROOT).with_suffix("").as_posix().replace("/", ".")
            out[name.removesuffix(".__init__")] = p
    return out


MODULES = _modules()
_IMPORT = re.compile(r"^\s*from\s+(\.*)([\w.]*)\s+import\s+\(?([\w, \n]+?)\)?\s*(?:#.*)?$"
                     r"|^\s*import\s+((?:cosim|fmus)[\w.]*)(?:\s+as\s+(\w+))?", re.MULTILINE)


def _imports(name: str, path: Path):
    """(imported module, imported names with their local aliases) for every import of a project module."""
    pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    for m in _IMPORT.finditer(path.read_text(encoding="utf-8")):
        if m.group(4):
            yield m.group(4), [], m.group(5) or m.group(4)
            continue
        dots, mod, names = m.group(1), m.group(2), m.group(3)
        if dots:
            base = pkg[:len(pkg) - (len(dots) - 1)]
            full = ".".join(base + ([mod] if mod else []))
        else:
            full = mod
        if full.split(".")[0] not in PACKAGES:
            continue
        pairs = [tuple(x.split()[::2]) if " as " in x else (x.strip(), x.strip())
                 for x in names.replace("\n", " ").split(",") if x.strip()]
        yield full, pairs, None


def _dependencies(name: str, path: Path) -> set:
    out = set()
    for mod, pairs, _ in _imports(name, path):
        if mod in MODULES:
            out.add(mod)
        for imported, _alias in pairs:
            if f"{mod}.{imported}" in MODULES:
                out.add(f"{mod}.{imported}")
    return out - {name}


def test_no_two_modules_import_each_other():
    deps = {n: _dependencies(n, p) for n, p in MODULES.items() if n.startswith("cosim")}
    cycles = [(a, b) for a, b in itertools.combinations(sorted(deps), 2) if b in deps[a] and a in deps[b]]
    assert cycles == []


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_private_name_across_modules(name):
    path = MODULES[name]
    text = path.read_text(encoding="utf-8")
    bad = []
    aliases = []
    for mod, pairs, alias in _imports(name, path):
        if alias:
            aliases.append(alias.split(".")[-1])
        for imported, local in pairs:
            if imported.startswith("_") and not imported.startswith("__"):
                bad.append(f"from {mod} import {imported}")
            if f"{mod}.{imported}" in MODULES:
                aliases.append(local)
    for alias in set(aliases):
        bad += [m.group(0) for m in re.finditer(rf"(?<![\w.]){re.escape(alias)}\._[a-z]\w*", text)]
    assert bad == [], f"{path.relative_to(ROOT)}: private names of another module: {bad}"
