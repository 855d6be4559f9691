"""The arm's dynamics along a path reduced to one degree of freedom (Eq. 21).

With q' = dq/ds and q'' = d^2q/ds^2 on the path, q_dot = q' s_dot and
q_ddot = q' s_ddot + q'' s_dot^2 (Eq. 20), so Eq. 19 becomes, per joint,
``m(s) s_ddot + b(s) s_dot^2 + g(s) = tau`` with

    m(s) = M(q) q'                 (plus I^a q' for actuator inertia)
    b(s) = M(q) q'' + q'^T C(q) q'
    g(s) = G(q)

Inverse dynamics is linear in q_ddot and in gravity, so m and g come from one recursive
Newton-Euler pass over two motion sets at rest, (q_ddot = q', no gravity) and (0, gravity),
which skips every velocity term, and b from one pass with (q_dot = q', q_ddot = q''); each
pass handles all grid points at once.
``tpp_ros.robot.dynamics`` and ``lagrange_euler`` (the paper's Eq. 15-16) compute the same
torques by other routes; the tests check that they agree.
"""

from __future__ import annotations

import numpy as np

from tpp_ros.robot.chain import chain_frames, ChainFrames, link_inertia, newton_euler3
from tpp_ros.robot.model import RobotModel


def reduced_dynamics(robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                     fr: ChainFrames | None = None):
    """Return m, b, g of Eq. 21 for q, q', q'' of shape (N, n); each result is (N, n)."""
    fr = chain_frames(robot, q) if fr is None else fr
    links = link_inertia(robot, fr)
    dqT, ddqT = dq.T, ddq.T                                   # (n, N)
    # Two sets at rest (no velocity terms at all): (q_ddot = q', no gravity), (0, gravity).
    rest_acc = np.stack((dqT, np.zeros_like(dqT)), axis=1)   # (n, 2, N)
    base = np.zeros((3, 2, 1))
    base[:, 1, 0] = -robot.gravity
    rest = newton_euler3(robot, fr, links, None, rest_acc, base)
    b = newton_euler3(robot, fr, links, dqT[:, None], ddqT[:, None], np.zeros((3, 1, 1)))
    return rest[:, 0].T, b[:, 0].T, rest[:, 1].T
