"""Kinematics of a 6-6 parallel manipulator, batched over any leading dimensions.

Conventions (SPEC): a pose is ``P = (x, y, z, alpha, beta, gamma)`` in SI (m, rad); with the
default ``euler = "xyz"`` the orientation is ``R = Rz(gamma) Ry(beta) Rx(alpha)`` (rotations about
the fixed X, then Y, then Z axes, scipy's ``"xyz"``). Upper-case sequences are moving axes, as in
scipy. Leg ``i`` is the vector ``L_i = p + R B_i - A_i`` with length ``l_i`` and unit vector ``s_i``.

Time derivatives are exact: the derivatives of ``R`` follow from the angle derivatives by the
chain rule on each elementary rotation and Leibniz's rule on their product; the derivatives of
``l_i = sqrt(L_i . L_i)`` follow from those of ``q = L_i . L_i``::

    l' = q' / (2 l),   l'' = (q''/2 - l'^2) / l,   l''' = (q'''/2 - 3 l' l'') / l

with ``q' = 2 L.L'``, ``q'' = 2 (L'.L' + L.L'')``, ``q''' = 2 (3 L'.L'' + L.L''')``.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from .mechanism import Mechanism

__all__ = [
    "rotation_matrix",
    "rotation_derivatives",
    "euler_rate_matrix",
    "angular_velocity",
    "leg_vectors",
    "leg_lengths",
    "jacobian",
    "pose_jacobian",
    "forward_kinematics",
    "ForwardKinematics",
    "LegMotion",
    "leg_motion",
]


_AXIS = {"x": 0, "y": 1, "z": 2}


def _factors(euler: str) -> list[tuple[int, int]]:
    """(axis, angle index) of each elementary rotation, in the order they multiply."""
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

# Hot-path layout: the batch is the LAST axis (``M`` samples), components come first, so every
# array operation runs over long contiguous rows. Public functions keep the documented
# ``(..., 6)`` shapes and convert with ``_to_last`` / ``_from_last``.


def _to_last(a: np.ndarray, core: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """``(..., *core_shape)`` -> ``(*core_shape, M)`` with the leading dims flattened."""
    lead = a.shape[: a.ndim - core]
    flat = a.reshape((-1,) + a.shape[a.ndim - core:])
    return np.ascontiguousarray(np.moveaxis(flat, 0, -1)), lead


def _from_last(a: np.ndarray, lead: tuple[int, ...]) -> np.ndarray:
    """Inverse of :func:`_to_last`."""
    return np.moveaxis(a, -1, 0).reshape(lead + a.shape[:-1])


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


def _rotation_t(angles: np.ndarray, euler: str) -> np.ndarray:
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
    angles, lead = _to_last(np.swapaxes(np.asarray(angle_derivs, dtype=float), -1, -2), 2)
    rot = _rotation_t(angles, euler)                 # (3, 3, K+1, M)
    return _from_last(np.moveaxis(rot, 2, 0), lead)  # (..., K+1, 3, 3)


def rotation_matrix(angles, euler: str = "xyz") -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from Euler angles ``(..., 3)`` (rad)."""
    return rotation_derivatives(np.asarray(angles, dtype=float)[..., None, :], euler)[..., 0, :, :]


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
    return _vee(r1 @ r0t), _vee(r2 @ r0t + r1 @ np.swapaxes(r1, -1, -2))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a * b).sum(axis=-1)


def _vee(m: np.ndarray) -> np.ndarray:
    """Vector of the skew-symmetric part of ``m (..., 3, 3)``."""
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                           m[..., 1, 0] - m[..., 0, 1]], axis=-1)


def _rotate_points(rot: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``rot (..., 3, 3)`` applied to each of ``points (p, 3)`` -> ``(..., p, 3)``, as one
    matrix product (much faster than the equivalent einsum for large batches)."""
    flat = rot.reshape(-1, 3) @ points.T                      # (... * 3, p)
    return np.swapaxes(flat.reshape(rot.shape[:-1] + (len(points),)), -1, -2)


def leg_vectors(mech: Mechanism, poses) -> np.ndarray:
    """Leg vectors ``L_i = p + R B_i - A_i``: poses ``(..., 6)`` -> ``(..., 6, 3)`` (m)."""
    poses = np.asarray(poses, dtype=float)
    rot = rotation_matrix(poses[..., 3:], mech.euler)
    return poses[..., None, :3] + _rotate_points(rot, mech.platform) - mech.base


def leg_lengths(mech: Mechanism, poses) -> np.ndarray:
    """Inverse kinematics: poses ``(..., 6)`` -> leg lengths ``(..., 6)`` (m)."""
    return np.linalg.norm(leg_vectors(mech, poses), axis=-1)


def jacobian(mech: Mechanism, poses) -> np.ndarray:
    """Jacobian ``J (..., 6, 6)`` from the platform twist ``(v, w)`` to leg rates.

    ``v`` is the velocity of the platform origin and ``w`` the angular velocity, both in {S}.
    Row i is ``[s_i^T, ((R B_i) x s_i)^T]``, so ``l' = J (v, w)`` and the actuator forces
    ``tau`` exert the wrench ``J^T tau`` on the platform (force, moment about its origin).
    """
    poses = np.asarray(poses, dtype=float)
    rot = rotation_matrix(poses[..., 3:], mech.euler)
    rb = _rotate_points(rot, mech.platform)
    legs = poses[..., None, :3] + rb - mech.base
    s = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    return np.concatenate([s, np.cross(rb, s)], axis=-1)


def pose_jacobian(mech: Mechanism, poses) -> np.ndarray:
    """Derivative of the leg lengths with respect to the pose coordinates, ``(..., 6, 6)``.

    ``dl/dP = J @ blockdiag(I, E)`` with ``E`` the Euler-rate map.
    """
    poses = np.asarray(poses, dtype=float)
    jac = jacobian(mech, poses)
    out = jac.copy()
    out[..., 3:] = jac[..., 3:] @ euler_rate_matrix(poses[..., 3:], mech.euler)
    return out


@dataclass(frozen=True)
class ForwardKinematics:
    """Result of :func:`forward_kinematics`; arrays keep the batch's leading shape."""

    pose: np.ndarray
    """(..., 6) pose (m, rad)."""
    converged: np.ndarray
    """(...) bool: the leg-length residual fell below the tolerance."""
    residual: np.ndarray
    """(...) largest |leg length error| (m) at ``pose``."""
    iterations: int
    """Newton iterations done (the batch iterates together)."""


def forward_kinematics(mech: Mechanism, lengths, guess=None, *, tol: float = 1e-13,
                       max_iter: int = 50) -> ForwardKinematics:
    """Forward kinematics by Newton's method on the leg lengths.

    Parameters
    ----------
    lengths : (..., 6) array
        Leg lengths (m).
    guess : (..., 6) array, optional
        Starting poses; default: the pose that gives ``mech.stroke_zero`` is unknown here, so
        the default guess is the platform origin one mean leg length above the base centroid.
    tol : float
        Convergence tolerance on the largest leg-length residual (m).

    Returns
    -------
    ForwardKinematics
        Pose, converged flag, residual and iteration count.
    """
    lengths = np.asarray(lengths, dtype=float)
    if guess is None:
        guess = np.zeros(lengths.shape[:-1] + (6,))
        up = -mech.gravity / np.linalg.norm(mech.gravity)
        guess[..., :3] = mech.base.mean(0) + up * np.mean(lengths, axis=-1, keepdims=True)
    pose = np.array(np.broadcast_to(guess, lengths.shape[:-1] + (6,)), dtype=float)
    it = 0
    for it in range(1, max_iter + 1):
        err = leg_lengths(mech, pose) - lengths
        residual = np.abs(err).max(axis=-1)
        active = residual > tol
        if not active.any():
            it -= 1
            break
        step = np.linalg.solve(pose_jacobian(mech, pose[active]), err[active][..., None])[..., 0]
        pose[active] -= step
    residual = np.abs(leg_lengths(mech, pose) - lengths).max(axis=-1)
    converged = np.isfinite(residual) & (residual <= max(tol, 1e-12))
    return ForwardKinematics(pose=pose, converged=converged, residual=residual, iterations=it)


@dataclass(frozen=True)
class LegMotion:
    """Exact time derivatives of the platform rotation and of every leg along a motion.

    Arrays carry the leading batch shape ``...`` of the input, then the derivative order
    ``k = 0..K``.
    """

    pose: np.ndarray
    """(..., K+1, 6) pose and its derivatives (m, rad)."""
    rotation: np.ndarray
    """(..., K+1, 3, 3) ``d^k R / dt^k``."""
    legs: np.ndarray
    """(..., K+1, 6, 3) ``d^k L_i / dt^k`` (m/s^k)."""
    lengths: np.ndarray
    """(..., K+1, 6) ``d^k l_i / dt^k`` (m/s^k)."""


@dataclass(frozen=True)
class _MotionT:
    """:class:`LegMotion` in the batch-last layout of the hot path (``M`` samples)."""

    pose: np.ndarray      # (6, K+1, M)
    rotation: np.ndarray  # (3, 3, K+1, M)
    legs: np.ndarray      # (3, 6, K+1, M): component, leg, order, sample
    lengths: np.ndarray   # (K+1, 6, M)


def _leg_motion_t(mech: Mechanism, pose: np.ndarray) -> _MotionT:
    """Leg motion from ``pose (6, K+1, M)`` (batch-last layout)."""
    order = pose.shape[1] - 1
    rot = _rotation_t(pose[3:], mech.euler)
    # L_i^(k) = p^(k) + R^(k) B_i  (- A_i for k = 0)
    legs = np.stack([np.tensordot(mech.platform, rot[c], axes=(1, 0)) for c in range(3)])
    legs += pose[:3, None]
    legs[:, :, 0] -= mech.base.T[..., None]
    L = [legs[:, :, k] for k in range(order + 1)]            # each (3, 6, M)
    l0 = np.sqrt(_dot0(L[0], L[0]))
    out = [l0]
    if order >= 1:
        l1 = _dot0(L[0], L[1]) / l0
        out.append(l1)
    if order >= 2:
        l2 = (_dot0(L[1], L[1]) + _dot0(L[0], L[2]) - l1**2) / l0
        out.append(l2)
    if order >= 3:
        out.append((3 * _dot0(L[1], L[2]) + _dot0(L[0], L[3]) - 3 * l1 * l2) / l0)
    return _MotionT(pose=pose, rotation=rot, legs=legs, lengths=np.stack(out))


def _dot0(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the first (component) axis."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def leg_motion(mech: Mechanism, pose_derivs) -> LegMotion:
    """Leg length, velocity, acceleration and jerk along a motion, exactly.

    Parameters
    ----------
    pose_derivs : (..., K+1, 6) array
        Pose and its first K time derivatives (K <= 3), SI.

    Returns
    -------
    LegMotion
        ``lengths[..., k, i]`` is ``d^k l_i / dt^k``.
    """
    pose_derivs = np.asarray(pose_derivs, dtype=float)
    pose, lead = _to_last(np.swapaxes(pose_derivs, -1, -2), 2)   # (6, K+1, M)
    m = _leg_motion_t(mech, pose)
    return LegMotion(
        pose=pose_derivs,
        rotation=_from_last(np.moveaxis(m.rotation, 2, 0), lead),
        legs=_from_last(np.transpose(m.legs, (2, 1, 0, 3)), lead),
        lengths=_from_last(m.lengths, lead),
    )
