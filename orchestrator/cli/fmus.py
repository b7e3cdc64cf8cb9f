"""FMUs and systems: ``valvesim build``, ``info`` and ``list``.
"""
from __future__ import annotations

from pathlib import Path

from models.framework.build import build_fmu, builtin_units, fmu_dir_origin, is_fresh

from ..config import SCENARIOS_DIR, SYSTEMS_DIR, ScenarioConfig, builtin_names, load_system
from ..errors import Problems, os_error_text, truncated
from ..plan import make_plan
from ..plugins import listings
from ..sweep import SWEEPS_DIR
from ..variables import UnitVars, read_unit_vars
from .common import fail


def cmd_build(args) -> int:
    names = args.units or builtin_units()
    unknown = [u for u in names if u not in builtin_units()]
    if unknown:
        return fail(f"unknown unit(s) {', '.join(truncated(u, 60) for u in unknown)}; allowed: "
                     + ", ".join(builtin_units()))
    if args.dest:
        dest, origin = Path(args.dest), "--dest"
    else:
        dest, origin = fmu_dir_origin()
    for u in names:
        target = dest / f"{u}.fmu"
        try:
            fresh = is_fresh(target, u)
            path = build_fmu(u, dest, force=args.force)
        except OSError as e:
            return fail(f"{origin} {truncated(str(dest), 300)}: cannot write the FMU of {u}: "
                         f"{os_error_text(e)}")
        state = "up to date" if fresh and not args.force else "built, validated"
        print(f"{u:<14} {path}  ({state})")
    return 0


def _print_enumerations(uv) -> None:
    """Each Enumeration type the FMU's variables use, with its items (a value by number or
    by name: the names are here)."""
    seen = {}
    for v in uv.scalars.values():
        if v.type == "Enumeration" and v.enum_type not in seen:
            seen[v.enum_type] = v.items or {}
    if seen:
        print("\nenumerations:")
        for name, items in seen.items():
            print(f"  {name or '(unnamed)'}: " + ", ".join(f"{x} {n}" for n, x in items.items()))


def _type_text(v) -> str:
    """A variable's type as its modelDescription names it, an Enumeration's type beside."""
    return v.fmi_type + (f" ({v.enum_type})" if v.enum_type else "")


def _fmu_table(md) -> list[tuple]:
    uv = UnitVars(md)
    rows, done = [], set()
    for name, v in uv.scalars.items():
        if name in done:
            continue
        base = None
        for b, elems in uv.vectors.items():
            if name == elems[0]:
                base = b
        if base is not None:
            elems = [uv.scalars[n] for n in uv.vectors[base]]
            done.update(uv.vectors[base])
            units = sorted({e.unit for e in elems})
            starts = ["" if e.start is None else str(e.start) for e in elems]
            shown = starts[0] if len(set(starts)) == 1 else " ".join(starts)
            rows.append((f"{base}[1..{len(elems)}]", v.causality, _type_text(v),
                         units[0] if len(units) == 1 else ",".join(units),
                         shown if len(shown) <= 24 else "(varies)", v.description))
        else:
            done.add(name)
            rows.append((name, v.causality, _type_text(v), v.unit,
                         "" if v.start is None else str(v.start), v.description))
    order = {"input": 0, "output": 1, "parameter": 2, "local": 3}
    rows.sort(key=lambda r: order.get(r[1], 4))
    return rows


def _print_table(rows, header):
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header) - 1)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths) + "  {}"
    print(fmt.format(*header))
    for r in rows:
        print(fmt.format(*[str(x) for x in r]))


def cmd_info(args) -> int:
    target = args.target
    p = Path(target)
    header = ("name", "causality", "type", "unit", "start", "description")
    if p.suffix == ".fmu" or target in builtin_units():
        if p.suffix == ".fmu" and not p.is_file():
            return fail(f"{truncated(str(p), 300)}: FMU file not found")
        try:
            path = p if p.suffix == ".fmu" else build_fmu(target)
        except OSError as e:
            where, origin = fmu_dir_origin()
            return fail(f"{origin} {truncated(str(where), 300)}: cannot write the FMU of {target}: "
                         f"{os_error_text(e)}")
        problems = Problems()
        uv = read_unit_vars(path, path, "", problems)
        problems.raise_if_any()
        md = uv.md
        print(f"{md.modelName}: {md.description or ''}\n  {path} (FMI {md.fmiVersion}, "
              f"{'co-simulation' if md.coSimulation else 'model exchange'})\n")
        _print_table(_fmu_table(md), header)
        _print_enumerations(uv)
        return 0
    sys_path = p if p.suffix == ".toml" else SYSTEMS_DIR / f"{target}.toml"
    if not sys_path.is_file():
        return fail(f"{truncated(target, 200)!r} is neither an .fmu file, a built-in unit, nor a "
                     "system file; "
                     f"allowed: a .fmu path, a system .toml, a unit ({', '.join(builtin_units())})"
                     f" or a built-in system ({', '.join(builtin_names(SYSTEMS_DIR))})")
    problems = Problems()
    sy = load_system(sys_path, problems)
    if sy is None:
        problems.raise_if_any()
    # the system's own problems and those its FMUs show, all at once (as validate says them)
    sc = ScenarioConfig(path=sys_path, system=str(sys_path), duration=sy.base_step,
                        record_signals=[], system_config=sy)
    plan = make_plan(sc, problems)
    problems.raise_if_any()
    print(f"system {sys_path}: {len(plan.units)} units, {plan.algorithm}, base step "
          f"{plan.base_step} s, order {' -> '.join(plan.order)}")
    for name, ru in plan.units.items():
        print(f"\n[{name}] {ru.builtin or ru.fmu_path}, step {ru.step_mult * plan.base_step} s")
        _print_table(_fmu_table(ru.vars.md), header)
        _print_enumerations(ru.vars)
    print("\nconnections:")
    for a, b, _ in sy.connections:
        print(f"  {a} -> {b}")
    return 0


def cmd_list(args) -> int:
    print("units:      " + ", ".join(builtin_units()))
    print("systems:    " + ", ".join(builtin_names(SYSTEMS_DIR)))
    print("scenarios:  " + ", ".join(builtin_names(SCENARIOS_DIR)))
    print("sweeps:     " + ", ".join(builtin_names(SWEEPS_DIR)))
    for label, names in listings():
        print(f"{label + ':':<12}" + ", ".join(names))
    return 0


def add_commands(sub) -> None:
    """The subcommands of this group, each with its arguments."""
    p = sub.add_parser("build", help="build the built-in units' FMUs (cached by source hash)")
    p.add_argument("units", nargs="*", help="units to build (default: all)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--dest", help="folder for the FMUs (default: $VALVESIM_FMU_DIR, else fmus/ of a "
                   "source checkout, else ~/.cache/valvesim/fmus)")
    p.set_defaults(func=cmd_build)
    p = sub.add_parser("info", help="table of an FMU's, unit's or system's ports with units")
    p.add_argument("target", help="a .fmu file, a built-in unit, or a system file or name")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("list", help="list built-in units, systems and scenarios")
    p.set_defaults(func=cmd_list)
