"""Inverse kinematics of the end point (Section 3), batched over points.

- :func:`puma3r_branches`: closed form for the PUMA-type 3R arm (the paper's example), all four
  branches: shoulder ``right``/``left`` (sign of the arm's reach x2 in the shoulder plane) and
  elbow ``up``/``down`` (sign of the elbow angle relative to the stretched arm).
- :func:`numeric_ik`: damped least-squares Newton iterations for any DH chain, all points at
  once from given starting configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpp_ros.robot.chain import cos_sin
from tpp_ros.robot.kinematics import forward_kinematics, jacobian, wrap
from tpp_ros.robot.model import RobotModel

#: Branch names of the closed-form PUMA solution, (shoulder sign, elbow sign).
PUMA_BRANCHES = {'right_up': (1.0, 1.0), 'right_down': (1.0, -1.0),
                 'left_up': (-1.0, 1.0), 'left_down': (-1.0, -1.0)}


@dataclass(frozen=True)
class IkSolution:
    """Joint positions for a batch of points on one branch, with where it failed."""

    q: np.ndarray          # (N, n)
    reachable: np.ndarray  # (N,) bool


def puma3r_branches(robot: RobotModel, points: np.ndarray, names=None) -> dict:
    """Solve the PUMA-type arm in closed form: ``{name: IkSolution}`` per branch in ``names``.

    By default all four branches are returned.

    With a2 = a[1], a3 = a[2], d3 = d[2] and d4 = tool z-offset, the wrist centre is
    ``px = c1 x2 - s1 d3, py = s1 x2 + c1 d3, pz = -(a2 s2 + a3 s23 - d4 c23)`` where
    ``x2 = a2 c2 + a3 c23 + d4 s23``: a shoulder rotation followed by a planar 2R arm of links
    a2 and rho = sqrt(a3^2 + d4^2).
    """
    geometry = Puma3rGeometry(robot, points)
    return {name: geometry.branch(name) for name in (PUMA_BRANCHES if names is None else names)}


class Puma3rGeometry:
    """What the four branches of :func:`puma3r_branches` share, computed once for the points.

    ``branch(name)`` then costs only that branch's own terms (the sign choices).
    """

    def __init__(self, robot: RobotModel, points: np.ndarray):
        p = np.atleast_2d(points)
        a2, a3, d3, d4 = robot.a[1], robot.a[2], robot.d[2], robot.tool_offset[2]
        rho = np.hypot(a3, d4)
        r2 = p[:, 0] ** 2 + p[:, 1] ** 2 - d3 ** 2          # x2^2
        cos_psi_num = r2 + p[:, 2] ** 2 - a2 ** 2 - rho ** 2
        cos_psi = cos_psi_num / (2.0 * a2 * rho)
        self.reachable = (r2 >= 0.0) & (np.abs(cos_psi) <= 1.0)
        self._x2_abs = np.sqrt(np.maximum(r2, 0.0))
        self._psi_abs = np.arccos(np.minimum(np.maximum(cos_psi, -1.0), 1.0))
        self._azimuth = np.arctan2(p[:, 1], p[:, 0])
        self._y = -p[:, 2]
        self._cos_psi, self._sin_psi = cos_sin(self._psi_abs)
        self._robot, self._d3, self._rho = robot, d3, rho
        self._elbow_x = a2 + rho * self._cos_psi        # the 2R arm's reach along link a2
        self._phi = np.arctan2(d4, a3)

    def branch(self, name: str) -> IkSolution:
        """Return the branch ``name`` of PUMA_BRANCHES (q wrapped to [-pi, pi))."""
        shoulder, elbow = PUMA_BRANCHES[name]
        return IkSolution(q=self._joint_angles(shoulder, elbow), reachable=self.reachable)

    def branches(self, names) -> np.ndarray:
        """Return q (B, N, 3) of the branches ``names``, in one pass for all of them.

        Each is :meth:`branch`'s q, to the bit.
        """
        signs = np.array([PUMA_BRANCHES[name] for name in names])
        return self._joint_angles(signs[:, :1], signs[:, 1:])

    def _joint_angles(self, shoulder, elbow) -> np.ndarray:
        """Return q (..., N, 3) for the shoulder and elbow signs (scalars, or (B, 1) each)."""
        x2 = shoulder * self._x2_abs
        q1 = self._azimuth - np.arctan2(self._d3, x2)
        q2 = np.arctan2(self._y, x2) - np.arctan2(self._rho * elbow * self._sin_psi,
                                                  self._elbow_x)
        q3 = elbow * self._psi_abs + self._phi
        return wrap(np.stack((q1, q2, q3), axis=-1) - self._robot.theta)   # to [-pi, pi)


def numeric_ik(robot: RobotModel, points: np.ndarray, q0: np.ndarray,
               iterations: int = 50, tol: float = 1e-12) -> IkSolution:
    """Damped least-squares IK of the end point, every point iterated at once from ``q0``.

    Converged points have |p(q) - target| < tol (m); ``reachable`` marks them.
    """
    target = np.atleast_2d(points)
    q = np.array(np.broadcast_to(q0, (len(target), robot.dof)), dtype=float)
    lam = 1e-6
    err = target - forward_kinematics(robot, q)
    for _ in range(iterations):
        if np.abs(err).max() < tol:
            break
        J = jacobian(robot, q)
        JT = np.swapaxes(J, 1, 2)
        A = J @ JT + lam * np.eye(3)
        step = np.einsum('nij,nj->ni', JT, np.linalg.solve(A, err[..., None])[..., 0])
        # Halve steps that increase the error (keeps far-off starts from diverging).
        for _ in range(8):
            q_try = q + step
            err_try = target - forward_kinematics(robot, q_try)
            worse = np.linalg.norm(err_try, axis=1) > np.linalg.norm(err, axis=1)
            if not worse.any():
                break
            step[worse] *= 0.5
        q, err = q_try, err_try
    residual = np.linalg.norm(err, axis=1)
    return IkSolution(q=q, reachable=residual < max(tol, 1e-10))
