"""The plan cache: a repeated request reuses the path, kinematics and dynamics, same answer."""

from dataclasses import replace

import numpy as np
import pytest

from tpp_ros import paper, plan_cache
from tpp_ros.path import path_from_points
from tpp_ros.planner import plan_path, PlanOptions
from tpp_ros.resources import default_robot_path
from tpp_ros.robot.model import load_robot

ROBOT = load_robot(default_robot_path())
#: A branch given: one cache entry per plan (``auto`` adds one for its ranking, see below).
OPTIONS = PlanOptions(grid_points=200, branch='right_up')


@pytest.fixture(autouse=True)
def empty_cache():
    plan_cache.clear()
    yield
    plan_cache.clear()


def test_repeated_request_hits_and_plans_the_same():
    first = plan_path(ROBOT, paper.CONTROL_POINTS, OPTIONS)
    assert plan_cache.STATS == {'hits': 0, 'misses': 1}
    again = plan_path(ROBOT, np.array(paper.CONTROL_POINTS), OPTIONS)
    assert plan_cache.STATS == {'hits': 1, 'misses': 1}
    assert again.cycle_time == first.cycle_time
    assert again.conventional_cycle_time == first.conventional_cycle_time
    np.testing.assert_array_equal(again.trajectory.q, first.trajectory.q)
    assert 'kinematics' not in again.timings and 'kinematics' in first.timings


def test_a_repeated_auto_request_reuses_its_ranking():
    """``auto`` keeps its branch ranking too: the repeat ranks nothing and plans the same."""
    points = [[0.18, -0.5131, 0.582], [0.3293, -0.3256, 0.4899]]   # 4 feasible branches
    options = PlanOptions(conventional=False)
    first = plan_path(ROBOT, points, options)
    assert plan_cache.STATS == {'hits': 0, 'misses': 2}     # the ranking, the chosen branch
    again = plan_path(ROBOT, points, options)
    assert plan_cache.STATS == {'hits': 2, 'misses': 2}
    assert again.joint_path.branch == first.joint_path.branch == 'left_down'
    assert again.cycle_time == first.cycle_time
    assert again.branches == first.branches
    assert sum(b.planned for b in again.branches) == 1
    # Another grid or another ranking grid is another ranking.
    plan_path(ROBOT, points, replace(options, grid_points=999))
    assert plan_cache.STATS['misses'] == 4


def test_equal_robot_hits_changed_robot_or_request_misses():
    plan_path(ROBOT, paper.CONTROL_POINTS, OPTIONS)
    plan_path(load_robot(default_robot_path()), paper.CONTROL_POINTS, OPTIONS)
    assert plan_cache.STATS['hits'] == 1
    heavier = replace(ROBOT, mass=ROBOT.mass * 1.1)
    plan_path(heavier, paper.CONTROL_POINTS, OPTIONS)
    plan_path(ROBOT, paper.CONTROL_POINTS, replace(OPTIONS, grid_points=201))
    moved = np.array(paper.CONTROL_POINTS)
    moved[1, 2] += 1e-3
    plan_path(ROBOT, moved, OPTIONS)
    assert plan_cache.STATS == {'hits': 1, 'misses': 4}


def test_paths_from_points_hit_and_cached_arrays_are_read_only():
    plan_path(ROBOT, path_from_points(paper.CONTROL_POINTS), OPTIONS)
    plan_path(ROBOT, paper.CONTROL_POINTS, OPTIONS)
    assert plan_cache.STATS['hits'] == 1
    (_, state), = plan_cache._entries.values()
    _, _, _, samples, m, _, _ = state
    for array in (m, samples.q, samples.chain.R):
        with pytest.raises(ValueError):
            array[(0,) * array.ndim] = 1.0


def test_bounded():
    for k in range(plan_cache.MAX_ENTRIES + 3):
        pts = np.array(paper.CONTROL_POINTS)
        pts[1, 2] += 1e-3 * k
        plan_path(ROBOT, pts, PlanOptions(grid_points=50, conventional=False))
    assert len(plan_cache._entries) == plan_cache.MAX_ENTRIES
    nodes = sum(n for n, _ in plan_cache._entries.values())
    assert nodes <= plan_cache.MAX_NODES
    plan_path(ROBOT, paper.CONTROL_POINTS,
              PlanOptions(grid_points=plan_cache.MAX_NODES + 1, conventional=False))
    assert sum(n for n, _ in plan_cache._entries.values()) <= plan_cache.MAX_NODES
