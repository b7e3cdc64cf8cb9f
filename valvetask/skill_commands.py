"""Demonstrations and skills: ``valvesim demos record``, ``learn`` and ``skill``.
"""
from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

from models.lib.demos import DemoError, check_hashes, demo_files, learn_from, oddities, read_all
from models.lib.dmp import DMP
from orchestrator.cli.common import EXIT_INTERNAL, count_of, fail
from orchestrator.errors import os_error_text, overwrite_problem, truncated

from .recording import RecordError, record


def cmd_learn(args) -> int:
    """Learn a 6-D skill from a folder of demonstrations (models.lib.demos) into a JSON file."""
    out = Path(args.out)
    if out.suffix != ".json":
        return fail(f"--out {truncated(str(out), 300)}: not a .json file name; allowed: a new "
                    "file name ending in .json (or an existing one with --force)")
    if overwrite_problem(out, args.force):
        return fail(overwrite_problem(out, args.force))
    if args.states < 1:
        return fail(f"--states {args.states}: allowed: an integer >= 1")
    try:
        files = demo_files(Path(args.demos))
        demos = read_all(files)
        for w in oddities(files, demos):
            print(f"valvesim: warning: {w}", file=sys.stderr)
        skill, hashes = learn_from(files, demos, n_states=args.states)
    except DemoError as e:
        return fail(str(e))
    except ValueError as e:  # the DMP's own checks
        return fail(f"{truncated(args.demos, 300)}: {e}")
    tmp = out.with_name(f".{out.name}.{os.getpid()}")
    try:
        tmp.write_text(skill.dumps(hashes) + "\n")
        os.replace(tmp, out)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        return fail(f"--out {truncated(str(out), 300)}: cannot be written: {os_error_text(e)}")
    print(f"{out}: {skill.n_states} states over {skill.duration_:.6g} s, from "
          f"{count_of(len(hashes), 'demonstration')}")
    return 0


def cmd_demos_record(args) -> int:
    """Record demonstrations: the `demonstrate` scenario once per demonstration."""
    out = Path(args.out)
    if args.count < 1:
        return fail(f"--count {args.count}: allowed: an integer >= 1")
    if not 0 <= args.seed < 2 ** 31 // 1000:
        return fail(f"--seed {args.seed}: allowed: an integer from 0 to {2 ** 31 // 1000 - 1}"
                     " (demonstration i's pilot seed is 1000 seed + i)")
    if out.exists() and not out.is_dir():
        return fail(f"--out {truncated(str(out), 300)}: exists and is not a folder")
    old = sorted(out.glob("*.csv")) if out.is_dir() else []
    if old and not args.force:
        return fail(f"--out {truncated(str(out), 300)}: already holds {count_of(len(old), 'demonstration')}"
                     "; allowed: a new or empty folder, or --force to replace them")
    fixed = [s for s in args.set if s.split("=", 1)[0].split("[", 1)[0].strip()
             in ("controller.mode", "pilot.seed", "vehicle.eta")]
    if fixed:
        return fail(f"--set {truncated(fixed[0], 80)}: the recording sets it itself (teleoperation, "
                     "and each demonstration's pilot seed and start pose from --seed); allowed: "
                     "any other unit.variable=value")

    def progress(i, n, m):
        print(f"demonstration {i + 1}/{n}: {m['sim_time_s']:.1f} s, ended "
              f"{1000 * m['final_position_error_m']:.1f} mm from the handle's centre, roll "
              f"error {m['final_roll_error_deg']:.2f} deg; vehicle moving "
              f"{m['vehicle_branch_s']:.0f} s", file=sys.stderr)
    try:  # recorded aside, then put in place: a failure loses none of the folder's files
        out.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.recording-", dir=out.parent))
    except OSError as e:
        return fail(f"--out {truncated(str(out), 300)}: cannot be written: {os_error_text(e)}")
    try:
        files = record(args.count, args.seed, tmp, sets=args.set, progress=progress,
                       keep_failed=out)
        for f in old:
            f.unlink()
        for d in sorted(out.glob("failed_run_*")):  # what an earlier failed recording kept
            shutil.rmtree(d, ignore_errors=True)
        files = [Path(shutil.move(str(f), str(out / f.name))) for f in files]
    except RecordError as e:
        print(f"valvesim: {e}", file=sys.stderr)
        return EXIT_INTERNAL
    except OSError as e:
        return fail(f"--out {truncated(str(out), 300)}: cannot be written: {os_error_text(e)}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{out}: {count_of(len(files), 'demonstration')}")
    return 0


def cmd_skill(args) -> int:
    """Show a skill file and check its demonstrations' hashes."""
    path = Path(args.skill)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        return fail(f"{truncated(str(path), 300)}: cannot be read: "
                    f"{(e.strerror or e) if isinstance(e, OSError) else 'not UTF-8 text'}; "
                    "allowed: a skill file written by valvesim learn")
    try:
        skill = DMP.loads(text)
        recorded = skill.demonstrations_
    except (ValueError, KeyError, TypeError) as e:
        return fail(f"{truncated(str(path), 300)}: not a skill file ({truncated(str(e), 200)}); "
                     "allowed: a file written by valvesim learn")
    print(f"{path}: {skill.dim}-D skill, {skill.n_states} states over {skill.duration_:.6g} s, "
          f"stiffness {skill.stiffness}{' (consistent targets)' if skill.consistent else ''}, "
          f"from {count_of(len(recorded), 'demonstration')}")
    if args.demos is not None:
        try:
            warnings = check_hashes(path, recorded, Path(args.demos))
        except DemoError as e:
            return fail(f"--demos {e}")
        for w in warnings:
            print(f"valvesim: warning: {w}", file=sys.stderr)
        if not warnings:
            print(f"{args.demos}: the demonstrations match the skill's SHA-256")
    return 0


def add_commands(sub) -> None:
    """The subcommands of this group, each with its arguments."""
    p = sub.add_parser("learn", help="learn a skill (the 6-D DMP) from a folder of "
                       "demonstration CSVs")
    p.add_argument("demos", help="folder of demonstration .csv files (valve frame)")
    p.add_argument("--states", type=int, default=25, help="number of DMP states (default 25)")
    p.add_argument("--out", required=True, help="the skill file to write (.json)")
    p.add_argument("--force", action="store_true", help="replace an existing skill file")
    p.set_defaults(func=cmd_learn)
    p = sub.add_parser("skill", help="show a skill file; with --demos, check that the "
                       "demonstrations are the ones it was learned from (SHA-256)")
    p.add_argument("skill", help="the skill file (.json)")
    p.add_argument("--demos", help="folder of the demonstrations to check")
    p.set_defaults(func=cmd_skill)
    p = sub.add_parser("demos", help="demonstrations: record them with the synthetic pilot")
    dsub = p.add_subparsers(dest="demos_command", required=True, metavar="{record}")
    p = dsub.add_parser("record", help="run the demonstrate scenario once per demonstration "
                        "(pilot seed and start pose from --seed) and write one CSV each")
    p.add_argument("--count", type=int, default=5, help="how many (default 5)")
    p.add_argument("--seed", type=int, default=0, help="the batch's seed (default 0)")
    p.add_argument("--out", required=True, help="folder for the demonstration CSVs")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.VAR=VALUE",
                   help="override for every run (the panel's pose, the pilot's style, ...)")
    p.add_argument("--force", action="store_true", help="replace the folder's demonstrations")
    p.set_defaults(func=cmd_demos_record)
