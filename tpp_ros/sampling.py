"""Sampling a planned time law into a joint trajectory (t, q, q_dot, q_ddot, tau).

Samples are taken every ``period`` from t = 0, with the last one exactly at the cycle time.
q is computed by inverse kinematics at the sampled path positions (not interpolated), the
joint rates by Eq. 20 (q_dot = q' s_dot, q_ddot = q' s_ddot + q'' s_dot^2) and the torques by
inverse dynamics of those states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpp_ros.errors import TppError
from tpp_ros.joint_path import JointPath
from tpp_ros.planning.time_law import TimeLaw
from tpp_ros.robot.chain import inverse_dynamics3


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

    @property
    def duration(self) -> float:
        """Time of the last sample (the cycle time)."""
        return float(self.t[-1])


def sample_times(duration: float, period: float) -> np.ndarray:
    """0, period, 2 period, ... and exactly ``duration`` as the last time."""
    if not (np.isfinite(period) and period > 0.0):
        raise TppError('invalid_input', f'sample period must be positive, got {period}')
    count = int(np.floor(duration / period * (1.0 + 1e-12)))
    t = np.arange(count + 1) * period
    if duration - t[-1] <= 1e-9 * max(period, duration):
        t[-1] = duration
    else:
        t = np.append(t, duration)
    return t


def sample_trajectory(joint_path: JointPath, law: TimeLaw, period: float) -> Trajectory:
    """Evaluate the time law at the sample times and map it to the joints."""
    t = sample_times(law.duration, period)
    return evaluate_trajectory(joint_path, law, t)


def evaluate_trajectory(joint_path: JointPath, law: TimeLaw, t: np.ndarray) -> Trajectory:
    """Trajectory at arbitrary times (also used to re-check a plan on a finer sampling)."""
    s, s_dot, s_ddot = law.evaluate(t)
    js = joint_path.evaluate(s)
    qd = js.dq * s_dot[:, None]
    qdd = js.dq * s_ddot[:, None] + js.ddq * (s_dot ** 2)[:, None]
    robot = joint_path.robot
    tau = inverse_dynamics3(robot, js.chain, qd, qdd)
    return Trajectory(joint_names=robot.joint_names, t=np.asarray(t, dtype=float), s=s,
                      s_dot=s_dot, s_ddot=s_ddot, p=js.p, q=js.q, qd=qd, qdd=qdd, tau=tau)
