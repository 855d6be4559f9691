"""The arm's dynamics along a path reduced to one degree of freedom (Eq. 21).

With q' = dq/ds and q'' = d^2q/ds^2 on the path, q_dot = q' s_dot and
q_ddot = q' s_ddot + q'' s_dot^2 (Eq. 20), so Eq. 19 becomes, per joint,
``m(s) s_ddot + b(s) s_dot^2 + g(s) = tau`` with

    m(s) = M(q) q'                 (plus I^a q' for actuator inertia)
    b(s) = M(q) q'' + q'^T C(q) q'
    g(s) = G(q)

Because inverse dynamics is linear in q_ddot and in gravity, all three come from one batched
Newton-Euler call on 3N stacked states.
"""

from __future__ import annotations

import numpy as np

from tpp_ros.robot.dynamics import inverse_dynamics
from tpp_ros.robot.kinematics import Frames, frames
from tpp_ros.robot.model import RobotModel


def reduced_dynamics(robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                     fr: Frames | None = None):
    """Return m, b, g of Eq. 21, each of shape (N, n)."""
    N = q.shape[0]
    fr = frames(robot, q) if fr is None else fr
    zero = np.zeros_like(q)
    stacked = Frames(T=np.concatenate((fr.T,) * 3), z=np.concatenate((fr.z,) * 3),
                     o=np.concatenate((fr.o,) * 3), p=np.concatenate((fr.p,) * 3))
    grav = np.zeros((3 * N, 3))
    grav[2 * N:] = robot.gravity
    tau = inverse_dynamics(robot, np.concatenate((q, q, q)),
                           np.concatenate((zero, dq, zero)),
                           np.concatenate((dq, ddq, zero)), gravity=grav, fr=stacked)
    return tau[:N], tau[N:2 * N], tau[2 * N:]
