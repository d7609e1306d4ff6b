"""Certification: a proof that a motion stays within every limit at every instant.

Optimisers score motions on a coarse grid; a peak between two samples can exceed a limit.
Every trajectory that hexaplan calls *certified* (the members of a front, the trajectories
that ``select`` and ``export`` write, ``evaluate``'s "feasible") has passed this check:

1. **The grid.** Every knot interval of positive length is sampled on its own, both of its
   ends included (at a knot both one-sided limits are sampled, so a jump of the jerk is seen
   from both sides), at least at ``rate`` (``CERT_RATE``, 50 Hz, by default), with at least
   ``MIN_PER_INTERVAL`` sub-intervals per knot interval and ``MIN_SAMPLES`` samples in all. A feature narrower than the spacing cannot hide
   between samples: it lies inside some knot interval, and the bound below covers it.
2. **Between samples.** On each sub-interval ``[t_j, t_{j+1}]`` (width ``h``) of one knot
   interval, every constraint's ratio ``r`` satisfies

   * ``|r(t)| <= (|r_j| + |r_{j+1}| + h D1) / 2`` with ``D1`` a bound of ``|r'|`` on the
     sub-interval (the two lines of slope ``D1`` through the end values meet there), and
   * where the constraint provides one, ``|r(t)| <= max(|r_j|, |r_{j+1}|) + h^2 D2 / 8`` with
     ``D2`` a bound of ``|r''|`` (the linear-interpolation error bound).

   The bounds ``D1``, ``D2`` are rigorous: derived from the spline's control points and the
   mechanism's geometry and mass model (:mod:`hexaplan.certify.bounds`), not estimated from
   the samples.
3. **Refinement.** Where a bound exceeds the limit but the samples do not, the knot intervals
   concerned are sampled 8 times more densely and the check is repeated (at most
   ``MAX_ROUNDS`` times, within ``max_samples``).

A motion is certified when the bound of every constraint is at most 1. The certified bound,
the sampled peak and the grid are recorded in every file that claims certification. Work is
done in blocks of samples, so memory stays bounded whatever the duration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from ..errors import UserError, option
from ..objectives import energy_integrals
from ..problem import Evaluation, Problem
from ..trajectory import Samples, Spline, decode, in_bounds, time_scaled
from .bounds import IntervalBounds, pose_derivative_bounds

__all__ = ["Certificate", "certify_spline", "certify_x", "stretch_factor", "check_and_repair",
           "certify_front", "closest_failure", "MAX_SAMPLES", "MAX_ROUNDS", "CERT_RATE", "STRETCH_SLACK", "grid_counts",
           "estimate_samples", "check_sample_count"]

CERT_RATE = 50.0
"""Default sampling rate of the certification grid (Hz). The bounds between samples are
rigorous whatever the spacing; a denser grid only makes them tighter (and where a bound, but no
sample, exceeds a limit, the grid is refined there)."""
MIN_SAMPLES = 400
"""Fewest samples of a certification grid."""
MIN_PER_INTERVAL = 16
"""Fewest sub-intervals of each knot interval."""
MAX_SAMPLES = 10_000_000
"""Most samples one certification (or one trajectory file) may have (about two minutes of
work, a 6 GB CSV); more is refused before anything is allocated, with the estimate."""
MAX_ROUNDS = 3
"""Refinements of the grid where a bound, but no sample, exceeds a limit."""
REFINE_FACTOR = 8
BLOCK = 32768
"""Samples evaluated at once (bounded memory)."""
STRETCH_SLACK = 1.0005
"""A time-stretch repair stretches a little beyond the exact factor."""
METHOD = ("every knot interval sampled on its own at >= rate (both one-sided knot values "
          "included); between samples |r| <= min((|r_j|+|r_j+1|+h*D1)/2, max(|r_j|,|r_j+1|)"
          "+h^2*D2/8) with D1, D2 rigorous bounds of |r'|, |r''| from the spline's control "
          "points and the mechanism model")


@dataclass(frozen=True)
class Certificate:
    """The certification of one motion."""

    rate_hz: float
    """Nominal sampling rate of the grid (Hz)."""
    samples: int
    """Samples of the final grid."""
    max_spacing_s: float
    """Largest spacing between two samples of one knot interval (s)."""
    evaluation: Evaluation
    """One-row evaluation on the grid: objectives and sampled peak utilisations."""
    bound: np.ndarray
    """(n_con,) certified utilisation: no instant of the motion exceeds it."""
    rounds: int
    """Grid refinements done."""

    @property
    def passed(self) -> bool:
        return bool(np.all(self.bound <= 1.0))

    @property
    def names(self) -> tuple[str, ...]:
        return self.evaluation.names

    def worst(self) -> tuple[str, float]:
        k = int(np.argmax(self.bound))
        return self.names[k], float(self.bound[k])

    def to_dict(self) -> dict:
        return {"rate_hz": self.rate_hz, "samples": self.samples,
                "max_spacing_s": self.max_spacing_s, "refinements": self.rounds,
                "method": METHOD,
                "sampled_utilisation": self.evaluation.utilisation_dict(0),
                "certified_utilisation": dict(zip(self.names, map(float, self.bound))),
                "passed": self.passed}


def _spans(spline: Spline) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knot spans of positive length: ``(mu, start, end)``."""
    knots, p = spline.knots[0], spline.degree
    mu = np.arange(p, spline.control.shape[1])
    a, b = knots[mu], knots[mu + 1]
    keep = b > a
    return mu[keep], a[keep], b[keep]


def grid_counts(spline: Spline, rate: float | None = None, min_samples: int | None = None) -> np.ndarray:
    """Samples (both ends included) in each knot span of positive length: at least ``rate``
    per second, ``MIN_PER_INTERVAL + 1`` per interval and ``min_samples`` in all."""
    rate = CERT_RATE if rate is None else rate
    min_samples = MIN_SAMPLES if min_samples is None else min_samples
    _, a, b = _spans(spline)
    tf = float(spline.knots[0, -1])
    eff = max(rate, (min_samples - 1) / tf if tf > 0 else rate)
    with np.errstate(over="ignore", invalid="ignore"):
        raw = np.ceil((b - a) * eff - 1e-9)
    raw = np.where(np.isfinite(raw), raw, 1e18)
    return np.maximum(raw, MIN_PER_INTERVAL).astype(np.float64) + 1


def estimate_samples(spline: Spline, rate: float | None = None, min_samples: int | None = None) -> float:
    """Samples a certification at ``rate`` needs before any refinement."""
    return float(grid_counts(spline, rate, min_samples).sum())


def interval_weights(n: int, width: float) -> np.ndarray:
    """Quadrature weights of ``n`` evenly spaced samples (both ends included) over an interval
    of ``width``: composite Simpson for an even number of sub-intervals; for an odd number,
    Simpson on all but the last three and the 3/8 rule on those (both fourth order: an energy
    on the certification grid is good to about 1e-7 of itself where the trapezoidal rule was
    off by up to 2e-5; on a task whose motions all need the same energy, such as a pure lift,
    that error decided which one was 'least energy')."""
    m = n - 1
    h = width / m
    w = np.zeros(n)
    if m < 2:
        w[:-1] += 0.5 * h
        w[1:] += 0.5 * h
        return w
    simpson = m if m % 2 == 0 else m - 3
    if simpson:
        w[0:simpson + 1:2] += 2.0 * h / 3.0
        w[1:simpson:2] += 4.0 * h / 3.0
        w[0] -= h / 3.0
        w[simpson] -= h / 3.0
    if m % 2:
        w[simpson:] += 3.0 * h / 8.0 * np.array([1.0, 3.0, 3.0, 1.0])
    return w


def _blocks(spline: Spline, counts: np.ndarray) -> Iterator[tuple[Samples, np.ndarray]]:
    """The grid, block by block: ``(samples, interval index of each sample)``, the samples'
    weights those of :func:`interval_weights` in each knot interval; a long interval is split
    into pieces that share their end sample (weighted in the first piece only)."""
    mu, a, b = _spans(spline)
    t_parts, s_parts, i_parts, w_parts, size = [], [], [], [], 0

    def flush():
        t = np.concatenate(t_parts)
        return (Samples(t=t[None], span=np.concatenate(s_parts)[None],
                        weights=np.concatenate(w_parts)[None], valid=np.ones((1, len(t)), bool)),
                np.concatenate(i_parts))

    for k, (m, lo, hi, n) in enumerate(zip(mu, a, b, counts.astype(np.int64))):
        weights = interval_weights(int(n), float(hi - lo))
        start = 0
        while start < n - 1:
            stop = min(n - 1, start + BLOCK - 1)
            frac = np.arange(start, stop + 1) / (n - 1)
            t = lo + (hi - lo) * frac
            t[-1] = hi if stop == n - 1 else t[-1]
            w = weights[start:stop + 1].copy()
            if start > 0:
                w[0] = 0.0                  # the previous piece's end sample, weighted there
            t_parts.append(t)
            s_parts.append(np.full(len(t), m))
            i_parts.append(np.full(len(t), k))
            w_parts.append(w)
            size += len(t)
            start = stop
            if size >= BLOCK:
                yield flush()
                t_parts, s_parts, i_parts, w_parts, size = [], [], [], [], 0
    if t_parts:
        yield flush()


def _checked_bound(constraint, bound, r: np.ndarray, method: str) -> np.ndarray:
    """A constraint's ``rate_bound`` or ``curvature_bound`` as the proof may use it: one value
    per sub-interval and component, a NaN read as no bound at all (infinite: the motion is not
    certified there, rather than certified at its sampled peak), a negative or wrongly shaped
    answer refused, naming the constraint (an own constraint's bug must not certify a motion)."""
    want = (r.shape[0] - 1, r.shape[1])
    try:
        bound = np.broadcast_to(np.asarray(bound, dtype=float), want)
    except (TypeError, ValueError):
        shape = getattr(bound, "shape", type(bound).__name__)
        raise UserError(f"constraint {constraint.key!r}: {method} gave {shape}; it must give "
                        f"one bound per sub-interval and component, shape {want}") from None
    if np.any(bound < 0):
        raise UserError(f"constraint {constraint.key!r}: {method} gave a negative bound "
                        f"({float(bound.min()):g}); a bound of |d ratio/dt| is at least 0")
    return np.where(np.isnan(bound), np.inf, bound)


def _pass(problem: Problem, spline: Spline, counts: np.ndarray, table: np.ndarray):
    """One pass over the grid: sampled peaks, certified bounds (overall and per interval),
    energies and objective pieces."""
    cons, objs = problem.constraints, problem.objectives
    n_con = len(cons)
    peak, bound = np.zeros(n_con), np.zeros(n_con)
    per_interval = np.zeros((len(counts), n_con))
    energies = np.zeros(3)
    pieces: list[list[float]] = [[] for _ in objs]
    spacing = 0.0
    continuity = int(spline.continuity[0])
    duration = spline.duration
    for samples, interval in _blocks(spline, counts):
        prof = problem.profile(spline, samples)
        ib = IntervalBounds(prof, spline, problem.mechanism, table)
        h = ib.h
        spacing = max(spacing, float(h.max(initial=0.0)))
        with np.errstate(invalid="ignore", over="ignore"):
            e = energy_integrals(prof.power, samples.weights)[0]
        energies += np.where(np.isfinite(e), e, np.inf)
        for k, o in enumerate(objs):
            pieces[k].append(float(o.value(prof, duration, e[None], samples.valid)[0]))
        sub_interval = interval[:-1]
        wide = h > 0
        for k, c in enumerate(cons):
            with np.errstate(invalid="ignore", over="ignore"):
                r = np.abs(c.ratio(prof)[0])
                r = np.where(np.isnan(r), np.inf, r)
                if c.time_exponent is not None and c.time_exponent > continuity + 1:
                    r = np.full_like(r, np.inf)
                ends = np.maximum(r[:-1], r[1:])
                d1 = _checked_bound(c, c.rate_bound(prof, ib), r, "rate_bound")
                first = 0.5 * (r[:-1] + r[1:] + h[:, None] * d1)
                d2 = c.curvature_bound(prof, ib)
                if d2 is not None:
                    d2 = _checked_bound(c, d2, r, "curvature_bound")
                    first = np.minimum(first, ends + h[:, None] ** 2 * d2 / 8.0)
                sub = np.where(wide[:, None], np.fmax(first, ends), ends)
                sub = np.where(np.isnan(sub), np.inf, sub)
            peak[k] = max(peak[k], float(r.max(initial=0.0)))
            top = sub.max(axis=1) if sub.size else np.zeros(0)
            bound[k] = max(bound[k], float(top.max(initial=0.0)))
            np.maximum.at(per_interval[:, k], sub_interval, top)
    F = np.array([o.combine(v) for o, v in zip(objs, pieces)])
    if continuity < 2:
        F[problem.objective_index("max_jerk_mm_s3")] = np.inf
    return peak, bound, per_interval, energies, F, spacing


def certify_spline(problem: Problem, spline: Spline, rate: float | None = None,
                   min_samples: int | None = None, max_samples: float = MAX_SAMPLES,
                   what: str = "the motion") -> Certificate:
    """Certify one spline (a batch of one) on the grid of the module docstring.

    Raises
    ------
    UserError
        When the grid would need more than ``max_samples`` samples (the estimate is in the
        message); nothing is allocated before this check.
    """
    rate = CERT_RATE if rate is None else rate
    counts = grid_counts(spline, rate, min_samples)
    total = float(counts.sum())
    if not np.isfinite(total) or total > max_samples:
        raise UserError(f"{what}: certifying {float(spline.duration[0]):g} s at {rate:g} Hz "
                        f"would need {total:.3g} samples; at most {max_samples:.3g} are allowed")
    table = pose_derivative_bounds(spline)
    rounds = 0
    while True:
        peak, bound, per_interval, energies, F, spacing = _pass(problem, spline, counts, table)
        passed = bool(np.all(bound <= 1.0))
        hopeless = bool(np.any(peak > 1.0))
        if passed or hopeless or rounds >= MAX_ROUNDS:
            break
        loose = per_interval.max(axis=1) > 1.0
        grown = np.where(loose, (counts - 1) * REFINE_FACTOR + 1, counts)
        if not loose.any() or grown.sum() > max_samples:
            break
        counts = grown
        rounds += 1
    ev = problem.evaluation(F[None], peak[None], energies[None])
    return Certificate(rate_hz=float(rate), samples=int(counts.sum()), max_spacing_s=spacing,
                       evaluation=ev, bound=bound, rounds=rounds)


def check_sample_count(spline: Spline, rate: float, what: str) -> None:
    """Refuse (one-line UserError) sampling ``spline`` at ``rate`` Hz, or certifying it, when
    that would need more than :data:`MAX_SAMPLES` samples: before anything is allocated."""
    duration = float(spline.duration[0])
    count = max(estimate_samples(spline), duration * rate)
    if not math.isfinite(count) or count > MAX_SAMPLES:
        given = f"{option('--rate', 'rate')} {rate:g} Hz"
        raise UserError(f"{what}: duration {duration:g} s at {given} would need "
                        f"{count:.3g} samples; at most {MAX_SAMPLES:.0e} are allowed")


def certify_x(problem: Problem, x, rate: float = None, min_samples: int = None,
              max_samples: float = MAX_SAMPLES) -> Certificate:
    """Certify decision vector ``x`` (decoded by the decoding rule)."""
    return certify_spline(problem, decode(problem.layout, x), rate, min_samples, max_samples)


def stretch_factor(problem: Problem, bound: np.ndarray) -> float:
    """Time stretch ``lambda >= 1`` that brings every time-scaling constraint back within its
    limit, ``inf`` when a constraint that a stretch cannot repair (geometric, or the force)
    is exceeded. Stretching divides a ratio by ``lambda ** time_exponent``."""
    lam = 1.0
    for c, u in zip(problem.constraints, bound):
        if u <= 1.0:
            continue
        if not c.time_exponent:
            return np.inf
        lam = max(lam, float(u) ** (1.0 / c.time_exponent))
    return lam * STRETCH_SLACK if lam > 1.0 else 1.0


def check_and_repair(problem: Problem, x, rate: float = None, min_samples: int = None):
    """Certify ``x``; if it fails only on time-scaling limits, stretch it and certify again.

    Returns ``(x, Certificate)`` of the certified motion, or None.
    """
    x, cert = _attempt(problem, x, rate, min_samples)
    return None if x is None else (x, cert)


def _attempt(problem: Problem, x, rate, min_samples):
    """:func:`check_and_repair`, returning ``(None, the failed certificate)`` on failure."""
    cert = certify_x(problem, x, rate, min_samples)
    if cert.passed:
        return x, cert
    lam = stretch_factor(problem, cert.bound)
    lay = problem.layout
    if not np.isfinite(lam) or x[-lay.n_times:].max() * lam > lay.upper[-1] * (1 + 1e-12):
        return None, cert
    x2 = np.clip(time_scaled(lay, x[None], np.array([lam]))[0], lay.lower, lay.upper)
    if not in_bounds(lay, x2[None])[0]:
        return None, cert
    cert2 = certify_x(problem, x2, rate, min_samples)
    return (x2, cert2) if cert2.passed else (None, cert2)


def _chunk(problem: Problem, X, rate, min_samples):
    return [_attempt(problem, x, rate, min_samples) for x in X]


def closest_failure(problem: Problem, bounds) -> tuple[str, float] | None:
    """Of failed certificates' bounds ``(n, n_con)``: the limit that the least-failing one
    exceeds most, and its certified bound (None when there are none)."""
    bounds = np.atleast_2d(np.asarray(bounds, dtype=float))
    if bounds.size == 0:
        return None
    excess = np.where(np.isnan(bounds), np.inf, bounds)
    best = int(np.argmin(excess.max(axis=1)))
    k = int(np.argmax(excess[best]))
    return problem.names[k], float(excess[best, k])


def certify_front(problem: Problem, X, pool=None, rate: float = None, min_samples: int = None,
                  progress=None, failed: list | None = None,
                  records: list | None = None) -> tuple[np.ndarray, Evaluation, np.ndarray]:
    """Certify (and if needed repair) every row of ``X``; keep the certified ones in their
    order. Returns ``(X, evaluation on the grid, certified bounds (n, n_con))``.

    ``progress(done, total)`` is called as members are certified; the bounds of the rows that
    fail are appended to ``failed`` when it is given (see :func:`closest_failure`), and the
    certificate records (:meth:`Certificate.to_dict`: grid, sampled peaks, bounds) of the
    rows kept to ``records``, in the order of the rows returned.
    """
    X = np.atleast_2d(X)
    results = []
    if len(X):
        parts = np.array_split(np.arange(len(X)), max(1, min(len(X), 8 * (pool.workers if pool else 1))))
        args = [(X[idx], rate, min_samples) for idx in parts if len(idx)]
        done = 0
        for part in (pool.imap(_chunk, args) if pool is not None else (_chunk(problem, *a) for a in args)):
            results.extend(part)
            done += len(part)
            if progress is not None:
                progress(done, len(X))
    kept = [r for r in results if r[0] is not None]
    if failed is not None:
        failed.extend(r[1].bound for r in results if r[0] is None)
    if not kept:
        return np.zeros((0, problem.n_var)), problem.empty(), np.zeros((0, len(problem.constraints)))
    Xk = np.array([r[0] for r in kept])
    certs = [r[1] for r in kept]
    if records is not None:
        records.extend(c.to_dict() for c in certs)
    ev = problem.evaluation(np.vstack([c.evaluation.F for c in certs]),
                            np.vstack([c.evaluation.utilisation for c in certs]),
                            np.vstack([c.evaluation.energies for c in certs]))
    return Xk, ev, np.vstack([c.bound for c in certs])
