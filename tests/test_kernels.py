"""The compiled hot path (hexaplan.kernels) against the numpy formulation it replaces.

The search, the refinement and the certification sample motions through the machine's
compiled ``sample`` (numba: spline -> pose derivatives -> leg motion -> virtual-work forces in
one pass); the numpy path (``HEXAPLAN_NO_NUMBA=1``) computes the same from
:func:`hexaplan.trajectory.evaluate_t`, :mod:`hexaplan.kinematics` and
:mod:`hexaplan.dynamics`, whose derivatives and dynamics the other test files check against
finite differences and independent formulations. Here the two must agree to rounding, on the
paper's machine and on the shipped examples, for random in-bounds motions (the search's
samples) and for dense uniform grids; and the compiled singular values and segment distances
must agree with LAPACK and with a brute-force search.
"""

from __future__ import annotations

import numpy as np
import pytest

from hexaplan import kernels
from hexaplan.config import load_config
from hexaplan.mechanism import build_mechanism
from hexaplan.problem import make_problem
from hexaplan.profile import Profile, sample_profile
from hexaplan.trajectory import Samples, decode, interval_samples, uniform_samples

FIELDS = ("pose", "lengths", "force", "legs", "rotation")


def _numpy_profile(problem, spline, samples, monkeypatch):
    with monkeypatch.context() as mp:
        mp.setenv("HEXAPLAN_NO_NUMBA", "1")
        assert not kernels.enabled()
        return sample_profile(problem.machine, spline, samples)


def _assert_same(fast, slow):
    for name in FIELDS:
        a, b = getattr(fast, name), getattr(slow, name)
        assert a.shape == b.shape, name
        scale = np.maximum(np.abs(b).max(axis=tuple(range(b.ndim - 1)), keepdims=True), 1e-300)
        err = np.abs(a - b) / scale
        assert err.max() <= 1e-9, (name, float(err.max()))


@pytest.mark.parametrize("name", [None, "precision", "simulator"], ids=["pap", "precision", "simulator"])
def test_compiled_profile_equals_the_numpy_path(name, monkeypatch):
    assert kernels.enabled()
    config = load_config(name)
    problem = make_problem(config, build_mechanism(config))
    lay = problem.layout
    rng = np.random.default_rng(7)
    X = lay.lower + rng.random((40, lay.n_var)) * (lay.upper - lay.lower)
    spline = decode(lay, X)
    samples = interval_samples(spline, 9)
    fast = sample_profile(problem.machine, spline, samples)
    _assert_same(fast, _numpy_profile(problem, spline, samples, monkeypatch))
    # and the scores built on them
    ev_fast = problem.score(fast, spline)
    ev_slow = problem.score(_numpy_profile(problem, spline, samples, monkeypatch), spline)
    np.testing.assert_allclose(ev_fast.F, ev_slow.F, rtol=1e-9)
    np.testing.assert_allclose(ev_fast.utilisation, ev_slow.utilisation, rtol=1e-9, atol=1e-12)


def test_a_taken_profile_holds_exactly_the_taken_samples(problem):
    """``Profile.take`` copies each array on first use only; what it gives is the plain
    indexing of every field (and a constraint reads the same from it)."""
    lay = problem.layout
    X = lay.lower + np.random.default_rng(4).random((5, lay.n_var)) * (lay.upper - lay.lower)
    spline = decode(lay, X)
    prof = problem.profile(spline, interval_samples(spline, 9))
    idx = np.array([0, 3, 4, 17, 53])
    sub = prof.take(idx)
    for name in ("pose", "lengths", "force", "legs", "rotation"):
        np.testing.assert_array_equal(getattr(sub, name), getattr(prof, name)[:, idx])
    for name in ("t", "span", "weights", "valid"):
        np.testing.assert_array_equal(getattr(sub.samples, name), getattr(prof.samples, name)[:, idx])
    assert sub.cache == {} and sub.cache is not prof.cache
    s = prof.samples
    copied = Profile(samples=Samples(t=s.t[:, idx], span=s.span[:, idx], weights=s.weights[:, idx],
                                     valid=s.valid[:, idx]),
                     pose=prof.pose[:, idx], lengths=prof.lengths[:, idx], force=prof.force[:, idx],
                     legs=prof.legs[:, idx], rotation=prof.rotation[:, idx])
    for c in problem.constraints:
        np.testing.assert_array_equal(c.ratio(sub), c.ratio(copied))


def test_compiled_profile_on_a_dense_grid(problem, monkeypatch):
    lay = problem.layout
    x = lay.lower + np.random.default_rng(3).random(lay.n_var) * (lay.upper - lay.lower)
    spline = decode(lay, x)
    samples = uniform_samples(spline, 400.0)
    _assert_same(sample_profile(problem.machine, spline, samples),
                 _numpy_profile(problem, spline, samples, monkeypatch))


def test_singular_extremes_agree_with_lapack():
    rng = np.random.default_rng(5)
    # smooth sequences (the warm start's case), unrelated matrices and near-singular ones
    base = rng.normal(size=(6, 6))
    drift = np.cumsum(rng.normal(scale=1e-3, size=(500, 6, 6)), axis=0)
    mats = np.concatenate([base + drift, rng.normal(size=(500, 6, 6)),
                           np.linalg.qr(rng.normal(size=(6, 6)))[0] @ np.diag([1, 1, 1, 1, 1, 1e-6])[None]
                           + 0 * rng.normal(size=(10, 6, 6))])
    got = kernels.singular_extremes(mats)
    sv = np.linalg.svd(mats, compute_uv=False)
    np.testing.assert_allclose(got[:, 0], sv[:, 0], rtol=1e-12)
    np.testing.assert_allclose(got[:, 1], sv[:, -1], rtol=1e-8, atol=1e-14 * sv[:, 0].max())
    bad = mats[:3].copy()
    bad[1, 2, 3] = np.nan
    assert np.all(kernels.singular_extremes(bad)[1] == 0.0)
    np.testing.assert_allclose(kernels.singular_extremes(bad)[2], sv[2, [0, -1]], rtol=1e-12)


def test_segment_distances_agree_with_a_brute_force_search():
    rng = np.random.default_rng(11)
    n = 6
    base = rng.normal(size=(n, 3))
    ends = rng.normal(size=(20, n, 3))
    ends[0, 1] = ends[0, 0] + (base[1] - base[0])            # two parallel segments
    ends[1, 3] = base[3] + 1e-9 * rng.normal(size=3)          # a segment of almost no length
    pi, pj = np.triu_indices(n, 1)
    got = kernels.segment_distances(base, ends, pi, pj)
    u = np.linspace(0.0, 1.0, 401)
    for k in range(len(ends)):
        for m, (i, j) in enumerate(zip(pi, pj)):
            a = base[i] + u[:, None] * (ends[k, i] - base[i])
            b = base[j] + u[:, None] * (ends[k, j] - base[j])
            brute = np.linalg.norm(a[:, None] - b[None], axis=-1).min()
            assert got[k, m] <= brute + 1e-12
            assert got[k, m] >= brute - 1e-2 * np.linalg.norm(ends[k, i] - base[i]) - 1e-12


@pytest.mark.parametrize("name", [None, "precision", "simulator"], ids=["pap", "precision", "simulator"])
def test_compiled_joint_angles_and_conditioning_equal_the_numpy_path(name, monkeypatch):
    """The pose-only safety limits: the compiled joint angles and the compiled scaled-Jacobian
    singular values (built sample by sample) against their numpy formulation, on the same
    profile, including a sample whose leg vectors are not finite."""
    from hexaplan.constraints.conditioning import scaled_singular_values
    from hexaplan.constraints.joint_angles import joint_angles

    config = load_config(name)
    problem = make_problem(config, build_mechanism(config))
    lay = problem.layout
    X = lay.lower + np.random.default_rng(17).random((30, lay.n_var)) * (lay.upper - lay.lower)
    spline = decode(lay, X)
    prof = sample_profile(problem.machine, spline, interval_samples(spline, 9))
    prof.legs[3, 5, 2] = np.nan
    mech = problem.mechanism

    def fresh():                       # the same arrays, nothing cached
        return Profile(samples=prof.samples, pose=prof.pose, lengths=prof.lengths,
                       force=prof.force, legs=prof.legs, rotation=prof.rotation)

    fast = fresh()
    got = {w: joint_angles(fast, mech, w) for w in ("base", "platform")}
    got_sv = scaled_singular_values(fast, mech)
    with monkeypatch.context() as mp:
        mp.setenv("HEXAPLAN_NO_NUMBA", "1")
        slow = fresh()
        want = {w: joint_angles(slow, mech, w) for w in ("base", "platform")}
        want_sv = scaled_singular_values(slow, mech)
    for w in want:
        assert got[w].shape == want[w].shape == prof.lengths[..., 0, :].shape
        np.testing.assert_allclose(got[w], want[w], rtol=0, atol=1e-14, equal_nan=True)
        assert np.isnan(got[w][3, 5]).any()
    ok = np.isfinite(prof.legs).all(axis=(-1, -2))
    np.testing.assert_allclose(got_sv[ok], want_sv[ok], rtol=1e-10)
    assert np.all(got_sv[3, 5] == 0.0)                       # not finite: zeros, like LAPACK's path



@pytest.mark.parametrize("name", [None, "precision", "simulator"],
                         ids=["pap", "precision", "simulator"])
def test_a_check_s_static_poses_in_numpy_equal_the_compiled_kernels(name):
    """A static profile of fewer than STATIC_COMPILED poses (a check's three poses and its
    straight path) is computed in numpy: the same joint angles, conditioning and leg
    distances as the kernels give on the same poses."""
    import dataclasses

    from hexaplan.constraints.clearance import pair_distances
    from hexaplan.constraints.conditioning import scaled_singular_values
    from hexaplan.constraints.joint_angles import joint_angles
    from hexaplan.task import PATH_SAMPLES, STATIC_COMPILED, static_profile, straight_path
    from hexaplan.units import pose_to_si

    config = load_config(name)
    mech = build_mechanism(config)
    path = straight_path(pose_to_si(config.task.start), pose_to_si(config.task.goal))
    assert len(path) == PATH_SAMPLES < STATIC_COMPILED
    small = static_profile(mech, path)
    assert not small.compiled
    compiled = dataclasses.replace(small, cache={}, compiled=True)
    for w in ("base", "platform"):
        np.testing.assert_allclose(joint_angles(small, mech, w), joint_angles(compiled, mech, w),
                                   rtol=0, atol=1e-14)
    np.testing.assert_allclose(scaled_singular_values(small, mech),
                               scaled_singular_values(compiled, mech), rtol=1e-10)
    np.testing.assert_allclose(pair_distances(small, mech), pair_distances(compiled, mech),
                               rtol=1e-12, atol=1e-15)
    many = np.repeat(path, STATIC_COMPILED // len(path) + 1, axis=0)
    assert static_profile(mech, many).compiled          # a workspace map's grid: the kernels


def test_a_check_in_a_new_process_loads_no_compiled_kernel(tmp_path):
    """``hexaplan check`` validates a few poses: loading numba and the kernels for them was
    most of its time (about a second of a second and a half here)."""
    import subprocess
    import sys

    code = ("import sys\nfrom hexaplan.cli import main\nassert main(['check']) == 0\n"
            "print(sorted(m for m in ('numba', 'hexaplan.kernels') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "[]", proc.stdout

def _python_g(rows: np.ndarray, precision: int) -> str:
    line = ",".join([f"%.{precision}g"] * rows.shape[1])
    return "\n".join(line % tuple(r) for r in rows.tolist()) + "\n"


@pytest.mark.parametrize("precision", range(1, kernels.G_MAX_PRECISION + 1))
def test_compiled_csv_text_is_pythons(precision):
    """The compiled ``%.Pg`` writes exactly Python's text: every magnitude a double has
    (subnormals to the largest), signed zeros, NaN and infinities, halfway ties and values that
    round up to the next decade."""
    rng = np.random.default_rng(precision)
    n = 4000
    wide = rng.uniform(1, 10, n) * rng.choice([-1.0, 1.0], n) * 10.0 ** rng.integers(-330, 308, n)
    decimals = np.round(rng.standard_normal(n) * 1e4, precision % 5)
    special = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -5e-324,
                        np.finfo(float).max, 0.125, 2.5, 0.5, 1.5, 999999999.5, 9999999995.0,
                        0.00012345678945, 1e-5, 1e-4, 99999.99995, 9.5, 95.0, 0.95, 1e16,
                        123456789.0, 1234567890.0, 1e100, 1e-100, 0.1, 0.3, -7.25e-3])
    ties = (np.arange(1, n + 1) + 0.5) * 10.0 ** rng.integers(-12, 12, n)
    for values in (wide, decimals, ties, special, rng.integers(-10**6, 10**6, n).astype(float)):
        rows = values.reshape(-1, 1) if len(values) % 4 else values.reshape(-1, 4)
        assert kernels.format_g(rows, precision) == _python_g(rows, precision)


def test_csv_rows_use_the_compiled_text_only_where_it_is_pythons(monkeypatch):
    """``io.format_rows`` gives the same text with and without the compiled formatter, for the
    formats it hands over (``%.9g``, ``%.10g``, ``%.12g``) and for one it does not (``%.17g``)."""
    from hexaplan.io import format_rows

    rows = np.random.default_rng(3).standard_normal((50, 7)) * 1e3
    fast = {fmt: format_rows(rows, fmt) for fmt in ("%.9g", "%.10g", "%.12g", "%.17g")}
    monkeypatch.setenv("HEXAPLAN_NO_NUMBA", "1")
    assert fast == {fmt: format_rows(rows, fmt) for fmt in fast}


def test_compiled_repr_is_pythons():
    """The compiled shortest round-trip text (a table's pose columns) is Python's ``repr``,
    for random bit patterns (every magnitude), the poses of a motion, short decimals (few
    digits), integers, powers of two (a lower gap half the upper), the doubles next to powers
    of ten, ties and the edges of the compiled range, 1e-4 and 1e16."""
    rng = np.random.default_rng(11)
    n = 20000
    bits = rng.integers(0, 2**63, n, dtype=np.uint64).view(np.float64)
    bits = bits[np.isfinite(bits)] * rng.choice([-1.0, 1.0], len(bits[np.isfinite(bits)]))
    wide = rng.uniform(-1, 1, n) * 10.0 ** rng.uniform(-7, 18, n)
    short = np.concatenate([np.round(rng.standard_normal(n // 8) * 1e3, k) for k in range(8)])
    pose = np.cumsum(rng.normal(size=n)) * 0.01 + 1005.07
    twos = 2.0 ** rng.integers(-30, 60, 500) * rng.choice([1.0, 3.0, 0.75], 500)
    decades = np.array([10.0 ** k for k in range(-7, 19)])
    near = np.concatenate([decades, np.nextafter(decades, 0.0), np.nextafter(decades, np.inf)])
    ints = rng.integers(-10**15, 10**15, n).astype(float)
    special = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 1e-4, 9.999999999999999e-05, 1e16,
                        9999999999999998.0, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 5e-324, 0.5, 1.5, 2.5,
                        np.finfo(float).max, 1005.07, 103.26, -6.18, 123.0, 1e15, 1e-5])
    for values in (bits, wide, wide / 7, short, pose, twos, near, ints, special):
        text = kernels.format_table(values.reshape(-1, 1), kernels.REPR)
        assert text == "".join(repr(float(v)) + "\n" for v in values)
        assert np.array_equal(np.array(text.split(), dtype=float), values, equal_nan=True)


def test_a_trajectory_table_is_the_same_text_without_the_compiled_formatter(monkeypatch):
    """``io.format_trajectory`` (time and derived columns at 12 digits, the poses exactly) is
    the same text compiled and in Python."""
    from hexaplan.io import TRAJECTORY_COLUMNS, format_trajectory

    rng = np.random.default_rng(5)
    table = np.cumsum(rng.normal(size=(300, len(TRAJECTORY_COLUMNS))), axis=0) * 13.37
    table[:, 0] = np.arange(300) / 1000.0
    table[:3, 1:7] = [[0.0, 1005.07, -0.0, 4.36, -2.58, 1e-7]] * 3
    table[5, 9] = np.nan
    fast = format_trajectory(table), format_trajectory(table[:, :7])
    monkeypatch.setenv("HEXAPLAN_NO_NUMBA", "1")
    assert fast == (format_trajectory(table), format_trajectory(table[:, :7]))
    # the pose and the leg lengths read back exactly; the rest is at 12 digits
    back = np.array([line.split(",") for line in fast[0].splitlines()], dtype=float)
    exact = [k for k, name in enumerate(TRAJECTORY_COLUMNS)
             if k in range(7) or (name.startswith("len") and name.endswith("_mm"))]
    assert len(exact) == 13                    # time, pose, leg lengths
    np.testing.assert_array_equal(back[:, exact], table[:, exact])
    assert not np.array_equal(back[:, 8], table[:, 8])           # vel1_mm_s, rounded


_SIGNATURES = """
import numpy as np
from numba.core.registry import CPUDispatcher
from hexaplan import kernels

def counts():
    return {name: len(f.signatures) for name, f in vars(kernels).items()
            if isinstance(f, CPUDispatcher)}

for code in WARM_UP:
    exec(code, {})
before = counts()
from hexaplan.config import load_config
from hexaplan.io import format_rows, format_trajectory
from hexaplan.problem import make_problem
p = make_problem(load_config())
rng = np.random.default_rng(3)
p.evaluate(p.layout.lower + rng.random((5, p.n_var)) * (p.layout.upper - p.layout.lower))
format_trajectory(rng.normal(size=(4, 9)))
format_rows(rng.normal(size=(4, 3)), "%.10g")
after = counts()
print({k: (before[k], after[k]) for k in after if after[k] != before[k]})
"""


def test_the_suite_s_warm_up_compiles_the_kernels_the_real_path_calls():
    """The warm-up of ``tests/conftest.py`` fills numba's cache before the workers start; a
    kernel called with other argument types (a read-only array is a type of its own) would be
    compiled again in every worker, for seconds each. Evaluating the default problem (every
    limit) and writing CSV text after the warm-up compiles nothing more."""
    import subprocess
    import sys

    from conftest import _WARM_UP

    if not kernels.enabled():
        pytest.skip("the compiled kernels are off (HEXAPLAN_NO_NUMBA)")
    out = subprocess.run([sys.executable, "-c", f"WARM_UP = {list(_WARM_UP)!r}\n" + _SIGNATURES],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "{}", out.stdout
