"""Small helpers for benchmarks (the ``benchmarks`` package).

A benchmark prints each figure beside a baseline measured in the same run, and their ratio:
these machines are noisy, so figures are medians of interleaved repeats. Not packaged into FMUs.
"""
from __future__ import annotations

import statistics
import sys
import time


def median_call(fn, args_list) -> float:
    """Median wall time in seconds of ``fn(*args)`` over ``args_list``, one call each."""
    samples = []
    for args in args_list:
        t0 = time.perf_counter()
        fn(*args)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def per_call(fn, n: int) -> float:
    """Mean wall time in seconds of ``fn()`` over ``n`` calls in a row."""
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


class Report:
    """The table a benchmark prints: a title, then rows of figure, measured, baseline, ratio and
    budget, each row followed by optional notes (the baseline's meaning)."""

    def __init__(self, title: str, out=None):
        self.w = (out or sys.stdout).write
        self.w(f"{title}\n\n")
        self.w(f"{'figure':<58}{'measured':>10}{'baseline':>10}{'ratio':>8}  budget\n")

    def row(self, figure: str, measured: float, baseline: float | None = None,
            budget: str = "", ok: bool | None = None, digits: int = 2, ratio_digits: int = 2):
        base = f"{baseline:>10.{digits}f}" if baseline is not None else f"{'':>10}"
        ratio = f"{measured / baseline:>8.{ratio_digits}f}" if baseline else f"{'':>8}"
        verdict = "" if ok is None else (": ok" if ok else ": OVER")
        self.w(f"{figure:<58}{measured:>10.{digits}f}{base}{ratio}"
               f"{'  ' + budget + verdict if budget else ''}\n")

    def note(self, text: str):
        self.w(f"  {text}\n")
