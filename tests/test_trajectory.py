"""Evidence for hexaplan.trajectory: the batched B-spline evaluation against scipy and against a
naive Cox-de Boor recursion, the rest-to-rest decoding, the quadrature weights and the
smoothness flag."""

import numpy as np
import pytest
from scipy.interpolate import BSpline

from hexaplan.trajectory import (REST_POINTS, Spline, coarse_subset, decode, encode, evaluate,
                                 interval_samples, make_spline, spaced_knots, uniform_samples)


def random_decision_vectors(layout, rng, n):
    return rng.uniform(layout.lower, layout.upper, (n, layout.n_var))


def with_times(layout, X, times):
    """Copies of ``X`` with the time part replaced by ``times`` (broadcast)."""
    X = np.array(X, dtype=float, copy=True)
    X[..., 6 * layout.n_free:] = times
    return X


def raw_spline(layout, X):
    """The splines of ``X`` with its sorted time values as knots exactly (no decoding rule:
    repeated knots stay repeated, as a solution file may give them)."""
    X = np.atleast_2d(X)
    nf = 6 * layout.n_free
    times = np.sort(X[:, nf:], axis=1)
    return make_spline(layout, X[:, :nf].reshape(len(X), layout.n_free, 6), times[:, :-1],
                       times[:, -1])


def repeated_knot_vectors(layout, rng):
    """Decision vectors with interior knots of multiplicity 2 to 5 (t_5 < t_f throughout)."""
    base = random_decision_vectors(layout, rng, 8)
    cases = [
        [3.0, 3.0, 7.0, 12.0, 20.0, 30.0],      # double knot
        [2.0, 9.0, 9.0, 9.0, 15.0, 25.0],       # triple: jerk jumps there
        [5.0, 5.0, 5.0, 5.0, 11.0, 19.0],       # quadruple: acceleration jumps
        [4.0, 4.0, 4.0, 4.0, 4.0, 10.0],        # all interior knots together (C^0)
        [1.0, 2.0, 8.0, 8.0, 14.0, 14.5],       # double knot near the end
        [0.1, 0.1, 30.0, 30.0, 59.0, 60.0],     # two double knots, time bounds
        [6.0, 1.0, 6.0, 3.0, 6.0, 40.0],        # unsorted, with a triple knot
        [0.5, 0.7, 0.9, 1.1, 1.1, 1.3],         # short motion
    ]
    return with_times(layout, base, np.array(cases))


def scipy_splines(spline, i):
    """scipy BSpline of member ``i`` and of its time reversal."""
    knots, control, k = spline.knots[i], spline.control[i], spline.degree
    return BSpline(knots, control, k), BSpline(knots[-1] - knots[::-1], control[::-1], k)


def scipy_derivative(bspl, t, q):
    """q-th derivative by scipy: ``.derivative(q)`` where scipy allows it; past a knot of
    multiplicity > k - q scipy refuses that (its derivative spline would be discontinuous),
    and its direct evaluation ``bspl(t, nu=q)`` is used instead."""
    try:
        return (bspl.derivative(q) if q else bspl)(t)
    except ValueError:
        return bspl(t, nu=q)


def scipy_left_limit(rev, tf, t, q):
    """Left limit of the q-th derivative at ``t``: scipy is right-continuous, so take the
    right limit of the time-reversed spline."""
    return (-1) ** q * scipy_derivative(rev, tf - t, q)


# ---------------------------------------------------------------------------------------------
# Naive Cox-de Boor recursion (with 0/0 = 0), written for the test


def cox_de_boor(knots, i, p, t, q=0, left=False):
    """q-th derivative of N_{i,p} at the times ``t`` (array) by the textbook recursion.

    ``left`` selects the left-continuous convention (t_i < t <= t_{i+1}) for degree 0, so that
    the value at a knot is the limit from the left."""
    t = np.asarray(t, dtype=float)
    if q == 0 and p == 0:
        if left:
            return ((knots[i] < t) & (t <= knots[i + 1])).astype(float)
        return ((knots[i] <= t) & (t < knots[i + 1])).astype(float)

    def ratio(num, den):
        return num / den if den != 0 else 0.0 * num

    if q > 0:       # derivative of the recursion
        a = ratio(p * cox_de_boor(knots, i, p - 1, t, q - 1, left), knots[i + p] - knots[i])
        b = ratio(p * cox_de_boor(knots, i + 1, p - 1, t, q - 1, left),
                  knots[i + p + 1] - knots[i + 1])
        return a - b
    a = ratio((t - knots[i]) * cox_de_boor(knots, i, p - 1, t, 0, left), knots[i + p] - knots[i])
    b = ratio((knots[i + p + 1] - t) * cox_de_boor(knots, i + 1, p - 1, t, 0, left),
              knots[i + p + 1] - knots[i + 1])
    return a + b


def test_cox_de_boor_reference_agrees_with_scipy():
    """The test's own recursion is right (checked once against scipy's basis elements)."""
    knots = np.array([0, 0, 0, 0, 0, 0, 1.0, 2.5, 2.5, 4.0, 5.0, 6, 6, 6, 6, 6, 6])
    t = np.linspace(0.0, 5.999, 301)
    for i in range(11):
        element = BSpline.basis_element(knots[i:i + 7], extrapolate=False)
        for q in range(4):
            ref = np.nan_to_num(element(t, nu=q))
            inside = (t >= knots[i]) & (t < knots[i + 6]) & ~np.isin(t, knots)
            np.testing.assert_allclose(cox_de_boor(knots, i, 5, t, q)[inside], ref[inside],
                                       rtol=1e-10, atol=1e-10)


# ---------------------------------------------------------------------------------------------
# Spline evaluation


def _check_against_scipy(spline, samples, order=3):
    values = evaluate(spline, samples.t, samples.span, order=order)      # (n, s, q, 6)
    checked = 0
    for i in range(len(spline.knots)):
        fwd, rev = scipy_splines(spline, i)
        tf = spline.knots[i, -1]
        t = samples.t[i]
        span = samples.span[i]
        valid = samples.valid[i]
        # which side of a knot each sample stands for: the right end of its span is a left limit
        at_right_end = t >= spline.knots[i, span + 1]
        for q in range(order + 1):
            right = scipy_derivative(fwd, t, q)
            leftlim = scipy_left_limit(rev, tf, t, q)
            ref = np.where(at_right_end[:, None], leftlim, right)
            got = values[i, :, q]
            scale = np.abs(ref[valid]).max() + 1e-300
            np.testing.assert_allclose(got[valid], ref[valid], rtol=0, atol=1e-10 * scale,
                                       err_msg=f"member {i}, order {q}")
            checked += valid.sum()
    return checked


def test_interval_samples_evaluation_matches_scipy(problem):
    rng = np.random.default_rng(201)
    layout = problem.layout
    spline = decode(layout, random_decision_vectors(layout, rng, 40))
    samples = interval_samples(spline, 9)
    assert samples.t.shape == (40, 9 * layout.n_intervals)
    assert samples.valid.all()
    assert _check_against_scipy(spline, samples) > 0


def test_interval_samples_evaluation_matches_scipy_with_repeated_knots(problem):
    """Repeated interior knots: at a knot of multiplicity r the q > 5 - r derivatives jump;
    the sample closing a span must return the left limit, the one opening it the right one."""
    rng = np.random.default_rng(202)
    layout = problem.layout
    spline = raw_spline(layout, repeated_knot_vectors(layout, rng))
    samples = interval_samples(spline, 7)
    assert not samples.valid.all()          # zero-length intervals are masked
    assert _check_against_scipy(spline, samples) > 0
    # the jumps are really there (so left/right limits matter): triple knot at t = 9, jerk
    values = evaluate(spline, samples.t, samples.span)
    i, n = 1, 7                                          # member 1: knots 2, 9, 9, 9, 15; t_f 25
    ends = samples.t[i].reshape(-1, n)
    valid = samples.valid[i].reshape(-1, n)[:, 0]
    jerk = values[i, :, 3].reshape(-1, n, 6)
    closing = np.flatnonzero(valid & (ends[:, -1] == 9.0))
    opening = np.flatnonzero(valid & (ends[:, 0] == 9.0))
    assert len(closing) == len(opening) == 1
    j_left, j_right = jerk[closing[0], -1], jerk[opening[0], 0]
    assert np.abs(j_left - j_right).max() > 1e-3 * np.abs(j_left).max()


def test_uniform_samples_evaluation_matches_scipy(problem):
    rng = np.random.default_rng(203)
    layout = problem.layout
    X = np.concatenate([random_decision_vectors(layout, rng, 6), repeated_knot_vectors(layout, rng)])
    for x in X:
        spline = decode(layout, x)
        samples = uniform_samples(spline, rate=20.0)
        assert samples.t[0, 0] == 0.0 and samples.t[0, -1] == spline.duration[0]
        np.testing.assert_allclose(np.diff(samples.t[0]), spline.duration[0] / (samples.t.shape[1] - 1))
        knots, span, t = spline.knots[0], samples.span[0], samples.t[0]
        assert np.all((knots[span] <= t) & (t <= knots[span + 1]) & (knots[span] < knots[span + 1]))
        assert _check_against_scipy(spline, samples) > 0


def test_uniform_samples_count_and_weights(problem):
    rng = np.random.default_rng(204)
    layout = problem.layout
    x = with_times(layout, random_decision_vectors(layout, rng, 1)[0], [1, 2, 3, 4, 5, 12.5])
    spline = decode(layout, x)
    s = uniform_samples(spline, rate=100.0)
    assert s.t.shape == (1, 1251)
    assert uniform_samples(spline, rate=0.01, min_samples=50).t.shape == (1, 50)
    assert s.weights.sum() == pytest.approx(12.5, rel=1e-13)
    # the trapezoidal rule is exact for a linear function of time
    assert (s.weights * (3.0 - 2.0 * s.t)).sum() == pytest.approx(3.0 * 12.5 - 12.5**2, rel=1e-12)
    with pytest.raises(ValueError):
        uniform_samples(decode(layout, np.stack([x, x])), rate=10.0)


def _basis_splines(knots):
    """Splines whose 6 coordinates are basis functions: member 0 holds N_0..N_5 and member 1
    N_6..N_10 (unit control points)."""
    n_control = len(knots) - 6
    control = np.zeros((2, n_control, 6))
    for j in range(n_control):
        control[j // 6, j, j % 6] = 1.0
    return Spline(knots=np.stack([knots, knots]), control=control, degree=5)


@pytest.mark.parametrize("times", [
    [2.0, 7.0, 11.0, 13.0, 19.0, 23.0],
    [3.0, 3.0, 8.0, 14.0, 14.0, 20.0],
    [5.0, 5.0, 5.0, 9.0, 12.0, 16.0],
    [4.0, 6.0, 6.0, 6.0, 6.0, 10.0],
    [1.0, 1.0, 1.0, 1.0, 1.0, 2.0],
])
def test_basis_functions_match_naive_cox_de_boor(problem, times):
    layout = problem.layout
    knots = decode(layout, with_times(layout, layout.lower, times)).knots[0]
    spline = _basis_splines(knots)
    samples = interval_samples(spline, 11)
    values = evaluate(spline, samples.t, samples.span)                 # (2, s, 4, 6)
    basis = np.concatenate([values[0], values[1]], axis=-1)[..., :11]  # (s, 4, 11)
    t = samples.t[0]
    valid = samples.valid[0]
    at_right_end = t >= knots[samples.span[0] + 1]
    for q in range(4):
        for i in range(11):
            ref = np.where(at_right_end, cox_de_boor(knots, i, 5, t, q, left=True),
                           cox_de_boor(knots, i, 5, t, q, left=False))
            scale = max(1.0, np.abs(ref[valid]).max())
            np.testing.assert_allclose(basis[valid, q, i], ref[valid], rtol=0, atol=1e-10 * scale,
                                       err_msg=f"N_{i}, derivative {q}")
    # partition of unity; derivatives of the sum vanish
    np.testing.assert_allclose(basis[valid, 0].sum(-1), 1.0, atol=1e-13)
    np.testing.assert_allclose(basis[valid, 1:].sum(-1), 0.0, atol=1e-9)


def test_evaluate_orders_and_shapes(problem):
    rng = np.random.default_rng(205)
    layout = problem.layout
    spline = decode(layout, random_decision_vectors(layout, rng, 3))
    s = interval_samples(spline, 5)
    full = evaluate(spline, s.t, s.span, order=3)
    assert full.shape == (3, 5 * layout.n_intervals, 4, 6)
    for order in (0, 1, 2):
        np.testing.assert_allclose(evaluate(spline, s.t, s.span, order=order),
                                   full[:, :, :order + 1], rtol=1e-13, atol=1e-13)


# ---------------------------------------------------------------------------------------------
# Decoding


def _edge_vectors(layout):
    """Decision vectors at the bounds: control coordinates at the lower/upper bound or mixed,
    time values at the bounds or spread, always with a single largest time value."""
    nc = 6 * layout.n_free
    lo_c, hi_c = layout.lower[:nc], layout.upper[:nc]
    lo_t, hi_t = layout.lower[nc], layout.upper[nc]
    odd = np.arange(nc) % 2 == 1
    rows = []
    for ctrl in (lo_c, hi_c, np.where(odd, lo_c, hi_c), np.where(odd, hi_c, lo_c),
                 0.5 * (lo_c + hi_c)):
        for times in ([lo_t] * 5 + [hi_t], [lo_t] * 4 + [hi_t - 1e-9, hi_t],
                      [hi_t] + [lo_t] * 5, [lo_t, 2 * lo_t, 3 * lo_t, 4 * lo_t, 5 * lo_t, 6 * lo_t],
                      np.linspace(hi_t - 5.0, hi_t, 6), [lo_t, lo_t, hi_t / 2, hi_t / 2, lo_t, hi_t]):
            rows.append(np.concatenate([ctrl, times]))
    X = np.array(rows)
    assert np.all((X >= layout.lower) & (X <= layout.upper))
    return X


def _ends(spline):
    """Pose and derivatives 0..3 at t = 0 and t = t_f (limit from inside) of every member."""
    n, k = len(spline.knots), spline.degree
    c = spline.control.shape[1]
    t = np.stack([np.zeros(n), spline.duration], axis=1)
    span = np.tile([k, c - 1], (n, 1))
    return evaluate(spline, t, span)                                   # (n, 2, 4, 6)


def test_every_in_bounds_vector_is_rest_to_rest(problem):
    rng = np.random.default_rng(206)
    layout = problem.layout
    X = np.concatenate([random_decision_vectors(layout, rng, 600), _edge_vectors(layout),
                        repeated_knot_vectors(layout, rng)])
    spline = decode(layout, X)
    assert np.all(spline.knots[:, -1] > spline.knots[:, -7])      # t_5 < t_f for all these
    ends = _ends(spline)
    np.testing.assert_allclose(ends[:, 0, 0], np.broadcast_to(layout.start, (len(X), 6)),
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(ends[:, 1, 0], np.broadcast_to(layout.goal, (len(X), 6)),
                               rtol=0, atol=1e-14)
    # zero velocity and acceleration at both ends (scale: |goal - start| / t^q of the motion)
    span = np.abs(layout.goal - layout.start).max()
    for q in (1, 2):
        scale = span / np.minimum(spline.knots[:, 6], spline.duration - spline.knots[:, -7]) ** q
        assert np.all(np.abs(ends[:, :, q]).max(axis=(1, 2)) <= 1e-11 * scale), q
    # and the same through the samplers: the first and last samples
    samples = interval_samples(spline, 5)
    values = evaluate(spline, samples.t, samples.span)
    np.testing.assert_allclose(values[:, 0, 0], ends[:, 0, 0], atol=1e-14)
    np.testing.assert_allclose(values[:, -1, 0], ends[:, 1, 0], atol=1e-14)
    for x in X[::60]:
        one = decode(layout, x)
        u = uniform_samples(one, rate=10.0)
        v = evaluate(one, u.t, u.span)[0]
        np.testing.assert_allclose(v[[0, -1], 0], [layout.start, layout.goal], atol=1e-14)
        np.testing.assert_allclose(v[[0, -1], 1:3], 0.0, atol=1e-9)


def test_the_motion_stays_in_the_control_box(problem):
    """Convex hull: every sampled pose lies inside the box spanned by start, goal and the
    bounds of the free control points."""
    rng = np.random.default_rng(207)
    layout = problem.layout
    spline = decode(layout, random_decision_vectors(layout, rng, 100))
    s = interval_samples(spline, 9)
    pose = evaluate(spline, s.t, s.span, order=0)[:, :, 0]
    lo = np.minimum(layout.lower[:6], np.minimum(layout.start, layout.goal))
    hi = np.maximum(layout.upper[:6], np.maximum(layout.start, layout.goal))
    assert np.all(pose >= lo - 1e-15) and np.all(pose <= hi + 1e-15)


def test_decode_layout_and_sorting(problem):
    rng = np.random.default_rng(208)
    layout = problem.layout
    assert (layout.degree, layout.n_free, layout.n_var, layout.n_intervals) == (5, 5, 36, 6)
    X = random_decision_vectors(layout, rng, 50)
    spline = decode(layout, X)
    assert spline.knots.shape == (50, 17) and spline.control.shape == (50, 11, 6)
    times = X[:, 30:]
    np.testing.assert_array_equal(spline.duration, times.max(axis=1))
    np.testing.assert_array_equal(spline.knots[:, :6], 0.0)
    np.testing.assert_array_equal(spline.knots[:, 6:11], spaced_knots(times, layout.min_gap))
    np.testing.assert_array_equal(spline.knots[:, 11:], np.repeat(times.max(axis=1)[:, None], 6, 1))
    np.testing.assert_array_equal(spline.control[:, :REST_POINTS], np.broadcast_to(layout.start, (50, 3, 6)))
    np.testing.assert_array_equal(spline.control[:, -REST_POINTS:], np.broadcast_to(layout.goal, (50, 3, 6)))
    np.testing.assert_array_equal(spline.control[:, 3:8], X[:, :30].reshape(50, 5, 6))
    # the order of the time values does not matter
    shuffled = X.copy()
    for row in shuffled:
        rng.shuffle(row[30:])
    other = decode(layout, shuffled)
    np.testing.assert_array_equal(other.knots, spline.knots)
    np.testing.assert_array_equal(other.control, spline.control)
    # a single vector decodes as a batch of one
    assert decode(layout, X[0]).knots.shape == (1, 17)


def test_decoding_rule_keeps_separated_knots_and_spaces_close_ones(problem):
    """The decoding rule: values already min_gap * t_f apart are the knots exactly; closer
    ones (ties included) are pushed apart, every interval at least min_gap * t_f."""
    layout = problem.layout
    g = layout.min_gap
    rng = np.random.default_rng(212)
    # well separated: identity
    sep = np.sort(rng.uniform(1.0, 50.0, (200, 6)), axis=1)
    sep = sep[(np.diff(sep, axis=1) > 0.1).all(axis=1)]
    np.testing.assert_array_equal(spaced_knots(sep, g), sep[:, :5])
    # anything: every interval at least g * t_f, in order, inside (0, t_f)
    cases = np.vstack([rng.uniform(0.1, 60.0, (500, 6)),
                       np.full((1, 6), 0.1), np.full((1, 6), 60.0),
                       [[60.0, 60.0, 0.1, 0.1, 30.0, 30.0]],
                       np.round(rng.uniform(0.1, 3.0, (300, 6)), 1)])
    knots = spaced_knots(cases, g)
    tf = cases.max(axis=1, keepdims=True)
    full = np.concatenate([np.zeros_like(tf), knots, tf], axis=1)
    assert (np.diff(full, axis=1) >= g * tf * (1 - 1e-12)).all()


def test_encode_decode_round_trip(problem):
    rng = np.random.default_rng(209)
    layout = problem.layout
    for x in random_decision_vectors(layout, rng, 20):
        spline = decode(layout, x)
        back = encode(layout, spline.control[0, 3:8], spline.knots[0, 6:11], spline.duration[0])
        assert back.shape == (36,)
        np.testing.assert_array_equal(back[:30], x[:30])
        np.testing.assert_array_equal(back[30:35], spaced_knots(x[None, 30:], layout.min_gap)[0])
        np.testing.assert_array_equal(back[35], x[30:].max())
        again = decode(layout, back)
        np.testing.assert_array_equal(again.knots, spline.knots)
        np.testing.assert_array_equal(again.control, spline.control)


def test_bounds_follow_the_task(problem):
    layout = problem.layout
    lo, hi = np.minimum(layout.start, layout.goal), np.maximum(layout.start, layout.goal)
    np.testing.assert_array_equal(layout.lower[:30], np.tile(lo, 5))
    np.testing.assert_array_equal(layout.upper[:30], np.tile(hi, 5))
    np.testing.assert_array_equal(layout.lower[30:], 0.1)
    np.testing.assert_array_equal(layout.upper[30:], 60.0)


# ---------------------------------------------------------------------------------------------
# Quadrature


def test_simpson_weights_integrate_cubics_exactly(problem):
    rng = np.random.default_rng(210)
    layout = problem.layout
    X = np.concatenate([random_decision_vectors(layout, rng, 30), repeated_knot_vectors(layout, rng)])
    spline = decode(layout, X)
    for per_interval in (3, 5, 9, 21):
        s = interval_samples(spline, per_interval)
        assert np.all(s.weights[~s.valid] == 0.0)
        coeffs = rng.normal(size=(len(X), 4))
        f = sum(coeffs[:, j, None] * s.t**j for j in range(4))
        tf = spline.duration
        exact = sum(coeffs[:, j] * tf ** (j + 1) / (j + 1) for j in range(4))
        np.testing.assert_allclose((s.weights * f).sum(axis=1), exact, rtol=1e-12)
        np.testing.assert_allclose(s.weights.sum(axis=1), tf, rtol=1e-13)
    # and it is Simpson's rule, not something exact for higher degrees: t^4 on 3 points errs
    s = interval_samples(decode(layout, with_times(layout, X[0], [1, 2, 3, 4, 5, 6])), 3)
    assert abs((s.weights * s.t**4).sum() - 6.0**5 / 5) > 1e-3


def test_interval_samples_layout(problem):
    layout = problem.layout
    x = with_times(layout, layout.lower, [1.0, 3.0, 3.0, 6.0, 10.0, 15.0])
    spline = raw_spline(layout, x)
    s = interval_samples(spline, 5)
    t = s.t[0].reshape(6, 5)
    np.testing.assert_allclose(t[:, 0], [0, 1, 3, 3, 6, 10])
    np.testing.assert_allclose(t[:, -1], [1, 3, 3, 6, 10, 15])
    np.testing.assert_array_equal(s.span[0].reshape(6, 5)[:, 0], np.arange(5, 11))
    np.testing.assert_array_equal(s.valid[0].reshape(6, 5)[:, 0], [1, 1, 0, 1, 1, 1])


@pytest.mark.parametrize("per_interval", [3, 5, 9, 13])
def test_the_coarse_subset_is_every_end_and_middle_once(problem, per_interval):
    """The pose-only constraints' grid: both ends and the middle of every knot interval of a
    decoded motion, each instant once (an interior knot ends one interval and starts the next)."""
    lay = problem.layout
    X = random_decision_vectors(lay, np.random.default_rng(2), 4)
    spline = decode(lay, X)
    s = interval_samples(spline, per_interval)
    idx = coarse_subset(lay.n_intervals, per_interval)
    t = s.t.reshape(len(X), lay.n_intervals, per_interval)
    wanted = t[..., [0, (per_interval - 1) // 2, per_interval - 1]].reshape(len(X), -1)
    assert len(idx) == 2 * lay.n_intervals + 1 and np.all(np.diff(idx) > 0)
    assert s.valid[:, idx].all()
    for k in range(len(X)):
        np.testing.assert_array_equal(s.t[k, idx], np.unique(wanted[k]))


# ---------------------------------------------------------------------------------------------
# Smoothness flag


@pytest.mark.parametrize("times, smooth", [
    ([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], True),
    ([2.0, 2.0, 3.0, 4.0, 5.0, 6.0], True),          # double knot: C^3
    ([2.0, 2.0, 2.0, 4.0, 5.0, 6.0], True),          # triple: C^2, jerk bounded
    ([1.0, 3.0, 3.0, 3.0, 5.0, 6.0], True),
    ([1.0, 2.0, 5.0, 5.0, 5.0, 6.0], True),
    ([2.0, 2.0, 5.0, 5.0, 5.0, 6.0], True),          # two runs, each short enough
    ([2.0, 2.0, 2.0, 2.0, 5.0, 6.0], False),         # 4 coincide: C^1, jerk unbounded
    ([1.0, 4.0, 4.0, 4.0, 4.0, 6.0], False),
    ([4.0, 4.0, 4.0, 4.0, 4.0, 6.0], False),         # all five
    ([1.0, 2.0, 3.0, 4.0, 6.0, 6.0], False),         # t_5 == t_f
    ([6.0, 6.0, 6.0, 6.0, 6.0, 6.0], False),
    ([0.1, 0.1, 0.1, 0.1, 0.1, 0.1], False),         # all at the lower bound
    ([60.0, 0.1, 60.0, 0.1, 0.1, 30.0], False),      # unsorted: t_5 == t_f after sorting
    ([60.0, 0.1, 30.0, 0.1, 0.1, 45.0], True),       # unsorted: triple at 0.1 only
])
def test_smooth_flag(problem, times, smooth):
    """Knots given exactly (a solution file): the flag says whether the jerk is bounded.
    Decoded, every one of these is smooth (the decoding rule spaces the knots)."""
    layout = problem.layout
    x = with_times(layout, layout.upper, times)
    assert raw_spline(layout, x).smooth.tolist() == [smooth]
    assert decode(layout, x).smooth.tolist() == [True]


def test_smooth_flag_is_batched(problem):
    layout = problem.layout
    X = with_times(layout, np.tile(layout.lower, (3, 1)),
                   [[1, 2, 3, 4, 5, 6], [2, 2, 2, 2, 5, 6], [1, 2, 3, 4, 6, 6]])
    assert raw_spline(layout, X).smooth.tolist() == [True, False, False]
    assert raw_spline(layout, X).continuity.tolist() == [4, 1, -1]
    # every decoded vector is smooth
    rng = np.random.default_rng(211)
    assert decode(layout, random_decision_vectors(layout, rng, 500)).smooth.all()
    assert decode(layout, X).smooth.all()


def test_tied_duration_still_reaches_goal(problem):
    layout = problem.layout
    spline = decode(layout, with_times(layout, layout.lower, [0.1] * 6))
    s = interval_samples(spline, 5)
    pose = evaluate(spline, s.t, s.span, order=0)[0, s.valid[0]][-1, 0]
    np.testing.assert_allclose(pose, layout.goal, atol=1e-12)


def test_sampling_words_say_the_spacing_written():
    from hexaplan.trajectory import sampling_words

    assert sampling_words(11, 1.0, 10.0) == "11 samples at 10 Hz"
    assert sampling_words(751, 0.75, 1000.0) == "751 samples at 1000 Hz"
    assert sampling_words(751, 0.74915, 1000.0) == ("751 samples every 0.998867 ms (evenly over "
                                                    "0.749150 s, at least 1000 Hz)")
