"""The path in joint space (tpp_ros.joint_path) and the inverse kinematics behind it.

Closed-form PUMA IK is checked by forward kinematics; q' and q'' by central differences of
the joint path itself; the errors by paths built to hit each failure (outside the workspace,
joint limits, the shoulder singularity); the numeric IK by a random 3-joint arm.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robots import puma, random_robot
from tpp_ros import paper
from tpp_ros.errors import TppError
from tpp_ros.joint_path import JointPath
from tpp_ros.path import path_from_points
from tpp_ros.planner import plan_path, PlanOptions
from tpp_ros.robot.inverse_kinematics import puma3r_branches, PUMA_BRANCHES
from tpp_ros.robot.kinematics import forward_kinematics

P = paper.CONTROL_POINTS
ROBOT = puma()
D3 = ROBOT.d[2]


def _wrapped_difference(a, b):
    return np.angle(np.exp(1j * (a - b)))


def _build(robot, points, intervals=400):
    path = points if hasattr(points, 'evaluate') else path_from_points(points)
    s = np.linspace(0.0, path.length, intervals + 1)
    return (path, s) + JointPath.build(robot, path, s)


def _fd(jp, s, h):
    """Central first and second differences of q(s) from JointPath.evaluate."""
    q0, qp, qm = (jp.evaluate(s + d).q for d in (0.0, h, -h))
    return (qp - qm) / (2.0 * h), (qp - 2.0 * q0 + qm) / (h * h)


def _random_configurations(rng, count):
    """Random PUMA configurations inside the joint limits (and off the singular set)."""
    lo = np.maximum(ROBOT.position_min, -np.pi)
    hi = np.minimum(ROBOT.position_max, np.pi)
    return rng.uniform(lo, hi, size=(count, 3))


# ---------------------------------------------------------------------------------------------
# Closed-form PUMA IK


def test_every_puma_branch_reproduces_the_point():
    """Each of the four branches maps back to the point by FK, to 1e-12 m.

    One of them is the configuration the point came from.
    """
    rng = np.random.default_rng(7)
    q_true = _random_configurations(rng, 400)
    p = forward_kinematics(ROBOT, q_true)
    sols = puma3r_branches(ROBOT, p)
    assert set(sols) == set(PUMA_BRANCHES)
    for name, sol in sols.items():
        assert sol.reachable.all(), name
        assert np.isfinite(sol.q).all()
        assert np.abs(forward_kinematics(ROBOT, sol.q) - p).max() < 1e-12, name
    # The configuration the point came from is one of the branches (modulo 2 pi).
    dist = np.stack([np.abs(_wrapped_difference(sol.q, q_true)).max(axis=1)
                     for sol in sols.values()])
    assert dist.min(axis=0).max() < 1e-8
    # And the four branches are four different configurations.
    q_all = np.stack([sol.q for sol in sols.values()])
    for i in range(4):
        for j in range(i + 1, 4):
            assert np.abs(_wrapped_difference(q_all[i], q_all[j])).max(axis=1).min() > 1e-6


def test_puma_branches_on_the_paper_path():
    """On the paper's Bezier every branch is exact to 1e-12 m."""
    path = path_from_points(P)
    p = path.evaluate(np.linspace(0.0, path.length, 301))[0]
    for name, sol in puma3r_branches(ROBOT, p).items():
        assert sol.reachable.all()
        assert np.abs(forward_kinematics(ROBOT, sol.q) - p).max() < 1e-12, name


def test_points_outside_the_workspace_are_not_reachable():
    """Beyond the stretched arm, or too close to the shoulder: reachable is False."""
    reach = ROBOT.a[1] + np.hypot(ROBOT.a[2], ROBOT.tool_offset[2])
    far = np.array([[reach + 0.05, D3, 0.0], [0.0, 0.0, 1.2]])
    sols = puma3r_branches(ROBOT, far)
    assert not sols['right_up'].reachable.any()


# ---------------------------------------------------------------------------------------------
# JointPath: derivatives and staying on the path


PATHS = [('paper_bezier', P), ('paper_line', P[[0, 3]])]


@pytest.mark.parametrize('name, points', PATHS, ids=[p[0] for p in PATHS])
def test_joint_path_derivatives_match_finite_differences(name, points):
    """Derivatives q' and q'' (Eq. 20, from J^-1) agree with central differences of q(s)."""
    path, s, jp, samples = _build(ROBOT, points)
    inner = s[3:-3:7]
    d1, _ = _fd(jp, inner, 1e-6)
    _, d2 = _fd(jp, inner, 1e-4)
    at = jp.evaluate(inner)
    assert np.abs(d1 - at.dq).max() < 1e-6 * (1.0 + np.abs(at.dq).max())
    assert np.abs(d2 - at.ddq).max() < 1e-4 * (1.0 + np.abs(at.ddq).max())
    # The samples returned by build are the joint path at the grid nodes.
    again = jp.evaluate(s)
    for field in ('q', 'dq', 'ddq'):
        assert np.allclose(getattr(samples, field), getattr(again, field), rtol=1e-10,
                           atol=1e-10), field


@pytest.mark.parametrize('name, points', PATHS, ids=[p[0] for p in PATHS])
def test_joint_path_stays_on_the_cartesian_path(name, points):
    """FK(q(s)) = p(s) to 1e-9 m, also between the grid nodes; q continuous, in limits."""
    path, s, jp, samples = _build(ROBOT, points)
    fine = np.linspace(0.0, path.length, 2347)
    at = jp.evaluate(fine)
    assert np.abs(forward_kinematics(ROBOT, at.q) - path.evaluate(fine)[0]).max() < 1e-9
    assert np.abs(forward_kinematics(ROBOT, samples.q) - samples.p).max() < 1e-9
    # Continuous: the steps are what q' predicts.
    step = np.abs(np.diff(at.q, axis=0)).max()
    assert step < 2.0 * np.abs(at.dq).max() * (fine[1] - fine[0]) + 1e-9
    assert (at.q >= ROBOT.position_min - 1e-9).all() and (at.q <= ROBOT.position_max + 1e-9).all()
    # Jacobian consistency: the end point moves along the tangent, p_s = J q'.
    h = 1e-6
    dp = (forward_kinematics(ROBOT, at.q[1:-1] + h * at.dq[1:-1])
          - forward_kinematics(ROBOT, at.q[1:-1] - h * at.dq[1:-1])) / (2.0 * h)
    assert np.abs(dp - at.p_s[1:-1]).max() < 1e-6


def test_explicit_branch_request():
    """A requested branch is used, or refused.

    One that leaves the limits is joint_limit (on the paper path the elbow-down branch puts
    joint 2 above its 45 deg limit); an unknown one is invalid_input.
    """
    path = path_from_points(P)
    s = np.linspace(0.0, path.length, 101)
    jp, samples = JointPath.build(ROBOT, path, s, branch='right_up')
    assert jp.branch == 'right_up'
    expect = puma3r_branches(ROBOT, samples.p)['right_up'].q
    assert np.abs(_wrapped_difference(samples.q, expect)).max() < 1e-9
    with pytest.raises(TppError) as info:
        JointPath.build(ROBOT, path, s, branch='right_down')
    assert info.value.kind == 'joint_limit' and info.value.joint == 'joint_2'
    with pytest.raises(TppError) as info:
        JointPath.build(ROBOT, path, s, branch='sideways')
    assert info.value.kind == 'invalid_input'


# ---------------------------------------------------------------------------------------------
# Errors


def test_unreachable_point():
    """A path through a point beyond the arm's reach: unreachable."""
    with pytest.raises(TppError) as info:
        _build(ROBOT, [P[0], [1.2, 0.5, 0.3]])
    assert info.value.kind == 'unreachable'
    with pytest.raises(TppError) as info:
        plan_path(ROBOT, [P[0], [0.6, 0.4, 1.0], [0.4, 0.6, 0.8], P[3]])
    assert info.value.kind == 'unreachable'


def test_joint_limits_that_no_branch_fits():
    """Joint 1 limited to +-10 deg (the paper path swings it by ~90 deg): joint_limit, joint_1."""
    lo, hi = ROBOT.position_min.copy(), ROBOT.position_max.copy()
    lo[0], hi[0] = np.deg2rad(-10.0), np.deg2rad(10.0)
    tight = replace(ROBOT, position_min=lo, position_max=hi)
    with pytest.raises(TppError) as info:
        _build(tight, P)
    err = info.value
    assert err.kind == 'joint_limit'
    assert err.joint == 'joint_1'
    assert err.s is not None and 0.0 <= err.s <= path_from_points(P).length


def test_joint_limit_of_the_elbow():
    """Joint 3 range reduced to a few degrees: joint_limit naming joint_3."""
    lo, hi = ROBOT.position_min.copy(), ROBOT.position_max.copy()
    lo[2], hi[2] = np.deg2rad(80.0), np.deg2rad(85.0)
    path = path_from_points(P)
    with pytest.raises(TppError) as info:
        JointPath.build(replace(ROBOT, position_min=lo, position_max=hi), path,
                        np.linspace(0.0, path.length, 201), branch='right_up')
    assert info.value.kind == 'joint_limit' and info.value.joint == 'joint_3'


# The shoulder singularity of the PUMA: px^2 + py^2 = d3^2 (the wrist centre on the cylinder
# of radius d3 around the axis of joint 1, where the arm's reach x2 in the shoulder plane is
# zero). The straight line y = d3, z = 0.4 crosses it at x = 0, s = 0.2 m; the limits of the
# PUMA are not in the way on the branches that pass it.
SINGULAR_LINE = np.array([[0.2, D3, 0.4], [-0.2, D3, 0.4]])
SINGULAR_S = 0.2


@pytest.mark.parametrize('intervals', [1000, 1001, 999, 400, 333])
def test_path_through_the_shoulder_singularity(intervals):
    """A path through the shoulder singularity is refused, whatever the grid.

    With a node on the singular point or not: a TppError at the singular point, singular
    (or unreachable).
    """
    path = path_from_points(SINGULAR_LINE)
    s = np.linspace(0.0, path.length, intervals + 1)
    with pytest.raises(TppError) as info:
        JointPath.build(ROBOT, path, s)
    err = info.value
    assert err.kind in ('singular', 'unreachable'), err
    assert err.s is not None
    assert abs(err.s - SINGULAR_S) < 0.01, err


@pytest.mark.parametrize('grid_points', [1000, 1001])
def test_planner_refuses_the_shoulder_singularity(grid_points):
    """Through plan_path too: no plan whose joint velocities jump at the singularity."""
    with pytest.raises(TppError) as info:
        plan = plan_path(ROBOT, SINGULAR_LINE, PlanOptions(grid_points=grid_points,
                                                           conventional=False))
        jump = np.abs(np.diff(plan.trajectory.qd, axis=0)).max()
        pytest.fail(f'planned through the singularity: joint velocity jumps by {jump:.2f} '
                    f'rad/s between two samples')
    assert info.value.kind in ('singular', 'unreachable')


# ---------------------------------------------------------------------------------------------
# Numeric IK on a random 3-joint arm


def _random_arm_path(seed):
    """Return a random revolute 3-joint arm and a short Bezier near a joint-space line's image."""
    rng = np.random.default_rng(seed)
    robot = random_robot(rng, 3, prismatic=False)
    q0 = rng.uniform(-0.5, 0.5, 3)
    q1 = q0 + rng.uniform(-0.3, 0.3, 3)
    ends = forward_kinematics(robot, np.array([q0, q1]))
    ctrl = np.array([ends[0], ends[0] + (ends[1] - ends[0]) / 3.0 + 0.01,
                     ends[0] + 2.0 * (ends[1] - ends[0]) / 3.0 - 0.01, ends[1]])
    return robot, ctrl


@pytest.mark.parametrize('seed', [0, 1, 3])
def test_numeric_ik_follows_a_short_path_continuously(seed):
    """Numeric IK (damped least squares) follows a short path on a random arm.

    On the path to 1e-9 m, continuous, consistent derivatives, and evaluating between the
    nodes stays on the same solution.
    """
    robot, ctrl = _random_arm_path(seed)
    assert robot.ik_solver == 'numeric'
    path, s, jp, samples = _build(robot, ctrl, intervals=200)
    assert jp.branch == 'numeric'
    assert np.abs(forward_kinematics(robot, samples.q) - samples.p).max() < 1e-9
    ds = s[1] - s[0]
    steps = np.abs(np.diff(samples.q, axis=0))
    assert steps.max() < 2.0 * np.abs(samples.dq).max() * ds
    fine = np.linspace(0.0, path.length, 733)
    at = jp.evaluate(fine)
    assert np.abs(forward_kinematics(robot, at.q) - path.evaluate(fine)[0]).max() < 1e-9
    interp = np.stack([np.interp(fine, s, samples.q[:, j]) for j in range(3)], axis=1)
    assert np.abs(at.q - interp).max() < np.abs(samples.ddq).max() * ds ** 2 + 1e-6
    inner = fine[(fine > 1e-3) & (fine < path.length - 1e-3)][::9]
    d1, _ = _fd(jp, inner, 1e-5)
    mid = jp.evaluate(inner)
    assert np.abs(d1 - mid.dq).max() < 1e-5 * (1.0 + np.abs(mid.dq).max())
    _, d2 = _fd(jp, inner, 1e-4)
    assert np.abs(d2 - mid.ddq).max() < 1e-3 * (1.0 + np.abs(mid.ddq).max())


def test_samples_merged_on_a_refined_grid_are_the_joint_path_there():
    """Samples on a grid merged with those on the inserted nodes: the refined joint path.

    Every field (the frames too) equals the joint path evaluated on the refined grid, and
    the two sides of a junction keep their own pieces.
    """
    pts = np.array([P[0], P[1], P[2], P[3], P[3] + [0.0, 0.05, -0.1], P[3] + [0.0, 0.1, -0.2],
                    P[3] + [0.0, 0.1, -0.3]])
    path = path_from_points(pts)
    grid = path.grid(60)
    jp, samples = JointPath.build(ROBOT, path, grid.s, piece=grid.piece)
    fine, index = grid.refine(np.arange(grid.node_count - 1) % 4 + 1)
    extra = jp.evaluate(fine.s[index.new], fine.piece[index.new])
    merged = samples.merged(extra, index)
    direct = jp.evaluate(fine.s, fine.piece)
    for name in ('s', 'p', 'p_s', 'p_ss', 'q', 'dq', 'ddq'):
        assert np.allclose(getattr(merged, name), getattr(direct, name), rtol=1e-9,
                           atol=1e-9), name
    for name in ('R', 'o', 'p'):
        assert np.allclose(getattr(merged.chain, name), getattr(direct.chain, name),
                           atol=1e-9), name
    left, right = fine.junctions.T
    assert not np.allclose(merged.p_s[left], merged.p_s[right])      # the corner's two sides


def test_branches_fitted_together_are_fitted_as_alone():
    """fit_branches (a leading branch axis) gives each branch fit_branch's q and refusal.

    The cases: a smooth branch 2 pi away from the limits (shifted back), one with a jump
    (a singularity crossed), one outside joint 2's limits, and one inside them.
    """
    robot = puma()
    kin = robot.kinematics
    s = np.linspace(0.0, 1.0, 60)
    rng = np.random.default_rng(3)
    smooth = 0.3 * np.sin(np.outer(s, [1.0, 2.0, 3.0])) + rng.normal(0.0, 1e-3, (60, 3))
    shifted = smooth + np.array([2.0 * np.pi, 0.0, 0.0])
    jumping = smooth.copy()
    jumping[30:, 1] += 1.5
    outside = smooth.copy()
    outside[:, 1] = 3.5 * np.sin(2.0 * np.pi * s)      # spans 7 rad: no 2 pi shift fits it
    together = kin.fit_branches(s, np.stack([smooth, shifted, jumping, outside]))
    for q, (q_together, problem_together) in zip([smooth, shifted, jumping, outside],
                                                 together):
        q_alone, problem_alone = kin.fit_branch(s, q.copy())
        if problem_alone is None:
            assert problem_together is None
            np.testing.assert_array_equal(q_together, q_alone)
        else:
            assert problem_together.describe() == problem_alone.describe()
            assert problem_together.kind == problem_alone.kind
    kinds = [None if p is None else str(p.kind) for _, p in together]
    assert kinds == [None, None, 'singular', 'joint_limit']
    np.testing.assert_allclose(together[1][0], together[0][0], atol=1e-12)


def test_singularity_free_rows_need_no_closer_look():
    """singularity_free (the ranking's shortcut) is True only where _singularity has no work.

    That is: every value at least MIN_SINGULAR_VALUE and no V-shaped dip, row by row; a NaN
    row gets the full check.
    """
    from tpp_ros.joint_path import _dips, MIN_SINGULAR_VALUE, singularity_free
    rng = np.random.default_rng(7)
    sv = np.abs(rng.normal(0.05, 0.03, size=(64, 21)))
    sv[3, 5] = 0.5 * MIN_SINGULAR_VALUE                          # below the threshold
    sv[4] = np.linspace(0.2, 0.3, 21)                            # monotonic: clear
    sv[5] = np.abs(np.linspace(-0.1, 0.1, 21)) + 0.01            # a V: not clear
    sv[6, 2] = np.nan
    clear = singularity_free(sv)
    for row, ok in zip(sv, clear):
        inner = np.arange(1, len(row) - 1)
        left, mid, right = row[inner - 1], row[inner], row[inner + 1]
        dips = inner[(mid <= left) & (mid <= right)
                     & (mid < 2.0 * np.maximum(left - mid, right - mid) + MIN_SINGULAR_VALUE)]
        assert np.array_equal(1 + np.flatnonzero(_dips(row)), dips)
        assert ok == (row.min() >= MIN_SINGULAR_VALUE and not len(dips))
    assert clear[4] and not clear[3] and not clear[5] and not clear[6]
