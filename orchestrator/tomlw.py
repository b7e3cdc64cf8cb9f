"""A small TOML writer for the files valvesim writes (resolved scenarios and systems).

It writes what tomllib reads back to equal values: strings, booleans, integers, floats
(shortest round-trip repr), arrays of those, tables and arrays of tables.
"""
from __future__ import annotations

import math
import re

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else _str(k)


def _str(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
    out = "".join(c if ord(c) >= 0x20 else f"\\u{ord(c):04x}" for c in out)
    return f'"{out}"'


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(data: dict) -> str:
    """TOML text for ``data`` (a dict of plain values, tables and arrays of tables)."""
    lines: list[str] = []
    _table(lines, data, [])
    return "\n".join(lines).strip() + "\n"


def _is_aot(v):
    return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)


def _table(lines, data, path):
    plain = {k: v for k, v in data.items() if not isinstance(v, dict) and not _is_aot(v)}
    for k, v in plain.items():
        lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in data.items():
        if isinstance(v, dict):
            sub = path + [k]
            if any(not isinstance(x, dict) and not _is_aot(x) for x in v.values()) or not v:
                lines.append("")
                lines.append("[" + ".".join(_key(p) for p in sub) + "]")
            _table(lines, v, sub)
        elif _is_aot(v):
            for item in v:
                lines.append("")
                lines.append("[[" + ".".join(_key(p) for p in path + [k]) + "]]")
                _table(lines, item, path + [k])
