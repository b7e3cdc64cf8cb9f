"""Value checks: whether a value from a file can be a variable's (its type, range, items).
"""
from __future__ import annotations

import math

from ..errors import truncated
from ..variables import INT_MAX, INT_MIN, INT_RANGES, POSITIVE, Var


def dependency_text(var: Var) -> str:
    return f"{var.causality} ({var.variability})"


def settable_before_init(v: Var) -> bool:
    if v.variability == "constant":
        return False
    if v.causality in ("parameter", "input"):
        return True
    return v.initial in ("exact", "approx")


def range_text(v: Var) -> str:
    """The range of a variable in words: "> 0", ">= 0", "0 to 2", "<= 1", or ""."""
    lo = None if v.min is None else ("> 0" if v.min == POSITIVE else f">= {v.min!r}")
    if v.max is None:
        return lo or ""
    if v.min is not None and v.min != POSITIVE:
        return f"{v.min!r} to {v.max!r}"
    return f"{lo} and <= {v.max!r}" if lo else f"<= {v.max!r}"


def _check_scalar(v: Var, x, check_range: bool = True) -> tuple[str, str] | None:
    """Why ``x`` cannot be a value of ``v`` (what, allowed), or None if it can; the declared
    range is checked unless ``check_range`` is false (a bias is not a value)."""
    if v.type == "Boolean":
        return None if isinstance(x, bool) else (f"{v.name} is Boolean, got {x!r}",
                                                 "true or false")
    if v.type == "Enumeration":
        return _check_item(v, x)
    if v.type == "String" or isinstance(x, str):
        return None if isinstance(x, str) and v.type == "String" else (
            f"{v.name} is {v.type}, got {quoted(x)}",
            {"String": "a string", "Integer": "an integer"}.get(v.type, "a number"))
    if isinstance(x, bool):
        return f"{v.name} is {v.type}, got {x!r}", "a number"
    if v.type == "Integer":
        if isinstance(x, float) and not x.is_integer():
            return f"{v.name} is Integer, got {x!r}", "an integer"
        if isinstance(x, float) and not math.isfinite(x):
            return f"{v.name} is Integer, got {x!r}", "an integer"
        lo, hi = INT_RANGES.get(v.api, (INT_MIN, INT_MAX))
        if not lo <= int(x) <= hi:
            what = "a 32-bit Integer" if v.api in ("Integer", "Int32") else f"an {v.api}"
            return (f"{v.name} is {what}, {quoted(x)} does not fit",
                    f"integers from {lo} to {hi}" +
                    (f" ({range_text(v)})" if range_text(v) else ""))
    if v.type == "Real":
        try:
            xf = float(x)
        except OverflowError:
            xf = math.inf
        if not math.isfinite(xf):
            return f"{v.name}: {quoted(x)} is not a finite double", "a finite number"
    lo, hi = v.min, v.max
    if check_range and ((lo is not None and x < lo) or (hi is not None and x > hi)):
        return (f"{quoted(x)} is out of the range of {v.name} (its FMU's modelDescription "
                "min/max)", range_text(v))
    return None


def items_text(v: Var) -> str:
    """An Enumeration's items in words: "1 (falling), 2 (rising) or 3 (resting)"."""
    parts = [f"{value} ({name})" for name, value in (v.items or {}).items()]
    return (", ".join(parts[:-1]) + " or " + parts[-1]) if len(parts) > 1 else \
        "".join(parts) or "(its type declares no items)"


def _check_item(v: Var, x) -> tuple[str, str] | None:
    """Why ``x`` (an item's value, or its name) is no item of ``v``'s enumeration, or None."""
    what = f"the Enumeration {v.name}" + (f" ({v.enum_type})" if v.enum_type else "")
    allowed = f"one of its items: {items_text(v)}, by value or by name"
    items = v.items or {}
    if isinstance(x, str):
        return None if x in items else (f"{quoted(x)} is not an item of {what}", allowed)
    if isinstance(x, bool) or not isinstance(x, (int, float)) or \
            (isinstance(x, float) and not x.is_integer()):
        return f"{what} got {quoted(x)}", allowed
    return None if int(x) in items.values() else \
        (f"{quoted(x)} is not the value of an item of {what}", allowed)


def item_value(v: Var, x):
    """An Enumeration's value given by value or by item name, as its integer value; any other
    variable's value as it is."""
    if v.type == "Enumeration":
        return v.items[x] if isinstance(x, str) else int(x)
    return x


def quoted(x, n: int = 40) -> str:
    """repr(x), cut to ``n`` characters (a 100 kB value is not echoed whole); a boolean as the
    files write it (true, not True)."""
    if isinstance(x, bool):
        return "true" if x else "false"
    return truncated(repr(x), n)


def value_for(problems, file, key, vars_: list[Var], value, check_range: bool = True,
               whole: bool = True):
    """Check that ``value`` fits the variable(s) (one scalar, or an array of their size), their
    type and their declared range; the values as a list, or None with the problem added. With
    ``whole``, an FMI 3.0 array is set whole (what goes to the FMU: start values, parameters);
    a master-side modifier (an event on an input or an output) may take one element."""
    part = next((v for v in vars_ if v.size > 1 and
                 sum(x.vr == v.vr for x in vars_) != v.size), None) if whole else None
    if part is not None:  # FMI 3.0 sets an array's values in one call, all of them
        base = part.array
        problems.add(file, key, f"{part.name} is an element of the FMI 3.0 array {base} of "
                     f"{part.size} values, which is set whole", f"{base} = [{part.size} values]")
        return None
    if isinstance(value, list):
        if len(vars_) == 1:
            problems.add(file, key, f"an array of {len(value)} values for the scalar "
                         f"{vars_[0].name}", "one value")
            return None
        if len(value) != len(vars_):
            problems.add(file, key, f"{len(value)} values for a vector of size {len(vars_)}",
                         f"an array of {len(vars_)} values")
            return None
        values = value
    else:
        if len(vars_) != 1:
            problems.add(file, key, f"one value for a vector of size {len(vars_)}",
                         f"an array of {len(vars_)} values" + (
                             " (an FMI 3.0 array is set whole)" if whole and vars_[0].size > 1
                             else ", or one element as name[i]"))
            return None
        values = [value]
    for v, x in zip(vars_, values):
        bad = _check_scalar(v, x, check_range)
        if bad is not None:
            problems.add(file, key, *bad)
            return None
    return [item_value(v, x) for v, x in zip(vars_, values)]
