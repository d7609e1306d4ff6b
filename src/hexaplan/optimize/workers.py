"""How many processes a run uses: light (no numpy), so that the command line can refuse a bad
``HEXAPLAN_WORKERS`` before anything heavy loads."""

from __future__ import annotations

import os

__all__ = ["WORKERS_ENV", "default_workers", "env_workers"]

WORKERS_ENV = "HEXAPLAN_WORKERS"
"""Environment variable that sets :func:`default_workers` (a positive whole number)."""


def default_workers() -> int:
    """Processes to use: ``HEXAPLAN_WORKERS`` when it is set, else the cores this process may
    run on, at most 2. A container whose CPU quota is smaller than the cores it sees, or
    several runs side by side, set it (to 1: everything in the calling process); results do
    not depend on it."""
    given = env_workers()
    return given if given is not None else max(1, min(_cores(), 2))


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def env_workers() -> int | None:
    """``HEXAPLAN_WORKERS`` as a whole number of processes (None when it is not set; as
    ``plan(workers=)``, more than the cores is taken as given); any other value is a
    one-line error naming it."""
    from ..errors import UserError

    text = os.environ.get(WORKERS_ENV)
    if text is None or not text.strip():
        return None
    try:
        n = int(text.strip())
    except ValueError:
        n = 0
    if n < 1:
        raise UserError(f"{WORKERS_ENV}={text!r}: must be a positive whole number of processes")
    return n
