"""Solution, trajectory and front files (SPEC "Files"), all in interface units, all written
atomically: to a temporary name in the same folder, then renamed, so a reader or an
interruption never sees half a file.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UserError
from .problem import ENERGIES, OBJECTIVES, UTILISATIONS, Evaluation, Problem, profile
from .trajectory import Layout, decode, uniform_samples
from .units import MM, POSE_SCALE

__all__ = ["atomic_write", "write_json", "write_csv", "solution_to_dict", "read_solution", "read_json",
           "solution_from_dict", "decision_to_interface", "decision_from_interface",
           "trajectory_table", "TRAJECTORY_COLUMNS", "front_header", "format_rows"]

POSE_COLUMNS = ["t_s", "x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg"]
LEG_QUANTITIES = ["len{i}_mm", "vel{i}_mm_s", "acc{i}_mm_s2", "jerk{i}_mm_s3", "force{i}_N",
                  "power{i}_W"]
TRAJECTORY_COLUMNS = POSE_COLUMNS + [q.format(i=i) for i in range(1, 7) for q in LEG_QUANTITIES]


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise UserError(f"{path}: cannot write: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8", "newline": ""})) as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())          # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise UserError(f"{path}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def format_rows(rows: np.ndarray, fmt: str = "%.10g") -> str:
    rows = np.atleast_2d(rows)
    line = ",".join([fmt] * rows.shape[1])
    return "\n".join(line % tuple(row) for row in rows.tolist()) + "\n"


def write_csv(path: str | Path, header: list[str], rows: np.ndarray, fmt: str = "%.10g") -> Path:
    return atomic_write(path, ",".join(header) + "\n" + (format_rows(rows, fmt) if len(rows) else ""))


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


def solution_to_dict(layout: Layout, x, evaluation: Evaluation | None = None, row: int = 0,
                     extra: dict | None = None) -> dict:
    """The SPEC solution record of decision vector ``x`` (SI), in mm/deg/s."""
    spline = decode(layout, x)
    k = layout.degree
    free = spline.control[0, 3:3 + layout.n_free] / POSE_SCALE
    out: dict[str, Any] = {
        "control_points": free.tolist(),
        "knots": spline.knots[0, k + 1:-(k + 1)].tolist(),
        "duration": float(spline.duration[0]),
    }
    if evaluation is not None:
        out["objectives"] = dict(zip(OBJECTIVES, map(float, evaluation.objectives_out[row])))
        out["utilisation"] = dict(zip(UTILISATIONS, map(float, evaluation.utilisation[row])))
        out["energies_J"] = dict(zip(ENERGIES, map(float, evaluation.energies[row])))
        out["feasible"] = bool(evaluation.feasible[row])
    if extra:
        out.update(extra)
    return out


def _all_numbers(value) -> bool:
    """True for a number or nested lists of numbers (no strings, no booleans)."""
    if isinstance(value, list):
        return all(_all_numbers(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _numbers(value, path: str, where: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = None
    if _all_numbers(value):
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            arr = None
    if arr is None or arr.shape != shape or not np.isfinite(arr).all():
        want = (f"a list of {shape[0]} rows of {shape[1]} finite numbers" if len(shape) == 2
                else f"a list of {shape[0]} finite numbers" if shape else "a finite number")
        raise UserError(f"{where}: {path} must be {want}, got {_brief(value)}")
    return arr


def _brief(value) -> str:
    text = json.dumps(value) if not isinstance(value, float) or math.isfinite(value) else str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def solution_from_dict(layout: Layout, data: Any, where: str) -> np.ndarray:
    """Decision vector (SI) of a solution record; every field checked."""
    if not isinstance(data, dict):
        raise UserError(f"{where}: a solution must be a JSON object with control_points, knots "
                        "and duration")
    for key in ("control_points", "knots", "duration"):
        if key not in data:
            raise UserError(f"{where}: missing key {key}")
    n_knots = layout.n_times - 1
    ctrl = _numbers(data["control_points"], "control_points", where, (layout.n_free, 6))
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


def read_json(path: str | Path, missing: str = "no such file") -> Any:
    """Parse a JSON file; a missing, unreadable or malformed file is a :class:`UserError`
    that names it (``missing`` says what a missing file means)."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"{path}: {missing}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise UserError(f"{path}: not valid JSON: {exc.msg} at line {exc.lineno}") from None


def read_solution(path: str | Path, layout: Layout) -> np.ndarray:
    """Read a solution JSON file; returns its decision vector (SI)."""
    data = read_json(path, "no such solution file")
    return solution_from_dict(layout, data, Path(path).name)


# ---------------------------------------------------------------------------------------------
# trajectories and fronts


def trajectory_table(problem: Problem, x, rate: float, min_samples: int = 2) -> tuple[np.ndarray, Evaluation]:
    """The SPEC trajectory table of one solution sampled at ``rate`` Hz (interface units),
    and its evaluation on the same grid."""
    from .problem import score

    spline = decode(problem.layout, x)
    samples = uniform_samples(spline, rate, min_samples)
    prof = profile(problem, spline, samples)
    pose = prof.pose[0, :, 0, :] / POSE_SCALE
    legs = prof.lengths[0] / MM                                    # (s, 4, 6)
    force = prof.force[0]
    power = force * prof.lengths[0, :, 1, :]
    per_leg = np.stack([legs[:, 0], legs[:, 1], legs[:, 2], legs[:, 3], force, power], axis=-1)
    table = np.concatenate([samples.t[0][:, None], pose, per_leg.reshape(len(pose), -1)], axis=1)
    return table, score(problem, prof, spline)


def front_header(layout: Layout) -> list[str]:
    """Front CSV columns: objectives, utilisations, then the decision values (mm, deg, s)."""
    names = ["x", "y", "z", "alpha", "beta", "gamma"]
    units = ["mm", "mm", "mm", "deg", "deg", "deg"]
    ctrl = [f"d{i + 3}_{n}_{u}" for i in range(layout.n_free) for n, u in zip(names, units)]
    times = [f"time{i + 1}_s" for i in range(layout.n_times)]
    return list(OBJECTIVES) + [f"util_{u}" for u in UTILISATIONS] + ctrl + times
