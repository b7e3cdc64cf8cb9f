"""Errors the orchestrator reports to people: one line per problem, all problems at once."""
from __future__ import annotations

import difflib
import errno
from pathlib import Path


class Problem:
    """One problem in an input file: ``FILE: KEY: what is wrong; allowed: ...``."""

    __slots__ = ("file", "key", "what", "allowed")

    # no part of a message echoes a long input whole (a 100 kB variable name, say)
    LIMITS = {"file": 300, "key": 160, "what": 600, "allowed": 600}

    def __init__(self, file, key: str, what: str, allowed: str = ""):
        self.file, self.key, self.what, self.allowed = (
            truncated(str(x), self.LIMITS[n]) for n, x in
            (("file", file), ("key", key), ("what", what), ("allowed", allowed)))

    def __str__(self):
        s = f"{self.file}: {self.key}: {self.what}" if self.key else f"{self.file}: {self.what}"
        return s + (f"; allowed: {self.allowed}" if self.allowed else "")


def truncated(text: str, n: int = 80) -> str:
    """``text`` cut to ``n`` characters, "..." marking the cut: no message echoes a long input
    (a 100 kB name) whole."""
    return text if len(text) <= n else text[: n - 3] + "..."


def quoted(x, n: int = 40) -> str:
    """repr(x), truncated to ``n`` characters (a 100 kB value is not echoed whole); a boolean as
    the files write it (true, not True)."""
    if isinstance(x, bool):
        return "true" if x else "false"
    return truncated(repr(x), n)


def os_error_text(e: OSError) -> str:
    """An OSError in words: "is not a folder" where a folder was expected and a file is, else
    its message and the file it names."""
    if e.errno in (errno.EEXIST, errno.ENOTDIR):
        return "is not a folder"
    return f"{e.strerror or e}" + (f": {truncated(str(e.filename), 300)}" if e.filename else "")


class ConfigError(Exception):
    """Input files that cannot run; ``problems`` lists every problem found."""

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        n = len(self.problems)
        head = "1 problem" if n == 1 else f"{n} problems"
        super().__init__(f"{head} found before the run:\n" +
                         "\n".join(f"  {p}" for p in self.problems))


class Problems(list):
    """A collector: ``add(...)`` problems, then ``raise_if_any()``."""

    def add(self, file, key, what, allowed=""):
        self.append(Problem(file, key, what, allowed))

    def raise_if_any(self):
        if self:
            raise ConfigError(self)


def close_matches(word: str, choices, n: int = 8) -> str:
    """A short 'allowed' text: the closest choices first, then a count of the rest."""
    choices = sorted(set(choices))
    best = difflib.get_close_matches(word, choices, n=3, cutoff=0.5)
    rest = [c for c in choices if c not in best]
    shown = best + rest[: max(0, n - len(best))]
    if len(choices) - len(shown) <= 3:  # "(and 2 more)" would say less than their names
        shown = best + rest
    more = len(choices) - len(shown)
    return ", ".join(shown) + (f" (and {more} more)" if more > 0 else "")


def overwrite_problem(out, force: bool, option: str = "--out") -> str | None:
    """The one overwrite rule of every command that writes a file: a new file, or an existing
    one replaced only with ``--force``; never a folder. The problem's text, or None."""
    out = Path(out)
    if out.is_dir():
        return f"{option} {truncated(str(out), 300)}: is a folder; allowed: a file to write"
    if out.exists() and not force:
        return f"{option} {truncated(str(out), 300)}: exists; allowed: a new file, or --force to " \
            "replace it"
    return None
