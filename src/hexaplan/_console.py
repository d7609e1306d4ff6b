"""The ``hexaplan`` console script: Ctrl-C and SIGTERM are taken before the command line loads.

Loading the command line (its config tables, argparse) takes a few tenths of a second on a
busy machine; a signal in that time found Python's defaults: a ``KeyboardInterrupt``
traceback for SIGINT, and a silent death for SIGTERM. This module, which imports nothing but
:mod:`signal` and :mod:`sys`, takes both first and ends such a start with one line and exit
status 130; :func:`hexaplan.cli.main` then installs its own handling
(:mod:`hexaplan.signals`).
"""

from __future__ import annotations

import signal
import sys


def _starting(signum, frame):
    # once: a second signal while the first is reported is ignored
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt


def main() -> int:
    """Run ``hexaplan`` with the process's arguments; returns its exit status."""
    signal.signal(signal.SIGINT, _starting)
    signal.signal(signal.SIGTERM, _starting)
    try:
        from .cli import main as run
    except KeyboardInterrupt:
        print("hexaplan: interrupted while starting", file=sys.stderr)
        return 130
    return run()                # its hexaplan.signals handling replaces this module's
