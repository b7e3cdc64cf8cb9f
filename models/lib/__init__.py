"""Shared maths and parameter sets of the units, with nothing of FMI and no unit of its own.

- ``gnc``: Fossen's kinematics and kinetics (Smtrx, Rzyx, Tzyx, m2c, gvect, ssa, ...);
- ``girona500``: the Girona500's parameters with sources and its reference dynamics;
- ``arm5e``: the ARM5E's parameters, forward kinematics, analytic IK, CasADi feasibility;
- ``hierarchy``: the paper's hierarchical end-effector command (Fig. 6);
- ``integrators``: fixed-step integrators for numpy and CasADi alike;
- ``lti``: matrix exponential and zero-order-hold discretisation in plain numpy;
- ``ckernel``: CasADi functions generated to C, compiled and called through ctypes;
- ``dmp``: Dynamic Movement Primitives in Kormushev's attractor form (DESIGN 4.5);
- ``designcache``: slow designs cached by the hash of their inputs;
- ``params``: sourced parameter sets (frozen dataclasses whose fields carry unit and source).
"""
