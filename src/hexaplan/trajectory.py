"""Decision vector <-> clamped rest-to-rest B-spline in pose space, and its sampling.

The motion is a clamped B-spline of degree ``k`` (default 5) in pose space (paper eqs. 9-16)::

    P(t) = sum_i d_i N_{i,k}(t),   knots = (0 x (k+1), t_1 .. t_m, t_f x (k+1))

Rest to rest: the first three control points equal the start and the last three the goal, so
velocity and acceleration vanish at both ends. The decision vector ``x`` holds the free control
points row by row (``x, y, z, alpha, beta, gamma``; SI) and then ``m + 1`` time values.

**Decoding rule.** The time values are sorted; the largest is ``t_f`` and the others become the
interior knots ``t_1 .. t_m``, kept at least ``delta = g t_f`` apart and from both ends (``g``
is ``trajectory.min_knot_spacing``, 0.001 by default)::

    forward:   t_j = max(v_j, t_{j-1} + delta),   j = 1..m,  t_0 = 0   (sorted v_1 <= ... <= v_m)
    backward:  t_j = min(t_j, t_{j+1} - delta),   j = m..1,  t_{m+1} = t_f

Values already ``delta`` apart are kept exactly; closer ones (ties, all values equal) are
pushed apart. So every decision vector in the bounds decodes to a valid rest-to-rest spline
whose every knot interval lasts at least ``delta``: no degenerate spline, no zero-length
interval, and the jerk stays finite.

Derivatives are B-splines of lower degree whose control points are differences of the original
ones (paper eq. 15)::

    d'_i = k (d_{i+1} - d_i) / (t_{i+k+1} - t_{i+1}),   knots without their first and last entry

and every spline is evaluated by de Boor's algorithm, batched over a population whose members
have different knot vectors. scipy's :class:`~scipy.interpolate.BSpline` evaluates one curve at
a time; the population-wide evaluation is why this module has its own (tested against scipy).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Config
from .units import pose_to_si

__all__ = ["Layout", "Spline", "make_layout", "decode", "encode", "evaluate", "make_spline",
           "spaced_knots",
           "interval_samples", "coarse_subset", "uniform_samples", "samples_at", "Samples", "REST_POINTS", "time_scaled", "evaluate_t",
           "in_bounds", "repeated_knot_words"]

REST_POINTS = 3
"""Control points fixed at each end: ``d_0 = d_1 = d_2`` (zero velocity and acceleration)."""


@dataclass(frozen=True, eq=False)
class Layout:
    """How a decision vector maps to a spline for one task (SI).

    Attributes
    ----------
    degree : int
        Spline degree ``k``.
    n_free : int
        Free control points (default 5: ``d_3 .. d_7``).
    start, goal : (6,) arrays
        End poses.
    lower, upper : (n_var,) arrays
        Bounds of the decision vector.
    """

    degree: int
    n_free: int
    start: np.ndarray
    goal: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    min_gap: float = 1e-3
    """Smallest knot interval as a fraction of the duration (the decoding rule)."""

    @property
    def n_control(self) -> int:
        return self.n_free + 2 * REST_POINTS

    @property
    def n_times(self) -> int:
        """Time values in the decision vector: interior knots plus ``t_f``."""
        return self.n_control - self.degree

    @property
    def n_intervals(self) -> int:
        """Knot intervals of the spline (one more than its interior knots)."""
        return self.n_times

    @property
    def n_var(self) -> int:
        return 6 * self.n_free + self.n_times


def make_layout(config: Config) -> Layout:
    """The decision-vector layout and bounds of a config's task (paper IV.A)."""
    tr = config.trajectory
    start, goal = pose_to_si(config.task.start), pose_to_si(config.task.goal)
    margin = tr.control_margin * np.abs(goal - start)
    lo_c = np.minimum(start, goal) - margin
    hi_c = np.maximum(start, goal) + margin
    n_times = tr.free_control_points + 2 * REST_POINTS - tr.degree
    lower = np.concatenate([np.tile(lo_c, tr.free_control_points), np.full(n_times, tr.time_bounds[0])])
    upper = np.concatenate([np.tile(hi_c, tr.free_control_points), np.full(n_times, tr.time_bounds[1])])
    for a in (start, goal, lower, upper):
        a.setflags(write=False)
    return Layout(degree=tr.degree, n_free=tr.free_control_points, start=start, goal=goal,
                  lower=lower, upper=upper, min_gap=tr.min_knot_spacing)


@dataclass(frozen=True, eq=False)
class Spline:
    """A batch of clamped B-splines in pose space: knots ``(n, m)``, control ``(n, c, 6)``."""

    knots: np.ndarray
    control: np.ndarray
    degree: int

    @property
    def duration(self) -> np.ndarray:
        """``t_f`` of each member, ``(n,)``."""
        return self.knots[:, -1]

    @property
    def continuity(self) -> np.ndarray:
        """``(n,)`` the spline is ``C^c`` on ``[0, t_f]``: ``c = degree - r`` with ``r`` the
        largest multiplicity of an interior knot (``degree`` without interior knots). Its
        ``d``-th derivative is bounded exactly when ``d <= c + 1``."""
        k = self.degree
        interior = self.knots[:, k + 1:-(k + 1)]
        out = np.full(len(self.knots), k)
        if interior.shape[1] == 0:
            return out
        for row, knots in enumerate(interior):
            _, counts = np.unique(knots, return_counts=True)
            out[row] = k - counts.max()
        out[interior[:, -1] >= self.knots[:, -1]] = -1
        return out

    @property
    def smooth(self) -> np.ndarray:
        """``(n,)`` bool: the acceleration is continuous, so the jerk is bounded.

        A knot of multiplicity ``r`` leaves the curve ``C^(k-r)`` there; the jerk stays finite
        only where ``k - r >= 2``. An interior knot equal to ``t_f`` breaks the clamping.
        """
        k = self.degree
        interior = self.knots[:, k + 1:-(k + 1)]
        tf = self.knots[:, -1:]
        if interior.shape[1] == 0:
            return np.ones(len(self.knots), dtype=bool)
        ok = interior[:, -1] < tf[:, 0]
        max_run = k - 2
        if interior.shape[1] > max_run:
            same = np.diff(interior, axis=1) == 0
            # a run of `max_run` equal consecutive differences means multiplicity > max_run
            window = np.lib.stride_tricks.sliding_window_view(same, max_run, axis=1)
            ok &= ~window.all(axis=-1).any(axis=-1)
        return ok


def spaced_knots(times: np.ndarray, gap: float) -> np.ndarray:
    """Interior knots ``(n, m)`` from time values ``(n, m + 1)`` by the decoding rule (module
    docstring): sorted, the largest is ``t_f``, every interval at least ``gap * t_f``."""
    v = np.sort(np.asarray(times, dtype=float), axis=1)
    tf, out = v[:, -1], v[:, :-1].copy()
    m = out.shape[1]
    delta = gap * tf
    prev = np.zeros_like(tf)
    for j in range(m):                       # values already apart are kept exactly
        out[:, j] = prev = np.maximum(out[:, j], prev + delta)
    nxt = tf
    for j in range(m - 1, -1, -1):
        out[:, j] = nxt = np.minimum(out[:, j], nxt - delta)
    return out


def decode(layout: Layout, X) -> Spline:
    """Decode decision vectors ``X (n, n_var)`` (SI) into splines (the decoding rule of the
    module docstring)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if X.ndim != 2 or X.shape[1] != layout.n_var:
        # 35 values of a 36-value layout decoded to a motion of another duration (a trial)
        raise ValueError(f"decision vectors must have {layout.n_var} values each (6 per free "
                         f"control point, then the knots and the duration), got shape {X.shape}")
    n = len(X)
    free = X[:, : 6 * layout.n_free].reshape(n, layout.n_free, 6)
    times = X[:, 6 * layout.n_free:]
    tf = times.max(axis=1)
    return make_spline(layout, free, spaced_knots(times, layout.min_gap), tf)


def make_spline(layout: Layout, free, knots, duration) -> Spline:
    """Splines from free control points ``(n, n_free, 6)``, interior knots ``(n, m)`` and
    durations ``(n,)`` exactly as given (SI; no decoding rule: a solution file's own knots)."""
    free = np.asarray(free, dtype=float).reshape(-1, layout.n_free, 6)
    n = len(free)
    k = layout.degree
    tf = np.asarray(duration, dtype=float).reshape(n, 1)
    control = np.concatenate([np.broadcast_to(layout.start, (n, REST_POINTS, 6)), free,
                              np.broadcast_to(layout.goal, (n, REST_POINTS, 6))], axis=1)
    inner = np.asarray(knots, dtype=float).reshape(n, -1)
    full = np.concatenate([np.zeros((n, k + 1)), inner, np.repeat(tf, k + 1, axis=1)], axis=1)
    return Spline(knots=full, control=control, degree=k)


def encode(layout: Layout, control_points, knots, duration) -> np.ndarray:
    """Decision vector ``(n_var,)`` from free control points ``(n_free, 6)``, interior knots
    ``(n_times - 1,)`` (increasing, inside ``(0, duration)``) and the duration (SI); any
    other shape or order is a one-line :class:`~hexaplan.errors.UserError` (a knot past the
    duration decoded silently to a longer motion)."""
    from .errors import UserError

    points = np.asarray(control_points, dtype=float)
    if points.size != layout.n_free * 6:
        raise UserError(f"control_points must be {layout.n_free} free control points of 6 "
                        f"values ({layout.n_free}, 6), got shape {points.shape}")
    knots = np.asarray(knots, dtype=float).ravel()
    if len(knots) != layout.n_times - 1:
        raise UserError(f"knots must be the {layout.n_times - 1} interior knots, got "
                        f"{len(knots)}")
    duration = float(duration)
    times = np.concatenate([[0.0], knots, [duration]])
    if not (np.isfinite(times).all() and np.all(np.diff(times) > 0)):
        raise UserError(f"knots must increase strictly inside (0, duration = {duration:g} s), "
                        f"got {knots.tolist()}")
    return np.concatenate([points.reshape(-1), knots, [duration]])


def _safe_divide(num, den):
    return np.divide(num, den, out=np.zeros(np.broadcast_shapes(num.shape, den.shape)),
                     where=den != 0)


def _basis_table(kk: np.ndarray, u: np.ndarray, p: int) -> list[list[np.ndarray]]:
    """The triangle of non-zero basis functions of every degree at ``u`` (Piegl-Tiller A2.2,
    batched): ``table[j][r]`` (``j <= r``) is ``N_{mu-r+j, r}(u)``."""
    left = [None] + [u - kk[p - j] for j in range(1, p + 1)]
    right = [None] + [kk[p - 1 + j] - u for j in range(1, p + 1)]
    ndu = [[None] * (p + 1) for _ in range(p + 1)]
    ndu[0][0] = np.ones_like(u)
    for j in range(1, p + 1):
        saved = np.zeros_like(u)
        for r in range(j):
            den = right[r + 1] + left[j - r]
            temp = _safe_divide(ndu[r][j - 1], den)
            ndu[r][j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j][j] = saved
    return ndu


def evaluate_t(spline: Spline, t, span, order: int = 3) -> np.ndarray:
    """Pose derivatives in the batch-last layout: ``(6, order+1, n * s)``.

    The k-th derivative is evaluated as the B-spline of degree ``p - k`` whose control points
    are differences of the local control points over their knot spans (NURBS Book eq. 3.8),
    ``Q^(k)_j = (p-k+1) (Q^(k-1)_{j+1} - Q^(k-1)_j) / (t_{i+p+1} - t_{i+k})``: a convex
    combination of those, so it stays accurate when knots cluster microseconds apart (the
    basis functions' own derivatives, summed against the control points, would cancel
    catastrophically there)."""
    t = np.asarray(t, dtype=float)
    span = np.asarray(span)
    knots, control, p = spline.knots, spline.control, spline.degree
    n, n_samples = t.shape
    rows = np.repeat(np.arange(n), n_samples)[:, None]
    mu = span.reshape(-1, 1)
    kk = np.ascontiguousarray(knots[rows, mu - p + 1 + np.arange(2 * p)].T)     # (2p, N)
    table = _basis_table(kk, t.reshape(-1), p)
    local = np.ascontiguousarray(np.moveaxis(control[rows, mu - p + np.arange(p + 1)], 0, -1))
    out = np.zeros((control.shape[-1], order + 1, t.size))
    q = [local[j] for j in range(p + 1)]                                        # each (6, N)
    for k in range(order + 1):
        if k > p:
            break
        if k > 0:
            # global index of local point j is i = mu - p + j: span t_{i+p+1} - t_{i+k}
            q = [(p - k + 1) * _safe_divide(q[j + 1] - q[j], kk[p + j] - kk[j + k - 1])
                 for j in range(p - k + 1)]
        for j in range(p - k + 1):
            out[:, k] += table[j][p - k] * q[j]
    return out


def evaluate(spline: Spline, t, span, order: int = 3) -> np.ndarray:
    """Pose and its first ``order`` time derivatives at times ``t`` in knot spans ``span``.

    Parameters
    ----------
    spline : Spline
        A batch of ``n`` splines.
    t, span : (n, s) arrays
        Sample times and, for each, the index ``mu`` of its knot span
        (``knots[mu] <= t <= knots[mu+1]``, ``k <= mu < c``). At a knot, the span chosen decides
        which side's limit is returned.
    order : int
        Highest derivative (3: jerk).

    Returns
    -------
    (n, s, order+1, 6) array
    """
    t = np.asarray(t, dtype=float)
    out = evaluate_t(spline, t, span, order)
    return out.transpose(2, 1, 0).reshape(t.shape + (order + 1, out.shape[0]))


@dataclass(frozen=True)
class Samples:
    """Sample times of a batch with the knot span of each, quadrature weights and a mask."""

    t: np.ndarray
    """(n, s) sample times (s)."""
    span: np.ndarray
    """(n, s) knot span of each sample."""
    weights: np.ndarray
    """(n, s) quadrature weights: ``sum(w * f)`` approximates the integral over [0, t_f]."""
    valid: np.ndarray
    """(n, s) bool: the sample lies in an interval of positive length."""


def interval_samples(spline: Spline, per_interval: int) -> Samples:
    """A fixed number of samples in each knot interval, both ends included.

    Short intervals get as many samples as long ones, so a peak in a short piece is not
    missed. Weights follow Simpson's rule in each interval (``per_interval`` odd).
    """
    k = spline.degree
    n_int = spline.control.shape[1] - k
    a = spline.knots[:, k:k + n_int]
    b = spline.knots[:, k + 1:k + 1 + n_int]
    frac = np.linspace(0.0, 1.0, per_interval)
    h = (b - a)[..., None]
    t = (a[..., None] + frac * h).reshape(len(a), -1)
    span = np.broadcast_to((k + np.arange(n_int))[:, None], (len(a), n_int, per_interval))
    simpson = np.ones(per_interval)
    simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
    weights = (h * simpson / (3.0 * (per_interval - 1))).reshape(len(a), -1)
    valid = np.broadcast_to((h > 0), h.shape[:-1] + (per_interval,)).reshape(len(a), -1)
    return Samples(t=t, span=span.reshape(len(a), -1), weights=weights, valid=valid)


def coarse_subset(n_intervals: int, per_interval: int) -> np.ndarray:
    """Indices, into :func:`interval_samples` of ``per_interval`` per interval, of the two ends
    and the middle of every interval (where the costly pose-only constraints are judged in the
    search), each instant once: an interior knot is the end of one interval and the start of
    the next (decoded knots are apart, so both samples are the same pose), and only the end
    is taken."""
    local = np.unique([0, (per_interval - 1) // 2, per_interval - 1])
    idx = (np.arange(n_intervals)[:, None] * per_interval + local).ravel()
    if per_interval < 2:
        return idx
    return idx[(idx % per_interval != 0) | (idx == 0)]


def uniform_samples(spline: Spline, rate: float, min_samples: int = 2) -> Samples:
    """Samples of one spline at ``rate`` Hz from 0 to ``t_f``, both ends included.

    The number of samples is ``max(ceil(t_f * rate) + 1, min_samples)``, evenly spaced;
    weights follow the trapezoidal rule.
    """
    tf = float(spline.knots[0, -1])
    count = max(int(np.ceil(tf * rate - 1e-9)) + 1, min_samples)
    return samples_at(spline, np.linspace(0.0, tf, count))


def repeated_knot_words(spline: Spline, row: int = 0) -> str | None:
    """Why a spline's acceleration or jerk counts as unbounded, when its knots make it so:
    ``"the knot at t = 1.5 s is repeated 5 times: a degree-5 spline is only C^0 there, so the
    acceleration and jerk are taken as unbounded; spread the knots apart (at most 3 equal
    knots keep the jerk bounded)"``; None when the jerk is bounded."""
    c = int(spline.continuity[row])
    if c >= 2:
        return None
    k = spline.degree
    interior = spline.knots[row, k + 1:-(k + 1)]
    unbounded = ["velocity", "acceleration", "jerk"][max(c + 1, 0):]
    what = " and ".join([", ".join(unbounded[:-1]), unbounded[-1]] if len(unbounded) > 1 else unbounded)
    if c < 0:
        where = f"the last knot is at the motion's end, t = {float(spline.knots[row, -1]):g} s"
    else:
        values, counts = np.unique(interior, return_counts=True)
        j = int(np.argmax(counts))
        where = (f"the knot at t = {float(values[j]):g} s is repeated {int(counts[j])} times: a "
                 f"degree-{k} spline is only C^{c} there")
    verb = "are" if len(unbounded) > 1 else "is"
    return (f"{where}, so the {what} {verb} taken as unbounded; spread the knots apart (at most "
            f"{k - 2} equal knots keep the jerk bounded)")


def sampling_words(count: int, duration: float, rate: float) -> str:
    """How :func:`uniform_samples` spaced ``count`` samples over ``duration`` s for ``rate`` Hz:
    "N samples at R Hz" when the spacing is ``1 / rate``, else the spacing it is (a little
    finer, so that both ends are samples)."""
    from .text import sig

    step = duration / (count - 1) if count > 1 else 0.0
    if count < 2 or abs(step * rate - 1.0) <= 1e-9:
        return f"{count} samples at {rate:g} Hz"
    return (f"{count} samples every {sig(1e3 * step, 6)} ms (evenly over {sig(duration, 6)} s, "
            f"at least {rate:g} Hz)")


def samples_at(spline: Spline, t) -> Samples:
    """Samples of one spline at the given non-decreasing times in ``[0, t_f]`` (trapezoidal
    weights)."""
    if len(spline.knots) != 1:
        raise ValueError("samples_at takes a batch of one spline")
    k = spline.degree
    knots = spline.knots[0]
    tf = float(knots[-1])
    t = np.clip(np.asarray(t, dtype=float), 0.0, tf)
    span = np.searchsorted(knots, t, side="right") - 1
    # never a span of zero length: at t_f, or where an interior knot ties with t_f, evaluate
    # in the last span of positive length (the left limit)
    last = int(np.flatnonzero(np.diff(knots) > 0)[-1]) if tf > 0 else k
    span = np.clip(span, k, min(spline.control.shape[1] - 1, last))
    dt = np.diff(t)
    w = np.zeros(len(t))
    w[:-1] += 0.5 * dt
    w[1:] += 0.5 * dt
    return Samples(t=t[None], span=span[None], weights=w[None], valid=np.ones((1, len(t)), bool))


def time_scaled(layout: Layout, X, factors) -> np.ndarray:
    """Decision vectors with every time value multiplied by ``factors (n,)``.

    The path is unchanged; leg velocity, acceleration and jerk scale by ``1/f``, ``1/f^2`` and
    ``1/f^3``. Rows may leave the time bounds: see :func:`in_bounds`.
    """
    X = np.array(np.atleast_2d(X), dtype=float)
    X[:, -layout.n_times:] *= np.asarray(factors, dtype=float).reshape(-1, 1)
    return X


def in_bounds(layout: Layout, X) -> np.ndarray:
    """``(n,)`` bool: every value of the row lies within the decision bounds."""
    X = np.atleast_2d(X)
    return np.all((X >= layout.lower - 1e-12) & (X <= layout.upper + 1e-12), axis=1)
