"""Inverse dynamics tau = M(q) q'' + q'^T C(q) q' + G(q) (Eq. 16, 19), batched.

The hot path uses a recursive Newton-Euler formulation in base-frame coordinates: O(n) per
configuration and vectorised over the batch. ``tpp_ros.robot.lagrange_euler`` is the paper's
Lagrange-Euler form of the same equations; the tests check one against the other.
"""

from __future__ import annotations

import numpy as np

from tpp_ros.robot.kinematics import cross, Frames, frames
from tpp_ros.robot.model import RobotModel


def inverse_dynamics(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     gravity=True, fr: Frames | None = None) -> np.ndarray:
    """Joint torques (forces for prismatic joints) for each state, shape (N, n).

    ``gravity`` is True (the model's gravity), False, or an (N, 3) array of gravity vectors,
    one per state (lets one call compute several terms of Eq. 21 at once). Includes the
    actuator inertia I^a q'' of Eq. 16 when the model has any.
    """
    q, qd, qdd = np.atleast_2d(q), np.atleast_2d(qd), np.atleast_2d(qdd)
    fr = frames(robot, q) if fr is None else fr
    n = robot.dof
    N = q.shape[0]
    R = fr.T[:, 1:, :3, :3]                       # (N, n, 3, 3) link frame orientations
    z, o = fr.z, fr.o
    com = np.einsum('nkij,kj->nki', R, robot.com) + o[:, 1:]   # centres of mass, base frame

    # Forward pass: link angular velocity/acceleration and centre-of-mass acceleration.
    omega = np.zeros((N, 3))
    alpha = np.zeros((N, 3))
    if gravity is True:
        gravity = robot.gravity
    elif gravity is False:
        gravity = np.zeros(3)
    acc_o = -np.broadcast_to(gravity, (N, 3))   # a fictitious base acceleration -g
    omegas, alphas, acc_com = [], [], []
    for i in range(n):
        zi = z[:, i]
        r = o[:, i + 1] - o[:, i]
        if robot.revolute[i]:
            omega_new = omega + qd[:, i:i + 1] * zi
            alpha = alpha + qdd[:, i:i + 1] * zi + cross(omega, qd[:, i:i + 1] * zi)
            omega = omega_new
            acc_o = acc_o + cross(alpha, r) + cross(omega, cross(omega, r))
        else:
            acc_o = (acc_o + cross(alpha, r) + cross(omega, cross(omega, r))
                     + 2.0 * cross(omega, qd[:, i:i + 1] * zi) + qdd[:, i:i + 1] * zi)
        rc = com[:, i] - o[:, i + 1]
        acc_com.append(acc_o + cross(alpha, rc) + cross(omega, cross(omega, rc)))
        omegas.append(omega)
        alphas.append(alpha)

    # Backward pass: force and moment (about the joint's origin o_i) on each link.
    tau = np.empty((N, n))
    force = np.zeros((N, 3))
    moment = np.zeros((N, 3))
    for i in reversed(range(n)):
        Ib = R[:, i] @ robot.inertia[i] @ np.swapaxes(R[:, i], 1, 2)
        f_link = robot.mass[i] * acc_com[i]
        w = omegas[i]
        Iw = np.einsum('nij,nj->ni', Ib, w)
        Ia = np.einsum('nij,nj->ni', Ib, alphas[i])
        moment = (moment + cross(o[:, i + 1] - o[:, i], force)
                  + cross(com[:, i] - o[:, i], f_link) + Ia + cross(w, Iw))
        force = force + f_link
        axis_load = moment if robot.revolute[i] else force
        tau[:, i] = np.einsum('ni,ni->n', axis_load, z[:, i])
    return tau + robot.actuator_inertia * qdd


def mass_matrix(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia matrix M(q) of Eq. 19, shape (N, n, n) (column j = tau for q''=e_j)."""
    q = np.atleast_2d(q)
    N, n = q.shape
    qs = np.repeat(q, n, axis=0)
    fr = frames(robot, qs)
    unit = np.tile(np.eye(n), (N, 1))
    cols = inverse_dynamics(robot, qs, np.zeros_like(qs), unit, gravity=False, fr=fr)
    return np.swapaxes(cols.reshape(N, n, n), 1, 2)


def coriolis_centrifugal(robot: RobotModel, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Velocity-product torques q'^T C(q) q' of Eq. 19, shape (N, n)."""
    q = np.atleast_2d(q)
    return inverse_dynamics(robot, q, qd, np.zeros_like(q), gravity=False)


def gravity_torque(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Gravity torques G(q) of Eq. 19, shape (N, n)."""
    q = np.atleast_2d(q)
    zero = np.zeros_like(q)
    return inverse_dynamics(robot, q, zero, zero, gravity=True)
