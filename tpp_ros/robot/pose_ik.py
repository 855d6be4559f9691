"""Inverse kinematics of the tool pose (position and orientation) of a 6-joint serial chain.

Everything is batched over N poses (numpy, the batch axis first in the arguments and results:
positions (N, 3), rotations (N, 3, 3) or quaternions (N, 4) as (x, y, z, w), joints (N, n));
Python loops run over joints, iterations and branches only.

- :func:`pose_ik`: Levenberg-Marquardt (damped least squares) on the 6-vector error
  ``[p - p(q); log(R R(q)^T)]`` with the tool Jacobian, all points at once; converged points
  (position 1e-10 m and orientation 1e-10 rad) are frozen.
- :func:`closed_form_kind` / :func:`closed_form_branches`: the 8 closed-form solutions of
  the two arm types it detects from the chain's geometry at q = 0 (product of exponentials,
  Paden-Kahan subproblems), each polished by numeric steps:

  * ``'ur'`` (UR family): axes 2, 3, 4 parallel, axes 5 and 6 intersecting;
  * ``'spherical_wrist'`` (PUMA type): axes 1 and 2 intersecting, axes 4, 5, 6 through one
    point (the wrist centre).

  Branch names ``shoulder_{left,right}-elbow_{up,down}-wrist_{...}``, see :data:`UR_BRANCHES`
  and :data:`SPHERICAL_BRANCHES`. A name selects one root of each closed-form subproblem
  (``left``/``up``/``flip`` the ``+`` root, in the chain's own axis directions); each branch is
  one continuous sheet of solutions away from the singular sets, where roots meet.
- :func:`path_ik`: numeric continuation along a path (sequential on a coarse subsample, then
  batched refinement from the interpolated guess), discontinuities refused naming s and joint.
- :func:`pose_branches`: the candidate joint paths (name, q (N, n)) for a planner to try.
- :func:`fit_pose_branch`, :func:`check_continuity`, :func:`fit_joint_limits`,
  :func:`check_singularity`: checks of a candidate, returning a :class:`TppError` naming s and
  the joint (or None).

Only chains of exactly 6 joints are supported for a pose task (:func:`check_pose_chain`).
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
from typing import NamedTuple

import numpy as np

from tpp_ros.errors import TppError
from tpp_ros.orientation import quaternion_to_matrix
from tpp_ros.robot.chain import cos_sin, inverse3
# Angles wrapped to [-pi, pi), (q + pi) % (2 pi) - pi to the bit, without the slow remainder.
from tpp_ros.robot.kinematics import wrap as _wrap
from tpp_ros.robot.serial_chain import SerialChain
from tpp_ros.robot.serial_dynamics import serial_frames, tool_jacobian, tool_pose

#: Convergence of :func:`pose_ik`: tool position error, m.
POSITION_TOLERANCE = 1e-10
#: Convergence of :func:`pose_ik`: tool orientation error (rotation angle), rad.
ORIENTATION_TOLERANCE = 1e-10
#: A path is refused where the smallest singular value of the 6x6 tool Jacobian (linear rows
#: in m/rad, angular rows in rad/rad) falls below this (that of tpp_ros.joint_path for 3x3).
MIN_POSE_SINGULAR_VALUE = 1e-4
#: Distance (m) and angle (rad) within which two axes count as parallel or intersecting for
#: the closed form; further off, the numeric seeds are used.
GEOMETRY_TOLERANCE = 1e-9
#: Branch names of the UR-type closed form: (shoulder root, elbow root, wrist root) signs.
UR_BRANCHES = {
    f'shoulder_{a}-elbow_{b}-wrist_{c}': (sa, sb, sc)
    for a, sa in (('left', 1.0), ('right', -1.0))
    for b, sb in (('up', 1.0), ('down', -1.0))
    for c, sc in (('up', 1.0), ('down', -1.0))}
#: Branch names of the spherical-wrist closed form: (shoulder, elbow, wrist) root signs.
SPHERICAL_BRANCHES = {
    f'shoulder_{a}-elbow_{b}-wrist_{c}': (sa, sb, sc)
    for a, sa in (('left', 1.0), ('right', -1.0))
    for b, sb in (('up', 1.0), ('down', -1.0))
    for c, sc in (('flip', 1.0), ('noflip', -1.0))}
#: Nodes solved one after the other (each from the previous) by :func:`path_ik`.
COARSE_NODES = 65
#: A step of a joint larger than this many typical steps (and than JUMP_MIN) is a jump.
JUMP_FACTOR = 20.0
#: Smallest step (rad or m) that can count as a jump.
JUMP_MIN = 0.3
#: Seeds per joint range tried by :func:`pose_branches` for arms without closed form.
SEED_LEVELS = (-0.5, 0.5)
#: A joint state this close (rad, mod 2 pi) to a closed-form solution at the path's start
#: selects that branch (a measured state at the start pose); further off, numeric continuation.
START_TOLERANCE = 1e-3
#: Two solutions closer than this (rad, mod 2 pi) are the same.
SAME_SOLUTION = 1e-6


class PoseIkResult(NamedTuple):
    """Numeric IK of N poses."""

    #: (N, n) joint positions.
    q: np.ndarray
    #: (N,) bool, both tolerances met.
    converged: np.ndarray
    #: (N,) position error, m.
    position_error: np.ndarray
    #: (N,) orientation error, rad.
    orientation_error: np.ndarray


class BranchSolution(NamedTuple):
    """One closed-form branch for N poses."""

    #: (N, 6) joint positions, wrapped to [-pi, pi).
    q: np.ndarray
    #: (N,) bool: the subproblems had a real root and the pose is met to tolerance.
    valid: np.ndarray
    #: (N,) smallest distance of a subproblem to its degenerate case (0 where roots meet).
    margin: np.ndarray


class PoseBranch(NamedTuple):
    """A candidate joint path: a branch name and q (N, n) along the path nodes."""

    name: str
    q: np.ndarray


# ----------------------------------------------------------------------------- rotations


def matrix_to_quaternion(R) -> np.ndarray:
    """Return unit quaternions (..., 4), (x, y, z, w) with w >= 0, of rotations (..., 3, 3)."""
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    t = np.stack([1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22,
                  1.0 + m00 + m11 + m22], axis=-1)
    k = np.argmax(t, axis=-1)
    # Each row: the quaternion times 4 q_k, from the largest diagonal combination (Shepperd).
    a = R[..., 2, 1] - R[..., 1, 2]
    b = R[..., 0, 2] - R[..., 2, 0]
    c = R[..., 1, 0] - R[..., 0, 1]
    xy = R[..., 0, 1] + R[..., 1, 0]
    xz = R[..., 0, 2] + R[..., 2, 0]
    yz = R[..., 1, 2] + R[..., 2, 1]
    cand = np.stack([np.stack([t[..., 0], xy, xz, a], -1),
                     np.stack([xy, t[..., 1], yz, b], -1),
                     np.stack([xz, yz, t[..., 2], c], -1),
                     np.stack([a, b, c, t[..., 3]], -1)], axis=-2)
    q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0.0, -q, q)


def rotation_log(R) -> np.ndarray:
    """Rotation vectors (..., 3), |v| <= pi, of rotation matrices (..., 3, 3)."""
    q = matrix_to_quaternion(R)
    v, w = q[..., :3], q[..., 3]
    nv = np.linalg.norm(v, axis=-1)
    factor = np.where(nv > 1e-12, 2.0 * np.arctan2(nv, w) / np.maximum(nv, 1e-300),
                      2.0 / np.maximum(w, 1e-300))
    return v * factor[..., None]


def _as_rotations(R) -> np.ndarray:
    """Rotation matrices (N, 3, 3) from matrices or quaternions (N, 4) (x, y, z, w)."""
    R = np.asarray(R, dtype=float)
    if R.ndim == 2 and R.shape[1] == 4:
        R = quaternion_to_matrix(R / np.linalg.norm(R, axis=1, keepdims=True))
    if R.ndim != 3 or R.shape[1:] != (3, 3):
        raise TppError('invalid_input', f'orientations must be (N, 3, 3) rotation matrices or '
                       f'(N, 4) quaternions, got shape {R.shape}')
    return R


def _rot(w, angle):
    """Rotation matrices (N, 3, 3) about unit axes w ((3,) or (N, 3)) by angles (N,)."""
    w = np.broadcast_to(w, (len(angle), 3))
    c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    K = np.zeros((len(angle), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _mv(M, x):
    """Batched matrix (N, 3, 3) times vectors (N, 3) or (3,)."""
    return np.einsum('nij,nj->ni', M, np.broadcast_to(x, M.shape[:2]))


def _dot(a, b):
    return np.sum(a * b, axis=-1)


# ----------------------------------------------------------------------------- numeric IK


def check_pose_chain(chain: SerialChain) -> None:
    """Raise TppError('robot_model') unless the chain can follow a 6-DOF pose path."""
    if chain.dof != 6:
        what = ('a redundant arm (more than 6 joints) is not supported yet'
                if chain.dof > 6 else 'fewer than 6 joints cannot reach arbitrary poses')
        raise TppError('robot_model', f'pose inverse kinematics needs exactly 6 joints; '
                       f'{chain.name or "the chain"} has {chain.dof}: {what}')


def _check_targets(p, R, count=None):
    """Positions (N, 3) and rotations (N, 3, 3) (or None) as float arrays, checked."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    if p.ndim != 2 or p.shape[1] != 3 or not np.isfinite(p).all():
        raise TppError('invalid_input', f'positions must be a finite (N, 3) array, got shape '
                       f'{p.shape}')
    if R is not None:
        R = _as_rotations(R)
        if len(R) != len(p) or not np.isfinite(R).all():
            raise TppError('invalid_input', f'{len(R)} orientations for {len(p)} positions (or '
                           'non-finite values)')
    if count is not None and count != len(p):
        raise TppError('invalid_input', f'{count} path positions s for {len(p)} poses')
    return p, R


def pose_error(chain: SerialChain, q, p, R):
    """Return the error [p - p(q); log(R R(q)^T)] (N, 6) (R None: (N, 3)) and the frames."""
    fr = serial_frames(chain, q)
    if R is None:
        return p - fr.tool_p.T, fr
    e = np.empty((len(p), 6))
    e[:, :3] = p - fr.tool_p.T
    e[:, 3:] = rotation_log(R @ np.transpose(fr.tool_R, (2, 1, 0)))
    return e, fr


#: |R - R(q)|_F = 2 sqrt(2) sin(angle / 2) for the rotation angle between R and R(q): the
#: Frobenius distance at which that angle is ORIENTATION_TOLERANCE.
_FROBENIUS_TOLERANCE = 2.0 * np.sqrt(2.0) * np.sin(0.5 * ORIENTATION_TOLERANCE)


def meets_tolerances(chain: SerialChain, q, p, R) -> np.ndarray:
    """Return where q (N, n) places the tool at p (N, 3), R (N, 3, 3) within the tolerances.

    As the test of :func:`pose_ik` (POSITION_TOLERANCE, ORIENTATION_TOLERANCE), from the tool
    frame alone; the rotation angle between R and R(q) is compared through the Frobenius
    distance of the matrices, which it fixes, rather than through the matrix logarithm.
    """
    p_q, R_q = tool_pose(chain, q)
    return poses_agree(p_q.T, np.transpose(R_q, (1, 2, 0)), p, R)


def poses_agree(tool_p, tool_R, p, R) -> np.ndarray:
    """Return the test of :func:`meets_tolerances` for tool frames (3, N) and (3, 3, N)."""
    position = p - tool_p.T
    rotation = (R - np.transpose(tool_R, (2, 0, 1))).reshape(len(p), 9)
    return ((np.einsum('ni,ni->n', position, position) < POSITION_TOLERANCE ** 2)
            & (np.einsum('ni,ni->n', rotation, rotation) < _FROBENIUS_TOLERANCE ** 2))


def _met(e, position_tol, orientation_tol):
    ok = np.linalg.norm(e[:, :3], axis=1) < position_tol
    if e.shape[1] > 3:
        ok &= np.linalg.norm(e[:, 3:], axis=1) < orientation_tol
    return ok


def _levenberg_marquardt(chain, p, R, q0, iterations, position_tol, orientation_tol,
                         max_step):
    N, n = len(p), chain.dof
    rows = 3 if R is None else 6
    q = np.array(np.broadcast_to(q0, (N, n)), dtype=float)
    e, fr = pose_error(chain, q, p, R)
    J = np.transpose(tool_jacobian(chain, fr), (2, 0, 1))[:, :rows]     # (N, rows, n)
    lam = np.full(N, 1e-6)
    active = np.arange(N)
    err = np.linalg.norm(e, axis=1)
    ok = _met(e, position_tol, orientation_tol)
    eye = np.eye(rows)
    for _ in range(iterations):
        active = active[~ok[active]]
        if not len(active):
            break
        Ja = J[active]
        JT = np.swapaxes(Ja, 1, 2)
        A = Ja @ JT + lam[active, None, None] * eye
        step = np.einsum('kij,kj->ki', JT, np.linalg.solve(A, e[active][..., None])[..., 0])
        big = np.abs(step).max(axis=1)
        step *= np.minimum(1.0, max_step / np.maximum(big, 1e-300))[:, None]
        q_try = q[active] + step
        e_try, fr_try = pose_error(chain, q_try, p[active], None if R is None else R[active])
        err_try = np.linalg.norm(e_try, axis=1)
        better = err_try < err[active]
        idx = active[better]
        q[idx], e[idx], err[idx] = q_try[better], e_try[better], err_try[better]
        J[idx] = np.transpose(tool_jacobian(chain, fr_try), (2, 0, 1))[better, :rows]
        lam[idx] = np.maximum(lam[idx] * 0.1, 1e-12)
        worse = active[~better]
        lam[worse] = np.minimum(lam[worse] * 10.0, 1e6)
        ok[active] = _met(e[active], position_tol, orientation_tol)
    return q, ok, e


def pose_ik(chain: SerialChain, p, R, q0, iterations: int = 100,
            position_tol: float = POSITION_TOLERANCE,
            orientation_tol: float = ORIENTATION_TOLERANCE,
            max_step: float = 0.5) -> PoseIkResult:
    """Solve the tool poses (p (N, 3), R (N, 3, 3) or quaternions (N, 4)) from q0 (N, n).

    Levenberg-Marquardt, every point with its own damping (divided by 10 after a step that
    lowers its error, multiplied by 10 and the step refused otherwise); a step's largest joint
    change is capped at ``max_step`` (rad or m). Points meeting both tolerances are frozen.
    Any number of joints (fewer than 6: least squares, rarely converged).
    """
    p, R = _check_targets(p, R)
    q, ok, e = _levenberg_marquardt(chain, p, R, q0, iterations, position_tol,
                                    orientation_tol, max_step)
    return PoseIkResult(q=q, converged=ok, position_error=np.linalg.norm(e[:, :3], axis=1),
                        orientation_error=np.linalg.norm(e[:, 3:], axis=1))


def position_ik(chain: SerialChain, p, q0, iterations: int = 100,
                position_tol: float = POSITION_TOLERANCE,
                max_step: float = 0.5) -> PoseIkResult:
    """Solve tool positions only (p (N, 3)) from q0 (N, n), e.g. for a 3-joint arm.

    As :func:`pose_ik` on the linear rows of the Jacobian; ``orientation_error`` is zeros.
    """
    p, _ = _check_targets(p, None)
    q, ok, e = _levenberg_marquardt(chain, p, None, q0, iterations, position_tol, np.inf,
                                    max_step)
    return PoseIkResult(q=q, converged=ok, position_error=np.linalg.norm(e, axis=1),
                        orientation_error=np.zeros(len(p)))


# ----------------------------------------------------------------------------- closed form


@dataclass(frozen=True)
class _Geometry:
    """The chain at q = 0 in the base frame: axes w (6, 3), points r (6, 3), tool pose."""

    kind: str
    w: np.ndarray
    r: np.ndarray
    R0: np.ndarray
    p0: np.ndarray
    centre: np.ndarray     # wrist centre (spherical) or the axes 5/6 intersection (ur)
    shoulder: np.ndarray   # axes 1/2 intersection (spherical), unused for ur


def _line_gap(w1, r1, w2, r2):
    """Distance between two lines (point r, unit direction w) and their closest points."""
    d = r2 - r1
    c = w1 @ w2
    den = 1.0 - c * c
    if den < 1e-18:
        t1, t2 = 0.0, -(d @ w2)
    else:
        t1 = ((d @ w1) - c * (d @ w2)) / den
        t2 = (c * (d @ w1) - (d @ w2)) / den
    a, b = r1 + t1 * w1, r2 + t2 * w2
    return float(np.linalg.norm(a - b)), a, b


def _parallel(w1, w2, tol):
    return np.linalg.norm(np.cross(w1, w2)) < tol


def _geometry(chain: SerialChain, tol: float = GEOMETRY_TOLERANCE):
    """Detect the closed-form type of the chain (cached), or None."""
    cache = chain.__dict__.get('_pose_ik_geometry')
    if cache is not None and cache[0] == tol:
        return cache[1]
    geo = None
    if chain.dof == 6 and np.all(chain.revolute):
        fr = serial_frames(chain, np.zeros((1, 6)))
        w, r = fr.z[:, :, 0].T.copy(), fr.p[:, :, 0].T.copy()
        R0, p0 = fr.tool_R[:, :, 0], fr.tool_p[:, 0]
        gap12, a12, _ = _line_gap(w[0], r[0], w[1], r[1])
        gap45, c45, _ = _line_gap(w[3], r[3], w[4], r[4])
        gap46, c46, _ = _line_gap(w[3], r[3], w[5], r[5])
        gap56, c56, _ = _line_gap(w[4], r[4], w[5], r[5])
        spherical = (not _parallel(w[0], w[1], tol) and gap12 < tol
                     and not _parallel(w[3], w[4], tol) and not _parallel(w[4], w[5], tol)
                     and gap45 < tol and gap56 < tol and gap46 < tol
                     and np.linalg.norm(c45 - c56) < tol and _parallel(w[1], w[2], tol))
        ur = (_parallel(w[1], w[2], tol) and _parallel(w[1], w[3], tol)
              and not _parallel(w[0], w[1], tol) and not _parallel(w[4], w[1], tol)
              and not _parallel(w[4], w[5], tol) and gap56 < tol)
        if spherical:
            geo = _Geometry('spherical_wrist', w, r, R0, p0, c45, a12)
        elif ur:
            geo = _Geometry('ur', w, r, R0, p0, c56, r[1])
    object.__setattr__(chain, '_pose_ik_geometry', (tol, geo))
    return geo


def closed_form_kind(chain: SerialChain):
    """Return 'ur', 'spherical_wrist' or None (no closed form: numeric seeds)."""
    geo = _geometry(chain)
    return None if geo is None else geo.kind


def branch_names(chain: SerialChain) -> list:
    """Names of the closed-form branches of the chain ([] without a closed form)."""
    kind = closed_form_kind(chain)
    return [] if kind is None else list(UR_BRANCHES if kind == 'ur' else SPHERICAL_BRANCHES)


def _sp1(w, r, p, q):
    """Angle (N,) of the rotation about the line (w, r) taking point p toward q (N, 3)."""
    u, v = p - r, q - r
    u = u - _dot(u, w)[..., None] * w
    v = v - _dot(v, w)[..., None] * w
    return np.arctan2(_dot(w, np.cross(u, v)), _dot(u, v))


def _sp3(w, r, p, q, delta):
    """Rotations about (w, r) bringing p to distance delta (N,) of q: (theta0, half, margin)."""
    u, v = p - r, q - r
    dz = _dot(w, p - q)
    u = u - _dot(u, w)[..., None] * w
    v = v - _dot(v, w)[..., None] * w
    nu, nv = np.linalg.norm(u, axis=-1), np.linalg.norm(v, axis=-1)
    theta0 = np.arctan2(_dot(w, np.cross(u, v)), _dot(u, v))
    c = (nu ** 2 + nv ** 2 - (delta ** 2 - dz ** 2)) / np.maximum(2.0 * nu * nv, 1e-300)
    return theta0, np.arccos(np.clip(c, -1.0, 1.0)), 1.0 - np.abs(c)


def _sp2(w1, w2, r, p, q, sign):
    """exp(w1 t1) exp(w2 t2) p = q for axes through r: (t1, t2, margin), root ``sign``."""
    u, v = p - r, q - r
    c12 = w1 @ w2
    den = c12 * c12 - 1.0
    alpha = (c12 * _dot(u, w2) - _dot(v, w1)) / den
    beta = (c12 * _dot(v, w1) - _dot(u, w2)) / den
    cr = np.cross(w1, w2)
    g2 = (_dot(u, u) - alpha ** 2 - beta ** 2 - 2.0 * alpha * beta * c12) / (cr @ cr)
    gamma = sign * np.sqrt(np.clip(g2, 0.0, None))
    z = alpha[:, None] * w1 + beta[:, None] * w2 + gamma[:, None] * cr
    t2 = _sp1(w2, 0.0, u, z)
    t1 = _sp1(w1, 0.0, z, v)
    scale = np.maximum(_dot(u, u), 1e-300)
    return t1, t2, g2 * (cr @ cr) / scale


def _cosine_equation(A, B, C, sign):
    """Root ``sign`` of A cos t + B sin t = C, with the margin 1 - |C| / hypot(A, B)."""
    rho = np.hypot(A, B)
    c = C / np.maximum(rho, 1e-300)
    return np.arctan2(B, A) + sign * np.arccos(np.clip(c, -1.0, 1.0)), 1.0 - np.abs(c)


def _perp(w):
    """Return a unit vector perpendicular to w (3,)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(w, helper)
    return x / np.linalg.norm(x)


def _spherical(geo, RH, pH, signs):
    w, r = geo.w, geo.r
    shoulder, elbow, wrist = signs
    c = geo.centre
    wc = _mv(RH, c) + pH                                              # wrist centre target
    a = geo.shoulder
    t0, half, m3 = _sp3(w[2], r[2], c, a, np.linalg.norm(wc - a, axis=1))
    q3 = t0 + elbow * half
    p3 = r[2] + _mv(_rot(w[2], q3), c - r[2])
    q1, q2, m12 = _sp2(w[0], w[1], a, p3, wc, shoulder)
    R123 = _rot(w[0], q1) @ _rot(w[1], q2) @ _rot(w[2], q3)
    M = np.swapaxes(R123, 1, 2) @ RH
    target = _mv(M, w[5])
    q4, q5, m45 = _sp2(w[3], w[4], np.zeros(3), np.broadcast_to(w[5], target.shape), target,
                       wrist)
    R45 = _rot(w[3], q4) @ _rot(w[4], q5)
    x = _perp(w[5])
    q6 = _sp1(w[5], 0.0, np.broadcast_to(x, target.shape), _mv(np.swapaxes(R45, 1, 2) @ M, x))
    q = np.stack([q1, q2, q3, q4, q5, q6], axis=1)
    return q, np.minimum(np.minimum(m3, m12), m45)


# Vectors of the UR closed form are stored component first, (3, k, N) for k sign sets on N
# poses, constants as (3, 1, 1), so that each step is a few whole-array operations.

def _vec(x):
    """Return a constant vector (3,) as (3, 1, 1), to broadcast against (3, k, N)."""
    return np.asarray(x, dtype=float)[:, None, None]


def _dot3(a, b):
    """Dot products of component-first vectors (3, ...), broadcasting."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _times(R, x):
    """R x for rotations R (3, 3, N) and vectors x (3, ...) component first."""
    return R[:, 0] * x[0] + R[:, 1] * x[1] + R[:, 2] * x[2]


def _times_transposed(R, x):
    """R^T x for rotations R (3, 3, N) and vectors x (3, ...) component first."""
    return R[0] * x[0] + R[1] * x[1] + R[2] * x[2]


class _Axis:
    """A constant unit axis w through the origin, acting on component-first vectors."""

    def __init__(self, w):
        self.w = np.asarray(w, dtype=float)
        self.column = _vec(self.w)
        #: W with W x = w x x.
        self.skew = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])

    def along(self, x):
        """Return w . x for vectors x (3, ...)."""
        return (self.w @ x.reshape(3, -1)).reshape(x.shape[1:])

    def cross(self, x):
        """Return w x x for vectors x (3, ...)."""
        return (self.skew @ x.reshape(3, -1)).reshape(x.shape)

    def parts(self, x):
        """Return (w x x, w . x) for vectors x (3, ...): what :meth:`turn` needs of x."""
        return self.cross(x), self.along(x)

    def turn(self, c, s, x, parts=None):
        """Rodrigues: x (3, ...) rotated about w by the angle of cosine c and sine s.

        ``parts``: :meth:`parts` of x, kept for a constant x.
        """
        cross, along = self.parts(x) if parts is None else parts
        along = along * (1.0 - c)
        return x * c + cross * s + self.w.reshape((3,) + (1,) * along.ndim) * along

    def angle(self, u, v):
        """Angle (subproblem 1) of the rotation about w taking u toward v (3, ...)."""
        uw, vw = self.along(u), self.along(v)
        # w . (u x v) = -u . (w x v); the components along w do not change it.
        return np.arctan2(-_dot3(u, self.cross(v)), _dot3(u, v) - uw * vw)


@dataclass(frozen=True)
class _URConstants:
    """What the UR closed form needs of the geometry at q = 0, computed once per chain."""

    axes: tuple            # _Axis of joints 1-6
    r: tuple               # points on the axes, (3, 1, 1) each
    sgn: np.ndarray        # w_j . w_2: +-1 for the parallel joints 2-4
    centre: np.ndarray     # (3, 1) axes 5/6 intersection at q = 0
    w1_w2: float           # w1 . w2
    w1_x_w2: np.ndarray    # (3, 1) w1 x w2
    c_w2: float            # w2 . (centre - r1)
    w5_w2: float
    w5_w6: float
    A5: float              # joint 5's cosine equation: A5 cos q5 + B5 sin q5 = ...
    B5: float
    x: np.ndarray          # (3, 1, 1) a unit vector perpendicular to w2
    x_and_wrist_arm: np.ndarray  # (3, 2, 1, 1) x and the wrist arm centre - r4
    elbow_arm: np.ndarray  # (3, 1, 1) r4 - r3
    # _Axis.parts of the constant vectors the closed form turns: w2 about axes 1 and 5,
    # x and the wrist arm about axis 5, the elbow arm about axis 3.
    w2_about_1: tuple
    w2_about_5: tuple
    x_and_wrist_arm_about_5: tuple
    elbow_arm_about_3: tuple
    nu2_nv2_dz2: float     # subproblem 3 about axis 3 (module text), constant parts
    two_nu_nv: float
    t0: float


def _ur_constants(geo) -> _URConstants:
    cached = geo.__dict__.get('_ur_constants')
    if cached is not None:
        return cached
    w, r = geo.w, geo.r
    # Subproblem 3 about axis 3 (through r3): r4 turned to the distance |w4 - r2| of r2.
    u3, v3 = r[3] - r[2], r[1] - r[2]
    dz = w[2] @ (r[3] - r[1])
    u3 = u3 - (u3 @ w[2]) * w[2]
    v3 = v3 - (v3 @ w[2]) * w[2]
    nu, nv = np.linalg.norm(u3), np.linalg.norm(v3)
    w5n, w56 = float(w[4] @ w[1]), float(w[4] @ w[5])
    axes = tuple(_Axis(a) for a in w)
    x_and_wrist_arm = np.stack((_vec(_perp(w[1])), _vec(geo.centre - r[3])), axis=1)
    elbow_arm = _vec(r[3] - r[2])
    out = _URConstants(
        axes=axes, r=tuple(_vec(a) for a in r), sgn=w @ w[1],
        centre=geo.centre[:, None], w1_w2=float(w[0] @ w[1]),
        w1_x_w2=np.cross(w[0], w[1])[:, None], c_w2=float(w[1] @ (geo.centre - r[0])),
        w5_w2=w5n, w5_w6=w56, A5=float(w[1] @ w[5]) - w5n * w56,
        B5=float(w[1] @ np.cross(w[4], w[5])), x=_vec(_perp(w[1])),
        x_and_wrist_arm=x_and_wrist_arm, elbow_arm=elbow_arm,
        w2_about_1=axes[0].parts(axes[1].column), w2_about_5=axes[4].parts(axes[1].column),
        x_and_wrist_arm_about_5=axes[4].parts(x_and_wrist_arm),
        elbow_arm_about_3=axes[2].parts(elbow_arm),
        nu2_nv2_dz2=nu ** 2 + nv ** 2 + dz ** 2, two_nu_nv=max(2.0 * nu * nv, 1e-300),
        t0=float(np.arctan2(w[2] @ np.cross(u3, v3), u3 @ v3)))
    object.__setattr__(geo, '_ur_constants', out)          # derived data, not a field
    return out


def _ur(geo, RH, pH, signs):
    """Solve the UR closed form for k sign sets at N poses, component first.

    ``RH`` (3, 3, N) and ``pH`` (3, N) are the tool pose relative to its pose at q = 0,
    ``signs`` the root signs (:func:`_ur_signs`). Returns q (6, k, N) and the margin (k,
    N). Everything before joint 3 depends on the shoulder and wrist signs alone: it is
    solved once for each of their u pairs and spread to the k sign sets (the elbow's) at
    joint 3. Joint 1 from the plane of the parallel axes
    2-4 through the wrist point (a cosine equation), joint 5 from the tool z axis, joint 6 and
    the sum of joints 2-4 from the remaining rotation (subproblem 1), joint 3 from the
    distance of axes 2 and 4 (subproblem 3) and joint 2 from the elbow position. The
    cosines and sines of the joints found come from ``cos_sin`` (SIMD tan: twice as fast as
    np.cos and np.sin from a few hundred angles on).
    """
    k = _ur_constants(geo)
    a1, a2, a3, _, a5, a6 = k.axes
    n = a2.column
    shoulder, wrist, elbow, spread = signs
    wt = _times(RH, k.centre) + pH                                     # wrist point (3, N)
    v = wt - k.r[0][:, 0]
    v_w1 = _dot3(v, a1.column[:, 0])
    q1, m1 = _cosine_equation(_dot3(v, n[:, 0]) - k.w1_w2 * v_w1, _dot3(v, k.w1_x_w2),
                              k.c_w2 - k.w1_w2 * v_w1, shoulder)       # (u, N)
    c1, s1 = cos_sin(q1)
    R1n = a1.turn(c1, s1, n, k.w2_about_1)                             # R1 w2
    L = _dot3(R1n, _times(RH, a6.column[:, 0])[:, None])
    q5, m5 = _cosine_equation(k.A5, k.B5, L - k.w5_w2 * k.w5_w6, wrist)
    c5, s5 = cos_sin(q5)
    # M = R1^T RH = R234 R5 R6: joint 6 takes M^T w2 to R5^T w2 about axis 6.
    q6 = a6.angle(_times_transposed(RH[:, :, None], R1n), a5.turn(c5, -s5, n, k.w2_about_5))
    c6, s6 = cos_sin(q6)

    # M R6^T R5^T, the rotation about w2 by the sum of joints 2-4, applied to x and to the
    # wrist arm c - r4 at once (3, 2, k, N).
    y = a6.turn(c6, -s6, a5.turn(c5, -s5, k.x_and_wrist_arm, k.x_and_wrist_arm_about_5))
    R234_x, R234_arm = a1.turn(c1, -s1, _times(RH[:, :, None, None], y)).swapaxes(0, 1)
    theta = a2.angle(k.x, R234_x)
    w4 = k.r[0] + a1.turn(c1, -s1, v[:, None]) - R234_arm      # G1^-1 wt - R234 (c - r4)
    gap = w4 - k.r[1]
    cos3 = (k.nu2_nv2_dz2 - _dot3(gap, gap)) / k.two_nu_nv
    margin = np.minimum(m1, m5)
    if spread is not None:               # (u, N) rows to the k sign sets
        q1, q5, q6, theta, margin = q1[spread], q5[spread], q6[spread], theta[spread], \
            margin[spread]
        gap, cos3 = gap[:, spread], cos3[spread]
    q3 = k.t0 + elbow * np.arccos(np.clip(cos3, -1.0, 1.0))
    m3 = 1.0 - np.abs(cos3)
    p4 = k.r[2] + a3.turn(*cos_sin(q3), k.elbow_arm, k.elbow_arm_about_3)
    q2 = a2.angle(p4 - k.r[1], gap)
    q4 = k.sgn[3] * (theta - k.sgn[1] * q2 - k.sgn[2] * q3)
    return np.array([q1, q2, q3, q4, q5, q6]), np.minimum(margin, m3)


@functools.lru_cache(maxsize=64)
def _ur_signs(names: tuple) -> tuple:
    """Root signs of the UR branches ``names`` for :func:`_ur`.

    (shoulder, wrist) of each distinct pair, in order of first use, (u, 1) each; the elbow
    sign of each branch (k, 1); the pair of each branch (k,), or None where the pairs are
    the branches (u = k, in order). Read-only, kept per names.
    """
    signs = [UR_BRANCHES[name] for name in names]
    pairs = list(dict.fromkeys((shoulder, wrist) for shoulder, _, wrist in signs))
    arrays = [np.array([[shoulder] for shoulder, _ in pairs]),
              np.array([[wrist] for _, wrist in pairs]),
              np.array([[elbow] for _, elbow, _ in signs]),
              np.array([pairs.index((shoulder, wrist)) for shoulder, _, wrist in signs])]
    for array in arrays:
        array.flags.writeable = False
    return tuple(arrays[:3]) + (None if len(pairs) == len(signs) else arrays[3],)


def _solve_closed_form(geo, p, R, names):
    """Return q (k, N, 6) (NaN-free, wrapped) and the margin (k, N) of ``names`` at once."""
    k, N = len(names), len(p)
    # R R0^T as one (3 N, 3) x (3, 3) product: the same numbers as the stacked R @ R0.T,
    # several times faster than its 3 x 3 products one by one.
    RH = (R.reshape(-1, 3) @ geo.R0.T).reshape(R.shape)
    pH = p - np.einsum('nij,j->ni', RH, geo.p0)          # _mv(RH, p0) to the bit
    with np.errstate(invalid='ignore', divide='ignore'):
        if geo.kind == 'ur':
            q, margin = _ur(geo, np.ascontiguousarray(np.transpose(RH, (1, 2, 0))), pH.T,
                            _ur_signs(tuple(names)))
            q = np.ascontiguousarray(q.transpose(1, 2, 0))
        else:
            signs = np.array([SPHERICAL_BRANCHES[name] for name in names], dtype=float)
            rows = np.repeat(signs, N, axis=0)
            q, margin = _spherical(geo, np.tile(RH, (k, 1, 1)), np.tile(pH, (k, 1)),
                                   (rows[:, 0], rows[:, 1], rows[:, 2]))
            q, margin = q.reshape(k, N, 6), margin.reshape(k, N)
    q[np.isnan(q)] = 0.0                     # no real root: margin < 0 marks it
    return _wrap(q), margin


def closed_form_unpolished(chain: SerialChain, p, R, names) -> dict:
    """Return ``{name: BranchSolution}`` of several branches in one batched pass, no polish.

    The branches' sign choices are a batch axis, so the cost is that of one branch on
    len(names) times the points: for ordering branches on a subsample, say. ``valid`` is
    where the roots are real.
    """
    geo = _geometry(chain)
    if geo is None:
        raise TppError('robot_model', f'{chain.name or "the chain"} has no closed-form IK')
    p, R = _check_targets(p, R)
    q, margin = _solve_closed_form(geo, p, R, names)
    return {name: BranchSolution(q=q[i], valid=margin[i] >= 0.0, margin=margin[i])
            for i, name in enumerate(names)}


def closed_form_branches(chain: SerialChain, p, R, names=None, polish: int = 2) -> dict:
    """Return ``{name: BranchSolution}`` for poses p (N, 3), R (N, 3, 3) or (N, 4).

    Raises TppError('robot_model') for a chain without closed form (:func:`closed_form_kind`).
    Each solution gets up to ``polish`` numeric Levenberg-Marquardt iterations (none where it
    already meets the tolerances); ``polish=0`` skips that and its check (``valid`` is then
    where the roots are real: for ordering branches on a subsample, say).
    """
    geo = _geometry(chain)
    if geo is None:
        raise TppError('robot_model', f'{chain.name or "the chain"} has no closed-form IK '
                       '(needs a UR-type or a spherical-wrist geometry): use the numeric IK')
    p, R = _check_targets(p, R)
    table = UR_BRANCHES if geo.kind == 'ur' else SPHERICAL_BRANCHES
    names = list(table if names is None else names)
    for name in names:
        if name not in table:
            raise TppError('invalid_input', f'unknown IK branch {name!r}; choose one of '
                           f'{list(table)}')
    solutions, margins = _solve_closed_form(geo, p, R, names)
    out = {}
    for name, q, margin in zip(names, solutions, margins):
        q = q.copy()
        real = margin >= 0.0
        valid = real.copy()
        if real.any() and polish > 0:
            sol = pose_ik(chain, p[real], R[real], q[real], iterations=polish, max_step=0.05)
            q[real] = _wrap(sol.q)
            valid[real] = sol.converged
        out[name] = BranchSolution(q=q, valid=valid, margin=margin)
    return out


# ----------------------------------------------------------------------------- along a path


def _joint(chain, j):
    return chain.joint_names[j]


def unwrap(chain: SerialChain, q) -> np.ndarray:
    """Make revolute joints continuous along the nodes (steps wrapped to [-pi, pi))."""
    q = np.asarray(q, dtype=float)
    step = np.diff(q, axis=0)
    step[:, chain.revolute] = _wrap(step[:, chain.revolute])
    return q[0] + np.concatenate((np.zeros((1, q.shape[1])), np.cumsum(step, axis=0)))


def check_continuity(chain: SerialChain, s, q):
    """Return TppError('singular') at the first jump of a joint along s, or None.

    A step much larger (:data:`JUMP_FACTOR`) than the joint's typical (median) step and
    larger than :data:`JUMP_MIN` means a branch switch: the path crosses a singularity.
    """
    if len(s) <= 2:
        return None
    step = np.abs(np.diff(q, axis=0))
    typical = np.median(step, axis=0) + 1e-9
    jump = step > np.maximum(JUMP_FACTOR * typical, JUMP_MIN)
    if jump.any():
        k, j = np.argwhere(jump)[0]
        return TppError('singular', f'the IK solution jumps by {np.degrees(step[k, j]):.1f} '
                        'deg between two nodes (the path crosses a singularity or the branch '
                        'is lost)', s=s[k + 1], joint=_joint(chain, j))
    return None


def fit_joint_limits(chain: SerialChain, s, q):
    """Shift revolute joints by multiples of 2 pi into the limits: (q, TppError or None)."""
    q = np.array(q, dtype=float)
    lo, hi = chain.position_min, chain.position_max
    qmin, qmax = q.min(axis=0), q.max(axis=0)
    for j in range(chain.dof):
        shift = 0.0
        if chain.revolute[j] and np.isfinite(lo[j]) and np.isfinite(hi[j]):
            k_lo = np.ceil((lo[j] - qmin[j]) / (2.0 * np.pi) - 1e-12)
            k_hi = np.floor((hi[j] - qmax[j]) / (2.0 * np.pi) + 1e-12)
            if k_lo <= k_hi:
                shift = 2.0 * np.pi * (0.0 if k_lo <= 0.0 <= k_hi else
                                       (k_lo if k_lo > 0.0 else k_hi))
        q[:, j] += shift
        bad = (q[:, j] < lo[j] - 1e-12) | (q[:, j] > hi[j] + 1e-12)
        if bad.any():
            k = int(np.argmax(bad))
            unit, scale = ('deg', np.degrees) if chain.revolute[j] else ('m', float)
            return q, TppError('joint_limit', f'joint leaves its limits [{scale(lo[j]):.1f}, '
                               f'{scale(hi[j]):.1f}] {unit} on this IK branch (here '
                               f'{scale(q[k, j]):.1f} {unit})', s=s[k], joint=_joint(chain, j))
    return q, None


#: The wrist block D of :func:`inverse6` is inverted by its adjugate where |det D| is at
#: least this fraction of the product of its column lengths (with unit columns, the angular
#: ones of revolute joints, its condition number is then below 26); elsewhere, and on
#: batches under INVERSE6_BLOCKS_FROM nodes (where the per-call cost of the blocks exceeds
#: LAPACK's per-matrix cost: equal at ~128 nodes, blocks 1.35x faster at 200, 3x at 1000), LU.
WRIST_BLOCK_MIN = 0.1
INVERSE6_BLOCKS_FROM = 128


def _times3(A, B):
    """Return the products A B (3, 3, N) of 3x3 matrices A, B (3, 3, N)."""
    return np.einsum('ikN,kjN->ijN', A, B)


def inverse6(J6) -> np.ndarray:
    """Return the inverses (N, 6, 6) of 6x6 Jacobians J6 (6, 6, N) (a view of (6, 6, N)).

    By 3x3 blocks, ``J = [[A, B], [C, D]]`` (linear / angular rows, arm / wrist joints), with
    the Schur complement ``S = A - B D^-1 C`` of the wrist's angular block D:

        J^-1 = [[S^-1, -S^-1 F], [-E S^-1, D^-1 + E S^-1 F]],  E = D^-1 C, F = B D^-1

    each 3x3 inverse by its adjugate (a few numpy calls on all nodes instead of one LAPACK
    call per node: ~3x faster on 1000 nodes). On UR and spherical-wrist arms D, the wrist
    axes, is singular exactly at the wrist singularity, where J is too (``det J = det D det
    S``). Nodes where D is ill-conditioned (any arm) or S exactly singular are inverted by
    LU, which raises ``np.linalg.LinAlgError`` where J is exactly singular, as
    ``np.linalg.inv`` does.
    """
    N = J6.shape[-1]
    if N < INVERSE6_BLOCKS_FROM:
        return np.linalg.inv(np.transpose(J6, (2, 0, 1)))
    A, B, C, D = J6[:3, :3], J6[:3, 3:], J6[3:, :3], J6[3:, 3:]
    inv = np.empty((6, 6, N))
    # A nearly singular D may overflow; those nodes are left to LU below.
    with np.errstate(over='ignore', invalid='ignore'):
        D_inv, det_D = inverse3(D)
        E, F = _times3(D_inv, C), _times3(B, D_inv)
        S_inv, det_S = inverse3(A - _times3(B, E))
        ES = _times3(E, S_inv)
        inv[:3, :3] = S_inv
        inv[:3, 3:] = -_times3(S_inv, F)
        inv[3:, :3] = -ES
        inv[3:, 3:] = D_inv + _times3(ES, F)
        columns = np.sqrt((D * D).sum(axis=0)).prod(axis=0)
        blocks = ((np.abs(det_D) >= WRIST_BLOCK_MIN * columns) & (det_S != 0.0)
                  & np.isfinite(inv).all(axis=(0, 1)))
    if not blocks.all():
        lu = ~blocks
        inv[..., lu] = np.moveaxis(np.linalg.inv(np.moveaxis(J6[..., lu], -1, 0)), 0, -1)
    return inv.transpose(2, 0, 1)


def smallest_singular_values(J6) -> np.ndarray:
    """Smallest singular value (N,) of 6x6 Jacobians (6, 6, N), exact below the threshold.

    The bound sigma_min >= |det J| ((n - 1) / |J|_F^2)^((n - 1) / 2) is cheap; the SVD is
    taken only where it is below 10 :data:`MIN_POSE_SINGULAR_VALUE`.
    """
    Jn = np.transpose(J6, (2, 0, 1))
    n = Jn.shape[1]
    frob2 = np.maximum((Jn * Jn).sum(axis=(1, 2)), 1e-300)
    bound = np.abs(np.linalg.det(Jn)) * ((n - 1) / frob2) ** ((n - 1) / 2.0)
    low = bound < 10.0 * MIN_POSE_SINGULAR_VALUE
    if low.any():
        bound[low] = np.linalg.svd(Jn[low], compute_uv=False)[:, -1]
    return bound


def _v_bottoms(s, sv):
    """Estimated minima (value, s) of sigma_min between nodes, (k,) each, for V-shaped dips.

    Near a singular point sigma_min falls like |s - s*|, so it can be far lower between two
    nodes than at either. At every local minimum k the secants of both sides (through nodes
    k-1, k and k+1, k+2, or k-2, k-1 and k, k+1) are intersected; the intersection (clipped
    at 0) is the estimate where it lies in the cell. Exact for a V; below the true minimum
    (on the safe side) for a smooth minimum.
    """
    N = len(sv)
    k = np.arange(2, N - 2)
    if not len(k):
        return np.empty(0), np.empty(0)
    k = k[(sv[k] <= sv[k - 1]) & (sv[k] <= sv[k + 1])]
    values, where = [np.empty(0)], [np.empty(0)]
    for a, b, c, d in ((k - 1, k, k + 1, k + 2), (k - 2, k - 1, k, k + 1)):
        mL = (sv[b] - sv[a]) / (s[b] - s[a])
        mR = (sv[d] - sv[c]) / (s[d] - s[c])
        with np.errstate(invalid='ignore', divide='ignore'):
            x = (sv[c] - sv[b] + mL * s[b] - mR * s[c]) / (mL - mR)
        y = sv[b] + mL * (x - s[b])
        inside = (mL < 0.0) & (mR > 0.0) & (x >= s[b]) & (x <= s[c])
        values.append(np.maximum(y[inside], 0.0))
        where.append(x[inside])
    return np.concatenate(values), np.concatenate(where)


def check_singularity(chain: SerialChain, s, q, threshold: float = MIN_POSE_SINGULAR_VALUE):
    """Return TppError('singular') where the 6x6 tool Jacobian's sigma_min < threshold, or None.

    Checked at the nodes and, between them, at the bottoms of V-shaped dips
    (:func:`_v_bottoms`). The joint named is the one moving most in the singular direction
    (the right singular vector of the smallest singular value) at the node nearest the worst
    place.
    """
    s = np.asarray(s, dtype=float)
    fr = serial_frames(chain, q)
    J = tool_jacobian(chain, fr)
    sv = smallest_singular_values(J)
    k = int(np.argmin(sv))
    value, where = sv[k], s[k]
    bottoms, at = _v_bottoms(s, sv)
    if len(bottoms) and bottoms.min() < value:
        i = int(np.argmin(bottoms))
        value, where = bottoms[i], at[i]
        k = int(np.argmin(np.abs(s - where)))
    if value >= threshold:
        return None
    _, _, vt = np.linalg.svd(J[:, :, k])
    j = int(np.argmax(np.abs(vt[-1])))
    return TppError('singular', f'the path passes a kinematic singularity (smallest singular '
                    f'value of the tool Jacobian {value:.2e} < {threshold:g})', s=where,
                    joint=_joint(chain, j))


def fit_pose_branch(chain: SerialChain, s, q, threshold: float = MIN_POSE_SINGULAR_VALUE):
    """Unwrap, check continuity, fit the limits, check singularity: (q, TppError or None)."""
    q = unwrap(chain, q)
    problem = check_continuity(chain, s, q)
    if problem is None:
        q, problem = fit_joint_limits(chain, s, q)
    if problem is None:
        problem = check_singularity(chain, s, q, threshold)
    return q, problem


def _unreachable(p, k, s):
    return TppError('unreachable', f'no IK solution for the pose at {p[k].round(4).tolist()}',
                    s=s[k])


def path_ik(chain: SerialChain, p, R, s, q_start) -> np.ndarray:
    """Numeric IK along a path's nodes s (N,), continued from q_start (n,): q (N, n).

    Sequential on :data:`COARSE_NODES` nodes (each solved from the previous), then all nodes
    refined at once from the interpolated guess. Raises TppError('unreachable') naming s
    where no solution is found, TppError('singular') naming s and the joint where the solution
    jumps (a branch switch). Joint limits and singular values are checked by
    :func:`fit_pose_branch`, not here.
    """
    check_pose_chain(chain)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    p, R = _check_targets(p, R, len(s))
    N = len(p)
    coarse = np.unique(np.linspace(0, N - 1, min(N, COARSE_NODES)).round().astype(int))
    q_coarse = np.empty((len(coarse), chain.dof))
    for i, k in enumerate(coarse):
        # Predicted from the previous two nodes (a secant step), the first from q_start.
        guess = (np.asarray(q_start, dtype=float) if i == 0 else q_coarse[0] if i == 1 else
                 2.0 * q_coarse[i - 1] - q_coarse[i - 2])
        sol = pose_ik(chain, p[k:k + 1], R[k:k + 1], guess)
        if not sol.converged[0] and i > 0:
            sol = pose_ik(chain, p[k:k + 1], R[k:k + 1], q_coarse[i - 1])
        if not sol.converged[0]:
            raise _unreachable(p, k, s)
        q_coarse[i] = sol.q[0]
    q_coarse = unwrap(chain, q_coarse)
    problem = check_continuity(chain, s[coarse], q_coarse)
    if problem is not None:
        raise problem
    guess = np.stack([np.interp(np.arange(N), coarse, q_coarse[:, j])
                      for j in range(chain.dof)], axis=1)
    sol = pose_ik(chain, p, R, guess, max_step=0.05)
    if not sol.converged.all():
        raise _unreachable(p, int(np.argmin(sol.converged)), s)
    q = unwrap(chain, sol.q)
    problem = check_continuity(chain, s, q)
    if problem is not None:
        raise problem
    return q


def _same(a, b):
    """Return True where configurations a and b (.., n) agree mod 2 pi."""
    return np.abs(_wrap(a - b)).max(axis=-1) < SAME_SOLUTION


def _branch_path(chain, q, valid, s, name):
    """Unwrap a closed-form branch; TppError where it has no solution."""
    if not valid.all():
        k = int(np.argmin(valid))
        return None, TppError('unreachable', f'branch {name} has no solution for this pose',
                              s=s[k])
    return unwrap(chain, q), None


def seeds(chain: SerialChain) -> np.ndarray:
    """Deterministic starting configurations (k, n): mid-range first, then a grid of offsets.

    Ranges are clipped to [-pi, pi]; the grid is every combination of :data:`SEED_LEVELS`
    (fractions of the half range from the middle) of the first three joints, wrist mid-range
    and the wrist's middle joint also at the levels.
    """
    lo = np.clip(chain.position_min, -np.pi, np.pi)
    hi = np.clip(chain.position_max, -np.pi, np.pi)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    out = [mid]
    levels = np.array(SEED_LEVELS)
    grid = np.stack(np.meshgrid(levels, levels, levels, levels, indexing='ij'), -1).reshape(-1, 4)
    for g in grid:
        f = np.zeros(chain.dof)
        f[:3], f[4] = g[:3], g[3]
        out.append(mid + f * half)
    return np.array(out)


def pose_branches(chain: SerialChain, p, R, s, q_start=None) -> list:
    """Candidate joint paths [PoseBranch(name, q (N, n))] along the nodes s for the pose path.

    With ``q_start`` (n,): the one continuous solution through it, from the closed-form branch
    containing q_start at s[0] (within :data:`START_TOLERANCE`, shifted by multiples of 2 pi to
    start there; TppError('unreachable') if that branch is lost on the way), else numeric
    continuation from q_start ('numeric'). Without: every closed-form branch that has a
    solution at every node (unwrapped, not yet checked for limits/singularity:
    :func:`fit_pose_branch`), or for arms without closed form the numeric continuations from
    :func:`seeds` ('seed_k'), duplicates removed. Raises TppError for a chain other than 6
    joints, or (without any candidate) the problem found furthest along s.
    """
    check_pose_chain(chain)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    p, R = _check_targets(p, R, len(s))
    kind = closed_form_kind(chain)
    problems = []
    if q_start is not None:
        q_start = np.asarray(q_start, dtype=float)
        if kind is not None:
            first = closed_form_branches(chain, p[:1], R[:1])
            gaps = {name: np.abs(_wrap(sol.q[0] - q_start)).max()
                    for name, sol in first.items() if sol.valid[0]}
            name = min(gaps, key=gaps.get) if gaps else None
            if name is not None and gaps[name] < START_TOLERANCE:
                full = closed_form_branches(chain, p, R, names=(name,))[name]
                q, problem = _branch_path(chain, full.q, full.valid, s, name)
                if problem is not None:
                    raise problem
                q = q + 2.0 * np.pi * np.round((q_start - q[0]) / (2.0 * np.pi))
                return [PoseBranch(name, q)]
        return [PoseBranch('numeric', path_ik(chain, p, R, s, q_start))]
    out = []
    if kind is not None:
        for name, sol in closed_form_branches(chain, p, R).items():
            q, problem = _branch_path(chain, sol.q, sol.valid, s, name)
            if problem is None:
                out.append(PoseBranch(name, q))
            else:
                problems.append(problem)
    else:
        for i, seed in enumerate(seeds(chain)):
            first = pose_ik(chain, p[:1], R[:1], seed)
            if not first.converged[0]:
                problems.append(_unreachable(p, 0, s))
                continue
            if any(_same(first.q[0], c.q[0]) for c in out):
                continue
            try:
                out.append(PoseBranch(f'seed_{i}', path_ik(chain, p, R, s, first.q[0])))
            except TppError as exc:
                problems.append(exc)
    if not out:
        raise max(problems, key=lambda e: -1.0 if e.s is None else e.s)
    return out
