"""The mechanism as one frozen value in SI units: geometry, mass model and actuator zero.

A :class:`Mechanism` is built once from a :class:`~hexaplan.config.Config` and then passed,
unchanged, to the pure functions of :mod:`hexaplan.kinematics` and :mod:`hexaplan.dynamics`.

Mass model (SPEC, Tsai's virtual-work formulation): the platform (plus an optional payload,
rigidly attached) is one rigid body; each leg is a lower segment (cylinder block, universal
joint at ``A_i``) and an upper segment (screw, universal joint at ``B_i``). A segment's centre of
mass lies on the leg axis, at a fixed distance from its own joint; its inertia about any axis
normal to the leg is given. Legs do not spin about their own axes, so their axial inertia
never enters the dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .config import BodyConfig, Config
from .units import MM, pose_to_si

__all__ = ["Mechanism", "build_mechanism", "combine_bodies"]


def _frozen(array) -> np.ndarray:
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Mechanism:
    """A 6-6 parallel manipulator in SI units.

    Attributes
    ----------
    base : (6, 3) array
        Base joint centres ``A_i`` in {S} (m).
    platform : (6, 3) array
        Platform joint centres ``B_i`` in {M} (m).
    euler : str
        Euler convention of the pose angles, as scipy names it (``"xyz"``: fixed axes).
    gravity : (3,) array
        Gravitational acceleration in {S} (m/s^2).
    platform_mass, platform_com, platform_inertia
        Mass (kg), centre of mass in {M} (m) and inertia about that centre, in {M} axes
        (kg m^2, (3, 3)), of the platform with its payload.
    lower_mass, lower_com, lower_inertia
        Lower segment: mass, distance of its centre of mass from ``A_i`` along the leg (m),
        transverse inertia about its centre of mass.
    upper_mass, upper_com, upper_inertia
        Upper segment: the same, the distance measured from ``B_i`` towards ``A_i``.
    external_wrench : (6,) array
        Constant external force (N) and moment about the platform origin (N m) in {S},
        acting on the platform.
    stroke_zero : (6,) array
        Leg lengths at the home pose (m): stroke ``d_i = l_i - stroke_zero_i``.
    """

    name: str
    base: np.ndarray
    platform: np.ndarray
    euler: str
    gravity: np.ndarray
    platform_mass: float
    platform_com: np.ndarray
    platform_inertia: np.ndarray
    lower_mass: float
    lower_com: float
    lower_inertia: float
    upper_mass: float
    upper_com: float
    upper_inertia: float
    external_wrench: np.ndarray
    stroke_zero: np.ndarray

    def with_legs(self, *, lower_mass=None, upper_mass=None, lower_inertia=None,
                  upper_inertia=None) -> "Mechanism":
        """A copy with other leg mass properties (used by tests: massless legs)."""
        changes = {k: v for k, v in dict(lower_mass=lower_mass, upper_mass=upper_mass,
                                         lower_inertia=lower_inertia,
                                         upper_inertia=upper_inertia).items() if v is not None}
        return replace(self, **changes)


def combine_bodies(bodies: list[tuple[float, np.ndarray, np.ndarray]]):
    """Combine rigid bodies ``(mass, com (3,), inertia about com (3, 3))`` into one.

    The parallel-axis theorem moves each inertia to the common centre of mass.
    """
    mass = sum(m for m, _, _ in bodies)
    if mass == 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(m * c for m, c, _ in bodies) / mass
    inertia = np.zeros((3, 3))
    for m, c, inner in bodies:
        r = c - com
        inertia += inner + m * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com, inertia


def _body(body: BodyConfig):
    return body.mass, np.asarray(body.center_of_mass) * MM, np.diag(body.inertia)


def build_mechanism(config: Config) -> Mechanism:
    """Build the SI mechanism from a validated config (home pose from ``config.task``)."""
    from .kinematics import leg_lengths

    mc = config.mechanism
    bodies = [_body(mc.platform)] + ([_body(mc.payload)] if mc.payload else [])
    mass, com, inertia = combine_bodies(bodies)
    mech = Mechanism(
        name=mc.name,
        base=_frozen(np.asarray(mc.base_joints) * MM),
        platform=_frozen(np.asarray(mc.platform_joints) * MM),
        euler=mc.euler,
        gravity=_frozen(mc.gravity),
        platform_mass=float(mass),
        platform_com=_frozen(com),
        platform_inertia=_frozen(inertia),
        lower_mass=mc.lower_segment.mass,
        lower_com=mc.lower_segment.center_of_mass * MM,
        lower_inertia=mc.lower_segment.inertia,
        upper_mass=mc.upper_segment.mass,
        upper_com=mc.upper_segment.center_of_mass * MM,
        upper_inertia=mc.upper_segment.inertia,
        external_wrench=_frozen(np.concatenate([mc.external_force, mc.external_moment])),
        stroke_zero=_frozen(np.zeros(6)),
    )
    zero = leg_lengths(mech, pose_to_si(config.task.home))
    return replace(mech, stroke_zero=_frozen(zero))
