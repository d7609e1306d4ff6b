"""Interruption: SIGINT and SIGTERM stop hexaplan like Ctrl-C, once.

The first SIGINT or SIGTERM raises :class:`KeyboardInterrupt` in the main thread; the code
that catches it saves the checkpoint, names it and exits with status 130. Every later signal
is ignored: a second signal a few milliseconds after the first (a process manager sending
SIGTERM twice, a user pressing Ctrl-C twice) must not kill the process halfway through its
clean-up, which would leave a status of -15 and no message. So is a signal after the work is
written (:func:`finished`) and while the command line's process exits.
"""

from __future__ import annotations

import signal
import threading

__all__ = ["interruptible", "fired", "finished", "reset"]

_STATE = {"fired": False, "finished": False}


def _handler(signum, frame):
    if _STATE["fired"] or _STATE["finished"]:
        return
    _STATE["fired"] = True
    raise KeyboardInterrupt


def finished() -> None:
    """The command's work is done and written: a signal from now on has nothing to stop, and
    must neither kill the process on its way out nor be reported as an interruption."""
    _STATE["finished"] = True


def fired() -> bool:
    """True once a SIGINT or SIGTERM has been taken."""
    return _STATE["fired"]


def reset() -> None:
    """Forget an earlier signal (a library caller that handled the interruption and goes on)."""
    _STATE["fired"] = False
    _STATE["finished"] = False


class interruptible:
    """Context manager: SIGINT and SIGTERM raise KeyboardInterrupt once while it is active.

    On leaving, the previous handlers come back; with ``final=True`` (the command line's
    outermost level) signals are ignored instead, because the process is on its way out (its
    status is decided: a signal during the interpreter's shutdown would kill it silently). ``fresh=True`` forgets an earlier signal on entry (a library call). Re-entrant;
    outside the main thread it does nothing.
    """

    def __init__(self, final: bool = False, fresh: bool = False):
        self.final = final
        self.fresh = fresh

    def __enter__(self):
        self._old = None
        if threading.current_thread() is not threading.main_thread():
            return self
        if self.fresh:
            reset()
        self._old = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc):
        if self._old is None:
            return False
        for s, old in self._old.items():
            signal.signal(s, signal.SIG_IGN if self.final else old)
        return False
