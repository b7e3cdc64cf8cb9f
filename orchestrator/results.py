"""The results folder of a run, written as the run goes so that a crash leaves a valid prefix.

::

    OUT/
      scenario.toml   the resolved scenario (all overrides applied; reruns exactly)
      system.toml     the resolved system it names
      trace.csv       time and one column per recorded scalar, named unit.variable
                      (trace.parquet instead with [record] format = "parquet")
      metrics.json    sim_time_s, wall_time_s, steps, status, and the scenario's metrics
      signals.json    per recorded column: physical unit, type, causality, description
      log.txt         the master's and the FMUs' log messages, ending with the run's status

A run's ``run_key`` (in metrics.json) is the SHA-256 of what decides its results: the resolved
scenario and system, the content of every FMU and of every file a parameter names, and the
master's own code. Two runs with one key give the same results, so a finished run can stand
in for another (``valvesim figures`` reuses them; so do the tests, once per session).
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import time
from array import array
from pathlib import Path

import numpy as np
import tomli_w

from models.framework.build import built_hash

from .results_reader import PARQUET, load_trace

STATUS_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


class _Discard:
    """A trace file after a failed write: what is still buffered in it is dropped, so that
    closing it writes no partial line."""

    def __init__(self, f):
        try:
            f.close()
        except OSError:
            pass

    def write(self, text):
        return len(text)

    def flush(self):
        pass

    def tell(self):
        return 0

    def close(self):
        pass


def resolved_documents(plan) -> tuple[dict, dict]:
    """(scenario, system) as plain dicts, every override applied and every path absolute."""
    sc, sy = plan.scenario, plan.system
    units = {}
    for name, uc in sy.units.items():
        ru = plan.units[name]
        u = {"fmu": ru.builtin if ru.builtin else str(Path(ru.fmu_path).resolve())}
        if uc.description:
            u["description"] = uc.description
        if uc.step is not None:
            u["step"] = uc.step
        if uc.parameters:
            u["parameters"] = dict(uc.parameters)
        if uc.start:
            u["start"] = dict(uc.start)
        units[name] = u
    master = {"base_step": sy.base_step, "algorithm": sy.algorithm}
    if sy.order is not None:
        master["order"] = list(sy.order)
    system = {}
    if sy.description:
        system["description"] = sy.description
    system["master"] = master
    system["units"] = units
    if sy.connections:
        system["connections"] = [{"from": a, "to": b} for a, b, _ in sy.connections]
    if sy.replay:
        system["replay"] = sy.replay
    scenario = {"system": "system.toml"}
    if sc.description:
        scenario["description"] = sc.description
    scenario["seed"] = sc.seed
    scenario["duration"] = sc.duration
    # the world and the method, the defaults too: their values are in set as well, and a
    # rerun applies the same again
    scenario["world"] = sc.world
    scenario["method"] = sc.method
    if sc.stop_when:
        scenario["stop_when"] = sc.stop_when
    if sc.set:
        scenario["set"] = dict(sc.set)
    events = []
    for e in sc.events:
        d = {"time": e.time, "variable": e.variable, "action": e.action}
        if e.value is not None:
            d["value"] = e.value
        if e.duration is not None:
            d["duration"] = e.duration
        if e.name is not None:
            d["name"] = e.name
        events.append(d)
    if events:
        scenario["events"] = events
    scenario["record"] = {"signals": list(sc.record_signals), "every": sc.record_every}
    if sc.record_frames:
        scenario["record"]["frames"] = True
    if sc.record_format != "csv":
        scenario["record"]["format"] = sc.record_format
    if sc.metrics:
        scenario["metrics"] = dict(sc.metrics)
    return scenario, system


_DIGESTS: dict = {}  # (path, inode, size, mtime) -> the SHA-256 of the file's bytes


def file_digest(path: Path) -> str:
    """The SHA-256 of a file's bytes (memoised while its stat is unchanged), or "missing"."""
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    key = (str(path), st.st_ino, st.st_size, st.st_mtime_ns)
    if key not in _DIGESTS:
        try:
            _DIGESTS[key] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        except OSError:
            return "missing"
    return _DIGESTS[key]


ENGINE = Path(__file__).resolve().parent  # the master's own code: this package


def run_key(plan) -> str:
    """The SHA-256 of everything that decides a run's results (see the module's docstring):
    the resolved scenario and system (their descriptions aside), each unit's FMU (a valvesim build by the hash of the
    sources it carries, any other by its bytes), the files that String parameters of the
    declared type valvesim.File name, and this package's sources."""
    scenario, system = resolved_documents(plan)
    # descriptions are words for people: they decide nothing
    scenario.pop("description", None)
    system.pop("description", None)
    for u in system.get("units", {}).values():
        u.pop("description", None)
    h = hashlib.sha256(json.dumps([scenario, system], sort_keys=True, default=str).encode())
    for name, ru in plan.units.items():
        ident = (ru.builtin and built_hash(ru.fmu_path)) or file_digest(ru.fmu_path)
        h.update(f"\0fmu {name} {ident}".encode())
    for unit, pairs in plan.start_values.items():
        for var, value in pairs:
            if var.file and value:
                h.update(f"\0file {unit}.{var.name} {file_digest(Path(value))}".encode())
    for f in sorted(ENGINE.glob("*.py")):
        h.update(f"\0engine {f.name} {file_digest(f)}".encode())
    return h.hexdigest()


# statuses of a run that went to its end: its duration, its stop condition, or a unit that
# ended the simulation itself ("ended by unit 'NAME' at t = T s")
FINISHED = ("completed", "stopped")
ENDED_BY_UNIT = "ended by unit "


def finished(status) -> bool:
    """True for a run that ran to its end (completed, stopped, or ended by one of its units),
    False for one that failed or was interrupted."""
    return isinstance(status, str) and (status in FINISHED or status.startswith(ENDED_BY_UNIT))


def _integer(x) -> str:
    return str(int(x))


def _csv_text(x) -> str:
    """A String value as one CSV field on one line: quoted (quotes doubled) when it holds a
    comma, a quote or spaces at its ends; a line break is written as the two characters \\n
    (\\r likewise), so that every row stays one line of trace.csv."""
    x = str(x).replace("\r", "\\r").replace("\n", "\\n")
    if any(c in x for c in ',"') or x != x.strip():
        return '"' + x.replace('"', '""') + '"'
    return x


class ResultsWriter:
    """Writes one results folder. Rows are buffered and flushed as whole lines."""

    FLUSH_ROWS = 2000
    FLUSH_SECONDS = 1.0

    def __init__(self, out: Path, plan, columns: list[str]):
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        scenario, system = resolved_documents(plan)
        (self.out / "scenario.toml").write_text(tomli_w.dumps(scenario))
        (self.out / "system.toml").write_text(tomli_w.dumps(system))
        signals = {}
        for c in columns:
            u, v = c.split(".", 1)
            var = plan.units[u].vars.scalars[v]
            signals[c] = {"unit": var.unit, "type": var.type, "causality": var.causality,
                          "description": var.description}
            if var.items is not None:
                signals[c]["items"] = var.items
        (self.out / "signals.json").write_text(json.dumps(signals, indent=1) + "\n")
        self.columns = columns
        kinds = [signals[c]["type"] for c in columns]
        self._fmt = [repr if k == "Real" else _csv_text if k == "String" else _integer
                     for k in kinds]
        self._trace = open(self.out / "trace.csv", "w", newline="")
        self._trace.write(",".join(["time"] + columns) + "\n")
        self._trace.flush()
        self._good = self._trace.tell()
        self._log = open(self.out / "log.txt", "w")
        self._pending: list[str] = []
        self._last_flush = time.monotonic()
        # only what the metrics need stays in memory, as compact columns of doubles
        needed = {c for _, sig, _ in plan.metrics.values()
                  for c in ((sig,) if isinstance(sig, str) else sig)} if columns else set()
        self.kept = {c: array("d") for c in columns if c in needed}
        self._kept = [(i, self.kept[c]) for i, c in enumerate(columns) if c in self.kept]
        self.times = array("d")
        self.plan = plan
        self.write_metrics({"status": "running", "sim_time_s": 0.0, "wall_time_s": 0.0,
                            "steps": 0})

    def row(self, t: float, values: list):
        self.times.append(t)
        for i, col in self._kept:
            col.append(values[i])
        self._pending.append(",".join([repr(t)] + [f(x) for f, x in zip(self._fmt, values)]))
        if len(self._pending) >= self.FLUSH_ROWS or \
                time.monotonic() - self._last_flush > self.FLUSH_SECONDS:
            self.flush()

    def log(self, t: float, source: str, status: int | str, category: str, message: str):
        label = STATUS_LABELS[status] if isinstance(status, int) and 0 <= status < 6 else status
        cat = f" {category}:" if category else ""
        text = message.rstrip("\n").replace("\n", "\n    ")
        self._log.write(f"t={t:.6g} [{source}] [{label}]{cat} {text}\n")

    def flush(self):
        try:
            if self._pending:
                self._trace.write("\n".join(self._pending) + "\n")
                self._pending.clear()
            self._trace.flush()
            self._good = self._trace.tell()  # whole lines up to here
        except OSError as e:  # a full disk, say: keep whole lines only, and name the file
            self._pending.clear()
            self._cut_to_whole_lines()
            raise OSError(e.errno, e.strerror, str(self.out / "trace.csv")) from None
        try:
            self._log.flush()
        except OSError as e:
            raise OSError(e.errno, e.strerror, str(self.out / "log.txt")) from None
        self._last_flush = time.monotonic()

    def _cut_to_whole_lines(self):
        """Truncate trace.csv to the whole lines written before a failed write (which may have
        left half a line, and holds the disk space the small files now need)."""
        try:
            self._trace = _Discard(self._trace)
            os.truncate(self.out / "trace.csv", self._good)
        except OSError:
            pass

    def write_metrics(self, metrics: dict):
        tmp = self.out / ".metrics.json.tmp"
        try:
            tmp.write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
            os.replace(tmp, self.out / "metrics.json")
        except OSError as e:
            try:
                tmp.unlink()
            except OSError:
                pass
            raise OSError(e.errno, e.strerror, str(self.out / "metrics.json")) from None

    def close(self):
        """Flush and close; a file that cannot be written any more is closed all the same.
        With [record] format = "parquet" the trace, written as CSV while the run went (so that
        a crash leaves a valid prefix), becomes trace.parquet (:func:`to_parquet`)."""
        try:
            self.flush()
        finally:
            for f in (self._trace, self._log):
                try:
                    f.close()
                except OSError:
                    pass
        if self.plan.scenario.record_format == "parquet" and \
                not isinstance(self._trace, _Discard):
            to_parquet(self.out)

    # ------------------------------------------------------------------ reductions
    def reductions(self, metrics: dict) -> dict:
        """The scenario's metrics (name -> (fn, signal, argument)) over what was recorded."""
        out = {}
        if not self.times:
            return {name: None for name in metrics}
        t = np.frombuffer(self.times, dtype=float)
        for name, (fn, sig, arg) in metrics.items():
            if isinstance(sig, str):
                x = np.frombuffer(self.kept[sig], dtype=float)
            else:  # a vector: its Euclidean norm at each sample
                x = np.sqrt(sum(np.frombuffer(self.kept[c], dtype=float) ** 2 for c in sig))
            out[name] = _reduce(fn, t, x, arg)
        return out


def to_parquet(folder: Path) -> Path:
    """A results folder's trace.csv as trace.parquet (a column per column, float64, Strings
    as text; zstd), written beside it and renamed into place, and then trace.csv removed: the
    values read back are the CSV's to the bit. OSError names the file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = Path(folder)
    trace = load_trace(folder)
    table = pa.table({k: pa.array(v.tolist(), type=pa.string()) if v.dtype == object
                      else pa.array(v, type=pa.float64()) for k, v in trace.items()})
    tmp = folder / f".{PARQUET}.tmp"
    try:
        pq.write_table(table, tmp, compression="zstd")
        os.replace(tmp, folder / PARQUET)
    except OSError as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OSError(e.errno, e.strerror, str(folder / PARQUET)) from None
    (folder / "trace.csv").unlink()
    return folder / PARQUET


def recovery_time(t, x, threshold: float, since: float | None = None) -> float | None:
    """Time until |x| is back within ``threshold`` for good: from the first sample outside it
    (or from ``since``, counting only samples from then on) to the first sample after which
    it stays inside. 0 if it never left, None if it had not come back by the end."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if since is not None:
        keep = t >= since
        t, x = t[keep], x[keep]
    out = np.flatnonzero(np.abs(x) > threshold)
    if out.size == 0:
        return 0.0
    if out[-1] == len(x) - 1:
        return None
    start = t[out[0]] if since is None else since
    return float(t[out[-1] + 1] - start)


def _reduce(fn: str, t: np.ndarray, x: np.ndarray, arg: float | None = None) -> float | None:
    if fn == "recovery_time":
        return recovery_time(t, x, arg)
    if fn == "final":
        v = x[-1]
    elif fn == "initial":
        v = x[0]
    elif fn == "min":
        v = x.min()
    elif fn == "max":
        v = x.max()
    elif fn == "mean":
        v = x.mean()
    elif fn == "rms":
        v = math.sqrt(float(np.mean(x * x)))
    elif fn == "max_abs":
        v = np.abs(x).max()
    elif fn == "integral":
        v = float(np.sum(0.5 * (x[1:] + x[:-1]) * np.diff(t))) if len(t) > 1 else 0.0
    else:  # checked in plan
        raise ValueError(fn)
    return float(v)
