"""Evaluation on both cores: a small process pool that holds the problem.

Work is split into fixed chunks in a fixed order and the results are put back in that order,
so a parallel run gives exactly the numbers of a serial one. With ``workers = 1`` everything
runs in the calling process.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from typing import Any, Callable, Sequence

import numpy as np

from ..problem import Evaluation, Problem

__all__ = ["Pool", "default_workers", "fork_map", "fork_pool", "stop_pool"]

_PROBLEM: Problem | None = None
BLOCK_ROWS = 2048
"""Decision vectors one process evaluates at a time (about 100 MB of work arrays)."""


def default_workers() -> int:
    """Processes to use: the cores this process may run on, at most 2."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 2))


def _die_with_parent(parent: int) -> None:
    """Ask the kernel to kill this worker when its parent dies (Linux ``PR_SET_PDEATHSIG``), so
    that a parent killed outright (SIGKILL, the OOM killer) leaves no worker behind."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)          # PR_SET_PDEATHSIG
    except (OSError, AttributeError):                        # pragma: no cover - not Linux
        return
    if os.getppid() != parent:                               # the parent died meanwhile
        os._exit(1)


def _quiet_worker(parent: int, init=None, *args) -> None:
    """Worker start-up: Ctrl-C and SIGTERM are the parent's to handle (it checkpoints and stops
    the workers). The parent forks with SIGTERM blocked, so a worker never runs the parent's
    handler; here it takes the default action back, then unblocks (a pending SIGTERM ends it).
    A worker dies with its parent."""
    import signal

    _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM, signal.SIGINT})
    if init is not None:
        init(*args)


def fork_pool(workers: int, init=None, args: tuple = ()):
    """A started :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers`` forked
    processes that leave SIGINT and SIGTERM to the parent (see :func:`_quiet_worker`)."""
    import signal
    from concurrent.futures import ProcessPoolExecutor

    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM, signal.SIGINT})
    try:
        pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"),
                                   initializer=_quiet_worker, initargs=(os.getpid(), init, *args))
        for f in [pool.submit(os.getpid) for _ in range(workers)]:   # fork them all now
            f.result()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    return pool


def stop_pool(pool) -> None:
    """Shut a :func:`fork_pool` down at once: pending work is cancelled, workers are killed."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:                  # do not wait on work nobody needs any more
        if proc.is_alive():
            proc.kill()
    for proc in procs:
        proc.join(timeout=5)
    # let the executor's manager thread see its dead workers and close its wake-up pipe now:
    # left running, it races the interpreter's exit hook, which then writes to a closed pipe
    if manager is not None and manager.is_alive():
        manager.join(timeout=5)


_FORKED: tuple = ()
"""``(fn, items)`` of the running :func:`fork_map`, inherited by its forked processes."""


def _forked(i: int):
    fn, items = _FORKED
    return fn(items[i])


def fork_map(fn: Callable, items: Sequence, workers: int | None = None) -> list:
    """``[fn(item) for item in items]``, in order, on up to ``workers`` forked processes
    (default: :func:`default_workers`) when there are several items.

    The processes inherit ``fn`` and the items, so nothing is pickled but an index and the
    results: for work on data that pickles badly or slowly (figures to draw, splines to
    write). Ctrl-C and SIGTERM stay the caller's (:func:`fork_pool`); the processes are
    killed when the work is done or abandoned. In a daemonic process (a Dask or
    multiprocessing worker, which may not have children) the work is done in this process.
    """
    global _FORKED
    items = list(items)
    workers = default_workers() if workers is None else max(1, workers)
    if len(items) < 2 or workers < 2 or mp.current_process().daemon:
        return [fn(item) for item in items]
    _FORKED = (fn, items)
    try:
        pool = fork_pool(min(workers, len(items)))
        try:
            return list(pool.map(_forked, range(len(items))))
        finally:
            stop_pool(pool)
    finally:
        _FORKED = ()


def _init(problem: Problem) -> None:
    global _PROBLEM
    _PROBLEM = problem
    _single_thread()


def _single_thread():
    """Pin BLAS to one thread: the hot path's small matrix products gain nothing from more,
    and two processes with several BLAS threads each fight over two cores."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1)


def _evaluate(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ev = _PROBLEM.evaluate(X)
    return ev.F, ev.utilisation, ev.energies


def _call(task: tuple[Callable, tuple]) -> Any:
    fn, args = task
    return fn(_PROBLEM, *args)


class Pool:
    """``workers`` forked processes, each holding the problem.

    Built on :class:`concurrent.futures.ProcessPoolExecutor`, which notices a worker that dies
    (for example when a whole process group is sent SIGTERM) instead of waiting on it forever.
    """

    def __init__(self, problem: Problem, workers: int | None = None):
        self.problem = problem
        self.workers = default_workers() if workers is None else max(1, workers)
        self._pool = fork_pool(self.workers, _init, (problem,)) if self.workers > 1 else None
        global _PROBLEM
        _PROBLEM = problem
        self._limits = _single_thread()

    def evaluate(self, X: np.ndarray) -> Evaluation:
        """:meth:`Problem.evaluate` of ``X``, split across the processes (and in blocks of at
        most ``BLOCK_ROWS`` rows, so memory stays bounded whatever the population)."""
        X = np.atleast_2d(X)
        if len(X) > BLOCK_ROWS * self.workers:
            parts = [self.evaluate(X[a:a + BLOCK_ROWS * self.workers])
                     for a in range(0, len(X), BLOCK_ROWS * self.workers)]
            return self.problem.evaluation(np.vstack([p.F for p in parts]),
                                           np.vstack([p.utilisation for p in parts]),
                                           np.vstack([p.energies for p in parts]))
        if self._pool is None or len(X) < 8:
            return self.problem.evaluate(X)
        chunks = np.array_split(X, self.workers)
        pending = [self._pool.submit(_evaluate, c) for c in chunks[1:]]
        parts = [_evaluate(chunks[0])] + [f.result() for f in pending]
        F, U, E = (np.concatenate([p[i] for p in parts]) for i in range(3))
        return self.problem.evaluation(F, U, E)

    def map(self, fn: Callable, arg_list: Sequence[tuple]) -> list:
        """``[fn(problem, *args) for args in arg_list]``, in order, across the processes."""
        tasks = [(fn, tuple(args)) for args in arg_list]
        if self._pool is None or len(tasks) < 2:
            return [fn(self.problem, *args) for fn, args in tasks]
        return list(self._pool.map(_call, tasks))

    def imap(self, fn: Callable, arg_list: Sequence[tuple]):
        """Like :meth:`map`, yielding each result as soon as it (and those before it) are
        done, so that a caller can report progress."""
        tasks = [(fn, tuple(args)) for args in arg_list]
        if self._pool is None or len(tasks) < 2:
            for fn_, args in tasks:          # in this process: this pool's own problem
                yield fn_(self.problem, *args)
            return
        futures = [self._pool.submit(_call, t) for t in tasks]
        for f in futures:
            yield f.result()

    def close(self) -> None:
        if self._limits is not None:
            self._limits.restore_original_limits()
            self._limits = None
        if self._pool is not None:
            pool, self._pool = self._pool, None
            stop_pool(pool)

    def __enter__(self) -> "Pool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
