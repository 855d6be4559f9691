"""6-DOF pose paths on the shipped URDF arms (UR5e, PUMA 560), planned end to end.

The physics is checked independently: the samples lie on the task path (FK of the sampled q
against the pose path), the torques of a 10x finer resampling by Pinocchio's RNEA stay within
the limits, the cycle time converges with the grid and agrees with the LP reference solver.
"""

from dataclasses import replace
from functools import lru_cache
import json

import numpy as np
from planning_fixtures import assert_built_together_as_alone
import pytest

from tpp_ros import planner
from tpp_ros.branch_ranking import build_branches, rank_stacked, ranking_grid, stacked_samples
from tpp_ros.errors import TppError
from tpp_ros.joint_path import branch_names, JointPath
from tpp_ros.paper import CONTROL_POINTS
from tpp_ros.path import path_from_points
from tpp_ros.planner import plan_path, plan_request, PlanOptions, require_plannable
from tpp_ros.reference.lp_solver import reference_cycle_time, richardson
from tpp_ros.resources import default_robot_path
from tpp_ros.robot.model import load_robot, robot_from_chain
from tpp_ros.robot.pose_ik import closed_form_branches, matrix_to_quaternion, rotation_log
from tpp_ros.robot.serial_chain import chain_from_robot_model
from tpp_ros.robot.serial_dynamics import serial_frames, serial_reduced_dynamics
from tpp_ros.sampling import evaluate_trajectory
from tpp_ros.task_path import pose_path_from_poses
from tpp_ros.tools import cli
from tpp_ros.tools.drives_report import bent_curve_poses

pin = pytest.importorskip('pinocchio')

CONFIG = default_robot_path().parent
URDF = {'ur5e': CONFIG / 'ur5e.urdf', 'puma560': CONFIG / 'puma560.urdf'}
#: Joint-space waypoints whose tool poses are the control poses of the test paths.
WAYPOINTS = {
    'ur5e': ([0.3, -1.6, 1.5, -1.2, -1.5, 0.2], [-0.4, -1.3, 1.9, -1.9, -1.4, 0.9]),
    'puma560': ([0.2, -0.5, 0.3, 0.3, 0.6, 0.2], [-0.5, -0.8, 0.6, -0.4, 0.9, -0.3]),
}
GRIDS = (500, 1000, 2000, 4000)
LP_GRIDS = (1000, 2000, 4000)


@lru_cache(maxsize=None)
def robot(name):
    return load_robot(URDF[name])


def poses_of(name, qs):
    """Tool poses (k, 7) of the configurations qs by the robot's own forward kinematics."""
    p, R = robot(name).kinematics.tool_pose(np.asarray(qs, dtype=float))
    return np.hstack([p, matrix_to_quaternion(R)])


@lru_cache(maxsize=None)
def bezier_poses(name):
    """Return a cubic pose Bezier through the FK of 4 configurations (a bent joint-space curve)."""
    return bent_curve_poses(robot(name), *WAYPOINTS[name])


@lru_cache(maxsize=None)
def plan(name, grid=1000, orientation=None):
    return plan_path(robot(name), bezier_poses(name),
                     PlanOptions(grid_points=grid, conventional=False,
                                 orientation=orientation))


@pytest.mark.parametrize('name', sorted(URDF))
def test_samples_lie_on_the_pose_path(name):
    """FK of every sampled q is the path's pose at the sampled s: 1e-6 m and 1e-6 rad."""
    pl = plan(name)
    tr = pl.trajectory
    assert tr.joint_names == robot(name).joint_names
    p, R = robot(name).kinematics.tool_pose(tr.q)
    ev = pl.path.evaluate(tr.s)
    assert np.abs(p - ev.p).max() < 1e-6
    angle = np.linalg.norm(rotation_log(R @ np.transpose(ev.rotation, (0, 2, 1))), axis=1)
    assert angle.max() < 1e-6
    # The ends are the first and last control poses; the tool rotates along the path.
    assert np.allclose(p[[0, -1]], bezier_poses(name)[[0, -1], :3], atol=1e-9)
    assert angle.max() < 1e-6 < np.linalg.norm(rotation_log(R[0] @ R[-1].T))


def _pin_state(model, names, x):
    out = np.zeros((len(x), model.nv))
    for jid in range(1, model.njoints):
        out[:, model.joints[jid].idx_v] = x[:, names.index(model.names[jid])]
    return out


@pytest.mark.parametrize('name', sorted(URDF))
def test_torques_by_pinocchio_within_limits_on_fine_resampling(name):
    """Pinocchio's RNEA on a 10x finer resampling: within 0.1 % of the limits, some at one."""
    pl = plan(name)
    rb = robot(name)
    t = np.linspace(0.0, pl.cycle_time, 10 * len(pl.trajectory.t))
    tr = evaluate_trajectory(pl.joint_path, pl.profile.time_law, t)
    model = pin.buildModelFromXML(URDF[name].read_text())
    assert model.nq == model.nv == 6
    data = model.createData()
    names = list(rb.joint_names)
    q, qd, qdd = (_pin_state(model, names, x) for x in (tr.q, tr.qd, tr.qdd))
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(len(t))])
    order = [names.index(model.names[jid]) for jid in range(1, model.njoints)]
    tau_ours = tr.tau[:, order]
    hi, lo = rb.torque_max[order], rb.torque_min[order]
    assert np.abs(tau - tau_ours).max() < 1e-9 * np.abs(hi).max()
    ratio = np.where(tau >= 0.0, tau / hi, tau / lo)
    assert ratio.max() <= 1.001
    assert ratio.max() > 0.999            # time-optimal: some joint at a torque limit


def _rows(name):
    def rows(K):
        r = plan(name, K).rows
        return r.s, r.c, r.b, r.g, r.lo, r.hi, r.x_cap
    return rows


@pytest.mark.filterwarnings('ignore::RuntimeWarning')
@pytest.mark.parametrize('name', sorted(URDF))
def test_cycle_time_converges_and_agrees_with_the_lp_reference(name):
    """T(N) converges (first order or better) and the LP reference gives it to 1e-4."""
    times = np.array([plan(name, K).cycle_time for K in GRIDS])
    err = np.abs(times - times[-1])
    assert np.all(err[1:-1] <= 2.0 * err[0] * GRIDS[0] / np.array(GRIDS[1:-1]) + 1e-12), times
    assert abs(times[-1] - times[-2]) < 1e-5 * times[-1]
    ext = richardson(GRIDS[-3:], list(times[-3:]))
    assert abs(plan(name).cycle_time - ext.T) < 1e-4 * ext.T
    ref = reference_cycle_time(_rows(name), grids=LP_GRIDS)
    assert abs(ref.T - ext.T) < 1e-4 * ext.T, (ref, ext)


def test_the_paper_example_keeps_its_dh_kinematics_and_time():
    """The paper's 3-joint YAML model: today's DH code, 0.6597 s, branch right_up."""
    rb = load_robot(default_robot_path())
    assert rb.kinematics.kind == 'dh'
    assert branch_names(rb) == ['right_up', 'right_down', 'left_up', 'left_down']
    pl = plan_path(rb, CONTROL_POINTS)
    assert round(pl.cycle_time, 4) == 0.6597


def test_fixed_holds_the_first_orientation():
    """'fixed': the tool keeps the first pose's orientation; the position curve is the same."""
    pl = plan('ur5e', orientation='fixed')
    tr = pl.trajectory
    p, R = robot('ur5e').kinematics.tool_pose(tr.q)
    R0 = pose_path_from_poses(bezier_poses('ur5e')).evaluate([0.0]).rotation[0]
    assert np.linalg.norm(rotation_log(R @ R0.T), axis=1).max() < 1e-6
    assert np.abs(p - plan('ur5e').path.evaluate(tr.s).p).max() < 1e-6
    assert abs(pl.path_length - plan('ur5e').path_length) < 1e-12
    assert pl.cycle_time != plan('ur5e').cycle_time


def test_ignore_plans_the_position_curve_on_a_3_joint_arm():
    """'ignore' (the default on 3 joints): the poses' positions as a position path."""
    rb = load_robot(default_robot_path())
    quats = np.array([[0, 0, 0, 1], [0.3, 0, 0, 1], [0, 0.5, 0, 1], [0, 0, 0.2, 1.0]])
    poses = np.hstack([CONTROL_POINTS, quats])
    for orientation in (None, 'ignore'):
        pl = plan_path(rb, poses, PlanOptions(orientation=orientation))
        assert pl.cycle_time == plan_path(rb, CONTROL_POINTS).cycle_time
    for orientation in ('follow', 'fixed'):
        with pytest.raises(TppError, match="use 'ignore'"):
            plan_path(rb, poses, PlanOptions(orientation=orientation))
    with pytest.raises(TppError, match="'ignore'.*3 positional joints.*has 6"):
        plan('ur5e', orientation='ignore')


def test_a_3_joint_urdf_chain_follows_a_position_path():
    """The PUMA 560 URDF cut after joint 3 at a point on link 3: numeric IK on the chain.

    (link_3's own origin lies on joint 3's axis, so a tool point is fixed to it off the axis.)
    """
    xml = URDF['puma560'].read_text().replace('</robot>', '''
  <link name="tool_point"/>
  <joint name="tool_point_joint" type="fixed"><parent link="link_3"/>
    <child link="tool_point"/><origin xyz="-0.02 -0.433 0" rpy="0 0 0"/></joint>
</robot>''')
    rb = load_robot(xml, tip_link='tool_point')
    assert rb.dof == 3 and rb.kinematics.kind == 'serial'
    qs = np.array([[0.2, -0.5, 0.3], [0.0, -0.6, 0.5], [-0.2, -0.7, 0.6], [-0.4, -0.6, 0.8]])
    points = rb.kinematics.tool_pose(qs)[0]
    pl = plan_path(rb, points, PlanOptions(conventional=False))
    p = rb.kinematics.tool_pose(pl.trajectory.q)[0]
    assert np.abs(p - pl.path.evaluate(pl.trajectory.s)[0]).max() < 1e-6
    assert 0.999 < pl.max_torque_ratio <= 1.001
    with pytest.raises(TppError, match="use 'ignore'"):
        plan_path(rb, np.hstack([points, np.tile([0, 0, 0, 1.0], (4, 1))]),
                  PlanOptions(orientation='follow'))


def test_the_generic_chain_reproduces_the_dh_joint_path_and_dynamics():
    """The paper's model as a SerialChain: the same q, q', q'' and m, b, g as the DH code."""
    dh = load_robot(default_robot_path())
    generic = robot_from_chain(chain_from_robot_model(dh))
    assert generic.kinematics.kind == 'serial'
    path = path_from_points(CONTROL_POINTS)
    grid = path.grid(300)
    _, a = JointPath.build(dh, path, grid.s, piece=grid.piece)
    _, b = JointPath.build(generic, path, grid.s, piece=grid.piece, q_start=a.q[0])
    for x, y in ((a.q, b.q), (a.dq, b.dq), (a.ddq, b.ddq)):
        assert np.abs(x - y).max() < 1e-8 * max(1.0, np.abs(x).max())
    for x, y in zip(dh.kinematics.reduced_dynamics(a.q, a.dq, a.ddq),
                    generic.kinematics.reduced_dynamics(b.q, b.dq, b.ddq)):
        assert np.abs(x - y).max() < 1e-8 * np.abs(x).max()


def test_pure_reorientation_plans():
    """Two poses at one position, the tool turning 0.8 rad: the position stays put."""
    q = np.array([[0.3, -1.6, 1.5, -1.2, -1.5, 0.2]])
    pose = poses_of('ur5e', q)[0]
    turned = poses_of('ur5e', q + [0, 0, 0, 0, 0, 0.8])[0]
    poses = np.array([pose, np.concatenate([pose[:3], turned[3:]])])
    pl = plan_path(robot('ur5e'), poses)
    p, R = robot('ur5e').kinematics.tool_pose(pl.trajectory.q)
    assert np.abs(p - pose[:3]).max() < 1e-6
    assert abs(pl.path_length - 0.8) < 1e-9            # s = rho phi, rho = 1 m/rad
    assert 0.0 < pl.cycle_time < 5.0
    assert pl.max_torque_ratio <= 1.001


def test_redundant_chain_is_refused():
    """A 7-joint chain: refused at load for planning, saying it is redundant."""
    xml = URDF['ur5e'].read_text().replace('</robot>', '''
  <link name="extra"><inertial><mass value="0.1"/><origin xyz="0 0 0.01" rpy="0 0 0"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="joint_7" type="revolute"><parent link="tool0"/><child link="extra"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit effort="10" velocity="1" lower="-1" upper="1"/></joint>
</robot>''')
    rb = load_robot(xml, tip_link='extra')
    assert rb.dof == 7
    with pytest.raises(TppError, match='has 7: a redundant arm') as info:
        require_plannable(rb)
    assert info.value.kind.value == 'robot_model'


def test_position_path_on_a_6_joint_chain_is_refused():
    """Points (positions only) on a 6-joint arm: refused, asking for poses."""
    with pytest.raises(TppError, match='needs 3 joints.*has 6.*poses'):
        plan_path(robot('ur5e'), CONTROL_POINTS)


def test_singular_pose_path_is_refused_naming_s_and_joint():
    """The PUMA's wrist singularity (joint_5 = 0) in the middle of a pure reorientation.

    The tool frame is the wrist centre, so turning joint 5 alone from -0.3 to 0.3 rad is the
    SLERP between the end poses: on the branch through them the path crosses joint_5 = 0 at
    s = 0.3 (rad, rho = 1 m/rad). Other branches pass elsewhere, so the branch is given.
    """
    q = np.array([0.2, -0.5, 0.3, 0.3, 0.0, 0.2])
    qs = np.array([q - [0, 0, 0, 0, 0.3, 0], q + [0, 0, 0, 0, 0.3, 0]])
    poses = poses_of('puma560', qs)
    assert np.abs(poses[0, :3] - poses[1, :3]).max() < 1e-12
    branches = closed_form_branches(robot('puma560').chain, poses[:1, :3], poses[:1, 3:])
    name = min(branches, key=lambda n: np.abs(branches[n].q[0] - qs[0]).max())
    assert np.abs(branches[name].q[0] - qs[0]).max() < 1e-9
    with pytest.raises(TppError) as info:
        plan_path(robot('puma560'), poses, PlanOptions(branch=name))
    exc = info.value
    assert exc.kind.value == 'singular'
    assert abs(exc.s - 0.3) < 0.005
    assert exc.joint in ('joint_4', 'joint_5', 'joint_6')


def test_a_branch_built_after_another_path_is_that_paths_own():
    """Another path on as many nodes gets its own branches, not the kept ones.

    The last task's pose evaluation and closed forms are kept (the ranking builds every
    branch on the same nodes).
    """
    arm = robot('ur5e')
    first = pose_path_from_poses(bezier_poses('ur5e'))
    shifted = bezier_poses('ur5e').copy()
    shifted[1:, 2] += 0.02
    second = pose_path_from_poses(shifted)
    fresh = load_robot(URDF['ur5e'])           # its own kinematics: nothing kept yet
    outcomes = []
    for name in branch_names(arm):
        results = []
        for who, path in ((arm, first), (arm, second), (fresh, second)):
            grid = path.grid(100)
            try:
                results.append(JointPath.build(who, path, grid.s, name, grid.piece)[1].q)
            except TppError as exc:
                results.append(exc.describe())
        outcomes.append(isinstance(results[1], str))
        if isinstance(results[1], str):
            assert results[1] == results[2]
        else:
            np.testing.assert_array_equal(results[1], results[2])
            assert not np.array_equal(results[0], results[1])
    assert not all(outcomes)


def test_joint_samples_carry_the_frames_of_their_q():
    """The samples' frames are the forward kinematics of their q, on and between the nodes.

    The closed form's check frames serve the fitted branch (whole turns apart).
    """
    arm = robot('ur5e')
    path = pose_path_from_poses(bezier_poses('ur5e'))
    grid = path.grid(200)
    joint_path, samples = JointPath.build(arm, path, grid.s, branch_names(arm)[3], grid.piece)
    between = joint_path.evaluate(0.5 * (grid.s[1:] + grid.s[:-1]))
    for js in (samples, between):
        fr = serial_frames(arm.chain, js.q)
        for name in ('R', 'p', 'tool_R', 'tool_p', 'com', 'principal'):
            np.testing.assert_allclose(getattr(js.chain, name), getattr(fr, name), rtol=0,
                                       atol=1e-12)


def test_joint_path_entry_point_and_branch_names():
    """JointPath.build(robot, path, s, branch=name) on a URDF arm; names from its kinematics."""
    rb = robot('ur5e')
    names = branch_names(rb)
    assert len(names) == 8 and all(n.startswith('shoulder_') for n in names)
    path = pose_path_from_poses(bezier_poses('ur5e'))
    grid = path.grid(200)
    jp, samples = JointPath.build(rb, path, grid.s, branch=plan('ur5e').joint_path.branch,
                                  piece=grid.piece)
    assert samples.q.shape == (len(grid.s), 6) and samples.x_s.shape == (len(grid.s), 6)
    # q' solves J q' = x_s.
    kin = rb.kinematics
    J = kin.task_jacobian(samples.chain, 6)
    assert np.abs(np.einsum('ijn,nj->ni', J, samples.dq) - samples.x_s).max() < 1e-9
    with pytest.raises(TppError, match='unknown IK branch'):
        JointPath.build(rb, path, grid.s, branch='right_up')


def test_cli_plans_a_urdf_pose_path_with_its_joint_names(capsys):
    """tpp-plan --robot ur5e.urdf --poses ... --json: the URDF's joint names, a pose task."""
    text = ' '.join(','.join(repr(float(v)) for v in row) for row in bezier_poses('ur5e'))
    assert cli.main(['--robot', str(URDF['ur5e']), '--poses', text, '--json',
                     '--tip-link', 'tool0']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['trajectory']['joint_names'] == list(robot('ur5e').joint_names)
    assert out['task'] == 'pose'
    assert len(out['trajectory']['orientation'][0]) == 4
    assert abs(out['cycle_time'] - plan('ur5e').cycle_time) < 1e-9
    assert cli.main(['--robot', str(URDF['ur5e']), '--poses', text, '--orientation',
                     'ignore']) == 2
    assert "'ignore'" in capsys.readouterr().err


def test_plan_request_takes_urdf_text():
    """load_robot takes the URDF's XML text (robot_description) and plans the same."""
    rb = load_robot(URDF['ur5e'].read_text())
    pl, _ = plan_request(rb, bezier_poses('ur5e'), PlanOptions(conventional=False))
    assert abs(pl.cycle_time - plan('ur5e').cycle_time) < 1e-12


def test_poses_from_messages_reads_pose_like_objects():
    """The PoseArray helper: (x, y, z, qx, qy, qz, qw) rows from Pose-like objects."""
    from types import SimpleNamespace as NS
    from tpp_ros.task_path import poses_from_messages
    msgs = [NS(position=NS(x=1.0, y=2.0, z=3.0), orientation=NS(x=0.0, y=0.0, z=0.0, w=1.0)),
            NS(position=NS(x=4.0, y=5.0, z=6.0), orientation=NS(x=0.0, y=1.0, z=0.0, w=0.0))]
    assert poses_from_messages(msgs).tolist() == [[1, 2, 3, 0, 0, 0, 1], [4, 5, 6, 0, 1, 0, 0]]
    with pytest.raises(TppError, match='pose 0'):
        poses_from_messages([NS(position=NS(x=1.0))])


def test_path_optimisation_refuses_poses():
    """plan_request(..., optimize=True) moves control points: poses are refused, saying so."""
    with pytest.raises(TppError, match='does not take poses'):
        plan_request(robot('ur5e'), bezier_poses('ur5e'), optimize=True)


def test_auto_on_the_ur5e_is_the_fastest_of_its_eight_branches():
    """``auto`` on a 6-joint arm: the least cycle time of the branches planned alone (1e-4).

    The eight closed-form branches are ranked in one stacked problem (branch_ranking.py);
    each one's ranking time equals its time planned alone on the ranking grid (1e-9).
    """
    arm, poses = robot('ur5e'), bezier_poses('ur5e')
    chosen = plan('ur5e')
    times = {}
    for name in branch_names(arm, chosen.path):
        try:
            times[name] = plan_path(arm, poses, PlanOptions(conventional=False,
                                                            branch=name)).cycle_time
        except TppError:
            continue
    assert len(times) >= 4
    assert chosen.cycle_time <= min(times.values()) * (1.0 + 1e-4)
    assert chosen.cycle_time == pytest.approx(times[chosen.joint_path.branch], rel=1e-12)
    grid = chosen.path.grid(planner.RANK_GRID_POINTS)
    built, _ = build_branches(arm, chosen.path, grid, list(times))
    ranking = rank_stacked(arm, grid, {n: b[1] for n, b in built.items()})
    options = replace(PlanOptions(conventional=False), grid_points=planner.RANK_GRID_POINTS)
    for name in ranking.times:
        alone = planner._grid_time(arm, chosen.path, options, name, built[name])
        assert ranking.times[name] == pytest.approx(alone, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize('seed', range(4))
def test_auto_is_the_fastest_branch_on_random_ur5e_pose_paths(seed):
    """On random UR5e pose Beziers auto's time is the least of the branches planned alone.

    The paths are those of benchmarks/bench_rank_margin.py (bent joint-space curves between
    random configurations around the table's); where fewer than two branches plan there is
    nothing to choose and the path is skipped.
    """
    arm = robot('ur5e')
    rng = np.random.default_rng(100 + seed)
    checked = 0
    for _ in range(3):
        q0 = np.array(WAYPOINTS['ur5e'][0]) + rng.uniform(-0.8, 0.8, 6)
        q1 = np.array(WAYPOINTS['ur5e'][1]) + rng.uniform(-0.8, 0.8, 6)
        poses = bent_curve_poses(arm, q0, q1)
        options = PlanOptions(conventional=False)
        times = {}
        for name in branch_names(arm, pose_path_from_poses(poses)):
            try:
                times[name] = plan_path(arm, poses, replace(options, branch=name)).cycle_time
            except TppError:
                continue
        if len(times) < 2:
            continue
        chosen = plan_path(arm, poses, options)
        assert chosen.cycle_time <= min(times.values()) * (1.0 + 1e-4)
        assert chosen.cycle_time == pytest.approx(times[chosen.joint_path.branch], rel=1e-12)
        checked += 1
    assert checked >= 1


def test_the_stacked_segments_join_at_exactly_equal_s():
    """Segment b of the stacked ranking starts exactly where segment b - 1 ends.

    With L the path length, b L may round above L + (b - 1) L (from b = 4 on: with the
    UR5e's eight branches): a join of positive length with the arm at rest at both of its
    ends is a point it cannot move off, which sent the branches after it to be ranked alone.
    On a ranking grid scaled (by a few ulps) so that the sums round that way, the ranking is
    that of the unscaled grid.
    """
    arm = robot('ur5e')
    path = pose_path_from_poses(bezier_poses('ur5e'))
    grid = path.grid(planner.RANK_GRID_POINTS)
    built, _ = build_branches(arm, path, grid, branch_names(arm, path))
    samples = {name: b[1] for name, b in built.items()}
    assert len(samples) >= 5 and grid.s[0] == 0.0
    for k in range(1, 1000):
        s = grid.s * (1.0 + k * np.finfo(float).eps)
        length = s[-1] - s[0]
        if any(s[-1] + (b - 1) * length < b * length for b in range(2, len(samples))):
            break
    else:
        pytest.fail('no scale found whose segment ends round apart')
    ranking = rank_stacked(arm, grid, samples)
    scaled = rank_stacked(arm, replace(grid, s=s), samples)
    assert not scaled.alone and not ranking.alone and set(scaled.times) == set(samples)
    for name, (cycle_time, _) in ranking.times.items():
        assert scaled.times[name][0] == pytest.approx(cycle_time, rel=1e-12)


def test_the_ranking_grid_takes_nodes_of_the_requested_one():
    """ranking_grid: the ranking nodes taken from the requested grid (one path evaluation).

    Where the ranking intervals divide the requested ones, the nodes are every k-th of the
    requested grid (the same positions as path.grid(RANK_GRID_POINTS) to rounding) plus, next
    to each rest end, the requested nodes 1, 3, 6, ... intervals away (so that the interval
    at a rest end is the requested grid's own), and the task is the path's own there (to
    rounding: its batch is another); where they do not, the plain ranking grid with its end
    intervals split to about the requested length, evaluated by the ranking.
    """
    path = pose_path_from_poses(bezier_poses('ur5e'))
    plain = path.grid(planner.RANK_GRID_POINTS)
    grid, task = ranking_grid(path, planner.RANK_GRID_POINTS, 1000)
    full = path.grid(1000)
    k = 1000 // planner.RANK_GRID_POINTS
    ends = np.cumsum(np.arange(1, k))
    ends = ends[ends < k]
    want = np.union1d(np.arange(0, 1001, k), np.concatenate([ends, 1000 - ends]))
    np.testing.assert_array_equal(grid.s, full.s[want])
    np.testing.assert_allclose(full.s[::k], plain.s, rtol=0, atol=1e-15)
    assert grid.s[1] - grid.s[0] == full.s[1] - full.s[0]
    ev = pose_path_from_poses(bezier_poses('ur5e')).evaluate(grid.s, grid.piece)
    for got, want in zip(task, (ev.p, ev.rotation, ev.x_s, ev.x_ss)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())
    grid, task = ranking_grid(path, planner.RANK_GRID_POINTS, 1030)
    assert task is None
    inner = plain.s[1:-1]
    np.testing.assert_array_equal(grid.s[np.isin(grid.s, inner)], inner)
    step = path.length / 1030
    assert grid.s[1] - grid.s[0] == pytest.approx(step, rel=0.1)
    assert grid.s[-1] - grid.s[-2] == pytest.approx(step, rel=0.1)
    grid, task = ranking_grid(path, planner.RANK_GRID_POINTS, planner.RANK_GRID_POINTS)
    assert task is None
    np.testing.assert_array_equal(grid.s, plain.s)


#: A UR5e pose Bezier (bent_curve_poses of these two configurations) on which a branch
#: rides its velocity limits up to the path end: the arm brakes within a fraction of a
#: coarse interval, and a plan pays about h / sqrt(x) for the last interval.
BRAKING_CONFIGURATIONS = ([0.163, -1.225, 1.838, -0.509, -2.116, 0.566],
                          [0.284, -0.551, 1.124, -1.318, -0.63, 1.632])


def test_the_ranking_time_is_within_its_margin_where_the_arm_brakes_at_the_end():
    """The ranking grid's rest ends are the requested grid's: its time stays in the margin.

    On the plain 100-interval grid this branch's time exceeds its plan on 1000 intervals by
    2.2 %, while the ranking margin (10x a row error of 8e-5, at least 1 %) is 1 %: a faster
    branch could have been left out. On the ranking grid it is within a tenth of the margin.
    """
    arm = robot('ur5e')
    poses = bent_curve_poses(arm, *BRAKING_CONFIGURATIONS)
    name = 'shoulder_right-elbow_up-wrist_up'
    options = PlanOptions(conventional=False)
    path = planner.task_path(arm, poses)
    full = plan_path(arm, poses, replace(options, branch=name)).cycle_time
    plain, error = planner._grid_time(arm, path, replace(options, grid_points=100), name)
    assert plain / full - 1.0 > 2.0 * planner._rank_margin(error)
    grid, _ = ranking_grid(path, planner.RANK_GRID_POINTS, 1000)
    ranked, error = planner._grid_time(
        arm, path, replace(options, grid_points=planner.RANK_GRID_POINTS), name, grid=grid)
    assert abs(ranked / full - 1.0) < 0.1 * planner._rank_margin(error)


def test_the_ur5e_branches_built_together_equal_each_built_alone():
    """build_branches (one candidates call, the branches fitted together) = JointPath.build.

    Samples to 1e-10, the same refusals (planning_fixtures.assert_built_together_as_alone).
    """
    arm = robot('ur5e')
    path = pose_path_from_poses(bezier_poses('ur5e'))
    grid = path.grid(planner.RANK_GRID_POINTS)
    built, _, _ = assert_built_together_as_alone(arm, path, grid, branch_names(arm, path),
                                                 1e-10)
    assert len(built) >= 4


@pytest.mark.parametrize('name', sorted(URDF))
def test_reduced_dynamics_reuse_the_task_bias_terms_to_the_bit(name):
    """m, b, g after JointPath.build (the bias's velocity terms reused) equal a fresh pass.

    Also after the ranking's stacked build (its rates and frames laid end to end), and a
    q' that differs anywhere gets its own terms.
    """
    bot = robot(name)
    kin, chain = bot.kinematics, bot.kinematics.chain
    path = pose_path_from_poses(bezier_poses(name))
    grid = path.grid(200)
    _, samples = JointPath.build(bot, path, grid.s, piece=grid.piece)
    assert kin._velocity_of is not None
    fresh = serial_reduced_dynamics(chain, samples.q, samples.dq, samples.ddq,
                                    fr=samples.chain)
    reused = kin.reduced_dynamics(samples.q, samples.dq, samples.ddq, fr=samples.chain)
    for a, b in zip(fresh, reused):
        assert np.array_equal(a, b)
    _, samples = JointPath.build(bot, path, grid.s, piece=grid.piece)
    other = samples.dq.copy()
    other[len(other) // 2, 0] += 1e-3
    moved = serial_reduced_dynamics(chain, samples.q, other, samples.ddq, fr=samples.chain)
    for a, b in zip(moved, kin.reduced_dynamics(samples.q, other, samples.ddq,
                                                fr=samples.chain)):
        assert np.array_equal(a, b)
    ranking, task = ranking_grid(path, 40, 200)
    names = branch_names(bot, path)
    built, _ = build_branches(bot, path, ranking, names, task=task)
    q, dq, ddq, frames = stacked_samples([built[n][1] for n in names if n in built])
    assert np.array_equal(kin._velocity_of[2], dq.T)        # the stacked rates: reused
    fresh = serial_reduced_dynamics(chain, q, dq, ddq, fr=frames)
    for a, b in zip(fresh, kin.reduced_dynamics(q, dq, ddq, fr=frames)):
        assert np.array_equal(a, b)
