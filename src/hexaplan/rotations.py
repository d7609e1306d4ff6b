"""Rotations in pose space and their exact time derivatives, batched.

A pose's orientation is three Euler angles ``(alpha, beta, gamma)`` in a convention named as
scipy names it: lower case for rotations about fixed axes (``"xyz"``: ``R = Rz(gamma) Ry(beta)
Rx(alpha)``, the default), upper case for moving axes. The time derivatives of ``R`` follow
from those of the angles by the chain rule on each elementary rotation and Leibniz's rule on
their product, up to the third derivative (what the leg jerk needs).

This module depends on numpy (scipy for :func:`angles_near`'s fallback) and the config's list
of conventions; the mechanism, kinematics and constraints build on it.
"""

from __future__ import annotations

from math import comb

import numpy as np

from ._layout import from_last, to_last
from .config import EULER_SEQUENCES
from .errors import UserError

__all__ = ["rotation_matrix", "rotation_derivatives", "rotation_t", "euler_rate_matrix",
           "angular_velocity", "vee", "factor_axes", "angles_near"]


_AXIS = {"x": 0, "y": 1, "z": 2}


def _factors(euler: str) -> list[tuple[int, int]]:
    """(axis, angle index) of each elementary rotation, in the order they multiply."""
    if euler not in EULER_SEQUENCES:
        raise UserError(f"euler must be one of scipy's 24 conventions ('xyz' ... 'ZYZ', lower "
                        f"case for fixed axes, upper case for moving), got {euler!r}")
    axes = [(_AXIS[c.lower()], i) for i, c in enumerate(euler)]
    return axes[::-1] if euler.islower() else axes


def _cos_sin_derivatives(derivs) -> list[tuple[np.ndarray, np.ndarray]]:
    """Time derivatives of ``cos(th(t))`` and ``sin(th(t))`` from those of ``th``.

    ``derivs[k]`` is the k-th derivative of the angle (k <= 3); returns
    ``[(c, s), (c', s'), ...]`` by the chain rule.
    """
    order = len(derivs) - 1
    if order > 3:
        raise ValueError("rotation derivatives are implemented up to order 3")
    c, s = np.cos(derivs[0]), np.sin(derivs[0])
    out = [(c, s)]
    if order >= 1:
        d1 = derivs[1]
        out.append((-s * d1, c * d1))
    if order >= 2:
        d2 = derivs[2]
        out.append((-c * d1**2 - s * d2, -s * d1**2 + c * d2))
    if order >= 3:
        d3 = derivs[3]
        out.append((s * d1**3 - 3 * c * d1 * d2 - s * d3, -c * d1**3 - 3 * s * d1 * d2 + c * d3))
    return out


_PLANE = [(1, 2), (2, 0), (0, 1)]  # the coordinate plane each elementary rotation turns

def _times_elementary_t(m: np.ndarray, axis: int, derivs: np.ndarray) -> np.ndarray:
    """Derivatives of ``M(t) Q_axis(th(t))`` by Leibniz's rule (batch-last layout).

    ``m (3, 3, K+1, M)`` holds ``M`` and its derivatives, ``derivs (K+1, M)`` the angle's.
    ``Q`` only mixes columns ``i, j`` and its derivatives vanish on the axis column, so each
    term is a few column operations instead of a 3x3 product.
    """
    order = m.shape[2] - 1
    cs = _cos_sin_derivatives(derivs)
    i, j = _PLANE[axis]
    out = np.zeros_like(m)
    out[:, axis] = m[:, axis]
    for n in range(order + 1):
        for q in range(n + 1):
            w = comb(n, q)
            mi, mj = m[:, i, n - q], m[:, j, n - q]
            c, s = cs[q]
            if w != 1:
                c, s = w * c, w * s
            out[:, i, n] += mi * c + mj * s
            out[:, j, n] += mj * c - mi * s
    return out


def rotation_t(angles: np.ndarray, euler: str) -> np.ndarray:
    """``angles (3, K+1, M)`` -> ``d^k R / dt^k`` as ``(3, 3, K+1, M)``."""
    out = np.zeros((3, 3) + angles.shape[1:])
    for a in range(3):
        out[a, a, 0] = 1.0
    for axis, idx in _factors(euler):
        out = _times_elementary_t(out, axis, angles[idx])
    return out


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    """Elementary rotation matrices ``(..., 3, 3)`` about ``axis``."""
    out = np.zeros(angle.shape + (3, 3))
    i, j = _PLANE[axis]
    c, s = np.cos(angle), np.sin(angle)
    out[..., axis, axis] = 1.0
    out[..., i, i] = out[..., j, j] = c
    out[..., i, j], out[..., j, i] = -s, s
    return out


def rotation_derivatives(angle_derivs, euler: str = "xyz") -> np.ndarray:
    """Rotation matrix and its time derivatives from Euler angles and theirs.

    Parameters
    ----------
    angle_derivs : (..., K+1, 3) array
        ``angle_derivs[..., k, :]`` is the k-th time derivative of ``(alpha, beta, gamma)``.
    euler : str
        Euler convention (scipy's names).

    Returns
    -------
    (..., K+1, 3, 3) array
        ``d^k R / dt^k`` for k = 0..K (K <= 3).
    """
    angles, lead = to_last(np.swapaxes(np.asarray(angle_derivs, dtype=float), -1, -2), 2)
    rot = rotation_t(angles, euler)                 # (3, 3, K+1, M)
    return from_last(np.moveaxis(rot, 2, 0), lead)  # (..., K+1, 3, 3)


def rotation_matrix(angles, euler: str = "xyz") -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from Euler angles ``(..., 3)`` (rad).

    Parameters
    ----------
    angles : array_like (..., 3)
        ``(alpha, beta, gamma)`` in radians (a pose's last three values in SI).
    euler : str
        The convention as scipy names it (the config's ``mechanism.euler``): lower case for
        fixed axes (``"xyz"``: ``R = Rz(gamma) Ry(beta) Rx(alpha)``), upper case for moving
        axes (``"ZYX"``), repeated axes for proper Euler angles (``"zxz"``).

    Returns
    -------
    ndarray (..., 3, 3)
        ``R`` maps platform coordinates {M} to base coordinates {S}.

    Examples
    --------
    >>> import numpy as np
    >>> from hexaplan import rotation_matrix
    >>> rotation_matrix([0.0, 0.0, np.pi / 2]).round(12) + 0.0
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    angles = np.asarray(angles, dtype=float)
    if angles.ndim < 1 or angles.shape[-1] != 3:
        raise UserError(f"angles must have shape (..., 3) (alpha, beta, gamma in rad), got shape "
                        f"{angles.shape}")
    return rotation_derivatives(angles[..., None, :], euler)[..., 0, :, :]


def euler_rate_matrix(angles, euler: str = "xyz") -> np.ndarray:
    """Map ``E (..., 3, 3)`` from Euler-angle rates to the angular velocity in {S}: ``w = E th'``.

    For ``R = Q_a(th_a) Q_b(th_b) Q_c(th_c)`` (the factors in the order they multiply),
    ``w = e_a th_a' + Q_a e_b th_b' + Q_a Q_b e_c th_c'``.
    """
    angles = np.asarray(angles, dtype=float)
    out = np.zeros(angles.shape[:-1] + (3, 3))
    acc = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3))
    for axis, idx in _factors(euler):
        out[..., :, idx] = acc[..., :, axis]
        acc = acc @ _elementary(axis, angles[..., idx])
    return out


def angular_velocity(rot_derivs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angular velocity and acceleration in {S} from ``R, R', R''`` stacked ``(..., K+1, 3, 3)``.

    ``[w]x = R' R^T`` and ``[w']x = R'' R^T + R' R'^T``; returns ``(w, w')``, each ``(..., 3)``.
    """
    r0, r1, r2 = rot_derivs[..., 0, :, :], rot_derivs[..., 1, :, :], rot_derivs[..., 2, :, :]
    r0t = np.swapaxes(r0, -1, -2)
    return vee(r1 @ r0t), vee(r2 @ r0t + r1 @ np.swapaxes(r1, -1, -2))



def vee(m: np.ndarray) -> np.ndarray:
    """Vector of the skew-symmetric part of ``m (..., 3, 3)``."""
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                           m[..., 1, 0] - m[..., 0, 1]], axis=-1)


def factor_axes(euler: str) -> list[tuple[int, int]]:
    """``(axis, angle index)`` of each elementary rotation of ``euler``, in the order the
    factors multiply (``"xyz"``: ``Rz Ry Rx`` gives ``[(2, 2), (1, 1), (0, 0)]``)."""
    return _factors(euler)


def _wrap_near(angles: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``angles`` shifted by whole turns to within half a turn of ``ref``."""
    return ref + (angles - ref + np.pi) % (2 * np.pi) - np.pi


def angles_near(rot, euler: str, ref, steps: int = 8, tol: float = 1e-9) -> np.ndarray:
    """Euler angles ``(n, 3)`` (rad) of the rotations ``rot (n, 3, 3)`` in the convention
    ``euler``, the set nearest to ``ref (n, 3)``.

    Gauss-Newton from ``ref`` on the rotation error ``vee(R(theta)^T rot)``, whose Jacobian is
    ``R(theta)^T E(theta)`` (:func:`euler_rate_matrix`), with least-squares steps. Where the
    convention is singular (``"ZXZ"`` with its middle angle at 0: only the sum of the outer
    angles is defined) the step of least norm keeps the split of ``ref``, so the angles stay
    continuous with it; a plain decomposition would split them its own way. A rotation that
    Gauss-Newton does not reach to ``tol`` (rad; far from ``ref``) falls back to scipy's
    decomposition, shifted by whole turns towards ``ref``. A row with a non-finite rotation
    or reference gives NaN angles."""
    rot = np.asarray(rot, dtype=float).reshape(-1, 3, 3)
    ref = np.array(np.broadcast_to(np.asarray(ref, dtype=float).reshape(-1, 3), (len(rot), 3)))
    theta = np.full((len(rot), 3), np.nan)
    ok = np.isfinite(rot).all(axis=(1, 2)) & np.isfinite(ref).all(axis=1)
    rot, th = rot[ok], ref[ok].copy()
    for _ in range(steps):
        base = rotation_matrix(th, euler)
        err = vee(np.einsum("nba,nbc->nac", base, rot))
        jac = np.einsum("nba,nbc->nac", base, euler_rate_matrix(th, euler))
        th = th + np.einsum("nij,nj->ni", np.linalg.pinv(jac, rcond=1e-6), err)
    residual = np.linalg.norm(vee(np.einsum("nba,nbc->nac", rotation_matrix(th, euler), rot)),
                              axis=-1)
    far = ~(residual < tol)
    if far.any():
        import warnings

        from scipy.spatial.transform import Rotation

        with warnings.catch_warnings():     # gimbal lock: scipy picks one split
            warnings.simplefilter("ignore", UserWarning)
            plain = Rotation.from_matrix(rot[far]).as_euler(euler)
        th[far] = _wrap_near(plain, ref[ok][far])
    theta[ok] = th
    return theta
