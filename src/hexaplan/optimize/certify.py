"""The dense re-check that every returned or exported solution passes, with a time-stretch repair.

The search and the refinement score motions on a coarse grid (a fixed number of samples per
knot interval); a peak between two samples can exceed a limit. Every solution a run returns is
therefore re-evaluated on a uniform grid of at least ``rate`` Hz and ``min_samples`` samples,
and only the feasible ones are kept, with the objectives of that dense check.

A motion that fails the dense check only on velocity, acceleration or jerk is repaired by
stretching time: replacing ``t`` by ``lambda t`` (``lambda >= 1``) divides the leg velocity by
``lambda``, the acceleration by ``lambda^2`` and the jerk by ``lambda^3`` without changing the
path, so ``lambda = max(u_v, u_a^(1/2), u_j^(1/3))`` brings each back to its limit. The
stretched motion is checked again and kept only if it passes.

**Between samples.** A grid of spacing ``h`` can step over a peak. Between two samples a
smooth quantity ``q`` differs from the straight line through them by at most
``(h^2 / 8) max |q''|`` (the linear-interpolation error bound), so it can exceed the larger of
the two sampled values by at most that much. hexaplan estimates ``max |q''|`` from the largest
second difference ``max |q_{k+1} - 2 q_k + q_{k-1}| / h^2`` and doubles the estimate for
safety: each quantity gets the margin ``max_k |q_{k+1} - 2 q_k + q_{k-1}| / 4``, and a motion is
certified only when ``(max |q| + margin) / limit <= 1`` for stroke, velocity, acceleration, jerk
and force. Where ``q`` has a kink (a jerk jump at a knot of multiplicity 3) the second
difference is large and the margin grows accordingly. The margins and these bound utilisations
are recorded in every exported file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..problem import Evaluation, Problem, UTILISATIONS, profile, score
from ..trajectory import decode, time_scaled, uniform_samples
from ..units import MM

__all__ = ["Certificate", "certificate", "dense_check", "certify", "stretch_factor"]


@dataclass(frozen=True)
class Certificate:
    """The dense check of one motion, with the between-sample margins."""

    rate_hz: float
    samples: int
    spacing_s: float
    evaluation: Evaluation
    """One-row evaluation on the dense grid (sampled peaks)."""
    margin: np.ndarray
    """(5,) between-sample margin of stroke, velocity, acceleration, jerk (SI) and force (N)."""
    bound: np.ndarray
    """(5,) certified utilisation ``(sampled peak + margin) / limit``."""

    @property
    def passed(self) -> bool:
        return bool(np.all(self.bound <= 1.0))

    def to_dict(self) -> dict:
        """Interface units: margins in mm, mm/s, mm/s^2, mm/s^3 and N."""
        scale = np.array([MM, MM, MM, MM, 1.0])
        return {"rate_hz": self.rate_hz, "samples": self.samples, "spacing_s": self.spacing_s,
                "method": "peak + h^2/8 * twice the largest second-difference estimate of |q''|",
                "sampled_utilisation": dict(zip(UTILISATIONS, map(float, self.evaluation.utilisation[0]))),
                "margin": dict(zip(UTILISATIONS, map(float, self.margin / scale))),
                "certified_utilisation": dict(zip(UTILISATIONS, map(float, self.bound))),
                "passed": self.passed}


def certificate(problem: Problem, x, rate: float = 1000.0, min_samples: int = 2000) -> Certificate:
    """Dense check of decision vector ``x`` at ``rate`` Hz (at least ``min_samples``)."""
    spline = decode(problem.layout, x)
    samples = uniform_samples(spline, rate, min_samples)
    prof = profile(problem, spline, samples)
    ev = score(problem, prof, spline)
    L = prof.lengths[0]                                               # (s, 4, 6)
    series = [L[:, 0] - problem.mechanism.stroke_zero, L[:, 1], L[:, 2], L[:, 3], prof.force[0]]
    margin = np.array([np.abs(np.diff(q, n=2, axis=0)).max() / 4.0 if len(q) > 2 else 0.0
                       for q in series])
    peaks = ev.utilisation[0] * problem.limits
    bound = (peaks + margin) / problem.limits
    t = samples.t[0]
    return Certificate(rate_hz=float(rate), samples=int(len(t)),
                       spacing_s=float(t[1] - t[0]) if len(t) > 1 else 0.0,
                       evaluation=ev, margin=margin, bound=bound)

_STRETCH_SLACK = 1.0005
"""Stretch a little beyond the exact factor, so the repaired motion has some margin."""


def dense_check(problem: Problem, x, rate: float = 1000.0, min_samples: int = 2000) -> tuple:
    """Dense check of one decision vector: ``(F, utilisation, energies, bound)`` rows, where
    ``bound`` is the certified utilisation including the between-sample margins."""
    cert = certificate(problem, x, rate, min_samples)
    ev = cert.evaluation
    return ev.F[0], ev.utilisation[0], ev.energies[0], cert.bound


def stretch_factor(utilisation: np.ndarray) -> float:
    """Time-stretch ``lambda >= 1`` that brings velocity, acceleration and jerk within limits
    (``inf`` when stroke or force is exceeded: stretching cannot repair those)."""
    u = np.asarray(utilisation)
    if u[0] > 1.0 or u[4] > 1.0:
        return np.inf
    lam = max(1.0, u[1], np.sqrt(u[2]), np.cbrt(u[3]))
    return lam * _STRETCH_SLACK if lam > 1.0 else 1.0


def _check_and_repair(problem: Problem, x, rate: float, min_samples: int):
    """Dense check of ``x``; a stretch repair if needed. Returns (x, F, U, E) or None."""
    f, u, e, b = dense_check(problem, x, rate, min_samples)
    if np.all(b <= 1.0):
        return x, f, u, e
    lam = stretch_factor(b)
    t_max = problem.layout.upper[-1]
    if not np.isfinite(lam) or x[-problem.layout.n_times:].max() * lam > t_max:
        return None
    lay = problem.layout
    x2 = np.clip(time_scaled(lay, x[None], np.array([lam]))[0], lay.lower, lay.upper)
    f, u, e, b = dense_check(problem, x2, rate, min_samples)
    if np.all(b <= 1.0):
        return x2, f, u, e
    return None


def _certify_chunk(problem: Problem, X, rate, min_samples):
    return [_check_and_repair(problem, x, rate, min_samples) for x in X]


def certify(problem: Problem, X, pool=None, rate: float = 1000.0,
            min_samples: int = 2000) -> tuple[np.ndarray, Evaluation]:
    """Dense-check (and if needed repair) every row of ``X``; return the feasible ones, in
    their original order, with their dense evaluation."""
    X = np.atleast_2d(X)
    if pool is not None and len(X) > 1:
        chunks = np.array_split(X, max(1, min(len(X), 4 * pool.workers)))
        results = [r for part in pool.map(_certify_chunk, [(c, rate, min_samples) for c in chunks])
                   for r in part]
    else:
        results = _certify_chunk(problem, X, rate, min_samples)
    kept = [r for r in results if r is not None]
    if not kept:
        n = problem.n_var
        return np.zeros((0, n)), Evaluation(F=np.zeros((0, 3)), utilisation=np.zeros((0, 5)),
                                            energies=np.zeros((0, 3)))
    Xk, F, U, E = (np.array(v) for v in zip(*kept))
    return Xk, Evaluation(F=F, utilisation=U, energies=E)
