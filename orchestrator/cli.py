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
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .errors import cut as _cut, os_error_text, overwrite_problem

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 1


def count_of(count: int, word: str) -> str:
    """"1 step", "2 steps"."""
    return f"{count} {word}" + ("" if count == 1 else "s")


def _fail(msg: str) -> int:
    print(f"valvesim: {_cut(msg, 1000)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def cmd_run(args) -> int:
    from .api import check_sizes, claim_out, frames_contact_sheet, load
    from .interrupts import interrupt_pending
    from .master import Master
    plan = load(args.scenario, args.set)
    if interrupt_pending():  # a Ctrl-C that Python swallowed during the checks
        raise KeyboardInterrupt
    given = args.out is not None
    if given and not args.out.strip():
        return _fail("--out: an empty folder name; allowed: a folder name (or no --out for the "
                     "default results/NAME-TIMESTAMP)")
    check_sizes(plan, Path(args.out) if given and args.out else Path("results"))
    out = claim_out(plan, Path(args.out) if given else None, args.force)
    if not args.quiet:
        for w in plan.warnings:
            print(f"valvesim: warning: {w}", file=sys.stderr)
        print(f"running {plan.scenario.path.name}: {count_of(len(plan.units), 'unit')}, "
              f"{count_of(plan.n_steps, 'step')} of {plan.base_step} s -> {out}", file=sys.stderr)
    result = Master(plan, out, progress=not args.quiet).run()
    sheet = frames_contact_sheet(out) if plan.frames else None
    if args.quiet:
        if result.exit_code not in (0, 130, 143):
            print(f"valvesim: {result.status} (results in {out})", file=sys.stderr)
        return result.exit_code
    m = result.metrics
    print(f"status: {result.status}")
    print(f"results: {out}")
    if sheet is not None:
        print(f"frames: {out / 'frames'}, contact sheet {sheet}")
    since = (f" ({m['process_startup_s']:.2f} s from the process's start)"
             if m.get("process_startup_s") is not None else "")
    print(f"simulated {m['sim_time_s']:.6g} s in {m['wall_time_s']:.3g} s wall: start-up "
          f"{m['startup_wall_time_s']:.3g} s{since}, loop {m['loop_wall_time_s']:.3g} s "
          f"({count_of(m['steps'], 'step')})")
    for k, v in m.items():
        if k not in SUMMARY_KEYS:
            print(f"  {k} = {value_text(v, _boolean_metric(plan, k))}")
    return result.exit_code


def value_text(v, boolean: bool = False) -> str:
    """A metric for people: 10 significant digits (90, not 90.00000000000101), true or false
    for a Boolean's reduction, "none" for one that has no value (not reached), a table's
    fields in turn."""
    if v is None:
        return "none"
    if isinstance(v, bool) or (boolean and v in (0, 1)):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.10g}"
    if isinstance(v, dict):
        return ", ".join(f"{k} {value_text(x)}" for k, x in v.items())
    return str(v)


def _boolean_metric(plan, name: str) -> bool:
    """Whether the scenario's metric ``name`` reduces a Boolean signal to one of its values
    (final, initial, min, max)."""
    fn, sig, _ = plan.metrics.get(name, (None, None, None))
    if fn not in ("final", "initial", "min", "max") or not isinstance(sig, str):
        return False
    unit, var = sig.split(".", 1)
    return plan.units[unit].vars.scalars[var].type == "Boolean"


# metrics.json keys the summary line already shows (or that only files need)
SUMMARY_KEYS = ("status", "sim_time_s", "wall_time_s", "steps", "failure", "base_step_s",
                "seed", "algorithm", "real_time_factor", "loop_wall_time_s",
                "startup_wall_time_s", "process_startup_s")


def cmd_figures(args) -> int:
    """analysis.figures: the runs, sweeps and notebooks behind every figure."""
    from analysis.figures import main as figures_main
    argv = [args.out] + (["--quick"] if args.quick else []) + \
        (["--workers", str(args.workers)] if args.workers is not None else [])
    return figures_main(argv)


def cmd_regress(args) -> int:
    """Each golden's scenario run and compared (orchestrator.regress); exit 1 on a failure."""
    from .regress import GOLDEN_DIR, regress
    folder = Path(args.goldens) if args.goldens else GOLDEN_DIR
    outcomes = regress(args.scenarios or None, update=args.update, extra_sets=args.set,
                       folder=folder, until=args.until)
    failed = [o.name for o in outcomes if not o.passed]
    if not args.update:
        print(f"{len(outcomes) - len(failed)} of {len(outcomes)} passed" +
              (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


def cmd_sweep(args) -> int:
    """Run a sweep (orchestrator.sweep) into a folder: every run's results under runs/ID/,
    one row per run in sweep.csv; the same sweep into the same folder resumes it."""
    from .sweep import load_sweep, run_sweep
    if args.workers is not None and args.workers < 1:
        return _fail(f"--workers {args.workers}: allowed: an integer >= 1")
    sw = load_sweep(args.sweep)
    out = Path(args.out) if args.out else Path("results") / "sweeps" / sw.path.stem
    c = run_sweep(sw, out, workers=args.workers, progress=not args.quiet,
                  scheduler=args.scheduler)
    if not args.quiet:
        print(f"{out / 'sweep.csv'}: {count_of(c['runs'], 'run')}; {c['done']} run now, "
              f"{c['skipped']} done before; {c['failed']} failed, {c['retried']} retried after "
              "their worker died")
    return 0


def cmd_export(args) -> int:
    """A system, or a scenario's system with its values, as an SSP 1.0 archive, and a
    scenario's events in libcosim's scenario format (orchestrator.ssp)."""
    from .ssp import plan_for, system_structure, validate_ssd, write_cosim_scenario, write_ssp
    if not args.ssp and not args.cosim_scenario:
        return _fail("export: give --ssp OUT.ssp, --cosim-scenario OUT.json, or both")
    for option, out, suffix in (("--ssp", args.ssp, ".ssp"),
                                ("--cosim-scenario", args.cosim_scenario, ".json")):
        if out and Path(out).suffix.lower() != suffix:
            return _fail(f"{option} {_cut(str(out), 300)}: not a {suffix} file name")
        if out and overwrite_problem(out, args.force, option):
            return _fail(overwrite_problem(out, args.force, option))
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
    import json
    return json.loads(path.read_text())["events"]


def cmd_validate(args) -> int:
    from .api import load
    from .api import check_sizes
    plan = load(args.scenario, args.set)
    check_sizes(plan, Path("results"))  # where a run would write by default
    for w in plan.warnings:
        print(f"valvesim: warning: {w}", file=sys.stderr)
    n_conn = len(plan.connections)
    print(f"{plan.scenario.path}: ok: {count_of(len(plan.units), 'unit')} "
          f"({', '.join(plan.order)}), {count_of(n_conn, 'scalar connection')}, "
          f"{count_of(len(plan.events), 'event')}, {count_of(plan.n_steps, 'step')} of {plan.base_step} s "
          f"({plan.algorithm}), {count_of(len(plan.record), 'recorded signal')}")
    return 0


def cmd_build(args) -> int:
    from models.framework.build import build_fmu, builtin_units, is_fresh, fmu_dir_origin
    names = args.units or builtin_units()
    unknown = [u for u in names if u not in builtin_units()]
    if unknown:
        return _fail(f"unknown unit(s) {', '.join(_cut(u, 60) for u in unknown)}; allowed: "
                     + ", ".join(builtin_units()))
    if args.dest:
        dest, origin = Path(args.dest), "--dest"
    else:
        dest, origin = fmu_dir_origin()
    for u in names:
        target = dest / f"{u}.fmu"
        try:
            fresh = is_fresh(target, u)
            path = build_fmu(u, dest, force=args.force)
        except OSError as e:
            return _fail(f"{origin} {_cut(str(dest), 300)}: cannot write the FMU of {u}: "
                         f"{os_error_text(e)}")
        state = "up to date" if fresh and not args.force else "built, validated"
        print(f"{u:<14} {path}  ({state})")
    return 0


def _print_enumerations(uv) -> None:
    """Each Enumeration type the FMU's variables use, with its items (a value by number or
    by name: the names are here)."""
    seen = {}
    for v in uv.scalars.values():
        if v.type == "Enumeration" and v.enum_type not in seen:
            seen[v.enum_type] = v.items or {}
    if seen:
        print("\nenumerations:")
        for name, items in seen.items():
            print(f"  {name or '(unnamed)'}: " + ", ".join(f"{x} {n}" for n, x in items.items()))


def _type_text(v) -> str:
    """A variable's type as its modelDescription names it, an Enumeration's type beside."""
    return v.fmi_type + (f" ({v.enum_type})" if v.enum_type else "")


def _fmu_table(md) -> list[tuple]:
    from .plan import UnitVars
    uv = UnitVars(md)
    rows, done = [], set()
    for name, v in uv.scalars.items():
        if name in done:
            continue
        base = None
        for b, elems in uv.vectors.items():
            if name == elems[0]:
                base = b
        if base is not None:
            elems = [uv.scalars[n] for n in uv.vectors[base]]
            done.update(uv.vectors[base])
            units = sorted({e.unit for e in elems})
            starts = ["" if e.start is None else str(e.start) for e in elems]
            shown = starts[0] if len(set(starts)) == 1 else " ".join(starts)
            rows.append((f"{base}[1..{len(elems)}]", v.causality, _type_text(v),
                         units[0] if len(units) == 1 else ",".join(units),
                         shown if len(shown) <= 24 else "(varies)", v.description))
        else:
            done.add(name)
            rows.append((name, v.causality, _type_text(v), v.unit,
                         "" if v.start is None else str(v.start), v.description))
    order = {"input": 0, "output": 1, "parameter": 2, "local": 3}
    rows.sort(key=lambda r: order.get(r[1], 4))
    return rows


def _print_table(rows, header):
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header) - 1)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths) + "  {}"
    print(fmt.format(*header))
    for r in rows:
        print(fmt.format(*[str(x) for x in r]))


def cmd_info(args) -> int:
    from models.framework.build import build_fmu, builtin_units
    from .config import SYSTEMS_DIR, builtin_names
    target = args.target
    p = Path(target)
    header = ("name", "causality", "type", "unit", "start", "description")
    if p.suffix == ".fmu" or target in builtin_units():
        if p.suffix == ".fmu" and not p.is_file():
            return _fail(f"{_cut(str(p), 300)}: FMU file not found")
        try:
            path = p if p.suffix == ".fmu" else build_fmu(target)
        except OSError as e:
            from models.framework.build import fmu_dir_origin
            where, origin = fmu_dir_origin()
            return _fail(f"{origin} {_cut(str(where), 300)}: cannot write the FMU of {target}: "
                         f"{os_error_text(e)}")
        from .errors import Problems
        from .plan import read_unit_vars
        problems = Problems()
        uv = read_unit_vars(path, path, "", problems)
        problems.raise_if_any()
        md = uv.md
        print(f"{md.modelName}: {md.description or ''}\n  {path} (FMI {md.fmiVersion}, "
              f"{'co-simulation' if md.coSimulation else 'model exchange'})\n")
        _print_table(_fmu_table(md), header)
        _print_enumerations(uv)
        return 0
    sys_path = p if p.suffix == ".toml" else SYSTEMS_DIR / f"{target}.toml"
    if not sys_path.is_file():
        return _fail(f"{_cut(target, 200)!r} is neither an .fmu file, a built-in unit, nor a "
                     "system file; "
                     f"allowed: a .fmu path, a system .toml, a unit ({', '.join(builtin_units())})"
                     f" or a built-in system ({', '.join(builtin_names(SYSTEMS_DIR))})")
    from .config import ScenarioConfig
    from .errors import Problems
    from .plan import make_plan
    from .config import load_system
    problems = Problems()
    sy = load_system(sys_path, problems)
    if sy is None:
        problems.raise_if_any()
    # the system's own problems and those its FMUs show, all at once (as validate says them)
    sc = ScenarioConfig(path=sys_path, system=str(sys_path), duration=sy.base_step,
                        record_signals=[], system_config=sy)
    plan = make_plan(sc, problems)
    problems.raise_if_any()
    print(f"system {sys_path}: {len(plan.units)} units, {plan.algorithm}, base step "
          f"{plan.base_step} s, order {' -> '.join(plan.order)}")
    for name, ru in plan.units.items():
        print(f"\n[{name}] {ru.builtin or ru.fmu_path}, step {ru.step_mult * plan.base_step} s")
        _print_table(_fmu_table(ru.vars.md), header)
        _print_enumerations(ru.vars)
    print("\nconnections:")
    for a, b, _ in sy.connections:
        print(f"  {a} -> {b}")
    return 0


def cmd_list(args) -> int:
    from models.framework.build import builtin_units
    from . import bench
    from .config import SCENARIOS_DIR, SYSTEMS_DIR, builtin_names
    from .sweep import SWEEPS_DIR
    print("units:      " + ", ".join(builtin_units()))
    print("systems:    " + ", ".join(builtin_names(SYSTEMS_DIR)))
    print("scenarios:  " + ", ".join(builtin_names(SCENARIOS_DIR)))
    print("sweeps:     " + ", ".join(builtin_names(SWEEPS_DIR)))
    print("benchmarks: " + ", ".join(sorted(bench.find())))
    return 0


def cmd_plot(args) -> int:
    from analysis.traces import TraceError, plot_signals
    for f in args.results:
        if not (Path(f) / "trace.csv").is_file():
            return _fail(f"{_cut(str(f), 300)}: no trace.csv here; allowed: results folders "
                         "written by "
                         "'valvesim run'")
    if args.out:
        out = Path(args.out)
    elif len(args.results) == 1:
        out = Path(args.results[0]) / "trace.png"
    else:
        return _fail("plot: several results folders and no --out; allowed: --out FILE.png "
                     "(the figure of several runs belongs to none of them)")
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        return _fail(f"--out {out}: not a .png, .pdf or .svg file name")
    option = "--out" if args.out else "the figure (plot's default)"
    if overwrite_problem(out, args.force, option):
        return _fail(overwrite_problem(out, args.force, option))
    try:
        fig, notes = plot_signals(args.results, args.signals or ["*"], with_notes=True)
    except (TraceError, ValueError) as e:
        return _fail(str(e))
    tmp = out.with_name(f".{out.stem}.{os.getpid()}{out.suffix}")
    try:  # whole or not at all: an interrupted save leaves the figure that was there
        fig.savefig(tmp, dpi=100)
        os.replace(tmp, out)
    except OSError as e:
        return _fail(f"--out {_cut(str(out), 300)}: cannot write the figure: {e.strerror}")
    finally:
        try:
            tmp.unlink()
        except OSError:
            pass
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    print(out)
    return 0


def cmd_learn(args) -> int:
    """Learn a 6-D skill from a folder of demonstrations (models.lib.demos) into a JSON file."""
    from models.lib.demos import DemoError, demo_files, learn_from, oddities, read_all
    out = Path(args.out)
    if out.suffix != ".json":
        return _fail(f"--out {_cut(str(out), 300)}: not a .json file name")
    if overwrite_problem(out, args.force):
        return _fail(overwrite_problem(out, args.force))
    if args.states < 1:
        return _fail(f"--states {args.states}: allowed: an integer >= 1")
    try:
        files = demo_files(Path(args.demos))
        demos = read_all(files)
        for w in oddities(files, demos):
            print(f"valvesim: warning: {w}", file=sys.stderr)
        skill, hashes = learn_from(files, demos, n_states=args.states)
    except DemoError as e:
        return _fail(str(e))
    except ValueError as e:  # the DMP's own checks
        return _fail(f"{_cut(args.demos, 300)}: {e}")
    tmp = out.with_name(f".{out.name}.{os.getpid()}")
    try:
        tmp.write_text(skill.dumps(hashes) + "\n")
        os.replace(tmp, out)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        return _fail(f"--out {_cut(str(out), 300)}: cannot be written: {os_error_text(e)}")
    print(f"{out}: {skill.n_states} states over {skill.duration_:.6g} s, from "
          f"{count_of(len(hashes), 'demonstration')}")
    return 0


def cmd_demos_record(args) -> int:
    """Record demonstrations: the `demonstrate` scenario once per demonstration."""
    from .demos import RecordError, record
    out = Path(args.out)
    if args.count < 1:
        return _fail(f"--count {args.count}: allowed: an integer >= 1")
    if not 0 <= args.seed < 2 ** 31 // 1000:
        return _fail(f"--seed {args.seed}: allowed: an integer from 0 to {2 ** 31 // 1000 - 1}"
                     " (demonstration i's pilot seed is 1000 seed + i)")
    if out.exists() and not out.is_dir():
        return _fail(f"--out {_cut(str(out), 300)}: exists and is not a folder")
    old = sorted(out.glob("*.csv")) if out.is_dir() else []
    if old and not args.force:
        return _fail(f"--out {_cut(str(out), 300)}: already holds {count_of(len(old), 'demonstration')}"
                     "; allowed: a new or empty folder, or --force to replace them")
    fixed = [s for s in args.set if s.split("=", 1)[0].split("[", 1)[0].strip()
             in ("controller.mode", "pilot.seed", "vehicle.eta")]
    if fixed:
        return _fail(f"--set {_cut(fixed[0], 80)}: the recording sets it itself (teleoperation, "
                     "and each demonstration's pilot seed and start pose from --seed); allowed: "
                     "any other unit.variable=value")

    def progress(i, n, m):
        print(f"demonstration {i + 1}/{n}: {m['sim_time_s']:.1f} s, ended "
              f"{1000 * m['final_position_error_m']:.1f} mm from the handle's centre, roll "
              f"error {m['final_roll_error_deg']:.2f} deg; vehicle moving "
              f"{m['vehicle_branch_s']:.0f} s", file=sys.stderr)
    import shutil
    import tempfile
    try:  # recorded aside, then put in place: a failure loses none of the folder's files
        out.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.recording-", dir=out.parent))
    except OSError as e:
        return _fail(f"--out {_cut(str(out), 300)}: cannot be written: {os_error_text(e)}")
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
        return _fail(f"--out {_cut(str(out), 300)}: cannot be written: {os_error_text(e)}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{out}: {count_of(len(files), 'demonstration')}")
    return 0


def cmd_skill(args) -> int:
    """Show a skill file and check its demonstrations' hashes."""
    from models.lib.demos import DemoError, check_hashes
    from models.lib.dmp import DMP
    path = Path(args.skill)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        return _fail(f"{_cut(str(path), 300)}: cannot be read: "
                     f"{os_error_text(e) if isinstance(e, OSError) else 'not UTF-8 text'}")
    try:
        skill = DMP.loads(text)
        recorded = skill.demonstrations_
    except (ValueError, KeyError, TypeError) as e:
        return _fail(f"{_cut(str(path), 300)}: not a skill file ({_cut(str(e), 200)}); "
                     "allowed: a file written by valvesim learn")
    print(f"{path}: {skill.dim}-D skill, {skill.n_states} states over {skill.duration_:.6g} s, "
          f"stiffness {skill.stiffness}{' (consistent targets)' if skill.consistent else ''}, "
          f"from {count_of(len(recorded), 'demonstration')}")
    if args.demos is not None:
        try:
            warnings = check_hashes(path, recorded, Path(args.demos))
        except DemoError as e:
            return _fail(f"--demos {e}")
        for w in warnings:
            print(f"valvesim: warning: {w}", file=sys.stderr)
        if not warnings:
            print(f"{args.demos}: the demonstrations match the skill's SHA-256")
    return 0


def cmd_frames(args) -> int:
    """A contact sheet of the frames a vision unit saved (its frames_dir)."""
    import cv2
    from models.lib.vision import contact_sheet
    folder = Path(args.frames)
    if (folder / "frames").is_dir():
        folder = folder / "frames"
    files = sorted(folder.glob("frame_*.jpg")) if folder.is_dir() else []
    if not files:
        return _fail(f"{_cut(str(args.frames), 300)}: no frame_*.jpg there; allowed: the "
                     "folder a vision unit saved its frames in (--set "
                     "'vision.frames_dir=\"DIR\"'), or a folder holding it as frames/")
    if args.every < 1:
        return _fail(f"--every {args.every}: allowed: an integer >= 1")
    if args.columns < 1:
        return _fail(f"--columns {args.columns}: allowed: an integer >= 1")
    out = Path(args.out) if args.out else folder.parent / "contact_sheet.png"
    if out.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        return _fail(f"--out {_cut(str(out), 300)}: not a .png or .jpg file name")
    if overwrite_problem(out, args.force):
        return _fail(overwrite_problem(out, args.force))
    picked = files[::args.every]
    images = [cv2.imread(str(f)) for f in picked]
    bad = [f for f, im in zip(picked, images) if im is None]
    if bad:
        return _fail(f"{_cut(str(bad[0]), 300)}: not an image OpenCV can read")
    sheet = contact_sheet(images, columns=min(args.columns, len(images)),
                          captions=[f.stem for f in picked])
    try:
        written = cv2.imwrite(str(out), sheet)
    except cv2.error:
        written = False
    if not written:
        return _fail(f"--out {_cut(str(out), 300)}: cannot be written (a .png or .jpg name "
                     "in a writable folder)")
    print(f"{out}: {count_of(len(picked), 'frame')} of {len(files)}")
    return 0


def _out_file_problem(out: Path, suffix: str, force: bool, seed: int) -> str | None:
    """Why --out (a new file of ``suffix``, or an existing one with --force) or --seed will
    not do, or None."""
    if out.suffix.lower() != suffix:
        return f"--out {_cut(str(out), 300)}: not a {suffix} file name"
    problem = overwrite_problem(out, force)
    if problem:
        return problem
    if not 0 <= seed < 2 ** 63:
        return f"--seed {seed}: allowed: an integer from 0 to 2^63 - 1"
    return None


def _write_atomically(out: Path, write) -> str | None:
    """write(path) into a hidden file beside ``out``, then renamed onto it; the problem text
    on failure (nothing left behind), else None."""
    tmp = out.with_name(f".{out.name}.{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, out)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        return f"--out {_cut(str(out), 300)}: cannot be written: {os_error_text(e)}"
    return None


def cmd_template(args) -> int:
    """Write the panel template of a seed (models.lib.vision.make_template) as a PNG."""
    import cv2
    from models.lib.vision import make_template
    out = Path(args.out)
    problem = _out_file_problem(out, ".png", args.force, args.seed)
    if problem:
        return _fail(problem)
    ok, data = cv2.imencode(".png", make_template(args.seed))
    problem = _write_atomically(out, lambda tmp: tmp.write_bytes(data.tobytes()))
    if problem:
        return _fail(problem)
    print(f"{out}: the panel template of seed {args.seed}")
    return 0


def cmd_noise_model(args) -> int:
    """Measure the image mode on seeded views and write the geometric mode's noise model
    (models.vision.noise)."""
    from models.lib.vision import PRESETS
    from models.vision import noise
    out = Path(args.out)
    problem = _out_file_problem(out, ".json", args.force, args.seed)
    if problem:
        return _fail(problem)
    if args.preset not in PRESETS:
        return _fail(f"--preset {_cut(args.preset, 40)}: allowed: {', '.join(PRESETS)}")
    if not 200 <= args.frames <= 100_000:
        return _fail(f"--frames {args.frames}: allowed: 200 to 100000 (fewer leave the model's "
                     "bins empty)")

    def progress(i, n):
        if i % 100 == 0 or i == n:
            print(f"\rnoise model: frame {i}/{n}", end="" if i < n else "\n", file=sys.stderr,
                  flush=True)
    rows = noise.measure(args.frames, args.preset, args.seed, progress=progress)
    try:
        model = noise.fit(rows, args.preset, args.seed)
    except ValueError as e:
        return _fail(str(e))
    problem = _write_atomically(out, lambda tmp: noise.write(model, tmp))
    if problem:
        return _fail(problem)
    print(noise.summary(model))
    print(f"{out}: the noise model of {count_of(args.frames, 'frame')}, preset {args.preset}, "
          f"seed {args.seed}")
    return 0


def cmd_bench(args) -> int:
    from . import bench
    if args.list or not args.name:
        for name, fn in sorted(bench.find().items()):
            print(f"{name:<10} {fn.__module__}")
        return 0 if args.list else _fail("bench: name a benchmark; allowed: "
                                         + ", ".join(sorted(bench.find())))
    try:
        return bench.main(args.name, quick=args.quick, strict=args.strict)
    except RuntimeError as e:  # CasADi wraps a Ctrl-C inside its solvers
        if "KeyboardInterrupt" in str(e):
            raise KeyboardInterrupt from None
        raise


def _version() -> str:
    """The installed package's version (pyproject.toml's), or the checkout's."""
    try:
        from importlib.metadata import version
        return version("valvesim")
    except Exception:  # a checkout that is not installed
        import tomllib
        with open(Path(__file__).resolve().parent.parent / "pyproject.toml", "rb") as f:
            return tomllib.load(f)["project"]["version"] + " (not installed)"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="valvesim", description="valvesim: an FMI 2.0 "
                                 "co-simulation of an AUV learning valve turning by demonstration")
    ap.add_argument("--version", action="version", version=f"valvesim {_version()}")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run a scenario into a results folder")
    p.add_argument("scenario", help="a scenario .toml file or a built-in scenario name")
    p.add_argument("--out", help="results folder (default results/NAME-TIMESTAMP)")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.VAR=VALUE",
                   help="override a parameter or start value (TOML value); repeatable")
    p.add_argument("--force", action="store_true", help="replace an earlier results folder at "
                   "--out whole (a run never overwrites results otherwise)")
    p.add_argument("--quiet", action="store_true", help="print nothing (a failure's status "
                   "still goes to stderr); everything is in the results folder")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("sweep", help="run a sweep file's runs on worker processes into one "
                       "table (sweep.csv); the same folder again resumes it")
    p.add_argument("sweep", help="a sweep .toml file or a built-in sweep name")
    p.add_argument("--out", help="the sweep's folder (default results/sweeps/NAME)")
    p.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    p.add_argument("--scheduler", help="a Dask scheduler's address (tcp://HOST:PORT), or "
                   "local for a LocalCluster here (default: this machine's pool)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("figures", help="run what the paper's figures need (the two "
                       "experiments, the sweeps) and write every figure as PNG, the notebooks "
                       "executed")
    p.add_argument("out", help="the folder for the figures, runs, sweeps and notebooks")
    p.add_argument("--quick", action="store_true", help="a few runs per sweep (a minute)")
    p.add_argument("--workers", type=int, help="sweep workers (default: one per core)")
    p.set_defaults(func=cmd_figures)
    p = sub.add_parser("regress", help="run scenarios against their golden traces in "
                       "tests/golden (a signal out of its band fails, and says where)")
    p.add_argument("scenarios", nargs="*", help="scenario names (default: every golden)")
    p.add_argument("--update", action="store_true", help="rewrite the goldens on purpose, "
                   "printing what moved")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.VAR=VALUE",
                   help="an override for every scenario whose system has that unit (the "
                   "others run as they are)")
    p.add_argument("--goldens", help="the goldens' folder (default tests/golden)")
    p.add_argument("--until", type=float, metavar="SECONDS", help="run and compare each "
                   "golden's first SECONDS only (a quick check; not with --update)")
    p.set_defaults(func=cmd_regress)
    p = sub.add_parser("export", help="a system (or a scenario's system with its values) as "
                       "an SSP 1.0 archive for other masters (libcosim, FMPy)")
    p.add_argument("name", help="a built-in scenario or system, or a path to its .toml file "
                   "(a name is looked up as a scenario first)")
    p.add_argument("--ssp", metavar="OUT.ssp", help="the SSP archive to write")
    p.add_argument("--force", action="store_true", help="replace files that exist")
    p.add_argument("--cosim-scenario", metavar="OUT.json", help="the scenario's events in "
                   "libcosim's scenario format (load_scenario), to run beside the archive")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.VAR=VALUE")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("validate", help="check a scenario and its system without running")
    p.add_argument("scenario")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.VAR=VALUE")
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("build", help="build the built-in units' FMUs (cached by source hash)")
    p.add_argument("units", nargs="*", help="units to build (default: all)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--dest", help="folder for the FMUs (default fmus/ or $VALVESIM_FMU_DIR)")
    p.set_defaults(func=cmd_build)
    p = sub.add_parser("info", help="table of an FMU's, unit's or system's ports with units")
    p.add_argument("target", help="a .fmu file, a built-in unit, or a system file or name")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("list", help="list built-in units, systems and scenarios")
    p.set_defaults(func=cmd_list)
    p = sub.add_parser("plot", help="plot recorded signals of results folders to a PNG")
    p.add_argument("results", nargs="+", help="results folders (overlaid)")
    p.add_argument("--signals", nargs="+", metavar="GLOB",
                   help="signals to plot, globs over unit.variable (default: all)")
    p.add_argument("--force", action="store_true", help="replace a figure that exists")
    p.add_argument("--out", help="figure file, .png, .pdf or .svg (default RESULTS/trace.png "
                   "for one folder; required for several)")
    p.set_defaults(func=cmd_plot)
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
    p = sub.add_parser("frames", help="a contact sheet of the frames a vision unit saved "
                       "(run with --set 'vision.frames_dir=\"DIR\"')")
    p.add_argument("frames", help="the frames' folder, or a folder holding it as frames/")
    p.add_argument("--every", type=int, default=8, help="every Nth frame (default 8: 2 s)")
    p.add_argument("--columns", type=int, default=6, help="thumbnails per row (default 6)")
    p.add_argument("--out", help="the sheet (default: contact_sheet.png beside the frames)")
    p.add_argument("--force", action="store_true", help="replace a sheet that exists")
    p.set_defaults(func=cmd_frames)
    p = sub.add_parser("template", help="write the panel's texture of a seed (the vision "
                       "unit's reference image) as a PNG")
    p.add_argument("--seed", type=int, default=0, help="the texture's seed (default 0)")
    p.add_argument("--out", required=True, help="the image to write (.png)")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=cmd_template)
    p = sub.add_parser("noise-model", help="measure the vision unit's image mode on seeded "
                       "views and write the geometric mode's noise model (.json)")
    p.add_argument("--frames", type=int, default=1500, help="views to measure (default 1500)")
    p.add_argument("--preset", default="moderate", help="degradation preset (default moderate)")
    p.add_argument("--seed", type=int, default=0, help="the views' seed (default 0)")
    p.add_argument("--out", required=True, help="the noise model to write (.json)")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=cmd_noise_model)
    p = sub.add_parser("demos", help="demonstrations: record them with the synthetic pilot")
    dsub = p.add_subparsers(dest="demos_command", required=True)
    p = dsub.add_parser("record", help="run the demonstrate scenario once per demonstration "
                        "(pilot seed and start pose from --seed) and write one CSV each")
    p.add_argument("--count", type=int, default=5, help="how many (default 5)")
    p.add_argument("--seed", type=int, default=0, help="the batch's seed (default 0)")
    p.add_argument("--out", required=True, help="folder for the demonstration CSVs")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.VAR=VALUE",
                   help="override for every run (the panel's pose, the pilot's style, ...)")
    p.add_argument("--force", action="store_true", help="replace the folder's demonstrations")
    p.set_defaults(func=cmd_demos_record)
    p = sub.add_parser("bench", help="run a benchmark: it prints its figures beside a "
                       "baseline measured in the same run, and the ratio")
    p.add_argument("name", help="which benchmark (valvesim bench --list shows them)", nargs="?")
    p.add_argument("--list", action="store_true", help="list the benchmarks and where they live")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--strict", action="store_true", help="exit 3 when a figure is over its "
                   "budget (by default the exit code is 0 and the last line says so)")
    p.set_defaults(func=cmd_bench)
    return ap


def main(argv=None) -> int:
    from .errors import ConfigError
    from .interrupts import catch_early_interrupts
    args = build_parser().parse_args(argv)
    previous = catch_early_interrupts()
    try:
        return args.func(args)
    except ConfigError as e:
        print(f"valvesim: {_cut(str(e), 20000)}", file=sys.stderr)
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
        from models.framework.build import BuildError
        from .cfmu import CompileError
        from .interrupts import interrupt_pending
        if interrupt_pending():  # what failed, failed for a Ctrl-C (inside an FMU, CasADi)
            print("valvesim: interrupted", file=sys.stderr)
            return 130
        if isinstance(e, (BuildError, CompileError)):
            return _fail(str(e))
        if isinstance(e, OSError):  # the environment's, not ours: say which file
            return _fail(f"{_cut(str(e.filename or 'I/O'), 300)}: {e.strerror or e}")
        if os.environ.get("VALVESIM_DEBUG"):
            raise
        print(f"valvesim: internal error: {type(e).__name__}: {_cut(str(e))} (set "
              "VALVESIM_DEBUG=1 for the traceback, and please report it)", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        from .interrupts import release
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


if __name__ == "__main__":
    entry()
