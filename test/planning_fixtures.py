"""Shared planning cases for test_planner.py and test_cli.py: plans computed once per session.

``plan_case(name, grid_points)`` plans one of :data:`CASES` on the default PUMA 560 model and
caches the result for the whole test session (plans are immutable); the helpers compute the
joint torques at the grid nodes from the constraint rows, and relative limit excesses
(``torque_excess`` is :func:`tpp_ros.reference.checks.torque_excess`).
"""

from __future__ import annotations

import functools

import numpy as np

from robots import puma
from tpp_ros import paper
from tpp_ros.branch_ranking import build_branches
from tpp_ros.errors import TppError
from tpp_ros.joint_path import JointPath
from tpp_ros.planner import DEFAULT_GRID_POINTS, plan_path, PlanOptions
from tpp_ros.reference.checks import torque_excess  # noqa: F401 (re-exported)

ROBOT = puma()

#: Paths planned by the tests: the paper's Bezier and straight line, two random reachable
#: Beziers (found by seeded sampling near the paper's workspace; the first has a tangent
#: switching point, the second a zero-inertia point).
CASES = {
    'paper_bezier': paper.CONTROL_POINTS,
    'paper_line': paper.CONTROL_POINTS[[0, 3]],
    'random_tangent': np.array([[0.51, -0.056, 0.082], [0.761, -0.316, 0.028],
                                [0.463, 0.069, -0.17], [0.269, -0.312, -0.195]]),
    'random_zero_inertia': np.array([[0.249, -0.158, 0.365], [0.288, -0.162, -0.15],
                                     [0.427, -0.165, 0.422], [0.3, 0.192, 0.141]]),
}
CASE_NAMES = list(CASES)


@functools.lru_cache(maxsize=None)
def plan_case(name: str, grid_points: int = DEFAULT_GRID_POINTS, conventional: bool = True):
    """Plan case ``name`` on ``grid_points`` intervals (cached for the session)."""
    return plan_path(ROBOT, CASES[name], PlanOptions(grid_points=grid_points,
                                                     conventional=conventional))


def node_rows(plan):
    """Scaled row values c u + b x + g at both ends of every interval, (K, R) each.

    The left end uses the interval's u_left at node k, the right end its u_right at node
    k + 1 (the acceleration may jump at a node).
    """
    rows, law, x = plan.rows, plan.profile.time_law, plan.profile.x
    left = rows.c[:-1] * law.u_left[:, None] + rows.b[:-1] * x[:-1, None] + rows.g[:-1]
    right = rows.c[1:] * law.u_right[:, None] + rows.b[1:] * x[1:, None] + rows.g[1:]
    return left, right


def node_torques(plan):
    """Joint torques (N m) at both ends of every interval, from the rows: (K, n) each."""
    left, right = node_rows(plan)
    torque = plan.rows.is_torque
    scale = plan.rows.scale[torque]
    return left[:, torque] * scale, right[:, torque] * scale


def limit_excess(value, lo, hi):
    """How far ``value`` lies outside [lo, hi], relative to the limit's size (<= 0 inside)."""
    value = np.asarray(value, dtype=float)
    return np.maximum((value - hi) / np.abs(hi), (lo - value) / np.abs(lo))


def assert_built_together_as_alone(robot, path, grid, names, tol):
    """build_branches on ``grid`` gives each branch JointPath.build's samples, or its refusal.

    Samples (s, p, q, q', q'') agree to ``tol`` (relative and absolute); a refused branch has
    the same words. Returns (built, failures, {name: samples built alone}).
    """
    built, failures = build_branches(robot, path, grid, names)
    assert set(built) | set(failures) == set(names) and not set(built) & set(failures)
    alone = {}
    for branch in names:
        try:
            _, alone[branch] = JointPath.build(robot, path, grid.s, branch, grid.piece)
        except TppError as exc:
            assert failures[branch].describe() == exc.describe()
            continue
        together = built[branch][1]
        assert built[branch][0].branch == branch
        for field in ('s', 'p', 'q', 'dq', 'ddq'):
            np.testing.assert_allclose(getattr(together, field), getattr(alone[branch], field),
                                       rtol=tol, atol=tol)
    return built, failures, alone
