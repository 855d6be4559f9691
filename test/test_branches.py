"""``auto`` is the fastest feasible IK branch; planning from a start configuration, the approach.

(a) On random reachable paths with several feasible branches (lines and Beziers of the
    default PUMA, found by seeded sampling), ``auto``'s cycle time is the best of the
    branches each planned alone, to 1e-4 relative, and each branch's agrees with the
    independent LP reference; (b) a path whose least-travel branch cannot hold the arm is
    planned on another; (c) a refusal names every branch; (d) a start configuration selects
    the branch it is on; away from the start 'refuse' names each joint's offset and 'plan'
    prepends the time-optimal joint-space approach, checked by the reference checks
    (Lagrange-Euler torques on a finer resampling) and the controller's checks.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from planning_fixtures import assert_built_together_as_alone, ROBOT
import pytest

from tpp_ros import paper
from tpp_ros import planner
from tpp_ros.approach import ApproachedPlan, JointLine, plan_approach
from tpp_ros.branch_ranking import rank_stacked, ranking_grid
from tpp_ros.errors import HoldingError, TppError
from tpp_ros.joint_path import branch_names, JointPath
from tpp_ros.path import path_from_points
from tpp_ros.planner import plan_path, plan_request, PlanOptions
from tpp_ros.reference.checks import check_plan, check_refusal, torque_excess
from tpp_ros.reference.lp_solver import reference_cycle_time
from tpp_ros.robot.kinematics import forward_kinematics

FAST = PlanOptions(conventional=False)
#: Random paths (seeded sampling in x, y in -0.7..0.7, z in -0.5..0.7 m) on which two or more
#: branches are feasible and the least-travel branch is 1.3-2.9 times slower than the fastest.
SEVERAL = {
    'line_left_up_slow': [[-0.6006, 0.3173, 0.3869], [-0.2785, 0.2716, 0.5671]],
    'line_right_down_slow': [[0.2757, -0.2254, 0.5944], [0.6525, -0.1459, 0.4883]],
    'line_four_branches': [[0.18, -0.5131, 0.582], [0.3293, -0.3256, 0.4899]],
    'bezier_right_down_slow': [[0.165, -0.3631, 0.5742], [0.6096, 0.3157, 0.6026],
                               [0.1836, -0.1263, 0.5877], [0.526, -0.4443, 0.1784]],
    'bezier_left_up_slow': [[0.1598, -0.5951, 0.4508], [-0.1684, -0.0183, 0.5869],
                            [-0.6882, -0.5696, 0.6392], [-0.0773, -0.4539, 0.5385]],
}
#: A line whose least-travel branch (right_down) cannot hold the arm at its start
#: (joint_2 would need -138.5 N m of its 130); right_up plans it.
HOLDING_LINE = [[0.657, 0.42, 0.2697], [-0.2743, 0.2267, 0.5335]]


def each_branch(points, options=FAST):
    """{name: Plan or TppError} of every branch planned alone."""
    out = {}
    for name in branch_names(ROBOT):
        try:
            out[name] = plan_path(ROBOT, points, replace(options, branch=name))
        except TppError as exc:
            out[name] = exc
    return out


def least_travel_branch(points):
    """Return the branch the kinematics' own ``auto`` takes first (least joint travel)."""
    path = path_from_points(np.array(points))
    grid = path.grid(200)
    return JointPath.build(ROBOT, path, grid.s, 'auto', grid.piece)[0].branch


@pytest.mark.parametrize('name', list(SEVERAL))
def test_auto_is_the_fastest_branch(name):
    """Auto's cycle time is the least of the branches planned alone (1e-4), ties aside.

    On these paths the least-travel branch is much slower, so the test would fail for it.
    """
    points = SEVERAL[name]
    alone = each_branch(points)
    times = {n: p.cycle_time for n, p in alone.items() if not isinstance(p, TppError)}
    assert len(times) >= 2
    best = min(times.values())
    plan = plan_path(ROBOT, points, FAST)
    assert plan.cycle_time <= best * (1.0 + 1e-4)
    assert times[plan.joint_path.branch] == pytest.approx(plan.cycle_time, rel=1e-12)
    assert times[least_travel_branch(points)] > 1.2 * plan.cycle_time
    check_plan(plan)
    # How each branch fared is reported; the chosen one was planned on the full grid.
    outcomes = {b.name: b for b in plan.branches}
    assert set(outcomes) == set(branch_names(ROBOT))
    assert outcomes[plan.joint_path.branch].planned
    for n, p in alone.items():
        if isinstance(p, TppError):
            assert outcomes[n].error is not None and outcomes[n].cycle_time is None


@pytest.mark.filterwarnings('ignore::RuntimeWarning')
@pytest.mark.parametrize('name', ['line_four_branches', 'bezier_right_down_slow'])
def test_each_branch_agrees_with_the_lp_reference(name):
    """Per feasible branch, the planner's time agrees with the LP reference to 1e-4.

    The LP (its own first-order discretisation, extrapolated from 1000/2000/4000 intervals)
    sees each branch's constraint rows only; ours is on 4000 intervals.
    """
    points = SEVERAL[name]
    for branch, plan in each_branch(points, replace(FAST, grid_points=4000)).items():
        if isinstance(plan, TppError):
            continue

        def rows(K, branch=branch):
            r = plan_path(ROBOT, points, PlanOptions(grid_points=K, branch=branch,
                                                     conventional=False)).rows
            return r.s, r.c, r.b, r.g, r.lo, r.hi, r.x_cap
        ref = reference_cycle_time(rows, grids=(1000, 2000, 4000))
        assert abs(ref.T - plan.cycle_time) < 1e-4 * plan.cycle_time, \
            (branch, ref.T, plan.cycle_time)


#: A composite path (two Bezier pieces) with a corner at its junction: the arm stops there.
CORNER_PATH = [[0.5, -0.05, 0.3], [0.55, 0.0, 0.35], [0.55, 0.1, 0.4], [0.5, 0.15, 0.4],
               [0.4, 0.15, 0.45], [0.3, 0.1, 0.5], [0.25, 0.0, 0.5]]


@pytest.mark.parametrize('name', list(SEVERAL) + ['holding', 'corner'])
def test_the_stacked_ranking_equals_each_branch_ranked_alone(name):
    """All branches in one phase-plane problem give each branch's own time and row error.

    The branches are laid end to end (branch_ranking.py); a branch that cannot hold the arm
    is refused as it is alone (the same HoldingError, the same words).
    """
    points = {'holding': HOLDING_LINE, 'corner': CORNER_PATH,
              **SEVERAL}[name]
    path = path_from_points(np.array(points, dtype=float))
    options = replace(FAST, grid_points=planner.RANK_GRID_POINTS)
    grid = path.grid(planner.RANK_GRID_POINTS)
    if name == 'corner':
        assert len(grid.stop_nodes) == 2
    built = {}
    for branch in branch_names(ROBOT):
        try:
            built[branch] = JointPath.build(ROBOT, path, grid.s, branch, grid.piece)
        except TppError:
            continue
    assert len(built) >= 2
    ranking = rank_stacked(ROBOT, grid, {n: b[1] for n, b in built.items()})
    assert set(ranking.times) | set(ranking.refused) | set(ranking.alone) == set(built)
    for branch in built:
        try:
            alone = planner._grid_time(ROBOT, path, options, branch, built[branch])
        except TppError as exc:
            if branch in ranking.refused:
                assert type(ranking.refused[branch]) is type(exc)
                assert ranking.refused[branch].describe() == exc.describe()
            else:
                assert branch in ranking.alone
            continue
        assert branch in ranking.times
        assert ranking.times[branch] == pytest.approx(alone, rel=1e-9, abs=1e-12)
    if name == 'holding':
        assert list(ranking.refused) == ['right_down'] and not ranking.alone


@pytest.mark.parametrize('name', ['line_four_branches', 'bezier_left_up_slow', 'paper',
                                  'unreachable'])
def test_the_branches_built_together_equal_each_built_alone(name):
    """build_branches gives each branch's JointPath.build samples, or its refusal."""
    points = {'paper': paper.CONTROL_POINTS.tolist(),
              'unreachable': [[0.0, 0.0, 0.9], [0.0, 0.05, 0.9]], **SEVERAL}[name]
    path = path_from_points(np.array(points, dtype=float))
    grid = path.grid(planner.RANK_GRID_POINTS)
    built, _, alone = assert_built_together_as_alone(ROBOT, path, grid, branch_names(ROBOT),
                                                     1e-12)
    for branch, samples in alone.items():
        np.testing.assert_allclose(built[branch][1].chain.o, samples.chain.o, rtol=0,
                                   atol=1e-12)
    if name == 'paper':
        assert list(built) == ['right_up']


def test_a_branch_that_cannot_hold_the_arm_falls_through():
    """The least-travel branch fails the holding check; auto plans the path on another."""
    assert least_travel_branch(HOLDING_LINE) == 'right_down'
    with pytest.raises(HoldingError) as info:
        plan_path(ROBOT, HOLDING_LINE, replace(FAST, branch='right_down'))
    assert info.value.joint == 'joint_2' and 'holding the arm at rest' in info.value.reason
    plan = plan_path(ROBOT, HOLDING_LINE, FAST)
    assert plan.joint_path.branch != 'right_down'
    check_plan(plan)
    refused = {b.name: b.error for b in plan.branches}
    assert isinstance(refused['right_down'], HoldingError)


def test_a_refusal_names_every_branch():
    """With joint_2 too weak to hold the arm anywhere, every branch's reason is named."""
    weak = replace(ROBOT, torque_min=np.array([-40.0, -5.0, -30.0]),
                   torque_max=np.array([40.0, 5.0, 30.0]))
    points = SEVERAL['line_four_branches']
    with pytest.raises(HoldingError) as info:
        plan_path(weak, points, FAST)
    error = info.value
    check_refusal(error, path_from_points(np.array(points)).length)
    assert set(error.failures) == set(branch_names(ROBOT))
    assert all(isinstance(e, HoldingError) for e in error.failures.values())
    for name, failure in error.failures.items():
        assert name in error.reason and failure.reason in error.reason
    assert error.kind == 'torque_infeasible' and error.joint == 'joint_2'
    # A path no branch keeps in the limits: the kinds differ per branch, all named.
    with pytest.raises(TppError) as info:
        plan_path(ROBOT, [[0.0, 0.0, 0.9], [0.0, 0.05, 0.9]], FAST)
    check_refusal(info.value)
    assert all(name in str(info.value) for name in branch_names(ROBOT))


def test_auto_costs_one_full_plan_when_the_ranking_separates_the_branches():
    """On the paper's Bezier only right_up fits the limits: one branch planned in full."""
    plan = plan_path(ROBOT, paper.CONTROL_POINTS)
    assert plan.joint_path.branch == 'right_up'
    assert [b.name for b in plan.branches if b.planned] == ['right_up']
    given = plan_path(ROBOT, paper.CONTROL_POINTS, PlanOptions(branch='right_up'))
    assert plan.cycle_time == given.cycle_time
    assert plan.summary()['grid_points'] == 1000


def test_a_branch_the_unrefined_requested_grid_rules_out_is_not_refined(monkeypatch):
    """Bezier (b): right_up is 1.3 % slower than left_down, too close for the ranking.

    It is planned on the requested grid, but not refined: its time there, shrunk by that
    grid's row-error margin (at least RANK_MARGIN_MIN), already exceeds left_down's planned
    time. The choice is the same. (With a gain of 2: at STOP_ERROR_GAIN's 4 the margin of
    this grid's row error is wider than the 1.3 %, and right_up is refined.)
    """
    monkeypatch.setattr(planner, 'STOP_ERROR_GAIN', 2.0)
    points = SEVERAL['bezier_left_up_slow']
    plan = plan_path(ROBOT, points, FAST)
    outcomes = {b.name: b for b in plan.branches}
    assert plan.joint_path.branch == 'left_down' and outcomes['left_down'].planned
    ruled_out = outcomes['right_up']
    assert not ruled_out.planned and ruled_out.grid_points == FAST.grid_points
    alone = plan_path(ROBOT, points, replace(FAST, branch='right_up'))
    assert alone.nodes.node_count > FAST.grid_points + 1          # it would be refined
    assert alone.cycle_time > plan.cycle_time
    assert ruled_out.cycle_time > plan.cycle_time * (1.0 + planner.RANK_MARGIN_MIN)
    unrefined = planner.optimal_cycle_time(ROBOT, points, replace(FAST, branch='right_up'))
    assert ruled_out.cycle_time == unrefined
    assert abs(ruled_out.cycle_time / alone.cycle_time - 1.0) < 1e-4


def test_a_grid_the_time_law_cannot_cross_does_not_rule_a_branch_out():
    """A first grid with an infinite time (and row error) is refined, not taken as slower.

    Found by test_properties: only right_up fits the limits, and its 300-interval grid has an
    interval the time law cannot cross; inf / inf must not rule it out.
    """
    points = [[0.59375, 0.0, 0.15625], [0.625, 0.4375, -0.17578125],
              [0.515625, -0.3359375, 0.046875], [0.6015625, 0.0, 0.0]]
    options = replace(FAST, grid_points=300)
    plan = plan_path(ROBOT, points, options)
    given = plan_path(ROBOT, points, replace(options, branch='right_up'))
    assert plan.joint_path.branch == 'right_up'
    assert plan.cycle_time == given.cycle_time


def test_a_bezier_ranking_grid_takes_nodes_of_the_requested_one(monkeypatch):
    """ranking_grid on a position Bezier (one or composite): nodes of the requested grid.

    Every k-th requested node (path.grid(RANK_GRID_POINTS)'s positions to rounding) and,
    next to every rest node (the ends, a corner's two nodes), the requested nodes 1, 3, 6,
    ... intervals away; the task the path's own there, and the requested grid's evaluation
    kept by the path (the joint path's build reuses it); a line (cheap to evaluate again)
    gets the same nodes, its task evaluated by the ranking.
    """
    shift = paper.CONTROL_POINTS[3] - paper.CONTROL_POINTS[0]        # two pieces alike
    composite = np.concatenate([paper.CONTROL_POINTS, paper.CONTROL_POINTS[1:] + shift])
    for points in (paper.CONTROL_POINTS, composite):
        path = path_from_points(points)
        plain = path.grid(planner.RANK_GRID_POINTS)
        grid, task = ranking_grid(path, planner.RANK_GRID_POINTS, 1000)
        full = path.grid(1000)
        assert task.R is None
        assert np.isin(grid.s, full.s).all()
        assert np.abs(grid.s[:, None] - plain.s[None]).min(axis=0).max() <= 1e-15
        np.testing.assert_array_equal(grid.is_stop, plain.is_stop)
        # The interval next to every rest node is the requested grid's there.
        assert grid.s[1] - grid.s[0] == full.s[1] - full.s[0]
        assert grid.s[-1] - grid.s[-2] == full.s[-1] - full.s[-2]
        for (a, b), (fa, fb) in zip(grid.stops, full.stops):
            assert grid.s[a] - grid.s[a - 1] == full.s[fa] - full.s[fa - 1]
            assert grid.s[b + 1] - grid.s[b] == full.s[fb + 1] - full.s[fb]
        want = path_from_points(points).evaluate(grid.s, grid.piece)
        for got, value in zip((task.p, task.x_s, task.x_ss), want):
            np.testing.assert_allclose(got, value, rtol=0, atol=1e-13 * np.abs(value).max())
        for piece in path.pieces():                  # the requested grid: no new evaluation
            monkeypatch.setattr(piece, '_evaluate', None)
        path.evaluate(full.s, full.piece)
    line = path_from_points(SEVERAL['line_four_branches'])
    grid, task = ranking_grid(line, planner.RANK_GRID_POINTS, 1000)
    assert task is None
    assert np.isin(grid.s, line.grid(1000).s).all()
    assert grid.s[1] == line.grid(1000).s[1]
    # Pieces whose ranking intervals do not divide the requested ones (a corner here): the
    # plain grid, the intervals at its rest nodes split to about the requested length.
    corner = path_from_points(np.array(CORNER_PATH, dtype=float))
    grid, task = ranking_grid(corner, planner.RANK_GRID_POINTS, 1000)
    full = corner.grid(1000)
    assert task is None and len(grid.stops) == 1
    (a, b), (fa, fb) = grid.stops[0], full.stops[0]
    for got, want in ((grid.s[1] - grid.s[0], full.s[1] - full.s[0]),
                      (grid.s[a] - grid.s[a - 1], full.s[fa] - full.s[fa - 1]),
                      (grid.s[b + 1] - grid.s[b], full.s[fb + 1] - full.s[fb]),
                      (grid.s[-1] - grid.s[-2], full.s[-1] - full.s[-2])):
        assert got == pytest.approx(want, rel=0.5)


# ------------------------------------------------------------------------- start configuration


def start_of(points, branch):
    """Return the branch's configuration at the path start."""
    return plan_path(ROBOT, points, replace(FAST, branch=branch)).trajectory.q[0]


@pytest.mark.parametrize('name', ['line_four_branches', 'line_left_up_slow'])
def test_the_plan_follows_the_branch_the_arm_is_on(name):
    """At the start of any feasible branch (within the tolerance) the path is planned on it."""
    points = SEVERAL[name]
    alone = each_branch(points)
    for branch, plan_alone in alone.items():
        if isinstance(plan_alone, TppError):
            continue
        q = plan_alone.trajectory.q[0] + np.array([0.004, -0.006, 0.009])
        plan = plan_path(ROBOT, points, replace(FAST, start_configuration=tuple(q)))
        assert not isinstance(plan, ApproachedPlan)
        assert plan.joint_path.branch == branch
        assert plan.cycle_time == pytest.approx(plan_alone.cycle_time, rel=1e-12)


def test_away_from_the_start_refuse_names_each_joint():
    """'refuse' (the default): an ERROR naming every joint's offset from the nearest start."""
    q0 = start_of(paper.CONTROL_POINTS, 'right_up')
    away = q0 + np.array([0.3, -0.2, 0.005])
    with pytest.raises(TppError) as info:
        plan_path(ROBOT, paper.CONTROL_POINTS, PlanOptions(start_configuration=tuple(away)))
    error = info.value
    check_refusal(error)
    assert error.kind == 'invalid_input' and error.joint == 'joint_1'
    for text in ('joint_1 -0.3000 rad (beyond 0.01)', 'joint_2 +0.2000 rad (beyond 0.01)',
                 'joint_3 -0.0050 rad', 'right_up'):
        assert text in error.reason
    assert 'joint_3 -0.0050 rad (beyond' not in error.reason


def test_approach_then_path_is_one_motion_within_the_limits():
    """'plan': one trajectory from the given configuration through the path start to its end.

    First point = the configuration, times strictly increasing, positions and velocities
    continuous at the junction (rest there), both parts time-optimal within the torque
    limits by the reference checks; the path part is the plan from rest.
    """
    q0 = start_of(paper.CONTROL_POINTS, 'right_up')
    away = q0 + np.array([0.3, -0.2, 0.1])
    plan = plan_path(ROBOT, paper.CONTROL_POINTS,
                     PlanOptions(start_configuration=tuple(away), approach='plan'))
    assert isinstance(plan, ApproachedPlan)
    tr = plan.trajectory
    assert np.array_equal(tr.q[0], away) and np.all(tr.qd[0] == 0.0)
    assert np.all(np.diff(tr.t) > 0.0)
    assert plan.cycle_time == pytest.approx(plan.approach_time + plan.path_time, rel=1e-15)
    assert tr.t[-1] == pytest.approx(plan.cycle_time, rel=1e-12)
    alone = plan_path(ROBOT, paper.CONTROL_POINTS, PlanOptions(branch='right_up'))
    assert plan.path_time == alone.cycle_time
    # The junction: the approach's last sample is the path start, at rest.
    k = len(plan.approach.trajectory.t) - 1
    assert tr.t[k] == plan.approach_time
    assert np.abs(tr.q[k] - q0).max() < 1e-12 and np.all(tr.qd[k] == 0.0)
    # Continuity: no step in q or qd larger than the rates allow between two samples (with
    # |qdd| <= a: |dqd| <= a dt, |dq| <= max(|qd_k|, |qd_k+1|) dt + a dt^2 / 4).
    dt = np.diff(tr.t)[:, None]
    a = 1.1 * np.abs(tr.qdd).max(axis=0)
    assert np.all(np.abs(np.diff(tr.qd, axis=0)) <= a * dt)
    speed = np.maximum(np.abs(tr.qd[:-1]), np.abs(tr.qd[1:]))
    assert np.all(np.abs(np.diff(tr.q, axis=0)) <= speed * dt + a * dt ** 2 / 4)
    # Each part re-checked (Lagrange-Euler torques on a 10x finer resampling, rest to rest).
    check_plan(plan.approach)
    check_plan(plan.path_plan)
    assert torque_excess(ROBOT, tr.tau).max() < 1e-3
    # Time-optimal on the line: some joint at a torque limit.
    assert plan.approach.max_torque_ratio > 0.999
    summary = plan.summary()
    assert summary['approach_time'] == plan.approach_time
    assert summary['path_time'] == plan.path_time
    assert summary['cycle_time'] == plan.cycle_time
    assert summary['samples'] == len(tr.t)


def test_the_approach_is_a_straight_line_in_joint_space():
    """q(s) on the line is linear, q' constant, q'' zero; the end point follows FK(q)."""
    q_from, q_to = np.array([0.1, -0.5, 2.0]), np.array([-0.4, -0.9, 2.6])
    line = JointLine(ROBOT, q_from, q_to)
    assert line.length == pytest.approx(np.linalg.norm(q_to - q_from))
    s = np.linspace(0.0, line.length, 7)
    q, dq, ddq = line.joints(s)
    assert np.array_equal(q[0], q_from) and np.array_equal(q[-1], q_to)
    assert np.allclose(q, q_from + np.outer(s / line.length, q_to - q_from), atol=1e-15)
    assert np.allclose(dq, (q_to - q_from) / line.length) and not ddq.any()
    p, p_s, _ = line.evaluate(s)
    assert np.abs(p - forward_kinematics(ROBOT, q)).max() < 1e-14
    h = 1e-6
    fd = (line.evaluate(s[1:-1] + h)[0] - line.evaluate(s[1:-1] - h)[0]) / (2 * h)
    assert np.abs(fd - p_s[1:-1]).max() < 1e-8
    plan = plan_approach(ROBOT, q_from, q_to, PlanOptions())
    check_plan(plan)
    assert plan.joint_path.branch == 'joint_line'


def test_an_approach_the_arm_cannot_hold_is_refused_as_such():
    """A weak joint_2 that holds the path start but not the start configuration: refused."""
    q0 = start_of(paper.CONTROL_POINTS, 'right_up')
    hold = np.abs(plan_path(ROBOT, paper.CONTROL_POINTS, FAST).g[:, 1]).max()
    weak = replace(ROBOT, torque_min=np.array([-40.0, -1.05 * hold, -30.0]),
                   torque_max=np.array([40.0, 1.05 * hold, 30.0]))
    stretched = q0.copy()
    stretched[1] = -np.pi / 2 + 1.4        # the arm held out horizontally: more torque
    stretched[2] = np.pi / 2 + 0.1
    with pytest.raises(TppError) as info:
        plan_path(weak, paper.CONTROL_POINTS,
                  PlanOptions(start_configuration=tuple(stretched), approach='plan'))
    check_refusal(info.value)
    assert 'approach' in info.value.reason and info.value.kind == 'torque_infeasible'


@pytest.mark.parametrize('start, words', [
    ((0.1, 0.2), 'has 2 joint positions, the model 3'),
    ((0.1, float('nan'), 0.2), 'start_configuration[1]'),
    ((0.1, 1e300, 0.2), 'MAX_JOINT_VALUE'),
    ('0.1,0.2,0.3', 'sequence'),
    ((0.0, 1.0, 0.0), 'joint_2 at 57.3 deg, outside its limits'),
])
def test_bad_start_configurations_are_refused(start, words):
    with pytest.raises(TppError) as info:
        plan_path(ROBOT, paper.CONTROL_POINTS, PlanOptions(start_configuration=start))
    assert info.value.kind == 'invalid_input' and words in str(info.value)


def test_options_of_the_start_are_validated():
    for options, words in ((PlanOptions(approach='jump'), 'approach must be one of'),
                           (PlanOptions(start_tolerance=-0.1), 'start_tolerance'),
                           (PlanOptions(start_tolerance=float('nan')), 'start_tolerance'),
                           (PlanOptions(start_configuration=(0.0, -0.7, 3.3),
                                        start_speed=0.1), 'start_speed must be 0')):
        with pytest.raises(TppError) as info:
            plan_path(ROBOT, paper.CONTROL_POINTS, options)
        assert words in str(info.value)


def test_plan_request_with_a_start_configuration_and_path_design():
    """Optimising the path keeps the arm's branch; the approach is prepended to the answer."""
    q0 = start_of(paper.CONTROL_POINTS, 'right_up')
    away = q0 + np.array([0.1, 0.0, 0.0])
    options = PlanOptions(grid_points=200, conventional=False,
                          start_configuration=tuple(away), approach='plan')
    from tpp_ros.path_design import DesignOptions
    plan, design = plan_request(ROBOT, paper.CONTROL_POINTS, options,
                                DesignOptions(max_evaluations=20))
    assert isinstance(plan, ApproachedPlan)
    assert plan.path_time == pytest.approx(design.cycle_time, rel=1e-9)
    assert np.array_equal(plan.trajectory.q[0], away)


def test_a_stacked_ranking_that_fails_falls_back_to_each_branch_alone(monkeypatch):
    """Should the stacked problem refuse as a whole, every branch is ranked alone instead."""
    points = SEVERAL['line_four_branches']
    expected = plan_path(ROBOT, points, FAST)

    def refuse(*_):
        raise TppError('invalid_input', 'the grid needs at least 2 nodes')
    monkeypatch.setattr(planner, 'rank_stacked', refuse)
    planner.plan_cache.clear()
    plan = plan_path(ROBOT, points, FAST)
    assert plan.joint_path.branch == expected.joint_path.branch
    assert plan.cycle_time == expected.cycle_time
    assert [b.cycle_time for b in plan.branches] == pytest.approx(
        [b.cycle_time for b in expected.branches], rel=1e-9)
