"""Entry points for code: load a scenario into a checked plan, and run it."""
from __future__ import annotations

import time
from pathlib import Path

from .config import apply_sets, find_scenario, load_scenario, parse_set_option, builtin_names, \
    SCENARIOS_DIR
from .errors import Problems
from .master import Master, RunResult
from .plan import Plan, make_plan


def load(scenario: str | Path, sets: list[str] | tuple = (), build_dir: Path | None = None) -> Plan:
    """Check a scenario (a path or a built-in name) with ``--set`` style overrides.

    Raises :class:`orchestrator.errors.ConfigError` listing every problem found.
    """
    problems = Problems()
    path = find_scenario(str(scenario))
    if not path.is_file() and path.parent == SCENARIOS_DIR:
        problems.add(path, "", f"no scenario {str(scenario)!r}",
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


def run(scenario: str | Path | Plan, out: Path | None = None, sets=(), progress: bool = False,
        build_dir: Path | None = None) -> RunResult:
    """Run a scenario (path, built-in name or a loaded plan) into a results folder."""
    plan = scenario if isinstance(scenario, Plan) else load(scenario, sets, build_dir)
    out = Path(out) if out is not None else default_out(plan)
    return Master(plan, out, progress=progress).run()
