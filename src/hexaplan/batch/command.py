"""``hexaplan batch``: plan many tasks (a task file or a grid of goals) on a Dask cluster.

::

    hexaplan batch TASKS.csv [--config FILE] [--out DIR] [--scheduler ADDRESS] [--workers N]
                   [--resume]
    hexaplan batch --grid [--grid-x MIN:MAX:STEP] ... [--grid-gamma MIN:MAX:STEP] [...]

Exit status: 0 every task has its result and at least one found a motion; 2 bad input (the
task file, the grid, the config, the scheduler address), refused before any work; 3 no task
found a feasible motion (each is refused or nothing-feasible); 1 some task failed with an
error (its ``batch.csv`` row says why; ``--resume`` plans it again); 130 interrupted
(``batch.csv`` keeps the finished tasks; ``--resume`` goes on).

This module imports nothing heavy: the parser is built at every start of ``hexaplan``.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

__all__ = ["add_arguments", "run", "DEFAULT_OUT", "DEFAULT_WORKERS"]

DEFAULT_OUT = "hexaplan-batch"
DEFAULT_WORKERS = 2
_COORDS = ("x", "y", "z", "alpha", "beta", "gamma")
_UNITS = ("mm", "mm", "mm", "deg", "deg", "deg")
TABLE_ROWS = 30
"""Batches up to this size get a table of their rows at the end."""


def add_arguments(parser, config_help: str) -> None:
    """The options of ``hexaplan batch``."""
    from ..cli import _int_at_least, _path
    from ..optimize.algorithms import algorithm_names

    none = argparse.SUPPRESS          # "not given" (read with getattr): no "(default: None)"
    parser.add_argument("tasks", nargs="?", default=none,
                        help="task CSV: id, start_x_mm .. start_gamma_deg, goal_x_mm .. "
                        "goal_gamma_deg, optional seed (one row a task)")
    parser.add_argument("--config", default=none,
                        help=config_help + "; each task replaces its start and goal")
    parser.add_argument("--out", type=_path, default=DEFAULT_OUT,
                        help="batch folder: batch.csv and a run folder per task")
    parser.add_argument("--scheduler", default=none,
                        help="address of an existing Dask scheduler (tcp://HOST:8786); default: "
                        "a local cluster of --workers processes")
    parser.add_argument("--workers", type=_int_at_least(1, 1024), default=none,
                        help=f"worker processes of the local cluster, one thread each "
                        f"(default {DEFAULT_WORKERS})")
    parser.add_argument("--resume", action="store_true",
                        help="skip the tasks an earlier batch into --out completed")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--algorithm", choices=algorithm_names(), default=none,
                        help="search algorithm (default: the config's)")
    parser.add_argument("--population", type=_int_at_least(4, 5_000), default=none,
                        help="population (default: the config's)")
    parser.add_argument("--generations", type=_int_at_least(0, 10**7), default=none,
                        help="generations (default: the config's)")
    parser.add_argument("--seed", type=_int_at_least(0, 2**63 - 1), default=none,
                        help="seed of the tasks without one of their own (default: the config's)")
    parser.add_argument("--no-refine", action="store_true", help="the paper's pure algorithm")
    parser.add_argument("--grid", action="store_true",
                        help="plan a grid of goals around the config's goal instead of a task "
                        "file (writes DIR/tasks.csv and DIR/map.png)")
    if hasattr(parser, "_negative_number_matcher"):
        # so that "--grid-x -50:50:25" reads -50:50:25 as the value ("--grid-x=-50:50:25"
        # works with any argparse)
        parser._negative_number_matcher = re.compile(r"^-\d+$|^-\d*\.\d+$|^-[0-9.]+(e[-+]?\d+)?:")
    for name, unit in zip(_COORDS, _UNITS):
        parser.add_argument(f"--grid-{name}", metavar="MIN:MAX:STEP", default=none,
                            help=f"offsets of the goal's {name} ({unit}, relative to the config's "
                            "goal); default: the goal's value only")


def _get(args, name: str):
    """An option's value, None when it was not given (options default to SUPPRESS)."""
    return getattr(args, name, None)


def _note(text: str) -> None:
    from ..text import printable

    print(f"hexaplan: note: {printable(text)}", file=sys.stderr)


def _config(args):
    from ..config import load_config

    config = load_config(_get(args, "config"))
    changes = {k: _get(args, k) for k in ("algorithm", "population", "generations", "seed")
               if _get(args, k) is not None}
    if args.no_refine:
        changes["refine"] = False
    return config.with_optimizer(**changes) if changes else config


def _tasks(args, config):
    from ..errors import UserError
    from .tasks import build_grid, read_tasks

    axes = {n: _get(args, f"grid_{n}") for n in _COORDS}
    given = [f"--grid-{n}" for n, v in axes.items() if v is not None]
    if args.grid:
        if _get(args, "tasks") is not None:
            raise UserError("hexaplan batch: give a task file or --grid, not both")
        return build_grid(config, axes, note=_note)
    if given:
        raise UserError(f"hexaplan batch: {given[0]} needs --grid")
    if _get(args, "tasks") is None:
        raise UserError("hexaplan batch: give a task file (TASKS.csv) or --grid")
    return None, read_tasks(args.tasks)


def _table(result) -> None:
    import re

    from ..text import printable, shortened, sig
    from .run import BATCH_COLUMNS, _columns

    # the three objectives, then a column for each extra objective that some task minimised
    # (as batch.csv has)
    keys = ("time_s", "energy_J", "max_jerk_mm_s3")
    extra = tuple(k for k in _columns(result.rows) if k not in BATCH_COLUMNS)
    heads = {"time_s": 9, "energy_J": 10, "max_jerk_mm_s3": 11}
    widths = [heads[k] for k in keys] + [max(len(k), 10) for k in extra]
    names = ["time_s", "energy_J", "jerk_mm_s3", *extra]
    print(f"{'id':<12} {'status':<16} "
          + " ".join(f"{n:>{w}}" for n, w in zip(names, widths)) + f" {'front':>5}  binding")
    for row in result.rows:
        cells = [sig(row[k]) if row.get(k) is not None else "-" for k in keys + extra]
        front = "-" if row["front_size"] is None else str(row["front_size"])
        # the row names its task: the reason's "config [task id, line n]: " would repeat it
        reason = re.sub(r"^.*? \[task [^\]]*\]: ", "", row["reason"] or "")
        tail = row["binding"] or ("-" if row["status"] == "ok" else shortened(printable(reason), 70))
        print(f"{printable(row['id']):<12} {row['status']:<16} "
              + " ".join(f"{c:>{w}}" for c, w in zip(cells, widths)) + f" {front:>5}  {tail}")


def run(args) -> int:
    """Run ``hexaplan batch``; returns the exit status."""
    from ..rundir import RunLock
    from ..text import counted, printable
    from .progress import BatchProgress
    from .run import BatchInterrupted, plan_batch
    from .tasks import task_config, write_tasks

    out = Path(args.out)
    config = _config(args)
    grid, tasks = _tasks(args, config)
    task_config(config, tasks[0])         # a config the tasks cannot use is refused here
    from .run import check_batch_folder

    check_batch_folder(out)
    scheduler, given_workers = _get(args, "scheduler"), _get(args, "workers")
    if scheduler is not None:
        from .run import check_scheduler

        check_scheduler(scheduler)             # before the folder is made
    if scheduler is not None and given_workers is not None:
        _note("--workers is for the local cluster; with --scheduler the cluster's own workers run "
              "the tasks")
    workers = DEFAULT_WORKERS if given_workers is None else given_workers
    if scheduler is None:
        from .run import check_local_workers

        check_local_workers(workers)           # before the header and the folder
    opt = config.optimizer
    where = (f"the Dask scheduler at {printable(scheduler)}" if scheduler else
             f"a local Dask cluster of {workers} worker process{'es' if workers != 1 else ''}")
    print(f"hexaplan batch: {len(tasks)} task{'s' if len(tasks) != 1 else ''} on "
          f"{printable(config.mechanism.name)}; {opt.algorithm}, population {opt.population}, "
          f"{opt.generations} generation{'s' if opt.generations != 1 else ''}, refine {'on' if opt.refine else 'off'}, seed "
          f"{opt.seed} unless a task has its own; on {where} -> {out}/", flush=True)
    try:
        with RunLock(out, what="hexaplan batch", notice=_note):
            if grid is not None:
                write_tasks(tasks, out / "tasks.csv")
            with BatchProgress(enabled=not args.quiet) as progress:
                result = plan_batch(config, tasks, out, scheduler=scheduler,
                                    workers=workers, resume=args.resume, progress=progress,
                                    lock=False, note=_note)
            if grid is not None:
                from .map import draw_map

                # the budget in the title: a small one's times are far from the machine's
                draw_map(grid, list(result.rows), out / "map.png",
                         title=f"{printable(config.mechanism.name)} ({opt.algorithm}, population "
                               f"{opt.population}, {counted(opt.generations, 'generation')}, "
                               "refine "
                               f"{'on' if opt.refine else 'off'})")
            elif result.ran and (out / "map.png").is_file():
                # a grid's map of the tasks as they were: a task file's batch has no grid to
                # draw it from again, and a stale map shows goals and times that are not
                (out / "map.png").unlink()
                _note(f"removed {out}/map.png: it mapped this folder's earlier tasks; hexaplan "
                      "batch --grid with the grid's options draws it again")
    except BatchInterrupted as exc:
        print(f"hexaplan: interrupted after {exc.done} of {exc.total} tasks; {exc.path} keeps "
              "the finished ones: continue with the same command and --resume", file=sys.stderr)
        return 130
    if len(result.rows) <= TABLE_ROWS:
        _table(result)
    counts = result.counts()
    tally = ", ".join(f"{counts[s]} {s}" for s in ("ok", "refused", "nothing-feasible", "error")
                      if s in counts)
    kept = f"; {len(result.skipped)} kept from before" if result.skipped else ""
    files = [f"{out}/batch.csv"]
    if counts.get("ok") or counts.get("nothing-feasible"):     # refused tasks have no folder
        files.append(f"{out}/ID/ (a run folder per planned task)")
    if grid is not None:
        files = [f"{out}/tasks.csv"] + files + [f"{out}/map.png"]
    print(f"batch: {len(result.rows)} task{'s' if len(result.rows) != 1 else ''}: {tally}{kept}; "
          f"{result.wall_s:.1f} s"
          + (f" on {result.workers} worker{'s' if result.workers != 1 else ''}"
             if result.workers else "")
          + f"; wrote {', '.join(files)}")
    if counts.get("error"):
        failed = [r["id"] for r in result.rows if r["status"] == "error"]
        print(f"hexaplan: {len(failed)} task{'s' if len(failed) != 1 else ''} failed with an "
              f"error ({', '.join(failed[:5])}{', ...' if len(failed) > 5 else ''}); batch.csv "
              "gives the reason; --resume plans them again", file=sys.stderr)
        return 1
    if not counts.get("ok"):
        from ..cli import NOTHING_FEASIBLE

        # every task refused: nothing was searched, and the reasons are the tasks' own
        what = ("every task was refused before planning" if counts.get("refused") == len(result.rows)
                else "no task found a feasible motion")
        print(f"hexaplan: {what} (see the reason column of batch.csv)", file=sys.stderr)
        return NOTHING_FEASIBLE
    return 0
