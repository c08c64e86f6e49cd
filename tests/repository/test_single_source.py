"""One source for each fact: each shared constant is defined once, every copy is generated or
checked against it.

* ``DEFAULT_STEP_S`` (fmus/constants.py), ``ORDERS`` and ``BACKENDS`` (cosim/master),
  ``STRATEGIES`` (fmus/controller/mr_controller_laws.py): one definition in the whole source
  tree (other modules import them);
* the damper's maximum voltage: ``mr_damper_models.V_MAX_SPENCER_V``, the default of the
  scenario and of the controller;
* ``mrc_law.h``'s strategy codes and design constants: generated from the Python law
  (``mr-cosim docs`` writes them), so a stale header fails here;
* the defaults quoted in the scenario module's docstring and in the shipped ``default.toml``
  (copies for the reader) equal the dataclass defaults.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

import pytest

from cosim import master, native
from cosim.scenarios import scenario as sc
from fmus import constants
from fmus.controller import mr_controller_laws as law
from fmus.damper import mr_damper_models as dm

ROOT = Path(__file__).resolve().parents[2]
SOURCE_DIRS = ("cosim", "fmus", "tests", "benchmarks", "scripts")


def _python_files():
    for d in SOURCE_DIRS:
        yield from sorted((ROOT / d).rglob("*.py"))


@pytest.mark.parametrize("name", ["DEFAULT_STEP_S", "ORDERS", "BACKENDS", "STRATEGIES"])
def test_constant_defined_once(name):
    # a definition: the name bound at module level to a value that does not name it again;
    # ``X = module.X`` or ``X = tuple(module.X)`` are uses of the one definition
    pattern = re.compile(rf"^{name}\s*(?::[^=\n]*)?=(.*)$", re.MULTILINE)
    found = [p.relative_to(ROOT).as_posix() for p in _python_files()
             for m in pattern.finditer(p.read_text(encoding="utf-8")) if name not in m.group(1)]
    assert len(found) == 1, f"{name} defined in {found}"


def test_imported_constants_are_the_one_object():
    assert master.DEFAULT_STEP_S is constants.DEFAULT_STEP_S
    assert sc.Simulation().step_s == constants.DEFAULT_STEP_S == law.DESIGN_STEP_S
    assert sc.ORDERS is master.ORDERS and sc.BACKENDS is master.BACKENDS
    assert sc.STRATEGIES is law.STRATEGIES
    assert sc.Damper().v_max_V == dm.V_MAX_SPENCER_V == law.ControllerConfig().v_max_V


def test_native_law_header_is_generated_from_the_python_law():
    assert not native.update_law_header(check=True), (
        "fmus/controller_native/src/mrc_law.h is stale: run `mr-cosim docs`")
    text = (native.NATIVE_DIR / "src" / "mrc_law.h").read_text(encoding="utf-8")
    for name, code in law.STRATEGIES.items():
        assert f"#define MRC_STRATEGY_{name.upper().replace('-', '_')} {code}\n" in text


def _defaults():
    sections = {"simulation": sc.Simulation, "structure": sc.Structure, "damper": sc.Damper,
                "controller": sc.Controller, "ground_motion": sc.GroundMotionSpec}
    return {name: dataclasses.asdict(cls()) for name, cls in sections.items()}


def _compare_to_defaults(doc: dict, where: str):
    defaults = _defaults()
    for section, table in doc.items():
        if section == "name":
            continue
        for key, value in table.items():
            if isinstance(value, dict):  # [damper.parameters], [controller.parameters]
                assert value == {}, f"{where}: [{section}.{key}] is not empty"
                continue
            expected = defaults[section][key]
            if isinstance(expected, tuple):
                expected = list(expected)
            # the docstring writes 2 pi 15 Hz to three digits (94.2): printed digits
            tol = 0.05 if key == "omega_g_rad_per_s" else 0.0
            assert value == pytest.approx(expected, abs=tol), f"{where}: [{section}] {key}"


def test_scenario_docstring_defaults_are_the_dataclass_defaults():
    text = sc.__doc__.split("Example (all keys, with their defaults)::", 1)[1]
    toml = "\n".join(line[4:] for line in text.splitlines() if line.startswith("    "))
    _compare_to_defaults(tomllib.loads(toml), "scenario docstring")


def test_shipped_default_scenario_states_the_defaults():
    doc = tomllib.loads(sc.shipped_scenarios()["default"].read_text(encoding="utf-8"))
    _compare_to_defaults(doc, "default.toml")
