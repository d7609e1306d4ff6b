"""Solution, trajectory and front files (SPEC "Files"), all in interface units, all written
atomically: to a temporary name in the same folder, then renamed, so a reader or an
interruption never sees half a file.

A solution file written by hexaplan carries the resolved config it was planned for (as TOML
text) and that config's digest, so that ``evaluate``, ``select`` and ``export`` judge it on its
own machine; :func:`read_solution` returns the spline data and that config.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from .config import Config, config_dict, config_digest, config_to_toml, parse_config, printable
from .text import shortened
from .errors import UserError, option
from .problem import Evaluation, Problem
from .trajectory import Layout, Spline, decode, make_spline
from .units import MM, POSE_SCALE

__all__ = ["atomic_write", "atomic_writer", "write_json", "write_csv", "solution_to_dict",
           "read_solution", "read_json", "solution_from_dict", "decision_to_interface",
           "decision_from_interface", "trajectory_columns", "TRAJECTORY_COLUMNS", "front_header", "front_order",
           "exact_columns",
           "format_rows", "format_trajectory", "write_trajectory", "SolutionFile", "config_differences",
           "spline_to_dict", "spline_record", "front_index", "MAX_JSON_DEPTH",
           "new_files_removed_on_failure"]

POSE_COLUMNS = ["t_s", "x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg"]
LEG_QUANTITIES = ["len{i}_mm", "vel{i}_mm_s", "acc{i}_mm_s2", "jerk{i}_mm_s3", "force{i}_N",
                  "power{i}_W"]
SAFETY_COLUMNS = ["min_clearance_mm", "condition_number"]


def trajectory_columns(n_legs: int = 6) -> list[str]:
    """SPEC's trajectory CSV columns: time and pose; per leg length, velocity, acceleration,
    jerk, force and power; per leg the base and platform joint angles; the smallest pair
    clearance and the condition number."""
    legs = [q.format(i=i) for i in range(1, n_legs + 1) for q in LEG_QUANTITIES]
    angles = [f"{w}_angle{i}_deg" for i in range(1, n_legs + 1) for w in ("base", "platform")]
    return POSE_COLUMNS + legs + angles + SAFETY_COLUMNS


TRAJECTORY_COLUMNS = trajectory_columns()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def blocked_folder(folder: Path) -> str | None:
    """Why ``folder`` cannot be made, for the first of it and its parents in the way: ``"dl is
    a link to tgt, which does not exist"`` or ``"x is a file, not a folder"``; None when none
    is (a link to nothing is no file: "dl is a file" sent a trial looking for one)."""
    chain = [folder, *folder.parents]
    dangling = next((p for p in chain if p.is_symlink() and not p.exists()), None)
    if dangling is not None:
        return f"{dangling} is a link to {os.readlink(dangling)}, which does not exist"
    blocker = next((p for p in chain if p.exists() and not p.is_dir()), None)
    return None if blocker is None else f"{blocker} is a file, not a folder"


def _temporary_beside(path: Path) -> tuple[int, str]:
    """A new temporary file in ``path``'s folder (made if needed): ``(fd, name)``; a
    one-line UserError naming ``path`` when the folder cannot be made or written."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except (FileExistsError, NotADirectoryError):
        why = blocked_folder(path.parent) or f"{path.parent} is a file, not a folder"
        raise UserError(f"{path}: cannot write: {why}") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot write: {exc.strerror or exc}") from None


@contextlib.contextmanager
def atomic_writer(path: str | Path, binary: bool = False) -> Iterator[Any]:
    """A file handle to write ``path`` through a temporary file renamed into place when the
    block ends without an exception (otherwise the temporary file is removed, and the folders
    made for it when they hold nothing else: an interrupted export left them)."""
    path = _output_target(path)
    made = [p for p in [path.parent, *path.parent.parents] if not p.exists()]
    fd, tmp = _temporary_beside(path)
    try:
        kwargs = {} if binary else {"encoding": "utf-8", "newline": ""}
        with os.fdopen(fd, "wb" if binary else "w", **kwargs) as fh:
            yield fh
        os.chmod(tmp, 0o666 & ~_umask())          # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except OSError as exc:
        _unmade(tmp, made)
        raise UserError(f"{path}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        _unmade(tmp, made)
        raise


def _unmade(tmp: str, made: list[Path]) -> None:
    """Remove a temporary file and the folders made for it that are empty (deepest first)."""
    Path(tmp).unlink(missing_ok=True)
    for folder in made:
        with contextlib.suppress(OSError):
            folder.rmdir()


def _output_target(path: str | Path) -> Path:
    """The file an output named ``path`` is written to: through a symbolic link to the file
    it names (the rename would replace the link itself), and refused when it is not a
    regular file (a named pipe or a device would be replaced by a plain file)."""
    if str(path) == "":
        raise UserError("an output file name is empty")
    path = Path(path)
    if str(path) == ".":
        raise UserError(f"{path}: cannot write: Is a directory (give a file name)")
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    if path.exists() and not path.is_file() and not path.is_dir():
        raise UserError(f"{path}: is not a regular file (a pipe, a socket or a device); hexaplan "
                        "writes its outputs to files: give a file name")
    return path


def ensure_writable(path: str | Path) -> None:
    """Fail early, with :func:`atomic_writer`'s one-line error, when ``path`` could not be
    written (its folder cannot be made or is not writable), before a long computation whose
    result would then be lost. Leaves nothing behind (folders it had to make are removed)."""
    path = _output_target(path)
    made = [p for p in [path.parent, *path.parent.parents] if not p.exists()]
    fd, tmp = _temporary_beside(path)
    os.close(fd)
    _unmade(tmp, made)


OUTPUT_SUFFIXES = (".png", ".svg", ".csv", ".json", ".html", ".tmp")
"""What :func:`new_files_removed_on_failure` may remove: the kinds of file hexaplan writes."""


def _outputs(folder: Path) -> set[Path]:
    """The folder's entries and its sub-folders' (two levels: a sequence's stage folders)."""
    return set(folder.glob("*")) | set(folder.glob("*/*")) if folder.is_dir() else set()


@contextlib.contextmanager
def new_files_removed_on_failure(folder: str | Path) -> Iterator[None]:
    """Work that writes several files into ``folder`` (and folders in it), all or nothing: if
    it fails or is interrupted, the files of the kinds hexaplan writes
    (:data:`OUTPUT_SUFFIXES`) that appeared there, in it or one folder down, are removed, then
    the folders that appeared and are empty, and ``folder`` and its parents if it made them
    (files it replaced are not restored). A full disk had left 3 of a plot's 8 figures, and
    an empty simulation folder."""
    folder = Path(folder)
    made = [p for p in [folder, *folder.parents] if not p.exists()]
    before = _outputs(folder)
    try:
        yield
    except BaseException:
        new = sorted(_outputs(folder) - before, key=lambda p: len(p.parts), reverse=True)
        for p in new:                                        # deepest first
            with contextlib.suppress(OSError):
                if p.is_dir() and not p.is_symlink():
                    p.rmdir()                                # only when empty
                elif p.suffix.lower() in OUTPUT_SUFFIXES:           # a temporary's too
                    p.unlink()
        for p in made:                                       # deepest first
            with contextlib.suppress(OSError):
                p.rmdir()
        raise


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    with atomic_writer(path, binary=isinstance(data, bytes)) as fh:
        fh.write(data)
    return Path(path)


def write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


TRAJECTORY_FORMAT = "%.12g"
"""The numbers of every trajectory table (run folders, ``evaluate``, ``export``, sequences):
12 significant digits (with 9, steps of 1e-6 mm on a 1000 mm coordinate, the third
difference of a pose at 1 kHz is off by about 1000 mm/s^3), except the columns that are
differentiated, which are exact (:func:`exact_columns`)."""


def exact_columns(names) -> list[int]:
    """Which columns of a table (by their ``names``) are written exactly, as the shortest text
    that reads back as the same double (Python's ``repr``): the time, the pose, and each
    leg's length and stroke. A reader differentiates them: a table read back by ``evaluate
    --poses`` keeps its derivatives, and the third difference of a leg length at 1 kHz,
    rounded to 12 digits (1e-8 mm on a 1300 mm leg), was off by up to 40 mm/s^3 of the 150
    allowed (a checker of the setpoints took that for a violation); the times of a table
    spaced ``t_f / N`` apart, rounded, put 800 mm/s^3 into differences taken against them."""
    exact = set(POSE_COLUMNS)
    return [k for k, name in enumerate(names)
            if name in exact or re.fullmatch(r"(len|stroke)\d+_mm", name)]


def format_rows(rows: np.ndarray, fmt: str = "%.10g") -> str:
    """CSV text of ``rows (n, c)``: each value as ``fmt``, comma-separated, a line per row.
    ``"%.Pg"`` of numbers (P at most 12: the trajectory tables' :data:`TRAJECTORY_FORMAT`) is
    formatted by a compiled loop, with exactly Python's text."""
    rows = np.atleast_2d(rows)
    if rows.size == 0:
        return ""
    precision = _G_FORMAT.get(fmt)
    if precision is not None and rows.dtype.kind in "iuf":
        from . import kernels

        if precision <= kernels.G_MAX_PRECISION and kernels.enabled():
            return kernels.format_g(rows, precision)
    line = ",".join([fmt] * rows.shape[1])
    return "\n".join(line % tuple(row) for row in rows.tolist()) + "\n"


def format_trajectory(table: np.ndarray, names=None) -> str:
    """CSV text of trajectory rows (columns ``names``, by default :data:`TRAJECTORY_COLUMNS`):
    every value as :data:`TRAJECTORY_FORMAT`, except the :func:`exact_columns` (the pose, the
    leg lengths and strokes), written as the shortest text that reads back as the same float64
    (Python's ``repr``), compiled where the kernels are."""
    table = np.atleast_2d(np.asarray(table, dtype=np.float64))
    if table.size == 0:
        return ""
    exact = exact_columns((TRAJECTORY_COLUMNS if names is None else names)[:table.shape[1]])
    from . import kernels

    if kernels.enabled():
        styles = np.full(table.shape[1], _G_FORMAT[TRAJECTORY_FORMAT])
        styles[exact] = kernels.REPR
        return kernels.format_table(table, styles)
    formats = [TRAJECTORY_FORMAT] * table.shape[1]
    for k in exact:
        formats[k] = "%r"
    line = ",".join(formats)
    return "".join(line % tuple(row) + "\n" for row in table.tolist())


_G_FORMAT = {f"%.{p}g": p for p in range(1, 18)}
"""``"%.Pg"`` formats and their precision: :func:`format_rows` hands those up to
:data:`hexaplan.kernels.G_MAX_PRECISION` to the compiled formatter."""


def write_csv(path: str | Path, header: list[str], rows: np.ndarray, fmt: str = "%.10g") -> Path:
    return atomic_write(path, ",".join(header) + "\n" + (format_rows(rows, fmt) if len(rows) else ""))


MAX_JSON_DEPTH = 64
"""Deepest nesting accepted in a JSON input file."""


def _depth_ok(text: str, limit: int = MAX_JSON_DEPTH) -> bool:
    """True when brackets outside strings nest at most ``limit`` deep (checked before
    parsing, so that a hostile file cannot exhaust the parser's recursion)."""
    depth, in_string, escape = 0, False, False
    for ch in text:
        if in_string:
            if escape:
                escape = False
            elif ch == "\\":
                escape = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return False
        elif ch in "]}":
            depth -= 1
    return True


def read_json(path: str | Path, missing: str = "no such file") -> Any:
    """Parse a JSON file; a missing, unreadable, malformed or too deeply nested file is a
    :class:`UserError` that names it (``missing`` says what a missing file means)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{path}: {missing}") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, not a file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read: {exc}") from None
    if not _depth_ok(text):
        raise UserError(f"{path}: not valid JSON: nested more than {MAX_JSON_DEPTH} deep")
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise UserError(f"{path}: not valid JSON: {exc.msg} at line {exc.lineno}") from None
    except _DuplicateKey as exc:
        # which of the two is meant is not clear (json keeps the last); hexaplan writes none
        raise UserError(f"{path}: the key {printable(str(exc.args[0])[:60])!r} appears twice in "
                        "one object; which one is meant is not clear") from None
    except (RecursionError, ValueError) as exc:
        raise UserError(f"{path}: not valid JSON: {str(exc)[:80]}") from None


class _DuplicateKey(Exception):
    pass


def _unique_keys(pairs: list) -> dict:
    out = dict(pairs)
    if len(out) != len(pairs):
        seen: set = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKey(key)
            seen.add(key)
    return out


# ---------------------------------------------------------------------------------------------
# decision vectors and solutions


def _scale(layout: Layout) -> np.ndarray:
    """Per-variable factor from interface units to SI."""
    return np.concatenate([np.tile(POSE_SCALE, layout.n_free), np.ones(layout.n_times)])


def decision_to_interface(layout: Layout, x) -> np.ndarray:
    """Decision vector(s) from SI to interface units (mm, deg, s)."""
    return np.asarray(x, dtype=float) / _scale(layout)


def decision_from_interface(layout: Layout, x) -> np.ndarray:
    return np.asarray(x, dtype=float) * _scale(layout)


def spline_to_dict(layout: Layout, spline: Spline, row: int = 0) -> dict:
    """The SPEC solution record (control points, knots, duration) of one spline, mm/deg/s."""
    k = layout.degree
    free = spline.control[row, 3:3 + layout.n_free] / POSE_SCALE
    return {"control_points": free.tolist(),
            "knots": spline.knots[row, k + 1:-(k + 1)].tolist(),
            "duration": float(spline.duration[row])}


def solution_to_dict(problem: Problem, x, evaluation: Evaluation | None = None, row: int = 0,
                     extra: dict | None = None, config: Config | None = None,
                     certified: np.ndarray | None = None) -> dict:
    """The SPEC solution record of decision vector ``x`` (SI), in mm/deg/s, with its
    objectives and utilisations, and the resolved config it was planned for."""
    return spline_record(problem, decode(problem.layout, x), evaluation, row, extra, config,
                         certified)


def spline_record(problem: Problem, spline: Spline, evaluation: Evaluation | None = None,
                  row: int = 0, extra: dict | None = None, config: Config | None = None,
                  certified: np.ndarray | None = None) -> dict:
    """:func:`solution_to_dict` of a spline as it is (its own knots, no decoding rule)."""
    out: dict[str, Any] = spline_to_dict(problem.layout, spline)
    if evaluation is not None:
        out["objectives"] = dict(zip(problem.objective_names,
                                     map(float, evaluation.objectives_out[row])))
        out["utilisation"] = evaluation.utilisation_dict(row)
        out["energies_J"] = dict(zip(("absolute", "net", "regenerative"),
                                     map(float, evaluation.energies[row])))
        out["feasible"] = bool(evaluation.feasible[row])
    if certified is not None:
        out["certified_utilisation"] = dict(zip(problem.names, map(float, certified)))
    if extra:
        out.update(extra)
    if config is not None:
        out["config"] = config_to_toml(config)
        out["config_digest"] = config_digest(config)
    return out


def front_index(data) -> int | None:
    """The ``front_index`` a solution record gives (a whole number), else None."""
    index = data.get("front_index") if isinstance(data, dict) else None
    return index if isinstance(index, int) and not isinstance(index, bool) else None


def _all_numbers(value) -> bool:
    """True for a number or nested lists of numbers (no strings, no booleans)."""
    if isinstance(value, list):
        return all(_all_numbers(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


MAX_COORDINATE = 1e9
"""Largest magnitude of a control-point coordinate (mm or deg) or a time (s) in a file."""


def _numbers(value, path: str, where: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = None
    if _all_numbers(value):
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            arr = None
    want = (f"a list of {shape[0]} rows of {shape[1]} finite numbers" if len(shape) == 2
            else f"a list of {shape[0]} finite numbers" if shape else "a finite number")
    if arr is None or arr.shape != shape or not np.isfinite(arr).all():
        raise UserError(f"{where}: {path} must be {want}, got {_brief(value)}")
    if np.abs(arr).max(initial=0.0) > MAX_COORDINATE:
        raise UserError(f"{where}: {path} must be at most {MAX_COORDINATE:g} in magnitude "
                        f"(mm, deg or s), got {_brief(value)}")
    return arr


def _brief(value) -> str:
    try:
        text = json.dumps(value) if not isinstance(value, float) or math.isfinite(value) else str(value)
    except (ValueError, RecursionError):
        text = str(type(value).__name__)
    return shortened(printable(text))


@dataclass(frozen=True)
class SolutionFile:
    """A solution record read back: its motion (interface units) and, when hexaplan wrote
    it, the resolved config it was planned for."""

    data: dict
    where: str
    config: Config | None

    def spline(self, layout: Layout) -> Spline:
        """The motion exactly as the file gives it (its own knots), checked against
        ``layout`` (the machine and task it is judged on)."""
        return _spline_of(layout, self.data, self.where)

    def x(self, layout: Layout) -> np.ndarray:
        """The decision vector (SI) of the file's motion."""
        return solution_from_dict(layout, self.data, self.where)


def as_written(layout: Layout, spline: Spline) -> Spline:
    """The spline that a solution file written from ``spline`` reads back as: its control
    points go to mm and deg and back, which moves a few percent of them by a unit in the
    last place. What hexaplan writes beside a solution file (a run's trajectory tables) and
    what the Python API exports is this spline, so that ``evaluate`` and ``export`` of the
    saved file give the same numbers to the last digit."""
    return _spline_of(layout, spline_to_dict(layout, spline), "a solution")


def _spline_of(layout: Layout, data: Any, where: str) -> Spline:
    x = solution_from_dict(layout, data, where)
    nf = 6 * layout.n_free
    return make_spline(layout, x[None, :nf].reshape(1, layout.n_free, 6), x[None, nf:-1], x[-1:])


def solution_from_dict(layout: Layout, data: Any, where: str) -> np.ndarray:
    """Decision vector (SI) of a solution record; every field checked."""
    if not isinstance(data, dict):
        raise UserError(f"{where}: a solution must be a JSON object with control_points, knots "
                        "and duration")
    if "sequence" in data and "control_points" not in data:
        raise UserError(f"{where}: a sequence solution; "
                        + option("this command works on one move (plot, simulate, evaluate "
                                 "and export take a sequence's stages)",
                                 "load_solution takes one move (hexaplan.load_sequence reads "
                                 "a sequence)")
                        + ", or give a stage's own solution "
                        "(DIR/stages/NN-name/trajectories/*.json)")
    for key in ("control_points", "knots", "duration"):
        if key not in data:
            raise UserError(f"{where}: missing key {key}")
    n_knots = layout.n_times - 1
    rows = data["control_points"]
    if (isinstance(rows, list) and rows and len(rows) != layout.n_free
            and all(isinstance(r, list) and len(r) == 6 for r in rows)):
        raise UserError(f"{where}: has {len(rows)} free control points, the config it is judged "
                        f"on {layout.n_free} (trajectory.free_control_points): judge it on the "
                        "config it was planned for")
    ctrl = _numbers(rows, "control_points", where, (layout.n_free, 6))
    knots = _numbers(data["knots"], "knots", where, (n_knots,))
    if isinstance(data["duration"], bool):
        raise UserError(f"{where}: duration must be a positive number (s), got {_brief(data['duration'])}")
    duration = float(_numbers(data["duration"], "duration", where, ()))
    if duration <= 0:
        raise UserError(f"{where}: duration must be a positive number (s), got {duration:g}")
    if n_knots and (knots[0] <= 0 or np.any(np.diff(knots) < 0) or knots[-1] >= duration):
        raise UserError(f"{where}: knots must satisfy 0 < t_1 <= ... <= t_{n_knots} < duration, "
                        f"got {knots.tolist()} with duration {duration:g}")
    return np.concatenate([(ctrl * POSE_SCALE).ravel(), knots, [duration]])


def config_digest_problem(data: dict, config: Config) -> str | None:
    """Why a file's embedded ``config`` cannot be trusted, or None: its ``config_digest`` does
    not match it, or is missing (every file hexaplan writes with a config records its digest,
    so a missing one was removed, and a config edited with it, raised limits say, would
    otherwise judge the motion unnoticed). The digest catches edits and damage; it is no
    signature."""
    digest = data.get("config_digest")
    if digest is None:
        return "the embedded config has no config_digest (hexaplan records one with every config it writes)"
    if digest != config_digest(config):
        return "the embedded config does not match its config_digest"
    return None


def check_config_digest(data: dict, config: Config, where: str,
                        remedy: str | None = None) -> None:
    """Refuse (:class:`UserError`) a file whose embedded config :func:`config_digest_problem`
    finds untrustworthy; the message ends with ``remedy`` (default: judge it on a config of
    one's own, ``--config`` or ``config=`` as the caller names it)."""
    problem = config_digest_problem(data, config)
    if problem:
        if remedy is None:
            remedy = ("judge the motion on a config of your own with "
                      + option("--config", "config="))
        raise UserError(f"{where}: {problem}, so the file was edited or damaged; {remedy}")


def read_solution(path: str | Path, layout: Layout | None = None, *,
                  untrusted: list | None = None):
    """Read a solution JSON file.

    Returns a :class:`SolutionFile` (with ``layout`` given: its decision vector, SI, for
    compatibility). The embedded config, if any, is parsed and its digest checked: a missing
    or wrong digest is refused, or, with a list ``untrusted`` given (the caller judges the
    motion on a config of its own), the embedded config is dropped and why is appended there.
    """
    data = read_json(path, "no such solution file")
    where = Path(path).name
    if not isinstance(data, dict):
        raise UserError(f"{where}: a solution must be a JSON object with control_points, knots "
                        "and duration")
    config = None
    if "config" in data:
        text = data["config"]
        if not isinstance(text, str):
            raise UserError(f"{where}: config must be the TOML text of the planned-for config")
        config = parse_config(text, f"{where} (its config)")
        if untrusted is None:
            check_config_digest(data, config, where)
        elif (problem := config_digest_problem(data, config)) is not None:
            untrusted.append(problem)
            config = None
    sol = SolutionFile(data=data, where=where, config=config)
    if layout is not None:
        return sol.x(layout)
    return sol


def config_differences(a: Config, b: Config, limit: int = 4) -> list[str]:
    """Dotted keys in which two configs differ as machines and tasks (the optimiser settings
    and the reference points do not count); at most ``limit`` of them, then ``...``."""
    da, db = config_dict(a), config_dict(b)
    out: list[str] = []

    def walk(x, y, path):
        if isinstance(x, dict) and isinstance(y, dict):
            for key in list(x) + [k for k in y if k not in x]:
                walk(x.get(key), y.get(key), f"{path}.{key}" if path else key)
        elif x != y:
            out.append(path)

    for section in ("mechanism", "limits", "task", "trajectory", "objectives"):
        walk(da.get(section), db.get(section), section)
    return out[:limit] + (["..."] if len(out) > limit else [])


# ---------------------------------------------------------------------------------------------
# trajectories and fronts


def trajectory_rows(problem: Problem, prof) -> np.ndarray:
    """Rows of the trajectory CSV (interface units) of a one-motion profile."""
    from .constraints.clearance import pair_distances
    from .constraints.conditioning import condition_numbers
    from .constraints.joint_angles import joint_angles
    from .units import DEG

    mech = problem.mechanism
    pose = prof.pose[0, :, 0, :] / POSE_SCALE
    legs = prof.lengths[0] / MM                                    # (s, 4, 6)
    force = prof.force[0]
    power = force * prof.lengths[0, :, 1, :]
    per_leg = np.stack([legs[:, 0], legs[:, 1], legs[:, 2], legs[:, 3], force, power], axis=-1)
    angles = np.stack([joint_angles(prof, mech, "base")[0], joint_angles(prof, mech, "platform")[0]],
                      axis=-1) / DEG
    clearance = (pair_distances(prof, mech)[0].min(axis=1) - mech.leg_diameter) / MM
    cond = condition_numbers(prof, mech)[0]
    n = len(pose)
    return np.concatenate([prof.t[0][:, None], pose, per_leg.reshape(n, -1),
                           angles.reshape(n, -1), clearance[:, None], cond[:, None]], axis=1)


def write_trajectory(path: str | Path, problem: Problem, spline: Spline, samples,
                     fmt: str = TRAJECTORY_FORMAT, sink: Callable[[np.ndarray], None] | None = None) -> int:
    """Write the SPEC trajectory CSV of one spline at ``samples``, block by block (bounded
    memory); returns the number of rows. ``sink(rows)`` is given each block of rows as
    computed (full precision, before the CSV's rounding), in order."""
    from .profile import profile_blocks

    rows = 0
    with atomic_writer(path) as fh:
        fh.write(",".join(TRAJECTORY_COLUMNS) + "\n")
        for part, prof in profile_blocks(problem.machine, spline, samples):
            table = trajectory_rows(problem, prof)
            if part.start > 0:
                table = table[1:]                  # blocks overlap by one sample
            if sink is not None:
                sink(table)
            fh.write(format_trajectory(table) if fmt == TRAJECTORY_FORMAT
                     else format_rows(table, fmt))
            rows += len(table)
    return rows


def front_order(problem: Problem) -> list[int]:
    """Where each front CSV column comes from in ``[objectives, utilisations, decision values,
    certified utilisations]`` (the problem's order): first what SPEC lays out (the three
    objectives, the five actuator utilisations, the decision values), so that a reader that
    takes the columns by position finds them there; then the added columns: any further
    objective, the further limits' utilisations, the certified utilisations."""
    from .constraints import REQUIRED
    from .objectives import OBJECTIVE_NAMES

    n_obj, n_lim = len(problem.objectives), len(problem.constraints)
    objectives = [i for i, n in enumerate(problem.objective_names) if n in OBJECTIVE_NAMES]
    actuator = [n_obj + i for i, k in enumerate(problem.names) if k in REQUIRED]
    decisions = list(range(n_obj + n_lim, n_obj + n_lim + problem.layout.n_var))
    first = objectives + actuator + decisions
    taken = set(first)
    added = [i for i in range(n_obj + 2 * n_lim + problem.layout.n_var) if i not in taken]
    return first + added


def front_header(problem: Problem) -> list[str]:
    """Front CSV columns (:func:`front_order`): objectives, one utilisation per constraint
    (``util_<key>``: the peak on the certification grid), the decision values (mm, deg, s),
    one certified utilisation per constraint (``certified_<key>``: the bound over every
    instant)."""
    layout = problem.layout
    names = ["x", "y", "z", "alpha", "beta", "gamma"]
    units = ["mm", "mm", "mm", "deg", "deg", "deg"]
    ctrl = [f"d{i + 3}_{n}_{u}" for i in range(layout.n_free) for n, u in zip(names, units)]
    times = [f"time{i + 1}_s" for i in range(layout.n_times)]
    columns = (list(problem.objective_names) + [f"util_{u}" for u in problem.names] + ctrl
               + times + [f"certified_{u}" for u in problem.names])
    return [columns[i] for i in front_order(problem)]
