"""The one generic pythonfmu slave that runs any unit's core behind FMI 2.0.

This module is the only place where a unit meets FMI. It is packaged into every FMU (under a
package name unique to the build, see ``build.py``) and imports nothing of valvesim by absolute
name, so the FMU runs where valvesim is not installed.

Values live in preallocated buffers indexed by value reference: one float64 array for Real
variables, one list for Integer and Boolean ones. ``get_real``/``set_real`` move whole batches
(pythonfmu's default per-variable getters cost about 1 us each), and vector ports reach the core
as read-only numpy views of the buffer, without copies.
"""
from __future__ import annotations

import json
import math
import os
import time
import traceback

import numpy as np
from pythonfmu import Fmi2Slave as _PythonFmuSlave
from pythonfmu.enums import Fmi2Status

from .ports import UnitSpec
from .shipped import instance_resources
from .teardown import register_in_python_host


_CONVERT = {"Integer": int, "Boolean": bool, "String": str}


def snap_step(h: float) -> float:
    """The step size a master meant: libcosim passes each step as the difference of two
    double time points (0.07 - 0.06 is 5 ulps off 0.01; the error grows with the time, an ulp
    of it). A step within 1e-9 (relative) of a decimal of at most 6 significant digits (0.01,
    0.05, 0.25: how steps are chosen) is that decimal, so that the same run in two masters is
    the same to the bit. Any other step (1/3 s) is used as given."""
    if h <= 0.0 or not math.isfinite(h):
        return h
    for digits in range(1, 7):
        nominal = float(f"{h:.{digits}g}")
        if abs(nominal - h) <= 1e-9 * nominal:
            return nominal
    return h


class UnitSlave(_PythonFmuSlave):
    """pythonfmu slave for a :class:`UnitSpec`; subclasses set the class attribute ``unit``."""

    unit: UnitSpec = None  # set by the generated entry module

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._step_in = self._step_snapped = None  # the last step size given, and snapped
        register_in_python_host()  # pythonfmu's state released before exit (see teardown.py)
        spec = self.unit
        self.modelName = spec.name
        self.description = spec.description
        scalars = list(spec.scalars())
        reals = [s for s in scalars if s.port.type == "Real"]
        others = [s for s in scalars if s.port.type != "Real"]
        # position of each vr in its buffer, and its kind
        self._pos = {}
        self._kind = {}
        for i, s in enumerate(reals):
            self._pos[s.vr] = i
            self._kind[s.vr] = s.port.causality
        for i, s in enumerate(others):
            self._pos[s.vr] = i
            self._kind[s.vr] = s.port.causality
        self._type = {s.vr: s.port.type for s in scalars}
        self._tunable = {s.vr for s in scalars if s.port.tunable}
        self._r = np.array([float(s.default) for s in reals], dtype=float)
        self._o = [_CONVERT[s.port.type](s.default) for s in others]
        # per port: (name, type, first position, size)
        first = {}
        for s in scalars:
            first.setdefault(s.port.name, self._pos[s.vr])
        self._ports = {p.name: (p, first[p.name]) for p in spec.ports}
        self._inputs = {}
        self._scalar_inputs = []
        for p in spec.ports_of("input"):
            a = first[p.name]
            if p.type == "Real" and p.size > 1:
                view = self._r[a:a + p.size]
                view.flags.writeable = False
                self._inputs[p.name] = view
            else:
                self._scalar_inputs.append((p.name, p.type, a, p.size))
        self._params = {}
        self._core = None
        self._tuned = False
        self._initialized = False
        # VALVESIM_PROFILE=FILE: the core's own time in doStep, one JSON line at fmi2Terminate
        self._profile = os.environ.get("VALVESIM_PROFILE") or None
        self._core_s, self._core_steps = 0.0, 0

    # ---------------------------------------------------------------- helpers
    def _value(self, name):
        port, a = self._ports[name]
        if port.type == "Real":
            if port.size == 1:
                return float(self._r[a])
            return self._r[a:a + port.size].copy()
        vals = self._o[a:a + port.size]
        return vals[0] if port.size == 1 else list(vals)

    def _read_inputs(self):
        d = self._inputs
        r = self._r
        o = self._o
        for name, typ, a, size in self._scalar_inputs:
            if typ == "Real":
                d[name] = r.item(a)
            elif size == 1:
                d[name] = o[a]
            else:
                d[name] = tuple(o[a:a + size])
        return d

    def _write(self, outputs):
        r = self._r
        for name, value in outputs.items():
            try:
                port, a = self._ports[name]
            except KeyError:
                raise KeyError(f"unit {self.unit.name}: core returned unknown output {name!r}")
            if port.causality not in ("output", "local"):
                raise KeyError(f"unit {self.unit.name}: core returned {name!r}, which is a "
                               f"{port.causality}, not an output or local")
            if port.type == "Real":
                if port.size == 1:
                    r[a] = value
                else:
                    r[a:a + port.size] = value
            elif port.size == 1:
                self._o[a] = int(value) if port.type == "Integer" else bool(value)
            else:
                conv = int if port.type == "Integer" else bool
                self._o[a:a + port.size] = [conv(v) for v in value]

    def _package_root(self):
        """This instance's copy of the unit's package, ``<resources>/<package>`` (its
        fmuResourceLocation), or None when pythonfmu gave no resources."""
        if not self.resources:
            return None
        return os.path.join(self.resources, __package__.split(".")[0])

    def _fail(self, what):
        self.log(f"{self.unit.name}: {what}:\n{traceback.format_exc()}", Fmi2Status.error)

    # ---------------------------------------------------------------- FMI
    def exit_initialization_mode(self):
        spec = self.unit
        try:
            self._params = {p.name: self._value(p.name) for p in spec.ports_of("parameter")}
            with instance_resources(self._package_root()):  # shipped files: this instance's
                self._core = spec.core(self._params)
                start = {p.name: self._value(p.name)
                         for p in spec.ports if p.causality in ("output", "local")}
                self._write(self._core.reset(start, dict(self._read_inputs())))
            self._initialized = True
        except Exception:
            self._fail("initialisation failed")
            raise

    def do_step(self, current_time, step_size):
        if not self._initialized:
            self.log(f"{self.unit.name}: doStep before initialisation", Fmi2Status.error)
            return False
        if step_size != self._step_in:  # a master's steps repeat: snap each new one once
            self._step_in, self._step_snapped = step_size, snap_step(step_size)
        step_size = self._step_snapped
        try:
            if self._tuned:
                for p in self.unit.ports_of("parameter"):
                    self._params[p.name] = self._value(p.name)
                tune = getattr(self._core, "tune", None)
                if tune is not None:
                    tune(self._params)
                self._tuned = False
            if self._profile is None:
                self._write(self._core.step(current_time, step_size, self._read_inputs()))
            else:
                inputs = self._read_inputs()
                t0 = time.perf_counter()
                out = self._core.step(current_time, step_size, inputs)
                self._core_s += time.perf_counter() - t0
                self._core_steps += 1
                self._write(out)
        except Exception:
            self._fail(f"step at t={current_time!r} failed")
            raise
        return True

    def terminate(self):
        if self._profile is not None:
            try:
                with open(self._profile, "a") as f:
                    f.write(json.dumps({"unit": self.unit.name, "instance": self.instance_name,
                                        "core_s": self._core_s,
                                        "steps": self._core_steps}) + "\n")
            except OSError:
                pass
        return super().terminate()

    def _check_settable(self, vr, typ):
        kind = self._kind.get(vr)
        if kind is None or self._type[vr] != typ:
            raise TypeError(f"{self.unit.name}: value reference {vr} is not a {typ} variable")
        if self._initialized and kind != "input":
            if vr in self._tunable:
                self._tuned = True
                return
            raise ValueError(f"{self.unit.name}: value reference {vr} ({kind}) cannot be set "
                             "after initialisation; allowed: inputs and tunable parameters")

    def get_real(self, vrs):
        rl = self._r.tolist()
        pos = self._pos
        try:
            return [rl[pos[vr]] for vr in vrs]
        except KeyError:
            bad = [vr for vr in vrs if vr not in pos]
            raise KeyError(f"{self.unit.name}: unknown value references {bad}")

    def set_real(self, vrs, values):
        r = self._r
        pos = self._pos
        kind = self._kind
        for vr, v in zip(vrs, values):
            if kind.get(vr) != "input" or not self._initialized:
                self._check_settable(vr, "Real")
            r[pos[vr]] = v

    def _get_other(self, vrs, typ):
        out = []
        for vr in vrs:
            if self._type.get(vr) != typ:
                raise TypeError(f"{self.unit.name}: value reference {vr} is not a {typ} variable")
            out.append(self._o[self._pos[vr]])
        return out

    def _set_other(self, vrs, values, typ):
        conv = _CONVERT[typ]
        for vr, v in zip(vrs, values):
            self._check_settable(vr, typ)
            self._o[self._pos[vr]] = conv(v)

    def get_integer(self, vrs):
        return self._get_other(vrs, "Integer")

    def get_boolean(self, vrs):
        return self._get_other(vrs, "Boolean")

    def set_integer(self, vrs, values):
        self._set_other(vrs, values, "Integer")

    def set_boolean(self, vrs, values):
        self._set_other(vrs, values, "Boolean")

    def get_string(self, vrs):
        return self._get_other(vrs, "String")

    def set_string(self, vrs, values):
        self._set_other(vrs, values, "String")
