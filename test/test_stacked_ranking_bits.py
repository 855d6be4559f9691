"""The stacked ranking gives each branch's own plan to the bit; the PUMA branches in one pass.

``rank_stacked`` lays the branches' rows end to end (branch_ranking.py) with each segment's
own steps and its ends at rest (``steps`` and ``rest_nodes`` of time_optimal_profile): its
time and row error per branch are then those of the branch planned alone on the same grid,
exactly, on a ranking grid and on a requested one, with stops inside the path too.
``Puma3rGeometry.branches`` solves all four closed-form branches at once, each as
``branch`` has it, and ``auto``'s order is the least travel first. The stacked build's
arrays go to the ranking as they are; the kept 3x3 inverse is the same Jacobians' own.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from planning_fixtures import ROBOT
import pytest

from tpp_ros import planner
from tpp_ros.branch_ranking import build_branches, rank_stacked, stacked_samples
from tpp_ros.joint_path import branch_names, task_of
from tpp_ros.path import path_from_points
from tpp_ros.planner import PlanOptions
from tpp_ros.robot.chain import inverse3
from tpp_ros.robot.inverse_kinematics import Puma3rGeometry, PUMA_BRANCHES
from tpp_ros.robot.robot_kinematics import coarse_nodes, smallest_singular_value3, travel

FAST = PlanOptions(conventional=False)
PATHS = {
    'line_four_branches': [[0.18, -0.5131, 0.582], [0.3293, -0.3256, 0.4899]],
    'bezier_left_up_slow': [[0.1598, -0.5951, 0.4508], [-0.1684, -0.0183, 0.5869],
                            [-0.6882, -0.5696, 0.6392], [-0.0773, -0.4539, 0.5385]],
    # Two Bezier pieces meeting at a corner: the arm stops inside the path.
    'corner': [[0.5, -0.05, 0.3], [0.55, 0.0, 0.35], [0.55, 0.1, 0.4], [0.5, 0.15, 0.4],
               [0.4, 0.15, 0.45], [0.3, 0.1, 0.5], [0.25, 0.0, 0.5]],
}


@pytest.mark.parametrize('intervals', [planner.RANK_GRID_POINTS, 1000])
@pytest.mark.parametrize('name', list(PATHS))
def test_each_stacked_segment_is_its_branch_planned_alone(name, intervals):
    path = path_from_points(np.array(PATHS[name], dtype=float))
    grid = path.grid(intervals)
    built, _ = build_branches(ROBOT, path, grid, branch_names(ROBOT))
    ranking = rank_stacked(ROBOT, grid, {n: samples for n, (_, samples) in built.items()})
    assert len(ranking.times) >= 2
    options = replace(FAST, grid_points=intervals)
    for branch, found in ranking.times.items():
        assert found == planner._grid_time(ROBOT, path, options, branch, built[branch])


def test_the_closed_form_branches_in_one_pass_are_each_branch():
    rng = np.random.default_rng(7)
    points = rng.uniform([-0.7, -0.7, -0.2], [0.7, 0.7, 0.8], (257, 3))
    geometry = Puma3rGeometry(ROBOT, points)
    together = geometry.branches(list(PUMA_BRANCHES))
    for q, name in zip(together, PUMA_BRANCHES):
        np.testing.assert_array_equal(q, geometry.branch(name).q)


@pytest.mark.parametrize('name', list(PATHS))
def test_auto_candidates_are_every_branch_least_travel_first(name):
    path = path_from_points(np.array(PATHS[name], dtype=float))
    grid = path.grid(300)
    task = task_of(path, grid.s, grid.piece)
    candidates = list(ROBOT.kinematics.candidates(task, grid.s, 'auto'))
    geometry = Puma3rGeometry(ROBOT, task.p)
    assert sorted(n for n, _ in candidates) == sorted(PUMA_BRANCHES)
    every = coarse_nodes(len(grid.s))
    travels = [round(travel(q[every]), 9) for _, q in candidates]
    assert travels == sorted(travels)
    for branch, q in candidates:
        np.testing.assert_array_equal(q, geometry.branch(branch).q)


def test_the_stacked_samples_of_a_build_are_its_pass_or_else_joined():
    """stacked_samples: all of a build's branches in order are its pass's arrays, as laid.

    Any other selection (a subset, another order) is the samples joined; both are the
    branches' own numbers end to end.
    """
    path = path_from_points(np.array(PATHS['line_four_branches'], dtype=float))
    grid = path.grid(planner.RANK_GRID_POINTS)
    built, _ = build_branches(ROBOT, path, grid, branch_names(ROBOT))
    names = list(built)
    assert len(names) >= 3
    for chosen in (names, names[::-1], names[1:]):
        samples = [built[n][1] for n in chosen]
        q, dq, ddq, frames = stacked_samples(samples)
        for got, field in ((q, 'q'), (dq, 'dq'), (ddq, 'ddq')):
            np.testing.assert_array_equal(
                got, np.concatenate([getattr(x, field) for x in samples]))
        np.testing.assert_array_equal(frames.o, np.concatenate([x.chain.o for x in samples],
                                                               axis=-1))
    whole = stacked_samples([built[n][1] for n in names])
    assert all(np.shares_memory(a, b) for a, b in zip(whole[:3], (
        built[names[0]][1].q, built[names[0]][1].dq, built[names[0]][1].ddq)))


def test_the_kept_3x3_inverse_is_the_adjugate_of_the_same_jacobians():
    """DHKinematics: the singular values' inverse serves q' only for the same Jacobians."""
    kin = ROBOT.kinematics
    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 3, 50))
    other = J.copy()
    np.testing.assert_array_equal(kin.smallest_singular_value(J), smallest_singular_value3(J))
    np.testing.assert_array_equal(kin.inverse(J), inverse3(J)[0])
    other[0, 0] += 1.0
    kin.smallest_singular_value(J)
    np.testing.assert_array_equal(kin.inverse(other), inverse3(other)[0])
