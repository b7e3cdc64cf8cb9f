"""Driving one FMI 2.0 or FMI 3.0 co-simulation FMU instance with preallocated buffers.

fmpy's :class:`fmpy.fmi2.FMU2Slave` (:class:`fmpy.fmi3.FMU3Slave`) loads the library and
performs the start-up calls; the hot path (set inputs, doStep, get outputs) calls the library's
functions directly with value references and values in preallocated ctypes/numpy buffers,
because fmpy's convenience wrappers build new ctypes arrays on every call (about 8 to 12 us
each, DESIGN section 8). :class:`Instance` is FMI 2.0's, :class:`Instance3` FMI 3.0's; the
master sees one interface.
"""
from __future__ import annotations

import atexit
import ctypes
import itertools
import math
import os
import shutil
import tempfile
from ctypes import (
    POINTER,
    byref,
    c_bool,
    c_char_p,
    c_double,
    c_float,
    c_int,
    c_int8,
    c_int16,
    c_int32,
    c_int64,
    c_uint,
    c_uint8,
    c_uint16,
    c_uint32,
    c_uint64,
    c_void_p,
)
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import calloc, extract, free
from fmpy.fmi1 import FMICallException
from fmpy.logging import addLoggerProxy
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import (
    FMU3Slave,
    fmi3IntermediateUpdateCallback,
    fmi3LogMessageCallback,
    fmi3ValueReference,
)

from models.framework.teardown import release_pythonfmu_state

STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
STATUS3 = ("fmi3OK", "fmi3Warning", "fmi3Discard", "fmi3Error", "fmi3Fatal")
# each call type (plan.Var.api) -> its C type and the numpy type of its buffer
CTYPE = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p,
         "Float64": c_double, "Float32": c_float, "Int8": c_int8, "UInt8": c_uint8,
         "Int16": c_int16, "UInt16": c_uint16, "Int32": c_int32, "UInt32": c_uint32,
         "Int64": c_int64, "UInt64": c_uint64}
NPTYPE = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32, "String": object,
          "Float64": np.float64, "Float32": np.float32, "Int8": np.int8, "UInt8": np.uint8,
          "Int16": np.int16, "UInt16": np.uint16, "Int32": np.int32, "UInt32": np.uint32,
          "Int64": np.int64, "UInt64": np.uint64}
FLOATS = ("Real", "Float64", "Float32")  # the types whose outputs must be finite


class FMIError(Exception):
    """An FMI call returned an error status (or an output was not finite)."""

    def __init__(self, unit: str, function: str, status: int | str, time: float, detail: str = "",
                 names=STATUS):
        self.unit, self.function, self.time = unit, function, time
        self.status = names[status] if isinstance(status, int) and 0 <= status < len(names) \
            else str(status)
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


# fmi2StatusKind (FMI 2.0, section 4.2.3): fmi2DoStepStatus 0 and fmi2PendingStatus 1 are
# asked of asynchronous steps, which valvesim does not make
LAST_SUCCESSFUL_TIME, TERMINATED = 2, 3


@dataclass
class Buffer:
    """Value references and values of one type, for one direction of one instance. FMI 3.0
    (``arrays``): an array's elements are consecutive values of one value reference, which the
    calls list once (``nvr`` value references, ``n`` values); FMI 2.0: one of each a value."""

    type: str
    names: list = field(default_factory=list)
    vrs: list = field(default_factory=list)
    arrays: bool = False

    def add(self, var, elements=None) -> int:
        """Add a variable; an FMI 3.0 array's element brings its whole array (``elements``:
        the names of all its elements), once. Returns the variable's index."""
        if var.name in self.names:
            return self.names.index(var.name)
        for name in elements if var.size > 1 else [var.name]:
            self.names.append(name)
            self.vrs.append(var.vr)
        return self.names.index(var.name)

    def freeze(self):
        self.n = len(self.vrs)
        vrs = [vr for i, vr in enumerate(self.vrs) if i == 0 or vr != self.vrs[i - 1]] \
            if self.arrays else self.vrs
        self.nvr = len(vrs)
        self.vr_array = (c_uint * self.nvr)(*vrs)
        self.index = {nm: i for i, nm in enumerate(self.names)}
        # Strings: a numpy array of str; each call goes through an array of char pointers
        self.text = self.type == "String"
        if self.text:
            self.values = np.full(self.n, "", dtype=object)
            self._bytes = []  # what the pointers of the last set point into
            self.ptr = (c_char_p * self.n)()
            self.addr = (ctypes.addressof(self.vr_array), ctypes.addressof(self.ptr))
            return self
        boolean3 = self.arrays and self.type == "Boolean"  # FMI 3.0's fmi3Boolean is a C bool
        self.values = np.zeros(self.n, dtype=np.bool_ if boolean3 else NPTYPE[self.type])
        self.ptr = self.values.ctypes.data_as(POINTER(c_bool if boolean3 else CTYPE[self.type]))
        self.addr = (ctypes.addressof(self.vr_array), self.values.ctypes.data)
        return self

    def pack(self):
        """Strings: the values into the pointer array, before a set."""
        self._bytes = [str(x).encode() for x in self.values]
        self.ptr = (c_char_p * self.n)(*self._bytes)
        self.addr = (self.addr[0], ctypes.addressof(self.ptr))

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


def _dispatch(env, _instance, status, category, message):
    target = _LOG_TARGETS.get(env or 0)
    if target is None:
        return
    try:
        target(status, (category or b"").decode("utf-8", "replace"),
               (message or b"").decode("utf-8", "replace"))
    except Exception:  # never let logging raise through C
        pass


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)


def _dispatch3(env, status, category, message):
    _dispatch(env, None, status, category, message)


def _fmi3_logger():
    return fmi3LogMessageCallback(_dispatch3)


_LOGGER3 = None  # made at the first FMI 3.0 instance (one for the process, never freed)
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
    """One instantiated FMI 2.0 FMU: start-up sequence, buffered I/O and the raw hot-path
    calls.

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

    TYPES = ("Real", "Integer", "Boolean", "String")  # its calls' types (plan.Var.api)
    ARRAYS = False  # one value a value reference
    NAMES = STATUS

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
        # fmpy's C helper formats the printf-style message before it reaches Python
        addLoggerProxy(byref(self._callbacks))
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
                           self.last_error, self.NAMES)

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


class Instance3(Instance):
    """One instantiated FMI 3.0 co-simulation FMU, behind the interface of :class:`Instance`.

    Instantiated without event mode, early return or intermediate update (a fixed-step master
    uses none of them). A step that asks to end the simulation (terminateSimulation) raises
    :class:`UnitEnded` at its last successful time; one that returns early all the same, or
    that discards, raises :class:`FMIError` saying so. Arrays move whole, one value reference
    for all their values (see :class:`Buffer`); an Enumeration moves as an Int64.
    """

    TYPES = ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
             "Int64", "UInt64", "Boolean", "String")
    ARRAYS = True
    NAMES = STATUS3

    def __init__(self, name: str, fmu_path: Path, md, log, unzip_root: Path | None = None):
        global _LOGGER3
        self.name = name
        self.md = md
        self._log = log
        self.unzip_dir = _extracted(Path(fmu_path), unzip_root)
        self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.last_error = ""  # what the FMU logs while instantiating, for the failure
        self._env = next(_ENV_IDS)
        _LOG_TARGETS[self._env] = self._on_log
        if _LOGGER3 is None:
            _LOGGER3 = _fmi3_logger()
        self._no_update = fmi3IntermediateUpdateCallback()
        resources = os.path.join(self.unzip_dir, "resources") + os.path.sep
        self.c = self.fmu.fmi3InstantiateCoSimulation(
            name.encode(), md.guid.encode(), resources.encode(), False, True, False, False,
            (fmi3ValueReference * 0)(), 0, c_void_p(self._env), _LOGGER3, self._no_update)
        if not self.c:
            _LOG_TARGETS.pop(self._env, None)
            raise FMIError(name, "fmi3InstantiateCoSimulation", "failed", 0.0,
                           self.last_error, STATUS3)
        self.fmu.component = self.c
        dll = self.fmu.dll
        self._set = {t: getattr(dll, f"fmi3Set{t}") for t in self.TYPES}
        self._get = {t: getattr(dll, f"fmi3Get{t}") for t in self.TYPES}
        # the hot path's own prototypes on the same library: addresses as plain integers (the
        # typed pointers fmpy declares cost about 0.5 us a call more, measured)
        lean = ctypes.CDLL(dll._name)
        self._hot_set, self._hot_get = {}, {}
        for t in self.TYPES:
            for table, name in ((self._hot_set, f"fmi3Set{t}"), (self._hot_get, f"fmi3Get{t}")):
                f = getattr(lean, name)
                f.argtypes = [c_void_p, c_void_p, ctypes.c_size_t, c_void_p, ctypes.c_size_t]
                f.restype = c_int
                table[t] = f
        self._do_step = lean.fmi3DoStep
        self._do_step.argtypes = [c_void_p, c_double, c_double, c_bool, c_void_p, c_void_p,
                                  c_void_p, c_void_p]
        self._do_step.restype = c_int
        # eventHandlingNeeded, terminateSimulation and earlyReturn: three bytes of one word,
        # so that the hot path reads one value to know that neither of the last two is set
        self._flags = ctypes.c_uint32(0)
        base = ctypes.addressof(self._flags)
        ctypes.memset(base + 1, 1, 2)
        self._ended_or_early = self._flags.value
        self._flags.value = 0
        self._last = c_double(0.0)
        self._step_out = (base, base + 1, base + 2, ctypes.addressof(self._last))
        self.time = 0.0
        self.worst = 0
        self.freed = False
        self._start = self._stop = None

    def setup(self, start_time: float, stop_time: float | None):
        """FMI 3.0 has no setup call: the times go into fmi3EnterInitializationMode."""
        self.time, self._start, self._stop = start_time, start_time, stop_time

    def enter_init(self):
        stop = self._stop
        self.check("fmi3EnterInitializationMode", self.fmu.dll.fmi3EnterInitializationMode(
            self.c, False, c_double(0.0), c_double(self._start or 0.0), stop is not None,
            c_double(stop if stop is not None else 0.0)))

    def exit_init(self):
        self.check("fmi3ExitInitializationMode", self.fmu.dll.fmi3ExitInitializationMode(self.c))

    def set_values(self, typ: str, vrs: list, values: list, what: str = "set"):
        if not vrs:
            return
        n = len(values)
        unique = [vr for i, vr in enumerate(vrs) if i == 0 or vr != vrs[i - 1]]
        vra = (c_uint * len(unique))(*unique)
        if typ == "String":
            va = (c_char_p * n)(*[str(v).encode() for v in values])
        elif typ == "Boolean":
            va = (c_bool * n)(*[bool(v) for v in values])
        else:
            conv = float if typ in FLOATS else int
            va = (CTYPE[typ] * n)(*[conv(v) for v in values])
        self.check(f"fmi3Set{typ} ({what})", self._set[typ](self.c, vra, len(unique), va, n))

    def get_values(self, typ: str, vrs: list) -> list:
        if not vrs:
            return []
        n = len(vrs)
        unique = [vr for i, vr in enumerate(vrs) if i == 0 or vr != vrs[i - 1]]
        vra = (c_uint * len(unique))(*unique)
        va = ((c_bool if typ == "Boolean" else CTYPE[typ]) * n)()
        self.check(f"fmi3Get{typ}", self._get[typ](self.c, vra, len(unique), va, n))
        return [v.decode() for v in va] if typ == "String" else list(va)

    # ------------------------------------------------------------------ hot path
    def write(self, buf: Buffer):
        if buf.n:
            if buf.text:
                buf.pack()
            vrs, values = buf.addr
            s = self._hot_set[buf.type](self.c, vrs, buf.nvr, values, buf.n)
            if s > 1:
                self.check(f"fmi3Set{buf.type}", s)

    def read(self, buf: Buffer):
        if buf.n:
            vrs, values = buf.addr
            s = self._hot_get[buf.type](self.c, vrs, buf.nvr, values, buf.n)
            if s > 1:
                self.check(f"fmi3Get{buf.type}", s)
            if buf.text:
                buf.unpack()

    def do_step(self, t: float, h: float):
        self.time = t
        a, b, c, d = self._step_out
        s = self._do_step(self.c, t, h, True, a, b, c, d)
        if s > 1 or self._flags.value & self._ended_or_early:
            self._after_step(s, t, h)

    def _flag(self, k: int) -> bool:
        """Byte ``k`` of the step's flags (1: terminateSimulation, 2: earlyReturn)."""
        return ctypes.string_at(ctypes.addressof(self._flags) + k, 1) != b"\0"

    def _after_step(self, s: int, t: float, h: float):
        """What a step that did not simply end at t + h means."""
        ended, early = self._flag(1), self._flag(2)
        last = self._last.value if math.isfinite(self._last.value) else t
        if s > 1:
            if s == 2:
                self.worst = max(self.worst, 2)
                detail = (f"the step from t = {t!r} s by {h!r} s stopped short: it computed only "
                          f"up to t = {last!r} s (lastSuccessfulTime)" +
                          (" and asked to end the simulation" if ended else "") +
                          "; a fixed-step master cannot repeat the step with a smaller one")
                if self.last_error:
                    detail += f" (its log: {self.last_error})"
                raise FMIError(self.name, "fmi3DoStep", 2, t, detail, STATUS3)
            self.check("fmi3DoStep", s, t)
        if ended:  # terminateSimulation: at the early return, else the step's end
            raise UnitEnded(self.name, last if early else t + h, t)
        self.worst = max(self.worst, 3)
        raise FMIError(self.name, "fmi3DoStep", "fmi3OK with earlyReturn", t,
                       f"it returned early, at t = {last!r} s (lastSuccessfulTime), from the "
                       f"step of {h!r} s, although valvesim instantiates it with "
                       "earlyReturnAllowed false: a fixed-step master cannot go on from "
                       "there", STATUS3)

    def close(self):
        """fmi3Terminate and fmi3FreeInstance after a good run; only free after fmi3Error;
        after fmi3Fatal no further call (FMI 3.0, section 2.3.1)."""
        if self.freed:
            return
        self.freed = True
        dll = self.fmu.dll
        try:
            if self.worst < 3:
                dll.fmi3Terminate(self.c)
        finally:
            try:
                if self.worst < 4:
                    dll.fmi3FreeInstance(self.c)
            finally:
                _LOG_TARGETS.pop(self._env, None)


def instance_for(md):
    """The Instance class for an FMU's model description (FMI 2.0 or 3.0)."""
    return Instance3 if str(md.fmiVersion).startswith("3") else Instance
