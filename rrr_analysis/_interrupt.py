"""Ctrl-C and SIGTERM that cannot be lost.

The command-line entry points raise KeyboardInterrupt (or :class:`Terminated`) from their
signal handlers, and also record the signal here.  A signal that lands while CasADi runs
C++ code can be swallowed there (CasADi checks for signals itself and may clear the Python
error), so the long loops call :func:`check` now and then, and the output folder's swap
calls it last: an interrupted run never writes its output, and stops soon.
"""

from __future__ import annotations

import contextlib
import signal

__all__ = ["Terminated", "request", "reset", "requested", "check", "held"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every cleanup path runs."""


_requested = None
_held = 0


def request(signum):
    """Record ``signum`` and raise the matching exception (for signal handlers); inside
    :func:`held`, only record it."""
    global _requested
    _requested = signum
    if _held:
        return
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


@contextlib.contextmanager
def held():
    """Hold Ctrl-C and SIGTERM over a block that must not be cut in the middle (a cluster
    of processes starting or closing: cut, it leaves processes and tracebacks behind); a
    signal that came meanwhile is raised when the block ends."""
    global _held
    _held += 1
    try:
        yield
    finally:
        _held -= 1
    if not _held:
        check()


def reset():
    global _requested
    _requested = None


def requested():
    """The signal recorded since :func:`reset`, or None."""
    return _requested


def check():
    """Raise again for a recorded signal (cheap when there is none)."""
    if _requested is not None:
        raise Terminated() if _requested == signal.SIGTERM else KeyboardInterrupt()
