"""Inverse dynamics by virtual work (Tsai's formulation, paper eqs. 5-8), batched.

The actuator forces ``tau`` satisfy ``J^T tau = W`` where ``J`` is the leg-rate Jacobian
(:func:`hexaplan.kinematics.jacobian`) and ``W`` is the wrench about the platform origin that
the motion requires:

* platform (with payload): ``F_p = m (a_c - g)``, ``N_p = I w' + w x I w`` about its centre
  of mass ``c``, moved to the origin as ``M_p = N_p + (R c) x F_p``;
* each leg, through the virtual velocity of its platform joint ``v_B``: the lower segment's
  centre moves with ``v_1 = (e_1 / l) P v_B``, the upper segment's with
  ``v_2 = s s^T v_B + ((l - e_2) / l) P v_B``, and both turn with ``w_L = s x v_B / l``
  (``P = I - s s^T``; legs do not spin about their axes). So a leg adds the force

  ``f = (e_1/l) P F_1 + s (s . F_2) + ((l - e_2)/l) P F_2 + (N_1 + N_2) x s / l``

  at ``B_i``, with ``F_j = m_j (a_j - g)`` and ``N_j = I_j w_L'``;
* minus the constant external wrench.

``tau_i`` is the axial force of actuator i, positive when it pushes the platform away from the
base. Every quantity is SI; inputs carry any leading batch dimensions.

At a singular or near-singular pose (``|det J|`` below ``SINGULAR`` times Hadamard's bound,
the product of its row norms) the forces are infinite: the motion is infeasible, and no
evaluation raises.
"""

from __future__ import annotations

import numpy as np

from ._layout import from_last, to_last
from .kinematics import Motion, as_poses, motion
from .mechanism import Mechanism, require_mechanism

__all__ = ["inverse_dynamics", "static_forces", "required_wrench", "actuator_forces",
           "wrench", "SINGULAR"]

SINGULAR = 1e-10
"""A Jacobian with ``|det J| < SINGULAR * prod_i |row_i|`` is treated as singular."""


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    """Cross product over the first (component) axis."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _matvec(m, v):
    """``m (3, 3, ...) @ v (3, ...)`` over the first axes."""
    return m[:, 0] * v[0] + m[:, 1] * v[1] + m[:, 2] * v[2]


def wrench(mech: Mechanism, m: Motion) -> np.ndarray:
    """Required wrench ``(6, M)`` in the batch-last layout (force; moment about the origin)."""
    g = mech.gravity[:, None]
    R, dR, ddR = (m.rotation[:, :, k] for k in range(3))           # (3, 3, M)
    # [w]x = R' R^T,  [w']x = R'' R^T + R' R'^T
    def vee_of_products(a, b):
        def entry(i, j):
            return a[i, 0] * b[j, 0] + a[i, 1] * b[j, 1] + a[i, 2] * b[j, 2]
        return 0.5 * np.stack([entry(2, 1) - entry(1, 2), entry(0, 2) - entry(2, 0),
                               entry(1, 0) - entry(0, 1)])
    w = vee_of_products(dR, R)
    dw = vee_of_products(ddR, R) + vee_of_products(dR, dR)

    # platform and payload
    com = mech.platform_com
    rc = _matvec(R, com[:, None])
    a_c = m.pose[:3, 2] + _matvec(ddR, com[:, None])
    force = mech.platform_mass * (a_c - g)
    # world inertia I_w = R I R^T applied as R (I (R^T v))
    def inertia_times(v):
        body = np.tensordot(mech.platform_inertia, _matvec(np.swapaxes(R, 0, 1), v), axes=(1, 0))
        return _matvec(R, body)
    moment = inertia_times(dw) + _cross(w, inertia_times(w)) + _cross(rc, force)

    # legs: (3, 6, M) vectors, (6, M) scalars
    L, dL, ddL = (m.legs[:, :, k] for k in range(3))
    l, dl, ddl = m.lengths[0], m.lengths[1], m.lengths[2]
    s = L / l
    ds = (dL - dl * s) / l
    dds = (ddL - ddl * s - 2 * dl * ds) / l
    e1, e2 = mech.lower_com, mech.upper_com
    g3 = g[:, :, None]
    f1 = mech.lower_mass * (e1 * dds - g3)
    f2 = mech.upper_mass * (ddl * s + 2 * dl * ds + (l - e2) * dds - g3)
    torque = (mech.lower_inertia + mech.upper_inertia) * _cross(s, dds)
    f1_axial, f2_axial = _dot(s, f1), _dot(s, f2)
    f_leg = ((e1 / l) * (f1 - s * f1_axial) + s * f2_axial + ((l - e2) / l) * (f2 - s * f2_axial)
             + _cross(torque, s) / l)
    rb = L + mech.base.T[:, :, None] - m.pose[:3, 0, None]
    force = force + f_leg.sum(axis=1)
    moment = moment + _cross(rb, f_leg).sum(axis=1)
    return np.concatenate([force, moment]) - mech.external_wrench[:, None]


def actuator_forces(mech: Mechanism, m: Motion) -> np.ndarray:
    """Actuator forces ``(6, M)``: solve ``J^T tau = W`` at every sample (``inf`` where the
    Jacobian is singular or a leg has no length)."""
    L = m.legs[:, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = L / m.lengths[0]
        rb = L + mech.base.T[:, :, None] - m.pose[:3, 0, None]
        jt = np.moveaxis(np.concatenate([s, _cross(rb, s)]), -1, 0)   # (M, 6 rows, 6 legs)
        w = np.moveaxis(wrench(mech, m), -1, 0)[..., None]
    finite = np.isfinite(jt).all(axis=(1, 2)) & np.isfinite(w[..., 0]).all(axis=1)
    jt = np.where(finite[:, None, None], jt, np.eye(6))
    hadamard = np.prod(np.linalg.norm(jt, axis=2), axis=1)
    regular = finite & (np.abs(np.linalg.det(jt)) > SINGULAR * hadamard)
    jt = np.where(regular[:, None, None], jt, np.eye(6))
    tau = np.linalg.solve(jt, np.where(regular[:, None, None], w, 0.0))[..., 0]
    tau[~regular] = np.inf
    return tau.T


def _motion_t(mech: Mechanism, pose_derivs) -> tuple[Motion, tuple[int, ...]]:
    pose, lead = to_last(np.swapaxes(np.asarray(pose_derivs, dtype=float), -1, -2), 2)
    return motion(mech, pose), lead


def required_wrench(mech: Mechanism, pose_derivs) -> np.ndarray:
    """Wrench ``W (..., 6)`` (force; moment about the platform origin; {S}) that the actuators
    must exert on the platform to follow ``pose_derivs (..., K+1, 6)`` (K >= 2)."""
    m, lead = _motion_t(mech, pose_derivs)
    return from_last(wrench(mech, m), lead)


def inverse_dynamics(mech: Mechanism, pose_derivs) -> np.ndarray:
    """Actuator forces ``tau (..., 6)`` (N, positive extending) along a motion.

    Parameters
    ----------
    mech : Mechanism
    pose_derivs : (..., K+1, 6) array
        Pose, velocity and acceleration (K >= 2; higher orders are ignored), SI.

    Returns
    -------
    (..., 6) array
        Solves ``J^T tau = W`` (paper eq. 5) at every sample.
    """
    require_mechanism(mech, "inverse_dynamics")
    m, lead = _motion_t(mech, as_poses(pose_derivs, "pose_derivs", rows=3)[..., :3, :])
    return from_last(actuator_forces(mech, m), lead)


def static_forces(mech: Mechanism, poses) -> np.ndarray:
    """Actuator forces ``(..., 6)`` holding the platform still at ``poses (..., 6)``."""
    require_mechanism(mech, "static_forces")
    poses = as_poses(poses)
    derivs = np.zeros(poses.shape[:-1] + (3, 6))
    derivs[..., 0, :] = poses
    return inverse_dynamics(mech, derivs)
