"""Step order: the units' order from their direct dependencies, and the algebraic loops refused
(or, for Jacobi, iterated).
"""
from __future__ import annotations

from ..config import SystemConfig
from ..errors import Problems


def step_order(sys_cfg: SystemConfig, units: dict, connections: list, problems: Problems):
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
