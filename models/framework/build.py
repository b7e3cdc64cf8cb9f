"""Build FMI 2.0 co-simulation FMUs from units, with pythonfmu's runtime.

An FMU built here carries what it runs:

- ``binaries/<platform>/<modelIdentifier>.so``: pythonfmu's FMI wrapper library;
- ``resources/pythonfmu/``: pythonfmu's Python side (the same files for every FMU of one
  pythonfmu version);
- ``resources/vsm_<hash>/``: the unit's sources and the framework modules they import, copied
  from the ``models`` package under a package name unique to this build;
- ``resources/vs_<unit>_<hash>.py``: the entry module pythonfmu loads (named in
  ``resources/slavemodule.txt``), also unique to the build.

All pythonfmu FMUs in a process share one interpreter and ``sys.modules``; with these names two
FMUs never run each other's code, even two builds of the same unit.

The modelDescription is written from the unit's port table, not by pythonfmu: units and
descriptions on every variable, ``initial="exact"`` start values on state outputs,
``ModelStructure`` with the declared direct dependencies of each output. Every build is checked
with fmpy's own validation. Builds are keyed by a SHA-256 of the sources they carry and reused
while those are unchanged.
"""
from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.util
import json
import os
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, tostring

import pythonfmu
from fmpy.validation import validate_fmu

from ..registry import UNITS
from .ports import UnitSpec

BUILD_FORMAT = "valvesim-fmu-3"  # 3: the build record lists its sources
MODELS_ROOT = Path(__file__).resolve().parent.parent
FRAMEWORK_FILES = ("__init__.py", "framework/__init__.py", "framework/ports.py",
                   "framework/slave.py", "framework/teardown.py")
_ZIP_DATE = (2020, 1, 1, 0, 0, 0)


class BuildError(Exception):
    """A unit could not be built into an FMU; the message says why."""


def builtin_units() -> list[str]:
    """Names of the built-in units, from :mod:`models.registry`."""
    return list(UNITS)


def unit_spec(name: str):
    """The UnitSpec of the built-in unit ``name`` (its package's UNIT)."""
    return importlib.import_module(f"models.{name}").UNIT


# data files in a unit's own folder travel with it (hashed and packaged): a shipped skill, say
DATA_SUFFIXES = (".json", ".png")
FILE_TYPE = "valvesim.File"  # the declared type of a String parameter that names a file


def default_fmu_dir() -> Path:
    """Where built FMUs go: ``$VALVESIM_FMU_DIR``, else ``fmus/`` of the source checkout."""
    return fmu_dir_origin()[0]


def fmu_dir_origin() -> tuple[Path, str]:
    """(the folder built FMUs go to, what chose it, for messages): ``$VALVESIM_FMU_DIR``, else
    ``fmus/`` of the source checkout if writable, else ``~/.cache/valvesim/fmus``."""
    env = os.environ.get("VALVESIM_FMU_DIR")
    if env:
        return Path(env), "VALVESIM_FMU_DIR"
    checkout = MODELS_ROOT.parent / "fmus"
    if checkout.is_dir() and os.access(checkout, os.W_OK):
        return checkout, "the FMU folder"
    return Path.home() / ".cache" / "valvesim" / "fmus", "the FMU folder"


# ------------------------------------------------------------------ sources and hash
def _resolve_relative(root: Path, file: Path, level: int, module: str | None, names):
    """Files that a relative import in ``file`` refers to, inside ``root``."""
    pkg = file.parent
    for _ in range(level - 1):
        pkg = pkg.parent
    if root not in (pkg, *pkg.parents):
        raise BuildError(f"{file}: relative import leaves the models package")
    base = pkg.joinpath(*module.split(".")) if module else pkg
    found = []
    candidates = [base.with_suffix(".py"), base / "__init__.py"]
    if module is None or (base / "__init__.py").is_file():
        candidates += [base / f"{n}.py" for n in names] + [base / n / "__init__.py" for n in names]
    for c in candidates:
        if c.is_file():
            found.append(c)
    if not found:
        raise BuildError(f"{file}: cannot resolve relative import of {module or names}")
    return found


# A file's import statements, memoised by the SHA-256 of its bytes: parsing and walking the
# closure with ast cost most of a load (0.47 of the 0.53 CPU-s that loading valve_turn took),
# and the framework's files are in every unit's closure. Content, not path or mtime, is the key:
# an edited file is parsed again, whatever its timestamps say.
_IMPORTS: dict[bytes, tuple] = {}


def _imports(f: Path, data: bytes) -> tuple:
    """The import statements of ``f`` (its bytes ``data``): ("rel", level, module, names) for
    a relative import, ("abs", module, lineno) for an absolute one."""
    key = hashlib.sha256(data).digest()
    found = _IMPORTS.get(key)
    if found is None:
        out = []
        for node in ast.walk(ast.parse(data, filename=str(f))):
            if isinstance(node, ast.ImportFrom) and node.level > 0:
                out.append(("rel", node.level, node.module, tuple(a.name for a in node.names)))
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                mods = [a.name for a in node.names] if isinstance(node, ast.Import) \
                    else [node.module]
                out += [("abs", m, node.lineno) for m in mods if m]
        found = _IMPORTS[key] = tuple(out)
    return found


def _own_files(unit: str, root: Path) -> list[Path]:
    """The unit package's own files: its modules and its data files."""
    unit_dir = root / unit
    return sorted(f for f in unit_dir.iterdir() if f.is_file() and (
        f.suffix == ".py" or f.suffix in DATA_SUFFIXES))


def unit_sources(unit: str, root: Path = MODELS_ROOT) -> list[Path]:
    """The unit package's files and the closure of what they import from ``root``."""
    unit_dir = root / unit
    if not (unit_dir / "__init__.py").is_file():
        raise BuildError(f"no unit {unit!r} under {root}; available: {builtin_units()}")
    own = _own_files(unit, root)
    todo = [f for f in own if f.suffix == ".py"] + [root / f for f in FRAMEWORK_FILES]
    seen: set[Path] = set()
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        for parent in f.parents:  # every package on the way holds an __init__
            if parent == root.parent:
                break
            init = parent / "__init__.py"
            if init.is_file() and init not in seen:
                todo.append(init)
        for imp in _imports(f, f.read_bytes()):
            if imp[0] == "rel":
                todo += _resolve_relative(root, f, imp[1], imp[2], imp[3])
            elif imp[1].split(".")[0] in ("models", root.name):
                raise BuildError(f"{f}:{imp[2]}: absolute import of {imp[1]!r}; units "
                                 "import their own package relatively (from ..x import y) "
                                 "so that the FMU carries its code")
    return sorted(seen | {f for f in own if f.suffix != ".py"})


def _digest(unit: str, root: Path, files: list[Path]) -> str:
    h = hashlib.sha256()
    h.update(f"{BUILD_FORMAT}\0{unit}\0pythonfmu {pythonfmu.__version__}\0".encode())
    h.update(Path(__file__).read_bytes())  # the builder itself: entry template, XML writer
    for f in files:
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()


def source_hash(unit: str, root: Path = MODELS_ROOT) -> str:
    """The SHA-256 of what the unit's FMU carries: the builder, pythonfmu's version, and every
    file of the unit's import closure (its path and bytes)."""
    return _digest(unit, root, unit_sources(unit, root))


def is_fresh(fmu: Path, unit: str, root: Path = MODELS_ROOT) -> bool:
    """Whether ``fmu`` is an up-to-date build of ``unit``: by its build record, which lists the
    files it was built from, hashed again here (no parse): if they are byte for byte the same,
    so are their imports and the closure. The record is trusted only while the unit's own
    folder holds the same files (a module or data file added there joins the closure)."""
    rec = build_record(fmu)
    if rec is None or rec.get("format") != BUILD_FORMAT or rec.get("unit") != unit or \
            not isinstance(rec.get("sources"), list):
        return False
    files = [root / r for r in rec["sources"]]
    unit_dir = root / unit
    try:
        if [f for f in files if f.parent == unit_dir] != _own_files(unit, root):
            return False
        return _digest(unit, root, files) == rec.get("hash")
    except OSError:  # a recorded file gone
        return False


_RECORDS: dict = {}  # (path, inode, size, mtime) -> an FMU's build record, per process


def build_record(fmu: Path) -> dict | None:
    """The build record (``resources/valvesim_build.json``) of one of our FMUs, or None."""
    try:
        st = os.stat(fmu)
    except OSError:
        return None
    key = (str(fmu), st.st_ino, st.st_size, st.st_mtime_ns)
    if key not in _RECORDS:
        try:
            with zipfile.ZipFile(fmu) as z:
                rec = json.loads(z.read("resources/valvesim_build.json"))
            _RECORDS[key] = rec if isinstance(rec, dict) else None
        except (OSError, KeyError, ValueError, zipfile.BadZipFile):
            _RECORDS[key] = None
    return _RECORDS[key]


def built_hash(fmu: Path) -> str | None:
    """The source hash an FMU was built from, or None if it is not one of ours."""
    rec = build_record(fmu)
    return rec.get("hash") if rec else None


# ------------------------------------------------------------------ model description
def _fmt(v, typ):
    if typ == "Boolean":
        return "true" if v else "false"
    if typ == "Integer":
        return str(int(v))
    if typ == "String":
        return str(v)
    return repr(float(v))


def model_description(spec: UnitSpec, model_identifier: str, guid: str) -> bytes:
    """modelDescription.xml for ``spec`` (FMI 2.0, co-simulation)."""
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": spec.name, "guid": guid,
        "description": spec.description, "author": spec.author,
        "generationTool": f"valvesim ({BUILD_FORMAT}) with PythonFMU {pythonfmu.__version__}",
        "variableNamingConvention": "structured", "numberOfEventIndicators": "0"})
    SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier, "needsExecutionTool": "true",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "false", "canSerializeFMUstate": "false"})
    units = sorted({s.unit for s in spec.scalars() if s.port.type == "Real"} - {""})
    ud = SubElement(root, "UnitDefinitions")
    for u in units:
        SubElement(ud, "Unit", {"name": u})
    if any(p.file for p in spec.ports):
        td = SubElement(root, "TypeDefinitions")
        st = SubElement(td, "SimpleType", {"name": FILE_TYPE, "description": "a file name"})
        SubElement(st, "String")
    cats = SubElement(root, "LogCategories")
    for name, desc in (("logStatusWarning", "messages with fmi2Warning status"),
                       ("logStatusError", "messages with fmi2Error status"),
                       ("logAll", "all messages")):
        SubElement(cats, "Category", {"name": name, "description": desc})
    SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stepSize": repr(spec.default_step)})
    mv = SubElement(root, "ModelVariables")
    index = {}  # scalar name -> 1-based index in ModelVariables
    calculated = []
    for i, s in enumerate(spec.scalars(), start=1):
        p = s.port
        index[s.name] = i
        attrs = {"name": s.name, "valueReference": str(s.vr), "causality": p.causality}
        desc = p.description
        if p.source:
            desc = f"{desc} [source: {p.source}]" if desc else f"[source: {p.source}]"
        if desc:
            attrs["description"] = desc
        continuous = p.type == "Real"
        if p.causality == "parameter":
            attrs["variability"] = "tunable" if p.tunable else "fixed"
            attrs["initial"] = "exact"
        elif p.causality == "input":
            attrs["variability"] = "continuous" if continuous else "discrete"
        else:
            attrs["variability"] = "continuous" if continuous else "discrete"
            if p.state:  # its start value is the initial state
                attrs["initial"] = "exact"
            else:  # computed by the core at initialisation: nothing to set
                attrs["initial"] = "calculated"
                if p.causality == "output":
                    calculated.append(s)
        sv = SubElement(mv, "ScalarVariable", attrs)
        tattrs = {"declaredType": FILE_TYPE} if p.file else {}
        if attrs.get("initial") != "calculated":
            tattrs["start"] = _fmt(s.default, p.type)
        if p.type == "Real" and s.unit:  # "": the unit of what it carries (a generic lag)
            tattrs["unit"] = s.unit
        for bound in ("min", "max"):
            values = getattr(p, bound)
            if values is not None and values[s.index] is not None:
                tattrs[bound] = _fmt(values[s.index], p.type)
        SubElement(sv, p.type, tattrs)
    ms = SubElement(root, "ModelStructure")
    outputs = [s for s in spec.scalars() if s.port.causality == "output"]

    def deps(s):
        names = [n for d in s.port.depends_on
                 for n in next(p for p in spec.ports if p.name == d).scalar_names()]
        return " ".join(str(index[n]) for n in names)

    if outputs:
        out = SubElement(ms, "Outputs")
        for s in outputs:
            d = deps(s)
            a = {"index": str(index[s.name]), "dependencies": d}
            if d:
                a["dependenciesKind"] = " ".join(["dependent"] * len(d.split()))
            SubElement(out, "Unknown", a)
    if calculated:  # those with feedthrough name their inputs; the others depend on the
        iu = SubElement(ms, "InitialUnknowns")  # start values and parameters (no attribute)
        for s in calculated:
            a = {"index": str(index[s.name])}
            if s.port.depends_on:
                a["dependencies"] = deps(s)
            SubElement(iu, "Unknown", a)
    indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8") + b"\n"


# ------------------------------------------------------------------ staging and loading
def _load_spec(staged_resources: Path, package: str, unit: str):
    """Import the staged copy under its build-unique name; return its UnitSpec and the
    artifacts it makes (relative name inside the unit's folder -> bytes)."""
    init = staged_resources / package / "__init__.py"
    spec = importlib.util.spec_from_file_location(
        package, init, submodule_search_locations=[str(init.parent)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules[package] = mod
    try:
        spec.loader.exec_module(mod)
        unit_mod = importlib.import_module(f"{package}.{unit}")
        spec_obj = getattr(unit_mod, "UNIT", None)
        # the staged copy has its own UnitSpec class: check by name, not identity
        if type(spec_obj).__name__ != "UnitSpec":
            raise BuildError(f"unit {unit}: its __init__ defines no UNIT = UnitSpec(...)")
        made = spec_obj.artifacts() if spec_obj.artifacts is not None else {}
        return spec_obj, made
    finally:
        for name in [m for m in sys.modules if m == package or m.startswith(package + ".")]:
            del sys.modules[name]


ENTRY_TEMPLATE = '''"""FMU entry module generated by valvesim for unit {unit} (build {hash12})."""
# pythonfmu 0.7's loader (findClass in PySlaveInstance.cpp) executes this file again at every
# instantiation, with this module's globals and a fresh locals dict, and afterwards releases a
# reference to the globals that it never took (PyModule_GetDict returns a borrowed reference).
# Unbalanced, the second instance frees this module's namespace and the process crashes. The
# re-execution (the only one where locals() is not globals()) takes that reference first,
# before anything that could fail.
if locals() is not globals():
    import ctypes as _ctypes
    _ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))

# pythonfmu's loader looks for the line "class NAME(Fmi2Slave):" in this file; the name
# Fmi2Slave here is valvesim's generic slave, a subclass of pythonfmu's.
from {package}.framework.slave import UnitSlave as Fmi2Slave
from {package}.{unit} import UNIT


class {ident}(Fmi2Slave):
    unit = UNIT
'''


def build_fmu(unit: str, dest_dir: Path | None = None, root: Path = MODELS_ROOT,
              force: bool = False) -> Path:
    """Build ``unit`` into ``dest_dir/<unit>.fmu`` unless an up-to-date build is there.

    Returns the FMU's path. Raises :class:`BuildError` with the reason on failure.
    """
    dest_dir = Path(dest_dir) if dest_dir is not None else default_fmu_dir()
    target = dest_dir / f"{unit}.fmu"
    if not force and is_fresh(target, unit, root):
        return target
    sources = unit_sources(unit, root)
    digest = _digest(unit, root, sources)
    h12 = digest[:12]
    package = f"vsm_{h12}"
    ident = f"vs_{unit}_{h12}"
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    files: dict[str, bytes] = {}
    for f in sources:
        files[f"resources/{package}/{f.relative_to(root).as_posix()}"] = f.read_bytes()
    pfmu = Path(pythonfmu.__file__).parent
    for f in sorted(pfmu.glob("*.py")):
        files[f"resources/pythonfmu/{f.name}"] = f.read_bytes()
    files[f"resources/{ident}.py"] = ENTRY_TEMPLATE.format(
        unit=unit, hash12=h12, package=package, ident=ident).encode()
    files["resources/slavemodule.txt"] = ident.encode()
    files["resources/valvesim_build.json"] = json.dumps(
        {"unit": unit, "hash": digest, "format": BUILD_FORMAT,
         "pythonfmu": pythonfmu.__version__, "package": package,
         "sources": [f.relative_to(root).as_posix() for f in sources]}, indent=1).encode()
    binaries = sorted((pfmu / "resources" / "binaries").rglob("*"))
    for b in binaries:
        if b.is_file() and b.suffix in (".so", ".dll", ".dylib"):
            plat = b.parent.name
            files[f"binaries/{plat}/{ident}{b.suffix}"] = b.read_bytes()
    with tempfile.TemporaryDirectory(prefix="valvesim_build_") as tmp:
        res = Path(tmp)
        for name, data in files.items():
            if name.startswith("resources/"):
                p = res / name
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(data)
        try:
            spec, made = _load_spec(res / "resources", package, unit)
        except BuildError:
            raise  # already says what is wrong
        except Exception as e:
            raise BuildError(f"unit {unit}: importing its sources or making its artifacts "
                             f"failed: {e}") from e
    if spec.name != unit:
        raise BuildError(f"unit package {unit!r} declares UnitSpec name {spec.name!r}; "
                         "they must be the same")
    for name, data in made.items():
        files[f"resources/{package}/{unit}/{name}"] = data
    files["modelDescription.xml"] = model_description(spec, ident, guid)
    dest_dir.mkdir(parents=True, exist_ok=True)
    fd, tmpname = tempfile.mkstemp(prefix=f".{unit}.", suffix=".fmu", dir=dest_dir)
    os.close(fd)
    try:  # a failed or interrupted build leaves no half-written file behind
        with zipfile.ZipFile(tmpname, "w", zipfile.ZIP_DEFLATED) as z:
            for name in sorted(files):
                info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                z.writestr(info, files[name])
        problems = validate(Path(tmpname))
        if problems:
            raise BuildError(f"unit {unit}: the built FMU fails fmpy's validation: "
                             + "; ".join(problems))
        os.chmod(tmpname, 0o644)  # mkstemp makes 0600: others may run what we build
        os.replace(tmpname, target)
    except BaseException:
        try:
            os.unlink(tmpname)
        except OSError:
            pass
        raise
    return target


def validate(fmu: Path) -> list[str]:
    """fmpy's own model-description validation of an FMU: the list of problems found."""
    return list(validate_fmu(str(fmu)))


def build_all(dest_dir: Path | None = None, force: bool = False) -> dict[str, Path]:
    """Build every built-in unit; returns unit name -> FMU path."""
    return {u: build_fmu(u, dest_dir, force=force) for u in builtin_units()}
