"""The machine moving: its joints and each leg's utilisation at chosen instants.

:func:`machine_frames` evaluates a solution (with the Python model: the same rows as a
trajectory CSV) at the instants of an animation and returns where the joints are and how hard
each leg works. A leg's utilisation at an instant is its largest ratio to a limit among
:data:`LEG_LIMITS` (stroke, velocity, acceleration, jerk, force) and, when the config sets one,
the leg-length range; the report's machine view (``machine.js``) colours by the same rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Frames", "machine_frames", "leg_utilisation", "LEG_LIMITS", "frame_times",
           "up_axis", "view_basis"]

LEG_LIMITS = (("stroke", "stroke"), ("vel", "velocity"), ("acc", "acceleration"),
              ("jerk", "jerk"), ("force", "force"))
"""``(record key, limit key)`` of the per-leg limits a leg's colour reflects."""


def up_axis(gravity, base_joints, start_position) -> tuple[int, int]:
    """Which axis of {S} the 3-D views draw vertical, and which way is up: ``(axis, sign)``,
    the axis (0, 1, 2 for x, y, z) nearest to minus ``gravity``, and ``sign`` +1 when up is
    along it, -1 when against it. Without gravity (a machine in orbit), up is from the base
    joints' centroid to the platform's start position (mm in {S}); the paper's machine
    (gravity along -y) gives ``(1, 1)``."""
    g = np.asarray(gravity, dtype=float)
    up = -g if np.linalg.norm(g) > 0 else (np.asarray(start_position, dtype=float)[:3]
                                           - np.asarray(base_joints, dtype=float).mean(axis=0))
    if not np.all(np.isfinite(up)) or not np.any(up):
        return 1, 1
    axis = int(np.argmax(np.abs(up)))
    return axis, 1 if up[axis] > 0 else -1


def view_basis(up: tuple[int, int]) -> np.ndarray:
    """The 3-D views' drawing frame for ``up = (axis, sign)`` (:func:`up_axis`): rows are the
    unit vectors, in {S}, of right, up and out of the screen (right-handed: out = right x up);
    right is the first other axis of {S}. The identity for the paper's machine. The report's
    machine view gets these rows as they are; ``hexaplan animate`` draws right, minus out and
    up as its plot's x, y and z."""
    axis, sign = up
    e = np.eye(3)
    right, vertical = e[0 if axis != 0 else 1], sign * e[axis]
    return np.stack([right, vertical, np.cross(right, vertical)])


@dataclass(frozen=True)
class Frames:
    """The machine at ``n`` instants (interface units).

    Attributes
    ----------
    t : (n,) array
        Motion time of each frame (s).
    base : (6, 3) array
        Base joint centres ``A_i`` in {S} (mm).
    top : (n, 6, 3) array
        Platform joint centres ``p + R B_i`` in {S} (mm).
    origin : (n, 3) array
        The platform frame's origin (mm).
    lengths : (n, 6) array
        Leg lengths (mm).
    util : (n, 6) array
        Each leg's largest utilisation at that instant.
    by : (n, 6) array of str
        The limit it is largest against.
    trace : (m, 3) array
        The platform origin's path over the whole motion (mm).
    """

    t: np.ndarray
    base: np.ndarray
    top: np.ndarray
    origin: np.ndarray
    lengths: np.ndarray
    util: np.ndarray
    by: np.ndarray
    trace: np.ndarray


def leg_utilisation(legs: dict, limits: dict) -> tuple[np.ndarray, np.ndarray]:
    """Each leg's largest ratio to a limit, instant by instant.

    Parameters
    ----------
    legs : dict of str to (n, 6) array
        As :attr:`hexaplan.report.records.Trajectory.legs` (``stroke``, ``vel``, ``acc``,
        ``jerk``, ``force``, ``len``).
    limits : dict
        Limit settings (interface units) keyed like the utilisations; ``leg_length`` is a
        ``[min, max]`` range.

    Returns
    -------
    util : (n, 6) array
    by : (n, 6) array of str
        The limit key of each largest ratio.
    """
    names, ratios = [], []
    for key, lim in LEG_LIMITS:
        value = limits.get(lim)
        if value is not None and key in legs and float(value) > 0:
            names.append(lim)
            ratios.append(np.abs(legs[key]) / float(value))
    span = limits.get("leg_length")
    if span is not None:
        lo, hi = map(float, span)
        names.append("leg_length")
        ratios.append(np.abs(legs["len"] - 0.5 * (lo + hi)) / (0.5 * (hi - lo)))
    stack = np.stack(ratios)                                   # (q, n, 6)
    k = np.argmax(stack, axis=0)
    return np.take_along_axis(stack, k[None], axis=0)[0], np.asarray(names)[k]


def frame_times(duration: float, fps: float, speed: float) -> np.ndarray:
    """Motion times of the frames of a video at ``fps`` that plays ``speed`` times as fast as
    the motion: every ``speed / fps`` s from 0, and the last instant ``t_f`` itself."""
    step = speed / fps
    n = int(np.floor(duration / step + 1e-9))
    t = np.arange(n + 1) * step
    return t if abs(t[-1] - duration) <= 1e-9 * max(duration, 1.0) else np.append(t, duration)


def machine_frames(problem, spline, t) -> Frames:
    """The machine at the times ``t (n,)`` of one spline, with the Python model.

    Parameters
    ----------
    problem : hexaplan.problem.Problem
    spline : hexaplan.trajectory.Spline
        A batch of one.
    t : (n,) array
        Times in ``[0, t_f]`` (s).
    """
    from ..io import TRAJECTORY_COLUMNS
    from ..kinematics import leg_vectors
    from ..units import MM, pose_to_si
    from .records import evaluate_table, leg_quantities, limit_info

    mech = problem.mechanism
    zero = np.asarray(mech.stroke_zero) / MM
    rows = evaluate_table(problem, spline, np.asarray(t, dtype=float))
    times, pose, legs = leg_quantities(rows, list(TRAJECTORY_COLUMNS), zero)
    base = np.asarray(mech.base) / MM
    top = leg_vectors(mech, pose_to_si(pose)) / MM + base
    limits = {k: v.setting for k, v in limit_info(problem.constraints).items()}
    util, by = leg_utilisation(legs, limits)
    duration = float(spline.duration[0])
    path = evaluate_table(problem, spline, np.linspace(0.0, duration, 240))
    return Frames(t=times, base=base, top=top, origin=pose[:, :3], lengths=legs["len"],
                  util=util, by=by, trace=path[:, 1:4])
