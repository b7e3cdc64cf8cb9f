"""Traces in Parquet ([record] format = "parquet", issue 31): the values are the CSV's to the
bit, every reader takes either file, a crash keeps the CSV, bad input is refused."""
from __future__ import annotations

import numpy as np
import pytest

from orchestrator.api import run
from orchestrator.errors import ConfigError
from orchestrator.results_reader import PARQUET, TraceError, load_trace

pytest.importorskip("pyarrow")

SETS = ["duration=3.0"]


def _same(a: dict, b: dict) -> bool:
    return list(a) == list(b) and all(
        a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=a[k].dtype != object)
        for k in a)


def test_a_parquet_trace_reads_back_the_csv_s_values_to_the_bit(tmp_path):
    """surge_step (the vehicle, its thrusters: Reals, Integers, Booleans) as CSV and as
    Parquet: the same columns in the same order, each value equal to the bit; trace.csv gone
    and the resolved scenario says the format, so that the folder reruns the same."""
    a = run("surge_step", tmp_path / "csv", sets=SETS)
    b = run("surge_step", tmp_path / "pq", sets=SETS + ['record.format="parquet"'])
    assert a.status == b.status == "completed"
    assert not (tmp_path / "pq" / "trace.csv").exists() and (tmp_path / "pq" / PARQUET).is_file()
    x, y = load_trace(tmp_path / "csv"), load_trace(tmp_path / "pq")
    assert len(x["time"]) == 301 and _same(x, y)
    assert 'format = "parquet"' in (tmp_path / "pq" / "scenario.toml").read_text()
    again = run(tmp_path / "pq" / "scenario.toml", tmp_path / "again")
    assert _same(load_trace(tmp_path / "again"), y)
    assert {k: v for k, v in a.metrics.items() if "wall" not in k and k not in (
        "real_time_factor", "process_startup_s", "run_key")} == \
        {k: v for k, v in b.metrics.items() if "wall" not in k and k not in (
            "real_time_factor", "process_startup_s", "run_key")}


def test_text_columns_stay_text_in_parquet(tmp_path):
    """A String output (the vision unit's mode is a parameter; the trace's Strings are the
    units' String outputs, if any: here written by hand) keeps its text, commas and quotes."""
    from orchestrator.results import to_parquet
    f = tmp_path / "r"
    f.mkdir()
    (f / "signals.json").write_text('{"u.s": {"type": "String"}, "u.x": {"type": "Real"}}')
    (f / "trace.csv").write_text('time,u.s,u.x\n0.0,"a, b",1.5\n0.1,"say ""hi""",nan\n')
    x = load_trace(f)
    to_parquet(f)
    y = load_trace(f)
    assert list(y["u.s"]) == ["a, b", 'say "hi"'] and _same(x, y)


def test_regress_and_plot_read_a_parquet_run(tmp_path):
    """The goldens' check of a run written in Parquet passes as its CSV run does, and
    valvesim plot draws it."""
    from orchestrator.cli import main
    from orchestrator.regress import regress
    out = regress(["two_mass"], extra_sets=['record.format="parquet"'], until=2.0)
    assert out[0].passed, out[0]
    run("two_mass", tmp_path / "pq", sets=['record.format="parquet"', "duration=2.0"])
    assert main(["plot", str(tmp_path / "pq"), "--out", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_a_bad_format_and_a_broken_parquet_file_are_clear_errors(tmp_path):
    with pytest.raises(ConfigError) as e:
        run("two_mass", tmp_path / "x", sets=['record.format="hdf5"'])
    assert "record.format" in str(e.value) and '"csv" or "parquet"' in str(e.value)
    p = tmp_path / "scn.toml"
    p.write_text('extends = "two_mass"\n[record]\nformat = "feather"\n')
    with pytest.raises(ConfigError) as e:
        run(p, tmp_path / "y")
    assert str(p) in str(e.value) and "record.format" in str(e.value)
    f = tmp_path / "broken"
    f.mkdir()
    (f / PARQUET).write_bytes(b"PAR1 not really")
    with pytest.raises(TraceError) as e:
        load_trace(f)
    assert str(f / PARQUET) in str(e.value)


def test_a_parquet_trace_written_by_other_tools(tmp_path):
    """large_string (polars) and dictionary text columns read as text, integers as floats; a
    column of lists is refused naming the file and the column."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    f = tmp_path / "r"
    f.mkdir()
    pq.write_table(pa.table({"time": pa.array([0.0, 0.1]),
                             "u.s": pa.array(["a", "b"], type=pa.large_string()),
                             "u.d": pa.array(["x", "x"]).dictionary_encode(),
                             "u.i": pa.array([1, 2], type=pa.int32())}), f / PARQUET)
    y = load_trace(f)
    assert list(y["u.s"]) == ["a", "b"] and list(y["u.d"]) == ["x", "x"]
    assert y["u.i"].dtype == float and list(y["u.i"]) == [1.0, 2.0]
    pq.write_table(pa.table({"time": pa.array([0.0]), "u.l": pa.array([[1.0, 2.0]])}),
                   f / PARQUET)
    with pytest.raises(TraceError) as e:
        load_trace(f)
    assert str(f / PARQUET) in str(e.value) and "'u.l'" in str(e.value)
