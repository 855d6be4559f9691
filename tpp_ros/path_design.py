"""Optimal design of the path itself: the inner control points that minimise the cycle time.

Given the end points (the first and last control point, fixed) and a starting guess for the
inner ones, :func:`optimize_control_points` moves the inner control points of a cubic Bezier
(or of a composite Bezier of 3n+1 points) so that the time-optimal cycle time along the path
is least, subject to

- the whole path reachable on one IK branch, away from singularities, inside the joint limits
  (the planner's own checks: a candidate that fails them is infeasible);
- the torque limits (and the model's velocity/acceleration limits): the cycle time is that of
  the time-optimal profile within them;
- optionally a box in the base frame that the free control points must stay in.

**Objective.** The cycle time of a candidate is the phase-plane optimum on a coarse grid
(``search_grid`` intervals, without the planner's refinement rounds and without sampling
the trajectory: about 3 ms), which ranks candidates like the full grid does (the cycle time
converges as h^2: on the paper's example the 150-interval times of the Bezier, the line and
the optimum are within 1e-4 relative of the 1000-interval ones, far below the differences
the search resolves; ``test/test_path_design.py`` checks the ranking). The answer is planned
again by :func:`tpp_ros.planner.plan_path` on the full grid and its time reported there.

**Method.** The objective is noise-free but not smooth: it has kinks wherever the set of
saturated joints or the switching structure of the profile changes, and it is undefined
(infeasible) outside the reachable, in-limits region. Finite-difference gradients across the
kinks mislead gradient methods, so derivative-free methods are used. The landscape has
several local minima, one per pattern of saturated joints (on the paper's example 0.593 s
to 0.61 s: joints 2 and 1 take turns at their torque limits), and the deepest lies in a
narrow, kinked valley: local runs from the guess or the line stop at 0.597-0.604 s there.
So, for a single cubic (6 free coordinates, GLOBAL_MAX_COORDINATES), a short global phase
comes first: ``scipy.optimize.differential_evolution`` (best/1/bin, crossover 0.9, dithered
mutation 0.5-1), seeded (``DesignOptions.seed``: the result is deterministic), a Latin
hypercube population of 18 in +-0.4 chord lengths around the chord points (cut to the box),
half of the default 400 evaluations (10 generations); then Nelder-Mead (adaptive, initial
simplex 10 % of the chord) from its best point with the other half: it follows the valley
where COBYQA's quadratic models stall (from the same points COBYQA stopped 0.3-0.4 % short).
On the paper's example this reaches 0.5932 s, 0.02 % above the 0.5931 s a differential
evolution of 5500 evaluations (20 s) found; from the straight line as the guess as well (the
global phase does not start from the guess). It depends on the seed: with seeds 0-11, 3
reach 0.5931-0.5933 s and 9 stop in the next basins, 0.597-0.602 s (benchmarks/
bench_optimize.py ``--seeds``); longer phases are more reliable (450 evaluations: 5 of 12
seeds; 600: 6 of 8; 900: 7 of 8) but at or over the 2 s aimed at. With more free
coordinates (composite paths) the population and the generations it needs grow with the
dimension beyond the budget, and there the search is local as before: COBYQA
(``scipy.optimize.minimize(method='COBYQA', bounds=...)``, Powell's trust-region method
on quadratic interpolation models; it honours the box bounds exactly) from the guess and
from the straight line, 240 evaluations shared, initial trust region 10 % of the chord,
final 0.03 %; on the paper's Bezier that local search alone reached 0.5974 s
(bounded Nelder-Mead 0.6018 s, Powell 0.6039 s; Nelder-Mead from the guess stalled at 0.76 s
on the test case ``random_zero_inertia`` where COBYQA found 0.31 s). ``DesignOptions.method``
sets the local method of both cases. The answer is a good local optimum, not a certified
global one. The best few distinct candidates (by the search time) are planned on the full
grid and the fastest that plans is kept: the coarse grid can misjudge a path (a handle
almost on an end point, say). Infeasible candidates get a finite penalty,
``start time x (2 + fraction of the path beyond the failure)``, worse than every feasible
point but graded, so that the search is pulled back towards feasibility instead of seeing a
wall of inf.

**Parameterisation.** Each free control point k is ``c_k + L z_k``: ``c_k`` its place on the
chord (evenly spaced from the first to the last point), L the chord length, ``z_k`` three
dimensionless numbers; z = 0 is the straight line. The box maps to bounds on z. At a smooth
junction of a composite Bezier (no corner in the starting guess) the outgoing handle is tied
to the incoming one (collinear through the junction, the guess's length ratio), so the path
stays smooth and the arm need not stop there; corners of the guess stay free. The junctions
themselves (points 3, 6, ... of a composite path: the via-points the user chose) stay where
they are unless ``free_junctions`` is set; the second start is then not the chord but
straight strokes between them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import time

import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import qmc

from tpp_ros.errors import TppError
from tpp_ros.path import path_from_points
from tpp_ros.planner import MIN_GRID_POINTS, optimal_cycle_time, Plan, plan_path, PlanOptions
from tpp_ros.robot.model import RobotModel

#: Grid intervals of the objective during the search.
DEFAULT_SEARCH_GRID = 150
#: Objective evaluations allowed in the search (about 3-4 ms each on the paper's example):
#: with the global phase, and without it (more free coordinates than it takes).
DEFAULT_MAX_EVALUATIONS = 400
LOCAL_MAX_EVALUATIONS = 240
#: Share of the evaluations the global phase may use (the local runs get the rest).
GLOBAL_SHARE = 0.5
#: Half-width of the global phase's box around the chord points, as a fraction of the chord.
GLOBAL_HALF_WIDTH = 0.4
#: Global-phase population per free coordinate, and the least number of generations that
#: make the phase worth its evaluations (below that the budget goes to the local runs).
POPULATION_PER_COORDINATE = 3
MIN_GENERATIONS = 5
#: The global phase runs only up to this many free coordinates (the two inner points of a
#: single cubic): the population grows with the dimension and so do the generations it
#: needs, and within the budget it was no better than the local runs on a composite path
#: of 9 coordinates (see benchmarks/bench_optimize.py).
GLOBAL_MAX_COORDINATES = 6
#: Crossover probability of the global phase: high, the coordinates interact strongly.
CROSSOVER = 0.9
#: Seed of the global phase: the search is deterministic.
DEFAULT_SEED = 0
#: Methods accepted by :func:`optimize_control_points`.
METHODS = ('Nelder-Mead', 'Powell', 'COBYQA')
#: The local method by default: from the guess and the line (no global phase) COBYQA, after
#: the global phase Nelder-Mead, which follows the narrow valley the global phase lands in
#: where COBYQA's quadratic models stall (measured on the paper's example).
LOCAL_METHOD = 'COBYQA'
POLISH_METHOD = 'Nelder-Mead'
#: The name of the global phase in PathDesign.method.
GLOBAL_METHOD = 'differential evolution'
#: Initial simplex / step size, as a fraction of the chord length.
INITIAL_STEP = 0.1
#: Convergence tolerance on the control points, as a fraction of the chord length.
POINT_TOL = 3e-4
#: Convergence tolerance on the cycle time, s.
TIME_TOL = 1e-5
#: A full-grid time must beat the guess by this fraction to count as faster (the full grid's
#: own discretisation error is about 2e-6): a flat valley does not move the answer.
MIN_IMPROVEMENT = 1e-5
#: Candidates planned on the full grid at the end, and how far apart (fraction of the chord,
#: largest coordinate) they must be to count as distinct.
FULL_GRID_CANDIDATES = 3
DISTINCT = 0.01


@dataclass(frozen=True)
class PathDesign:
    """The result of :func:`optimize_control_points`; times are on the full grid, s."""

    points: np.ndarray             # the optimised control points, (n, 3), m
    cycle_time: float              # their time-optimal cycle time on the full grid
    start_points: np.ndarray       # the starting guess (clipped into the box), (n, 3)
    start_cycle_time: float        # its cycle time on the full grid
    plan: Plan                     # the full-grid plan of ``points``
    start_plan: Plan               # the full-grid plan of ``start_points``
    evaluations: int               # objective evaluations in the search (coarse grid)
    wall_time: float               # s, the whole call (search and both full-grid plans)
    method: str
    search_grid: int
    grid_points: int
    search_cycle_time: float       # the optimum's time on the search grid
    message: str = ''
    clipped: bool = False          # the guess was moved into the box (start_points differ)
    history: list = field(default_factory=list, repr=False)   # (evaluation, best time)

    @property
    def improvement(self) -> float:
        """Start time minus optimised time, s (>= 0)."""
        return self.start_cycle_time - self.cycle_time

    def summary(self) -> dict:
        """Plain-number summary for JSON and status messages."""
        return {'points': self.points.tolist(), 'cycle_time': self.cycle_time,
                'start_points': self.start_points.tolist(),
                'start_cycle_time': self.start_cycle_time, 'start_clipped': self.clipped,
                'evaluations': self.evaluations,
                'wall_time': self.wall_time, 'method': self.method,
                'search_grid': self.search_grid, 'grid_points': self.grid_points,
                'search_cycle_time': self.search_cycle_time}


def search_cycle_time(robot: RobotModel, points, grid_points: int = DEFAULT_SEARCH_GRID,
                      branch: str = 'auto') -> float:
    """Return the time-optimal cycle time along ``points`` on a grid, without refinement.

    :func:`tpp_ros.planner.optimal_cycle_time`: the planner's stages up to the profile, with
    neither the accuracy refinement nor the sampled trajectory; the cheap objective of the
    search. Raises TppError like the planner.
    """
    options = PlanOptions(grid_points=grid_points, branch=branch, conventional=False)
    return optimal_cycle_time(robot, points, options)


def search_objective(robot: RobotModel, points, reference: float,
                     grid_points: int = DEFAULT_SEARCH_GRID, branch: str = 'auto') -> float:
    """Return the search's objective: the cycle time, or a finite penalty if infeasible.

    The penalty is ``reference x (2 + v)``, v in [0, 1] the fraction of the path beyond the
    point where the candidate fails (1 if the failure has no place): worse than any feasible
    candidate near the reference, finite and graded.
    """
    try:
        return search_cycle_time(robot, points, grid_points, branch)
    except TppError as exc:
        return reference * (2.0 + _violation(exc, points))


class _Layout:
    """Which control points are free, which are tied, and the map z <-> points."""

    def __init__(self, points: np.ndarray, free_junctions: bool = False):
        self.count = len(points)
        self.first, self.last = points[0].copy(), points[-1].copy()
        chord = self.last - self.first
        self.length = float(np.linalg.norm(chord))
        if self.length < 1e-9:
            raise TppError('invalid_input', 'the first and last control points coincide: the '
                           'chord that scales the path design has zero length')
        frac = np.linspace(0.0, 1.0, self.count)
        self.base = self.first + frac[:, None] * chord
        self.ties = {}          # outgoing handle index -> (junction index, length ratio)
        if self.count >= 7:
            path = path_from_points(points)
            for k, corner in enumerate(path.stop_junctions, start=1):
                j = 3 * k
                if corner:
                    continue
                inc = np.linalg.norm(points[j] - points[j - 1])
                out = np.linalg.norm(points[j + 1] - points[j])
                if inc > 1e-12 and out > 1e-12:
                    self.ties[j + 1] = (j, out / inc)
        # the junctions (every third point) are the user's via-points: fixed unless freed
        self.free = [i for i in range(1, self.count - 1)
                     if i not in self.ties and (free_junctions or i % 3)]
        self.fixed = points.copy()      # the points that do not move keep the guess's place
        # the straight start: the chord, or with fixed junctions straight strokes between them
        self.straight = self.base.copy()
        if not free_junctions and self.count > 4:
            for k in range(0, self.count - 1, 3):
                a, b = points[k], points[k + 3]
                self.straight[k:k + 4] = a + np.linspace(0.0, 1.0, 4)[:, None] * (b - a)

    def encode(self, points: np.ndarray) -> np.ndarray:
        return ((points[self.free] - self.base[self.free]) / self.length).ravel()

    def decode(self, z: np.ndarray) -> np.ndarray:
        pts = self.fixed.copy()
        pts[self.free] = self.base[self.free] + self.length * np.asarray(z).reshape(-1, 3)
        for i, (j, ratio) in sorted(self.ties.items()):
            pts[i] = pts[j] + ratio * (pts[j] - pts[j - 1])
        return pts

    def bounds(self, box):
        """Bounds on z from a base-frame box ((3,) lo, (3,) hi), or None."""
        if box is None:
            return None
        lo, hi = (np.broadcast_to(np.asarray(v, dtype=float), (3,)) for v in box)
        base = self.base[self.free]
        zlo = ((lo - base) / self.length).ravel()
        zhi = ((hi - base) / self.length).ravel()
        return list(zip(zlo, zhi))


def _start_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    path_from_points(pts)   # validates: 2, 4 or 3n+1 finite points, not degenerate
    if len(pts) == 2:       # a line: its cubic Bezier (control points at thirds)
        ends = pts
        pts = pts[0] + np.linspace(0.0, 1.0, 4)[:, None] * (pts[1] - pts[0])
        pts[-1] = ends[-1]  # exactly as given (not pts[0] + (pts[1] - pts[0]))
    return pts


def _check_box(box):
    if box is None:
        return None
    try:
        lo, hi = (np.broadcast_to(np.asarray(v, dtype=float), (3,)) for v in box)
    except (TypeError, ValueError):
        raise TppError('invalid_input', 'box must be (lower corner, upper corner), each x, y, '
                       'z in m') from None
    if not (np.isfinite(lo).all() and np.isfinite(hi).all() and (lo <= hi).all()):
        raise TppError('invalid_input', f'box lower corner {lo.tolist()} must be finite and '
                       f'not above the upper corner {hi.tolist()}')
    return lo, hi


def _check_fixed_in_box(points: np.ndarray, layout: _Layout, box) -> None:
    """Refuse a box that leaves out a point that stays fixed: the path could not keep to it.

    The fixed points are the end points and, unless freed, the junctions.
    """
    if box is None:
        return
    lo, hi = box
    last = len(points) - 1
    for k in range(len(points)):
        if k in layout.free or k in layout.ties:
            continue
        if not ((points[k] >= lo) & (points[k] <= hi)).all():
            name = {0: 'first control point', last: 'last control point'}.get(
                k, f'junction point {k}')
            raise TppError('invalid_input', f'the {name} {points[k].tolist()} lies outside '
                           f'the box {lo.tolist()} .. {hi.tolist()}; it stays fixed: widen '
                           'the box to hold it')


@dataclass(frozen=True)
class DesignOptions:
    """How :func:`optimize_control_points` searches; the plans themselves take PlanOptions."""

    box: tuple | None = None       # (lower, upper) corners, base frame, m, for free points
    free_junctions: bool = False   # also move the junctions (points 3, 6, ...) of a composite
    search_grid: int = DEFAULT_SEARCH_GRID
    method: str | None = None      # of the local runs; None: LOCAL_METHOD or POLISH_METHOD
    max_evaluations: int | None = None   # None: DEFAULT_ or LOCAL_MAX_EVALUATIONS
    from_line: bool = True         # also search from the straight line (or strokes)
    time_limit: float | None = None   # s; None for no limit
    global_phase: bool = True      # a short differential evolution first (small dimension)
    seed: int = DEFAULT_SEED       # of the global phase

    def validated(self) -> 'DesignOptions':
        """Return self, or raise TppError('invalid_input') naming the bad option."""
        if self.method is not None and self.method not in METHODS:
            raise TppError('invalid_input', f'unknown optimisation method {self.method!r}; '
                           f'choose one of {list(METHODS)}')
        if self.search_grid < MIN_GRID_POINTS or (self.max_evaluations is not None
                                                  and self.max_evaluations < 1):
            raise TppError('invalid_input', f'search_grid must be >= {MIN_GRID_POINTS}, '
                           'max_evaluations >= 1')
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0 \
                or seed >= 2 ** 64:
            raise TppError('invalid_input', 'the search seed must be an integer in '
                           f'0 .. 2^64 - 1, not {str(seed)[:40]!r}')
        if not isinstance(self.global_phase, (bool, np.bool_)):
            raise TppError('invalid_input', 'global_phase must be true or false')
        return self


def optimize_control_points(robot: RobotModel, points, options: PlanOptions | None = None,
                            design: DesignOptions | None = None) -> PathDesign:
    """Move the inner control points to minimise the time-optimal cycle time.

    ``points``: the starting guess, 4 points (cubic Bezier), 3n+1 (composite) or 2 (the
    straight line, as a cubic with its inner points at the thirds); its first and last point
    stay fixed, and so do the junctions of a composite path (points 3, 6, ...: the user's
    via-points) unless ``design.free_junctions``. ``options``: how the guess and the answer
    are planned (grid, branch, sample period, trapezoid); motions are from rest to rest.
    ``design`` (:class:`DesignOptions`): ``box``, optional (lower, upper) corners in the
    base frame, m, for the free control points (the guess is clipped into it; ``clipped`` in
    the result says whether that moved it; fixed points outside the box are refused); the
    search runs on ``search_grid`` intervals with at most ``max_evaluations`` objective
    evaluations (None: DEFAULT_MAX_EVALUATIONS with the global phase, LOCAL_MAX_EVALUATIONS
    without); with at most GLOBAL_MAX_COORDINATES free coordinates and ``global_phase``, a
    seeded (``seed``) differential evolution first and Nelder-Mead from its best (unless
    ``method``); otherwise, or if that best is no faster than the guess, local runs (COBYQA
    unless ``method``) from the guess and, if ``from_line``, from the straight line (unless
    the guess is the line; with fixed junctions, from straight strokes between them);
    ``time_limit`` stops the search after that many seconds (the best point so far is
    taken; the result then depends on the machine's speed). The answer and the guess are
    planned with ``options`` and the answer is never slower there than the guess (if the
    search found nothing faster than it by MIN_IMPROVEMENT, the guess is returned).
    Raises TppError if an option is bad or the guess itself cannot be planned.
    """
    clock = time.perf_counter()
    options = (options or PlanOptions()).validated()
    design = (design or DesignOptions()).validated()
    if options.start_speed or options.end_speed:
        raise TppError('invalid_input', 'path optimisation plans from rest to rest: '
                       'start_speed and end_speed must be 0')
    box = _check_box(design.box)
    start = _start_points(points)
    layout = _Layout(start, design.free_junctions)
    _check_fixed_in_box(start, layout, box)
    bounds = layout.bounds(box)
    z0 = layout.encode(start)
    clipped = False
    if bounds is not None:
        inside = np.clip(z0, [b[0] for b in bounds], [b[1] for b in bounds])
        clipped = not np.array_equal(inside, z0)
        if clipped:
            z0, start = inside, layout.decode(inside)
    # The path alone from rest (plan_request prepends an approach); the search stays on the
    # guess's branch (auto: the fastest for the guess).
    options = replace(options, start_configuration=None)
    start_plan = plan_path(robot, start, options)     # the guess must be plannable
    branch = start_plan.joint_path.branch
    search = _Search(robot, layout, design, branch, clock)
    search.reference = search_cycle_time(robot, start, design.search_grid, branch)
    search.history.append((0, search.reference))
    messages = search.run(z0, bounds)
    chosen_plan, chosen, search_time = _best_on_full_grid(robot, layout, search, start_plan,
                                                          start, options)
    return PathDesign(points=chosen, cycle_time=chosen_plan.cycle_time, start_points=start,
                      start_cycle_time=start_plan.cycle_time, plan=chosen_plan,
                      start_plan=start_plan, evaluations=search.evaluations,
                      wall_time=time.perf_counter() - clock, method=search.method_name,
                      search_grid=design.search_grid, grid_points=options.grid_points,
                      search_cycle_time=search_time, message='; '.join(messages),
                      clipped=clipped, history=search.history)


class _Search:
    """The objective on the search grid (cached, counted, timed) and the runs from each start."""

    def __init__(self, robot, layout: _Layout, design: DesignOptions, branch: str, clock):
        self.robot, self.layout, self.design, self.branch = robot, layout, design, branch
        self.clock = clock
        self.reference = np.inf          # the guess's search time: the penalty's scale
        self.evaluations = 0
        self.cache = {}
        self.history = []                # (evaluation, best time so far)
        self.method_name = ''            # what ran, for PathDesign.method
        self.budget = 0                  # evaluations allowed (DesignOptions or the default)

    def objective(self, z) -> float:
        key = _key(z)
        if key in self.cache:
            return self.cache[key]
        limit = self.design.time_limit
        if limit is not None and time.perf_counter() - self.clock > limit:
            raise _OutOfTime
        self.evaluations += 1
        value = search_objective(self.robot, self.layout.decode(z), self.reference,
                                 self.design.search_grid, self.branch)
        self.cache[key] = value
        if value < self.history[-1][1]:
            self.history.append((self.evaluations, value))
        return value

    def run(self, z0: np.ndarray, bounds) -> list:
        """Search globally (if the dimension allows), then locally; return the messages.

        With a global phase the local run (POLISH_METHOD unless ``design.method``) starts
        from its best point; without one, or if that is no better than the guess, the local
        runs (LOCAL_METHOD unless ``design.method``) start from the guess and the straight
        start and share the evaluations left.
        """
        design = self.design
        wants_global = design.global_phase and len(z0) <= GLOBAL_MAX_COORDINATES
        self.budget = design.max_evaluations or (DEFAULT_MAX_EVALUATIONS if wants_global
                                                 else LOCAL_MAX_EVALUATIONS)
        messages = []
        found = None
        if wants_global:
            try:
                found = self.global_phase(z0, bounds)
            except _OutOfTime:
                self.method_name = GLOBAL_METHOD
                return ['global phase: stopped at the time limit']
        if found is not None:
            best = self.cache[_key(found)]
            messages.append(f'global phase: {self.evaluations} evaluations, best {best:.4f} s '
                            'on the search grid')
        if found is not None and best < self.reference:
            method = design.method or POLISH_METHOD
            self.method_name = f'{GLOBAL_METHOD}, then {method}'
            starts = [(found, 'the global best')]
        else:
            method = self.method_name = design.method or LOCAL_METHOD
            if found is not None:
                self.method_name = f'{GLOBAL_METHOD}, then {method}'
            starts = [(z0, 'the guess')]
            line = self.layout.encode(self.layout.straight)
            if design.from_line and not np.allclose(z0, line, atol=POINT_TOL):
                if bounds is not None:
                    line = np.clip(line, [b[0] for b in bounds], [b[1] for b in bounds])
                starts.append((line, 'the line'))
        for k, (z, where) in enumerate(starts):
            budget = (self.budget - self.evaluations) // (len(starts) - k)
            if budget <= len(z0) + 1:
                break
            try:
                result = _minimise(self.objective, z, bounds, method, budget)
            except _OutOfTime:
                messages.append(f'{method} from {where}: stopped at the time limit')
                break
            messages.append(f'{method} from {where}: {result.message}')
        return messages

    def global_phase(self, z0: np.ndarray, bounds):
        """Run a short differential evolution in the box around the chord; return its best.

        Returns None (no evaluation spent) when the budget allows fewer than MIN_GENERATIONS
        generations or the box is flat in a coordinate. The population is a seeded Latin
        hypercube of POPULATION_PER_COORDINATE x n points in +-GLOBAL_HALF_WIDTH chord
        lengths around the chord points, cut to the box; it gets GLOBAL_SHARE of the budget.
        The guess is not put into it: the best-member strategy would then converge on the
        guess's basin, which is what the local run from the guess finds anyway.
        """
        n = len(z0)
        population = POPULATION_PER_COORDINATE * n
        generations = int(GLOBAL_SHARE * self.budget) // population - 1
        if generations < MIN_GENERATIONS:
            return None
        lo, hi = np.full(n, -GLOBAL_HALF_WIDTH), np.full(n, GLOBAL_HALF_WIDTH)
        if bounds is not None:
            box_lo, box_hi = np.array(bounds).T
            lo, hi = np.maximum(lo, box_lo), np.minimum(hi, box_hi)
            far = lo >= hi        # the box lies beyond the global box here: search the box
            lo[far], hi[far] = box_lo[far], box_hi[far]
            if (lo >= hi).any():  # a flat box: nothing to search globally in that coordinate
                return None
        seed = self.design.seed
        sample = qmc.LatinHypercube(n, rng=np.random.default_rng(seed)).random(population)
        result = differential_evolution(self.objective, list(zip(lo, hi)), maxiter=generations,
                                        init=lo + (hi - lo) * sample, polish=False, tol=0.0,
                                        mutation=(0.5, 1.0), recombination=CROSSOVER,
                                        rng=np.random.default_rng(seed))
        return result.x


def _key(z) -> tuple:
    """Return the cache key of a point (rounded: the same point, the same key)."""
    return tuple(np.round(z, 12))


def _best_on_full_grid(robot, layout, search: _Search, start_plan, start, options):
    """Plan the best few distinct candidates (by the coarse time) on the full grid.

    Up to FULL_GRID_CANDIDATES candidates, each at least DISTINCT apart (chord fractions,
    largest coordinate) from the ones before, are planned; the fastest that plans wins if it
    beats the guess by MIN_IMPROVEMENT (the coarse grid can misjudge a path, e.g. one with a
    handle almost on an end point). Otherwise the guess stays. Returns (plan, points, search
    time).
    """
    ranked = sorted((v, k) for k, v in search.cache.items() if v < search.reference)
    chosen = []
    for value, key in ranked:
        z = np.array(key)
        if all(np.abs(z - other).max() > DISTINCT for _, other in chosen):
            chosen.append((value, z))
            if len(chosen) == FULL_GRID_CANDIDATES:
                break
    best = (start_plan, start, search.reference)
    for value, z in chosen:
        candidate = layout.decode(z)
        try:
            plan = plan_path(robot, candidate, options)
        except TppError:
            continue
        if plan.cycle_time < min(start_plan.cycle_time * (1.0 - MIN_IMPROVEMENT),
                                 best[0].cycle_time):
            best = (plan, candidate, value)
    return best


class _OutOfTime(Exception):
    """The search's time limit has passed."""


def _violation(error: TppError, points) -> float:
    """How badly a candidate fails, in [0, 1]: the fraction of the path beyond the failure.

    The path length is measured on the control polygon (an upper bound of the curve's), so
    that it is known even for a candidate whose path cannot be built.
    """
    if error.s is None:
        return 1.0
    polygon = float(np.linalg.norm(np.diff(np.asarray(points, dtype=float), axis=0),
                                   axis=1).sum())
    return float(np.clip(1.0 - error.s / max(polygon, 1e-12), 0.0, 1.0))


def _minimise(objective, z0, bounds, method, budget):
    n = len(z0)
    if method == 'Nelder-Mead':
        simplex = np.repeat(z0[None], n + 1, axis=0)
        for i in range(n):
            step = INITIAL_STEP
            if bounds is not None and z0[i] + step > bounds[i][1]:
                step = -step      # stay inside the box
            simplex[i + 1, i] += step
        if bounds is not None:
            lo, hi = np.array(bounds).T
            simplex = np.clip(simplex, lo, hi)
        return minimize(objective, z0, method='Nelder-Mead', bounds=bounds,
                        options={'initial_simplex': simplex, 'maxfev': budget,
                                 'xatol': POINT_TOL, 'fatol': TIME_TOL, 'adaptive': True})
    if method == 'Powell':
        return minimize(objective, z0, method='Powell', bounds=bounds,
                        options={'maxfev': budget, 'xtol': POINT_TOL, 'ftol': 1e-5,
                                 'direc': INITIAL_STEP * np.eye(n)})
    return minimize(objective, z0, method='COBYQA', bounds=bounds,
                    options={'maxfev': budget, 'initial_tr_radius': INITIAL_STEP,
                             'final_tr_radius': POINT_TOL})
