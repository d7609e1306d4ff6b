"""Progress of a batch: a bar that counts tasks (rich, on a terminal), or plain lines.

:class:`BatchProgress` is the ``progress`` callback of
:func:`hexaplan.batch.run.plan_batch`: ``{"event": "start", ...}`` once the cluster is up,
``{"event": "task", "row": ...}`` after each finished task. On a terminal one bar counts the
tasks, with the tally of statuses beside it; elsewhere (a log file, CI) one line per finished
task, or one line per twentieth of the batch when it has more than 100 tasks.
"""

from __future__ import annotations

import sys
import time

from ..text import printable, sig

__all__ = ["BatchProgress", "PLAIN_EVERY_TASK"]

PLAIN_EVERY_TASK = 100
"""Batches up to this size get a plain line for every task."""


class BatchProgress:
    """Callable progress sink for :func:`~hexaplan.batch.run.plan_batch`."""

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self._bar = None
        self._task = None
        self._counts: dict[str, int] = {}
        self._t0 = time.perf_counter()
        self._start_done = 0
        self._last = -1

    def __enter__(self) -> "BatchProgress":
        if self.enabled and self.stream.isatty():
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                                       TimeElapsedColumn, TimeRemainingColumn)

            self._bar = Progress(TextColumn("[bold]tasks"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[stats]}"), TimeElapsedColumn(),
                                 TextColumn("left"), TimeRemainingColumn(),
                                 console=Console(file=self.stream), transient=False)
            self._bar.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
            self._bar = None

    def _stats(self) -> str:
        return "  ".join(f"{k} {v}" for k, v in self._counts.items())

    def __call__(self, rec: dict) -> None:
        if not self.enabled:
            return
        done, total = int(rec.get("done", 0)), int(rec.get("total", 0))
        if rec.get("event") == "start":
            self._t0 = time.perf_counter()
            self._start_done = done
            if rec.get("skipped"):
                self._counts["kept"] = int(rec["skipped"])
            if self._bar is not None:
                self._task = self._bar.add_task("tasks", total=max(total, 1), completed=done,
                                                stats=self._stats())
            else:
                workers = rec.get("workers", 0)
                kept = f", {rec['skipped']} already complete" if rec.get("skipped") else ""
                on = f" on {workers} Dask worker{'s' if workers != 1 else ''}" if workers else ""
                print(f"batch: {total} task{'s' if total != 1 else ''}{kept}{on}",
                      file=self.stream, flush=True)
            return
        row = rec.get("row") or {}
        status = row.get("status", "?")
        self._counts[status] = self._counts.get(status, 0) + 1
        if self._bar is not None:
            if self._task is not None:
                self._bar.update(self._task, completed=done, stats=self._stats())
            return
        step = 1 if total <= PLAIN_EVERY_TASK else max(1, total // 20)
        if done - self._last < step and done != total and status == "ok":
            return
        self._last = done
        elapsed = time.perf_counter() - self._t0
        ran = done - self._start_done
        left = elapsed / ran * (total - done) if ran > 0 else float("nan")
        if status == "ok":
            what = (f"ok, t {sig(row.get('time_s'))} s, front {row.get('front_size')}"
                    + (f", binding {row['binding']}" if row.get("binding") else ""))
        else:
            what = f"{status}: {row.get('reason', '')}"
        wall = f" ({row['wall_s']:.1f} s)" if row.get("wall_s") is not None else ""
        resumed = (row.get("worker") or {}).get("resumed_from")
        if resumed is not None:
            what += f"; resumed from its checkpoint at generation {resumed}"
        left_text = f"~{left:.0f} s left" if left == left else ""
        print(f"task {done}/{total} {printable(row.get('id', '?'))}: {what}{wall}; "
              f"{elapsed:.0f} s elapsed {left_text}".rstrip(), file=self.stream, flush=True)
