"""Start values: the parameters and start values the system and the scenario set (files
included), the folder [record] frames fills in, the system's labels.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

from ..config import COMMAND_LINE, set_where
from ..errors import close_matches, quoted, truncated
from ..variables import SUPPORTED_TEXT, with_article
from .values import dependency_text, settable_before_init, value_for

FRAMES_PARAMETER = "frames_dir"  # the String parameter [record] frames = true fills in


def frames_of(sc, units, start_values, problems) -> list:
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


_LABEL_REF = re.compile(r"\{([^{}]*)\}")


def labels_of(sys_cfg, start_values, refs, problems) -> dict:
    """The system's labels; each "{unit.parameter}" in one is that scalar parameter's value
    in this run (as set, or its default), so that a result names, say, the vision mode it
    used. A label that is one reference alone keeps the value's type."""
    out = {}
    for name, text in sys_cfg.labels.items():
        key = f"labels.{name}"
        found = list(_LABEL_REF.finditer(text))
        rest = _LABEL_REF.sub("", text)
        if "{" in rest or "}" in rest:
            problems.add(sys_cfg.path, key, f"{quoted(text)} has an unmatched brace",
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
                problems.add(sys_cfg.path, key, f"{quoted(m[1])} is " + (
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


def start_values_of(sc, sys_cfg, units, fed, refs, problems) -> dict:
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
                    problems.add(f, key, f"{name}.{truncated(var, 60)} is a "
                                 f"{units[name].vars.unsupported[var]} variable, which "
                                 "valvesim does not move", SUPPORTED_TEXT)
                    continue
                if vs is None:
                    problems.add(f, key, f"unit {name!r} has no variable {quoted(var)}",
                                 close_matches(var, units[name].vars.names()))
                    continue
                if label == "parameters" and vs[0].causality != "parameter":
                    problems.add(f, key, f"{var} is {with_article(vs[0].causality)}, not a parameter",
                                 "parameters; initial values go in start = {...}")
                    continue
                if _not_settable(problems, f, key, var, name, vs, fed):
                    continue
                vals = value_for(problems, f, key, vs, value)
                if vals is not None and vs[0].file:
                    vals = _file_value(problems, f, key, vals[0], sf.parent)
                    if vals is not None:
                        table[var] = vals[0]  # the resolved system file names it absolutely
                if vals is not None:
                    for v, x in zip(vs, vals):
                        start_values[name][v.name] = (v, x)
    for ref, value in sc.set.items():
        origin, key = set_where(sc, ref)
        u, vs = refs(origin, key, ref)
        if vs is None or _not_settable(problems, origin, key, ref, u, vs, fed):
            continue
        vals = value_for(problems, origin, key, vs, value)
        if vals is not None and vs[0].file:
            base = Path.cwd() if origin == COMMAND_LINE else Path(origin).parent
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
        problems.add(file, key, f"{quoted(name)} names a file that {what} ({truncated(str(path))})",
                     f"a readable file, absolute or relative to {truncated(str(base))}")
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
    if all(settable_before_init(x) for x in vs):
        return False
    if v.causality == "local":
        what = f"{ref} is a local variable (computed inside the unit; it can be recorded, " \
            "not set)"
    elif v.causality == "output":
        what = f"{ref} is an output computed at initialisation (initial {v.initial}), not a " \
            "state with a start value"
    else:
        what = f"{ref} ({dependency_text(v)}) cannot be set before the run"
    problems.add(file, key, what, _SETTABLE)
    return True
