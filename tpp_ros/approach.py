"""Planning from where the robot is: the branch it is on, and the approach to the path start.

With ``PlanOptions.start_configuration`` (the arm's joint positions now, at rest) a request is
planned as follows (:func:`plan_from_configuration`):

- Each IK branch of :func:`tpp_ros.joint_path.branch_names` that maps the path into joint
  space (reachable, continuous, inside the joint limits) has a start configuration q_b(0).
  The branches are taken in order of their distance ``|q_b(0) - q_now|`` (Euclidean, joint
  space).
- If the nearest is within ``start_tolerance`` of q_now on every joint, the arm is at the
  path start on that branch: the path is planned on it, and only on it (a failure there is
  the answer; the plan's first point is q_b(0), less than the tolerance from q_now).
- Otherwise ``approach='refuse'`` raises TppError('invalid_input') naming each joint's
  offset from the nearest start; ``approach='plan'`` plans the path on the nearest branch
  where it can be planned (a branch whose path or approach fails falls through to the next
  nearest) and prepends the approach: the straight line in joint space from q_now to
  q_b(0), planned time-optimally by the same planner (:class:`JointLine`: q(s) linear,
  q' constant, q'' = 0, s the joint-space arc length in rad; its reduced dynamics from the
  same inverse dynamics, its limits the same torque, velocity and acceleration rows). The
  result is an :class:`ApproachedPlan`: one trajectory, the approach then the path, at rest
  at the junction (the path starts at rest).

The joint limits are a box, so the line between two configurations inside it stays inside;
the holding check applies along the line as along any path. Nothing here imports rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tpp_ros.branch_ranking import build_branches, ranking_grid
from tpp_ros.errors import ErrorKind, TppError
from tpp_ros.joint_path import branch_names, JointSamples, task_of, TaskSamples
from tpp_ros.orientation import quaternion_to_matrix
from tpp_ros.path import Path
from tpp_ros.planner import branches_refused, Plan, plan_branch, plan_joint_path, \
    PlanOptions, RANK_GRID_POINTS, torque_ratio
from tpp_ros.robot.kinematics import wrap
from tpp_ros.robot.model import RobotModel
from tpp_ros.sampling import Trajectory
from tpp_ros.task_path import PosePath

#: The ``ik_branch`` of an approach plan (it follows no IK branch).
APPROACH_BRANCH = 'joint_line'
#: Offsets up to this (rad or m) count as none, whatever ``start_tolerance``: a shorter line
#: is no motion a controller could follow.
MIN_APPROACH = 1e-9
#: Rounding slack of the joint-limit check of the start configuration (rad or m).
_LIMIT_SLACK = 1e-9


class JointLine(Path):
    """The straight line in joint space from ``q_from`` to ``q_to``, by joint-space arc length.

    ``q(s) = q_from + (s / L) (q_to - q_from)``, s in [0, L], L = ``|q_to - q_from|`` (rad;
    m for prismatic joints): q' constant of unit norm, q'' = 0. As a :class:`Path` its
    points are the end point's (forward kinematics), so the planner's checks apply as they
    are; its length is L, not metres.
    """

    def __init__(self, robot: RobotModel, q_from, q_to):
        self.robot = robot
        self.q_from = np.array(q_from, dtype=float)
        self.q_to = np.array(q_to, dtype=float)
        self.length = float(np.linalg.norm(self.q_to - self.q_from))
        if not self.length > MIN_APPROACH:
            raise TppError('degenerate_path', 'the approach has zero length: the arm is at the '
                           'path start')

    def joints(self, s):
        """Return q, q', q'' at the positions ``s`` (N, n); exactly q_from and q_to at the ends."""
        f = (np.atleast_1d(np.asarray(s, dtype=float)) / self.length)[:, None]
        q = (1.0 - f) * self.q_from + f * self.q_to
        dq = np.broadcast_to((self.q_to - self.q_from) / self.length, q.shape).copy()
        return q, dq, np.zeros_like(q)

    def samples(self, s) -> JointSamples:
        """Return the planner's joint samples of the line at ``s`` (tool p, p_s = J q').

        Through the robot's kinematics object, so any model (DH or URDF) takes it; for a
        6-joint chain the samples also hold the pose rows (x_s = J q', x_ss = J' q').
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        q, dq, ddq = self.joints(s)
        kin = self.robot.kinematics
        fr = kin.frames(q)
        dim = 6 if self.robot.dof == 6 else 3
        J = kin.task_jacobian(fr, dim)                          # (dim, n, N)
        x_s = np.einsum('inN,Nn->Ni', J, dq)
        x_ss = np.ascontiguousarray(kin.task_bias(fr, dq.T, dim).T)   # J' q' (q'' = 0)
        p = np.ascontiguousarray(kin.tool_position(fr))
        R = None
        if dim == 6:
            R = kin.tool_pose(q)[1]
        return JointSamples(s=s, p=p, p_s=np.ascontiguousarray(x_s[:, :3]),
                            p_ss=np.ascontiguousarray(x_ss[:, :3]), q=q, dq=dq, ddq=ddq,
                            chain=fr, x_s=x_s if dim == 6 else None,
                            x_ss=x_ss if dim == 6 else None, R=R)

    def evaluate(self, s, piece=None):
        """Return the end point's p, p_s, p_ss along the line (Path interface)."""
        js = self.samples(s)
        return js.p, js.p_s, js.p_ss


class JointLinePath:
    """The joint path of a :class:`JointLine` (what the planner needs of a JointPath)."""

    branch = APPROACH_BRANCH

    def __init__(self, robot: RobotModel, line: JointLine):
        self.robot = robot
        self.path = line

    @classmethod
    def build(cls, robot: RobotModel, line: JointLine, s: np.ndarray, piece=None):
        """Return (JointLinePath, JointSamples on ``s``): the stand-in for JointPath.build."""
        joint_path = cls(robot, line)
        return joint_path, joint_path.evaluate(s)

    def evaluate(self, s: np.ndarray, piece=None) -> JointSamples:
        """Return the joint path at any s (the line is its own joint path)."""
        return self.path.samples(s)


def plan_approach(robot: RobotModel, q_from, q_to, options: PlanOptions) -> Plan:
    """Plan the time-optimal motion along the joint-space line from ``q_from`` to ``q_to``.

    From rest to rest on ``options``' grid and sample period; its ``path`` is the
    :class:`JointLine`, its ``cycle_time`` the approach time. Raises TppError like the
    planner (e.g. a joint that cannot hold the arm somewhere on the line).
    """
    line = JointLine(robot, q_from, q_to)
    line_options = replace(options, branch=APPROACH_BRANCH, start_configuration=None,
                           start_speed=0.0, end_speed=0.0)
    return plan_joint_path(robot, line, line_options, JointLinePath.build)


@dataclass(frozen=True)
class ApproachedPlan:
    """The approach to the path start and the path, as one motion.

    ``approach`` (a :class:`Plan` along the :class:`JointLine`, s in rad) and ``path_plan``
    (the path's :class:`Plan`) are each complete plans from rest to rest; ``trajectory`` is
    both on one time axis: the approach's samples, then the path's shifted by the approach
    time (the path's first sample, the same rest configuration, left out). During the
    approach its path position ``s`` and speeds ``s_dot``, ``s_ddot`` are 0 (the arm is not
    on the path yet); the junction point carries the approach's final deceleration (the
    acceleration jumps there, at rest, as at any stop). The rest of the interface is the
    path plan's, with times of both: ``cycle_time`` = ``approach_time`` + ``path_time``.
    """

    approach: Plan
    path_plan: Plan
    trajectory: Trajectory
    start_configuration: np.ndarray

    @property
    def approach_time(self) -> float:
        """Time of the approach, s."""
        return self.approach.cycle_time

    @property
    def path_time(self) -> float:
        """Time along the path, s."""
        return self.path_plan.cycle_time

    @property
    def cycle_time(self) -> float:
        """Time of the whole motion, approach and path, s."""
        return self.approach_time + self.path_time

    @property
    def conventional_cycle_time(self) -> float:
        """The trapezoids' time of the approach plus the path's, s (nan if not computed)."""
        return self.approach.conventional_cycle_time + self.path_plan.conventional_cycle_time

    @property
    def max_torque_ratio(self) -> float:
        """Largest tau / limit over the whole trajectory."""
        return torque_ratio(self.robot, self.trajectory.tau, self.trajectory.qd)

    @property
    def timings(self) -> dict:
        """Stage timings, ms: the path plan's, and the approach's total as ``approach``."""
        return {**self.path_plan.timings, 'approach': sum(self.approach.timings.values())}

    def __getattr__(self, name):
        """Everything else (robot, path, joint_path, profile, rows, nodes, ...): the path's."""
        if name.startswith('__') or name in ('approach', 'path_plan'):
            raise AttributeError(name)
        return getattr(self.path_plan, name)

    def summary(self) -> dict:
        """Return the path plan's summary with the times of both and the approach's values."""
        out = self.path_plan.summary()
        line = self.approach.path
        out.update({
            'cycle_time': self.cycle_time,
            'approach_time': self.approach_time,
            'path_time': self.path_time,
            'conventional_cycle_time': (None if self.path_plan.conventional is None
                                        else self.conventional_cycle_time),
            'max_torque_ratio': self.max_torque_ratio,
            'samples': int(len(self.trajectory.t)),
            'timings_ms': dict(self.timings),
            'approach': {'from': line.q_from.tolist(), 'to': line.q_to.tolist(),
                         'length': line.length,
                         'grid_points': int(self.approach.nodes.intervals),
                         'max_torque_ratio': self.approach.max_torque_ratio},
        })
        return out


def join_trajectories(first: Trajectory, second: Trajectory) -> Trajectory:
    """Return ``first`` then ``second`` (shifted by first's duration) as one trajectory.

    ``second``'s first sample is left out (the rest state both share); path positions and
    speeds of ``first`` are 0 (it is the approach, before the path).
    """
    shift = first.duration
    zero = np.zeros(len(first.t))

    def cat(a, b):
        return np.concatenate((a, b[1:]))

    return Trajectory(joint_names=second.joint_names, t=cat(first.t, second.t + shift),
                      s=cat(zero, second.s), s_dot=cat(zero, second.s_dot),
                      s_ddot=cat(zero, second.s_ddot), p=cat(first.p, second.p),
                      q=cat(first.q, second.q), qd=cat(first.qd, second.qd),
                      qdd=cat(first.qdd, second.qdd), tau=cat(first.tau, second.tau),
                      orientation=(None if first.orientation is None
                                   or second.orientation is None
                                   else cat(first.orientation, second.orientation)))


@dataclass(frozen=True)
class BranchStart:
    """Where one branch puts the path start: q_b(0), or why the branch cannot follow the path."""

    name: str
    q: np.ndarray | None
    error: TppError | None = None


def branch_starts(robot: RobotModel, path: Path, grid_points: int = RANK_GRID_POINTS) -> list:
    """Return a :class:`BranchStart` per branch of :func:`branch_names`.

    The joint paths of all branches are built together on the ranking grid of ``auto``
    (:func:`tpp_ros.branch_ranking.ranking_grid`: RANK_GRID_POINTS intervals; a branch's
    start configuration does not depend on the grid) by
    :func:`tpp_ros.branch_ranking.build_branches`, which refuses a branch exactly as
    :meth:`JointPath.build` would on its own, so a branch that cannot follow the path
    (unreachable, discontinuous, outside the limits, singular) says why here. Built one by
    one, the eight branches of a UR arm cost about twice a whole plan. ``grid_points``: the
    intervals of the plan to follow: where the path keeps its evaluations, the task is
    evaluated once on that grid, for these branches and the plan.
    """
    grid, task = ranking_grid(path, min(RANK_GRID_POINTS, grid_points), grid_points)
    names = branch_names(robot)
    built, failures = build_branches(robot, path, grid, names, task=task)
    return [BranchStart(name, None, failures[name]) if name in failures
            else BranchStart(name, built[name][1].q[0].copy()) for name in names]


def check_start_configuration(robot: RobotModel, q) -> np.ndarray:
    """Return the start configuration as an array, or raise TppError('invalid_input').

    Refused: a count other than the model's joints, and a joint outside its limits.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.dof,):
        raise TppError('invalid_input', f'the start configuration has {q.size} joint '
                       f'positions, the model {robot.dof} ({", ".join(robot.joint_names)})')
    for j, name in enumerate(robot.joint_names):
        lo, hi = robot.position_min[j], robot.position_max[j]
        if not lo - _LIMIT_SLACK <= q[j] <= hi + _LIMIT_SLACK:
            unit, scale = ('deg', np.degrees) if robot.revolute[j] else ('m', float)
            raise TppError('invalid_input', f'the start configuration has {name} at '
                           f'{scale(q[j]):.4g} {unit}, outside its limits '
                           f'[{scale(lo):.4g}, {scale(hi):.4g}] {unit} (is the model the '
                           'robot\'s?)', joint=name, joint_index=j)
    return q


def offsets_text(robot: RobotModel, offset: np.ndarray, tolerance: float) -> str:
    """Each joint's offset, e.g. ``joint_1 +0.2500 rad (beyond 0.01), joint_2 ...``."""
    parts = []
    for j, name in enumerate(robot.joint_names):
        unit = 'rad' if robot.revolute[j] else 'm'
        beyond = f' (beyond {tolerance:g})' if abs(offset[j]) > tolerance else ''
        parts.append(f'{name} {offset[j]:+.4f} {unit}{beyond}')
    return ', '.join(parts)


def plan_from_configuration(robot: RobotModel, path: Path, options: PlanOptions):
    """Plan ``path`` from ``options.start_configuration`` (see the module docstring).

    Returns a :class:`Plan` (the arm at the path start) or an :class:`ApproachedPlan`;
    raises TppError: a bad start configuration, the arm away from the start with
    ``approach='refuse'``, or every branch failing (:func:`tpp_ros.planner.branches_refused`).
    """
    q_now = check_start_configuration(robot, options.start_configuration)
    if options.start_speed != 0.0:
        raise TppError('invalid_input', 'a start configuration is a state at rest: '
                       f'start_speed must be 0, got {options.start_speed!r}')
    tolerance = max(options.start_tolerance, MIN_APPROACH)
    at_start = _plan_at_start(robot, path, options, q_now, tolerance)
    if at_start is not None:
        return at_start
    starts = branch_starts(robot, path, options.grid_points)
    usable = sorted((s for s in starts if s.q is not None),
                    key=lambda s: float(np.linalg.norm(s.q - q_now)))
    if not usable:
        raise branches_refused({s.name: s.error for s in starts})
    nearest = usable[0]
    offset = nearest.q - q_now
    if np.abs(offset).max() <= tolerance:
        try:
            return plan_branch(robot, path, options, nearest.name)
        except TppError as exc:
            raise TppError(exc.kind, f'the arm is at the path start on branch {nearest.name}, '
                           f'which cannot plan it: {exc.reason}', s=exc.s, joint=exc.joint,
                           joint_index=exc.joint_index) from None
    if options.approach != 'plan':
        worst = int(np.argmax(np.abs(offset)))
        raise TppError('invalid_input', 'the arm is not at the path start (nearest: branch '
                       f'{nearest.name}): {offsets_text(robot, offset, tolerance)}; move it '
                       "there or let the planner approach it (approach 'plan')",
                       joint=robot.joint_names[worst], joint_index=worst)
    failures = {s.name: s.error for s in starts if s.q is None}
    for start in usable:
        try:
            path_plan = plan_branch(robot, path, options, start.name)
            target = path_plan.trajectory.q[0]
            if np.abs(target - q_now).max() <= tolerance:   # at this start after all
                return path_plan
            approach = _approach(robot, q_now, target, options, start.name)
        except TppError as exc:
            failures[start.name] = exc
            continue
        return ApproachedPlan(approach=approach, path_plan=path_plan,
                              trajectory=join_trajectories(approach.trajectory,
                                                           path_plan.trajectory),
                              start_configuration=q_now)
    raise branches_refused({s.name: failures[s.name] for s in starts})


def _plan_at_start(robot, path, options, q_now, tolerance):
    """Return the plan of the branch the arm is at the start of, if that is plain; else None.

    The usual request from a robot: the arm waits at the path start. Its branch is found
    without building every branch's joint path (:func:`branch_starts`): the closed form at
    s = 0 gives each branch's start to whole turns (a branch's fitted start differs from it
    by whole turns of revolute joints), so the wrapped offsets bound each branch's distance
    from below. The branch nearest by that bound is planned; its plan is the answer if its
    first point is within ``tolerance`` of q_now on every joint and no other branch's bound
    comes as near (then it is the nearest start the full search would find). In every other
    case (no branch near, a tie, a failure) None: :func:`plan_from_configuration` searches
    and words the answer as before.
    """
    names = branch_names(robot)
    if len(names) < 2:
        return None
    s = np.zeros(1)
    try:
        task = _start_pose(path)
        starts = [(name, q[0]) for name, q in robot.kinematics.candidates(task, s, 'auto')
                  if isinstance(q, np.ndarray) and name in names]
    except TppError:
        return None
    if not starts:
        return None
    offsets = np.array([q - q_now for _, q in starts])
    offsets[:, robot.revolute] = wrap(offsets[:, robot.revolute])
    bounds = np.linalg.norm(offsets, axis=1)
    order = np.argsort(bounds, kind='stable')
    nearest = int(order[0])
    if np.abs(offsets[nearest]).max() > tolerance:
        return None
    try:
        plan = plan_branch(robot, path, options, starts[nearest][0])
    except TppError:
        return None
    offset = plan.trajectory.q[0] - q_now
    others = bounds[order[1:]]
    if np.abs(offset).max() > tolerance or (
            others.size and others[0] <= np.linalg.norm(offset)):
        return None
    return plan


def _start_pose(path) -> TaskSamples:
    """Return the task path at s = 0 as TaskSamples of one node (its rates left zero).

    A pose path starts at its first control pose (as used: unit quaternion, signs made
    consistent); evaluating it at one node would cost most of a whole grid's evaluation.
    """
    if isinstance(path, PosePath):
        pose = path.control_poses[0]
        return TaskSamples(pose[None, :3], quaternion_to_matrix(pose[3:])[None],
                           np.zeros((1, 6)), np.zeros((1, 6)))
    return task_of(path, np.zeros(1), np.zeros(1, dtype=int))


def _approach(robot, q_now, target, options, branch) -> Plan:
    """Plan the approach to ``target`` (branch ``branch``'s start); errors say it is that."""
    try:
        return plan_approach(robot, q_now, target, options)
    except TppError as exc:
        length = float(np.linalg.norm(target - q_now))
        raise TppError(exc.kind, f'the approach to the path start on branch {branch} (a '
                       f'joint-space line of {length:.4g} rad from the start configuration'
                       f'{_where(exc, length)}): {exc.reason}', s=0.0, joint=exc.joint,
                       joint_index=exc.joint_index) from None


def _where(error: TppError, length: float) -> str:
    """``, at 40 % of it`` for an error with a place on the line."""
    if error.s is None or error.kind == ErrorKind.INVALID_INPUT:
        return ''
    return f', at {100.0 * error.s / length:.0f} % of it'
