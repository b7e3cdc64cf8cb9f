"""Seeds: each unit's seed derived from the scenario's.
"""
from __future__ import annotations

import hashlib

from ..variables import INT_MAX


def seeds_of(sc, units, start_values) -> dict:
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
