"""The arm's dynamics along a path reduced to one degree of freedom (Eq. 21).

With q' = dq/ds and q'' = d^2q/ds^2 on the path, q_dot = q' s_dot and
q_ddot = q' s_ddot + q'' s_dot^2 (Eq. 20), so Eq. 19 becomes, per joint,
``m(s) s_ddot + b(s) s_dot^2 + g(s) = tau`` with

    m(s) = M(q) q'                 (plus I^a q' for actuator inertia)
    b(s) = M(q) q'' + q'^T C(q) q'
    g(s) = G(q)

Inverse dynamics is linear in q_ddot and in gravity, so m and g are one Newton-Euler pass with
two motion sets at rest, (q_ddot = q', no gravity) and (0, gravity), and b one pass with
(q_dot = q', q_ddot = q''), all on the same configurations.
"""

from __future__ import annotations

import numpy as np

from tpp_ros.robot.dynamics import link_geometry, newton_euler
from tpp_ros.robot.kinematics import Frames, frames
from tpp_ros.robot.model import RobotModel


def reduced_dynamics(robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                     fr: Frames | None = None):
    """Return m, b, g of Eq. 21, each of shape (N, n)."""
    fr = frames(robot, q) if fr is None else fr
    geom = link_geometry(robot, fr)
    # At rest: m (q_ddot = q', no gravity) and g (gravity only); then b with velocity q'.
    base_acc = np.zeros((2, 1, 3))
    base_acc[1, 0] = -robot.gravity
    m, g = newton_euler(robot, geom, None, np.stack((dq, np.zeros_like(q))), base_acc)
    b = newton_euler(robot, geom, dq[None], ddq[None], np.zeros(3))[0]
    return m, b, g
