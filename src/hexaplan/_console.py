"""The ``hexaplan`` console script: Ctrl-C and SIGTERM are taken before the command line loads.

Loading the command line (its config tables, argparse) takes a few tenths of a second on a
busy machine; a signal in that time found Python's defaults: a ``KeyboardInterrupt``
traceback for SIGINT, and a silent death for SIGTERM. This module, which imports nothing but
:mod:`signal` and :mod:`sys`, takes both first and ends such a start with one line and exit
status 130; :func:`hexaplan.cli.main` then installs its own handling
(:mod:`hexaplan.signals`). What runs before this module (the interpreter's start and
``hexaplan/__init__.py``, some tens of milliseconds) still meets Python's defaults.

A signal whose ``KeyboardInterrupt`` Python swallows (raised in a callback it cannot raise
from, such as the import system's weak-reference callbacks: "Exception ignored in ...") is
not lost: the start is still ended as interrupted, without that message.
"""

from __future__ import annotations

import signal
import sys

_FIRED = False
"""A signal came while the command line loaded (only the first one counts)."""


def _starting(signum, frame):
    global _FIRED
    if _FIRED:
        return                   # a second signal while the first is reported
    _FIRED = True
    raise KeyboardInterrupt


def _swallowed(unraisable, previous=sys.unraisablehook) -> None:
    """An interruption raised in a callback Python cannot raise from is kept in ``_FIRED``
    (reported once the import returns), not printed."""
    if not (_FIRED and issubclass(unraisable.exc_type, KeyboardInterrupt)):
        previous(unraisable)


def _interrupted() -> int:
    print("hexaplan: interrupted while starting", file=sys.stderr)
    return 130


def main() -> int:
    """Run ``hexaplan`` with the process's arguments; returns its exit status."""
    signal.signal(signal.SIGINT, _starting)
    signal.signal(signal.SIGTERM, _starting)
    previous, sys.unraisablehook = sys.unraisablehook, _swallowed
    try:
        from .cli import main as run
    except KeyboardInterrupt:
        return _interrupted()
    finally:
        sys.unraisablehook = previous
    if _FIRED:                               # taken, but swallowed on its way
        return _interrupted()
    try:
        return run()            # its hexaplan.signals handling replaces this module's
    except KeyboardInterrupt:   # a signal before it did (cli.main reports its own)
        return _interrupted()
