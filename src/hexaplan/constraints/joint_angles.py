"""Joint angles: each universal (or spherical) joint within its cone.

The angle of a joint is the angle between the leg axis ``s_i`` and the joint's neutral axis
(SPEC "Mechanism safety"): at the base ``arccos(s_i . a_i)`` with ``a_i`` in {S}; at the
platform ``arccos((R^T s_i) . b_i)`` with ``b_i`` in {M}. The neutral axes default to the leg
directions at the home pose. The ratio is ``angle / cone`` (the cone's half-angle).

The angle is computed as ``atan2(|s x a|, s . a)``, accurate at small angles too. Between two
samples it changes no faster than the leg axis turns (``|s'| <= |L'| / l``) plus, at the
platform, the platform itself (``|w|``).
"""

from __future__ import annotations

import numpy as np

from ..units import DEG
from .base import Constraint

__all__ = ["BaseJointAngle", "PlatformJointAngle", "joint_angles"]


def _unit_legs(prof) -> np.ndarray:
    return prof.legs / prof.lengths[..., 0, :, None]


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle (rad) between unit vectors ``u`` and ``v`` (..., 3)."""
    cross = np.linalg.norm(np.cross(u, v), axis=-1)
    return np.arctan2(cross, (u * v).sum(-1))


def joint_angles(prof, mechanism, where: str) -> np.ndarray:
    """``(n, s, 6)`` joint angles (rad) at the ``"base"`` or the ``"platform"`` joints."""
    from .. import profile

    if profile.compiled(prof):
        from .. import kernels

        both = prof.cached("joint_angles", lambda: kernels.joint_angles(
            prof.legs, prof.lengths[..., 0, :], prof.rotation, mechanism.base_axes,
            mechanism.platform_axes))
        return both[0 if where == "base" else 1]

    def compute():
        s = prof.cached("unit_legs", lambda: _unit_legs(prof))
        if where == "base":
            return _angle(s, mechanism.base_axes)
        # (R b_i) in {S}: the platform's neutral axes carried by the platform
        rb = np.einsum("nsab,ib->nsia", prof.rotation, mechanism.platform_axes)
        return _angle(s, rb)
    return prof.cached(f"{where}_angles", compute)


class _JointAngle(Constraint):
    kind, unit, time_exponent = "angle", "deg", 0
    coarse = True
    where = "base"

    def __init__(self, setting, mechanism):
        super().__init__(setting, mechanism)
        self.cone = float(setting) * DEG
        self.mechanism = mechanism

    def ratio(self, prof):
        return joint_angles(prof, self.mechanism, self.where) / self.cone

    def values(self, prof):
        return joint_angles(prof, self.mechanism, self.where) / DEG

    def rate_bound(self, prof, ib):
        rate = ib.axis_rate()
        if self.where == "platform":
            rate = rate + ib.omega[:, None]
        return rate / self.cone

    def limit_lines(self):
        return (self.setting,)

    def describe(self) -> str:
        return f"{self.label} <= {self.setting:g} deg"


class BaseJointAngle(_JointAngle):
    key, label, where = "base_joint_angle", "base joint angle", "base"


class PlatformJointAngle(_JointAngle):
    key, label, where = "platform_joint_angle", "platform joint angle", "platform"
