"""The SSP 1.0 format as valvesim reads and writes it: the namespaces (SSP's own, the Open
Simulation Platform's annotations that libcosim needs, valvesim's), and the check of a System
Structure Description against the SSP 1.0 schemas that FMPy ships.
"""
from __future__ import annotations

from pathlib import Path

import fmpy
from lxml import etree

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_TYPE = "com.opensimulationplatform"
# valvesim's own annotation: what SSP cannot say and valvesim needs to run the system as it
# was (the algorithm, a declared order, the labels); other tools skip it
VS = "https://github.com/valvesim/ssp"
VS_TYPE = "org.valvesim"


def validate_ssd(text: str) -> list[str]:
    """The SSD's problems against the SSP 1.0 schemas FMPy ships (empty: valid)."""
    return schema_problems(etree.fromstring(text.encode()))


def schema_problems(doc) -> list[str]:
    """The problems of a parsed SSD (an lxml element) against the SSP 1.0 schemas."""
    schema_dir = Path(fmpy.__file__).parent / "ssp" / "schema"
    schema = etree.XMLSchema(etree.parse(str(schema_dir / "SystemStructureDescription.xsd")))
    if schema.validate(doc):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]
