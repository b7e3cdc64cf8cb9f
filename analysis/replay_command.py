"""``valvesim replay``: a results folder as a Rerun recording (:mod:`analysis.replay`), opened
in the desktop viewer, served to the web viewer on localhost, or shot as a PNG; and ``valvesim
run ... --replay``, the recording written beside the trace. Registered with the command line
as a plugin (entry points in ``pyproject.toml``).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from orchestrator.cli.common import fail
from orchestrator.errors import overwrite_problem, truncated
from orchestrator.results_reader import TRACES

from .replay import ReplayError, describe, record, screenshot, serve, stop, viewer_command


def _out_problem(out: Path, suffix: str, force: bool, option: str) -> str | None:
    if out.suffix.lower() != suffix:
        return f"{option} {truncated(str(out), 300)}: not a {suffix} file name; allowed: a " \
               f"file name ending in {suffix}"
    return overwrite_problem(out, force, option)


def cmd_replay(args) -> int:
    folder = Path(args.results)
    out = Path(args.out) if args.out else folder / "replay.rrd"
    problem = _out_problem(out, ".rrd", args.force or not args.out, "--out")
    if problem:
        return fail(problem)
    if args.screenshot:
        problem = _out_problem(Path(args.screenshot), ".png", args.force, "--screenshot")
        if problem:
            return fail(problem)
    if not 1 <= args.port <= 65535:
        return fail(f"--port {args.port}: allowed: a TCP port from 1 to 65535")
    try:
        replay = record(folder, out)
        print(describe(replay))
        trace = next(folder / t for t in TRACES if (folder / t).is_file())
        print(f"  beside {trace} of {trace.stat().st_size / 1e6:.3g} MB")
        if args.screenshot:
            print(screenshot(replay.path, Path(args.screenshot)))
        if args.web:
            proc, url = serve(replay.path, port=args.port)
            print(f"the web viewer: {url} (Ctrl-C ends it)", flush=True)
            try:
                code = proc.wait()
            except KeyboardInterrupt:
                return 130
            finally:
                stop(proc)
            if code != 0:  # the viewer's own end, not Ctrl-C's
                return fail(f"the Rerun web viewer ended with code {code}: "
                            f"{truncated(proc.stderr.read().strip(), 500)}")
        elif not args.screenshot and not args.no_open:
            _open(replay.path)
    except ReplayError as e:
        return fail(str(e))
    return 0


def _open(rrd: Path) -> None:
    """The desktop viewer on the recording, when there is a screen; else how to open it."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print(f"no screen here: open it with `rerun {rrd}`, or `valvesim replay "
              f"{rrd.parent} --web` for the web viewer", file=sys.stderr)
        return
    subprocess.Popen([viewer_command(), str(rrd)], stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL, start_new_session=True)


def add_commands(sub) -> None:
    """The subcommands of this group, each with its arguments."""
    p = sub.add_parser("replay", help="a results folder as a Rerun recording: the run in 3-D "
                       "beside its camera frames and its signals, on one timeline")
    p.add_argument("results", help="a results folder written by valvesim run")
    p.add_argument("--out", metavar="FILE.rrd", help="the recording (default "
                   "RESULTS/replay.rrd, replaced each time; another name: a new file, or "
                   "--force)")
    p.add_argument("--force", action="store_true", help="replace an --out or --screenshot "
                   "file that exists")
    p.add_argument("--web", action="store_true", help="serve the web viewer on localhost "
                   "with the recording (until Ctrl-C); without it, --screenshot or --no-open, "
                   "the desktop viewer opens when there is a screen")
    p.add_argument("--port", type=int, default=9090, help="the web viewer's HTTP port "
                   "(default 9090)")
    p.add_argument("--screenshot", metavar="FILE.png", help="a PNG of the web viewer showing "
                   "the recording, taken by a headless Chromium 25 s after it loads (about 30 s "
                   "in all; needs playwright and chromium)")
    p.add_argument("--no-open", action="store_true", help="write the recording only")
    p.set_defaults(func=cmd_replay)


def add_run_options(parser) -> None:
    """``valvesim run ... --replay``."""
    parser.add_argument("--replay", action="store_true", help="write the run's Rerun recording "
                        "beside its trace (RESULTS/replay.rrd; valvesim replay); a system with "
                        "nothing to draw is said in the summary, and the run's exit code stays")


def replay_after_run(plan, out, options) -> str | None:
    """The ``valvesim.after_run`` hook: the recording of a run asked for with --replay."""
    if options is None or not getattr(options, "replay", False):
        return None
    try:
        return "replay: " + describe(record(out))
    except ReplayError as e:
        return f"replay: not written: {e}"
