"""Evidence for hexaplan.dynamics (virtual work, Tsai), three independent ways on fast motions:

a. power balance: the actuators' power equals the rate of change of the mechanical energy
   (computed here from body velocities and heights) minus the external power;
b. statics with massless legs: J^T tau is the platform's weight wrench, built by hand;
c. a second formulation, Newton-Euler body by body, with the body accelerations taken by finite
   differences of body positions.

The motions are random rest-to-rest splines with their time values rescaled to a 1-3 s
duration, so inertial forces are large: actuator forces swing by more than their static
value (about 1824 N), with accelerations of about 0.6 g and angular accelerations of 5 rad/s^2.
"""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hexaplan.dynamics import inverse_dynamics, required_wrench, static_forces
from hexaplan.kinematics import euler_rate_matrix, jacobian
from hexaplan.trajectory import Spline, decode, evaluate
from hexaplan.units import pose_to_si

HOME_MM_DEG = [0.0, 1005.07, 0.0, 0.0, 0.0, 0.0]

# Central finite-difference stencils on offsets -3..3: first and second derivative, O(h^6).
OFFSETS = np.arange(-3, 4)
D1 = np.array([-1 / 60, 3 / 20, -3 / 4, 0.0, 3 / 4, -3 / 20, 1 / 60])
D2 = np.array([1 / 90, -3 / 20, 3 / 2, -49 / 18, 3 / 2, -3 / 20, 1 / 90])
H = 5e-4          # finite-difference step (s)


def d1(values, axis=1):
    return np.tensordot(D1, np.moveaxis(values, axis, 0), axes=(0, 0)) / H


def d2(values, axis=1):
    return np.tensordot(D2, np.moveaxis(values, axis, 0), axes=(0, 0)) / H**2


def centre(values, axis=1):
    return np.take(values, 3, axis=axis)


def vee(m):
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                           m[..., 1, 0] - m[..., 0, 1]], axis=-1)


def random_spd(rng, scale):
    """A random symmetric positive definite 3x3 matrix with entries of about ``scale``."""
    q = Rotation.random(random_state=rng).as_matrix()
    return q @ np.diag(rng.uniform(0.5, 1.5, 3) * scale) @ q.T


# ---------------------------------------------------------------------------------------------
# Mechanisms and motions


@pytest.fixture(scope="module")
def loaded(mech):
    """The PAP with a heavy off-centre payload (full inertia matrix), a constant external
    wrench, and other leg mass properties, so that every moment term matters."""
    rng = np.random.default_rng(301)
    return replace(
        mech,
        platform_mass=mech.platform_mass + 260.0,
        platform_com=np.array([0.065, -0.12, 0.085]),
        platform_inertia=random_spd(rng, 150.0) + np.array([[0, 25, -18], [25, 0, 12], [-18, 12, 0.0]]),
        external_wrench=np.array([140.0, -320.0, 95.0, 45.0, -30.0, 70.0]),
        lower_mass=83.0, lower_com=0.47, lower_inertia=5.2,
        upper_mass=24.0, upper_com=0.29, upper_inertia=1.35,
    )


@pytest.fixture(scope="module", params=["default", "loaded"])
def machine(request, mech, loaded):
    return mech if request.param == "default" else loaded


def _fast_splines(layout, rng, n):
    X = rng.uniform(layout.lower, layout.upper, (n, layout.n_var))
    times = X[:, 6 * layout.n_free:]
    X[:, 6 * layout.n_free:] = times * (rng.uniform(1.0, 3.0, n) / times.max(axis=1))[:, None]
    return decode(layout, X)


def _stencil_samples(spline, rng, per_spline):
    """Pose and its derivatives 0..2 ``(n, 7, 3, 6)`` on finite-difference stencils around
    random times, each stencil inside one knot interval (4 steps clear of every knot)."""
    k, c = spline.degree, spline.control.shape[1]
    out = []
    for i, knots in enumerate(spline.knots):
        centres = []
        while len(centres) < per_spline:
            t = rng.uniform(0.0, knots[-1], 50)
            centres += t[np.abs(t[:, None] - knots).min(axis=1) > 4 * H].tolist()
        t = (np.array(centres[:per_spline])[:, None] + OFFSETS * H).ravel()
        span = np.clip(np.searchsorted(knots, t, side="right") - 1, k, c - 1)
        one = Spline(knots=spline.knots[i:i + 1], control=spline.control[i:i + 1], degree=k)
        out.append(evaluate(one, t[None], span[None], order=2)[0].reshape(per_spline, 7, 3, 6))
    return np.concatenate(out)


@pytest.fixture(scope="module")
def fast_motion(problem):
    """Random fast motions (t_f 1-3 s), sampled on stencils: ``(120, 7, 3, 6)``."""
    rng = np.random.default_rng(302)
    return _stencil_samples(_fast_splines(problem.layout, rng, 12), rng, 10)


def test_fast_motions_are_fast(mech, fast_motion):
    """The motions exercise inertia: accelerations of a good fraction of g, angular
    accelerations of rad/s^2, and actuator forces as far from the static ones (about 1824 N)
    as the static ones are from zero."""
    derivs = fast_motion[:, 3]
    assert np.abs(derivs[:, 2, :3]).max() > 0.5 * 9.81
    assert np.abs(derivs[:, 2, 3:]).max() > 2.0
    moving = inverse_dynamics(mech, derivs)
    still = static_forces(mech, derivs[:, 0])
    assert np.abs(moving - still).max() > 1800.0


# ---------------------------------------------------------------------------------------------
# Body kinematics, computed here from the pose (scipy's rotations)


def frames(mech, poses):
    """Rotation matrices and platform joint points in {S}: ``R (..., 3, 3)``, ``B (..., 6, 3)``."""
    shape = poses.shape[:-1]
    rot = Rotation.from_euler(mech.euler, poses.reshape(-1, 6)[:, 3:]).as_matrix().reshape(shape + (3, 3))
    joints = poses[..., None, :3] + np.einsum("...ij,kj->...ki", rot, mech.platform)
    return rot, joints


def energy(mech, pose, rate):
    """Kinetic plus potential energy ``(...)`` of platform and legs at poses ``(..., 6)`` moving
    with pose rates ``(..., 6)``."""
    rot, joints = frames(mech, pose)
    omega = np.einsum("...ij,...j->...i", euler_rate_matrix(pose[..., 3:], mech.euler), rate[..., 3:])
    g = mech.gravity
    # platform (with payload)
    rc = rot @ mech.platform_com
    v_c = rate[..., :3] + np.cross(omega, rc)
    inertia_world = rot @ mech.platform_inertia @ np.swapaxes(rot, -1, -2)
    kinetic = (0.5 * mech.platform_mass * (v_c * v_c).sum(-1)
               + 0.5 * np.einsum("...i,...ij,...j->...", omega, inertia_world, omega))
    potential = -mech.platform_mass * ((pose[..., :3] + rc) @ g)
    # legs: L = B - A, L' = v_B = p' + w x (R b)
    legs = joints - mech.base
    v_joint = rate[..., None, :3] + np.cross(omega[..., None, :], joints - pose[..., None, :3])
    length = np.linalg.norm(legs, axis=-1, keepdims=True)
    s = legs / length
    rate_len = (s * v_joint).sum(-1, keepdims=True)
    ds = (v_joint - rate_len * s) / length
    w_leg = np.cross(s, ds)
    v1 = mech.lower_com * ds                                           # A + e1 s
    v2 = rate_len * s + (length - mech.upper_com) * ds                 # B - e2 s
    r1 = mech.base + mech.lower_com * s
    r2 = joints - mech.upper_com * s
    spin = (w_leg * w_leg).sum(-1)
    kinetic = kinetic + (0.5 * mech.lower_mass * (v1 * v1).sum(-1) + 0.5 * mech.upper_mass * (v2 * v2).sum(-1)
                         + 0.5 * (mech.lower_inertia + mech.upper_inertia) * spin).sum(-1)
    potential = potential - (mech.lower_mass * (r1 @ g) + mech.upper_mass * (r2 @ g)).sum(-1)
    return kinetic + potential, rate_len[..., 0], omega


# ---------------------------------------------------------------------------------------------
# a. Power balance


def test_power_balance(machine, fast_motion):
    """sum_i tau_i l_i' = dE/dt - (F_ext . v + M_ext . w), E kinetic plus potential."""
    e, _, _ = energy(machine, fast_motion[:, :, 0], fast_motion[:, :, 1])     # (n, 7)
    de_dt = d1(e)
    derivs = fast_motion[:, 3]
    _, rates, omega = energy(machine, derivs[:, 0], derivs[:, 1])
    tau = inverse_dynamics(machine, derivs)
    actuator_power = (tau * rates).sum(-1)
    f_ext, m_ext = machine.external_wrench[:3], machine.external_wrench[3:]
    external_power = derivs[:, 1, :3] @ f_ext + omega @ m_ext
    err = np.abs(actuator_power - (de_dt - external_power))
    scale = np.abs(tau * rates).sum(-1).max()
    assert scale > 1e3                                   # kW: the balance is not trivially 0 = 0
    assert err.max() <= 1e-6 * scale, (err.max(), scale)


def test_power_balance_catches_a_wrong_inertia(mech, fast_motion):
    """The energy bookkeeping sees the leg inertias: doubling them in the forces but not in the
    energy breaks the balance far beyond the tolerance above."""
    e, _, _ = energy(mech, fast_motion[:, :, 0], fast_motion[:, :, 1])
    derivs = fast_motion[:, 3]
    _, rates, _ = energy(mech, derivs[:, 0], derivs[:, 1])
    wrong = mech.with_legs(lower_inertia=2 * mech.lower_inertia)
    err = np.abs((inverse_dynamics(wrong, derivs) * rates).sum(-1) - d1(e))
    scale = np.abs(inverse_dynamics(mech, derivs) * rates).sum(-1).max()
    assert err.max() > 1e-3 * scale


# ---------------------------------------------------------------------------------------------
# b. Statics with massless legs


def _weight_wrench(mech, poses):
    """Wrench (force; moment about the platform origin) the actuators must exert to hold the
    platform still against gravity and the external wrench, by hand."""
    rot, _ = frames(mech, poses)
    force = -mech.platform_mass * mech.gravity * np.ones(poses.shape[:-1] + (1,))
    moment = np.cross(rot @ mech.platform_com, force)
    return np.concatenate([force, moment], axis=-1) - mech.external_wrench


def _actuator_wrench(mech, poses, tau):
    """sum_i tau_i (s_i, (R b_i) x s_i), from the geometry built here."""
    _, joints = frames(mech, poses)
    legs = joints - mech.base
    s = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    arm = joints - poses[..., None, :3]
    return np.concatenate([(tau[..., None] * s).sum(-2),
                           (tau[..., None] * np.cross(arm, s)).sum(-2)], axis=-1)


def test_massless_legs_at_rest_hold_the_platform_weight(mech, loaded):
    rng = np.random.default_rng(303)
    delta = rng.uniform(-1, 1, (200, 6)) * np.array([100, 100, 100, 8, 8, 8])
    poses = pose_to_si(np.asarray(HOME_MM_DEG) + delta)
    for m in (mech, loaded):
        light = m.with_legs(lower_mass=0.0, upper_mass=0.0, lower_inertia=0.0, upper_inertia=0.0)
        tau = static_forces(light, poses)
        np.testing.assert_allclose(_actuator_wrench(light, poses, tau), _weight_wrench(light, poses),
                                   rtol=0, atol=1e-8)
        # the library's Jacobian says the same
        np.testing.assert_allclose(np.einsum("nij,ni->nj", jacobian(light, poses), tau),
                                   _weight_wrench(light, poses), rtol=0, atol=1e-8)
    # at home with the default platform: the weight is shared, 3 pairs of equal forces
    light = mech.with_legs(lower_mass=0.0, upper_mass=0.0, lower_inertia=0.0, upper_inertia=0.0)
    tau = static_forces(light, pose_to_si(HOME_MM_DEG))
    np.testing.assert_allclose(tau[[3, 2, 1, 0, 5, 4]], tau, rtol=1e-10)
    assert np.all(tau > 0)                                  # the actuators push the platform up
    assert np.all(static_forces(mech, pose_to_si(HOME_MM_DEG)) > tau)   # legs add weight


def test_required_wrench_is_the_actuators_wrench(loaded, fast_motion):
    derivs = fast_motion[:, 3]
    tau = inverse_dynamics(loaded, derivs)
    np.testing.assert_allclose(_actuator_wrench(loaded, derivs[:, 0], tau),
                               required_wrench(loaded, derivs), rtol=0, atol=1e-7)
    # batch shapes are kept; higher derivatives are ignored
    two = derivs[:12].reshape(3, 4, 3, 6)
    np.testing.assert_allclose(inverse_dynamics(loaded, two), tau[:12].reshape(3, 4, 6), atol=1e-9)
    jerk = np.concatenate([derivs, np.ones_like(derivs[:, :1])], axis=1)
    np.testing.assert_allclose(inverse_dynamics(loaded, jerk), tau, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# c. Newton-Euler, body by body


def newton_euler(mech, pose, acc):
    """Actuator forces ``(n, 6)`` by Newton-Euler, from body positions and accelerations.

    ``pose (n, 6)``; ``acc`` is a dict of the body accelerations in {S}: ``a_c (n, 3)`` of the
    platform COM, ``w, dw (n, 3)`` of the platform, ``s (n, 6, 3)`` the leg directions with
    ``ds, dds`` their first two derivatives, ``a1, a2 (n, 6, 3)`` of the lower and upper
    segment COMs.

    Each leg: the moment balance of the whole leg about its base joint A_i (a fixed point)
    gives the transverse part of the force F_i that the platform exerts on it at B_i:

        l s x F_i = e1 s x m1 (a1 - g) + (l - e2) s x m2 (a2 - g) + (I1 + I2) w_L',
        w_L' = s x s''   (no spin about the leg axis; transverse inertia only)

    and the axial balance of the upper segment gives the actuator force tau (pushing the upper
    segment away from the base): tau = s . m2 (a2 - g) - s . F_i.
    The platform feels -F_i at B_i, gravity at its COM and the external wrench; its
    Newton-Euler equations, with F_i = F_i,perp + f_i s_i, solve for the six f_i.
    """
    g = mech.gravity
    rot, joints = frames(mech, pose)
    s, dds = acc["s"], acc["dds"]
    length = np.linalg.norm(joints - mech.base, axis=-1, keepdims=True)
    f1 = mech.lower_mass * (acc["a1"] - g)
    f2 = mech.upper_mass * (acc["a2"] - g)
    moment = (mech.lower_com * np.cross(s, f1) + (length - mech.upper_com) * np.cross(s, f2)
              + (mech.lower_inertia + mech.upper_inertia) * np.cross(s, dds))
    f_perp = np.cross(moment / length, s)
    # platform, about its centre of mass
    c = pose[:, :3] + rot @ mech.platform_com
    arm = joints - c[:, None]
    inertia = rot @ mech.platform_inertia @ np.swapaxes(rot, -1, -2)
    w, dw = acc["w"], acc["dw"]
    f_ext, m_ext = mech.external_wrench[:3], mech.external_wrench[3:]
    rhs_force = f_ext + mech.platform_mass * (g - acc["a_c"]) - f_perp.sum(1)
    rhs_moment = (m_ext + np.cross(pose[:, :3] - c, f_ext)
                  - np.einsum("nij,nj->ni", inertia, dw)
                  - np.cross(w, np.einsum("nij,nj->ni", inertia, w))
                  - np.cross(arm, f_perp).sum(1))
    matrix = np.concatenate([s, np.cross(arm, s)], axis=-1)           # (n, leg, 6)
    axial = np.linalg.solve(np.swapaxes(matrix, -1, -2),
                            np.concatenate([rhs_force, rhs_moment], axis=-1)[..., None])[..., 0]
    return (s * f2).sum(-1) - axial


def accelerations_by_differences(mech, stencil_poses):
    """Body accelerations at the stencil centres from finite differences of body positions
    (poses ``(n, 7, 6)``, positions only)."""
    rot, joints = frames(mech, stencil_poses)                          # (n, 7, 3, 3), (n, 7, 6, 3)
    com = stencil_poses[..., :3] + rot @ mech.platform_com
    legs = joints - mech.base
    s = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    r1 = mech.base + mech.lower_com * s
    r2 = joints - mech.upper_com * s
    r0, r1dot, r2dot = centre(rot), d1(rot), d2(rot)
    w = vee(r1dot @ np.swapaxes(r0, -1, -2))                           # [w]x = R' R^T
    dw = vee(r2dot @ np.swapaxes(r0, -1, -2) + r1dot @ np.swapaxes(r1dot, -1, -2))
    return dict(a_c=d2(com), w=w, dw=dw, s=centre(s), ds=d1(s), dds=d2(s), a1=d2(r1), a2=d2(r2))


def test_newton_euler_agrees_with_virtual_work(machine, fast_motion):
    acc = accelerations_by_differences(machine, fast_motion[:, :, 0])
    derivs = fast_motion[:, 3]
    expected = newton_euler(machine, derivs[:, 0], acc)
    tau = inverse_dynamics(machine, derivs)
    assert np.abs(tau - static_forces(machine, derivs[:, 0])).max() > 1000.0
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-3)


def test_newton_euler_agrees_at_rest(machine):
    rng = np.random.default_rng(304)
    delta = rng.uniform(-1, 1, (100, 6)) * np.array([100, 100, 100, 8, 8, 8])
    poses = pose_to_si(np.asarray(HOME_MM_DEG) + delta)
    _, joints = frames(machine, poses)
    legs = joints - machine.base
    zero = np.zeros((100, 3))
    still = dict(a_c=zero, w=zero, dw=zero, s=legs / np.linalg.norm(legs, axis=-1, keepdims=True),
                 ds=np.zeros((100, 6, 3)), dds=np.zeros((100, 6, 3)),
                 a1=np.zeros((100, 6, 3)), a2=np.zeros((100, 6, 3)))
    np.testing.assert_allclose(static_forces(machine, poses), newton_euler(machine, poses, still),
                               rtol=0, atol=1e-7)


def test_every_moment_term_is_exercised(loaded, fast_motion):
    """A sign error in any single moment term would move the forces by far more than the
    1e-3 N tolerance above: each term, doubled (a flipped sign), changes tau by > 0.1 N
    somewhere along these motions."""
    acc = accelerations_by_differences(loaded, fast_motion[:, :, 0])
    pose = fast_motion[:, 3, 0]
    rot, joints = frames(loaded, pose)
    inertia = rot @ loaded.platform_inertia @ np.swapaxes(rot, -1, -2)
    rc = rot @ loaded.platform_com
    force = loaded.platform_mass * (acc["a_c"] - loaded.gravity)
    length = np.linalg.norm(joints - loaded.base, axis=-1, keepdims=True)
    leg_torque = (loaded.lower_inertia + loaded.upper_inertia) * np.cross(acc["s"], acc["dds"])
    leg_force = np.cross(leg_torque, acc["s"]) / length
    zero = np.zeros_like(force)
    terms = {
        "I w'": np.concatenate([zero, np.einsum("nij,nj->ni", inertia, acc["dw"])], -1),
        "w x I w": np.concatenate([zero, np.cross(acc["w"], np.einsum("nij,nj->ni", inertia, acc["w"]))], -1),
        "(R c) x F": np.concatenate([zero, np.cross(rc, force)], -1),
        "M_ext": np.concatenate([zero, np.broadcast_to(loaded.external_wrench[3:], zero.shape)], -1),
        "leg inertia": np.concatenate([leg_force.sum(1),
                                       np.cross(joints - pose[:, None, :3], leg_force).sum(1)], -1),
    }
    jt = np.swapaxes(jacobian(loaded, pose), -1, -2)
    for name, wrench in terms.items():
        change = np.linalg.solve(jt, 2 * wrench[..., None])[..., 0]
        assert np.abs(change).max() > 0.1, name
