"""The unit framework: port tables (``ports``), the generic FMU slave (``slave``) and the FMU
builder (``build``). A unit's own module imports only ``ports``; FMI lives in ``slave`` and
``build`` alone."""
