"""Rules of the code base a newcomer can rely on, checked on the source text.

* no import cycle of any length among the modules of ``cosim`` (imports anywhere in the file
  count, inside functions too): the dependencies run one way (``build`` -> ``ground_motions``,
  ``ssp`` -> ``build``, the master -> its backends, ...). ``from pkg import submodule`` depends
  on the submodule only; a package is a dependency when a name of its ``__init__`` is imported;
* no module outside ``cosim/master/backends/`` branches on a backend's name (``backend ==
  "fmu"``, ...): it asks the backend what it can do (``runs_fmus``, ``batches``).
  ``cosim/identification/`` is left out: its ``"python"`` / ``"compiled"`` are the fit's own
  implementations, not the master's backends;
* no module imports another project module's private name (``from x import _y``) or uses one
  through a module alias (``x._y``): what one module offers another is public, documented API.
  A dependency's private names (fmpy's raw functions, libcosimpy's last error) stay behind one
  module each (``cosim/master/units.py``, ``cosim/builds/ssp.py``).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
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
        submodules = {f"{mod}.{imported}" for imported, _alias in pairs if f"{mod}.{imported}" in MODULES}
        out |= submodules
        if mod in MODULES and (not pairs or len(submodules) < len(pairs)):
            out.add(mod)
    return out - {name}


def import_cycles(deps: dict) -> list:
    """One cycle (a list of modules, the first repeated at the end) per strongly connected
    component of more than one module of the import graph ``deps`` (module -> modules it imports)."""
    index, low, stack, on_stack, components = {}, {}, [], set(), []

    def visit(v):  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(deps.get(v, ())):
            if w not in deps:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(set(component))

    for v in sorted(deps):
        if v not in index:
            visit(v)
    cycles = []
    for component in components:  # a shortest cycle through the component's first module
        start = min(component)
        paths, seen, found = [[start]], {start}, None
        while paths and found is None:
            nxt = []
            for p in paths:
                for w in sorted(deps[p[-1]] & component):
                    if w == start:
                        found = p + [start]
                        break
                    if w not in seen:
                        seen.add(w)
                        nxt.append(p + [w])
                if found:
                    break
            paths = nxt
        cycles.append(found)
    return sorted(cycles)


def test_import_cycles_found():
    """The cycle search itself: a cycle of three, a pair, and a chain without a cycle."""
    deps = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"e"}, "e": {"d", "f"}, "f": set()}
    assert import_cycles(deps) == [["a", "b", "c", "a"], ["d", "e", "d"]]
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_no_import_cycle():
    deps = {n: _dependencies(n, p) for n, p in MODULES.items() if n.startswith("cosim")}
    cycles = import_cycles(deps)
    assert cycles == [], "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


_NAME_BRANCH = re.compile(r"""(?:[!=]=|\bin)\s*\(?\s*["'](?:fmu|direct|compiled)["']"""
                          r"""|["'](?:fmu|direct|compiled)["']\s*(?:[!=]=|if\b)""")


def test_name_branch_pattern():
    """The pattern finds the branches the rule is about and leaves the names alone elsewhere."""
    for text in ['if backend == "fmu":', "if sim.backend != 'compiled':", 'if b in ("direct", "x"):',
                 'x = "compiled" if ok else "fmu"']:
        assert _NAME_BRANCH.search(text), text
    for text in ['backend: str = "fmu"', 'BACKENDS = ("fmu", "direct")', 'get("compiled")']:
        assert not _NAME_BRANCH.search(text), text


def test_no_branch_on_a_backend_name_outside_the_backends():
    bad = []
    for name, path in MODULES.items():
        if name.startswith(("cosim.master.backends", "cosim.identification")):
            continue
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if _NAME_BRANCH.search(line.split("#", 1)[0]):
                bad.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert bad == [], "branches on a backend's name: " + "; ".join(bad)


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
