"""Planning a 6-joint pose path from where the arm is (UR5e): the branch it is on, the approach.

The branch starts of every IK branch are built together (``approach.branch_starts``); these
tests check that this finds the branch the arm is on, that the plan from there is the plan of
that branch given by name (the same cycle time, to the bit), and the approach and refusal
away from the start.
"""

from functools import lru_cache

import numpy as np
import pytest

from tpp_ros.approach import ApproachedPlan, branch_starts
from tpp_ros.errors import TppError
from tpp_ros.joint_path import branch_names, JointPath
from tpp_ros.planner import plan_path, PlanOptions, task_path
from tpp_ros.resources import default_robot_path
from tpp_ros.robot.model import load_robot
from tpp_ros.tools.drives_report import ur5e_poses

GRID = 200


@lru_cache(maxsize=None)
def ur5e():
    robot = load_robot(default_robot_path().parent / 'ur5e.urdf')
    return robot, ur5e_poses(robot)


@lru_cache(maxsize=None)
def auto_plan():
    robot, poses = ur5e()
    return plan_path(robot, poses, PlanOptions(grid_points=GRID, conventional=False))


def options(**kw):
    return PlanOptions(grid_points=GRID, conventional=False, **kw)


def test_branch_starts_are_each_branch_built_alone():
    robot, poses = ur5e()
    path = task_path(robot, poses)
    starts = branch_starts(robot, path, GRID)
    assert [s.name for s in starts] == branch_names(robot)
    grid = path.grid(100)
    for start in starts:
        try:
            _, samples = JointPath.build(robot, path, grid.s, start.name, grid.piece)
        except TppError as exc:
            assert start.q is None and start.error.kind == exc.kind
            continue
        assert start.error is None
        np.testing.assert_allclose(start.q, samples.q[0], rtol=0.0, atol=1e-12)


@pytest.mark.parametrize('rank', [0, -1])
def test_plan_from_a_branch_start_is_that_branch_planned(rank):
    """The fastest and the slowest branch: from its start the plan follows that branch."""
    robot, poses = ur5e()
    ranked = sorted((b for b in auto_plan().branches if b.cycle_time is not None),
                    key=lambda b: b.cycle_time)
    name = ranked[rank].name
    given = plan_path(robot, poses, options(branch=name))
    q0 = given.trajectory.q[0]
    plan = plan_path(robot, poses, options(start_configuration=tuple(q0 + 0.003)))
    assert plan.joint_path.branch == name
    assert plan.cycle_time == given.cycle_time
    np.testing.assert_array_equal(plan.trajectory.q, given.trajectory.q)


def test_away_from_the_start_refused_then_approached():
    robot, poses = ur5e()
    plan = auto_plan()
    q_now = plan.trajectory.q[0].copy()
    q_now[5] += 0.3                                     # wrist_3 turned away
    with pytest.raises(TppError) as info:
        plan_path(robot, poses, options(start_configuration=tuple(q_now)))
    assert info.value.kind == 'invalid_input'
    assert 'not at the path start' in info.value.reason
    assert robot.joint_names[5] in info.value.reason
    assert '-0.3000 rad (beyond 0.01)' in info.value.reason
    approached = plan_path(robot, poses, options(start_configuration=tuple(q_now),
                                                 approach='plan'))
    assert isinstance(approached, ApproachedPlan)
    traj = approached.trajectory
    np.testing.assert_allclose(traj.q[0], q_now, rtol=0.0, atol=1e-12)
    assert np.all(np.diff(traj.t) > 0.0)
    assert approached.approach_time > 0.0
    assert approached.path_time == pytest.approx(plan.cycle_time, rel=1e-12)
    # The approach ends at rest where the path starts.
    k = int(np.searchsorted(traj.t, approached.approach_time))
    np.testing.assert_allclose(traj.q[k], plan.trajectory.q[0], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(traj.qd[k], 0.0, atol=1e-9)


def _puma():
    robot = load_robot(default_robot_path())
    return robot, np.array([[0.18, -0.5131, 0.582], [0.3293, -0.3256, 0.4899]])  # 4 branches


@pytest.mark.parametrize('arm', ['ur5e', 'puma'])
def test_quick_branch_at_start_agrees_with_the_full_search(arm, monkeypatch):
    """From every branch's start the quick answer is the full search's, to the bit."""
    import tpp_ros.approach as approach
    robot, points = ur5e() if arm == 'ur5e' else _puma()
    starts = [s for s in branch_starts(robot, task_path(robot, points), GRID) if s.q is not None]
    assert len(starts) >= 4
    for start in starts:
        q_now = tuple(start.q + 0.004)
        quick = plan_path(robot, points, options(start_configuration=q_now))
        with monkeypatch.context() as patch:
            patch.setattr(approach, '_plan_at_start', lambda *args: None)
            full = plan_path(robot, points, options(start_configuration=q_now))
        assert quick.joint_path.branch == full.joint_path.branch == start.name
        assert quick.cycle_time == full.cycle_time
        np.testing.assert_array_equal(quick.trajectory.q, full.trajectory.q)


def test_quick_branch_at_start_leaves_the_rest_to_the_full_search(monkeypatch):
    """Away from every start, the full search answers (here: the refusal naming offsets)."""
    import tpp_ros.approach as approach
    robot, points = _puma()
    calls = []
    original = approach.branch_starts

    def counted(*args):
        calls.append(args)
        return original(*args)

    monkeypatch.setattr(approach, 'branch_starts', counted)
    start = branch_starts(robot, task_path(robot, points), GRID)[0]
    plan_path(robot, points, options(start_configuration=tuple(start.q)))
    assert not calls                                  # at a start: the quick answer
    with pytest.raises(TppError, match='not at the path start'):
        plan_path(robot, points, options(start_configuration=tuple(start.q + 0.05)))
    assert len(calls) == 1
