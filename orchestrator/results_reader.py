"""Read a results folder, as :mod:`orchestrator.results` writes it: ``trace.csv`` (numbers, and
the String columns that ``signals.json`` names kept as text) or ``trace.parquet`` (its
[record] format = "parquet"), ``metrics.json`` and ``signals.json``. Every problem is a :class:`TraceError` naming the file and the line.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np


PARQUET = "trace.parquet"  # [record] format = "parquet": the trace's file
TRACES = ("trace.csv", PARQUET)  # a results folder's trace, in either format


class TraceError(ValueError):
    """A results folder's file that cannot be read; the message names the file and the line."""


def load_trace(folder: str | Path) -> dict[str, np.ndarray]:
    """A results folder's trace (``trace.csv``, or ``trace.parquet`` where it has no CSV) as
    {column name: values}, ``time`` included.

    Raises :class:`TraceError` naming the file and what is wrong (no header, a row of another
    length than the header, a value that is not a number)."""
    if not (Path(folder) / "trace.csv").is_file() and (Path(folder) / PARQUET).is_file():
        return _load_parquet(Path(folder) / PARQUET)
    path = Path(folder) / "trace.csv"
    try:
        with open(path, newline="") as f:
            text = f.read()
        rows = list(csv.reader(text.splitlines()))
    except OSError as e:
        raise TraceError(f"{path}: cannot be read: {e.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as e:
        raise TraceError(f"{path}: not a CSV text file: {e}") from None
    if not rows or not rows[0]:
        raise TraceError(f"{path}: empty file, no header")
    header, body = rows[0], rows[1:]
    if not text.endswith("\n"):
        raise TraceError(f"{path}: line {len(rows)}: cut short (the file does not end with a "
                         "line end: a truncated copy?)")
    if header[0] != "time":
        raise TraceError(f"{path}: line 1: the first column is {header[0][:40]!r}, not 'time'")
    for i, r in enumerate(body, start=2):
        if len(r) != len(header):
            raise TraceError(f"{path}: line {i}: {len(r)} values, the header has {len(header)} "
                             "columns (a truncated or edited file?)")
    columns = header
    texts = [i for i, h in enumerate(header) if h in _text_columns(Path(folder))]
    out = {header[i]: np.array([r[i] for r in body], dtype=object) for i in texts}
    if texts:  # the numbers apart from the Strings' columns
        keep = [i for i in range(len(header)) if i not in texts]
        header = [header[i] for i in keep]
        body = [[r[i] for i in keep] for r in body]
    try:
        data = np.array(body, dtype=float).reshape(len(body), len(header))
    except ValueError:
        for i, r in enumerate(body, start=2):
            for name, x in zip(header, r):
                try:
                    float(x)
                except ValueError:
                    raise TraceError(f"{path}: line {i}: {name}: {x[:40]!r} is not a "
                                     "number") from None
        raise
    out.update({h: data[:, i] for i, h in enumerate(header)})
    return {h: out[h] for h in columns}


def _load_parquet(path: Path) -> dict[str, np.ndarray]:
    """trace.parquet ([record] format = "parquet") as :func:`load_trace` gives trace.csv: the
    numbers float64, the Strings' columns text."""
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise TraceError(f"{path}: a Parquet trace needs pyarrow, which is not installed; "
                         "allowed: pip install 'valvesim[parquet]'") from None
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as e:  # pyarrow's ArrowInvalid is a ValueError
        raise TraceError(f"{path}: not a readable Parquet file: {e}") from None
    if not table.column_names or table.column_names[0] != "time":
        raise TraceError(f"{path}: the first column is not 'time'")
    import pyarrow.types as pt
    out = {}
    for name, col in zip(table.column_names, table.columns):
        t = col.type.value_type if pt.is_dictionary(col.type) else col.type
        if pt.is_string(t) or pt.is_large_string(t):  # polars writes large_string
            out[name] = np.array(col.to_pylist(), dtype=object)
        elif pt.is_floating(t) or pt.is_integer(t) or pt.is_boolean(t):
            out[name] = np.array(col.to_numpy(zero_copy_only=False), dtype=float)
        else:
            raise TraceError(f"{path}: column {name[:60]!r} is of type {col.type}, neither "
                             "numbers nor text; allowed: a trace valvesim wrote (float64 "
                             "columns, Strings as text)")
    return out


def _text_columns(folder: Path) -> set:
    """The columns that ``signals.json`` says are Strings (they stay text)."""
    return {k for k, t in signal_field(folder, "type").items() if t == "String"}


def load_metrics(folder: str | Path) -> dict:
    path = Path(folder) / "metrics.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise TraceError(f"{path}: cannot be read: {e}") from None


def load_units(folder: str | Path, notes: list | None = None) -> dict[str, str]:
    """{column: physical unit} from the results folder's ``signals.json`` ({} if absent or
    unreadable, which is added to ``notes``)."""
    path = Path(folder) / "signals.json"
    if not path.exists():
        return {}
    try:
        return {k: v.get("unit", "") for k, v in load_signals(folder).items()}
    except (OSError, ValueError, AttributeError) as e:
        if notes is not None:
            notes.append(f"{path} is unreadable ({type(e).__name__}): panels not split by unit")
        return {}


def load_signals(folder: str | Path) -> dict:
    """A results folder's ``signals.json``: {column: {unit, type, causality, description,
    items}}; raises OSError or ValueError when it cannot be read."""
    signals = json.loads((Path(folder) / "signals.json").read_text())
    if not isinstance(signals, dict) or not all(isinstance(v, dict) for v in signals.values()):
        raise ValueError("signals.json: not a table of signals")
    return signals


def signal_field(folder, name: str) -> dict:
    """{column: its ``name`` field} from ``signals.json``; {} when it cannot be read."""
    try:
        return {k: v.get(name, "") for k, v in load_signals(folder).items()}
    except (OSError, ValueError):
        return {}
