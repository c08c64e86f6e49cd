"""One docstring style, checked: numpydoc over the public API of ``cosim`` and ``fmus``.

Every public module-level function and class (``__all__`` where a module has one, otherwise
every name without a leading underscore that the module defines), and every public method and
property of those classes, has a numpydoc docstring (parsed by ``numpydoc.docscrape``; a method
without one inherits its base class's, as ``inspect.getdoc`` finds it: the backends' units share
the ``Unit`` protocol's) with:

* a one-line summary;
* a ``Parameters`` section naming every parameter it takes (``self``/``cls``, ``*args`` and
  ``**kwargs`` aside; for a class: its constructor's, or an ``Attributes`` section for a
  dataclass's fields);
* a ``Returns`` (or ``Yields``) section where it returns a value: an annotation other than
  ``None``, or a ``return <value>`` in its body.

A Google-style ``Args:`` block or plain prose fails here (numpydoc reads them as prose). The
FMU classes (``Fmi2Slave`` subclasses) implement pythonfmu's callbacks and are not API.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import pkgutil
import textwrap

import pytest

from numpydoc import docscrape as numpydoc

PACKAGES = ("cosim", "fmus")


def _modules():
    out = []
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        out.append(pkg)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg_name + "."):
            if info.name.rsplit(".", 1)[-1] == "__main__":
                continue
            out.append(importlib.import_module(info.name))
    return out


def _is_fmu_class(obj) -> bool:
    return inspect.isclass(obj) and any(b.__name__ == "Fmi2Slave" for b in obj.__mro__[1:])


def _public(module):
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_")]
    for name in names:
        obj = getattr(module, name, None)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        if getattr(obj, "__module__", None) != module.__name__ or _is_fmu_class(obj):
            continue
        yield f"{module.__name__}.{name}", obj
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if isinstance(member, (staticmethod, classmethod)):
                    member = member.__func__
                if inspect.isfunction(member) or isinstance(member, property):
                    yield f"{module.__name__}.{name}.{attr}", member


API = sorted({qual: obj for m in _modules() for qual, obj in _public(m)}.items())


def _params(func) -> list:
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values()
            if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def _returns_value(func) -> bool:
    ann = inspect.signature(func).return_annotation
    if ann is not inspect.Signature.empty:
        return ann not in (None, "None")
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError, SyntaxError):
        return False
    body = tree.body[0]
    for node in ast.walk(body):
        if node is not body and isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        if isinstance(node, ast.Return) and node.value is not None and not (
                isinstance(node.value, ast.Constant) and node.value.value is None):
            return True
    return False


def _section_names(doc, key) -> set:
    """Names a section documents (``a, b : float`` documents both)."""
    return {n.strip() for p in doc[key] for n in p.name.split(",")}


def problems(qual, obj) -> list:
    raw = inspect.getdoc(obj)  # a method without one inherits its base's (e.g. the Unit protocol's)
    if not raw or not raw.strip():
        return ["no docstring"]
    try:
        doc = numpydoc.NumpyDocString(raw)
    except Exception as exc:  # noqa: BLE001 - a docstring numpydoc cannot parse is the finding
        return [f"not numpydoc: {exc}"]
    out = []
    if not "".join(doc["Summary"]).strip():
        out.append("no summary")
    if isinstance(obj, property):
        return out
    if inspect.isclass(obj):
        if dataclasses.is_dataclass(obj):
            wanted = [f.name for f in dataclasses.fields(obj) if f.init]
            have = _section_names(doc, "Parameters") | _section_names(doc, "Attributes")
        else:
            init = obj.__dict__.get("__init__")
            wanted = _params(init) if inspect.isfunction(init) else []
            have = _section_names(doc, "Parameters")
        missing = [w for w in wanted if w not in have]
        if missing:
            out.append(f"parameters not documented: {missing}")
        return out
    missing = [p for p in _params(obj) if p not in _section_names(doc, "Parameters")]
    if missing:
        out.append(f"parameters not documented: {missing}")
    if _returns_value(obj) and not (doc["Returns"] or doc["Yields"]):
        out.append("returns a value, no Returns section")
    return out


@pytest.mark.parametrize("qual,obj", API, ids=[q for q, _ in API])
def test_public_docstring_is_numpydoc(qual, obj):
    assert problems(qual, obj) == []
