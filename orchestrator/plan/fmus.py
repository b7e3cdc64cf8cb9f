"""FMU resolution: the system of a scenario, each unit's FMU (a built-in unit built when its
sources changed, a file, an SSP's member), its model description read, and the built-in
units' own checks of their parameters.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from models.framework.build import BuildError, build_fmu, builtin_units, fmu_dir_origin, unit_spec

from ..config import (
    set_where,
    SYSTEMS_DIR,
    ScenarioConfig,
    SystemConfig,
    builtin_names,
    find_system,
    load_system,
)
from ..errors import Problems, os_error_text
from ..ssp_import import is_ssp_system, load_ssp_system
from ..variables import read_unit_vars
from .planned import ResolvedUnit
from .starts import FRAMES_PARAMETER


def resolve_system(sc: ScenarioConfig, problems: Problems) -> SystemConfig | None:
    if not sc.system:  # missing or not a string: its own problem says so
        return None
    path = find_system(sc.system, sc.path)
    if not path.is_file():
        allowed = "a path to a system .toml file or an SSP archive (.ssp, .ssd), or a " \
            "built-in system: " + ", ".join(builtin_names(SYSTEMS_DIR))
        what = "is a folder, not a file" if path.is_dir() else "not found"
        problems.add(sc.path, "system", f"system {sc.system!r} {what} ({path})", allowed)
        return None
    if is_ssp_system(path):
        return load_ssp_system(path, problems)
    return load_system(path, problems)


def _resolve_fmu(sys_cfg: SystemConfig, name: str, ref: str, problems: Problems,
                 build_dir: Path | None):
    key = f"units.{name}.fmu"
    if ref.endswith(".fmu") or "/" in ref:
        p = Path(ref)
        p = p if p.is_absolute() else sys_cfg.path.parent / p
        if not p.is_file():
            problems.add(sys_cfg.path, key, f"FMU file {ref!r} not found ({p})",
                         "an existing .fmu file (relative to the system file), or a built-in "
                         "unit: " + ", ".join(builtin_units()))
            return None, None
        return p, None
    if ref not in builtin_units():
        problems.add(sys_cfg.path, key, f"{ref!r} is not a built-in unit",
                     ", ".join(builtin_units()) + ", or a path to a .fmu file")
        return None, None
    try:
        return build_fmu(ref, build_dir), ref
    except BuildError as e:
        problems.add(sys_cfg.path, key, f"building unit {ref!r} failed: {e}")
    except OSError as e:
        where, origin = (build_dir, "the build folder") if build_dir else fmu_dir_origin()
        problems.add(sys_cfg.path, key, f"cannot write the FMU of unit {ref!r} into {origin} "
                     f"{where}: {os_error_text(e)}",
                     "a folder you can write (set VALVESIM_FMU_DIR to choose another)")
    return None, None


def unit_checks(sc, sys_cfg, units, start_values, frames, problems) -> None:
    """A built-in unit's own check of its parameters (UnitSpec.check: a String's choices, a
    file's contents), each problem named where the value was set ([record] frames included:
    it sets the units' frames_dir)."""
    for name, ru in units.items():
        spec = unit_spec(ru.builtin) if ru.builtin else None
        if spec is None or spec.check is None:
            continue
        values = {k: v for k, v in spec.defaults("parameter").items()
                  if not isinstance(v, (list, np.ndarray))}
        given = {v.name: x for v, x in start_values.get(name, {}).values()}
        values.update({k: given[k] for k in values if k in given})
        recorded = any(u == name for u, _ in frames)
        if recorded:
            values[FRAMES_PARAMETER] = "frames"
        for param, what, allowed in spec.check(values):
            ref = f"{name}.{param}"
            if recorded and param == FRAMES_PARAMETER:
                file, key = (sc.set_origin["record.frames"], "--set record.frames") \
                    if "record.frames" in sc.set_origin else (sc.path, "record.frames")
            elif ref in sc.set:
                file, key = set_where(sc, ref)
            else:
                file, key = sys_cfg.path, f"units.{name}.parameters.{param}"
            problems.add(file, key, what, allowed)


def resolve_units(sys_cfg: SystemConfig, problems: Problems, build_dir) -> dict:
    """Each unit's FMU (built if built-in), its model description read and its step checked."""
    sf, h = sys_cfg.path, sys_cfg.base_step
    units: dict[str, ResolvedUnit] = {}
    md_cache = {}
    failed = set()  # FMUs that could not be had: said once, for the first unit that uses one
    for name, uc in sys_cfg.units.items():
        if not uc.fmu or uc.fmu in failed:
            continue
        path, builtin = _resolve_fmu(sys_cfg, name, uc.fmu, problems, build_dir)
        if path is None:
            failed.add(uc.fmu)
            continue
        if path not in md_cache:
            vars_ = read_unit_vars(path, sf, f"units.{name}.fmu", problems)
            if vars_ is None:
                continue
            md_cache[path] = vars_
        step = uc.step if uc.step is not None else h
        ratio = step / h
        mult = round(ratio)
        if mult < 1 or abs(ratio - mult) > 1e-9 * max(1.0, ratio):
            problems.add(*uc.origins.get("step", (sf, f"units.{name}.step")),
                         f"{step!r} s is not an integer multiple "
                         f"of master.base_step = {h!r} s", f"k * {h!r} for k = 1, 2, ...")
            mult = 1
        units[name] = ResolvedUnit(name, path, md_cache[path], mult, builtin)
    return units
