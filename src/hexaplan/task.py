"""What a task demands of the machine, before any trajectory, and whether it can be done.

:func:`validate_task` refuses (with a one-line :class:`~hexaplan.errors.UserError` that says
which pose, which leg or joint, and by how much) a task that no motion can do:

* a mechanism whose base or platform joints coincide;
* a goal whose leg lengths are the start's: the start itself (no motion), the start's pose
  with an angle turned by whole revolutions (no hexapod turns its platform a full turn), or
  another pose with the same leg lengths (another assembly mode);
* an end pose (home, start, goal) where a leg has no length, the Jacobian is singular, the
  static actuator force exceeds the force limit or is not finite, or any active constraint
  (stroke, leg length, joint angles, clearance, conditioning) is violated or used to within
  :data:`ON_LIMIT` of the limit (no motion that rests on a limit can be certified within it);
* a goal in another assembly mode: on the straight path from the start (a line in pose
  coordinates) a platform joint crosses the plane of the base joints or a base joint crosses
  the plane of the platform joints, relative to the side it is on at home;
* a straight path that crosses a singular pose (the Jacobian's determinant changes sign, or
  it becomes singular);
* a largest allowed duration shorter than the fastest possible motion.

:func:`analyse_task` reports the demands: leg lengths, stroke and statics at both ends, every
constraint's peak along the straight path, and the lower bounds:

* **Time.** Every leg must travel ``|dl_i|`` from rest to rest. Under the velocity,
  acceleration and jerk limits the fastest such 1-DOF move takes ``T_i`` (computed with ruckig,
  the jerk-limited time-optimal trajectory generator); all legs move together, so no
  trajectory is faster than ``max_i T_i`` (9.74 s on the paper's task, leg 4). A constraint
  may bound the time too (:meth:`~hexaplan.constraints.base.Constraint.time_floor`: a limit
  on the platform's speed, say); the bound is the largest floor.
* **Jerk.** A rest-to-rest move of length ``D`` in time ``T`` needs a jerk of at least
  ``32 D / T^3`` somewhere (the bang-bang jerk profile ``+j, -j, -j, +j`` in four equal
  quarters reaches ``D = j T^3 / 32``); at the largest allowed duration this bounds the
  smoothest possible motion (0.0197 mm/s^3 on the paper's task).
* **Energy scale.** The quasi-static work of the straight path, ``sum_i int |tau_i| |dl_i|``
  with the static forces: the energy a slow motion along it spends. The hypervolume box
  (:func:`hypervolume_box`) uses ``[0, 2 x`` this ``]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .config import Config, as_config, printable
from .constraints import build_constraints
from .constraints.conditioning import condition_numbers
from .dynamics import static_forces
from .errors import UserError
from .kinematics import jacobian, leg_lengths
from .mechanism import Mechanism, require_mechanism
from .units import MM, pose_to_si
from .text import apart, beside, exact, sig

__all__ = ["TaskReport", "analyse_task", "rest_to_rest_time", "validate_task", "validate_machine",
           "hypervolume_box", "straight_path", "static_profile", "PATH_SAMPLES"]

PATH_SAMPLES = 401
"""Poses on the straight path at which ``check`` judges it."""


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
    try:
        result = Ruckig(1).calculate(inp, traj)
    except RuntimeError as exc:
        result = exc
    if result not in (Result.Working, Result.Finished):
        raise UserError(f"limits: ruckig cannot find the fastest move of {abs(distance):g} mm "
                        f"under {velocity:g} mm/s, {acceleration:g} mm/s^2, {jerk:g} mm/s^3 "
                        f"({result})")
    return float(traj.duration)


def straight_path(start: np.ndarray, goal: np.ndarray, n: int = PATH_SAMPLES) -> np.ndarray:
    """``(n, 6)`` poses on the line from ``start`` to ``goal`` in pose coordinates (SI)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return start + s * (goal - start)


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
    energy_scale: float
    """Quasi-static work of the straight path (J)."""
    path_peaks: dict
    """``{constraint key: (peak |ratio| on the straight path, component index, value in
    interface units at that peak)}`` of every active geometric constraint (those a slow
    motion along the straight path must respect whatever its timing)."""
    path_condition: tuple = (1.0, 0.0)
    """``(largest condition number of the scaled Jacobian on the straight path, where: its
    fraction of the way from the start)``, whether or not ``limits.condition_number`` is set."""
    time_floors: dict = field(default_factory=dict)
    """``{constraint key: lower bound on time (s)}`` of the active constraints that give one
    (:meth:`~hexaplan.constraints.base.Constraint.time_floor`); ``min_time`` is the largest
    of these and the legs' floor."""
    timing_only: tuple = ()
    """Keys of the active limits on rates that give no floor and no check on the straight
    path: only a planned motion is judged on them."""

    @property
    def min_time_by(self) -> str | None:
        """The constraint key whose floor is ``min_time``; None when the legs' travel under
        the velocity, acceleration and jerk limits sets it."""
        if not self.time_floors:
            return None
        key = max(self.time_floors, key=self.time_floors.get)
        return key if self.time_floors[key] > float(self.leg_min_times.max()) else None


def _static_work(mech: Mechanism, poses: np.ndarray) -> float:
    """``sum_i int |tau_i| |dl_i|`` along ``poses`` (trapezoidal), static forces."""
    tau = static_forces(mech, poses)
    lengths = leg_lengths(mech, poses)
    dl = np.abs(np.diff(lengths, axis=0))
    mean = 0.5 * (np.abs(tau[1:]) + np.abs(tau[:-1]))
    work = float((mean * dl).sum())
    return work if np.isfinite(work) else float("inf")


METRES_REACH = 0.01
"""A task pose whose position is within this fraction of the home pose's distance from the
origin reads as one typed in metres (the home pose in mm)."""


def metres_reach(poses, home) -> tuple[float, float] | None:
    """``(largest |position| of poses (n, 6), the home pose's distance from the origin)``,
    in the poses' own unit, when every position is within :data:`METRES_REACH` of that
    distance (poses typed in metres beside a home pose in mm); else None."""
    reach = float(np.abs(np.asarray(poses, dtype=float)[..., :3]).max())
    home_reach = float(np.linalg.norm(np.asarray(home, dtype=float)[:3]))
    return (reach, home_reach) if reach < METRES_REACH * home_reach else None


def _metres_hint(pose, home, name: str) -> str:
    """``"; are task.goal's positions in metres? ..."`` when ``pose`` (mm, deg) is near the
    origin next to a home pose far from it (:func:`metres_reach`), else ``""``."""
    found = metres_reach(np.asarray(pose, dtype=float)[None], home)
    if found is None:
        return ""
    home_reach = found[1]
    xyz = ", ".join(f"{v:g}" for v in pose[:3])
    mm = ", ".join(f"{1000.0 * v:g}" for v in pose[:3])
    return (f"; are {name}'s positions in metres? poses are in mm and deg ({xyz} m would "
            f"be {mm} mm; the home pose is {sig(home_reach, 4)} mm from the origin)")


def metres_task_hint(config: Config, mech: Mechanism) -> str:
    """``"are the task's positions in metres? ..."`` when the whole task (home, start and goal:
    every pose of it) lies within :data:`METRES_REACH` of the joints' distance from the origin
    and the home pose's positions read in metres, a thousand times larger, would leave the
    machine far better conditioned (:data:`METRES_BETTER`; a task typed wholly in metres sits
    the platform in the base's plane, where the legs lie flat) or hold it at rest within the
    force limit that it exceeds as given; else ``""``. (A task in metres beside a home pose in
    mm is :func:`metres_reach`'s.)"""
    poses = np.array([config.task.home, config.task.start, config.task.goal]
                     + [st.pose for st in config.task.stages], dtype=float)
    joints = np.concatenate([mech.base, mech.platform]) / MM
    scale = float(np.linalg.norm(joints, axis=1).max())
    if not np.abs(poses[:, :3]).max() < METRES_REACH * scale:
        return ""
    home = poses[0].copy()
    read = home.copy()
    read[:3] *= 1e3
    with np.errstate(all="ignore"):
        kappa = [float(condition_numbers(static_profile(mech, pose_to_si(p)[None]), mech)[0].max())
                 for p in (home, read)]
        force = [float(np.abs(static_forces(mech, pose_to_si(p))).max()) for p in (home, read)]
    kappa = [k if np.isfinite(k) else np.inf for k in kappa]
    limit = float(config.limits.force)
    held = not force[0] <= limit and force[1] <= limit
    if not (kappa[1] * METRES_BETTER < kappa[0] or held):
        return ""
    xyz = ", ".join(f"{v:g}" for v in home[:3])
    mm = ", ".join(f"{1000.0 * v:g}" for v in home[:3])
    return (f"are the task's positions in metres? poses are in mm and deg, and every one of "
            f"them is within {sig(np.abs(poses[:, :3]).max(), 3)} mm of the origin, where the "
            f"joints are up to {scale:.4g} mm from it (the home pose's {xyz} m would be "
            f"{mm} mm, where " + (f"the legs hold the machine with {force[1]:.4g} N at "
                                  f"most, within the {limit:g} N limit" if held else
                                  f"the scaled Jacobian's condition number is {kappa[1]:.3g} "
                                  f"instead of {kappa[0]:.3g}") + ")")


METRES_BETTER = 10.0
""":func:`metres_task_hint` asks when reading the home pose in metres divides its condition
number by more than this."""


STATIC_COMPILED = 4096
"""Poses from which a static profile uses the compiled kernels: fewer (a check's poses and
its straight path of :data:`PATH_SAMPLES`) take numpy a few milliseconds, where loading the
kernels takes about a second in a new process (``hexaplan check`` then loads no numba)."""


def static_profile(mech: Mechanism, poses: np.ndarray):
    """A static profile (no motion) of ``poses (n, 6)`` (SI): one motion of ``n`` samples at
    rest, its forces the static ones, for the geometric constraints and static checks (in
    numpy below :data:`STATIC_COMPILED` poses)."""
    from .kinematics import motion
    from .profile import Profile
    from .trajectory import Samples

    n = len(poses)
    pose = np.zeros((6, 4, n))
    pose[:, 0] = poses.T
    m = motion(mech, pose)
    lengths = np.moveaxis(m.lengths, -1, 0)[None]
    return Profile(samples=Samples(t=np.zeros((1, n)), span=np.zeros((1, n), int),
                                   weights=np.zeros((1, n)), valid=np.ones((1, n), bool)),
                   pose=np.moveaxis(pose, -1, 0).transpose(0, 2, 1)[None], lengths=lengths,
                   force=static_forces(mech, poses)[None],
                   legs=np.transpose(m.legs[:, :, 0], (2, 1, 0))[None],
                   rotation=np.transpose(m.rotation[:, :, 0], (2, 0, 1))[None],
                   compiled=n >= STATIC_COMPILED)


def _geometric(config: Config, mech: Mechanism):
    """The active constraints that do not depend on timing (all but rates and the force)."""
    return [c for c in build_constraints(config, mech) if c.time_exponent == 0]


LEG_FLOOR_KEYS = ("velocity", "acceleration", "jerk")
"""The limits whose joint floor on time :func:`analyse_task` computes from the legs' travel;
the force is judged at rest at the ends."""


def _time_floors(config: Config, mech: Mechanism, start, goal) -> tuple[dict, tuple]:
    """``({key: floor (s)}, timing-only keys)`` of the active constraints: the floors they give
    (:meth:`~hexaplan.constraints.base.Constraint.time_floor`), and the limits on rates
    (besides :data:`LEG_FLOOR_KEYS` and the force) that give none."""
    floors, timing = {}, []
    for c in build_constraints(config, mech):
        floor = c.time_floor(start, goal)
        if floor is not None and float(floor) > 0:
            floors[c.key] = float(floor)
        elif c.time_exponent not in (0, None) and c.key not in LEG_FLOOR_KEYS:
            timing.append(c.key)
    return floors, tuple(timing)


def analyse_task(config: Config, mech: Mechanism) -> TaskReport:
    """Leg lengths, stroke, statics, straight-path peaks and lower bounds of the task (a
    single move: for a sequence, analyse each of :func:`hexaplan.config.stage_configs`)."""
    config, mech = as_config(config), require_mechanism(mech, "analyse_task")
    start, goal = pose_to_si(config.task.start), pose_to_si(config.task.goal)
    ls, lg = leg_lengths(mech, start), leg_lengths(mech, goal)
    travel = np.abs(lg - ls)
    lim = config.limits
    times = np.array([rest_to_rest_time(d / MM, lim.velocity, lim.acceleration, lim.jerk)
                      for d in travel])
    t_max = config.trajectory.time_bounds[1]
    path = straight_path(start, goal)
    prof = static_profile(mech, path)
    peaks = {}
    for c in _geometric(config, mech):
        r = np.abs(c.ratio(prof)[0])
        r = np.where(np.isnan(r), np.inf, r)
        s, k = np.unravel_index(int(np.argmax(r)), r.shape)
        peaks[c.key] = (float(r[s, k]), int(k), float(c.values(prof)[0, s, k]))
    kappa = np.nan_to_num(condition_numbers(prof, mech)[0], nan=np.inf)
    worst = int(np.argmax(kappa))
    floors, timing = _time_floors(config, mech, start, goal)
    return TaskReport(
        start_lengths=ls, goal_lengths=lg, travel=travel,
        stroke_start=ls - mech.stroke_zero, stroke_goal=lg - mech.stroke_zero,
        static_start=static_forces(mech, start), static_goal=static_forces(mech, goal),
        leg_min_times=times, min_time=max([float(times.max()), *floors.values()]),
        min_time_leg=int(times.argmax()),
        min_jerk=float(32.0 * travel.max() / t_max**3), max_duration=t_max,
        energy_scale=_static_work(mech, path), path_peaks=peaks,
        path_condition=(float(kappa[worst]), worst / max(len(path) - 1, 1)),
        time_floors=floors, timing_only=timing,
    )


def hypervolume_box(report: TaskReport, config: Config) -> list[dict]:
    """The task's own normalisation box of the hypervolume (interface units), one entry per
    objective (:meth:`hexaplan.objectives.Objective.box`): time from its lower bound to the
    largest duration, energy from 0 to twice the quasi-static work of the straight path, log10
    jerk from the jerk floor to the jerk limit. An objective without a range of its own has an
    empty one (``lo = hi = 0``): it does not count in the hypervolume."""
    from .objectives import make_objectives

    box = []
    for o in make_objectives(config.objectives.energy, config.objectives.extra):
        b = o.box(report, config) or {"lo": 0.0, "hi": 0.0}
        box.append({"name": o.name, "lo": b["lo"], "hi": b["hi"], "log": o.log})
    return box


MOVE_NAMES = {"home": "task.home", "start": "task.start", "goal": "task.goal"}
"""What a single move's refusals call its poses."""


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and unit normal of the best-fit plane of ``points (n, 3)``."""
    centre = points.mean(axis=0)
    return centre, np.linalg.svd(points - centre)[2][-1]


def _percent(x: float) -> str:
    return f"{100 * x:.0f}%"


def assembly_crossing(mech: Mechanism, poses: np.ndarray, home: np.ndarray):
    """The first of the poses ``(n, 6)`` (SI) in another assembly mode than ``home``: a joint
    on the other side of the other end's joint plane. ``(sample, "platform joint" or "base
    joint", joint index, the plane in words)``, or None."""
    from .rotations import rotation_matrix

    a0, nb = _plane(mech.base)
    b0, npl = _plane(mech.platform)
    scale = max(np.ptp(mech.base, axis=0).max(), np.ptp(mech.platform, axis=0).max(), 1e-9)

    def platform_in_base(poses):
        rot = rotation_matrix(poses[..., 3:], mech.euler)
        joints = poses[..., None, :3] + np.einsum("...ab,ib->...ia", rot, mech.platform)
        return (joints - a0) @ nb                       # (..., 6) signed distances

    def base_in_platform(poses):
        rot = rotation_matrix(poses[..., 3:], mech.euler)
        rel = mech.base - poses[..., None, :3]
        local = np.einsum("...ba,...ib->...ia", rot, rel)
        return (local - b0) @ npl

    for what, side, plane in (("platform joint", platform_in_base, "the plane of the base joints"),
                              ("base joint", base_in_platform, "the plane of the platform joints")):
        ref = side(home)
        clear = np.abs(ref) > 1e-6 * scale
        crossed = (np.sign(side(poses)) != np.sign(ref)) & clear
        if crossed.any():
            s, i = np.argwhere(crossed)[0]
            return int(s), what, int(i), plane
    return None


def _assembly_mode(config: Config, mech: Mechanism, path: np.ndarray, home: np.ndarray,
                   names: dict[str, str] = MOVE_NAMES) -> None:
    """Refuse a straight path on which a joint crosses the other end's joint plane, or the
    Jacobian's determinant changes sign (a singular pose between start and goal); ``names``
    are what the refusal calls the poses (:func:`stage_names`)."""
    src = config.source
    crossing = assembly_crossing(mech, path, home)
    if crossing is not None:
        s, what, i, plane = crossing
        if s == 0:
            raise UserError(f"{src}: {names['start']} is in another assembly mode than the "
                            f"home pose: {what} {i + 1} is on the other side of {plane}")
        raise UserError(f"{src}: {names['goal']} is in another assembly mode: on the "
                        f"straight path from the start, {what} {i + 1} crosses {plane} at "
                        f"{_percent(s / (len(path) - 1))} of the way (relative to the home "
                        "pose)")
    J = jacobian(mech, path)
    rows = np.prod(np.linalg.norm(J, axis=-1), axis=-1)
    det = np.linalg.det(J) / np.where(rows > 0, rows, 1.0)
    sign = np.sign(det)
    bad = np.flatnonzero((sign != sign[0]) | (np.abs(det) < 1e-10) | ~np.isfinite(det))
    if len(bad):
        s = int(bad[0])
        sv = np.linalg.svd(J[s], compute_uv=False)
        cond = sv[0] / sv[-1] if sv[-1] > 0 else np.inf
        raise UserError(f"{src}: the straight path from {names['start']} to {names['goal']} "
                        f"crosses a singular pose at {_percent(s / (len(path) - 1))} of the way (the "
                        f"Jacobian's determinant changes sign; condition number {cond:.3g} "
                        "there)")


def validate_task(config: Config, mech: Mechanism) -> None:
    """Refuse a mechanism or task that cannot work, naming why (raises :class:`UserError`);
    see the module docstring for the checks. A sequence is valid when every stage is (each
    named in the message by its stage). When the machine's numbers also look like a unit
    mistake (:mod:`hexaplan.plausibility`), the refusal says so: the mistake is the likely
    cause (gravity in mm/s^2 asks for a thousand times the static force)."""
    config, mech = as_config(config), require_mechanism(mech, "validate_task")
    try:
        if config.task.stages:
            from .config import stage_configs

            for k, (st, stage) in enumerate(zip(config.task.stages, stage_configs(config))):
                _validate_move(stage, mech, f"stage {k + 1}'s time_bounds" if st.time_bounds
                               else "trajectory.time_bounds", names=stage_names(k))
        else:
            _validate_move(config, mech)
    except UserError as exc:
        from .plausibility import unit_notes

        try:
            notes = unit_notes(config, mech)
        except Exception:                       # the refusal itself is what matters
            notes = []
        if not notes:
            raise
        raise UserError("; ".join([str(exc)] + [f"note: {n}" for n in notes])) from None


def stage_names(k: int) -> dict[str, str]:
    """What stage ``k``'s (0-based) refusals call its poses: its goal is the stage's pose, its
    start the previous stage's (or the task's start), counted from 1 as ``check`` does."""
    return {"home": "task.home", "start": "task.start" if k == 0 else f"stage {k}'s pose",
            "goal": f"stage {k + 1}'s pose"}


def validate_machine(config: Config, mech: Mechanism) -> None:
    """Refuse (one-line :class:`UserError`) a machine that no motion can be judged on, whatever
    the task: two base or two platform joints at the same point."""
    for name, pts in (("mechanism.base_joints", mech.base), ("mechanism.platform_joints",
                                                               mech.platform)):
        gaps = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(6)
        if (gaps < 1e-6).any():
            i, j = np.argwhere(gaps < 1e-6)[0]
            raise UserError(f"{config.source}: {name}: joints {i + 1} and {j + 1} coincide; each "
                            "leg has a joint of its own, so the paired joints of a 6-3 or 3-3 "
                            "design need their own centres (a built double joint's are a few "
                            "mm apart)")


def _validate_move(config: Config, mech: Mechanism, bounds_key: str = "trajectory.time_bounds",
                   names: dict[str, str] = MOVE_NAMES) -> None:
    """:func:`validate_task` of a single move; ``bounds_key`` names where its time bounds were
    set (a stage of a sequence may set its own) and ``names`` what its refusals call the home,
    start and goal poses (:func:`stage_names`)."""
    src = config.source
    validate_machine(config, mech)
    lim = config.limits
    travel = np.abs(leg_lengths(mech, pose_to_si(config.task.goal))
                    - leg_lengths(mech, pose_to_si(config.task.start))) / MM
    if travel.max() < 1e-9:                                  # mm: no leg moves
        _same_legs(config, mech, names)
    geometric = _geometric(config, mech)
    for label in ("home", "start", "goal"):
        pose = pose_to_si(getattr(config.task, label))
        name = names[label]
        lengths = leg_lengths(mech, pose)
        if (lengths < 1e-6).any():
            raise UserError(f"{src}: {name}: leg {int(np.argmin(lengths)) + 1} has zero length")
        sv = np.linalg.svd(jacobian(mech, pose), compute_uv=False)
        if sv[-1] < 1e-9 * sv[0]:
            raise UserError(f"{src}: {name}: the mechanism is singular at this pose "
                            f"(Jacobian condition number {sv[0] / max(sv[-1], 1e-300):.3g})")
        if label == "home":
            continue
        # a pose typed in metres beside a home pose in mm: every refusal of it asks
        hint = _metres_hint(getattr(config.task, label), config.task.home, name)
        stroke = np.abs(lengths - mech.stroke_zero) / MM
        worst = int(np.argmax(stroke))
        # within ON_LIMIT of a limit, either side, is on it (below); beyond it, the refusal
        # shows as many digits as it takes to read beyond it
        if stroke[worst] > lim.stroke * (1.0 + ON_LIMIT):
            raise UserError(f"{src}: {name} needs {apart(stroke[worst], lim.stroke)} mm of "
                            f"stroke on leg {worst + 1}; the limit is {exact(lim.stroke)} mm"
                            + hint)
        if stroke[worst] >= lim.stroke * (1.0 - ON_LIMIT):
            raise _on_limit(src, name, f"leg {worst + 1} at its full stroke "
                                        f"({beside(stroke[worst], lim.stroke)} mm of "
                                        f"{exact(lim.stroke)})")
        tau = static_forces(mech, pose)
        if not np.isfinite(tau).all():
            raise UserError(f"{src}: {name}: the static actuator forces are not finite "
                            "(check the masses, loads and gravity)")
        k = int(np.argmax(np.abs(tau)))
        if abs(tau[k]) > lim.force * (1.0 + ON_LIMIT):
            raise UserError(f"{src}: {name} needs a static force of "
                            f"{apart(abs(tau[k]), lim.force, 6, 'g')} N on actuator {k + 1}, "
                            f"{apart(100 * abs(tau[k]) / lim.force, 100.0)}% of the force "
                            f"limit {exact(lim.force)} N" + hint)
        if abs(tau[k]) >= lim.force * (1.0 - ON_LIMIT):
            raise _on_limit(src, name, f"actuator {k + 1} at the force limit "
                                        f"({beside(abs(tau[k]), lim.force)} N of "
                                        f"{exact(lim.force)}) at rest")
        prof = static_profile(mech, pose[None])
        for c in geometric:
            if c.key == "stroke":
                continue
            r = np.abs(c.ratio(prof)[0, 0])
            r = np.where(np.isnan(r), np.inf, r)
            j = int(np.argmax(r))
            if r[j] >= 1.0 - ON_LIMIT:
                value = float(c.values(prof)[0, 0, j])
                which = c.component_labels()[j]
                if not np.isfinite(r[j]):
                    raise UserError(f"{src}: {name}: the {c.label} of {which} is not defined "
                                    f"there (its ratio to the limit is {c.ratio(prof)[0, 0, j]})"
                                    "; is the pose singular, or the constraint's ratio wrong?")
                if r[j] <= 1.0 + ON_LIMIT:
                    raise _on_limit(src, name, f"the {c.label} of {which} on its limit "
                                                f"({value:.6g} {c.unit}".rstrip() + ")")
                text = apart(value, nearest_limit(c, value), 4, "g")
                raise UserError(f"{src}: {name}: {c.label} of {which} is {text} "
                                f"{c.unit}".rstrip() + f"; the limit is {_limit_text(c)} "
                                f"(utilisation {apart(r[j], 1.0, 3)})" + hint)
    home = pose_to_si(config.task.home)
    start, goal = pose_to_si(config.task.start), pose_to_si(config.task.goal)
    _assembly_mode(config, mech, straight_path(start, goal), home, names)
    worst = int(np.argmax(travel))
    fastest = rest_to_rest_time(travel[worst], lim.velocity, lim.acceleration, lim.jerk)
    t_max = config.trajectory.time_bounds[1]
    if fastest > t_max:
        raise UserError(f"{src}: {bounds_key} allow at most {t_max:g} s, but leg "
                        f"{worst + 1} needs at least {sig(fastest, 4)} s to travel {sig(travel[worst], 5)} mm "
                        f"under the velocity, acceleration and jerk limits")
    for c in build_constraints(config, mech):
        floor = c.time_floor(start, goal)
        if floor is not None and float(floor) > t_max:
            raise UserError(f"{src}: {bounds_key} allow at most {t_max:g} s, but the {c.label} "
                            f"limit ({_limit_text(c)}) needs at least {sig(float(floor), 4)} s "
                            "for this move")


def _same_legs(config: Config, mech: Mechanism, names: dict[str, str] = MOVE_NAMES) -> None:
    """Refuse a goal whose leg lengths are the start's, naming which case it is: the same pose
    (no motion), the same pose with an angle turned by whole revolutions, or another pose
    with the same leg lengths (another assembly mode of the mechanism)."""
    from .rotations import rotation_matrix

    src = config.source
    start_name, goal_name = names["start"], names["goal"]
    start, goal = pose_to_si(config.task.start), pose_to_si(config.task.goal)
    same_place = np.abs(goal[:3] - start[:3]).max() / MM < 1e-9
    same_turn = np.abs(rotation_matrix(goal[3:], mech.euler)
                       - rotation_matrix(start[3:], mech.euler)).max() < 1e-12
    if same_place and same_turn:
        if np.abs(goal[3:] - start[3:]).max() < 1e-12:
            raise UserError(f"{src}: {goal_name} equals {start_name}: there is no motion to plan "
                            "(a wait at a pose is a stage's dwell)")
        raise UserError(f"{src}: {goal_name} is {start_name} with its angles turned by whole "
                        "revolutions: every leg ends at its start length, and a hexapod cannot "
                        "turn its platform a full revolution; give the goal's angles within half "
                        "a turn of the start's")
    _assembly_mode(config, mech, straight_path(start, goal), pose_to_si(config.task.home), names)
    raise UserError(f"{src}: {goal_name} is another pose with the leg lengths of {start_name} "
                    "(another assembly mode of the mechanism): the legs cannot take the "
                    "platform from one to the other")


ON_LIMIT = 1e-10
"""An end pose whose use of a limit is within this fraction of it is *on* the limit: no motion
that starts or ends there can be certified within it (the certificate bounds each stretch
between two samples by the larger end value plus a positive term), so the task is refused."""


def _on_limit(src: str, name: str, what: str) -> UserError:
    return UserError(f"{src}: {name} puts {what}: a motion cannot start or end exactly on "
                     f"a limit and be certified within it; move {name} inside the limit")


def nearest_limit(c, value: float) -> float:
    """The number of constraint ``c``'s limit nearest ``value`` (a range's end), for a value
    written with the digits it takes to read on its own side (:func:`hexaplan.text.apart`,
    :func:`hexaplan.text.sig`); NaN, which they leave alone, for a limit that is no number."""
    ends = c.setting if c.kind == "range" else (c.setting,)
    try:
        return min((float(e) for e in ends), key=lambda e: abs(e - float(value)))
    except (TypeError, ValueError):
        return float("nan")


def _limit_text(c) -> str:
    if c.kind == "range":
        lo, hi = c.setting
        return f"[{lo:g}, {hi:g}] {c.unit}"
    if c.key == "leg_clearance":
        return f"at least {c.setting:g} {c.unit}"
    return f"{c.setting:g} {c.unit}".rstrip()


def describe_mechanism(config: Config) -> str:
    """The mechanism's name, safe to print (control characters escaped)."""
    return printable(config.mechanism.name)
