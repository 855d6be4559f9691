"""The checks joint_trajectory_controller (Jazzy) applies to a JointTrajectory, as a test helper.

Mirrors ``JointTrajectoryController::validate_trajectory_msg``: joint names given (and here
also unique), at least one point, ``positions`` sized like ``joint_names`` at every point,
``velocities``/``accelerations`` empty or of that size, ``time_from_start`` strictly
increasing, last velocities zero (within float epsilon, as the controller's
``allow_nonzero_velocity_at_trajectory_end: false`` default), no ``effort`` unless the
controller has an effort command interface, and a zero ``header.stamp`` or one whose end is
not in the past. Beyond the controller: every number finite, and (``require``) the fields this
planner promises.
"""

from __future__ import annotations

import math

import numpy as np

FLOAT_EPSILON = float(np.finfo(np.float32).eps)   # std::numeric_limits<float>::epsilon()


def _ns(duration) -> int:
    return duration.sec * 1_000_000_000 + duration.nanosec


def trajectory_problems(msg, allow_effort: bool = False, expected_joints=None,
                        require_velocities: bool = True,
                        require_accelerations: bool = True) -> list:
    """Return what joint_trajectory_controller (or this planner's contract) would reject."""
    problems = []
    names = list(msg.joint_names)
    if not names:
        problems.append('empty joint names')
    if any(not n for n in names):
        problems.append(f'an empty joint name in {names}')
    if len(set(names)) != len(names):
        problems.append(f'joint names not unique: {names}')
    if expected_joints is not None and names != list(expected_joints):
        problems.append(f'joint names {names} differ from the controller joints '
                        f'{list(expected_joints)}')
    if not msg.points:
        return problems + ['empty trajectory (no points)']
    if msg.header.stamp.sec != 0 or msg.header.stamp.nanosec != 0:
        problems.append('header.stamp is not zero (this planner promises "start now")')
    n = len(names)
    previous = None
    for i, point in enumerate(msg.points):
        fields = {'positions': point.positions, 'velocities': point.velocities,
                  'accelerations': point.accelerations, 'effort': point.effort}
        if len(point.positions) != n:
            problems.append(f'point {i}: {len(point.positions)} positions for {n} joints')
        for name in ('velocities', 'accelerations'):
            size = len(fields[name])
            if size not in (0, n):
                problems.append(f'point {i}: {size} {name} for {n} joints')
        if require_velocities and len(point.velocities) != n:
            problems.append(f'point {i}: velocities not filled')
        if require_accelerations and len(point.accelerations) != n:
            problems.append(f'point {i}: accelerations not filled')
        if len(point.effort) and not allow_effort:
            problems.append(f'point {i}: effort given, but the controller has no effort '
                            'command interface')
        if allow_effort and len(point.effort) not in (0, n):
            problems.append(f'point {i}: {len(point.effort)} efforts for {n} joints')
        for name, values in fields.items():
            if not all(math.isfinite(v) for v in values):
                problems.append(f'point {i}: {name} not finite')
        t = _ns(point.time_from_start)
        if point.time_from_start.sec < 0 or t < 0:
            problems.append(f'point {i}: negative time_from_start')
        if previous is not None and t <= previous:
            problems.append(f'points {i - 1} and {i}: time_from_start not strictly increasing '
                            f'({previous} ns, {t} ns)')
        previous = t
    last = msg.points[-1]
    for name, v in zip(names, last.velocities):
        if abs(v) > FLOAT_EPSILON:
            problems.append(f'velocity of the last point of {name} is not zero: {v!r}')
    return problems


def assert_valid_trajectory(msg, **kwargs) -> None:
    """Fail with every problem listed if the controller would reject ``msg``."""
    problems = trajectory_problems(msg, **kwargs)
    assert not problems, 'joint_trajectory_controller would reject the trajectory:\n  ' + \
        '\n  '.join(problems)


def times(msg) -> np.ndarray:
    """Return ``time_from_start`` of every point, s."""
    return np.array([_ns(p.time_from_start) / 1e9 for p in msg.points])
