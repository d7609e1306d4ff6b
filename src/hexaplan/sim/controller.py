"""The tracking controller: computed-torque feed-forward plus joint-space PD.

Every control period ``T = 1 / rate`` the controller reads each leg's length ``l_i`` and rate
``l_i'`` and commands the force

    ``u_i = tau_ff,i + kp (l_ref,i - l_i) + kd (l_ref,i' - l_i') + noise``

held until the next update (zero-order hold). ``tau_ff`` is hexaplan's inverse dynamics of
the plan (:func:`hexaplan.dynamics.inverse_dynamics`, the planned machine, not the simulated
one), taken at the middle of the hold interval so that the hold adds no half-period delay;
``l_ref`` and ``l_ref'`` are the planned leg length and rate at the sampling instant. The
``pd`` controller has no feed-forward.

Gains (the same for every leg) come from the effective leg mass of the planned machine at the
start pose,

    ``m_eff = trace(M_l) / 6``,  ``kp = m_eff (2 pi f)^2``,  ``kd = 2 zeta m_eff (2 pi f)``,

with ``M_l`` the joint-space inertia (``tau - tau_static = M_l l''`` at rest), ``f`` the
bandwidth (default 20 Hz) and ``zeta`` the damping ratio (default 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics import inverse_dynamics, static_forces
from ..kinematics import pose_jacobian
from ..mechanism import Mechanism

__all__ = ["Gains", "joint_space_inertia", "pd_gains", "CONTROLLERS", "BANDWIDTH", "DAMPING"]

CONTROLLERS = ("feedforward-pd", "pd")
"""Controller names: feed-forward plus PD, or PD alone."""
BANDWIDTH = 20.0
"""Default closed-loop bandwidth ``f`` (Hz)."""
DAMPING = 1.0
"""Default damping ratio ``zeta``."""


@dataclass(frozen=True)
class Gains:
    """Joint-space PD gains, the same for every leg."""

    kp: float
    """Stiffness (N/m)."""
    kd: float
    """Damping (N s/m)."""
    effective_mass: float
    """``m_eff = trace(M_l) / 6`` (kg)."""
    bandwidth: float
    """``f`` (Hz)."""
    damping: float
    """``zeta``."""

    def to_dict(self) -> dict:
        """Interface units: N/mm and N s/mm would hide the SI formula, so SI is kept."""
        return {"kp_N_per_m": self.kp, "kd_N_s_per_m": self.kd,
                "effective_mass_kg": self.effective_mass, "bandwidth_Hz": self.bandwidth,
                "damping_ratio": self.damping,
                "formula": "m_eff = trace(M_l)/6 at the start pose (M_l: joint-space inertia, "
                           "tau - tau_static = M_l l'' at rest); kp = m_eff (2 pi f)^2; "
                           "kd = 2 zeta m_eff (2 pi f)"}


def joint_space_inertia(mech: Mechanism, poses) -> np.ndarray:
    """Joint-space inertia ``M_l (..., 6, 6)`` (kg) at rest at ``poses (..., 6)`` (SI).

    At zero velocity ``l'' = (dl/dP) P''``, so column ``j`` is the inverse-dynamics force of
    the pose acceleration ``P'' = (dl/dP)^-1 e_j`` minus the static force.
    """
    poses = np.asarray(poses, dtype=float)
    inv = np.linalg.inv(pose_jacobian(mech, poses))                 # (..., 6 pose, 6 legs)
    derivs = np.zeros(poses.shape[:-1] + (6, 3, 6))
    derivs[..., 0, :] = poses[..., None, :]
    derivs[..., 2, :] = np.swapaxes(inv, -1, -2)                    # [..., j] = column j
    tau = inverse_dynamics(mech, derivs)                            # (..., j, i)
    return np.swapaxes(tau, -1, -2) - static_forces(mech, poses)[..., :, None]


def pd_gains(mech: Mechanism, pose, bandwidth: float = BANDWIDTH,
             damping: float = DAMPING) -> Gains:
    """The PD gains of the module docstring at ``pose (6,)`` (SI)."""
    m_eff = float(np.trace(joint_space_inertia(mech, pose))) / 6.0
    omega = 2.0 * np.pi * bandwidth
    return Gains(kp=m_eff * omega ** 2, kd=2.0 * damping * m_eff * omega,
                 effective_mass=m_eff, bandwidth=float(bandwidth), damping=float(damping))
