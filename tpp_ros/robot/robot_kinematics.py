"""The robot's kinematics as one object: the seam between a task path and the planner.

A :class:`~tpp_ros.robot.model.RobotModel` owns one kinematics object
(``robot.kinematics``), either

- :class:`DHKinematics`: today's batched DH code (``tpp_ros.robot.chain``, the PUMA closed
  form of ``inverse_kinematics``) for 3-joint DH models following a position path, the
  paper's hot path, unchanged; or
- :class:`SerialKinematics`: the generic serial chain (``serial_chain``, ``serial_dynamics``,
  ``pose_ik``) for URDF robots and for DH models of any other number of joints (made exact
  by :func:`~tpp_ros.robot.serial_chain.chain_from_robot_model`).

Both answer the same questions, batched over N grid points, for a task dimension ``dim`` of
3 (tool position) or 6 (position and orientation; angular rows in rad):

- ``frames(q)``: the forward kinematics (an opaque frames record, reused by the rest);
- ``tool_pose(q)``: p (N, 3), R (N, 3, 3);
- ``task_jacobian(fr, dim)`` and ``task_bias(fr, dq, dim, jacobian=None)`` (J-dot q-dot,
  (dim, N); the Jacobian on fr may be handed in, when at hand);
- ``inverse(J)`` / ``apply(inv, v)``: the batched J^-1 and its product with (dim, N);
- ``smallest_singular_value(J)`` (N,) and ``singularity(...)``: refusal naming s (and joint);
- ``reduced_dynamics(q, dq, ddq, fr)`` (m, b, g of Eq. 21), ``inverse_dynamics(fr, qd, qdd)``;
- ``branch_names(dim)``, ``candidates(task, s, branch, q_start)`` (IK branches along the
  nodes), ``fit_branch(s, q)`` (unwrap, continuity, joint limits) and ``ik(name, task,
  q_near)`` (the same branch at any s);
- ``joint_names``, ``revolute``, ``position_min``/``position_max``.

The joint path (``tpp_ros.joint_path``) is written against this interface only.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools

import numpy as np

from tpp_ros.errors import ErrorKind, TppError
from tpp_ros.robot import pose_ik
from tpp_ros.robot.chain import chain_frames, det3, end_point_bias, end_point_jacobian, \
    inverse3, inverse_dynamics3, matvec3
from tpp_ros.robot.inverse_kinematics import numeric_ik, Puma3rGeometry, PUMA_BRANCHES
from tpp_ros.robot.kinematics import wrap
from tpp_ros.robot.reduced_dynamics import reduced_dynamics
from tpp_ros.robot.serial_dynamics import _base_acc, serial_frames, serial_newton_euler, \
    serial_reduced_dynamics, tool_bias, tool_jacobian, velocity_terms

#: Smallest singular value of the task Jacobian (m/rad, mixed for 6 rows) accepted on a path.
MIN_SINGULAR_VALUE = 1e-4
#: The cheap lower bound of the 3x3 smallest singular value decides alone above this multiple
#: of MIN_SINGULAR_VALUE; below it the SVD is taken.
_SVD_BELOW = 10.0
#: Nodes of the coarse subsample on which branches are ordered by travel and numeric IK is
#: continued along the path.
COARSE_NODES = 65
#: A branch is discontinuous where a joint steps more than this many times its median step
#: and more than JUMP_MIN rad (a jump across a singularity).
JUMP_FACTOR = 20.0
JUMP_MIN = 0.3
#: Rounding slack of the joint-limit check (rad) and of the 2 pi shifts (turns).
_LIMIT_SLACK = 1e-12
#: Joints the planner plans for each task dimension.
TASK_JOINTS = {3: 3, 6: 6}


def travel(q):
    """Return the joint-space travel of a (revolute) branch, sum of |wrapped increments|."""
    return float(np.abs(wrap(np.diff(q, axis=0))).sum())


def travels(qs) -> np.ndarray:
    """:func:`travel` of each branch of qs (B, N, n) at once (the same numbers)."""
    return np.abs(wrap(np.diff(qs, axis=1))).sum(axis=(1, 2))


@functools.lru_cache(maxsize=64)
def _coarse_nodes(N: int) -> np.ndarray:
    nodes = np.unique(np.linspace(0, N - 1, min(N, COARSE_NODES)).round().astype(int))
    nodes.flags.writeable = False        # shared by every caller
    return nodes


def coarse_nodes(N: int) -> np.ndarray:
    """Return the indices of the coarse subsample (COARSE_NODES nodes at most) of N nodes.

    Read-only, kept per N (np.unique's cost is that of the subsample's use).
    """
    return _coarse_nodes(int(N))


def smallest_singular_value3(J: np.ndarray, det: np.ndarray | None = None) -> np.ndarray:
    """Smallest singular value (N,) of 3x3 Jacobians (3, 3, N).

    sigma_min >= 2 |det J| / |J|_F^2 is cheap; the SVD is only taken where that bound is
    below the acceptance threshold. ``det``: the determinants of J, if at hand (as
    ``inverse3`` and ``det3`` have them).
    """
    det = det3(J) if det is None else det
    frob2 = (J * J).reshape(9, -1).sum(axis=0)
    bound = 2.0 * np.abs(det) / np.maximum(frob2, 1e-300)
    low = bound < _SVD_BELOW * MIN_SINGULAR_VALUE
    if low.any():
        bound[low] = np.linalg.svd(np.transpose(J, (2, 0, 1))[low], compute_uv=False)[:, -1]
    return bound


def require_task(kin, dim: int, where: str = '') -> None:
    """Refuse a task dimension the chain cannot follow (3 joints: position, 6: pose)."""
    n = kin.dof
    if n == 7 or n > 6:
        raise TppError(ErrorKind.ROBOT_MODEL, f'{where}the chain has {n} joints: a redundant '
                       'arm (more than 6 joints) is not supported yet')
    if TASK_JOINTS[dim] != n:
        task = 'a position path (3 coordinates)' if dim == 3 else \
            'a pose path (position and orientation)'
        hint = (' (give poses with a 6-joint chain, or choose the chain with tip_link)'
                if dim == 3 else " (a 3-joint arm places a point only: orientation 'ignore')")
        raise TppError(ErrorKind.ROBOT_MODEL, f'{where}following {task} needs '
                       f'{TASK_JOINTS[dim]} joints, the chain has {n}{hint}')


class DHKinematics:
    """Today's 3-joint DH code for position paths (the paper's hot path)."""

    kind = 'dh'

    def __init__(self, robot):
        self.robot = robot
        self.dof = robot.dof
        self.joint_names = tuple(robot.joint_names)
        self.revolute = robot.revolute
        self.position_min = robot.position_min
        self.position_max = robot.position_max
        self.forget()

    def forget(self):
        """Drop what is kept of the last task (a benchmark's new request starts so)."""
        self._inverse_of = None   # (J, J^-1) of the last singular values

    def task_dims(self):
        """Task dimensions this kinematics can follow."""
        return (3,)

    def branch_names(self, dim: int = 3) -> list:
        """IK branch names (PUMA closed form) or ['numeric']."""
        return list(PUMA_BRANCHES) if self.robot.ik_solver == 'puma3r' else ['numeric']

    def frames(self, q):
        """Forward kinematics (ChainFrames) of q (N, n)."""
        return chain_frames(self.robot, q)

    def tool_pose(self, q):
        """End point (N, 3) and last DH frame rotation (N, 3, 3)."""
        fr = chain_frames(self.robot, q)
        return fr.p.T, np.transpose(fr.R[:, :, -1], (2, 0, 1))

    def tool_position(self, fr):
        """End point (N, 3) of the frames."""
        return fr.p.T

    def task_jacobian(self, fr, dim: int = 3):
        """End-point Jacobian (3, 3, N)."""
        return end_point_jacobian(self.robot, fr)

    def task_bias(self, fr, dq, dim: int = 3, jacobian=None):
        """J-dot q-dot of the end point (3, N) for dq (n, N); ``jacobian``: J on fr, if known."""
        return end_point_bias(self.robot, fr, dq, jacobian)

    def inverse(self, J):
        """Return the batched inverse of J (3, 3, N).

        The inverse that :meth:`smallest_singular_value` just formed for the same
        Jacobians, if it did.
        """
        known, self._inverse_of = self._inverse_of, None
        if known is not None and _same_array(J, known[0]):
            return known[1]
        return inverse3(J)[0]

    def apply(self, inv, v):
        """Return inv @ v for v (3, N)."""
        return matvec3(inv, v)

    def smallest_singular_value(self, J):
        """Smallest singular value (N,) of the task Jacobians.

        Its bound needs det J, which the adjugate inverse forms on the way: the inverse is
        kept for :meth:`inverse` (q' and q'' need it next).
        """
        inv, det = inverse3(J)
        self._inverse_of = (J, inv)
        return smallest_singular_value3(J, det)

    def reduced_dynamics(self, q, dq, ddq, fr=None):
        """m, b, g of Eq. 21, each (N, n)."""
        return reduced_dynamics(self.robot, q, dq, ddq, fr=fr)

    def inverse_dynamics(self, fr, qd, qdd):
        """Joint torques (N, n) of the states (q of fr, qd, qdd (N, n))."""
        return inverse_dynamics3(self.robot, fr, qd, qdd)

    def candidates(self, task, s, branch='auto', q_start=None):
        """[(name, q (N, n))] per branch to try, in order of preference."""
        robot, p = self.robot, task.p
        if robot.ik_solver == 'puma3r':
            if branch != 'auto' and branch not in PUMA_BRANCHES:
                raise TppError(ErrorKind.INVALID_INPUT, f'unknown IK branch {branch!r}; '
                               f'choose auto or one of {list(PUMA_BRANCHES)}')
            geometry = Puma3rGeometry(robot, p)
            unreachable = ~geometry.reachable
            if unreachable.any():
                k = int(np.argmax(unreachable))
                raise TppError(ErrorKind.UNREACHABLE, f'path point {p[k].round(4).tolist()} '
                               'is outside the workspace of the arm', s=s[k])
            if branch != 'auto':
                return [(branch, geometry.branch(branch).q)]
            # All branches in one pass; the shortest joint-space travel first, decided on a
            # subsample of the grid (each branch's travel(), to the bit). Travels equal to
            # 1e-9 rad (mirror branches) keep the order of PUMA_BRANCHES, so that rounding
            # in the path cannot swap them.
            names = list(PUMA_BRANCHES)
            q = geometry.branches(names)
            lengths = travels(q[:, coarse_nodes(len(p))])
            order = sorted(range(len(names)), key=lambda k: round(float(lengths[k]), 9))
            return [(names[k], q[k]) for k in order]
        if branch not in ('auto', 'numeric'):
            raise TppError(ErrorKind.INVALID_INPUT, f'unknown IK branch {branch!r}; choose '
                           'auto or numeric')
        seed = 0.5 * (np.clip(robot.position_min, -np.pi, np.pi)
                      + np.clip(robot.position_max, -np.pi, np.pi))
        if q_start is not None:
            seed = np.asarray(q_start, dtype=float)
        return [('numeric', _numeric_path_ik(robot, p, seed, s))]

    def fit_branch(self, s, q):
        """Unwrap along s, check continuity, shift by 2 pi into the limits: (q, problem)."""
        return fit_branch(self, s, q, 'every IK branch')

    def fit_branches(self, s, qs):
        """:meth:`fit_branch` for branches qs (B, N, n) at once: [(q, problem)]."""
        return fit_branches(self, s, qs, 'every IK branch')

    def ik(self, name, task, q_near):
        """Return the branch ``name`` at the task samples, nearest (mod 2 pi) to q_near (N, n)."""
        if name in PUMA_BRANCHES:
            q = Puma3rGeometry(self.robot, task.p).branch(name).q
            return q + 2.0 * np.pi * np.round((q_near - q) / (2.0 * np.pi))
        return numeric_ik(self.robot, task.p, q_near).q


def _numeric_path_ik(robot, p, seed, s):
    """Continuation along the path: sequential on a coarse subset, then batched refinement."""
    N = len(p)
    coarse = coarse_nodes(N)
    q = seed
    q_coarse = []
    for k in coarse:
        sol = numeric_ik(robot, p[k:k + 1], q)
        if not sol.reachable[0]:
            raise TppError(ErrorKind.UNREACHABLE,
                           f'no IK solution for point {p[k].round(4).tolist()}', s=s[k])
        q = sol.q[0]
        q_coarse.append(q)
    q_coarse = np.array(q_coarse)
    guess = np.stack([np.interp(np.arange(N), coarse, q_coarse[:, j])
                      for j in range(robot.dof)], axis=1)
    sol = numeric_ik(robot, p, guess)
    if not sol.reachable.all():
        k = int(np.argmin(sol.reachable))
        raise TppError(ErrorKind.UNREACHABLE,
                       f'no IK solution for point {p[k].round(4).tolist()}', s=s[k])
    return sol.q


def fit_branch(kin, s, q, which='this IK branch'):
    """Unwrap a branch along s, check continuity, shift by 2 pi to fit the limits.

    Returns (q, problem): problem is None, or the TppError of the first discontinuity (a
    singularity crossed) or of the first joint that leaves its limits on every shift.
    """
    return fit_branches(kin, s, np.asarray(q, dtype=float)[None], which)[0]


def fit_branches(kin, s, qs, which='this IK branch') -> list:
    """:func:`fit_branch` for B branches at once, qs (B, N, n): [(q, problem)] per branch.

    Each branch on its own along the leading axis (one branch's q and refusal do not depend
    on the others'): the steps between nodes unwrapped (revolute joints), a step far above
    the branch's typical one refused as a discontinuity, then each revolute joint shifted by
    whole turns into its limits where it fits.
    """
    qs = np.asarray(qs, dtype=float)
    # Joint-major (B, n, N) copies: every step below runs along contiguous nodes (the same
    # numbers as along the middle axis of (B, N, n), several times faster).
    qt = np.ascontiguousarray(np.swapaxes(qs, 1, 2))
    rev = kin.revolute
    step = np.diff(qt, axis=2)
    if rev.all():
        step = wrap(step)                # no gather and scatter of the revolute joints
    else:
        step[:, rev] = wrap(step[:, rev])
    q = np.empty_like(qt)
    q[:, :, 0] = qt[:, :, 0] + 0.0                        # -0.0 as +0.0, as q_0 + 0 has it
    np.add(qt[:, :, :1], np.cumsum(step, axis=2), out=q[:, :, 1:])
    jump = np.zeros(q.shape[:1] + (0, 0), dtype=bool)
    if len(s) > 2:
        step = np.abs(np.diff(q, axis=2))
        # No step above JUMP_MIN: none is a jump, whatever the typical steps (the median,
        # the costly part, is not needed).
        if not step.max() <= JUMP_MIN:                                  # NaN: the full test
            typical = _median_last(step) + 1e-9
            jump = step > np.maximum(JUMP_FACTOR * typical, JUMP_MIN)  # (B, n, N-1)
    lo, hi = kin.position_min, kin.position_max
    wraps = rev & np.isfinite(lo) & np.isfinite(hi)
    with np.errstate(invalid='ignore'):
        k_lo = np.ceil((lo - q.min(axis=2)) / (2.0 * np.pi) - _LIMIT_SLACK)
        k_hi = np.floor((hi - q.max(axis=2)) / (2.0 * np.pi) + _LIMIT_SLACK)
    fits = k_lo <= k_hi
    turns = np.where(fits & (k_lo >= 0), k_lo, np.where(fits & (k_hi <= 0), k_hi, 0.0))
    q += np.where(wraps, 2.0 * np.pi * turns, 0.0)[:, :, None]
    bad = (q < (lo - _LIMIT_SLACK)[:, None]) | (q > (hi + _LIMIT_SLACK)[:, None])
    q = np.ascontiguousarray(np.swapaxes(q, 1, 2))                       # (B, N, n)
    jumps = jump.any(axis=(1, 2)).tolist()
    leaves = bad.any(axis=(1, 2)).tolist()
    out = []
    for b in range(len(q)):
        if jumps[b]:
            k = int(np.argmax(jump[b].any(axis=0)))          # the first step, then joint
            j = int(np.argmax(jump[b][:, k]))
            out.append((q[b], TppError(ErrorKind.SINGULAR, 'the IK branch is discontinuous '
                                       '(the path crosses a singularity)', s=s[k + 1],
                                       joint=kin.joint_names[j], joint_index=j)))
        elif leaves[b]:
            j = int(np.argmax(bad[b].any(axis=1)))
            k = int(np.argmax(bad[b][j]))
            unit, scale = ('deg', np.degrees) if kin.revolute[j] else ('m', float)
            out.append((q[b], TppError(ErrorKind.JOINT_LIMIT, f'joint leaves its limits '
                                       f'[{scale(lo[j]):.1f}, {scale(hi[j]):.1f}] {unit} on '
                                       f'{which} (here {scale(q[b, k, j]):.1f} {unit})',
                                       s=s[k], joint=kin.joint_names[j], joint_index=j)))
        else:
            out.append((q[b], None))
    return out


def _median_last(x: np.ndarray) -> np.ndarray:
    """Return ``np.median(x, axis=-1, keepdims=True)`` to the bit, by one partition.

    np.median's own checks and copies cost more than the partition on a few thousand
    values; a NaN anywhere makes that median NaN, as np.median has it.
    """
    count = x.shape[-1]
    middle = np.partition(x, [(count - 1) // 2, count // 2], axis=-1)
    low, high = middle[..., (count - 1) // 2], middle[..., count // 2]
    median = low if count % 2 else (low + high) / 2.0
    return np.where(np.isnan(x).any(axis=-1), np.nan, median)[..., None]


class SerialKinematics:
    """The generic serial chain (URDF, or a DH model through chain_from_robot_model)."""

    kind = 'serial'

    def __init__(self, chain):
        self.chain = chain
        self.dof = chain.dof
        self.joint_names = tuple(chain.joint_names)
        self.revolute = chain.revolute
        self.position_min = chain.position_min
        self.position_max = chain.position_max
        self.forget()

    def forget(self):
        """Drop what is kept of the last task (a benchmark's new request starts so)."""
        self._last_task = None    # _KeptBranches of the last task
        self._frames_of = None    # (q, its CheckedFrames or None) of the last closed form
        self._inverse_of = None   # (J, J^-1) of the last 6x6 singular values
        self._velocity_of = None  # (p, z, q_dot, VelocityTerms) of the last task bias

    def task_dims(self):
        """Task dimensions this chain can follow: (3,) for 3 joints, (6,) for 6."""
        return tuple(d for d, n in TASK_JOINTS.items() if n == self.dof)

    def branch_names(self, dim: int | None = None) -> list:
        """Closed-form branch names (UR, spherical wrist) or the numeric seeds' names."""
        dim = dim or (6 if self.dof == 6 else 3)
        if dim == 6 and self.dof == 6:
            names = pose_ik.branch_names(self.chain)
            if names:
                return list(names)
            return [f'seed_{i}' for i in range(len(pose_ik.seeds(self.chain)))]
        return ['numeric']

    def frames(self, q):
        """Forward kinematics (SerialFrames) of q (N, n).

        A q that the closed form just returned (:meth:`fit_branch`, :meth:`ik`) has its frames
        from the closed form's check already.
        """
        known, self._frames_of = self._frames_of, None
        if known is not None and known[0] is q and known[1] is not None:
            return known[1].branch()
        return serial_frames(self.chain, q)

    def checked_frames(self, q):
        """Return the :class:`CheckedFrames` of a q the closed form just returned, or None.

        Unlike :meth:`frames` it leaves the record in place: the ranking takes the frames of
        all branches checked together as one record (``branch_ranking.build_branches``).
        """
        known = self._frames_of
        return known[1] if known is not None and known[0] is q else None

    def tool_pose(self, q):
        """Tool position (N, 3) and rotation (N, 3, 3)."""
        return pose_ik.tool_pose(self.chain, q)

    def tool_position(self, fr):
        """Tool position (N, 3) of the frames."""
        return fr.tool_p.T

    def task_jacobian(self, fr, dim: int):
        """Tool Jacobian rows (dim, n, N): linear 0-2, angular 3-5."""
        J = tool_jacobian(self.chain, fr)
        return J if dim == 6 else J[:3]

    def task_bias(self, fr, dq, dim: int, jacobian=None):
        """J-dot q-dot (dim, N) of the tool for dq (n, N) (the recursion needs no ``jacobian``).

        Its velocity terms are kept for :meth:`reduced_dynamics`: q' of Eq. 20 is the rate
        of the bias in q'' and of the reduced dynamics' sets m and b on the same frames.
        """
        terms = velocity_terms(fr, dq) if self.chain.revolute.all() else None
        self._velocity_of = None if terms is None else (fr.p, fr.z, dq.copy(), terms)
        bias = tool_bias(self.chain, fr, dq, terms)
        return bias if dim == 6 else bias[:3]

    def inverse(self, J):
        """Return J^-1 of J (d, d, N) for :meth:`apply`: (3, 3, N) for d = 3, (N, 6, 6) for 6.

        For d = 6 the inverse that :meth:`smallest_singular_value` just formed for the same
        Jacobians, if it did.
        """
        if J.shape[0] == 3:
            return inverse3(J)[0]
        known, self._inverse_of = self._inverse_of, None
        if known is not None and _same_array(J, known[0]):
            return known[1]
        return pose_ik.inverse6(J)

    def apply(self, inv, v):
        """Return J^-1 v for v (d, N), ``inv`` from :meth:`inverse`."""
        if v.shape[0] == 3:
            return matvec3(inv, v)
        return np.einsum('nij,jn->in', inv, v)

    def smallest_singular_value(self, J):
        """Smallest singular value (N,) of the task Jacobians, exact below the threshold.

        For d = 6 from the inverse, kept for :meth:`inverse` (q' and q'' need it next):
        ``sigma_min = 1 / |J^-1|_2 >= 1 / |J^-1|_F``, a bound that decides alone above 10
        MIN_POSE_SINGULAR_VALUE; below it the SVD is taken (as in
        ``pose_ik.smallest_singular_values``, whose bound needs a determinant, one LU more).
        """
        if J.shape[0] == 3:
            return smallest_singular_value3(J)
        try:
            inv = pose_ik.inverse6(J)
        except np.linalg.LinAlgError:                  # exactly singular somewhere
            return pose_ik.smallest_singular_values(J)
        with np.errstate(over='ignore', invalid='ignore'):
            bound = 1.0 / np.sqrt((inv * inv).sum(axis=(1, 2)))
        low = ~(bound >= 10.0 * pose_ik.MIN_POSE_SINGULAR_VALUE)      # NaN too
        if low.any():
            bound[low] = np.linalg.svd(np.transpose(J[..., low], (2, 0, 1)),
                                       compute_uv=False)[:, -1]
        self._inverse_of = (J, inv)
        return bound

    def reduced_dynamics(self, q, dq, ddq, fr=None):
        """m, b, g of Eq. 21, each (N, n).

        The velocity terms of the last :meth:`task_bias` are reused where it had the same
        frames (joint origins and axes) and rates dq: the ranking's and the plan's q', q''.
        Frames are compared by their memory first (the same record: frames are not changed
        in place), then by their numbers.
        """
        known, self._velocity_of = self._velocity_of, None
        terms = None
        if fr is not None and known is not None and known[0].shape == fr.p.shape \
                and np.array_equal(known[2], np.asarray(dq).T) \
                and all(_same_array(a, b) or np.array_equal(a, b)
                        for a, b in ((known[0], fr.p), (known[1], fr.z))):
            terms = known[3]
        return serial_reduced_dynamics(self.chain, q, dq, ddq, fr=fr, terms=terms)

    def inverse_dynamics(self, fr, qd, qdd):
        """Joint torques (N, n) of the states (q of fr, qd, qdd (N, n)), friction excluded."""
        base = _base_acc(self.chain, True, qd.shape[0])
        return serial_newton_euler(self.chain, fr, qd.T[:, None], qdd.T[:, None],
                                   base)[:, 0].T

    def candidates(self, task, s, branch='auto', q_start=None):
        """[(name, q (N, n))] per IK branch to try along the nodes s."""
        chain = self.chain
        if task.dim == 3:
            if branch not in ('auto', 'numeric'):
                raise TppError(ErrorKind.INVALID_INPUT, f'unknown IK branch {branch!r}; '
                               'choose auto or numeric')
            if q_start is not None:
                q0 = np.asarray(q_start, dtype=float)
                return [('numeric', _position_path_ik(chain, task.p, q0, s))]
            return _seeded(chain, task, s)
        names = self.branch_names(6)
        if branch != 'auto' and branch not in names and branch != 'numeric':
            raise TppError(ErrorKind.INVALID_INPUT, f'unknown IK branch {branch!r}; choose '
                           f'auto or one of {names}')
        if q_start is None and pose_ik.closed_form_kind(chain) is not None:
            return self._closed_form_candidates(task, s, names if branch == 'auto'
                                                else [branch])
        found = pose_ik.pose_branches(chain, task.p, task.R, s, q_start=q_start)
        if branch != 'auto':
            found = [b for b in found if b.name == branch]
            if not found:
                raise TppError(ErrorKind.UNREACHABLE, f'IK branch {branch} has no solution '
                               'along the whole path', s=float(s[0]))
        if len(found) > 1:
            every = coarse_nodes(len(s))
            found = sorted(found, key=lambda b: travel(b.q[every]))
        return [(b.name, b.q) for b in found]

    def _closed_form_candidates(self, task, s, names):
        """Closed-form branches, shortest travel first (ordered on a coarse subsample).

        Only branches with a solution at every coarse node are kept; each branch's full
        solution is computed when it is tried (a generator), like the DH branches. One
        branch, or a few nodes, are solved on every node at once (the coarse subsample is
        then a part of it).
        """
        chain = self.chain
        every = coarse_nodes(len(s))
        kept = None
        if len(names) == 1 or len(s) <= ALL_BRANCHES_BELOW:
            kept = self._kept(task, names)
            solved = kept.unpolished
            q = np.stack([solved[name].q for name in names])[:, every]
            valid = np.stack([solved[name].valid for name in names])[:, every]
        else:
            coarse = pose_ik.closed_form_unpolished(chain, task.p[every], task.R[every],
                                                    names)
            q = np.stack([coarse[name].q for name in names])
            valid = np.stack([coarse[name].valid for name in names])
        complete = valid.all(axis=1)
        keep = [name for name, whole in zip(names, complete.tolist()) if whole]
        if not keep:
            # The branch whose first miss comes last (the first such in names).
            first_miss = np.argmin(valid, axis=1)
            k = every[int(first_miss[np.argmax(first_miss)])]
            raise TppError(ErrorKind.UNREACHABLE, 'no IK branch of the arm reaches the pose '
                           f'at {task.p[k].round(4).tolist()}', s=float(s[k]))
        if len(keep) > 1:
            # Shortest travel first (a stable sort, as list.sort: ties keep the order of
            # names).
            lengths = travels(q[complete])
            keep = [keep[k] for k in np.argsort(lengths, kind='stable')]
        return self._solve_branches(task, s, keep, kept)

    def _kept(self, task, names) -> '_KeptBranches':
        """Return the closed-form solutions of the last task, with those of ``names`` solved.

        The ranking of ``auto`` builds every branch on the same nodes one after the other:
        the last task's solutions are kept, and on at most ALL_BRANCHES_BELOW nodes the
        second branch asked for brings all the others with it (solved, and checked by
        :meth:`_KeptBranches.checked`, at once: there the cost is mostly per call, not per
        node).
        """
        kept = self._last_task
        if not (kept is not None and np.array_equal(kept.p, task.p)
                and np.array_equal(kept.R, task.R)):
            kept = _KeptBranches(self.chain, task.p, task.R)
        solved = kept.unpolished
        missing = [name for name in names if name not in solved]
        if missing:
            if kept.all_at_once and solved:          # a second branch: the rest with it
                missing = [name for name in self.branch_names(6) if name not in solved]
            solved.update(pose_ik.closed_form_unpolished(self.chain, task.p, task.R, missing))
        self._last_task = kept
        return kept

    def _solve_branches(self, task, s, names, kept=None):
        if kept is not None and kept.all_at_once:
            # One forward kinematics pass, in the order of the branch names: the ranking
            # stacks the branches in that order (branch_ranking.build_branches), and the
            # pass's frames are then the stacked frames.
            kept.check([name for name in self.branch_names(6) if name in names])
        for name in names:
            self._frames_of = None
            if kept is None:
                sol, frames = _checked_closed_form(self.chain, task.p, task.R, name)
            else:
                sol, frames = kept.checked(name)
            if not sol.valid.all():
                k = int(np.argmin(sol.valid))
                yield name, _Unreachable(TppError(
                    ErrorKind.UNREACHABLE, f'branch {name} has no solution for the pose at '
                    f'{task.p[k].round(4).tolist()}', s=float(s[k])))
                continue
            self._frames_of = (sol.q, frames)
            yield name, sol.q

    def fit_branches(self, s, qs):
        """:meth:`fit_branch` for branches qs (B, N, n) at once (arrays): [(q, problem)]."""
        self._frames_of = None
        return fit_branches(self, s, qs)

    def fit_branch(self, s, q):
        """Unwrap along s, check continuity, shift by 2 pi into the limits: (q, problem)."""
        if isinstance(q, _Unreachable):
            return None, q.problem
        fitted, problem = fit_branch(self, s, q)
        known = self._frames_of
        # Whole turns apart, the fitted branch has the frames of the closed form's q.
        self._frames_of = (fitted, known[1]) if known is not None and known[0] is q else None
        return fitted, problem

    def ik(self, name, task, q_near):
        """Return the branch ``name`` at the task samples, nearest (mod 2 pi) to q_near (N, n)."""
        chain = self.chain
        if task.dim == 3:
            return pose_ik.position_ik(chain, task.p, q_near).q
        if name in pose_ik.branch_names(chain):
            sol, frames = _checked_closed_form(chain, task.p, task.R, name)
            q = sol.q + 2.0 * np.pi * np.round((q_near - sol.q) / (2.0 * np.pi))
            if sol.valid.all():
                self._frames_of = (q, frames)           # whole turns from sol.q
                return q
            bad = ~sol.valid
            q[bad] = pose_ik.pose_ik(chain, task.p[bad], task.R[bad], q_near[bad]).q
            return q
        return pose_ik.pose_ik(chain, task.p, task.R, q_near, max_step=0.05).q


#: On at most this many nodes the closed-form branches after the first are solved and
#: checked at once (see ``SerialKinematics._kept``): 8 branches there cost about twice one.
ALL_BRANCHES_BELOW = 256


class _KeptBranches:
    """Closed-form branches of one task (p (N, 3), R (N, 3, 3)): unpolished and checked."""

    def __init__(self, chain, p, R):
        self.chain, self.p, self.R = chain, p, R
        self.all_at_once = len(p) <= ALL_BRANCHES_BELOW
        self.unpolished = {}       # name -> BranchSolution
        self._checked = {}         # name -> (BranchSolution, SerialFrames or None)

    def check(self, names):
        """Check the solved branches ``names`` not checked yet, all in one pass."""
        names = [name for name in names if name not in self._checked]
        if names:
            self._checked.update(_checked_closed_forms(
                self.chain, self.p, self.R, {name: self.unpolished[name] for name in names}))

    def checked(self, name):
        """Return the branch, checked as :func:`closed_form` checks, and its CheckedFrames."""
        self.check([name])
        return self._checked[name]


def closed_form(chain, p, R, name, unpolished=None):
    """One closed-form branch at the poses, checked (and polished only where needed).

    As ``pose_ik.closed_form_branches(..., polish=2)``, cheaper: the closed form is exact to
    rounding for an exact UR / spherical-wrist geometry, so one forward kinematics pass checks
    it against the tolerances of pose_ik and only the points that miss them get the numeric
    polish. ``unpolished``: the branch's closed form at the poses, if already solved.
    """
    return _checked_closed_form(chain, p, R, name, unpolished)[0]


def _checked_closed_form(chain, p, R, name, unpolished=None):
    """Return one branch checked as by closed_form and the CheckedFrames of its q (or None)."""
    if unpolished is None:
        unpolished = pose_ik.closed_form_unpolished(chain, p, R, (name,))[name]
    return _checked_closed_forms(chain, p, R, {name: unpolished})[name]


@dataclass(frozen=True)
class CheckedFrames:
    """The frames of a closed-form branch, as its check computed them.

    ``together`` (SerialFrames) holds the configurations of every branch checked in the same
    pass, laid end to end; ``part`` (a slice) is this branch's.
    """

    together: object
    part: slice

    def branch(self):
        """Return this branch's frames (SerialFrames), contiguous."""
        if self.part == slice(0, _node_count(self.together)):
            return self.together
        return _frames_part(self.together, self.part)


def _node_count(frames) -> int:
    return frames.tool_p.shape[-1]


def _checked_closed_forms(chain, p, R, solutions):
    """Check unpolished ``solutions`` at once: {name: (BranchSolution, CheckedFrames or None)}.

    The check's forward kinematics is the full frames pass, so that the joint path can use
    it for the branch (q moved by whole turns has the same frames); a branch polished
    anywhere has none.
    """
    names, N = list(solutions), len(p)
    q_all = np.concatenate([solutions[name].q for name in names]) if len(names) > 1 else \
        solutions[names[0]].q
    frames_all = serial_frames(chain, q_all)
    p_all, R_all = (np.concatenate([p] * len(names)), np.concatenate([R] * len(names))) \
        if len(names) > 1 else (p, R)
    agree = pose_ik.poses_agree(frames_all.tool_p, frames_all.tool_R, p_all, R_all)
    # The nodes of each branch that the closed form solved and its pose check refutes.
    missed = np.stack([solutions[name].valid for name in names]) & ~agree.reshape(len(names), N)
    out = {}
    for i, (name, any_missed) in enumerate(zip(names, missed.any(axis=1).tolist())):
        sol = solutions[name]
        part = slice(i * N, (i + 1) * N)
        if not any_missed:
            out[name] = (sol, CheckedFrames(frames_all, part))
            continue
        miss = missed[i]
        fix = pose_ik.pose_ik(chain, p[miss], R[miss], sol.q[miss], iterations=2,
                              max_step=0.05)
        q, valid = sol.q.copy(), sol.valid.copy()
        q[miss] = wrap(fix.q)
        valid[miss] = fix.converged
        out[name] = (pose_ik.BranchSolution(q=q, valid=valid, margin=sol.margin), None)
    return out


def _same_array(a, b) -> bool:
    """Whether a and b are the same numbers in memory (b kept alive: not a reused address)."""
    return a is b or (a.shape == b.shape and a.strides == b.strides
                      and a.__array_interface__['data'][0] == b.__array_interface__['data'][0])


def _frames_part(frames, part):
    """Return the frames (SerialFrames) of the configurations ``part`` (a slice)."""
    return type(frames)(**{name: (value if name == 'moments' else
                                  np.ascontiguousarray(value[..., part]))
                           for name, value in vars(frames).items()})


def _position_seeds(chain):
    """Mid-range, then the 8 combinations of +-half the half range on the 3 joints."""
    lo = np.clip(chain.position_min, -np.pi, np.pi)
    hi = np.clip(chain.position_max, -np.pi, np.pi)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    signs = np.array(np.meshgrid(*[[-0.5, 0.5]] * chain.dof, indexing='ij')).reshape(
        chain.dof, -1).T
    return np.vstack([mid, mid + signs * half])


def _seeded(chain, task, s):
    """Numeric continuations from each seed (one per distinct start), solved when tried."""
    starts = []
    problem = None
    for seed in _position_seeds(chain):
        first = pose_ik.position_ik(chain, task.p[:1], seed[None])
        if not first.converged[0]:
            continue
        if any(np.abs(wrap(first.q[0] - q)).max() < 1e-6 for q in starts):
            continue
        starts.append(first.q[0])
        try:
            yield 'numeric', _position_path_ik(chain, task.p, first.q[0], s)
        except TppError as exc:
            problem = exc
            yield 'numeric', _Unreachable(exc)
    if not starts:
        yield 'numeric', _Unreachable(problem or TppError(
            ErrorKind.UNREACHABLE, f'no IK solution for point {task.p[0].round(4).tolist()}',
            s=float(s[0])))


class _Unreachable:
    """A candidate branch without a solution somewhere (its problem, for fit_branch)."""

    def __init__(self, problem):
        self.problem = problem


def _position_path_ik(chain, p, seed, s):
    """Numeric position IK continued along the nodes (3-joint chains)."""
    N = len(p)
    coarse = coarse_nodes(N)
    q = np.asarray(seed, dtype=float)
    q_coarse = []
    for k in coarse:
        sol = pose_ik.position_ik(chain, p[k:k + 1], q[None])
        if not sol.converged[0]:
            raise TppError(ErrorKind.UNREACHABLE,
                           f'no IK solution for point {p[k].round(4).tolist()}', s=s[k])
        q = sol.q[0]
        q_coarse.append(q)
    q_coarse = np.array(q_coarse)
    guess = np.stack([np.interp(np.arange(N), coarse, q_coarse[:, j])
                      for j in range(chain.dof)], axis=1)
    sol = pose_ik.position_ik(chain, p, guess, max_step=0.05)
    if not sol.converged.all():
        k = int(np.argmin(sol.converged))
        raise TppError(ErrorKind.UNREACHABLE,
                       f'no IK solution for point {p[k].round(4).tolist()}', s=s[k])
    return sol.q
