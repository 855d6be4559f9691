"""The whole planning pipeline, one stage per step (see docs/design.md).

control points -> path (arc length) -> joint path (IK branch, q, q', q'') -> reduced dynamics
(m, b, g of Eq. 21) -> constraint rows -> phase-plane profile (Eq. 23-26) -> time law ->
sampled trajectory; plus the conventional trapezoid for comparison.

Pure numpy/scipy: no ROS here. ``plan_path`` is what the CLI and the ROS node call.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
import time

import numpy as np

from tpp_ros import plan_cache
from tpp_ros.branch_ranking import build_branches, rank_stacked, ranking_grid
from tpp_ros.errors import ErrorKind, HoldingError, NoProfileOnGrid, TppError
from tpp_ros.joint_path import branch_names, JointPath, JointSamples
from tpp_ros.path import Path, path_from_points
from tpp_ros.planning.accuracy import interval_error
from tpp_ros.planning.constraints import build_constraints, ConstraintRows, DriveConstraints
from tpp_ros.planning.conventional import conventional_profile, ConventionalProfile
from tpp_ros.planning.grid import Grid, MIN_PIECE_INTERVALS
from tpp_ros.planning.phase_plane import (drive_optimal_profile, PhasePlaneProfile,
                                          time_optimal_profile)
from tpp_ros.robot.model import RobotModel
from tpp_ros.sampling import sample_trajectory, Trajectory
from tpp_ros.task_path import pose_path_from_poses, PosePath

#: Default number of grid intervals along the path (see docs/reproduction.md for the
#: convergence study behind it).
DEFAULT_GRID_POINTS = 1000
#: Default sample period of the published trajectory, s.
DEFAULT_SAMPLE_PERIOD = 0.01
#: Fewest grid intervals accepted.
MIN_GRID_POINTS = 10
#: Most grid intervals accepted (the node's bound too): the paper's path plans in some 5 s
#: and 0.3 GB at peak at this grid, and the error is long below any use.
MAX_GRID_POINTS = 100_000
#: Most nodes of the initial grid, all pieces counted: a composite path adds a node and up to
#: an interval per piece. At some 2.6 KB per node at peak this is about 0.5 GB; twice
#: MAX_GRID_POINTS, so that many pieces at the largest grid still plan.
MAX_GRID_NODES = 2 * MAX_GRID_POINTS
#: Fastest path speed accepted at the start or the end, m/s: far above any arm's tool speed
#: (a few m/s) and far from overflow in the phase plane, which works on its square.
MAX_PATH_SPEED = 1000.0
#: Largest estimated deviation of a row between nodes (in units of half its limit range)
#: before the intervals concerned are refined and the profile planned again.
ROW_ERROR_TOL = 2e-4
#: At most this many rounds of that refinement, each splitting an interval into at most
#: MAX_SPLIT.
REFINE_ROUNDS = 3
MAX_SPLIT = 64
#: Where a grid admits no profile, the intervals within INFEASIBLE_SPREAD of the place are
#: split into INFEASIBLE_SPLIT, at most INFEASIBLE_ROUNDS times, before the refusal is final.
INFEASIBLE_ROUNDS = 4
INFEASIBLE_SPREAD = 4
INFEASIBLE_SPLIT = 8
#: ``auto`` ranks the IK branches on a grid of this many intervals (no refinement, no
#: trajectory; its rest ends resolved as on the requested grid, see
#: ``branch_ranking.ranking_grid``) before it plans the fastest on the requested grid (see
#: :func:`plan_path`). Not coarser: at 50 and 25 intervals a ranking time exceeded the
#: branch's time by up to 1.9 and 8.8 times its margin (below; a torque-limited dip of the
#: maximum-velocity curve between the coarse nodes), at 100 by at most 0.29 times.
RANK_GRID_POINTS = 100
#: A branch ranked behind the fastest one planned is planned on the full grid too unless its
#: ranking time, shrunk by its margin, still exceeds that one's time. The margin is
#: RANK_ERROR_GAIN times the largest row error between the ranking grid's nodes (the
#: estimate the refinement uses, see ``planning/accuracy.py``), at least RANK_MARGIN_MIN.
#: Measured by ``benchmarks/bench_rank_margin.py`` (random pose Beziers of the UR5e and the
#: 6-joint PUMA URDF, random lines and Beziers of the 3-joint PUMA; every branch's ranking
#: time against its plan on 1000 intervals): the largest overestimate at 100 intervals was
#: 0.11 of its margin on 909 UR5e branch plans (0.10 on 1271 more), 0.20 on 189 6-joint
#: PUMA ones (0.29 on 271 more), 0.13 on 378 3-joint PUMA ones. Where the row error is
#: small the minimum carries it (overestimates up to 66 times the row error, below 0.1 %);
#: the margin has no upper cap (7.7 times the row error, 18.7 %, was seen on the PUMA).
RANK_ERROR_GAIN = 10.0
RANK_MARGIN_MIN = 0.01
#: ``auto`` plans every branch on the requested grid when it has at most this many times
#: the ranking grid's nodes (ranking first would save nothing).
RANK_FULL_BELOW = 2.0
#: On a requested grid of at least this many intervals, a branch behind a planned one is
#: not refined further once its time on the grid so far, shrunk by a margin of
#: STOP_ERROR_GAIN times that grid's largest row error (at least RANK_MARGIN_MIN), exceeds
#: that one's time. Measured by ``benchmarks/bench_rank_margin.py`` at 1000 intervals: on
#: the 3-joint PUMA the unrefined time exceeded the refined one by up to 1.62 times the row
#: error (5.8 % at an error of 0.036, one of 176 refined branch plans; the next 1.41x, 2500
#: further paths at most 0.34x); on the UR5e by at most 0.57 % where the row error was
#: below 1e-3 (the minimum carries it). The gain of 4 leaves 2.5x room above the worst (a
#: gain of 2 left 1.2x: too little for a rule that drops a branch). At 100 intervals the
#: unrefined time exceeds the refined one by up to 7.7 times the row error: no stop there.
STOP_GRID_POINTS = 300
STOP_ERROR_GAIN = 4.0
#: Cycle times closer than this (relative) are a tie, broken by the least joint travel.
BRANCH_TIE = 1e-9


#: Values of ``PlanOptions.approach``.
APPROACH_MODES = ('refuse', 'plan')
#: Default of ``PlanOptions.start_tolerance``, rad: a joint this close to the path start is
#: there (a controller's usual goal tolerance is of this order).
DEFAULT_START_TOLERANCE = 0.01
#: Largest start tolerance accepted, rad: a wider one would let the path start far from the
#: arm (joint_trajectory_controller would jump there).
MAX_START_TOLERANCE = 0.5
#: Largest joint value accepted in a start configuration (rad or m): far beyond any joint
#: range, far from overflow.
MAX_JOINT_VALUE = 1e4
#: Most joints accepted in a start configuration (before the model's count is checked).
MAX_START_JOINTS = 64


@dataclass(frozen=True)
class PlanOptions:
    """Options of one planning request."""

    grid_points: int = DEFAULT_GRID_POINTS
    sample_period: float = DEFAULT_SAMPLE_PERIOD
    branch: str = 'auto'
    start_speed: float = 0.0      # path speed at s = 0, m/s
    end_speed: float = 0.0        # path speed at s = L, m/s
    conventional: bool = True     # also compute the trapezoid for comparison
    #: Tool orientation along a pose path: 'follow' (the poses' orientations), 'fixed' (the
    #: first pose's throughout), 'ignore' (position only, chains with 3 positional joints);
    #: None: 'follow' for a 6-joint chain, 'ignore' for a 3-joint one.
    orientation: str | None = None
    #: The robot's joint positions now (rad, m for prismatic joints), one per joint in the
    #: model's order, or None (unknown: ``auto`` takes the fastest branch). Given, the path
    #: is planned on the branch that starts there (see :mod:`tpp_ros.approach`).
    start_configuration: tuple | None = None
    #: With a start configuration farther than ``start_tolerance`` from the path start:
    #: 'refuse' (TppError naming each joint's offset) or 'plan' (prepend the approach).
    approach: str = 'refuse'
    start_tolerance: float = DEFAULT_START_TOLERANCE    # rad (m), per joint

    def validated(self) -> 'PlanOptions':
        """Return the options (a start configuration as a tuple of floats), or raise.

        Raises TppError('invalid_input') naming the bad option.
        """
        grid = self.grid_points
        if isinstance(grid, bool) or not isinstance(grid, (int, np.integer)):
            raise TppError('invalid_input', f'grid_points must be an integer, got {grid!r}')
        if not MIN_GRID_POINTS <= grid <= MAX_GRID_POINTS:
            raise TppError('invalid_input', f'grid_points must be in {MIN_GRID_POINTS}..'
                           f'{MAX_GRID_POINTS} (MAX_GRID_POINTS), got {grid}')
        if not (_is_real(self.sample_period) and np.isfinite(self.sample_period)
                and self.sample_period > 0.0):
            raise TppError('invalid_input', f'sample_period must be a positive number of '
                           f'seconds, got {self.sample_period!r}')
        for name in ('start_speed', 'end_speed'):
            value = getattr(self, name)
            if not (_is_real(value) and 0.0 <= value <= MAX_PATH_SPEED):
                raise TppError('invalid_input', f'{name} must be a number of m/s in 0..'
                               f'{MAX_PATH_SPEED:g} (MAX_PATH_SPEED), got {value!r}')
        if not isinstance(self.branch, str):
            raise TppError('invalid_input', f'branch must be a string, got {self.branch!r}')
        if self.orientation is not None and self.orientation not in ORIENTATIONS:
            raise TppError('invalid_input', f'orientation must be one of {list(ORIENTATIONS)}, '
                           f'got {self.orientation!r}')
        if self.approach not in APPROACH_MODES:
            raise TppError('invalid_input', f'approach must be one of {list(APPROACH_MODES)}, '
                           f'got {self.approach!r}')
        tolerance = self.start_tolerance
        if not (_is_real(tolerance) and 0.0 <= tolerance <= MAX_START_TOLERANCE):
            raise TppError('invalid_input', f'start_tolerance must be a number of rad in 0..'
                           f'{MAX_START_TOLERANCE:g} (MAX_START_TOLERANCE), got {tolerance!r}')
        if self.start_configuration is None:
            return self
        return replace(self, start_configuration=_joint_values(self.start_configuration))


def _joint_values(values) -> tuple:
    """Return ``values`` as a tuple of finite floats, or raise TppError('invalid_input')."""
    if isinstance(values, (str, bytes)) or not hasattr(values, '__len__'):
        raise TppError('invalid_input', 'start_configuration must be a sequence of joint '
                       f'positions, got {type(values).__name__}')
    if not 0 < len(values) <= MAX_START_JOINTS:
        raise TppError('invalid_input', f'start_configuration must hold 1..{MAX_START_JOINTS} '
                       f'joint positions, got {len(values)}')
    out = []
    for k, value in enumerate(values):
        if not (_is_real(value) and abs(value) <= MAX_JOINT_VALUE):    # also NaN, inf
            raise TppError('invalid_input', f'start_configuration[{k}] must be a finite joint '
                           f'position within +-{MAX_JOINT_VALUE:g} (MAX_JOINT_VALUE), got '
                           f'{value!r}')
        out.append(float(value))
    return tuple(out)


#: The values of PlanOptions.orientation.
ORIENTATIONS = ('follow', 'fixed', 'ignore')


def task_path(robot: RobotModel, points, orientation: str | None = None):
    """Return the task path the planner follows for ``points`` and the orientation option.

    ``points``: a :class:`~tpp_ros.path.Path` or points (k, 3) (a position path, 3-joint
    chains), or a :class:`~tpp_ros.task_path.PosePath` or poses (k, 7) ``(x, y, z, qx, qy,
    qz, qw)``. For poses, ``orientation`` 'follow' (default on 6 joints) keeps the path,
    'fixed' holds the first pose's orientation throughout, 'ignore' (default and only choice
    on 3 joints) plans the position curve alone. Raises TppError naming what does not fit.
    """
    dof = robot.dof
    if isinstance(points, Path):
        path = points
    elif isinstance(points, PosePath):
        path = points
    else:
        arr = np.asarray(points, dtype=float) if not isinstance(points, np.ndarray) else points
        if arr.ndim == 2 and arr.shape[1] == 7:
            path = pose_path_from_poses(arr)
        else:
            path = path_from_points(points)
    if isinstance(path, Path):
        if orientation in ('follow', 'fixed'):
            raise TppError('invalid_input', f'orientation {orientation!r} needs poses '
                           '(x, y, z, qx, qy, qz, qw), the path has positions only')
        return path
    if orientation is None:
        orientation = 'ignore' if dof == 3 else 'follow'
    if orientation == 'ignore':
        if dof != 3:
            raise TppError('invalid_input', f"orientation 'ignore' (position only) is for "
                           f'chains with 3 positional joints; this one has {dof}: use '
                           "'follow' or 'fixed'")
        position = path.position_path
        if position is None:
            raise TppError('invalid_input', "orientation 'ignore': the path has a pure "
                           'reorientation (coinciding positions), nothing is left to plan')
        return position
    if dof == 3:
        raise TppError('invalid_input', f'orientation {orientation!r} needs a 6-joint chain; '
                       "this one has 3 (it places a point only): use 'ignore'")
    if orientation == 'fixed':
        poses = path.control_poses.copy()
        poses[:, 3:] = poses[0, 3:]
        return pose_path_from_poses(poses, path.rotation_length_scale)
    return path


def _is_real(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer,
                                                              np.floating))


def require_grid_size(path: Path, grid_points: int) -> None:
    """Refuse, before it is built, a grid of more than MAX_GRID_NODES nodes on ``path``.

    Every piece of a composite path gets at least MIN_PIECE_INTERVALS intervals (one more
    than its share by rounding) and its own end node, so the grid has at most
    ``grid_points + (MIN_PIECE_INTERVALS + 2) * pieces`` nodes.
    """
    pieces = len(path.pieces())
    nodes = int(grid_points) + (MIN_PIECE_INTERVALS + 2) * pieces
    if nodes > MAX_GRID_NODES:
        raise TppError('invalid_input', f'the grid would have up to {nodes} nodes '
                       f'({grid_points} grid_points on a path of {pieces} pieces), more than the '
                       f'{MAX_GRID_NODES} allowed (MAX_GRID_NODES): lower grid_points or plan '
                       'the path in parts')


#: Joints of the arms the planner plans: it follows a position path (3 coordinates) with the
#: three joints that place the wrist (see ``joint_path.py``).
PLANNABLE_DOF = 3
#: The joint counts the planner plans: 3 (a position path) and 6 (a pose path).
PLANNABLE_DOFS = (3, 6)


def require_plannable(robot: RobotModel) -> RobotModel:
    """Return ``robot`` if the planner can plan it, else raise TppError('robot_model').

    Refused: a number of joints other than PLANNABLE_DOFS (3 for a position path, 6 for a
    pose path; more than 6, a redundant arm, is not supported yet), and models where nothing bounds
    the acceleration, so that any motion would be instantaneous (or jump in speed): no joint
    with an acceleration limit and either every torque limit infinite, or no mass and no
    inertia anywhere (zero torques whatever the motion). Called where a robot is loaded for
    planning (node, CLI) and by :func:`plan_path`.
    """
    where = f'{robot.source}: ' if robot.source else ''
    if robot.dof not in PLANNABLE_DOFS:
        redundant = (': a redundant arm (more than 6 joints) is not supported yet; choose a '
                     'shorter chain (tip_link)' if robot.dof > 6 else '')
        raise TppError('robot_model', f'{where}the planner follows a position path with '
                       f'{PLANNABLE_DOF} joints (the arm without its wrist) or a pose path with '
                       f'6; this model has {robot.dof}{redundant}')
    if np.isfinite(robot.acceleration_max).any():
        return robot
    if not (np.isfinite(robot.torque_min).any() or np.isfinite(robot.torque_max).any()):
        raise TppError('robot_model', f'{where}every torque limit is infinite and no joint '
                       'has an acceleration limit: nothing bounds the acceleration, any motion '
                       'would be instantaneous; give finite torque limits (or acceleration '
                       'limits)')
    if not (robot.mass.any() or robot.inertia.any() or robot.actuator_inertia.any()):
        raise TppError('robot_model', f'{where}every link has zero mass and inertia and no '
                       'joint has an acceleration limit: the torques are zero whatever the '
                       'motion, so the torque limits bound nothing and any motion would be '
                       'instantaneous; give the link masses and inertias (or acceleration '
                       'limits)')
    return robot


@dataclass(frozen=True)
class Plan:
    """Everything a request produced; ``timings`` holds each stage's wall time in ms.

    ``grid`` is the joint path on the nodes, ``nodes`` the grid the plan actually used (after
    refinement; ``nodes.requested`` is the number of intervals asked for).
    """

    robot: RobotModel
    path: Path
    joint_path: JointPath
    grid: JointSamples
    m: np.ndarray
    b: np.ndarray
    g: np.ndarray
    rows: ConstraintRows
    profile: PhasePlaneProfile
    trajectory: Trajectory
    conventional: ConventionalProfile | None
    options: PlanOptions
    nodes: Grid
    timings: dict = field(default_factory=dict)
    #: With ``branch='auto'``: how every IK branch fared (:class:`BranchOutcome`), in the
    #: order of :func:`tpp_ros.joint_path.branch_names`; empty when the branch was given.
    branches: tuple = ()

    @property
    def cycle_time(self) -> float:
        """Optimal cycle time, s (Eq. 26)."""
        return self.profile.cycle_time

    @property
    def path_length(self) -> float:
        """Path length, m."""
        return self.path.length

    @property
    def conventional_cycle_time(self) -> float:
        """Cycle time of the fastest admissible trapezoid(s), s (nan if not computed)."""
        return float('nan') if self.conventional is None else self.conventional.cycle_time

    @property
    def max_torque_ratio(self) -> float:
        """Largest tau / limit over the samples and joints (1.0 = at a limit)."""
        return torque_ratio(self.robot, self.trajectory.tau, self.trajectory.qd)

    @property
    def path_time(self) -> float:
        """Time along the path, s: the cycle time (no approach)."""
        return self.cycle_time

    @property
    def approach_time(self) -> float:
        """Time of the approach to the path start, s: 0 (see :mod:`tpp_ros.approach`)."""
        return 0.0

    def summary(self) -> dict:
        """Plain-number summary for tables, JSON and status messages.

        ``grid_points`` is the number of intervals the plan used (after refinement, the
        zero-length junction intervals not counted), ``grid_points_requested`` the number
        asked for and ``grid_nodes`` the nodes used.
        """
        return {
            'robot': self.robot.name,
            'path_length': self.path_length,
            'cycle_time': self.cycle_time,
            'approach_time': self.approach_time,
            'path_time': self.path_time,
            'conventional_cycle_time': (None if self.conventional is None
                                        else self.conventional_cycle_time),
            'grid_points': int(self.nodes.intervals),
            'grid_points_requested': int(self.nodes.requested),
            'grid_nodes': int(self.nodes.node_count),
            'ik_branch': self.joint_path.branch,
            'task': 'pose' if self.joint_path.dim == 6 else 'position',
            'branches': [b.summary() for b in self.branches],
            'switching_points': [{'s': p.s, 'kind': p.kind}
                                 for p in self.profile.switching_points],
            'max_torque_ratio': self.max_torque_ratio,
            'samples': int(len(self.trajectory.t)),
            'timings_ms': dict(self.timings),
        }


@dataclass(frozen=True)
class BranchOutcome:
    """How one IK branch fared when ``auto`` chose among them.

    ``cycle_time`` (s) on ``grid_points`` intervals (the ranking grid; or the requested one,
    not refined to the end, where that already ruled the branch out; or the requested one
    refined, where the branch was planned on it: then ``planned``), or None with the
    ``error`` that refused it.
    """

    name: str
    cycle_time: float | None
    grid_points: int
    planned: bool = False
    error: TppError | None = None

    def summary(self) -> dict:
        """Plain values for JSON."""
        return {'branch': self.name, 'cycle_time': self.cycle_time,
                'grid_points': self.grid_points, 'planned': self.planned,
                'error': None if self.error is None else self.error.describe()}


def torque_ratio(robot: RobotModel, tau: np.ndarray, qd: np.ndarray | None = None) -> float:
    """Return max over samples and joints of tau/tau_max (tau >= 0) or tau/tau_min (tau < 0).

    With a torque-speed limit (``robot.drives``) and the joint rates ``qd``, the limits are
    the speed-dependent ones at each sample.
    """
    lo, hi = robot.torque_min, robot.torque_max
    if qd is not None and robot.drives is not None:
        lo, hi = robot.drives.torque_limits(qd, lo, hi)
    with np.errstate(divide='ignore', invalid='ignore'):
        ratio = np.where(tau >= 0.0, tau / hi, tau / lo)
    return float(ratio.max()) if ratio.size else 0.0


@dataclass(frozen=True)
class _GridState:
    """The grid and what is evaluated on it (joint path, m, b, g of Eq. 21)."""

    grid: Grid
    samples: JointSamples
    m: np.ndarray
    b: np.ndarray
    g: np.ndarray


def _refine(robot, joint_path, state: _GridState, split: np.ndarray) -> _GridState:
    """Split interval k into split[k] and evaluate the joint path and dynamics on the new nodes."""
    grid, index = state.grid.refine(split)
    extra = joint_path.evaluate(grid.s[index.new], grid.piece[index.new])
    m, b, g = robot.kinematics.reduced_dynamics(extra.q, extra.dq, extra.ddq,
                                                fr=extra.chain)
    return _GridState(grid=grid, samples=state.samples.merged(extra, index),
                      m=index.merge(state.m, m), b=index.merge(state.b, b),
                      g=index.merge(state.g, g))


def _plan_profile_or_refine(robot, joint_path, state: _GridState, options: PlanOptions,
                            x_guess=None):
    """Plan the profile; where the grid admits none, refine around the place and try again.

    Next to a sharp dip of the maximum-velocity curve a coarse grid can admit no profile at
    all (the trapezoidal rule cannot follow the dip) where a finer one does: such a refusal
    (:class:`NoProfileOnGrid`, unlike the holding check's) is only final once the intervals
    around it have been split INFEASIBLE_ROUNDS times. Every place where it happens (a path
    of many pieces can have one on each) is refined in the same round. ``x_guess``: a
    profile (s, x) of a coarser grid, the warm start of the drive rows' linearisation.
    """
    for _ in range(INFEASIBLE_ROUNDS):
        try:
            rows, profile = _plan_profile(robot, state, options, x_guess)
            return state, rows, profile
        except NoProfileOnGrid as exc:
            s = state.grid.s
            worst = s[exc.places(gap=2 * INFEASIBLE_SPREAD + 1)]
            k = np.clip(np.searchsorted(s, worst), 0, len(s) - 2)
            split = np.where(state.grid.around(k, INFEASIBLE_SPREAD), INFEASIBLE_SPLIT, 1)
            state = _refine(robot, joint_path, state, split)
    rows, profile = _plan_profile(robot, state, options, x_guess)
    return state, rows, profile


def _plan_profile(robot, state: _GridState, options: PlanOptions, x_guess=None):
    """Constraint rows and the time-optimal profile on the state's grid."""
    grid, samples = state.grid, state.samples
    if robot.drives is not None and robot.drives.speed_dependent:
        # A coarser grid's profile starts the linearisation near its fixed point.
        guess = None if x_guess is None else np.interp(grid.s, *x_guess)
        drive_rows = DriveConstraints(grid.s, state.m, state.b, state.g, robot.torque_min,
                                      robot.torque_max, robot.joint_names, samples.dq,
                                      robot.drives, ddq=samples.ddq,
                                      velocity_max=robot.velocity_max,
                                      acceleration_max=robot.acceleration_max,
                                      stop_nodes=grid.stop_nodes)
        return drive_optimal_profile(drive_rows, x_start=options.start_speed ** 2,
                                     x_end=options.end_speed ** 2,
                                     corner_nodes=grid.stop_nodes,
                                     junction_nodes=grid.junction_nodes, x_guess=guess)
    rows = build_constraints(grid.s, state.m, state.b, state.g, robot.torque_min,
                             robot.torque_max, robot.joint_names, dq=samples.dq,
                             ddq=samples.ddq, velocity_max=robot.velocity_max,
                             acceleration_max=robot.acceleration_max,
                             stop_nodes=grid.stop_nodes)
    profile = time_optimal_profile(rows, x_start=options.start_speed ** 2,
                                   x_end=options.end_speed ** 2, corner_nodes=grid.stop_nodes,
                                   junction_nodes=grid.junction_nodes)
    return rows, profile


def optimal_cycle_time(robot: RobotModel, points, options: PlanOptions | None = None) -> float:
    """Return the optimal cycle time on the grid as given: no refinement, no trajectory.

    The cheap form of :func:`plan_path` (the objective of the path search, see
    ``path_design.py``): with ``branch='auto'`` the least over the feasible branches on this
    grid. The path alone from rest: a start configuration in ``options`` is not used.
    Raises TppError like :func:`plan_path`.
    """
    options = (options or PlanOptions()).validated()
    require_plannable(robot)
    path = task_path(robot, points, options.orientation)
    require_grid_size(path, options.grid_points)
    names = _auto_names(robot, options)
    if names is None:
        return _grid_time(robot, path, options, options.branch)[0]
    outcomes = [_ranked(robot, path, options, name, options.grid_points)[0] for name in names]
    times = [o.cycle_time for o in outcomes if o.cycle_time is not None]
    if not times:
        raise branches_refused({o.name: o.error for o in outcomes})
    return min(times)


def plan_path(robot: RobotModel, points, options: PlanOptions | None = None):
    """Plan the time-optimal motion along the path through ``points`` (or a Path).

    ``branch='auto'`` (the default) plans the fastest feasible IK branch: every branch of
    :func:`tpp_ros.joint_path.branch_names` that is reachable, continuous, inside the joint
    limits and torque-feasible competes, the least cycle time wins (ties: the least joint
    travel); the branches are ranked on RANK_GRID_POINTS intervals first and only those the
    ranking cannot separate from the fastest are planned on the requested grid
    (``Plan.branches`` says how each fared). A refusal is final only when every branch
    fails (:func:`branches_refused`, naming each one's reason). With
    ``options.start_configuration`` the path is planned from there instead
    (:func:`tpp_ros.approach.plan_from_configuration`: a :class:`Plan`, or an
    :class:`~tpp_ros.approach.ApproachedPlan` when an approach is prepended).
    """
    options = (options or PlanOptions()).validated()
    require_plannable(robot)
    path = task_path(robot, points, options.orientation)
    require_grid_size(path, options.grid_points)
    if options.start_configuration is not None:
        from tpp_ros.approach import plan_from_configuration   # it imports us
        return plan_from_configuration(robot, path, options)
    names = _auto_names(robot, options)
    if names is None:
        timings = {}
        return _finish(robot, options, _stages(robot, path, options, timings), timings)
    return _plan_fastest(robot, path, options, names)


def plan_branch(robot: RobotModel, path: Path, options: PlanOptions, branch: str) -> Plan:
    """Plan ``path`` on the IK branch ``branch`` (a Path and validated options; no approach)."""
    timings = {}
    branch_options = replace(options, branch=branch, start_configuration=None)
    stages = _stages(robot, path, branch_options, timings)
    return _finish(robot, options, stages, timings)


def plan_joint_path(robot: RobotModel, path: Path, options: PlanOptions, build) -> Plan:
    """Plan along ``path`` with the joint path ``build(robot, path, s, piece)`` returns.

    ``build`` stands in for :meth:`JointPath.build` (the approach's joint-space line, see
    ``approach.py``): it returns (an object with ``robot``, ``path``, ``branch`` and
    ``evaluate(s, piece)``, its :class:`JointSamples` on ``s``). Refined, sampled and
    checked like any path; no branch choice, no approach.
    """
    timings = {}
    return _finish(robot, options, _stages(robot, path, options, timings, build=build),
                   timings)


def branches_refused(failures: dict) -> TppError:
    """Return the refusal of a path every IK branch failed: ``failures`` maps name -> TppError.

    It is the failure that got furthest (through more of the pipeline: past the kinematics
    (torques, speeds) after singularities after joint limits after reachability, then along
    the path), of its own
    class and fields (a HoldingError stays one), its reason followed by the other branches'
    (those that failed alike named together); ``failures`` is attached as an attribute.
    """
    failures = dict(failures)
    name, first = max(failures.items(), key=lambda item: (
        _STAGE.get(item[1].kind, _PAST_KINEMATICS), -1.0 if item[1].s is None else item[1].s))
    groups = {}
    for other, error in failures.items():
        if other != name:
            groups.setdefault(error.describe(), []).append(other)
    if all(text == first.describe() for text in groups):
        where = (f'on every IK branch: {", ".join(failures)}' if len(failures) > 1
                 else f'on IK branch {name}')
    else:
        where = f'on IK branch {name}; the others: ' + '; '.join(
            f'{", ".join(names)}: {text}' for text, names in groups.items())
    refusal = copy.copy(first)
    refusal.reason = f'{first.reason} ({where})'
    refusal.failures = failures
    refusal.args = (refusal.describe(),)
    return refusal


#: How far through the pipeline a failure of each kind got (see :func:`branches_refused`):
#: any other kind (torques, a start speed too high) comes after the kinematics.
_STAGE = {ErrorKind.UNREACHABLE: 0, ErrorKind.JOINT_LIMIT: 1, ErrorKind.SINGULAR: 2}
_PAST_KINEMATICS = 3


def _auto_names(robot: RobotModel, options: PlanOptions):
    """Return the branches ``auto`` chooses among, or None if there is no choice."""
    if options.branch != 'auto':
        return None
    names = branch_names(robot)
    return names if len(names) > 1 else None


def _grid_time(robot, path, options, branch, built=None, grid=None):
    """(cycle time, largest row error between nodes) on options' grid, unrefined.

    ``built``: the branch's (JointPath, JointSamples) on that grid, if already built;
    ``grid``: the grid itself if it is not the path's uniform one (the ranking grid).
    """
    branch_options = replace(options, branch=branch, start_configuration=None)
    build = None if built is None else (lambda *_: built)
    _, _, _, rows, profile = _stages(robot, path, branch_options, {}, refine=False,
                                     build=build, grid=grid)
    _require_finite(rows, profile)
    return float(profile.cycle_time), float(interval_error(rows, profile).max())


def _ranked(robot, path, options, name, grid_points, built=None, grid=None):
    """(BranchOutcome, row error): the time on ``grid_points`` intervals, or the refusal.

    The row error is the largest estimated deviation of a row between the nodes (the
    refinement's measure, see ``planning/accuracy.py``), inf when refused. ``grid``: the
    grid of those intervals, if not the path's uniform one.
    """
    try:
        cycle_time, error = _grid_time(robot, path, replace(options, grid_points=grid_points),
                                       name, built, grid)
    except TppError as exc:
        return BranchOutcome(name, None, grid_points, error=exc), np.inf
    return BranchOutcome(name, cycle_time, grid_points), error


#: Refusals on the ranking grid that hold on every grid: a property of the path points (or
#: of the request), not of the grid. Others (a discontinuity or a profile the coarse grid
#: does not admit) are checked on the requested grid.
_FINAL_KINDS = (ErrorKind.UNREACHABLE, ErrorKind.JOINT_LIMIT, ErrorKind.INVALID_INPUT,
                ErrorKind.ROBOT_MODEL, ErrorKind.DEGENERATE_PATH)


def _is_final(error: TppError) -> bool:
    return isinstance(error, HoldingError) or error.kind in _FINAL_KINDS


def _stackable(robot, options: PlanOptions) -> bool:
    """Whether the branches can be ranked in one stacked problem.

    That is: rest to rest, and no drive rows that depend on the joint speeds.
    """
    drives = robot.drives is not None and robot.drives.speed_dependent
    return not drives and not options.start_speed and not options.end_speed


def _rank_margin(row_error: float) -> float:
    """How much a ranking time may overestimate the branch's time on the requested grid."""
    return max(RANK_MARGIN_MIN, RANK_ERROR_GAIN * row_error)


@dataclass(frozen=True)
class _Candidate:
    """A branch planned on the requested grid (profile, not yet sampled)."""

    stages: tuple
    timings: dict
    cycle_time: float
    travel: float


def _rank_branches(robot, path, options: PlanOptions, names):
    """Rank the branches of ``names`` on RANK_GRID_POINTS intervals (see :func:`plan_path`).

    Returns (outcomes by name, the ranking grid, (ranking time, margin, name) in the order
    to plan them, the names refused on the ranking grid for a reason another grid may not
    share).
    """
    full_grid = options.grid_points
    outcomes = {}
    order = []                      # (ranking time, margin, name): plan in this order
    unsure = []                     # refused on the ranking grid for a grid-dependent reason
    # The joint paths on the ranking grid first (cheap): a branch that cannot follow the
    # path is out; if only one can, it needs no ranking.
    grid, task = ranking_grid(path, min(RANK_GRID_POINTS, full_grid), full_grid)
    built, failures = build_branches(robot, path, grid, names, lone=False, task=task)
    for name in names:
        if name in failures:
            outcomes[name] = BranchOutcome(name, None, grid.requested, error=failures[name])
            if not _is_final(failures[name]):
                unsure.append(name)
    # Ranking first pays when several branches compete and the requested grid is finer.
    rank = (len(built) > 1 and full_grid > RANK_GRID_POINTS
            and path.grid(full_grid).node_count > RANK_FULL_BELOW * grid.node_count)
    alone = [name for name in names if name in built]
    ranking = None
    if rank and _stackable(robot, options):
        # All branches in one phase-plane problem (branch_ranking.py); those it leaves out
        # (a refusal to word) are ranked alone, and so is every one if it refuses them all.
        try:
            ranking = rank_stacked(robot, grid, {name: built[name][1] for name in alone})
        except TppError:
            pass
    if ranking is not None:
        for name, (cycle_time, row_error) in ranking.times.items():
            outcomes[name] = BranchOutcome(name, cycle_time, RANK_GRID_POINTS)
            order.append((cycle_time, _rank_margin(row_error), name))
        for name, error in ranking.refused.items():
            outcomes[name] = BranchOutcome(name, None, RANK_GRID_POINTS, error=error)
        alone = [name for name in alone if name in ranking.alone]
    for name in alone:
        if not rank:
            order.append((0.0, np.inf, name))
            continue
        outcome, row_error = _ranked(robot, path, options, name, RANK_GRID_POINTS,
                                     built[name], grid)
        outcomes[name] = outcome
        if outcome.cycle_time is not None:
            order.append((outcome.cycle_time, _rank_margin(row_error), name))
        elif not _is_final(outcome.error):
            unsure.append(name)
    order.sort()
    return outcomes, grid, tuple(order), tuple(unsure)


def _plan_fastest(robot, path, options: PlanOptions, names) -> Plan:
    """``auto``: plan the fastest feasible branch of ``names`` (see :func:`plan_path`)."""
    clock = time.perf_counter()
    full_grid = options.grid_points
    # A repeated request (the same robot, path and options) reuses its ranking.
    key = (f'ranking|{",".join(names)}|{options.orientation}|{options.start_speed!r}|'
           f'{options.end_speed!r}|{RANK_GRID_POINTS}')
    ranked = plan_cache.initial_state(robot, path, full_grid, key,
                                      lambda: _rank_branches(robot, path, options, names))
    outcomes, order, unsure = dict(ranked[0]), list(ranked[2]), list(ranked[3])
    ranking_ms = (time.perf_counter() - clock) * 1e3
    planned = {}
    outranked_ms = []             # what the branches stopped before their refinement cost
    best = np.inf

    def can_be_fastest(cycle_time, row_error):
        # As for the ranking: a time on a grid, shrunk by the margin of that grid's row
        # error (see STOP_ERROR_GAIN), that still exceeds a planned branch's cannot become
        # the fastest. A grid the time law cannot cross (infinite time or error) says
        # nothing.
        if full_grid < STOP_GRID_POINTS or not np.isfinite(cycle_time + row_error):
            return True
        margin = max(RANK_MARGIN_MIN, STOP_ERROR_GAIN * row_error)
        return cycle_time / (1.0 + margin) <= best

    def plan_on_full_grid(name):
        nonlocal best
        timings = {}
        try:
            stages = _stages(robot, path, replace(options, branch=name), timings,
                             admit=can_be_fastest)
            _require_finite(stages[3], stages[4])
        except _Outranked as out:
            outcomes[name] = BranchOutcome(name, out.cycle_time, full_grid)
            outranked_ms.append(sum(timings.values()))
            return
        except TppError as exc:
            outcomes[name] = BranchOutcome(name, None, full_grid, planned=True, error=exc)
            return
        cycle_time = float(stages[4].cycle_time)
        q = stages[2].samples.q
        planned[name] = _Candidate(stages, timings, cycle_time,
                                   float(np.abs(np.diff(q, axis=0)).sum()))
        outcomes[name] = BranchOutcome(name, cycle_time, full_grid, planned=True)
        best = min(best, cycle_time)

    for ranking_time, margin, name in order:
        # The ranking time overestimates by less than the margin: a branch whose shrunk
        # time is still slower than a planned one cannot be the fastest.
        if ranking_time / (1.0 + margin) <= best:
            plan_on_full_grid(name)
    for name in unsure:
        plan_on_full_grid(name)
    if not planned:
        # Every branch failed: those refused on the ranking grid are tried on the requested
        # one, so that the refusal (and its places) are those of the grid asked for.
        for name in names:
            if not outcomes[name].planned:
                plan_on_full_grid(name)
    if not planned:
        raise branches_refused({name: outcomes[name].error for name in names})
    fastest = min(c.cycle_time for c in planned.values())
    tied = [name for name, c in planned.items() if c.cycle_time <= fastest * (1.0 + BRANCH_TIE)]
    winner = min(tied, key=lambda name: planned[name].travel)
    chosen = planned[winner]
    timings = dict(chosen.timings)
    timings['branch_ranking'] = ranking_ms
    others = sum(sum(c.timings.values()) for name, c in planned.items() if name != winner) \
        + sum(outranked_ms)
    timings['other_branches'] = others
    return _finish(robot, options, chosen.stages, timings,
                   branches=tuple(outcomes[name] for name in names))


def _finish(robot, options, stages, timings, branches=()) -> Plan:
    """Sample the profile (and the trapezoid) of ``stages`` into a Plan."""
    path, joint_path, state, rows, profile = stages
    clock = time.perf_counter()
    _require_finite(rows, profile)
    trajectory = sample_trajectory(joint_path, profile.time_law, options.sample_period,
                                   grid=state.samples)
    timings['sampling'] = (time.perf_counter() - clock) * 1e3
    conventional = None
    if options.conventional:
        clock = time.perf_counter()
        conventional = conventional_profile(rows, state.grid.stops)
        timings['conventional'] = (time.perf_counter() - clock) * 1e3
    return Plan(robot=robot, path=path, joint_path=joint_path, grid=state.samples, m=state.m,
                b=state.b, g=state.g, rows=rows, profile=profile, trajectory=trajectory,
                conventional=conventional, options=options, nodes=state.grid, timings=timings,
                branches=branches)


def with_conventional(plan):
    """Return ``plan`` with its conventional trapezoid (and an approach's) computed.

    For a plan made with ``conventional=False``: the node publishes the trajectory first and
    adds the trapezoid, which is only for comparison, to the status afterwards.
    """
    if hasattr(plan, 'path_plan'):         # an ApproachedPlan: the approach's and the path's
        return replace(plan, approach=with_conventional(plan.approach),
                       path_plan=with_conventional(plan.path_plan))
    if plan.conventional is not None:
        return plan
    clock = time.perf_counter()
    conventional = conventional_profile(plan.rows, plan.nodes.stops)
    timings = dict(plan.timings, conventional=(time.perf_counter() - clock) * 1e3)
    return replace(plan, conventional=conventional, timings=timings)


def _require_finite(rows, profile):
    """Refuse a profile the time law cannot complete (the arm would never leave a point)."""
    if not np.isfinite(profile.cycle_time):
        k = int(np.argmax(~np.isfinite(profile.time_law.dt)))
        raise TppError(ErrorKind.TORQUE_INFEASIBLE, 'the arm cannot move off this point '
                       'within its limits', s=rows.s[k])


class _Outranked(Exception):
    """A branch's plan stopped before its refinement: it cannot be the fastest (``auto``)."""

    def __init__(self, cycle_time: float):
        super().__init__(cycle_time)
        self.cycle_time = cycle_time


def _stages(robot, points, options: PlanOptions, timings: dict, refine: bool = True,
            build=None, admit=None, grid=None):
    """Path, joint path, reduced dynamics and the profile, refined unless told not to.

    The joint path is options.branch's (:meth:`JointPath.build`), or ``build``'s (see
    :func:`plan_joint_path`). ``admit(cycle time, largest row error)``, if given, is asked
    before each refinement of a grid whose profile is not yet accurate; where it says no,
    :class:`_Outranked` is raised with that grid's cycle time (``auto`` stops there a branch
    that cannot be the fastest instead of refining it). ``grid``: the grid to plan on, if
    not the path's uniform one of options.grid_points intervals (not cached).
    """
    clock = time.perf_counter()
    given_grid = grid

    def lap(name):
        nonlocal clock
        now = time.perf_counter()
        timings[name] = timings.get(name, 0.0) + (now - clock) * 1e3
        clock = now

    def build_state():
        path = points if isinstance(points, (Path, PosePath)) else \
            task_path(robot, points, options.orientation)
        grid = path.grid(options.grid_points) if given_grid is None else given_grid
        lap('path')
        if build is None:
            joint_path, samples = JointPath.build(robot, path, grid.s, options.branch,
                                                  grid.piece)
        else:
            joint_path, samples = build(robot, path, grid.s, grid.piece)
        lap('kinematics')
        # One call: the reduced dynamics cut a long grid into even chunks themselves.
        m, b, g = robot.kinematics.reduced_dynamics(samples.q, samples.dq, samples.ddq,
                                                    fr=samples.chain)
        lap('dynamics')
        return path, grid, joint_path, samples, m, b, g

    # A repeated request (same robot, points, grid, branch and orientation) reuses all of
    # that (a path of another kind, such as the approach's joint-space line, is not
    # cached).
    path, grid, joint_path, samples, m, b, g = build_state() if given_grid is not None else \
        plan_cache.initial_state(robot, points, options.grid_points,
                                 f'{options.branch}|{options.orientation}', build_state)
    lap('cache')
    state = _GridState(grid, samples, m, b, g)
    state, rows, profile = _plan_profile_or_refine(robot, joint_path, state, options)
    stage = 'phase_plane'               # the accuracy check counts with the plan it checks
    for _ in range(REFINE_ROUNDS if refine else 0):
        error = interval_error(rows, profile)
        lap(stage)
        stage = 'refinement'
        if error.max() <= ROW_ERROR_TOL:
            break
        if admit is not None and not admit(float(profile.cycle_time), float(error.max())):
            raise _Outranked(float(profile.cycle_time))
        # Interpolation error falls as h^2, the bulge of x as h: split by the larger need.
        need = error / ROW_ERROR_TOL
        split = np.where(need > 1.0, np.ceil(np.minimum(need, MAX_SPLIT)), 1).astype(int)
        coarse = (state.grid.s, profile.x)
        state = _refine(robot, joint_path, state, split)
        state, rows, profile = _plan_profile_or_refine(robot, joint_path, state, options,
                                                       coarse)
    lap(stage)
    return path, joint_path, state, rows, profile


def _pose_shaped(points) -> bool:
    """Whether ``points`` look like poses (k, 7) (anything unreadable: no, checked later)."""
    if isinstance(points, Path):
        return False
    try:
        return np.shape(points)[-1:] == (7,)
    except (TypeError, ValueError):
        return False


def plan_request(robot: RobotModel, points, options: PlanOptions | None = None,
                 optimize=None):
    """Plan one request as the node and the CLI take it: ``(plan, design)``.

    ``points``: control points (k, 3) or a Path, or control poses (k, 7) or a PosePath
    (see :func:`task_path` and ``PlanOptions.orientation``).

    ``optimize``: None (or False) plans the path through ``points`` as given (``design`` is
    None); a :class:`tpp_ros.path_design.DesignOptions` (or True for its defaults) first
    moves the inner control points for the least cycle time (:func:`tpp_ros.path_design.
    optimize_control_points`): ``plan`` is then the optimised path's and ``design`` the
    :class:`~tpp_ros.path_design.PathDesign` with the guess's time beside it. With a start
    configuration the design keeps to the branch the arm is on at the path start (the end
    points stay where they are, so does that branch's start) and ``plan`` is the optimised
    path from the start configuration (an approach prepended if asked for), ``design`` the
    path's alone. Raises TppError like :func:`plan_path`.
    """
    if optimize is None or optimize is False:
        return plan_path(robot, points, options), None
    if isinstance(points, PosePath) or _pose_shaped(points):
        raise TppError('invalid_input', 'path optimisation moves control points (positions, '
                       'for 3-joint arms); it does not take poses')
    from tpp_ros.path_design import DesignOptions, optimize_control_points   # it imports us
    design_options = DesignOptions() if optimize is True else optimize
    options = (options or PlanOptions()).validated()
    if options.start_configuration is None:
        design = optimize_control_points(robot, points, options, design_options)
        return design.plan, design
    from tpp_ros.approach import plan_from_configuration   # it imports us
    guess = plan_path(robot, points, options)        # the branch from the start configuration
    path_options = replace(options, branch=guess.joint_path.branch, start_configuration=None)
    design = optimize_control_points(robot, points, path_options, design_options)
    return plan_from_configuration(robot, design.plan.path, options), design
