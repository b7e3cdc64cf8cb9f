"""Files a unit ships beside its code (a default skill, template, noise model, designs, the
vehicle's kernel), found in the resources of the FMU instance that asks for them.

A Python host imports an FMU's package once, from the resources folder of the first instance
it extracts; a second instance of the same FMU, extracted elsewhere (fmpy extracts each
simulation anew and deletes the folder after it), runs that same imported code. A path made
from the module's ``__file__`` would point into the first, perhaps deleted, extraction. So a
unit names a shipped file with :func:`shipped` at the time it reads it, and the slave makes
each instance's own resource location (``fmuResourceLocation``) current while it builds its
core (:func:`instance_resources`). Outside an FMU (the cores run in-process, the tests) the
path is the module's own folder.
"""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

# the package root this code was imported from: valvesim's ``models`` in a checkout, or
# ``resources/<package>`` of the extraction a Python host imported the FMU's code from
_IMPORTED = Path(__file__).resolve().parent.parent
_current: Path | None = None  # the package root in the resources of the instance at work


def shipped(module_file: str, *name: str) -> Path:
    """The path of the file ``name`` beside ``module_file`` (a unit's ``__file__``), in the
    resources of the instance being built (if any)."""
    here = Path(module_file).resolve().parent.joinpath(*name)
    if _current is None:
        return here
    try:
        return _current / here.relative_to(_IMPORTED)
    except ValueError:  # not a file of this package
        return here


@contextmanager
def instance_resources(package_root):
    """Within: :func:`shipped` names files under ``package_root`` (the instance's own copy of
    the package, ``<resources>/<package>``); ``None`` leaves things as they are."""
    global _current
    previous = _current
    if package_root is not None:
        _current = Path(package_root)
    try:
        yield
    finally:
        _current = previous
