"""Resolve and check a scenario against its FMUs, and plan the run.

resolve: built-in names to files (building units whose sources changed), model descriptions
read; check: every variable named in the files exists and can be used as it is used, sizes
match, unit steps are multiples of the base step, no algebraic loop; plan: the step order, the
connections as copies between preallocated buffers, the events as step indices.
"""
from __future__ import annotations

import hashlib
import os
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from .config import (ScenarioConfig, SystemConfig, builtin_names, find_system, load_system,
                     SYSTEMS_DIR)
from .physical_units import same_unit
from .errors import Problems, close_matches, cut, os_error_text

_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<i>\d+)\]$")
REDUCTIONS = ("final", "initial", "min", "max", "mean", "rms", "max_abs", "integral")
# reductions with a threshold argument: FN(unit.var, number)
THRESHOLD_REDUCTIONS = ("recovery_time",)
_METRIC = re.compile(r"^\s*(?P<fn>\w+)\(\s*(?P<sig>[^()\s,]+)\s*"
                     r"(?:,\s*(?P<arg>[-+0-9.eE]+)\s*)?\)\s*$")


@dataclass
class Var:
    """One scalar variable of one FMU."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    initial: str | None
    start: object
    unit: str
    description: str
    min: float | int | None = None
    max: float | int | None = None
    file: bool = False  # a String naming a file (declared type valvesim.File)
    items: dict | None = None  # an Enumeration's items: name -> value
    enum_type: str = ""  # an Enumeration's declared type
    api: str = ""  # the FMI calls that move its values: fmi2Get/Set<api>, fmi3Get/Set<api>
    fmi_type: str = ""  # the type as its modelDescription names it (Float64, Int8, ...)
    size: int = 1  # the values its value reference holds (an FMI 3.0 array's, else 1)
    array: str = ""  # an FMI 3.0 array's element: the array's name

    def __post_init__(self):
        self.api = self.api or API_TYPE.get(self.type, self.type)
        self.fmi_type = self.fmi_type or self.type


# the FMI 2.0 calls that carry each type (an Enumeration moves as an Integer, FMI 2.0 section
# 2.2.7); globs in [record] match the numeric ones, a String is recorded by its exact name
API_TYPE = {"Enumeration": "Integer"}
NUMERIC = ("Real", "Integer", "Boolean", "Enumeration")
# FMI 3.0: each type -> (valvesim's type, the calls that move it); an Enumeration moves as an
# Int64 (FMI 3.0, section 2.4.7.5). Binary and Clock variables are not supported (said by name).
FMI3_TYPES = {"Float64": ("Real", "Float64"), "Float32": ("Real", "Float32"),
              **{t: ("Integer", t) for t in ("Int8", "UInt8", "Int16", "UInt16", "Int32",
                                             "UInt32", "Int64", "UInt64")},
              "Boolean": ("Boolean", "Boolean"), "String": ("String", "String"),
              "Enumeration": ("Enumeration", "Int64")}
SUPPORTED_TEXT = ("FMI 2.0 Real, Integer, Boolean, String and Enumeration; FMI 3.0 Float64, "
                  "Float32, Int8 to UInt64, Boolean, String and Enumeration, arrays of fixed "
                  "size among them")
# the values an Integer's calls carry (fmi2Integer is a C int)
INT_RANGES = {"Integer": (-2 ** 31, 2 ** 31 - 1), "Int8": (-2 ** 7, 2 ** 7 - 1),
              "UInt8": (0, 2 ** 8 - 1), "Int16": (-2 ** 15, 2 ** 15 - 1),
              "UInt16": (0, 2 ** 16 - 1), "Int32": (-2 ** 31, 2 ** 31 - 1),
              "UInt32": (0, 2 ** 32 - 1), "Int64": (-2 ** 63, 2 ** 63 - 1),
              "UInt64": (0, 2 ** 64 - 1)}
FILE_TYPE = "valvesim.File"  # models.framework.build's declared type of a file name
# fmi2Integer is a C int
INT_MIN, INT_MAX = -2 ** 31, 2 ** 31 - 1
# more base steps than this and k * base_step no longer counts every step exactly
MAX_STEPS = 2 ** 53
# the smallest positive double: a "min" of it means "> 0" (FMI's ranges are inclusive)
_POSITIVE = 5e-324


_FLOAT_BITS = {"Real": 64, "Float64": 64, "Float32": 32}


def _holds(dst_api: str, src_api: str) -> bool:
    """Whether every value the calls of ``src_api`` carry fits those of ``dst_api`` (Real is
    Float64, an FMI 2.0 Integer an Int32)."""
    if src_api in INT_RANGES and dst_api in INT_RANGES:
        (a, b), (c, d) = INT_RANGES[src_api], INT_RANGES[dst_api]
        return c <= a and b <= d
    if src_api in _FLOAT_BITS and dst_api in _FLOAT_BITS:
        return _FLOAT_BITS[src_api] <= _FLOAT_BITS[dst_api]
    return True  # Boolean, String: one kind each; Enumerations: their items are compared


def _dimension(d, by_vr) -> int | None:
    """An FMI 3.0 array dimension's size: its start, or its structural parameter's start (a
    fixed or constant one); None for a size that can change at run time."""
    if getattr(d, "start", None) is not None:
        return int(d.start)
    p = by_vr.get(getattr(d, "valueReference", None))
    if p is None or p.start is None or p.variability not in ("fixed", "constant"):
        return None
    return int(p.start)


def _array_start(start, n: int) -> list:
    """An FMI 3.0 array's start (space-separated values, or one for every element) per
    element; None for each when it has none."""
    if start is None:
        return [None] * n
    parts = start.split() if isinstance(start, str) else list(start)
    if len(parts) == 1:
        parts = parts * n
    return (parts + [None] * n)[:n]


def _bound(v, attr: str, typ: str):
    """The variable's min or max (its own, else its declared type's), as a number or None."""
    raw = getattr(v, attr, None)
    if raw is None and v.declaredType is not None:
        raw = getattr(v.declaredType, attr, None)
    if raw is None:
        return None
    try:
        return int(raw) if typ == "Integer" else float(raw)
    except (TypeError, ValueError):
        return None


class UnitVars:
    """The variables of one FMU, with structured vectors ``x[1]..x[n]`` grouped as ``x``."""

    def __init__(self, md):
        self.md = md
        self.version = 3 if str(md.fmiVersion).startswith("3") else 2
        self.scalars: dict[str, Var] = {}
        self.unsupported: dict[str, str] = {}  # name -> its type (Binary, Clock)
        self.elements: dict[str, list[str]] = {}  # an FMI 3.0 array -> its elements' names
        by_vr = {v.valueReference: v for v in md.modelVariables} if self.version == 3 else {}
        for v in md.modelVariables:
            if self.version == 3:
                if v.type not in FMI3_TYPES:
                    self.unsupported[v.name] = v.type
                    continue
                typ, api = FMI3_TYPES[v.type]
            elif v.type in ("Real", "Integer", "Boolean", "String", "Enumeration"):
                typ, api = v.type, API_TYPE.get(v.type, v.type)
            else:
                continue
            if v.causality == "independent":
                continue  # time: the master's own
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None and
                              getattr(v.declaredType, "unit", None) else "")
            items, enum_type = None, ""
            if v.type == "Enumeration":
                enum_type = getattr(v.declaredType, "name", "") or ""
                items = {it.name: int(it.value)
                         for it in getattr(v.declaredType, "items", None) or ()}
            lo, hi = _bound(v, "min", typ), _bound(v, "max", typ)
            fixed = (getattr(v.declaredType, "name", None) == FILE_TYPE, items, enum_type,
                     api, v.type)
            dims = getattr(v, "dimensions", None) or []
            if not dims:
                self.scalars[v.name] = Var(v.name, v.valueReference, typ, v.causality,
                                           v.variability, v.initial, v.start, unit or "",
                                           v.description or "", lo, hi, *fixed)
                continue
            shape = [_dimension(d, by_vr) for d in dims]
            if any(n is None for n in shape):
                self.unsupported[v.name] = f"{v.type} array sized at run time"
                continue
            n = int(np.prod(shape))
            starts = _array_start(v.start, n)
            names = [f"{v.name}[{','.join(str(i + 1) for i in idx)}]"
                     for idx in np.ndindex(*shape)]
            self.elements[v.name] = names
            for k, name in enumerate(names):
                self.scalars[name] = Var(name, v.valueReference, typ, v.causality,
                                         v.variability, v.initial, starts[k], unit or "",
                                         v.description or "", lo, hi, *fixed, n, v.name)
        groups: dict[str, dict[int, str]] = {}
        for n in self.scalars:
            m = _ELEMENT.match(n)
            if m:
                groups.setdefault(m["base"], {})[int(m["i"])] = n
        self.vectors = {b: [g[i] for i in range(1, len(g) + 1)] for b, g in groups.items()
                        if sorted(g) == list(range(1, len(g) + 1)) and b not in self.scalars}
        inputs = [v.name for v in self.scalars.values() if v.causality == "input"]
        self.depends: dict[str, list[str]] = {}
        for u in md.outputs:
            name = u.variable.name
            if u.dependencies is None:  # FMI 2: no attribute means all inputs
                deps = list(inputs)
            else:
                deps = [e for d in u.dependencies if d.causality == "input"
                        for e in self.elements.get(d.name, [d.name])]
            for e in self.elements.get(name, [name]):  # an FMI 3.0 array: each element
                self.depends[e] = deps

    def names(self, causality: str | None = None) -> list[str]:
        """Scalar and vector names, optionally only those of one causality."""
        names = list(self.scalars) + list(self.vectors)
        if causality is None:
            return names
        return [n for n in names if self.resolve(n)[0].causality == causality]

    def resolve(self, ref: str) -> list[Var] | None:
        """A scalar name or a whole vector's name -> its scalars, or None."""
        if ref in self.scalars:
            return [self.scalars[ref]]
        if ref in self.vectors:
            return [self.scalars[n] for n in self.vectors[ref]]
        return None


def with_article(word: str) -> str:
    """The word with its indefinite article: "an input", "a local"."""
    return ("an " if word[:1].lower() in "aeiou" else "a ") + word


def _dependency_text(var: Var) -> str:
    return f"{var.causality} ({var.variability})"


@dataclass
class ResolvedUnit:
    name: str
    fmu_path: Path
    vars: UnitVars
    step_mult: int
    builtin: str | None = None  # the built-in unit name, if any


@dataclass
class PlannedEvent:
    step: int
    unit: str
    var: Var
    elements: list  # list of Var
    action: str
    value: object
    key: str
    source: str


@dataclass
class Plan:
    scenario: ScenarioConfig
    system: SystemConfig
    base_step: float
    n_steps: int
    units: dict  # name -> ResolvedUnit, in step order
    order: list
    init_order: list | None  # None: Jacobi over a loop of direct dependencies (iterated)
    algorithm: str
    connections: list  # (src unit, src Var, dst unit, dst Var)
    start_values: dict  # unit -> list of (Var, value)
    events: list  # PlannedEvent sorted by step
    record: list  # "unit.scalar" names
    metrics: dict  # name -> (fn, "unit.scalar" or a vector's components, threshold or None)
    stop_when: tuple | None  # (unit, Var)
    seeds: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)  # texts for stderr and log.txt
    labels: dict = field(default_factory=dict)  # the system's labels, "{unit.param}" resolved
    frames: list = field(default_factory=list)  # (unit, Var): [record] frames sets it to a
    #                                              folder of the run's results


def _settable_before_init(v: Var) -> bool:
    if v.variability == "constant":
        return False
    if v.causality in ("parameter", "input"):
        return True
    return v.initial in ("exact", "approx")


def range_text(v: Var) -> str:
    """The range of a variable in words: "> 0", ">= 0", "0 to 2", "<= 1", or ""."""
    lo = None if v.min is None else ("> 0" if v.min == _POSITIVE else f">= {v.min!r}")
    if v.max is None:
        return lo or ""
    if v.min is not None and v.min != _POSITIVE:
        return f"{v.min!r} to {v.max!r}"
    return f"{lo} and <= {v.max!r}" if lo else f"<= {v.max!r}"


def _check_scalar(v: Var, x, check_range: bool = True) -> tuple[str, str] | None:
    """Why ``x`` cannot be a value of ``v`` (what, allowed), or None if it can; the declared
    range is checked unless ``check_range`` is false (a bias is not a value)."""
    if v.type == "Boolean":
        return None if isinstance(x, bool) else (f"{v.name} is Boolean, got {x!r}",
                                                 "true or false")
    if v.type == "Enumeration":
        return _check_item(v, x)
    if v.type == "String" or isinstance(x, str):
        return None if isinstance(x, str) and v.type == "String" else (
            f"{v.name} is {v.type}, got {_short(x)}",
            {"String": "a string", "Integer": "an integer"}.get(v.type, "a number"))
    if isinstance(x, bool):
        return f"{v.name} is {v.type}, got {x!r}", "a number"
    if v.type == "Integer":
        if isinstance(x, float) and not x.is_integer():
            return f"{v.name} is Integer, got {x!r}", "an integer"
        if isinstance(x, float) and not math.isfinite(x):
            return f"{v.name} is Integer, got {x!r}", "an integer"
        lo, hi = INT_RANGES.get(v.api, (INT_MIN, INT_MAX))
        if not lo <= int(x) <= hi:
            what = "a 32-bit Integer" if v.api in ("Integer", "Int32") else f"an {v.api}"
            return (f"{v.name} is {what}, {_short(x)} does not fit",
                    f"integers from {lo} to {hi}" +
                    (f" ({range_text(v)})" if range_text(v) else ""))
    if v.type == "Real":
        try:
            xf = float(x)
        except OverflowError:
            xf = math.inf
        if not math.isfinite(xf):
            return f"{v.name}: {_short(x)} is not a finite double", "a finite number"
    lo, hi = v.min, v.max
    if check_range and ((lo is not None and x < lo) or (hi is not None and x > hi)):
        return (f"{_short(x)} is out of the range of {v.name} (its FMU's modelDescription "
                "min/max)", range_text(v))
    return None


def items_text(v: Var) -> str:
    """An Enumeration's items in words: "1 (falling), 2 (rising) or 3 (resting)"."""
    parts = [f"{value} ({name})" for name, value in (v.items or {}).items()]
    return (", ".join(parts[:-1]) + " or " + parts[-1]) if len(parts) > 1 else \
        "".join(parts) or "(its type declares no items)"


def _check_item(v: Var, x) -> tuple[str, str] | None:
    """Why ``x`` (an item's value, or its name) is no item of ``v``'s enumeration, or None."""
    what = f"the Enumeration {v.name}" + (f" ({v.enum_type})" if v.enum_type else "")
    allowed = f"one of its items: {items_text(v)}, by value or by name"
    items = v.items or {}
    if isinstance(x, str):
        return None if x in items else (f"{_short(x)} is not an item of {what}", allowed)
    if isinstance(x, bool) or not isinstance(x, (int, float)) or \
            (isinstance(x, float) and not x.is_integer()):
        return f"{what} got {_short(x)}", allowed
    return None if int(x) in items.values() else \
        (f"{_short(x)} is not the value of an item of {what}", allowed)


def item_value(v: Var, x):
    """An Enumeration's value given by value or by item name, as its integer value; any other
    variable's value as it is."""
    if v.type == "Enumeration":
        return v.items[x] if isinstance(x, str) else int(x)
    return x


def _short(x, n: int = 40) -> str:
    """repr(x), cut to ``n`` characters (a 100 kB value is not echoed whole); a boolean as the
    files write it (true, not True)."""
    if isinstance(x, bool):
        return "true" if x else "false"
    return cut(repr(x), n)


def _value_for(problems, file, key, vars_: list[Var], value, check_range: bool = True,
               whole: bool = True):
    """Check that ``value`` fits the variable(s) (one scalar, or an array of their size), their
    type and their declared range; the values as a list, or None with the problem added. With
    ``whole``, an FMI 3.0 array is set whole (what goes to the FMU: start values, parameters);
    a master-side modifier (an event on an input or an output) may take one element."""
    part = next((v for v in vars_ if v.size > 1 and
                 sum(x.vr == v.vr for x in vars_) != v.size), None) if whole else None
    if part is not None:  # FMI 3.0 sets an array's values in one call, all of them
        base = part.array
        problems.add(file, key, f"{part.name} is an element of the FMI 3.0 array {base} of "
                     f"{part.size} values, which is set whole", f"{base} = [{part.size} values]")
        return None
    if isinstance(value, list):
        if len(vars_) == 1:
            problems.add(file, key, f"an array of {len(value)} values for the scalar "
                         f"{vars_[0].name}", "one value")
            return None
        if len(value) != len(vars_):
            problems.add(file, key, f"{len(value)} values for a vector of size {len(vars_)}",
                         f"an array of {len(vars_)} values")
            return None
        values = value
    else:
        if len(vars_) != 1:
            problems.add(file, key, f"one value for a vector of size {len(vars_)}",
                         f"an array of {len(vars_)} values" + (
                             " (an FMI 3.0 array is set whole)" if whole and vars_[0].size > 1
                             else ", or one element as name[i]"))
            return None
        values = [value]
    for v, x in zip(vars_, values):
        bad = _check_scalar(v, x, check_range)
        if bad is not None:
            problems.add(file, key, *bad)
            return None
    return [item_value(v, x) for v, x in zip(vars_, values)]


def _glob(pattern: str) -> re.Pattern:
    """Glob with * and ? only: brackets are literal, as in structured names x[1]."""
    return re.compile("^" + re.escape(pattern).replace(r"\*", ".*").replace(r"\?", ".") + "$")


def _split_ref(ref: str):
    if "." not in ref:
        return None, ref
    return ref.split(".", 1)


def resolve_system(sc: ScenarioConfig, problems: Problems) -> SystemConfig | None:
    if not sc.system:  # missing or not a string: its own problem says so
        return None
    path = find_system(sc.system, sc.path)
    if not path.is_file():
        allowed = "a path to a system .toml file or an SSP archive (.ssp, .ssd), or a " \
            "built-in system: " + ", ".join(builtin_names(SYSTEMS_DIR))
        what = "is a folder, not a file" if path.is_dir() else "not found"
        problems.add(sc.path, "system", f"system {sc.system!r} {what} ({path})", allowed)
        return None
    from .ssp_import import is_ssp_system, load_ssp_system
    if is_ssp_system(path):
        return load_ssp_system(path, problems)
    return load_system(path, problems)


def _resolve_fmu(sys_cfg: SystemConfig, name: str, ref: str, problems: Problems,
                 build_dir: Path | None):
    from models.framework.build import BuildError, build_fmu, builtin_units
    key = f"units.{name}.fmu"
    if ref.endswith(".fmu") or "/" in ref:
        p = Path(ref)
        p = p if p.is_absolute() else sys_cfg.path.parent / p
        if not p.is_file():
            problems.add(sys_cfg.path, key, f"FMU file {ref!r} not found ({p})",
                         "an existing .fmu file (relative to the system file), or a built-in "
                         "unit: " + ", ".join(builtin_units()))
            return None, None
        return p, None
    if ref not in builtin_units():
        problems.add(sys_cfg.path, key, f"{ref!r} is not a built-in unit",
                     ", ".join(builtin_units()) + ", or a path to a .fmu file")
        return None, None
    try:
        return build_fmu(ref, build_dir), ref
    except BuildError as e:
        problems.add(sys_cfg.path, key, f"building unit {ref!r} failed: {e}")
    except OSError as e:
        from models.framework.build import fmu_dir_origin
        where, origin = (build_dir, "the build folder") if build_dir else fmu_dir_origin()
        problems.add(sys_cfg.path, key, f"cannot write the FMU of unit {ref!r} into {origin} "
                     f"{where}: {os_error_text(e)}",
                     "a folder you can write (set VALVESIM_FMU_DIR to choose another)")
    return None, None


class _Refs:
    """Looks up ``unit.variable`` references among the resolved units, adding problems."""

    def __init__(self, sys_cfg: SystemConfig, units: dict, problems: Problems):
        self.sys_cfg, self.units, self.problems = sys_cfg, units, problems

    def __call__(self, file, key, ref):
        """(unit, [Var, ...]) of ``ref``, or (None, None) with the problem added."""
        u, var = _split_ref(ref)
        if u is None:
            self.problems.add(file, key, f"{_short(ref)} is not unit.variable", "unit.variable")
            return None, None
        if u not in self.units:
            if u not in self.sys_cfg.units:
                self.problems.add(file, key, f"unknown unit {_short(u)} in {_short(ref, 80)}",
                                  close_matches(u, self.sys_cfg.units))
            return None, None  # a unit whose FMU failed: its own problem says so
        vs = self.units[u].vars.resolve(var)
        if vs is None and var in self.units[u].vars.unsupported:
            self.problems.add(file, key, f"{u}.{cut(var, 60)} is a "
                              f"{self.units[u].vars.unsupported[var]} variable, which valvesim "
                              "does not move", SUPPORTED_TEXT)
            return None, None
        if vs is None:
            self.problems.add(file, key, f"unit {u!r} has no variable {_short(var)}",
                              close_matches(var, self.units[u].vars.names()))
            return None, None
        return u, vs


def make_plan(sc: ScenarioConfig, problems: Problems, build_dir: Path | None = None) -> Plan | None:
    """Check everything that needs the FMUs and return the run plan (or None with problems).

    Stages, each a function: the units' FMUs, the start values, the connections, the step
    order, the duration, the events, the stop condition, the recording and metrics, the seeds.
    """
    sys_cfg = sc.system_config or resolve_system(sc, problems)
    if sys_cfg is None:
        return None
    sc.system_config = sys_cfg
    h = sys_cfg.base_step
    units = _resolve_units(sys_cfg, problems, build_dir)
    refs = _Refs(sys_cfg, units, problems)
    connections = _connections(sys_cfg, units, refs, problems)
    fed = {(du, d.name) for _, _, du, d in connections}
    start_values = _start_values(sc, sys_cfg, units, fed, refs, problems)
    order, init_order = _order(sys_cfg, units, connections, problems)
    warnings: list[str] = []
    n_steps = _n_steps(sc, h, problems, warnings)
    events = _events(sc, h, n_steps, units, start_values, fed, refs, problems, warnings)
    stop = _stop_condition(sc, refs, problems)
    record, metrics = _recording(sc, sys_cfg, units, problems)
    seeds = _seeds(sc, units, start_values)
    frames = _frames(sc, units, start_values, problems)
    _unit_checks(sc, sys_cfg, units, start_values, frames, problems)
    labels = _labels(sys_cfg, start_values, refs, problems)
    if problems:
        return None
    return Plan(scenario=sc, system=sys_cfg, base_step=h, n_steps=n_steps,
                units={n: units[n] for n in order}, order=order, init_order=init_order,
                algorithm=sys_cfg.algorithm, connections=connections,
                start_values={u: list(d.values()) for u, d in start_values.items()},
                events=events, record=record, metrics=metrics, stop_when=stop, seeds=seeds,
                warnings=warnings, labels=labels, frames=frames)


FRAMES_PARAMETER = "frames_dir"  # the String parameter [record] frames = true fills in


def _frames(sc, units, start_values, problems) -> list:
    """The units whose frames [record] frames = true saves: those with a String parameter
    ``frames_dir`` that nothing else sets."""
    if not sc.record_frames:
        return []
    out = []
    for u, ru in units.items():
        v = ru.vars.scalars.get(FRAMES_PARAMETER)
        if v is not None and v.type == "String" and v.causality == "parameter":
            if FRAMES_PARAMETER not in start_values.get(u, {}):
                out.append((u, v))
    if not out and not any(FRAMES_PARAMETER in start_values.get(u, {}) for u in units):
        file, key = (sc.set_origin["record.frames"], "--set record.frames") \
            if "record.frames" in sc.set_origin else (sc.path, "record.frames")
        problems.add(file, key, "no unit of the system saves frames (a String "
                     f"parameter {FRAMES_PARAMETER})", "false, or a system with such a unit "
                     "(valve_task_vision's vision unit)")
    return out


def _unit_checks(sc, sys_cfg, units, start_values, frames, problems) -> None:
    """A built-in unit's own check of its parameters (UnitSpec.check: a String's choices, a
    file's contents), each problem named where the value was set ([record] frames included:
    it sets the units' frames_dir)."""
    from models.framework.build import unit_spec
    for name, ru in units.items():
        spec = unit_spec(ru.builtin) if ru.builtin else None
        if spec is None or spec.check is None:
            continue
        values = {k: v for k, v in spec.defaults("parameter").items()
                  if not isinstance(v, (list, np.ndarray))}
        given = {v.name: x for v, x in start_values.get(name, {}).values()}
        values.update({k: given[k] for k in values if k in given})
        recorded = any(u == name for u, _ in frames)
        if recorded:
            values[FRAMES_PARAMETER] = "frames"
        for param, what, allowed in spec.check(values):
            ref = f"{name}.{param}"
            if recorded and param == FRAMES_PARAMETER:
                file, key = (sc.set_origin["record.frames"], "--set record.frames") \
                    if "record.frames" in sc.set_origin else (sc.path, "record.frames")
            elif ref in sc.set:
                origin = sc.set_origin.get(ref, str(sc.path))
                file, key = (origin, f"set.{ref}") if origin == str(sc.path) else \
                    (origin, f"--set {ref}")
            else:
                file, key = sys_cfg.path, f"units.{name}.parameters.{param}"
            problems.add(file, key, what, allowed)


_LABEL_REF = re.compile(r"\{([^{}]*)\}")


def _labels(sys_cfg, start_values, refs, problems) -> dict:
    """The system's labels; each "{unit.parameter}" in one is that scalar parameter's value
    in this run (as set, or its default), so that a result names, say, the vision mode it
    used. A label that is one reference alone keeps the value's type."""
    out = {}
    for name, text in sys_cfg.labels.items():
        key = f"labels.{name}"
        found = list(_LABEL_REF.finditer(text))
        rest = _LABEL_REF.sub("", text)
        if "{" in rest or "}" in rest:
            problems.add(sys_cfg.path, key, f"{_short(text)} has an unmatched brace",
                         'plain text with {unit.parameter} references, e.g. "{vision.mode}"')
            continue
        values, ok = [], True
        for m in found:
            u, vs = refs(sys_cfg.path, key, m[1])
            if vs is None:
                ok = False
                continue
            v = vs[0]
            if len(vs) != 1 or v.causality != "parameter":
                problems.add(sys_cfg.path, key, f"{_short(m[1])} is " + (
                    "a vector" if len(vs) != 1 else with_article(v.causality)), "a scalar parameter")
                ok = False
                continue
            values.append(start_values.get(u, {}).get(v.name, (v, v.start))[1])
        if not ok:
            continue
        if len(found) == 1 and found[0].group(0) == text:
            out[name] = values[0]
        else:
            it = iter(values)
            out[name] = _LABEL_REF.sub(lambda m: str(next(it)), text)
    return out


def _resolve_units(sys_cfg: SystemConfig, problems: Problems, build_dir) -> dict:
    """Each unit's FMU (built if built-in), its model description read and its step checked."""
    sf, h = sys_cfg.path, sys_cfg.base_step
    units: dict[str, ResolvedUnit] = {}
    md_cache = {}
    failed = set()  # FMUs that could not be had: said once, for the first unit that uses one
    for name, uc in sys_cfg.units.items():
        if not uc.fmu or uc.fmu in failed:
            continue
        path, builtin = _resolve_fmu(sys_cfg, name, uc.fmu, problems, build_dir)
        if path is None:
            failed.add(uc.fmu)
            continue
        if path not in md_cache:
            vars_ = read_unit_vars(path, sf, f"units.{name}.fmu", problems)
            if vars_ is None:
                continue
            md_cache[path] = vars_
        step = uc.step if uc.step is not None else h
        ratio = step / h
        mult = round(ratio)
        if mult < 1 or abs(ratio - mult) > 1e-9 * max(1.0, ratio):
            problems.add(*uc.origins.get("step", (sf, f"units.{name}.step")),
                         f"{step!r} s is not an integer multiple "
                         f"of master.base_step = {h!r} s", f"k * {h!r} for k = 1, 2, ...")
            mult = 1
        units[name] = ResolvedUnit(name, path, md_cache[path], mult, builtin)
    return units


def read_unit_vars(path: Path, file, key: str, problems: Problems,
                   shown: str | None = None) -> UnitVars | None:
    """The variables of the FMU at ``path``, or None with the problem (naming the FMU file,
    or ``shown`` for it, and what is wrong with it) added under ``file``: ``key``."""
    try:
        md = read_model_description(str(path))
    except Exception as e:  # a broken third-party FMU: not a zip, no or bad XML, ...
        problems.add(file, key, f"cannot read the FMU {shown or path}: {type(e).__name__}: "
                     f"{_short(str(e), 300)}", "an FMI 2.0 or 3.0 co-simulation FMU (a zip "
                     "with a valid modelDescription.xml)")
        return None
    allowed = "FMI 2.0 and FMI 3.0 co-simulation FMUs"
    if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
        kind = "co-simulation" if md.coSimulation else "model exchange" if \
            getattr(md, "modelExchange", None) else "scheduled execution" if \
            getattr(md, "scheduledExecution", None) else "no interface valvesim can drive"
        problems.add(file, key, f"{shown or path} is FMI {md.fmiVersion} {kind}", allowed)
        return None
    try:
        uv = UnitVars(md)
    except Exception as e:
        problems.add(file, key, f"the FMU {shown or path} has an unusable model structure: "
                     f"{type(e).__name__}: {_short(str(e), 300)}", allowed)
        return None
    clocks = [n for n, t in uv.unsupported.items() if t == "Clock"]
    if clocks:  # clocked co-simulation needs event mode, which valvesim's master does not use
        problems.add(file, key, f"{shown or path} has clocks ({', '.join(clocks[:4])}"
                     f"{' and more' if len(clocks) > 4 else ''}): FMI 3.0 clocks, event mode "
                     "and intermediate update in co-simulation are not supported",
                     "FMI 3.0 co-simulation FMUs without clocks, which valvesim drives without "
                     "event mode, early return or intermediate update")
        return None
    return uv


def _start_values(sc, sys_cfg, units, fed, refs, problems) -> dict:
    """Parameters and start values of the system file, then the scenario's [set] and --set,
    each checked against its variable (type, size, 32-bit range, modelDescription min/max) and
    refused where it would never be used (``fed``: the inputs connections set)."""
    sf = sys_cfg.path
    start_values: dict[str, dict] = {n: {} for n in units}
    for name, uc in sys_cfg.units.items():
        if name not in units:
            continue
        for table, label in ((uc.parameters, "parameters"), (uc.start, "start")):
            for var, value in table.items():
                f, key = uc.origins.get(var, (sf, f"units.{name}.{label}.{var}"))
                vs = units[name].vars.resolve(var)
                if vs is None and var in units[name].vars.unsupported:
                    problems.add(f, key, f"{name}.{cut(var, 60)} is a "
                                 f"{units[name].vars.unsupported[var]} variable, which "
                                 "valvesim does not move", SUPPORTED_TEXT)
                    continue
                if vs is None:
                    problems.add(f, key, f"unit {name!r} has no variable {_short(var)}",
                                 close_matches(var, units[name].vars.names()))
                    continue
                if label == "parameters" and vs[0].causality != "parameter":
                    problems.add(f, key, f"{var} is {with_article(vs[0].causality)}, not a parameter",
                                 "parameters; initial values go in start = {...}")
                    continue
                if _not_settable(problems, f, key, var, name, vs, fed):
                    continue
                vals = _value_for(problems, f, key, vs, value)
                if vals is not None and vs[0].file:
                    vals = _file_value(problems, f, key, vals[0], sf.parent)
                    if vals is not None:
                        table[var] = vals[0]  # the resolved system file names it absolutely
                if vals is not None:
                    for v, x in zip(vs, vals):
                        start_values[name][v.name] = (v, x)
    for ref, value in sc.set.items():
        origin = sc.set_origin.get(ref, str(sc.path))
        key = f"set.{cut(ref)}" if origin == str(sc.path) else f"--set {cut(ref)}"
        u, vs = refs(origin, key, ref)
        if vs is None or _not_settable(problems, origin, key, ref, u, vs, fed):
            continue
        vals = _value_for(problems, origin, key, vs, value)
        if vals is not None and vs[0].file:
            base = sc.path.parent if origin == str(sc.path) else Path.cwd()
            vals = _file_value(problems, origin, key, vals[0], base)
            if vals is not None:
                sc.set[ref] = vals[0]  # the resolved scenario names it absolutely
        if vals is not None:
            for v, x in zip(vs, vals):
                start_values[u][v.name] = (v, x)
    return start_values


def _file_value(problems, file, key, name: str, base: Path) -> list | None:
    """A file parameter's value: "" as it is (the unit's default), else the name resolved
    against ``base`` (the folder of the file that sets it, or the working directory for
    --set), which must be a readable file."""
    if name == "":
        return [name]
    path = (base / Path(name).expanduser()).resolve()
    if not path.is_file() or not os.access(path, os.R_OK):
        what = "is a folder" if path.is_dir() else \
            "is not readable" if path.exists() else "does not exist"
        problems.add(file, key, f"{_short(name)} names a file that {what} ({cut(str(path))})",
                     f"a readable file, absolute or relative to {cut(str(base))}")
        return None
    return [str(path)]


_SETTABLE = "parameters, inputs, and outputs with initial exact/approx (states)"


def _not_settable(problems, file, key, ref, unit, vs, fed) -> bool:
    """True (with the problem added) if the variable has no start value to set, or one that a
    connection would overwrite before the first step."""
    v = vs[0]
    if any((unit, x.name) in fed for x in vs):
        problems.add(file, key, f"{ref} is fed by a connection, which sets it before every "
                     "step: a start value there would never be used", "inputs no connection "
                     "feeds; change a connected input during the run with an event")
        return True
    if all(_settable_before_init(x) for x in vs):
        return False
    if v.causality == "local":
        what = f"{ref} is a local variable (computed inside the unit; it can be recorded, " \
            "not set)"
    elif v.causality == "output":
        what = f"{ref} is an output computed at initialisation (initial {v.initial}), not a " \
            "state with a start value"
    else:
        what = f"{ref} ({_dependency_text(v)}) cannot be set before the run"
    problems.add(file, key, what, _SETTABLE)
    return True


def _connections(sys_cfg, units, refs, problems) -> list:
    """Each connection checked (an output into an input of the same type and size, each input
    fed once), as scalar pairs (src unit, src Var, dst unit, dst Var)."""
    sf = sys_cfg.path
    connections = []
    fed = {}
    for src, dst, ckey in sys_cfg.connections:
        su, svs = refs(sf, f"{ckey}.from", src)
        du, dvs = refs(sf, f"{ckey}.to", dst)
        if svs is None or dvs is None:
            continue
        bad = False
        for ref, vs, u, want, key in ((src, svs, su, "output", f"{ckey}.from"),
                                      (dst, dvs, du, "input", f"{ckey}.to")):
            if any(v.causality != want for v in vs):
                problems.add(sf, key, f"{ref} is {with_article(vs[0].causality)}, not an {want}",
                             f"{want}s of {u}: " + ", ".join(units[u].vars.names(want)))
                bad = True
        if len(svs) != len(dvs):
            problems.add(sf, ckey, f"{src} has {len(svs)} elements, {dst} has {len(dvs)}",
                         "connections between variables of the same size (pick one element "
                         "as name[i])")
            bad = True
        if bad:
            continue
        for s, d in zip(svs, dvs):
            if s.type != d.type:
                problems.add(sf, ckey, f"{src} is {s.type}, {dst} is {d.type}",
                             "connections between variables of the same type")
                break
            if s.type != "Enumeration" and not _holds(d.api, s.api):
                problems.add(sf, ckey, f"{su}.{s.name} is {s.fmi_type}, {du}.{d.name} "
                             f"{d.fmi_type}, which does not hold every value of it",
                             "a connection into a type that holds every value of its source "
                             "(the same type; or Int32 into Int64, Float32 into Float64)")
                break
            if s.type == "Enumeration" and s.items != d.items:
                problems.add(sf, ckey, f"{su}.{s.name} is an Enumeration of items "
                             f"{items_text(s)}, {du}.{d.name} one of {items_text(d)}",
                             "connections between enumerations of the same items")
                break
            if not same_unit(s.unit or "", d.unit or ""):
                problems.add(sf, ckey, f"a unit mismatch: {su}.{s.name} is in {s.unit!r}, "
                             f"{du}.{d.name} in {d.unit!r}", "connections between variables "
                             "in the same unit (valvesim converts none)")
                break
            if (du, d.name) in fed:
                problems.add(sf, ckey, f"{du}.{d.name} is already connected in {fed[du, d.name]}",
                             "one connection into each input")
                break
            fed[du, d.name] = ckey
            connections.append((su, s, du, d))
    return connections


def _n_steps(sc, h: float, problems, warnings) -> int:
    """The number of base steps of the run; more than a double counts exactly is refused, a
    duration that is no whole number of steps is rounded up, with a warning."""
    n = sc.duration / h
    if not n < MAX_STEPS:
        problems.add(sc.path, "duration", f"{sc.duration!r} s at a base step of {h!r} s is "
                     f"{n:.3g} steps, more than a double counts exactly (2^53)",
                     f"a duration below {MAX_STEPS * h:.6g} s")
        return 1
    steps = max(1, math.ceil(n - 1e-9))
    if abs(steps * h - sc.duration) > 1e-9 * max(1.0, sc.duration):
        warnings.append(f"{sc.path}: duration: {sc.duration!r} s is not a whole number of base "
                        f"steps of {h!r} s: the run takes {steps} steps, "
                        f"{round(steps * h, 9)!r} s")
    return steps


def _events(sc, h, n_steps, units, start_values, fed, refs, problems, warnings) -> list:
    """The scenario's events as step indices (file order within a step), their variables and
    values checked; an event after the end is a warning."""
    events = []
    end = n_steps * h
    for ev in sc.events:
        where = ev.key
        u, vs = refs(sc.path, f"{where}.variable", ev.variable)
        if vs is None:
            continue
        v0 = vs[0]
        if v0.causality == "parameter" and v0.variability != "tunable":
            problems.add(sc.path, f"{where}.variable", f"{ev.variable} is a {v0.variability} "
                         "parameter and cannot be changed during the run",
                         "inputs, outputs and tunable parameters; set fixed parameters in [set]")
            continue
        if v0.causality not in ("input", "output", "parameter"):
            problems.add(sc.path, f"{where}.variable", f"{ev.variable} is {with_article(v0.causality)}",
                         "inputs, outputs and tunable parameters")
            continue
        if ev.action == "bias" and v0.type not in ("Real", "Integer"):
            problems.add(sc.path, f"{where}.action", f"cannot bias the {v0.type} "
                         f"{ev.variable}", "override or reset (a bias adds to a Real or an "
                         "Integer)")
            continue
        values = None
        if ev.action != "reset":
            bias = ev.action == "bias"
            values = _value_for(problems, sc.path, f"{where}.value", vs, ev.value,
                                check_range=not bias, whole=v0.causality == "parameter")
            if values is None:
                continue
            # a bias adds to the unmodified value: where that is known before the run (a
            # parameter, an input no connection feeds), the sum must be in range
            if bias and (v0.causality == "parameter" or
                         (v0.causality == "input" and (u, v0.name) not in fed)):
                base = [start_values[u].get(v.name, (v, parse_start(v)))[1] for v in vs]
                biased = [b + x for b, x in zip(base, values)]
                if _value_for(problems, sc.path, f"{where}.value", vs,
                              biased if len(vs) > 1 else biased[0],
                              whole=v0.causality == "parameter") is None:
                    continue
        if ev.time >= end:
            warnings.append(f"{sc.path}: {where}.time: {ev.time!r} s is at or after the end "
                            f"of the run ({end!r} s); the event never fires")
        step = math.ceil(ev.time / h - 1e-9)
        events.append(PlannedEvent(step, u, v0, vs, ev.action, values, where, ev.variable))
        if ev.duration is not None:
            rstep = math.ceil((ev.time + ev.duration) / h - 1e-9)
            events.append(PlannedEvent(rstep, u, v0, vs, "reset", None,
                                       f"{where}.duration", ev.variable))
    events.sort(key=lambda e: e.step)  # stable: file order within a step
    return events


def parse_start(v: Var):
    """The start value a model description declares for ``v`` (when it declares none: 0,
    false, "", or an Enumeration's first item)."""
    s = v.start
    if s is None:
        if v.type == "Enumeration":
            return min(v.items.values()) if v.items else 0
        return {"Boolean": False, "String": ""}.get(v.type, 0)
    if v.type == "Real":
        return float(s)
    if v.type == "Boolean":
        return s in (True, "true", "1", 1)
    if v.type == "String":
        return str(s)
    return int(s)


def _stop_condition(sc, refs, problems):
    """(unit, Var) of ``stop_when``, a scalar output, or None."""
    if not sc.stop_when:
        return None
    origin = sc.set_origin.get("stop_when")
    file, key = (origin, "--set stop_when") if origin else (sc.path, "stop_when")
    u, vs = refs(file, key, sc.stop_when)
    if vs is None:
        return None
    if len(vs) != 1 or vs[0].causality != "output" or vs[0].type in ("String", "Enumeration"):
        problems.add(file, key, f"{sc.stop_when} is " + (
            f"{with_article(vs[0].type)} output" if len(vs) == 1 and vs[0].causality == "output" else
            "not a scalar output") + (" (its items are numbers, none of them false: it would "
                                      "stop at once)" if vs[0].type == "Enumeration" else ""),
                     "a scalar output (Boolean, Integer or Real; true or non-zero stops)")
        return None
    return u, vs[0]


# keys of metrics.json that the master writes itself: no scenario metric may take one
RESERVED_METRICS = ("status", "sim_time_s", "wall_time_s", "steps", "startup_wall_time_s",
                    "loop_wall_time_s", "process_startup_s", "base_step_s", "seed", "algorithm",
                    "real_time_factor", "stop_time_s", "stop_when", "failure", "profile")


def _recording(sc, sys_cfg, units, problems) -> tuple[list, dict]:
    """The recorded scalars ("unit.scalar", from the glob patterns) and the metrics (name ->
    (fn, "unit.scalar", threshold or None)); a metric's signal is recorded too. A unit whose
    FMU could not be had has its own problem: nothing is said again of its variables."""
    failed = [u for u in sys_cfg.units if u not in units]
    for name in sys_cfg.labels:  # they go into metrics.json beside the master's own keys
        if name in RESERVED_METRICS:
            problems.add(sys_cfg.path, f"labels.{name}", f"{name!r} is a key that metrics.json "
                         "has of its own", "another name (not " + ", ".join(RESERVED_METRICS) +
                         ")")
    all_names = [f"{u}.{n}" for u, ru in units.items() for n, v in ru.vars.scalars.items()
                 if v.type in NUMERIC]
    texts = {f"{u}.{n}" for u, ru in units.items() for n, v in ru.vars.scalars.items()
             if v.type == "String"}
    record = []
    for i, pat in enumerate(sc.record_signals):
        rx = _glob(pat)
        hits = [n for n in all_names if rx.match(n)] or ([pat] if pat in texts else [])
        if not hits:  # a whole vector by its name
            u, _, var = pat.partition(".")
            if u in units and var in units[u].vars.vectors:
                hits = [f"{u}.{n}" for n in units[u].vars.vectors[var]]
        only_texts = sorted(n for n in texts if rx.match(n))
        if not hits and only_texts:
            problems.add(sc.path, f"record.signals[{i}]", f"{_short(pat)} matches only "
                         f"Strings ({', '.join(only_texts[:3])}"
                         f"{' and more' if len(only_texts) > 3 else ''}), and a String is "
                         "recorded by its exact name (a glob takes the numeric variables)",
                         "their exact names, e.g. " + only_texts[0])
            continue
        if not hits and units and not failed:
            problems.add(sc.path, f"record.signals[{i}]", f"{_short(pat)} matches no variable",
                         "glob patterns (* and ?) over unit.variable, e.g. " +
                         close_matches(pat, all_names, n=4))
        record += [n for n in hits if n not in record]
    metrics = {}
    for name, expr in sc.metrics.items():
        m = _METRIC.match(expr)
        fn = m["fn"] if m else None
        arg = None
        if m and m["arg"] is not None:
            try:
                arg = float(m["arg"])
            except ValueError:
                arg = None
        ok = m is not None and ((fn in REDUCTIONS and m["arg"] is None)
                                or (fn in THRESHOLD_REDUCTIONS and arg is not None and arg >= 0))
        if not ok:
            problems.add(sc.path, f"metrics.{name}", f"{_short(expr)} is not a reduction",
                         "FN(unit.variable) with FN one of " + ", ".join(REDUCTIONS) +
                         "; or FN(unit.variable, THRESHOLD) with FN one of " +
                         ", ".join(THRESHOLD_REDUCTIONS) + " and THRESHOLD >= 0")
            continue
        sig = m["sig"]
        if name in sys_cfg.labels:
            problems.add(sc.path, f"metrics.{name}", f"{name!r} is a label of the system "
                         f"{sys_cfg.path.name} (metrics.json has it)", "another name")
            continue
        if name in RESERVED_METRICS:
            problems.add(sc.path, f"metrics.{name}", f"{name!r} is a key that metrics.json "
                         "has of its own", "another name (not " + ", ".join(RESERVED_METRICS) +
                         ")")
            continue
        if sig.split(".")[0] in failed:
            continue
        u, _, var = sig.partition(".")
        if sig not in all_names and u in units and var in units[u].vars.vectors:
            sig = tuple(f"{u}.{n}" for n in units[u].vars.vectors[var])  # its norm
        elif sig in texts:
            problems.add(sc.path, f"metrics.{name}", f"{_short(sig)} is a String",
                         "a Real, Integer, Boolean or Enumeration variable (a reduction takes "
                         "numbers)")
            continue
        elif sig not in all_names:
            problems.add(sc.path, f"metrics.{name}", f"{_short(sig)} is not a variable",
                         "a scalar, or a vector by its name (its Euclidean norm); " +
                         close_matches(sig, all_names, n=4))
            continue
        metrics[name] = (fn, sig, arg)
        record += [c for c in ((sig,) if isinstance(sig, str) else sig) if c not in record]
    return record, metrics


def _seeds(sc, units, start_values) -> dict:
    """A unit parameter named "seed" not set explicitly gets its own stream, derived from the
    scenario's seed and the unit's name (and within the parameter's range)."""
    seeds = {}
    for name, ru in units.items():
        v = ru.vars.scalars.get("seed")
        if v is not None and v.causality == "parameter" and v.type == "Integer" \
                and "seed" not in start_values[name]:
            digest = hashlib.sha256(f"{sc.seed}:{name}".encode()).digest()
            lo = max(v.min if v.min is not None else 0, 0)
            hi = min(v.max if v.max is not None else INT_MAX, 2 ** 31 - 2)
            seeds[name] = lo + int.from_bytes(digest[:4], "little") % (hi - lo + 1)
            start_values[name]["seed"] = (v, seeds[name])
    return seeds


def _order(sys_cfg: SystemConfig, units: dict, connections: list, problems: Problems):
    """Gauss-Seidel order from declared feedthrough, loops named; returns (order, init order).
    Jacobi takes every input from the previous step, so a loop of direct dependencies is no
    problem while stepping; at initialisation it is iterated as libcosim does (the init order
    None: see the master's ``_initialise``)."""
    sf = sys_cfg.path
    names = [n for n in sys_cfg.units if n in units]
    # variable graph: output -> input (connection), input -> output (declared dependency)
    succ: dict[str, list[str]] = {}
    for su, s, du, d in connections:
        succ.setdefault(f"{su}.{s.name}", []).append(f"{du}.{d.name}")
    for u in names:
        for out, deps in units[u].vars.depends.items():
            for i in deps:
                succ.setdefault(f"{u}.{i}", []).append(f"{u}.{out}")
    loop = _find_cycle(succ)
    if loop and sys_cfg.algorithm == "jacobi":  # the order only lists them
        declared = sys_cfg.order
        return (list(declared) if declared and sorted(declared) == sorted(names) else names,
                None)
    if loop:
        problems.add(sf, "connections", "algebraic loop at initialisation: " +
                     " -> ".join(loop + [loop[0]]),
                     "break the loop: connect an output that does not depend directly on an "
                     "input of its unit (declared dependencies), or the Jacobi algorithm "
                     "(every input from the previous step; initialised as libcosim does)")
    # unit graph: hard edges A -> B where A feeds an input of B that some output of B needs
    # (only outputs that feed a connection count: an unused feedthrough output orders nothing)
    used = {(su, s.name) for su, s, _, _ in connections}
    needed = {(u, i) for u in names for out, deps in units[u].vars.depends.items()
              if (u, out) in used for i in deps}
    hard = {u: set() for u in names}
    for su, s, du, d in connections:
        if (du, d.name) in needed and su != du:
            hard[su].add(du)
    indeg = {u: 0 for u in names}
    for a in names:
        for b in hard[a]:
            indeg[b] += 1
    topo, ready = [], [u for u in names if indeg[u] == 0]
    while ready:
        ready.sort(key=names.index)
        u = ready.pop(0)
        topo.append(u)
        for b in sorted(hard[u], key=names.index):
            indeg[b] -= 1
            if indeg[b] == 0:
                ready.append(b)
    if len(topo) < len(names):
        if not loop:
            rest = [u for u in names if u not in topo]
            problems.add(sf, "connections", "direct feedthrough in both directions between "
                         "units " + ", ".join(rest) + ": no Gauss-Seidel order exists",
                         "connections whose feedthrough runs one way")
        topo += [u for u in names if u not in topo]
    declared = sys_cfg.order
    if declared is None:
        return topo, topo
    if sorted(declared) != sorted(names) or len(set(declared)) != len(declared):
        problems.add(sf, "master.order", f"{declared} is not an ordering of the units",
                     "each of " + ", ".join(names) + " exactly once")
        return topo, topo
    pos = {u: i for i, u in enumerate(declared)}
    for a in names:
        for b in hard[a]:
            if pos[a] > pos[b] and sys_cfg.algorithm == "gauss-seidel":
                problems.add(sf, "master.order", f"{b} comes before {a}, but an output of {b} "
                             f"depends directly on an input that {a} provides",
                             f"an order with {a} before {b}")
    return list(declared), topo


def _find_cycle(succ: dict[str, list[str]]) -> list[str] | None:
    color: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        color[n] = 1
        stack.append(n)
        for m in succ.get(n, ()):
            c = color.get(m, 0)
            if c == 1:
                return stack[stack.index(m):]
            if c == 0:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        color[n] = 2
        return None

    for n in sorted(succ):
        if color.get(n, 0) == 0:
            found = visit(n)
            if found:
                return list(found)
    return None
