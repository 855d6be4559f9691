"""The arm's dynamics along a path reduced to one degree of freedom (Eq. 21).

With q' = dq/ds and q'' = d^2q/ds^2 on the path, q_dot = q' s_dot and
q_ddot = q' s_ddot + q'' s_dot^2 (Eq. 20), so Eq. 19 becomes, per joint,
``m(s) s_ddot + b(s) s_dot^2 + g(s) = tau`` with

    m(s) = M(q) q'                 (plus I^a q' for actuator inertia)
    b(s) = M(q) q'' + q'^T C(q) q'
    g(s) = G(q)

All three come from one recursive Newton-Euler pass (inverse dynamics is linear in q_ddot
and in gravity). m is the torque of the motion at rest with q_ddot = q': its angular
accelerations and origin accelerations are the angular velocities and origin velocities of
the motion q_dot = q', which b needs anyway, so the two run as two sets of one forward
recursion. g, the torque of gravity alone, is the moment of the links' weights about each
axis, from the suffix sums of m_l and m_l c_l. Each pass handles all grid points at once,
CHUNK nodes at a time. ``tpp_ros.robot.dynamics`` and ``lagrange_euler`` (the paper's
Eq. 15-16) compute the same torques by other routes; the tests check that they agree.
"""

from __future__ import annotations

import numpy as np

from tpp_ros.chunks import even_slices
from tpp_ros.robot.chain import chain_frames, ChainFrames, cross3, cumsum_links, link_centres, \
    link_inertia_times
from tpp_ros.robot.model import RobotModel

#: Most nodes per recursion: its (3, n, 2, N) temporaries then stay in a core's L2 cache
#: (per node 0.50 us at 5000 nodes, 0.59 at 8192, 0.62 at 10000; a call costs ~0.3 ms).
CHUNK = 6144


def reduced_dynamics(robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                     fr: ChainFrames | None = None):
    """Return m, b, g of Eq. 21 for q, q', q'' of shape (N, n); each result is (N, n)."""
    fr = chain_frames(robot, q) if fr is None else fr
    dqT, ddqT = np.atleast_2d(dq).T, np.atleast_2d(ddq).T    # (n, N)
    count = dqT.shape[1]
    if count <= CHUNK:
        return _single_pass(robot, fr, dqT, ddqT)
    # Joint-major (n, N) storage, as one pass returns it: each joint's column is contiguous.
    out = [np.empty((robot.dof, count)).T for _ in range(3)]
    for part in even_slices(count, CHUNK):
        frames = ChainFrames(R=fr.R[..., part], o=fr.o[..., part], p=fr.p[..., part])
        for whole, piece in zip(out, _single_pass(robot, frames, dqT[:, part], ddqT[:, part])):
            whole[part] = piece
    return tuple(out)


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Dot product of component-first arrays (3, ...)."""
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _along(a: np.ndarray, v: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """Return a . v, or a . (v x w), for a constant vector a (3,) and v, w (3, ...).

    Only the components where a is not zero are computed: gravity is usually along one axis,
    and the terms skipped are exact zeros.
    """
    terms = [a[k] * (v[k] if w is None else
                     v[(k + 1) % 3] * w[(k + 2) % 3] - v[(k + 2) % 3] * w[(k + 1) % 3])
             for k in range(3) if a[k] != 0.0]
    return sum(terms[1:], terms[0]) if terms else np.zeros(v.shape[1:])


def _single_pass(robot: RobotModel, fr: ChainFrames, dq: np.ndarray, ddq: np.ndarray):
    """m, b, g (each (N, n)) for q', q'' of shape (n, N) on the frames ``fr``.

    The recursion of :func:`tpp_ros.robot.chain.newton_euler3` with two motion sets, k = 0
    (at rest, q_ddot = q') and k = 1 (q_dot = q', q_ddot = q''); the velocity terms are
    computed once and enter set 1 only.
    """
    n = robot.dof
    com, lever = link_centres(robot, fr)
    z = fr.z[:, :n]                                           # (3, n, N) joint axes z_i
    origin = fr.o[:, :n]                                      # o_i, on axis i
    rev = robot.revolute[:, None]                             # (n, 1)
    sliding = not robot.revolute.all()
    # Velocities of q_dot = q': omega_i = sum_{j<=i} q'_j z_j over the revolute joints.
    turn = dq * z                                             # q'_i z_i
    spin = np.where(rev, turn, 0.0) if sliding else turn
    omega = cumsum_links(spin)                               # of link i
    coriolis = cross3(omega - spin, turn)                     # omega_(i-1) x q'_i z_i
    push = ddq * z                                            # q''_i z_i
    alpha = np.empty((3, n, 2) + dq.shape[1:])
    alpha[:, :, 0] = omega                                    # at rest, q_ddot = q'
    alpha[:, :, 1] = cumsum_links(np.where(rev, push + coriolis, 0.0) if sliding
                                  else push + coriolis)
    # Origin accelerations: o_(i+1) gains alpha_i x r_i (+ omega_i x (omega_i x r_i)).
    step = cross3(alpha, (fr.o[:, 1:] - origin)[:, :, None])  # set 0: omega_i x r_i
    step[:, :, 1] += cross3(omega, step[:, :, 0])
    if sliding:
        slide = ~rev
        step[:, :, 0] += np.where(slide, turn, 0.0)
        step[:, :, 1] += np.where(slide, push + 2.0 * coriolis, 0.0)
    arm = cross3(alpha, lever[:, :, None])                    # set 0: omega_i x (c_i - o_i+1)
    acc_c = cumsum_links(step) + arm                         # of the centres of mass
    acc_c[:, :, 1] += cross3(omega, arm[:, :, 0])
    moment_c = link_inertia_times(robot, fr, alpha)          # set 0: I_i omega_i
    moment_c[:, :, 1] += cross3(omega, moment_c[:, :, 0])     # omega x I omega
    # Back from the tip: f_i = sum_{l>=i} F_l, the moment about o_i is
    # sum_{l>=i} (c_l x F_l + N_l) - o_i x f_i, and z_i . (o_i x f_i) = f_i . (z_i x o_i).
    force = robot.mass[:, None, None] * acc_c
    f = cumsum_links(force, reverse=True)
    moment = cumsum_links(cross3(com[:, :, None], force) + moment_c, reverse=True)
    axis = z[:, :, None]
    axis_x_origin = cross3(z, origin)                         # z_i x o_i
    tau = _dot(axis, moment) - _dot(f, axis_x_origin[:, :, None])
    # Gravity alone: the weights m_l a0 of the links l >= i (a0 = -gravity, the base's
    # fictitious acceleration) have the moment (S_i - M_i o_i) x a0 about o_i, with
    # M_i = sum m_l and S_i = sum m_l c_l; along z_i: a0 . (z_i x S_i) - M_i a0 . (z_i x o_i).
    a0 = -robot.gravity
    mass_after = np.cumsum(robot.mass[::-1])[::-1][:, None]   # M_i (n, 1)
    first_moment = cumsum_links(robot.mass[:, None] * com, reverse=True)
    g = _along(a0, z, first_moment) - mass_after * _along(a0, axis_x_origin)
    if sliding:
        slide = ~rev
        tau = np.where(slide[:, None], _dot(axis, f), tau)
        g = np.where(slide, mass_after * _along(a0, z), g)
    actuator = robot.actuator_inertia[:, None]
    return (tau[:, 0] + actuator * dq).T, (tau[:, 1] + actuator * ddq).T, g.T
