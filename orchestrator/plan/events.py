"""Time: the number of steps, the scenario's events as step indices, the stop condition.
"""
from __future__ import annotations

import math

from ..variables import parse_start, with_article
from .planned import MAX_STEPS, PlannedEvent
from .values import value_for


def n_steps_of(sc, h: float, problems, warnings) -> int:
    """The number of base steps of the run; more than a double counts exactly is refused, a
    duration that is no whole number of steps is rounded up, with a warning."""
    n = sc.duration / h
    if not n < MAX_STEPS:
        problems.add(sc.path, "duration", f"{sc.duration!r} s at a base step of {h!r} s is "
                     f"{n:.3g} steps, more than a double counts exactly (2^53)",
                     f"a duration below {MAX_STEPS * h:.6g} s")
        return 1
    steps = max(1, math.ceil(n - 1e-9))
    if abs(steps * h - sc.duration) > 1e-9 * max(1.0, sc.duration):
        warnings.append(f"{sc.path}: duration: {sc.duration!r} s is not a whole number of base "
                        f"steps of {h!r} s: the run takes {steps} steps, "
                        f"{round(steps * h, 9)!r} s")
    return steps


def events_of(sc, h, n_steps, units, start_values, fed, refs, problems, warnings) -> list:
    """The scenario's events as step indices (file order within a step), their variables and
    values checked; an event after the end is a warning."""
    events = []
    end = n_steps * h
    for ev in sc.events:
        where = ev.key
        file = ev.file or sc.path  # an extended scenario's events are named in their file
        u, vs = refs(file, f"{where}.variable", ev.variable)
        if vs is None:
            continue
        v0 = vs[0]
        if v0.causality == "parameter" and v0.variability != "tunable":
            problems.add(file, f"{where}.variable", f"{ev.variable} is a {v0.variability} "
                         "parameter and cannot be changed during the run",
                         "inputs, outputs and tunable parameters; set fixed parameters in [set]")
            continue
        if v0.causality not in ("input", "output", "parameter"):
            problems.add(file, f"{where}.variable", f"{ev.variable} is {with_article(v0.causality)}",
                         "inputs, outputs and tunable parameters")
            continue
        if ev.action == "bias" and v0.type not in ("Real", "Integer"):
            problems.add(file, f"{where}.action", f"cannot bias the {v0.type} "
                         f"{ev.variable}", "override or reset (a bias adds to a Real or an "
                         "Integer)")
            continue
        values = None
        if ev.action != "reset":
            bias = ev.action == "bias"
            values = value_for(problems, file, f"{where}.value", vs, ev.value,
                                check_range=not bias, whole=v0.causality == "parameter")
            if values is None:
                continue
            # a bias adds to the unmodified value: where that is known before the run (a
            # parameter, an input no connection feeds), the sum must be in range
            if bias and (v0.causality == "parameter" or
                         (v0.causality == "input" and (u, v0.name) not in fed)):
                base = [start_values[u].get(v.name, (v, parse_start(v)))[1] for v in vs]
                biased = [b + x for b, x in zip(base, values)]
                if value_for(problems, file, f"{where}.value", vs,
                              biased if len(vs) > 1 else biased[0],
                              whole=v0.causality == "parameter") is None:
                    continue
        if ev.time >= end:
            warnings.append(f"{sc.path}: {where}.time: {ev.time!r} s is at or after the end "
                            f"of the run ({end!r} s); the event never fires")
        step = math.ceil(ev.time / h - 1e-9)
        events.append(PlannedEvent(step, u, v0, vs, ev.action, values, where, ev.variable))
        if ev.duration is not None:
            rstep = math.ceil((ev.time + ev.duration) / h - 1e-9)
            events.append(PlannedEvent(rstep, u, v0, vs, "reset", None,
                                       f"{where}.duration", ev.variable))
    events.sort(key=lambda e: e.step)  # stable: file order within a step
    return events


def stop_condition(sc, refs, problems):
    """(unit, Var) of ``stop_when``, a scalar output, or None."""
    if not sc.stop_when:
        return None
    origin = sc.set_origin.get("stop_when")
    file, key = (origin, "--set stop_when") if origin else (sc.path, "stop_when")
    u, vs = refs(file, key, sc.stop_when)
    if vs is None:
        return None
    if len(vs) != 1 or vs[0].causality != "output" or vs[0].type in ("String", "Enumeration"):
        problems.add(file, key, f"{sc.stop_when} is " + (
            f"{with_article(vs[0].type)} output" if len(vs) == 1 and vs[0].causality == "output" else
            "not a scalar output") + (" (its items are numbers, none of them false: it would "
                                      "stop at once)" if vs[0].type == "Enumeration" else ""),
                     "a scalar output (Boolean, Integer or Real; true or non-zero stops)")
        return None
    return u, vs[0]
