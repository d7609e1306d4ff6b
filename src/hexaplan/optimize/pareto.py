"""Pareto machinery shared by the optimisers: search-space objectives, constrained ranking,
non-dominated filtering, epsilon-box screening and the normalised hypervolume.

The search works on ``(t_f, E, log10 max|jerk|)``: the logarithm is monotone, so it changes
no dominance relation, but it lets a front that spans four decades of jerk be spread evenly.
"""

from __future__ import annotations

import numpy as np
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

__all__ = ["search_objectives", "constrained_ranks", "nondominated", "epsilon_screen",
           "crowding_distance", "hypervolume", "HV_BOUNDS"]

HV_BOUNDS = {"time_s": (9.74, 60.0), "energy_J": (400.0, 1000.0), "log10_jerk": (np.log10(0.0197), np.log10(150.0))}
"""Fixed normalisation of the hypervolume (SPEC floors at the lower ends; the energy range
covers every feasible motion seen on the paper's task). The reference point is the upper
corner."""


def search_objectives(F: np.ndarray) -> np.ndarray:
    """``(n, 3)`` SI objectives -> ``(t_f, E, log10 jerk)``, finite for infinite jerk."""
    F = np.asarray(F, dtype=float)
    out = F.copy()
    out[:, 2] = np.log10(np.clip(F[:, 2], 1e-300, 1e300))
    return out


def nondominated(S: np.ndarray) -> np.ndarray:
    """Indices (sorted) of the non-dominated rows of ``S (n, m)`` (minimisation)."""
    if len(S) == 0:
        return np.zeros(0, dtype=int)
    front = NonDominatedSorting().do(S, only_non_dominated_front=True)
    return np.sort(np.asarray(front, dtype=int))


def constrained_ranks(F: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """Rank ``(n,)`` by Deb's feasibility rules: feasible rows by non-dominated sorting (0 is
    the first front), then infeasible rows after them, ordered by total violation."""
    n = len(F)
    ranks = np.zeros(n, dtype=int)
    feasible = violation <= 0
    idx = np.flatnonzero(feasible)
    top = 0
    if len(idx):
        fronts = NonDominatedSorting().do(search_objectives(F[idx]))
        for r, members in enumerate(fronts):
            ranks[idx[members]] = r
        top = len(fronts)
    bad = np.flatnonzero(~feasible)
    if len(bad):
        levels = np.unique(violation[bad], return_inverse=True)[1]
        ranks[bad] = top + levels
    return ranks


def crowding_distance(S: np.ndarray) -> np.ndarray:
    """NSGA-II crowding distance ``(n,)`` of the rows of ``S``; the extremes get ``inf``."""
    n, m = S.shape
    dist = np.zeros(n)
    if n <= 2:
        return np.full(n, np.inf)
    for j in range(m):
        order = np.argsort(S[:, j], kind="stable")
        col = S[order, j]
        span = col[-1] - col[0]
        dist[order[[0, -1]]] = np.inf
        if span > 0:
            dist[order[1:-1]] += (col[2:] - col[:-2]) / span
    return dist


def epsilon_screen(S: np.ndarray, eps: float, limit: int | None = None) -> np.ndarray:
    """Indices (sorted) that survive epsilon-box screening of search objectives ``S``.

    Boxes are relative: width ``log(1 + eps)`` in ``log t``, ``log E`` and ``ln jerk``. In each
    occupied box the row nearest the box's ideal corner survives, and so does the best row of
    each objective. If more than ``limit`` rows survive, the most crowded are dropped (crowding
    distance), never an extreme; ties are broken by index.
    """
    n = len(S)
    if n == 0 or eps <= 0:
        keep = np.arange(n)
    else:
        logs = np.column_stack([np.log(np.maximum(S[:, 0], 1e-300)),
                                np.log(np.maximum(S[:, 1], 1e-300)), S[:, 2] * np.log(10.0)])
        width = np.log1p(eps)
        boxes = np.floor(logs / width)
        offset = (logs / width - boxes).sum(axis=1)
        order = np.lexsort((np.arange(n), offset))           # nearest corner first
        _, first = np.unique(boxes[order], axis=0, return_index=True)
        keep = np.union1d(order[first], _extremes(S))
    if limit is not None and len(keep) > limit:
        cd = crowding_distance(S[keep])
        cd[np.isin(keep, _extremes(S))] = np.inf
        best = np.lexsort((np.arange(len(keep)), -cd))[:limit]
        keep = np.sort(keep[best])
    return keep


def _extremes(S: np.ndarray) -> np.ndarray:
    """Rows that are best in some objective (first of ties): screening always keeps them."""
    return np.unique(np.argmin(S, axis=0))


def hypervolume(F_out: np.ndarray) -> float:
    """Hypervolume of objectives in interface units ``(time_s, energy_J, max_jerk_mm_s3)``
    in the fixed normalised space of :data:`HV_BOUNDS` (jerk on a log10 scale), with the
    reference point at the upper corner ``(1, 1, 1)``; the unit cube has volume 1."""
    from pymoo.indicators.hv import HV

    F_out = np.atleast_2d(np.asarray(F_out, dtype=float))
    if len(F_out) == 0:
        return 0.0
    lo = np.array([HV_BOUNDS["time_s"][0], HV_BOUNDS["energy_J"][0], HV_BOUNDS["log10_jerk"][0]])
    hi = np.array([HV_BOUNDS["time_s"][1], HV_BOUNDS["energy_J"][1], HV_BOUNDS["log10_jerk"][1]])
    pts = np.column_stack([F_out[:, 0], F_out[:, 1], np.log10(np.maximum(F_out[:, 2], 1e-300))])
    norm = (pts - lo) / (hi - lo)
    norm = norm[np.all(norm < 1.0, axis=1)]
    if len(norm) == 0:
        return 0.0
    return float(HV(ref_point=np.ones(3))(norm))
