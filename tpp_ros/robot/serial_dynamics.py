"""Batched kinematics and Newton-Euler dynamics of a generic :class:`SerialChain`.

The layout is that of ``tpp_ros.robot.chain`` (the planner's hot path): the batch of N
configurations is the LAST axis, e.g. rotations (3, 3, n, N) and vectors (3, n, N), and the
only Python loops run over the joints (the frames); the dynamics then work on all links at once
with cumulative sums over the link axis. Every quantity is in the base frame, SI units.

Internally each joint frame is turned by a constant rotation ``Ra_j`` that takes z to the
joint axis, so every joint moves about (or along) the z axis of its *aligned* frame
``F_j = T_j Ra_j``; the tool pose, the axes and the dynamics do not depend on that choice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpp_ros.robot.chain import cos_sin, cross3, cumsum_links
from tpp_ros.robot.serial_chain import SerialChain


@dataclass(frozen=True)
class _Aligned:
    """Constants of a chain in aligned frames (see the module docstring)."""

    C: np.ndarray          # (n, 3, 3) rotation from aligned frame j-1 to aligned frame j, q = 0
    t: np.ndarray          # (n, 3) origin of joint j in aligned frame j-1
    com: np.ndarray        # (n, 3) centre of mass in the aligned frame
    eig: np.ndarray        # (n, 3) principal moments of inertia, kg m^2
    axes: np.ndarray       # (n, 3, 3) principal axes (columns) in the aligned frame
    tool_R: np.ndarray     # (3, 3) tool rotation in the last aligned frame
    tool_p: np.ndarray     # (3,) tool origin in the last aligned frame
    turned: np.ndarray     # (n,) bool: C_j is not exactly the identity
    offset: np.ndarray     # (n,) bool: t_j is not exactly zero


def _z_to(axis: np.ndarray) -> np.ndarray:
    """Return a rotation (3, 3) whose z column is the unit ``axis`` (exact for +-x, +-y, +-z)."""
    a = np.asarray(axis, dtype=float)
    exact = {(0, 0, 1): np.eye(3), (0, 0, -1): np.diag([1.0, -1.0, -1.0]),
             (1, 0, 0): np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
             (-1, 0, 0): np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
             (0, 1, 0): np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
             (0, -1, 0): np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])}
    key = tuple(a)
    if key in exact:
        return exact[key]
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, a)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(a, x), a))


def _aligned(chain: SerialChain) -> _Aligned:
    cached = chain.__dict__.get('_aligned_cache')
    if cached is not None:
        return cached
    n = chain.dof
    Ra = np.array([_z_to(chain.axis[j]) for j in range(n)])
    C, t = np.empty((n, 3, 3)), np.empty((n, 3))
    com = np.empty((n, 3))
    eig, axes = np.empty((n, 3)), np.empty((n, 3, 3))
    for j in range(n):
        prev = np.eye(3) if j == 0 else Ra[j - 1]
        C[j] = prev.T @ chain.origin[j, :3, :3] @ Ra[j]
        t[j] = prev.T @ chain.origin[j, :3, 3]
        com[j] = Ra[j].T @ chain.com[j]
        eig[j], axes[j] = np.linalg.eigh(Ra[j].T @ chain.inertia[j] @ Ra[j])
    result = _Aligned(C=C, t=t, com=com, eig=eig, axes=axes,
                      tool_R=Ra[n - 1].T @ chain.tool[:3, :3],
                      tool_p=Ra[n - 1].T @ chain.tool[:3, 3],
                      turned=np.array([not np.array_equal(c, np.eye(3)) for c in C]),
                      offset=np.any(t != 0.0, axis=1))
    object.__setattr__(chain, '_aligned_cache', result)   # derived data, not a field
    return result


@dataclass(frozen=True)
class SerialFrames:
    """Frames of a batch of N configurations, base frame, batch axis last.

    ``R`` (3, 3, n, N): aligned joint frames (column 2 is the joint axis); ``p`` (3, n, N):
    joint frame origins (points on the joint axes), m; ``tool_R`` (3, 3, N) and ``tool_p``
    (3, N): the tip link's rotation and origin; ``com`` (3, n, N) the bodies' centres of mass;
    ``principal`` (3, 3, n, N) the principal axes of their inertia, ``e_a = principal[a]``
    (3, n, N), with the moments ``moments`` (n, 3), kg m^2: the tensor about the centre of
    mass is ``sum_a moments[:, a] e_a e_a^T`` (see :meth:`inertia`).
    """

    R: np.ndarray
    p: np.ndarray
    tool_R: np.ndarray
    tool_p: np.ndarray
    com: np.ndarray
    principal: np.ndarray
    moments: np.ndarray

    def inertia(self) -> np.ndarray:
        """Inertia tensors (3, 3, n, N) of the bodies about their centres of mass, kg m^2."""
        e = self.principal
        return sum(self.moments[:, a][None, None, :, None] * e[a][:, None] * e[a][None, :]
                   for a in range(3))

    def inertia_times(self, u: np.ndarray) -> np.ndarray:
        """Return I u (3, n, k, N) for vectors u (3, n, k, N), without forming I.

        ``I u = sum_a moments_a e_a (e_a . u)``: two contractions over the principal axes.
        """
        along = np.einsum('ainN,inkN->ankN', self.principal, u)          # e_a . u
        along *= self.moments.T[:, :, None, None]
        return np.einsum('ainN,ankN->inkN', self.principal, along)

    @property
    def z(self) -> np.ndarray:
        """Unit joint axes (3, n, N) in the base frame."""
        return self.R[:, 2]


def _joint_frames(chain: SerialChain, q: np.ndarray):
    """Aligned joint frames R (3, 3, n, N), origins p (3, n, N) and the tool's (R, p)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    k = _aligned(chain)
    qT = q.T
    n, N = qT.shape
    R = np.empty((3, 3, n, N))
    p = np.empty((3, n, N))
    # Every joint's cosine and sine in one pass (numpy's float64 tan is SIMD, cos and sin
    # are not: see cos_sin); a prismatic joint's are not used.
    cos, sin = cos_sin(qT)
    for j in range(n):
        C, t = k.C[j], k.t[j]
        if j == 0:
            G, base = C[:, :, None], t[:, None]              # broadcast over the N nodes
        else:
            # F C and p + F t, skipping an exact identity C or zero t (parallel axes, as
            # on the UR elbow and wrist 1): the same numbers. F C row by row of F, as
            # C^T F[i] (one stacked product, 3 times faster than einsum).
            F = R[:, :, j - 1]
            G = C.T @ F if k.turned[j] else F
            base = p[:, j - 1] + np.einsum('icN,c->iN', F, t) if k.offset[j] else p[:, j - 1]
        if chain.revolute[j]:
            c, s = cos[j], sin[j]
            R[:, 0, j] = G[:, 0] * c + G[:, 1] * s
            R[:, 1, j] = G[:, 1] * c - G[:, 0] * s
            R[:, 2, j] = G[:, 2]
            p[:, j] = base
        else:
            R[:, :, j] = G
            p[:, j] = base + G[:, 2] * qT[j]
    F = R[:, :, n - 1]
    tool_R = k.tool_R.T @ F
    tool_p = p[:, n - 1] + np.einsum('icN,c->iN', F, k.tool_p)
    return R, p, tool_R, tool_p


def serial_frames(chain: SerialChain, q: np.ndarray) -> SerialFrames:
    """Forward kinematics of all joint frames and the tool for q of shape (N, n), rad or m."""
    k = _aligned(chain)
    R, p, tool_R, tool_p = _joint_frames(chain, q)
    com = p + np.einsum('icjN,jc->ijN', R, k.com)
    # R I R^T = sum_a lam_a (R e_a)(R e_a)^T: the principal axes e_a in the base frame, by
    # one stacked matrix product per joint and row of R (2-3 times faster than einsum).
    turned = np.swapaxes(k.axes, 1, 2)[:, None] @ R.transpose(2, 0, 1, 3)      # (n, 3, a, N)
    principal = np.ascontiguousarray(turned.transpose(2, 1, 0, 3))
    return SerialFrames(R=R, p=p, tool_R=tool_R, tool_p=tool_p, com=com, principal=principal,
                        moments=k.eig)


def tool_pose(chain: SerialChain, q: np.ndarray):
    """Return the tip link's position (N, 3), m, and rotation (N, 3, 3) for q (N, n)."""
    _, _, tool_R, tool_p = _joint_frames(chain, q)
    return tool_p.T, np.transpose(tool_R, (2, 0, 1))


def tool_jacobian(chain: SerialChain, fr: SerialFrames) -> np.ndarray:
    """Return the geometric Jacobian (6, n, N) of the tip link's origin, base frame.

    Rows 0-2 give its linear velocity (m/rad, or 1 for prismatic joints), rows 3-5 its angular
    velocity (1, or 0 for prismatic joints).
    """
    z = fr.z
    J = np.empty((6,) + z.shape[1:])
    if chain.revolute.all():
        J[:3] = cross3(z, fr.tool_p[:, None] - fr.p)
        J[3:] = z
        return J
    rev = chain.revolute[None, :, None]
    J[:3] = np.where(rev, cross3(z, fr.tool_p[:, None] - fr.p), z)
    J[3:] = np.where(rev, z, 0.0)
    return J


def _forward(chain: SerialChain, fr: SerialFrames, qd, qdd: np.ndarray):
    """Velocity/acceleration recursion for k motion sets: qd None or (n, k, N), qdd (n, k, N).

    Returns omega (or None), alpha of each body and the acceleration of each joint origin
    without the base acceleration, all (3, n, k, N).
    """
    Z = fr.z[:, :, None]                                       # (3, n, 1, N)
    p = fr.p[:, :, None]
    r = p.copy()
    r[:, 1:] -= p[:, :-1]                                      # p_j - p_{j-1}; p_{-1} = 0
    rev = chain.revolute[None, :, None, None]
    mixed = not chain.revolute.all()      # any prismatic joint: mask the terms per joint
    qdd_z = qdd[None] * Z
    if qd is not None:
        qd_z = qd[None] * Z
        spin = np.where(rev, qd_z, 0.0) if mixed else qd_z
        omega = cumsum_links(spin)
        omega_prev = omega - spin
        coriolis = cross3(omega_prev, qd_z)
        turn = qdd_z + coriolis
        if mixed:
            turn = np.where(rev, turn, 0.0)
        alpha = cumsum_links(turn)
        step = cross3(alpha - turn, r) + cross3(omega_prev, cross3(omega_prev, r))
        if mixed:
            step += np.where(rev, 0.0, qdd_z + 2.0 * coriolis)
    else:
        omega = None
        turn = np.where(rev, qdd_z, 0.0) if mixed else qdd_z
        alpha = cumsum_links(turn)
        step = cross3(alpha - turn, r)
        if mixed:
            step += np.where(rev, 0.0, qdd_z)
    return omega, alpha, cumsum_links(step)


@dataclass(frozen=True)
class VelocityTerms:
    """The velocity recursion's terms for one q_dot on frames of an all-revolute chain.

    With ``w_j = q_dot_j z_j`` (``spin``), ``omega_j = sum_{i <= j} w_i`` and ``r_j = p_j -
    p_{j-1}``: ``coriolis = omega_{j-1} x w_j``, ``lever = omega_{j-1} x r_j`` and
    ``whirl_step = omega_{j-1} x lever``, all (3, n, N). J-dot q-dot (:func:`tool_bias`) and
    the reduced dynamics (:func:`_reduced_newton_euler`, q_dot = q') both start from them:
    the kinematics keep the bias's for the dynamics of the same q' and frames.
    """

    r: np.ndarray
    omega: np.ndarray
    coriolis: np.ndarray
    lever: np.ndarray
    whirl_step: np.ndarray


def velocity_terms(fr: SerialFrames, qd: np.ndarray) -> VelocityTerms:
    """Return the :class:`VelocityTerms` of joint rates qd (n, N) on the frames fr."""
    Z, p = fr.z, fr.p                                          # (3, n, N)
    r = p.copy()
    r[:, 1:] -= p[:, :-1]                                      # p_j - p_{j-1}; p_{-1} = 0
    spin = qd[None] * Z
    omega = cumsum_links(spin)
    omega_prev = omega - spin
    lever = cross3(omega_prev, r)
    return VelocityTerms(r=r, omega=omega, coriolis=cross3(omega_prev, spin), lever=lever,
                         whirl_step=cross3(omega_prev, lever))


def tool_bias(chain: SerialChain, fr: SerialFrames, qd: np.ndarray,
              terms: VelocityTerms | None = None) -> np.ndarray:
    """Return J_dot(q, q_dot) q_dot (6, N) of the tip link for qd (n, N).

    That is the classical linear acceleration of its origin (m/s^2) and its angular
    acceleration (rad/s^2) at q_ddot = 0, base frame. ``terms``: the
    :func:`velocity_terms` of qd on fr (all-revolute chains), if already computed.
    """
    n = chain.dof
    qd = np.asarray(qd, dtype=float)
    r = fr.tool_p - fr.p[:, n - 1]
    out = np.empty((6, r.shape[-1]))
    if chain.revolute.all():
        # The recursion of _forward at q_ddot = 0 for one motion set: each body turns by
        # omega_{j-1} x q_dot_j z_j more, each joint origin steps alpha_{j-1} x r_j +
        # omega_{j-1} x (omega_{j-1} x r_j).
        terms = velocity_terms(fr, qd) if terms is None else terms
        turn = terms.coriolis
        alpha = cumsum_links(turn)
        acc = (cross3(alpha - turn, terms.r) + terms.whirl_step).sum(axis=1)
        w, a = terms.omega[:, n - 1], alpha[:, n - 1]
    else:
        omega, alpha, acc = _forward(chain, fr, qd[:, None], np.zeros((n, 1) + qd.shape[1:]))
        w, a, acc = omega[:, n - 1, 0], alpha[:, n - 1, 0], acc[:, n - 1, 0]
    out[:3] = acc + cross3(a, r) + cross3(w, cross3(w, r))
    out[3:] = a
    return out


def serial_newton_euler(chain: SerialChain, fr: SerialFrames, qd, qdd: np.ndarray,
                        base_acc: np.ndarray) -> np.ndarray:
    """Recursive Newton-Euler for k motion sets on the same N configurations.

    ``qdd`` and ``qd`` (or None: the sets are at rest and every velocity term is skipped) have
    shape (n, k, N); ``base_acc`` (3, k or 1, 1 or N) is the fictitious base acceleration,
    minus gravity, m/s^2. Returns the joint torques (n, k, N), N m or N, armature included,
    friction not (see :func:`friction_torque`).
    """
    omega, alpha, acc_o = _forward(chain, fr, qd, qdd)
    acc_o = acc_o + base_acc[:, None]
    p = fr.p[:, :, None]
    com = fr.com[:, :, None]
    rc = com - p
    acc_c = acc_o + cross3(alpha, rc)
    inertia_times = fr.inertia_times
    moment_c = inertia_times(alpha)
    if omega is not None:
        acc_c = acc_c + cross3(omega, cross3(omega, rc))
        moment_c = moment_c + cross3(omega, inertia_times(omega))
    force = chain.mass[None, :, None, None] * acc_c
    f = cumsum_links(force, reverse=True)
    moment = cumsum_links(cross3(com, force) + moment_c, reverse=True) - cross3(p, f)
    Z = fr.z[:, :, None]
    load = np.where(chain.revolute[None, :, None, None], moment, f) \
        if not chain.revolute.all() else moment
    tau = load[0] * Z[0] + load[1] * Z[1] + load[2] * Z[2]
    return tau + chain.armature[:, None, None] * qdd


def _base_acc(chain: SerialChain, gravity, N: int) -> np.ndarray:
    if gravity is True:
        gravity = chain.gravity
    elif gravity is False:
        gravity = np.zeros(3)
    return -np.broadcast_to(np.asarray(gravity, dtype=float), (N, 3)).T[:, None, :]


def serial_inverse_dynamics(chain: SerialChain, q: np.ndarray, qd: np.ndarray,
                            qdd: np.ndarray, gravity=True,
                            fr: SerialFrames | None = None) -> np.ndarray:
    """Joint torques (N, n), N m or N, for states q, qd, qdd of shape (N, n).

    ``gravity`` is True (the chain's), False, or a (3,) or (N, 3) array in m/s^2. Friction is
    not included (add :func:`friction_torque`).
    """
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    fr = serial_frames(chain, q) if fr is None else fr
    base = _base_acc(chain, gravity, q.shape[0])
    return serial_newton_euler(chain, fr, qd.T[:, None], qdd.T[:, None], base)[:, 0].T


def serial_reduced_dynamics(chain: SerialChain, q: np.ndarray, dq: np.ndarray,
                            ddq: np.ndarray, fr: SerialFrames | None = None,
                            terms: VelocityTerms | None = None):
    """Return m, b, g of Eq. 21 (each (N, n)) for q, q' = dq/ds, q'' = d^2q/ds^2 (N, n).

    ``m = M q'`` (armature included), ``b = M q'' + q'^T C q'``, ``g = G(q)``: the torques of
    three motion sets, (q_dot, q_ddot, gravity) = (0, q', no), (q', q'', no) and (0, 0,
    yes), in one Newton-Euler pass (:func:`_reduced_newton_euler`; chains with a prismatic
    joint take the general passes of :func:`serial_newton_euler`). ``terms``: the
    :func:`velocity_terms` of q' on fr, if already computed (all-revolute chains).
    """
    fr = serial_frames(chain, q) if fr is None else fr
    dqT, ddqT = np.asarray(dq, dtype=float).T, np.asarray(ddq, dtype=float).T
    if chain.revolute.all():
        tau = _reduced_newton_euler(chain, fr, dqT, ddqT, terms)
        return tau[:, 0].T, tau[:, 1].T, tau[:, 2].T
    rest_acc = np.stack((dqT, np.zeros_like(dqT)), axis=1)    # (n, 2, N)
    base = np.zeros((3, 2, 1))
    base[:, 1, 0] = -chain.gravity
    rest = serial_newton_euler(chain, fr, None, rest_acc, base)
    b = serial_newton_euler(chain, fr, dqT[:, None], ddqT[:, None], np.zeros((3, 1, 1)))
    return rest[:, 0].T, b[:, 0].T, rest[:, 1].T


def _reduced_newton_euler(chain: SerialChain, fr: SerialFrames, dq: np.ndarray,
                          ddq: np.ndarray, terms: VelocityTerms | None = None) -> np.ndarray:
    """Torques (n, 3, N) of the sets m, b, g of :func:`serial_reduced_dynamics`, all revolute.

    The recursion of :func:`serial_newton_euler`, shared where the sets share terms: with
    ``w_j = q'_j z_j`` and ``omega_j = sum_{i <= j} w_i``, set m (q_ddot = q', at rest) has
    the angular acceleration omega itself and the joint-origin steps ``omega_{j-1} x r_j``
    (r_j = p_j - p_{j-1}); set b adds the velocity terms to the same steps; set g is the
    weight alone (every body accelerates by -gravity, no rotation). The backward (force)
    recursion runs on the three sets at once. ``dq``, ``ddq`` (n, N); ``terms`` the
    :func:`velocity_terms` of dq on fr, if already computed (by :func:`tool_bias`).
    """
    Z, p = fr.z, fr.p                                          # (3, n, N)
    terms = velocity_terms(fr, dq) if terms is None else terms
    r, omega = terms.r, terms.omega
    turn = ddq[None] * Z + terms.coriolis                      # set b: q''_j z_j + coriolis
    alpha = cumsum_links(turn)
    acc_m = cumsum_links(terms.lever)                          # joint origins, set m
    acc_b = cumsum_links(cross3(alpha - turn, r) + terms.whirl_step)
    rc = fr.com - p
    whirl = cross3(omega, rc)
    I_omega, I_alpha = np.moveaxis(fr.inertia_times(np.stack((omega, alpha), axis=2)), 2, 0)
    mass = chain.mass[None, :, None]
    n, N = dq.shape
    force = np.empty((3, n, 3, N))                             # sets m, b, g
    np.multiply(mass, acc_m + whirl, out=force[:, :, 0])
    np.multiply(mass, acc_b + cross3(alpha, rc) + cross3(omega, whirl), out=force[:, :, 1])
    force[:, :, 2] = -(chain.mass[:, None] * chain.gravity).T[:, :, None]
    # Moments about the base origin: com x force plus the moments about the centres of mass
    # (set g has none).
    moment = cross3(fr.com[:, :, None], force)
    moment[:, :, 0] += I_omega
    moment[:, :, 1] += I_alpha + cross3(omega, I_omega)
    moment = cumsum_links(moment, reverse=True)
    f = cumsum_links(force, reverse=True)
    # tau_j = z_j . (moment_j - p_j x f_j), and z . (p x f) = f . (z x p).
    Zk = Z[:, :, None]
    zp = cross3(Z, p)[:, :, None]
    tau = (moment[0] * Zk[0] + moment[1] * Zk[1] + moment[2] * Zk[2]
           - (f[0] * zp[0] + f[1] * zp[1] + f[2] * zp[2]))
    armature = chain.armature[:, None]
    tau[:, 0] += armature * dq
    tau[:, 1] += armature * ddq
    return tau


def serial_mass_matrix(chain: SerialChain, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia matrix M(q) (N, n, n), armature included."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N, n = q.shape
    unit = np.broadcast_to(np.eye(n)[:, :, None], (n, n, N))
    cols = serial_newton_euler(chain, serial_frames(chain, q), None, unit, np.zeros((3, 1, 1)))
    return np.transpose(cols, (2, 0, 1))


def friction_torque(chain: SerialChain, qd: np.ndarray) -> np.ndarray:
    """Joint friction (N, n) opposing the motion: ``damping q_dot + friction sign(q_dot)``."""
    qd = np.atleast_2d(np.asarray(qd, dtype=float))
    return chain.damping * qd + chain.friction * np.sign(qd)
