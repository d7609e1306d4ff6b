"""Evidence for the mechanism-safety limits (SPEC "Mechanism safety"), each quantity against an
independent computation written here:

* **Joint angles** against the geometric definition: ``arccos(s_i . a_i)`` at the base and
  ``arccos((R^T s_i) . b_i)`` at the platform, with ``R`` from scipy, on random poses, several
  Euler conventions, and configs that give the neutral axes explicitly.
* **Segment distance** (the numpy function, the numba kernel and ``pair_distances``) against
  brute-force sampling of both segments (a dense parameter grid, then a zooming local search;
  the squared distance is a convex function of the two parameters, so this finds the global
  minimum): random, parallel, collinear (overlapping and apart), crossing, touching and
  degenerate (very short) segments, at three scales.
* **Condition number** against numpy's SVD of the scaled Jacobian built by central finite
  differences of the inverse kinematics with respect to a twist applied at the joint centroid
  ``c`` (angular part scaled by ``L_c``).
* **Known cases**: the classic symmetric 6-6 Gough platform turned 90 degrees about its normal
  is singular (Fichter 1986): the condition number and the static forces blow up there and are
  finite next to it; two legs placed to cross give a negative clearance.
* **check refusals**: a limit that the task's own ends (or its straight path) cannot meet is
  refused with exit status 2 and one line that names the joint, leg or pair and the amount.
* **A binding cone**: a front planned with the platform cone just above what the goal needs is
  non-empty, every member is certified, and a fine independent check (2 kHz plus every knot)
  finds every platform joint within the cone.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from scipy.interpolate import BSpline
from scipy.spatial.transform import Rotation

from hexaplan import kernels
from hexaplan.cli import main
from hexaplan.config import parse_config, shipped_config_text
from hexaplan.constraints import LegClearance
from hexaplan.constraints.base import Constraint
from hexaplan.constraints.clearance import pair_distances, segment_distance
from hexaplan.constraints.conditioning import condition_numbers
from hexaplan.constraints.joint_angles import joint_angles
from hexaplan.dynamics import static_forces
from hexaplan.kinematics import leg_lengths, leg_motion
from hexaplan.mechanism import build_mechanism
from hexaplan.profile import Profile
from hexaplan.trajectory import Samples
from hexaplan.units import pose_to_si

from tomltext import toml_text

HOME_MM_DEG = [0.0, 1005.07, 0.0, 0.0, 0.0, 0.0]
GOAL_MM_DEG = [103.26, 1028.47, -6.18, 4.36, -2.58, 3.24]


# ---------------------------------------------------------------------------------------------
# helpers: configs as data, written by a small emitter of our own


def shipped(name: str = "pap") -> dict:
    return tomllib.loads(shipped_config_text(name))


def config_of(data: dict, source: str = "test.toml"):
    return parse_config(toml_text(data), source)


def ring(radius_mm: float, angles_deg, y: float = 0.0) -> list[list[float]]:
    a = np.radians(np.asarray(angles_deg, dtype=float))
    return [[float(radius_mm * np.cos(t)), y, float(radius_mm * np.sin(t))] for t in a]


def gough_data(height_mm: float = 1000.0) -> dict:
    """The classic symmetric 6-6 Gough platform: base joints in pairs 20 degrees apart on a
    1 m circle, platform joints in pairs 20 degrees apart on a 0.6 m circle turned 60 degrees,
    each leg from a base joint to the nearest platform joint of a neighbouring pair; both
    joint sets in their frame's plane (y = 0). The simulator's masses and limits, without the
    safety limits (they would refuse the poses studied here)."""
    d = shipped("simulator")
    d["mechanism"]["name"] = "symmetric 6-6 Gough platform"
    d["mechanism"]["leg_diameter"] = 100.0
    d["mechanism"]["base_joints"] = ring(1000.0, [-10, 10, 110, 130, 230, 250])
    d["mechanism"]["platform_joints"] = ring(600.0, [-50, 50, 70, 170, 190, 290])
    for key in ("home", "start"):
        d["task"][key] = [0.0, height_mm, 0.0, 0.0, 0.0, 0.0]
    d["task"]["goal"] = [0.0, height_mm + 50.0, 0.0, 0.0, 5.0, 0.0]
    for key in ("leg_length", "base_joint_angle", "platform_joint_angle", "leg_clearance",
                "condition_number"):
        d["limits"].pop(key, None)
    return d


def static_profile(mech, poses) -> Profile:
    """A one-motion profile of poses at rest (SI), through the package's kinematics."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    n = len(poses)
    derivs = np.zeros((1, n, 4, 6))
    derivs[0, :, 0] = poses
    lm = leg_motion(mech, derivs)
    return Profile(samples=Samples(t=np.zeros((1, n)), span=np.zeros((1, n), int),
                                   weights=np.zeros((1, n)), valid=np.ones((1, n), bool)),
                   pose=derivs, lengths=lm.lengths, force=static_forces(mech, poses)[None],
                   legs=lm.legs[:, :, 0], rotation=lm.rotation[:, :, 0])


def random_poses(rng, n, centre=HOME_MM_DEG, dpos=80.0, dang=8.0, mid_angle=0.0):
    """Poses (SI) within +-dpos mm and +-dang deg of ``centre`` (the middle Euler angle
    offset by ``mid_angle`` degrees, away from a proper-Euler gimbal lock)."""
    delta = rng.uniform(-1.0, 1.0, (n, 6)) * np.array([dpos] * 3 + [dang] * 3)
    delta[:, 4] += mid_angle
    return pose_to_si(np.asarray(centre) + delta)


# ---------------------------------------------------------------------------------------------
# joint angles


def geometric_joint_angles(base_mm, platform_mm, euler, poses, base_axes=None, platform_axes=None,
                           home=HOME_MM_DEG):
    """Base and platform joint angles (rad) from the definition, with scipy's rotations."""
    A, B = np.asarray(base_mm) / 1000.0, np.asarray(platform_mm) / 1000.0
    home = pose_to_si(home)
    R0 = Rotation.from_euler(euler, home[3:]).as_matrix()
    L0 = home[:3] + B @ R0.T - A
    s0 = L0 / np.linalg.norm(L0, axis=1, keepdims=True)

    def unit(v):
        v = np.asarray(v, dtype=float)
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    a = s0 if base_axes is None else unit(base_axes)
    b = s0 @ R0 if platform_axes is None else unit(platform_axes)     # R0^T s0, row-wise
    base_out, plat_out = [], []
    for pose in poses:
        R = Rotation.from_euler(euler, pose[3:]).as_matrix()
        L = pose[:3] + B @ R.T - A
        s = L / np.linalg.norm(L, axis=1, keepdims=True)
        base_out.append(np.arccos(np.clip(np.sum(s * a, axis=1), -1, 1)))
        local = s @ R                                                 # rows R^T s_i
        plat_out.append(np.arccos(np.clip(np.sum(local * b, axis=1), -1, 1)))
    return np.array(base_out), np.array(plat_out)


@pytest.mark.parametrize("euler, mid", [("xyz", 0.0), ("ZYX", 0.0), ("zxz", 20.0), ("YXZ", 0.0)])
@pytest.mark.parametrize("explicit_axes", [False, True])
def test_joint_angles_match_geometry(euler, mid, explicit_axes):
    rng = np.random.default_rng(11)
    d = shipped("pap")
    d["mechanism"]["euler"] = euler
    base_axes = platform_axes = None
    if explicit_axes:
        # tilted, not unit length (the mechanism normalises them)
        base_axes = (np.array([0.0, 1.0, 0.0]) + rng.uniform(-0.4, 0.4, (6, 3))) * 2.5
        platform_axes = (np.array([0.0, 1.0, 0.0]) + rng.uniform(-0.4, 0.4, (6, 3))) * 0.7
        d["mechanism"]["base_joint_axes"] = base_axes.tolist()
        d["mechanism"]["platform_joint_axes"] = platform_axes.tolist()
    mech = build_mechanism(config_of(d))
    poses = random_poses(rng, 60, mid_angle=mid)
    prof = static_profile(mech, poses)
    want_base, want_plat = geometric_joint_angles(d["mechanism"]["base_joints"],
                                                  d["mechanism"]["platform_joints"], euler, poses,
                                                  base_axes, platform_axes)
    np.testing.assert_allclose(joint_angles(prof, mech, "base")[0], want_base, rtol=0, atol=2e-8)
    np.testing.assert_allclose(joint_angles(prof, mech, "platform")[0], want_plat, rtol=0, atol=2e-8)
    if not explicit_axes:
        # the neutral axes are the legs at home: zero angles there
        home = static_profile(mech, pose_to_si(HOME_MM_DEG))
        assert joint_angles(home, mech, "base").max() < 1e-7
        assert joint_angles(home, mech, "platform").max() < 1e-7


def test_joint_angles_of_rotations_about_a_platform_joint():
    """Analytic cases on the default machine: turning the platform about a line through B_1
    leaves leg 1 where it is (base angle 0); about leg 1's own axis its platform angle stays 0,
    about an axis normal to the leg the platform angle of leg 1 is the rotation angle."""
    mech = build_mechanism(config_of(shipped("pap")))
    home = pose_to_si(HOME_MM_DEG)
    R0 = Rotation.from_euler("xyz", home[3:])
    B1 = home[:3] + R0.apply(np.array(mech.platform[0]))
    s1 = B1 - mech.base[0]
    s1 /= np.linalg.norm(s1)
    normal = np.cross(s1, [1.0, 0.0, 0.0])
    normal /= np.linalg.norm(normal)
    for axis, theta, want in ((s1, 12.0, 0.0), (normal, 9.0, 9.0), (-normal, 4.5, 4.5)):
        R = Rotation.from_rotvec(np.radians(theta) * axis) * R0
        p = B1 - R.apply(np.array(mech.platform[0]))                 # B_1 stays where it is
        prof = static_profile(mech, np.concatenate([p, R.as_euler("xyz")]))
        assert joint_angles(prof, mech, "base")[0, 0, 0] < 1e-7
        assert np.degrees(joint_angles(prof, mech, "platform")[0, 0, 0]) == pytest.approx(want, abs=1e-6)
        # the other legs move: their platform joints turn with the platform
        assert joint_angles(prof, mech, "base")[0, 0, 1:].max() > np.radians(0.5)


# ---------------------------------------------------------------------------------------------
# segment distance


def brute_distance(p1, q1, p2, q2, grid: int = 121, rounds: int = 40) -> float:
    """Smallest |(p1 + s d1) - (p2 + t d2)| over s, t in [0, 1]: a dense grid, then a window
    around the best point that shrinks by 3 each round (the squared distance is convex in
    (s, t), so the zoom cannot lose the minimum)."""
    p1, q1, p2, q2 = (np.asarray(v, dtype=float) for v in (p1, q1, p2, q2))
    d1, d2 = q1 - p1, q2 - p2

    def dist(s, t):
        gap = p1 + s[:, None, None] * d1 - (p2 + t[None, :, None] * d2)
        return np.sqrt((gap**2).sum(-1))

    lo_s, hi_s, lo_t, hi_t = 0.0, 1.0, 0.0, 1.0
    best = np.inf
    n = grid
    for _ in range(rounds):
        s, t = np.linspace(lo_s, hi_s, n), np.linspace(lo_t, hi_t, n)
        D = dist(s, t)
        i, j = np.unravel_index(np.argmin(D), D.shape)
        best = min(best, float(D[i, j]))
        ws, wt = (hi_s - lo_s) / 3.0, (hi_t - lo_t) / 3.0
        lo_s, hi_s = max(0.0, s[i] - ws), min(1.0, s[i] + ws)
        lo_t, hi_t = max(0.0, t[j] - wt), min(1.0, t[j] + wt)
        n = 21
    return best


def special_segments(scale: float) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float | None]]:
    """(name, p1, q1, p2, q2, exact distance or None) at a length scale (m)."""
    u = np.array([1.0, 0.3, -0.2])
    u /= np.linalg.norm(u)
    n = np.cross(u, [0.0, 0.0, 1.0])
    n /= np.linalg.norm(n)
    o = np.array([0.3, -0.1, 0.7]) * scale
    L = scale
    cases = [
        ("parallel, overlapping", o, o + L * u, o + 0.2 * L * n + 0.3 * L * u,
         o + 0.2 * L * n + 1.6 * L * u, 0.2 * L),
        ("parallel, apart along the axis", o, o + L * u, o + 0.1 * L * n + 1.5 * L * u,
         o + 0.1 * L * n + 2.5 * L * u, L * np.hypot(0.1, 0.5)),
        ("antiparallel", o, o + L * u, o + 0.3 * L * n + 0.8 * L * u, o + 0.3 * L * n - 0.4 * L * u,
         0.3 * L),
        ("collinear, overlapping", o, o + L * u, o + 0.5 * L * u, o + 2.0 * L * u, 0.0),
        ("collinear, apart", o, o + L * u, o + 1.25 * L * u, o + 2.0 * L * u, 0.25 * L),
        ("crossing", o - L * u, o + L * u, o - L * n, o + 0.5 * L * n, 0.0),
        ("T: an end on the other's interior", o - L * u, o + L * u, o + 0.4 * L * u,
         o + 0.4 * L * u + L * n, 0.0),
        ("skew, closest points inside", o, o + L * u, o + 0.5 * L * u + 0.2 * L * np.cross(u, n)
         - 0.5 * L * n, o + 0.5 * L * u + 0.2 * L * np.cross(u, n) + 0.5 * L * n, 0.2 * L),
        ("first very short", o, o + 1e-9 * L * u, o + 0.3 * L * n - 0.5 * L * u,
         o + 0.3 * L * n + 0.5 * L * u, 0.3 * L),
        ("second very short", o - L * u, o + L * u, o + 0.4 * L * n + 0.2 * L * u,
         o + 0.4 * L * n + 0.2 * L * u + 1e-9 * L * n, 0.4 * L),
        ("both points", o, o.copy(), o + 0.6 * L * n, o + 0.6 * L * n, 0.6 * L),
        ("short, beyond the other's end", o, o + L * u, o + 1.3 * L * u + 1e-10 * L * n,
         o + 1.3 * L * u + 2e-10 * L * n, None),
    ]
    return cases


def random_segments(rng, n, scale):
    return [tuple(rng.normal(size=3) * scale for _ in range(4)) for _ in range(n)]


def kernel_distances(pairs) -> np.ndarray:
    """The numba kernel on independent pairs: segment k is base[2k] -> ends[0, 2k] and base[2k+1]
    -> ends[0, 2k+1]."""
    base = np.array([seg for p1, q1, p2, q2 in pairs for seg in (p1, p2)])
    ends = np.array([[seg for p1, q1, p2, q2 in pairs for seg in (q1, q2)]])
    i = np.arange(0, 2 * len(pairs), 2)
    return kernels.segment_distances(base, ends, i, i + 1)[0]


@pytest.mark.parametrize("scale", [0.05, 1.0, 10.0])
def test_segment_distance_special_cases(scale):
    cases = special_segments(scale)
    pairs = [c[1:5] for c in cases]
    numpy_d = np.array([float(segment_distance(*map(np.asarray, p))) for p in pairs])
    kernel_d = kernel_distances(pairs)
    for (name, p1, q1, p2, q2, exact), dn, dk in zip(cases, numpy_d, kernel_d):
        brute = brute_distance(p1, q1, p2, q2)
        want = brute if exact is None else exact
        if exact is not None:
            assert brute == pytest.approx(exact, rel=1e-9, abs=1e-12 * scale), name
        tol = 1e-9 * scale
        assert abs(dn - want) <= tol, (name, dn, want)
        assert abs(dk - want) <= tol, (name, dk, want)
        # symmetric in the two segments and in the direction of each
        assert float(segment_distance(q2, p2, q1, p1)) == pytest.approx(dn, rel=1e-9, abs=tol), name


@pytest.mark.parametrize("numba", [False, True], ids=["numpy", "numba"])
def test_segment_distance_nearly_parallel_in_either_order(numba):
    u = np.array([1.0, 0.3, -0.2])
    u /= np.linalg.norm(u)
    n = np.cross(u, [0.0, 0.0, 1.0])
    n /= np.linalg.norm(n)
    o = np.array([0.3, -0.1, 0.7])
    L = 10.0
    p1, q1 = o, o + L * u
    p2, q2 = o + 0.5 * n, o + 0.5 * n + L * (u + 1e-9 * n)   # diverging: 0.5 m at p1, more at q1
    want = brute_distance(p1, q1, p2, q2)
    assert want == pytest.approx(0.5, rel=1e-12)
    for pair in ((p1, q1, p2, q2), (q2, p2, q1, p1), (q1, p1, p2, q2), (p2, q2, q1, p1)):
        got = kernel_distances([pair])[0] if numba else float(segment_distance(*pair))
        assert got == pytest.approx(want, rel=1e-9), pair


@pytest.mark.parametrize("scale", [0.05, 1.0, 10.0])
def test_segment_distance_random_against_brute_force(scale):
    rng = np.random.default_rng(int(scale * 1000) + 5)
    pairs = random_segments(rng, 150, scale)
    # and pairs that nearly touch: a second segment through a point of the first, moved a little
    for _ in range(50):
        p1, q1 = rng.normal(size=3) * scale, rng.normal(size=3) * scale
        point = p1 + rng.uniform(0, 1) * (q1 - p1) + rng.normal(size=3) * 1e-3 * scale
        direction = rng.normal(size=3) * scale
        a = rng.uniform(0.05, 0.95)
        pairs.append((p1, q1, point - a * direction, point + (1 - a) * direction))
    P = np.array(pairs)                                                # (n, 4, 3)
    numpy_d = segment_distance(P[:, 0], P[:, 1], P[:, 2], P[:, 3])     # batched call
    kernel_d = kernel_distances(pairs)
    brute = np.array([brute_distance(*p) for p in pairs])
    np.testing.assert_allclose(numpy_d, brute, rtol=1e-9, atol=1e-10 * scale)
    np.testing.assert_allclose(kernel_d, brute, rtol=1e-9, atol=1e-10 * scale)
    # the numba kernel's pure-Python twin gives the same numbers
    base = np.array([seg for p1, q1, p2, q2 in pairs[:10] for seg in (p1, p2)])
    ends = np.array([[seg for p1, q1, p2, q2 in pairs[:10] for seg in (q1, q2)]])
    out = np.empty((1, 10))
    i = np.arange(0, 20, 2)
    kernel = kernels._segment_distances
    twin = getattr(kernel, "py_func", None) or getattr(kernel, "py")     # numba's Python original
    twin(base, ends, i, i + 1, out)
    np.testing.assert_allclose(out[0], brute[:10], rtol=1e-9, atol=1e-10 * scale)


@pytest.mark.parametrize("numba", [True, False])
def test_pair_distances_on_a_machine(numba, monkeypatch, mech):
    if not numba:
        monkeypatch.setenv("HEXAPLAN_NO_NUMBA", "1")
    assert kernels.enabled() == numba
    rng = np.random.default_rng(12)
    poses = random_poses(rng, 8, dpos=150.0, dang=12.0)
    prof = static_profile(mech, poses)
    d = pair_distances(prof, mech)[0]                                  # (8, 15)
    i, j = np.triu_indices(6, 1)
    for s, pose in enumerate(poses):
        R = Rotation.from_euler("xyz", pose[3:]).as_matrix()
        B = pose[:3] + mech.platform @ R.T
        want = [brute_distance(mech.base[a], B[a], mech.base[b], B[b]) for a, b in zip(i, j)]
        np.testing.assert_allclose(d[s], want, rtol=1e-9, atol=1e-12)
    # SPEC: the closest legs (1-6, 2-3, 4-5) pass 243 mm apart at the start
    start = static_profile(mech, pose_to_si(HOME_MM_DEG))
    d0 = pair_distances(start, mech)[0, 0]
    k = [list(zip(i, j)).index(p) for p in ((0, 5), (1, 2), (3, 4))]
    assert d0.min() == pytest.approx(d0[k].min())
    np.testing.assert_allclose(d0[k] * 1000, 243.0, atol=0.5)


# ---------------------------------------------------------------------------------------------
# condition number


def fd_scaled_jacobian(mech, pose, euler, h=1e-6):
    """Leg-length rates per unit twist (v, w_hat) at the joint centroid c, w = w_hat / L_c, by
    central differences: the perturbed pose keeps the point c moving with v and turns the
    platform by exp(w h) (so p(h) = p + R c + v h - exp(w h) R c)."""
    B = mech.platform
    c = B.mean(axis=0)
    Lc = mech.characteristic_length
    R = Rotation.from_euler(euler, pose[3:])
    rc = R.apply(np.array(c))
    cols = []
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1.0
        v, w = e[:3], e[3:] / Lc
        moved = []
        for step in (h, -h):
            Rn = Rotation.from_rotvec(w * step) * R
            p = pose[:3] + rc + v * step - Rn.apply(c)
            moved.append(np.concatenate([p, Rn.as_euler(euler)]))
        cols.append((leg_lengths(mech, moved[0]) - leg_lengths(mech, moved[1])) / (2 * h))
    return np.array(cols).T                                            # (6 legs, 6 twist)


@pytest.mark.parametrize("name, euler, lc", [("pap", "xyz", None), ("pap", "ZYX", 350.0),
                                             ("simulator", "xyz", None), ("precision", "yxz", None),
                                             ("precision", "xyz", 80.0)])
def test_condition_number_matches_finite_difference_jacobian(name, euler, lc):
    d = shipped(name)
    d["mechanism"]["euler"] = euler
    if lc is not None:
        d["mechanism"]["characteristic_length"] = lc
    config = config_of(d)
    mech = build_mechanism(config)
    # independent c and L_c from the config's joints
    B = np.asarray(d["mechanism"]["platform_joints"]) / 1000.0
    c = B.mean(axis=0)
    want_lc = np.sqrt(np.mean(np.sum((B - c) ** 2, axis=1))) if lc is None else lc / 1000.0
    assert mech.characteristic_length == pytest.approx(want_lc, rel=1e-12)
    np.testing.assert_allclose(mech.joint_centroid, c, atol=1e-15)
    home = d["task"]["home"]
    size = np.ptp(np.asarray(d["mechanism"]["base_joints"]), axis=0).max()
    rng = np.random.default_rng(13)
    poses = random_poses(rng, 12, centre=home, dpos=0.04 * size, dang=8.0)
    prof = static_profile(mech, poses)
    got = condition_numbers(prof, mech)[0]
    for pose, kappa in zip(poses, got):
        J = fd_scaled_jacobian(mech, pose, euler)
        sv = np.linalg.svd(J, compute_uv=False)
        assert kappa == pytest.approx(sv[0] / sv[-1], rel=1e-6)


def test_condition_number_at_the_paper_ends(config, mech):
    """SPEC: about 2.09 at the start and 2.30 at the goal (c = (0, -233.7, 0) mm, L_c 700.4 mm)."""
    np.testing.assert_allclose(mech.joint_centroid * 1000, [0.0, -233.7, 0.0], atol=1e-9)
    assert mech.characteristic_length * 1000 == pytest.approx(700.4, abs=0.05)
    ends = static_profile(mech, pose_to_si([HOME_MM_DEG, GOAL_MM_DEG]))
    kappa = condition_numbers(ends, mech)[0]
    for pose, k in zip(pose_to_si([HOME_MM_DEG, GOAL_MM_DEG]), kappa):
        sv = np.linalg.svd(fd_scaled_jacobian(mech, pose, "xyz"), compute_uv=False)
        assert k == pytest.approx(sv[0] / sv[-1], rel=1e-6)
    np.testing.assert_allclose(kappa, [2.09, 2.30], atol=0.006)


# ---------------------------------------------------------------------------------------------
# known cases


@pytest.mark.filterwarnings("ignore:Gimbal lock")      # beta = 90 deg is the "xyz" gimbal lock
def test_gough_platform_turned_90_degrees_is_singular():
    """Fichter's singularity: the symmetric 6-6 platform turned 90 degrees about its normal (the
    vertical Y axis, the Euler angle beta) is singular at any height. The condition number and
    the static forces are infinite (or huge) there and finite a few degrees away."""
    d = gough_data()
    mech = build_mechanism(config_of(d))
    for height in (700.0, 1000.0, 1600.0):
        singular = pose_to_si([0.0, height, 0.0, 0.0, 90.0, 0.0])
        near = pose_to_si([[0.0, height, 0.0, 0.0, b, 0.0] for b in (80.0, 100.0, 0.0)])
        prof = static_profile(mech, np.vstack([singular, near]))
        kappa = condition_numbers(prof, mech)[0]
        tau = static_forces(mech, np.vstack([singular, near]))
        assert not np.isfinite(kappa[0]) or kappa[0] > 1e6, (height, kappa)
        assert np.all(np.isfinite(kappa[1:])) and kappa[1:].max() < 100, (height, kappa)
        assert (~np.isfinite(tau[0])).any() or np.abs(tau[0]).max() > 1e3 * np.abs(tau[3]).max()
        assert np.all(np.isfinite(tau[1:]))
        # the independent finite-difference Jacobian agrees that the pose is singular
        sv = np.linalg.svd(fd_scaled_jacobian(mech, singular, "xyz"), compute_uv=False)
        assert sv[-1] < 1e-7 * sv[0]


def crossing_data() -> dict:
    """The Gough platform with the platform joints of legs 1 and 2 swapped: the two legs are
    mirror images of each other in the plane z = 0 and cross there."""
    d = gough_data()
    d["limits"]["leg_clearance"] = 20.0
    b = d["mechanism"]["platform_joints"]
    b[0], b[1] = b[1], b[0]
    return d


def test_crossing_legs_have_negative_clearance():
    d = crossing_data()
    mech = build_mechanism(config_of(d))
    con = LegClearance(20.0, mech)
    home = pose_to_si(d["task"]["home"])
    prof = static_profile(mech, home)
    values = con.values(prof)[0, 0]                       # mm
    ratio = con.ratio(prof)[0, 0]
    labels = con.component_labels()
    k = labels.index("legs 1-2")
    assert values[k] == pytest.approx(-100.0, abs=1e-6)     # axes meet: minus the diameter
    assert ratio[k] > 1e6 or not np.isfinite(ratio[k])
    # the other pairs are clear, as on the unswapped machine
    others = np.delete(np.arange(15), k)
    assert values[others].min() > 20.0
    assert np.abs(ratio[others]).max() < 1.0
    plain = build_mechanism(config_of(gough_data()))
    assert LegClearance(20.0, plain).values(static_profile(plain, home))[0, 0].min() > 20.0


# ---------------------------------------------------------------------------------------------
# check refusals


def run_check(tmp_path, data, capsys):
    path = tmp_path / "machine.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    before = sorted(p.name for p in tmp_path.iterdir())
    rc = main(["check", "--config", str(path)])
    out, err = capsys.readouterr()
    assert sorted(p.name for p in tmp_path.iterdir()) == before       # nothing written
    return rc, out, err


def assert_refused(rc, out, err, *parts):
    assert rc == 2, (out, err)
    assert out == ""                                     # no partial output
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hexaplan: error: machine.toml: "), err
    assert "Traceback" not in err
    for part in parts:
        assert part in lines[0], (part, lines[0])


def goal_platform_need_deg(d) -> tuple[int, float]:
    """(leg, angle in degrees) of the largest platform joint angle at the goal, from geometry."""
    _, plat = geometric_joint_angles(d["mechanism"]["base_joints"], d["mechanism"]["platform_joints"],
                                     d["mechanism"]["euler"], pose_to_si([d["task"]["goal"]]),
                                     home=d["task"]["home"])
    leg = int(np.argmax(plat[0]))
    return leg, float(np.degrees(plat[0, leg]))


def test_check_accepts_the_default(tmp_path, capsys):
    rc, out, err = run_check(tmp_path, shipped("pap"), capsys)
    assert rc == 0 and "task OK" in out and err == ""


def test_check_refuses_a_platform_cone_the_goal_exceeds(tmp_path, capsys):
    d = shipped("pap")
    leg, need = goal_platform_need_deg(d)
    assert leg == 2 and need == pytest.approx(11.09, abs=0.01)           # SPEC: 11.1 deg, leg 3
    d["limits"]["platform_joint_angle"] = 10.5
    assert_refused(*run_check(tmp_path, d, capsys), "task.goal", "platform joint angle",
                   f"leg {leg + 1}", f"{need:.4g} deg", "the limit is 10.5 deg",
                   f"utilisation {need / 10.5:.3f}")


def test_check_refuses_a_base_cone_the_goal_exceeds(tmp_path, capsys):
    """SPEC: the path needs 7.1 degrees at a base joint; it peaks at the goal, leg 5."""
    d = shipped("pap")
    base, _ = geometric_joint_angles(d["mechanism"]["base_joints"], d["mechanism"]["platform_joints"],
                                     "xyz", pose_to_si([d["task"]["goal"]]))
    need = float(np.degrees(base[0].max()))
    assert int(np.argmax(base[0])) == 4 and need == pytest.approx(7.10, abs=0.01)
    d["limits"]["base_joint_angle"] = 7.0
    assert_refused(*run_check(tmp_path, d, capsys), "task.goal", "base joint angle", "leg 5",
                   f"{need:.4g} deg", "the limit is 7 deg")


def test_check_refuses_a_leg_length_range_without_the_goal(tmp_path, capsys):
    d = shipped("pap")
    d["limits"]["leg_length"] = [1250.0, 1400.0]                  # goal leg 4 is 1445.92 mm
    assert_refused(*run_check(tmp_path, d, capsys), "task.goal", "leg length", "leg 4", "1446 mm",
                   "[1250, 1400] mm")



def test_a_leg_length_just_past_its_limit_reads_past_it(tmp_path, capsys):
    """A goal 0.2 mm beyond the range read "leg length of leg 6 is 4000 mm; the limit is
    [2900, 4000] mm" (a trial's 6-3 machine), and one 0.2 mm inside it "leg length 4000 mm
    (leg 6, 100.0%)" in check's peaks: each value now shows the digits that put it on its
    side of the limit."""
    d = shipped("pap")
    mech = build_mechanism(config_of(d))
    short = float(leg_lengths(mech, pose_to_si(d["task"]["start"])).min() * 1000)   # 1312.73
    assert f"{short:.4g}" == "1313"
    d["limits"]["leg_length"] = [1313.0, 1500.0]
    assert_refused(*run_check(tmp_path, d, capsys), "task.start", "leg length of leg 5 is "
                   f"{short:.5g} mm; the limit is [1313, 1500] mm")
    need = float(leg_lengths(mech, pose_to_si(d["task"]["goal"])).max() * 1000)     # 1445.92
    d["limits"]["leg_length"] = [1100.0, 1445.96]
    rc, out, err = run_check(tmp_path, d, capsys)
    assert rc == 0, err
    peaks = next(line for line in out.splitlines() if line.startswith("straight path peaks"))
    assert f"leg length {need:.5g} mm (leg 4, 99.9" in peaks, peaks

def test_check_refuses_a_condition_number_below_the_goals(tmp_path, capsys):
    d = shipped("pap")
    d["limits"]["condition_number"] = 2.2                         # start 2.09, goal 2.30
    assert_refused(*run_check(tmp_path, d, capsys), "task.goal", "condition number", "2.298",
                   "2.2")


def test_check_refuses_a_clearance_above_the_closest_pairs(tmp_path, capsys):
    d = shipped("pap")
    d["limits"]["leg_clearance"] = 200.0                          # closest pair: 243 - 120 mm
    mech = build_mechanism(config_of(d))
    gap = (pair_distances(static_profile(mech, pose_to_si(HOME_MM_DEG)), mech)[0, 0].min()
           - 0.120) * 1000
    assert_refused(*run_check(tmp_path, d, capsys), "task.start", "leg clearance", "legs 1-6",
                   f"{gap:.4g} mm", "at least 200 mm")


def test_check_refuses_crossing_legs(tmp_path, capsys):
    assert_refused(*run_check(tmp_path, crossing_data(), capsys), "leg clearance", "legs 1-2",
                   "-100 mm")


@pytest.mark.parametrize("edit", ["payload", "force_limit"])
def test_check_refuses_a_static_force_above_the_limit(tmp_path, capsys, edit):
    d = shipped("pap")
    if edit == "payload":
        d["mechanism"]["payload"] = {"mass": 3000.0, "center_of_mass": [0.0, 300.0, 0.0],
                                     "inertia": [500.0, 500.0, 500.0]}
        label = "task.start"
    else:
        d["limits"]["force"] = 1830.0                             # home needs ~1824 N, goal more
        label = "task.goal"
    mech = build_mechanism(config_of(d))
    pose = d["task"]["start"] if label == "task.start" else d["task"]["goal"]
    tau = np.abs(static_forces(mech, pose_to_si(pose)))
    k = int(np.argmax(tau))
    assert_refused(*run_check(tmp_path, d, capsys), label, "static force", f"actuator {k + 1}",
                   f"{tau[k]:.6g} N", f"{d['limits']['force']:g} N")


def test_check_refuses_a_goal_in_another_assembly_mode(tmp_path, capsys):
    """The goal mirrored below the base (y negated); the limits that would refuse it earlier
    (stroke, cones, clearance, conditioning) are lifted, so the assembly mode is what is left."""
    d = shipped("pap")
    d["task"]["goal"][1] = -d["task"]["goal"][1]
    d["limits"]["stroke"] = 5000.0
    for key in ("base_joint_angle", "platform_joint_angle", "leg_clearance", "condition_number"):
        d["limits"].pop(key)
    assert_refused(*run_check(tmp_path, d, capsys), "task.goal is in another assembly mode",
                   "platform joint", "crosses the plane of the base joints")


def test_a_goal_with_the_start_s_leg_lengths_is_named_for_what_it_is(tmp_path, capsys):
    """Leg lengths equal to the start's do not make the goal the start: the start's platform
    joints mirrored through the base's plane (the same lengths) is another assembly mode, and the
    start's pose turned by 360 degrees is the same pose, which no hexapod reaches by turning."""
    d = shipped("pap")
    offset = d["mechanism"]["platform_joints"][0][1]       # the platform joints' plane in {M}
    d["task"]["goal"] = [0.0, -d["task"]["start"][1] - 2 * offset] + list(d["task"]["start"][2:])
    d["limits"]["stroke"] = 5000.0
    for key in ("base_joint_angle", "platform_joint_angle", "leg_clearance", "condition_number"):
        d["limits"].pop(key)
    mech = build_mechanism(config_of(d))
    assert np.allclose(leg_lengths(mech, pose_to_si(d["task"]["goal"])),
                       leg_lengths(mech, pose_to_si(d["task"]["start"])), atol=1e-12)
    assert_refused(*run_check(tmp_path, d, capsys), "task.goal is in another assembly mode")
    d = shipped("pap")
    d["task"]["goal"] = list(d["task"]["start"])
    d["task"]["goal"][4] += 360.0
    assert_refused(*run_check(tmp_path, d, capsys), "turned by whole revolutions")
    d["task"]["goal"] = list(d["task"]["start"])
    assert_refused(*run_check(tmp_path, d, capsys), "task.goal equals task.start")


def test_check_refuses_a_start_in_another_assembly_mode_naming_the_start(tmp_path, capsys):
    """Start and goal both mirrored below the base: the start, not the goal, is in another
    mode than the home pose, and the message says so."""
    d = shipped("pap")
    d["task"]["start"] = [0.0, -d["task"]["home"][1], 0.0, 0.0, 0.0, 0.0]
    d["task"]["goal"][1] = -d["task"]["goal"][1]
    d["limits"]["stroke"] = 5000.0
    for key in ("base_joint_angle", "platform_joint_angle", "leg_clearance", "condition_number"):
        d["limits"].pop(key)
    assert_refused(*run_check(tmp_path, d, capsys), "task.start is in another assembly mode",
                   "than the home pose", "platform joint", "the plane of the base joints")


def test_check_refuses_a_straight_path_through_a_singularity(tmp_path, capsys):
    """The Gough platform turned from 0 to 120 degrees about its normal passes Fichter's
    singular pose at 90 degrees: 75 % of the way."""
    d = gough_data()
    d["task"]["goal"] = [0.0, 1000.0, 0.0, 0.0, 120.0, 0.0]
    d["limits"]["stroke"] = 2000.0
    d["limits"]["force"] = 1e6
    assert_refused(*run_check(tmp_path, d, capsys), "singular pose", "75% of the way")


# ---------------------------------------------------------------------------------------------
# a front planned against a binding cone


def fine_platform_angles(mech, euler, spline, rate=500.0):
    """Platform joint angles (deg) of one spline at ``rate`` Hz (ten times the certification's
    grid) and at every knot, the pose evaluated by scipy's BSpline and the angles by the
    geometric definition."""
    knots, ctrl = spline.knots[0], spline.control[0]
    curve = BSpline(knots, ctrl, spline.degree)
    tf = knots[-1]
    t = np.unique(np.concatenate([np.linspace(0.0, tf, int(np.ceil(tf * rate)) + 1), knots]))
    poses = curve(t)
    R = Rotation.from_euler(euler, poses[:, 3:]).as_matrix()           # (n, 3, 3)
    L = poses[:, None, :3] + np.einsum("nab,ib->nia", R, mech.platform) - mech.base
    s = L / np.linalg.norm(L, axis=-1, keepdims=True)
    local = np.einsum("nba,nib->nia", R, s)                              # R^T s_i
    b = mech.platform_axes
    return np.degrees(np.arccos(np.clip((local * b).sum(-1), -1.0, 1.0)))


def test_front_with_a_binding_platform_cone_stays_inside_it(config):
    from dataclasses import replace

    from hexaplan.certify import certify_x
    from hexaplan.optimize.run import plan
    from hexaplan.task import analyse_task
    from hexaplan.trajectory import decode

    mech = build_mechanism(config)
    peak, leg, need = analyse_task(config, mech).path_peaks["platform_joint_angle"]
    _, need_goal = goal_platform_need_deg(shipped("pap"))
    assert need == pytest.approx(need_goal, abs=1e-6)        # the straight path peaks at the goal
    cone = need_goal + 0.05
    narrowed = replace(config, limits=config.limits.replaced(platform_joint_angle=cone))
    result = plan(narrowed.with_optimizer(population=20, generations=3, refine=False), None,
                  workers=1)
    assert len(result.X) > 0
    k = result.problem.names.index("platform_joint_angle")
    assert result.certified[:, k].max() <= 1.0
    assert result.certified[:, k].min() >= need_goal / cone - 1e-9     # it binds
    for x in result.X:
        assert certify_x(result.problem, x).passed
        angles = fine_platform_angles(result.problem.mechanism, "xyz", decode(result.problem.layout, x))
        assert angles.max() <= cone, angles.max()
        assert angles.max() >= need_goal - 1e-6


# ---------------------------------------------------------------------------------------------
# a limit on a rate that the project does not ship, registered as a user would: check knows
# what it demands only through its time floor


class PlatformSpeed(Constraint):
    """``|p'| <= platform_speed`` (mm/s): the speed of the platform's origin. Its time floor:
    the origin travels at least ``|goal - start|``, so no motion is faster than that distance
    over the speed."""

    key, kind, unit, label, per, time_exponent = ("platform_speed", "positive", "mm/s",
                                                  "platform speed", "pose", 1)

    def __init__(self, setting, mechanism):
        super().__init__(setting, mechanism)
        self.limit = float(setting) * 1e-3

    def ratio(self, prof):
        return np.linalg.norm(prof.pose[..., 1, :3], axis=-1)[..., None] / self.limit

    def values(self, prof):
        return np.linalg.norm(prof.pose[..., 1, :3], axis=-1)[..., None] * 1e3

    def rate_bound(self, prof, ib):
        return ib.P[:, 2][:, None] / self.limit          # |d|p'|/dt| <= |p''|

    def time_floor(self, start, goal):
        return float(np.linalg.norm(np.asarray(goal)[:3] - np.asarray(start)[:3])) / self.limit


def _variant(name: str, **attributes):
    """PlatformSpeed with ``attributes`` changed (None deletes a method, leaving the base's)."""
    methods = {k: v for k, v in attributes.items() if v is not None}
    cls = type(name, (PlatformSpeed,), methods)
    for k, v in attributes.items():
        if v is None:
            setattr(cls, k, getattr(Constraint, k))
    return cls


@pytest.mark.parametrize("attributes, message", [
    ({"kind": "angel"}, "its kind 'angel' is not one of positive, range"),
    ({"key": "velocity"}, "its key 'velocity' is already the key of Velocity"),
    ({"key": "platform speed"}, "its key 'platform speed' must be a name"),
    ({"per": "legs"}, "its per 'legs' is not one of leg, pair, pose"),
    ({"rate_bound": None}, "it does not define rate_bound (the certification's proof)"),
    ({"ratio": lambda self, prof: np.zeros(prof.lengths.shape[:2] + (2,))},
     "'platform_speed': ratio gave shape (1, 1, 2) for one pose; it must give (motions, samples, 1)"),
    ({"per": "leg"}, "'platform_speed': ratio gave shape (1, 1, 1) for one pose; it must give "
                     "(motions, samples, 6), one column per leg"),
])
def test_an_own_constraint_that_breaks_the_contract_is_refused_by_name(
        tmp_path, capsys, monkeypatch, attributes, message):
    """A trial's own constraints with a typo in their kind (a KeyError), a ratio of the wrong
    shape (an IndexError), no rate_bound (a NotImplementedError with no message) or a key
    that another constraint has (silently added twice): each is now refused in one line that
    names the class and what is wrong."""
    import hexaplan.constraints

    broken = _variant("BrokenSpeed", **attributes)
    monkeypatch.setattr(hexaplan.constraints, "CONSTRAINT_TYPES",
                        hexaplan.constraints.CONSTRAINT_TYPES + (broken,))
    d = shipped("precision")
    d["limits"]["platform_speed"] = 10.0
    rc, out, err = run_check(tmp_path, d, capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1 and "Traceback" not in err, (out, err)
    assert message in err, err


def test_a_rate_limit_s_time_floor_sets_the_lower_bound_and_refuses_what_it_rules_out(
        tmp_path, capsys, monkeypatch):
    """A platform-speed limit that makes the task impossible passed check ("task OK", lower
    bound 0.91 s) and plan found nothing (a trial's 0.5 mm/s on a 7.8 mm move, at most 8 s).
    Its floor now sets check's lower bound on time, a task the floor rules out is refused in
    one line, and a rate limit without a floor is named as judged only along a motion."""
    import hexaplan.constraints
    from hexaplan.mechanism import build_mechanism
    from hexaplan.task import analyse_task
    from hexaplan.text import sig

    speed = PlatformSpeed
    monkeypatch.setattr(hexaplan.constraints, "CONSTRAINT_TYPES",
                        hexaplan.constraints.CONSTRAINT_TYPES + (speed,))
    d = shipped("precision")
    distance = float(np.linalg.norm(np.subtract(d["task"]["goal"][:3], d["task"]["start"][:3])))
    t_max = d["trajectory"]["time_bounds"][1]
    d["limits"]["platform_speed"] = 2.0 * distance / t_max       # needs half the longest time
    rc, out, err = run_check(tmp_path, d, capsys)
    floor = distance / d["limits"]["platform_speed"]
    assert rc == 0 and "task OK" in out, (out, err)
    assert f"lower bound on time: {sig(floor, 4)} s (the platform speed limit, " in out, out
    assert "; the legs alone need 0.9099 s: leg 6 must travel" in out, out
    report = analyse_task(config_of(d), build_mechanism(config_of(d)))
    assert report.min_time == pytest.approx(floor) and report.min_time_by == "platform_speed"
    assert report.time_floors == {"platform_speed": pytest.approx(floor)}
    d["limits"]["platform_speed"] = 0.5 * distance / t_max       # needs twice the longest time
    assert_refused(*run_check(tmp_path, d, capsys), "trajectory.time_bounds allow at most "
                   f"{t_max:g} s, but the platform speed limit", f"needs at least "
                   f"{sig(2 * t_max, 4)} s for this move")
    # without a floor: named as judged along a planned motion only, the legs' bound stands
    monkeypatch.setattr(speed, "time_floor", lambda self, start, goal: None)
    d["limits"]["platform_speed"] = 2.0 * distance / t_max
    rc, out, err = run_check(tmp_path, d, capsys)
    assert rc == 0 and "lower bound on time: 0.9099 s (leg 6 must travel" in out, out
    assert ("judged along a planned motion only (limits on rates that bound no duration of "
            "their own): platform_speed") in out, out


def test_a_search_stopped_by_an_undefined_ratio_ends_in_one_line_and_a_valid_summary(
        tmp_path, capsys, monkeypatch):
    """A trial: an own constraint whose ratio is NaN along every motion (read as infinitely
    infeasible) left the least-violating candidate at utilisation inf, and writing the summary
    ended in a traceback (JSON has no infinity). Now the plan exits 3 with one line saying the
    ratio is not finite, and summary.json holds null."""
    import json

    import hexaplan.constraints

    undefined = _variant("UndefinedSpeed", ratio=lambda self, prof: np.where(
        np.linalg.norm(prof.pose[..., 1, :3], axis=-1)[..., None] > 0, np.nan, 0.0))
    monkeypatch.setattr(hexaplan.constraints, "CONSTRAINT_TYPES",
                        hexaplan.constraints.CONSTRAINT_TYPES + (undefined,))
    d = shipped("precision")
    d["limits"]["platform_speed"] = 10.0
    path = tmp_path / "machine.toml"
    path.write_text(toml_text(d), encoding="utf-8")
    run = tmp_path / "run"
    rc = main(["plan", "--config", str(path), "--out", str(run), "--population", "8",
               "--generations", "1", "--no-refine", "--quiet", "--no-report"])
    out, err = capsys.readouterr()
    assert rc == 3 and err.count("\n") == 1 and "Traceback" not in err, (out, err)
    assert "exceed platform_speed (its ratio is not finite" in err, err
    miss = json.loads((run / "summary.json").read_text())["nothing_feasible"]
    assert miss == {"constraint": "platform_speed", "stage": "search", "utilisation": None}


def test_the_safety_figure_names_the_pair_of_legs_that_comes_closest(tmp_path):
    """A design review asked which legs come closest: the least clearance was a number alone.
    The record now names the pair at the least clearance of the full-rate motion (checked here
    against every pair's distance, from scipy's rotation, every tenth sample), and the safety
    figure prints it beside the least value."""
    from hexaplan.problem import make_problem
    from hexaplan.report.histories import safety_figure
    from hexaplan.report.records import evaluate_table, evaluate_record
    from hexaplan.trajectory import decode

    config = config_of(shipped())
    problem = make_problem(config)
    lay = problem.layout
    x = np.concatenate([np.linspace(lay.start, lay.goal, lay.n_free + 2)[1:-1].ravel(),
                        np.linspace(0.0, 30.0, lay.n_times + 1)[1:]])
    spline = decode(lay, x[None])
    record = evaluate_record(config, problem, spline, "line", label="line")
    # independently: the pair with the least distance over every sample of the same grid
    t = np.linspace(0.0, 30.0, 3001)
    rows = evaluate_table(problem, spline, t)
    poses = pose_to_si(rows[:, 1:7])
    mech = problem.mechanism
    i, j = np.triu_indices(6, k=1)
    best = (np.inf, None)
    for pose in poses[::10]:
        rot = Rotation.from_euler(mech.euler, pose[3:]).as_matrix()
        b = pose[:3] + mech.platform @ rot.T
        d = [segment_distance(mech.base[a], b[a], mech.base[c], b[c]) for a, c in zip(i, j)]
        k = int(np.argmin(d))
        if d[k] < best[0]:
            best = (d[k], f"legs {i[k] + 1}-{j[k] + 1}")
    assert record.closest_pair == best[1], (record.closest_pair, best)
    fig = safety_figure(record)
    texts = " ".join(t.get_text() for ax in fig.axes for t in ax.texts)
    assert f"({record.closest_pair})" in texts, texts
