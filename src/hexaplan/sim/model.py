"""A MuJoCo model of a hexaplan machine, generated from its config.

The model (MJCF) has, for each leg ``i``:

* ``leg{i}_lower``: the lower segment, a body at ``A_i`` whose frame has its z axis on the
  base joint's neutral axis ``a_i`` (:attr:`~hexaplan.mechanism.Mechanism.base_axes`), on two
  hinges ``leg{i}_base_x`` (about the frame's x axis) and ``leg{i}_base_y`` (about the rotated
  y axis): a universal joint, so the leg direction is
  ``s = R0 Rx(q1) Ry(q2) e_z``. Centre of mass ``e1`` along the leg, transverse inertia
  ``I1``, axial inertia a tiny positive value (a hexaplan leg does not spin; a universal joint
  turns the leg about its own axis at ``q1' sin q2``, which this value makes negligible);
* ``leg{i}_upper``: the upper segment, a child body on the slide ``leg{i}_slide`` along the
  leg, its origin (site ``leg{i}_tip``) at the platform joint ``B_i``; the slide coordinate is
  the stroke ``d_i = l_i - l_i(home)``. Centre of mass ``e2`` from ``B_i`` towards ``A_i``;
* the actuator ``leg{i}``, a motor on the slide (positive extends the leg), its force range
  the config's force limit.

The platform (with the payload combined into it, hexaplan's ``platform_mass``,
``platform_com``, ``platform_inertia``) is a free body whose frame is {M}. Each chain is
closed by a ``<connect>`` equality between ``leg{i}_tip`` and the platform site
``platform_joint{i}``: a spherical joint there (a universal joint would over-constrain the
six chains). The constant external wrench (force, and moment about the platform origin, in
{S}) is an actuator ``external_wrench`` on the site ``platform_origin``, expressed in the world
frame (``refsite="world"``), with zero gain and a constant bias of 1: its force never changes.

Limits: the slide range is the stroke limit ``[-stroke, stroke]`` intersected with the
leg-length limit ``[l_min, l_max] - l(home)`` when that is set; the base joint cone
``base_joint_angle`` (when set) limits each hinge to ``[-theta, theta]``, the box that contains
the cone (``cos(angle) = cos(q1) cos(q2)``); without a limit a joint is unlimited. The
platform joints are equalities, so ``platform_joint_angle`` is monitored, not enforced.

Solver settings: contacts off, 0.5 ms time step, RK4 integration, Newton solver with a tight
tolerance, loop equalities nearly hard (``solref`` 1 ms, ``solimp`` 0.9999).

MuJoCo's own ``mj_inverse`` does not give actuator forces of a closed-loop machine (it returns
the soft loop constraints' forces, not the actuators'); :func:`mujoco_inverse_dynamics` solves
the equations of motion for the six slide forces and the eighteen loop forces together.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np

from ..config import Config
from ..errors import UserError
from ..kinematics import leg_motion
from ..mechanism import Mechanism, build_mechanism, combine_bodies
from ..rotations import rotation_matrix, vee
from ..units import DEG, MM

__all__ = ["MachineModel", "JointState", "build_model", "simulated_mechanism", "model_xml",
           "joint_state", "mujoco_inverse_dynamics", "platform_state", "loop_gaps",
           "require_mujoco", "slide_ranges", "TIMESTEP", "LOOP_SOLREF", "LOOP_SOLIMP",
           "AXIAL_INERTIA", "SOLVER_TOLERANCE", "MIN_MASS", "MIN_INERTIA", "SEGMENT_FLOOR",
           "segment_masses"]

TIMESTEP = 5e-4
"""Simulation time step (s)."""
LOOP_SOLREF = (1e-3, 1.0)
"""``solref`` of the loop equalities: time constant (s, twice the time step) and damping ratio."""
LOOP_SOLIMP = (0.9999, 0.9999, 1e-3, 0.5, 2.0)
"""``solimp`` of the loop equalities: the largest impedance MuJoCo allows (nearly hard)."""
SOLVER_TOLERANCE = 1e-12
"""Newton solver tolerance."""
AXIAL_INERTIA = 1e-6
"""Axial inertia of a leg segment, as a fraction of its transverse inertia (at least
``MIN_INERTIA``)."""
MIN_MASS = 1e-6
"""Smallest body mass in the model (kg): MuJoCo needs every moving body to have mass, a
config may give 0; a smaller mass is raised to this (a leg segment's to at least
:data:`SEGMENT_FLOOR` of the platform's)."""
MIN_INERTIA = 1e-10
"""Smallest principal inertia in the model (kg m^2), for the same reason."""
SEGMENT_FLOOR = 1e-4
"""Smallest leg segment mass, as a fraction of the platform's (with its payload). The loops
are soft equalities whose residual acceleration grows as the force on a segment over its
mass: with legs of 1e-6 kg under a 0.8 kg platform, the loops opened by 0.14 mm and the run
saturated at 1500 times the planned energy; from 1e-4 of the platform on they close within a
micrometre, and the added mass (12 segments, 0.12 % of the platform) is far below what the
feedback corrects. A segment's transverse inertia is raised to at least that of a thin rod of
that mass as long as the leg at home (``m l^2 / 12``)."""


def require_mujoco():
    """The ``mujoco`` module, or a one-line :class:`UserError` saying that it is missing."""
    try:
        import mujoco
    except ImportError as exc:
        raise UserError(f"simulation needs the mujoco package, which cannot be imported "
                        f"({exc}); install it with: pip install mujoco") from None
    return mujoco


# ---------------------------------------------------------------------------------------------
# the machine that is simulated


MAX_MASS_ERROR = 100.0
"""Largest mass error simulated: beyond it the model's inertias leave floating point's range
long before they mean anything (a trial's 1e308 stopped the eigen-solver)."""


def simulated_mechanism(config: Config, mass_error: float = 0.0) -> Mechanism:
    """The mechanism of ``config`` with its payload (or, without a payload, its platform)
    ``1 + mass_error`` times as heavy: mass and inertia scaled, centre of mass kept.

    Parameters
    ----------
    config : Config
    mass_error : float
        Fraction (``0.1``: 10 % heavier than the plan assumes); more than -1.
    """
    if not np.isfinite(mass_error) or mass_error <= -1.0:
        raise UserError(f"the mass error must be a fraction greater than -1, got {mass_error:g}")
    if mass_error > MAX_MASS_ERROR:
        raise UserError(f"the mass error must be at most {MAX_MASS_ERROR:g} (a payload "
                        f"{MAX_MASS_ERROR + 1:g} times as heavy as planned), got {mass_error:g}")
    mech = build_mechanism(config)
    if mass_error == 0.0:
        return mech
    mc = config.mechanism
    f = 1.0 + mass_error

    def body(b, factor):
        return (b.mass * factor, np.asarray(b.center_of_mass) * MM,
                np.diag(b.inertia) * factor)

    if mc.payload is not None:
        bodies = [body(mc.platform, 1.0), body(mc.payload, f)]
    else:
        bodies = [body(mc.platform, f)]
    mass, com, inertia = combine_bodies(bodies)
    return replace(mech, platform_mass=float(mass), platform_com=com, platform_inertia=inertia)


# ---------------------------------------------------------------------------------------------
# the model


@dataclass(frozen=True, eq=False)
class MachineModel:
    """A compiled MuJoCo model of one machine and where its parts are.

    Attributes
    ----------
    xml : str
        The MJCF text.
    model : mujoco.MjModel
    mechanism : Mechanism
        The mechanism the model was built from (SI).
    frames : (6, 3, 3) array
        Rotation of each lower body's rest frame in {S}; column 2 is the base joint's
        neutral axis.
    slide_range : (6, 2) array
        Slide (stroke) range of each leg (m).
    hinge_limit : float or None
        Hinge range half-width (rad), None when unlimited.
    qpos_free, dof_free : int
        Address of the platform's free joint in ``qpos`` (7 values) and ``qvel`` (6).
    qpos_hinge, dof_hinge : (6, 2) int arrays
    qpos_slide, dof_slide : (6,) int arrays
    tip_sites, platform_sites : (6,) int arrays
        Site ids of the two ends of each loop equality.
    platform_body : int
    has_external : bool
        Whether the model has the ``external_wrench`` actuator (after the six leg motors).
    """

    xml: str
    model: object
    mechanism: Mechanism
    frames: np.ndarray
    slide_range: np.ndarray
    hinge_limit: float | None
    qpos_free: int
    dof_free: int
    qpos_hinge: np.ndarray
    dof_hinge: np.ndarray
    qpos_slide: np.ndarray
    dof_slide: np.ndarray
    tip_sites: np.ndarray
    platform_sites: np.ndarray
    platform_body: int
    has_external: bool

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)


def _num(value) -> str:
    return repr(float(value))


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _rest_frames(axes: np.ndarray) -> np.ndarray:
    """Right-handed frames ``(6, 3, 3)`` whose z column is each neutral axis ``(6, 3)``; the x
    column is horizontal when it can be (normal to the axis and to the Y axis)."""
    frames = np.empty((len(axes), 3, 3))
    for i, z in enumerate(axes):
        z = z / np.linalg.norm(z)
        ref = np.array([0.0, 1.0, 0.0])
        x = np.cross(ref, z)
        if np.linalg.norm(x) < 1e-6:
            x = np.cross(np.array([1.0, 0.0, 0.0]), z)
        x /= np.linalg.norm(x)
        frames[i] = np.stack([x, np.cross(z, x), z], axis=1)
    return frames


def _quat(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` (w, x, y, z) of rotation matrices ``(..., 3, 3)``."""
    from scipy.spatial.transform import Rotation

    flat = Rotation.from_matrix(np.reshape(rot, (-1, 3, 3))).as_quat()   # x, y, z, w
    return np.roll(flat, 1, axis=-1).reshape(np.shape(rot)[:-2] + (4,))


def segment_masses(mech: Mechanism) -> tuple[float, float, float]:
    """``(lower, upper, least)``: the leg segments' masses in the simulated model (kg) and the
    floor they are raised to (:data:`SEGMENT_FLOOR` of the platform's mass, at least
    :data:`MIN_MASS`)."""
    least = max(MIN_MASS, SEGMENT_FLOOR * float(mech.platform_mass))
    return max(float(mech.lower_mass), least), max(float(mech.upper_mass), least), least


def _segment_inertia(transverse: float, least: float = MIN_INERTIA) -> tuple[float, float, float]:
    t = max(float(transverse), least, MIN_INERTIA)
    return (t, t, max(AXIAL_INERTIA * t, MIN_INERTIA))


def _platform_inertia(inertia: np.ndarray) -> np.ndarray:
    """The platform inertia with every principal value at least ``MIN_INERTIA``."""
    inertia = 0.5 * (inertia + inertia.T)
    vals, vecs = np.linalg.eigh(inertia)
    return (vecs * np.maximum(vals, MIN_INERTIA)) @ vecs.T


def slide_ranges(mech: Mechanism, limits) -> np.ndarray:
    """``(6, 2)`` slide range of each leg (m): the stroke limit, intersected with the
    leg-length limit when set."""
    stroke = limits.stroke * MM
    lo = np.full(6, -stroke)
    hi = np.full(6, stroke)
    leg = limits.get("leg_length")
    if leg is not None:
        lo = np.maximum(lo, leg[0] * MM - mech.stroke_zero)
        hi = np.minimum(hi, leg[1] * MM - mech.stroke_zero)
    return np.stack([lo, hi], axis=1)


def model_xml(mech: Mechanism, limits, name: str | None = None) -> tuple[str, np.ndarray,
                                                                         np.ndarray, float | None]:
    """The MJCF text of a machine.

    Parameters
    ----------
    mech : Mechanism
        The simulated mechanism (SI), with its payload combined into the platform.
    limits : Limits
        The config's limits (interface units): force, stroke, and the optional leg-length and
        base joint-angle limits.
    name : str, optional
        Model name (default: the mechanism's).

    Returns
    -------
    xml : str
    frames : (6, 3, 3) array
        Rest frames of the lower bodies.
    slide_range : (6, 2) array
        Slide ranges (m).
    hinge_limit : float or None
        Hinge half-range (rad).
    """
    from xml.sax.saxutils import quoteattr

    frames = _rest_frames(mech.base_axes)
    ranges = slide_ranges(mech, limits)
    cone = limits.get("base_joint_angle")
    hinge_limit = None if cone is None else float(cone) * DEG
    force = float(limits.force)
    radius = 0.5 * mech.leg_diameter if mech.leg_diameter > 0 else 0.02 * float(
        np.mean(mech.stroke_zero))
    home = mech.home
    home_rot = rotation_matrix(home[3:], mech.euler)
    lines = [f"<mujoco model={quoteattr(name or mech.name)}>",
             '  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>',
             f'  <option timestep="{_num(TIMESTEP)}" gravity="{_fmt(mech.gravity)}" '
             f'integrator="RK4" solver="Newton" tolerance="{_num(SOLVER_TOLERANCE)}" '
             'iterations="100" ls_iterations="50">',
             '    <flag contact="disable"/>',
             "  </option>",
             '  <default><geom contype="0" conaffinity="0" group="1"/></default>',
             "  <worldbody>",
             '    <site name="world" pos="0 0 0"/>',
             '    <light pos="0 10 0" dir="0 -1 0" directional="true"/>']
    m_lower, m_upper, least = segment_masses(mech)
    rod = least * float(np.mean(mech.stroke_zero)) ** 2 / 12.0
    i_lower = _segment_inertia(mech.lower_inertia, rod)
    i_upper = _segment_inertia(mech.upper_inertia, rod)
    if hinge_limit is None:
        hinge = 'limited="false"'
    else:
        hinge = f'limited="true" range="{_num(-hinge_limit)} {_num(hinge_limit)}"'
    for i in range(6):
        k = i + 1
        l0 = float(mech.stroke_zero[i])
        lo, hi = ranges[i]
        lines += [
            f'    <body name="leg{k}_lower" pos="{_fmt(mech.base[i])}" '
            f'quat="{_fmt(_quat(frames[i]))}">',
            f'      <inertial pos="0 0 {_num(mech.lower_com)}" mass="{_num(m_lower)}" '
            f'diaginertia="{_fmt(i_lower)}"/>',
            f'      <joint name="leg{k}_base_x" type="hinge" axis="1 0 0" {hinge}/>',
            f'      <joint name="leg{k}_base_y" type="hinge" axis="0 1 0" {hinge}/>',
            f'      <geom type="sphere" size="{_num(1.2 * radius)}" rgba="0.3 0.3 0.3 1"/>',
            f'      <geom type="capsule" fromto="0 0 0 0 0 {_num(0.55 * l0)}" '
            f'size="{_num(radius)}" rgba="0.25 0.45 0.7 1"/>',
            f'      <body name="leg{k}_upper" pos="0 0 {_num(l0)}">',
            f'        <inertial pos="0 0 {_num(-mech.upper_com)}" mass="{_num(m_upper)}" '
            f'diaginertia="{_fmt(i_upper)}"/>',
            f'        <joint name="leg{k}_slide" type="slide" axis="0 0 1" limited="true" '
            f'range="{_num(lo)} {_num(hi)}"/>',
            f'        <site name="leg{k}_tip" pos="0 0 0"/>',
            f'        <geom type="capsule" fromto="0 0 {_num(-0.6 * l0)} 0 0 0" '
            f'size="{_num(0.6 * radius)}" rgba="0.8 0.8 0.82 1"/>',
            "      </body>",
            "    </body>"]
    inertia = _platform_inertia(np.asarray(mech.platform_inertia))
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
            inertia[1, 2]]
    lines += [f'    <body name="platform" pos="{_fmt(home[:3])}" '
              f'quat="{_fmt(_quat(home_rot))}">',
              '      <freejoint name="platform"/>',
              f'      <inertial pos="{_fmt(mech.platform_com)}" '
              f'mass="{_num(max(mech.platform_mass, MIN_MASS))}" fullinertia="{_fmt(full)}"/>',
              '      <site name="platform_origin" pos="0 0 0"/>']
    for i in range(6):
        lines.append(f'      <site name="platform_joint{i + 1}" pos="{_fmt(mech.platform[i])}"/>')
        j = (i + 1) % 6
        lines.append(f'      <geom type="capsule" fromto="{_fmt(mech.platform[i])} '
                     f'{_fmt(mech.platform[j])}" size="{_num(radius)}" rgba="0.85 0.6 0.2 1"/>')
    lines += ["    </body>", "  </worldbody>", "  <equality>"]
    solref, solimp = _fmt(LOOP_SOLREF), _fmt(LOOP_SOLIMP)
    for i in range(6):
        lines.append(f'    <connect name="loop{i + 1}" site1="leg{i + 1}_tip" '
                     f'site2="platform_joint{i + 1}" solref="{solref}" solimp="{solimp}"/>')
    lines += ["  </equality>", "  <actuator>"]
    for i in range(6):
        lines.append(f'    <motor name="leg{i + 1}" joint="leg{i + 1}_slide" gear="1" '
                     f'ctrllimited="false" forcelimited="true" '
                     f'forcerange="{_num(-force)} {_num(force)}"/>')
    wrench = np.asarray(mech.external_wrench, dtype=float)
    if np.any(wrench != 0):
        lines.append(f'    <general name="external_wrench" site="platform_origin" refsite="world" '
                     f'gear="{_fmt(wrench)}" gainprm="0" biastype="affine" biasprm="1 0 0" '
                     'ctrllimited="false" forcelimited="false"/>')
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines), frames, ranges, hinge_limit


def build_model(config: Config, mechanism: Mechanism | None = None,
                mass_error: float = 0.0) -> MachineModel:
    """Generate and compile the MuJoCo model of a config's machine.

    Parameters
    ----------
    config : Config
        Limits (force, stroke, leg length, base joint angle) and, unless ``mechanism`` is
        given, the machine.
    mechanism : Mechanism, optional
        The mechanism to model (default: the config's, with ``mass_error`` applied).
    mass_error : float
        See :func:`simulated_mechanism` (ignored when ``mechanism`` is given).
    """
    mujoco = require_mujoco()
    mech = mechanism if mechanism is not None else simulated_mechanism(config, mass_error)
    xml, frames, ranges, hinge_limit = model_xml(mech, config.limits)
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise UserError(f"{config.source}: MuJoCo cannot build a model of this machine: "
                        f"{str(exc).splitlines()[0]}") from None
    name = lambda kind, n: mujoco.mj_name2id(model, kind, n)  # noqa: E731
    jnt = mujoco.mjtObj.mjOBJ_JOINT
    hinge = np.array([[name(jnt, f"leg{i + 1}_base_{a}") for a in "xy"] for i in range(6)])
    slide = np.array([name(jnt, f"leg{i + 1}_slide") for i in range(6)])
    free = name(jnt, "platform")
    site = mujoco.mjtObj.mjOBJ_SITE
    return MachineModel(
        xml=xml, model=model, mechanism=mech, frames=frames, slide_range=ranges,
        hinge_limit=hinge_limit,
        qpos_free=int(model.jnt_qposadr[free]), dof_free=int(model.jnt_dofadr[free]),
        qpos_hinge=model.jnt_qposadr[hinge], dof_hinge=model.jnt_dofadr[hinge],
        qpos_slide=model.jnt_qposadr[slide], dof_slide=model.jnt_dofadr[slide],
        tip_sites=np.array([name(site, f"leg{i + 1}_tip") for i in range(6)]),
        platform_sites=np.array([name(site, f"platform_joint{i + 1}") for i in range(6)]),
        platform_body=name(mujoco.mjtObj.mjOBJ_BODY, "platform"),
        has_external=bool(model.nu > 6))


# ---------------------------------------------------------------------------------------------
# states


@dataclass(frozen=True)
class JointState:
    """MuJoCo joint coordinates of a batch of platform motions (SI).

    ``qvel`` and ``qacc`` are None when the motion gives no velocity or acceleration.
    """

    qpos: np.ndarray
    """(..., nq) positions: platform position and quaternion, hinge angles, strokes."""
    qvel: np.ndarray | None
    """(..., nv) velocities (the free joint's angular part in the platform frame)."""
    qacc: np.ndarray | None
    """(..., nv) accelerations."""


def joint_state(machine: MachineModel, pose_derivs) -> JointState:
    """The joint coordinates at which the model's loops close exactly along a motion.

    Parameters
    ----------
    machine : MachineModel
    pose_derivs : (..., K+1, 6) array
        Platform pose and its first ``K`` time derivatives (K = 0, 1 or 2; SI).

    Returns
    -------
    JointState
        Leg angles from the leg direction in each lower body's rest frame, ``u = R0^T s``:
        ``q2 = asin(u_x)``, ``q1 = atan2(-u_y, u_z)`` and their exact derivatives; strokes
        ``l - l(home)``; the platform's quaternion, angular velocity and acceleration
        (``R^T w``, ``R^T w'``).
    """
    mech = machine.mechanism
    pd = np.asarray(pose_derivs, dtype=float)
    order = min(pd.shape[-2] - 1, 2)
    lead = pd.shape[:-2]
    if order == 0:
        pd = np.concatenate([pd, np.zeros(lead + (1, 6))], axis=-2)
    lm = leg_motion(mech, pd[..., :max(order, 1) + 1, :])
    L = lm.legs                       # (..., K+1, 6, 3)
    ln = lm.lengths[..., None]        # (..., K+1, 6, 1)
    s = L[..., 0, :, :] / ln[..., 0, :, :]
    u = np.einsum("...ij,ijk->...ik", s, machine.frames)          # (..., 6, 3) in R0 axes
    q2 = np.arcsin(np.clip(u[..., 0], -1.0, 1.0))
    q1 = np.arctan2(-u[..., 1], u[..., 2])
    rot = lm.rotation[..., 0, :, :]
    nq, nv = machine.model.nq, machine.model.nv
    qpos = np.zeros(lead + (nq,))
    qpos[..., machine.qpos_free:machine.qpos_free + 3] = pd[..., 0, :3]
    qpos[..., machine.qpos_free + 3:machine.qpos_free + 7] = _quat(rot)
    qpos[..., machine.qpos_hinge[:, 0]] = q1
    qpos[..., machine.qpos_hinge[:, 1]] = q2
    qpos[..., machine.qpos_slide] = lm.lengths[..., 0, :] - mech.stroke_zero
    if order == 0:
        return JointState(qpos=qpos, qvel=None, qacc=None)

    rt = np.swapaxes(rot, -1, -2)
    ds = (L[..., 1, :, :] - ln[..., 1, :, :] * s) / ln[..., 0, :, :]
    du = np.einsum("...ij,ijk->...ik", ds, machine.frames)
    c2 = np.cos(q2)
    dq2 = du[..., 0] / c2
    num = u[..., 1] * du[..., 2] - u[..., 2] * du[..., 1]
    den = u[..., 1] ** 2 + u[..., 2] ** 2
    dq1 = num / den
    w = vee(lm.rotation[..., 1, :, :] @ rt)
    qvel = np.zeros(lead + (nv,))
    qvel[..., machine.dof_free:machine.dof_free + 3] = pd[..., 1, :3]
    qvel[..., machine.dof_free + 3:machine.dof_free + 6] = np.einsum("...ji,...j->...i", rot, w)
    qvel[..., machine.dof_hinge[:, 0]] = dq1
    qvel[..., machine.dof_hinge[:, 1]] = dq2
    qvel[..., machine.dof_slide] = lm.lengths[..., 1, :]
    if order == 1:
        return JointState(qpos=qpos, qvel=qvel, qacc=None)

    dds = (L[..., 2, :, :] - ln[..., 2, :, :] * s - 2 * ln[..., 1, :, :] * ds) / ln[..., 0, :, :]
    ddu = np.einsum("...ij,ijk->...ik", dds, machine.frames)
    ddq2 = (ddu[..., 0] + np.sin(q2) * dq2 ** 2) / c2
    dnum = u[..., 1] * ddu[..., 2] - u[..., 2] * ddu[..., 1]
    dden = 2 * (u[..., 1] * du[..., 1] + u[..., 2] * du[..., 2])
    ddq1 = (dnum * den - num * dden) / den ** 2
    dr, ddr = lm.rotation[..., 1, :, :], lm.rotation[..., 2, :, :]
    dw = vee(ddr @ rt + dr @ np.swapaxes(dr, -1, -2))
    qacc = np.zeros(lead + (nv,))
    qacc[..., machine.dof_free:machine.dof_free + 3] = pd[..., 2, :3]
    qacc[..., machine.dof_free + 3:machine.dof_free + 6] = np.einsum("...ji,...j->...i", rot, dw)
    qacc[..., machine.dof_hinge[:, 0]] = ddq1
    qacc[..., machine.dof_hinge[:, 1]] = ddq2
    qacc[..., machine.dof_slide] = lm.lengths[..., 2, :]
    return JointState(qpos=qpos, qvel=qvel, qacc=qacc)


# ---------------------------------------------------------------------------------------------
# inverse dynamics with the loops closed


def mujoco_inverse_dynamics(machine: MachineModel, pose_derivs,
                            return_loop: bool = False):
    """Actuator forces that MuJoCo's model needs to follow a motion.

    At every sample the joint state of :func:`joint_state` is set, ``mj_inverse`` (with the
    constraints disabled) gives the generalised force ``f = M qacc + c`` that the motion
    requires, the constant external wrench's generalised force ``f_e`` is taken from the model's
    actuation at zero control, and the square system

        ``[B, J_loop^T] [tau; lambda] = f - f_e``

    is solved, ``B`` the slide columns and ``J_loop`` (18 x nv) the Jacobian of the loop gaps
    ``x_tip - x_platform_joint`` (``mj_jacSite``).

    Parameters
    ----------
    machine : MachineModel
    pose_derivs : (..., K+1, 6) array
        Pose, velocity, acceleration (K >= 2; higher orders ignored), SI.
    return_loop : bool
        Also return the loop forces.

    Returns
    -------
    tau : (..., 6) array
        Actuator forces (N, positive extending).
    loop : (..., 6, 3) array
        Loop forces ``lambda`` (N, on the upper segments, {S}); only with ``return_loop``.
    """
    mujoco = require_mujoco()
    pd = np.asarray(pose_derivs, dtype=float)[..., :3, :]
    lead = pd.shape[:-2]
    state = joint_state(machine, pd.reshape((-1,) + pd.shape[-2:]))
    model = copy.deepcopy(machine.model)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    data = mujoco.MjData(model)
    nv = model.nv
    n = len(state.qpos)
    tau = np.empty((n, 6))
    loop = np.empty((n, 6, 3))
    a = np.zeros((nv, 6 + 18))
    a[machine.dof_slide, np.arange(6)] = 1.0
    jp1, jp2 = np.zeros((3, nv)), np.zeros((3, nv))
    for k in range(n):
        data.qpos[:] = state.qpos[k]
        data.qvel[:] = state.qvel[k]
        data.qacc[:] = state.qacc[k]
        data.ctrl[:] = 0.0
        mujoco.mj_forward(model, data)
        external = data.qfrc_actuator.copy()
        data.qacc[:] = state.qacc[k]
        mujoco.mj_inverse(model, data)
        for i in range(6):
            mujoco.mj_jacSite(model, data, jp1, None, int(machine.tip_sites[i]))
            mujoco.mj_jacSite(model, data, jp2, None, int(machine.platform_sites[i]))
            a[:, 6 + 3 * i:9 + 3 * i] = (jp1 - jp2).T
        sol = np.linalg.solve(a, data.qfrc_inverse - external)
        tau[k] = sol[:6]
        loop[k] = sol[6:].reshape(6, 3)
    tau = tau.reshape(lead + (6,))
    if return_loop:
        return tau, loop.reshape(lead + (6, 3))
    return tau


# ---------------------------------------------------------------------------------------------
# reading a simulated state


def platform_state(machine: MachineModel, qpos) -> tuple[np.ndarray, np.ndarray]:
    """Platform position ``(..., 3)`` (m) and orientation ``(..., 3, 3)`` from joint positions
    ``qpos (..., nq)``."""
    from scipy.spatial.transform import Rotation

    qpos = np.asarray(qpos, dtype=float)
    a = machine.qpos_free
    quat = qpos[..., a + 3:a + 7].reshape(-1, 4)
    rot = Rotation.from_quat(np.roll(quat, -1, axis=-1)).as_matrix()
    return qpos[..., a:a + 3], rot.reshape(qpos.shape[:-1] + (3, 3))


def loop_gaps(machine: MachineModel, data) -> np.ndarray:
    """``(6,)`` distance (m) between the two ends of each loop equality in ``data`` (after
    ``mj_forward`` or a step)."""
    tips = data.site_xpos[machine.tip_sites]
    return np.linalg.norm(tips - data.site_xpos[machine.platform_sites], axis=1)
