"""The path in joint space: q(s), q'(s), q''(s) from inverse kinematics (Eq. 20).

One IK branch is chosen for the whole path, it must stay continuous, away from singularities
and inside the joint limits. q' and q'' are exact, not finite differences of the IK, for a
task path of dimension d = 3 (tool position) or 6 (position and orientation):
``q' = J^-1 x_s`` and ``q'' = J^-1 (x_ss - J'(q, q') q')`` with J the d x n task Jacobian.
Everything robot-specific comes from the robot's kinematics object (``robot.kinematics``,
:mod:`tpp_ros.robot.robot_kinematics`): a DH model and a URDF chain go through the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from tpp_ros.chunks import even_slices
from tpp_ros.errors import ErrorKind, TppError
from tpp_ros.path import Path
from tpp_ros.planning.grid import Refinement
from tpp_ros.robot import pose_ik
from tpp_ros.robot.model import RobotModel
from tpp_ros.robot.robot_kinematics import MIN_SINGULAR_VALUE, require_task, \
    smallest_singular_value3

__all__ = ['branch_names', 'JointPath', 'JointSamples', 'MIN_SINGULAR_VALUE',
           'smallest_singular_value', 'task_of', 'TaskSamples']

#: Samples of the cell around each local minimum of the singular value, searched for a dip
#: between the nodes (the minimum falls like |s - s*|: 33 samples catch it to 1/32 of a cell).
_DIP_SAMPLES = 33


class TaskSamples(NamedTuple):
    """A task path at N positions s: p (N, 3), R (N, 3, 3) or None, x_s and x_ss (N, d)."""

    p: np.ndarray
    R: np.ndarray | None
    x_s: np.ndarray
    x_ss: np.ndarray

    @property
    def dim(self) -> int:
        """Task dimension d: 3 (position) or 6 (pose)."""
        return self.x_s.shape[1]


def task_dim(path) -> int:
    """3 for a position path (:class:`tpp_ros.path.Path`), 6 for a pose path."""
    return 3 if isinstance(path, Path) else 6


def task_of(path, s, piece=None) -> TaskSamples:
    """Evaluate a Path (d = 3) or a PosePath (d = 6) as TaskSamples."""
    if isinstance(path, Path):
        p, p_s, p_ss = path.evaluate(s, piece)
        return TaskSamples(p, None, p_s, p_ss)
    ev = path.evaluate(s, piece)
    return TaskSamples(ev.p, ev.rotation, ev.x_s, ev.x_ss)


def branch_names(robot: RobotModel, path=None) -> list:
    """Return the IK branch names of the robot (for the task dimension of ``path``, if given)."""
    kin = robot.kinematics
    return kin.branch_names(task_dim(path) if path is not None else None)


@dataclass(frozen=True)
class JointSamples:
    """Task and joint-space path data at the positions ``s`` (arrays of N rows).

    ``p_s``, ``p_ss`` are the position rows of ``x_s``, ``x_ss`` (all of them for d = 3);
    ``R`` the tool orientation (N, 3, 3) of a pose path (None for a position path);
    ``chain`` the frames of every configuration, in the kinematics' own layout.
    """

    s: np.ndarray
    p: np.ndarray
    p_s: np.ndarray
    p_ss: np.ndarray
    q: np.ndarray
    dq: np.ndarray      # q' = dq/ds
    ddq: np.ndarray     # q'' = d^2q/ds^2
    chain: object       # the frames of every configuration (component-first layout)
    x_s: np.ndarray | None = None
    x_ss: np.ndarray | None = None
    R: np.ndarray | None = None
    #: (pass, k) when these are branch k of a ``branch_ranking.build_branches`` pass, whose
    #: arrays hold every branch laid end to end (``stacked_samples`` takes them back whole).
    stacked: tuple | None = field(default=None, repr=False, compare=False)

    def merged(self, extra: 'JointSamples', index: Refinement) -> 'JointSamples':
        """Merge these samples (a grid's old nodes) with ``extra`` (the inserted nodes).

        The result is in the refined grid's order (see
        :meth:`tpp_ros.planning.grid.Grid.refine`).
        """
        frames = type(self.chain)(**{
            name: (getattr(self.chain, name) if name in _UNBATCHED else
                   index.merge(getattr(self.chain, name), getattr(extra.chain, name), axis=-1))
            for name in self.chain.__dataclass_fields__})

        def merge(a, b):
            return None if a is None else index.merge(a, b)

        return JointSamples(s=index.merge(self.s, extra.s), p=index.merge(self.p, extra.p),
                            p_s=index.merge(self.p_s, extra.p_s),
                            p_ss=index.merge(self.p_ss, extra.p_ss),
                            q=index.merge(self.q, extra.q), dq=index.merge(self.dq, extra.dq),
                            ddq=index.merge(self.ddq, extra.ddq), chain=frames,
                            x_s=merge(self.x_s, extra.x_s), x_ss=merge(self.x_ss, extra.x_ss),
                            R=merge(self.R, extra.R))


#: Fields of a frames record without the batch axis (the SerialFrames principal moments).
_UNBATCHED = frozenset({'moments'})
#: Nodes per pass of the pointwise kinematics (Jacobians, their inverses, J' q'), so that
#: the temporaries of a pass stay near the CPU (as tpp_ros.robot.chain.FRAMES_CHUNK).
CHUNK = 16384


def _chunks(count: int):
    """Return slices of at most CHUNK of ``count`` nodes, in order (one for none)."""
    return even_slices(count, CHUNK)


def _node_count(fr) -> int:
    """Return the number of configurations of a frames record (its batch axis is last)."""
    name = next(n for n in fr.__dataclass_fields__ if n not in _UNBATCHED)
    return getattr(fr, name).shape[-1]


def frames_part(fr, part: slice):
    """Return the frames of the nodes ``part`` of a frames record (views, no copies).

    All of its nodes: the record itself.
    """
    if part.start == 0 and part.stop == _node_count(fr) and part.step is None:
        return fr
    return type(fr)(**{name: getattr(fr, name) if name in _UNBATCHED
                       else getattr(fr, name)[..., part] for name in fr.__dataclass_fields__})


def frames_joined(records):
    """Return one frames record of the configurations of ``records``, in order."""
    first = records[0]
    return type(first)(**{
        name: (getattr(first, name) if name in _UNBATCHED else
               np.concatenate([getattr(fr, name) for fr in records], axis=-1))
        for name in first.__dataclass_fields__})


class JointPath:
    """A task path mapped to joint space on one IK branch."""

    def __init__(self, robot: RobotModel, path, branch: str, s_ref: np.ndarray,
                 q_ref: np.ndarray):
        self.robot = robot
        self.path = path
        self.branch = branch
        self.kinematics = robot.kinematics
        self.dim = task_dim(path)
        self._s_ref = s_ref          # the grid and the branch on it (unwrapped, in the limits)
        self._q_ref = q_ref

    @classmethod
    def build(cls, robot: RobotModel, path, s: np.ndarray, branch: str = 'auto',
              piece=None, q_start=None):
        """Choose the branch on the grid ``s`` and return (JointPath, JointSamples on s).

        ``path`` is a :class:`tpp_ros.path.Path` (position, d = 3) or a
        :class:`tpp_ros.task_path.PosePath` (d = 6); ``piece`` is the path piece of each node
        (see :class:`tpp_ros.planning.grid.Grid`); ``q_start`` (n,), optional, the
        configuration the branch must start from (6-joint chains: the closed-form branch
        through it, else numeric continuation from it).
        """
        kin = robot.kinematics
        dim = task_dim(path)
        require_task(kin, dim, f'{robot.source}: ' if robot.source else '')
        task = task_of(path, s, piece)
        problems = []
        for name, q in kin.candidates(task, s, branch, q_start):
            q, problem = kin.fit_branch(s, q)
            if problem is None:
                jp = cls(robot, path, name, s, q)
                fr = kin.frames(q)
                J, sv = jp._jacobians(fr)
                problem = jp._singularity(s, piece, sv, J)
            if problem is not None:
                problems.append(problem)
                continue
            return jp, jp._derivatives(s, task, q, fr, J)
        raise _best_problem(problems)

    def _singularity(self, s, piece, sv, J):
        """Return a TppError if the path comes within MIN_SINGULAR_VALUE of a singularity.

        Between two nodes the smallest singular value can dip much lower than at either of
        them (it falls like |s - s*| towards a singular point), so the cells around every
        V-shaped local minimum are searched on a finer sampling. The joint named (pose
        paths) is the one moving most in the singular direction.
        """
        worst = int(np.argmin(sv))
        value, where = sv[worst], s[worst]
        dips = 1 + np.flatnonzero(_dips(sv))
        if value >= MIN_SINGULAR_VALUE and len(dips):
            fine = np.concatenate([np.linspace(s[k - 1], s[k + 1], _DIP_SAMPLES) for k in dips])
            pieces = None if piece is None else np.repeat(np.asarray(piece)[dips], _DIP_SAMPLES)
            js = self.evaluate(fine, pieces)
            kin = self.kinematics
            fine_sv = kin.smallest_singular_value(kin.task_jacobian(js.chain, self.dim))
            i = int(np.argmin(fine_sv))
            if fine_sv[i] < value:
                value, where = fine_sv[i], fine[i]
        if value < MIN_SINGULAR_VALUE:
            joint = None
            if self.dim == 6 or self.kinematics.kind != 'dh':
                k = int(np.argmin(np.abs(s - where)))
                _, _, vt = np.linalg.svd(J[:, :, k])
                joint = self.kinematics.joint_names[int(np.argmax(np.abs(vt[-1])))]
            return TppError(ErrorKind.SINGULAR, f'branch {self.branch} passes a kinematic '
                            f'singularity (smallest Jacobian singular value {value:.2e})',
                            s=where, joint=joint)
        return None

    def evaluate(self, s: np.ndarray, piece=None) -> JointSamples:
        """Return the joint path at any s on the same branch (used for time sampling)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        task = task_of(self.path, s, piece)
        q_near = np.stack([np.interp(s, self._s_ref, self._q_ref[:, j])
                           for j in range(self.robot.dof)], axis=1)
        kin = self.kinematics
        q = kin.ik(self.branch, task, q_near)
        fr = kin.frames(q)
        return self._derivatives(s, task, q, fr, kin.task_jacobian(fr, self.dim))

    def _jacobians(self, fr):
        """Task Jacobians (d, n, N) and their smallest singular values (N,), CHUNK at a time."""
        kin = self.kinematics
        parts = [kin.task_jacobian(frames_part(fr, part), self.dim)
                 for part in _chunks(_node_count(fr))]
        if len(parts) == 1:
            return parts[0], kin.smallest_singular_value(parts[0])
        return (np.concatenate(parts, axis=-1),
                np.concatenate([kin.smallest_singular_value(Jp) for Jp in parts]))

    def _derivatives(self, s, task, q, fr, J):
        """Return the samples with q' = J^-1 x_s and q'' = J^-1 (x_ss - J' q') (Eq. 20)."""
        dq, ddq = rates(self.kinematics, task.x_s.T, task.x_ss.T, fr, J, self.dim)
        return joint_samples(s, task, q, dq.T, ddq.T, fr)


def rates(kin, x_s, x_ss, fr, J, dim):
    """Return q' = J^-1 x_s and q'' = J^-1 (x_ss - J' q') (Eq. 20), each (n, N).

    ``x_s``, ``x_ss`` (d, N) the task path's derivatives at the configurations of the
    frames ``fr``, J their task Jacobians (d, n, N). CHUNK nodes at a time, so that the
    temporaries stay in the CPU cache.
    """
    count = x_s.shape[1]
    if count <= CHUNK:                   # one chunk: no parts to cut and fill
        inv = kin.inverse(J)
        dq = kin.apply(inv, x_s)
        return dq, kin.apply(inv, x_ss - kin.task_bias(fr, dq, dim, jacobian=J))
    dq = np.empty((J.shape[1], count))
    ddq = np.empty_like(dq)
    for part in _chunks(count):
        inv = kin.inverse(J[..., part])
        dq[:, part] = kin.apply(inv, x_s[:, part])
        bias = kin.task_bias(frames_part(fr, part), dq[:, part], dim, jacobian=J[..., part])
        ddq[:, part] = kin.apply(inv, x_ss[:, part] - bias)
    return dq, ddq


def joint_samples(s, task: TaskSamples, q, dq, ddq, fr, stacked=None) -> JointSamples:
    """Return the JointSamples of the task samples at s and the joint path q, q', q'' (N, n).

    ``stacked``: see :attr:`JointSamples.stacked`.
    """
    pose = task.dim == 6
    return JointSamples(s=s, p=task.p, p_s=task.x_s[:, :3] if pose else task.x_s,
                        p_ss=task.x_ss[:, :3] if pose else task.x_ss, q=q, dq=dq, ddq=ddq,
                        chain=fr, x_s=task.x_s if pose else None,
                        x_ss=task.x_ss if pose else None, R=task.R, stacked=stacked)


def _dips(sv: np.ndarray) -> np.ndarray:
    """Where the inner nodes of sv (..., N) are V-shaped local minima (..., N - 2), bool.

    A minimum within twice its larger step (plus MIN_SINGULAR_VALUE) of zero: sigma_min
    may fall below the threshold between its neighbours (``JointPath._singularity``).
    """
    left, mid, right = sv[..., :-2], sv[..., 1:-1], sv[..., 2:]
    return ((mid <= left) & (mid <= right)
            & (mid < 2.0 * np.maximum(left - mid, right - mid) + MIN_SINGULAR_VALUE))


def singularity_free(sv: np.ndarray) -> np.ndarray:
    """Whether each row of sv (B, N) is clear of singularities without a closer look, (B,).

    True where every value is at least MIN_SINGULAR_VALUE and there is no V-shaped dip:
    there ``JointPath._singularity`` finds no problem without further work (a NaN row is not
    clear: it gets the full check).
    """
    return (sv.min(axis=1) >= MIN_SINGULAR_VALUE) & ~_dips(sv).any(axis=1)


def smallest_singular_value(J: np.ndarray) -> np.ndarray:
    """Smallest singular value (N,) of end-point Jacobians (3, 3, N), (3, 1, 3, N) or (6, 6, N).

    sigma_min >= 2 |det J| / |J|_F^2 (3x3) is cheap; the SVD is only taken where that bound
    is below the acceptance threshold.
    """
    if J.ndim == 4:
        J = J[:, 0]
    if J.shape[0] == 6:
        return pose_ik.smallest_singular_values(J)
    return smallest_singular_value3(J)


def _end_jacobian(robot, fr):
    """End-point Jacobian (3, 1, n, N) of a 3-joint robot's frames (kept for the tests)."""
    return robot.kinematics.task_jacobian(fr, 3)[:, None]


def _best_problem(problems):
    """Of the branches' failures, report the one that got furthest along the path."""
    return max(problems, key=lambda e: -1.0 if e.s is None else e.s)
