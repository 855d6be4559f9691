"""Forward kinematics, Jacobian and its derivative, batched over configurations (Eq. 1-2, 9-14).

Every function takes ``q`` of shape (N, n) and works on all N configurations at once; the only
Python loops run over the n joints. Joint ``i`` (0-based) moves about (or along) the z axis of
frame ``i``; frame 0 is the base.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpp_ros.robot.model import RobotModel


_TWO_PI = 2.0 * np.pi


def wrap(q):
    """Return angles wrapped to [-pi, pi): ``(q + pi) % (2 pi) - pi`` to the bit.

    numpy's float remainder is slow (fmod, element by element); for r = q + pi in
    [-2 pi, 4 pi) (IK angles, steps between wrapped angles) it is r + 2 pi for r < 0 (as the
    remainder itself adds it), r - 2 pi (exact: Sterbenz) from 2 pi on, else r.
    """
    r = np.asarray(q) + np.pi
    if r.size and r.min() >= -_TWO_PI and r.max() < 2.0 * _TWO_PI:       # False for NaN
        r = np.where(r < 0.0, r + _TWO_PI, np.where(r >= _TWO_PI, r - _TWO_PI, r))
    else:
        r = r % _TWO_PI
    return r - np.pi


def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (..., 3) arrays (cheaper than ``np.cross`` for small n)."""
    u0, u1, u2 = u[..., 0], u[..., 1], u[..., 2]
    v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
    return np.stack((u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0), axis=-1)


def dh_transforms(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Return the link transforms A_i(q_i) of Eq. 1, shape (N, n, 4, 4)."""
    q = np.atleast_2d(q)
    theta = np.where(robot.revolute, q + robot.theta, robot.theta)
    d = np.where(robot.revolute, robot.d, q + robot.d)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(robot.alpha), np.sin(robot.alpha)
    A = np.zeros(q.shape + (4, 4))
    A[..., 0, 0] = ct
    A[..., 0, 1] = -st * ca
    A[..., 0, 2] = st * sa
    A[..., 0, 3] = robot.a * ct
    A[..., 1, 0] = st
    A[..., 1, 1] = ct * ca
    A[..., 1, 2] = -ct * sa
    A[..., 1, 3] = robot.a * st
    A[..., 2, 1] = sa
    A[..., 2, 2] = ca
    A[..., 2, 3] = d
    A[..., 3, 3] = 1.0
    return A


def frame_transforms(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Return T_0 = I, T_i = A_1 ... A_i (Eq. 2) for i = 0..n, shape (N, n+1, 4, 4)."""
    A = dh_transforms(robot, q)
    N, n = A.shape[0], A.shape[1]
    T = np.empty((N, n + 1, 4, 4))
    T[:, 0] = np.eye(4)
    for i in range(n):
        T[:, i + 1] = T[:, i] @ A[:, i]
    return T


@dataclass(frozen=True)
class Frames:
    """Joint axes, frame origins and the end point of a batch of configurations."""

    T: np.ndarray   # (N, n+1, 4, 4)
    z: np.ndarray   # (N, n+1, 3) z axis of each frame, base coordinates
    o: np.ndarray   # (N, n+1, 3) origin of each frame
    p: np.ndarray   # (N, 3) end point (tool offset in the last frame)


def frames(robot: RobotModel, q: np.ndarray) -> Frames:
    """Compute all frames of the chain for each configuration."""
    T = frame_transforms(robot, q)
    p = T[:, -1, :3, :3] @ robot.tool_offset + T[:, -1, :3, 3]
    return Frames(T=T, z=T[:, :, :3, 2], o=T[:, :, :3, 3], p=p)


def forward_kinematics(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """End-point position p(q) in the base frame, shape (N, 3)."""
    return frames(robot, q).p


def jacobian(robot: RobotModel, q: np.ndarray, fr: Frames | None = None) -> np.ndarray:
    """Position Jacobian dp/dq (Eq. 9, 13), shape (N, 3, n)."""
    fr = frames(robot, q) if fr is None else fr
    n = robot.dof
    z, o = fr.z[:, :n], fr.o[:, :n]
    lever = fr.p[:, None, :] - o
    cols = np.where(robot.revolute[None, :, None], cross(z, lever), z)
    return np.swapaxes(cols, 1, 2)


def jacobian_dot_qdot(robot: RobotModel, q: np.ndarray, qd: np.ndarray,
                      fr: Frames | None = None, J: np.ndarray | None = None) -> np.ndarray:
    """Return the velocity-product term J'(q, q') q' = q'^T H(q) q' (Eq. 12, 14), shape (N, 3).

    This is the end-point acceleration when q'' = 0, computed with a velocity recursion
    (O(n) cross products) instead of building the Hessian.
    """
    fr = frames(robot, q) if fr is None else fr
    J = jacobian(robot, q, fr) if J is None else J
    qd = np.atleast_2d(qd)
    n = robot.dof
    pdot = np.einsum('nij,nj->ni', J, qd)
    omega = np.zeros_like(pdot)        # angular velocity of the link carrying axis i
    odot = np.zeros_like(pdot)         # velocity of frame origin i
    acc = np.zeros_like(pdot)
    for i in range(n):
        zi, oi = fr.z[:, i], fr.o[:, i]
        zdot = cross(omega, zi)
        if robot.revolute[i]:
            jdot = cross(zdot, fr.p - oi) + cross(zi, pdot - odot)
            omega_next = omega + qd[:, i:i + 1] * zi
            odot_next = odot + cross(omega_next, fr.o[:, i + 1] - oi)
        else:
            jdot = zdot
            omega_next = omega
            odot_next = odot + cross(omega, fr.o[:, i + 1] - oi) + qd[:, i:i + 1] * zi
        acc += qd[:, i:i + 1] * jdot
        omega, odot = omega_next, odot_next
    return acc


def position_hessian(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Hessian d^2 p / dq_i dq_j of the end point (Eq. 12), shape (N, 3, n, n).

    Not used on the planner's hot path (see :func:`jacobian_dot_qdot`); kept for analysis and
    as an independent check of the velocity recursion.
    """
    fr = frames(robot, q)
    J = jacobian(robot, q, fr)
    n = robot.dof
    N = J.shape[0]
    H = np.zeros((N, 3, n, n))
    for i in range(n):
        zi, oi = fr.z[:, i], fr.o[:, i]
        for j in range(n):
            zj, oj = fr.z[:, j], fr.o[:, j]
            if j < i and robot.revolute[j]:
                dz = cross(zj, zi)
                do = cross(zj, oi - oj)
            elif j < i:
                dz = np.zeros_like(zi)
                do = zj
            else:
                dz = np.zeros_like(zi)
                do = np.zeros_like(zi)
            if robot.revolute[i]:
                H[:, :, i, j] = cross(dz, fr.p - oi) + cross(zi, J[:, :, j] - do)
            else:
                H[:, :, i, j] = dz
    return H
