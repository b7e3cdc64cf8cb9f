"""Parameter sets as frozen dataclasses whose every field carries its unit, meaning and source.

A unit's parameters are declared once, as fields made with :func:`sourced`; :func:`param_ports`
turns them into the unit's Param ports (same names, units, sources) and :func:`from_params`
builds the dataclass back from the parameter dict a core receives, then calls its ``check()``.
"""
from __future__ import annotations

from dataclasses import field, fields

import numpy as np

from .framework.ports import Param


def sourced(default, unit: str, description: str, source: str):
    """A dataclass field with its unit ("a,b,c" for one unit per element), description and
    source; vector defaults are tuples."""
    return field(default=default, metadata={"unit": unit, "description": description,
                                            "source": source})


def from_params(cls, params: dict):
    """``cls`` from a unit's parameter dict (floats and arrays); absent fields keep their
    defaults. Calls ``check()`` if the class has one."""
    kw = {}
    for f in fields(cls):
        if f.name in params:
            v = params[f.name]
            kw[f.name] = tuple(float(x) for x in np.ravel(v)) if isinstance(f.default, tuple) \
                else float(v)
    obj = cls(**kw)
    check = getattr(obj, "check", None)
    if check is not None:
        check()
    return obj


def param_ports(cls, exclude=()) -> list:
    """One Param port per field of the dataclass ``cls`` (fields in ``exclude`` left out)."""
    ports = []
    for f in fields(cls):
        if f.name in exclude:
            continue
        md = f.metadata
        size = len(f.default) if isinstance(f.default, tuple) else 1
        unit = md["unit"].split(",") if "," in md["unit"] else md["unit"]
        ports.append(Param(f.name, size, unit, md["description"], default=f.default,
                           source=md["source"]))
    return ports
