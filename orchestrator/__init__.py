"""The valvesim orchestrator: system and scenario files, the FMI co-simulation master, the CLI.

Stages, each its own module: ``config`` (load and check the files), ``plan`` (resolve the FMUs,
check variables, order, loops), ``master`` (run), ``results`` (the results folder).
:func:`orchestrator.api.load` and :func:`orchestrator.api.run` are the entry points for code.
"""
