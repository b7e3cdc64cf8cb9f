"""Entry points for code: load a scenario into a checked plan, and run it."""
from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

from .config import (
    SCENARIOS_DIR,
    apply_sets,
    builtin_names,
    find_scenario,
    load_scenario,
    parse_set_option,
)
from .errors import ConfigError, Problem, Problems
from .master import Master, RunResult
from .plan import Plan, make_plan
from .plugins import after_run
from .results import finished, run_key
from .results_reader import PARQUET, TRACES

# what a run writes into its results folder: only a folder that holds nothing else is replaced
# by force; CLAIM is made first, exclusively, so that two runs never share a folder
CLAIM = ".valvesim-run"
RESULTS_FILES = ("scenario.toml", "system.toml", "trace.csv", "metrics.json", "log.txt",
                 "signals.json", ".metrics.json.tmp", CLAIM, "frames",
                 PARQUET, f".{PARQUET}.tmp",  # [record] format = "parquet"
                 # and the figures valvesim's own tools write into a results folder by
                 # default (valvesim plot, valvesim frames, python -m analysis.valve)
                 "trace.png", "contact_sheet.png", "valve_turn.png",
                 # and valvesim replay's recording (analysis.replay)
                 "replay.rrd", ".replay.rrd.part")
FRAMES_DIR = "frames"  # [record] frames = true: the units' frames, and contact_sheet.png
RESULTS_MARKERS = ("metrics.json", "scenario.toml", *TRACES)
# bytes per recorded value in trace.csv (a shortest round-trip double and its comma, at most
# 25; 20 is typical of the signals here) and in memory (the metrics' columns)
TRACE_BYTES_PER_VALUE = 20
MEMORY_BYTES_PER_VALUE = 8


def load(scenario: str | Path, sets: list[str] | tuple = (), build_dir: Path | None = None) -> Plan:
    """Check a scenario (a path or a built-in name) with ``--set`` style overrides.

    Raises :class:`orchestrator.errors.ConfigError` listing every problem found.
    """
    problems = Problems()
    path = find_scenario(str(scenario))
    if not path.is_file() and path.parent == SCENARIOS_DIR:
        problems.add(path, "", f"no scenario {str(scenario)[:80]!r}",
                     "a path to a scenario .toml file, or a built-in scenario: " +
                     ", ".join(builtin_names(SCENARIOS_DIR)))
        problems.raise_if_any()
    sc = load_scenario(path, problems)
    parsed = [parse_set_option(s, problems) for s in sets]
    if sc is None:
        problems.raise_if_any()
    apply_sets(sc, [p for p in parsed if p is not None], problems)
    # go on to the variable checks even after problems of shape, so that every problem is
    # reported at once (keys that failed their checks were left out of the loaded config)
    plan = make_plan(sc, problems, build_dir)
    problems.raise_if_any()
    return plan


def default_out(plan: Plan) -> Path:
    """``results/NAME-TIMESTAMP`` (with ``-2``, ``-3``, ... if taken): a folder no run has."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("results") / f"{plan.scenario.path.stem}-{stamp}"
    out, i = base, 1
    while out.exists() or out.is_symlink():
        i += 1
        out = base.with_name(f"{base.name}-{i}")
    return out


class FolderTaken(ConfigError):
    """Another run claimed the results folder first."""


def _refuse(where: str, what: str, allowed: str = "", kind=ConfigError):
    raise kind([Problem(where, "", what, allowed)])


def claim_out(plan: Plan, out: Path | None, force: bool = False,
              option: str = "--out") -> Path:
    """The results folder of a run, claimed for it: ``out`` (see :func:`prepare_out`), or the
    default folder, the next free name if another run took one at the same moment."""
    if out is not None:
        prepare_out(out, force, option)
        return Path(out)
    for _ in range(100):
        out = default_out(plan)
        try:
            prepare_out(out, False, "the default results folder")
            return out
        except FolderTaken:
            continue
    out = default_out(plan)
    prepare_out(out, False, "the default results folder")  # says why, if it fails again
    return out


def _remove_frames(folder: Path) -> None:
    """An earlier run's frames folder: its frame_*.jpg (in it or one folder down, one per
    unit) and the folders, nothing else (a file no run writes stays, and so does its folder)."""
    for d in [folder, *[c for c in folder.iterdir() if c.is_dir() and not c.is_symlink()]]:
        for f in d.glob("frame_*.jpg"):
            f.unlink(missing_ok=True)
    for d in sorted(folder.iterdir(), reverse=True):
        if d.is_dir() and not d.is_symlink():
            try:
                d.rmdir()
            except OSError:
                pass
    try:
        folder.rmdir()
    except OSError:
        pass


def prepare_out(out: Path, force: bool = False, option: str = "--out") -> None:
    """Claim the results folder ``out`` for one run: new, or empty, or (with ``force``) an
    earlier results folder holding only what runs write and no run still writing, whose files
    are then removed (no stale file stays). The claim (``.valvesim-run``, made exclusively) keeps
    two runs out of one folder. Raises ConfigError naming ``option`` and the path."""
    out = Path(out)
    where = f"{option} {out}"
    try:
        _prepare(out, force, where)
    except OSError as e:
        _refuse(where, f"cannot be written: {e.strerror or e}", "a folder you can write")


def _prepare(out: Path, force: bool, where: str) -> None:
    if out.is_symlink():
        _refuse(where, "is a symbolic link" + ("" if out.exists() else " to nothing"),
                "a new or empty folder (not a link)")
    if out.exists() and not out.is_dir():
        _refuse(where, "exists and is not a folder", "a new or empty folder")
    if out.is_dir():
        entries = sorted(os.listdir(out))
        if entries:
            pid = _writer_alive(out)
            if pid is not None:
                _refuse(where, f"a run (process {pid}) is writing here",
                        "another folder, or wait for that run to end", FolderTaken)
            for e in entries:  # a run replacing this folder right now (see below)
                if e.startswith(CLAIM + ".") and e[len(CLAIM) + 1:].isdigit() and \
                        _alive(int(e[len(CLAIM) + 1:])):
                    _refuse(where, f"another run (process {e[len(CLAIM) + 1:]}) is replacing "
                            "this folder", "another folder", FolderTaken)
            if not force:
                n = len(entries)
                _refuse(where, f"exists and is not empty ({n} {'entry' if n == 1 else 'entries'})"
                        ": a run never overwrites results", "a new or empty folder, or --force "
                        "to replace an earlier results folder whole")
            foreign = [e for e in entries if e not in RESULTS_FILES
                       and not e.startswith(CLAIM + ".")]
            if foreign or not set(entries) & set(RESULTS_MARKERS):
                _refuse(where, "is not a results folder" + (
                    f" (it holds {', '.join(repr(e) for e in foreign[:3])}"
                    f"{' and more' if len(foreign) > 3 else ''}, which no run writes)" if foreign
                    else " (no metrics.json, scenario.toml, trace.csv or trace.parquet)") +
                    ": --force replaces only results folders",
                    "a new or empty folder, or an earlier results folder")
            # the earlier run's claim, renamed to ours: of two runs replacing the folder at
            # once, only one can take it (the other is told so, and removes nothing)
            mine = out / f"{CLAIM}.{os.getpid()}"
            if CLAIM in entries:
                try:
                    os.rename(out / CLAIM, mine)
                except FileNotFoundError:
                    _refuse(where, "another run is replacing this folder at the same moment",
                            "another folder", FolderTaken)
            for e in entries:  # files only, known by name: never the folder itself
                if e == FRAMES_DIR and (out / e).is_dir():
                    _remove_frames(out / e)
                elif e != CLAIM and not e.startswith(CLAIM + "."):
                    (out / e).unlink(missing_ok=True)
            _claim(out, where)
            mine.unlink(missing_ok=True)  # after the new claim: the folder is never unclaimed
            return
    else:
        out.mkdir(parents=True, exist_ok=True)
    _claim(out, where)


def _claim(out: Path, where: str) -> None:
    try:
        fd = os.open(out / CLAIM, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        _refuse(where, "another run claimed this folder at the same moment",
                "another folder", FolderTaken)
    with os.fdopen(fd, "w") as f:
        f.write(f"{os.getpid()} {time.strftime('%Y-%m-%dT%H:%M:%S')}\n")


def _writer_alive(out: Path) -> int | None:
    """The process id of a run still writing into ``out`` (its claim names a live process and
    its metrics, if there are any yet, say running), else None."""
    try:
        pid = int((out / CLAIM).read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    try:
        status = json.loads((out / "metrics.json").read_text()).get("status")
    except FileNotFoundError:
        status = "running"  # claimed, not yet begun
    except (OSError, ValueError, AttributeError):
        return None
    if status != "running":
        return None
    return pid if _alive(pid) else None


def _alive(pid: int) -> bool:
    """Whether a process of that id exists (another user's counts)."""
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def projected_sizes(plan: Plan) -> tuple[int, int]:
    """(bytes of trace.csv, bytes of memory for the metrics' columns) the run would make."""
    rows = plan.n_steps // plan.scenario.record_every + 2
    cols = len(plan.record) + 1
    return rows * cols * TRACE_BYTES_PER_VALUE, rows * len(plan.metrics) * MEMORY_BYTES_PER_VALUE


def check_sizes(plan: Plan, out: Path) -> None:
    """Refuse a run whose trace would not fit the free disk space at ``out``, or whose metric
    columns would not fit the memory. Raises ConfigError naming the scenario and the keys."""
    trace, memory = projected_sizes(plan)
    free = shutil.disk_usage(_existing(Path(out))).free
    where = str(plan.scenario.path)
    allowed = "a shorter duration, a larger record.every, or fewer record.signals"
    if trace > free:
        rows = plan.n_steps // plan.scenario.record_every + 2
        raise ConfigError([Problem(where, "duration", f"the trace would take about "
                                   f"{_size(trace)} ({rows} rows of {len(plan.record) + 1} "
                                   f"columns), more than the {_size(free)} free at {out}",
                                   allowed)])
    avail = _available_memory()
    if avail is not None and memory > avail // 2:
        raise ConfigError([Problem(where, "duration", f"the metrics would hold about "
                                   f"{_size(memory)} of samples in memory, more than half "
                                   f"the {_size(avail)} available",
                                   allowed + ", or fewer metrics")])


def _existing(p: Path) -> Path:
    p = p.absolute()
    while True:
        try:
            if p.exists() or p == p.parent:
                break
        except OSError:  # a name too long, say: the folder it would be in
            pass
        p = p.parent
    return p


def _available_memory() -> int | None:
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} EB"


def finished_run(plan: Plan, out: Path) -> RunResult | None:
    """The run already in ``out``, if it finished (completed, or stopped by its stop_when)
    with the same run key as ``plan`` (the same resolved scenario, system, FMUs, files and
    master: see :func:`orchestrator.results.run_key`); else None."""
    try:
        m = json.loads((Path(out) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(m, dict) or not finished(m.get("status")) or \
            not any((Path(out) / t).is_file() for t in TRACES) or \
            m.get("run_key") != run_key(plan):
        return None
    return RunResult(m["status"], m, Path(out), 0)


def run_or_reuse(scenario: str | Path, out: Path, sets=()) -> tuple[RunResult, bool]:
    """(the run of ``scenario`` in ``out``, whether it was there already): the finished run
    in ``out`` with the same run key (:func:`finished_run`), else a new run that replaces
    what ``out`` holds (``force``)."""
    plan = load(scenario, sets)
    r = finished_run(plan, out)
    if r is not None:
        return r, True
    return run(plan, out, force=True), False


def run(scenario: str | Path | Plan, out: Path | None = None, sets=(), progress: bool = False,
        build_dir: Path | None = None, force: bool = False) -> RunResult:
    """Run a scenario (path, built-in name or a loaded plan) into a results folder.

    ``out`` must be new or empty; ``force=True`` replaces an earlier results folder whole.
    Raises ConfigError for bad input (nothing has run then)."""
    plan = scenario if isinstance(scenario, Plan) else load(scenario, sets, build_dir)
    check_sizes(plan, Path(out) if out is not None else Path("results"))
    out = claim_out(plan, Path(out) if out is not None else None, force, option="out")
    result = Master(plan, out, progress=progress).run()
    after_run(plan, out)
    return result
