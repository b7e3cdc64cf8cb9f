"""Resolve and check a scenario against its FMUs, and plan the run.

resolve: built-in names to files (building units whose sources changed), model descriptions
read; check: every variable named in the files exists and can be used as it is used, sizes
match, unit steps are multiples of the base step, no algebraic loop; plan: the step order, the
connections as copies between preallocated buffers, the events as step indices.
"""
from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description

from .config import (ScenarioConfig, SystemConfig, builtin_names, find_system, load_system,
                     SYSTEMS_DIR)
from .errors import Problems, close_matches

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


class UnitVars:
    """The variables of one FMU, with structured vectors ``x[1]..x[n]`` grouped as ``x``."""

    def __init__(self, md):
        self.md = md
        self.scalars: dict[str, Var] = {}
        for v in md.modelVariables:
            if v.type not in ("Real", "Integer", "Boolean", "String", "Enumeration"):
                continue
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None and
                              getattr(v.declaredType, "unit", None) else "")
            self.scalars[v.name] = Var(v.name, v.valueReference, v.type, v.causality,
                                       v.variability, v.initial, v.start, unit or "",
                                       v.description or "")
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
                self.depends[name] = list(inputs)
            else:
                self.depends[name] = [d.name for d in u.dependencies if d.causality == "input"]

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
    init_order: list
    algorithm: str
    connections: list  # (src unit, src Var, dst unit, dst Var)
    start_values: dict  # unit -> list of (Var, value)
    events: list  # PlannedEvent sorted by step
    record: list  # "unit.scalar" names
    metrics: dict  # name -> (fn, "unit.scalar", threshold or None)
    stop_when: tuple | None  # (unit, Var)
    seeds: dict = field(default_factory=dict)


def _settable_before_init(v: Var) -> bool:
    if v.variability == "constant":
        return False
    if v.causality in ("parameter", "input"):
        return True
    return v.initial in ("exact", "approx")


def _value_for(problems, file, key, vars_: list[Var], value, what="value"):
    """Check that ``value`` fits the variable(s) (one scalar, or an array of their size)."""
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
                         f"an array of {len(vars_)} values, or one element as name[i]")
            return None
        values = [value]
    for v, x in zip(vars_, values):
        if v.type == "Boolean" and not isinstance(x, bool):
            problems.add(file, key, f"{v.name} is Boolean, got {x!r}", "true or false")
            return None
        if v.type == "Integer" and (isinstance(x, bool) or not float(x).is_integer()):
            problems.add(file, key, f"{v.name} is Integer, got {x!r}", "an integer")
            return None
        if v.type == "Real" and isinstance(x, bool):
            problems.add(file, key, f"{v.name} is Real, got {x!r}", "a number")
            return None
        if v.type == "Real" and not math.isfinite(x):
            problems.add(file, key, f"{v.name}: {x!r} is not finite", "a finite number")
            return None
    return values


def _glob(pattern: str) -> re.Pattern:
    """Glob with * and ? only: brackets are literal, as in structured names x[1]."""
    return re.compile("^" + re.escape(pattern).replace(r"\*", ".*").replace(r"\?", ".") + "$")


def _split_ref(ref: str):
    if "." not in ref:
        return None, ref
    return ref.split(".", 1)


def resolve_system(sc: ScenarioConfig, problems: Problems) -> SystemConfig | None:
    path = find_system(sc.system, sc.path)
    if not path.is_file():
        allowed = "a path to a system .toml file, or a built-in system: " + \
            ", ".join(builtin_names(SYSTEMS_DIR))
        problems.add(sc.path, "system", f"system {sc.system!r} not found ({path})", allowed)
        return None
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
        return None, None


def make_plan(sc: ScenarioConfig, problems: Problems, build_dir: Path | None = None) -> Plan | None:
    """Check everything that needs the FMUs and return the run plan (or None with problems)."""
    sys_cfg = sc.system_config or resolve_system(sc, problems)
    if sys_cfg is None:
        return None
    sc.system_config = sys_cfg
    sf = sys_cfg.path
    h = sys_cfg.base_step
    units: dict[str, ResolvedUnit] = {}
    md_cache = {}
    for name, uc in sys_cfg.units.items():
        if not uc.fmu:
            continue
        path, builtin = _resolve_fmu(sys_cfg, name, uc.fmu, problems, build_dir)
        if path is None:
            continue
        if path not in md_cache:
            try:
                md = read_model_description(str(path))
            except Exception as e:  # a broken third-party FMU
                problems.add(sf, f"units.{name}.fmu", f"cannot read {path}: {e}",
                             "an FMI 2.0 co-simulation FMU")
                continue
            if md.fmiVersion != "2.0" or md.coSimulation is None:
                problems.add(sf, f"units.{name}.fmu", f"{path} is FMI {md.fmiVersion} "
                             f"{'co-simulation' if md.coSimulation else 'model exchange'}",
                             "FMI 2.0 co-simulation FMUs")
                continue
            md_cache[path] = UnitVars(md)
        step = uc.step if uc.step is not None else h
        ratio = step / h
        mult = round(ratio)
        if mult < 1 or abs(ratio - mult) > 1e-9 * max(1.0, ratio):
            problems.add(sf, f"units.{name}.step", f"{step!r} s is not an integer multiple "
                         f"of master.base_step = {h!r} s", f"k * {h!r} for k = 1, 2, ...")
            mult = 1
        units[name] = ResolvedUnit(name, path, md_cache[path], mult, builtin)

    def lookup(file, key, ref):
        u, var = _split_ref(ref)
        if u is None:
            problems.add(file, key, f"{ref!r} is not unit.variable", "unit.variable")
            return None, None
        if u not in units:
            if u not in sys_cfg.units:
                problems.add(file, key, f"unknown unit {u!r} in {ref!r}",
                             close_matches(u, sys_cfg.units))
            return None, None
        vs = units[u].vars.resolve(var)
        if vs is None:
            problems.add(file, key, f"unit {u!r} has no variable {var!r}",
                         close_matches(var, units[u].vars.names()))
            return None, None
        return u, vs

    # ---- parameters and start values (system file), then the scenario's [set]
    start_values: dict[str, dict] = {n: {} for n in units}
    for name, uc in sys_cfg.units.items():
        if name not in units:
            continue
        for table, label in ((uc.parameters, "parameters"), (uc.start, "start")):
            for var, value in table.items():
                key = f"units.{name}.{label}.{var}"
                vs = units[name].vars.resolve(var)
                if vs is None:
                    problems.add(sf, key, f"unit {name!r} has no variable {var!r}",
                                 close_matches(var, units[name].vars.names()))
                    continue
                if label == "parameters" and vs[0].causality != "parameter":
                    problems.add(sf, key, f"{var} is an {vs[0].causality}, not a parameter",
                                 "parameters; initial values go in start = {...}")
                    continue
                if not all(_settable_before_init(v) for v in vs):
                    problems.add(sf, key, f"{var} ({_dependency_text(vs[0])}, initial "
                                 f"{vs[0].initial}) has no settable start value",
                                 "parameters, inputs, and outputs with initial exact/approx")
                    continue
                vals = _value_for(problems, sf, key, vs, value)
                if vals is not None:
                    for v, x in zip(vs, vals):
                        start_values[name][v.name] = (v, x)
    for ref, value in sc.set.items():
        origin = sc.set_origin.get(ref, str(sc.path))
        key = f"set.{ref}" if origin == str(sc.path) else f"--set {ref}"
        u, vs = lookup(origin, key, ref)
        if vs is None:
            continue
        if not all(_settable_before_init(v) for v in vs):
            problems.add(origin, key, f"{ref} ({_dependency_text(vs[0])}) cannot be set "
                         "before the run", "parameters, inputs, and outputs with initial "
                         "exact/approx; change it during the run with an event")
            continue
        vals = _value_for(problems, origin, key, vs, value)
        if vals is not None:
            for v, x in zip(vs, vals):
                start_values[u][v.name] = (v, x)

    # ---- connections
    connections = []
    fed = {}
    for src, dst, ckey in sys_cfg.connections:
        su, svs = lookup(sf, f"{ckey}.from", src)
        du, dvs = lookup(sf, f"{ckey}.to", dst)
        if svs is None or dvs is None:
            continue
        bad = False
        for ref, vs, u, want, key in ((src, svs, su, "output", f"{ckey}.from"),
                                      (dst, dvs, du, "input", f"{ckey}.to")):
            if any(v.causality != want for v in vs):
                problems.add(sf, key, f"{ref} is an {vs[0].causality}, not an {want}",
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
            if (du, d.name) in fed:
                problems.add(sf, ckey, f"{du}.{d.name} is already connected in {fed[du, d.name]}",
                             "one connection into each input")
                break
            fed[du, d.name] = ckey
            connections.append((su, s, du, d))

    # ---- step order and algebraic loops
    order, init_order = _order(sys_cfg, units, connections, problems)

    # ---- duration and events
    n_steps = max(1, math.ceil(sc.duration / h - 1e-9))
    events = []
    for ev in sc.events:
        where = ev.key
        u, vs = lookup(sc.path, f"{where}.variable", ev.variable)
        if vs is None:
            continue
        v0 = vs[0]
        if v0.causality == "parameter" and v0.variability != "tunable":
            problems.add(sc.path, f"{where}.variable", f"{ev.variable} is a {v0.variability} "
                         "parameter and cannot be changed during the run",
                         "inputs, outputs and tunable parameters; set fixed parameters in [set]")
            continue
        if v0.causality not in ("input", "output", "parameter"):
            problems.add(sc.path, f"{where}.variable", f"{ev.variable} is a {v0.causality}",
                         "inputs, outputs and tunable parameters")
            continue
        if v0.type not in ("Real", "Integer", "Boolean"):
            problems.add(sc.path, f"{where}.variable", f"{ev.variable} is {v0.type}",
                         "Real, Integer or Boolean variables")
            continue
        if ev.action == "bias" and v0.type == "Boolean":
            problems.add(sc.path, f"{where}.action", f"cannot bias the Boolean {ev.variable}",
                         "override or reset")
            continue
        values = None
        if ev.action != "reset":
            values = _value_for(problems, sc.path, f"{where}.value", vs, ev.value)
            if values is None:
                continue
        step = math.ceil(ev.time / h - 1e-9)
        events.append(PlannedEvent(step, u, v0, vs, ev.action, values, where, ev.variable))
        if ev.duration is not None:
            rstep = math.ceil((ev.time + ev.duration) / h - 1e-9)
            events.append(PlannedEvent(rstep, u, v0, vs, "reset", None,
                                       f"{where}.duration", ev.variable))
    events.sort(key=lambda e: e.step)  # stable: file order within a step

    # ---- stop condition
    stop = None
    if sc.stop_when:
        u, vs = lookup(sc.path, "stop_when", sc.stop_when)
        if vs is not None:
            if len(vs) != 1 or vs[0].causality != "output":
                problems.add(sc.path, "stop_when", f"{sc.stop_when} is not a scalar output",
                             "a scalar output (Boolean, Integer or Real; true or non-zero stops)")
            else:
                stop = (u, vs[0])

    # ---- recording and metrics
    all_names = [f"{u}.{n}" for u, ru in units.items() for n, v in ru.vars.scalars.items()
                 if v.type in ("Real", "Integer", "Boolean")]
    record = []
    for i, pat in enumerate(sc.record_signals):
        rx = _glob(pat)
        hits = [n for n in all_names if rx.match(n)]
        if not hits:  # a whole vector by its name
            u, _, var = pat.partition(".")
            if u in units and var in units[u].vars.vectors:
                hits = [f"{u}.{n}" for n in units[u].vars.vectors[var]]
        if not hits and units:
            problems.add(sc.path, f"record.signals[{i}]", f"{pat!r} matches no variable",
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
            problems.add(sc.path, f"metrics.{name}", f"{expr!r} is not a reduction",
                         "FN(unit.variable) with FN one of " + ", ".join(REDUCTIONS) +
                         "; or FN(unit.variable, THRESHOLD) with FN one of " +
                         ", ".join(THRESHOLD_REDUCTIONS) + " and THRESHOLD >= 0")
            continue
        sig = m["sig"]
        if sig not in all_names:
            problems.add(sc.path, f"metrics.{name}", f"{sig!r} is not a scalar variable",
                         close_matches(sig, all_names, n=4))
            continue
        metrics[name] = (fn, sig, arg)
        if sig not in record:
            record.append(sig)

    # ---- per-unit seeds: a parameter named "seed" not set explicitly gets its own stream
    seeds = {}
    for name, ru in units.items():
        v = ru.vars.scalars.get("seed")
        if v is not None and v.causality == "parameter" and v.type == "Integer" \
                and "seed" not in start_values[name]:
            digest = hashlib.sha256(f"{sc.seed}:{name}".encode()).digest()
            seeds[name] = int.from_bytes(digest[:4], "little") % (2 ** 31 - 1)
            start_values[name]["seed"] = (v, seeds[name])

    if problems:
        return None
    return Plan(scenario=sc, system=sys_cfg, base_step=h, n_steps=n_steps,
                units={n: units[n] for n in order}, order=order, init_order=init_order,
                algorithm=sys_cfg.algorithm, connections=connections,
                start_values={u: list(d.values()) for u, d in start_values.items()},
                events=events, record=record, metrics=metrics, stop_when=stop, seeds=seeds)


def _order(sys_cfg: SystemConfig, units: dict, connections: list, problems: Problems):
    """Gauss-Seidel order from declared feedthrough, loops named; returns (order, init order)."""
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
    if loop:
        problems.add(sf, "connections", "algebraic loop at initialisation: " +
                     " -> ".join(loop + [loop[0]]),
                     "break the loop: connect an output that does not depend directly on an "
                     "input of its unit (declared dependencies)")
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
