"""Export: ``valvesim export`` writes a system as an SSP 1.0 archive and a scenario's events in
libcosim's scenario format.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import overwrite_problem, truncated
from ..ssp_export import plan_for, system_structure, write_cosim_scenario, write_ssp
from ..ssp_format import validate_ssd
from .common import count_of, fail


def cmd_export(args) -> int:
    """A system, or a scenario's system with its values, as an SSP 1.0 archive, and a
    scenario's events in libcosim's scenario format (orchestrator.ssp_export)."""
    if not args.ssp and not args.cosim_scenario:
        return fail("export: give --ssp OUT.ssp, --cosim-scenario OUT.json, or both")
    for option, out, suffix in (("--ssp", args.ssp, ".ssp"),
                                ("--cosim-scenario", args.cosim_scenario, ".json")):
        if out and Path(out).suffix.lower() != suffix:
            return fail(f"{option} {truncated(str(out), 300)}: not a {suffix} file name")
        if out and overwrite_problem(out, args.force, option):
            return fail(overwrite_problem(out, args.force, option))
    plan = plan_for(args.name, args.set)
    for w in plan.warnings:
        print(f"valvesim export: warning: {w}", file=sys.stderr)
    rc = 0
    if args.cosim_scenario:  # first: a refused event leaves no archive either
        out, notes = write_cosim_scenario(plan, Path(args.cosim_scenario))
        n = sum(1 for _ in _events_of(out))
        print(f"{out}: {count_of(n, 'event')} in libcosim's scenario format, end "
              f"{plan.n_steps * plan.base_step!r} s")
        for note in notes:
            print(f"  note: {note}")
    if args.ssp:
        ssd, ssvs = system_structure(plan, plan.system.path.stem)
        out = write_ssp(plan, Path(args.ssp), ssd, ssvs)
        problems = validate_ssd(ssd)
        for p in problems:
            print(f"valvesim export: warning: {out}: SystemStructure.ssd {p}", file=sys.stderr)
        print(f"{out}: {count_of(len(plan.units), 'component')}, "
              f"{count_of(len(plan.connections), 'connection')}, base step {plan.base_step} s; "
              f"SystemStructure.ssd {'valid' if not problems else 'INVALID'} against the SSP 1.0 "
              "schemas")
        rc = 1 if problems else 0
    return rc


def _events_of(path: Path):
    return json.loads(path.read_text())["events"]


def add_commands(sub) -> None:
    """The subcommands of this group, each with its arguments."""
    p = sub.add_parser("export", help="a system (or a scenario's system with its values) as "
                       "an SSP 1.0 archive for other masters (libcosim, FMPy)")
    p.add_argument("name", help="a built-in scenario or system, or a path to its .toml file "
                   "(a name is looked up as a scenario first)")
    p.add_argument("--ssp", metavar="OUT.ssp", help="the SSP archive to write")
    p.add_argument("--force", action="store_true", help="replace files that exist")
    p.add_argument("--cosim-scenario", metavar="OUT.json", help="the scenario's events in "
                   "libcosim's scenario format (load_scenario), to run beside the archive")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.VAR=VALUE",
                   help="override a parameter or start value (TOML value) in what is "
                   "exported, as run takes it; repeatable")
    p.set_defaults(func=cmd_export)
