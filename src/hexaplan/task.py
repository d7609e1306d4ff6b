"""What a task demands of the machine, before any trajectory: reachability, stroke, statics and
the lower bounds on motion time and on leg jerk.

* **Time.** Every leg must travel ``|dl_i|`` from rest to rest. Under the velocity,
  acceleration and jerk limits the fastest such 1-DOF move takes ``T_i`` (computed with ruckig,
  the jerk-limited time-optimal trajectory generator); all legs move together, so no
  trajectory is faster than ``max_i T_i`` (9.74 s on the paper's task, leg 4).
* **Jerk.** A rest-to-rest move of length ``D`` in time ``T`` needs a jerk of at least
  ``32 D / T^3`` somewhere (the bang-bang jerk profile ``+j, -j, -j, +j`` in four equal
  quarters reaches ``D = j T^3 / 32``); at the largest allowed duration this bounds the
  smoothest possible motion (0.0197 mm/s^3 on the paper's task).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Config
from .dynamics import static_forces
from .errors import UserError
from .kinematics import jacobian, leg_lengths
from .mechanism import Mechanism
from .units import MM, pose_to_si

__all__ = ["TaskReport", "analyse_task", "rest_to_rest_time", "validate_task"]


def rest_to_rest_time(distance: float, velocity: float, acceleration: float, jerk: float) -> float:
    """Duration (s) of the time-optimal jerk-limited rest-to-rest move of ``distance``.

    Computed by ruckig (any consistent units).
    """
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    if distance == 0:
        return 0.0
    inp = InputParameter(1)
    inp.current_position = [0.0]
    inp.target_position = [abs(float(distance))]
    inp.max_velocity = [velocity]
    inp.max_acceleration = [acceleration]
    inp.max_jerk = [jerk]
    traj = Trajectory(1)
    result = Ruckig(1).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig failed: {result}")
    return float(traj.duration)


@dataclass(frozen=True)
class TaskReport:
    """The demands of one task (SI)."""

    start_lengths: np.ndarray
    goal_lengths: np.ndarray
    travel: np.ndarray
    """(6,) ``|l_i(goal) - l_i(start)|`` (m)."""
    stroke_start: np.ndarray
    stroke_goal: np.ndarray
    """(6,) stroke ``l_i - l_i(home)`` at start and goal (m)."""
    static_start: np.ndarray
    static_goal: np.ndarray
    """(6,) actuator forces holding the platform still (N)."""
    leg_min_times: np.ndarray
    """(6,) each leg's jerk-limited rest-to-rest minimum time (s)."""
    min_time: float
    """No motion is faster (s)."""
    min_time_leg: int
    """Index (0-based) of the leg that sets ``min_time``."""
    min_jerk: float
    """No motion within the longest allowed duration is smoother (max leg jerk, m/s^3)."""
    max_duration: float


def analyse_task(config: Config, mech: Mechanism) -> TaskReport:
    """Leg lengths, stroke, statics and lower bounds of ``config``'s task."""
    start, goal = pose_to_si(config.task.start), pose_to_si(config.task.goal)
    ls, lg = leg_lengths(mech, start), leg_lengths(mech, goal)
    travel = np.abs(lg - ls)
    lim = config.limits
    times = np.array([rest_to_rest_time(d / MM, lim.velocity, lim.acceleration, lim.jerk)
                      for d in travel])
    t_max = config.trajectory.time_bounds[1]
    return TaskReport(
        start_lengths=ls, goal_lengths=lg, travel=travel,
        stroke_start=ls - mech.stroke_zero, stroke_goal=lg - mech.stroke_zero,
        static_start=static_forces(mech, start), static_goal=static_forces(mech, goal),
        leg_min_times=times, min_time=float(times.max()), min_time_leg=int(times.argmax()),
        min_jerk=float(32.0 * travel.max() / t_max**3), max_duration=t_max,
    )


def validate_task(config: Config, mech: Mechanism) -> None:
    """Refuse a mechanism or task that cannot work, naming why (raises :class:`UserError`).

    Checks: six distinct base joints and six distinct platform joints; at home, start and goal
    every leg has positive length and the Jacobian is not singular; start and goal lie within
    the stroke limit; a largest allowed duration no shorter than the fastest possible motion.
    """
    src = config.source
    for name, pts in (("mechanism.base_joints", mech.base), ("mechanism.platform_joints",
                                                               mech.platform)):
        gaps = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(6)
        if (gaps < 1e-6).any():
            i, j = np.argwhere(gaps < 1e-6)[0]
            raise UserError(f"{src}: {name}: joints {i + 1} and {j + 1} coincide")
    for label in ("home", "start", "goal"):
        pose = pose_to_si(getattr(config.task, label))
        lengths = leg_lengths(mech, pose)
        if (lengths < 1e-6).any():
            raise UserError(f"{src}: task.{label}: leg {int(np.argmin(lengths)) + 1} has zero length")
        sv = np.linalg.svd(jacobian(mech, pose), compute_uv=False)
        if sv[-1] < 1e-9 * sv[0]:
            raise UserError(f"{src}: task.{label}: the mechanism is singular at this pose "
                            f"(Jacobian condition number {sv[0] / max(sv[-1], 1e-300):.3g})")
        if label != "home":
            stroke = np.abs(lengths - mech.stroke_zero) / MM
            worst = int(np.argmax(stroke))
            if stroke[worst] > config.limits.stroke:
                raise UserError(f"{src}: task.{label} needs {stroke[worst]:.1f} mm of stroke on "
                                f"leg {worst + 1}; the limit is {config.limits.stroke:g}")
    lim = config.limits
    travel = np.abs(leg_lengths(mech, pose_to_si(config.task.goal))
                    - leg_lengths(mech, pose_to_si(config.task.start))) / MM
    worst = int(np.argmax(travel))
    fastest = rest_to_rest_time(travel[worst], lim.velocity, lim.acceleration, lim.jerk)
    t_max = config.trajectory.time_bounds[1]
    if fastest > t_max:
        raise UserError(f"{src}: trajectory.time_bounds allow at most {t_max:g} s, but leg "
                        f"{worst + 1} needs at least {fastest:.3f} s to travel {travel[worst]:.2f} mm "
                        f"under the velocity, acceleration and jerk limits")
