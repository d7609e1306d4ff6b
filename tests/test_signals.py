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


def _python(code: str, env: dict | None = None):
    import subprocess

    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=120)


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_the_console_script_takes_a_signal_while_the_command_line_loads(sig):
    """A signal in the few tenths of a second the command line takes to load met Python's
    defaults: a KeyboardInterrupt traceback (SIGINT), a silent death (SIGTERM). The console
    script takes both first: one line, status 130."""
    code = f"""
import os, signal, sys
from hexaplan import _console

class Loading:                    # the signal lands as hexaplan.cli is imported
    def find_spec(self, name, path=None, target=None):
        if name == "hexaplan.cli":
            os.kill(os.getpid(), signal.{sig})
        return None
sys.meta_path.insert(0, Loading())
sys.argv = ["hexaplan", "check"]
sys.exit(_console.main())
"""
    done = _python(code)
    assert (done.returncode, done.stdout, done.stderr) == (
        130, "", "hexaplan: interrupted while starting\n")


@pytest.mark.parametrize("where", ["swallowed", "after the import"])
def test_a_signal_at_the_edges_of_the_console_script_s_watch_is_one_line(where):
    """A signal whose KeyboardInterrupt Python swallowed (raised in a weak reference's callback
    as the command line loaded) was lost, and the command ran to status 0; one after the
    import, before the command's own handling, gave a traceback. Both end the start."""
    if where == "swallowed":
        hook = """
import weakref
class Loading:
    def find_spec(self, name, path=None, target=None):
        if name == "hexaplan.cli":
            class A: pass
            a = A()
            self.r = weakref.ref(a, lambda _: [os.kill(os.getpid(), signal.SIGINT), sum(range(99))])
            del a
        return None
sys.meta_path.insert(0, Loading())
"""
    else:
        hook = """
import hexaplan.cli as cli
real = cli.main
def main(argv=None):
    os.kill(os.getpid(), signal.SIGINT)
    return real(argv)
cli.main = main
"""
    code = ("import os, signal, sys\nfrom hexaplan import _console\n" + hook
            + "sys.argv = ['hexaplan', 'check']\nsys.exit(_console.main())\n")
    done = _python(code)
    assert (done.returncode, done.stdout, done.stderr) == (
        130, "", "hexaplan: interrupted while starting\n")


def test_an_interrupt_as_plan_starts_reports_without_importing_numpy(tmp_path):
    """Its report needs nothing heavy: a signal while numpy was being imported was reported
    by importing the planner (numpy again, half imported), which crashed with a
    RecursionError and status 1."""
    done = _python("import sys\nfrom hexaplan.cli import main\n"
                   f"code = main(['plan', '--quiet', '--out', {str(tmp_path / 'run')!r}])\n"
                   "print(code, 'numpy' in sys.modules)",
                   env={"HEXAPLAN_TEST_SIGNAL": "SIGINT@launch"})
    assert done.stdout.split() == ["130", "False"], (done.stdout, done.stderr)
    assert done.stderr.count("\n") == 1 and "interrupted" in done.stderr


@pytest.mark.parametrize("spec", ["FOO", "SIGINT@generation=x", "SIGINT@bogus", "SIGINT@stage=refine:z"])
def test_a_malformed_test_hook_is_one_line(spec, monkeypatch):
    """``HEXAPLAN_TEST_SIGNAL`` that is not SIGNAL@EVENT gave a traceback: a UserError naming
    the variable and the form."""
    from hexaplan.errors import UserError
    from hexaplan.testhooks import ENV, signal_hook

    monkeypatch.setenv(ENV, spec)
    with pytest.raises(UserError, match=f"{ENV}=.*not SIGNAL@EVENT"):
        signal_hook()
