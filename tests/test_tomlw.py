"""The TOML writer (tomli-w): what valvesim writes, tomllib reads back equal, floats to the
bit; and the resolved files of a run rerun it exactly."""
import math
import tomllib

import pytest

import tomli_w as tomlw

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


def test_resolved_files_round_trip_and_rerun_the_run_bit_for_bit(tmp_path):
    from orchestrator.api import run
    a = run("station_keeping", out=tmp_path / "a", sets=["duration=2.0", "seed=99999",
                                                         'description="quote \\" and é"'])
    b = run(tmp_path / "a" / "scenario.toml", out=tmp_path / "b")
    assert a.status == b.status == "completed"
    for f in ("scenario.toml", "system.toml"):
        doc = tomllib.loads((tmp_path / "a" / f).read_text())
        assert tomllib.loads(tomlw.dumps(doc)) == doc
    assert (tmp_path / "a" / "trace.csv").read_bytes() == (tmp_path / "b" / "trace.csv").read_bytes()
