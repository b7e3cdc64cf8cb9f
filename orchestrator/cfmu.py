"""Compile FMUs from C sources (valvesim's test FMUs in ``fmus/c``) with gcc.

An FMU here is ``NAME.c`` plus ``NAME.xml`` (its modelDescription, FMI 2.0 or 3.0) in one
folder, with the headers of that folder they share. They are compiled against the FMI 2.0 and
3.0 headers that the fmpy wheel ships (``fmpy/c-code``), so no download is needed.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy
from fmpy import read_model_description

C_SOURCES = Path(__file__).resolve().parent.parent / "fmus" / "c"


class CompileError(Exception):
    pass


def fmi_headers() -> Path:
    return Path(fmpy.__file__).parent / "c-code"


def build_c_fmu(name: str, dest: Path, src_dir: Path = C_SOURCES, cc: str | None = None) -> Path:
    """Compile ``src_dir/NAME.c`` into ``dest/NAME.fmu``; returns its path."""
    src, xml = src_dir / f"{name}.c", src_dir / f"{name}.xml"
    for f in (src, xml):
        if not f.is_file():
            raise CompileError(f"{f}: not found: the C test FMUs' sources come with a source "
                               "checkout (fmus/c), not with an installed valvesim; for "
                               "`valvesim bench master` and the tests: git clone the "
                               "repository and pip install -e '.[test]' there")
    cc = cc or os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise CompileError("no C compiler found (install gcc or set CC)")
    md = read_model_description(str(xml))
    ident = md.coSimulation.modelIdentifier
    # the binaries' folder as fmpy looks for it: FMI 2.0's platform, FMI 3.0's platform tuple
    plat = fmpy.platform_tuple if md.fmiVersion.startswith("3") else fmpy.platform
    ext = fmpy.sharedLibraryExtension
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="valvesim_cfmu_") as tmp:
        lib = Path(tmp) / f"{ident}{ext}"
        cmd = [cc, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra",
               f"-I{fmi_headers()}", str(src), "-o", str(lib), "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise CompileError(f"{' '.join(cmd)} failed:\n{r.stderr}")
        out = dest / f"{name}.fmu"
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(xml, "modelDescription.xml")
            z.write(lib, f"binaries/{plat}/{ident}{ext}")
            z.write(src, f"sources/{name}.c")
            for h in sorted(src_dir.glob("*.h")):  # the headers it may include
                z.write(h, f"sources/{h.name}")
    return out
