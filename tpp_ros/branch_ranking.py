"""Rank IK branches by their cycle time on a coarse grid, all in one phase-plane problem.

``auto`` (see :func:`tpp_ros.planner.plan_path`) needs each feasible branch's cycle time on
the ranking grid before it plans the fastest on the requested one. Planned one by one, each
branch pays the fixed cost of every stage (numpy calls on short arrays: on 101 nodes a
ranking plan costs about as much as a full one on 1001). Here the branches' joint paths are
laid end to end along one longer grid instead:

    segment b covers s in [b L, (b + 1) L]  (L the path length, b = 0 .. B-1)

with the arm at rest at both ends of every segment (the motions are rest to rest) and a
zero-length interval joining one segment's last node to the next one's first. A node of
segment b carries branch b's m, b, g (Eq. 21) for every joint, so each node's torque rows
are exactly those of its own branch; the joining interval only says x is continuous, and x
is 0 on both of its nodes. The time-optimal profile of the stacked problem is therefore,
segment by segment, each branch's own profile (the sweeps stop at zero at every segment end:
nothing carries over), and the reduced dynamics, the constraint rows and the phase plane run
once for all branches. ``test/test_branches.py`` checks that every branch's stacked time
equals its time planned alone.

A branch on which the arm cannot be held at rest somewhere is refused with the phase
plane's own HoldingError, worded on its rows alone. A segment the stacked problem cannot
take otherwise (its grid admits no profile, its time is not finite) is left out and
reported, to be ranked alone, where the refusal is made and worded as for any plan.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tpp_ros.errors import NoProfileOnGrid, TppError
from tpp_ros.joint_path import frames_joined, frames_part, joint_samples, JointPath, \
    JointSamples, rates, singularity_free, task_dim, task_of, TaskSamples
from tpp_ros.path import BezierPath, CompositePath
from tpp_ros.planning.accuracy import interval_error
from tpp_ros.planning.constraints import build_constraints, ConstraintRows
from tpp_ros.planning.grid import Grid
from tpp_ros.planning.phase_plane import require_holding, time_optimal_profile
from tpp_ros.robot.robot_kinematics import require_task
from tpp_ros.task_path import PosePath

#: Paths that keep their last evaluations (a line is cheaper to evaluate again).
_KEEPS_EVALUATIONS = (PosePath, BezierPath, CompositePath)


@dataclass(frozen=True)
class StackedRanking:
    """What :func:`rank_stacked` found.

    ``times`` maps a branch name to (cycle time on the grid, the largest row error between
    its nodes, see ``planning/accuracy.py``); ``refused`` a branch name to the TppError that
    refuses it on any grid (the arm cannot be held at rest on it: the phase plane's own
    HoldingError); ``alone`` lists the branches the stacked problem left out (rank them one
    by one).
    """

    times: dict
    refused: dict
    alone: tuple


def ranking_grid(path, intervals: int, full_intervals: int) -> tuple:
    """Return the ranking grid of ``intervals`` and the task path on it, or None.

    The grid is ``path.grid(intervals)`` with its rest ends resolved as on the requested
    grid of ``full_intervals``: next to every node where the arm is at rest (the path's ends
    and its stops), the requested grid's nodes 1, 3, 6, 10, ... of its intervals away (the
    triangular numbers, less than one ranking interval) are added, so that the interval
    next to a rest node is the requested grid's own. Where a velocity limit holds the arm
    near its top speed up to a rest end, the arm brakes within a fraction of an interval
    and a plan pays about h / sqrt(x) for that interval, h its length: with the ranking
    grid's h that overestimated a UR5e branch's time by 2.2 % where the largest row error,
    the ranking margin's measure, was 8e-5 (``planner.RANK_ERROR_GAIN``); with the requested
    grid's h the ranking pays what the plan pays.

    Where every piece's ranking intervals divide its intervals on the requested grid, the
    ranking nodes are nodes of the requested grid (the same positions to rounding). A pose
    path and a Bezier path (one or composite) keep their last evaluations
    (``PosePath.evaluate``, ``BezierPath.evaluate``): the path is then evaluated once, on
    the requested grid, for the ranking (a subset, returned) and the requested grid's joint
    path (the kept evaluation). Elsewhere the task is None (the ranking evaluates it).
    """
    grid = path.grid(intervals)
    if full_intervals == intervals:
        return grid, None
    full = path.grid(full_intervals)
    counts = np.bincount(grid.piece) - 1                   # intervals of each piece
    full_counts = np.bincount(full.piece, minlength=len(counts)) - 1
    if len(full_counts) != len(counts) or np.any(full_counts % counts):
        # Not nodes of the requested grid: the rest ends' intervals split to about its
        # interval length instead.
        per = np.maximum(1, np.round(full_counts[:len(counts)] / counts)).astype(int)
        split = np.ones(grid.node_count - 1, dtype=int)
        for node, step in _rest_nodes(grid):
            split[node if step > 0 else node - 1] = per[grid.piece[node]]
        return grid.refine(split)[0], None
    first = np.cumsum(counts + 1) - (counts + 1)           # first node of each piece
    full_first = np.cumsum(full_counts + 1) - (full_counts + 1)
    local = np.arange(grid.node_count) - first[grid.piece]
    ratio = full_counts // counts
    coarse = full_first[grid.piece] + local * ratio[grid.piece]
    added = [node + step * _TRIANGULAR[_TRIANGULAR < ratio[full.piece[node]]]
             for node, step in _rest_nodes(full)]
    nodes = np.union1d(coarse, np.concatenate(added)) if added else coarse
    ranking = Grid(s=full.s[nodes], piece=full.piece[nodes],
                   junctions=np.searchsorted(nodes, coarse[grid.junctions]),
                   is_stop=grid.is_stop, requested=grid.requested)
    if not isinstance(path, _KEEPS_EVALUATIONS):
        return ranking, None
    task = task_of(path, full.s, full.piece)
    return ranking, TaskSamples(*(None if x is None else x[nodes] for x in task))


#: Steps from a rest node to the nodes ranking_grid adds next to it (triangular numbers).
_TRIANGULAR = np.cumsum(np.arange(1, 64))


def _rest_nodes(grid: Grid) -> list:
    """(node, +1 or -1) of every rest node: the motion leaves it forward or reaches it."""
    stops = grid.stops
    return ([(0, 1), (grid.node_count - 1, -1)] + [(int(k), -1) for k in stops[:, 0]]
            + [(int(k), 1) for k in stops[:, 1]])


def build_branches(robot, path, grid: Grid, names, lone: bool = True, task=None) -> tuple:
    """Build every branch of ``names`` on the grid's nodes: (built, failures).

    ``built`` maps a name to (JointPath, JointSamples), ``failures`` a name to its TppError:
    the same as :meth:`JointPath.build` for each branch on its own, with the work that does
    not depend on the branch done once: the task path is evaluated once, the branches are
    fitted to the joint limits together, and the frames, Jacobians, singular values and q',
    q'' (Eq. 20) of all branches that fit are computed in one pass over their nodes laid end
    to end. A branch the kinematics' own ``auto`` order leaves out (a closed-form branch with
    no solution somewhere) is built alone, for its refusal. With ``lone=False`` a branch
    that is the only one inside the joint limits is not evaluated further (there is nothing
    to rank it against: its value in ``built`` is None, and its own plan checks it).
    ``task``: the task path on the grid's nodes, if already evaluated (:func:`ranking_grid`).
    """
    kin = robot.kinematics
    dim = task_dim(path)
    s, piece = grid.s, grid.piece
    built, failures, fitted = {}, {}, {}
    try:
        require_task(kin, dim, f'{robot.source}: ' if robot.source else '')
        task = task_of(path, s, piece) if task is None else task
        solved, checked = [], {}
        for name, q in kin.candidates(task, s, 'auto'):
            if name in names:
                solved.append((name, q))
                # The frames the closed form's check computed, for the frames of all below.
                checked[name] = getattr(kin, 'checked_frames', lambda _: None)(q)
        # The solved branches fitted together; an unsolved one (no q) alone, for its refusal.
        arrays = [k for k, (_, q) in enumerate(solved) if isinstance(q, np.ndarray)]
        together = dict(zip(arrays, kin.fit_branches(
            s, np.stack([solved[k][1] for k in arrays])))) if arrays else {}
        fits = [together[k] if k in together else kin.fit_branch(s, q)
                for k, (_, q) in enumerate(solved)]
        for (name, _), (q, problem) in zip(solved, fits):
            if problem is None:
                fitted[name] = q
            else:
                failures[name] = problem
    except TppError:
        fitted, failures = {}, {}        # every branch alone, each with its own refusal
    if not lone and len(fitted) == 1 and len(failures) == len(names) - 1:
        built = dict.fromkeys(fitted)
        fitted = {}
    if fitted:
        # In the order of names, as the ranking stacks their samples (rank_stacked): the
        # stacked frames and rates are then the same, and so the velocity terms of q'.
        order = [name for name in names if name in fitted]
        per_node = len(s)
        q = np.concatenate([fitted[name] for name in order])
        frames = _frames_of_all(kin, q, [checked.get(name) for name in order])
        J = kin.task_jacobian(frames, dim)
        sv = kin.smallest_singular_value(J)
        try:
            # A singular branch's q', q'' are not finite; it is refused just below.
            with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
                dq, ddq = rates(kin, np.concatenate([task.x_s.T] * len(order), axis=1),
                                np.concatenate([task.x_ss.T] * len(order), axis=1), frames,
                                J, dim)
        except np.linalg.LinAlgError:
            order = []                   # an exactly singular Jacobian: each branch alone
        stack = _Stack(q, dq.T, ddq.T, frames, len(order)) if order else None
        # Only a branch with a low or dipping singular value needs the full check.
        clear = singularity_free(sv.reshape(len(order), per_node)) if order else None
        for k, name in enumerate(order):
            nodes = slice(k * per_node, (k + 1) * per_node)
            joint_path = JointPath(robot, path, name, s, fitted[name])
            problem = None if clear[k] else joint_path._singularity(s, piece, sv[nodes],
                                                                    J[..., nodes])
            if problem is None:
                built[name] = (joint_path, _segment(stack, k, s, task))
            else:
                failures[name] = problem
    for name in names:
        if name not in built and name not in failures:
            try:
                built[name] = JointPath.build(robot, path, s, name, piece)
            except TppError as exc:
                failures[name] = exc
    return built, failures


def _frames_of_all(kin, q, checked):
    """Frames of the branches' q (B N, n) laid end to end; ``checked`` their check's frames.

    Fitted to the limits, a branch is whole turns from its closed form, so the frames its
    check computed are its own: the check's pass itself when it held exactly these branches
    in this order, else its parts joined, else (no check's frames) computed.
    """
    if any(c is None for c in checked):
        return kin.frames(q)
    together = checked[0].together
    per_node = len(q) // len(checked)
    if together.tool_p.shape[-1] == len(q) and all(
            c.together is together and c.part.start == k * per_node
            for k, c in enumerate(checked)):
        return together
    return frames_joined([c.branch() for c in checked])


@dataclass(frozen=True)
class _Stack:
    """The joint paths of ``count`` branches laid end to end, as build_branches made them.

    q, q', q'' (B N, n) and their frames; each branch's samples are views of its part
    (:func:`_segment`), and :func:`stacked_samples` takes these back whole.
    """

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    chain: object
    count: int


def _segment(stack: _Stack, k: int, s: np.ndarray, task: TaskSamples) -> JointSamples:
    """Return the samples of branch k of the stacked ones (views of its nodes)."""
    nodes = slice(k * len(s), (k + 1) * len(s))
    return joint_samples(s, task, stack.q[nodes], stack.dq[nodes], stack.ddq[nodes],
                         frames_part(stack.chain, nodes), stacked=(stack, k))


def stacked_samples(samples: list) -> tuple:
    """Return q, q', q'' (B N, n) and the frames of the samples laid end to end.

    Samples that are the branches of one build_branches pass, all of them in order, are
    that pass's arrays (the same numbers, not copied again).
    """
    marks = [x.stacked for x in samples]
    stack = marks[0][0] if marks[0] is not None else None
    if stack is not None and stack.count == len(samples) and all(
            mark is not None and mark[0] is stack and mark[1] == k
            for k, mark in enumerate(marks)):
        return stack.q, stack.dq, stack.ddq, stack.chain
    return (np.concatenate([x.q for x in samples]), np.concatenate([x.dq for x in samples]),
            np.concatenate([x.ddq for x in samples]),
            frames_joined([x.chain for x in samples]))


def rank_stacked(robot, grid: Grid, samples: dict) -> StackedRanking:
    """Cycle time and row error of every branch's joint path on ``grid``, rest to rest.

    ``samples`` maps a branch name to its :class:`~tpp_ros.joint_path.JointSamples` on the
    grid's nodes. Speed-independent limits only (the drive rows are planned alone).
    """
    names = list(samples)
    count, per_node = len(names), len(grid.s)
    q, dq, ddq, frames = stacked_samples([samples[name] for name in names])
    m, b, g = robot.kinematics.reduced_dynamics(q, dq, ddq, fr=frames)
    # The stops inside each segment capped as a plan's rows have them (its ends: _solve).
    stops = (per_node * np.arange(count)[:, None] + grid.stop_nodes).reshape(-1)
    rows = build_constraints(np.tile(grid.s, count), m, b, g, robot.torque_min,
                             robot.torque_max, robot.joint_names, dq=dq, ddq=ddq,
                             velocity_max=robot.velocity_max,
                             acceleration_max=robot.acceleration_max, stop_nodes=stops)
    # Where the arm cannot be held at rest the branch is refused on every grid, with the
    # phase plane's own HoldingError (worded on the branch's rows alone).
    excess = np.maximum(rows.g - rows.hi, rows.lo - rows.g)
    held = ~(excess.reshape(count, -1) > 0.0).any(axis=1)
    refused = {}
    for k in np.flatnonzero(~held):
        nodes = slice(k * per_node, (k + 1) * per_node)
        try:
            require_holding(replace(rows, s=grid.s, c=rows.c[nodes], b=rows.b[nodes],
                                    g=rows.g[nodes], x_cap=rows.x_cap[nodes]))
        except TppError as exc:
            refused[names[k]] = exc
    keep = list(np.flatnonzero(held))
    alone = [names[k] for k in np.flatnonzero(~held) if names[k] not in refused]
    times = {}
    while keep:
        try:
            found = _solve(rows, grid, keep)
        except NoProfileOnGrid as exc:
            # Leave out the segments whose grid admits no profile, plan the rest together.
            bad = set(int(k) for k in np.asarray(exc.intervals) // per_node)
            out = [keep[i] for i in sorted(bad) if i < len(keep)]
            alone += [names[k] for k in out]
            keep = [k for k in keep if k not in out]
            continue
        for k, (cycle_time, error) in zip(keep, found):
            if np.isfinite(cycle_time):
                times[names[k]] = (cycle_time, error)
            else:
                alone.append(names[k])
        break
    return StackedRanking(times=times, refused=refused, alone=tuple(alone))


def _solve(rows: ConstraintRows, grid: Grid, keep: list) -> list:
    """Plan the segments ``keep`` of the stacked rows laid end to end; (time, error) each."""
    per_node = len(grid.s)
    count = len(keep)
    if count * per_node == len(rows.s):              # all of them
        stacked = rows
    else:
        nodes = (np.asarray(keep)[:, None] * per_node + np.arange(per_node)).reshape(-1)
        stacked = replace(rows, c=rows.c[nodes], b=rows.b[nodes], g=rows.g[nodes],
                          x_cap=rows.x_cap[nodes])
    length = grid.s[-1] - grid.s[0]
    s = grid.s[None, :] + length * np.arange(count)[:, None]
    # Each segment starts exactly where the one before ends: b L + L and (b + 1) L may differ
    # in the last bit either way, and a join of positive length with x = 0 at both of its
    # ends is a point the arm cannot move off.
    s[1:, 0] = s[:-1, -1]
    stacked = replace(stacked, s=s.reshape(-1))
    # Each segment's own steps (the differences of the shifted s would round), and at rest
    # at its ends as a plan is at its own: its time and row error are then those of its
    # branch planned alone, to the bit.
    steps = np.tile(np.append(grid.s[1:] - grid.s[:-1], 0.0), count)[:-1]
    ends = (per_node * np.arange(count)[:, None] + np.array([0, per_node - 1])).reshape(-1)
    profile = time_optimal_profile(stacked, check_holding=False, switching_points=False,
                                   steps=steps, rest_nodes=ends)
    # Interval j of segment k is stacked interval k per_node + j; the last of each block
    # is the zero-length join to the next segment. A segment's time is summed in order, as
    # the time law's t is.
    dt = np.append(profile.time_law.dt, 0.0).reshape(count, per_node)[:, :-1]
    error = np.append(interval_error(stacked, profile, steps),
                      0.0).reshape(count, per_node)[:, :-1]
    return list(zip(dt.cumsum(axis=1)[:, -1].tolist(), error.max(axis=1).tolist()))
