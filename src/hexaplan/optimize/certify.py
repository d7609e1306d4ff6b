"""The dense re-check that every returned solution passes, with a time-stretch repair.

The search and the refinement score motions on a coarse grid (a fixed number of samples per
knot interval); a peak between two samples can exceed a limit. Every solution a run returns is
therefore re-evaluated on a uniform grid of at least ``rate`` Hz and ``min_samples`` samples,
and only the feasible ones are kept, with the objectives of that dense check.

A motion that fails the dense check only on velocity, acceleration or jerk is repaired by
stretching time: replacing ``t`` by ``lambda t`` (``lambda >= 1``) divides the leg velocity by
``lambda``, the acceleration by ``lambda^2`` and the jerk by ``lambda^3`` without changing the
path, so ``lambda = max(u_v, u_a^(1/2), u_j^(1/3))`` brings each back to its limit. The
stretched motion is checked again and kept only if it passes.
"""

from __future__ import annotations

import numpy as np

from ..problem import Evaluation, Problem
from ..trajectory import time_scaled

__all__ = ["dense_check", "certify", "stretch_factor"]

_STRETCH_SLACK = 1.0005
"""Stretch a little beyond the exact factor, so the repaired motion has some margin."""


def dense_check(problem: Problem, x, rate: float = 1000.0, min_samples: int = 2000) -> tuple:
    """Dense evaluation of one decision vector: ``(F, utilisation, energies)`` rows."""
    ev = problem.evaluate_dense(x, rate=rate, min_samples=min_samples)
    return ev.F[0], ev.utilisation[0], ev.energies[0]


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
    f, u, e = dense_check(problem, x, rate, min_samples)
    if np.all(u <= 1.0):
        return x, f, u, e
    lam = stretch_factor(u)
    t_max = problem.layout.upper[-1]
    if not np.isfinite(lam) or x[-problem.layout.n_times:].max() * lam > t_max:
        return None
    x2 = time_scaled(problem.layout, x[None], np.array([lam]))[0]
    f, u, e = dense_check(problem, x2, rate, min_samples)
    if np.all(u <= 1.0):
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
