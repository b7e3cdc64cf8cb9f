"""SSP systems imported: a scenario's ``system`` may name an SSP 1.0 archive (``.ssp``) or its
``SystemStructure.ssd`` unpacked (``.ssd``, the FMUs and parameter sets beside it).

The SSD's components become units (each FMU, its step from libcosim's ``osp:StepSizeHint``),
its connections connections, its parameter bindings (SSV files or inline parameter sets) the
units' parameters and start values; the base step is libcosim's ``osp:FixedStepAlgorithm
baseStepSize``. valvesim's own annotation (``org.valvesim``, written by ``valvesim export``)
gives the algorithm, a declared order and the labels back; without it the system runs on the
Jacobi algorithm, as libcosim runs an SSP. Checked like a system file: every problem at once,
each naming the file and the element.
"""
from __future__ import annotations

import hashlib
import os
import posixpath
import zipfile
import zlib
from pathlib import Path
from urllib.parse import unquote

from lxml import etree

from models.framework.build import default_fmu_dir

from .config import ALGORITHMS, SystemConfig, UnitConfig
from .errors import Problems, truncated
from .physical_units import BASE, unit_definition
from .ssp_format import OSP, OSP_TYPE, SSC, SSD, SSV, VS, VS_TYPE, schema_problems
from .variables import read_unit_vars

SSD_NAME = "SystemStructure.ssd"
FMU_TYPES = ("application/x-fmu-sharedlibrary", None)


def is_ssp_system(path: Path) -> bool:
    return Path(path).suffix.lower() in (".ssp", ".ssd")


# what reading an archive's member can raise: a bad CRC, an unsupported compression or an
# encrypted member, a truncated stream, a missing member, the disk
READ_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, RuntimeError,
               KeyError, EOFError, OSError, zlib.error)


def member_name(source: str) -> str:
    """An SSD's reference to a file as a path within the archive (or beside the .ssd):
    ``file:`` and ``./`` prefixes dropped, %-escapes decoded, ``..`` resolved."""
    if source.startswith("file:"):
        source = source[5:]
    source = unquote(source).lstrip("/") if source.startswith("///") else unquote(source)
    return posixpath.normpath(source) if source else source


class _Source:
    """The files an SSD names: members of an archive, or files beside an unpacked .ssd."""

    def __init__(self, path: Path):
        self.path = path
        self.zip = None
        if path.suffix.lower() == ".ssp":
            self.zip = zipfile.ZipFile(path)
            self.names = set(self.zip.namelist())

    def has(self, name: str) -> bool:
        if self.zip:
            return name in self.names
        return (self.path.parent / name).is_file()

    def read(self, name: str) -> bytes:
        """The member's bytes; raises one of READ_ERRORS."""
        return self.zip.read(name) if self.zip else (self.path.parent / name).read_bytes()

    def fmu(self, name: str) -> Path:
        """The FMU's file: beside an .ssd as it is; from an archive, extracted once into the
        FMU folder under its content's hash (archives holding the same FMU share one copy;
        written atomically: sweeps' workers share it). Raises one of READ_ERRORS."""
        if not self.zip:
            return (self.path.parent / name).resolve()
        data = self.zip.read(name)
        folder = default_fmu_dir() / "ssp" / hashlib.sha256(data).hexdigest()[:16]
        target = folder / Path(name).name
        if not target.is_file():
            folder.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f".{target.name}.{os.getpid()}.part")
            tmp.write_bytes(data)
            tmp.replace(target)
        return target


def _read_error(e: Exception) -> str:
    text = e.args[0] if isinstance(e, KeyError) and e.args else str(e)
    return f"{type(e).__name__}: {truncated(str(text), 200)}"


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def load_ssp_system(path: Path, problems: Problems) -> SystemConfig | None:
    """The system an SSP archive or .ssd describes, or None with its problems added."""
    path = Path(path)
    n0 = len(problems)
    if not path.is_file():
        problems.add(path, "", "file not found" if not path.exists() else "is not a file",
                     "an SSP archive (.ssp) or a SystemStructure.ssd file")
        return None
    try:
        src = _Source(path)
    except (zipfile.BadZipFile, OSError) as e:
        problems.add(path, "", f"not an SSP archive (a zip file): {e}",
                     "an SSP 1.0 archive, as `valvesim export --ssp` writes")
        return None
    where = f"{path}: {SSD_NAME}" if src.zip else str(path)
    if src.zip and SSD_NAME not in src.names:
        problems.add(path, "", f"the archive has no {SSD_NAME}",
                     f"an SSP archive with {SSD_NAME} at its root")
        return None
    try:
        root = etree.fromstring(src.read(SSD_NAME) if src.zip else path.read_bytes())
    except etree.XMLSyntaxError as e:
        problems.add(where, "", f"not well-formed XML: {e}", "an SSP 1.0 System Structure "
                     "Description")
        return None
    except READ_ERRORS as e:
        problems.add(where, "", f"cannot be read: {_read_error(e)}", "an intact archive")
        return None
    if root.tag != _q(SSD, "SystemStructureDescription"):
        problems.add(where, "", f"the root element is {truncated(etree.QName(root).localname)}, "
                     "not ssd:SystemStructureDescription", "an SSP 1.0 System Structure "
                     "Description (namespace " + SSD + ")")
        return None
    invalid = schema_problems(root)
    for p in invalid[:10]:
        problems.add(where, "", f"not valid against the SSP 1.0 schemas: {truncated(p, 300)}",
                     "a System Structure Description the SSP 1.0 schemas accept")
    if len(invalid) > 10:
        problems.add(where, "", f"and {len(invalid) - 10} more schema problems (the first 10 "
                     "said)", "a System Structure Description the SSP 1.0 schemas accept")
    if len(problems) > n0:
        return None
    system = root.find(_q(SSD, "System"))
    for tag, what in (("ParameterBindings", "parameter bindings of the system itself"),
                      ("SignalDictionaries", "signal dictionaries")):
        el = system.find(_q(SSD, tag))
        if el is not None:
            problems.add(where, f"ssd:System/ssd:{tag} (line {el.sourceline})", what,
                         "parameter bindings on components; no signal dictionaries "
                         "(valvesim does not support them)")
    units_defined = _unit_definitions(root)
    base_step, master = _experiment(root, where, problems)
    sys_cfg = SystemConfig(path=path, base_step=base_step or 0.01,
                           algorithm=master.get("algorithm", "jacobi"),
                           order=master.get("order"),
                           description=system.get("description", ""),
                           labels=master.get("labels", {}))
    connectors = {}  # component -> {connector: (kind, unit or None)}
    elements = system.find(_q(SSD, "Elements"))
    for el in (list(elements) if elements is not None else []):
        if not isinstance(el.tag, str):
            continue  # a comment
        kind = etree.QName(el).localname
        name = el.get("name", "")
        at = f"{kind} {name!r} (line {el.sourceline})"
        if kind != "Component":
            problems.add(where, at, f"an ssd:{kind}", "ssd:Component elements (FMUs): nested "
                         "systems and signal dictionaries are not supported")
            continue
        if name in connectors:
            problems.add(where, at, f"a second component named {truncated(name)!r}",
                         "a name of its own for each component")
            continue
        connectors[name] = None  # its connectors, once its FMU is had
        uc = _component(el, name, at, src, where, problems, connectors, units_defined)
        if uc is None:  # its FMU could not be had: the plan says nothing more of it
            sys_cfg.units[name] = UnitConfig(name=name, fmu="")
        else:
            if name in master.get("derived", ()):  # derived again from the scenario's seed
                uc.parameters.pop("seed", None)
            sys_cfg.units[name] = uc
    if not sys_cfg.units and len(problems) == n0:
        problems.add(where, "ssd:System/ssd:Elements", "no components", "ssd:Component "
                     "elements, one per FMU")
    _connections(system, sys_cfg, connectors, where, problems)
    return sys_cfg  # what could be read: the plan checks the rest, every problem at once


def _experiment(root, where, problems) -> tuple[float | None, dict]:
    """The base step (libcosim's annotation) and valvesim's master annotation."""
    step, master = None, {}
    exp = root.find(_q(SSD, "DefaultExperiment"))
    anns = [] if exp is None else exp.findall(f"{_q(SSD, 'Annotations')}/{_q(SSC, 'Annotation')}")
    for ann in anns:
        _namespace_check(ann, where, problems)
        if ann.get("type") == OSP_TYPE:
            fixed = ann.find(f"{_q(OSP, 'Algorithm')}/{_q(OSP, 'FixedStepAlgorithm')}")
            if fixed is not None:
                step = _positive(fixed.get("baseStepSize"), where,
                                 f"osp:FixedStepAlgorithm (line {fixed.sourceline})",
                                 "baseStepSize", problems)
        elif ann.get("type") == VS_TYPE:
            m = ann.find(_q(VS, "Master"))
            if m is None:
                continue
            at = f"vs:Master (line {m.sourceline})"
            alg = m.get("algorithm", "jacobi")
            if alg not in ALGORITHMS:
                problems.add(where, at, f"algorithm {truncated(alg)!r} is not an algorithm",
                             ", ".join(ALGORITHMS))
            master["algorithm"] = alg
            if m.get("order"):
                master["order"] = m.get("order").split()
            master["derived"] = set(m.get("derivedSeeds", "").split())
            master["labels"] = {lab.get("name", ""): lab.get("value", "")
                                for lab in m.findall(_q(VS, "Label"))}
    if step is None and not any(p.key.startswith("osp:FixedStepAlgorithm") for p in problems):
        problems.add(where, "ssd:DefaultExperiment", "no base step: libcosim's annotation "
                     f'<ssc:Annotation type="{OSP_TYPE}"><osp:Algorithm><osp:FixedStepAlgorithm '
                     'baseStepSize="..."/> is missing', "an SSD with that annotation in its "
                     "default experiment (valvesim export writes it)")
    return step, master


def _namespace_check(ann, where, problems):
    """libcosim's and valvesim's annotations in their own namespaces: an element of theirs
    in another namespace would be skipped, changing the run without a word."""
    ns = {OSP_TYPE: OSP, VS_TYPE: VS}.get(ann.get("type"))
    for el in ann.iter():
        if el is ann or not isinstance(el.tag, str):
            continue
        q = etree.QName(el)
        if ns is not None and q.namespace != ns:
            problems.add(where, f"ssc:Annotation type={ann.get('type')!r} (line "
                         f"{el.sourceline})", f"<{q.localname}> in the namespace "
                         f"{truncated(str(q.namespace))!r}", f"the namespace {ns}")


def _unit_definitions(root) -> dict:
    """The SSD's own ssd:Units: name -> (SI exponents, factor), as units.unit_definition."""
    out = {}
    for u in root.iterfind(f"{_q(SSD, 'Units')}/{_q(SSC, 'Unit')}"):
        base = u.find(_q(SSC, "BaseUnit"))
        if base is None:
            continue
        try:
            exps = tuple(int(base.get(b, "0")) for b in BASE)
            out[u.get("name", "")] = (exps, float(base.get("factor", "1")))
        except ValueError:
            continue  # the schema said so
    return out


def _positive(text, where, at, attr, problems) -> float | None:
    if text is None:
        problems.add(where, at, f"no {attr}", "a step in seconds, > 0")
        return None
    try:
        x = float(text)
    except ValueError:
        x = None
    if x is None or not (x > 0.0) or x == float("inf"):
        problems.add(where, at, f"{attr}={truncated(str(text))!r} is not a number > 0",
                     "a step in seconds, > 0")
        return None
    return x


def _component(el, name, at, src, where, problems, connectors, defs) -> UnitConfig | None:
    if not name.replace("_", "a").isalnum() or not name[:1].isalpha():
        problems.add(where, at, f"the name {truncated(name)!r} is not an identifier",
                     "letters, digits and _, starting with a letter (valvesim's unit names)")
        return None
    if el.get("type") not in FMU_TYPES:
        problems.add(where, at, f"type {truncated(el.get('type'))!r}",
                     "application/x-fmu-sharedlibrary (an FMU)")
        return None
    if el.get("implementation", "any").lower() not in ("any", "cosimulation"):
        problems.add(where, at, f"implementation {truncated(el.get('implementation'))!r}",
                     "CoSimulation or Any (valvesim runs FMUs as co-simulation)")
        return None
    source = member_name(el.get("source", ""))
    if not src.has(source):
        problems.add(where, at, f"its FMU {truncated(source)!r} is not in the " +
                     ("archive" if src.zip else f"folder {truncated(str(src.path.parent), 200)}"),
                     "a source naming an FMU the archive holds (resources/NAME.fmu)" if src.zip
                     else "a source naming an FMU beside the .ssd")
        return None
    try:
        fmu = src.fmu(source)
    except READ_ERRORS as e:
        problems.add(where, at, f"its FMU {truncated(source)!r} cannot be read: {_read_error(e)}",
                     "an intact archive")
        return None
    # named as the user knows it (the archive's member), not by valvesim's extraction cache
    vars_ = read_unit_vars(fmu, where, at, problems,
                           shown=f"{source} of the archive" if src.zip else None)
    if vars_ is None:
        if src.zip:
            fmu.unlink(missing_ok=True)  # not kept under its hash: it is no FMU
        return None
    step, origins = None, {}
    for ann in el.findall(f"{_q(SSD, 'Annotations')}/{_q(SSC, 'Annotation')}"):
        _namespace_check(ann, where, problems)
        hint = ann.find(_q(OSP, "StepSizeHint"))
        if ann.get("type") == OSP_TYPE and hint is not None:
            hat = f"{at}: osp:StepSizeHint (line {hint.sourceline})"
            step = _positive(hint.get("value"), where, hat, "value", problems)
            origins["step"] = (where, hat)
    conns = connectors[name] = {}
    for c in el.findall(f"{_q(SSD, 'Connectors')}/{_q(SSD, 'Connector')}"):
        cname, ckind = c.get("name", ""), c.get("kind", "")
        cat = f"{at}: Connector {truncated(cname)!r} (line {c.sourceline})"
        v = vars_.scalars.get(cname)
        conns[cname] = None  # until checked: its connections are not said again
        if v is None:
            problems.add(where, cat, f"{truncated(source)} has no variable {truncated(cname)!r}",
                         "a connector per FMU variable, named as in its modelDescription")
            continue
        if ckind not in KINDS:
            problems.add(where, cat, f"kind {truncated(ckind)!r}", ", ".join(KINDS))
            continue
        if ckind != v.causality:
            problems.add(where, cat, f"kind {ckind!r}, but the FMU's variable is "
                         f"{v.causality}", f"kind {v.causality!r}")
            continue
        typ = [t for t in c if isinstance(t.tag, str)]
        kind = etree.QName(typ[0]).localname if typ else v.type
        if kind != v.type:
            problems.add(where, cat, f"type {kind}, but the FMU's variable is {v.type}",
                         f"ssc:{v.type}")
            continue
        unit = typ[0].get("unit") if typ and kind == "Real" else None
        if unit and v.unit and not _same(unit, v.unit, defs):
            problems.add(where, cat, f"a unit mismatch: the connector is in {truncated(unit)!r}, "
                         f"the FMU's variable in {v.unit!r}", f"unit {v.unit!r} (valvesim "
                         "does not convert units)")
            continue
        conns[cname] = (v.causality, v.unit or None)
    parameters, start = {}, {}
    for b in el.findall(f"{_q(SSD, 'ParameterBindings')}/{_q(SSD, 'ParameterBinding')}"):
        for pname, kind, value, unit, pfile, pat in _binding(b, at, src, where, problems):
            v = vars_.scalars.get(pname)
            if v is None:
                problems.add(pfile, pat, f"the FMU of {name!r} ({truncated(source)}) has no "
                             f"variable {truncated(pname)!r}", "parameters and start values of the "
                             "FMU's variables")
                continue
            if kind != v.type:
                problems.add(pfile, pat, f"an ssv:{kind} for {pname}, which is {v.type}",
                             f"ssv:{v.type}")
                continue
            if unit and v.unit and not _same(unit, v.unit, defs):
                problems.add(pfile, pat, f"a unit mismatch: the value is in {truncated(unit)!r}, "
                             f"{pname} in {v.unit!r}", f"unit {v.unit!r} (valvesim does not "
                             "convert units)")
                continue
            (parameters if v.causality == "parameter" else start)[pname] = value
            origins[pname] = (pfile, pat)
    # an FMI 3.0 array is set whole: SSP has no arrays, so its elements come one by one
    # (as valvesim exports them) and are gathered again into the array's value
    for base, elements in vars_.elements.items():
        for table in (parameters, start):
            if base in vars_.vectors and all(e in table for e in elements):
                table[base] = [table.pop(e) for e in elements]
                origins[base] = origins[elements[0]]
    # a connector or value with a problem is left out (said above), not the component
    return UnitConfig(name=name, fmu=str(fmu), step=step, parameters=parameters, start=start,
                      description=el.get("description", ""), origins=origins)


KINDS = ("input", "output", "parameter", "calculatedParameter")


def _same(unit: str, fmu_unit: str, defs: dict) -> bool:
    """A unit of the SSD (its own ssd:Units definition, else valvesim's reading of the name)
    the same as the FMU's."""
    a = defs.get(unit) or unit_definition(unit)
    b = unit_definition(fmu_unit) or defs.get(fmu_unit)
    if a is None or b is None:  # a name nothing defines: the names must agree
        return unit == fmu_unit
    return a == b


def _binding(b, at, src, where, problems):
    """(name, type, value, unit, file, key) of a parameter binding's values: of the SSV
    file it names, or inline."""
    bat = f"{at}: ParameterBinding (line {b.sourceline})"
    if b.find(_q(SSD, "ParameterMapping")) is not None:
        problems.add(where, bat, "a parameter mapping", "bindings without ssd:ParameterMapping "
                     "(valvesim maps no names)")
        return
    prefix = b.get("prefix", "")
    source = b.get("source")
    if source:
        name = member_name(source)
        if not src.has(name):
            problems.add(where, bat, f"its parameter set {truncated(source)!r} is not in the " +
                         ("archive" if src.zip else "folder"), "a source naming an SSV file "
                         "the archive holds")
            return
        sv_where = f"{src.path}: {name}"
        try:
            pset = etree.fromstring(src.read(name))
        except etree.XMLSyntaxError as e:
            problems.add(sv_where, "", f"not well-formed XML: {e}",
                         "an SSP 1.0 parameter set (SSV)")
            return
        except READ_ERRORS as e:
            problems.add(sv_where, "", f"cannot be read: {_read_error(e)}", "an intact archive")
            return
    else:
        vals = b.find(_q(SSD, "ParameterValues"))
        pset = None if vals is None else vals.find(_q(SSV, "ParameterSet"))
        sv_where = where
        if pset is None:
            problems.add(where, bat, "neither a source nor inline ssd:ParameterValues",
                         "a source naming an SSV file, or an inline ssv:ParameterSet")
            return
    if pset.tag != _q(SSV, "ParameterSet"):
        problems.add(sv_where, "", "the root element is not ssv:ParameterSet",
                     "an SSP 1.0 parameter set (namespace " + SSV + ")")
        return
    for p in pset.iter(_q(SSV, "Parameter")):
        name = p.get("name", "")
        pat = f"Parameter {truncated(name)!r} (line {p.sourceline})"
        if sv_where == where:  # inline: within the component
            pat = f"{bat}: {pat}"
        kids = [k for k in p if isinstance(k.tag, str)]
        kind = etree.QName(kids[0]).localname if kids else None
        text = kids[0].get("value") if kids else None
        try:
            if kind == "Real":
                value = float(text)
            elif kind == "Integer":
                value = int(text)
            elif kind == "Boolean":
                if text not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                value = text in ("true", "1")
            elif kind in ("String", "Enumeration"):  # an Enumeration by its item's name
                value = text or ""
            else:
                problems.add(sv_where, pat, f"a value of kind {truncated(str(kind))}",
                             "ssv:Real, ssv:Integer, ssv:Boolean, ssv:String or "
                             "ssv:Enumeration")
                continue
        except (TypeError, ValueError):
            problems.add(sv_where, pat, f"{truncated(str(text))!r} is not an ssv:{kind} value",
                         f"a value of type {kind}")
            continue
        unit = kids[0].get("unit") if kind == "Real" else None
        yield prefix + name, kind, value, unit, sv_where, pat


def _connections(system, sys_cfg, connectors, where, problems):
    els = system.find(_q(SSD, "Connections"))
    for i, c in enumerate([] if els is None else els.findall(_q(SSD, "Connection"))):
        a, ac = c.get("startElement"), c.get("startConnector", "")
        b, bc = c.get("endElement"), c.get("endConnector", "")
        at = f"Connection {i + 1} ({a or '(the system)'}.{ac} -> {b or '(the system)'}.{bc}, " \
            f"line {c.sourceline})"
        bad = False
        for el, con in ((a, ac), (b, bc)):
            if el is None:
                problems.add(where, at, "a connector of the system itself",
                             "connections between components' connectors")
                bad = True
            elif el not in connectors:
                problems.add(where, at, f"no component {truncated(el)!r}",
                             ", ".join(sorted(connectors)) or "(none)")
                bad = True
            elif connectors[el] is None:  # a component with a problem of its own
                bad = True
            elif con not in connectors[el]:
                problems.add(where, at, f"component {el!r} has no connector {truncated(con)!r}",
                             _names(connectors[el]) or "(it declares none)")
                bad = True
            elif connectors[el][con] is None:  # a connector with a problem of its own
                bad = True
        if bad:
            continue
        if c.find(f"{_q(SSC, 'LinearTransformation')}") is not None or \
                c.find(_q(SSC, "BooleanMappingTransformation")) is not None or \
                c.find(_q(SSC, "IntegerMappingTransformation")) is not None or \
                c.find(_q(SSC, "EnumerationMappingTransformation")) is not None:
            problems.add(where, at, "a transformation on the connection",
                         "plain connections (valvesim transforms no values)")
            continue
        # the units of its two ends: checked in the plan, as for a system file's
        key = f"{SSD_NAME}: {at}" if sys_cfg.path.suffix.lower() == ".ssp" else at
        sys_cfg.connections.append((f"{a}.{ac}", f"{b}.{bc}", key))


def _names(conns: dict) -> str:
    names = sorted(conns)
    return ", ".join(names[:12]) + (f" (and {len(names) - 12} more)" if len(names) > 12 else "")
