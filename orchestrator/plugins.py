"""Plugins: what packages above the orchestrator add to it, found by their installed entry
points, so that the orchestrator imports none of them.

- ``valvesim.commands``: a module with ``add_commands(sub)`` (argparse subparsers, each with
  ``set_defaults(func=...)``) and optionally ``listing() -> list[(label, names)]`` for
  ``valvesim list``. The valve task (``valvetask``), ``analysis`` (plot) and ``benchmarks``
  register theirs in ``pyproject.toml``.
- ``valvesim.run_options``: a function ``(parser)`` that adds options to ``valvesim run``
  (analysis's ``--replay``);
- ``valvesim.after_run``: a function ``(plan, out, options) -> str | None`` called after every
  run (``valvesim run``, with its parsed options, and :func:`orchestrator.api.run`, with
  None); a text is a line for the run's summary (the valve task's contact sheet of the frames
  a run saved; the replay a ``--replay`` asked for).

A user's package adds its own the same way, in its own ``pyproject.toml``. A plugin that
cannot be loaded, or whose commands or hook fail, is left out with a one-line warning naming
its entry point: the other commands keep working.
"""
from __future__ import annotations

import sys
from importlib.metadata import entry_points

COMMANDS = "valvesim.commands"
RUN_OPTIONS = "valvesim.run_options"
AFTER_RUN = "valvesim.after_run"


_WARNED = set()  # (group, name, what): each warning once per process


def warn(ep, what: str, e: BaseException) -> None:
    """The one-line warning of a plugin left out (once per process)."""
    if (ep.group, ep.name, what) in _WARNED:
        return
    _WARNED.add((ep.group, ep.name, what))
    print(f"valvesim: warning: the plugin {ep.name} = {ep.value!r} (entry point group "
          f"{ep.group}) {what}: {type(e).__name__}: {e}; left out", file=sys.stderr)


_FOUND: dict = {}  # (group, the finder) -> what _loaded found: once a process


def _loaded(group: str) -> list:
    """(entry point, what it names, loaded) for each entry point of ``group``, in the order of
    their names; one that cannot be loaded is left out with a warning. Found once a process
    (reading every installed distribution's metadata cost 30 to 70 ms, paid after every run
    of a sweep's worker): a plugin installed while a process runs is seen by the next."""
    key = (group, entry_points)
    if key not in _FOUND:
        out = []
        for ep in sorted(entry_points(group=group), key=lambda ep: ep.name):
            try:
                out.append((ep, ep.load()))
            except Exception as e:
                warn(ep, "cannot be loaded", e)
        _FOUND[key] = out
    return list(_FOUND[key])


def command_groups() -> list:
    """(entry point, module) of each plugin that adds subcommands (``add_commands``)."""
    return _loaded(COMMANDS)


def add_plugin_commands(sub) -> None:
    """Each plugin's subcommands added to ``sub``; a plugin whose ``add_commands`` fails (a
    name already taken, say) is left out with a warning (what it added before stays)."""
    for ep, group in command_groups():
        try:
            group.add_commands(sub)
        except Exception as e:  # argparse.ArgumentError among them
            warn(ep, "cannot add its commands", e)


def add_run_options(parser) -> None:
    """Each plugin's options added to ``valvesim run``'s parser."""
    for ep, add in _loaded(RUN_OPTIONS):
        try:
            add(parser)
        except Exception as e:  # argparse.ArgumentError among them
            warn(ep, "cannot add its run options", e)


def listings() -> list[tuple[str, list[str]]]:
    """(label, names) rows that plugins add to ``valvesim list``."""
    rows = []
    for ep, group in command_groups():
        if hasattr(group, "listing"):
            try:
                rows += group.listing()
            except Exception as e:
                warn(ep, "cannot list its names", e)
    return rows


def after_run(plan, out, options=None) -> list[str]:
    """Every after-run hook called on the finished run in ``out`` (``options``: the run
    command's parsed options, None from the API); their lines. A hook that fails is said in a
    warning (the run's results are written already)."""
    lines = []
    for ep, hook in _loaded(AFTER_RUN):
        try:
            line = hook(plan, out, options)
        except Exception as e:
            warn(ep, f"failed after the run into {out}", e)
            continue
        if line:
            lines.append(line)
    return lines
