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

import numpy as np

from ._layout import from_last as _from_last
from ._layout import to_last as _to_last
from .errors import UserError
from .mechanism import Mechanism, require_mechanism
from .rotations import (angles_near, angular_velocity, euler_rate_matrix,  # noqa: F401
                        rotation_derivatives, rotation_matrix, rotation_t)

__all__ = [
    "Motion",
    "motion",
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


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a * b).sum(axis=-1)


def _rotate_points(rot: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``rot (..., 3, 3)`` applied to each of ``points (p, 3)`` -> ``(..., p, 3)``, as one
    matrix product (much faster than the equivalent einsum for large batches)."""
    flat = rot.reshape(-1, 3) @ points.T                      # (... * 3, p)
    return np.swapaxes(flat.reshape(rot.shape[:-1] + (len(points),)), -1, -2)


def as_poses(poses, what: str = "poses", rows: int = 0) -> np.ndarray:
    """``poses`` as a float array whose last axis is a pose (x, y, z and three Euler angles,
    SI), with at least ``rows`` entries in the axis before it (the derivative orders of
    :func:`hexaplan.dynamics.inverse_dynamics`); any other shape is a one-line
    :class:`~hexaplan.errors.UserError` (an IndexError deep in the model named nothing)."""
    arr = np.asarray(poses, dtype=float)
    if arr.ndim < 1 + (rows > 0) or arr.shape[-1] != 6 or (rows and arr.shape[-2] < rows):
        need = f"(..., {rows} or more, 6)" if rows else "(..., 6)"
        raise UserError(f"{what} must have shape {need} (x, y, z in m, three Euler angles in "
                        f"rad per pose), got shape {arr.shape}")
    return arr


def leg_vectors(mech: Mechanism, poses) -> np.ndarray:
    """Leg vectors ``L_i = p + R B_i - A_i``: poses ``(..., 6)`` -> ``(..., 6, 3)`` (m)."""
    require_mechanism(mech, "leg_lengths")
    poses = as_poses(poses)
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
    require_mechanism(mech, "jacobian")
    poses = as_poses(poses)
    rot = rotation_matrix(poses[..., 3:], mech.euler)
    rb = _rotate_points(rot, mech.platform)
    legs = poses[..., None, :3] + rb - mech.base
    s = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    return np.concatenate([s, np.cross(rb, s)], axis=-1)


def pose_jacobian(mech: Mechanism, poses) -> np.ndarray:
    """Derivative of the leg lengths with respect to the pose coordinates, ``(..., 6, 6)``.

    ``dl/dP = J @ blockdiag(I, E)`` with ``E`` the Euler-rate map.
    """
    require_mechanism(mech, "pose_jacobian")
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
    """(...) largest ``|leg length error|`` (m) at ``pose``."""
    iterations: int
    """Newton iterations done (the batch iterates together)."""


def forward_kinematics(mech: Mechanism, lengths, guess=None, *, tol: float = 1e-13,
                       max_iter: int = 50) -> ForwardKinematics:
    """Forward kinematics by Newton's method on the leg lengths.

    The iteration moves the platform's position and its rotation matrix (by the twist
    Jacobian, :func:`jacobian`, turning ``R`` by the exponential of the angular step), not
    the Euler angles: a convention's gimbal lock (a proper one, such as ZXZ, with the platform
    level) is no singularity of the machine, and Newton's method on the angles stalled there.
    The angles of the pose found are then those nearest the guess's
    (:func:`~hexaplan.rotations.angles_near`; at a gimbal lock, with the guess's split).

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
    require_mechanism(mech, "forward_kinematics")
    lengths = np.asarray(lengths, dtype=float)
    if lengths.ndim < 1 or lengths.shape[-1] != 6:
        raise UserError(f"leg lengths must have shape (..., 6) (six lengths in m per pose), got "
                        f"shape {lengths.shape}")
    if guess is None:
        guess = np.zeros(lengths.shape[:-1] + (6,))
        up = -mech.gravity / np.linalg.norm(mech.gravity)
        guess[..., :3] = mech.base.mean(0) + up * np.mean(lengths, axis=-1, keepdims=True)
    shape = lengths.shape[:-1]
    guess = as_poses(guess, "guess")
    try:
        start = np.array(np.broadcast_to(guess, shape + (6,)), dtype=float).reshape(-1, 6)
    except ValueError:
        raise UserError(f"guess must be one pose or one per row of leg lengths {shape + (6,)}, "
                        f"got shape {guess.shape}") from None
    target = lengths.reshape(-1, 6)
    pos = start[:, :3].copy()
    rot = rotation_matrix(start[:, 3:], mech.euler)
    it = 0
    for it in range(1, max_iter + 1):
        rb = _rotate_points(rot, mech.platform)
        legs = pos[:, None, :] + rb - mech.base
        span = np.linalg.norm(legs, axis=-1)
        err = span - target
        active = np.abs(err).max(axis=-1) > tol
        if not active.any():
            it -= 1
            break
        s = legs[active] / span[active][..., None]
        step = _newton_steps(np.concatenate([s, np.cross(rb[active], s)], axis=-1), err[active])
        pos[active] -= step[:, :3]
        rot[active] = _turn(-step[:, 3:]) @ rot[active]
    pose = np.concatenate([pos, angles_near(rot, mech.euler, start[:, 3:], steps=12)], axis=1)
    residual = np.abs(leg_lengths(mech, pose) - target).max(axis=-1)
    converged = np.isfinite(residual) & (residual <= max(tol, 1e-12))
    return ForwardKinematics(pose=pose.reshape(shape + (6,)), converged=converged.reshape(shape),
                             residual=residual.reshape(shape), iterations=it)


def _turn(w: np.ndarray) -> np.ndarray:
    """Rotation matrices ``exp([w]x) (n, 3, 3)`` of rotation vectors ``w (n, 3)`` (Rodrigues:
    ``I + sin(a)/a [w]x + (1 - cos a)/a^2 [w]x^2``, ``a = |w|``, by its series for small
    ``a``); NaN rows stay NaN."""
    a = np.linalg.norm(w, axis=-1)
    small = a < 1e-6
    safe = np.where(small, 1.0, a)
    first = np.where(small, 1.0 - a**2 / 6.0, np.sin(safe) / safe)
    second = np.where(small, 0.5 - a**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    k = np.zeros(w.shape[:-1] + (3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return np.eye(3) + first[:, None, None] * k + second[:, None, None] * (k @ k)


def _newton_steps(J: np.ndarray, err: np.ndarray) -> np.ndarray:
    """``J^-1 err`` row by row, ``(m, 6)``; NaN where ``J`` is singular (that row then stops,
    not converged: leg lengths no pose has, or a singular pose on the way)."""
    try:
        return np.linalg.solve(J, err[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.full(err.shape, np.nan)
        for k in range(len(J)):
            try:
                out[k] = np.linalg.solve(J[k], err[k])
            except np.linalg.LinAlgError:
                pass
        return out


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
class Motion:
    """The actuator motion of ``M`` samples in the batch-last layout of the hot path.

    This is what a mechanism hands to the dynamics and to the problem (see
    :class:`hexaplan.machine.MechanismModel`): components first, samples last.
    """

    pose: np.ndarray
    """(6, K+1, M) pose and its time derivatives (m, rad)."""
    rotation: np.ndarray
    """(3, 3, K+1, M) ``d^k R / dt^k``."""
    legs: np.ndarray
    """(3, 6, K+1, M) ``d^k L_i / dt^k``: component, leg, order, sample."""
    lengths: np.ndarray
    """(K+1, 6, M) ``d^k l_i / dt^k``."""


def motion(mech: Mechanism, pose: np.ndarray) -> Motion:
    """Exact leg motion from ``pose (6, K+1, M)`` (batch-last layout, K <= 3)."""
    order = pose.shape[1] - 1
    rot = rotation_t(pose[3:], mech.euler)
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
    return Motion(pose=pose, rotation=rot, legs=legs, lengths=np.stack(out))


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
    require_mechanism(mech, "leg_motion")
    pose_derivs = np.asarray(pose_derivs, dtype=float)
    pose, lead = _to_last(np.swapaxes(pose_derivs, -1, -2), 2)   # (6, K+1, M)
    m = motion(mech, pose)
    return LegMotion(
        pose=pose_derivs,
        rotation=_from_last(np.moveaxis(m.rotation, 2, 0), lead),
        legs=_from_last(np.transpose(m.legs, (2, 1, 0, 3)), lead),
        lengths=_from_last(m.lengths, lead),
    )
