"""One strict-TOML checker (cosim/scenarios/strict_toml.py) behind the scenario, ensemble and study files:
the same fault gives the same one-line message in each, naming the file, the key, the value and
the rule."""

from __future__ import annotations

import re

import pytest

from cosim.studies import ensemble, tune
from cosim.scenarios import scenario, strict_toml

LOADERS = {
    "scenario": (lambda d: scenario.from_dict({"simulation": d}, origin="s.toml"), scenario.ScenarioError,
                 "s.toml [simulation]"),
    "ensemble": (lambda d: ensemble.spec_from_dict(d, origin="e.toml"), ensemble.EnsembleError, "e.toml"),
    "study": (lambda d: tune.study_from_dict(d, origin="t.toml"), tune.StudyError, "t.toml"),
}


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_an_unknown_key_is_named_with_the_keys_allowed(kind):
    load, error, where = LOADERS[kind]
    with pytest.raises(error) as info:
        load({"bogus_key": 1})
    message = str(info.value)
    assert "\n" not in message
    assert re.fullmatch(rf"{re.escape(where)}: unknown key 'bogus_key'; expected one of \[.+\]", message), message


@pytest.mark.parametrize("value, rule", [("1ms", "expected a number"), (float("inf"), "expected a finite number"),
                                         (True, "expected a number"), (-2.0, "must be > 0")])
def test_number_names_where_key_value_and_rule(value, rule):
    with pytest.raises(KeyError) as info:  # any error class the caller passes
        strict_toml.number(KeyError, "f.toml [t]", "k", value, "> 0", lambda v: v > 0)
    assert info.value.args[0] == f"f.toml [t]: k = {value!r}: {rule}"


def test_integer_bounds_and_booleans():
    assert strict_toml.integer(ValueError, "f", "n", 3, low=1) == 3
    for bad in (0, True, 1.0, "3"):
        with pytest.raises(ValueError, match=r"^f: n = .*: expected an integer >= 1$"):
            strict_toml.integer(ValueError, "f", "n", bad, low=1)
