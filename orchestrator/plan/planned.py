"""What a plan is made of: the resolved units, the planned events and the plan itself.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..config import ScenarioConfig, SystemConfig
from ..variables import UnitVars, Var

# more base steps than this and k * base_step no longer counts every step exactly
MAX_STEPS = 2 ** 53


@dataclass
class ResolvedUnit:
    name: str
    fmu_path: Path
    vars: UnitVars
    step_mult: int
    builtin: str | None = None  # the built-in unit name, if any


@dataclass
class PlannedEvent:
    step: int
    unit: str
    var: Var
    elements: list  # list of Var
    action: str
    value: object
    key: str
    source: str


@dataclass
class Plan:
    scenario: ScenarioConfig
    system: SystemConfig
    base_step: float
    n_steps: int
    units: dict  # name -> ResolvedUnit, in step order
    order: list
    init_order: list | None  # None: Jacobi over a loop of direct dependencies (iterated)
    algorithm: str
    connections: list  # (src unit, src Var, dst unit, dst Var)
    start_values: dict  # unit -> list of (Var, value)
    events: list  # PlannedEvent sorted by step
    record: list  # "unit.scalar" names
    metrics: dict  # name -> (fn, "unit.scalar" or a vector's components, threshold or None)
    stop_when: tuple | None  # (unit, Var)
    seeds: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)  # texts for stderr and log.txt
    labels: dict = field(default_factory=dict)  # the system's labels, "{unit.param}" resolved
    frames: list = field(default_factory=list)  # (unit, Var): [record] frames sets it to a
