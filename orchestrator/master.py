"""The co-simulation master: fixed base step, multi-rate units, Gauss-Seidel or Jacobi.

Time is an integer step counter k, t = k * base_step. Per unit and due step: copy connections
into its input buffers, apply input modifiers, set inputs (one call per type), doStep, get
outputs (one call per type), apply output modifiers, check outputs are finite. Observers sample
after each base step; the stop condition is checked there too. Event semantics follow libcosim:
``override`` replaces a value, ``bias`` adds to the unmodified value, ``reset`` removes the
modifier; an event fires at the first step start at or after its time.

The master knows FMI and nothing else: no unit, signal or physics is special to it.
"""
from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .fmi import FLOATS, Buffer, FMIError, Instance, UnitEnded, instance_for
from .interrupts import interrupt_pending, note_interrupt, owns_signals
from .plan import Plan
from .results import ResultsWriter, run_key
from .variables import parse_start


@dataclass
class RunResult:
    status: str
    metrics: dict
    out: Path
    exit_code: int


class _Unit:
    """Run-time state of one unit: its instance, buffers, copies and modifiers."""

    def __init__(self, name: str, ru, inst: Instance, base_step: float):
        self.name = name
        self.inst = inst
        self.mult = ru.step_mult
        self.h = ru.step_mult * base_step
        self.vars = ru.vars
        self.inp = self.buffers()
        self.out = self.buffers()
        for v in ru.vars.scalars.values():
            if v.causality == "input":
                self.inp[v.api].add(v, ru.vars.elements.get(v.array))
            elif v.causality == "output":
                self.out[v.api].add(v, ru.vars.elements.get(v.array))
        for b in (*self.inp.values(), *self.out.values()):
            b.freeze()
        self.writes = [b for b in self.inp.values() if b.n]
        self.reads = [b for b in self.out.values() if b.n]
        # the outputs that must be finite: (values, zeros) per float type it has
        self.finite = [(b.values, np.zeros(b.n)) for t, b in self.out.items()
                       if t in FLOATS and b.n]
        self.copies: list = []
        self.jacobi_copies: list = []  # (dst, slice, latch, src, slice, lcm of the two steps)
        # Jacobi, a slower unit: the inputs its step started from (type -> (as written, as
        # recorded: at the step's end)) and its recorded parameters, read at its step's end
        self.seen: dict = {}
        self.extra_reads: list = []
        self.connected: set = set()  # (type, index) of inputs fed by connections
        self.in_mods: dict = {}  # (type, index) -> (action, value)
        self.out_mods: dict = {}
        self.conn_mods: list = []  # modifiers on connected inputs, reapplied every step
        self.out_mod_list: list = []
        self.base_in: dict = {}
        self.base_param: dict = {}

    def buffers(self) -> dict:
        """An empty buffer for each type of the instance's calls."""
        return {t: Buffer(t, arrays=self.inst.ARRAYS) for t in self.inst.TYPES}

    def where(self, var):
        """(buffer, index) of an input or output scalar."""
        side = self.inp if var.causality == "input" else self.out
        b = side[var.api]
        return b, b.index[var.name]

    def refresh_modifier_lists(self):
        self.conn_mods = [(self.inp[t].values, i, a, v) for (t, i), (a, v) in self.in_mods.items()
                          if (t, i) in self.connected]
        self.out_mod_list = [(self.out[t].values, i, a, v) for (t, i), (a, v)
                             in self.out_mods.items()]


def _copy_ops(units: dict, connections: list):
    """Connections into per-destination copies, merged into slices where contiguous."""
    pairs: dict = {}
    for su, s, du, d in connections:
        sb, si = units[su].where(s)
        db, di = units[du].where(d)
        units[du].connected.add((d.api, di))
        pairs.setdefault((du, id(db), id(sb)), (su, db, sb, []))[3].append((di, si))
    for (du, _, _), (su, db, sb, idx) in pairs.items():
        idx.sort()
        runs = []
        for di, si in idx:
            if runs and runs[-1][0] + runs[-1][2] == di and runs[-1][1] + runs[-1][2] == si:
                runs[-1][2] += 1
            else:
                runs.append([di, si, 1])
        every = math.lcm(units[su].mult, units[du].mult)
        for di, si, n in runs:
            copy = (db.values, slice(di, di + n), sb.values, slice(si, si + n))
            units[du].copies.append(copy)
            latch = np.array(sb.values[si:si + n])
            units[du].jacobi_copies.append((copy[0], copy[1], latch, copy[2], copy[3], every))


def _apply(arr, i, action, value, base):
    if action == "override":
        arr[i] = value
    elif action == "bias":
        arr[i] = base + value
    else:
        arr[i] = base


@dataclass
class _Outcome:
    """How a run ended: its status, exit code, and the failure or the unit that ended it."""
    status: str
    exit_code: int = 0
    failure: dict | None = None
    ended: dict | None = None


class Master:
    """Runs one :class:`Plan` into a results folder."""

    def __init__(self, plan: Plan, out: Path, progress: bool = True, unzip_root=None,
                 profile: bool = False):
        self.plan = plan
        # profile (Gauss-Seidel only): each unit's time in the master's FMI calls (inputs set,
        # doStep, outputs got) and the master's recording, into metrics.json's "profile"
        self.profile = {} if profile else None
        self.out = Path(out)
        self.progress = progress
        self.unzip_root = unzip_root
        self.units: dict[str, _Unit] = {}
        self.writer: ResultsWriter | None = None
        self.k = 0
        self.interrupted = 0  # the signal (SIGINT, SIGTERM) that asked the run to end

    # ------------------------------------------------------------------ logging
    def _fmu_log(self, unit, status, category, message):
        if self.writer is not None:
            u = self.units.get(unit)
            t = u.inst.time if u is not None else 0.0
            self.writer.log(t, unit, status, category, message)

    def log(self, message: str):
        if self.writer is not None:
            self.writer.log(self.k * self.plan.base_step, "master", 0, "", message)

    # ------------------------------------------------------------------ set-up
    def _instantiate(self):
        p = self.plan
        for name, ru in p.units.items():
            try:
                inst = instance_for(ru.vars.md)(name, ru.fmu_path, ru.vars.md, self._fmu_log,
                                                self.unzip_root)
            except FMIError:
                raise  # already names the unit and the call
            except Exception as e:
                raise FMIError(name, "fmi2Instantiate", "failed", 0.0, str(e)) from e
            self.units[name] = _Unit(name, ru, inst, p.base_step)
            self._check_interrupt()
        _copy_ops(self.units, p.connections)

    def _recorder(self):
        p = self.plan
        gather = []  # (array, index) per column
        self.extra = {}  # unit -> {type: Buffer} for recorded parameters and locals
        self.sampled_to = -1  # the step of the last row written
        for col in p.record:
            uname, vname = col.split(".", 1)
            u = self.units[uname]
            v = p.units[uname].vars.scalars[vname]
            if v.causality == "input" and u.mult > 1 and p.algorithm == "jacobi":
                b, i = u.where(v)
                if v.api not in u.seen:
                    u.seen[v.api] = (b.values.copy(), b.values.copy())
                gather.append((u.seen[v.api][1], i))
                continue
            if v.causality in ("input", "output"):
                b, i = u.where(v)
            else:
                bufs = self.extra.setdefault(uname, u.buffers())
                b = bufs[v.api]
                i = b.add(v, u.vars.elements.get(v.array))
            gather.append((b, i))
        for bufs in self.extra.values():
            for b in bufs.values():
                b.freeze()
        self.gather = [(b if isinstance(b, np.ndarray) else b.values, i) for b, i in gather]
        self.extra_reads = []
        for uname, bufs in self.extra.items():
            u = self.units[uname]
            reads = [(u.inst, b) for b in bufs.values() if b.n]
            if u.mult > 1 and p.algorithm == "jacobi":
                u.extra_reads = reads  # read when its step ends
            else:
                self.extra_reads += reads

    def _sample(self, t):
        self.sampled_to = self.k
        for inst, b in self.extra_reads:
            inst.read(b)
        self.writer.row(t, [arr.item(i) for arr, i in self.gather])

    def _initialise(self):
        p = self.plan
        stop = p.n_steps * p.base_step
        for u in self.units.values():
            u.inst.setup(0.0, stop)
        frames = {u: (v, str(self.out / "frames" if len(p.frames) == 1 else
                              self.out / "frames" / u)) for u, v in p.frames}
        for name, values in p.start_values.items():
            u = self.units[name]
            if name in frames:  # [record] frames: the unit saves its frames in the run's folder
                values = [*values, frames[name]]
            by_type: dict = {}
            for v, x in values:
                by_type.setdefault(v.api, ([], []))
                by_type[v.api][0].append(v.vr)
                by_type[v.api][1].append(x)
                if v.causality in ("input", "output"):  # an output: a state's start
                    b, i = u.where(v)
                    b.values[i] = x
                if v.causality == "parameter":
                    u.base_param[v.name] = x
            for typ, (vrs, xs) in by_type.items():
                u.inst.set_values(typ, vrs, xs, "start values")
        # unconnected inputs keep their FMU start value unless set
        for name, ru in p.units.items():
            u = self.units[name]
            given = {v.name for v, _ in p.start_values[name]}
            for v in ru.vars.scalars.values():
                # an output's value before its unit is first read (a connection around a ring
                # at initialisation, read by a unit initialised before the one it comes from):
                # a state's start value (initial exact or approx, as set or declared), and an
                # Enumeration's start or first item, never a 0 that is none of its items
                if v.causality == "output" and v.name not in given and (
                        v.type == "Enumeration" or
                        (v.initial in ("exact", "approx") and v.start is not None)):
                    b, i = u.where(v)
                    b.values[i] = parse_start(v)
                if v.causality == "input" and v.name not in given:
                    b, i = u.where(v)
                    if v.start is not None:
                        b.values[i] = parse_start(v)
                if v.causality == "parameter" and v.name not in u.base_param and \
                        v.start is not None:
                    u.base_param[v.name] = parse_start(v)
            for t in u.inp:
                u.base_in[t] = u.inp[t].values.copy()
        for u in self.units.values():
            u.inst.enter_init()
            self._check_interrupt()
        if p.init_order is None:
            self._initialise_iterated()
        for name in p.init_order or ():
            u = self.units[name]
            for dst, ds, src, ss in u.copies:
                dst[ds] = src[ss]
            for b in u.writes:
                u.inst.write(b)
            u.inst.exit_init()
            for b in u.reads:
                u.inst.read(b)
            self._check_finite(u, 0.0)
            self._check_interrupt()
        for u in self.units.values():  # the values the first Jacobi transfers start from
            for _, _, latch, src, ss, _ in u.jacobi_copies:
                latch[:] = src[ss]
            for typ, (started, seen) in u.seen.items():
                started[:] = seen[:] = u.inp[typ].values
            for inst, b in u.extra_reads:
                inst.read(b)

    def _initialise_iterated(self):
        """Jacobi over a loop of direct dependencies, as libcosim's fixed-step algorithm
        initialises (``fixed_step_algorithm.cpp``, ``initialize``): as many rounds as there
        are units of every unit's inputs set from the connections and its outputs got, in
        initialisation mode; then every unit leaves it and its outputs are got."""
        units = list(self.units.values())
        for _ in range(len(units)):
            for u in units:
                for dst, ds, src, ss in u.copies:
                    dst[ds] = src[ss]
                for b in u.writes:
                    u.inst.write(b)
            for u in units:
                for b in u.reads:
                    u.inst.read(b)
            self._check_interrupt()
        for u in units:
            u.inst.exit_init()
            for b in u.reads:
                u.inst.read(b)
            self._check_finite(u, 0.0)

    def _check_finite(self, u: _Unit, t: float):
        for typ, b in u.out.items():
            if typ not in FLOATS or not b.n or math.isfinite(b.values.dot(np.zeros(b.n))):
                continue
            bad = [n for n, x in zip(b.names, b.values) if not math.isfinite(x)]
            raise FMIError(u.name, f"fmi{3 if u.inst.ARRAYS else 2}Get{typ}",
                           "non-finite output", t, "not finite: " + ", ".join(bad))

    # ------------------------------------------------------------------ events
    def _fire(self, ev, t):
        u = self.units[ev.unit]
        self.log(f"event {ev.key}: {ev.action} {ev.source}"
                 + (f" = {ev.value if len(ev.value) > 1 else ev.value[0]}" if ev.value else ""))
        values = ev.value or [None] * len(ev.elements)
        if ev.var.causality == "parameter":
            xs = []
            for v, x in zip(ev.elements, values):
                base = u.base_param.get(v.name, 0.0)
                xs.append(x if ev.action == "override" else
                          base + x if ev.action == "bias" else base)
            u.inst.set_values(ev.var.api, [v.vr for v in ev.elements], xs, f"event {ev.key}")
            return
        for v, x in zip(ev.elements, values):
            b, i = u.where(v)
            key = (v.api, i)
            if v.causality == "input":
                mods = u.in_mods
            else:
                mods = u.out_mods
            if ev.action == "reset":
                mods.pop(key, None)
            else:
                mods[key] = (ev.action, x)
            if v.causality == "input" and key not in u.connected:
                base = u.base_in[v.api][i]
                _apply(b.values, i, ev.action, x, base)
        u.refresh_modifier_lists()

    # ------------------------------------------------------------------ run
    def run(self) -> RunResult:
        """Run the plan: set up, initialise and step the units (:meth:`_simulate`), the way
        the run ended as a status (:meth:`_outcome`), then the metrics and every file
        written (:meth:`_metrics`, :meth:`_write_results`). A failure keeps its results."""
        wall0 = time.perf_counter()
        self.times = {"startup_wall": 0.0, "loop_wall": 0.0, "process_startup": None}
        self.bar = None
        stop_time = None
        # Ctrl-C from here on only sets a flag, checked between FMI calls: raised inside an
        # FMU's Python code (the autopilot's design at start-up, say) it would come back as
        # fmi2Fatal, a unit failure, instead of an interruption
        previous = _catch_sigint(self)
        caught = warnings.catch_warnings()
        caught.__enter__()
        warnings.showwarning = self._python_warning  # the FMUs' Python warnings: into the log
        try:
            stop_time = self._simulate(wall0)
            outcome = _Outcome("stopped" if stop_time is not None else "completed")
        except Exception as e:  # the run ends, its results are still written
            outcome = self._outcome(e)
        except KeyboardInterrupt as e:
            outcome = self._outcome(e)
        finally:
            caught.__exit__(None, None, None)
            _restore_sigint(previous)
            if self.bar is not None:
                self.bar.close()
            for u in self.units.values():
                try:
                    u.inst.close()
                except Exception:
                    pass
        metrics = self._metrics(outcome, time.perf_counter() - wall0, stop_time)
        self._write_results(outcome, metrics)
        if self.interrupted and previous is not None and not owns_signals():
            # a library call in a host told to stop: its handler, restored, has the signal now
            signal.raise_signal(self.interrupted)
        return RunResult(outcome.status, metrics, self.out, outcome.exit_code)

    def _simulate(self, wall0: float) -> float | None:
        """Instantiate, record, initialise and step the units; the stop condition's time, or
        None when the run went to its end."""
        p = self.plan
        self._instantiate()
        self._recorder()
        self.writer = ResultsWriter(self.out, p, list(p.record))
        self.log(f"scenario {p.scenario.path}; system {p.system.path}; "
                 f"{len(self.units)} units; {p.algorithm}; base step {p.base_step} s; "
                 f"{p.n_steps} steps; seed {p.scenario.seed}")
        for w in p.warnings:
            self.writer.log(0.0, "master", 1, "", f"warning: {w}")
        self._initialise()
        self._sample(0.0)
        self._check_interrupt()
        self.bar = _progress(p.n_steps, self.progress)
        loop0 = time.perf_counter()
        self.times["startup_wall"] = loop0 - wall0
        self.times["process_startup"] = process_age()
        if self.bar is not None:
            self.bar.set_postfix_str(f"start-up {loop0 - wall0:.2f} s", refresh=False)
        try:
            return self._loop(self.bar)
        finally:
            self.times["loop_wall"] = time.perf_counter() - loop0

    def _outcome(self, e: BaseException) -> _Outcome:
        """The status, exit code and failure of a run that ``e`` ended: a unit that ended
        the simulation, an interruption (Ctrl-C 130, SIGTERM 143), a unit's FMI failure, the
        results that could not be written, or the master's own error."""
        h = self.plan.base_step
        if isinstance(e, UnitEnded):
            status, ended = self._ended_by_unit(e)
            return _Outcome(status, ended=ended)
        if isinstance(e, KeyboardInterrupt):
            status, exit_code = self._ended_by_signal()
            if isinstance(e, _Stop) and self.writer is not None and self.sampled_to < self.k:
                self._sample(self.k * h)  # between steps: every output is at t = k h
            return _Outcome(status, exit_code)
        if isinstance(e, FMIError):
            if self.interrupted:  # a second Ctrl-C that reached an FMU's own code
                return _Outcome(*self._ended_by_signal())
            return _Outcome(f"failed: {e}", 1, {"unit": e.unit, "time_s": e.time,
                                                "fmi_status": e.status, "function": e.function,
                                                "message": str(e)})
        if isinstance(e, OSError):  # the results themselves: a full disk, say
            return self._master_failure(self._write_failure(e))
        return self._master_failure(f"failed: internal error at t = {_time_text(self.k * h)} s: "
                                    f"{type(e).__name__}: {e}")

    def _metrics(self, outcome: _Outcome, wall: float, stop_time: float | None) -> dict:
        """metrics.json's run metrics (the reductions of the trace are added when it is
        written)."""
        p = self.plan
        h = p.base_step
        sim_time = self.k * h if outcome.ended is None else outcome.ended["time_s"]
        metrics = {"status": outcome.status, "sim_time_s": sim_time, "wall_time_s": wall,
                   "steps": self.k, "startup_wall_time_s": self.times["startup_wall"],
                   "loop_wall_time_s": self.times["loop_wall"],
                   "process_startup_s": self.times["process_startup"],
                   "base_step_s": h, "seed": p.scenario.seed, "algorithm": p.algorithm,
                   "real_time_factor": (sim_time / wall) if wall > 0 else None,
                   "run_key": run_key(p)}
        if self.profile:
            metrics["profile"] = {k: {"set_inputs_s": v[0], "do_step_s": v[1],
                                      "get_outputs_s": v[2]} for k, v in self.profile.items()}
        # the system's labels (its navigation, say; the plan refuses the master's own keys)
        metrics.update(p.labels)
        if stop_time is not None:
            metrics["stop_time_s"] = stop_time
            metrics["stop_when"] = p.scenario.stop_when
        if outcome.failure is not None:
            metrics["failure"] = outcome.failure
        if outcome.ended is not None:
            metrics["ended_by"] = outcome.ended
        return metrics

    def _write_results(self, outcome: _Outcome, metrics: dict) -> None:
        """The trace, the reductions, the status in the log, metrics.json; what cannot be
        written is said on stderr, and a run that had succeeded then fails (``outcome`` is
        updated)."""
        p = self.plan
        try:
            if self.writer is None:  # failed before the folder existed: make it now
                self.writer = ResultsWriter(self.out, p, [])
            try:  # the trace first: a full disk shows here, and makes the status say so
                self.writer.flush()
            except OSError as e:
                if outcome.exit_code == 0:
                    failed = self._master_failure(self._write_failure(e))
                    outcome.status, outcome.exit_code = failed.status, failed.exit_code
                    metrics["status"], metrics["failure"] = failed.status, failed.failure
            metrics.update(self.writer.reductions(p.metrics))
            # the status at the level it is: a failure an error, an interruption a warning
            level = 3 if outcome.status.startswith("failed") else 1 if outcome.exit_code else 0
            self.writer.log(metrics["sim_time_s"], "master", level, "",
                            f"status: {outcome.status}")
            self.writer.write_metrics(metrics)
            self.writer.close()
        except OSError as e:  # what could not be written is said where it can be
            where = e.filename or str(self.out)
            print(f"valvesim: cannot write {where}: {e.strerror or e}; the run's status: "
                  f"{outcome.status}", file=sys.stderr)
            if self.writer is not None:
                try:
                    self.writer.close()
                except OSError:
                    pass
            outcome.exit_code = outcome.exit_code or 1

    def _python_warning(self, message, category, filename, lineno, file=None, line=None):
        """A Python warning raised in the process during the run (a unit's core, numpy):
        logged as a warning, and shown on stderr unless the run is quiet."""
        text = f"{category.__name__}: {message} ({Path(filename).name}:{lineno})"
        if self.writer is not None:
            self.writer.log(self.k * self.plan.base_step, "python", 1, "", text)
        if self.progress:
            print(f"valvesim: warning: {text}", file=sys.stderr)

    def _write_failure(self, e: OSError) -> str:
        t = _time_text(self.k * self.plan.base_step)
        return (f"failed: cannot write the results at t = {t} s: {e.strerror or e}"
                + (f": {e.filename}" if e.filename else ""))

    def _master_failure(self, status: str) -> _Outcome:
        """The outcome of a run that failed in the master, not in a unit."""
        return _Outcome(status, 1, {"unit": None, "time_s": self.k * self.plan.base_step,
                                    "fmi_status": None, "function": None, "message": status})

    def _check_interrupt(self):
        if self.interrupted:
            raise _Stop

    def _ended_by_unit(self, e: UnitEnded) -> tuple[str, dict]:
        """(status, metrics' ended_by) of a run that a unit ended (UnitEnded): the trace's
        last row is at the unit's last successful time, with its outputs there."""
        u = self.units[e.unit]
        try:
            self._read_outputs(u, e.step_start)
            if self.writer is not None and not (self.sampled_to == self.k and
                                                e.time == self.k * self.plan.base_step):
                self._sample(e.time)
        except FMIError as err:  # the rows before stay; the last one cannot be had
            self.log(f"warning: no row at t = {e.time!r} s: {err}")
        self.log(f"unit '{e.unit}' ended the simulation at t = {e.time!r} s (fmi2Terminated)")
        return (f"ended by unit '{e.unit}' at t = {_time_text(e.time)} s",
                {"unit": e.unit, "time_s": e.time, "step_start_s": e.step_start})

    def _ended_by_signal(self) -> tuple[str, int]:
        """(status, exit code) of a run ended by Ctrl-C (130) or SIGTERM (143)."""
        t = _time_text(self.k * self.plan.base_step)
        if self.interrupted == signal.SIGTERM:
            return f"terminated at t = {t} s (SIGTERM)", 143
        return f"interrupted at t = {t} s", 130

    def _write_inputs(self, u: _Unit):
        """Connections into the unit's input buffers, input modifiers, one set per type."""
        for dst, ds, src, ss in u.copies:
            dst[ds] = src[ss]
        if u.conn_mods:
            for arr, i, a, v in u.conn_mods:
                arr[i] = v if a == "override" else arr[i] + v
        for b in u.writes:
            u.inst.write(b)

    def _write_inputs_jacobi(self, u: _Unit, k: int):
        """libcosim's transfer rule: a connection carries its source's output when both of
        its ends are at a communication point (every lcm of their steps, in base steps),
        and holds it between."""
        for dst, ds, latch, src, ss, every in u.jacobi_copies:
            if k % every == 0:
                latch[:] = src[ss]
            dst[ds] = latch
        if u.conn_mods:
            for arr, i, a, v in u.conn_mods:
                arr[i] = v if a == "override" else arr[i] + v
        for b in u.writes:
            u.inst.write(b)
        for typ, (started, _) in u.seen.items():
            started[:] = u.inp[typ].values

    def _read_outputs(self, u: _Unit, t: float):
        """One get per type, output modifiers, and the finite check of the Real outputs."""
        for b in u.reads:
            u.inst.read(b)
        if u.out_mod_list:
            for arr, i, a, v in u.out_mod_list:
                arr[i] = v if a == "override" else arr[i] + v
        for vals, zeros in u.finite:
            if not math.isfinite(vals.dot(zeros)):
                self._check_finite(u, t + u.h)

    def _loop(self, bar):
        """The steps: at each, the events due, one step of the algorithm (chosen before the
        loop: :meth:`_gauss_seidel`, :meth:`_gauss_seidel_profiled` or :meth:`_jacobi`), the
        sample when due, the stop condition. Returns the stop condition's time, or None."""
        p = self.plan
        h = p.base_step
        n = p.n_steps
        every = p.scenario.record_every
        order = [self.units[u] for u in p.order]
        sample = self._sample
        if p.algorithm == "jacobi":
            step = self._jacobi(order)
        elif self.profile is not None:
            step, sample = self._gauss_seidel_profiled(order), self._sample_profiled
        else:
            step = self._gauss_seidel(order)
        events = list(p.events)
        ev_i = 0
        next_ev = events[0].step if events else n + 1
        stop_arr = stop_i = None
        if p.stop_when is not None:
            su, sv = p.stop_when
            b, stop_i = self.units[su].where(sv)
            stop_arr = b.values
        tick = 0
        for k in range(n):
            if self.interrupted:
                raise _Stop
            self.k = k
            t = k * h
            while next_ev <= k:
                self._fire(events[ev_i], t)
                ev_i += 1
                next_ev = events[ev_i].step if ev_i < len(events) else n + 1
            step(k, t)
            k1 = k + 1
            self.k = k1
            if k1 % every == 0 or k1 == n:
                sample(k1 * h)
            if stop_arr is not None and stop_arr[stop_i]:
                if k1 % every != 0 and k1 != n:
                    self._sample(k1 * h)
                self.log(f"stop condition {p.scenario.stop_when} true at t = {k1 * h!r} s")
                return k1 * h
            tick += 1
            if tick == 256:
                tick = 0
                if bar is not None:
                    bar.update(256)
        return None

    def _gauss_seidel(self, order: list):
        """step(k, t) of Gauss-Seidel: each unit due sees what its predecessors produced this
        step (inputs set, doStep, outputs got, in the step order)."""
        table, period = _schedule(order, 0)
        write, read = self._write_inputs, self._read_outputs

        def step(k: int, t: float) -> None:
            for u in (table[k % period] if table else _due(order, k, 0)):
                write(u)
                u.inst.do_step(t, u.h)
                read(u, t)
        return step

    def _gauss_seidel_profiled(self, order: list):
        """step(k, t) of Gauss-Seidel with each call timed into the profile (inputs set,
        doStep, outputs got per unit)."""
        table, period = _schedule(order, 0)
        write, read = self._write_inputs, self._read_outputs
        prof = self.profile
        for u in order:
            prof[u.name] = [0.0, 0.0, 0.0]
        prof[RECORDING] = [0.0, 0.0, 0.0]
        clock = time.perf_counter

        def step(k: int, t: float) -> None:
            for u in (table[k % period] if table else _due(order, k, 0)):
                c = prof[u.name]
                t0 = clock()
                write(u)
                t1 = clock()
                u.inst.do_step(t, u.h)
                t2 = clock()
                read(u, t)
                t3 = clock()
                c[0] += t1 - t0
                c[1] += t2 - t1
                c[2] += t3 - t2
        return step

    def _sample_profiled(self, t: float) -> None:
        """:meth:`_sample`, its time into the profile's recording row."""
        t0 = time.perf_counter()
        self._sample(t)
        self.profile[RECORDING][0] += time.perf_counter() - t0

    def _jacobi(self, order: list):
        """step(k, t) of Jacobi: every due unit's inputs from the previous step's outputs,
        then each steps; a unit's step from t to t + H gives its outputs at t + H, read
        (handed on, recorded) when its step ends in time, as libcosim does."""
        (table, period), (ending, _) = _schedule(order, 0), _schedule(order, 1)
        write, read = self._write_inputs_jacobi, self._read_outputs
        h = self.plan.base_step

        def step(k: int, t: float) -> None:
            due = table[k % period] if table else _due(order, k, 0)
            for u in due:
                write(u, k)
            for u in due:
                u.inst.do_step(t, u.h)
            for u in (ending[k % period] if ending else _due(order, k, 1)):
                read(u, t - (u.mult - 1) * h)
                for started, seen in u.seen.values():
                    seen[:] = started
                for inst, b in u.extra_reads:
                    inst.read(b)
        return step


RECORDING = "(master: recording)"  # the profile's row of the master's own recording
# the longest schedule kept as a table (in base steps): the lcm of the units' steps
MAX_PERIOD = 10000


def _schedule(order: list, offset: int) -> tuple[list | None, int]:
    """(table, period): table[k % period] is the units (in the step order) whose step
    boundary is at base step k + ``offset`` (0: the units that start a step at k; 1: those
    whose step ends at k + 1), over the units' common period; (None, period) when the period
    is longer than MAX_PERIOD steps (then :func:`_due` finds them at each step)."""
    period = math.lcm(*[u.mult for u in order]) if order else 1
    if period > MAX_PERIOD:
        return None, period
    return [_due(order, j, offset) for j in range(period)], period


def _due(order: list, k: int, offset: int) -> list:
    """The units whose step boundary is at base step k + ``offset``."""
    return [u for u in order if (k + offset) % u.mult == 0]


class _Stop(KeyboardInterrupt):
    """Raised by the master itself between FMI calls, once a signal asked the run to end."""


def _catch_sigint(master: Master):
    """During the run, Ctrl-C (and SIGTERM) only set a flag that the master checks between FMI
    calls (every base step in the loop): raised as KeyboardInterrupt inside an FMU's Python code
    it would come back as fmi2Fatal. A second Ctrl-C interrupts at once (a call that hangs).
    Returns the previous handlers."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        if master.interrupted:
            raise KeyboardInterrupt
        master.interrupted = signum
        note_interrupt()
    if interrupt_pending():
        master.interrupted = signal.SIGINT
    return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}


def _restore_sigint(previous):
    for sig, handler in (previous or {}).items():
        signal.signal(sig, handler)


def _time_text(t: float) -> str:
    """A time for people: k h rounded to 1e-9 s (4.81, not 4.8100000000000005)."""
    return repr(round(t, 9))


def process_age() -> float | None:
    """Seconds since this process started (Linux /proc, 10 ms resolution), or None."""
    try:
        with open("/proc/self/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return None


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    return tqdm(total=total, unit="step", delay=1.0, mininterval=0.5, file=sys.stderr,
                leave=False, dynamic_ncols=True)

