"""The TOML writer: every scenario reads back unchanged; arbitrary tables round-trip."""

import doctest
import math
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import etpc.io.figures
import etpc.io.progress
import etpc.io.recording
import etpc.toml_dump
from etpc.scenario import builtin_scenarios, load_raw, load_scenario
from etpc.toml_dump import dumps


@pytest.mark.parametrize("name", sorted(builtin_scenarios()))
def test_every_builtin_scenario_reads_back_the_same(name):
    scn = load_scenario(name, [("network.sc.loss", "{kind = 'trace', lost = [true, false]}"),
                               ("reference.steps", "[[0, 1.5], [2.0, [-1e-7]]]")])
    assert load_raw(tomllib.loads(dumps(scn))) == scn


def test_special_values_and_keys():
    table = {"a b": 1, "x": math.inf, "y": -math.inf, "s": 'quote " and \\ and \n é',
             "t": {"u": [1, 2.5, "three", True, {"v": None, "w": 0}], "none": None}}
    back = tomllib.loads(dumps(table))
    assert back["a b"] == 1 and back["x"] == math.inf and back["y"] == -math.inf
    assert back["s"] == table["s"]
    assert back["t"] == {"u": [1, 2.5, "three", True, {"w": 0}]}
    assert math.isnan(tomllib.loads(dumps({"n": math.nan}))["n"])


def test_unsupported_values_are_refused():
    with pytest.raises(TypeError, match="cannot write"):
        dumps({"x": object()})
    with pytest.raises(TypeError, match="table"):
        dumps([1, 2])


_scalars = (st.integers(-2**62, 2**62) | st.floats(allow_nan=False) | st.booleans()
            | st.text(max_size=8))
_values = st.recursive(_scalars, lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(st.text(min_size=1, max_size=5), inner, max_size=3),
                       max_leaves=12)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.text(min_size=1, max_size=6), _values, max_size=5))
def test_round_trip(table):
    assert tomllib.loads(dumps(table)) == table


@pytest.mark.parametrize("module", [etpc.toml_dump, etpc.io.recording, etpc.io.figures,
                                    etpc.io.progress])
def test_docstring_examples(module):
    assert doctest.testmod(module).failed == 0
