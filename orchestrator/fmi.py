"""Driving one FMI 2.0 co-simulation FMU instance with preallocated buffers.

fmpy's :class:`fmpy.fmi2.FMU2Slave` loads the library and performs the start-up calls; the hot
path (set inputs, doStep, get outputs) calls the library's functions directly with value
references and values in preallocated ctypes/numpy buffers, because fmpy's convenience
wrappers build new ctypes arrays on every call (about 8 to 12 us each, DESIGN section 8).
"""
from __future__ import annotations

import atexit
import itertools
import math
import os
import shutil
import tempfile
from ctypes import POINTER, byref, c_char_p, c_double, c_int, c_uint
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE)
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException

from models.framework.teardown import release_pythonfmu_state

STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
CTYPE = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p}
NPTYPE = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32, "String": object}


class FMIError(Exception):
    """An FMI call returned an error status (or an output was not finite)."""

    def __init__(self, unit: str, function: str, status: int | str, time: float, detail: str = ""):
        self.unit, self.function, self.time = unit, function, time
        self.status = STATUS[status] if isinstance(status, int) and 0 <= status < 6 else str(status)
        msg = f"unit '{unit}' returned {self.status} from {function} at t = {time!r} s"
        if detail:
            msg += f": {detail}"
        super().__init__(msg)


class UnitEnded(Exception):
    """A unit ended the simulation itself: fmi2DoStep returned fmi2Discard and
    fmi2GetBooleanStatus(fmi2Terminated) is true (FMI 2.0, section 4.2.3). ``time`` is its
    last successful time (fmi2LastSuccessfulTime), where its outputs are."""

    def __init__(self, unit: str, time: float, step_start: float):
        self.unit, self.time, self.step_start = unit, time, step_start
        super().__init__(f"unit '{unit}' ended the simulation at t = {time!r} s")


# fmi2StatusKind (FMI 2.0, section 4.2.3)
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = 0, 1, 2, 3


@dataclass
class Buffer:
    """Value references and values of one type, for one direction of one instance."""

    type: str
    names: list = field(default_factory=list)
    vrs: list = field(default_factory=list)

    def freeze(self):
        self.n = len(self.vrs)
        self.vr_array = (c_uint * self.n)(*self.vrs)
        self.index = {nm: i for i, nm in enumerate(self.names)}
        # Strings: a numpy array of str; each call goes through an array of char pointers
        self.text = self.type == "String"
        if self.text:
            self.values = np.full(self.n, "", dtype=object)
            self._bytes = []  # what the pointers of the last set point into
            self.ptr = (c_char_p * self.n)()
            return self
        self.values = np.zeros(self.n, dtype=NPTYPE[self.type])
        self.ptr = self.values.ctypes.data_as(POINTER(CTYPE[self.type]))
        return self

    def pack(self):
        """Strings: the values into the pointer array, before a set."""
        self._bytes = [str(x).encode() for x in self.values]
        self.ptr = (c_char_p * self.n)(*self._bytes)

    def unpack(self):
        """Strings: the pointer array after a get into the values (copied at once: an FMU's
        strings are valid only until the next call into it)."""
        self.values[:] = [b.decode("utf-8", "replace") if b else "" for b in self.ptr]


# fmpy's logger proxy (fmpy/logging, which formats the printf-style message) keeps ONE
# process-wide pointer to the Python logger it forwards to. So there is one logger callback for
# the whole process, never freed, and it dispatches by componentEnvironment to the instance that
# registered it. (A callback per instance left that pointer dangling once its instance was
# collected: the process crashed at the next FMU message, seen here.)
_LOG_TARGETS: dict = {}
_ENV_IDS = itertools.count(1)


def _dispatch(env, instance, status, category, message):
    target = _LOG_TARGETS.get(env or 0)
    if target is None:
        return
    try:
        target(status, (category or b"").decode("utf-8", "replace"),
               (message or b"").decode("utf-8", "replace"))
    except Exception:  # never let logging raise through C
        pass


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)
_CALLOC = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


# Each FMU file is extracted once per process: instances of one FMU share one extraction and
# one loaded library (pythonfmu's library cannot be unloaded anyway: its STB_GNU_UNIQUE symbols
# make it NODELETE), and pythonfmu rereads its resources at every instantiation, so extractions
# are removed only at exit.
_EXTRACTED: dict = {}


def _extracted(fmu_path: Path, root=None) -> str:
    st = os.stat(fmu_path)
    key = (str(Path(fmu_path).resolve()), st.st_size, st.st_mtime_ns)
    d = _EXTRACTED.get(key)
    if d is None:
        d = _EXTRACTED[key] = str(extract(str(fmu_path), unzipdir=tempfile.mkdtemp(
            prefix=f"valvesim_{Path(fmu_path).stem}_", dir=root)))
    return d


@atexit.register
def _remove_extractions():
    for d in _EXTRACTED.values():
        shutil.rmtree(d, ignore_errors=True)


# pythonfmu's libraries must release their state before the process exits: see
# models.framework.teardown (each of our FMUs also registers this in Python hosts; here it
# covers any pythonfmu FMU, ours or not, loaded by this process)
atexit.register(release_pythonfmu_state)


class Instance:
    """One instantiated FMU: start-up sequence, buffered I/O and the raw hot-path calls.

    Parameters
    ----------
    name : str
        Instance name (the unit's name in the system).
    fmu_path : Path
        The ``.fmu`` file.
    md : fmpy ModelDescription
        Its model description, already read.
    log : callable(unit, status, category, message)
        Receives every message the FMU logs.
    """

    def __init__(self, name: str, fmu_path: Path, md, log, unzip_root: Path | None = None):
        self.name = name
        self.md = md
        self._log = log
        self.unzip_dir = _extracted(Path(fmu_path), unzip_root)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self._env = next(_ENV_IDS)
        _LOG_TARGETS[self._env] = self._on_log
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _LOGGER
        self._callbacks.allocateMemory = _CALLOC
        self._callbacks.freeMemory = _FREE
        self._callbacks.componentEnvironment = self._env
        try:  # fmpy's C helper formats the printf-style message before it reaches Python
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(self._callbacks))
        except Exception:  # pragma: no cover - the helper ships with fmpy's wheels
            pass
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.c = self.fmu.component
        dll = self.fmu.dll
        self._set = {"Real": dll.fmi2SetReal, "Integer": dll.fmi2SetInteger,
                     "Boolean": dll.fmi2SetBoolean, "String": dll.fmi2SetString}
        self._get = {"Real": dll.fmi2GetReal, "Integer": dll.fmi2GetInteger,
                     "Boolean": dll.fmi2GetBoolean, "String": dll.fmi2GetString}
        self._do_step = dll.fmi2DoStep
        self.time = 0.0
        self.worst = 0  # the worst status any call returned
        self.freed = False
        self.last_error = ""  # the gist of the last error the FMU logged, for the failure

    def _on_log(self, status, category, message):
        if status >= 2:  # fmi2Discard and worse: keep the exception's last line, say
            lines = [ln.strip() for ln in message.splitlines() if ln.strip()]
            generic = message.startswith("Fatal py exception encountered")  # pythonfmu's echo
            if lines and not (generic and self.last_error):
                self.last_error = lines[-1]
        self._log(self.name, status, category, message)

    # ------------------------------------------------------------------ checked calls
    def check(self, function: str, status: int, time: float | None = None):
        if status > 1:
            self.worst = max(self.worst, status)
            raise FMIError(self.name, function, status, self.time if time is None else time,
                           self.last_error)

    def _call(self, function: str, call):
        """A start-up or teardown call through fmpy, its status checked (fmpy raises its own
        exception on errors: it becomes an FMIError naming this unit)."""
        try:
            status = call()
        except FMICallException as e:
            status = e.status
        self.check(function, status)

    def setup(self, start_time: float, stop_time: float | None):
        self.time = start_time
        self._call("fmi2SetupExperiment",
                   lambda: self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time))

    def set_values(self, typ: str, vrs: list, values: list, what: str = "set"):
        if not vrs:
            return
        n = len(vrs)
        vra = (c_uint * n)(*vrs)
        if typ == "Real":
            va = (c_double * n)(*[float(v) for v in values])
        elif typ == "String":
            va = (c_char_p * n)(*[str(v).encode() for v in values])
        else:
            va = (c_int * n)(*[int(v) for v in values])
        self.check(f"fmi2Set{typ} ({what})", self._set[typ](self.c, vra, n, va))

    def get_values(self, typ: str, vrs: list) -> list:
        if not vrs:
            return []
        n = len(vrs)
        vra = (c_uint * n)(*vrs)
        va = ((c_char_p if typ == "String" else CTYPE[typ]) * n)()
        self.check(f"fmi2Get{typ}", self._get[typ](self.c, vra, n, va))
        return [v.decode() for v in va] if typ == "String" else list(va)

    def enter_init(self):
        self._call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)

    def exit_init(self):
        self._call("fmi2ExitInitializationMode", self.fmu.exitInitializationMode)

    # ------------------------------------------------------------------ hot path
    def write(self, buf: Buffer):
        """Send a whole input buffer (one call)."""
        if buf.n:
            if buf.text:
                buf.pack()
            s = self._set[buf.type](self.c, buf.vr_array, buf.n, buf.ptr)
            if s > 1:
                self.check(f"fmi2Set{buf.type}", s)

    def read(self, buf: Buffer):
        """Fill a whole output buffer (one call)."""
        if buf.n:
            s = self._get[buf.type](self.c, buf.vr_array, buf.n, buf.ptr)
            if s > 1:
                self.check(f"fmi2Get{buf.type}", s)
            if buf.text:
                buf.unpack()

    def do_step(self, t: float, h: float):
        self.time = t
        s = self._do_step(self.c, t, h, 1)
        if s > 1:
            if s == 2:
                self._discarded(t, h)
            self.check("fmi2DoStep", s, t)

    def _discarded(self, t: float, h: float):
        """fmi2DoStep returned fmi2Discard: the unit ended the simulation (UnitEnded), or it
        stopped short of the step's end, which a fixed-step master cannot repair (FMIError
        that says how far it got)."""
        dll = self.fmu.dll
        ended, reached = c_int(0), c_double(math.nan)
        asked = dll.fmi2GetBooleanStatus(self.c, TERMINATED, byref(ended))
        got = dll.fmi2GetRealStatus(self.c, LAST_SUCCESSFUL_TIME, byref(reached))
        last = reached.value if got == 0 and math.isfinite(reached.value) else None
        if asked == 0 and ended.value:
            raise UnitEnded(self.name, t if last is None else last, t)
        self.worst = max(self.worst, 2)
        where = f"it computed only up to t = {last!r} s (fmi2LastSuccessfulTime)" \
            if last is not None else "it gives no fmi2LastSuccessfulTime"
        said = "and did not end the simulation (fmi2Terminated false)" if asked == 0 else \
            "and gives no fmi2Terminated status"
        detail = f"the step from t = {t!r} s by {h!r} s stopped short: {where} {said}; a " \
            "fixed-step master cannot repeat the step with a smaller one"
        if self.last_error:
            detail += f" (its log: {self.last_error})"
        raise FMIError(self.name, "fmi2DoStep", 2, t, detail)

    # ------------------------------------------------------------------ teardown
    def close(self):
        """Terminate and free after a good run; only free after fmi2Error; after fmi2Fatal
        make no further call (FMI 2.0, section 2.1.3)."""
        if self.freed:
            return
        self.freed = True
        try:
            if self.worst < 3:
                self._call("fmi2Terminate", self.fmu.terminate)
        except FMIError:
            pass
        finally:
            try:
                if self.worst < 4:  # the instance only: the library stays loaded
                    self.fmu.fmi2FreeInstance(self.c)
            finally:
                _LOG_TARGETS.pop(self._env, None)


