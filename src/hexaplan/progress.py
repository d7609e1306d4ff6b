"""Progress of a planning run on the terminal (rich), or plain lines when not a terminal."""

from __future__ import annotations

import sys
import time

__all__ = ["RunProgress"]


class RunProgress:
    """Callable progress sink for :func:`hexaplan.optimize.run.plan`: a live bar with the
    generation, front size, best of each objective and the time left."""

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self._bar = None
        self._task = None
        self._last_line = 0.0
        self._t0 = time.perf_counter()
        self._start_gen = None

    def __enter__(self):
        if self.enabled and self.stream.isatty():
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                                       TimeElapsedColumn, TimeRemainingColumn)

            self._bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                                 MofNCompleteColumn(), TextColumn("{task.fields[stats]}"),
                                 TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
                                 console=Console(file=self.stream), transient=False)
            self._bar.__enter__()
        return self

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.__exit__(*exc)

    @staticmethod
    def _stats(rec: dict) -> str:
        return (f"front {rec['front']:>3}  t {rec['best_time_s']:.3f} s  "
                f"E {rec['best_energy_J']:.1f} J  jerk {rec['best_jerk_mm_s3']:.4g} mm/s^3")

    def __call__(self, rec: dict) -> None:
        if not self.enabled:
            return
        if "stage" in rec:
            msg = {"refine": "refining the front (SLSQP sub-problems, time-stretch sweep)",
                   "certify": "certifying the front at 1 kHz"}.get(rec["stage"], rec["stage"])
            if self._bar is not None:
                self._bar.console.print(msg)
            else:
                print(msg, file=self.stream, flush=True)
            return
        gen, target = rec["generation"], rec["target"]
        if self._bar is not None:
            if self._task is None:
                self._task = self._bar.add_task("search", total=target, completed=gen,
                                                stats=self._stats(rec))
            self._bar.update(self._task, completed=gen, stats=self._stats(rec))
            return
        if self._start_gen is None:
            self._start_gen = gen
        step = max(1, target // 10)
        if gen % step == 0 or gen == target:
            done = gen - self._start_gen
            elapsed = time.perf_counter() - self._t0
            left = elapsed / done * (target - gen) if done else float("nan")
            print(f"generation {gen}/{target}  {self._stats(rec)}  {elapsed:.0f} s elapsed, "
                  f"~{left:.0f} s left", file=self.stream, flush=True)
