"""What vulture (the dead-code finder, tests/test_layout.py) cannot see being used: each name
here is used, by whom is said beside it. A line is added only with its user named."""
# ruff: noqa
from models.framework import slave
from models.lib import valve, vision
from orchestrator import fmi, master
from analysis import dmp2d, experiments, outside_view
from valvetask import vision_commands
from analysis import replay_command
from benchmarks import (arm, controller, master as bench_master, navigation, replay as bench_replay,
                        startup, sweep, task, trace as bench_trace, valve as bench_valve,
                        vehicle, vision as bench_vision)

# pythonfmu calls these on the slave, by name, from its C++ wrapper
slave.UnitSlave
slave.UnitSlave.exit_initialization_mode
slave.UnitSlave.get_real
slave.UnitSlave.set_real
slave.UnitSlave.get_integer
slave.UnitSlave.get_boolean
slave.UnitSlave.set_integer
slave.UnitSlave.set_boolean
slave.UnitSlave.get_string
slave.UnitSlave.set_string
# numpy reads this flag (a read-only view of the inputs' buffer)
slave.np.ndarray.writeable
# ctypes structures and zip entries whose fields the C side or zipfile read
fmi.fmi2CallbackFunctions.logger
fmi.fmi2CallbackFunctions.allocateMemory
fmi.fmi2CallbackFunctions.freeMemory
fmi.fmi2CallbackFunctions.componentEnvironment

fmi._remove_extractions  # registered with atexit
master.warnings.showwarning  # set for the run (the units' Python warnings into log.txt)
import zipfile
zipfile.ZipInfo.compress_type  # set in models/framework/build.py (reproducible archives)
zipfile.ZipInfo.external_attr
# pymunk reads these attributes of its bodies, shapes and spaces (models/lib/valve.py)
valve.pymunk.Space.damping
valve.pymunk.Space.collision_slop
valve.pymunk.Space.collision_bias
valve.pymunk.Shape.elasticity
valve.pymunk.Shape.sensor
# a detection's diagnostics: set when it came by tracking (models/lib/vision.py)
vision.Detection.tracked
# the notebooks in analysis/notebooks call these (vulture does not read notebooks)
dmp2d.plot_fig3
dmp2d.plot_fig4
experiments.plot_ablations
experiments.plot_phase_stop
outside_view.plot_moments
# pytest calls its hooks and autouse fixtures by name (tests/conftest.py)
import sys
sys.dont_write_bytecode
from tests import conftest
conftest.pytest_configure
conftest._close_figures

# an entry point in pyproject.toml ("valvesim.after_run"): orchestrator.plugins calls it after
# every run
vision_commands.contact_sheet_after_run
replay_command.replay_after_run  # and replay_command's after-run hook (--replay)

# benchmarks.BENCHMARKS names them as "module:function" strings, imported when one runs
# (tests/test_cli.py checks that every name resolves)
arm.run_arm_bench
controller.run_dmp_bench
bench_master.run_master_bench
navigation.run_navigation_bench
startup.run_startup_bench
sweep.run_sweep_bench
task.run_task_bench
bench_valve.run_valve_bench
vehicle.run_vehicle_bench
bench_vision.run_vision_bench
bench_replay.run_replay_bench
bench_trace.run_trace_bench
