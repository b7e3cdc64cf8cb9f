"""Plugins: what packages above the orchestrator add to it, found by their installed entry
points, so that the orchestrator imports none of them.

- ``valvesim.commands``: a module with ``add_commands(sub)`` (argparse subparsers, each with
  ``set_defaults(func=...)``) and optionally ``listing() -> list[(label, names)]`` for
  ``valvesim list``. The valve task (``valvetask``), ``analysis`` (plot) and ``benchmarks``
  register theirs in ``pyproject.toml``.
- ``valvesim.after_run``: a function ``(plan, out) -> str | None`` called after every run
  (``valvesim run`` and :func:`orchestrator.api.run`); a text is a line for the run's summary
  (the valve task's contact sheet of the frames a run saved).

A user's package adds its own the same way, in its own ``pyproject.toml``.
"""
from __future__ import annotations

from importlib.metadata import entry_points

COMMANDS = "valvesim.commands"
AFTER_RUN = "valvesim.after_run"


def _loaded(group: str) -> list:
    """What the entry points of ``group`` name, loaded, in the order of their names."""
    return [ep.load() for ep in sorted(entry_points(group=group), key=lambda ep: ep.name)]


def command_groups() -> list:
    """The modules that add subcommands (``add_commands``)."""
    return _loaded(COMMANDS)


def listings() -> list[tuple[str, list[str]]]:
    """(label, names) rows that plugins add to ``valvesim list``."""
    rows = []
    for group in command_groups():
        if hasattr(group, "listing"):
            rows += group.listing()
    return rows


def after_run(plan, out) -> list[str]:
    """Every after-run hook called on the finished run in ``out``; their lines."""
    return [line for hook in _loaded(AFTER_RUN) if (line := hook(plan, out))]
