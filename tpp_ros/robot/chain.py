"""Batched kinematics of the DH chain in component-first layout (the planner's hot path).

Arrays put the batch of N configurations LAST, e.g. rotations (3, 3, n+1, N) and vectors
(3, ..., N): numpy's elementwise work and its reductions over the short leading axes then run
over contiguous memory, several times faster than the (N, ..., 3) layout for N ~ 1000.
``kinematics.py`` offers the same quantities in the (N, ...) layout for everyone else.

Joint ``i`` (0-based) moves about (or along) the z axis of frame ``i``; frame 0 is the base.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpp_ros.chunks import even_slices
from tpp_ros.robot.model import RobotModel


def cross3(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Cross product of component-first arrays (3, ...), broadcasting the rest."""
    first = u[1] * v[2]
    out = np.empty((3,) + first.shape)
    np.subtract(first, u[2] * v[1], out=out[0])
    np.subtract(u[2] * v[0], u[0] * v[2], out=out[1])
    np.subtract(u[0] * v[1], u[1] * v[0], out=out[2])
    return out


def cos_sin(theta: np.ndarray):
    """Return cos(theta), sin(theta) from t = tan(theta / 2): (1 - t^2, 2 t) / (1 + t^2).

    numpy evaluates float64 tan with SIMD, cos and sin element by element: this is 4-10x
    faster from a thousand angles on, and within 2 rounding units of 1 (the absolute error of
    the frames' products anyway). t stays finite (theta / 2 is never an odd multiple of
    pi / 2 in floating point), so theta = +-pi gives (-1, sin(pi) as rounded).
    """
    t = np.tan(0.5 * theta)
    t2 = t * t
    scale = 1.0 / (1.0 + t2)
    return (1.0 - t2) * scale, (t + t) * scale


@dataclass(frozen=True)
class ChainFrames:
    """All frames of a batch: R (3, 3, n+1, N), origins o (3, n+1, N), end point p (3, N)."""

    R: np.ndarray
    o: np.ndarray
    p: np.ndarray

    @property
    def z(self) -> np.ndarray:
        """Frame z axes (3, n+1, N): the joint axes."""
        return self.R[:, 2]


#: Configurations per pass of :func:`chain_frames`, so that the temporaries of a pass stay
#: near the CPU (16384 timed fastest from 10^4 to 10^5 nodes, with tpp_ros.heap's settings).
FRAMES_CHUNK = 16384


def chain_frames(robot: RobotModel, q: np.ndarray) -> ChainFrames:
    """Forward kinematics T_i = A_1 ... A_i (Eq. 1-2) for q of shape (N, n)."""
    q = np.atleast_2d(q)
    n, N = q.shape[1], q.shape[0]
    R = np.empty((3, 3, n + 1, N))
    o = np.empty((3, n + 1, N))
    p = np.empty((3, N))
    for part in even_slices(N, FRAMES_CHUNK):
        _fill_frames(robot, q[part].T, R[..., part], o[..., part], p[:, part])
    return ChainFrames(R=R, o=o, p=p)


def _fill_frames(robot: RobotModel, qT: np.ndarray, R: np.ndarray, o: np.ndarray,
                 p: np.ndarray) -> None:
    """Write the frames of the configurations qT (n, N) into R, o and p (see ChainFrames)."""
    n = qT.shape[0]
    qT = np.ascontiguousarray(qT)              # each joint's row contiguous (q is (N, n))
    if robot.revolute.all():                    # the offsets d are constants: no (n, N) copy
        theta, d = qT + robot.theta[:, None], robot.d
    else:
        rev = robot.revolute[:, None]
        theta = np.where(rev, qT + robot.theta[:, None], robot.theta[:, None])
        d = np.where(rev, robot.d[:, None], qT + robot.d[:, None])
    ct, st = cos_sin(theta)
    R[:, :, 0] = np.eye(3)[:, :, None]
    o[:, 0] = 0.0
    for i in range(n):
        ca, sa, a = np.cos(robot.alpha[i]), np.sin(robot.alpha[i]), robot.a[i]
        # Columns of A_i's rotation: x = (ct, st, 0), y = (-st ca, ct ca, sa),
        # z = (st sa, -ct sa, ca); in the base frame through the columns of T_(i-1).
        if i == 0:                                            # T_0 = I: A_1 itself
            R[0, 0, 1], R[1, 0, 1], R[2, 0, 1] = ct[0], st[0], 0.0
            R[0, 1, 1], R[1, 1, 1], R[2, 1, 1] = -st[0] * ca, ct[0] * ca, sa
            R[0, 2, 1], R[1, 2, 1], R[2, 2, 1] = st[0] * sa, -ct[0] * sa, ca
            o[0, 1], o[1, 1], o[2, 1] = a * ct[0], a * st[0], d[0]
            continue
        Ri = R[:, :, i]
        x_col = Ri[:, 0] * ct[i] + Ri[:, 1] * st[i]
        w = Ri[:, 0] * st[i] - Ri[:, 1] * ct[i]               # the rotated -y direction
        R[:, 0, i + 1] = x_col
        R[:, 1, i + 1] = Ri[:, 2] * sa - w * ca
        R[:, 2, i + 1] = w * sa + Ri[:, 2] * ca
        o[:, i + 1] = o[:, i] + a * x_col + Ri[:, 2] * d[i]
    tool = robot.tool_offset
    Rn = R[:, :, n]
    p[:] = o[:, n] + Rn[:, 0] * tool[0] + Rn[:, 1] * tool[1] + Rn[:, 2] * tool[2]


def point_jacobians(robot: RobotModel, fr: ChainFrames, points: np.ndarray,
                    moved_by: np.ndarray):
    """Return the linear and angular Jacobians (3, P, n, N) of P points fixed to links.

    ``points`` (3, P, N) in the base frame; ``moved_by`` (P, n) says which joints move each
    point. Column j is ``z_j x (p - o_j)`` or ``z_j`` (prismatic) for the point's velocity,
    ``z_j`` or 0 for its body's angular velocity (Eq. 9, 13).
    """
    n = robot.dof
    Z = fr.z[:, None, :n]                                     # (3, 1, n, N)
    lever = points[:, :, None] - fr.o[:, None, :n]
    mask = moved_by[None, :, :, None]
    rev = robot.revolute[None, None, :, None]
    Jv = np.where(rev, cross3(Z, lever), Z) * mask
    Jw = np.where(rev, Z, 0.0) * mask
    return Jv, Jw


def end_point_jacobian(robot: RobotModel, fr: ChainFrames) -> np.ndarray:
    """Return the end point's Jacobian (3, n, N): column j is z_j x (p - o_j) or z_j (Eq. 9)."""
    n = robot.dof
    z = fr.z[:, :n]
    columns = cross3(z, fr.p[:, None] - fr.o[:, :n])
    if not robot.revolute.all():
        columns = np.where(robot.revolute[:, None], columns, z)
    return columns


def end_point_bias(robot: RobotModel, fr: ChainFrames, qd: np.ndarray,
                   jacobian: np.ndarray | None = None) -> np.ndarray:
    """Return J'(q, q_dot) q_dot of the end point (3, N) for qd (n, N) (Eq. 14).

    ``jacobian``: the end point's Jacobian J (3, n, N) on ``fr``, if already at hand.

    Column i of J is z_i x (p - o_i) (or z_i); its time derivative times q_dot_i is

        omega_(i-1) x (q_dot_i J_i) + q_dot_i z_i x V_i    (the second term revolute only)

    with omega_(i-1) = sum_{j<i} q_dot_j z_j (revolute j) the angular velocity of the link
    carrying axis i and V_i = sum_{j>=i} q_dot_j J_j the end point's velocity relative to
    o_i beyond the rotation omega_(i-1) (dz_i/dt = omega_(i-1) x z_i; the Jacobi identity
    folds dz_i/dt x (p - o_i) + z_i x (omega_(i-1) x (p - o_i)) into the first term).
    Summed over i, both terms pair q_dot_a z_a with q_dot_b J_b: twice for a < b, once for
    a = b, so J' q_dot = sum_b (omega_(b-1) + omega_b) x q_dot_b J_b, one cross product
    on all links at once.
    """
    J = end_point_jacobian(robot, fr) if jacobian is None else jacobian
    moved = qd * J                                            # q_dot_i J_i (3, n, N)
    turn = qd * fr.z[:, :robot.dof]                           # q_dot_i z_i
    if not robot.revolute.all():
        turn = np.where(robot.revolute[:, None], turn, 0.0)
    omega = cumsum_links(turn)                                # omega_i
    return cross3(omega + omega - turn, moved).sum(axis=1)


def inverse3(J: np.ndarray):
    """Inverse and determinant of 3x3 matrices J (3, 3, N) by the adjugate."""
    adj = np.empty(J.shape)
    scratch = np.empty(J.shape[2:])

    def cofactor(out, a, b, c, d):                            # out = a b - c d
        np.multiply(a, b, out=out)
        out -= np.multiply(c, d, out=scratch)

    cofactor(adj[0, 0], J[1, 1], J[2, 2], J[1, 2], J[2, 1])
    cofactor(adj[1, 0], J[1, 2], J[2, 0], J[1, 0], J[2, 2])
    cofactor(adj[2, 0], J[1, 0], J[2, 1], J[1, 1], J[2, 0])
    det = J[0, 0] * adj[0, 0] + J[0, 1] * adj[1, 0] + J[0, 2] * adj[2, 0]
    cofactor(adj[0, 1], J[0, 2], J[2, 1], J[0, 1], J[2, 2])
    cofactor(adj[0, 2], J[0, 1], J[1, 2], J[0, 2], J[1, 1])
    cofactor(adj[1, 1], J[0, 0], J[2, 2], J[0, 2], J[2, 0])
    cofactor(adj[1, 2], J[0, 2], J[1, 0], J[0, 0], J[1, 2])
    cofactor(adj[2, 1], J[0, 1], J[2, 0], J[0, 0], J[2, 1])
    cofactor(adj[2, 2], J[0, 0], J[1, 1], J[0, 1], J[1, 0])
    adj /= np.where(det != 0.0, det, 1.0)
    return adj, det


def det3(J: np.ndarray) -> np.ndarray:
    """Return the determinants (N,) of 3x3 matrices J (3, 3, N), as :func:`inverse3` has them."""
    return (J[0, 0] * (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1])
            + J[0, 1] * (J[1, 2] * J[2, 0] - J[1, 0] * J[2, 2])
            + J[0, 2] * (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]))


def matvec3(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Return A v for A (3, 3, N) and v (3, N)."""
    return A[:, 0] * v[0] + A[:, 1] * v[1] + A[:, 2] * v[2]


@dataclass(frozen=True)
class LinkInertia:
    """Centres of mass (3, n, N) and inertia tensors (3, 3, n, N) of the links, base frame.

    ``lever`` (3, n, N) is the centre of mass seen from the link's own frame origin o_(i+1)
    (see :func:`link_centres`).
    """

    com: np.ndarray
    tensor: np.ndarray    # about the centre of mass: I_b = R I R^T
    lever: np.ndarray


def link_inertia(robot: RobotModel, fr: ChainFrames) -> LinkInertia:
    """Rotate each link's centre of mass and inertia tensor into the base frame.

    I_b = R I R^T column by column: (R I)[:, c] = sum_d R[:, d] I[d, c], then
    I_b[:, b] = sum_c (R I)[:, c] R[b, c], each step on all links and nodes at once.
    """
    com, lever = link_centres(robot, fr)
    R = fr.R[:, :, 1:]                                        # (3, 3, n, N)
    inertia = robot.inertia[:, :, :, None]                    # (n, 3, 3, 1)
    rotated = [R[:, 0] * inertia[:, 0, c] + R[:, 1] * inertia[:, 1, c]
               + R[:, 2] * inertia[:, 2, c] for c in range(3)]   # (R I)[:, c], (3, n, N)
    tensor = np.empty(R.shape)
    for b in range(3):
        tensor[:, b] = rotated[0] * R[b, 0] + rotated[1] * R[b, 1] + rotated[2] * R[b, 2]
    return LinkInertia(com=com, tensor=tensor, lever=lever)


def link_inertia_times(robot: RobotModel, fr: ChainFrames, u: np.ndarray) -> np.ndarray:
    """Return I_b u = R (I (R^T u)) for vectors u (3, n, k, N) on the links, base frame.

    In the link frames, where the inertia I of each link is constant: cheaper than forming
    the base-frame tensors R I R^T.
    """
    R = fr.R[:, :, 1:, None]                                  # (3, 3, n, 1, N)
    inertia = robot.inertia[:, :, :, None, None]              # (n, 3, 3, 1, 1)
    local = [R[0, c] * u[0] + R[1, c] * u[1] + R[2, c] * u[2] for c in range(3)]
    if np.count_nonzero(robot.inertia - robot.inertia * np.eye(3)):
        body = [inertia[:, b, 0] * local[0] + inertia[:, b, 1] * local[1]
                + inertia[:, b, 2] * local[2] for b in range(3)]
    else:                     # principal axes along the link frame's: the same, without zeros
        body = [inertia[:, b, b] * local[b] for b in range(3)]
    return R[:, 0] * body[0] + R[:, 1] * body[1] + R[:, 2] * body[2]


def link_centres(robot: RobotModel, fr: ChainFrames):
    """Centres of mass c_i (3, n, N) in the base frame and c_i - o_(i+1), their levers.

    The lever is the link frame's rotation times the centre of mass given in that frame.
    """
    R = fr.R[:, :, 1:]
    local = robot.com.T[:, :, None]                           # (3, n, 1)
    lever = R[:, 0] * local[0] + R[:, 1] * local[1] + R[:, 2] * local[2]
    return fr.o[:, 1:] + lever, lever


def cumsum_links(x: np.ndarray, reverse: bool = False) -> np.ndarray:
    """Cumulative sum over the link axis (axis 1) of (3, n, ...) arrays (from the tip: reverse).

    A loop over the few links: ``np.cumsum`` along a middle axis is several times slower.
    Each partial sum is added straight into its slot of the result, with no temporary.
    """
    out = np.empty_like(x)
    order = range(x.shape[1] - 1, -1, -1) if reverse else range(x.shape[1])
    previous = None
    for i in order:
        if previous is None:
            out[:, i] = x[:, i]
        else:
            np.add(out[:, previous], x[:, i], out=out[:, i])
        previous = i
    return out


def newton_euler3(robot: RobotModel, fr: ChainFrames, links: LinkInertia, qd, qdd: np.ndarray,
                  base_acc: np.ndarray) -> np.ndarray:
    """Recursive Newton-Euler for k motion sets on the same N configurations.

    ``qdd`` and ``qd`` (or None: the sets are at rest, every velocity term is skipped) have
    shape (n, k, N); ``base_acc`` (3, k or 1, 1 or N) is the fictitious base acceleration
    (minus gravity). Returns the joint torques (n, k, N), actuator inertia I^a q_ddot included.

    The recursions are written as cumulative sums over the links so that every step works on
    all links at once: omega_i = sum_{j<=i} qd_j z_j, alpha_i = sum_{j<=i} (qdd_j z_j +
    omega_{j-1} x qd_j z_j), the origin accelerations accumulate alpha_i x r_i +
    omega_i x (omega_i x r_i); going back, the force on link i is f_i = sum_{l>=i} F_l and its
    moment about o_i is sum_{l>=i} (c_l x F_l + N_l) - o_i x f_i.
    """
    n = robot.dof
    Z = fr.z[:, :n, None]                                     # (3, n, 1, N) joint axes
    origin = fr.o[:, :n, None]
    r = fr.o[:, 1:, None] - origin                            # o_i+1 - o_i
    com = links.com[:, :, None]
    rc = links.lever[:, :, None]
    rev = robot.revolute[None, :, None, None]
    sliding = not robot.revolute.all()          # else the prismatic terms are all zero

    def revolute_only(x):
        return np.where(rev, x, 0.0) if sliding else x

    qdd_z = qdd[None] * Z                                     # (3, n, k, N)
    if qd is not None:
        qd_z = qd[None] * Z
        spin = revolute_only(qd_z)
        omega = cumsum_links(spin)                           # of link i
        omega_prev = omega - spin
        alpha = cumsum_links(revolute_only(qdd_z + cross3(omega_prev, qd_z)))
        step = cross3(alpha, r) + cross3(omega, cross3(omega, r))
        if sliding:
            step += np.where(rev, 0.0, qdd_z + 2.0 * cross3(omega_prev, qd_z))
    else:
        alpha = cumsum_links(revolute_only(qdd_z))
        step = cross3(alpha, r)
        if sliding:
            step += np.where(rev, 0.0, qdd_z)
    acc_o = base_acc[:, None] + cumsum_links(step)          # origin of frame i+1
    acc_c = acc_o + cross3(alpha, rc)
    tensor = links.tensor[:, :, :, None]                     # (3, 3, n, 1, N)

    def inertia_times(u):
        return tensor[:, 0] * u[0] + tensor[:, 1] * u[1] + tensor[:, 2] * u[2]

    moment_c = inertia_times(alpha)
    if qd is not None:
        acc_c = acc_c + cross3(omega, cross3(omega, rc))
        moment_c = moment_c + cross3(omega, inertia_times(omega))
    force = robot.mass[None, :, None, None] * acc_c
    f = cumsum_links(force, reverse=True)
    moment = (cumsum_links(cross3(com, force) + moment_c, reverse=True)
              - cross3(origin, f))
    load = np.where(rev, moment, f) if sliding else moment
    tau = load[0] * Z[0] + load[1] * Z[1] + load[2] * Z[2]
    return tau + robot.actuator_inertia[:, None, None] * qdd


def inverse_dynamics3(robot: RobotModel, fr: ChainFrames, qd: np.ndarray, qdd: np.ndarray,
                      gravity: bool = True) -> np.ndarray:
    """Joint torques (N, n) for states (q of ``fr``, qd, qdd of shape (N, n))."""
    base = (-robot.gravity if gravity else np.zeros(3))[:, None, None]
    tau = newton_euler3(robot, fr, link_inertia(robot, fr), qd.T[:, None], qdd.T[:, None], base)
    return tau[:, 0].T
