"""The variables of an FMU as a plan uses them: each scalar (`Var`) with its FMI type, causality,
variability, unit, range and start; a unit's variables (`UnitVars`) by name, arrays and vector
elements; read from a model description (`read_unit_vars`). A leaf: it imports nothing of the
plan.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from .errors import Problems, quoted

_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<i>\d+)\]$")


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
# the smallest positive double: a "min" of it means "> 0" (FMI's ranges are inclusive)
POSITIVE = 5e-324
_FLOAT_BITS = {"Real": 64, "Float64": 64, "Float32": 32}


def holds(dst_api: str, src_api: str) -> bool:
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


def read_unit_vars(path: Path, file, key: str, problems: Problems,
                   shown: str | None = None) -> UnitVars | None:
    """The variables of the FMU at ``path``, or None with the problem (naming the FMU file,
    or ``shown`` for it, and what is wrong with it) added under ``file``: ``key``."""
    try:
        md = read_model_description(str(path))
    except Exception as e:  # a broken third-party FMU: not a zip, no or bad XML, ...
        problems.add(file, key, f"cannot read the FMU {shown or path}: {type(e).__name__}: "
                     f"{quoted(str(e), 300)}", "an FMI 2.0 or 3.0 co-simulation FMU (a zip "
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
                     f"{type(e).__name__}: {quoted(str(e), 300)}", allowed)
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
