"""Interruption: SIGINT and SIGTERM stop hexaplan like Ctrl-C, once.

The first SIGINT or SIGTERM raises :class:`KeyboardInterrupt` in the main thread; the code
that catches it saves the checkpoint, names it and exits with status 130. Every later signal
is ignored: a second signal a few milliseconds after the first (a process manager sending
SIGTERM twice, a user pressing Ctrl-C twice) must not kill the process halfway through its
clean-up, which would leave a status of -15 and no message. So is a signal after the work is
written (:func:`finished`) and while the command line's process exits.

A signal that lands while Python runs a callback it cannot raise from (a weak reference's or
a finaliser's, during garbage collection) has its :class:`KeyboardInterrupt` swallowed there
(Python reports it as "Exception ignored in ..."); the interruption is then taken again at
once, in the code that was running (:func:`_lost`), so that it is neither lost nor the reason
every later signal is ignored.
"""

from __future__ import annotations

import signal
import sys
import threading
import time

__all__ = ["interruptible", "fired", "finished", "reset"]

_STATE = {"fired": False, "finished": False}


def _handler(signum, frame):
    if _STATE["finished"]:
        return
    if _within(frame, _lost):
        return            # arrived before the hook that sent it returned: it is sent again
    if _STATE["fired"]:
        return
    _STATE["fired"] = True
    raise KeyboardInterrupt


def _within(frame, function) -> bool:
    """Whether ``frame`` or one of its callers runs ``function``."""
    while frame is not None:
        if frame.f_code is function.__code__:
            return True
        frame = frame.f_back
    return False


RESEND_S = 0.01
"""Pause between the deliveries of a lost interruption (:func:`_send_again`)."""


def _send_again(signum) -> None:
    """Deliver ``signum`` to the main thread again until it is taken: from another thread, as a
    real signal (it wakes a main thread blocked in a system call), every :data:`RESEND_S`
    while it lands in the hook that started this."""
    main = threading.main_thread().ident

    def send():
        while not (_STATE["fired"] or _STATE["finished"]) and _HOOK["depth"]:
            signal.pthread_kill(main, signum)
            time.sleep(RESEND_S)

    threading.Thread(target=send, daemon=True, name="hexaplan-interrupt").start()


def _lost(unraisable) -> None:
    """``sys.unraisablehook`` while :class:`interruptible` is active: a KeyboardInterrupt this
    module raised and Python swallowed (raised in a callback during garbage collection) is
    raised again in the main thread, without a traceback; anything else goes to the previous
    hook."""
    if (issubclass(unraisable.exc_type, KeyboardInterrupt) and _STATE["fired"]
            and not _STATE["finished"]):
        _STATE["fired"] = False
        _send_again(signal.SIGINT)
        return
    _HOOK["previous"](unraisable)


_HOOK = {"previous": None, "depth": 0}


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
        if _HOOK["depth"] == 0:
            _HOOK["previous"], sys.unraisablehook = sys.unraisablehook, _lost
        _HOOK["depth"] += 1
        return self

    def __exit__(self, *exc):
        if self._old is None:
            return False
        for s, old in self._old.items():
            signal.signal(s, signal.SIG_IGN if self.final else old)
        _HOOK["depth"] -= 1
        if _HOOK["depth"] == 0:
            sys.unraisablehook, _HOOK["previous"] = _HOOK["previous"], None
        return False
