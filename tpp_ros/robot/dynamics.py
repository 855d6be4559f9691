"""Inverse dynamics tau = M(q) q'' + q'^T C(q) q' + G(q) (Eq. 16, 19), batched.

The hot path uses a recursive Newton-Euler formulation in base-frame coordinates: O(n) per
configuration and vectorised over the batch. ``tpp_ros.robot.lagrange_euler`` is the paper's
Lagrange-Euler form of the same equations; the tests check one against the other.

The recursion is split in two: :class:`LinkGeometry` holds what depends on q only (axes,
origins, centres of mass, inertia tensors in the base frame), and :func:`newton_euler` runs the
velocity-dependent passes for ``k`` sets of (q_dot, q_ddot, gravity) at once over the same
configurations, which is how Eq. 21's three terms come from one call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpp_ros.robot.kinematics import cross, Frames, frames
from tpp_ros.robot.model import RobotModel


@dataclass(frozen=True)
class LinkGeometry:
    """Configuration-dependent quantities of each link, base coordinates.

    The inertia tensor of link i about its centre of mass is sum_a lam[i, a] e_a e_a^T with
    ``axes[:, i, a]`` the principal axes e_a rotated into the base frame: applying it to a
    vector takes three dot products and no 3x3 matrix products.
    """

    z: np.ndarray         # (N, n+1, 3) frame z axes
    o: np.ndarray         # (N, n+1, 3) frame origins
    com: np.ndarray       # (N, n, 3) centres of mass
    axes: np.ndarray      # (N, n, 3, 3) principal axes of inertia, axes[:, i, a] = e_a
    moments: np.ndarray   # (n, 3) principal moments of inertia

    def apply_inertia(self, i: int, v: np.ndarray) -> np.ndarray:
        """I_i v for vectors v of shape (k, N, 3)."""
        e = self.axes[:, i]
        out = 0.0
        for a in range(3):
            ea = e[:, a]
            out = out + (self.moments[i, a] * (v * ea).sum(axis=-1))[..., None] * ea
        return out


def _principal(robot: RobotModel):
    """Principal moments and axes (link frame) of every link's inertia tensor."""
    lam, vec = np.linalg.eigh(robot.inertia)
    return lam, vec


def link_geometry(robot: RobotModel, fr: Frames) -> LinkGeometry:
    """Rotate each link's centre of mass and principal axes of inertia into the base frame."""
    R = fr.T[:, 1:, :3, :3]
    com = (R @ robot.com[None, :, :, None])[..., 0] + fr.o[:, 1:]
    lam, vec = _principal(robot)
    axes = np.swapaxes(R @ vec[None], -1, -2)       # rows are the rotated eigenvectors
    return LinkGeometry(z=fr.z, o=fr.o, com=com, axes=axes, moments=lam)


def newton_euler(robot: RobotModel, geom: LinkGeometry, qd, qdd: np.ndarray,
                 base_acc: np.ndarray) -> np.ndarray:
    """Recursive Newton-Euler for k motion sets sharing the configurations of ``geom``.

    ``qd`` (or None for motion sets at rest, which skips every velocity term) and ``qdd`` have
    shape (k, N, n); ``base_acc`` (k, N, 3) or broadcastable is the fictitious base
    acceleration (minus gravity). Returns torques (k, N, n).
    """
    n = robot.dof
    z, o, com = geom.z, geom.o, geom.com
    shape = qdd.shape[:-1] + (3,)
    moving = qd is not None
    omega = np.zeros(shape)
    alpha = np.zeros(shape)
    acc_o = np.broadcast_to(base_acc, shape)
    omegas, alphas, acc_com = [], [], []
    for i in range(n):
        zi = z[:, i]
        r = o[:, i + 1] - o[:, i]
        rc = com[:, i] - o[:, i + 1]
        if robot.revolute[i]:
            alpha = alpha + qdd[..., i:i + 1] * zi
            if moving:
                qd_z = qd[..., i:i + 1] * zi
                alpha = alpha + cross(omega, qd_z)
                omega = omega + qd_z
            acc_o = acc_o + cross(alpha, r)
        else:
            acc_o = acc_o + cross(alpha, r) + qdd[..., i:i + 1] * zi
            if moving:
                acc_o = acc_o + 2.0 * cross(omega, qd[..., i:i + 1] * zi)
        a_c = acc_o + cross(alpha, rc)
        if moving:
            acc_o = acc_o + cross(omega, cross(omega, r))
            a_c = acc_o + cross(alpha, rc) + cross(omega, cross(omega, rc))
        acc_com.append(a_c)
        omegas.append(omega)
        alphas.append(alpha)

    tau = np.empty(qdd.shape)
    force = np.zeros(shape)
    moment = np.zeros(shape)
    for i in reversed(range(n)):
        f_link = robot.mass[i] * acc_com[i]
        moment = (moment + cross(o[:, i + 1] - o[:, i], force)
                  + cross(com[:, i] - o[:, i], f_link) + geom.apply_inertia(i, alphas[i]))
        if moving:
            w = omegas[i]
            moment = moment + cross(w, geom.apply_inertia(i, w))
        force = force + f_link
        axis_load = moment if robot.revolute[i] else force
        tau[..., i] = (axis_load * z[:, i]).sum(axis=-1)
    return tau + robot.actuator_inertia * qdd


def inverse_dynamics(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     gravity=True, fr: Frames | None = None) -> np.ndarray:
    """Joint torques (forces for prismatic joints) for each state, shape (N, n).

    ``gravity`` is True (the model's gravity), False, or an (N, 3) array of gravity vectors,
    one per state. Includes the actuator inertia I^a q'' of Eq. 16 when the model has any.
    """
    q, qd, qdd = np.atleast_2d(q), np.atleast_2d(qd), np.atleast_2d(qdd)
    fr = frames(robot, q) if fr is None else fr
    if gravity is True:
        gravity = robot.gravity
    elif gravity is False:
        gravity = np.zeros(3)
    base_acc = -np.broadcast_to(gravity, (q.shape[0], 3))
    geom = link_geometry(robot, fr)
    return newton_euler(robot, geom, qd[None], qdd[None], base_acc[None])[0]


def mass_matrix(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia matrix M(q) of Eq. 19, shape (N, n, n) (column j = tau for q''=e_j)."""
    q = np.atleast_2d(q)
    N, n = q.shape
    geom = link_geometry(robot, frames(robot, q))
    unit = np.broadcast_to(np.eye(n)[:, None, :], (n, N, n))
    cols = newton_euler(robot, geom, None, unit, np.zeros(3))
    return np.transpose(cols, (1, 2, 0))


def coriolis_centrifugal(robot: RobotModel, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Velocity-product torques q'^T C(q) q' of Eq. 19, shape (N, n)."""
    q = np.atleast_2d(q)
    return inverse_dynamics(robot, q, qd, np.zeros_like(q), gravity=False)


def gravity_torque(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Gravity torques G(q) of Eq. 19, shape (N, n)."""
    q = np.atleast_2d(q)
    zero = np.zeros_like(q)
    return inverse_dynamics(robot, q, zero, zero, gravity=True)
