"""Connections: each `from -> to` of the system checked (types, units, sizes) and expanded to
scalar copies.
"""
from __future__ import annotations

from ..physical_units import same_unit
from ..variables import holds, with_article
from .values import items_text


def connections_of(sys_cfg, units, refs, problems) -> list:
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
            if s.type != "Enumeration" and not holds(d.api, s.api):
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
