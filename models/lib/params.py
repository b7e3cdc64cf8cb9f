"""Parameter sets as frozen dataclasses whose every field carries its unit, meaning and source.

A unit's parameters are declared once, as fields made with :func:`sourced` of a frozen dataclass
deriving from :class:`Sourced`: ``param_ports()`` turns them into the unit's Param ports (same
names, units, sources) and ``from_params(params)`` builds the dataclass back from the parameter
dict a core receives, then calls its ``check()``.
"""
from __future__ import annotations

from dataclasses import field, fields

import numpy as np

from ..framework.ports import POSITIVE as _POSITIVE, Param


# an inclusive minimum meaning "> 0" (FMI's min and max are inclusive)
POSITIVE = _POSITIVE


def sourced(default, unit: str, description: str, source: str, min=None, max=None):
    """A dataclass field with its unit ("a,b,c" for one unit per element), description and
    source, and optionally its inclusive range (:data:`POSITIVE` for "> 0"), which the port
    declares to masters; vector defaults are tuples."""
    return field(default=default, metadata={"unit": unit, "description": description,
                                            "source": source, "min": min, "max": max})


class Sourced:
    """Base of a parameter dataclass whose fields are made with :func:`sourced`."""

    def check(self) -> None:
        """Raise ValueError naming the field and the reason; subclasses override it."""

    @classmethod
    def from_params(cls, params: dict):
        """From a unit's parameter dict (floats and arrays); absent fields keep their
        defaults; the result is checked."""
        kw = {}
        for f in fields(cls):
            if f.name in params:
                v = params[f.name]
                kw[f.name] = tuple(float(x) for x in np.ravel(v)) \
                    if isinstance(f.default, tuple) else float(v)
        obj = cls(**kw)
        obj.check()
        return obj

    @classmethod
    def param_ports(cls, exclude=()) -> list:
        """One Param port per field (fields in ``exclude`` left out)."""
        ports = []
        for f in fields(cls):
            if f.name in exclude:
                continue
            md = f.metadata
            size = len(f.default) if isinstance(f.default, tuple) else 1
            unit = md["unit"].split(",") if "," in md["unit"] else md["unit"]
            ports.append(Param(f.name, size, unit, md["description"], default=f.default,
                               source=md["source"], min=md.get("min"), max=md.get("max")))
        return ports
