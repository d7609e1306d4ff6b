"""Set-up of a worker process of the batch's own LocalCluster (a Dask preload module).

Ctrl-C in a terminal sends SIGINT to the whole process group, the Dask worker processes
included. The batch's client takes it (cancels the pending tasks, closes the cluster, keeps
``batch.csv``); the workers ignore it, so that none dies halfway and prints a traceback
while the client is stopping them. SIGTERM keeps its default action: a worker asked to stop,
stops.

The worker's own logs (Dask's, tornado's and asyncio's) are kept to critical messages: when
the cluster closes, a worker whose heartbeat finds the scheduler already gone logs a
connection traceback that says nothing about the tasks (a task's failure reaches the client
with the task and goes into ``batch.csv``).
"""

from __future__ import annotations

__all__ = ["dask_setup", "QUIET_LOGGERS"]

QUIET_LOGGERS = ("distributed", "tornado", "asyncio")
"""Loggers kept to critical messages in the batch's local cluster (workers and client)."""


def dask_setup(worker=None) -> None:
    """Called by Dask in each worker process as it starts: ignore SIGINT there, and keep the
    logs to critical messages."""
    import logging
    import signal
    import threading

    for name in QUIET_LOGGERS:
        logging.getLogger(name).setLevel(logging.CRITICAL)

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
