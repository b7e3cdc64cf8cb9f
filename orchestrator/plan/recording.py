"""Recording and metrics: the signals a run records and the metrics it reduces them to.
"""
from __future__ import annotations

import re

from ..errors import close_matches, quoted
from ..variables import NUMERIC
from .refs import glob_pattern

REDUCTIONS = ("final", "initial", "min", "max", "mean", "rms", "max_abs", "integral")
# reductions with a threshold argument: FN(unit.var, number)
THRESHOLD_REDUCTIONS = ("recovery_time",)
_METRIC = re.compile(r"^\s*(?P<fn>\w+)\(\s*(?P<sig>[^()\s,]+)\s*"
                     r"(?:,\s*(?P<arg>[-+0-9.eE]+)\s*)?\)\s*$")
# keys of metrics.json that the master writes itself: no scenario metric may take one
RESERVED_METRICS = ("status", "sim_time_s", "wall_time_s", "steps", "startup_wall_time_s",
                    "loop_wall_time_s", "process_startup_s", "base_step_s", "seed", "algorithm",
                    "real_time_factor", "stop_time_s", "stop_when", "failure", "profile")


def recording_of(sc, sys_cfg, units, problems) -> tuple[list, dict]:
    """The recorded scalars ("unit.scalar", from the glob patterns) and the metrics (name ->
    (fn, "unit.scalar", threshold or None)); a metric's signal is recorded too. A unit whose
    FMU could not be had has its own problem: nothing is said again of its variables."""
    failed = [u for u in sys_cfg.units if u not in units]
    for name in sys_cfg.labels:  # they go into metrics.json beside the master's own keys
        if name in RESERVED_METRICS:
            problems.add(sys_cfg.path, f"labels.{name}", f"{name!r} is a key that metrics.json "
                         "has of its own", "another name (not " + ", ".join(RESERVED_METRICS) +
                         ")")
    all_names = [f"{u}.{n}" for u, ru in units.items() for n, v in ru.vars.scalars.items()
                 if v.type in NUMERIC]
    texts = {f"{u}.{n}" for u, ru in units.items() for n, v in ru.vars.scalars.items()
             if v.type == "String"}
    record = []
    for i, pat in enumerate(sc.record_signals):
        rx = glob_pattern(pat)
        hits = [n for n in all_names if rx.match(n)] or ([pat] if pat in texts else [])
        if not hits:  # a whole vector by its name
            u, _, var = pat.partition(".")
            if u in units and var in units[u].vars.vectors:
                hits = [f"{u}.{n}" for n in units[u].vars.vectors[var]]
        only_texts = sorted(n for n in texts if rx.match(n))
        if not hits and only_texts:
            problems.add(sc.path, f"record.signals[{i}]", f"{quoted(pat)} matches only "
                         f"Strings ({', '.join(only_texts[:3])}"
                         f"{' and more' if len(only_texts) > 3 else ''}), and a String is "
                         "recorded by its exact name (a glob takes the numeric variables)",
                         "their exact names, e.g. " + only_texts[0])
            continue
        if not hits and units and not failed:
            problems.add(sc.path, f"record.signals[{i}]", f"{quoted(pat)} matches no variable",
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
            problems.add(sc.path, f"metrics.{name}", f"{quoted(expr)} is not a reduction",
                         "FN(unit.variable) with FN one of " + ", ".join(REDUCTIONS) +
                         "; or FN(unit.variable, THRESHOLD) with FN one of " +
                         ", ".join(THRESHOLD_REDUCTIONS) + " and THRESHOLD >= 0")
            continue
        sig = m["sig"]
        if name in sys_cfg.labels:
            problems.add(sc.path, f"metrics.{name}", f"{name!r} is a label of the system "
                         f"{sys_cfg.path.name} (metrics.json has it)", "another name")
            continue
        if name in RESERVED_METRICS:
            problems.add(sc.path, f"metrics.{name}", f"{name!r} is a key that metrics.json "
                         "has of its own", "another name (not " + ", ".join(RESERVED_METRICS) +
                         ")")
            continue
        if sig.split(".")[0] in failed:
            continue
        u, _, var = sig.partition(".")
        if sig not in all_names and u in units and var in units[u].vars.vectors:
            sig = tuple(f"{u}.{n}" for n in units[u].vars.vectors[var])  # its norm
        elif sig in texts:
            problems.add(sc.path, f"metrics.{name}", f"{quoted(sig)} is a String",
                         "a Real, Integer, Boolean or Enumeration variable (a reduction takes "
                         "numbers)")
            continue
        elif sig not in all_names:
            problems.add(sc.path, f"metrics.{name}", f"{quoted(sig)} is not a variable",
                         "a scalar, or a vector by its name (its Euclidean norm); " +
                         close_matches(sig, all_names, n=4))
            continue
        metrics[name] = (fn, sig, arg)
        record += [c for c in ((sig,) if isinstance(sig, str) else sig) if c not in record]
    return record, metrics
