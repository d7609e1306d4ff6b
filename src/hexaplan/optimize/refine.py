"""Gradient-based refinement of front members (scipy SLSQP) on smooth sub-problems.

An evolutionary search stops short of the physical limits: its fastest motion is seconds
slower than the jerk-limited floor and its smoothest an order of magnitude above the jerk
floor. Refinement closes that gap by local optimisation of single trajectories, seeded from
the front:

* **fastest**: ``min t_f`` subject to every limit;
* **smoothest at a duration** (epsilon-constraint on time): ``min e`` subject to
  ``|l_i'''(t_s)| <= e`` at every sample, ``t_f <= T`` and every limit;
* **least energy at a duration**: ``min E`` subject to ``t_f <= T`` and every limit.

Each sub-problem is written on the unit box ``z = (x - lower) / (upper - lower)`` with the
time values kept in order by linear constraints (so decoding never re-sorts and the problem
stays smooth), and every constraint of the problem (:mod:`hexaplan.constraints`) is one
smooth inequality per component and sample, ``1 - (ratio / (1 - margin))^2 >= 0``, on a
denser grid than the search uses. Gradients are forward differences, computed for all variables in one batched population
evaluation. A refined point is kept only if it is feasible on the dense check (see
:mod:`hexaplan.certify`); nothing infeasible leaves this module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ..objectives import energy_integrals
from ..problem import Problem
from ..trajectory import coarse_subset, decode, interval_samples, spaced_knots

__all__ = ["Refined", "SmoothModel", "canonical", "refine_min_time", "refine_min_jerk", "jerk_limited_seed", "smoothest_seed",
           "refine_min_energy", "refine_min_objective"]


def canonical(problem: Problem, x) -> np.ndarray:
    """The decision vector whose time values are its decoded knots and duration (sorted and
    spaced by the decoding rule): it decodes to the same spline, and decoding leaves it as
    it is."""
    x = np.array(x, dtype=float)
    lay = problem.layout
    nt = lay.n_times
    flat = x.reshape(-1, x.shape[-1])
    times = flat[:, -nt:].copy()
    flat[:, -nt:-1] = spaced_knots(times, lay.min_gap)
    flat[:, -1] = times.max(axis=1)
    return flat.reshape(x.shape)


@dataclass(frozen=True)
class Refined:
    """The outcome of one local refinement."""

    x: np.ndarray
    """(n_var,) refined decision vector (SI, time values sorted)."""
    success: bool
    message: str
    iterations: int
    evaluations: int
    """Trajectories evaluated (each finite-difference gradient counts n_var + 1)."""


class SmoothModel:
    """Smooth objective and constraint values of decision vectors on a fixed-per-interval grid.

    Parameters
    ----------
    problem : Problem
    per_interval : int
        Samples per knot interval (odd).
    margin : float
        Limits are tightened to ``(1 - margin) * limit`` so that the dense re-check passes.
    """

    ACTIVE = 0.7
    """A constraint whose largest ratio (after the expected change of timing) exceeds this at
    the start keeps rows for its samples near that ratio (see :meth:`prepare`)."""
    NEAR = 0.6
    """Samples with a ratio of at least this fraction of the constraint's largest keep rows."""
    RHO = 40.0
    """Sharpness of the Kreisselmeier-Steinhauser aggregate (over-estimates the largest
    squared ratio by at most ``ln(samples) / RHO``: conservative)."""

    def __init__(self, problem: Problem, per_interval: int = 17, margin: float = 0.003):
        self.problem = problem
        self.per_interval = per_interval
        self.scales = np.full(len(problem.constraints), 1.0 / (1.0 - margin))
        self._rows: list[np.ndarray] | None = None
        lay = problem.layout
        self.lower = lay.lower
        self.span = lay.upper - lay.lower
        self.n_times = lay.n_times
        self.evaluations = 0

    def x_of(self, z):
        return self.lower + np.asarray(z) * self.span

    def z_of(self, x):
        span = np.where(self.span > 0, self.span, 1.0)
        return np.clip((np.asarray(x) - self.lower) / span, 0.0, 1.0)

    def prepare(self, z0, time_factor: float = 1.0) -> None:
        """Choose the inequality rows of the sub-problem from its starting point ``z0``.

        SLSQP's work grows with the square of the number of rows, and most samples of most
        components are far from their limit; so rows are kept one per sample only where it
        matters and the rest of each component is folded into one smooth, conservative
        aggregate (the Kreisselmeier-Steinhauser function of its squared ratios, which
        over-estimates their largest by at most ``ln(samples) / RHO``). Every limit is kept.
        Judged on each ratio as it would be after the sub-problem changes the timing by
        ``time_factor`` (a ratio scaling with ``lambda ** -e`` in time is multiplied by
        ``time_factor ** e``): a constraint whose largest such ratio is below :attr:`ACTIVE`
        gets only its aggregates; otherwise its samples within :attr:`NEAR` of that largest
        ratio get their own rows.
        """
        self._rows = None
        ratios = self._ratios(np.atleast_2d(z0))[0]
        rows = []
        for r, c in zip(ratios, self.problem.constraints):
            a = np.nan_to_num(np.abs(r[0]), nan=1e6, posinf=1e6)            # (s, components)
            a = a * time_factor ** (c.time_exponent or 0)
            top = a.max(initial=0.0)
            rows.append(a >= self.NEAR * top if top >= self.ACTIVE else np.zeros_like(a, bool))
        self._rows = rows
        self._kept = [bool(keep.any()) for keep in rows]
        rest = [(~keep).any(axis=0) for keep in rows]
        self._rest = [r if r.any() else None for r in rest]

    def _ratios(self, Z):
        X = self.x_of(np.atleast_2d(Z))
        problem = self.problem
        spline = decode(problem.layout, X)
        samples = interval_samples(spline, self.per_interval)
        prof = problem.profile(spline, samples)
        sub = prof.take(coarse_subset(problem.layout.n_intervals, self.per_interval))
        with np.errstate(invalid="ignore", over="ignore"):
            ratios = [c.ratio(sub if c.coarse else prof) * scale
                      for c, scale in zip(problem.constraints, self.scales)]
        return ratios, spline, samples, prof

    def values(self, Z):
        """For unit-box points ``Z (n, n_var)``: ``(F (n, 3), jerk (n, m), limits (n, k))``.

        ``jerk`` is the signed leg jerk at every sample (m/s^3); ``limits`` holds
        ``1 - (ratio / (1 - margin))^2`` of every constraint at every sample and component
        (``>= 0`` feasible; a non-finite ratio gives a large negative value), the inactive
        components aggregated once :meth:`prepare` was called.
        """
        Z = np.atleast_2d(Z)
        self.evaluations += len(Z)
        problem = self.problem
        n = len(Z)
        ratios, spline, samples, prof = self._ratios(Z)
        with np.errstate(invalid="ignore", over="ignore"):
            parts = []
            for k, r in enumerate(ratios):
                h = r**2                                           # (n, s, components)
                if self._rows is None:
                    parts.append(1.0 - h.reshape(n, -1))
                    continue
                keep, has_rest = self._rows[k], self._rest[k]
                if self._kept[k]:
                    parts.append(1.0 - h[:, keep])
                if has_rest is not None:
                    rest = _finite(np.where(keep, -np.inf, h), nan=1e6, posinf=1e6)[..., has_rest]
                    top = rest.max(axis=1, keepdims=True)
                    ks = top[:, 0] + np.log(np.exp(self.RHO * (rest - top)).sum(axis=1)) / self.RHO
                    parts.append(1.0 - ks)
            cons = np.concatenate(parts, axis=1)
            energies = energy_integrals(prof.power, samples.weights)
        cons = _finite(cons, nan=-1e6, neginf=-1e6, posinf=1.0)
        F = np.stack([o.value(prof, spline.duration, energies, samples.valid)
                      for o in problem.objectives], axis=1)
        F = _finite(F, nan=1e300, posinf=1e300)
        jerk = _finite(prof.lengths[..., 3, :].reshape(n, -1), nan=1e300, posinf=1e300,
                       neginf=-1e300)
        return F, jerk, cons

    def tighten(self, bound: np.ndarray) -> None:
        """Tighten every constraint whose certified utilisation ``bound`` exceeds 1 by that
        excess (a peak between the sub-problem's samples), with a little to spare."""
        over = np.asarray(bound) > 1.0
        self.scales = np.where(over, self.scales * np.asarray(bound) * 1.0002, self.scales)

    def order_constraints(self, n_extra: int = 0, gap: float = 1e-3):
        """Linear constraints keeping the time values in order, ``A z - b >= 0``."""
        nv = len(self.lower) + n_extra
        nt = self.n_times
        first = len(self.lower) - nt
        scale = self.span[first]
        A = np.zeros((nt - 1, nv))
        for i in range(nt - 1):
            A[i, first + i] = -1.0
            A[i, first + i + 1] = 1.0
        b = np.full(nt - 1, gap / scale)
        return {"type": "ineq", "fun": lambda z: A @ z - b, "jac": lambda z: A}


def _finite(x: np.ndarray, nan: float, posinf: float, neginf: float | None = None) -> np.ndarray:
    """``np.nan_to_num(x, nan=nan, posinf=posinf, neginf=neginf)`` (a new array), at the
    cost of one check when every value is finite (the usual case, called thousands of times
    on small arrays)."""
    x = np.array(x, dtype=float)
    if np.isfinite(x).all():
        return x
    return np.nan_to_num(x, copy=False, nan=nan, posinf=posinf, neginf=neginf)


class _Cache:
    """Values and forward-difference Jacobians of a smooth function of ``z``, computed in one
    batched call and reused by SLSQP's separate objective/constraint/gradient requests."""

    def __init__(self, fn, step: float = 1e-7):
        self.fn = fn
        self.step = step
        self._key = self._jkey = None

    def value(self, z):
        key = z.tobytes()
        if key != self._key:
            self._key, self._val = key, self.fn(z[None])[0]
        return self._val

    def jac(self, z):
        key = z.tobytes()
        if key != self._jkey:
            h = self.step
            Z = np.vstack([z, z + h * np.eye(len(z))])
            vals = self.fn(Z)
            self._jkey, self._jac = key, (vals[1:] - vals[0]).T / h
            self._key, self._val = key, vals[0]
        return self._jac


def _run(fn, z0, bounds, extra_cons, maxiter, callback=None):
    """SLSQP on ``fn(Z) -> (n, 1 + m)`` (objective first, then constraints ``>= 0``);
    ``callback`` is called after each iteration."""
    cache = _Cache(fn)
    # SLSQP writes into the arrays it is given: hand it copies, never the cache's own
    cons = [{"type": "ineq", "fun": lambda z: cache.value(z)[1:].copy(),
             "jac": lambda z: cache.jac(z)[1:].copy()}]
    cons += extra_cons
    res = minimize(lambda z: float(cache.value(z)[0]), z0, jac=lambda z: cache.jac(z)[0].copy(),
                   bounds=bounds,
                   constraints=cons, method="SLSQP", options={"maxiter": maxiter, "ftol": 1e-10},
                   callback=callback)
    return res


def _ordered(model: SmoothModel, x0):
    return model.z_of(canonical(model.problem, x0))


TIGHTEN_ROUNDS = 2
"""Re-solves of a sub-problem whose solution fails the certification only between samples."""
TIGHTEN_RATE = 400.0
"""Certification rate (Hz) of a refined motion before it is tightened: denser than the
front's (:data:`hexaplan.certify.CERT_RATE`), so that the tightening is by the true excess
between samples and not by the looseness of a coarse grid (one motion: cheap)."""


RESOLVE_SHARE = 0.25
"""Iterations of a tightened re-solve, as a share of the sub-problem's own: it starts from the
solution, and its first steps take back the small excess between samples (on the default
study's seeds 1-3, a quarter gave fronts as good as the full count, the same or a larger
hypervolume and the same fastest motion and smallest jerk, at 1.5 s less)."""
RESOLVE_LEAST = 10
"""Fewest iterations of a re-solve (all of them when the sub-problem has fewer)."""


class _Share:
    """An SLSQP callback that reports the share of a sub-problem done, by its iterations out
    of those planned (:func:`~hexaplan.optimize.parallel.task_progress`: the bar moves within
    a long sub-problem). It never reaches 1 before the sub-problem returns."""

    def __init__(self, planned: int):
        self.planned, self.done = max(planned, 1), 0

    def __call__(self, _):
        from .parallel import task_progress

        self.done += 1
        task_progress(min(self.done / self.planned, 0.99))


def _certified_solve(model: SmoothModel, solve, z, maxiter: int, strip=lambda z: z):
    """``solve(z, maxiter, callback) -> result``; while the solution's motion exceeds a limit
    between the sub-problem's samples (its certificate's bound is above 1), tighten those limits
    by the excess and solve again from that solution (so the refined motion needs no time
    stretch)."""
    from ..certify import certify_x

    again = max(min(maxiter, RESOLVE_LEAST), int(round(maxiter * RESOLVE_SHARE)))
    share = _Share(maxiter + again)             # a solve and (usually at most) one re-solve
    res = solve(z, maxiter, share)
    for _ in range(TIGHTEN_ROUNDS):
        cert = certify_x(model.problem, model.x_of(np.clip(strip(res.x), 0.0, 1.0)),
                         rate=TIGHTEN_RATE)
        if cert.passed or np.any(cert.evaluation.utilisation[0] > 1.02):
            break
        model.tighten(cert.bound)
        res = solve(res.x, again, share)
    return res


def refine_min_time(problem: Problem, x0, *, maxiter: int = 150, model: SmoothModel | None = None) -> Refined:
    """Fastest motion near ``x0``: ``min t_f`` subject to every limit."""
    model = model or SmoothModel(problem)
    start = model.evaluations
    tf_scale = model.span[-1]

    def fn(Z):
        F, _, cons = model.values(Z)
        t = problem.objective_index("time_s")
        return np.concatenate([F[:, t:t + 1] / tf_scale, cons], axis=1)

    z0 = _ordered(model, x0)
    model.prepare(z0, time_factor=MIN_TIME_FACTOR)
    res = _certified_solve(model, lambda z, m, cb: _run(fn, z, [(0.0, 1.0)] * len(z0),
                                                        [model.order_constraints()], m, cb),
                           z0, maxiter)
    return Refined(x=model.x_of(np.clip(res.x, 0, 1)), success=bool(res.success), message=str(res.message),
                   iterations=int(res.nit), evaluations=model.evaluations - start)


MIN_TIME_FACTOR = 1.6
"""How much faster the fastest-motion sub-problem is expected to make its start (its rows are
chosen for the rates it will reach, see :meth:`SmoothModel.prepare`)."""


def _with_duration(model: SmoothModel, z, duration):
    """Scale the time values of ``z`` so that ``t_f = duration`` (shape kept)."""
    x = model.x_of(z)
    nt = model.n_times
    x[-nt:] *= duration / x[-1]
    return model.z_of(x)


def refine_min_jerk(problem: Problem, x0, duration: float, *, maxiter: int = 150,
                    model: SmoothModel | None = None) -> Refined:
    """Smoothest motion of at most ``duration`` near ``x0`` (epsilon-constraint on time)."""
    model = model or SmoothModel(problem)
    start = model.evaluations
    z0 = _with_duration(model, _ordered(model, x0), duration)
    model.prepare(z0)
    tf_max = (duration - model.lower[-1]) / model.span[-1]
    _, jerk0, _ = model.values(z0[None])
    scale = max(np.abs(jerk0).max(), 1e-12)

    def fn(Z):
        e = Z[:, -1:]
        F, jerk, cons = model.values(Z[:, :-1])
        jn = jerk / scale
        tcons = tf_max - Z[:, -2:-1]
        return np.concatenate([e, e - jn, e + jn, cons, tcons], axis=1)

    z = np.append(z0, 1.0)
    bounds = [(0.0, 1.0)] * len(z0) + [(0.0, None)]
    res = _certified_solve(model, lambda z, m, cb: _run(fn, z, bounds,
                                                        [model.order_constraints(n_extra=1)],
                                                        m, cb),
                           z, maxiter, strip=lambda z: z[:-1])
    return Refined(x=model.x_of(np.clip(res.x[:-1], 0, 1)), success=bool(res.success),
                   message=str(res.message), iterations=int(res.nit),
                   evaluations=model.evaluations - start)


def refine_min_energy(problem: Problem, x0, duration: float, *, maxiter: int = 100,
                      model: SmoothModel | None = None) -> Refined:
    """Least-energy motion of at most ``duration`` near ``x0``."""
    return refine_min_objective(problem, x0, duration, "energy_J", maxiter=maxiter, model=model)


def refine_min_objective(problem: Problem, x0, duration: float, name: str, *,
                         maxiter: int = 100, model: SmoothModel | None = None) -> Refined:
    """The motion of at most ``duration`` near ``x0`` least in the objective ``name`` (a
    column of the problem's objectives: the energy, or an ``[objectives] extra`` one), its
    value minimised directly (scaled by its value at the start)."""
    model = model or SmoothModel(problem)
    start = model.evaluations
    z0 = _ordered(model, x0)
    if model.x_of(z0)[-1] > duration:
        z0 = _with_duration(model, z0, duration)
    model.prepare(z0)
    tf_max = (duration - model.lower[-1]) / model.span[-1]
    F0, _, _ = model.values(z0[None])
    e = problem.objective_index(name)
    scale = max(F0[0, e], 1e-9 * max(abs(F0[0, e]), 1.0), 1e-12)

    def fn(Z):
        F, _, cons = model.values(Z)
        return np.concatenate([F[:, e:e + 1] / scale, cons, tf_max - Z[:, -1:]], axis=1)

    res = _certified_solve(model, lambda z, m, cb: _run(fn, z, [(0.0, 1.0)] * len(z0),
                                                        [model.order_constraints()], m, cb),
                           z0, maxiter)
    return Refined(x=model.x_of(np.clip(res.x, 0, 1)), success=bool(res.success), message=str(res.message),
                   iterations=int(res.nit), evaluations=model.evaluations - start)


# ---------------------------------------------------------------------------------------------
# refining a whole front


@dataclass(frozen=True)
class RefineSettings:
    """How the front is refined (durations are multiples of the task's lower bound on time)."""

    per_interval: int = 13
    maxiter: int = 60
    margin: float = 0.0003
    jerk_durations: tuple[float, ...] = (1.12, 1.3, 1.5, 1.8)
    """Epsilon-constraint durations (x the time lower bound) for the smoothest-motion solves,
    besides the longest allowed duration."""
    energy_durations: tuple[float, ...] = (2.0, 4.0)
    sweep: int = 48
    """Durations in the time-stretch sweep of every refined and front shape."""


def straight_line(problem: Problem, duration: float) -> np.ndarray:
    """Decision vector of the straight-line move with evenly spaced control points and knots."""
    lay = problem.layout
    ctrl = np.linspace(lay.start, lay.goal, lay.n_free + 2)[1:-1]
    times = duration * np.arange(1, lay.n_times + 1) / lay.n_times
    return np.concatenate([ctrl.ravel(), times])


def jerk_limited_seed(problem: Problem, t_max: float) -> np.ndarray | None:
    """Decision vector of the straight path timed by the fastest jerk-limited rest-to-rest
    profile of its most demanding leg, fitted by the spline: the fastest-motion sub-problem's
    best start (None when the problem has no velocity, acceleration and jerk limits, or the
    profile is longer than ``t_max``).

    The path parameter ``u`` runs from 0 (start) to 1 (goal) along the straight line in pose
    space; with ``g = max_i max_u |dl_i/du|`` every leg keeps its limits when ``u(t)`` keeps
    ``v/g, a/g, j/g`` (up to the path's curvature), and ruckig gives the fastest such ``u(t)``:
    a speed-up ramp, a cruise, a slow-down ramp. Half of the interior knots are spread over
    each ramp (and one in the middle if their number is odd), where the jerk is, and the free
    control points are the least-squares fit of the timed path.
    """
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    limits = {c.key: getattr(c, "limit", None) for c in problem.constraints}
    if any(not limits.get(k) for k in ("velocity", "acceleration", "jerk")):
        return None
    lay = problem.layout
    u = np.linspace(0.0, 1.0, 401)
    pose = np.zeros((6, 2, len(u)))
    pose[:, 0] = (lay.start[:, None] + u * (lay.goal - lay.start)[:, None])
    pose[:, 1] = (lay.goal - lay.start)[:, None]
    g = float(np.abs(problem.machine.actuator_motion(pose).lengths[1]).max())
    if not np.isfinite(g) or g <= 0:
        return None
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.max_velocity = [limits["velocity"] / g]
    inp.max_acceleration = [limits["acceleration"] / g]
    inp.max_jerk = [limits["jerk"] / g]
    traj = Trajectory(1)
    if Ruckig(1).calculate(inp, traj) not in (Result.Working, Result.Finished):
        return None
    T = float(traj.duration)
    if not 0 < T <= t_max:
        return None
    t = np.linspace(0.0, T, 2001)
    state = [traj.at_time(float(ti)) for ti in t]
    pos = np.array([st[0][0] for st in state])
    vel = np.array([st[1][0] for st in state])
    ramp = float(t[np.argmax(vel >= (1 - 1e-4) * vel.max())])
    m = lay.n_times - 1                                       # interior knots
    per = m // 2
    width = min(ramp * (1 + 1 / per), 0.45 * T) if per else 0.0
    left = list(np.linspace(0.0, width, per + 2)[1:-1])
    knots = np.array(left + ([0.5 * T] if m % 2 else []) + [T - k for k in reversed(left)])
    return _fit_timed_path(problem, t, pos, knots)


def smoothest_seed(problem: Problem, duration: float) -> np.ndarray:
    """Decision vector of the straight path timed by the smoothest rest-to-rest profile of
    ``duration``, fitted by the spline with evenly spaced knots: the smallest-jerk solve's
    start besides the front's smoothest member.

    Along a fixed path, the rest-to-rest profile of least peak jerk is bang-bang: jerk ``+j``,
    ``-j``, ``-j``, ``+j`` in four equal quarters (``j = 32 / T^3`` for the unit move), the
    profile behind the jerk floor of :mod:`hexaplan.task`.
    """
    T = float(duration)
    t = np.linspace(0.0, T, 2001)
    u = t / T
    # the unit bang-bang move (jerk 32), piecewise cubic: 16 u^3 / 3 up to u = 1/4, then
    # 1/2 - 2 w + 16 w^3 / 3 with w = 1/2 - u (speed 2 at the middle), odd about the middle
    w = 0.5 - u
    half = np.where(u <= 0.25, 16.0 * u ** 3 / 3.0, 0.5 - 2.0 * w + 16.0 * w ** 3 / 3.0)
    pos = np.where(u <= 0.5, half, 1.0 - half[::-1])
    knots = T * np.arange(1, problem.layout.n_times) / problem.layout.n_times
    return _fit_timed_path(problem, t, pos, knots)


def _fit_timed_path(problem: Problem, t: np.ndarray, pos: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """The decision vector whose spline (interior ``knots``, duration ``t[-1]``) fits, in the
    least-squares sense, the straight path at the fractions ``pos`` of the way at times ``t``."""
    from scipy.interpolate import BSpline

    from ..trajectory import REST_POINTS

    lay = problem.layout
    T = float(t[-1])
    k = lay.degree
    full = np.concatenate([np.zeros(k + 1), knots, np.full(k + 1, T)])
    basis = BSpline.design_matrix(np.minimum(t, T * (1 - 1e-12)), full, k).toarray()
    fixed = np.zeros((basis.shape[1], 6))
    fixed[:REST_POINTS], fixed[-REST_POINTS:] = lay.start, lay.goal
    target = lay.start + pos[:, None] * (lay.goal - lay.start) - basis @ fixed
    free = np.linalg.lstsq(basis[:, REST_POINTS:-REST_POINTS], target, rcond=None)[0]
    x = np.concatenate([free.ravel(), knots, [T]])
    return np.clip(x, lay.lower, lay.upper)


def _task_time(problem, x0, s: RefineSettings):
    model = SmoothModel(problem, s.per_interval, s.margin)
    return refine_min_time(problem, x0, maxiter=s.maxiter, model=model)


def _task_jerk(problem, x0, duration, s: RefineSettings):
    model = SmoothModel(problem, s.per_interval, s.margin)
    return refine_min_jerk(problem, x0, duration, maxiter=s.maxiter, model=model)


def _task_energy(problem, x0, duration, s: RefineSettings):
    model = SmoothModel(problem, s.per_interval, s.margin)
    return refine_min_energy(problem, x0, duration, maxiter=s.maxiter, model=model)


def _task_objective(problem, x0, duration, name, s: RefineSettings):
    model = SmoothModel(problem, s.per_interval, s.margin)
    return refine_min_objective(problem, x0, duration, name, maxiter=s.maxiter, model=model)


def refinement_tasks(problem: Problem, X, F, t_lower: float, s: RefineSettings) -> list:
    """The sub-problems seeded from a front ``X (n, n_var)`` with objectives ``F (n, k)``:
    ``(function, args)`` pairs for :meth:`Pool.map`, in a fixed order. The least time, the
    least jerk at several durations, the least energy at two; then, for each objective beyond
    the three (``[objectives] extra``), its least value from the front's member least in it,
    at most as long as that member."""
    t_max = float(problem.layout.upper[-1])
    X = canonical(problem, X)
    F = np.asarray(F)
    time, energy, jerk = (F[:, problem.objective_index(n)] if len(F) else np.zeros(0)
                          for n in ("time_s", "energy_J", "max_jerk_mm_s3"))
    tasks = [(_task_time, (straight_line(problem, min(1.5 * t_lower, t_max)), s))]
    seed = jerk_limited_seed(problem, t_max)
    if seed is not None:
        tasks.append((_task_time, (seed, s)))
    if len(X):
        tasks.append((_task_time, (X[np.argmin(time)], s)))
        tasks.append((_task_jerk, (X[np.argmin(jerk)], t_max, s)))
    tasks.append((_task_jerk, (smoothest_seed(problem, t_max), t_max, s)))
    for k in s.jerk_durations:
        T = min(k * t_lower, t_max)
        seed = X[np.argmin(np.abs(time - T))] if len(X) else straight_line(problem, T)
        tasks.append((_task_jerk, (seed, T, s)))
    for k in s.energy_durations:
        T = min(k * t_lower, t_max)
        if len(X):
            ok = np.flatnonzero(time <= T)
            seed = X[ok[np.argmin(energy[ok])]] if len(ok) else X[np.argmin(time)]
        else:
            seed = straight_line(problem, T)
        tasks.append((_task_energy, (seed, T, s)))
    if len(X):
        for k, o in enumerate(problem.objectives[3:], start=3):
            best = int(np.argmin(F[:, k]))
            tasks.append((_task_objective, (X[best], float(X[best, -1]), o.name, s)))
    return tasks


def sweep(problem: Problem, X, t_lower: float, count: int) -> np.ndarray:
    """Time-stretched copies of every row of ``X`` at ``count`` durations spaced
    geometrically from ``t_lower`` to the largest allowed duration (in-bounds rows only)."""
    from ..trajectory import in_bounds, time_scaled

    X = canonical(problem, np.atleast_2d(X))
    if len(X) == 0 or count <= 0:
        return X[:0]
    lay = problem.layout
    durations = np.geomspace(t_lower, lay.upper[-1], count)
    factors = (durations[None, :] / X[:, -1:]).reshape(-1)
    out = time_scaled(lay, np.repeat(X, count, axis=0), factors)
    # rows within rounding of the bounds are kept and put exactly inside them
    return np.clip(out[in_bounds(lay, out)], lay.lower, lay.upper)
