"""The one way analysis draws: matplotlib's pyplot on the Agg backend (files, no window),
imported when a figure is first drawn (matplotlib is heavy, and the commands that only read
results need none of it)."""
from __future__ import annotations


def pyplot():
    """matplotlib.pyplot, on Agg unless a backend was chosen before (a notebook's)."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    return plt
