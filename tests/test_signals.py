"""The interruption rule of :mod:`hexaplan.signals`, in one process.

The first SIGINT or SIGTERM raises KeyboardInterrupt; later ones are ignored (the clean-up must
not be cut short). A signal that lands while Python runs a callback it cannot raise from (a
weak reference's, a finaliser's) has its KeyboardInterrupt swallowed there: it must be taken
again in the code that was running, not lost, and not make every later signal ignored.
"""

from __future__ import annotations

import os
import signal
import sys
import time
import weakref

import pytest

from hexaplan import signals


class _Thing:
    pass


def _spin(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def test_the_first_signal_interrupts_and_a_second_is_ignored():
    with signals.interruptible(fresh=True):
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            _spin(5.0)
        assert signals.fired()
        os.kill(os.getpid(), signal.SIGINT)          # during the clean-up: ignored
        _spin(0.05)
    signals.reset()


def test_an_interruption_swallowed_in_a_callback_is_taken_again(capsys):
    """The signal arrives while a weak reference's callback runs (Python prints "Exception
    ignored" and goes on); the interruption reaches the code that was running all the same,
    with no traceback printed, and without a second signal."""
    with signals.interruptible(fresh=True):
        thing = _Thing()

        def callback(_):
            os.kill(os.getpid(), signal.SIGINT)     # taken inside the callback: swallowed
            for _ in range(1000):
                pass

        ref = weakref.ref(thing, callback)  # noqa: F841 (kept alive until the end)
        with pytest.raises(KeyboardInterrupt):
            del thing
            _spin(5.0)
        assert signals.fired()
    signals.reset()
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Exception ignored" not in err, err


def test_other_unraisable_errors_still_reach_the_previous_hook(monkeypatch):
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda info: seen.append(info.exc_type))
    with signals.interruptible(fresh=True):
        thing = _Thing()
        ref = weakref.ref(thing, lambda _: 1 / 0)  # noqa: F841
        del thing
        assert seen == [ZeroDivisionError]
    assert seen == [ZeroDivisionError] and sys.unraisablehook is not signals._lost
    signals.reset()
