"""Evaluation on both cores: forked processes that hold the problem.

A population is split between the calling process and the others (each gets its rows down its
own pipe); the split follows the measured speed of each, and the results are put back in row
order. An evaluation depends on its decision vector alone (the compiled kernels carry nothing
from one motion of a batch to the next), so a parallel run gives exactly the numbers of a
serial one, whatever the split. Refinement sub-problems and certifications (whole tasks) go
to a process pool in a fixed order. With ``workers = 1`` everything runs in the calling
process.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import time
from typing import Any, Callable, Sequence

import numpy as np

from ..problem import Evaluation, Problem
from .workers import default_workers

__all__ = ["Pool", "default_workers", "fork_map", "fork_pool", "stop_pool", "warm_kernels"]

_PROBLEM: Problem | None = None
BLOCK_ROWS = 2048
"""Decision vectors one process evaluates at a time (about 100 MB of work arrays)."""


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


def fork_map(fn: Callable, items: Sequence, workers: int | None = None,
             progress: Callable[[int, int], None] | None = None) -> list:
    """``[fn(item) for item in items]``, in order, on up to ``workers`` forked processes
    (default: :func:`default_workers`) when there are several items; ``progress(done,
    total)`` is called as the results come in (in order).

    The processes inherit ``fn`` and the items, so nothing is pickled but an index and the
    results: for work on data that pickles badly or slowly (figures to draw, splines to
    write). Ctrl-C and SIGTERM stay the caller's (:func:`fork_pool`); the processes are
    killed when the work is done or abandoned. In a daemonic process (a Dask or
    multiprocessing worker, which may not have children) the work is done in this process.
    """
    global _FORKED
    items = list(items)
    workers = default_workers() if workers is None else max(1, workers)
    results: list = []

    def collect(result) -> None:
        results.append(result)
        if progress is not None:
            progress(len(results), len(items))
    if len(items) < 2 or workers < 2 or mp.current_process().daemon:
        for item in items:
            collect(fn(item))
        return results
    _FORKED = (fn, items)
    try:
        pool = fork_pool(min(workers, len(items)))
        try:
            for result in pool.map(_forked, range(len(items))):
                collect(result)
            return results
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


def _serve(parent: int, conn, problem: Problem) -> None:
    """An evaluation worker: rows in, their evaluation and when its work began and ended out,
    until the pipe closes (the parent is done or gone)."""
    _quiet_worker(parent, _init, problem)
    while True:
        try:
            X = conn.recv()
        except (EOFError, OSError):
            os._exit(0)
        t0 = time.perf_counter()             # CLOCK_MONOTONIC: one clock for all processes
        try:
            out = _evaluate(X)
        except Exception as exc:                 # the parent raises it
            conn.send((None, exc))
            continue
        conn.send((out, (t0, time.perf_counter())))


class _Evaluators:
    """Forked processes that each hold the problem and evaluate the rows sent down their own
    pipe: the caller's thread sends and receives, so a worker starts at once (work handed to a
    process pool waits for the pool's helper threads, which wait for the interpreter lock
    while the caller computes its own share: 4 ms a batch on this problem)."""

    def __init__(self, problem: Problem, count: int):
        import signal

        ctx = mp.get_context("fork")
        self.conns, self.procs = [], []
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM, signal.SIGINT})
        try:
            for _ in range(count):
                mine, theirs = ctx.Pipe()
                proc = ctx.Process(target=_serve, args=(os.getpid(), theirs, problem),
                                   daemon=True)
                proc.start()
                theirs.close()
                self.conns.append(mine)
                self.procs.append(proc)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)

    DIED = "an evaluation process died (killed by a signal or out of memory?)"

    def send(self, k: int, X: np.ndarray) -> None:
        try:
            self.conns[k].send(X)
        except OSError:                          # BrokenPipeError: nobody reads any more
            raise RuntimeError(self.DIED) from None

    def receive(self, k: int):
        """The result of worker ``k``: ``(F, U, E)`` and when its work began and ended
        (:func:`time.perf_counter`)."""
        try:
            out, info = self.conns[k].recv()
        except (EOFError, OSError):
            raise RuntimeError(self.DIED) from None
        if out is None:
            raise info
        return out, info

    def close(self) -> None:
        for conn in self.conns:
            conn.close()
        for proc in self.procs:
            if proc.is_alive():
                proc.kill()
        for proc in self.procs:
            proc.join(timeout=5)
        self.conns, self.procs = [], []


class _Balance:
    """How many rows of a batch this process evaluates itself while the workers do the rest.

    Each process's cost per row and a worker's delays (from the send to the start of its work,
    and from its end to its result's arrival) are measured on every batch (smoothed), and the
    next batch is split so that all finish together. An evaluation depends on its row alone,
    so the split changes only when the numbers are ready, never what they are."""

    SMOOTH = 0.3

    def __init__(self, workers: int):
        self.workers = workers
        self.own = self.other = None        # seconds per row, here and in a worker
        self.start = self.back = None       # a worker's delays before and after its work

    def rows_here(self, n: int) -> int:
        """Rows of an ``n``-row batch for this process (the rest shared by the workers)."""
        if self.own is None:
            return int(np.ceil(n / self.workers))
        others = self.workers - 1
        # own * r = delays + other * (n - r) / others
        r = (((self.start or 0.0) + (self.back or 0.0) + self.other * n / others)
             / (self.own + self.other / others))
        return int(min(max(round(r), 1), n - others))

    def measured(self, sent: float, rows_here: int, done_here: float, rows_there: int,
                 began: float, ended: float, arrived: float) -> None:
        """One batch: sent at ``sent``, this process's rows done at ``done_here``; the slowest
        worker's rows began and ended at ``began``, ``ended`` and arrived at ``arrived``."""
        def mix(old, new):
            return new if old is None else (1 - self.SMOOTH) * old + self.SMOOTH * new

        self.own = mix(self.own, (done_here - sent) / max(rows_here, 1))
        self.other = mix(self.other, (ended - began) / max(rows_there, 1))
        self.start = mix(self.start, max(began - sent, 0.0))
        if ended > done_here:                   # this process was waiting for it
            self.back = mix(self.back, max(arrived - ended, 0.0))


def warm_kernels(problem: Problem) -> None:
    """Load the compiled kernels into this process before it forks.

    numba's first call in a process costs about a second (it builds its compiler context,
    then loads each kernel from the on-disk cache). A process forked afterwards inherits all
    of that; one forked before pays it again on its first evaluation, and the pool's workers
    would pay it at the start of the refinement, while the whole run waits for them."""
    lay = problem.layout
    problem.evaluate(((lay.lower + lay.upper) / 2)[None])


def _call(task: tuple[Callable, tuple]) -> Any:
    fn, args = task
    return fn(_PROBLEM, *args)


SLOTS = 256
"""Tasks of one :meth:`Pool.imap` whose share done is shown while they run (slot ``i % SLOTS``
of a shared array; the next of a slot clears it when it starts)."""
POLL_S = 0.5
"""How often :meth:`Pool.imap` looks at the running tasks' shares while it waits."""
_SHARES = None
"""The shared array of the pool this process was forked for (``multiprocessing.RawArray``)."""
_SLOT: int | None = None
"""The slot of the task this process runs (None: its progress is not shown)."""
_HERE: Callable[[float], None] | None = None
"""Where :func:`task_progress` goes when the pool runs a task in the calling process."""


def task_progress(share: float) -> None:
    """From inside a long task of :meth:`Pool.imap`: the share of it done so far (0 to 1),
    which the caller's ``running`` callback sees while it waits. Does nothing elsewhere."""
    share = min(max(float(share), 0.0), 1.0)
    if _HERE is not None:
        _HERE(share)
    elif _SHARES is not None and _SLOT is not None:
        _SHARES[_SLOT] = share


def _every(seconds: float, fn: Callable[[float], None]) -> Callable[[float], None]:
    """``fn``, called at most once every ``seconds`` (the in-process path of
    :meth:`Pool.imap` reports as often as the workers' path: a task in this process reported
    every SLSQP iteration, 60 records a second)."""
    last = -math.inf

    def call(share: float) -> None:
        nonlocal last
        now = time.monotonic()
        if now - last >= seconds:
            last = now
            fn(share)

    return call


def _call_in_slot(slot: int, task: tuple[Callable, tuple]) -> Any:
    global _SLOT
    _SHARES[slot] = 0.0
    _SLOT = slot
    try:
        return _call(task)
    finally:
        _SLOT = None


class Pool:
    """``workers`` forked processes, each holding the problem.

    Built on :class:`concurrent.futures.ProcessPoolExecutor`, which notices a worker that dies
    (for example when a whole process group is sent SIGTERM) instead of waiting on it forever.
    """

    def __init__(self, problem: Problem, workers: int | None = None):
        self.problem = problem
        self.workers = default_workers() if workers is None else max(1, workers)
        if self.workers > 1:
            warm_kernels(problem)
        global _SHARES
        self._shares = _SHARES = mp.RawArray("d", SLOTS)     # before the workers fork
        self._pool = fork_pool(self.workers, _init, (problem,)) if self.workers > 1 else None
        self._evaluators = _Evaluators(problem, self.workers - 1) if self.workers > 1 else None
        self._balance = _Balance(self.workers)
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
        if self._evaluators is None or len(X) < max(8, self.workers):
            # a few rows, or fewer than the processes (each takes at least one): here
            return self.problem.evaluate(X)
        here = self._balance.rows_here(len(X))
        chunks = [X[:here]] + np.array_split(X[here:], self.workers - 1)
        try:
            t0 = time.perf_counter()
            for k, c in enumerate(chunks[1:]):
                self._evaluators.send(k, c)
            parts = [_evaluate(chunks[0])]
            t1 = time.perf_counter()
            done = [self._evaluators.receive(k) for k in range(len(chunks) - 1)]
            t2 = time.perf_counter()
        except BaseException:
            # a result may still be on its way: these pipes are not to be trusted again, and
            # what follows (if anything) is evaluated here
            self._evaluators.close()
            self._evaluators = None
            raise
        slowest = max(range(len(done)), key=lambda k: done[k][1][1])
        self._balance.measured(t0, here, t1, len(chunks[1 + slowest]), *done[slowest][1], t2)
        parts += [d[0] for d in done]
        F, U, E = (np.concatenate([p[i] for p in parts]) for i in range(3))
        return self.problem.evaluation(F, U, E)

    def map(self, fn: Callable, arg_list: Sequence[tuple]) -> list:
        """``[fn(problem, *args) for args in arg_list]``, in order, across the processes."""
        tasks = [(fn, tuple(args)) for args in arg_list]
        if self._pool is None or len(tasks) < 2:
            return [fn(self.problem, *args) for fn, args in tasks]
        return list(self._pool.map(_call, tasks))

    def imap(self, fn: Callable, arg_list: Sequence[tuple],
             running: Callable[[float], None] | None = None):
        """Like :meth:`map`, yielding each result as soon as it (and those before it) are
        done, so that a caller can report progress.

        ``running(shares)``, if given, is called while a result is awaited (every
        :data:`POLL_S`) with the sum of the shares done of the tasks not yet yielded, as they
        report them (:func:`task_progress`): a long task moves the caller's bar before it
        ends."""
        global _HERE
        tasks = [(fn, tuple(args)) for args in arg_list]
        if self._pool is None or len(tasks) < 2:
            here = _every(POLL_S, running) if running is not None else None
            for fn_, args in tasks:          # in this process: this pool's own problem
                _HERE = here
                try:
                    result = fn_(self.problem, *args)
                finally:
                    _HERE = None
                yield result
            return
        from concurrent.futures import TimeoutError as Waited

        self._shares[:] = [0.0] * SLOTS
        futures = [self._pool.submit(_call_in_slot, i % SLOTS, t) for i, t in enumerate(tasks)]
        for i, f in enumerate(futures):
            while running is not None:
                try:
                    f.result(timeout=POLL_S)
                    break
                except Waited:
                    running(sum(1.0 if g.done() else self._shares[j % SLOTS]
                                for j, g in enumerate(futures[i:], start=i) if g.running()
                                or g.done()))
            yield f.result()

    def close(self) -> None:
        if self._limits is not None:
            self._limits.restore_original_limits()
            self._limits = None
        if self._evaluators is not None:
            evaluators, self._evaluators = self._evaluators, None
            evaluators.close()
        if self._pool is not None:
            pool, self._pool = self._pool, None
            stop_pool(pool)

    def __enter__(self) -> "Pool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
