"""Worlds: named sets of parameter values, effect by effect, that a scenario runs in.

A world file (``orchestrator/worlds/NAME.toml``, or a path) has a ``description`` and one
table per effect, ``[effects.EFFECT]``, each with a ``description``, a ``source`` and a
``set`` table of ``"unit.variable" = value`` like a scenario's. A scenario (or ``--set``, or a
sweep) names its world with ``world``:

- ``"ideal"`` (the default): no world, the scenario's own values;
- ``"NAME"``: every effect of the world file NAME;
- ``"NAME:EFFECT,EFFECT"``: only those effects (the error budget's one at a time).

The world's values go over the scenario's ``[set]``; ``--set`` goes over both. A value for a
unit the system does not have is left out (a world describes every effect; a system without
the valve unit has no valve to make harder). The orchestrator knows nothing of what the
effects mean: a world is data.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .config import HERE, builtin_names, check_table, check_values, read_toml
from .errors import Problems, truncated


WORLDS_DIR = HERE / "worlds"
IDEAL = "ideal"
WORLD_SCHEMA = {"description": "str", "effects": "table"}
EFFECT_SCHEMA = {"description": "str", "source": "str", "set": "table"}


@dataclass
class Effect:
    name: str
    description: str
    source: str
    set: dict = field(default_factory=dict)


@dataclass
class World:
    path: Path
    description: str
    effects: dict  # name -> Effect, in the file's order


def find_world(name_or_path: str, folder: Path | None = None) -> Path:
    """A built-in world's file, or a path: a relative one from ``folder`` (the scenario's,
    for a world its file names) or the working directory."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or "/" in name_or_path:
        return p if p.is_absolute() or folder is None else folder / p
    return WORLDS_DIR / f"{name_or_path}.toml"


def load_world(name_or_path: str, problems: Problems, where: str = "world",
               folder: Path | None = None) -> World | None:
    path = find_world(name_or_path, folder)
    if not path.is_file():
        problems.add(where, "world", f"no world {truncated(name_or_path, 80)!r}",
                     f"{IDEAL!r}, a world file's path or a built-in world: " +
                     ", ".join(builtin_names(WORLDS_DIR)))
        return None
    data = read_toml(path, problems)
    if data is None:
        return None
    top = check_table(problems, path, "", data, WORLD_SCHEMA, required=("effects",))
    world = World(path=path, description=top.get("description", ""), effects={})
    for name, e in top.get("effects", {}).items():
        key = f"effects.{name}"
        if not isinstance(e, dict):
            problems.add(path, key, "not a table", "[effects.NAME] with description, source "
                         "and set")
            continue
        ec = check_table(problems, path, key + ".", e, EFFECT_SCHEMA,
                         required=("description", "source", "set"))
        world.effects[name] = Effect(name, ec.get("description", ""), ec.get("source", ""),
                                     check_values(problems, path, key + ".set.",
                                                   ec.get("set", {})))
    return world


def parse_world(text: str, problems: Problems, where: str = "world",
                folder: Path | None = None):
    """(World, the effects chosen, the canonical name) of ``NAME`` or ``NAME:EFFECT,EFFECT``
    (spaces dropped; the effects in the file's order); (None, [], "ideal") for the ideal world
    or after a problem (said)."""
    name, colon, chosen = (x.strip() for x in text.partition(":"))
    if name == IDEAL:
        if colon:
            problems.add(where, "world", f"{truncated(text, 80)!r}: the ideal world has no "
                         "effects", f"{IDEAL!r} alone, or a world's effects: NAME:EFFECT,...")
        return None, [], IDEAL
    world = load_world(name, problems, where, folder)
    if world is None:
        return None, [], IDEAL
    if not colon:
        return world, list(world.effects), name
    effects = [e.strip() for e in chosen.split(",")]
    unknown = [e for e in effects if e not in world.effects]
    if unknown or not chosen:
        problems.add(where, "world", (f"no effect {truncated(unknown[0], 60)!r} in "
                                      f"{world.path.name}" if chosen else
                                      f"{truncated(text, 80)!r}: no effect after the colon"),
                     ", ".join(world.effects) + f" (or none, and no colon: every effect "
                     f"of {world.path.name})")
        return None, [], IDEAL
    twice = sorted({e for e in effects if effects.count(e) > 1})
    if twice:
        problems.add(where, "world", f"{twice[0]!r} is named twice", "each effect once")
        return None, [], IDEAL
    ordered = [e for e in world.effects if e in effects]
    return world, ordered, f"{name}:{','.join(ordered)}"


def world_sets(world: World, effects: list, units) -> tuple[list, dict]:
    """(the (key, value, effect) the chosen effects set for the units the system has, the
    units it lacks -> the effects that name them)."""
    out, lacking = [], {}
    for name in effects:
        for key, value in world.effects[name].set.items():
            unit = key.partition(".")[0]
            if unit in units:
                out.append((key, value, name))
            else:
                lacking.setdefault(unit, [])
                if name not in lacking[unit]:
                    lacking[unit].append(name)
    return out, lacking
