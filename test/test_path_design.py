"""Optimal design of the path (tpp_ros.path_design): the inner control points for least time.

(a) on the paper's example the optimum is faster than its starting guess (the paper's Bezier)
    and than the straight line, and its motion respects the joint and torque limits when
    re-checked by Lagrange-Euler dynamics on a 10x finer resampling;
(b) the coarse search grid ranks candidate paths like the full grid;
(c) a Cartesian robot where the straight line is optimal (proved and checked numerically):
    from the line the line comes back, from a curved guess the search returns to the line;
(d) a box bounds the control points, composite Beziers stay smooth, bad input is refused.
"""

from __future__ import annotations

import functools

import numpy as np
from planning_fixtures import CASES, ROBOT, torque_excess
import pytest

from tpp_ros import paper
from tpp_ros.errors import TppError
from tpp_ros.path import BezierPath
from tpp_ros.path_design import DEFAULT_MAX_EVALUATIONS, DesignOptions, \
    GLOBAL_MAX_COORDINATES, LOCAL_MAX_EVALUATIONS, optimize_control_points, \
    search_cycle_time, search_objective
from tpp_ros.planner import DEFAULT_GRID_POINTS, DEFAULT_SAMPLE_PERIOD, plan_path, \
    plan_request, PlanOptions
from tpp_ros.reference import lagrange_euler
from tpp_ros.robot.model import robot_from_dict
from tpp_ros.sampling import evaluate_trajectory, sample_times

TORQUE_TOL = 1e-3          # relative to the limit, on the 10x finer resampling


def optimize(robot, points, grid_points=DEFAULT_GRID_POINTS, **design):
    """Return optimize_control_points on ``grid_points`` (no trapezoid), DesignOptions(design)."""
    return optimize_control_points(robot, points,
                                   PlanOptions(grid_points=grid_points, conventional=False),
                                   DesignOptions(**design))


@functools.lru_cache(maxsize=None)
def paper_design():
    """Return the optimised paper example, default settings (computed once)."""
    return optimize(ROBOT, paper.CONTROL_POINTS)


@functools.lru_cache(maxsize=None)
def full_time(points_key):
    """Return the full-grid cycle time of the flattened control points (cached)."""
    points = np.array(points_key).reshape(-1, 3)
    return plan_path(ROBOT, points, PlanOptions(conventional=False)).cycle_time


def _key(points):
    """Return hashable flattened control points."""
    return tuple(np.asarray(points, dtype=float).ravel())


# ---------------------------------------------------------------------------------------------
# (a) the paper's example


def test_paper_optimum_beats_the_bezier_and_the_line():
    design = paper_design()
    bezier = full_time(_key(paper.CONTROL_POINTS))
    line = full_time(_key(paper.CONTROL_POINTS[[0, 3]]))
    assert design.start_cycle_time == pytest.approx(bezier, rel=1e-12)
    assert design.cycle_time <= design.start_cycle_time
    # Not only no slower: clearly faster than both (0.660 s and 0.681 s; found 0.5932 s).
    assert design.cycle_time < 0.95 * bezier
    assert design.cycle_time < 0.95 * line
    # The time reported is the full-grid plan of the returned points.
    assert design.cycle_time == pytest.approx(full_time(_key(design.points)), rel=1e-12)
    assert design.plan.options.grid_points == 1000
    # End points fixed.
    np.testing.assert_array_equal(design.points[[0, -1]], paper.CONTROL_POINTS[[0, -1]])
    assert 0 < design.evaluations <= DEFAULT_MAX_EVALUATIONS
    assert design.method == 'differential evolution, then Nelder-Mead'
    assert 'global phase' in design.message


def test_paper_optimum_is_within_a_thousandth_of_the_global_search():
    """Issue 14: a long differential evolution (5500 evaluations) found 0.5931 s; within 0.1 %.

    On the full grid, the user's options: the time of the plan returned.
    """
    design = paper_design()
    assert design.cycle_time <= 0.5937
    assert design.plan.options.grid_points == DEFAULT_GRID_POINTS
    # the optimum of issue 14: the first handle pulled towards the base and down, the second
    # out and back (r1 = (0.263, -0.154, -0.196), r2 = (0.531, -0.136, 0.189))
    np.testing.assert_allclose(design.points[1:3], [[0.263, -0.154, -0.196],
                                                    [0.531, -0.136, 0.189]], atol=0.02)


def test_paper_optimum_respects_torque_and_joint_limits_on_a_finer_resampling():
    """Lagrange-Euler torques on a 10x finer resampling within 0.1 %; joints in their limits."""
    plan = paper_design().plan
    law = plan.profile.time_law
    tr = evaluate_trajectory(plan.joint_path, law,
                             sample_times(law.duration, DEFAULT_SAMPLE_PERIOD / 10))
    tau = lagrange_euler.inverse_dynamics(ROBOT, tr.q, tr.qd, tr.qdd)
    excess = torque_excess(ROBOT, tau)
    assert excess.max() < TORQUE_TOL, excess.max(axis=0)
    assert excess.max() > -1e-3          # time-optimal: some joint at its limit
    assert (tr.q >= ROBOT.position_min - 1e-12).all()
    assert (tr.q <= ROBOT.position_max + 1e-12).all()
    # The path is followed: the end point is where the optimised curve says.
    p = BezierPath(paper_design().points).evaluate(tr.s)[0]
    np.testing.assert_allclose(tr.p, p, atol=1e-9)


@pytest.mark.parametrize('name', ['random_tangent', 'random_zero_inertia'])
def test_optimum_is_never_slower_than_its_start(name):
    design = optimize(ROBOT, CASES[name], max_evaluations=80, from_line=False)
    assert design.start_cycle_time == pytest.approx(full_time(_key(CASES[name])), rel=1e-12)
    assert design.cycle_time <= design.start_cycle_time
    assert design.cycle_time == pytest.approx(full_time(_key(design.points)), rel=1e-12)


def test_from_the_line_the_global_phase_finds_the_same_optimum():
    """The global phase does not start from the guess: the straight line ends up as well."""
    design = optimize(ROBOT, paper.CONTROL_POINTS[[0, 3]])
    assert design.start_cycle_time == pytest.approx(full_time(_key(paper.CONTROL_POINTS[[0, 3]])),
                                                    rel=1e-12)
    assert design.cycle_time <= 0.5937
    np.testing.assert_allclose(design.points, paper_design().points, atol=0.02)


# ---------------------------------------------------------------------------------------------
# (b) the coarse grid of the search ranks paths like the full grid


def test_search_grid_ranks_paths_like_the_full_grid():
    rng = np.random.default_rng(3)
    candidates = [paper.CONTROL_POINTS, paper.CONTROL_POINTS[[0, 3]], paper_design().points]
    for _ in range(5):
        pts = paper.CONTROL_POINTS.copy()
        pts[1:3] += rng.normal(0.0, 0.04, (2, 3))
        candidates.append(pts)
    coarse, full = [], []
    for pts in candidates:
        try:
            full.append(full_time(_key(pts)))
        except TppError:
            continue
        coarse.append(search_cycle_time(ROBOT, pts))
    coarse, full = np.array(coarse), np.array(full)
    assert len(full) >= 5
    # Within 2e-4 relative of the full grid: any two paths more than 0.04 % apart keep their
    # order.
    np.testing.assert_allclose(coarse, full, rtol=2e-4)
    apart = np.abs(full[:, None] - full[None, :]) > 4e-4 * full.max()
    order_full = np.sign(full[:, None] - full[None, :])
    order_coarse = np.sign(coarse[:, None] - coarse[None, :])
    assert (order_full[apart] == order_coarse[apart]).all()


# ---------------------------------------------------------------------------------------------
# (c) where the straight line is optimal

ACCEL = 4.0      # m/s^2, the largest acceleration of every axis of the Cartesian robot


def cartesian_robot(mass=2.0):
    """Return a gantry: three prismatic axes z, y, x (end point (q3, q2, q1)), no gravity.

    Axis i carries links i..3, so its force limit is (carried mass) x ACCEL: every axis has
    the same largest acceleration, independently of the others (the mass matrix is diagonal
    and constant).
    """
    dh = [{'a': 0.0, 'alpha': -np.pi / 2, 'd': 0.0, 'theta': 0.0},
          {'a': 0.0, 'alpha': -np.pi / 2, 'd': 0.0, 'theta': -np.pi / 2},
          {'a': 0.0, 'alpha': 0.0, 'd': 0.0, 'theta': 0.0}]
    joints = []
    for i in range(3):
        force = mass * (3 - i) * ACCEL
        joints.append({'name': f'axis_{i + 1}', 'type': 'prismatic', 'dh': dh[i],
                       'link': {'mass': mass, 'com': [0.0, 0.0, 0.0],
                                'inertia': (0.01 * np.eye(3)).tolist()},
                       'limits': {'torque': [-force, force], 'position': [-1.0, 1.0]}})
    return robot_from_dict({'name': 'cartesian', 'angle_unit': 'rad', 'gravity': [0, 0, 0],
                            'ik': {'solver': 'numeric'}, 'joints': joints}, source='<gantry>')


GANTRY = cartesian_robot()
A, B = np.array([-0.2, -0.2, -0.2]), np.array([0.2, 0.2, 0.2])
FAST = {'grid_points': 300, 'search_grid': 40}


def line_deviation(plan, a, b):
    """Largest distance of the planned path from the chord a-b, m."""
    p = plan.path.evaluate(np.linspace(0.0, plan.path_length, 201))[0]
    u = (b - a) / np.linalg.norm(b - a)
    rel = p - a
    return float(np.linalg.norm(rel - (rel @ u)[:, None] * u, axis=1).max())


def test_the_diagonal_is_time_optimal_for_the_gantry():
    """Check the claim behind (c) numerically.

    Every axis must travel 0.4 m from rest to rest with |acceleration| <= ACCEL: none can do
    it faster than bang-bang, 2 sqrt(0.4 / ACCEL), and all three do it in that time only if
    all three follow the same bang-bang law, i.e. along the diagonal. So the line is the
    unique optimum; the planner gives it exactly that time, and every curved path is slower.
    """
    bound = 2.0 * np.sqrt(0.4 / ACCEL)
    line = plan_path(GANTRY, np.array([A, B]), PlanOptions(grid_points=300, conventional=False))
    assert line.cycle_time == pytest.approx(bound, rel=1e-8)
    rng = np.random.default_rng(1)
    for _ in range(4):
        pts = A + np.linspace(0.0, 1.0, 4)[:, None] * (B - A)
        pts[1:3] += rng.normal(0.0, 0.03, (2, 3))
        curved = plan_path(GANTRY, pts, PlanOptions(grid_points=300, conventional=False))
        assert curved.cycle_time > bound * (1.0 + 1e-3)


def test_from_the_line_the_line_is_returned():
    design = optimize(GANTRY, np.array([A, B]), max_evaluations=40, **FAST)
    straight = A + np.linspace(0.0, 1.0, 4)[:, None] * (B - A)
    np.testing.assert_allclose(design.points, straight, atol=1e-15)
    assert design.cycle_time == design.start_cycle_time
    assert design.cycle_time == pytest.approx(2.0 * np.sqrt(0.4 / ACCEL), rel=1e-8)


def test_from_a_curve_the_search_returns_to_the_line():
    guess = np.array([A, [0.1, -0.3, 0.0], [0.0, 0.3, -0.1], B])
    design = optimize(GANTRY, guess, max_evaluations=70, from_line=False,
                      **FAST)
    bound = 2.0 * np.sqrt(0.4 / ACCEL)
    assert design.start_cycle_time > 1.5 * bound
    assert design.cycle_time == pytest.approx(bound, rel=2e-3)
    assert line_deviation(design.plan, A, B) < 0.01      # m, of a 0.69 m path


def test_global_phase_returns_to_the_line_and_is_deterministic():
    """From a curved guess, the global phase and its polish find the gantry's diagonal.

    With 220 evaluations the global phase runs (5 generations of 18) and Nelder-Mead polishes
    for the other half: within 1 % of the bound, 0.3 % measured (the line is a smooth optimum,
    approached slowly; the local-only test above uses COBYQA). Two calls agree exactly
    (seeded), a different seed searches differently but finds the line as well.
    """
    guess = np.array([A, [0.1, -0.3, 0.0], [0.0, 0.3, -0.1], B])
    runs = [optimize(GANTRY, guess, max_evaluations=220, seed=seed, **FAST)
            for seed in (0, 0, 1)]
    bound = 2.0 * np.sqrt(0.4 / ACCEL)
    for design in runs:
        assert 'global phase' in design.message
        assert design.method == 'differential evolution, then Nelder-Mead'
        assert bound * (1.0 - 1e-6) <= design.cycle_time < bound * 1.01
        assert line_deviation(design.plan, A, B) < 0.01
    np.testing.assert_array_equal(runs[0].points, runs[1].points)
    assert runs[0].evaluations == runs[1].evaluations
    assert not np.array_equal(runs[0].points, runs[2].points)


def test_global_phase_is_skipped_when_small_budget_or_off():
    """Below 5 generations of the population, or with global_phase=False: local runs only."""
    guess = np.array([A, [0.1, -0.3, 0.0], [0.0, 0.3, -0.1], B])
    for design in (optimize(GANTRY, guess, max_evaluations=200, **FAST),
                   optimize(GANTRY, guess, max_evaluations=220, global_phase=False, **FAST)):
        assert 'global phase' not in design.message
        assert design.method == 'COBYQA'
        assert design.message.startswith('COBYQA from the guess')


# ---------------------------------------------------------------------------------------------
# (d) box, composite paths, input


def test_box_bounds_the_control_points():
    lo, hi = np.array([0.35, -0.4, -0.1]), np.array([0.55, 0.4, 0.3])
    design = optimize(ROBOT, paper.CONTROL_POINTS, box=(lo, hi),
                      max_evaluations=80, from_line=False)
    inner = design.points[1:-1]
    assert (inner >= lo - 1e-12).all() and (inner <= hi + 1e-12).all()
    # The guess was clipped into the box (r2 has z = 0.5), and the result says so.
    assert design.start_points[2, 2] == pytest.approx(0.3)
    assert design.clipped and design.summary()['start_clipped']
    assert design.cycle_time <= design.start_cycle_time


def test_global_phase_keeps_to_the_box():
    """The global phase searches the box too (its population is cut to it)."""
    lo, hi = np.array([0.25, -0.4, -0.1]), np.array([0.55, 0.4, 0.3])
    design = optimize(ROBOT, paper.CONTROL_POINTS, box=(lo, hi))
    assert 'global phase' in design.message
    inner = design.points[1:-1]
    assert (inner >= lo - 1e-12).all() and (inner <= hi + 1e-12).all()
    # the free optimum has r1 at z = -0.196, outside: the box costs time, but less than the
    # guess takes
    assert paper_design().cycle_time < design.cycle_time < design.start_cycle_time


def split_paper_bezier():
    """Return the paper's Bezier split at u = 1/2: a smooth composite of 7 points."""
    r = paper.CONTROL_POINTS
    a, b = (r[0] + r[1]) / 2, (r[1] + r[2]) / 2
    c = (r[2] + r[3]) / 2
    d, e = (a + b) / 2, (b + c) / 2
    m = (d + e) / 2
    return np.array([r[0], a, d, m, e, c, r[3]])


def test_composite_bezier_stays_smooth():
    """A smooth 2-piece Bezier (the paper's, split at u = 1/2) keeps its junction smooth."""
    points = split_paper_bezier()
    design = optimize(ROBOT, points, max_evaluations=70, from_line=False)
    assert design.start_cycle_time == pytest.approx(full_time(_key(paper.CONTROL_POINTS)),
                                                    rel=1e-4)
    assert design.cycle_time <= design.start_cycle_time
    assert len(design.plan.path.stop_s) == 0           # no corner: the arm never stops
    pts = design.points
    t_in, t_out = pts[3] - pts[2], pts[4] - pts[3]
    assert t_in @ t_out / np.linalg.norm(t_in) / np.linalg.norm(t_out) > 1.0 - 1e-12


def test_a_longer_diagonal_is_returned_as_well():
    """The chord parameterisation is scale-free: a longer diagonal comes back unchanged."""
    a, b = 1.5 * A, 1.5 * B
    design = optimize(GANTRY, np.array([a, b]), max_evaluations=30, **FAST)
    assert line_deviation(design.plan, a, b) < 1e-12
    assert design.cycle_time == pytest.approx(2.0 * np.sqrt(0.6 / ACCEL), rel=1e-8)


@pytest.mark.parametrize('kwargs, match', [
    ({'method': 'BFGS'}, 'unknown optimisation method'),
    ({'box': ([0.0, 0.0, 0.0], [-1.0, 1.0, 1.0])}, 'box lower corner'),
    ({'search_grid': 5}, 'search_grid'),
    ({'max_evaluations': 0}, 'max_evaluations'),
    ({'seed': -1}, 'seed must be an integer'),
    ({'seed': 10 ** 400}, 'seed must be an integer'),
    ({'seed': 1.5}, 'seed must be an integer'),
    ({'seed': float('nan')}, 'seed must be an integer'),
    ({'global_phase': 'yes'}, 'global_phase'),
    ({'box': ([0.45, -0.5, -0.2], [0.6, 0.5, 0.6])}, 'first control point .* outside the box'),
    ({'box': ([0.3, -0.5, -0.2], [0.6, 0.5, 0.25])}, 'last control point .* outside the box'),
])
def test_bad_options_are_refused(kwargs, match):
    with pytest.raises(TppError, match=match) as info:
        optimize(ROBOT, paper.CONTROL_POINTS, **kwargs)
    assert info.value.kind == 'invalid_input'


def test_unplannable_guess_is_refused():
    far = paper.CONTROL_POINTS.copy()
    far[1:3] += [3.0, 0.0, 0.0]       # far outside the workspace
    with pytest.raises(TppError) as info:
        optimize(ROBOT, far)
    assert info.value.kind == 'unreachable'


def test_infeasible_candidates_get_a_finite_graded_penalty():
    reference = 0.66
    far = paper.CONTROL_POINTS.copy()
    far[1:3] += [3.0, 0.0, 0.0]                     # unreachable from the start
    late = paper.CONTROL_POINTS.copy()
    late[2] = [0.5, 0.2, 1.5]                       # leaves the workspace late on the path
    values = [search_objective(ROBOT, pts, reference) for pts in (far, late)]
    assert np.isfinite(values).all()
    assert all(2.0 * reference <= v <= 3.0 * reference for v in values)
    assert values[1] < values[0]                    # failing later is less bad
    feasible = search_objective(ROBOT, paper.CONTROL_POINTS, reference)
    assert feasible == pytest.approx(search_cycle_time(ROBOT, paper.CONTROL_POINTS))
    # The history of the best values seen in the search is finite and falling.
    history = [v for _, v in paper_design().history]
    assert all(b < a for a, b in zip(history, history[1:]))


def test_time_limit_stops_the_search_with_the_best_so_far():
    design = optimize(ROBOT, paper.CONTROL_POINTS, time_limit=0.2)
    assert 'time limit' in design.message
    assert design.wall_time < 2.0                    # the limit, plus the full-grid plans
    assert design.cycle_time <= design.start_cycle_time


def test_plot_paths_3d_draws_paths_and_phase_planes(tmp_path):
    pytest.importorskip('matplotlib')
    from tpp_ros.tools.plotting import plot_paths_3d
    design = paper_design()
    target = tmp_path / 'paths.png'
    fig = plot_paths_3d([design.start_plan, design.plan], ['Bezier', 'optimised'], path=target)
    assert target.stat().st_size > 10_000
    assert len(fig.axes) == 2
    from tpp_ros.tools.cli import design_table
    text = design_table(design, 0.681, "paper's Bezier")
    assert 'optimised path (s)' in text and 'r3' in text


def zigzag(strokes=5):
    """Return a composite path of straight strokes (corners at the junctions), 3n+1 points."""
    way = np.array([[0.45, -0.3 + 0.12 * k, 0.2 * (k % 2)] for k in range(strokes + 1)])
    pts = [way[0]]
    for a, b in zip(way[:-1], way[1:]):
        pts += [a + (b - a) / 3, a + 2 * (b - a) / 3, b]
    return np.array(pts)


ZIGZAG_FAST = {'grid_points': 200, 'search_grid': 40, 'max_evaluations': 40}


def test_zigzag_keeps_its_junctions_by_default():
    """The user's via-points (every third point) stay; only the handles move (issue 9)."""
    guess = zigzag()
    assert len(guess) == 16
    design = optimize(ROBOT, guess, **ZIGZAG_FAST)
    np.testing.assert_array_equal(design.points[::3], guess[::3])
    assert design.cycle_time <= design.start_cycle_time
    given = plan_path(ROBOT, guess, PlanOptions(grid_points=200)).cycle_time
    assert design.start_cycle_time == pytest.approx(given, rel=1e-12)
    assert design.cycle_time <= given
    assert design.cycle_time < given * (1.0 - 1e-3)   # the handles did move, and helped
    # the path still passes through every via-point
    p = design.plan.path.evaluate(np.cumsum(np.r_[0.0, design.plan.path.piece_lengths]))[0]
    np.testing.assert_allclose(p, guess[::3], atol=1e-9)


def test_no_global_phase_above_its_dimension():
    """Above GLOBAL_MAX_COORDINATES free coordinates: the local runs only, their budget."""
    points = split_paper_bezier()       # points 1, 2, 5 free (4 tied to 2): 9 coordinates
    assert GLOBAL_MAX_COORDINATES == 6
    design = optimize(ROBOT, points, grid_points=200, search_grid=40)
    assert 'global phase' not in design.message
    assert design.method == 'COBYQA'
    assert 'from the guess' in design.message and 'from the line' in design.message
    assert 0 < design.evaluations <= LOCAL_MAX_EVALUATIONS
    assert design.cycle_time < 0.95 * design.start_cycle_time


def test_zigzag_junctions_move_only_when_freed():
    guess = zigzag(3)
    design = optimize(ROBOT, guess, free_junctions=True, grid_points=200,
                      search_grid=40, max_evaluations=40, from_line=False)
    assert np.abs(design.points[3:-1:3] - guess[3:-1:3]).max() > 0.01
    np.testing.assert_array_equal(design.points[[0, -1]], guess[[0, -1]])
    assert design.cycle_time < design.start_cycle_time


def test_a_junction_outside_the_box_is_refused():
    guess = zigzag(2)              # junction 3 at z = 0.2
    box = ([0.3, -0.5, -0.1], [0.6, 0.5, 0.1])
    guess[-1, 2] = 0.0
    with pytest.raises(TppError, match='junction point 3 .* outside the box'):
        optimize(ROBOT, guess, box=box, **ZIGZAG_FAST)


def test_plan_request_plans_as_given_or_optimised():
    """The one entry of the node and the CLI: (plan, None), or (optimised plan, design)."""
    options = PlanOptions(grid_points=200)
    plan, design = plan_request(ROBOT, paper.CONTROL_POINTS, options)
    assert design is None
    assert plan.cycle_time == plan_path(ROBOT, paper.CONTROL_POINTS, options).cycle_time
    plan, design = plan_request(ROBOT, paper.CONTROL_POINTS, options,
                                DesignOptions(search_grid=40, max_evaluations=30))
    assert plan is design.plan and plan.options == options
    assert design.cycle_time <= design.start_cycle_time == pytest.approx(
        plan_path(ROBOT, paper.CONTROL_POINTS, options).cycle_time, rel=1e-12)
    assert plan.conventional is not None              # the options' trapezoid, as asked
    with pytest.raises(TppError, match='rest to rest'):
        plan_request(ROBOT, paper.CONTROL_POINTS, PlanOptions(end_speed=0.1), True)
