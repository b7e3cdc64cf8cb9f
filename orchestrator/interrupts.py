"""Ctrl-C before the run: remembered as well as raised (see :func:`catch_early_interrupts`).
During the run the master has handlers of its own (:mod:`orchestrator.master`).

Whose signals they are: the CLI's process is valvesim's own (it calls
:func:`catch_early_interrupts`), and a signal during a run is remembered for it, which then
exits 130 or 143. In any other host (a notebook, a test session, a script, a sweep worker) a
run is a library call: it restores the host's handlers and this module's state when it
returns, and a signal that ended it is delivered again to the host's own handler (a Ctrl-C
raises KeyboardInterrupt there, a SIGTERM ends the process by default), after the run's
results are written."""
from __future__ import annotations

import signal
import threading

# before the run (checks, builds), Ctrl-C raises KeyboardInterrupt as usual; it is remembered
# too, because Python only prints a KeyboardInterrupt raised inside some callbacks (the import
# machinery's module locks) and goes on: a run must not start after a Ctrl-C it swallowed
_EARLY = {"pending": False, "owner": False}


def catch_early_interrupts():
    """Install the handler of the time before the run (the CLI does at its start); returns the
    previous handlers (give them to :func:`release`), or None off the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return None
    _EARLY["pending"] = False
    _EARLY["owner"] = True  # this process's signals are valvesim's (the CLI)

    def handler(signum, frame):
        if _EARLY["pending"]:  # already on its way out (timeout(1) signals the group too)
            return
        _EARLY["pending"] = True
        if signum == signal.SIGTERM:  # unwinds like Ctrl-C (temporary files go), exit 143
            raise SystemExit(143)
        raise KeyboardInterrupt
    return {signal.SIGTERM: signal.signal(signal.SIGTERM, handler),
            signal.SIGINT: signal.signal(signal.SIGINT, handler)}


def release(previous) -> None:
    """The CLI's command returned (``valvesim.cli.main`` called from a host, a test): the
    host's handlers and this module's state back."""
    if previous is None:
        return
    for sig, handler in previous.items():
        signal.signal(sig, handler)
    _EARLY["pending"] = _EARLY["owner"] = False


def note_interrupt() -> None:
    """The run's own handler saw a signal: remembered for the CLI (a benchmark that runs the
    master, say, then fails for it: an interruption, not an internal error); in another host
    the run hands the signal back instead (:func:`owns_signals`)."""
    if _EARLY["owner"]:
        _EARLY["pending"] = True


def owns_signals() -> bool:
    """Whether this process's signals are valvesim's own (the CLI's), not a host's."""
    return _EARLY["owner"]


def interrupt_pending() -> bool:
    """A Ctrl-C came before the run (perhaps swallowed on its way)."""
    return _EARLY["pending"]
