"""Sampling a planned time law into a joint trajectory (t, q, q_dot, q_ddot, tau).

Samples are taken every ``period`` from t = 0, with the last one exactly at the cycle time
(so the first is always the start and the last the end, whatever the period).
The planner's samples take q, q' and q'' between two grid nodes from the quintic Hermite
interpolant of the nodes' (q, q', q'') (:func:`grid_joint_path`, exact to O(h^6)); the exact
evaluation (:func:`evaluate_trajectory`, used to re-check a plan on finer samplings) solves the
inverse kinematics at every sampled path position. Then the joint rates by Eq. 20
(q_dot = q' s_dot, q_ddot = q' s_ddot + q'' s_dot^2) and the torques by inverse dynamics of
those states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpp_ros.errors import TppError
from tpp_ros.joint_path import JointPath, JointSamples
from tpp_ros.planning.time_law import TimeLaw
from tpp_ros.robot.drives import STILL_TOL
from tpp_ros.robot.pose_ik import matrix_to_quaternion

#: Longest cycle time sampled, s: ``time_from_start`` (builtin_interfaces/Duration) holds int32
#: seconds, so a longer time would wrap negative in the message (it is some 68 years).
MAX_CYCLE_TIME = float(2 ** 31 - 1)
#: Most samples of one trajectory. Each becomes a JointTrajectoryPoint: 100000 are some 20 MB
#: of message and 1000 s of motion at the default 0.01 s period; 681271 took 1.6 GB at peak.
MAX_TRAJECTORY_POINTS = 100_000
#: Largest error of the interpolated q'' (:func:`grid_joint_path`) from the rounding of the
#: nodes' q, as a share of the largest |q''| at the nodes sampled. That error is some
#: 64 ulp(q) / h^2 (IK rounds q to a few ulp, |d^2 H / du^2| <= 5.8 for the Hermite basis
#: H): on a grid finer than it allows (the UR5e's pose path from some 2700 nodes, the
#: paper's from 6000) the samples are evaluated exactly instead.
GRID_QDD_TOL = 1e-7


@dataclass(frozen=True)
class Trajectory:
    """A sampled trajectory; arrays have one row per sample."""

    joint_names: tuple
    t: np.ndarray        # (M,) s
    s: np.ndarray        # (M,) m along the path
    s_dot: np.ndarray    # (M,) m/s
    s_ddot: np.ndarray   # (M,) m/s^2
    p: np.ndarray        # (M, 3) end point, m
    q: np.ndarray        # (M, n)
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    #: Tool orientation (M, 4) quaternions (qx, qy, qz, qw) of a pose path, else None.
    orientation: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """Time of the last sample (the cycle time)."""
        return float(self.t[-1])


def sample_times(duration: float, period: float) -> np.ndarray:
    """0, period, 2 period, ... and exactly ``duration`` as the last time.

    The first time is always 0 and the last always ``duration``, whatever the period (a
    period longer than the motion gives just these two). Raises TppError('invalid_input') if
    that would be more than MAX_TRAJECTORY_POINTS times, before any is computed.
    """
    if isinstance(period, bool) or not (np.isfinite(period) and period > 0.0):
        raise TppError('invalid_input', f'sample_period must be a positive number of seconds, '
                       f'got {period!r}')
    if not (np.isfinite(duration) and duration >= 0.0):
        raise TppError('invalid_input', f'cannot sample a motion of {duration!r} s')
    if duration == 0.0:
        return np.zeros(1)
    ratio = duration / period * (1.0 + 1e-12)
    if not ratio < MAX_TRAJECTORY_POINTS:          # also when it overflows to inf
        _too_many_points(duration, period, ratio)
    count = int(np.floor(ratio))
    t = np.arange(count + 1) * period
    if count >= 1 and duration - t[-1] <= 1e-9 * period:
        t[-1] = duration                           # the last regular time is the end
    else:
        t = np.append(t, duration)
    if len(t) > MAX_TRAJECTORY_POINTS:
        _too_many_points(duration, period, len(t))
    return t


def _too_many_points(duration, period, count):
    raise TppError('invalid_input', f'the trajectory would have {count:.6g} points (a cycle '
                   f'time of {duration:.6g} s every sample_period {period:.6g} s), more than '
                   f'the {MAX_TRAJECTORY_POINTS} allowed (MAX_TRAJECTORY_POINTS): raise '
                   f'sample_period to at least {duration / (MAX_TRAJECTORY_POINTS - 1):.3g} s')


def require_sampleable(duration: float, period: float) -> None:
    """Refuse, before sampling, a cycle time or a sample count the trajectory cannot hold.

    A cycle time over MAX_CYCLE_TIME is TppError('torque_infeasible') (the limits are too low
    to move along the path within it); more than MAX_TRAJECTORY_POINTS samples is
    TppError('invalid_input') naming sample_period.
    """
    if not duration <= MAX_CYCLE_TIME:
        raise TppError('torque_infeasible', f'the cycle time, {duration:.6g} s, is longer than '
                       f'a trajectory can hold ({MAX_CYCLE_TIME:.0f} s, MAX_CYCLE_TIME: the '
                       'int32 seconds of builtin_interfaces/Duration): the limits of the robot '
                       'model are far too low for this path')
    ratio = duration / period * (1.0 + 1e-12) if period > 0.0 else np.inf
    if not ratio < MAX_TRAJECTORY_POINTS:
        _too_many_points(duration, period, ratio)


def sample_trajectory(joint_path: JointPath, law: TimeLaw, period: float,
                      grid: JointSamples | None = None) -> Trajectory:
    """Evaluate the time law at the sample times and map it to the joints.

    With ``grid``, the joint path on the nodes the profile was planned on, q(s) between two
    nodes is the quintic Hermite interpolant of (q, q', q'') at both (:func:`grid_joint_path`)
    instead of inverse kinematics at every sample (:func:`evaluate_trajectory`, the exact
    evaluation), unless the grid is too fine for it (GRID_QDD_TOL). Raises TppError (see
    :func:`require_sampleable`) before sampling a trajectory too long or of too many points.
    """
    require_sampleable(law.duration, period)
    t = sample_times(law.duration, period)
    s, s_dot, s_ddot = law.evaluate(t)
    if grid is None or not _interpolable(grid, s):
        return _exact_trajectory(joint_path, t, s, s_dot, s_ddot)
    q, dq, ddq = grid_joint_path(grid, s)
    kin = joint_path.robot.kinematics
    fr = kin.frames(q)
    R = None if grid.R is None else np.transpose(fr.tool_R, (2, 0, 1))
    return _trajectory(joint_path.robot, t, s, s_dot, s_ddot, kin.tool_position(fr), q, dq,
                       ddq, fr, R)


def _interpolable(grid: JointSamples, s: np.ndarray) -> bool:
    """Whether q'' interpolated at s is within GRID_QDD_TOL of the exact one.

    The bound is taken on the intervals of the samples (the shortest, the largest |q| and
    |q''| at their right nodes), so that it costs the same on any grid.
    """
    right = np.searchsorted(grid.s, s, side='right')      # the right node of each interval
    right = right[(right > 0) & (right < len(grid.s))]
    if not len(right):                           # all on the end node: the node's values
        return True
    h_min = (grid.s[right] - grid.s[right - 1]).min()
    q_max = np.abs(grid.q[right]).max()
    ddq_max = np.abs(grid.ddq[right]).max()
    return bool(64.0 * np.spacing(q_max) <= GRID_QDD_TOL * ddq_max * h_min * h_min)


def grid_joint_path(grid: JointSamples, s: np.ndarray):
    """q, q' and q'' (M, n) at s by the quintic Hermite interpolant of the grid's nodes.

    On the interval [s_k, s_k+1] of length h, with u = (s - s_k) / h, q is the quintic
    polynomial matching q, q' and q'' at both nodes (exact to O(h^6); q' and q'' are its
    derivatives). It is written as the Taylor polynomial of node k plus
    u^3 (c3 + c4 u + c5 u^2), so that a sample on node k is that node's values exactly: the
    path's end configurations at t = 0 and t = T, whatever the rounding. The rounding of the
    nodes' q (a few ulp) enters q'' as up to some 64 ulp / h^2 (see GRID_QDD_TOL): 1e-9 of q''
    at N = 1000 nodes. A joint still at both nodes (|q'| <= STILL_TOL) keeps the q' of the
    left one.
    """
    nodes = grid.s
    last = len(nodes) - 1
    # The interval k of each sample (a junction's s on the later piece's node); a sample at
    # the end is on the last node (k = last, h = 0, u = 0).
    s = np.minimum(np.maximum(s, nodes[0]), nodes[-1])
    k = np.minimum(np.searchsorted(nodes, s, side='right') - 1, last)
    k1 = np.minimum(k + 1, last)
    h = (nodes[k1] - nodes[k])[:, None]
    h_safe = np.where(h > 0.0, h, 1.0)
    r = (s - nodes[k])[:, None]
    u = r / h_safe
    q0, d0, dd0 = grid.q[k], grid.dq[k], grid.ddq[k]
    # The end values the Taylor polynomial of node k misses, in units of q (h = 0: zero).
    miss = grid.q[k1] - q0 - h * (d0 + 0.5 * h * dd0)
    miss_d = h * (grid.dq[k1] - d0 - h * dd0)
    miss_dd = h * h * (grid.ddq[k1] - dd0)
    c3 = 10.0 * miss - 4.0 * miss_d + 0.5 * miss_dd
    c4 = -15.0 * miss + 7.0 * miss_d - miss_dd
    c5 = 6.0 * miss - 3.0 * miss_d + 0.5 * miss_dd
    uu = u * u
    q = q0 + r * (d0 + 0.5 * r * dd0) + uu * u * (c3 + u * (c4 + u * c5))
    dq = d0 + r * dd0 + uu * (3.0 * c3 + u * (4.0 * c4 + 5.0 * u * c5)) / h_safe
    ddq = dd0 + u * (6.0 * c3 + u * (12.0 * c4 + 20.0 * u * c5)) / (h_safe * h_safe)
    # A joint still at both nodes stays still between them (its friction has no sign): the
    # rounding of its q, some ulp / h in q', must not make it move.
    still = (np.abs(d0) <= STILL_TOL) & (np.abs(grid.dq[k1]) <= STILL_TOL)
    if still.any():
        dq[still] = d0[still]
    return q, dq, ddq


def _moving_sign(dq):
    return np.where(np.abs(dq) <= STILL_TOL, 0.0, np.sign(dq))


def evaluate_trajectory(joint_path: JointPath, law: TimeLaw, t: np.ndarray) -> Trajectory:
    """Trajectory at arbitrary times (also used to re-check a plan on a finer sampling).

    Exact: q by inverse kinematics at the sampled path positions, the end point and the
    orientation those of the path there.
    """
    return _exact_trajectory(joint_path, t, *law.evaluate(t))


def _exact_trajectory(joint_path, t, s, s_dot, s_ddot) -> Trajectory:
    """Return the Trajectory of the time law's samples with IK at every s."""
    js = joint_path.evaluate(s)
    return _trajectory(joint_path.robot, t, s, s_dot, s_ddot, js.p, js.q, js.dq, js.ddq,
                       js.chain, js.R)


def _trajectory(robot, t, s, s_dot, s_ddot, p, q, dq, ddq, fr, R) -> Trajectory:
    """Return the Trajectory of the path states (q, q', q'', their frames) and the time law."""
    qd = dq * s_dot[:, None]
    qdd = dq * s_ddot[:, None] + ddq * (s_dot ** 2)[:, None]
    tau = robot.kinematics.inverse_dynamics(fr, qd, qdd)
    if robot.drives is not None:
        # The motor torque: plus friction, the Coulomb term with the sign of q' (the arm
        # moves forward along the path; at rest the value of the motion that follows or
        # precedes, see tpp_ros/robot/drives.py), none where the joint does not move.
        tau = tau + robot.drives.friction_torque(qd, direction=_moving_sign(dq))
    # + 0.0 turns -0.0 into 0.0 (a zero rate times a negative q' is -0.0; it prints as such)
    return Trajectory(joint_names=robot.joint_names, t=np.asarray(t, dtype=float) + 0.0,
                      s=s + 0.0, s_dot=s_dot + 0.0, s_ddot=s_ddot + 0.0, p=p + 0.0,
                      q=q + 0.0, qd=qd + 0.0, qdd=qdd + 0.0, tau=tau + 0.0,
                      orientation=None if R is None else matrix_to_quaternion(R))
