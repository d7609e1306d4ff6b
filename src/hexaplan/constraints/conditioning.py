"""Conditioning: the platform stays away from singular poses.

The condition number of the scaled Jacobian whose row ``i`` is
``[s_i^T, ((R (B_i - c)) x s_i)^T / L_c]`` (SPEC "Mechanism safety"): the twist is taken at the
centroid ``c`` of the platform joints and ``L_c`` (``[mechanism] characteristic_length``, by
default the root-mean-square distance of the platform joints from ``c``) makes angular and
linear parts commensurate. Near a singular pose a small motion needs huge forces and the
platform loses stiffness; there the condition number grows without bound (infinite at a
singular pose). The ratio is ``kappa / kappa_max``.

Between samples every singular value changes no faster than the Jacobian (Weyl's inequality,
``|sigma_k'| <= ||J'||``), which bounds how fast ``kappa = sigma_max / sigma_min`` can grow.
"""

from __future__ import annotations

import numpy as np

from .base import Constraint

__all__ = ["Conditioning", "scaled_jacobian", "singular_values", "condition_numbers"]


def scaled_jacobian(prof, mechanism) -> np.ndarray:
    """``(n, s, 6, 6)`` the scaled Jacobian at every sample."""
    s = prof.legs / prof.lengths[..., 0, :, None]
    arm = np.einsum("nsab,ib->nsia", prof.rotation, mechanism.platform - mechanism.joint_centroid)
    return np.concatenate([s, np.cross(arm, s) / mechanism.characteristic_length], axis=-1)


def singular_values(J: np.ndarray, compiled: bool = True) -> np.ndarray:
    """``(..., 2)`` largest and smallest singular value; a non-finite matrix gives zeros.
    ``compiled``: by the compiled kernel when the kernels are on, else LAPACK's."""
    if compiled:
        from .. import kernels

        if kernels.enabled():
            return kernels.singular_extremes(J)
    finite = np.isfinite(J).all(axis=(-1, -2))
    sv = np.linalg.svd(np.where(finite[..., None, None], J, 0.0), compute_uv=False)
    return sv[..., [0, -1]]


def scaled_singular_values(prof, mechanism) -> np.ndarray:
    """``(n, s, 2)`` extreme singular values of the scaled Jacobian (cached; the compiled
    kernel builds each Jacobian as it goes)."""
    from .. import profile

    def compute():
        if profile.compiled(prof):
            from .. import kernels

            return kernels.scaled_singular_extremes(
                prof.legs, prof.lengths[..., 0, :], prof.rotation,
                mechanism.platform - mechanism.joint_centroid, mechanism.characteristic_length)
        return singular_values(scaled_jacobian(prof, mechanism), compiled=False)
    return prof.cached("scaled_sv", compute)


def condition_numbers(prof, mechanism) -> np.ndarray:
    """``(n, s)`` condition number of the scaled Jacobian (``inf`` at a singular pose)."""
    sv = scaled_singular_values(prof, mechanism)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = sv[..., 0] / sv[..., -1]
    return np.where(sv[..., -1] > 1e-12 * np.maximum(sv[..., 0], 1e-300), kappa, np.inf)


class Conditioning(Constraint):
    key, kind, unit, label, per, time_exponent = ("condition_number", "above_one", "",
                                                 "condition number", "pose", 0)
    coarse = True

    def __init__(self, setting, mechanism):
        super().__init__(setting, mechanism)
        self.mechanism = mechanism
        self.limit = float(setting)

    def ratio(self, prof):
        return condition_numbers(prof, self.mechanism)[..., None] / self.limit

    def values(self, prof):
        return condition_numbers(prof, self.mechanism)[..., None]

    def rate_bound(self, prof, ib):
        m = self.mechanism
        rho = np.linalg.norm(m.platform - m.joint_centroid, axis=-1) / m.characteristic_length
        s1 = ib.axis_rate()                                            # (s-1, 6)
        rows = s1**2 + ((ib.omega[:, None] + s1) * rho) ** 2
        dj = np.sqrt(rows.sum(axis=1))                                 # ||J'||_F bound, (s-1,)
        sv = scaled_singular_values(prof, m)[0]                        # (s, 2)
        lo = np.minimum(sv[:-1, -1], sv[1:, -1]) - 0.5 * ib.h * dj
        hi = np.maximum(sv[:-1, 0], sv[1:, 0]) + 0.5 * ib.h * dj
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = np.where(lo > 0, dj * (1.0 / lo + hi / lo**2), np.inf)
        return rate[:, None] / self.limit

    def limit_lines(self):
        return (self.setting,)

    def describe(self) -> str:
        return f"condition number of the scaled Jacobian <= {self.setting:g}"
