"""System and scenario files (TOML): load into plain dataclasses, check every key and type.

This stage knows the files' shape only; what needs the FMUs (variables, sizes, loops) is checked
in :mod:`orchestrator.plan`. Every problem is collected, none stops the check early.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import Problems, truncated

HERE = Path(__file__).resolve().parent
SYSTEMS_DIR = HERE / "systems"
SCENARIOS_DIR = HERE / "scenarios"
ALGORITHMS = ("gauss-seidel", "jacobi")
ACTIONS = ("override", "bias", "reset")
COMMAND_LINE = "command line (--set)"  # the origin of a value set by --set
SCENARIO_TOP_KEYS = ("seed", "duration", "stop_when", "description", "world", "method")


@dataclass
class UnitConfig:
    name: str
    fmu: str
    step: float | None = None
    parameters: dict = field(default_factory=dict)
    start: dict = field(default_factory=dict)
    description: str = ""
    # where a value or the step came from when not this file's units.NAME table (an SSP's
    # parameter or annotation): name or "step" -> (file, key), for messages
    origins: dict = field(default_factory=dict)


@dataclass
class SystemConfig:
    path: Path
    base_step: float
    algorithm: str = "gauss-seidel"
    order: list | None = None
    units: dict = field(default_factory=dict)  # name -> UnitConfig, in file order
    connections: list = field(default_factory=list)  # (from, to, key)
    description: str = ""
    labels: dict = field(default_factory=dict)  # name -> str, copied into every metrics.json
    # what a viewer draws of the system (analysis.replay reads it); the master passes it on to
    # the results folder's system.toml and reads nothing of it
    replay: dict = field(default_factory=dict)


@dataclass
class Event:
    time: float
    variable: str
    action: str
    value: object = None
    duration: float | None = None
    key: str = ""  # where it came from, for messages
    name: str | None = None  # for events.NAME.FIELD overrides (sweeps)
    file: str | None = None  # the scenario file it came from (a base's, for one extended)


@dataclass
class ScenarioConfig:
    path: Path
    system: str
    duration: float
    description: str = ""
    seed: int = 0
    stop_when: str | None = None
    world: str = "ideal"  # a world's name (orchestrator.world): its effects' values over set
    method: str = "paper"  # a method's name (orchestrator.world): its fixes' over the world's
    set: dict = field(default_factory=dict)  # "unit.var" -> value
    set_origin: dict = field(default_factory=dict)  # "unit.var" -> file or "--set"
    set_prefix: dict = field(default_factory=dict)  # "unit.var" -> its key's prefix in a
    #                                                  world's or a method's file
    events: list = field(default_factory=list)
    record_signals: list = field(default_factory=lambda: ["*"])
    record_every: int = 1
    record_frames: bool = False  # units with a frames_dir parameter save frames in the run
    record_format: str = "csv"  # the trace's file: trace.csv, or trace.parquet (TRACE_FORMATS)
    metrics: dict = field(default_factory=dict)  # name -> "fn(unit.var)"
    system_config: SystemConfig | None = None


# ---------------------------------------------------------------------------- type checks
def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_value(v):
    if isinstance(v, list):
        return len(v) > 0 and all(_is_number(x) or isinstance(x, bool) for x in v)
    return _is_number(v) or isinstance(v, (bool, str))  # a string: for a String parameter


KINDS = {
    "number": (_is_number, "a number"),
    "positive": (lambda v: _is_number(v) and math.isfinite(v) and v > 0, "a number > 0"),
    "nonneg": (lambda v: _is_number(v) and math.isfinite(v) and v >= 0, "a number >= 0"),
    "int>=0": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
               "an integer >= 0"),
    "int>=1": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,
               "an integer >= 1"),
    "seed": (lambda v: isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2 ** 63,
             "an integer from 0 to 2^63 - 1"),
    "str": (lambda v: isinstance(v, str), "a string"),
    "name": (lambda v: isinstance(v, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", v)
             is not None, "a name of letters, digits and _ (not starting with a digit)"),
    "bool": (lambda v: isinstance(v, bool), "true or false"),
    "strlist": (lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v),
                "an array of strings"),
    "table": (lambda v: isinstance(v, dict), "a table"),
    "tables": (lambda v: isinstance(v, list) and all(isinstance(x, dict) for x in v),
               "an array of tables ([[...]])"),
    "value": (_is_value, "a number, a boolean, a string, or an array of numbers or booleans"),
    "event_value": (_is_value, "a number, a boolean, a string (a String's value, an "
                    "Enumeration's item by name), or an array of numbers or booleans"),
}


def check_table(problems: Problems, file, prefix: str, table: dict, schema: dict,
                 required=()):
    """Check keys and types of ``table`` against ``schema`` (key -> kind); returns a dict of
    the keys that passed."""
    ok = {}
    for key, value in table.items():
        where = f"{prefix}{key}"
        if key not in schema:
            problems.add(file, where, "unknown key", ", ".join(schema))
            continue
        test, text = KINDS[schema[key]]
        if not test(value):
            problems.add(file, where, f"{value!r} is not {text}", text)
            continue
        ok[key] = value
    for key in required:
        if key not in table:
            problems.add(file, f"{prefix}{key}", "missing (required)",
                         KINDS[schema[key]][1])
    return ok


def check_values(problems, file, prefix, table):
    out = {}
    for k, v in table.items():
        if not _is_value(v):
            problems.add(file, f"{prefix}{k}", f"{v!r} is not a value", KINDS["value"][1])
        else:
            out[k] = v
    return out


def read_toml(path: Path, problems: Problems) -> dict | None:
    try:
        with open(path, "rb") as f:
            data = f.read()
        if data.startswith(b"\xef\xbb\xbf"):  # an editor's UTF-8 byte-order mark
            problems.add(path, "", "starts with a UTF-8 byte-order mark (EF BB BF), which TOML "
                         "does not allow", "UTF-8 text without a BOM (save it as \"UTF-8\", "
                         "not \"UTF-8 with BOM\")")
            return None
        return tomllib.loads(data.decode("utf-8"))
    except FileNotFoundError:
        problems.add(path, "", "file not found")
    except IsADirectoryError:
        problems.add(path, "", "is a directory, not a TOML file")
    except tomllib.TOMLDecodeError as e:
        problems.add(path, "", f"not valid TOML: {e}")
    except UnicodeDecodeError as e:
        problems.add(path, "", f"not UTF-8 text: {e}")
    except RecursionError:
        problems.add(path, "", "not valid TOML: nested too deeply")
    except OSError as e:
        problems.add(path, "", f"cannot be read: {e.strerror or e}")
    return None


# ---------------------------------------------------------------------------- system
SYSTEM_SCHEMA = {"description": "str", "master": "table", "units": "table",
                 "connections": "tables", "labels": "table", "replay": "table"}
MASTER_SCHEMA = {"base_step": "positive", "algorithm": "str", "order": "strlist"}
UNIT_SCHEMA = {"fmu": "str", "step": "positive", "parameters": "table", "start": "table",
               "description": "str"}
CONNECTION_SCHEMA = {"from": "str", "to": "str"}


def load_system(path: Path, problems: Problems) -> SystemConfig | None:
    path = Path(path)
    data = read_toml(path, problems)
    if data is None:
        return None
    top = check_table(problems, path, "", data, SYSTEM_SCHEMA, required=("master", "units"))
    master = check_table(problems, path, "master.", top.get("master", {}), MASTER_SCHEMA,
                          required=("base_step",) if "master" in top else ())
    algorithm = master.get("algorithm", "gauss-seidel")
    if algorithm not in ALGORITHMS:
        problems.add(path, "master.algorithm", f"{algorithm!r} is not an algorithm",
                     ", ".join(ALGORITHMS))
    sys_cfg = SystemConfig(path=path, base_step=master.get("base_step", 0.01),
                           algorithm=algorithm, order=master.get("order"),
                           description=top.get("description", ""))
    for name, value in top.get("labels", {}).items():
        if not isinstance(value, str) or not name.isidentifier():
            problems.add(path, f"labels.{name}", f"{value!r} is not a string label" if
                         name.isidentifier() else "not an identifier",
                         'name = "text" (a string; the name a letter, digits and _)')
        else:
            sys_cfg.labels[name] = value
    sys_cfg.replay = dict(top.get("replay", {}))
    units = top.get("units", {})
    if "units" in top and not units:
        problems.add(path, "units", "no units declared", "[units.NAME] tables")
    for name, u in units.items():
        key = f"units.{name}"
        if not isinstance(u, dict):
            problems.add(path, key, f"{u!r} is not a table", "a [units.NAME] table")
            continue
        if not name.replace("_", "a").isalnum() or not name[0].isalpha():
            problems.add(path, key, f"unit name {name!r} is not an identifier",
                         "letters, digits and _, starting with a letter")
        uc = check_table(problems, path, key + ".", u, UNIT_SCHEMA, required=("fmu",))
        sys_cfg.units[name] = UnitConfig(
            name=name, fmu=uc.get("fmu", ""), step=uc.get("step"),
            parameters=check_values(problems, path, key + ".parameters.",
                                     uc.get("parameters", {})),
            start=check_values(problems, path, key + ".start.", uc.get("start", {})),
            description=uc.get("description", ""))
    for i, c in enumerate(top.get("connections", [])):
        key = f"connections[{i}]"
        cc = check_table(problems, path, key + ".", c, CONNECTION_SCHEMA,
                          required=("from", "to"))
        if "from" in cc and "to" in cc:
            sys_cfg.connections.append((cc["from"], cc["to"], key))
    return sys_cfg


# ---------------------------------------------------------------------------- scenario
SCENARIO_SCHEMA = {"system": "str", "description": "str", "seed": "seed", "world": "str",
                   "method": "str", "extends": "str",
                   "duration": "positive", "stop_when": "str", "set": "table",
                   "events": "tables", "record": "table", "metrics": "table"}
EVENT_SCHEMA = {"time": "nonneg", "variable": "str", "action": "str", "value": "event_value",
                "duration": "positive", "name": "name"}
EVENT_FIELDS = ("time", "value", "duration")  # what events.NAME.FIELD may set
RECORD_SCHEMA = {"signals": "strlist", "every": "int>=1", "frames": "bool", "format": "str"}
TRACE_FORMATS = ("csv", "parquet")  # [record] format: the trace's file (results.py)
RECORD_SETS = ("record.frames", "record.format")  # the [record] keys a --set may change


def load_scenario(path: Path, problems: Problems, chain: tuple = ()) -> ScenarioConfig | None:
    """A scenario file, checked. One that ``extends`` another (a built-in name, or a path from
    its own folder) is that one, checked as a scenario of its own (its problems named in its
    file), with this file's keys over it: top keys replaced, the set, record and metrics
    tables merged key by key, the events appended."""
    path = Path(path)
    if path.suffix.lower() in (".ssp", ".ssd"):
        problems.add(path, "", "an SSP system, not a scenario",
                     f'a scenario .toml that names it: system = "{truncated(path.name, 80)}" and a '
                     "duration (README, Scenario files)")
        return None
    data = read_toml(path, problems)
    if data is None:
        return None
    base = None
    if "extends" in data:
        base = _base_of(path, data["extends"], problems, chain + (path.resolve(),))
        if base is None:
            return None
    top = check_table(problems, path, "", data, SCENARIO_SCHEMA,
                      required=() if base else ("system", "duration"))
    if base is None:
        sc = ScenarioConfig(path=path, system=top.get("system", ""),
                            duration=top.get("duration", 1.0))
    else:
        sc = base
        sc.path = path
    for key in ("system", "duration", "description", "seed", "stop_when", "world", "method"):
        if key in top:
            setattr(sc, key, top[key])
    own = check_values(problems, path, "set.", top.get("set", {}))
    sc.set.update(own)
    sc.set_origin.update({k: str(path) for k in own})
    _events(sc, path, top.get("events", []), problems)
    rec = check_table(problems, path, "record.", top.get("record", {}), RECORD_SCHEMA)
    if "signals" in rec:
        sc.record_signals = rec["signals"]
    sc.record_every = rec.get("every", sc.record_every)
    sc.record_frames = rec.get("frames", sc.record_frames)
    if "format" in rec:
        _record_format(sc, rec["format"], problems, str(path), "record.format")
    for name, expr in top.get("metrics", {}).items():
        if not isinstance(expr, str):
            problems.add(path, f"metrics.{name}", f"{expr!r} is not a string",
                         'a reduction such as "max_abs(unit.variable)"')
        else:
            sc.metrics[name] = expr
    return sc


def _base_of(path: Path, name, problems: Problems, chain: tuple) -> ScenarioConfig | None:
    """The scenario ``path`` extends, loaded and checked on its own; its relative system
    path made absolute from its own folder."""
    if not isinstance(name, str) or not name:
        problems.add(path, "extends", f"{name!r} is not a scenario's name",
                     "a built-in scenario's name or a path to a scenario .toml")
        return None
    looks_like_path = name.endswith(".toml") or "/" in name
    base_path = (Path(name) if Path(name).is_absolute() else path.parent / name) \
        if looks_like_path else SCENARIOS_DIR / f"{name}.toml"
    if not base_path.is_file():
        problems.add(path, "extends", f"no scenario {truncated(name, 80)!r}" +
                     (f" (from its folder: {truncated(str(base_path), 200)})"
                      if looks_like_path else ""),
                     "a path from this file's folder to a scenario .toml, or a built-in "
                     "scenario: " + ", ".join(builtin_names(SCENARIOS_DIR)))
        return None
    if base_path.resolve() in chain:
        problems.add(path, "extends", f"{truncated(name, 80)!r} extends this scenario again "
                     "(a cycle)", "a chain of scenarios that ends")
        return None
    base = load_scenario(base_path, problems, chain)
    if base is None:
        return None
    system = Path(base.system)
    if (base.system.endswith(".toml") or "/" in base.system) and not system.is_absolute():
        base.system = str((base_path.parent / system).resolve())
    return base


def _events(sc: ScenarioConfig, path: Path, events: list, problems: Problems) -> None:
    """The file's [[events]], checked, after those ``sc`` has (a base's)."""
    for i, e in enumerate(events):
        key = f"events[{i}]"
        ec = check_table(problems, path, key + ".", e, EVENT_SCHEMA,
                         required=("time", "variable", "action"))
        action = ec.get("action")
        if action is not None and action not in ACTIONS:
            problems.add(path, key + ".action", f"{action!r} is not an action", ", ".join(ACTIONS))
            continue
        if action in ("override", "bias") and "value" not in e:
            problems.add(path, key + ".value", f"missing: action {action!r} needs a value",
                         KINDS["event_value"][1])
            continue
        if action == "reset" and ("value" in ec or "duration" in ec):
            problems.add(path, key, "a reset takes neither value nor duration",
                         "time, variable, action and name")
            continue
        if action == "bias" and isinstance(ec.get("value"), bool):
            problems.add(path, key + ".value", "a bias cannot be a boolean", "a number")
            continue
        if action in ("override", "bias") and "value" not in ec:
            continue  # its value had the wrong type: said above
        if {"time", "variable", "action"} <= set(ec):
            name = ec.get("name")
            if name is not None and any(x.name == name for x in sc.events):
                problems.add(path, key + ".name", f"{name!r} names an earlier event too",
                             "a name of its own")
            sc.events.append(Event(time=float(ec["time"]), variable=ec["variable"],
                                   action=action, value=ec.get("value"),
                                   duration=ec.get("duration"), key=key, name=name,
                                   file=str(path)))


def set_where(sc: ScenarioConfig, ref: str) -> tuple[str, str]:
    """(the file, the key) a value of the scenario's set came from: the scenario's [set], a
    world's effect or --set."""
    origin = sc.set_origin.get(ref, str(sc.path))
    if origin == COMMAND_LINE:
        return origin, f"--set {truncated(ref)}"
    if ref in sc.set_prefix:
        return origin, sc.set_prefix[ref] + truncated(ref)
    return origin, f"set.{truncated(ref)}"  # the scenario's file, or the one it extends


def parse_set_option(text: str, problems: Problems) -> tuple[str, object] | None:
    """``unit.variable=value`` (or ``duration=20``) from the command line; the value is TOML."""
    where = f"--set {truncated(text.split('=', 1)[0], 80)}"
    if "=" not in text:
        problems.add("command line (--set)", where, "no '=' in the override",
                     "unit.variable=value or one of " + ", ".join(SCENARIO_TOP_KEYS) + "=value")
        return None
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        if key in ("stop_when", "description", "world", "method"):
            value = raw
        else:
            problems.add("command line (--set)", where, f"value {truncated(raw, 60)!r} is not a "
                         "TOML value" + (" (nested too deeply)" if raw.count("[") > 500 else ""),
                         "a number, true/false, an array [1.0, 2.0] or a quoted string")
            return None
    return key, value


def _record_format(sc: ScenarioConfig, value, problems: Problems, where: str, key: str) -> bool:
    """[record] format (or --set record.format): one of TRACE_FORMATS; Parquet needs pyarrow."""
    if value not in TRACE_FORMATS:
        problems.add(where, key, f"{truncated(repr(value), 60)} is not a trace format",
                     " or ".join(f'"{f}"' for f in TRACE_FORMATS))
        return False
    if value == "parquet":
        try:
            import pyarrow.parquet  # noqa: F401
        except ImportError:
            problems.add(where, key, "Parquet traces need pyarrow, which is not installed",
                         "pip install 'valvesim[parquet]', or format = \"csv\" (the default)")
            return False
    sc.record_format = value
    return True


def apply_sets(sc: ScenarioConfig, sets: list[tuple[str, object]], problems: Problems):
    """Apply ``--set`` overrides onto a loaded scenario (they win over the file's [set])."""
    for key, value in sets:
        where = f"--set {key}"
        if key in SCENARIO_TOP_KEYS:
            kind = {"seed": "seed", "duration": "positive", "stop_when": "str",
                    "description": "str", "world": "str", "method": "str"}[key]
            test, text = KINDS[kind]
            if not test(value):
                problems.add("command line (--set)", where, f"{value!r} is not {text}", text)
            else:
                setattr(sc, key, value)
                sc.set_origin[key] = COMMAND_LINE
        elif key.startswith("events."):
            _set_event(sc, key, value, problems)
        elif key == "record.frames":  # a sweep's runs without the frames, a run with them
            if not isinstance(value, bool):
                problems.add("command line (--set)", where, f"{value!r} is not true or false",
                             "true or false")
            else:
                sc.record_frames = value
                sc.set_origin[key] = COMMAND_LINE
        elif key == "record.format":  # a sweep's traces in Parquet
            if _record_format(sc, value, problems, "command line (--set)", where):
                sc.set_origin[key] = COMMAND_LINE
        elif "." in key:
            if not _is_value(value):
                problems.add("command line (--set)", where, f"{value!r} is not a value",
                             KINDS["value"][1])
            else:
                sc.set[key] = value
                sc.set_origin[key] = COMMAND_LINE
        else:
            problems.add("command line (--set)", where, "not a unit.variable",
                         "unit.variable=value, events.NAME.FIELD=value, record.frames=true|"
                         "false, record.format=\"csv\"|\"parquet\" or one of " +
                         ", ".join(SCENARIO_TOP_KEYS))


def _set_event(sc: ScenarioConfig, key: str, value, problems: Problems) -> None:
    """``events.NAME.FIELD = value``: the time, value or duration of the named event."""
    where = f"--set {key}"
    _, _, rest = key.partition(".")
    name, _, field_ = rest.rpartition(".")
    named = {e.name: e for e in sc.events if e.name}
    if name not in named:
        problems.add("command line (--set)", where, f"no event named {name!r} in "
                     f"{sc.path.name}", "events.NAME.FIELD with NAME one of: " +
                     (", ".join(sorted(named)) or "(none: give an event a name = \"...\")"))
        return
    if field_ not in EVENT_FIELDS:
        problems.add("command line (--set)", where, f"{field_!r} is not a field an override "
                     "may set", ", ".join(EVENT_FIELDS))
        return
    e = named[name]
    kind = {"time": "nonneg", "value": "event_value", "duration": "positive"}[field_]
    test, text = KINDS[kind]
    if not test(value) or (field_ == "value" and e.action == "bias" and isinstance(value, bool)):
        problems.add("command line (--set)", where, f"{value!r} is not {text}", text)
        return
    if field_ == "duration" and e.action == "reset":
        problems.add("command line (--set)", where, "a reset takes no duration",
                     "time, for a reset")
        return
    setattr(e, field_, float(value) if field_ == "time" else value)


def builtin_names(directory: Path) -> list[str]:
    return sorted(p.stem for p in directory.glob("*.toml"))


def find_scenario(name_or_path: str) -> Path:
    """A path as given if it exists (or looks like a path), else a built-in scenario's file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists() or "/" in name_or_path:
        return p
    return SCENARIOS_DIR / f"{name_or_path}.toml"


def find_system(name_or_path: str, relative_to: Path) -> Path:
    p = Path(name_or_path)
    if p.suffix.lower() in (".toml", ".ssp", ".ssd") or "/" in name_or_path:
        return p if p.is_absolute() else (relative_to.parent / p)
    return SYSTEMS_DIR / f"{name_or_path}.toml"
