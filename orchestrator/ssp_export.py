"""Systems as SSP 1.0 archives (System Structure and Parameterization, Modelica Association):
``valvesim export NAME --ssp OUT.ssp`` writes a system (or a scenario's system with its
scenario's values) as an archive that libcosim, FMPy and other tools read.

The archive holds ``SystemStructure.ssd`` (the components, each with its connectors, their
types and units, the connections, the units' SI definitions), each component's FMU under
``resources/`` and its parameter and start values as an SSV parameter set
(``resources/NAME.ssv``, floats written at round-trip precision: ``repr``). libcosim needs its
own annotations: ``osp:FixedStepAlgorithm baseStepSize`` in the default experiment (without it
libcosim has no algorithm) and ``osp:StepSizeHint`` per component (each unit's step).

What SSP cannot say goes into valvesim's own annotation (``org.valvesim``: the algorithm, a
declared order, the labels), which other tools skip (libcosim's fixed-step algorithm is a
Jacobi scheme); the scenario's events have their own export (:func:`cosim_scenario`);
recording and metrics stay in the scenario.
"""
from __future__ import annotations

import json
import math
import tempfile
import tomllib
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .api import load
from .config import SCENARIOS_DIR, find_scenario, find_system
from .errors import ConfigError, Problem, Problems, truncated
from .physical_units import BASE as _BASE
from .physical_units import unit_definition
from .ssp_format import OSP, OSP_TYPE, SSC, SSD, SSV, VS, VS_TYPE
from .ssp_import import load_ssp_system


def _real(x: float) -> str:
    return repr(float(x))


def _value_xml(var, value) -> str:
    t = var.type
    if t == "Real":
        return f'<ssv:Real value="{_real(value)}"/>'
    if t == "Integer":
        return f'<ssv:Integer value="{int(value)}"/>'
    if t == "Boolean":
        return f'<ssv:Boolean value="{"true" if value else "false"}"/>'
    if t == "Enumeration":  # by its item's name (SSP 1.0, ssv:Enumeration)
        name = {x: n for n, x in (var.items or {}).items()}.get(int(value), str(int(value)))
        return (f"<ssv:Enumeration value={quoteattr(name)}"
                + (f" name={quoteattr(var.enum_type)}" if var.enum_type else "") + "/>")
    return f"<ssv:String value={quoteattr(str(value))}/>"


def parameter_set(name: str, values) -> str:
    """The SSV document of one component's parameter and start values [(Var, value)]."""
    rows = "\n".join(f"    <ssv:Parameter name={quoteattr(v.name)}>{_value_xml(v, x)}"
                     "</ssv:Parameter>" for v, x in values)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<ssv:ParameterSet xmlns:ssv="{SSV}" version="1.0" name={quoteattr(name)}>\n'
            f"  <ssv:Parameters>\n{rows}\n  </ssv:Parameters>\n</ssv:ParameterSet>\n")


def system_structure(plan, name: str) -> tuple[str, dict]:
    """The SSD document of a loaded plan and the SSV documents by archive path."""
    units_used: dict[str, str] = {}
    enums_used: dict[str, dict] = {}  # the Enumerations' types: name -> items
    elements, ssvs = [], {}
    for uname, ru in plan.units.items():
        conns = []
        for v in ru.vars.scalars.values():
            if v.causality not in ("input", "output"):
                continue
            unit = ""
            if v.type == "Real" and v.unit:
                units_used[v.unit] = v.unit
                unit = f" unit={quoteattr(v.unit)}"
            if v.type == "Enumeration":
                enums_used.setdefault(v.enum_type, v.items or {})
            typ = {"Real": f"<ssc:Real{unit}/>", "Integer": "<ssc:Integer/>",
                   "Boolean": "<ssc:Boolean/>", "String": "<ssc:String/>",
                   "Enumeration": f"<ssc:Enumeration name={quoteattr(v.enum_type)}/>"}[v.type]
            conns.append(f"          <ssd:Connector name={quoteattr(v.name)} "
                         f'kind="{v.causality}">{typ}</ssd:Connector>')
        ssv_path = f"resources/{uname}.ssv"
        ssvs[ssv_path] = parameter_set(uname, plan.start_values.get(uname, []))
        step = plan.base_step * ru.step_mult
        elements.append(
            f"      <ssd:Component name={quoteattr(uname)} source=\"resources/{uname}.fmu\" "
            f'type="application/x-fmu-sharedlibrary">\n'
            f"        <ssd:Connectors>\n" + "\n".join(conns) + "\n        </ssd:Connectors>\n"
            f"        <ssd:ParameterBindings>\n"
            f"          <ssd:ParameterBinding source=\"{ssv_path}\"/>\n"
            f"        </ssd:ParameterBindings>\n"
            f"        <ssd:Annotations>\n"
            f'          <ssc:Annotation type="{OSP_TYPE}">\n'
            f'            <osp:StepSizeHint value="{_real(step)}"/>\n'
            f"          </ssc:Annotation>\n"
            f"        </ssd:Annotations>\n"
            f"      </ssd:Component>")
    connections = "\n".join(
        f"      <ssd:Connection startElement={quoteattr(su)} startConnector={quoteattr(sv.name)}"
        f" endElement={quoteattr(du)} endConnector={quoteattr(dv.name)}/>"
        for su, sv, du, dv in plan.connections)
    for v, _ in (x for values in plan.start_values.values() for x in values):
        if v.type == "Enumeration":
            enums_used.setdefault(v.enum_type, v.items or {})
    enum_rows = [f"    <ssc:Enumeration name={quoteattr(e)}>" + "".join(
        f"<ssc:Item name={quoteattr(n)} value=\"{x}\"/>" for n, x in items.items()) +
        "</ssc:Enumeration>" for e, items in sorted(enums_used.items())]
    unit_rows = []
    for u in sorted(units_used):
        d = unit_definition(u)
        if d is None:  # a symbol SI does not know: dimensionless, stated as such
            attrs = ""
        else:
            exps, factor = d
            attrs = "".join(f' {b}="{e}"' for b, e in zip(_BASE, exps) if e)
            if factor != 1.0:
                attrs += f' factor="{_real(factor)}"'
        unit_rows.append(f"    <ssc:Unit name={quoteattr(u)}><ssc:BaseUnit{attrs}/></ssc:Unit>")
    stop = plan.base_step * plan.n_steps
    sy = plan.system
    labels = [f"          <vs:Label name={quoteattr(k)} value={quoteattr(v)}/>"
              for k, v in sy.labels.items()]
    # a seed the plan derived from the scenario's seed is in the SSV (libcosim derives none)
    # and named here, so that valvesim, importing, derives it again from its own scenario's
    vs_rows = [f'        <vs:Master algorithm="{plan.algorithm}"' +
               (f" order={quoteattr(' '.join(sy.order))}" if sy.order else "") +
               (f" derivedSeeds={quoteattr(' '.join(plan.seeds))}" if plan.seeds else "") +
               (">\n" + "\n".join(labels) + "\n        </vs:Master>" if labels else "/>")]
    described = f" description={quoteattr(sy.description)}" if sy.description else ""
    ssd = (f'<?xml version="1.0" encoding="UTF-8"?>\n'
           f'<ssd:SystemStructureDescription xmlns:ssd="{SSD}" xmlns:ssc="{SSC}" '
           f'xmlns:osp="{OSP}" xmlns:vs="{VS}" name={quoteattr(name)} version="1.0">\n'
           f"  <ssd:System name={quoteattr(name)}{described}>\n"
           f"    <ssd:Elements>\n" + "\n".join(elements) + "\n    </ssd:Elements>\n" +
           # the schemas want no empty lists: a system without connections or units has none
           (f"    <ssd:Connections>\n{connections}\n    </ssd:Connections>\n"
            if connections else "") +
           f"  </ssd:System>\n" +
           ("  <ssd:Enumerations>\n" + "\n".join(enum_rows) + "\n  </ssd:Enumerations>\n"
            if enum_rows else "") +
           ("  <ssd:Units>\n" + "\n".join(unit_rows) + "\n  </ssd:Units>\n"
            if unit_rows else "") +
           f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{_real(stop)}">\n'
           f"    <ssd:Annotations>\n"
           f'      <ssc:Annotation type="{OSP_TYPE}">\n'
           f"        <osp:Algorithm>\n"
           f'          <osp:FixedStepAlgorithm baseStepSize="{_real(plan.base_step)}"/>\n'
           f"        </osp:Algorithm>\n"
           f"      </ssc:Annotation>\n"
           f'      <ssc:Annotation type="{VS_TYPE}">\n' + "\n".join(vs_rows) + "\n"
           f"      </ssc:Annotation>\n"
           f"    </ssd:Annotations>\n"
           f"  </ssd:DefaultExperiment>\n"
           f"</ssd:SystemStructureDescription>\n")
    return ssd, ssvs


def export_ssp(plan, out: Path, name: str | None = None) -> Path:
    """Write the plan's system as an SSP archive at ``out``; returns it."""
    return write_ssp(plan, out, *system_structure(plan, name or plan.system.path.stem))


def write_ssp(plan, out: Path, ssd: str, ssvs: dict) -> Path:
    """The archive of an SSD and its SSVs (:func:`system_structure`) with the plan's FMUs."""
    def write(tmp):
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ssd)
            for path, text in ssvs.items():
                z.writestr(path, text)
            for uname, ru in plan.units.items():
                z.write(ru.fmu_path, f"resources/{uname}.fmu")
    return _write_atomically(Path(out), write, "--ssp")


def _write_atomically(out: Path, write, option: str) -> Path:
    """``write(tmp)`` then rename onto ``out``: a failed export leaves no half file under the
    name, and no temporary one; a folder in the way is refused, naming the option."""
    if out.is_dir():
        raise ConfigError([Problem("command line", f"{option} {cut_text(out)}", "is a folder",
                                   "a file to write (.ssp for --ssp, .json for "
                                   "--cosim-scenario)")])
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    try:
        write(tmp)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def cut_text(p) -> str:
    return truncated(str(p), 200)


def plan_for(name: str, sets=()):
    """The plan of a scenario (built-in name or path: its system with the scenario's values),
    or of a system alone (built-in name or path: its own values, a 10 s default experiment)."""
    path = find_scenario(name)
    if path.is_file() and path.suffix == ".toml" and \
            not (path.parent != SCENARIOS_DIR and _is_system(path)):
        return load(str(path), list(sets))
    system = find_system(name, Path.cwd() / "here")  # a path: relative to the current folder
    if not system.is_file():
        p = Problems()
        p.add(Path(name), "", f"no scenario or system {name[:80]!r}",
              "a built-in scenario or system name, or a path to a scenario's or a system's "
              ".toml file, or to an SSP archive (.ssp, .ssd)")
        raise ConfigError(p)
    with tempfile.TemporaryDirectory(prefix="valvesim_export_") as tmp:
        sc = Path(tmp) / f"{system.stem}.toml"
        # a JSON string is a TOML basic string (the same escapes)
        sc.write_text(f"system = {json.dumps(str(system.resolve()))}\nduration = 10.0\n")
        return load(str(sc), list(sets))


def _is_system(path: Path) -> bool:
    """A .toml file that is a system (it has units), not a scenario (it names a system)."""
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return "units" in doc and "system" not in doc


def libcosim_run(archive: Path, n_steps: int, signals: list[str], every: int = 1,
                 scenario: Path | None = None) -> dict:
    """Run an exported archive in libcosim (libcosimpy: ``CosimExecution.from_ssp_file``, and
    ``load_scenario`` for a scenario written by :func:`write_cosim_scenario`) for ``n_steps``
    of its base step; returns {"unit.variable": array} of the ``signals`` (Real, Integer or
    Boolean), sampled as valvesim records them: every ``every`` steps and after the last
    (valvesim's row at t = 0 aside).

    libcosim applies an SSV parameter set to inputs and parameters only (its ssp_loader warns
    "Non-input causality" and skips the rest): the start values of the units' states, which
    valvesim's units declare as outputs with ``initial="exact"``, are read from the archive
    (its SSV files or inline parameter sets, as valvesim imports it) and given to libcosim as
    initial values (``real_initial_value`` and kin), which it sets before initialisation as
    valvesim's master does."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    problems = Problems()
    system = load_ssp_system(Path(archive), problems)  # its values, as valvesim reads them
    problems.raise_if_any()
    log_output_level(CosimLogLevel.ERROR)  # its loader's warnings are the skipped starts
    ex = CosimExecution.from_ssp_file(ssp_path=str(archive))

    def text(s):
        return s.decode() if isinstance(s, bytes) else s
    index = {text(s.name): s.index for s in ex.slave_infos()}
    refs = {u: {text(v.name): v for v in ex.slave_variables(i)} for u, i in index.items()}
    setters = {0: ex.real_initial_value, 1: ex.integer_initial_value,
               3: ex.boolean_initial_value, 2: ex.string_initial_value}
    for u, uc in system.units.items():
        for name, x in {**uc.parameters, **uc.start}.items():
            v = refs[u][name]
            if int(v.causality) in (0, 1):  # libcosim's parameter, or input: applied by it
                continue
            setters[int(v.type)](index[u], v.reference, x)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    if scenario is not None:
        manager = CosimManipulator.create_scenario_manager()
        ex.add_manipulator(manager)
        if not ex.load_scenario(manager, str(scenario)):
            raise RuntimeError(f"{scenario}: libcosim could not load the scenario")
    get = {0: obs.last_real_values, 1: obs.last_integer_values, 3: obs.last_boolean_values}
    where = []
    for s in signals:
        u, name = s.split(".", 1)
        v = refs[u][name]
        where.append((s, get[int(v.type)], index[u], [v.reference]))
    rows = [k for k in range(1, n_steps + 1) if k % every == 0 or k == n_steps]
    out = {s: np.empty(len(rows)) for s in signals}
    done = 0
    for r, k in enumerate(rows):
        ex.step(k - done)
        done = k
        for s, fn, i, ref in where:
            out[s][r] = fn(i, ref)[0]
    return out


def _ns(t: float) -> int:
    """libcosim's time point of a double time: nanoseconds, truncated (its ``to_duration``,
    a ``duration_cast`` of the double product)."""
    return math.trunc(t * 1e9)


def cosim_scenario(plan) -> tuple[dict, list[str]]:
    """The scenario's events in libcosim's scenario format (``scenario_parser.cpp``: events
    of ``time``, ``model``, ``variable``, ``action`` and ``value``; ``end``), and notes on
    what was translated. A vector event becomes one event per element; an event's
    ``duration`` becomes the scheduled reset the plan already holds; each time is the step
    start at which valvesim fires it. Refused, naming the event (ConfigError): what libcosim
    would do at another step."""
    h, path = plan.base_step, plan.scenario.path
    problems, notes, events = Problems(), [], []
    step_ns = _ns(h)
    if step_ns <= 0 or abs(step_ns * 1e-9 - h) > 1e-15 * max(1.0, h):
        problems.add(path, "system", f"the base step {h!r} s becomes {step_ns} ns in libcosim "
                     "(its time is integer nanoseconds, and it truncates the double's product)",
                     "a base step that libcosim holds exactly (0.01, 0.001, 1e-4, ...)")
        problems.raise_if_any()
    for ev in plan.events:
        t = ev.step * h
        mult = plan.units[ev.unit].step_mult
        if ev.var.causality == "output" and mult > 1 and ev.step % mult:
            problems.add(path, ev.key, f"an event on the output {ev.source} at t = {t!r} s, "
                         f"inside a step of {ev.unit!r} ({mult * h!r} s): valvesim applies it at "
                         "that step's end, libcosim after the unit's next step",
                         f"a time on the steps of {ev.unit!r} (a multiple of "
                         f"{mult * h!r} s)")
            continue
        fires = -(-_ns(t) // step_ns)  # libcosim: the first step start at or after the time
        if fires != ev.step:
            problems.add(path, ev.key, f"libcosim would fire it at step {fires}, valvesim at "
                         f"step {ev.step} (t = {t!r} s)", "a time on the base step's grid")
            continue
        if ev.key.endswith(".duration"):
            notes.append(f"{ev.key[:-9]}: its duration is a reset at t = {t!r} s")
        values = ev.value if ev.value is not None else [None] * len(ev.elements)
        for v, x in zip(ev.elements, values):
            e = {"time": t, "model": ev.unit, "variable": v.name, "action": ev.action}
            if x is not None:
                e["value"] = bool(x) if v.type == "Boolean" else \
                    int(x) if v.type in ("Integer", "Enumeration") else \
                    str(x) if v.type == "String" else float(x)
            events.append(e)
    problems.raise_if_any()
    if plan.stop_when is not None:
        notes.append(f"stop_when = {plan.scenario.stop_when!r} is not exported (libcosim's "
                     "scenarios have no stop condition): libcosim runs to the end")
    if plan.algorithm != "jacobi":
        notes.append(f"valvesim runs this scenario with {plan.algorithm}; libcosim's fixed-step "
                     "algorithm is a Jacobi scheme: the traces differ by the coupling order")
    # without an end, libcosim's scenario manager removes every modifier one step after the
    # last event: the end keeps them to the run's end, as valvesim does
    doc = {"description": f"valvesim scenario {path.stem} ({path.name})",
           "events": events, "end": plan.n_steps * h}
    return doc, notes


def write_cosim_scenario(plan, out: Path) -> tuple[Path, list[str]]:
    """Write :func:`cosim_scenario` as JSON at ``out``; returns it and the notes."""
    doc, notes = cosim_scenario(plan)
    text = json.dumps(doc, indent=2) + "\n"  # floats at round-trip precision (repr)
    return _write_atomically(Path(out), lambda tmp: tmp.write_text(text),
                             "--cosim-scenario"), notes
