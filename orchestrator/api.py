"""Entry points for code: load a scenario into a checked plan, and run it."""
from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

from .config import apply_sets, find_scenario, load_scenario, parse_set_option, builtin_names, \
    SCENARIOS_DIR
from .errors import ConfigError, Problem, Problems
from .master import Master, RunResult
from .plan import Plan, make_plan

# files a results folder holds: only such a folder (or an empty one) is replaced by force
RESULTS_FILES = ("metrics.json", "scenario.toml", "trace.csv")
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
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("results") / f"{plan.scenario.path.stem}-{stamp}"
    out, i = base, 1
    while out.exists():
        i += 1
        out = base.with_name(f"{base.name}-{i}")
    return out


def _refuse(where: str, what: str, allowed: str = ""):
    raise ConfigError([Problem(where, "", what, allowed)])


def prepare_out(out: Path, force: bool = False, option: str = "--out") -> None:
    """Check that the results folder ``out`` may be written: new, or empty, or (with
    ``force``) an earlier results folder, which is then removed whole (no stale file stays).
    Raises ConfigError naming ``option`` and the path."""
    out = Path(out)
    where = f"{option} {out}"
    if out.exists() and not out.is_dir():
        _refuse(where, "exists and is not a folder", "a new or empty folder")
    if out.is_dir():
        try:
            entries = [e.name for e in os.scandir(out)]
        except OSError as e:
            _refuse(where, f"cannot be read: {e.strerror}", "a folder you can write")
        if entries:
            if not force:
                _refuse(where, f"exists and is not empty ({len(entries)} entries): a run never "
                        "overwrites results", f"a new or empty folder, or {option} with --force "
                        "to replace an earlier results folder whole")
            if not any(f in entries for f in RESULTS_FILES):
                _refuse(where, "is not a results folder (no metrics.json, scenario.toml or "
                        "trace.csv): --force replaces only results folders",
                        "a new or empty folder, or an earlier results folder")
            try:
                shutil.rmtree(out)
            except OSError as e:
                _refuse(where, f"cannot be replaced: {e.strerror}: {e.filename}",
                        "a folder you can write")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".valvesim-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        _refuse(where, f"cannot be written: {e.strerror}" +
                (f": {e.filename}" if e.filename else ""), "a folder you can write")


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
                                   f"{_size(memory)} of samples in memory, more than half the "
                                   f"{_size(avail)} available", allowed + ", or fewer metrics")])


def _existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists():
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


def run(scenario: str | Path | Plan, out: Path | None = None, sets=(), progress: bool = False,
        build_dir: Path | None = None, force: bool = False) -> RunResult:
    """Run a scenario (path, built-in name or a loaded plan) into a results folder.

    ``out`` must be new or empty; ``force=True`` replaces an earlier results folder whole.
    Raises ConfigError for bad input (nothing has run then)."""
    plan = scenario if isinstance(scenario, Plan) else load(scenario, sets, build_dir)
    out = Path(out) if out is not None else default_out(plan)
    check_sizes(plan, out)
    prepare_out(out, force, option="out")
    return Master(plan, out, progress=progress).run()
