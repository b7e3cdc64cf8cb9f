"""The TOML writer: what it writes, tomllib reads back equal."""
import math
import tomllib

import pytest

from orchestrator import tomlw

DOCS = [
    {"a": 1, "b": -2.5e-300, "c": "quote \" and \\ backslash\nnewline\ttab", "d": True,
     "e": [1.0, 2, 3.0000000000000004], "f": {"x": 1, "y": {"z": "deep"}}},
    {"system": "s.toml", "set": {"vehicle.eta[3]": 2.0, "a.b": [0.1, 0.2]},
     "events": [{"time": 0.1, "variable": "a.u[1]", "action": "override", "value": 1.0},
                {"time": 0.2, "variable": "a.u[1]", "action": "reset"}],
     "record": {"signals": ["*"], "every": 10}},
    {"units": {"m": {"fmu": "oscillator", "parameters": {"mass": 1.0}, "start": {"x": 0.1}}},
     "connections": [{"from": "a.y", "to": "b.u"}]},
    {"weird key": 0.1 + 0.2, "unicode": "\u00e9\u4e2d\x01"},
]


@pytest.mark.parametrize("doc", DOCS)
def test_round_trip(doc):
    assert tomllib.loads(tomlw.dumps(doc)) == doc


def test_floats_round_trip_to_the_bit():
    vals = [0.1, 1 / 3, 2 ** -1074, 1.7976931348623157e308, -0.0, 123456789.123456789]
    back = tomllib.loads(tomlw.dumps({"v": vals}))["v"]
    assert [math.copysign(1, x) for x in back] == [math.copysign(1, x) for x in vals]
    assert back == vals


def test_unwritable_values_are_refused():
    with pytest.raises(TypeError):
        tomlw.dumps({"x": object()})
