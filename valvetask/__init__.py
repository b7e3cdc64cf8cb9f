"""The valve task of Carrera et al. (OCEANS 2013) on top of the co-simulation: its commands
(recording demonstrations, learning and showing skills, the vision unit's template, frames and
noise model, the paper's figures), registered with ``valvesim`` as plugins
(:mod:`orchestrator.plugins`), and the contact sheet a run with frames gets.

Layers: ``valvetask`` stands on ``analysis``, the ``orchestrator`` and ``models``; nothing
below imports it (checked by the import contracts in ``pyproject.toml``).
"""
