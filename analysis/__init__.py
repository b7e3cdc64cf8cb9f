"""Plotting functions over results folders; each returns a matplotlib figure.

The notebooks that draw the paper's figures call these (later issues). Importing this package
does not import matplotlib; the functions do, with the non-interactive Agg backend when no
display is set.
"""
