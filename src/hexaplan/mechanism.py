"""The mechanism as one frozen value in SI units: geometry, mass model and actuator zero.

A :class:`Mechanism` is built once from a :class:`~hexaplan.config.Config` and then passed,
unchanged, to the pure functions of :mod:`hexaplan.kinematics` and :mod:`hexaplan.dynamics`.
It depends on the config and on :mod:`hexaplan.rotations` only (the kinematics build on it,
not the other way round).

Mass model (SPEC, Tsai's virtual-work formulation): the platform (plus an optional payload,
rigidly attached) is one rigid body; each leg is a lower segment (cylinder block, universal
joint at ``A_i``) and an upper segment (screw, universal joint at ``B_i``). A segment's centre of
mass lies on the leg axis, at a fixed distance from its own joint; its inertia about any axis
normal to the leg is given. Legs do not spin about their own axes, so their axial inertia
never enters the dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from os import PathLike

import numpy as np

from .config import BodyConfig, Config
from .rotations import rotation_matrix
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
    home : (6,) array
        The home pose (m, rad).
    base_axes, platform_axes : (6, 3) arrays
        Neutral axes of the base joints (unit vectors in {S}) and of the platform joints (in
        {M}); by default the leg directions at the home pose (SPEC "Mechanism safety").
    leg_diameter : float
        Diameter of a leg (m), for the clearance between legs.
    joint_centroid : (3,) array
        Centroid ``c`` of the platform joints in {M} (m).
    characteristic_length : float
        ``L_c`` (m), scaling the angular part of the conditioning Jacobian.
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
    home: np.ndarray = None
    base_axes: np.ndarray = None
    platform_axes: np.ndarray = None
    leg_diameter: float = 0.0
    joint_centroid: np.ndarray = None
    characteristic_length: float = 1.0

    @property
    def n_legs(self) -> int:
        return len(self.base)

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


def home_legs(base: np.ndarray, platform: np.ndarray, pose: np.ndarray, euler: str) -> np.ndarray:
    """Leg vectors ``(6, 3)`` at one pose: ``L_i = p + R B_i - A_i`` (SI)."""
    rot = rotation_matrix(pose[3:], euler)
    return pose[:3] + platform @ rot.T - base


def require_mechanism(mech, fn: str):
    """``mech``, unless it is a config (or a config's name, or None) given to the SI function
    ``fn``, which takes a :class:`Mechanism`: then a :class:`~hexaplan.errors.UserError` that
    says how to make one, or where the millimetre version is (an AttributeError named the
    config's missing ``euler``)."""
    if mech is None or isinstance(mech, (Config, str, PathLike)):
        from .errors import UserError
        from .mm import __all__ as in_mm

        other = f", or hexaplan.mm.{fn}(config, ...) in mm and deg" if fn in in_mm else ""
        raise UserError(f"{fn} takes a Mechanism (SI: m, rad), got {type(mech).__name__}: "
                        f"make one with hexaplan.build_mechanism(config){other}")
    return mech


def build_mechanism(config: Config | str | None = None) -> Mechanism:
    """Build the SI mechanism from a validated config (home pose from ``config.task``); a
    shipped config's name, a TOML file's path or None (the embedded default) is loaded first
    (:func:`hexaplan.config.load_config`)."""
    from .config import as_config

    config = as_config(config)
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
    home = pose_to_si(config.task.home)
    legs = home_legs(mech.base, mech.platform, home, mech.euler)
    lengths = np.linalg.norm(legs, axis=-1)
    s_home = legs / np.where(lengths > 0, lengths, 1.0)[:, None]
    rot = rotation_matrix(home[3:], mech.euler)
    def unit(rows):
        rows = np.asarray(rows, dtype=float)
        return rows / np.linalg.norm(rows, axis=1, keepdims=True)

    base_axes = unit(mc.base_joint_axes) if mc.base_joint_axes else s_home
    platform_axes = unit(mc.platform_joint_axes) if mc.platform_joint_axes else s_home @ rot
    centroid = mech.platform.mean(axis=0)
    if mc.characteristic_length:
        lc = mc.characteristic_length * MM
    else:
        lc = float(np.sqrt(np.mean(np.sum((mech.platform - centroid) ** 2, axis=1))))
    return replace(mech, stroke_zero=_frozen(lengths), home=_frozen(home),
                   base_axes=_frozen(base_axes), platform_axes=_frozen(platform_axes),
                   leg_diameter=mc.leg_diameter * MM, joint_centroid=_frozen(centroid),
                   characteristic_length=lc if lc > 0 else 1.0)
