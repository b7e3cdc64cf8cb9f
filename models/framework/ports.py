"""Port tables: the one declaration of a unit's variables.

A unit declares each variable once, with its causality, size, unit, description and default.
From that table the framework derives the FMU's modelDescription, the batched getters and
setters of the slave, and the ``valvesim info`` table. Nothing here knows about FMI calls.

Vectors of size n become the structured scalar names ``x[1]`` .. ``x[n]`` (FMI 2.0's own
``variableNamingConvention="structured"``); a vector of size 1 is the plain name ``x``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np

CAUSALITIES = ("input", "output", "parameter", "local")
TYPES = ("Real", "Integer", "Boolean", "String")
# FMI's min and max are inclusive: "> 0" is declared as min = the smallest positive double
# (5e-324), which the master's range check words as "> 0"
POSITIVE = 5e-324
INT32 = (-2 ** 31, 2 ** 31 - 1)  # fmi2Integer is a C int


@dataclass(frozen=True)
class Port:
    """One declared variable (scalar or vector) of a unit.

    Attributes
    ----------
    name : str
        Identifier, ``[A-Za-z_][A-Za-z0-9_]*``.
    causality : str
        One of ``input``, ``output``, ``parameter``, ``local``.
    size : int
        Number of scalar elements (>= 1).
    unit : tuple of str
        One unit string per element (SI; ``"1"`` for dimensionless; ``""`` for a generic
        unit's port whose unit is that of what it carries, the lowpass's).
    description : str
        What the variable is, for people.
    default : tuple
        Start value per element.
    type : str
        ``Real``, ``Integer`` or ``Boolean``.
    depends_on : tuple of str
        For outputs only: the inputs this output depends on *directly* (within the same step).
        Empty means the output is a function of the unit's state only (no feedthrough).
    tunable : bool
        For parameters only: may change between steps (scenario events may act on it).
    source : str
        Where the default value comes from (parameters), or "" .
    min, max : tuple or None
        Inclusive range per element (Real and Integer; None: unbounded), written into the
        modelDescription as FMI's ``min`` and ``max``; masters check values against it before
        the run. :data:`POSITIVE` as a minimum means "> 0".
    state : bool
        For outputs only: the start value is the unit's initial state (``initial="exact"``,
        settable before the run); otherwise the output is computed at initialisation
        (``initial="calculated"``, no start value to set).
    """

    name: str
    causality: str
    size: int
    unit: tuple
    description: str
    default: tuple
    type: str = "Real"
    depends_on: tuple = ()
    tunable: bool = False
    source: str = ""
    min: tuple | None = None
    max: tuple | None = None
    state: bool = False
    file: bool = False  # a String parameter naming a file (declared type valvesim.File)

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ValueError(f"port name {self.name!r} is not an identifier")
        if self.causality not in CAUSALITIES:
            raise ValueError(f"port {self.name}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.type not in TYPES:
            raise ValueError(f"port {self.name}: type {self.type!r} not in {TYPES}")
        if self.size < 1:
            raise ValueError(f"port {self.name}: size must be >= 1")
        if len(self.unit) != self.size or len(self.default) != self.size:
            raise ValueError(f"port {self.name}: unit and default need one entry per element")
        if self.depends_on and self.causality != "output":
            raise ValueError(f"port {self.name}: only outputs declare depends_on")
        if self.state and (self.causality != "output" or self.depends_on):
            raise ValueError(f"port {self.name}: only outputs without feedthrough are states")
        if self.file and self.type != "String":
            raise ValueError(f"port {self.name}: only a String names a file")
        if self.type == "String" and (self.causality != "parameter" or self.size != 1 or
                                      self.min is not None or self.max is not None):
            raise ValueError(f"port {self.name}: a String is a parameter of size 1, unbounded")
        for bound in (self.min, self.max):
            if bound is not None and (self.type == "Boolean" or len(bound) != self.size):
                raise ValueError(f"port {self.name}: min and max need one entry per element "
                                 "and a Real or Integer port")
        for i, x in enumerate(self.default):
            if self.type == "String":
                break
            lo = self.min[i] if self.min is not None else None
            hi = self.max[i] if self.max is not None else None
            if (lo is not None and x < lo) or (hi is not None and x > hi):
                raise ValueError(f"port {self.name}: default {x!r} outside [{lo}, {hi}]")
        if self.type == "Integer":
            if any(not INT32[0] <= int(x) <= INT32[1] for x in self.default):
                raise ValueError(f"port {self.name}: Integer default beyond 32 bits")

    def scalar_names(self) -> list[str]:
        """Structured scalar names of the elements, in order."""
        if self.size == 1:
            return [self.name]
        return [f"{self.name}[{i}]" for i in range(1, self.size + 1)]


def _per_element(value, size: int, what: str) -> tuple | None:
    if value is None:
        return None
    if isinstance(value, (list, tuple)):
        if len(value) != size:
            raise ValueError(f"{what}: {len(value)} entries for a port of size {size}")
        return tuple(value)
    return (value,) * size


def _make(name, causality, size, unit, description, default, type, min=None, max=None,
          **kw) -> Port:
    return Port(name=name, causality=causality, size=size,
                unit=_per_element(unit, size, f"{name}.unit"), description=description,
                default=_per_element(default, size, f"{name}.default"), type=type,
                min=_per_element(min, size, f"{name}.min"),
                max=_per_element(max, size, f"{name}.max"), **kw)


def Input(name: str, size: int = 1, unit="1", description: str = "", default=0.0,
          type: str = "Real", min=None, max=None) -> Port:
    """An input: set by the master before every step of the unit; ``min``/``max`` its range."""
    return _make(name, "input", size, unit, description, default, type, min, max)


def Output(name: str, size: int = 1, unit="1", description: str = "", default=0.0,
           type: str = "Real", depends_on: Sequence[str] = (), state: bool = False) -> Port:
    """An output: read by the master after every step. ``depends_on`` names the inputs with
    direct feedthrough into it; ``state=True`` makes ``default`` (or a start value set before
    the run) its initial value, otherwise the core computes it at initialisation."""
    return _make(name, "output", size, unit, description, default, type,
                 depends_on=tuple(depends_on), state=state)


def Param(name: str, size: int = 1, unit="1", description: str = "", default=0.0,
          source: str = "", type: str = "Real", tunable: bool = False, min=None,
          max=None, file: bool = False) -> Port:
    """A parameter: fixed before initialisation (or tunable between steps if ``tunable``);
    ``min``/``max`` its inclusive range (:data:`POSITIVE` for "> 0"). ``file=True`` (a String)
    declares that it names a file: its declared type is ``valvesim.File``, and valvesim's
    master resolves a relative name against the file that sets it and checks it exists."""
    return _make(name, "parameter", size, unit, description, default, type, min, max,
                 source=source, tunable=tunable, file=file)


def Local(name: str, size: int = 1, unit="1", description: str = "", default=0.0,
          type: str = "Real") -> Port:
    """A local: internal, readable by the master (recorded, never connected)."""
    return _make(name, "local", size, unit, description, default, type)


@dataclass(frozen=True)
class Scalar:
    """One scalar variable of a unit, with its value reference."""

    vr: int
    name: str
    port: Port
    index: int  # element of the port, 0-based

    @property
    def unit(self) -> str:
        return self.port.unit[self.index]

    @property
    def default(self):
        return self.port.default[self.index]


@dataclass(frozen=True)
class UnitSpec:
    """A model unit: a name, a port table and a core factory.

    ``core`` is a class (or factory) called as ``core(params)`` with ``params`` a dict from
    parameter name to a float (size 1) or a 1-D numpy array; the object it returns has
    ``reset(start) -> outputs`` and ``step(t, dt, inputs) -> outputs``, where ``start`` and
    ``inputs`` map port names to floats or arrays, and ``outputs`` maps output (and local)
    port names to floats or arrays. A core may define ``tune(params)``, called when a tunable
    parameter changed between steps.

    ``artifacts``, if given, is called at FMU build time and returns extra files for the FMU
    (relative name -> bytes), placed in the unit's package folder among its sources: a
    compiled kernel, for instance, so that the FMU needs no compiler.

    ``check``, if given, is called by the master's plan, before anything runs, with the
    unit's parameters as the core would receive them (scalars only); it returns a list of
    (parameter, what is wrong, what is allowed) for values the port table cannot express
    (a String's choices, a file's contents), so that bad input is refused before the run.
    """

    name: str
    description: str
    ports: tuple
    core: Callable
    author: str = "valvesim developers"
    default_step: float = 0.01
    artifacts: Callable | None = None
    check: Callable | None = None

    def __post_init__(self):
        names = [p.name for p in self.ports]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"unit {self.name}: duplicate ports {sorted(dup)}")
        inputs = {p.name for p in self.ports if p.causality == "input"}
        for p in self.ports:
            missing = set(p.depends_on) - inputs
            if missing:
                raise ValueError(f"unit {self.name}: output {p.name} depends on unknown "
                                 f"inputs {sorted(missing)}")

    def ports_of(self, causality: str) -> list[Port]:
        return [p for p in self.ports if p.causality == causality]

    def scalars(self) -> Iterator[Scalar]:
        """Every scalar variable in value-reference order (one vr space for all types)."""
        vr = 0
        for p in self.ports:
            for i, n in enumerate(p.scalar_names()):
                yield Scalar(vr=vr, name=n, port=p, index=i)
                vr += 1

    def defaults(self, *causalities: str) -> dict:
        """Default values of the ports of these causalities, as a core receives them: a float,
        int or bool for size 1, a float array (Real) or a list otherwise."""
        out = {}
        for p in self.ports:
            if p.causality not in causalities:
                continue
            if p.size == 1:
                out[p.name] = p.default[0]
            elif p.type == "Real":
                out[p.name] = np.array(p.default, dtype=float)
            else:
                out[p.name] = list(p.default)
        return out

    def make_core(self, params=None, inputs=None, **kwargs):
        """A core with the default parameters updated by ``params``, reset to the default
        start values and the default inputs updated by ``inputs``; returns (core, reset
        outputs)."""
        values = self.defaults("parameter")
        values.update(params or {})
        core = self.core(values, **kwargs)
        given = self.defaults("input")
        given.update(inputs or {})
        return core, core.reset(self.defaults("output", "local"), given)
