"""Switching points: the planner's agree with the paper's characterisation (Eq. 24-25)."""

import dataclasses

import numpy as np
import pytest

from tpp_ros import paper
from tpp_ros.planner import plan_path, PlanOptions
from tpp_ros.planning.phase_plane import time_optimal_profile
from tpp_ros.reference.tangency import active_pair, tangency_residual
from tpp_ros.resources import default_robot_path
from tpp_ros.robot.model import load_robot


@pytest.fixture(scope='module')
def curve_plan():
    return plan_path(load_robot(default_robot_path()), paper.CONTROL_POINTS)


@pytest.fixture(scope='module')
def line_plan():
    return plan_path(load_robot(default_robot_path()), paper.CONTROL_POINTS[[0, 3]])


def test_tangent_switching_point_satisfies_eq25(curve_plan):
    """At a reported tangent point, A1 x + A2 of its active pair changes sign (Eq. 25)."""
    tangents = [p for p in curve_plan.profile.switching_points if p.kind == 'tangent']
    assert tangents, 'the paper example has a tangent switching point'
    for point in tangents:
        k = point.index
        pair = active_pair(curve_plan.rows, k)
        x_pair, residual = tangency_residual(curve_plan.rows, *pair)
        # The pair's curve is the maximum-velocity curve there ...
        np.testing.assert_allclose(x_pair[k - 3:k + 4], curve_plan.profile.mvc[k - 3:k + 4],
                                   rtol=1e-9)
        # ... and Eq. 25 has its root within one grid interval of the reported point.
        window = residual[k - 1:k + 3]
        assert np.sign(window).min() < 0.0 < np.sign(window).max()
        # Away from it, the condition does not hold.
        assert abs(residual[k - 50]) > 10.0 * abs(residual[k])


def test_tangent_point_touches_the_curve(curve_plan):
    """The optimal profile reaches the maximum-velocity curve at the tangent point only."""
    prof = curve_plan.profile
    (point,) = [p for p in prof.switching_points if p.kind == 'tangent']
    k = point.index
    assert prof.x[k] == pytest.approx(prof.mvc_grid[k], rel=1e-9)
    far = np.abs(prof.s - prof.s[k]) > 0.05
    assert (prof.x[far] < prof.mvc[far] * (1.0 - 1e-4)).all()


def test_zero_inertia_point_on_the_line(line_plan):
    """The straight line's switching point is where some m_i(s) crosses zero."""
    points = [p for p in line_plan.profile.switching_points if p.kind == 'zero_inertia']
    assert len(points) == 1
    k = points[0].index
    m = line_plan.m
    crossing = np.flatnonzero(np.diff(np.sign(m), axis=0).any(axis=1))
    assert np.min(np.abs(crossing - k)) <= 2
    # The profile touches the curve there.
    assert line_plan.profile.x[k] == pytest.approx(line_plan.profile.mvc_grid[k], rel=1e-9)


def test_switching_points_are_grid_independent(curve_plan):
    """Refining the grid moves the switching points by less than the coarse spacing."""
    options = PlanOptions(grid_points=4000, conventional=False)
    fine = plan_path(curve_plan.robot, paper.CONTROL_POINTS, options)
    coarse = [(p.kind, p.s) for p in curve_plan.profile.switching_points]
    fine_points = [(p.kind, p.s) for p in fine.profile.switching_points]
    assert [k for k, _ in coarse] == [k for k, _ in fine_points]
    spacing = curve_plan.path_length / 1000
    for (_, a), (_, b) in zip(coarse, fine_points):
        assert abs(a - b) < 3.0 * spacing


def test_switching_points_named_when_asked(curve_plan):
    """The points are named on first access: the same ones as the plan's.

    A copy of the profile (as the drive rows' planner makes) names the same ones, and a
    profile planned without them has none.
    """
    grid = curve_plan.nodes
    again = time_optimal_profile(curve_plan.rows, corner_nodes=grid.stop_nodes,
                                 junction_nodes=grid.junction_nodes)
    assert again.switching_points == curve_plan.profile.switching_points
    copy = dataclasses.replace(again, mvc=again.mvc.copy())
    assert copy.switching_points == again.switching_points
    unnamed = time_optimal_profile(curve_plan.rows, corner_nodes=grid.stop_nodes,
                                   junction_nodes=grid.junction_nodes, switching_points=False)
    assert unnamed.switching_points == ()
    np.testing.assert_array_equal(unnamed.x, again.x)
