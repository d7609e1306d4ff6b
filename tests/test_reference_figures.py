"""SPEC's reference figures for the default task: any correct implementation reproduces them."""

import numpy as np
import pytest

from hexaplan.dynamics import static_forces
from hexaplan.kinematics import leg_lengths
from hexaplan.task import analyse_task
from hexaplan.units import MM, pose_to_si

START_MM = [1312.99, 1312.90, 1312.90, 1312.99, 1312.73, 1312.73]
GOAL_MM = [1367.63, 1371.03, 1300.16, 1445.92, 1269.20, 1244.05]


def test_leg_lengths_at_start_and_goal(config, mech):
    np.testing.assert_allclose(leg_lengths(mech, pose_to_si(config.task.start)) / MM, START_MM, atol=0.01)
    np.testing.assert_allclose(leg_lengths(mech, pose_to_si(config.task.goal)) / MM, GOAL_MM, atol=0.01)


def test_static_force_at_home_is_about_1824_newton(config, mech):
    tau = static_forces(mech, pose_to_si(config.task.home))
    np.testing.assert_allclose(tau, 1824.5, atol=1.0)


def test_lower_bounds(config, mech):
    rep = analyse_task(config, mech)
    assert rep.min_time_leg == 3
    assert rep.travel[3] / MM == pytest.approx(132.93, abs=0.01)
    assert rep.min_time == pytest.approx(9.74, abs=0.01)
    assert rep.min_jerk / MM == pytest.approx(0.0197, abs=0.00005)


def test_straight_line_energies_match_spec(problem):
    """SPEC: a straight-line move with the default masses: 630 J absolute, 150 J net, 390 J
    regenerative (control points evenly spaced on the segment)."""
    lay = problem.layout
    ctrl = np.linspace(lay.start, lay.goal, lay.n_free + 2)[1:-1]
    x = np.concatenate([ctrl.ravel(), [2.0, 4.0, 6.0, 8.0, 10.0, 40.0]])
    ev = problem.evaluate_dense(x, rate=1000.0)
    np.testing.assert_allclose(ev.energies[0], [630.0, 150.0, 390.0], rtol=0.01)
