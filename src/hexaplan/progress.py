"""Progress of a planning run on the terminal (rich), or plain lines when not a terminal.

:class:`RunProgress` is the ``progress`` callback of :func:`hexaplan.optimize.run.plan`. It
receives the history record after every generation (``generation``, ``target``, ``front`` and
the best of each objective) and stage records ``{"stage": "refine" | "certify", "done": k,
"total": n}``; each stage gets its own bar, named, with its own time left (from the rate of
that stage so far), so the display never sits frozen on a finished search. The records of a
sequence's stages (``sequence_stage``, ``sequence_stages``, ``stage_name``) get bars of their
own, named after the stage (``2/3 lift: search``), each with its own clock.
"""

from __future__ import annotations

import sys
import time

from .text import sig

__all__ = ["RunProgress", "STAGE_LABELS", "sequence_stage"]

STAGE_LABELS = {"search": "search", "refine": "refine (SLSQP sub-problems)",
                "certify": "certify (members)", "simulate": "simulate (control periods)",
                "render": "render (frames)", "report": "report (figures)",
                "sequence report": "report of whole sequences (figures)"}


def sequence_stage(k: int, name: str, count: int) -> dict:
    """The entries a progress record of stage ``k`` (0-based, named ``name``) of a sequence of
    ``count`` carries, so that its bar names the stage."""
    return {"sequence_stage": k, "sequence_stages": count, "stage_name": name}


PARTIAL_LINE_S = 30.0
"""Plain lines (not a terminal) come at every tenth of a stage's finished work; one for the
share of work under way (a long refinement sub-problem) only once this long has passed
without a line, so that a log of a quick run has the same lines every time."""


class RunProgress:
    """Callable progress sink: a live bar per stage, or plain lines at every tenth."""

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self._bar = None
        self._tasks: dict[str, int] = {}
        self._started: dict[str, tuple[float, int]] = {}
        self._last: dict[str, float] = {}
        self._printed: dict[str, float] = {}
        self._highest: dict[str, float] = {}

    def __enter__(self):
        if self.enabled and self.stream.isatty():
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                                       TimeElapsedColumn, TimeRemainingColumn)

            self._bar = Progress(TextColumn("[bold]{task.description:<28}"), BarColumn(),
                                 MofNCompleteColumn(), TextColumn("{task.fields[stats]}"),
                                 TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
                                 console=Console(file=self.stream), transient=False)
            self._bar.__enter__()
        return self

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.__exit__(*exc)

    @staticmethod
    def _stats(rec: dict, pad: bool = True) -> str:
        """The search's figures of a generation; ``pad``: the front's size in a fixed width
        (the bar's column), else as it is (a plain line)."""
        if "best_time_s" not in rec:
            return ""
        front = f"{rec['front']:>3}" if pad else f"{rec['front']}"
        text = (f"front {front}  t {sig(rec['best_time_s'], 5)} s  "
                f"E {sig(rec['best_energy_J'], 4)} J  jerk {sig(rec['best_max_jerk_mm_s3'], 4)} mm/s^3")
        from .objectives import extra_objectives       # (numpy: not on importing this module)

        for o in extra_objectives():                   # a fourth objective's best, if minimised
            if f"best_{o.name}" in rec:
                text += f"  {o.short} {sig(rec[f'best_{o.name}'], 4)} {o.unit}"
        if rec.get("closest_miss"):
            text += f"  (none feasible yet: {rec['closest_miss']})"
        return text

    def __call__(self, rec: dict) -> None:
        if not self.enabled:
            return
        if "stage" in rec:
            # sub-problems under way count by their share done: the bar moves within them
            stage = rec["stage"]
            done = int(rec.get("done", 0)) + float(rec.get("running", 0.0))
            total = int(rec.get("total", 0))
            stats = ""
        else:
            stage, done, total = "search", int(rec["generation"]), int(rec["target"])
            stats = self._stats(rec, pad=self._bar is not None)
        label = STAGE_LABELS.get(stage, stage)
        if "sequence_stage" in rec:                    # one stage of a sequence
            k = int(rec["sequence_stage"])
            name = str(rec.get("stage_name", ""))
            label = f"{k + 1}/{rec.get('sequence_stages', '?')} {name}: {label}"
            stage = f"{k}:{stage}"
        self._show(stage, done, total, stats, label, partial="running" in rec)

    def _show(self, stage: str, done: float, total: int, stats: str, label: str | None = None,
              partial: bool = False) -> None:
        now = time.perf_counter()
        label = label or STAGE_LABELS.get(stage, stage)
        if stage not in self._started:
            self._started[stage] = (now, done)
        if self._bar is not None:
            # never backwards: a finished sub-problem's report (its count alone) comes before
            # the next look at the shares of those still under way (plain lines below count
            # finished work only, and need no such care)
            done = max(done, self._highest.get(stage, done))
            self._highest[stage] = done
            if stage not in self._tasks:
                self._tasks[stage] = self._bar.add_task(label, total=max(total, 1),
                                                        completed=done, stats=stats)
            self._bar.update(self._tasks[stage], completed=done, total=max(total, 1), stats=stats)
            return
        if partial:               # a line for work under way only when the stage is slow
            if now - self._printed.get(stage, self._started[stage][0]) < PARTIAL_LINE_S:
                return
        else:                     # finished work: at every tenth, whatever came between
            step = max(1, total // 10)
            last = self._last.get(stage)
            if last is not None and done - last < step and done != total:
                return
            self._last[stage] = done
        self._printed[stage] = now
        t0, d0 = self._started[stage]
        elapsed = now - t0
        left = elapsed / (done - d0) * (total - done) if done > d0 else float("nan")
        left_text = f"~{left:.0f} s left" if left == left else "time left unknown"
        count = f"{done:.0f}" if done == int(done) else f"{done:.1f}"
        parts = [f"{label} {count}/{total}", stats, f"{elapsed:.0f} s elapsed, {left_text}"]
        print("  ".join(p for p in parts if p), file=self.stream, flush=True)
