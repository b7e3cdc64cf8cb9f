"""Physical units as valvesim writes them ("m/s", "N.m", "rad/s2", "kg.m2", "1/m2"): their SI
definitions, for SSP's unit elements and for checking that a connection joins the same unit."""
from __future__ import annotations

import math
import re

# the SI base exponents (kg, m, s, A, K, mol, cd, rad) and factor of each symbol valvesim's
# units are made of (DESIGN: SI inside, degrees only at the edges)
BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SYMBOLS = {
    "1": ((0,) * 8, 1.0), "kg": ((1, 0, 0, 0, 0, 0, 0, 0), 1.0),
    "m": ((0, 1, 0, 0, 0, 0, 0, 0), 1.0), "s": ((0, 0, 1, 0, 0, 0, 0, 0), 1.0),
    "rad": ((0, 0, 0, 0, 0, 0, 0, 1), 1.0), "deg": ((0, 0, 0, 0, 0, 0, 0, 1), math.pi / 180),
    "N": ((1, 1, -2, 0, 0, 0, 0, 0), 1.0), "J": ((1, 2, -2, 0, 0, 0, 0, 0), 1.0),
    "W": ((1, 2, -3, 0, 0, 0, 0, 0), 1.0), "Pa": ((1, -1, -2, 0, 0, 0, 0, 0), 1.0),
    "K": ((0, 0, 0, 0, 1, 0, 0, 0), 1.0), "A": ((0, 0, 0, 1, 0, 0, 0, 0), 1.0),
    "px": ((0,) * 8, 1.0), "DN": ((0,) * 8, 1.0),
}
_TOKEN = re.compile(r"^([A-Za-z]+|1)(-?\d+)?$")


def unit_definition(unit: str) -> tuple[tuple, float] | None:
    """(SI base exponents, factor) of a unit string of valvesim's kind ("m/s", "N.m",
    "rad/s2", "kg.m2", "1/m2"), or None when a symbol is unknown."""
    exps, factor = [0] * 8, 1.0
    num, *den = unit.split("/")
    for part, sign in [(num, 1)] + [(d, -1) for d in den]:
        for tok in part.split("."):
            m = _TOKEN.match(tok.strip())
            if not m or m.group(1) not in _SYMBOLS:
                return None
            base, f = _SYMBOLS[m.group(1)]
            p = sign * int(m.group(2) or 1)
            exps = [e + p * b for e, b in zip(exps, base)]
            factor *= f ** p
    return tuple(exps), factor


def same_unit(a: str, b: str) -> bool:
    """The same unit: the same name, or the same SI definition (m/s and m.s-1); a variable
    without a unit matches any."""
    if not a or not b or a == b:
        return True
    da, db = unit_definition(a), unit_definition(b)
    return da is not None and da == db
