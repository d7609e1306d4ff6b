"""Batch task files and workspace grids: parsing, validation and the task configs.

A task file is CSV, one row a task (a header row first, blank lines ignored)::

    id,start_x_mm,start_y_mm,start_z_mm,start_alpha_deg,start_beta_deg,start_gamma_deg,
       goal_x_mm,goal_y_mm,goal_z_mm,goal_alpha_deg,goal_beta_deg,goal_gamma_deg[,seed]

Every problem with the file is found before any work starts and refused with one
:class:`~hexaplan.errors.UserError` line naming the file, the line and, where it applies, the
column: a missing or unknown column, a cell that is not a number or not finite, a seed that is
not an integer in ``[0, 2**63 - 1]``, a duplicate id, an id that is not a safe folder name, an
empty file. An empty ``seed`` cell means the config's seed.

An id names the task's run folder (``OUT/ID/``), so it must be a safe folder name on every
common file system: 1 to 64 characters from letters, digits, ``.``, ``_`` and ``-``, starting
with a letter or a digit, not one of the names the batch itself writes (``batch.csv``,
``tasks.csv``, ``map.png``), and unique without regard to case (``A`` and ``a`` would be one
folder on macOS and Windows).

A grid (:func:`parse_axis`, :func:`build_grid`) spans goals *relative to the config's goal*:
``--grid-x -50:50:25`` is the five goals whose x is the config's goal x plus -50, -25, 0, 25
and 50 mm, with the other coordinates at the goal's values unless they are gridded too.
Offsets (rather than absolute values) let the same grid be put on any machine's task, and a
grid centred on 0 is the neighbourhood of the configured goal.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..config import Config
from ..errors import UserError
from ..io import atomic_write
from ..text import printable

__all__ = ["BatchTask", "Grid", "POSE_NAMES", "POSE_UNITS", "START_COLUMNS", "GOAL_COLUMNS",
           "TASK_COLUMNS", "RESERVED_NAMES", "MAX_TASKS", "read_tasks", "parse_tasks",
           "write_tasks", "tasks_text", "task_config", "check_id", "parse_axis", "build_grid"]

POSE_NAMES = ("x", "y", "z", "alpha", "beta", "gamma")
POSE_UNITS = ("mm", "mm", "mm", "deg", "deg", "deg")
START_COLUMNS = tuple(f"start_{n}_{u}" for n, u in zip(POSE_NAMES, POSE_UNITS))
GOAL_COLUMNS = tuple(f"goal_{n}_{u}" for n, u in zip(POSE_NAMES, POSE_UNITS))
TASK_COLUMNS = ("id",) + START_COLUMNS + GOAL_COLUMNS
"""The required columns, in the order :func:`write_tasks` writes them (``seed`` is optional)."""
RESERVED_NAMES = ("batch.csv", "tasks.csv", "map.png")
"""Names in the batch folder that a task id may not take."""
MAX_TASKS = 100_000
"""Most tasks in one file or grid."""
MAX_MAGNITUDE = 1e12
"""Largest magnitude of a pose value (as in a config)."""
_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
_ID_CHAR = re.compile(r"[A-Za-z0-9._-]")


def _character(c: str) -> str:
    """A character of an id, for a message: ``'/'``, ``a space``, ``'\\t'``."""
    return "a space" if c == " " else printable(repr(c))


@dataclass(frozen=True)
class BatchTask:
    """One task of a batch: a start and a goal pose (mm/deg) and an optional seed."""

    id: str
    start: tuple[float, ...]
    goal: tuple[float, ...]
    seed: int | None = None
    """None: the config's seed."""
    line: int = 0
    """Line of the task file it came from (0: built, not read)."""
    file: str = ""
    """Name of the task file it came from (empty: built, not read)."""


@dataclass(frozen=True)
class Grid:
    """A workspace grid: offsets from the config's goal along each pose coordinate."""

    goal: tuple[float, ...]
    """The config's goal (mm/deg), the origin of the offsets."""
    offsets: tuple[tuple[float, ...], ...]
    """Per coordinate (x, y, z, alpha, beta, gamma) the offsets on the grid (one value,
    0.0, for a coordinate that is not gridded)."""

    @property
    def varying(self) -> tuple[int, ...]:
        """Coordinates with more than one value, in pose order."""
        return tuple(k for k, v in enumerate(self.offsets) if len(v) > 1)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.offsets)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def points(self) -> list[tuple[tuple[int, ...], tuple[float, ...]]]:
        """``(index, offsets)`` of every grid point, x slowest, gamma fastest."""
        ranges = [range(len(v)) for v in self.offsets]
        return [(idx, tuple(self.offsets[k][i] for k, i in enumerate(idx)))
                for idx in itertools.product(*ranges)]

    def ids(self) -> list[str]:
        """The task ids of the points, in :meth:`points` order: ``g0001``, ``g0002``, ..."""
        width = max(4, len(str(self.size)))
        return [f"g{k + 1:0{width}d}" for k in range(self.size)]


# ---------------------------------------------------------------------------------------------
# task files


def check_id(text: str, where: str) -> str:
    """``text`` if it is a safe folder name (see the module docstring), else a UserError."""
    if not _ID.fullmatch(text):
        if text == "":
            why = "is empty"
        elif len(text) > 64:
            why = f"has {len(text)} characters (at most 64)"
        else:
            bad = list(dict.fromkeys(c for c in text if not _ID_CHAR.fullmatch(c)))
            named = [_character(c) for c in bad[:5]] + (["..."] if len(bad) > 5 else [])
            reasons = ([f"holds {', '.join(named[:-1])} and {named[-1]}" if len(named) > 1 else
                        f"holds {named[0]}"] if bad else [])
            if bad:
                reasons[0] += " (only ASCII letters, digits, '.', '_' and '-' are allowed)"
            if _ID_CHAR.fullmatch(text[0]) and not text[0].isalnum():
                reasons.append(f"starts with {text[0]!r}, not a letter or a digit")
            why = " and ".join(reasons)
        raise UserError(f"{where}: id {printable(repr(text))} is not a safe folder name: it {why}")
    if text.lower() in RESERVED_NAMES:
        raise UserError(f"{where}: id {text!r} is not allowed: the batch writes a file of that name")
    return text


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        shown = printable(repr(text if len(text) <= 40 else text[:37] + "..."))
        raise UserError(f"{where}: not a number: {shown}") from None
    if not math.isfinite(value):
        raise UserError(f"{where}: must be a finite number, got {printable(text)!r}")
    if abs(value) > MAX_MAGNITUDE:
        raise UserError(f"{where}: must be at most {MAX_MAGNITUDE:g} in magnitude, got {text!r}")
    return value


def _seed(text: str, where: str) -> int | None:
    if text == "":
        return None
    if not re.fullmatch(r"\+?[0-9]{1,19}", text) or int(text) > 2**63 - 1:
        shown = printable(repr(text if len(text) <= 40 else text[:37] + "..."))
        raise UserError(f"{where}: seed must be an integer in [0, 2**63 - 1] or empty, got {shown}")
    return int(text)


def parse_tasks(text: str, source: str = "tasks.csv") -> list[BatchTask]:
    """Parse and validate a task file's text (``source`` names it in messages).

    Raises
    ------
    UserError
        One line naming ``source``, the line and the column of the first problem.
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    if "\x00" in text:
        raise UserError(f"{source}: not a CSV text file (it holds NUL bytes)")
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    try:
        rows = []
        for row in reader:
            # blank lines and comment lines ("# ...", as the other CSV files hexaplan reads)
            # are skipped
            if any(cell.strip() for cell in row) and not row[0].lstrip().startswith("#"):
                rows.append((reader.line_num, [cell.strip() for cell in row]))
            if len(rows) > MAX_TASKS + 1:
                raise UserError(f"{source}: more than {MAX_TASKS} tasks")
    except csv.Error as exc:
        raise UserError(f"{source}: line {reader.line_num}: not valid CSV: {exc}") from None
    if not rows:
        raise UserError(f"{source}: the task file is empty; it needs a header row ("
                        + ", ".join(TASK_COLUMNS) + ", optional seed) and a row per task")
    header_line, header = rows[0]
    if not any(c in header for c in TASK_COLUMNS):
        joined = ",".join(header)
        other = next((sep for sep in (";", "\t", "|") if sep in joined and any(
            c in joined.split(sep) for c in TASK_COLUMNS)), None)
        lower = any(c.lower() in TASK_COLUMNS for c in header)
        hint = (f" (this one is separated by {other!r}: a task file is comma-separated)"
                if other else " (column names are lower case)" if lower else "")
        raise UserError(f"{source}: line {header_line}: no header row: the first row must "
                        "name the columns " + ", ".join(TASK_COLUMNS) + " (optional seed)" + hint)
    seen: dict[str, int] = {}
    for k, name in enumerate(header):
        if name in seen:
            raise UserError(f"{source}: line {header_line}: column {printable(name)!r} appears twice")
        seen[name] = k
    missing = [c for c in TASK_COLUMNS if c not in seen]
    unknown = [c for c in header if c not in TASK_COLUMNS and c != "seed"]
    if missing:
        import difflib

        close = difflib.get_close_matches(missing[0], unknown, n=1, cutoff=0.6)
        hint = f" (is {printable(repr(close[0]))} a misspelling of it?)" if close else ""
        raise UserError(f"{source}: line {header_line}: missing column"
                        f"{'s' if len(missing) > 1 else ''} {', '.join(missing)}{hint}")
    if unknown:
        raise UserError(f"{source}: line {header_line}: unknown column {printable(repr(unknown[0]))}"
                        f"; the columns are {', '.join(TASK_COLUMNS)} and optional seed")
    if len(rows) == 1:
        raise UserError(f"{source}: no tasks: the file has a header row and no row below it")
    tasks: list[BatchTask] = []
    first: dict[str, tuple[int, str]] = {}
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise UserError(f"{source}: line {line}: {len(row)} fields, the header has {len(header)}")
        cell = dict(zip(header, row))
        task_id = check_id(cell["id"], f"{source}: line {line}, column id")
        key = task_id.lower()
        if key in first:
            other_line, other = first[key]
            same = "" if other == task_id else f" (as {other!r}: ids may not differ only in case)"
            raise UserError(f"{source}: line {line}, column id: duplicate id {task_id!r}, first on "
                            f"line {other_line}{same}")
        first[key] = (line, task_id)
        where = f"{source}: line {line} (id {task_id})"
        start = tuple(_number(cell[c], f"{where}, column {c}") for c in START_COLUMNS)
        goal = tuple(_number(cell[c], f"{where}, column {c}") for c in GOAL_COLUMNS)
        seed = _seed(cell.get("seed", ""), f"{where}, column seed")
        tasks.append(BatchTask(task_id, start, goal, seed, line, Path(source).name))
    return tasks


def read_tasks(path: str | Path) -> list[BatchTask]:
    """Read and validate a task file (see :func:`parse_tasks`)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{path}: no such task file") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, not a task file") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    return parse_tasks(text, str(path))


def _cell(value: float) -> str:
    return repr(float(value))


def tasks_text(tasks: list[BatchTask]) -> str:
    """The task file of ``tasks`` (a ``seed`` column only when some task has one); values
    are written with ``repr`` so that reading them back gives the same floats."""
    with_seed = any(t.seed is not None for t in tasks)
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(TASK_COLUMNS + (("seed",) if with_seed else ()))
    for t in tasks:
        row = [t.id] + [_cell(v) for v in t.start] + [_cell(v) for v in t.goal]
        if with_seed:
            row.append("" if t.seed is None else str(t.seed))
        out.writerow(row)
    return buf.getvalue()


def write_tasks(tasks: list[BatchTask], path: str | Path) -> Path:
    """Write ``tasks`` as a task file, atomically."""
    return atomic_write(path, tasks_text(tasks))


def task_config(config: Config, task: BatchTask) -> Config:
    """``config`` with the task's start and goal (home stays the config's) and its seed; its
    source names the task (and its line), so that a refusal says which row it is about."""
    if getattr(config.task, "stages", ()):
        raise UserError(f"{config.source}: task.stages: a batch task is one rest-to-rest move; "
                        "use a config without stages")
    # the line is the task file's, not the config's: the refusal names both files
    where = (f"task {task.id}, {task.file + ' ' if task.file else ''}line {task.line}"
             if task.line else f"task {task.id}")
    out = replace(config, task=replace(config.task, start=tuple(task.start),
                                       goal=tuple(task.goal)), source=f"{config.source} [{where}]")
    if task.seed is not None:
        out = out.with_optimizer(seed=task.seed)
    return out


# ---------------------------------------------------------------------------------------------
# grids

MAX_AXIS = 1000
"""Most values on one grid axis."""


def parse_axis(text: str, name: str, note=None) -> tuple[float, ...]:
    """The offsets of a ``MIN:MAX:STEP`` grid axis (``MIN <= MAX``, ``STEP > 0``; the last
    value is the largest ``MIN + k STEP`` not above ``MAX``, within a rounding tolerance).
    ``name`` (for example ``--grid-x``) names the option in messages; ``note(line)`` is told
    when the axis stops short of ``MAX`` (``MAX - MIN`` is not a multiple of ``STEP``: a grid
    meant to reach ``MAX`` would silently miss its last row)."""
    parts = text.split(":")
    if len(parts) != 3:
        raise UserError(f"{name}: must be MIN:MAX:STEP (offsets from the config's goal), got "
                        f"{printable(repr(text))}")
    values = []
    for label, part in zip(("MIN", "MAX", "STEP"), parts):
        try:
            v = float(part)
        except ValueError:
            raise UserError(f"{name}: {label} is not a number: {printable(repr(part))}") from None
        if not math.isfinite(v):
            raise UserError(f"{name}: {label} must be a finite number, got {printable(repr(part))}")
        if abs(v) > MAX_MAGNITUDE:
            raise UserError(f"{name}: {label} must be at most {MAX_MAGNITUDE:g} in magnitude (an "
                            f"offset from the config's goal, mm or degrees), got "
                            f"{printable(repr(part))}")
        values.append(v)
    lo, hi, step = values
    if hi < lo:
        raise UserError(f"{name}: MAX ({hi:g}) is below MIN ({lo:g})")
    if step <= 0:
        raise UserError(f"{name}: STEP must be positive, got {step:g}")
    ratio = (hi - lo) / step
    if not ratio < 1e15:                    # a tiny STEP on a wide span (inf: beyond a float)
        raise UserError(f"{name}: far too many values (STEP {step:g} on MAX - MIN = "
                        f"{hi - lo:g}); at most {MAX_AXIS} per axis")
    # within a rounding tolerance (0.3 / 0.1 is 2.9999999999999996: four values), which on a
    # count far beyond the limit would add to the count it names
    count = math.floor(ratio * (1 + 1e-9) + 1e-9 if ratio <= MAX_AXIS else ratio) + 1
    if count > MAX_AXIS:
        raise UserError(f"{name}: {count} values; at most {MAX_AXIS} per axis")
    offsets = tuple(float(round(lo + k * step, 9)) for k in range(count))
    if note is not None and hi - offsets[-1] > 1e-9 * max(1.0, abs(hi), abs(lo)):
        note(f"{name} {printable(text)}: the last value is {offsets[-1]:g}, not MAX ({hi:g}): "
             f"MAX - MIN is not a multiple of STEP")
    return offsets


def build_grid(config: Config, axes: dict[str, str | None],
               note=None) -> tuple[Grid, list[BatchTask]]:
    """The grid of goals around the config's goal and its tasks.

    Parameters
    ----------
    config : Config
        Start and goal come from its task (home too, later).
    axes : dict
        ``{coordinate: "MIN:MAX:STEP" or None}`` for coordinates among :data:`POSE_NAMES`;
        a missing or None entry keeps the goal's value.

    Returns
    -------
    grid : Grid
    tasks : list of BatchTask
        One a grid point, ids ``g0001``..., start the config's start, no seed of its own.
    """
    unknown = sorted(set(axes) - set(POSE_NAMES))
    if unknown:
        raise UserError(f"grid: unknown coordinate {unknown[0]!r}; use {', '.join(POSE_NAMES)}")
    offsets = tuple(parse_axis(axes[n], f"--grid-{n}", note) if axes.get(n) is not None else (0.0,)
                    for n in POSE_NAMES)
    grid = Grid(goal=tuple(float(v) for v in config.task.goal), offsets=offsets)
    if grid.size > MAX_TASKS:
        raise UserError(f"grid: {' x '.join(map(str, grid.shape))} = {grid.size} tasks; at most "
                        f"{MAX_TASKS}")
    start = tuple(float(v) for v in config.task.start)
    tasks = [BatchTask(task_id, start,
                       tuple(float(round(g + d, 9)) for g, d in zip(grid.goal, off)))
             for task_id, (_, off) in zip(grid.ids(), grid.points())]
    return grid, tasks
