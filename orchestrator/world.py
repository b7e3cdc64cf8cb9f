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


def find_world(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or "/" in name_or_path:
        return p
    return WORLDS_DIR / f"{name_or_path}.toml"


def load_world(name_or_path: str, problems: Problems, where: str = "world") -> World | None:
    path = find_world(name_or_path)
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


def parse_world(text: str, problems: Problems, where: str = "world"):
    """(World, the effects chosen) of ``NAME`` or ``NAME:EFFECT,EFFECT``; (None, []) for the
    ideal world or after a problem (said)."""
    if text == IDEAL:
        return None, []
    name, _, chosen = text.partition(":")
    world = load_world(name, problems, where)
    if world is None:
        return None, []
    if not chosen:
        return world, list(world.effects)
    effects = [e.strip() for e in chosen.split(",")]
    unknown = [e for e in effects if e not in world.effects]
    if unknown:
        problems.add(where, "world", f"no effect {truncated(unknown[0], 60)!r} in "
                     f"{world.path.name}", ", ".join(world.effects))
        return None, []
    return world, effects


def world_sets(world: World, effects: list, units) -> list:
    """The (key, value, effect) the chosen effects set, for the units the system has."""
    out = []
    for name in effects:
        for key, value in world.effects[name].set.items():
            if key.partition(".")[0] in units:
                out.append((key, value, name))
    return out
