"""Evidence for the certification (hexaplan.certify): its bounds really bound, and what it
certifies really stays within every limit.

* **The derivative bounds.** On each sub-interval ``[t_j, t_{j+1}]`` of a knot span the
  certification uses, for every constraint, ``D1 >= |r'|`` (``rate_bound``) and, where given,
  ``D2 >= |r''|`` (``curvature_bound``). For random fast motions (0.5-4 s) on the default
  machine, the two example machines, other Euler conventions and other spline degrees, every
  secant slope and every second difference of the ratio on a grid 100 times finer inside each
  sub-interval is compared with them: by the mean value theorem a secant slope is a value of
  ``r'`` and a second difference over ``dt^2`` a value of ``r''`` somewhere in the window, so
  neither may exceed the bound.
* **The certificate.** A property test (hypothesis, derandomized): splines with knots drawn
  1e-6 .. 1e-2 s apart (built with ``make_spline``, exact knots: smooth quintics with clustered
  knots inserted, slightly perturbed or not, and random control points) and decision vectors
  through ``decode``, certified at random odd rates. An independent check on a much finer grid
  that contains every knot from both sides (each span sampled with its own span index) never
  finds a ratio above the certified utilisation, so whenever ``certify_spline(...).passed``
  no limit is exceeded anywhere.
* **The knot clusters of the issue.** An in-bounds solution whose five interior knots lie 1 us
  apart at 25.0004 s of 60 s looks fine on the controller's 250 Hz grid but accelerates far
  beyond the limit inside the cluster: ``hexaplan export`` refuses it and writes nothing. With
  four knots 1 us apart, ``hexaplan evaluate --rate 537.8`` does not call feasible a motion
  whose own CSV shows a limit exceeded.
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

from hexaplan.certify import certify_spline, certify_x
from hexaplan.certify.bounds import IntervalBounds, pose_derivative_bounds
from hexaplan.cli import main
from hexaplan.config import load_config, parse_config, shipped_config_text
from hexaplan.mechanism import build_mechanism
from hexaplan.problem import make_problem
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
    fine = problem.profile(spline, samples_of(tf, np.repeat(span[:-1][wide], FINE + 1)))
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
    uniform = samples_at(spline, np.linspace(0.0, tf, n))
    t_span, s_span = span_grid(spline, per_span)
    t = np.concatenate([uniform.t[0], t_span])
    span = np.concatenate([uniform.span[0], s_span])
    prof = problem.profile(spline, samples_of(t, span))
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


def test_smooth_curve_with_clustered_knots_is_certified(problem):
    """The construction of the property test: knot insertion keeps the curve (checked against
    scipy), and a slow smooth curve with knots 1 us apart is certified (so the property test
    sees passing cases), while a perturbation of one control point by 1 um is not."""
    lay = problem.layout
    tf = 40.0
    knots = 25.0004 + 1e-6 * np.arange(5)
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


RATES = st.floats(3.0, 300.0).map(lambda r: round(r, 1) + 0.03)


@st.composite
def clustered_knots(draw, duration):
    """Five interior knots with every gap 1e-6 .. 1e-2 s, or a cluster and some wide gaps."""
    start = draw(st.floats(0.02, 0.9)) * duration
    gaps = []
    for _ in range(4):
        if draw(st.integers(0, 3)) == 0:
            gaps.append(draw(st.floats(0.01, 0.2)) * duration)
        else:
            gaps.append(10.0 ** draw(st.floats(-6.0, -2.0)))
    knots = start + np.concatenate([[0.0], np.cumsum(gaps)])
    if knots[-1] >= duration * (1 - 1e-6):
        knots = knots * (0.95 * duration / knots[-1])
    return knots


@st.composite
def motions(draw, layout, min_time):
    mode = draw(st.sampled_from(["smooth", "smooth-perturbed", "random", "decoded"]))
    duration = min(layout.upper[-1], min_time * 10.0 ** draw(st.floats(-0.3, 0.8)))
    if mode == "decoded":
        values = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=layout.n_var,
                                        max_size=layout.n_var)))
        x = layout.lower + values * (layout.upper - layout.lower)
        times = x[-layout.n_times:]
        x[-layout.n_times:] = np.maximum(times * duration / times.max(), layout.lower[-1])
        return mode, decode(layout, x)
    knots = draw(clustered_knots(duration))
    if mode == "random":
        values = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=30, max_size=30)))
        free = (layout.lower[:30] + values * (layout.upper[:30] - layout.lower[:30])).reshape(5, 6)
    else:
        free = smooth_spline_control(layout, knots, duration)
        if mode == "smooth-perturbed":
            amp = 10.0 ** draw(st.floats(-10.0, -4.0))
            noise = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=30, max_size=30)))
            span = np.abs(layout.goal - layout.start)
            free = free + amp * noise.reshape(5, 6) * span
            free = np.clip(free, layout.lower[:30].reshape(5, 6), layout.upper[:30].reshape(5, 6))
    return mode, make_spline(layout, free[None], knots[None], [duration])


@pytest.mark.parametrize("name", ["pap", "precision"])
def test_certified_means_within_every_limit_everywhere(name):
    problem = problem_of(None if name == "pap" else name)
    config = load_config(None if name == "pap" else name)
    min_time = analyse_task(config, problem.mechanism).min_time

    @settings(max_examples=14, derandomize=True, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(motion=motions(problem.layout, min_time), rate=RATES)
    def check(motion, rate):
        mode, spline = motion
        cert, _ = assert_certificate_sound(problem, spline, rate)
        event(f"{mode}: {'certified' if cert.passed else 'refused'}")

    check()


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
    knots = 25.0004 + 1e-6 * np.arange(5)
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
    assert "not certified" in line or "INFEASIBLE" in line
    assert "nothing written" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == before              # no setpoints, no tmp
    assert not (tmp_path / "cluster5.setpoints.csv").exists()


LIMIT_COLUMNS = (("vel", "velocity"), ("acc", "acceleration"), ("jerk", "jerk"),
                 ("force", "force"))


def csv_exceedances(path: Path, limits) -> dict:
    """{column prefix: largest |value| / limit} over the trajectory CSV, where above 1."""
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = {}
    for prefix, key in LIMIT_COLUMNS:
        cols = [c for c in rows[0] if c.startswith(prefix) and c[len(prefix)].isdigit()]
        assert len(cols) == 6, (prefix, cols)
        peak = max(abs(float(r[c])) for r in rows for c in cols) / limits[key]
        if peak > 1.0:
            out[prefix] = peak
    return out


def test_evaluate_does_not_call_a_four_knot_cluster_feasible(tmp_path, problem, config, capsys):
    lay = problem.layout
    knots = np.concatenate([25.0004 + 1e-6 * np.arange(4), [41.3]])
    free = cluster_solution(lay, knots, 60.0, np.array([2e-3, 1e-3, -1e-3, 0.0, 0.0, 0.0]))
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
    knots = np.concatenate([25.0004 + 1e-6 * np.arange(4), [41.3]])
    free = cluster_solution(lay, knots, 60.0, np.zeros(6))
    sol = write_solution(tmp_path / "smooth4.json", lay, free, knots, 60.0)
    out_csv = tmp_path / "smooth4.csv"
    assert main(["evaluate", str(sol), "--rate", "537.8", "--out", str(out_csv)]) == 0
    out, _ = capsys.readouterr()
    limits = {k: config.limits.get(k) for _, k in LIMIT_COLUMNS}
    assert csv_exceedances(out_csv, limits) == {}
    assert any(l.startswith("feasible (certified)") for l in out.splitlines()), out
