"""Run a planned motion on the MuJoCo model of its machine under a tracking controller.

:func:`simulate` starts the model at rest at the plan's start pose (loops closed exactly),
lets it settle there under the controller (``settle``, 0.2 s by default), then, from
``t = 0``, every control period reads the six leg lengths and rates, commands the forces of
:mod:`hexaplan.sim.controller` (held for the period) and steps MuJoCo. The plan, the
simulated state and the forces are recorded at every control instant in a
:class:`SimulationResult`; :mod:`hexaplan.sim.output` writes it to files.

The simulated machine may differ from the planned one (``mass_error``): the controller always
uses the planned machine's model, as a real controller would.
"""

from __future__ import annotations

import dataclasses
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from ..config import Config
from ..dynamics import inverse_dynamics, static_forces
from ..errors import UserError
from ..problem import Problem, make_problem
from ..rotations import angles_near, rotation_matrix, vee
from ..text import expected_number, sig
from ..trajectory import Spline, evaluate, samples_at
from ..units import DEG, MM
from .controller import CONTROLLERS, DAMPING, POSES, Gains, default_bandwidth, pd_gains
from .model import MachineModel, build_model, joint_state, loop_gaps, platform_state, require_mujoco

__all__ = ["SimulationResult", "simulate", "simulate_sequence", "simulate_run_folder",
           "is_sequence_solution",
           "RUN_NAMES",
           "DEFAULT_RATE", "SETTLE", "MAX_STEPS"]

DEFAULT_RATE = 1000.0
"""Default controller rate (Hz)."""
RUN_NAMES = ("min_time", "min_energy", "min_jerk")
"""The trajectories of a run folder that :func:`simulate_run_folder` simulates."""
SETTLE = 0.2
"""Default settling time before the motion (s)."""
MAX_STEPS = 50_000_000
"""Most simulation steps one run may take (about 7 hours of simulated time)."""
LOST_SHARE = 0.1
"""A platform position error above this share of the narrowest slide range is a lost track
(:attr:`SimulationResult.lost_track`)."""
LOST_ANGLE = np.radians(10.0)
"""An angle error above this (rad) is a lost track."""


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """One simulated run: the plan and the simulated machine at every control instant (SI).

    ``n`` is the number of control instants (both ends included).
    """

    t: np.ndarray
    """(n,) time (s)."""
    plan_pose: np.ndarray
    """(n, 6) planned pose (m, rad)."""
    sim_pose: np.ndarray
    """(n, 6) simulated platform pose (m, rad; the angles unwrapped next to the plan's)."""
    plan_lengths: np.ndarray
    """(n, 6) planned leg lengths (m)."""
    sim_lengths: np.ndarray
    """(n, 6) simulated leg lengths (m), ``l(home)`` plus the slide position."""
    feedforward: np.ndarray
    """(n, 6) feed-forward force commanded for the hold interval that starts here (N; zero
    for ``pd``)."""
    planned_force: np.ndarray
    """(n, 6) hexaplan's computed-torque force of the plan at the middle of that interval (N)."""
    static_force: np.ndarray
    """(n, 6) hexaplan's static force at the same pose (N)."""
    feedback: np.ndarray
    """(n, 6) PD force computed at this instant (N)."""
    force: np.ndarray
    """(n, 6) force applied over the interval: feed-forward, feedback and noise, clipped to
    the force limit (N)."""
    position_error: np.ndarray
    """(n,) distance between the planned and the simulated platform origin (m)."""
    angle_error: np.ndarray
    """(n,) angle of the rotation from the planned to the simulated orientation (rad)."""
    loop_gap: np.ndarray
    """(n,) largest gap of the six loop equalities (m)."""
    base_angle: np.ndarray
    """(n, 6) simulated base joint angles (rad, from the neutral axes)."""
    platform_angle: np.ndarray
    """(n, 6) simulated platform joint angles (rad)."""
    energy: float
    """``sum_i int |tau_i l_i'| dt`` of the applied forces and simulated leg rates (J)."""
    plan_energy: float
    """The plan's energy under the same (absolute) definition, hexaplan's evaluation (J)."""
    controller: str
    gains: Gains
    mass_error: float
    force_noise: float
    seed: int
    rate: float
    """Controller rate (Hz, the control period a whole number of time steps)."""
    timestep: float
    duration: float
    """The plan's duration ``t_f`` (s)."""
    hold: float
    """Time simulated after ``t_f`` holding the goal (s)."""
    settle: float
    """Time (s) the machine held the start pose under the controller before ``t = 0``."""
    wall_s: float
    """Wall time of the run (s)."""
    diverged: bool
    """The simulation went unstable (MuJoCo reported a bad state) and was stopped."""
    machine: MachineModel = field(repr=False)
    force_limit: float = 0.0
    """The config's force limit (N)."""
    limits: Mapping[str, float | None] = field(default_factory=dict)
    """Joint-angle limits (deg) of the config, None when not set."""
    names: Mapping[str, str] = field(default_factory=dict)
    """Provenance: machine name, config source, solution."""

    @property
    def leg_error(self) -> np.ndarray:
        """(n, 6) simulated minus planned leg length (m)."""
        return self.sim_lengths - self.plan_lengths

    @property
    def dynamic_force(self) -> np.ndarray:
        """(n, 6) dynamic part of the planned force: planned minus static (N)."""
        return self.planned_force - self.static_force

    @property
    def feedback_ratio(self) -> float:
        """Largest ``|feedback|`` over the largest ``|dynamic part of the planned force|``."""
        dyn = float(np.abs(self.dynamic_force).max(initial=0.0))
        fb = float(np.abs(self.feedback).max(initial=0.0))
        return fb / dyn if dyn > 0 else math.inf

    @property
    def slide(self) -> np.ndarray:
        """(n, 6) simulated slide position, the stroke ``l_i - l_i(home)`` (m)."""
        return self.sim_lengths - np.asarray(self.machine.mechanism.stroke_zero)

    @property
    def lost_track(self) -> bool:
        """True when the simulated platform left the plan: a position error above
        :data:`LOST_SHARE` of the narrowest slide range, or an angle error above
        :data:`LOST_ANGLE` (a loop that tracks is micrometres off; one too soft for its load,
        or unstable, drifts away without diverging numerically)."""
        lo, hi = np.asarray(self.machine.slide_range, dtype=float).T
        if not len(self.t):
            return False
        return bool(self.position_error.max() > LOST_SHARE * float(np.min(hi - lo))
                    or self.angle_error.max() > LOST_ANGLE)

    def end_stop(self, slide: np.ndarray | None = None) -> dict:
        """The simulated legs against their end stops (the model's slide ranges: the stroke
        limit, within the leg-length range when set): the smallest margin to a stop (m;
        negative: through it, MuJoCo's limits being stiff but not rigid), on which leg
        (1-based), at which stop (``"retracted"``, ``"extended"``) and when. ``slide``:
        :attr:`slide`, when the caller has it."""
        lo, hi = np.asarray(self.machine.slide_range, dtype=float).T
        slide = self.slide if slide is None else slide
        if not slide.size:
            return {"margin": math.inf, "leg": 1, "stop": "retracted", "t": 0.0, "slide": 0.0,
                    "range": (float(lo[0]), float(hi[0]))}
        below, above = slide - lo, hi - slide
        margin = np.minimum(below, above)
        row, leg = divmod(int(np.argmin(margin)), 6)
        return {"margin": float(margin[row, leg]), "leg": leg + 1,
                "stop": "retracted" if below[row, leg] <= above[row, leg] else "extended",
                "t": float(self.t[row]), "slide": float(slide[row, leg]),
                "range": (float(lo[leg]), float(hi[leg]))}

    def summary(self) -> dict:
        """The ``simulation.json`` record (mm, deg, N, J, s)."""
        import mujoco

        from .. import __version__

        sim_seconds = float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0
        limit = self.force_limit
        peak = float(np.abs(self.force).max(initial=0.0))
        rel = (self.energy - self.plan_energy) / self.plan_energy if self.plan_energy else math.nan
        slide = self.slide
        stop = self.end_stop(slide)
        out = {
            "max_position_error_mm": float(self.position_error.max() / MM),
            "max_angle_error_deg": float(self.angle_error.max() / DEG),
            "max_leg_error_mm": float(np.abs(self.leg_error).max() / MM),
            "final_position_error_mm": float(self.position_error[-1] / MM),
            "final_angle_error_deg": float(self.angle_error[-1] / DEG),
            "feedback_ratio": _finite(self.feedback_ratio),
            "max_feedback_N": float(np.abs(self.feedback).max()),
            "max_dynamic_force_N": float(np.abs(self.dynamic_force).max()),
            "peak_force_N": peak,
            "force_limit_N": limit,
            "force_utilisation": peak / limit if limit else None,
            "saturated": bool(peak >= limit * (1 - 1e-12)) if limit else False,
            "energy_J": float(self.energy),
            "plan_energy_J": float(self.plan_energy),
            "energy_relative_difference": _finite(rel),
            "max_loop_gap_mm": float(self.loop_gap.max() / MM),
            "max_base_joint_angle_deg": float(self.base_angle.max() / DEG),
            "max_platform_joint_angle_deg": float(self.platform_angle.max() / DEG),
            "base_joint_angle_limit_deg": self.limits.get("base_joint_angle"),
            "platform_joint_angle_limit_deg": self.limits.get("platform_joint_angle"),
            "min_stroke_mm": float(slide.min(initial=math.inf) / MM),
            "max_stroke_mm": float(slide.max(initial=-math.inf) / MM),
            "end_stop_margin_mm": _finite(stop["margin"] / MM),
            "end_stop": {"leg": stop["leg"], "stop": stop["stop"], "t_s": stop["t"],
                         "stroke_mm": stop["slide"] / MM,
                         "range_mm": [v / MM for v in stop["range"]]},
            "reached_end_stop": bool(stop["margin"] <= 0.0),
            "lost_track": self.lost_track,
            "timestep_s": self.timestep,
            "rate_Hz": self.rate,
            "duration_s": self.duration,
            "hold_s": self.hold,
            "settle_s": self.settle,
            "simulated_s": sim_seconds,
            "wall_s": self.wall_s,
            "wall_per_simulated_s": self.wall_s / sim_seconds if sim_seconds > 0 else None,
            "diverged": self.diverged,
            "controller": self.controller,
            "gains": self.gains.to_dict(),
            "mass_error": self.mass_error,
            "force_noise_N": self.force_noise,
            "seed": self.seed,
            "samples": int(len(self.t)),
            "machine": self.names.get("machine", self.machine.mechanism.name),
            "config": self.names.get("config"),
            "solution": self.names.get("solution"),
            "versions": {"hexaplan": __version__, "mujoco": mujoco.__version__,
                         "numpy": np.__version__},
        }
        return out


def _finite(value: float):
    return float(value) if math.isfinite(value) else None


def _check(value, name: str, *, positive=False, nonnegative=False, above=None) -> float:
    # a number, not whatever float() takes: mass_error=True simulated a machine twice as heavy
    # and rate="500" was taken, where export refuses it
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise UserError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0) or (nonnegative and v < 0) or (
            above is not None and v <= above):
        want = (expected_number("positive" if positive else "nonnegative", v)
                if positive or nonnegative else
                f"a {'finite ' if not math.isfinite(v) else ''}number greater than {above:g}"
                if above is not None else "a finite number")
        raise UserError(f"{name} must be {want}, got {value!r}")
    return v


def _angles(mech, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base and platform joint angles ``(n, 6)`` (rad) at simulated poses."""
    legs = pos[:, None, :] + np.einsum("nab,ib->nia", rot, mech.platform) - mech.base
    s = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    base = np.arccos(np.clip(np.einsum("nia,ia->ni", s, mech.base_axes), -1.0, 1.0))
    local = np.einsum("nab,nia->nib", rot, s)                     # R^T s
    plat = np.arccos(np.clip(np.einsum("nib,ib->ni", local, mech.platform_axes), -1.0, 1.0))
    return base, plat


def simulate(solution, spline: Spline | None = None, *, controller: str = "feedforward-pd",
             mass_error: float = 0.0, force_noise: float = 0.0, rate: float = DEFAULT_RATE,
             seed: int = 0, bandwidth: float | None = None, damping: float = DAMPING,
             hold: float = 0.0, settle: float = SETTLE, problem: Problem | None = None,
             progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Simulate a planned motion on the MuJoCo model of its machine.

    Parameters
    ----------
    solution : Solution, path, OpenSolution or Config
        A solution (:func:`hexaplan.load_solution`, a member of a plan's front), a solution
        file's path, an opened solution (:func:`hexaplan.solutions.open_solution`), or a
        config with ``spline`` given; the motion is simulated on its own config's machine.
    spline : Spline, optional
        A batch of one spline (required with a config; overrides the solution's).
    controller : {"feedforward-pd", "pd"}
        Computed-torque feed-forward plus PD, or PD alone (:mod:`hexaplan.sim.controller`).
    mass_error : float
        The simulated payload (or platform, without a payload) is ``1 + mass_error`` times as
        heavy as planned (mass and inertia).
    force_noise : float
        Standard deviation (N) of Gaussian noise added to every commanded force at every
        update, independently per leg.
    rate : float
        Controller rate (Hz), at most ``1 / timestep``; the control period is rounded to a
        whole number of time steps.
    seed : int
        Seed of the noise generator (``numpy.random.default_rng``).
    bandwidth : float, optional
        PD bandwidth ``f`` (Hz); default ``min(20, rate / 50)``, lowered where the lightest
        joint-space mode of the machine needs it to keep the sampled loop stable
        (:func:`hexaplan.sim.controller.stable_bandwidth`).
    damping : float
        PD damping ratio.
    hold : float
        Time (s) simulated after the end of the motion, holding the goal.
    settle : float
        Time (s) the machine holds the start pose under the controller (static feed-forward
        and PD, no noise) before the motion starts at ``t = 0``: the soft loop equalities and,
        with ``pd``, the controller take up the load, as on a machine that is switched on
        before it moves. 0: the motion starts from the exactly closed, unloaded state.
    problem : Problem, optional
        The planned machine's problem (default: the solution's, else built from the config).
    progress : callable, optional
        ``progress(done, total)`` in control periods, about a hundred times per run.

    Returns
    -------
    SimulationResult
    """
    if progress is not None and not callable(progress):
        raise UserError(f"progress must be a function progress(done, total), got {progress!r}")
    mujoco = require_mujoco()
    from ..api import SequenceSolution, Solution, load_solution
    from ..solutions import OpenSolution

    names: dict[str, str] = {}
    if isinstance(solution, (str, Path)):
        if is_sequence_solution(solution):
            raise UserError(f"simulate: {solution} is a sequence solution; simulate it stage by "
                            "stage with hexaplan.simulate_sequence (one result per stage, "
                            "as hexaplan simulate does)")
        solution = load_solution(solution)
    if isinstance(solution, (OpenSolution, Solution)):    # a motion with its config and problem
        config = solution.config
        problem = problem or solution.problem
        spline = spline if spline is not None else solution.spline
        where = solution.file.where if isinstance(solution, OpenSolution) else solution.source
        if where is not None:
            names["solution"] = where
    elif isinstance(solution, SequenceSolution):
        raise UserError("simulate: a sequence is simulated stage by stage: "
                        "hexaplan.simulate_sequence gives one result per stage (as hexaplan "
                        "simulate does)")
    elif isinstance(solution, Config):
        config = solution
        if spline is None:
            raise UserError("simulate: a config needs a spline to simulate")
    else:
        raise UserError("simulate: give a Solution (hexaplan.load_solution, a front member), "
                        "a solution file's path, or a Config and a spline; got "
                        f"{type(solution).__name__}")
    if not isinstance(spline, Spline):
        raise UserError(f"simulate: the spline must be a Spline (hexaplan.decode(layout, x) of "
                        f"one decision vector), got {type(spline).__name__}")
    if len(spline.knots) != 1:
        raise UserError("simulate: the spline must be a batch of one")
    problem = problem or make_problem(config)
    names["config"] = config.source
    if controller not in CONTROLLERS:
        raise UserError(f"the controller must be one of {', '.join(CONTROLLERS)}, "
                        f"got {controller!r}")
    mass_error = _check(mass_error, "the mass error", above=-1.0)
    force_noise = _check(force_noise, "the force noise", nonnegative=True)
    rate = _check(rate, "the controller rate", positive=True)
    hold = _check(hold, "the hold time", nonnegative=True)
    settle = _check(settle, "the settling time", nonnegative=True)
    damping = _check(damping, "the damping ratio", positive=True)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise UserError(f"the seed must be a non-negative integer, got {seed!r}")
    wall0 = time.perf_counter()

    plan_mech = problem.mechanism
    machine = build_model(config, mass_error=mass_error)
    model = machine.model
    mech = machine.mechanism
    dt = machine.timestep
    if rate > (1.0 + 1e-9) / dt:
        raise UserError(f"the controller rate must be at most {1.0 / dt:g} Hz (the simulation "
                        f"time step is {dt * 1e3:g} ms), got {rate:g}")
    sub = max(1, int(round(1.0 / (rate * dt))))
    period = sub * dt
    rate_used = 1.0 / period
    f_bw = (_check(bandwidth, "the bandwidth", positive=True) if bandwidth is not None
            else default_bandwidth(rate_used))
    if f_bw >= 0.5 * rate_used:
        # a sampled loop cannot act above half its rate (a trial's 1e308 Hz gave infinite
        # gains, and NaN forces)
        raise UserError(f"the bandwidth must be below {0.5 * rate_used:g} Hz, half the "
                        f"controller rate ({rate_used:g} Hz), got {f_bw:g}")
    tf = float(spline.duration[0])
    if period > tf:
        raise UserError(f"the controller rate {rate:g} Hz gives a period of {period:g} s, longer "
                        f"than the motion ({tf:g} s): the controller would not see it")
    t_end = tf + hold
    steps = (math.ceil(t_end / period - 1e-9) + math.ceil(settle / period - 1e-9)) * sub \
        if t_end + settle < MAX_STEPS * dt else math.inf
    if steps > MAX_STEPS:
        raise UserError(f"the motion is too long to simulate: {sig(tf, 4)} s of motion, "
                        f"{sig(hold, 4)} s of hold and {sig(settle, 4)} s of settling are "
                        f"more than {MAX_STEPS} time steps of {dt * 1e3:g} ms")
    n = max(1, int(math.ceil(t_end / period - 1e-9)))
    t = np.arange(n + 1) * period

    # the plan at the control instants and at the middle of each hold interval
    samples = samples_at(spline, t)
    prof = problem.profile(spline, samples)
    plan_pose = prof.pose[0, :, 0]
    plan_len, plan_rate = prof.lengths[0, :, 0], prof.lengths[0, :, 1]
    mid = samples_at(spline, np.minimum(t + 0.5 * period, tf))
    pd_mid = evaluate(spline, mid.t, mid.span, order=2)[0]            # (n+1, 3, 6)
    planned_force = inverse_dynamics(plan_mech, pd_mid)
    static = static_forces(plan_mech, pd_mid[:, 0])
    if not (np.isfinite(planned_force).all() and np.isfinite(plan_len).all()):
        raise UserError("the plan passes a singular pose: its forces are not finite")
    feedforward = planned_force if controller == "feedforward-pd" else np.zeros_like(planned_force)
    plan_energy = float(problem.score(prof, spline).energies[0, 0])
    # the default bandwidth is lowered where the lightest joint-space mode needs it; one the
    # user gives is used as given (the command warns when it is above the stable one)
    # judged over the whole motion: the joint-space inertia changes along it
    along = plan_pose[np.unique(np.linspace(0, len(plan_pose) - 1, POSES).round().astype(int))]
    gains = pd_gains(plan_mech, plan_pose[0], f_bw, damping, period, stable=bandwidth is None,
                     along=along)
    if not (np.all(np.asarray(gains.kp) > 0) and np.all(np.asarray(gains.kd) > 0)):
        # a bandwidth of 1e-320 Hz rounded the gains to 0: the machine drifted open-loop
        raise UserError(f"the bandwidth {f_bw:g} Hz gives no feedback (its gains round to 0); "
                        "give a bandwidth of at least a few hundredths of a hertz")
    rng = np.random.default_rng(int(seed))
    noise = rng.normal(0.0, force_noise, (n + 1, 6)) if force_noise > 0 else np.zeros((n + 1, 6))

    # at rest at the start pose, loops closed exactly; then settled under the controller
    data = mujoco.MjData(model)
    data.qpos[:] = joint_state(machine, plan_pose[0][None, None, :]).qpos[0]
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)

    qs, ds = machine.qpos_slide, machine.dof_slide
    fa = machine.qpos_free
    zero = mech.stroke_zero
    kp, kd = gains.kp, gains.kd
    limit = float(config.limits.force)
    hold_force = (static_forces(plan_mech, plan_pose[0]) if controller == "feedforward-pd"
                  else np.zeros(6))
    for _ in range(int(math.ceil(settle / period - 1e-9))):
        fb = kp * (plan_len[0] - data.qpos[qs] - zero) - kd * data.qvel[ds]
        data.ctrl[:6] = np.clip(hold_force + fb, -limit, limit)
        for _ in range(sub):
            mujoco.mj_step(model, data)
    data.time = 0.0
    free_q = np.empty((n + 1, 7))
    sim_len = np.empty((n + 1, 6))
    feedback = np.empty((n + 1, 6))
    applied = np.empty((n + 1, 6))
    gap = np.empty(n + 1)
    energy = 0.0
    diverged = False
    bad = int(mujoco.mjtWarning.mjWARN_BADQACC)
    every = max(1, n // 100)
    last = n
    for k in range(n + 1):
        length = data.qpos[qs] + zero
        fb = kp * (plan_len[k] - length) + kd * (plan_rate[k] - data.qvel[ds])
        u = np.clip(feedforward[k] + fb + noise[k], -limit, limit)
        free_q[k] = data.qpos[fa:fa + 7]
        sim_len[k] = length
        feedback[k] = fb
        applied[k] = u
        gap[k] = loop_gaps(machine, data).max()
        if k == n:
            break
        data.ctrl[:6] = u
        for _ in range(sub):
            before = data.qpos[qs].copy()
            mujoco.mj_step(model, data)
            # the force is constant over a step: int |tau l'| dt = |tau| |delta l| unless the
            # leg reverses within the step
            energy += float(np.abs(u) @ np.abs(data.qpos[qs] - before))
        if data.warning[bad].number > 0 or not np.isfinite(data.qpos).all():
            diverged = True
            last = k                       # the state after this interval is not usable
            break
        if progress is not None and (k + 1) % every == 0 and k + 1 < n:
            progress(k + 1, n)
    if progress is not None:
        progress(last, n)
    keep = slice(0, last + 1)
    t, plan_pose, plan_len = t[keep], plan_pose[keep], plan_len[keep]
    pos, rot = platform_state(machine, _free_qpos(machine, free_q[keep]))
    angles = angles_near(rot, mech.euler, plan_pose[:, 3:])
    sim_pose = np.concatenate([pos, angles], axis=1)
    plan_rot = rotation_matrix(plan_pose[:, 3:], mech.euler)
    rel = np.einsum("nba,nbc->nac", plan_rot, rot)
    # rotation angle, accurate for small angles: sin from the skew part, cos from the trace
    sin = np.linalg.norm(vee(rel), axis=-1)
    cos = (np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0
    base_angle, plat_angle = _angles(mech, pos, rot)
    wall = time.perf_counter() - wall0
    names["machine"] = mech.name
    result = SimulationResult(
        t=t, plan_pose=plan_pose, sim_pose=sim_pose, plan_lengths=plan_len,
        sim_lengths=sim_len[keep], feedforward=feedforward[keep],
        planned_force=planned_force[keep], static_force=static[keep], feedback=feedback[keep],
        force=applied[keep], position_error=np.linalg.norm(pos - plan_pose[:, :3], axis=1),
        angle_error=np.arctan2(sin, cos), loop_gap=gap[keep], base_angle=base_angle,
        platform_angle=plat_angle, energy=energy, plan_energy=plan_energy,
        controller=controller, gains=gains, mass_error=mass_error, force_noise=force_noise,
        seed=int(seed), rate=rate_used, timestep=dt, duration=tf, hold=hold, settle=settle,
        wall_s=wall,
        diverged=diverged, machine=machine, force_limit=limit,
        limits={k: config.limits.get(k) for k in ("base_joint_angle", "platform_joint_angle")},
        names=names)
    import warnings

    for warning in simulation_warnings(result, bandwidth_given=bandwidth is not None):
        warnings.warn(warning, SimulationWarning, stacklevel=2)
    return result


class SimulationWarning(UserWarning):
    """What a simulation warns of (:func:`simulation_warnings`): :func:`simulate` warns each
    one; ``hexaplan simulate`` prints them."""


@contextmanager
def quiet_simulation():
    """Within it, :func:`simulate` does not warn (the command line prints the same words)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)
        yield


def end_stop_words(summary: dict) -> str:
    """What a simulation that reached a leg's end stop did there, in one line."""
    stop = summary["end_stop"]
    lo, hi = stop["range_mm"]
    over = -summary["end_stop_margin_mm"]
    depth = (f", {over:.3g} mm through it (the simulated stops are stiff, not rigid)"
             if over > 1e-6 else "")
    return (f"leg {stop['leg']} reached its {stop['stop']} end stop at t = {stop['t_s']:.3f} s: "
            f"stroke {stop['stroke_mm']:.4g} mm, the slide's range [{lo:.4g}, {hi:.4g}] mm"
            f"{depth}; the motion was not tracked as planned")


def simulation_warnings(result: "SimulationResult", bandwidth_given: bool) -> list[str]:
    """What a simulation's result warns of, one line each: a PD loop too soft for the load or
    above its stable bandwidth, too few control periods, the force limit or an end stop
    reached, an unstable run or a lost track (``bandwidth_given``: the caller chose the
    bandwidth)."""
    from ..errors import option
    from ..export import MIN_PERIODS

    s = result.summary()
    gains = result.gains
    given = option(f"--bandwidth {gains.bandwidth:g} Hz", f"bandwidth={gains.bandwidth:g} Hz")
    out = []
    if not gains.holds_load:
        why = (f"{given} gives" if bandwidth_given else
               f"at {result.rate:g} Hz the sampled loop takes at most")
        out.append(f"{why} a PD stiffness of {sig(gains.kp / 1e3, 3)} N/mm, below the "
                   f"{sig(gains.load_stiffness / 1e3, 3)} N/mm by which the load softens the "
                   "machine: the platform may tip over"
                   + ("" if bandwidth_given else
                      f"; a faster {option('--rate', 'rate')} holds it"))
    if not gains.stable:
        out.append(f"{given} is above the stable "
                   f"{gains.stable_bandwidth:.3g} Hz for the machine's lightest joint-space mode "
                   f"({gains.lightest_mass:.3g} kg) at {result.rate:g} Hz: the loop may "
                   "oscillate or diverge")
    # with fewer periods the simulated controller samples too coarsely to say how a real one
    # (faster) would track the motion
    periods = result.duration * result.rate
    if periods < MIN_PERIODS:
        # the rate that gives enough, as export's warning says it (when the time step allows)
        enough = MIN_PERIODS / result.duration
        faster = (f"; at least {enough:.4g} Hz gives {MIN_PERIODS} periods"
                  if enough <= 1.0 / result.timestep else "")
        out.append(f"the motion lasts {result.duration:.4g} s, {periods:.3g} control periods at "
                   f"{result.rate:g} Hz (at most {1.0 / result.timestep:g} Hz: the "
                   f"{result.timestep * 1e3:g} ms time step): too few to track it as a real "
                   f"controller would; read the errors as an upper bound{faster}")
    if s["saturated"] and not result.diverged:
        out.append(f"the commanded force reached the force limit ({s['force_limit_N']:g} N): "
                   "the motion was not tracked as planned")
    if s["reached_end_stop"] and not result.diverged:
        out.append(end_stop_words(s))
    if result.diverged:
        out.append(f"the simulation went unstable and was stopped at t = {result.t[-1]:.3f} s")
    elif s["lost_track"]:
        out.append(f"the simulated platform left the plan, up to "
                   f"{sig(s['max_position_error_mm'], 3)} mm and "
                   f"{sig(s['max_angle_error_deg'], 3)} deg off (lost_track): the loop did not "
                   "hold the machine on the motion (docs/simulate.md: gains)")
    return out


def simulate_sequence(solution, *, progress: Callable[[int, int, int], None] | None = None,
                      **options) -> list[SimulationResult]:
    """Simulate a sequence stage by stage, as ``hexaplan simulate`` does: each stage's motion
    (from rest at its start to rest at its way-pose; the dwells are rests between them) on
    the MuJoCo model of the sequence's machine under the stage's own limits.

    Parameters
    ----------
    solution : SequenceSolution, path or OpenSequence
        A member of a sequence's front (:meth:`hexaplan.SequencePlanResult.select`), a
        sequence solution file's path (``hexaplan select`` of a sequence run), or an opened
        one (:func:`hexaplan.sequences.open_sequence`).
    progress : callable, optional
        ``progress(stage, done, total)``: the stage's index (0-based) and its control periods.
    **options
        :func:`simulate`'s options (``controller``, ``mass_error``, ``rate``, ...).

    Returns
    -------
    list of SimulationResult
        One per stage, in order; each names its stage.
    """
    from ..api import SequenceSolution
    from ..config import stage_configs
    from ..sequences import OpenSequence, open_sequence

    if progress is not None and not callable(progress):
        raise UserError(f"progress must be a function progress(stage, done, total), got "
                        f"{progress!r}")
    if isinstance(solution, SequenceSolution):
        member = "a sequence" if solution.index is None else f"sequence member {solution.index}"
        seq = open_sequence(member, solution.record())
    elif isinstance(solution, (str, Path)):
        seq = open_sequence(solution)
    elif isinstance(solution, OpenSequence):
        seq = solution
    else:
        raise UserError("simulate_sequence: give a SequenceSolution (a sequence front's "
                        "member), a sequence solution file's path or an opened sequence; got "
                        f"{type(solution).__name__}")
    for key in ("spline", "problem"):
        if key in options:
            raise UserError(f"simulate_sequence: {key} is the stages' own")
    n = len(seq.names)
    results = []
    for k, (cfg, problem, spline) in enumerate(zip(stage_configs(seq.config), seq.problems,
                                                   seq.splines)):
        step = None if progress is None else (lambda done, total, k=k: progress(k, done, total))
        result = simulate(cfg, spline=spline, problem=problem, progress=step, **options)
        results.append(dataclasses.replace(result, names={
            **result.names, "solution": f"{seq.where} (stage {k + 1} of {n}: {seq.names[k]})"}))
    return results


def _free_qpos(machine: MachineModel, free: np.ndarray) -> np.ndarray:
    q = np.zeros((len(free), machine.model.nq))
    q[:, machine.qpos_free:machine.qpos_free + 7] = free
    return q


def _extreme_names(run_dir: Path) -> tuple[str, ...]:
    """The extremes ``run_dir/summary.json`` lists (:data:`RUN_NAMES` without a readable one)."""
    import json

    try:
        extremes = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))["extremes"]
        names = tuple(str(k) for k in extremes)
    except (OSError, ValueError, KeyError, TypeError):
        return RUN_NAMES
    return tuple(n for n in names if "/" not in n and "\\" not in n) or RUN_NAMES


def is_sequence_solution(path: str | Path) -> bool:
    """Whether ``path`` holds a sequence solution (``{"sequence": [...]}``, several moves),
    which :func:`simulate` does not run (a missing or malformed file raises UserError)."""
    from ..io import read_json

    data = read_json(path, "no such solution file")
    return isinstance(data, dict) and "sequence" in data


def simulate_run_folder(run_dir: str | Path, names: tuple[str, ...] | None = None,
                        progress: Callable[[str, int, int], None] | None = None,
                        **options) -> dict[str, SimulationResult]:
    """Simulate a run folder's exported trajectories.

    Each ``run_dir/trajectories/<name>.json`` that exists is simulated (on the config it
    records) and written to ``run_dir/simulations/<name>/`` (``simulation.csv``,
    ``simulation.json``, ``tracking.png``; :func:`hexaplan.sim.output.write_simulation`).
    Absent names and sequence solutions (a sequence's run folder; its stages are run folders of
    their own under ``stages/``) are skipped. Two names of the same motion on the same config
    (one front member that is two extremes: the fastest motion also the least energy) are
    simulated once, and the result is written for both.

    Parameters
    ----------
    run_dir : path
        A folder written by ``hexaplan plan``.
    names : tuple of str or None
        Trajectory names (default: the run's extremes, as its ``summary.json`` lists them:
        :data:`RUN_NAMES` and one per extra objective).
    progress : callable, optional
        ``progress(name, done, total)``.
    **options
        Passed to :func:`simulate` (controller, mass_error, ...).

    Returns
    -------
    dict
        ``{name: SimulationResult}`` of the trajectories simulated, in ``names`` order.
    """
    from ..solutions import open_solution
    from .output import write_simulation

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise UserError(f"{run_dir}: not a hexaplan run folder (no such folder)")
    out: dict[str, SimulationResult] = {}
    if names is None:
        names = _extreme_names(run_dir)
    done: dict = {}                                  # motion and config -> its simulation
    for name in names:
        path = run_dir / "trajectories" / f"{name}.json"
        if not path.is_file() or is_sequence_solution(path):
            continue
        opened = open_solution(path, note=lambda text: None)
        spline = opened.spline
        key = (spline.knots.tobytes(), spline.control.tobytes(), spline.degree, opened.config)
        if key in done:                              # its own file's names in its record
            result = dataclasses.replace(done[key], names={
                **done[key].names, "solution": opened.file.where,
                "config": opened.config.source})
        else:
            step = None if progress is None else (lambda d, t, _n=name: progress(_n, d, t))
            result = done[key] = simulate(opened, progress=step, **options)
        write_simulation(result, run_dir / "simulations" / name)
        out[name] = result
    return out
