"""Compiled loops (numba) for the per-sample work that numpy does slowly.

Each kernel has a plain numpy twin in the module that uses it; the tests check that both give
the same numbers. Kernels are compiled on first use and cached on disk (``cache=True``), so
only the first run on a machine pays the compile time. ``HEXAPLAN_NO_NUMBA=1`` in the
environment selects the numpy twins (the reference path of ``benchmarks/bench_speed.py``).
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["enabled", "segment_distances", "singular_extremes"]


def enabled() -> bool:
    """True when the compiled kernels are used."""
    if os.environ.get("HEXAPLAN_NO_NUMBA"):
        return False
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    return True


_COMPILED: dict = {}


def _jit(fn):
    """Compile ``fn`` with numba on first call (cached on disk); numpy twins stay importable
    without numba."""
    name = fn.__name__

    def call(*args):
        kernel = _COMPILED.get(name)
        if kernel is None:
            from numba import njit

            kernel = _COMPILED[name] = njit(cache=True, nogil=True, fastmath=False)(fn)
        return kernel(*args)

    call.__name__ = name
    call.__doc__ = fn.__doc__
    call.py = fn
    return call


@_jit
def _segment_distances(base, ends, pi, pj, out):
    n = ends.shape[0]
    for s in range(n):
        for k in range(pi.shape[0]):
            i, j = pi[k], pj[k]
            d1x = ends[s, i, 0] - base[i, 0]
            d1y = ends[s, i, 1] - base[i, 1]
            d1z = ends[s, i, 2] - base[i, 2]
            d2x = ends[s, j, 0] - base[j, 0]
            d2y = ends[s, j, 1] - base[j, 1]
            d2z = ends[s, j, 2] - base[j, 2]
            rx = base[i, 0] - base[j, 0]
            ry = base[i, 1] - base[j, 1]
            rz = base[i, 2] - base[j, 2]
            a = d1x * d1x + d1y * d1y + d1z * d1z
            e = d2x * d2x + d2y * d2y + d2z * d2z
            b = d1x * d2x + d1y * d2y + d1z * d2z
            c = d1x * rx + d1y * ry + d1z * rz
            f = d2x * rx + d2y * ry + d2z * rz
            if not (math.isfinite(a) and math.isfinite(e)):
                out[s, k] = math.nan
                continue
            a = max(a, 1e-300)
            e = max(e, 1e-300)
            denom = a * e - b * b
            t_s = 0.0
            if denom > 1e-14 * a * e:
                t_s = min(max((b * f - c * e) / denom, 0.0), 1.0)
            t_t = (b * t_s + f) / e
            if t_t < 0.0:
                t_t = 0.0
                t_s = min(max(-c / a, 0.0), 1.0)
            elif t_t > 1.0:
                t_t = 1.0
                t_s = min(max((b - c) / a, 0.0), 1.0)
            gx = rx + d1x * t_s - d2x * t_t
            gy = ry + d1y * t_s - d2y * t_t
            gz = rz + d1z * t_s - d2z * t_t
            out[s, k] = math.sqrt(gx * gx + gy * gy + gz * gz)


def segment_distances(base: np.ndarray, ends: np.ndarray, pi: np.ndarray, pj: np.ndarray) -> np.ndarray:
    """``(N, P)`` distances between segments ``base[i] ends[:, i]`` and ``base[j] ends[:, j]``
    for the pairs ``(pi[k], pj[k])``; ``ends (N, n, 3)``."""
    ends = np.ascontiguousarray(ends.reshape(-1, ends.shape[-2], 3), dtype=np.float64)
    out = np.empty((len(ends), len(pi)))
    _segment_distances(np.ascontiguousarray(base, dtype=np.float64), ends,
                       np.ascontiguousarray(pi, dtype=np.int64), np.ascontiguousarray(pj, dtype=np.int64), out)
    return out


@_jit
def _singular_extremes(mats, out):
    n, m = mats.shape[0], mats.shape[2]
    a = np.empty((mats.shape[1], m))
    for s in range(n):
        finite = True
        for r in range(mats.shape[1]):
            for c in range(m):
                v = mats[s, r, c]
                a[r, c] = v
                if not math.isfinite(v):
                    finite = False
        if not finite:
            out[s, 0] = 0.0
            out[s, 1] = 0.0
            continue
        # one-sided Jacobi (Hestenes): rotate column pairs until all are orthogonal; the
        # singular values are then the column norms
        for sweep in range(60):
            off = 0.0
            for p in range(m - 1):
                for q in range(p + 1, m):
                    alpha = 0.0
                    beta = 0.0
                    gamma = 0.0
                    for r in range(a.shape[0]):
                        alpha += a[r, p] * a[r, p]
                        beta += a[r, q] * a[r, q]
                        gamma += a[r, p] * a[r, q]
                    if gamma == 0.0:
                        continue
                    rel = abs(gamma) / math.sqrt(alpha * beta) if alpha * beta > 0 else 0.0
                    off = max(off, rel)
                    if rel < 1e-15:
                        continue
                    zeta = (beta - alpha) / (2.0 * gamma)
                    t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                    cs = 1.0 / math.sqrt(1.0 + t * t)
                    sn = cs * t
                    for r in range(a.shape[0]):
                        x, y = a[r, p], a[r, q]
                        a[r, p] = cs * x - sn * y
                        a[r, q] = sn * x + cs * y
            if off < 1e-15:
                break
        hi = 0.0
        lo = math.inf
        for c in range(m):
            norm = 0.0
            for r in range(a.shape[0]):
                norm += a[r, c] * a[r, c]
            norm = math.sqrt(norm)
            hi = max(hi, norm)
            lo = min(lo, norm)
        out[s, 0] = hi
        out[s, 1] = lo


def singular_extremes(mats: np.ndarray) -> np.ndarray:
    """``(..., 2)`` largest and smallest singular value of square matrices ``(..., m, m)``
    (zeros for a non-finite matrix)."""
    lead = mats.shape[:-2]
    flat = np.ascontiguousarray(mats.reshape((-1,) + mats.shape[-2:]), dtype=np.float64)
    out = np.empty((len(flat), 2))
    _singular_extremes(flat, out)
    return out.reshape(lead + (2,))
