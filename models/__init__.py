"""valvesim model units.

Each unit is a package here: a plain numpy core and a port table (``UNIT``, a
:class:`models.framework.ports.UnitSpec`). Units import each other and the framework only by
relative imports, so that a built FMU carries its own code.

Notation (Fossen; movement_primitives):
    eta   pose in the world (NED position, ZYX Euler angles)          m, rad
    nu    body velocity (linear, angular)                             m/s, rad/s
    tau   generalised force (only)                                    N, N m
    x, v  position and velocity of a one-dimensional body             m, m/s
Suffixes: ``_d`` desired, ``_cmd`` commanded, ``_c`` current (water).
SI units inside; degrees only at the edges (files, plots).
"""
