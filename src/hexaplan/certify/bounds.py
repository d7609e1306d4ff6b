"""Rigorous bounds on how fast every limited quantity can change between two samples.

The certification samples a motion on a grid that contains every knot; between two samples
``t_j < t_{j+1}`` of the same knot interval it needs, for each constraint, an upper bound on
``|d ratio / dt|`` (and, where available, on ``|d^2 ratio / dt^2|``) valid at *every* instant
of that sub-interval. This module derives them from first principles, in three steps:

1. **Pose derivatives.** On each knot interval the k-th derivative of the spline is a
   B-spline of degree ``p - k`` whose control points are differences of the original ones
   (NURBS Book eq. 3.8); by the convex-hull property each coordinate of the k-th derivative
   lies between the smallest and largest of its local control points. This bounds
   ``|p^(k)|`` (position) and ``|theta_j^(k)|`` (each Euler angle) for k = 1..5.
2. **Rotation.** For an elementary rotation ``Q(theta(t))`` every derivative with respect to
   ``theta`` has norm 1, so by Faa di Bruno ``||d^k Q / dt^k|| <= B_k(|theta'|, ..,
   |theta^(k)|)`` (complete Bell polynomials), and by Leibniz's rule on ``R = Q_a Q_b Q_c``
   ``||R^(k)|| <= sum k!/(a! b! c!) B_a B_b B_c``. The angular velocity follows:
   ``|w| = ||R'||``, ``|w'| <= ||R''|| + ||R'||^2``, ``|w''| <= ||R'''|| + 3 ||R''|| ||R'||``.
3. **Legs.** ``L_i^(k) = p^(k) + R^(k) B_i`` gives ``|L_i^(k)|``; on a sub-interval the leg
   length lies within ``[min - h |L'|/2, max + h |L'|/2]`` of its two sampled values, and the
   derivatives of ``l = |L|`` follow from those of ``q = L . L = l^2`` (for example
   ``l l'' = L'.L' - l'^2 + L.L''``), each bounded term by term.

The actuator force's first and second derivatives use second-order bound arithmetic (a
value bound and two derivative bounds carried together through sums and products by Leibniz's
rule) over the virtual-work wrench of :mod:`hexaplan.dynamics`, then ``tau' = J^-T (W' -
J'^T tau)`` and ``tau'' = J^-T (W'' - J''^T tau - 2 J'^T tau')`` with ``||J^-T|| <= 1 /
sigma_min(J)``, ``sigma_min`` bounded below on the sub-interval by Weyl's inequality. This is
done twice, and the smaller bound kept: with the Jacobian of the twist at the platform's
origin, and with the scaled Jacobian of the conditioning limit (the twist at the joint
centroid, the moments divided by the characteristic length), whose bound does not grow as a
machine gets smaller (in SI units the unscaled Jacobian of a machine of millimetres is nearly
singular).

Every bound is conservative: the tests check each against the largest value found on a grid
a hundred times finer (``tests/test_certify.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import factorial

import numpy as np

from ..rotations import factor_axes
from ..trajectory import Spline

__all__ = ["IntervalBounds", "pose_derivative_bounds", "bell_bounds", "rotation_bounds",
           "MAX_ORDER"]

MAX_ORDER = 5
"""Highest pose derivative bounded (the jerk's second derivative needs the fifth)."""


def pose_derivative_bounds(spline: Spline, order: int = MAX_ORDER) -> np.ndarray:
    """``(n_spans, order + 1, 6)`` bound of ``|d^k P_c / dt^k|`` on every knot span of a
    one-spline batch (span ``mu`` is row ``mu - p``; spans of zero length give zeros).

    Row ``k = 0`` bounds the pose coordinates themselves.
    """
    knots, ctrl, p = spline.knots[0], spline.control[0], spline.degree
    n_ctrl = len(ctrl)
    spans = np.arange(p, n_ctrl)
    out = np.zeros((len(spans), order + 1, ctrl.shape[1]))
    q = ctrl.copy()
    for k in range(order + 1):
        if k > 0:
            if k > p:
                break
            den = knots[p + 1: p + len(q)] - knots[k: k + len(q) - 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                q = np.where(den[:, None] > 0, (p - k + 1) * np.diff(q, axis=0) / den[:, None], 0.0)
        # on span mu the k-th derivative combines q[mu - p .. mu - k]
        for r, mu in enumerate(spans):
            local = q[mu - p: mu - k + 1]
            out[r, k] = np.abs(local).max(axis=0) if len(local) else 0.0
    length = knots[spans + 1] - knots[spans]
    out[length <= 0] = 0.0
    return out


def bell_bounds(x: np.ndarray) -> np.ndarray:
    """Complete Bell polynomials ``B_0 .. B_5`` of ``x[..., 1..5]`` (``x[..., 0]`` unused):
    ``(..., 6)``. They bound the derivatives of ``f(theta(t))`` when every derivative of ``f``
    has norm at most 1."""
    x1, x2, x3, x4, x5 = (x[..., k] for k in range(1, 6))
    return np.stack([
        np.ones_like(x1),
        x1,
        x1**2 + x2,
        x1**3 + 3 * x1 * x2 + x3,
        x1**4 + 6 * x1**2 * x2 + 4 * x1 * x3 + 3 * x2**2 + x4,
        x1**5 + 10 * x1**3 * x2 + 15 * x1 * x2**2 + 10 * x1**2 * x3 + 10 * x2 * x3
        + 5 * x1 * x4 + x5,
    ], axis=-1)


def rotation_bounds(angle_bounds: np.ndarray, euler: str) -> np.ndarray:
    """``(..., 6)`` bound of ``||d^k R / dt^k||`` (k = 0..5) from ``(..., 6, 3)`` bounds of the
    Euler angles' derivatives (row k: k-th derivative; column: angle index)."""
    factors = [bell_bounds(angle_bounds[..., :, idx]) for _, idx in factor_axes(euler)]
    a, b, c = factors
    out = np.zeros(angle_bounds.shape[:-2] + (6,))
    for k in range(6):
        for i in range(k + 1):
            for j in range(k - i + 1):
                m = k - i - j
                out[..., k] += (factorial(k) // (factorial(i) * factorial(j) * factorial(m))
                                * a[..., i] * b[..., j] * c[..., m])
    return out


class _B:
    """A value bound ``v``, a first-derivative bound ``d`` and a second-derivative bound
    ``dd`` (all >= 0), carried through sums and products by Leibniz's rule: ``|ab| <= v_a
    v_b``, ``|(ab)'| <= d_a v_b + v_a d_b`` and ``|(ab)''| <= dd_a v_b + 2 d_a d_b + v_a dd_b``
    (norms of vectors, matrices, dot and cross products all obey these)."""

    __slots__ = ("v", "d", "dd")

    def __init__(self, v, d=0.0, dd=0.0):
        self.v, self.d, self.dd = v, d, dd

    def __add__(self, o):
        o = o if isinstance(o, _B) else _B(abs(o))
        return _B(self.v + o.v, self.d + o.d, self.dd + o.dd)

    __radd__ = __add__

    def __mul__(self, o):
        if not isinstance(o, _B):
            return _B(abs(o) * self.v, abs(o) * self.d, abs(o) * self.dd)
        return _B(self.v * o.v, self.d * o.v + self.v * o.d,
                  self.dd * o.v + 2.0 * self.d * o.d + self.v * o.dd)

    __rmul__ = __mul__

    def summed(self) -> "_B":
        """The bound of a sum over the last axis (the six legs)."""
        return _B(self.v.sum(axis=-1), self.d.sum(axis=-1), self.dd.sum(axis=-1))


def _norm2(a: _B, b: _B) -> _B:
    """The bound of the stacked vector ``[a; b]``."""
    return _B(np.sqrt(a.v**2 + b.v**2), np.sqrt(a.d**2 + b.d**2), np.sqrt(a.dd**2 + b.dd**2))


@dataclass
class IntervalBounds:
    """Bounds on every sub-interval ``[t_j, t_{j+1}]`` of a one-motion profile.

    Parameters
    ----------
    prof : Profile
        The sampled motion (one spline, ``s`` samples, sorted in time, every knot included).
    spline : Spline
        The motion's spline (batch of one).
    mechanism : Mechanism
        Geometry and mass model.
    span_bounds : (n_spans, 6, 6) array, optional
        :func:`pose_derivative_bounds` of the spline, if already computed.

    Attributes
    ----------
    h : (s - 1,) array
        Sub-interval widths (0 between the two one-sided samples at a knot).
    P : (s - 1, 6) array
        Bound of ``|p^(k)|``, k = 0..5.
    Rn : (s - 1, 6) array
        Bound of ``||R^(k)||``.
    omega : (s - 1,) array
        Bound of the angular speed ``|w|``.
    L : (s - 1, 6, 6) array
        ``L[:, k, i]``: bound of ``|L_i^(k)|`` (k >= 1).
    lmin, lmax : (s - 1, 6) arrays
        Bounds of the leg lengths on each sub-interval.
    """

    prof: object
    spline: Spline
    mechanism: object
    span_bounds: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        prof, spline, mech = self.prof, self.spline, self.mechanism
        p = spline.degree
        t = prof.samples.t[0]
        span = prof.samples.span[0]
        same = span[1:] == span[:-1]
        self.h = np.where(same, np.diff(t), 0.0)
        table = self.span_bounds if self.span_bounds is not None else pose_derivative_bounds(spline)
        per = table[span[:-1] - p]                                  # (s-1, 6 orders, 6 coords)
        self.P = np.linalg.norm(per[..., :3], axis=-1)
        self.Rn = rotation_bounds(per[..., 3:], mech.euler)
        self.omega = self.Rn[:, 1]
        bn = np.linalg.norm(mech.platform, axis=1)                  # |B_i|
        self.bnorm = bn
        self.L = self.P[:, :, None] + self.Rn[:, :, None] * bn      # (s-1, 6, 6)
        l = prof.lengths[0, :, 0, :]                                # (s, 6)
        half = 0.5 * self.h[:, None] * self.L[:, 1]
        self.lmin = np.minimum(l[:-1], l[1:]) - half
        self.lmax = np.maximum(l[:-1], l[1:]) + half
        self._ok = self.lmin > 0

    # -- legs ----------------------------------------------------------------------------------
    def _safe(self, value: np.ndarray) -> np.ndarray:
        """Infinite where a leg may vanish; zero width sub-intervals contribute nothing."""
        value = np.where(self._ok, value, np.inf)
        return np.where(self.h[:, None] > 0, value, 0.0)

    def leg_rate(self, k: int) -> np.ndarray:
        """``(s - 1, 6)`` bound of ``|d^k l_i / dt^k|`` on every sub-interval (k = 1..5)."""
        if k in self._cache:
            return self._cache[k]
        L, lmin, lmax = self.L, np.where(self._ok, self.lmin, 1.0), self.lmax
        L1, L2, L3, L4, L5 = (L[:, j] for j in range(1, 6))
        if k == 1:
            out = L1
        else:
            l1 = self.leg_rate(1)
            if k == 2:
                out = (L1**2 + lmax * L2) / lmin
            else:
                l2 = self.leg_rate(2)
                if k == 3:
                    out = (3 * L1 * L2 + lmax * L3 + 3 * l1 * l2) / lmin
                else:
                    l3 = self.leg_rate(3)
                    if k == 4:
                        out = (lmax * L4 + 4 * L1 * L3 + 3 * L2**2 + 4 * l1 * l3 + 3 * l2**2) / lmin
                    elif k == 5:
                        l4 = self.leg_rate(4)
                        out = (lmax * L5 + 5 * L1 * L4 + 10 * L2 * L3 + 5 * l1 * l4
                               + 10 * l2 * l3) / lmin
                    else:
                        raise ValueError(f"leg rates are bounded up to order 5, not {k}")
        out = self._safe(out)
        self._cache[k] = out
        return out

    def axis_rate(self) -> np.ndarray:
        """``(s - 1, 6)`` bound of ``|s_i'|``, the turning rate of each leg's axis."""
        return self._safe(self.L[:, 1] / np.where(self._ok, self.lmin, 1.0))

    @property
    def joint_speed(self) -> np.ndarray:
        """``(s - 1, 6)`` bound of the speed of each platform joint ``|B_i'|`` in {S}."""
        return self.L[:, 1]

    # -- forces --------------------------------------------------------------------------------
    def force_rate(self) -> np.ndarray:
        """``(s - 1, 6)`` bound of ``|tau_i'|`` on every sub-interval (N/s)."""
        return self._force_bounds()[0]

    def force_curvature(self) -> np.ndarray:
        """``(s - 1, 6)`` bound of ``|tau_i''|`` on every sub-interval (N/s^2): with it, the
        excess between two samples shrinks with the square of their spacing, which matters
        when the static load alone takes most of the force limit."""
        return self._force_bounds()[1]

    def _force_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of ``|tau'|`` and ``|tau''|``: the virtual-work wrench carried through
        :class:`_B` (value, first and second derivative), then ``J^T tau = W`` differentiated
        once and twice: ``J^T tau' = W' - J'^T tau`` and ``J^T tau'' = W'' - J''^T tau - 2
        J'^T tau'``, with ``||J^-T|| <= 1 / sigma_min(J)``."""
        if "force" in self._cache:
            return self._cache["force"]
        mech = self.mechanism
        ok = self._ok.all(axis=1)
        lmin = np.where(self._ok, self.lmin, 1.0)
        lmax = self.lmax
        L = self.L
        Rn = self.Rn
        g = float(np.linalg.norm(mech.gravity))
        l1, l2, l3, l4 = (self.leg_rate(k) for k in (1, 2, 3, 4))
        # derivatives of the unit leg axis s = L / l, from L^(k) = sum_j C(k, j) l^(j) s^(k-j)
        s1 = L[:, 1] / lmin
        S2 = (L[:, 2] + l2 + 2 * l1 * s1) / lmin
        S3 = (L[:, 3] + l3 + 3 * l2 * s1 + 3 * l1 * S2) / lmin
        S4 = (L[:, 4] + l4 + 4 * l3 * s1 + 6 * l2 * S2 + 4 * l1 * S3) / lmin
        s = _B(1.0, s1, S2)
        dds = _B(S2, S3, S4)
        dl, ddl = _B(l1, l2, l3), _B(l2, l3, l4)
        inv_l = _B(1.0 / lmin, l1 / lmin**2, (2 * l1**2 + lmax * l2) / lmin**3)
        proj = _B(1.0, 2 * s1, 2 * S2 + 2 * s1**2)                             # I - s s^T
        grav = _B(g)
        e1, e2 = mech.lower_com, mech.upper_com
        f1 = mech.lower_mass * (e1 * dds + grav)
        arm = _B(np.maximum(lmax - e2, e2 - lmin).clip(min=0.0), l1, l2)      # |l - e2|
        f2 = mech.upper_mass * (ddl * s + 2.0 * (dl * _B(s1, S2, S3)) + arm * dds + grav)
        torque = (mech.lower_inertia + mech.upper_inertia) * (s * dds)
        ratio2 = _B(np.maximum(np.abs(1 - e2 / lmin), np.abs(1 - e2 / lmax)), e2 * l1 / lmin**2,
                    e2 * (lmax * l2 + 2 * l1**2) / lmin**3)                      # 1 - e2 / l
        f_leg = (e1 * (inv_l * proj * f1) + s * s * f2 + ratio2 * proj * f2 + torque * s * inv_l)
        # platform: the angular velocity and its rates from ||R^(k)|| ([w] = R' R^T)
        om = _B(Rn[:, 1], Rn[:, 2] + Rn[:, 1] ** 2, Rn[:, 3] + 3 * Rn[:, 2] * Rn[:, 1])
        dom = _B(om.d, om.dd, Rn[:, 4] + 4 * Rn[:, 3] * Rn[:, 1] + 3 * Rn[:, 2] ** 2)
        inertia = float(np.linalg.norm(mech.platform_inertia, 2))
        iw = _B(inertia, 2 * Rn[:, 1] * inertia, 2 * (Rn[:, 2] + Rn[:, 1] ** 2) * inertia)
        c = float(np.linalg.norm(mech.platform_com))
        fp = mech.platform_mass * (_B(self.P[:, 2], self.P[:, 3], self.P[:, 4])
                                   + _B(Rn[:, 2] * c, Rn[:, 3] * c, Rn[:, 4] * c) + grav)
        force = fp + f_leg.summed()
        ext_f, ext_m = (float(np.linalg.norm(mech.external_wrench[k:k + 3])) for k in (0, 3))

        def moment(point: np.ndarray) -> _B:
            """The bound of the wrench's moment about ``point`` (in {M}, carried by the
            platform): the platform's own, the legs' and the external one."""
            lever = np.linalg.norm(mech.platform - point, axis=1)               # |B_i - q|
            arm = _B(lever, Rn[:, 1, None] * lever, Rn[:, 2, None] * lever)
            cq = float(np.linalg.norm(mech.platform_com - point))
            q = float(np.linalg.norm(point))
            mp = iw * dom + om * (iw * om) + _B(cq, Rn[:, 1] * cq, Rn[:, 2] * cq) * fp
            return (mp + (arm * f_leg).summed() + ext_m
                    + _B(q * ext_f, Rn[:, 1] * q * ext_f, Rn[:, 2] * q * ext_f))

        # tau = J^-T W, twice: J with the twist at the platform's origin (rows [s_i, (R B_i)
        # x s_i]) and the scaled J of the conditioning limit (the twist at the joint centroid
        # c, rows [s_i, (R (B_i - c)) x s_i / L_c], wrench [F, M_c / L_c]); both bounds hold,
        # the smaller is kept: on a small machine the unscaled J is nearly singular in its
        # units (lever arms of millimetres), and its bound of tau was many times the force
        origin = self._tau_bounds(_norm2(force + ext_f, moment(np.zeros(3))),
                                  self.bnorm, self._sigma_min(), ok, s1, S2)
        if mech.joint_centroid is not None:
            lc = mech.characteristic_length
            from ..constraints.conditioning import scaled_singular_values

            scaled = self._tau_bounds(
                _norm2(force + ext_f, moment(mech.joint_centroid) * (1.0 / lc)),
                np.linalg.norm(mech.platform - mech.joint_centroid, axis=1) / lc,
                scaled_singular_values(self.prof, mech)[0, :, -1], ok, s1, S2)
            origin = tuple(np.minimum(a, b) for a, b in zip(origin, scaled))
        wide = self.h > 0
        out = tuple(np.where(wide, v, 0.0)[:, None] * np.ones(6) for v in origin)
        self._cache["force"] = out
        return out

    def _tau_bounds(self, wr: _B, rho: np.ndarray, sigma: np.ndarray, ok: np.ndarray,
                    s1: np.ndarray, S2: np.ndarray):
        """Bounds of ``|tau'|`` and ``|tau''|`` from the bound ``wr`` of the wrench that
        ``J^T tau = W`` balances, for a Jacobian whose rows are ``[s_i, (R r_i) x s_i]`` with
        ``|r_i| = rho_i`` and smallest singular value ``sigma`` at the samples: ``sigma_min``
        on the sub-interval by Weyl's inequality, ``||J'||`` and ``||J''||`` from those of
        ``s_i`` (bounded by ``s1`` and ``S2``) and ``R r_i``."""
        Rn = self.Rn
        dj = np.sqrt((s1**2 + (rho * (Rn[:, 1, None] + s1)) ** 2).sum(axis=1))
        dj2 = np.sqrt((S2**2 + (rho * (Rn[:, 2, None] + 2 * Rn[:, 1, None] * s1 + S2)) ** 2)
                      .sum(axis=1))
        low = np.minimum(sigma[:-1], sigma[1:]) - 0.5 * self.h * dj
        good = ok & (low > 0)
        low = np.where(good, low, 1.0)
        tau = wr.v / low
        rate = np.where(good, (wr.d + dj * tau) / low, np.inf)
        curvature = np.where(good, (wr.dd + dj2 * tau + 2 * dj * rate) / low, np.inf)
        return rate, curvature

    def _sigma_min(self) -> np.ndarray:
        """``(s,)`` smallest singular value of the Jacobian at every sample."""
        return self.prof.cached("jacobian_sigma_min", self._compute_sigma_min)

    def _compute_sigma_min(self) -> np.ndarray:
        prof = self.prof
        legs = prof.legs[0]
        s = legs / prof.lengths[0, :, 0, :, None]
        rb = np.einsum("sab,ib->sia", prof.rotation[0], self.mechanism.platform)
        J = np.concatenate([s, np.cross(rb, s)], axis=-1)
        from ..constraints.conditioning import singular_values

        return singular_values(J)[:, 1]
