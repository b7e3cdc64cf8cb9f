"""References to variables in the files (`unit.var`, `unit.vec[i]`, globs) resolved against
the units' variables.
"""
from __future__ import annotations

import re

from ..config import SystemConfig
from ..errors import Problems, close_matches, quoted, truncated
from ..variables import SUPPORTED_TEXT


def glob_pattern(pattern: str) -> re.Pattern:
    """Glob with * and ? only: brackets are literal, as in structured names x[1]."""
    return re.compile("^" + re.escape(pattern).replace(r"\*", ".*").replace(r"\?", ".") + "$")


def _split_ref(ref: str):
    if "." not in ref:
        return None, ref
    return ref.split(".", 1)


class Refs:
    """Looks up ``unit.variable`` references among the resolved units, adding problems."""

    def __init__(self, sys_cfg: SystemConfig, units: dict, problems: Problems):
        self.sys_cfg, self.units, self.problems = sys_cfg, units, problems

    def __call__(self, file, key, ref):
        """(unit, [Var, ...]) of ``ref``, or (None, None) with the problem added."""
        u, var = _split_ref(ref)
        if u is None:
            self.problems.add(file, key, f"{quoted(ref)} is not unit.variable", "unit.variable")
            return None, None
        if u not in self.units:
            if u not in self.sys_cfg.units:
                self.problems.add(file, key, f"unknown unit {quoted(u)} in {quoted(ref, 80)}",
                                  close_matches(u, self.sys_cfg.units))
            return None, None  # a unit whose FMU failed: its own problem says so
        vs = self.units[u].vars.resolve(var)
        if vs is None and var in self.units[u].vars.unsupported:
            self.problems.add(file, key, f"{u}.{truncated(var, 60)} is a "
                              f"{self.units[u].vars.unsupported[var]} variable, which valvesim "
                              "does not move", SUPPORTED_TEXT)
            return None, None
        if vs is None:
            self.problems.add(file, key, f"unit {u!r} has no variable {quoted(var)}",
                              close_matches(var, self.units[u].vars.names()))
            return None, None
        return u, vs
