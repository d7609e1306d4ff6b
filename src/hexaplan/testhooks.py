"""A test hook: interrupt ``hexaplan plan`` at a chosen point, deterministically.

Signals sent "at a random moment" from outside land wherever the machine's load puts them;
tests of interruption need a chosen point instead. With the environment variable
``HEXAPLAN_TEST_SIGNAL=SIGNAL@EVENT[@group][@sequence=S]`` the ``plan`` command sends itself
(or, with ``@group``, its whole process group, workers included) ``SIGNAL`` (``SIGTERM`` or
``SIGINT``) when ``EVENT`` happens:

* ``launch``: as the command starts, before it has read its config;
* ``header``: just after the header line (before the search is set up);
* ``generation=N``: after generation ``N`` has been reported (its checkpoint, if it is a
  checkpoint generation, written);
* ``stage=NAME:K``: at the ``K``-th progress report of stage ``NAME`` (``refine``,
  ``certify``; ``K = 0`` is the stage's start) that counts finished work (not the reports,
  as time passes, of the share under way of running sub-problems);
* ``planned``: when the search, refinement and certification are done, before the run folder
  is written;
* ``file=NAME``: just after the run-folder file ``NAME`` (e.g. ``front.csv``) is written;
* ``finished``: when everything is written and printed, just before the command returns.

In a sequence's plan the progress events (``generation``, ``stage``) come from every stage in
turn (a count, as in ``stage=refine:K``, runs on over them); with ``@sequence=S`` only stage ``S``'s
(counted from 1, as the command's lines count them) are seen, so ``stage=refine:2@sequence=2``
is the second stage's refinement with two sub-problems done. ``header``, ``planned`` and
``finished`` are the sequence's own, whatever ``@sequence`` says (``file`` events are a
single move's).

The signal then takes the same path as one from a user or a service manager. The variable
has no effect when unset; it is meant for tests only.
"""

from __future__ import annotations

import os
import signal
from typing import Callable

__all__ = ["ENV", "signal_hook"]

ENV = "HEXAPLAN_TEST_SIGNAL"


def signal_hook() -> Callable[[dict], None]:
    """A callable ``hook(event)`` that sends the configured signal once when ``event`` (a
    progress record, ``{"header": True}`` or ``{"file": name}``) matches; a no-op when the
    variable is not set."""
    spec = os.environ.get(ENV)
    if not spec:
        return lambda event: None
    parts = spec.split("@")
    event = parts[1] if len(parts) > 1 else "header"
    key, _, value = event.partition("=")
    try:
        sig = signal.Signals[parts[0]]
        stages = [int(p.partition("=")[2]) - 1 for p in parts[2:] if p.startswith("sequence=")]
        if key in ("generation",):
            int(value)
        if key == "stage":
            int(value.partition(":")[2] or 0)
        if key not in ("header", "launch", "planned", "finished", "generation", "stage", "file"):
            raise ValueError(key)
    except (KeyError, ValueError):
        from .errors import UserError

        raise UserError(f"{ENV}={spec}: not SIGNAL@EVENT[@group][@sequence=S] (a signal name "
                        "such as SIGINT; an event header, launch, planned, finished, "
                        "generation=N, stage=NAME[:K] or file=NAME)") from None
    group = "group" in parts[2:]
    only = stages[0] if stages else None           # a sequence's stage (0-based), or any
    state = {"sent": False, "count": {}}

    def matches(rec: dict) -> bool:
        if key in ("header", "launch", "planned", "finished"):
            return bool(rec.get(key))
        if key == "generation":
            return "stage" not in rec and rec.get("generation") == int(value)
        if key == "stage":
            name, _, k = value.partition(":")
            if rec.get("stage") != name or "running" in rec:   # not the shares under way:
                return False                                   # they come as time passes
            seen = state["count"].get(name, 0)
            state["count"][name] = seen + 1
            return seen == int(k or 0)
        if key == "file":
            return rec.get("file") == value
        return False

    def hook(rec: dict) -> None:
        if only is not None and key in ("generation", "stage") \
                and rec.get("sequence_stage") != only:
            return
        if state["sent"] or not matches(rec):
            return
        state["sent"] = True
        if group:
            os.killpg(os.getpgrp(), sig)
        else:
            os.kill(os.getpid(), sig)

    return hook
