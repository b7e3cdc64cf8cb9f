"""The registry of built-in units: each name is a package under ``models/`` whose
``__init__`` defines ``UNIT = UnitSpec(...)``. A unit is added by writing its package and
naming it here; nothing searches files for it. Its benchmarks live in the ``benchmarks``
package, above the models.
"""
from __future__ import annotations

UNITS = (
    "oscillator",   # mass-spring-damper with a coupling spring (co-simulation test case)
    "lowpass",      # first-order low-pass filters (framework test case)
    "vehicle",      # Girona500 6-DOF dynamics, thrusters, current
    "autopilot",    # Girona500 LQR velocity and station-keeping control, allocation
    "arm",          # ARM5E joint servos, gripper, forward kinematics
    "reach",        # the hierarchical end-effector command (paper Fig. 6)
    "panel",        # the scene's truth: panel pose, valve frames, handle angles, grasp judge
    "pilot",        # a synthetic pilot on the joystick (demonstrations)
    "controller",   # teleoperation, and the DMP's reproduction of the approach with the grasp
    "vision",       # the front camera rendered; panel pose and handle angles found in it
    "navigation",   # IMU, DVL, depth and the EKF-SLAM with the panel landmark
    "valve",        # the handle's rotation and the jaws' contact (pymunk)
)
