"""Evidence for the certification (hexaplan.certify): its bounds really bound, and what it
certifies really stays within every limit.

* **The derivative bounds.** On each sub-interval ``[t_j, t_{j+1}]`` of a knot span the
  certification uses, for every constraint, ``D1 >= |r'|`` (``rate_bound``) and, where given,
  ``D2 >= |r''|`` (``curvature_bound``). For random fast motions (0.5-4 s) on the default
  machine, the two example machines, other Euler conventions, other spline degrees, a Gough
  platform close to a singular pose and the numpy (not compiled) path, every
  secant slope and every second difference of the ratio on a grid 100 times finer inside each
  sub-interval is compared with them: by the mean value theorem a secant slope is a value of
  ``r'`` and a second difference over ``dt^2`` a value of ``r''`` somewhere in the window, so
  neither may exceed the bound.
* **The certificate.** A property test (hypothesis, derandomized): splines with knots drawn
  1e-6 .. 1e-2 s apart (built with ``make_spline``, exact knots: smooth quintics with clustered
  knots inserted, slightly perturbed or not, and random control points) and decision vectors
  through ``decode``, certified at random odd rates. Four motions per machine and kind in the fast
  suite, twenty in the slow one. An independent check on a much finer grid
  that contains every knot from both sides (each span sampled with its own span index) never
  finds a ratio above the certified utilisation, so whenever ``certify_spline(...).passed``
  no limit is exceeded anywhere.
* **The knot clusters of the issue.** An in-bounds solution whose five interior knots lie 1 us
  apart at 25.0004 s of 60 s looks fine on the controller's 250 Hz grid but accelerates far
  beyond the limit inside the cluster: ``hexaplan export`` refuses it and writes nothing. With
  four knots 1 us apart, ``hexaplan evaluate --rate 537.8`` does not call feasible a motion
  whose own CSV shows a limit exceeded.

The fine checks evaluate the splines with an evaluator of their own
(:func:`stable_pose_derivatives`: derivative control points first, then de Boor), checked
against exact rational arithmetic; the package's own evaluation is checked against the same
exact arithmetic in knot spans a microsecond long
(``test_spline_derivatives_are_accurate_in_microsecond_spans``); the kinematics and dynamics
are the machine's own.
"""

from __future__ import annotations

import csv
import json
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from hexaplan.certify import certify_spline
from hexaplan.certify.bounds import IntervalBounds, pose_derivative_bounds
from hexaplan.cli import main
from hexaplan.config import load_config, parse_config, shipped_config_text
from hexaplan.errors import UserError
from hexaplan.mechanism import build_mechanism
from hexaplan.problem import make_problem
from hexaplan.profile import Profile
from hexaplan.task import analyse_task
from hexaplan.trajectory import Samples, decode, make_spline, samples_at

FINE = 100
"""Fine points per certification sub-interval in the derivative-bound tests."""


# ---------------------------------------------------------------------------------------------
# helpers


def problem_of(name=None, **mechanism_changes):
    config = load_config(name)
    if mechanism_changes:
        config = replace(config, mechanism=replace(config.mechanism, **mechanism_changes))
    return make_problem(config, build_mechanism(config))


def problem_with_degree(degree: int, free: int):
    data = tomllib.loads(shipped_config_text("pap"))
    text = shipped_config_text("pap").replace(
        "degree = 5", f"degree = {degree}").replace(
        "free_control_points = 5", f"free_control_points = {free}")
    assert data["trajectory"]["degree"] == 5 and f"degree = {degree}" in text
    config = parse_config(text, "degree.toml")
    return make_problem(config, build_mechanism(config))


def samples_of(t, span) -> Samples:
    t, span = np.asarray(t, dtype=float), np.asarray(span)
    n = len(t)
    return Samples(t=t[None], span=span[None], weights=np.zeros((1, n)), valid=np.ones((1, n), bool))


def stable_pose_derivatives(spline, t, span, order: int = 3) -> np.ndarray:
    """``(len(t), order + 1, 6)`` pose derivatives of a one-spline batch, evaluated here
    independently of hexaplan.trajectory: the k-th derivative's control points are formed
    first (differences of the control points over knot differences, NURBS Book eq. 3.8), then
    de Boor's algorithm runs on them in span ``span`` (from its side at a knot). Differencing
    first keeps the rounding small in spans a microsecond long, where a sum of huge basis
    derivatives against control points of a metre cancels badly."""
    knots, p = spline.knots[0], spline.degree
    t, span = np.asarray(t, dtype=float), np.asarray(span)
    q = np.array(spline.control[0], dtype=float)
    out = np.zeros((len(t), order + 1, q.shape[1]))
    for k in range(order + 1):
        if k > 0:
            den = knots[p + 1: p + len(q)] - knots[k: k + len(q) - 1]
            q = np.where(den[:, None] > 0,
                         (p - k + 1) * np.diff(q, axis=0) / np.where(den > 0, den, 1.0)[:, None], 0.0)
        kk, deg, m = knots[k: len(knots) - k], p - k, span - k
        d = np.stack([q[m - deg + j] for j in range(deg + 1)], axis=1)       # (N, deg + 1, 6)
        for r in range(1, deg + 1):
            for j in range(deg, r - 1, -1):
                i = j + m - deg
                alpha = ((t - kk[i]) / (kk[i + 1 + deg - r] - kk[i]))[:, None]
                d[:, j] = (1.0 - alpha) * d[:, j - 1] + alpha * d[:, j]
        out[:, k] = d[:, deg]
    return out


def stable_profile(problem, spline, t, span) -> Profile:
    """The problem's profile of ``spline`` at ``(t, span)`` with the pose derivatives of
    :func:`stable_pose_derivatives` (kinematics and dynamics: the machine's own)."""
    pose = np.transpose(stable_pose_derivatives(spline, t, span), (2, 1, 0))   # (6, 4, M)
    machine = problem.machine
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        motion = machine.actuator_motion(pose)
        force = machine.actuator_forces(motion)
    return Profile(samples=samples_of(t, span), pose=pose.transpose(2, 1, 0)[None],
                   lengths=np.moveaxis(motion.lengths, -1, 0)[None], force=force.T[None],
                   legs=np.transpose(motion.legs[:, :, 0], (2, 1, 0))[None],
                   rotation=np.transpose(motion.rotation[:, :, 0], (2, 0, 1))[None])


def span_grid(spline, per: int):
    """Every knot span of positive length sampled with ``per`` sub-intervals, both ends, each
    sample with its own span (both one-sided limits at every knot)."""
    k, knots = spline.degree, spline.knots[0]
    t, span = [], []
    for mu in range(k, spline.control.shape[1]):
        a, b = knots[mu], knots[mu + 1]
        if b > a:
            g = a + (b - a) * np.linspace(0.0, 1.0, per + 1)
            g[-1] = b
            t.append(g)
            span.append(np.full(per + 1, mu))
    return np.concatenate(t), np.concatenate(span)


def fast_x(layout, rng, duration):
    """A random in-bounds decision vector whose largest time value is ``duration``."""
    x = rng.uniform(layout.lower, layout.upper)
    times = x[-layout.n_times:]
    x[-layout.n_times:] = times * duration / times.max()
    return x


def check_derivative_bounds(problem, spline, per=16):
    """For every constraint: the largest secant slope over D1 and second difference over D2
    on a grid FINE times finer inside each sub-interval (each must be <= 1)."""
    t, span = span_grid(spline, per)
    coarse = problem.profile(spline, samples_of(t, span))
    ib = IntervalBounds(coarse, spline, problem.mechanism, pose_derivative_bounds(spline))
    wide = ib.h > 0
    frac = np.linspace(0.0, 1.0, FINE + 1)
    t0, h = t[:-1][wide], ib.h[wide]
    tf = (t0[:, None] + h[:, None] * frac).ravel()
    fine = stable_profile(problem, spline, tf, np.repeat(span[:-1][wide], FINE + 1))
    dt = (h / FINE)[:, None]
    worst = {}
    for c in problem.constraints:
        r = c.ratio(fine)[0].reshape(wide.sum(), FINE + 1, -1)
        assert np.isfinite(r).all(), c.key
        noise = 8 * np.finfo(float).eps * np.abs(r).max(axis=1)           # rounding of r
        d1 = c.rate_bound(coarse, ib)[wide]
        assert d1.shape == (wide.sum(), r.shape[-1]) and (d1 >= 0).all(), c.key
        slope = np.abs(np.diff(r, axis=1)).max(axis=1)
        over = slope - (d1 * dt * (1 + 1e-9) + noise)
        ratios = [float((slope / np.maximum(d1 * dt, 1e-300)).max())]
        assert over.max() <= 0, (c.key, "D1", float(over.max()), ratios[0])
        d2 = c.curvature_bound(coarse, ib)
        if d2 is not None:
            d2 = d2[wide]
            second = np.abs(r[:, 2:] - 2 * r[:, 1:-1] + r[:, :-2]).max(axis=1)
            over2 = second - (d2 * dt**2 * (1 + 1e-9) + 4 * noise)
            ratios.append(float((second / np.maximum(d2 * dt**2, 1e-300)).max()))
            assert over2.max() <= 0, (c.key, "D2", float(over2.max()), ratios[1])
        worst[c.key] = ratios
    return worst


def near_singular_gough():
    """The symmetric 6-6 Gough platform (both joint sets planar) moving from 70 to 88 degrees
    about its normal, towards Fichter's singular pose at 90 degrees: the force and the
    conditioning bounds must hold where the Jacobian is nearly singular."""
    def ring(r, angles):
        a = np.radians(angles)
        return [[float(r * np.cos(t)), 0.0, float(r * np.sin(t))] for t in a]

    text = shipped_config_text("simulator")
    data = tomllib.loads(text)
    mech = data["mechanism"]
    lines = ["[mechanism]", "name = 'Gough near singular'", "euler = 'xyz'",
             "gravity = [0.0, -9.81, 0.0]",
             f"base_joints = {ring(1000.0, [-10, 10, 110, 130, 230, 250])}",
             f"platform_joints = {ring(600.0, [-50, 50, 70, 170, 190, 290])}",
             "leg_diameter = 100.0", ""]
    for body in ("platform", "payload", "lower_segment", "upper_segment"):
        lines.append(f"[mechanism.{body}]")
        lines += [f"{k} = {v}" for k, v in mech[body].items()] + [""]
    lines += ["[limits]", "stroke = 2000.0", "velocity = 600.0", "acceleration = 6000.0",
              "jerk = 60000.0", "force = 1e9", "base_joint_angle = 80.0",
              "platform_joint_angle = 80.0", "condition_number = 1000.0", "",
              "[task]", "home = [0.0, 1000.0, 0.0, 0.0, 0.0, 0.0]",
              "start = [0.0, 1000.0, 0.0, 0.0, 70.0, 0.0]",
              "goal = [30.0, 1050.0, -20.0, 2.0, 88.0, 1.0]", ""]
    config = parse_config("\n".join(lines), "gough.toml")
    return make_problem(config, build_mechanism(config))


def scaled_pap(scale: float):
    """The paper's machine and task made ``scale`` times as long in every length, and
    ``scale**3`` times as heavy (the same materials): the same motions in other units of the
    machine's own. At a hundredth (legs of 13 mm, a 45 g platform) the lever arms of the
    Jacobian's moment rows are millimetres, which made the force bound of the certification
    many times the force."""
    from tomltext import toml_text

    d = tomllib.loads(shipped_config_text("pap"))
    mass, inertia = scale**3, scale**5
    m = d["mechanism"]
    for key in ("base_joints", "platform_joints"):
        m[key] = [[v * scale for v in row] for row in m[key]]
    m["leg_diameter"] *= scale
    for body in ("platform", "lower_segment", "upper_segment"):
        b = m[body]
        b["mass"] *= mass
        com, inn = b["center_of_mass"], b["inertia"]
        b["center_of_mass"] = [v * scale for v in com] if isinstance(com, list) else com * scale
        b["inertia"] = [v * inertia for v in inn] if isinstance(inn, list) else inn * inertia
    for key in ("stroke", "velocity", "acceleration", "jerk", "leg_clearance"):
        d["limits"][key] *= scale
    d["limits"]["force"] *= mass
    for key in ("home", "start", "goal"):
        d["task"][key] = [v * scale for v in d["task"][key][:3]] + d["task"][key][3:]
    d.pop("reference", None)
    config = parse_config(toml_text(d), "scaled.toml")
    return make_problem(config, build_mechanism(config))


def pap_with_an_external_wrench():
    """The paper's machine with a constant external force and moment (about {M}'s origin)."""
    return problem_of(None, external_force=(400.0, -1500.0, 250.0),
                      external_moment=(300.0, -120.0, 500.0))


# ---------------------------------------------------------------------------------------------
# the derivative bounds


MACHINES = {
    "pap": lambda: problem_of(None),
    "pap-ZYX": lambda: problem_of(None, euler="ZYX"),
    "pap-zxz": lambda: problem_of(None, euler="zxz"),
    "simulator": lambda: problem_of("simulator"),
    "simulator-yxz": lambda: problem_of("simulator", euler="yxz"),
    "precision": lambda: problem_of("precision"),
    "pap-degree-4": lambda: problem_with_degree(4, 6),
    "pap-degree-3": lambda: problem_with_degree(3, 5),
    "gough-near-singular": near_singular_gough,
    "pap-a-hundredth": lambda: scaled_pap(0.01),
    "pap-external-wrench": pap_with_an_external_wrench,
}


@pytest.mark.parametrize("name", list(MACHINES))
def test_rate_and_curvature_bounds_bound_the_derivatives(name):
    problem = MACHINES[name]()
    rng = np.random.default_rng(sum(map(ord, name)))
    seen = {}
    for duration in (0.5, 1.0, 2.0, 4.0):
        x = fast_x(problem.layout, rng, duration)
        for key, ratios in check_derivative_bounds(problem, decode(problem.layout, x)).items():
            seen[key] = np.maximum(seen.get(key, 0.0), ratios)
    # every constraint of the machine was checked, and the bounds are not vacuous (a bound a
    # million times the true rate would pass anything)
    assert set(seen) == set(problem.names)
    for key in ("stroke", "velocity", "acceleration", "jerk", "base_joint_angle",
                "platform_joint_angle"):
        assert seen[key][0] > 0.05, (key, seen[key])


def test_bounds_hold_on_the_numpy_path(monkeypatch):
    """The same check with the compiled kernels switched off (numpy sampling, SVD, distances)."""
    monkeypatch.setenv("HEXAPLAN_NO_NUMBA", "1")
    problem = problem_of(None)
    rng = np.random.default_rng(41)
    for duration in (0.7, 3.0):
        check_derivative_bounds(problem, decode(problem.layout, fast_x(problem.layout, rng, duration)))


def test_bounds_hold_with_knots_a_microsecond_apart(problem):
    """Clustered knots (exact, through make_spline): the bounds of the tiny spans are huge but
    must still hold."""
    lay = problem.layout
    rng = np.random.default_rng(31)
    for duration, gap in ((3.0, 1e-6), (2.0, 1e-4), (1.0, 1e-2)):
        free = rng.uniform(lay.lower[:30], lay.upper[:30]).reshape(1, 5, 6)
        knots = 0.4 * duration + gap * np.arange(5)
        check_derivative_bounds(problem, make_spline(lay, free, knots[None], [duration]))


# ---------------------------------------------------------------------------------------------
# the certificate against a fine independent check


def insert_knot(knots, ctrl, degree, u):
    """Boehm's knot insertion: the same curve with one more knot (The NURBS Book, eq. 5.15)."""
    k = int(np.searchsorted(knots, u, side="right") - 1)
    new = [ctrl[i] for i in range(k - degree + 1)]
    for i in range(k - degree + 1, k + 1):
        a = (u - knots[i]) / (knots[i + degree] - knots[i])
        new.append((1 - a) * ctrl[i - 1] + a * ctrl[i])
    new += [ctrl[i] for i in range(k, len(ctrl))]
    return np.insert(knots, k + 1, u), np.array(new)


def smooth_spline_control(layout, knots, duration):
    """The free control points of the rest-to-rest quintic (start x3, goal x3: the minimum-
    jerk polynomial) with ``knots`` inserted: the same smooth curve, whatever the knots."""
    p = layout.degree
    ctrl = np.array([layout.start] * 3 + [layout.goal] * 3, dtype=float)
    full = np.array([0.0] * (p + 1) + [duration] * (p + 1))
    for u in knots:
        full, ctrl = insert_knot(full, ctrl, p, u)
    assert len(ctrl) == layout.n_control
    return ctrl[3:3 + layout.n_free]


def fine_peaks(problem, spline, rate: float, per_span: int = 64, cap: int = 50_000):
    """Largest |ratio| of every constraint on a uniform grid at ``rate`` Hz (at most ``cap``
    samples) plus ``per_span`` samples in every knot span of positive length, both ends, with
    that span (so both one-sided values at each knot)."""
    tf = float(spline.duration[0])
    n = int(min(cap, max(2, np.ceil(tf * rate) + 1)))
    knots = spline.knots[0]
    t_uniform = np.linspace(0.0, tf, n)
    last = int(np.flatnonzero(np.diff(knots) > 0)[-1])                  # the last real span
    s_uniform = np.clip(np.searchsorted(knots, t_uniform, side="right") - 1, spline.degree, last)
    t_span, s_span = span_grid(spline, per_span)
    t = np.concatenate([t_uniform, t_span])
    span = np.concatenate([s_uniform, s_span])
    prof = stable_profile(problem, spline, t, span)
    out = []
    for c in problem.constraints:
        with np.errstate(invalid="ignore"):
            r = np.abs(c.ratio(prof)[0])
        out.append(float(np.where(np.isnan(r), np.inf, r).max()))
    return np.array(out), len(t)


def assert_certificate_sound(problem, spline, rate):
    cert = certify_spline(problem, spline, rate=rate)
    eff = max(rate, 400.0 / float(spline.duration[0]))
    peaks, n = fine_peaks(problem, spline, 25.0 * eff)
    sampled = cert.evaluation.utilisation[0]
    for name, peak, bound, samp in zip(problem.names, peaks, cert.bound, sampled):
        assert samp <= bound * (1 + 1e-12) + 1e-15, (name, samp, bound)
        assert peak <= bound * (1 + 1e-9) + 1e-12, (name, peak, bound, cert.samples, n)
    if cert.passed:
        assert peaks.max() <= 1.0 + 1e-9
    return cert, peaks


def tight_force_problem():
    """The precision hexapod made fast (100 mm/s, 3000 mm/s^2, 1e5 mm/s^3) with its force limit
    at 16 N, just above the 14.8 N that the static load alone puts on leg 5."""
    text = shipped_config_text("precision")
    for old, new in (("force = 80.0", "force = 16.0"), ("velocity = 10.0", "velocity = 100.0"),
                     ("acceleration = 100.0", "acceleration = 3000.0"),
                     ("jerk = 2000.0", "jerk = 100000.0")):
        assert old in text
        text = text.replace(old, new)
    config = parse_config(text, "tight.toml")
    return make_problem(config, build_mechanism(config))


def test_a_static_load_near_the_force_limit_is_certified_on_a_coarse_grid(monkeypatch):
    """With the static load taking most of the force limit, the margin between the sampled
    force and the limit is small; a first-order bound between samples (excess ~ h) needs a
    grid about 8 times finer than the second-order one (excess ~ h^2) to prove it (guide:
    414 samples against 3,249). The certificate on the coarse grid holds against the fine
    independent check."""
    from hexaplan.constraints.actuator import Force
    from hexaplan.optimize.refine import straight_line

    problem = tight_force_problem()
    k = problem.names.index("force")
    spline = decode(problem.layout, straight_line(problem, 0.5))
    cert, peaks = assert_certificate_sound(problem, spline, 50.0)
    assert cert.passed and 0.98 < peaks[k] <= cert.bound[k] < 1.0
    assert cert.samples < 1500, cert.samples
    monkeypatch.setattr(Force, "curvature_bound", lambda self, prof, ib: None)
    first_order = certify_spline(problem, spline, rate=50.0)
    assert first_order.passed and first_order.samples > 5 * cert.samples, first_order.samples


def test_the_force_bound_is_as_tight_on_a_machine_a_hundred_times_smaller():
    """The same slow motion on the paper's machine and on one a hundred times smaller (in
    mm and in grams): the certified force is its sampled peak plus as little on both, since
    the bound uses the scaled Jacobian (the small machine's certified force was 0.77 of its
    limit for a sampled 0.66; the fine check holds it sound)."""
    from hexaplan.optimize.refine import straight_line

    for problem in (problem_of(None), scaled_pap(0.01)):
        k = problem.names.index("force")
        spline = decode(problem.layout, straight_line(problem, 50.0))
        cert, peaks = assert_certificate_sound(problem, spline, 25.0)
        assert cert.passed and cert.rounds == 0
        assert 0.6 < peaks[k] <= cert.bound[k] < peaks[k] + 1e-3, (peaks[k], cert.bound[k])


def test_smooth_curve_with_clustered_knots_is_certified(problem):
    """The construction of the property test: knot insertion keeps the curve (checked against
    scipy), and a slow smooth curve with knots 1 us apart is certified (so the property test
    sees passing cases), while a perturbation of one control point by 1 um is not."""
    lay = problem.layout
    tf = 40.0
    knots = 25.0004 + 1e-6 * np.arange(lay.n_free)
    free = smooth_spline_control(lay, knots, tf)
    spline = make_spline(lay, free[None], knots[None], [tf])
    quintic = BSpline(np.array([0.0] * 6 + [tf] * 6), np.array([lay.start] * 3 + [lay.goal] * 3), 5)
    mine = BSpline(spline.knots[0], spline.control[0], 5)
    t = np.linspace(0, tf, 777)
    np.testing.assert_allclose(mine(t), quintic(t), atol=1e-12)
    assert np.all((free >= lay.lower[:30].reshape(5, 6) - 1e-15)
                  & (free <= lay.upper[:30].reshape(5, 6) + 1e-15))
    cert, peaks = assert_certificate_sound(problem, spline, 97.3)
    assert cert.passed
    bumped = free.copy()
    bumped[2, 0] += 1e-6                                   # 1 um in x
    cert, peaks = assert_certificate_sound(problem, make_spline(lay, bumped[None], knots[None], [tf]), 97.3)
    assert not cert.passed and peaks.max() > 1.0


def exact_pose_derivative(spline, t: float, span: int, order: int) -> np.ndarray:
    """The ``order``-th pose derivative of the spline its floating-point knots and control
    points define, in exact rational arithmetic (derivative control points, then de Boor)."""
    from fractions import Fraction

    p = spline.degree
    K = [Fraction(float(v)) for v in spline.knots[0]]
    q = [[Fraction(float(v)) for v in row] for row in spline.control[0]]
    for k in range(1, order + 1):
        q = [[(p - k + 1) * (q[i + 1][c] - q[i][c]) / (K[i + p + 1] - K[i + k])
              if K[i + p + 1] != K[i + k] else Fraction(0) for c in range(6)]
             for i in range(len(q) - 1)]
    kk, deg, m, T = K[order: len(K) - order], p - order, span - order, Fraction(float(t))
    d = [list(q[m - deg + j]) for j in range(deg + 1)]
    for r in range(1, deg + 1):
        for j in range(deg, r - 1, -1):
            i = j + m - deg
            a = (T - kk[i]) / (kk[i + 1 + deg - r] - kk[i])
            d[j] = [(1 - a) * d[j - 1][c] + a * d[j][c] for c in range(6)]
    return np.array([float(v) for v in d[deg]])


def test_independent_evaluator_is_exact_in_microsecond_spans(problem):
    """The fine checks of this file evaluate the spline by :func:`stable_pose_derivatives`:
    within rounding of the exact value, also inside a cluster of knots 1 us apart."""
    lay = problem.layout
    knots = 25.0004 + 1e-6 * np.arange(lay.n_free)
    spline = make_spline(lay, smooth_spline_control(lay, knots, 40.0)[None], knots[None], [40.0])
    jerk_scale = np.abs(stable_pose_derivatives(spline, *span_grid(spline, 8))[:, 3]).max()
    for mu in range(6, 10):                                   # the four spans inside the cluster
        a, b = spline.knots[0, mu], spline.knots[0, mu + 1]
        for t in (a, a + 0.37 * (b - a), b):
            got = stable_pose_derivatives(spline, [t], [mu])[0]
            for order in range(4):
                exact = exact_pose_derivative(spline, t, mu, order)
                assert np.abs(got[order] - exact).max() <= 1e-2 * jerk_scale


def test_spline_derivatives_are_accurate_in_microsecond_spans(problem):
    from hexaplan.trajectory import evaluate

    lay = problem.layout
    knots = 25.0004 + 1e-6 * np.arange(lay.n_free)
    spline = make_spline(lay, smooth_spline_control(lay, knots, 40.0)[None], knots[None], [40.0])
    jerk_scale = np.abs(stable_pose_derivatives(spline, *span_grid(spline, 8))[:, 3]).max()
    worst = {"evaluate": 0.0, "profile": 0.0}
    for mu in range(6, 10):
        a, b = spline.knots[0, mu], spline.knots[0, mu + 1]
        for t in (a, a + 0.37 * (b - a), b):
            direct = evaluate(spline, np.array([[t]]), np.array([[mu]]), order=3)[0, 0]
            sampled = problem.profile(spline, samples_of([t], [mu])).pose[0, 0]
            for order in range(4):
                exact = exact_pose_derivative(spline, t, mu, order)
                worst["evaluate"] = max(worst["evaluate"], float(np.abs(direct[order] - exact).max()))
                worst["profile"] = max(worst["profile"], float(np.abs(sampled[order] - exact).max()))
    # before the fix the error was as large as the jerk itself; now it is far below both the
    # jerk here and the jerk limit (1e-5 of it)
    assert max(worst.values()) <= 1e-2 * jerk_scale, (worst, jerk_scale)
    assert max(worst.values()) <= 1e-5 * problem.constraint("jerk").limit, worst


RATES = st.floats(3.0, 300.0).map(lambda r: round(r, 1) + 0.03)


@st.composite
def clustered_knots(draw, duration, count):
    """``count`` interior knots with every gap 1e-6 .. 1e-2 s, or a cluster and some wide gaps."""
    start = draw(st.floats(0.02, 0.9)) * duration
    gaps = []
    for _ in range(count - 1):
        if draw(st.integers(0, 3)) == 0:
            gaps.append(draw(st.floats(0.01, 0.2)) * duration)
        else:
            gaps.append(10.0 ** draw(st.floats(-6.0, -2.0)))
    knots = start + np.concatenate([[0.0], np.cumsum(gaps)])
    if knots[-1] >= duration * (1 - 1e-6):
        knots = knots * (0.95 * duration / knots[-1])
    return knots


MODES = ("smooth", "smooth-perturbed", "random", "decoded")


@st.composite
def motions(draw, layout, min_time, mode):
    duration = min(layout.upper[-1], min_time * 10.0 ** draw(st.floats(-0.3, 0.8)))
    if mode == "decoded":
        values = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=layout.n_var,
                                        max_size=layout.n_var)))
        x = layout.lower + values * (layout.upper - layout.lower)
        times = x[-layout.n_times:]
        x[-layout.n_times:] = np.maximum(times * duration / times.max(), layout.lower[-1])
        return decode(layout, x)
    n_free = layout.n_free
    size = 6 * n_free
    knots = draw(clustered_knots(duration, n_free))
    lower = layout.lower[:size].reshape(n_free, 6)
    upper = layout.upper[:size].reshape(n_free, 6)
    if mode == "random":
        values = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=size, max_size=size)))
        free = lower + values.reshape(n_free, 6) * (upper - lower)
    else:
        free = smooth_spline_control(layout, knots, duration)
        if mode == "smooth-perturbed":
            amp = 10.0 ** draw(st.floats(-10.0, -4.0))
            noise = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=size, max_size=size)))
            span = np.abs(layout.goal - layout.start)
            free = np.clip(free + amp * noise.reshape(n_free, 6) * span, lower, upper)
    return make_spline(layout, free[None], knots[None], [duration])


_PROBLEMS: dict = {}


def machine_and_floor(name):
    """(problem, lower bound on time) of a shipped machine, built once."""
    if name not in _PROBLEMS:
        config = load_config(None if name == "pap" else name)
        mech = build_mechanism(config)
        _PROBLEMS[name] = (make_problem(config, mech), analyse_task(config, mech).min_time)
    return _PROBLEMS[name]


def certified_means_within_every_limit_everywhere(name, mode, data):
    problem, min_time = machine_and_floor(name)
    spline = data.draw(motions(problem.layout, min_time, mode), label="motion")
    rate = data.draw(RATES, label="rate")
    cert, _ = assert_certificate_sound(problem, spline, rate)
    event(f"{mode}: {'certified' if cert.passed else 'refused'}")


def property_test(examples: int):
    """The property test of the certificate with ``examples`` motions per machine and mode
    (derandomized: the same motions on every run, the first ones shared by both counts)."""
    return settings(max_examples=examples, derandomize=True, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ["pap", "precision"])
@property_test(4)
@given(data=st.data())
def test_certified_means_within_every_limit_everywhere(name, mode, data):
    certified_means_within_every_limit_everywhere(name, mode, data)


@pytest.mark.slow
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ["pap", "precision"])
@property_test(20)
@given(data=st.data())
def test_certified_means_within_every_limit_everywhere_on_many_more_motions(name, mode, data):
    certified_means_within_every_limit_everywhere(name, mode, data)


# ---------------------------------------------------------------------------------------------
# the knot clusters of the issue


def write_solution(path: Path, layout, free, knots, duration) -> Path:
    """A plain solution file (no embedded config: judged on the default machine)."""
    scale = np.array([1000.0] * 3 + [180.0 / np.pi] * 3)
    path.write_text(json.dumps({"control_points": (np.asarray(free) * scale).tolist(),
                                "knots": [float(k) for k in knots], "duration": float(duration)}),
                    encoding="utf-8")
    return path


def cluster_solution(layout, knots, duration, bump):
    """The smooth quintic with ``knots`` inserted and the free control point nearest the cluster
    moved by ``bump`` (SI, per coordinate): smooth away from the cluster, a kink inside it."""
    free = smooth_spline_control(layout, knots, duration)
    free[2] = free[2] + bump
    return free


def read_solution_spline(problem, path):
    from hexaplan.io import read_solution

    return read_solution(path).spline(problem.layout)


def test_export_refuses_five_knots_a_microsecond_apart(tmp_path, problem, capsys):
    lay = problem.layout
    knots = 25.0004 + 1e-6 * np.arange(lay.n_free)
    free = cluster_solution(lay, knots, 60.0, np.array([0.3e-3, 0.0, -0.2e-3, 0.0, 0.0, 0.0]))
    sol = write_solution(tmp_path / "cluster5.json", lay, free, knots, 60.0)
    spline = read_solution_spline(problem, sol)
    # the trap: on the controller's own 250 Hz grid every limit is met ...
    grid = problem.score(problem.profile(spline, samples_at(spline, np.arange(15001) / 250.0)), spline)
    assert grid.utilisation.max() < 1.0
    # ... but inside the cluster the acceleration is far beyond its limit
    t, span = span_grid(spline, 64)
    inside = (t > 25.0003) & (t < 25.0005)
    prof = problem.profile(spline, samples_of(t[inside], span[inside]))
    acc = np.abs(prof.lengths[0, :, 2, :]).max() * 1000.0                    # mm/s^2
    assert acc > 100 * 20.0
    before = sorted(p.name for p in tmp_path.iterdir())
    rc = main(["export", str(sol), "--rate", "250"])
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    line = err.strip()
    assert len(line.splitlines()) == 1 and "Traceback" not in err
    assert "is not certified: between samples" in line or "is infeasible: " in line
    assert "nothing written" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == before              # no setpoints, no tmp
    assert not (tmp_path / "cluster5.setpoints.csv").exists()


def test_a_refusal_quotes_the_excess_itself_when_a_sample_is_past_the_limit(problem):
    """A motion whose own samples break a limit is refused with that sampled value, not with
    the (looser) bound between samples."""
    from hexaplan.errors import UserError
    from hexaplan.export import certify_or_refuse
    from hexaplan.optimize.refine import straight_line

    spline = decode(problem.layout, straight_line(problem, 5.0))       # faster than the floor
    cert = certify_spline(problem, spline, what="fast.json")
    name, peak = cert.evaluation.worst()[0]
    assert not cert.passed and peak > 1.0
    with pytest.raises(UserError) as refused:
        certify_or_refuse(problem, spline, "fast.json")
    assert str(refused.value) == (f"fast.json is infeasible: {name} reaches {peak:.4f} of its "
                                  "limit (at a sample); nothing written")


LIMIT_COLUMNS = (("vel", "velocity"), ("acc", "acceleration"), ("jerk", "jerk"),
                 ("force", "force"))


def csv_exceedances(path: Path, limits) -> dict:
    """{column prefix: largest |value| / limit} over the trajectory CSV, where above 1."""
    with path.open(newline="") as fh:
        header = next(csv.reader(fh))
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    out = {}
    for prefix, key in LIMIT_COLUMNS:
        cols = [k for k, c in enumerate(header) if c.startswith(prefix) and c[len(prefix)].isdigit()]
        assert len(cols) == 6, (prefix, cols)
        peak = float(np.abs(table[:, cols]).max()) / limits[key]
        if peak > 1.0:
            out[prefix] = peak
    return out


def test_evaluate_does_not_call_a_four_knot_cluster_feasible(tmp_path, problem, config, capsys):
    """Four knots 1 us apart around t = 25 s, where a 537.8 Hz sample falls (25 * 537.8 is a
    whole number): the CSV row there lies inside the cluster and shows its jerk."""
    lay = problem.layout
    knots = np.concatenate([25.0 + 1e-6 * np.array([-1.5, -0.5, 0.5, 1.5]), [41.3]])
    free = cluster_solution(lay, knots, 60.0, np.array([1e-3, 0.0, 0.0, 0.0, 0.0, 0.0]))
    sol = write_solution(tmp_path / "cluster4.json", lay, free, knots, 60.0)
    out_csv = tmp_path / "cluster4.csv"
    rc = main(["evaluate", str(sol), "--rate", "537.8", "--out", str(out_csv)])
    out, err = capsys.readouterr()
    assert rc == 0, (out, err)
    limits = {k: config.limits.get(k) for _, k in LIMIT_COLUMNS}
    over = csv_exceedances(out_csv, limits)
    assert over, "the construction must show a limit exceeded in the CSV itself"
    lines = out.splitlines()
    assert not any(l.startswith("feasible") for l in lines), out
    assert any(l.startswith("INFEASIBLE") or l.startswith("NOT CERTIFIED") for l in lines), out


def test_evaluate_says_feasible_only_when_its_csv_agrees(tmp_path, problem, config, capsys):
    """The same smooth quintic without the kink: feasible, and its CSV shows nothing exceeded."""
    lay = problem.layout
    knots = np.concatenate([25.0 + 1e-6 * np.array([-1.5, -0.5, 0.5, 1.5]), [41.3]])
    free = cluster_solution(lay, knots, 60.0, np.zeros(6))
    sol = write_solution(tmp_path / "smooth4.json", lay, free, knots, 60.0)
    out_csv = tmp_path / "smooth4.csv"
    assert main(["evaluate", str(sol), "--rate", "537.8", "--out", str(out_csv)]) == 0
    out, _ = capsys.readouterr()
    limits = {k: config.limits.get(k) for _, k in LIMIT_COLUMNS}
    assert csv_exceedances(out_csv, limits) == {}
    assert any(l.startswith("feasible (certified)") for l in out.splitlines()), out


# ---------------------------------------------------------------------------------------------
# the energy on the certification grid


@pytest.mark.parametrize("n", [2, 3, 4, 17, 18, 33, 34])
def test_interval_weights_integrate_cubics_exactly(n):
    from hexaplan.certify import interval_weights

    x = np.linspace(1.0, 3.5, n)
    w = interval_weights(n, 2.5)
    assert w.sum() == pytest.approx(2.5, rel=1e-14)
    if n > 2:                                       # fourth order: exact up to cubics
        assert w @ x**3 == pytest.approx((3.5**4 - 1.0) / 4.0, rel=1e-13)


def test_pieces_of_a_long_interval_weight_their_shared_sample_once(monkeypatch):
    """An interval split across blocks (pieces share their end sample) integrates as a whole."""
    import hexaplan.certify as certify

    monkeypatch.setattr(certify, "BLOCK", 40)
    problem = problem_of(None)
    spline = decode(problem.layout, fast_x(problem.layout, np.random.default_rng(3), 20.0))
    counts = certify.grid_counts(spline, 50.0)
    assert counts.max() > 40
    t = np.concatenate([s.t[0] for s, _ in certify._blocks(spline, counts)])
    w = np.concatenate([s.weights[0] for s, _ in certify._blocks(spline, counts)])
    assert w.sum() == pytest.approx(float(spline.duration[0]), rel=1e-13)
    assert w @ t**3 == pytest.approx(float(spline.duration[0]) ** 4 / 4.0, rel=1e-12)


def test_the_certified_energy_is_the_integral_of_the_power():
    """The certificate's energies against the absolute, net and regenerative integrals of the
    actuators' power on an independent grid 40 times finer (trapezoidal rule there)."""
    from hexaplan.certify import certify_x

    problem = problem_of(None)
    rng = np.random.default_rng(5)
    for duration in (12.0, 40.0):
        x = fast_x(problem.layout, rng, duration)
        spline = decode(problem.layout, x)
        cert = certify_x(problem, x)
        t, span = span_grid(spline, 40 * 64)
        prof = stable_profile(problem, spline, t, span)
        legs = prof.force[0] * prof.lengths[0, :, 1, :]                         # (s, 6) W
        h = np.diff(t)

        def integral(f):
            return float((0.5 * h * (f[1:] + f[:-1])).sum())

        fine = {"absolute": integral(np.abs(legs).sum(axis=1)),
                "net": integral(np.abs(legs.sum(axis=1))),
                "regenerative": integral(np.maximum(legs, 0.0).sum(axis=1))}
        got = dict(zip(("absolute", "net", "regenerative"), cert.evaluation.energies[0]))
        for kind, value in fine.items():
            # fourth order on the certification's grid except where a power changes sign
            # (|P| has a kink there): random motions change sign often, the sum of six legs'
            # power (net) most; the trapezoidal rule there was off by 2e-5 on the 12 s motion
            rel = 5e-6 if kind == "net" else 5e-7
            assert got[kind] == pytest.approx(value, rel=rel), (duration, kind, got[kind], value)


def test_an_own_constraint_s_broken_rate_bound_never_certifies(problem, monkeypatch):
    """The proof trusts each constraint's rate_bound: a NaN there certified a motion at its
    sampled peak (NaN fell out of the bound's maximum). A NaN bound now reads as no bound (the
    motion is not certified for that limit), a negative or wrongly shaped one is refused,
    naming the constraint."""
    lay = problem.layout
    tf = 40.0
    knots = np.linspace(0.0, tf, lay.n_free + 2)[1:-1]
    spline = make_spline(lay, smooth_spline_control(lay, knots, tf)[None], knots[None], [tf])
    assert certify_spline(problem, spline).passed
    velocity = next(c for c in problem.constraints if c.key == "velocity")
    k = problem.names.index("velocity")
    honest = velocity.rate_bound
    nan = lambda prof, ib: np.full_like(honest(prof, ib), np.nan)  # noqa: E731
    monkeypatch.setattr(velocity, "rate_bound", nan)
    monkeypatch.setattr(velocity, "curvature_bound", nan)
    import hexaplan.certify

    with monkeypatch.context() as m:
        m.setattr(hexaplan.certify, "MAX_ROUNDS", 1)     # no finer grid makes a NaN a bound
        cert = certify_spline(problem, spline)
    assert not cert.passed and cert.bound[k] == np.inf
    monkeypatch.setattr(velocity, "curvature_bound", lambda prof, ib: None)
    monkeypatch.setattr(velocity, "rate_bound", lambda prof, ib: -honest(prof, ib) - 1.0)
    with pytest.raises(UserError, match=r"constraint 'velocity': rate_bound gave a negative bound"):
        certify_spline(problem, spline)
    monkeypatch.setattr(velocity, "rate_bound", lambda prof, ib: honest(prof, ib)[:3])
    with pytest.raises(UserError, match=r"constraint 'velocity': rate_bound gave \(3, 6\); it must"):
        certify_spline(problem, spline)
    monkeypatch.setattr(velocity, "rate_bound", honest)
    monkeypatch.setattr(velocity, "curvature_bound", nan)
    cert = certify_spline(problem, spline)
    assert cert.passed and cert.bound[k] < 1.0                   # the rate bound alone holds
