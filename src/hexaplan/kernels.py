"""Compiled loops (numba) for the per-sample work that numpy does slowly.

Each kernel has a plain numpy twin in the module that uses it; the tests check that both give
the same numbers. Kernels are compiled on first use and cached on disk (``cache=True``), so
only the first run on a machine pays the compile time. ``HEXAPLAN_NO_NUMBA=1`` in the
environment selects the numpy twins (the reference path of ``benchmarks/bench_speed.py``).
This module imports numba; the modules that use it import it only when they need it.
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["enabled", "format_g", "joint_angles", "scaled_singular_extremes", "segment_distances",
           "singular_extremes"]


def enabled() -> bool:
    """True when the compiled kernels are used."""
    if os.environ.get("HEXAPLAN_NO_NUMBA"):
        return False
    try:
        import numba  # noqa: F401 (installed?)
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    return True


def _f64(x, *shape) -> np.ndarray:
    """``x`` as a C-contiguous, writable float64 array (reshaped to ``shape`` when given), as
    the compiled kernels take it: numba compiles a kernel again for a read-only array (its own
    type), so a read-only one (a mechanism's constants) is copied, and each kernel has the
    one compiled version that the test suite's warm-up (``tests/conftest.py``) fills."""
    x = np.reshape(x, shape) if shape else x
    return _writable(np.ascontiguousarray(x, dtype=np.float64))


def _i64(x) -> np.ndarray:
    """``x`` as a C-contiguous, writable int64 array (see :func:`_f64`)."""
    return _writable(np.ascontiguousarray(x, dtype=np.int64))


def _writable(x: np.ndarray) -> np.ndarray:
    return x if x.flags.writeable else x.copy()


def _jit(fn=None, *, inline: bool = False):
    """numba's ``njit``, compiled lazily on first call and cached on disk; ``inline``: written
    into each caller (small helpers of a hot loop)."""
    from numba import njit

    if fn is None:
        return lambda f: _jit(f, inline=inline)
    return njit(cache=True, nogil=True, inline="always" if inline else "never")(fn)


@_jit
def _point_segment(px, py, pz, ax, ay, az, dx, dy, dz):
    """Distance from the point p to the segment a + s d, s in [0, 1]."""
    dd = max(dx * dx + dy * dy + dz * dz, 1e-300)
    s = ((px - ax) * dx + (py - ay) * dy + (pz - az) * dz) / dd
    s = min(max(s, 0.0), 1.0)
    gx = px - (ax + dx * s)
    gy = py - (ay + dy * s)
    gz = pz - (az + dz * s)
    return math.sqrt(gx * gx + gy * gy + gz * gz)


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
            best = math.sqrt(gx * gx + gy * gy + gz * gz)
            # an end of one segment against the other (hexaplan.constraints.clearance)
            ax, ay, az = base[i, 0], base[i, 1], base[i, 2]
            bx, by, bz = base[j, 0], base[j, 1], base[j, 2]
            best = min(best, _point_segment(ax, ay, az, bx, by, bz, d2x, d2y, d2z))
            best = min(best, _point_segment(ax + d1x, ay + d1y, az + d1z, bx, by, bz, d2x, d2y, d2z))
            best = min(best, _point_segment(bx, by, bz, ax, ay, az, d1x, d1y, d1z))
            best = min(best, _point_segment(bx + d2x, by + d2y, bz + d2z, ax, ay, az, d1x, d1y, d1z))
            out[s, k] = best


def segment_distances(base: np.ndarray, ends: np.ndarray, pi: np.ndarray, pj: np.ndarray) -> np.ndarray:
    """``(N, P)`` distances between segments ``base[i] ends[:, i]`` and ``base[j] ends[:, j]``
    for the pairs ``(pi[k], pj[k])``; ``ends (N, n, 3)``."""
    ends = _f64(ends, -1, ends.shape[-2], 3)
    out = np.empty((len(ends), len(pi)))
    _segment_distances(_f64(base), ends,
                       _i64(pi), _i64(pj), out)
    return out


@_jit
def _identity(v):
    """Set the square matrix ``v`` to the identity (loops: numba compiles them in a fraction
    of the time of ``v[:, :] = np.eye(m)``)."""
    for r in range(v.shape[0]):
        for c in range(v.shape[1]):
            v[r, c] = 1.0 if r == c else 0.0


@_jit
def _extremes_one(mat, v, w, a, out):
    """Largest and smallest singular value of one matrix ``mat (rows, m)`` into ``out[0:2]``,
    warm-started from ``v`` (the right singular vectors of the matrix before: consecutive
    samples of a motion have nearly the same matrix, so the columns of ``mat v`` are nearly
    orthogonal already, and ``mat v`` has the singular values of ``mat`` for any orthogonal
    ``v``); ``v`` is updated for the next. ``w`` and ``a`` are work arrays."""
    rows, m = mat.shape[0], mat.shape[1]
    for r in range(rows):
        for c in range(m):
            if not math.isfinite(mat[r, c]):
                out[0] = 0.0
                out[1] = 0.0
                _identity(v)
                return
    for r in range(rows):
        for c in range(m):
            acc = 0.0
            for k in range(m):
                acc += mat[r, k] * v[k, c]
            a[r, c] = acc
    for r in range(m):
        for c in range(m):
            w[r, c] = v[r, c]
    # one-sided Jacobi (Hestenes): rotate column pairs until all are orthogonal; the
    # singular values are then the column norms
    for sweep in range(60):
        off = 0.0
        for p in range(m - 1):
            for q in range(p + 1, m):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for r in range(rows):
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
                for r in range(rows):
                    x, y = a[r, p], a[r, q]
                    a[r, p] = cs * x - sn * y
                    a[r, q] = sn * x + cs * y
                for r in range(m):
                    x, y = w[r, p], w[r, q]
                    w[r, p] = cs * x - sn * y
                    w[r, q] = sn * x + cs * y
        if off < 1e-15:
            break
    hi = 0.0
    lo = math.inf
    for c in range(m):
        norm = 0.0
        for r in range(rows):
            norm += a[r, c] * a[r, c]
        norm = math.sqrt(norm)
        hi = max(hi, norm)
        lo = min(lo, norm)
    out[0] = hi
    out[1] = lo
    for r in range(m):
        for c in range(m):
            v[r, c] = w[r, c]


@_jit
def _reorthonormalise(v):
    """Gram-Schmidt on the columns of ``v`` (the accumulated rotations drift by rounding)."""
    m = v.shape[0]
    for c in range(m):
        for k in range(c):
            dot = 0.0
            for r in range(m):
                dot += v[r, c] * v[r, k]
            for r in range(m):
                v[r, c] -= dot * v[r, k]
        norm = 0.0
        for r in range(m):
            norm += v[r, c] * v[r, c]
        norm = math.sqrt(norm)
        for r in range(m):
            v[r, c] /= norm


@_jit
def _singular_extremes(mats, run, out):
    n, rows, m = mats.shape[0], mats.shape[1], mats.shape[2]
    a = np.empty((rows, m))
    v = np.empty((m, m))
    w = np.empty((m, m))
    for s in range(n):
        if s % run == 0:
            _identity(v)
        _extremes_one(mats[s], v, w, a, out[s])
        if s % run % 8 == 7:
            _reorthonormalise(v)


@_jit
def _scaled_singular_extremes(legs, l0, rot, arm, lc, run, out):
    """:func:`_singular_extremes` of the scaled Jacobians (rows ``[s_i, (R arm_i) x s_i /
    lc]``, :mod:`hexaplan.constraints.conditioning`) built sample by sample from the leg
    vectors ``legs (N, k, 3)``, lengths ``l0 (N, k)`` and rotations ``rot (N, 3, 3)``."""
    n, k = l0.shape
    mat = np.empty((k, 6))
    a = np.empty((k, 6))
    v = np.empty((6, 6))
    w = np.empty((6, 6))
    for s in range(n):
        if s % run == 0:
            _identity(v)
        for i in range(k):
            ux = legs[s, i, 0] / l0[s, i]
            uy = legs[s, i, 1] / l0[s, i]
            uz = legs[s, i, 2] / l0[s, i]
            ax = rot[s, 0, 0] * arm[i, 0] + rot[s, 0, 1] * arm[i, 1] + rot[s, 0, 2] * arm[i, 2]
            ay = rot[s, 1, 0] * arm[i, 0] + rot[s, 1, 1] * arm[i, 1] + rot[s, 1, 2] * arm[i, 2]
            az = rot[s, 2, 0] * arm[i, 0] + rot[s, 2, 1] * arm[i, 1] + rot[s, 2, 2] * arm[i, 2]
            mat[i, 0] = ux
            mat[i, 1] = uy
            mat[i, 2] = uz
            mat[i, 3] = (ay * uz - az * uy) / lc
            mat[i, 4] = (az * ux - ax * uz) / lc
            mat[i, 5] = (ax * uy - ay * ux) / lc
        _extremes_one(mat, v, w, a, out[s])
        if s % run % 8 == 7:
            _reorthonormalise(v)


def _run(lead: tuple) -> int:
    """Samples of one motion in arrays of leading shape ``lead`` (the last axis; 1 for a
    single matrix): the singular-value kernels warm-start from the sample before only within
    one motion, so each motion's values are the same whatever else is in the batch (a cached
    or a split evaluation gives the same bits)."""
    return max(int(lead[-1]), 1) if lead else 1


def scaled_singular_extremes(legs, l0, rot, arm, lc: float) -> np.ndarray:
    """``(..., 2)`` largest and smallest singular value of the scaled Jacobian at every
    sample of leg vectors ``legs (..., k, 3)``, lengths ``l0 (..., k)`` and rotations
    ``rot (..., 3, 3)``; ``arm (k, 3)`` are the platform joints about the joint centroid in
    {M} and ``lc`` the characteristic length (zeros where a value is not finite)."""
    lead = l0.shape[:-1]
    k = l0.shape[-1]
    out = np.empty((int(np.prod(lead, dtype=np.int64)), 2))
    _scaled_singular_extremes(_f64(legs, -1, k, 3), _f64(l0, -1, k), _f64(rot, -1, 3, 3),
                              _f64(arm, k, 3), float(lc), _run(lead), out)
    return out.reshape(lead + (2,))


@_jit
def _joint_angles(legs, l0, rot, base_axes, platform_axes, out):
    """``out[0]``: angle between each leg axis and its base joint's neutral axis;
    ``out[1]``: and its platform joint's axis carried by the platform (``R b_i``), as
    ``atan2(|s x a|, s . a)`` (:mod:`hexaplan.constraints.joint_angles`)."""
    n, k = l0.shape
    for s in range(n):
        for i in range(k):
            ux = legs[s, i, 0] / l0[s, i]
            uy = legs[s, i, 1] / l0[s, i]
            uz = legs[s, i, 2] / l0[s, i]
            for where in range(2):
                if where == 0:
                    ax, ay, az = base_axes[i, 0], base_axes[i, 1], base_axes[i, 2]
                else:
                    b0, b1, b2 = platform_axes[i, 0], platform_axes[i, 1], platform_axes[i, 2]
                    ax = rot[s, 0, 0] * b0 + rot[s, 0, 1] * b1 + rot[s, 0, 2] * b2
                    ay = rot[s, 1, 0] * b0 + rot[s, 1, 1] * b1 + rot[s, 1, 2] * b2
                    az = rot[s, 2, 0] * b0 + rot[s, 2, 1] * b1 + rot[s, 2, 2] * b2
                cx = uy * az - uz * ay
                cy = uz * ax - ux * az
                cz = ux * ay - uy * ax
                out[where, s, i] = math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz),
                                              ux * ax + uy * ay + uz * az)


def joint_angles(legs, l0, rot, base_axes, platform_axes) -> np.ndarray:
    """``(2, ..., k)`` base and platform joint angles (rad) at every sample of leg vectors
    ``legs (..., k, 3)``, lengths ``l0 (..., k)`` and rotations ``rot (..., 3, 3)``."""
    lead = l0.shape[:-1]
    k = l0.shape[-1]
    out = np.empty((2, int(np.prod(lead, dtype=np.int64)), k))
    _joint_angles(_f64(legs, -1, k, 3), _f64(l0, -1, k), _f64(rot, -1, 3, 3),
                  _f64(base_axes, k, 3), _f64(platform_axes, k, 3), out)
    return out.reshape((2,) + lead + (k,))


def singular_extremes(mats: np.ndarray) -> np.ndarray:
    """``(..., 2)`` largest and smallest singular value of square matrices ``(..., m, m)``
    (zeros for a non-finite matrix)."""
    lead = mats.shape[:-2]
    flat = _f64(mats, -1, *mats.shape[-2:])
    out = np.empty((len(flat), 2))
    _singular_extremes(flat, _run(lead), out)
    return out.reshape(lead + (2,))


# ---------------------------------------------------------------------------------------------
# the sampled motion: spline -> pose derivatives -> leg motion -> virtual-work forces


@_jit
def _basis_table(knots, mu, u, p, ndu, left, right):
    """Piegl-Tiller A2.2 for one parameter: ``ndu[j, r]`` (``j <= r``) is the basis function
    ``N_{mu-r+j, r}(u)`` of every degree ``r <= p``; zero-length knot spans contribute nothing."""
    ndu[0, 0] = 1.0
    for j in range(1, p + 1):
        left[j] = u - knots[mu + 1 - j]
        right[j] = knots[mu + j] - u
        saved = 0.0
        for r in range(j):
            den = right[r + 1] + left[j - r]
            temp = ndu[r, j - 1] / den if den != 0.0 else 0.0
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved


@_jit
def _derivative_points(knots, control, mu, p, qv, D):
    """``D[k, j, c]``, k = 0..3, j = 0..p-k: the control points of the k-th derivative in knot
    span ``mu``, the degree ``p - k`` B-spline of differences over knot spans (NURBS Book eq.
    3.8), accurate when knots cluster (see :func:`hexaplan.trajectory.evaluate_t`). They are
    the same for every sample of the span."""
    for c in range(control.shape[1]):
        for j in range(p + 1):
            qv[j] = control[mu - p + j, c]
        for k in range(4):
            if k > p:
                break
            if k > 0:
                for j in range(p - k + 1):
                    den = knots[mu + j + 1] - knots[mu - p + j + k]
                    qv[j] = (p - k + 1) * (qv[j + 1] - qv[j]) / den if den != 0.0 else 0.0
            for j in range(p - k + 1):
                D[k, j, c] = qv[j]


@_jit
def _pose_derivatives(D, p, ndu, P):
    """``P[k, c]``, k = 0..3: the k-th derivative at the parameter of the basis table ``ndu``
    from the span's derivative control points ``D`` (:func:`_derivative_points`)."""
    for c in range(P.shape[1]):
        for k in range(4):
            if k > p:
                P[k, c] = 0.0
                continue
            acc = 0.0
            for j in range(p - k + 1):
                acc += ndu[j, p - k] * D[k, j, c]
            P[k, c] = acc


@_jit
def _elementary_cs(th, cs):
    """``cs[n] = (c_n, s_n)``: d^n/dt^n of ``cos`` and ``sin`` of the angle ``th(t)``, n = 0..3,
    from its derivatives ``th[0..3]`` (chain rule): the entries of the derivatives of an
    elementary rotation."""
    c, s = math.cos(th[0]), math.sin(th[0])
    d1, d2, d3 = th[1], th[2], th[3]
    cs[0, 0], cs[0, 1] = c, s
    cs[1, 0], cs[1, 1] = -s * d1, c * d1
    cs[2, 0], cs[2, 1] = -c * d1 * d1 - s * d2, -s * d1 * d1 + c * d2
    cs[3, 0] = s * d1 ** 3 - 3 * c * d1 * d2 - s * d3
    cs[3, 1] = -c * d1 ** 3 - 3 * s * d1 * d2 + c * d3


@_jit
def _elementary_derivs(axis, cs, out):
    """``out[n]`` = d^n/dt^n of the elementary rotation about ``axis``, n = 0..3, from the
    derivatives ``cs`` of its cosine and sine (:func:`_elementary_cs`)."""
    i = (axis + 1) % 3
    j = (axis + 2) % 3
    for n in range(4):
        for r in range(3):
            for q in range(3):
                out[n, r, q] = 0.0
        cn, sn = cs[n, 0], cs[n, 1]
        out[n, i, i] = cn
        out[n, j, j] = cn
        out[n, i, j] = -sn
        out[n, j, i] = sn
        if n == 0:
            out[n, axis, axis] = 1.0


@_jit
def _leibniz_elementary(A, axis, cs, out):
    """``out[n] = sum_k C(n, k) A[k] E[n - k]`` for n = 0..3, where ``E[d]`` is the d-th
    derivative of the elementary rotation about ``axis`` whose cosine and sine derivatives are
    ``cs`` (:func:`_elementary_cs`). The same sums as the full 3x3 products, term for term in
    the same order, without the terms of ``E``'s structural zeros (a third of the work)."""
    binom = ((1.0, 0.0, 0.0, 0.0), (1.0, 1.0, 0.0, 0.0), (1.0, 2.0, 1.0, 0.0), (1.0, 3.0, 3.0, 1.0))
    i = (axis + 1) % 3
    j = (axis + 2) % 3
    for n in range(4):
        for r in range(3):
            acc_a = 0.0
            acc_i = 0.0
            acc_j = 0.0
            for k in range(n + 1):
                w = binom[n][k]
                d = n - k
                c, s = cs[d, 0], cs[d, 1]
                if d == 0:
                    acc_a += w * A[k, r, axis] * 1.0
                # column i of E[d]: c at row i, s at row j; column j: -s at row i, c at row j
                if i < j:
                    acc_i += w * A[k, r, i] * c
                    acc_i += w * A[k, r, j] * s
                    acc_j += w * A[k, r, i] * -s
                    acc_j += w * A[k, r, j] * c
                else:
                    acc_i += w * A[k, r, j] * s
                    acc_i += w * A[k, r, i] * c
                    acc_j += w * A[k, r, j] * c
                    acc_j += w * A[k, r, i] * -s
            out[n, r, axis] = acc_a
            out[n, r, i] = acc_i
            out[n, r, j] = acc_j


@_jit
def _profile(knots, control, degree, t, span, axes, angle_idx, base, platform, gravity,
             mass, com, inertia, m1, e1, i1, m2, e2, i2, wext, singular,
             pose_out, len_out, force_out, legs_out, rot_out):
    n, s = t.shape
    p = degree
    ndu = np.zeros((p + 1, p + 1))
    qv = np.zeros(p + 1)
    D = np.zeros((4, p + 1, 6))
    left = np.zeros(p + 1)
    right = np.zeros(p + 1)
    P = np.zeros((4, 6))
    Q = np.zeros((4, 3, 3))
    CS = np.zeros((3, 4, 2))
    M = np.zeros((4, 3, 3))
    R = np.zeros((4, 3, 3))
    L = np.zeros((4, 6, 3))
    th = np.zeros(4)
    jt = np.zeros((6, 6))
    w6 = np.zeros(6)
    wv = np.zeros(3)
    dwv = np.zeros(3)
    rc = np.zeros(3)
    ac = np.zeros(3)
    Iw_dw = np.zeros(3)
    Iw_w = np.zeros(3)
    bt = np.zeros(3)
    ib = np.zeros(3)
    gx, gy, gz = gravity[0], gravity[1], gravity[2]
    for b in range(n):
        last = -1
        for q in range(s):
            mu = span[b, q]
            if mu != last:
                _derivative_points(knots[b], control[b], mu, p, qv, D)
                last = mu
            _basis_table(knots[b], mu, t[b, q], p, ndu, left, right)
            _pose_derivatives(D, p, ndu, P)
            for k in range(4):
                for c in range(6):
                    pose_out[b, q, k, c] = P[k, c]
            for f in range(3):
                for k in range(4):
                    th[k] = P[k, 3 + angle_idx[f]]
                _elementary_cs(th, CS[f])
            # R = E_1 E_2 E_3 and its derivatives (Leibniz's rule), each product with an
            # elementary rotation done without its structural zeros
            _elementary_derivs(axes[0], CS[0], Q)
            _leibniz_elementary(Q, axes[1], CS[1], M)
            _leibniz_elementary(M, axes[2], CS[2], R)
            for r in range(3):
                for c in range(3):
                    rot_out[b, q, r, c] = R[0, r, c]
            # legs: L^(k) = p^(k) + R^(k) B_i (- A_i at k = 0)
            for i in range(6):
                for k in range(4):
                    for c in range(3):
                        acc = P[k, c]
                        for m in range(3):
                            acc += R[k, c, m] * platform[i, m]
                        if k == 0:
                            acc -= base[i, c]
                        L[k, i, c] = acc
                for c in range(3):
                    legs_out[b, q, i, c] = L[0, i, c]
                q00 = L[0, i, 0] ** 2 + L[0, i, 1] ** 2 + L[0, i, 2] ** 2
                l0 = math.sqrt(q00)
                d01 = L[0, i, 0] * L[1, i, 0] + L[0, i, 1] * L[1, i, 1] + L[0, i, 2] * L[1, i, 2]
                d11 = L[1, i, 0] ** 2 + L[1, i, 1] ** 2 + L[1, i, 2] ** 2
                d02 = L[0, i, 0] * L[2, i, 0] + L[0, i, 1] * L[2, i, 1] + L[0, i, 2] * L[2, i, 2]
                d12 = L[1, i, 0] * L[2, i, 0] + L[1, i, 1] * L[2, i, 1] + L[1, i, 2] * L[2, i, 2]
                d03 = L[0, i, 0] * L[3, i, 0] + L[0, i, 1] * L[3, i, 1] + L[0, i, 2] * L[3, i, 2]
                l1 = d01 / l0
                l2 = (d11 + d02 - l1 * l1) / l0
                l3 = (3.0 * d12 + d03 - 3.0 * l1 * l2) / l0
                len_out[b, q, 0, i] = l0
                len_out[b, q, 1, i] = l1
                len_out[b, q, 2, i] = l2
                len_out[b, q, 3, i] = l3
            # the required wrench (hexaplan.dynamics.wrench, sample by sample)
            for a_ in range(3):
                ii = (2, 0, 1)[a_]
                jj = (1, 2, 0)[a_]
                e10 = 0.0
                e01 = 0.0
                f20 = 0.0
                f02 = 0.0
                h10 = 0.0
                h01 = 0.0
                for m in range(3):
                    e10 += R[1, ii, m] * R[0, jj, m]
                    e01 += R[1, jj, m] * R[0, ii, m]
                    f20 += R[2, ii, m] * R[0, jj, m]
                    f02 += R[2, jj, m] * R[0, ii, m]
                    h10 += R[1, ii, m] * R[1, jj, m]
                    h01 += R[1, jj, m] * R[1, ii, m]
                wv[a_] = 0.5 * (e10 - e01)
                dwv[a_] = 0.5 * (f20 - f02) + 0.5 * (h10 - h01)
            for c in range(3):
                acc = 0.0
                acc2 = 0.0
                for m in range(3):
                    acc += R[0, c, m] * com[m]
                    acc2 += R[2, c, m] * com[m]
                rc[c] = acc
                ac[c] = P[2, c] + acc2
            F0 = mass * (ac[0] - gx)
            F1 = mass * (ac[1] - gy)
            F2 = mass * (ac[2] - gz)
            # I_w v = R (I (R^T v))
            for which in range(2):
                vec = dwv if which == 0 else wv
                out = Iw_dw if which == 0 else Iw_w
                for c in range(3):
                    acc = 0.0
                    for m in range(3):
                        acc += R[0, m, c] * vec[m]
                    bt[c] = acc
                for c in range(3):
                    acc = 0.0
                    for m in range(3):
                        acc += inertia[c, m] * bt[m]
                    ib[c] = acc
                for c in range(3):
                    acc = 0.0
                    for m in range(3):
                        acc += R[0, c, m] * ib[m]
                    out[c] = acc
            M0 = Iw_dw[0] + (wv[1] * Iw_w[2] - wv[2] * Iw_w[1]) + (rc[1] * F2 - rc[2] * F1)
            M1 = Iw_dw[1] + (wv[2] * Iw_w[0] - wv[0] * Iw_w[2]) + (rc[2] * F0 - rc[0] * F2)
            M2 = Iw_dw[2] + (wv[0] * Iw_w[1] - wv[1] * Iw_w[0]) + (rc[0] * F1 - rc[1] * F0)
            finite = True
            for i in range(6):
                l0 = len_out[b, q, 0, i]
                dl = len_out[b, q, 1, i]
                ddl = len_out[b, q, 2, i]
                sx = L[0, i, 0] / l0
                sy = L[0, i, 1] / l0
                sz = L[0, i, 2] / l0
                dsx = (L[1, i, 0] - dl * sx) / l0
                dsy = (L[1, i, 1] - dl * sy) / l0
                dsz = (L[1, i, 2] - dl * sz) / l0
                ddsx = (L[2, i, 0] - ddl * sx - 2.0 * dl * dsx) / l0
                ddsy = (L[2, i, 1] - ddl * sy - 2.0 * dl * dsy) / l0
                ddsz = (L[2, i, 2] - ddl * sz - 2.0 * dl * dsz) / l0
                f1x = m1 * (e1 * ddsx - gx)
                f1y = m1 * (e1 * ddsy - gy)
                f1z = m1 * (e1 * ddsz - gz)
                f2x = m2 * (ddl * sx + 2.0 * dl * dsx + (l0 - e2) * ddsx - gx)
                f2y = m2 * (ddl * sy + 2.0 * dl * dsy + (l0 - e2) * ddsy - gy)
                f2z = m2 * (ddl * sz + 2.0 * dl * dsz + (l0 - e2) * ddsz - gz)
                it = i1 + i2
                tx = it * (sy * ddsz - sz * ddsy)
                ty = it * (sz * ddsx - sx * ddsz)
                tz = it * (sx * ddsy - sy * ddsx)
                a1 = sx * f1x + sy * f1y + sz * f1z
                a2 = sx * f2x + sy * f2y + sz * f2z
                k1 = e1 / l0
                k2 = (l0 - e2) / l0
                fx = k1 * (f1x - sx * a1) + sx * a2 + k2 * (f2x - sx * a2) + (ty * sz - tz * sy) / l0
                fy = k1 * (f1y - sy * a1) + sy * a2 + k2 * (f2y - sy * a2) + (tz * sx - tx * sz) / l0
                fz = k1 * (f1z - sz * a1) + sz * a2 + k2 * (f2z - sz * a2) + (tx * sy - ty * sx) / l0
                rbx = L[0, i, 0] + base[i, 0] - P[0, 0]
                rby = L[0, i, 1] + base[i, 1] - P[0, 1]
                rbz = L[0, i, 2] + base[i, 2] - P[0, 2]
                F0 += fx
                F1 += fy
                F2 += fz
                M0 += rby * fz - rbz * fy
                M1 += rbz * fx - rbx * fz
                M2 += rbx * fy - rby * fx
                jt[0, i] = sx
                jt[1, i] = sy
                jt[2, i] = sz
                jt[3, i] = rby * sz - rbz * sy
                jt[4, i] = rbz * sx - rbx * sz
                jt[5, i] = rbx * sy - rby * sx
            w6[0] = F0 - wext[0]
            w6[1] = F1 - wext[1]
            w6[2] = F2 - wext[2]
            w6[3] = M0 - wext[3]
            w6[4] = M1 - wext[4]
            w6[5] = M2 - wext[5]
            hadamard = 1.0
            for r in range(6):
                nr = 0.0
                for c in range(6):
                    v = jt[r, c]
                    if not math.isfinite(v):
                        finite = False
                    nr += v * v
                hadamard *= math.sqrt(nr)
                if not math.isfinite(w6[r]):
                    finite = False
            if not finite:
                for i in range(6):
                    force_out[b, q, i] = math.inf
                continue
            # Gaussian elimination with partial pivoting; det = product of the pivots
            det = 1.0
            for col in range(6):
                piv = col
                big = abs(jt[col, col])
                for r in range(col + 1, 6):
                    if abs(jt[r, col]) > big:
                        big = abs(jt[r, col])
                        piv = r
                if piv != col:
                    for c in range(6):
                        tmp = jt[col, c]
                        jt[col, c] = jt[piv, c]
                        jt[piv, c] = tmp
                    tmp = w6[col]
                    w6[col] = w6[piv]
                    w6[piv] = tmp
                    det = -det
                pv = jt[col, col]
                det *= pv
                if pv == 0.0:
                    break
                for r in range(col + 1, 6):
                    fac = jt[r, col] / pv
                    if fac != 0.0:
                        for c in range(col, 6):
                            jt[r, c] -= fac * jt[col, c]
                        w6[r] -= fac * w6[col]
            if not (abs(det) > singular * hadamard):
                for i in range(6):
                    force_out[b, q, i] = math.inf
                continue
            for r in range(5, -1, -1):
                acc = w6[r]
                for c in range(r + 1, 6):
                    acc -= jt[r, c] * w6[c]
                w6[r] = acc / jt[r, r]
            for i in range(6):
                force_out[b, q, i] = w6[i]


def sample_profile_arrays(mech, spline, t: np.ndarray, span: np.ndarray):
    """Pose (n, s, 4, 6), leg lengths (n, s, 4, 6), forces (n, s, 6), leg vectors (n, s, 6, 3)
    and rotations (n, s, 3, 3) of splines at their samples: the compiled twin of
    :func:`hexaplan.profile.sample_profile`'s numpy path (same formulas, sample by sample)."""
    from .dynamics import SINGULAR
    from .rotations import factor_axes

    n, s = t.shape
    factors = factor_axes(mech.euler)
    axes = np.array([a for a, _ in factors], dtype=np.int64)
    idx = np.array([i for _, i in factors], dtype=np.int64)
    pose = np.empty((n, s, 4, 6))
    lengths = np.empty((n, s, 4, 6))
    force = np.empty((n, s, 6))
    legs = np.empty((n, s, 6, 3))
    rot = np.empty((n, s, 3, 3))
    _profile(_f64(spline.knots), _f64(spline.control), int(spline.degree), _f64(t),
             _i64(span), axes, idx, _f64(mech.base),
             _f64(mech.platform), _f64(mech.gravity), float(mech.platform_mass),
             _f64(mech.platform_com), _f64(mech.platform_inertia), float(mech.lower_mass),
             float(mech.lower_com), float(mech.lower_inertia), float(mech.upper_mass),
             float(mech.upper_com), float(mech.upper_inertia), _f64(mech.external_wrench),
             float(SINGULAR), pose, lengths, force, legs, rot)
    return pose, lengths, force, legs, rot


# ---------------------------------------------------------------------------------------------
# CSV text: Python's "%.Pg" and repr of many numbers


_POW10 = np.array([10.0 ** k for k in range(23)])
"""The powers of ten a double holds exactly."""
_IPOW10 = np.array([10 ** k for k in range(19)], dtype=np.int64)
"""The powers of ten an int64 holds."""
G_MAX_PRECISION = 12
"""Largest ``P`` of ``"%.Pg"`` the compiled formatter takes: its error margin, ``1e-15 *
10**P``, must stay far below the half unit of a rounding tie (at 12 digits, 0.001: about 0.2 %
of the values are rounded exactly by Python instead), and ``10**P`` far under the 2**53 a
double counts exactly."""
REPR = 0
"""The style of a column written as Python's ``repr`` (the shortest text that reads back as
the same double) in :func:`format_table`; a positive style ``P`` is ``"%.Pg"``."""
_REPR_MARGIN = 1e-9
"""How near the edge of a double's rounding interval (in units of the 17th digit, where the
interval is at least 1.1 units wide and the distance is known to about 1e-15) a candidate
must be for :func:`_repr_one` to leave it to Python."""


@_jit(inline=True)
def _g_one(v, prec, pow10, ipow10):
    """``(m, e, unsure)``: the ``prec`` significant digits (an integer ``m`` in
    ``[10**(prec-1), 10**prec)``) and decimal exponent ``e`` of the finite non-zero ``v``,
    rounded to nearest. One multiplication by an exact power of ten is off the true product by
    at most half an ulp, far less than the margin: where the product lies within the margin of
    a rounding tie, or the power of ten is not exact, ``unsure`` is set and the caller rounds
    that value exactly."""
    top = ipow10[prec]
    low = ipow10[prec - 1]
    margin = 1e-15 * top
    a = abs(v)
    x = int(math.floor(math.log10(a)))
    q = 0.0
    for _ in range(3):                      # log10 may be one off either way
        k = prec - 1 - x
        if k > 22 or k < -22:
            return 0, 0, True
        q = a * pow10[k] if k >= 0 else a / pow10[-k]
        if q < low:
            x -= 1
        elif q >= top:
            x += 1
        else:
            break
    if not low <= q < top or abs(q - math.floor(q) - 0.5) < margin:
        return 0, 0, True
    r = int(math.floor(q + 0.5))
    if r == top:                             # 9.99...95 rounds up to the next decade
        r = low
        x += 1
    return r, x, False


@_jit(inline=True)
def _two_product(a, b):
    """``a * b`` as ``hi + lo`` exactly (Dekker's product, no fused multiply-add needed)."""
    p = a * b
    t = 134217729.0 * a
    ah = t - (t - a)
    al = a - ah
    t = 134217729.0 * b
    bh = t - (t - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


@_jit(inline=True)
def _candidate(whole, frac, half, digits, ipow10):
    """Round-trip test of ``digits`` significant digits of a double whose value, in units of
    its 17th digit, is ``whole + frac`` exactly (``whole`` an integer in ``[1e16, 1e17)``,
    ``0 <= frac < 1``), ``half`` (exact) half the gap to its neighbours: ``(status, scaled)``,
    the nearest ``digits``-digit decimal as a 17-digit integer and whether it reads back as the
    double (1), does not (0) or is too near the edge, or a tie, to say (-1)."""
    unit = ipow10[17 - digits]
    q = whole // unit
    rest = whole - q * unit
    if unit == 1:
        up = frac > 0.5
        tie = frac == 0.5
    else:
        mid = unit // 2
        up = rest > mid or (rest == mid and frac > 0.0)
        tie = rest == mid and frac == 0.0
    scaled = (q + (1 if up else 0)) * unit
    dist = abs(float(scaled - whole) - frac)
    if tie or abs(dist - half) <= _REPR_MARGIN:
        return -1, scaled
    return (1 if dist < half else 0), scaled


@_jit(inline=True)
def _repr_one(v, pow10, ipow10):
    """``(m, e, unsure)`` of Python's ``repr`` of the finite non-zero ``v``: the shortest
    digits that read back as ``v`` (an integer ``m``, trailing zeros dropped) and the decimal
    exponent ``e`` of the first. ``v * 10**k`` is held exactly as two doubles, so each
    candidate's distance from ``v`` is known to about 1e-15 of the 17th digit; fewer digits
    round-trip only if more do, so the shortest is found by bisection (after a look at 16 and 15,
    which most computed values need). Left to the caller
    (``unsure``): magnitudes outside ``[1e-4, 1e16)`` (a power of ten there is not exact),
    powers of two (their lower gap is half the upper), ties and candidates within
    :data:`_REPR_MARGIN` of the interval's edge."""
    a = abs(v)
    frac2, ex = math.frexp(a)
    if not 1e-4 <= a < 1e16 or frac2 == 0.5:
        return 0, 0, True
    x = int(math.floor(math.log10(a)))
    hi = 0.0
    lo = 0.0
    found = False
    for _ in range(3):                      # log10 may be one off either way
        k = 16 - x
        if k < 0 or k > 22:
            return 0, 0, True
        hi, lo = _two_product(a, pow10[k])
        if hi < 1e16 or (hi == 1e16 and lo < 0.0):
            x -= 1
        elif hi > 1e17 or (hi == 1e17 and lo >= 0.0):
            x += 1
        else:
            found = True
            break
    if not found:
        return 0, 0, True
    low = math.floor(lo)                    # hi is an integer (above 2**53); lo is small
    whole = int(hi) + int(low)
    frac = lo - low
    half = math.ldexp(1.0, ex - 54) * pow10[16 - x]       # half an ulp, exactly
    first = 1
    last = 17                                # 17 digits always read back
    for probe in (16, 15):                   # most computed values need 16 or 17
        status, _ = _candidate(whole, frac, half, probe, ipow10)
        if status < 0:
            return 0, 0, True
        if status == 0:
            first = probe + 1
            break
        last = probe
    while first < last:
        mid = (first + last) // 2
        status, _ = _candidate(whole, frac, half, mid, ipow10)
        if status < 0:
            return 0, 0, True
        if status == 1:
            last = mid
        else:
            first = mid + 1
    status, scaled = _candidate(whole, frac, half, first, ipow10)
    if status != 1:
        return 0, 0, True
    if scaled == ipow10[17]:                 # rounded up to the next decade
        scaled = ipow10[16]
        x += 1
    while scaled % 10 == 0:
        scaled //= 10
    return scaled, x, False


@_jit
def _digits(flat, cols, style, pow10, ipow10, m, e, unsure):
    """The digits ``m`` and exponent ``e`` of every finite non-zero value (column ``k`` of
    ``cols`` in ``style[k]``: :data:`REPR` or ``P`` of ``"%.Pg"``); ``unsure`` where the caller
    must find them exactly."""
    for i in range(flat.size // cols):
        for k in range(cols):
            j = i * cols + k
            v = flat[j]
            m[j] = 0
            e[j] = 0
            unsure[j] = False
            if not math.isfinite(v) or v == 0.0:
                continue
            if style[k] == REPR:
                m[j], e[j], unsure[j] = _repr_one(v, pow10, ipow10)
            else:
                m[j], e[j], unsure[j] = _g_one(v, style[k], pow10, ipow10)


@_jit
def _text(flat, m, e, cols, style, out):
    """Write ``flat`` into ``out`` (bytes), ``cols`` values a line (comma-separated, each line
    ending in a newline), each value in its column's style (``"%.Pg"`` or ``repr``) from the
    digits of :func:`_digits`; returns the bytes written."""
    digits = np.empty(20, dtype=np.uint8)
    pos = 0
    for j in range(flat.size):
        v = flat[j]
        prec = style[j % cols]
        if math.isnan(v):
            out[pos] = 110
            out[pos + 1] = 97
            out[pos + 2] = 110
            pos += 3
        elif math.isinf(v) or v == 0.0:
            if math.copysign(1.0, v) < 0.0:
                out[pos] = 45
                pos += 1
            if v == 0.0:
                out[pos] = 48
                pos += 1
                if prec == REPR:
                    out[pos] = 46
                    out[pos + 1] = 48
                    pos += 2
            else:
                out[pos] = 105
                out[pos + 1] = 110
                out[pos + 2] = 102
                pos += 3
        else:
            if v < 0.0:
                out[pos] = 45
                pos += 1
            r = m[j]
            nd = 0
            while r > 0:                         # the digits, last first
                digits[nd] = 48 + r % 10
                r //= 10
                nd += 1
            for d in range(nd // 2):             # first first
                digits[d], digits[nd - 1 - d] = digits[nd - 1 - d], digits[d]
            while nd > 1 and digits[nd - 1] == 48:
                nd -= 1
            x = e[j]
            if -4 <= x < (16 if prec == REPR else prec):
                if x >= 0:
                    for d in range(x + 1):
                        out[pos] = digits[d] if d < nd else 48
                        pos += 1
                    if nd > x + 1:
                        out[pos] = 46
                        pos += 1
                        for d in range(x + 1, nd):
                            out[pos] = digits[d]
                            pos += 1
                    elif prec == REPR:
                        out[pos] = 46
                        out[pos + 1] = 48
                        pos += 2
                else:
                    out[pos] = 48
                    out[pos + 1] = 46
                    pos += 2
                    for _ in range(-x - 1):
                        out[pos] = 48
                        pos += 1
                    for d in range(nd):
                        out[pos] = digits[d]
                        pos += 1
            else:
                out[pos] = digits[0]
                pos += 1
                if nd > 1:
                    out[pos] = 46
                    pos += 1
                    for d in range(1, nd):
                        out[pos] = digits[d]
                        pos += 1
                out[pos] = 101
                out[pos + 1] = 45 if x < 0 else 43
                pos += 2
                ax = -x if x < 0 else x
                width = 3 if ax >= 100 else 2
                for d in range(width - 1, -1, -1):
                    out[pos + d] = 48 + ax % 10
                    ax //= 10
                pos += width
        out[pos] = 44 if (j + 1) % cols else 10
        pos += 1
    return pos


def format_table(rows: np.ndarray, styles) -> str:
    """The values of ``rows (n, c)``, comma-separated, a line per row (each ending in a
    newline), column ``k`` as ``"%.Pg"`` with ``P = styles[k]`` (at most
    :data:`G_MAX_PRECISION`) or, where ``styles[k]`` is :data:`REPR`, as Python's ``repr``:
    exactly Python's text, compiled (the few values the compiled loop cannot decide are
    formatted by Python)."""
    rows = _f64(np.atleast_2d(rows))
    style = np.array(np.broadcast_to(np.asarray(styles, dtype=np.int64), rows.shape[1:]))
    if np.any(style > G_MAX_PRECISION) or np.any(style < 0):
        raise ValueError(f"styles must be {REPR} (repr) or 1..{G_MAX_PRECISION}, not {styles}")
    flat = rows.ravel()
    m = np.empty(flat.size, dtype=np.int64)
    e = np.empty(flat.size, dtype=np.int64)
    unsure = np.empty(flat.size, dtype=np.bool_)
    _digits(flat, rows.shape[1], style, _POW10, _IPOW10, m, e, unsure)
    for j in np.flatnonzero(unsure):             # decided exactly, by Python
        m[j], e[j] = _python_digits(float(flat[j]), int(style[j % rows.shape[1]]))
    out = np.empty(flat.size * 26, dtype=np.uint8)
    n = _text(flat, m, e, rows.shape[1], style, out)
    return out[:n].tobytes().decode("ascii")


def _python_digits(v: float, style: int) -> tuple[int, int]:
    """``(m, e)`` of :func:`_digits` for one value, from Python's own text."""
    if style == REPR:
        from decimal import Decimal

        _, digits, exponent = Decimal(repr(abs(v))).as_tuple()
        value = int("".join(map(str, digits)))
        while value % 10 == 0:
            value //= 10
        return value, len(digits) + exponent - 1
    mantissa, exponent = f"{abs(v):.{style - 1}e}".split("e")
    return int(mantissa.replace(".", "")), int(exponent)


def format_g(rows: np.ndarray, precision: int) -> str:
    """``"%.{precision}g"`` of every value of ``rows (n, c)``, comma-separated, a line per row
    (each ending in a newline): exactly Python's text, compiled (``precision`` at most
    :data:`G_MAX_PRECISION`)."""
    return format_table(rows, precision)
