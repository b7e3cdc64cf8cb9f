"""``python -m orchestrator.cli ...``: the ``valvesim`` command."""
from . import entry

entry()
