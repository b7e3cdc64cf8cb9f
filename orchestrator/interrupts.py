"""Ctrl-C before the run: remembered as well as raised (see :func:`catch_early_interrupts`).
During the run the master has handlers of its own (:mod:`orchestrator.master`)."""
from __future__ import annotations

import signal
import threading

# before the run (checks, builds), Ctrl-C raises KeyboardInterrupt as usual; it is remembered
# too, because Python only prints a KeyboardInterrupt raised inside some callbacks (the import
# machinery's module locks) and goes on: a run must not start after a Ctrl-C it swallowed
_EARLY = {"pending": False}


def catch_early_interrupts():
    """Install the handler of the time before the run (the CLI does at its start); returns the
    previous handler, or None off the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return None
    _EARLY["pending"] = False

    def handler(signum, frame):
        if _EARLY["pending"]:  # already on its way out (timeout(1) signals the group too)
            return
        _EARLY["pending"] = True
        if signum == signal.SIGTERM:  # unwinds like Ctrl-C (temporary files go), exit 143
            raise SystemExit(143)
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, handler)
    return signal.signal(signal.SIGINT, handler)


def note_interrupt() -> None:
    """The run's own handler saw a signal: remembered for the CLI (a benchmark that runs the
    master, say, then fails for it: an interruption, not an internal error)."""
    _EARLY["pending"] = True


def interrupt_pending() -> bool:
    """A Ctrl-C came before the run (perhaps swallowed on its way)."""
    return _EARLY["pending"]
