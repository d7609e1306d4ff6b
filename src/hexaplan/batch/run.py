"""Many planning tasks on a Dask cluster, each written as it finishes.

:func:`plan_batch` plans every task of a batch (a start and a goal on one machine, see
:mod:`hexaplan.batch.tasks`) as one Dask task, on a :class:`distributed.LocalCluster` of its
own (worker processes with one thread each, BLAS pinned to one thread) or on an existing
cluster (``scheduler``). Each Dask task runs :func:`run_task`: the same
:func:`~hexaplan.optimize.run.plan` as ``hexaplan plan``, in the worker's own process
(``workers=1``, so that no second level of processes is stacked on the Dask workers), and
writes the task's run folder ``OUT/ID/`` with :func:`~hexaplan.output.write_run` (the data
files and the manifest; no report figures, which ``hexaplan report OUT/ID`` draws afterwards).
The front of a task is the front of ``hexaplan plan`` of the same config, start, goal and seed,
byte for byte.

The client keeps ``OUT/batch.csv``, one row per finished task in the task file's order,
rewritten atomically after every finished task (once for the tasks that finish
within the same 0.2 s):

``id, status, time_s, energy_J, max_jerk_mm_s3, front_size, binding, wall_s, reason,
task_digest``

* ``status``: ``ok`` (a certified front), ``refused`` (:func:`~hexaplan.task.validate_task`
  refused the task; ``reason`` is its one-line message; no run folder), ``nothing-feasible``
  (the run folder holds the empty front; ``reason`` names the limit the best candidates
  exceed), or ``error`` (the task failed for another reason: a bug, a worker that died
  three times running it, a run folder in use; ``reason`` says which; ``--resume`` redoes it);
* ``time_s``, ``energy_J``, ``max_jerk_mm_s3``: the extremes of the front (least time, least
  energy, least jerk, each over the whole front), then, when a task minimised an extra
  objective (``[objectives] extra``), a column of its least value named as the objective
  (``max_force_N``; empty for the tasks without it); ``front_size``;
* ``binding``: the limit that binds the fastest motion (utilisation >= 0.98), empty if none;
* ``wall_s``: the task's wall time on its worker (planning and writing);
* ``task_digest``: the first 16 hex digits of the task's resolved config digest (machine,
  limits, start, goal, optimiser settings and seed): how ``--resume`` knows that a row or a
  folder belongs to the same task.

A task that fails does not stop the others. A worker that dies (killed, out of memory) loses
no task: the scheduler gives its tasks to another worker (the nanny of a LocalCluster starts a
new worker process), up to Dask's ``distributed.scheduler.allowed-failures`` (3) deaths per
task. SIGINT or SIGTERM stops the batch cleanly: pending tasks are cancelled, the cluster is
closed, ``batch.csv`` keeps every finished task and :class:`BatchInterrupted` is raised.

Resume: with ``resume=True`` a task is skipped, and nothing of it rewritten, when its run
folder is complete (:func:`~hexaplan.rundir.check_complete`) and was planned for the same
resolved config, or when its ``batch.csv`` row says ``refused`` or ``nothing-feasible`` with
the same ``task_digest`` (a refused task is checked again, without planning, and its row
takes the reason it has now: the task file's name and line may have changed). Everything else
is planned again, and loses the run an earlier batch left in its folder as the batch starts: a task whose folder holds its checkpoint (each
task's plan checkpoints into its folder, as ``hexaplan plan --out`` does: an interrupted
task, or one whose worker died) continues from it, which gives the front of an uninterrupted
plan; the others start afresh. A batch that is not resumed starts every task afresh.

The run folders are written by the workers and ``batch.csv`` by the client: on a cluster of
several machines ``OUT`` must be on a file system that all of them see at the same path.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import math
import multiprocessing.process as mp_process
import os
import re
import socket
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from ..config import Config, config_dict, config_digest
from ..errors import UserError, option
from ..io import atomic_write, read_json
from ..objectives import extra_objectives as _extra_objectives
from ..rundir import RunLock, check_complete
from ..text import printable
from .tasks import BatchTask, check_id, read_tasks, task_config

__all__ = ["BatchResult", "BatchInterrupted", "plan_batch", "run_task", "summary_row",
           "read_batch_csv", "batch_csv_text", "task_digest", "BATCH_COLUMNS", "STATUSES",
           "BLAS_ENV", "BATCH_CSV", "TASK_RETRIES"]

BATCH_CSV = "batch.csv"
BATCH_COLUMNS = ("id", "status", "time_s", "energy_J", "max_jerk_mm_s3", "front_size",
                 "binding", "wall_s", "reason", "task_digest")
STATUSES = ("ok", "refused", "nothing-feasible", "error")
BLAS_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
            "NUMBA_NUM_THREADS": "1"}
"""Environment of a LocalCluster's worker processes: one BLAS (and numba) thread each."""
TASK_RETRIES = 1
"""Dask retries of a task that raised (a worker's death is handled by the scheduler apart)."""
POLL_S = 0.2
"""How often the client looks for finished tasks (it sleeps in between, so that a signal is
taken at once)."""


class BatchInterrupted(Exception):
    """The batch was stopped (SIGINT/SIGTERM); ``batch.csv`` holds the finished tasks."""

    def __init__(self, done: int, total: int, path: Path | None):
        super().__init__(done, total, path)
        self.done = done
        self.total = total
        self.path = path


@dataclass(frozen=True)
class BatchResult:
    """What a batch did: one row per task (the ``batch.csv`` row, with typed values)."""

    out_dir: Path
    tasks: tuple[BatchTask, ...]
    rows: tuple[dict, ...]
    """In task order. Rows of tasks planned by this call also hold ``worker``: ``{"host",
    "pid", "peak_rss_mb", "cpu_s", "resumed_from"}`` of the process that ran it (absent when
    the task failed on the worker; ``resumed_from``: the checkpoint's generation the task
    continued from, None when it started afresh)."""
    ran: tuple[str, ...]
    """Ids planned by this call."""
    skipped: tuple[str, ...]
    """Ids kept from an earlier batch (``resume``)."""
    wall_s: float
    workers: int
    """Workers the cluster had when the batch started."""
    overhead: dict = field(default_factory=dict)
    """``{"cluster_start_s": ..., "tasks_wall_s": ...}``: time to start (or reach) the
    cluster and the sum of the tasks' own wall times."""

    @property
    def path(self) -> Path:
        """``OUT/batch.csv``."""
        return self.out_dir / BATCH_CSV

    def counts(self) -> dict[str, int]:
        """``{status: number of tasks}`` for the statuses that occur."""
        out: dict[str, int] = {}
        for row in self.rows:
            out[row["status"]] = out.get(row["status"], 0) + 1
        return out

    def row(self, task_id: str) -> dict:
        """The row of one task."""
        for r in self.rows:
            if r["id"] == task_id:
                return r
        raise KeyError(task_id)


# ---------------------------------------------------------------------------------------------
# rows


def task_digest(config: Config) -> str:
    """First 16 hex digits of the resolved task config's digest."""
    return config_digest(config)[:16]


def _one_line(text: str, limit: int = 400) -> str:
    text = printable(" ".join(str(text).split()))
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _empty_row(task_id: str, status: str, reason: str = "") -> dict:
    return {"id": task_id, "status": status, "time_s": None, "energy_J": None,
            "max_jerk_mm_s3": None, "front_size": None, "binding": "", "wall_s": None,
            "reason": _one_line(reason), "task_digest": ""}


def summary_row(task_id: str, info: dict) -> dict:
    """The ``batch.csv`` row of a run folder's summary (``write_run``'s return value or
    ``summary.json``): ``ok`` with the extremes of the front, or ``nothing-feasible``."""
    size = int(info.get("front_size", 0))
    if size == 0:
        from ..output import nothing_found

        row = _empty_row(task_id, "nothing-feasible", nothing_found(info))
        row["front_size"] = 0
        return row
    ext = info["extremes"]
    row = _empty_row(task_id, "ok")
    row.update(time_s=float(ext["min_time"]["time_s"]),
               energy_J=float(ext["min_energy"]["energy_J"]),
               max_jerk_mm_s3=float(ext["min_jerk"]["max_jerk_mm_s3"]),
               front_size=size, binding=ext["min_time"].get("binding") or "")
    for o in _extra_objectives():
        if o.name in (ext.get(o.extreme) or {}):
            row[o.name] = float(ext[o.extreme][o.name])
    return row


def _columns(rows: list[dict]) -> tuple[str, ...]:
    """:data:`BATCH_COLUMNS`, with a column after the jerk for each extra objective that some
    row has."""
    extra = tuple(o.name for o in _extra_objectives() if any(o.name in r for r in rows))
    k = BATCH_COLUMNS.index("max_jerk_mm_s3") + 1
    return BATCH_COLUMNS[:k] + extra + BATCH_COLUMNS[k:]


def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if not math.isfinite(value) else format(value, ".10g")
    return str(value)


def batch_csv_text(rows: Iterable[dict]) -> str:
    """``batch.csv`` text of ``rows`` (in the order given)."""
    rows = list(rows)
    columns = _columns(rows)
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(columns)
    for row in rows:
        out.writerow([_fmt(row.get(c)) for c in columns])
    return buf.getvalue()


def _parse_row(raw: dict) -> dict:
    def number(key, kind=float):
        text = (raw.get(key) or "").strip()
        if text == "":
            return None
        value = kind(text)
        if kind is float and not math.isfinite(value):
            raise ValueError(key)
        return value

    row = {"id": raw["id"], "status": raw["status"], "binding": raw.get("binding") or "",
           "reason": raw.get("reason") or "", "task_digest": raw.get("task_digest") or ""}
    for key in ("time_s", "energy_J", "max_jerk_mm_s3", "wall_s"):
        row[key] = number(key)
    for o in _extra_objectives():
        if number(o.name) is not None:
            row[o.name] = number(o.name)
    row["front_size"] = number("front_size", int)
    if row["status"] not in STATUSES:
        raise ValueError("status")
    return row


def read_batch_csv(path: str | Path, note: Callable[[str], None] | None = None) -> dict[str, dict]:
    """``{id: row}`` of a ``batch.csv``; {} when there is none. A damaged file (or row) is
    passed over with a ``note``: resuming then relies on the run folders alone."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return {}
    except (OSError, UnicodeDecodeError) as exc:
        if note:
            note(f"{path}: cannot read ({exc}); resuming from the run folders alone")
        return {}
    out: dict[str, dict] = {}
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""))
        if reader.fieldnames is None or not {"id", "status"} <= set(reader.fieldnames):
            raise ValueError("header")
        for raw in reader:
            try:
                row = _parse_row(raw)
            except (KeyError, ValueError, TypeError):
                if note:
                    note(f"{path}: line {reader.line_num} is damaged; that task is judged by "
                         "its run folder alone")
                continue
            out[row["id"]] = row
    except (csv.Error, ValueError):
        if note:
            note(f"{path}: not a batch.csv; resuming from the run folders alone")
        return {}
    return out


# ---------------------------------------------------------------------------------------------
# the task, on a worker


_PLAN_LOCK = threading.Lock()
"""One plan at a time in a process: :class:`~hexaplan.optimize.parallel.Pool` keeps the problem
in a module global and pins BLAS process-wide, so two plans in two threads of one Dask worker
would disturb each other. On a worker with several threads the tasks therefore take turns
(give workers one thread each: ``dask worker --nthreads 1``)."""


def _peak_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _plan_into(config: Config, folder: Path) -> tuple:
    """``plan()`` of a task with its checkpoint in ``folder``: ``(result, resumed_from)``.

    With a checkpoint of this task in the folder (a batch resumed after an interruption, or
    a worker that died under the task), the plan continues from it (``resumed_from``: its
    generation), which gives the front of an uninterrupted plan; a checkpoint that does not
    fit (another config or seed, fewer generations asked than it holds, damaged) is not
    used: the task is planned from the start (``resumed_from`` None), and its checkpoints
    replace that one."""
    from ..optimize import checkpoint
    from ..optimize.run import plan

    if (folder / checkpoint.FILENAME).is_file():
        first: list[int] = []            # the first record a resumed plan reports is the last kept

        def progress(record: dict) -> None:
            if not first and "stage" not in record:
                first.append(int(record["generation"]))
        try:
            return plan(config, folder, resume=True, progress=progress, workers=1), first[0]
        except UserError:
            pass                                   # not this task's: planned afresh
    return plan(config, folder, workers=1), None


def run_task(config: Config, task_id: str, out_dir: str) -> dict:
    """Plan one task and write its run folder ``out_dir/task_id`` (runs on a Dask worker).

    The plan checkpoints into the folder as ``hexaplan plan --out`` does, and continues from
    a checkpoint of the same task found there (:func:`_plan_into`; a batch that is not
    resumed removes its tasks' earlier checkpoints before any starts:
    :func:`_clear_earlier_runs`).

    Returns
    -------
    dict
        Its ``batch.csv`` row (without ``task_digest``) and ``worker``: host, pid, the
        process's peak RSS (MB), the task's CPU time (s, its own thread) and
        ``resumed_from``, the checkpoint's generation the search continued from (None: it
        started afresh).
        A refusal of :func:`~hexaplan.task.validate_task` is the row ``refused``; any other
        :class:`UserError` (the folder in use, a disk that is full) the row ``error``. Other
        exceptions propagate (Dask retries the task, then the client records ``error``).
    """
    from ..output import write_run

    t0, cpu0 = time.perf_counter(), time.thread_time()
    folder = Path(out_dir) / task_id
    worker = {"host": socket.gethostname(), "pid": os.getpid(), "resumed_from": None}
    refusal = _refusal(config)
    if refusal is not None:
        row = _empty_row(task_id, "refused", refusal)
        _drop_earlier_run(folder)
    else:
        try:
            with _PLAN_LOCK, RunLock(folder, what=f"hexaplan batch (task {task_id})",
                                     notice=lambda text: None):
                result, worker["resumed_from"] = _plan_into(config, folder)
                info = write_run(result, folder, workers=1)
            row = summary_row(task_id, info)
        except UserError as exc:
            row = _empty_row(task_id, "error", str(exc))
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    row["worker"] = worker | {"peak_rss_mb": _peak_rss_mb(),
                              "cpu_s": round(time.thread_time() - cpu0, 3)}
    return row


def _clear_folder(folder: Path, checkpoint: bool) -> None:
    """Clear the run an earlier batch left in a task's ``folder`` under its lock
    (:func:`~hexaplan.rundir.clear_run`) and, with ``checkpoint``, its checkpoint; a
    :class:`UserError` when the folder is in use or cannot be cleared."""
    from ..optimize.checkpoint import FILENAME
    from ..rundir import clear_run

    with RunLock(folder, what="hexaplan batch", notice=lambda text: None):
        clear_run(folder)
        try:
            if checkpoint:
                (folder / FILENAME).unlink(missing_ok=True)
        except OSError as exc:
            raise UserError(f"{folder / FILENAME}: cannot remove the earlier batch's "
                            f"checkpoint: {exc.strerror or exc}") from None


def _drop_earlier_run(folder: Path) -> None:
    """Remove the run an earlier batch wrote for a task that is refused now (its goal edited
    out of reach, say): left in place, ``select`` chose a motion for a task ``batch.csv``
    calls impossible. Files of other names stay; the folder goes when nothing is left."""
    if not folder.is_dir():
        return
    try:
        _clear_folder(folder, checkpoint=True)
    except (UserError, OSError):
        return                               # in use elsewhere, or not ours to clear: kept
    with contextlib.suppress(OSError):
        folder.rmdir()                       # only if empty


def _clear_earlier_runs(out: Path, tasks: list[BatchTask], resume: bool) -> None:
    """Before any task runs, each task about to be planned loses the run an earlier batch
    left in its folder (its outputs and manifest; :func:`~hexaplan.rundir.clear_run`): left
    complete, an interruption counted it as this batch's (a batch that was not resumed then
    said "3 of 3" with two tasks half-searched and one not started) and ``select`` chose from
    it (a task whose goal was edited kept the old goal's front). A batch that is not resumed
    starts every task afresh: its checkpoint goes too; a resumed one keeps it, to continue
    from (a task then continues only from one of this batch's own, if its worker dies)."""
    for t in tasks:
        if (out / t.id).is_dir():
            _clear_folder(out / t.id, checkpoint=not resume)


# ---------------------------------------------------------------------------------------------
# the client


def _note(text: str) -> None:
    print(f"hexaplan: note: {printable(text)}", file=sys.stderr)


def _same_config(summary: dict, config: Config) -> bool:
    recorded = summary.get("config") if isinstance(summary, dict) else None
    return recorded == json.loads(json.dumps(config_dict(config)))


def _complete_folder(folder: Path, config: Config) -> dict | None:
    """The summary of a complete run folder planned for ``config``, else None."""
    if not folder.is_dir():
        return None
    try:
        check_complete(folder)
        summary = read_json(folder / "summary.json")
    except UserError:
        return None
    return summary if _same_config(summary, config) else None


def _ids(ids: list[str], shown: int = 5) -> str:
    """``"task g0002"``, ``"tasks g0002, g0005"``, ``"12 tasks (g0001, ... and 7 more)"``."""
    head = ", ".join(printable(i) for i in ids[:shown])
    if len(ids) == 1:
        return f"task {head}"
    if len(ids) <= shown:
        return f"tasks {head}"
    return f"{len(ids)} tasks ({head} and {len(ids) - shown} more)"


def _kept_rows(out: Path, tasks: list[BatchTask], configs: dict, digests: dict,
               note: Callable[[str], None]) -> dict[str, dict]:
    """Rows of the tasks an earlier batch completed (see the module docstring); ``note`` is
    told which tasks changed since that batch and which it had that the task list no longer
    has (a resumed batch plans the first again and drops the second from batch.csv: a user
    who edited a task file sees what the edit does). A task without a row is not named: it
    may be new or one that the earlier batch did not finish."""
    old = read_batch_csv(out / BATCH_CSV, note)
    if old:
        ids = {t.id for t in tasks}
        changed = [t.id for t in tasks if t.id in old and old[t.id]["task_digest"] != digests[t.id]]
        gone = [i for i in old if i not in ids]
        if changed:
            note(f"{_ids(changed)} changed since the earlier batch (goal, start, seed, config or "
                 "optimiser options): planned again")
        if gone:
            kept_as = ("their folders are left as they were" if len(gone) > 1
                       else "its folder is left as it was")
            note(f"{_ids(gone)} of the earlier batch.csv not among the tasks now: left out of "
                 f"batch.csv; {kept_as}")
    kept: dict[str, dict] = {}
    for t in tasks:
        prev = old.get(t.id)
        same = prev is not None and prev["task_digest"] == digests[t.id]
        summary = _complete_folder(out / t.id, configs[t.id])
        if summary is not None:
            row = summary_row(t.id, summary)
            if same and prev["status"] == row["status"]:
                row = prev                       # its own wall time and reason
            else:
                row["wall_s"] = (summary.get("timings_s") or {}).get("total")
            kept[t.id] = row | {"task_digest": digests[t.id]}
        elif same and prev["status"] == "nothing-feasible":
            kept[t.id] = prev
        elif same and prev["status"] == "refused":
            # the same task, refused again here (no planning): its reason names the task file
            # and line it has now (a resumed batch kept "first.csv line 4" of another file)
            reason = _refusal(configs[t.id])
            if reason is not None:
                kept[t.id] = prev | {"reason": reason}
    return kept


def _refusal(config) -> str | None:
    """:func:`~hexaplan.task.validate_task`'s one-line refusal of a task's config, or None."""
    from ..mechanism import build_mechanism
    from ..task import validate_task

    try:
        validate_task(config, build_mechanism(config))
    except UserError as exc:
        return str(exc)
    return None


_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ws|wss|ucx)://)?(?:\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+):(\d{1,5})/?$")
"""A Dask scheduler address: ``[PROTOCOL://]HOST:PORT`` (an IPv6 host in brackets)."""


def check_scheduler(scheduler: str) -> None:
    """Refuse (one-line :class:`UserError`) a ``--scheduler`` that is not an address, before
    any folder is made: Dask would try to reach it for 20 s and then fail while closing."""
    match = _ADDRESS.match(scheduler) if isinstance(scheduler, str) else None
    if match is None or not 0 < int(match.group(1)) < 65536:
        raise UserError(f"{_scheduler(scheduler)}: not a Dask scheduler address; "
                        "give PROTOCOL://HOST:PORT, such as tcp://10.0.0.5:8786")


def _scheduler(scheduler) -> str:
    """The scheduler as the user gave it: ``--scheduler ADDRESS`` or ``scheduler='ADDRESS'``."""
    text = printable(str(scheduler))
    return option(f"--scheduler {text}", f"scheduler={text!r}")


CONNECT_S = 20.0
"""Seconds a Dask scheduler has to answer a connection."""


def connect(scheduler: str):
    """A distributed Client on the scheduler at ``scheduler``, or a one-line
    :class:`UserError` when none answers there within :data:`CONNECT_S`.

    The attempt runs in a thread of its own and is abandoned at the deadline: Dask's own
    timeout does not end a connection to a port that accepts it but speaks another protocol
    (a web server's: a trial's batch waited there for minutes, then printed a traceback)."""
    import threading

    from distributed import Client

    box: dict = {}

    def attempt() -> None:
        try:
            box["client"] = Client(scheduler, timeout=f"{CONNECT_S:g}s", set_as_default=False)
        except BaseException as exc:            # said below, in the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=attempt, name="hexaplan-connect", daemon=True)
    thread.start()
    deadline = 1.25 * CONNECT_S                     # Dask's own timeout, and some grace
    thread.join(deadline)
    if "client" in box:
        return box["client"]
    exc = box.get("error")
    if exc is None:
        raise UserError(f"{_scheduler(scheduler)}: no Dask scheduler answered there within "
                        f"{deadline:g} s (something accepts connections at that address, "
                        "but does not speak Dask's protocol)")
    if isinstance(exc, (OSError, TimeoutError)):
        raise UserError(f"{_scheduler(scheduler)}: cannot reach a Dask scheduler there "
                        f"({type(exc).__name__}: {_one_line(exc, 160)})") from None
    # a reply Dask could not read (a proxy's: a trial's was read as a 3 EiB frame)
    raise UserError(f"{_scheduler(scheduler)}: what answered there is not a Dask scheduler "
                    f"({type(exc).__name__}: {_one_line(exc, 120)})") from None


WORKER_LOG = "dask-workers.log"
"""Where a local cluster's worker processes write their standard error, in the batch folder."""


@contextlib.contextmanager
def _stderr_to(path: Path | None):
    """This process's standard error (file descriptor 2) sent to ``path`` (appended) meanwhile,
    and so the standard error of the processes started meanwhile, for their whole life: a
    local cluster's workers. A terminal's Ctrl-C goes to the whole process group, and a worker
    that took it while Python or Dask was still importing printed its traceback over the
    batch's one-line interruption (this process takes the interruption and closes them). No
    file, or one that cannot be opened: nothing changes."""
    fd = None
    if path is not None:
        with contextlib.suppress(OSError):
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    if fd is None:
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        os.dup2(fd, 2)
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)
        os.close(fd)


LOCAL_PER_CORE = 4
"""Most local-cluster workers per core this process may run on."""
WORKER_BYTES = 400 * 2**20
"""Memory a local worker may take (numpy, scipy, numba, a problem): the local cluster's
workers fit in the machine's memory (a trial's 1000 workers on 2 cores ran it out)."""


def _machine() -> tuple[int, int]:
    """Cores this process may run on, and the machine's memory (bytes)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        cores = os.cpu_count() or 1
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        memory = 2**40
    return cores, memory


def max_local_workers(machine: tuple[int, int] | None = None) -> int:
    """The most workers a local cluster of this machine (``(cores, memory)``, default
    :func:`_machine`) takes: :data:`LOCAL_PER_CORE` a core, within its memory
    (:data:`WORKER_BYTES` each), at least one."""
    cores, memory = machine or _machine()
    return max(1, min(LOCAL_PER_CORE * cores, memory // WORKER_BYTES))


def check_batch_folder(out: Path) -> None:
    """Refuse (one-line :class:`UserError`) a batch folder that is a file, or a plan's run
    folder (its files and the batch's task folders would be mixed)."""
    from ..errors import option

    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: the batch folder must be a folder, and this is a file")
    if (out / "summary.json").is_file() and not (out / BATCH_CSV).is_file():
        raise UserError(f"{out}: is the run folder of a plan, not a batch folder; give another "
                        f"{option('--out', 'out_dir=')}")


def check_local_workers(workers: int) -> None:
    """Refuse (one-line :class:`UserError`) more local-cluster workers than
    :func:`max_local_workers`."""
    from ..errors import option

    cores, memory = _machine()
    most = max_local_workers((cores, memory))
    if workers > most:
        plural = "s" if cores != 1 else ""
        raise UserError(f"{option('--workers', 'workers=')} {workers}: a local cluster on this "
                        f"machine ({cores} core{plural}, {memory / 2**30:.3g} GiB) takes at most "
                        f"{most} workers (each a process of about {WORKER_BYTES / 2**20:.0f} MB; "
                        f"more than {LOCAL_PER_CORE} a core only share the cores); for more, "
                        f"start a Dask cluster and give its {option('--scheduler', 'scheduler=')}")


@contextlib.contextmanager
def _client(scheduler: str | None, workers: int, log: Path | None = None):
    """A distributed Client: on the cluster at ``scheduler``, or on a LocalCluster of
    ``workers`` processes made (and closed) here, whose standard error goes to ``log``
    (:func:`_stderr_to`)."""
    from distributed import Client, LocalCluster

    if scheduler:
        client = connect(scheduler)
        try:
            yield client
        finally:
            with contextlib.suppress(Exception):
                client.close(timeout=10)
        return
    from .worker import QUIET_LOGGERS

    levels = {name: logging.getLogger(name).level for name in QUIET_LOGGERS}
    for name in QUIET_LOGGERS:            # the scheduler and nannies live in this process
        logging.getLogger(name).setLevel(logging.CRITICAL)
    try:
        deferred = _SignalsDeferred()
        try:
            with _stderr_to(log):
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, host="127.0.0.1", dashboard_address=":0",
                                       silence_logs=logging.CRITICAL, env=dict(BLAS_ENV),
                                       preload=["hexaplan.batch.worker"])
        except BaseException as exc:
            deferred.deliver()
            if not isinstance(exc, RuntimeError):
                raise
            main = sys.modules.get("__main__")
            hint = (f"; a script that calls plan_batch() must call it under "
                    f"'if __name__ == \"__main__\":' (Dask starts each worker by running "
                    f"{Path(main.__file__).name} again)"
                    if getattr(main, "__file__", None) and not hasattr(sys, "ps1") else "")
            raise UserError(f"the local Dask cluster's workers did not start "
                            f"({_one_line(exc, 160)}){hint}") from None
        try:
            deferred.deliver()             # a signal during the start is taken here, closing it
            client = Client(cluster, set_as_default=False)
            try:
                yield client
            finally:
                with contextlib.suppress(Exception):
                    client.close(timeout=10)
        finally:
            with contextlib.suppress(Exception):
                cluster.close(timeout=15)
    finally:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)


class _SignalsDeferred:
    """SIGINT and SIGTERM held while a LocalCluster starts, then delivered (:meth:`deliver`).

    Taken halfway through the start (Ctrl-C or SIGTERM in the first second of a batch), the
    interruption left a half-made cluster that Python's exit hook failed to close, with a
    traceback. Here both signals are noted instead of handled (in the main thread, where
    Python runs its handlers); :meth:`deliver` puts the handlers back and sends again the
    first that came, once the cluster is whole and its closing is in place."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self):
        import signal
        import threading

        self._came: list[int] = []
        self._handlers: dict = {}
        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                signum = getattr(signal, name)
                self._handlers[signum] = signal.signal(
                    signum, lambda got, frame: self._came.append(got))

    def deliver(self) -> None:
        """Put the signal handling back as it was, then send again the first signal that came
        (its handler then interrupts here, as it would have during the start)."""
        import signal

        for signum, handler in self._handlers.items():
            signal.signal(signum, handler)
        self._handlers = {}
        came, self._came = self._came, []
        if came:
            signal.raise_signal(came[0])


def _failure_row(task_id: str, future) -> dict:
    from distributed import KilledWorker

    if future.status == "cancelled":
        return _empty_row(task_id, "error", "the task was cancelled")
    try:
        exc = future.exception(timeout=10)
    except Exception as lost:                          # pragma: no cover - a lost future
        exc = lost
    if exc is None:                                     # pragma: no cover
        return _empty_row(task_id, "error", f"the task ended as {future.status!r}")
    if isinstance(exc, KilledWorker):
        return _empty_row(task_id, "error", "its worker died each time it ran it (KilledWorker: "
                          "out of memory, or killed); see the Dask worker logs")
    where = ""
    try:
        tb = future.traceback(timeout=10)
    except Exception:                                   # pragma: no cover
        tb = None
    if tb is not None:
        import traceback

        frames = traceback.extract_tb(tb)
        if frames:
            where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})"
    return _empty_row(task_id, "error", f"{type(exc).__name__}: {exc}{where}")


def _check_tasks(tasks: list[BatchTask]) -> None:
    seen: dict[str, str] = {}
    for t in tasks:
        check_id(t.id, "tasks")
        if t.id.lower() in seen:
            raise UserError(f"tasks: duplicate id {t.id!r} (ids may not differ only in case)")
        seen[t.id.lower()] = t.id


def plan_batch(config: Config, tasks: list[BatchTask] | str | Path, out_dir: str | Path,
               scheduler: str | None = None, workers: int = 2, resume: bool = False,
               progress: Callable[[dict], None] | None = None, *, lock: bool = True,
               note: Callable[[str], None] = _note) -> BatchResult:
    """Plan every task on a Dask cluster; write ``OUT/ID/`` and ``OUT/batch.csv``.

    Parameters
    ----------
    config : Config
        The machine, limits, trajectory and optimiser settings of every task; each task
        replaces its start and goal (home stays the config's) and, if it has one, its seed.
    tasks : list of BatchTask, or a path
        The tasks (a path is read with :func:`~hexaplan.batch.tasks.read_tasks`).
    out_dir : path
        Batch folder.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); None: a LocalCluster of
        ``workers`` processes on this machine.
    workers : int
        Worker processes of the LocalCluster (one thread each).
    resume : bool
        Skip the tasks an earlier batch into ``out_dir`` completed, and continue those it
        left halfway from their checkpoints (module docstring). False: every task starts
        afresh (earlier checkpoints in the tasks' folders are removed).
    progress : callable, optional
        Called with ``{"event": "start", "done", "total", "skipped", "workers"}`` once the
        cluster is up and ``{"event": "task", "done", "total", "row"}`` after each task.
    lock : bool
        Hold ``out_dir``'s run lock (False: the caller holds it).
    note : callable
        Where notices go (default: stderr).

    Returns
    -------
    BatchResult

    Raises
    ------
    UserError
        Bad tasks, an unusable folder or an unreachable scheduler, before any task runs; a
        local cluster whose workers do not start (a script must call this under
        ``if __name__ == "__main__":``, as Dask starts each worker by running it again).
    BatchInterrupted
        On SIGINT/SIGTERM; ``batch.csv`` holds the tasks that finished.
    """
    from ..signals import interruptible

    if scheduler is None and getattr(mp_process.current_process(), "_inheriting", False):
        # a Dask worker of this very batch, starting: Python's spawn runs the calling script
        # again, and one without a __main__ guard calls plan_batch() here; the worker ends
        # quietly and the batch's own process says why, once
        raise SystemExit(2)
    t_start = time.perf_counter()
    out = Path(out_dir)
    if not isinstance(tasks, (list, tuple)):
        tasks = read_tasks(tasks)
    tasks = list(tasks)
    if not tasks:
        raise UserError("tasks: there are no tasks")
    _check_tasks(tasks)
    check_batch_folder(out)
    if scheduler is None and workers < 1:
        raise UserError(f"workers must be at least 1, got {workers}")
    if scheduler is None:
        check_local_workers(workers)
    if scheduler is not None:
        check_scheduler(scheduler)
    configs = {t.id: task_config(config, t) for t in tasks}
    digests = {t_id: task_digest(c) for t_id, c in configs.items()}
    notify = progress or (lambda record: None)
    order = {t.id: k for k, t in enumerate(tasks)}

    with (RunLock(out, what="hexaplan batch", notice=note) if lock else contextlib.nullcontext()):
        rows = _kept_rows(out, tasks, configs, digests, note) if resume else {}
        skipped = tuple(t.id for t in tasks if t.id in rows)
        todo = [t for t in tasks if t.id not in rows]
        if scheduler is not None and todo:
            # reached before anything is written: an address where no scheduler answers
            # leaves nothing behind (the run connects again, at once); a finished batch
            # resumed connects to nothing
            probe = connect(scheduler)
            with contextlib.suppress(Exception):
                probe.close(timeout=10)
        _clear_earlier_runs(out, todo, resume)
        ran: list[str] = []
        told: set[str] = set()
        said = [len(rows)]                 # the tasks the progress has named (kept ones first)

        def tell(row: dict) -> None:
            notify({"event": "task", "done": said[0] + 1, "total": len(tasks), "row": row})
            said[0] += 1
            told.add(row["id"])

        def save() -> None:
            atomic_write(out / BATCH_CSV, batch_csv_text(
                sorted(rows.values(), key=lambda r: order[r["id"]])))

        def finish(finished: list[dict]) -> None:
            # one rewrite for all the tasks that finished since the last look (at most one
            # every POLL_S), so that a big cluster does not make the client a bottleneck
            for row in finished:
                row["task_digest"] = digests[row["id"]]
                rows[row["id"]] = row
                ran.append(row["id"])
            save()
            for row in finished:
                tell(row)

        save()
        n_workers = 0
        overhead = {"cluster_start_s": 0.0, "tasks_wall_s": 0.0}
        with interruptible(fresh=True):
            try:
                if not todo:
                    notify({"event": "start", "done": len(rows), "total": len(tasks),
                            "skipped": len(skipped), "workers": 0})
                else:
                    t_cluster = time.perf_counter()
                    with _client(scheduler, workers, log=out / WORKER_LOG) as client:
                        nthreads = client.nthreads()          # {worker address: threads}
                        n_workers = len(nthreads)
                        threads = sorted({int(n) for n in nthreads.values()})
                        if threads and threads[-1] > 1:
                            note(f"some Dask workers have {threads[-1]} threads; the tasks of one "
                                 "worker process take turns (start workers with --nthreads 1 "
                                 "and one process per core)")
                        overhead["cluster_start_s"] = time.perf_counter() - t_cluster
                        if n_workers == 0:
                            note(f"the Dask scheduler {scheduler} has no workers yet; the tasks "
                                 "wait for them")
                        notify({"event": "start", "done": len(rows), "total": len(tasks),
                                "skipped": len(skipped), "workers": n_workers})
                        _run_all(client, todo, configs, out, finish)
            except KeyboardInterrupt:
                # tasks whose folders a worker completed before the client collected them
                # count as finished, as --resume will find them
                found: dict[str, dict] = {}
                with contextlib.suppress(Exception):
                    found = _kept_rows(out, [t for t in todo if t.id not in rows], configs,
                                       digests, lambda text: None)
                rows.update(found)
                save()
                # said as finished, as the others were (and those saved just before the
                # signal but not yet named): the count the interruption gives is then the
                # tasks the progress named
                with contextlib.suppress(Exception):
                    for row in [rows[i] for i in ran if i not in told] + list(found.values()):
                        tell(row)
                for t in todo:                 # a task stopped before its first checkpoint
                    if t.id not in rows:
                        with contextlib.suppress(OSError):
                            (out / t.id).rmdir()       # only if empty: nothing else is touched
                raise BatchInterrupted(len(rows), len(tasks), out / BATCH_CSV) from None
    overhead["tasks_wall_s"] = sum(rows[i]["wall_s"] or 0.0 for i in ran)
    return BatchResult(out_dir=out, tasks=tuple(tasks),
                       rows=tuple(sorted(rows.values(), key=lambda r: order[r["id"]])),
                       ran=tuple(ran), skipped=skipped, wall_s=time.perf_counter() - t_start,
                       workers=n_workers, overhead=overhead)


def _run_all(client, todo: list[BatchTask], configs: dict, out: Path, finish) -> None:
    """Submit ``todo`` in order; hand the rows of the tasks found finished at each look to
    ``finish`` (a list, in task order)."""
    tag = uuid.uuid4().hex[:8]
    target = str(out.resolve())
    order = {t.id: k for k, t in enumerate(todo)}
    futures = {}
    try:
        for t in todo:
            f = client.submit(run_task, configs[t.id], t.id, target, key=f"hexaplan-{t.id}-{tag}",
                              retries=TASK_RETRIES, pure=False)
            futures[f] = t.id
        pending = dict(futures)
        while pending:
            ready = [f for f in pending if f.done()]
            if not ready:
                time.sleep(POLL_S)
                continue
            finished = []
            for f in sorted(ready, key=lambda f: order[pending[f]]):
                task_id = pending.pop(f)
                if f.status == "finished":
                    try:
                        row = f.result()
                    except Exception:                 # pragma: no cover - lost in transit
                        row = _failure_row(task_id, f)
                else:
                    row = _failure_row(task_id, f)
                f.release()
                finished.append(row)
            finish(finished)
    finally:
        remaining = [f for f in futures if not f.done()]
        if remaining:
            with contextlib.suppress(Exception):
                client.cancel(remaining)
