"""The published samples, interpolated on the planned grid, against the exact evaluation.

The planner publishes q(s) from the quintic Hermite interpolant of the grid's (q, q', q'')
(``sampling.grid_joint_path``), not inverse kinematics at every sample; the exact evaluation
(``evaluate_trajectory``, IK at the samples) must agree with it on the paper's example, on a
refined coarse grid, on a path with a corner and on the UR5e's pose path.
"""

import dataclasses

import numpy as np
import pytest

from tpp_ros import paper, resources
from tpp_ros.planner import plan_path, PlanOptions
from tpp_ros.robot.model import load_robot
from tpp_ros.sampling import _interpolable, evaluate_trajectory, grid_joint_path
from tpp_ros.tools.drives_report import ur5e_poses

DH_ROBOT = load_robot(resources.default_robot_path())
UR5E = load_robot(resources.config_path('ur5e.urdf'))
#: Two Bezier pieces meeting at a corner (the arm stops at the junction, a node twice).
CORNER_PATH = [[0.5, -0.05, 0.3], [0.55, 0.0, 0.35], [0.55, 0.1, 0.4], [0.5, 0.15, 0.4],
               [0.4, 0.15, 0.45], [0.3, 0.1, 0.5], [0.25, 0.0, 0.5]]
CASES = {
    'paper': (DH_ROBOT, paper.CONTROL_POINTS, 1000),
    'paper refined from N = 100': (DH_ROBOT, paper.CONTROL_POINTS, 100),
    'corner': (DH_ROBOT, CORNER_PATH, 1000),
    'ur5e poses': (UR5E, None, 1000),
}
_PLANS = {}


def _plan(name):
    if name not in _PLANS:
        robot, points, grid = CASES[name]
        points = ur5e_poses(robot) if points is None else points
        _PLANS[name] = plan_path(robot, points, PlanOptions(grid_points=grid,
                                                            conventional=False))
    return _PLANS[name]


@pytest.mark.parametrize('name', sorted(CASES))
def test_published_samples_agree_with_the_exact_evaluation(name):
    """Joints to 1e-12 rad, the tool pose to 1e-12, rates and torques to the grid's rounding.

    q'' of the interpolant carries the nodes' rounding of q over h^2 (some 10 ulp / h^2):
    ~1e-9 of the largest q'' at N = 1000.
    """
    plan = _plan(name)
    published = plan.trajectory
    exact = evaluate_trajectory(plan.joint_path, plan.profile.time_law, published.t)
    assert np.array_equal(published.s, exact.s)
    np.testing.assert_allclose(published.q, exact.q, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(published.p, exact.p, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(published.qd, exact.qd, rtol=0.0,
                               atol=1e-10 * np.abs(exact.qd).max())
    np.testing.assert_allclose(published.qdd, exact.qdd, rtol=0.0,
                               atol=1e-8 * np.abs(exact.qdd).max())
    np.testing.assert_allclose(published.tau, exact.tau, rtol=0.0,
                               atol=1e-8 * plan.robot.torque_max.max())
    if name == 'ur5e poses':
        np.testing.assert_allclose(published.orientation, exact.orientation, rtol=0.0,
                                   atol=1e-12)
    else:
        assert published.orientation is None and exact.orientation is None


@pytest.mark.parametrize('name', sorted(CASES))
def test_the_ends_are_the_path_end_configurations_at_rest(name):
    """At t = 0 and t = T: the grid's first and last configurations, bit for bit, at rest."""
    plan = _plan(name)
    tr, grid = plan.trajectory, plan.grid
    assert tr.t[0] == 0.0 and tr.t[-1] == plan.cycle_time
    assert np.array_equal(tr.q[[0, -1]], grid.q[[0, -1]])
    assert not tr.qd[[0, -1]].any()
    # From and to rest the acceleration is q' s_ddot (q'' s_dot^2 vanishes), q' the node's.
    np.testing.assert_array_equal(tr.qdd[[0, -1]],
                                  grid.dq[[0, -1]] * tr.s_ddot[[0, -1], None] + 0.0)


def test_the_interpolant_is_the_nodes_on_the_nodes_and_matches_between():
    """On every node: (q, q', q'') of the node exactly; mid-interval: the exact joint path.

    A junction is a node twice; its s is taken on the later piece's node.
    """
    plan = _plan('ur5e poses')
    grid = plan.grid
    q, dq, ddq = grid_joint_path(grid, grid.s)
    single = np.append(grid.s[:-1] < grid.s[1:], True)
    assert np.array_equal(q[single], grid.q[single])
    assert np.array_equal(dq[single], grid.dq[single])
    assert np.array_equal(ddq[single], grid.ddq[single])
    middle = 0.5 * (grid.s[1:] + grid.s[:-1])
    q, dq, ddq = grid_joint_path(grid, middle)
    exact = plan.joint_path.evaluate(middle)
    np.testing.assert_allclose(q, exact.q, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(dq, exact.dq, rtol=0.0, atol=1e-10 * np.abs(exact.dq).max())
    np.testing.assert_allclose(ddq, exact.ddq, rtol=0.0, atol=1e-8 * np.abs(exact.ddq).max())


def test_a_grid_too_fine_for_the_interpolant_is_sampled_exactly():
    """At N = 10000 the nodes' rounding over h^2 could exceed GRID_QDD_TOL: exact samples."""
    plan = plan_path(DH_ROBOT, paper.CONTROL_POINTS, PlanOptions(grid_points=10000,
                                                                 conventional=False))
    assert not _interpolable(plan.grid, plan.trajectory.s)
    assert _interpolable(_plan('paper').grid, _plan('paper').trajectory.s)
    published = plan.trajectory
    exact = evaluate_trajectory(plan.joint_path, plan.profile.time_law, published.t)
    for name in ('t', 's', 's_dot', 's_ddot', 'p', 'q', 'qd', 'qdd', 'tau'):
        assert np.array_equal(getattr(published, name), getattr(exact, name)), name


def test_a_joint_still_at_both_nodes_does_not_move_between_them():
    """The rounding of a still joint's q (an ulp a node) must not give it a q' (and friction).

    Between two nodes the interpolant's q' of such noise is some ulp / h (4 ulp at h = 1e-3:
    1.7e-12, above STILL_TOL); the joint keeps the node's q' instead.
    """
    plan = _plan('paper')
    grid = plan.grid
    q = grid.q.copy()
    q[:, 0] = 1.5 + 4.0 * np.spacing(1.5) * (np.arange(len(q)) % 2)     # 4 ulp up, down
    dq, ddq = grid.dq.copy(), grid.ddq.copy()
    dq[:, 0] = ddq[:, 0] = 0.0
    still = dataclasses.replace(grid, q=q, dq=dq, ddq=ddq)
    middle = 0.5 * (grid.s[1:] + grid.s[:-1])
    _, dq_mid, _ = grid_joint_path(still, middle)
    assert not dq_mid[:, 0].any()
    assert np.array_equal(dq_mid[:, 1:], grid_joint_path(grid, middle)[1][:, 1:])
