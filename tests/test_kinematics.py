"""Evidence for hexaplan.kinematics: rotations, inverse/forward kinematics, Jacobians and the
exact time derivatives of the legs, each checked against an independent computation (scipy's
rotations, hand-built geometry, or high-order finite differences)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hexaplan.config import EULER_SEQUENCES
from hexaplan.kinematics import (angular_velocity, euler_rate_matrix, forward_kinematics, jacobian,
                                 leg_lengths, leg_motion, pose_jacobian, rotation_derivatives,
                                 rotation_matrix)
from hexaplan.trajectory import decode, evaluate
from hexaplan.units import pose_to_si

HOME_MM_DEG = [0.0, 1005.07, 0.0, 0.0, 0.0, 0.0]

# Central finite-difference stencils on offsets -3..3 (textbook coefficients):
# first and second derivatives to O(h^6), third derivative to O(h^4).
OFFSETS = np.arange(-3, 4)
STENCIL = {
    1: np.array([-1 / 60, 3 / 20, -3 / 4, 0.0, 3 / 4, -3 / 20, 1 / 60]),
    2: np.array([1 / 90, -3 / 20, 3 / 2, -49 / 18, 3 / 2, -3 / 20, 1 / 90]),
    3: np.array([1 / 8, -1.0, 13 / 8, 0.0, -13 / 8, 1.0, -1 / 8]),
}


def central_difference(values, h, q, axis=0):
    """q-th derivative at the centre of samples taken at ``OFFSETS * h`` along ``axis``."""
    values = np.moveaxis(np.asarray(values, dtype=float), axis, 0)
    return np.tensordot(STENCIL[q], values, axes=(0, 0)) / h**q


def vee(m):
    """Vector of a skew-symmetric matrix (its antisymmetric part), batched."""
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                           m[..., 1, 0] - m[..., 0, 1]], axis=-1)


def random_poses(rng, n, dpos_mm=100.0, dang_deg=8.0):
    """Poses (SI) uniformly within +-dpos mm and +-dang deg of the home pose."""
    delta = rng.uniform(-1.0, 1.0, (n, 6)) * np.array([dpos_mm] * 3 + [dang_deg] * 3)
    return pose_to_si(np.asarray(HOME_MM_DEG) + delta)


def lengths_from_frame(mech, p, rot):
    """Leg lengths |p + R B_i - A_i| for an origin p (3,) and rotation matrix R (3, 3)."""
    return np.linalg.norm(p + mech.platform @ rot.T - mech.base, axis=-1)


def fast_decision_vectors(layout, rng, n, duration=(1.0, 3.0)):
    """Random in-bounds decision vectors whose time values are rescaled so t_f is 1-3 s."""
    X = rng.uniform(layout.lower, layout.upper, (n, layout.n_var))
    times = X[:, 6 * layout.n_free:]
    target = rng.uniform(*duration, n)
    X[:, 6 * layout.n_free:] = times * (target / times.max(axis=1))[:, None]
    return X


def sample_away_from_knots(rng, knots, count, margin):
    """``count`` times in (0, t_f), each at least ``margin`` away from every knot."""
    tf = knots[-1]
    out = []
    while len(out) < count:
        t = rng.uniform(0.0, tf, 4 * count)
        ok = np.min(np.abs(t[:, None] - knots[None, :]), axis=1) > margin
        out.extend(t[ok].tolist())
    return np.array(out[:count])


def span_of(knots, t, degree, n_control):
    return np.clip(np.searchsorted(knots, t, side="right") - 1, degree, n_control - 1)


def stencil_poses(spline, index, centres, h, order):
    """Pose derivatives ``(len(centres), 7, order+1, 6)`` of member ``index`` at the stencil
    times ``centres + OFFSETS * h`` (every time evaluated in its own knot span)."""
    knots = spline.knots[index]
    t = (centres[:, None] + OFFSETS[None, :] * h).ravel()
    span = span_of(knots, t, spline.degree, spline.control.shape[1])
    one = type(spline)(knots=spline.knots[index:index + 1], control=spline.control[index:index + 1],
                       degree=spline.degree)
    out = evaluate(one, t[None], span[None], order=order)[0]
    return out.reshape(len(centres), len(OFFSETS), order + 1, 6)


# ---------------------------------------------------------------------------------------------
# Test apparatus


def test_stencils_differentiate_polynomials_exactly():
    """The finite-difference stencils used below are exact on polynomials of their order."""
    h = 0.37
    t = OFFSETS * h
    for q, degree in ((1, 6), (2, 7), (3, 6)):
        coeffs = np.random.default_rng(q).normal(size=degree + 1)
        poly = np.polynomial.Polynomial(coeffs)
        exact = poly.deriv(q)(0.0)
        assert central_difference(poly(t), h, q) == pytest.approx(exact, rel=1e-9, abs=1e-9)


# ---------------------------------------------------------------------------------------------
# Rotations


@pytest.mark.parametrize("euler", ["xyz", "zyx", "XYZ", "ZYX", "zxz"])
def test_rotation_matrix_matches_scipy(euler):
    rng = np.random.default_rng(101)
    angles = rng.uniform(-np.pi, np.pi, (200, 3))
    expected = Rotation.from_euler(euler, angles).as_matrix()
    np.testing.assert_allclose(rotation_matrix(angles, euler), expected, rtol=0, atol=1e-14)


def test_rotation_matrix_matches_scipy_for_every_accepted_convention():
    rng = np.random.default_rng(102)
    angles = rng.uniform(-np.pi, np.pi, (50, 3))
    assert len(EULER_SEQUENCES) == 24
    for euler in EULER_SEQUENCES:
        expected = Rotation.from_euler(euler, angles).as_matrix()
        np.testing.assert_allclose(rotation_matrix(angles, euler), expected, rtol=0, atol=1e-14,
                                   err_msg=euler)


def test_default_convention_is_rz_ry_rx():
    """SPEC: R = Rz(gamma) Ry(beta) Rx(alpha), built here by hand."""
    a, b, g = 0.3, -0.7, 1.1

    def rx(t):
        return np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])

    def ry(t):
        return np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])

    def rz(t):
        return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])

    np.testing.assert_allclose(rotation_matrix([a, b, g]), rz(g) @ ry(b) @ rx(a), atol=1e-15)


def test_rotation_matrix_keeps_batch_shape():
    angles = np.random.default_rng(103).uniform(-1, 1, (4, 5, 3))
    rot = rotation_matrix(angles)
    assert rot.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(rot[2, 3], rotation_matrix(angles[2, 3]), atol=0)


def _angle_path(rng, n):
    """Random smooth angle paths th(t) = a + b sin(w t + phi) and their derivatives 0..3."""
    a = rng.uniform(-1.0, 1.0, (n, 3))
    b = rng.uniform(0.2, 1.0, (n, 3))
    w = rng.uniform(0.5, 3.0, (n, 3))
    phi = rng.uniform(0.0, 2 * np.pi, (n, 3))

    def derivs(t):
        """(n, len(t), 4, 3): th, th', th'', th'''."""
        arg = w[:, None] * np.asarray(t)[None, :, None] + phi[:, None]
        s, c = np.sin(arg), np.cos(arg)
        bw = b[:, None]
        ww = w[:, None]
        return np.stack([a[:, None] + bw * s, bw * ww * c, -bw * ww**2 * s, -bw * ww**3 * c],
                        axis=2)

    return derivs


@pytest.mark.parametrize("euler", ["xyz", "zyx", "XYZ", "ZYX", "zxz"])
def test_rotation_derivatives_match_finite_differences(euler):
    rng = np.random.default_rng(104)
    path = _angle_path(rng, 20)
    t0 = rng.uniform(0.0, 5.0, 8)
    h = 1e-3
    exact = rotation_derivatives(path(t0), euler)                       # (20, 8, 4, 3, 3)
    stencil_t = (t0[:, None] + OFFSETS[None, :] * h).ravel()
    angles = path(stencil_t)[:, :, 0]                                   # (20, 8*7, 3)
    rot = Rotation.from_euler(euler, angles.reshape(-1, 3)).as_matrix().reshape(20, 8, 7, 3, 3)
    np.testing.assert_allclose(exact[:, :, 0], rot[:, :, 3], atol=1e-14)
    for q, tol in ((1, 1e-10), (2, 1e-9), (3, 1e-6)):
        fd = central_difference(rot, h, q, axis=2)
        err = np.abs(exact[:, :, q] - fd).max()
        scale = np.abs(exact[:, :, q]).max()
        assert err <= tol * scale, (q, err, scale)


@pytest.mark.parametrize("euler", ["xyz", "ZYX", "zxz", "yzy"])
def test_euler_rate_matrix_gives_angular_velocity_of_rotation_path(euler):
    """w extracted from [w]x = R' R^T, with R' by finite differences of R(th(t)), equals E th'."""
    rng = np.random.default_rng(105)
    path = _angle_path(rng, 30)
    t0 = rng.uniform(0.0, 5.0, 6)
    h = 1e-3
    d = path(t0)
    omega = np.einsum("ntij,ntj->nti", euler_rate_matrix(d[:, :, 0], euler), d[:, :, 1])
    stencil_t = (t0[:, None] + OFFSETS[None, :] * h).ravel()
    rot = rotation_matrix(path(stencil_t)[:, :, 0], euler).reshape(30, 6, 7, 3, 3)
    r0 = rot[:, :, 3]
    r1 = central_difference(rot, h, 1, axis=2)
    skew = r1 @ np.swapaxes(r0, -1, -2)
    np.testing.assert_allclose(skew, -np.swapaxes(skew, -1, -2), atol=1e-10)   # really skew
    np.testing.assert_allclose(vee(skew), omega, rtol=0, atol=1e-10 * np.abs(omega).max())
    # angular_velocity: w from (R, R') and w' against finite differences of w(t)
    w, dw = angular_velocity(rotation_derivatives(d, euler))
    np.testing.assert_allclose(w, omega, atol=1e-12)
    ds = path(stencil_t)
    omega_s = np.einsum("ntij,ntj->nti", euler_rate_matrix(ds[:, :, 0], euler), ds[:, :, 1])
    dw_fd = central_difference(omega_s.reshape(30, 6, 7, 3), h, 1, axis=2)
    np.testing.assert_allclose(dw, dw_fd, rtol=0, atol=1e-9 * np.abs(dw_fd).max())


# ---------------------------------------------------------------------------------------------
# Inverse and forward kinematics


def test_symmetric_poses_give_mirrored_leg_pairs(mech):
    """The PAP is symmetric under z -> -z with legs 1<->4, 2<->3, 5<->6 mirrored, so any pose in
    the symmetry plane (home, and pure vertical translations of it) gives equal pairs."""
    mirror = np.array([3, 2, 1, 0, 5, 4])
    flip = np.array([1.0, 1.0, -1.0])
    np.testing.assert_allclose(mech.base[mirror], mech.base * flip, atol=1e-15)
    np.testing.assert_allclose(mech.platform[mirror], mech.platform * flip, atol=1e-15)
    home = pose_to_si(HOME_MM_DEG)
    poses = [home] + [home + pose_to_si([0, dy, 0, 0, 0, 0]) for dy in (-150.0, -20.0, 35.5, 200.0)]
    for pose in poses:
        lengths = leg_lengths(mech, pose)
        np.testing.assert_allclose(lengths[mirror], lengths, rtol=0, atol=1e-13)
    # and the check has teeth: a sideways (z) shift breaks the symmetry by millimetres
    shifted = leg_lengths(mech, home + pose_to_si([0, 0, 20.0, 0, 0, 0]))
    assert np.abs(shifted[mirror] - shifted).max() > 1e-3


def test_leg_lengths_match_hand_built_geometry(mech, rng):
    poses = random_poses(rng, 50)
    lengths = leg_lengths(mech, poses)
    rot = Rotation.from_euler("xyz", poses[:, 3:]).as_matrix()
    for pose, r, ls in zip(poses, rot, lengths):
        np.testing.assert_allclose(ls, lengths_from_frame(mech, pose[:3], r), rtol=0, atol=1e-15)


def test_forward_kinematics_inverts_leg_lengths(mech, rng):
    poses = random_poses(rng, 1000)
    lengths = leg_lengths(mech, poses)
    fk = forward_kinematics(mech, lengths)
    assert fk.pose.shape == poses.shape
    assert fk.converged.all()
    assert fk.iterations <= 8                      # Newton: quadratic convergence
    assert fk.residual.max() <= 1e-12
    np.testing.assert_allclose(fk.pose[:, :3], poses[:, :3], rtol=0, atol=1e-12)   # 1e-9 mm
    np.testing.assert_allclose(fk.pose[:, 3:], poses[:, 3:], rtol=0, atol=1e-12)   # rad
    # a guess at the answer converges at once
    again = forward_kinematics(mech, lengths[:10], guess=poses[:10])
    assert again.converged.all() and again.iterations <= 1


@pytest.mark.parametrize("euler", EULER_SEQUENCES)
def test_forward_kinematics_in_every_convention_and_at_its_gimbal_lock(mech, rng, euler):
    """In each of the 24 conventions: random poses come back (rotation and angles), and so do
    level poses from a level guess, where a proper convention (ZXZ, xyx, ...) is at its gimbal
    lock: Newton's method on the Euler angles met a singular Jacobian there, even for a pure
    translation. At the lock the angles are split as the guess splits them; the rotation (what
    the lengths fix) is checked against scipy's."""
    import dataclasses

    machine = dataclasses.replace(mech, euler=euler)
    proper = euler[0].lower() == euler[2].lower()
    poses = random_poses(rng, 200)
    if proper:      # away from the lock: beta in [3, 10] deg
        poses[:, 4] = np.radians(rng.uniform(3.0, 10.0, len(poses)))
    fk = forward_kinematics(machine, leg_lengths(machine, poses), guess=poses + 0.02)
    assert fk.converged.all() and fk.residual.max() <= 1e-12
    np.testing.assert_allclose(fk.pose, poses, rtol=0, atol=1e-11)
    home = pose_to_si(np.asarray(HOME_MM_DEG))
    level = np.repeat(home[None], 6, axis=0)
    level[:, :3] += rng.uniform(-0.05, 0.05, (6, 3))
    level[3:, 3] += np.radians([1.0, -2.0, 3.0])      # a turn about the first axis
    fk = forward_kinematics(machine, leg_lengths(machine, level), guess=home)
    assert fk.converged.all() and fk.residual.max() <= 1e-12
    np.testing.assert_allclose(fk.pose[:, :3], level[:, :3], rtol=0, atol=1e-12)
    expected = Rotation.from_euler(euler, level[:, 3:]).as_matrix()
    np.testing.assert_allclose(Rotation.from_euler(euler, fk.pose[:, 3:]).as_matrix(), expected,
                               rtol=0, atol=1e-12)
    if not proper:
        np.testing.assert_allclose(fk.pose[:, 3:], level[:, 3:], rtol=0, atol=1e-12)


def test_jacobian_maps_twist_to_leg_rates(mech, rng):
    """l' = J (v, w): finite differences of the leg lengths along p + v h, exp([w] h) R."""
    poses = random_poses(rng, 40)
    twists = rng.normal(size=(40, 6)) * np.array([0.1, 0.1, 0.1, 0.2, 0.2, 0.2])
    jac = jacobian(mech, poses)
    assert jac.shape == (40, 6, 6)
    h = 1e-3
    for pose, twist, J in zip(poses, twists, jac):
        r0 = Rotation.from_euler(mech.euler, pose[3:])
        lengths = [lengths_from_frame(mech, pose[:3] + twist[:3] * k * h,
                                      (Rotation.from_rotvec(twist[3:] * k * h) * r0).as_matrix())
                   for k in OFFSETS]
        rates = central_difference(lengths, h, 1)
        np.testing.assert_allclose(J @ twist, rates, rtol=0, atol=1e-9 * np.abs(rates).max())


def test_pose_jacobian_matches_central_differences(mech, rng):
    poses = random_poses(rng, 40)
    jac = pose_jacobian(mech, poses)
    h = 1e-4
    for pose, J in zip(poses, jac):
        fd = np.empty((6, 6))
        for c in range(6):
            step = np.zeros(6)
            step[c] = h
            fd[:, c] = central_difference([leg_lengths(mech, pose + k * step) for k in OFFSETS], h, 1)
        np.testing.assert_allclose(J, fd, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# Leg motion along spline trajectories


@pytest.fixture(scope="module")
def fast_motion(problem):
    """Random fast spline motions (t_f 1-3 s) sampled on finite-difference stencils."""
    rng = np.random.default_rng(106)
    layout = problem.layout
    spline = decode(layout, fast_decision_vectors(layout, rng, 12))
    h = 5e-4
    out = []
    for i in range(len(spline.knots)):
        centres = sample_away_from_knots(rng, spline.knots[i], 10, margin=4 * h)
        out.append(stencil_poses(spline, i, centres, h, order=3))
    return np.concatenate(out), h                                     # (120, 7, 4, 6)


def test_leg_motion_lengths_match_finite_differences(mech, fast_motion):
    """d^k l_i / dt^k (k = 1, 2, 3) against finite differences of |L_i| along the motion."""
    poses, h = fast_motion
    motion = leg_motion(mech, poses[:, 3])
    assert motion.lengths.shape == (len(poses), 4, 6)
    lengths = leg_lengths(mech, poses[:, :, 0])                        # (n, 7, 6)
    np.testing.assert_allclose(motion.lengths[:, 0], lengths[:, 3], rtol=0, atol=1e-15)
    for q, tol in ((1, 1e-9), (2, 1e-8), (3, 1e-6)):
        fd = central_difference(lengths, h, q, axis=1)
        exact = motion.lengths[:, q]
        err = np.abs(fd - exact).max()
        assert err <= tol * np.abs(exact).max(), (q, err, np.abs(exact).max())


def test_leg_motion_orders_are_derivatives_of_each_other(mech, fast_motion):
    """Each order is the time derivative of the one below (finite differences of the exact
    lower order: far less round-off than differencing the length three times)."""
    poses, h = fast_motion
    motion = leg_motion(mech, poses)                                   # (n, 7, 4, 6)
    for q in (1, 2, 3):
        fd = central_difference(motion.lengths[:, :, q - 1], h, 1, axis=1)
        exact = motion.lengths[:, 3, q]
        err = np.abs(fd - exact).max()
        assert err <= 1e-8 * np.abs(exact).max(), (q, err)
        # and the same for the leg vectors L_i^(q)
        fd = central_difference(motion.legs[:, :, q - 1], h, 1, axis=1)
        np.testing.assert_allclose(motion.legs[:, 3, q], fd, rtol=0,
                                   atol=1e-8 * np.abs(motion.legs[:, 3, q]).max())


def test_leg_motion_rotation_and_vectors_are_consistent(mech, fast_motion):
    poses, _ = fast_motion
    derivs = poses[:, 3]
    motion = leg_motion(mech, derivs)
    np.testing.assert_allclose(motion.rotation, rotation_derivatives(derivs[:, :, 3:], mech.euler),
                               atol=1e-15)
    rot = motion.rotation[:, 0]
    legs = derivs[:, 0, None, :3] + np.einsum("nij,kj->nki", rot, mech.platform) - mech.base
    np.testing.assert_allclose(motion.legs[:, 0], legs, atol=1e-15)
    twist = np.concatenate([derivs[:, 1, :3], angular_velocity(motion.rotation)[0]], axis=-1)
    rates = np.einsum("nij,nj->ni", jacobian(mech, derivs[:, 0]), twist)
    np.testing.assert_allclose(motion.lengths[:, 1], rates, rtol=0, atol=1e-12)
