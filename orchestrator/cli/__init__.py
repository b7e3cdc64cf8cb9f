"""The ``valvesim`` command line.

    valvesim run SCENARIO [--out DIR] [--force] [--set unit.var=value ...] [--quiet]
    valvesim validate SCENARIO [--set ...]
    valvesim sweep SWEEP [--out DIR] [--workers N] [--scheduler ADDRESS | local] [--quiet]
    valvesim build [UNIT ...] [--force] [--dest DIR]
    valvesim info FMU_OR_UNIT_OR_SYSTEM
    valvesim list
    valvesim plot RESULTS... [--signals GLOB ...] [--out PNG]
    valvesim bench NAME [--quick] | --list
    valvesim regress [SCENARIO ...] [--update] [--until SECONDS] [--set unit.var=value ...]
                     [--goldens DIR]
    valvesim figures OUT [--quick] [--workers N]
    valvesim demos record --count N --seed S --out DIR [--set ...] [--force]
    valvesim learn DIR [--states K] --out SKILL.json [--force]
    valvesim skill SKILL.json [--demos DIR]
    valvesim template --seed S --out FILE.png [--force]
    valvesim frames FRAMES_DIR [--every N] [--out FILE.png]
    valvesim noise-model [--frames N] [--preset P] [--seed S] --out FILE.json [--force]

Bad input ends with one paragraph naming the file, the key and what is allowed, and exit code 2;
a run that fails exits 1 (its results folder is still written), an interrupted run 130.

Each group of commands is a module with its arguments beside its commands (``running``,
``fmus``, ``exporting`` here; the valve task's, ``plot`` and ``bench`` from the packages above,
as plugins: :mod:`orchestrator.plugins`).
"""
from __future__ import annotations

import argparse
import os
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

from models.framework.build import BuildError

from ..cfmu import CompileError
from ..errors import ConfigError, truncated
from ..interrupts import catch_early_interrupts, interrupt_pending, release
from ..plugins import add_plugin_commands
from . import exporting, fmus, running
from .common import EXIT_BAD_INPUT, EXIT_INTERNAL, fail

GROUPS = (running, fmus, exporting)


def _version() -> str:
    """The installed package's version (pyproject.toml's), or the checkout's."""
    try:
        return version("valvesim")
    except Exception:  # a checkout that is not installed
        with open(Path(__file__).resolve().parents[2] / "pyproject.toml", "rb") as f:
            return tomllib.load(f)["project"]["version"] + " (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The whole command line: the orchestrator's groups, then each plugin's."""
    ap = argparse.ArgumentParser(prog="valvesim", description="valvesim: an FMI 2.0 "
                                 "co-simulation of an AUV learning valve turning by demonstration")
    ap.add_argument("--version", action="version", version=f"valvesim {_version()}")
    sub = ap.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        group.add_commands(sub)
    add_plugin_commands(sub)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    previous = catch_early_interrupts()
    try:
        return args.func(args)
    except ConfigError as e:
        print(f"valvesim: {truncated(str(e), 20000)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("valvesim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (valvesim info ... | head): quietly stop
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 141
    except Exception as e:
        if interrupt_pending():  # what failed, failed for a Ctrl-C (inside an FMU, CasADi)
            print("valvesim: interrupted", file=sys.stderr)
            return 130
        if isinstance(e, (BuildError, CompileError)):
            return fail(str(e))
        if isinstance(e, OSError):  # the environment's, not ours: say which file
            return fail(f"{truncated(str(e.filename or 'I/O'), 300)}: {e.strerror or e}")
        if os.environ.get("VALVESIM_DEBUG"):
            raise
        print(f"valvesim: internal error: {type(e).__name__}: {truncated(str(e))} (set "
              "VALVESIM_DEBUG=1 for the traceback, and please report it)", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        release(previous)


def _silence_stdout():
    """Point stdout at /dev/null, so that the interpreter's last flush cannot fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def entry():
    """The console script: ``valvesim ...``. Ends through the interpreter's normal teardown
    (the heap corruption that once made it leave with os._exit was pythonfmu's, and is
    prevented in orchestrator.fmi.release_pythonfmu_state)."""
    code = main()
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
        code = 141
    sys.exit(code)
