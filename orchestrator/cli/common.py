"""What every command shares: exit codes, the one-paragraph refusal, counts in words, new files
written whole.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from ..errors import os_error_text, overwrite_problem, truncated

EXIT_BAD_INPUT = 2


EXIT_INTERNAL = 1


def count_of(count: int, word: str) -> str:
    """"1 step", "2 steps"."""
    return f"{count} {word}" + ("" if count == 1 else "s")


def fail(msg: str) -> int:
    print(f"valvesim: {truncated(msg, 1000)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def out_file_problem(out: Path, suffix: str, force: bool, seed: int) -> str | None:
    """Why --out (a new file of ``suffix``, or an existing one with --force) or --seed will
    not do, or None."""
    if out.suffix.lower() != suffix:
        return f"--out {truncated(str(out), 300)}: not a {suffix} file name"
    problem = overwrite_problem(out, force)
    if problem:
        return problem
    if not 0 <= seed < 2 ** 63:
        return f"--seed {seed}: allowed: an integer from 0 to 2^63 - 1"
    return None


def write_atomically(out: Path, write) -> str | None:
    """write(path) into a hidden file beside ``out``, then renamed onto it; the problem text
    on failure (nothing left behind), else None."""
    tmp = out.with_name(f".{out.name}.{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, out)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        return f"--out {truncated(str(out), 300)}: cannot be written: {os_error_text(e)}"
    return None
