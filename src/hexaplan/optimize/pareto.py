"""Pareto machinery shared by the optimisers: search-space objectives, constrained ranking,
non-dominated filtering, epsilon-box screening and the normalised hypervolume.

The search works on ``(t_f, E, log10 max|jerk|)``: the logarithm is monotone, so it changes
no dominance relation, but it lets a front that spans four decades of jerk be spread evenly.
"""

from __future__ import annotations

import numpy as np
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from ..objectives import ENERGY_TIE

__all__ = ["search_objectives", "constrained_ranks", "nondominated", "dominated_within",
           "final_front", "ENERGY_TIE", "epsilon_screen",
           "crowding_distance", "hypervolume", "LOG_OBJECTIVES"]

LOG_OBJECTIVES = (False, False, True)
"""Which of the three objectives (time, energy, jerk) the search sees on a log10 scale."""


def search_objectives(F: np.ndarray, log=LOG_OBJECTIVES) -> np.ndarray:
    """``(n, m)`` objectives -> the search's objectives: log10 of those flagged in ``log``,
    every value finite (infinite jerk becomes 1e300 before the logarithm)."""
    F = np.asarray(F, dtype=float)
    out = np.clip(F, -1e300, 1e300)
    for j, flag in enumerate(log):
        if flag:
            out[:, j] = np.log10(np.clip(F[:, j], 1e-300, 1e300))
    return out


def nondominated(S: np.ndarray) -> np.ndarray:
    """Indices (sorted) of the non-dominated rows of ``S (n, m)`` (minimisation)."""
    if len(S) == 0:
        return np.zeros(0, dtype=int)
    front = NonDominatedSorting().do(S, only_non_dominated_front=True)
    return np.sort(np.asarray(front, dtype=int))


def dominated_within(S: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """``(n,)`` mask of the rows of ``S (n, m)`` dominated once differences within ``tol (n, m)``
    (each row's own numerical uncertainty) are taken as ties: row ``i`` is dominated when
    another row is no worse than ``S_i + tol_i`` in every objective and better than ``S_i -
    tol_i`` in one. A member whose only advantage is a rounding error of its energy (on a pure
    lift every motion needs the same energy) is then not a trade-off."""
    S, tol = np.asarray(S, dtype=float), np.broadcast_to(np.asarray(tol, dtype=float), np.shape(S))
    out = np.zeros(len(S), dtype=bool)
    for a in range(0, len(S), 256):             # blocks of rows: memory ~ 256 n, not n^2
        Si, ti = S[a:a + 256, None, :], tol[a:a + 256, None, :]
        no_worse = (S[None, :, :] <= Si + ti).all(axis=2)          # [i, j]: row j against row i
        better = (S[None, :, :] < Si - ti).any(axis=2)
        beats = no_worse & better
        beats[np.arange(len(beats)), a + np.arange(len(beats))] = False
        out[a:a + 256] = beats.any(axis=1)
    return out




def final_front(F: np.ndarray, objectives) -> np.ndarray:
    """Indices (sorted) of the rows of ``F (n, m)`` (the columns of ``objectives``) that stay
    non-dominated when values within an objective's
    :attr:`~hexaplan.objectives.Objective.tie` of each other are ties: a fraction of the
    value (of ``1 + tie`` on a log-scaled objective); the energy's :data:`ENERGY_TIE`, the
    others' 0 (exact). :func:`hexaplan.front.choose` reads the same ties."""
    objectives = tuple(objectives)
    log = tuple(bool(o.log) for o in objectives)
    S = search_objectives(F, log)
    keep = nondominated(S)
    ties = np.array([float(getattr(o, "tie", 0.0)) for o in objectives])
    if not (ties > 0).any():
        return keep
    size = np.abs(np.asarray(F, dtype=float)[keep])
    with np.errstate(invalid="ignore", over="ignore"):
        tol = np.where(ties > 0, np.where(log, np.log10(1.0 + ties), ties * size), 0.0)
    return keep[~dominated_within(S[keep], np.nan_to_num(tol, nan=0.0, posinf=0.0))]


def constrained_ranks(F: np.ndarray, violation: np.ndarray, log=LOG_OBJECTIVES) -> np.ndarray:
    """Rank ``(n,)`` by Deb's feasibility rules: feasible rows by non-dominated sorting (0 is
    the first front), then infeasible rows after them, ordered by total violation."""
    n = len(F)
    ranks = np.zeros(n, dtype=int)
    feasible = violation <= 0
    idx = np.flatnonzero(feasible)
    top = 0
    if len(idx):
        fronts = NonDominatedSorting().do(search_objectives(F[idx], log))
        for r, members in enumerate(fronts):
            ranks[idx[members]] = r
        top = len(fronts)
    bad = np.flatnonzero(~feasible)
    if len(bad):
        levels = np.unique(np.nan_to_num(violation[bad], nan=np.inf), return_inverse=True)[1]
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


def epsilon_screen(S: np.ndarray, eps: float, limit: int | None = None,
                   log=LOG_OBJECTIVES) -> np.ndarray:
    """Indices (sorted) that survive epsilon-box screening of search objectives ``S (n, m)``.

    Boxes are relative: width ``log(1 + eps)`` in the natural logarithm of every objective
    (``log t``, ``log E`` and ``ln jerk`` for the three of the paper; ``log`` flags the
    columns of ``S`` that :func:`search_objectives` already holds as log10). In each occupied
    box the row nearest the box's ideal corner survives, and so does the best row of each
    objective. If more than ``limit`` rows survive, the most crowded are dropped (crowding
    distance), never an extreme; ties are broken by index.
    """
    n = len(S)
    if n == 0 or eps <= 0:
        keep = np.arange(n)
    else:
        flags = list(log) + [False] * (S.shape[1] - len(log))
        logs = np.column_stack([S[:, j] * np.log(10.0) if flags[j]
                                else np.log(np.maximum(S[:, j], 1e-300))
                                for j in range(S.shape[1])])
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


def hypervolume(F_out: np.ndarray, box: list[dict]) -> float:
    """Hypervolume of objectives in interface units, normalised in ``box`` (one entry per
    objective: ``{"lo", "hi", "log"}``; a log entry's ``lo``/``hi`` are the values, compared on
    a log10 scale), with the reference point at the upper corner ``(1, .., 1)``. Points are
    clipped into the box, so the result is always in [0, 1]."""
    from pymoo.indicators.hv import HV

    F_out = np.atleast_2d(np.asarray(F_out, dtype=float))
    if len(F_out) == 0 or not np.isfinite(F_out).all():
        return 0.0
    cols = []
    for j, b in enumerate(box):
        v, lo, hi = F_out[:, j], float(b["lo"]), float(b["hi"])
        if b.get("log"):
            v, lo, hi = np.log10(np.maximum(v, 1e-300)), np.log10(lo), np.log10(hi)
        cols.append((v - lo) / (hi - lo) if hi > lo else np.zeros_like(v))
    norm = np.clip(np.column_stack(cols), 0.0, 1.0)
    norm = norm[np.all(norm < 1.0, axis=1)]
    if len(norm) == 0:
        return 0.0
    return float(min(1.0, max(0.0, HV(ref_point=np.ones(len(box)))(norm))))


def beyond_box(F_out: np.ndarray, box: list[dict]) -> list[tuple[str, float, int]]:
    """``(objective name, the box's upper end, members beyond it)`` of each objective on
    which some of ``F_out`` (interface units) lie past the box of :func:`hypervolume`: those
    members count nothing there (a short search's front above twice the straight path's
    quasi-static work had a hypervolume of 0, and said nothing of why)."""
    F_out = np.atleast_2d(np.asarray(F_out, dtype=float))
    out = []
    for j, b in enumerate(box):
        if len(F_out) and float(b["hi"]) > float(b["lo"]):
            count = int(np.sum(F_out[:, j] > float(b["hi"])))
            if count:
                out.append((b["name"], float(b["hi"]), count))
    return out
