"""Set-up of a worker process of the batch's own LocalCluster (a Dask preload module).

Ctrl-C in a terminal sends SIGINT to the whole process group, the Dask worker processes
included. The batch's client takes it (cancels the pending tasks, closes the cluster, keeps
``batch.csv``); the workers ignore it, so that none dies halfway and prints a traceback
while the client is stopping them. SIGTERM keeps its default action: a worker asked to stop,
stops.
"""

from __future__ import annotations

__all__ = ["dask_setup"]


def dask_setup(worker=None) -> None:
    """Called by Dask in each worker process as it starts: ignore SIGINT there."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
