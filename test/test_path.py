"""Cartesian paths (tpp_ros.path): arc length, derivatives, composite paths, grids, errors.

Everything is checked against something computed another way: the arc length against
scipy's adaptive quadrature of |p_u|, the derivatives p_s and p_ss against central finite
differences of p(s), the basis matrix of Eq. 17 against de Casteljau's construction.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from tpp_ros import paper
from tpp_ros.errors import TppError
from tpp_ros.path import BEZIER_BASIS, BezierPath, CompositePath, LinePath, path_from_points
from tpp_ros.planning.grid import MIN_PIECE_INTERVALS

P = paper.CONTROL_POINTS


def _random_controls(seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.6, 0.6, size=(4, 3))


BEZIERS = [('paper', P)] + [(f'random{seed}', _random_controls(seed)) for seed in range(4)]


def _de_casteljau(ctrl, u):
    """Point of the Bezier curve at u by repeated linear interpolation."""
    pts = [np.asarray(c, dtype=float) for c in ctrl]
    while len(pts) > 1:
        pts = [(1.0 - u) * a + u * b for a, b in zip(pts[:-1], pts[1:])]
    return pts[0]


def _speed(ctrl, u):
    """|dp/du| from the derivative (a quadratic Bezier of the control-point differences)."""
    d = 3.0 * np.diff(ctrl, axis=0)
    return float(np.linalg.norm(_de_casteljau(d, u)))


def _quad_length(ctrl, u0=0.0, u1=1.0):
    value, _ = quad(lambda u: _speed(ctrl, u), u0, u1, epsabs=1e-13, epsrel=1e-13,
                    limit=200)
    return value


def _finite_differences(path, s, h):
    """Central first and second differences of p(s)."""
    p0 = path.evaluate(s)[0]
    pp = path.evaluate(s + h)[0]
    pm = path.evaluate(s - h)[0]
    return (pp - pm) / (2.0 * h), (pp - 2.0 * p0 + pm) / (h * h)


def assert_derivatives_match(path, s, h1=2e-5, h2=2e-4):
    """p_s and p_ss against central differences of p(s), per point.

    The truncation error of a central difference is O(h^2) and large where the curve bends
    tightly, so each point must either agree to a fixed tolerance or its error must fall by
    the factor ~4 of O(h^2) when h is halved: a wrong derivative leaves an error that does
    not shrink with h.
    """
    _, p_s, p_ss = path.evaluate(s)
    for index, h, exact, floor in ((0, h1, p_s, 1e-8), (1, h2, p_ss, 2e-5)):
        err = np.abs(_finite_differences(path, s, h)[index] - exact).max(axis=1)
        err_half = np.abs(_finite_differences(path, s, h / 2)[index] - exact).max(axis=1)
        scale = 1.0 + np.abs(exact).max()
        ok = (err < floor * scale) | ((err_half < 0.3 * err) & (err < 1e-2 * scale))
        assert ok.all(), (s[~ok], err[~ok], err_half[~ok])


def _composite(points):
    path = path_from_points(points)
    assert isinstance(path, CompositePath)
    return path


def _g1_points(n_pieces, seed=3):
    """3n+1 control points of a composite Bezier that is G1 (not C1) at every junction."""
    rng = np.random.default_rng(seed)
    pts = [rng.uniform(-0.5, 0.5, 3)]
    for k in range(n_pieces):
        if k == 0:
            r1 = pts[0] + rng.uniform(-0.3, 0.3, 3)
        else:
            # Collinear with the previous inner point, other distance: tangent continuous.
            r1 = pts[-1] + 0.6 * (pts[-1] - pts[-2])
        r2 = rng.uniform(-0.5, 0.5, 3)
        r3 = rng.uniform(-0.5, 0.5, 3)
        pts += [r1, r2, r3]
    return np.array(pts)


def _corner_points():
    """7 points: two Bezier pieces whose tangents turn by a large angle at the junction."""
    return np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.3, 0.0, 0.0],
                     [0.3, 0.1, 0.0], [0.3, 0.2, 0.1], [0.3, 0.3, 0.1]])


# ---------------------------------------------------------------------------------------------
# Bezier curve


@pytest.mark.parametrize('name, ctrl', BEZIERS, ids=[b[0] for b in BEZIERS])
def test_bezier_length_matches_adaptive_quadrature(name, ctrl):
    """The arc length is the integral of |p_u| over [0, 1] (Eq. 18)."""
    path = BezierPath(ctrl)
    assert path.length == pytest.approx(_quad_length(ctrl), rel=1e-12, abs=1e-13)


def test_paper_lengths_are_the_computed_ones():
    """973 mm for the printed control points (not the paper's 1064 mm), 894 mm for the line."""
    assert BezierPath(P).length == pytest.approx(0.9733527, abs=1e-6)
    assert LinePath(P[0], P[3]).length == pytest.approx(np.linalg.norm(P[3] - P[0]),
                                                        rel=1e-15)
    assert LinePath(P[0], P[3]).length == pytest.approx(0.894427, abs=1e-6)


@pytest.mark.parametrize('name, ctrl', BEZIERS, ids=[b[0] for b in BEZIERS])
def test_bezier_arc_length_parameter_inverts_the_length_integral(name, ctrl):
    """p(s) at s = int_0^u |p_u| is the curve point of parameter u."""
    path = BezierPath(ctrl)
    u = np.array([0.0, 0.013, 0.2, 0.37, 0.5, 0.81, 0.999, 1.0])
    s = np.array([_quad_length(ctrl, 0.0, ui) for ui in u])
    p = path.evaluate(s)[0]
    expect = np.array([_de_casteljau(ctrl, ui) for ui in u])
    assert np.abs(p - expect).max() < 1e-10


@pytest.mark.parametrize('name, ctrl', BEZIERS, ids=[b[0] for b in BEZIERS])
def test_bezier_tangent_is_unit_and_derivatives_match_finite_differences(name, ctrl):
    """|p_s| = 1; p_s and p_ss agree with central differences of p(s)."""
    path = BezierPath(ctrl)
    s = np.linspace(0.0, path.length, 241)
    _, p_s, p_ss = path.evaluate(s)
    assert np.abs(np.linalg.norm(p_s, axis=1) - 1.0).max() < 1e-12
    # p_ss is the curvature vector: orthogonal to the tangent.
    assert np.abs(np.einsum('ni,ni->n', p_s, p_ss)).max() < 1e-9 * (1.0 + np.abs(p_ss).max())
    assert_derivatives_match(path, s[2:-2])


@pytest.mark.parametrize('name, ctrl', BEZIERS, ids=[b[0] for b in BEZIERS])
def test_eq17_basis_reproduces_de_casteljau(name, ctrl):
    """[1 u u^2 u^3] M_b R (Eq. 17) is the Bezier curve; so is BezierPath.point."""
    path = BezierPath(ctrl)
    for u in np.linspace(0.0, 1.0, 23):
        expect = _de_casteljau(ctrl, u)
        basis = np.array([1.0, u, u * u, u ** 3]) @ BEZIER_BASIS @ ctrl
        assert np.abs(basis - expect).max() < 1e-14
        assert np.abs(path.point(np.array(u)) - expect).max() < 1e-14
    assert np.allclose(path.evaluate(np.array([0.0, path.length]))[0], ctrl[[0, 3]],
                       rtol=0.0, atol=1e-14)


@pytest.mark.parametrize('end', ['start', 'end'])
def test_coinciding_control_points_give_a_continuous_unit_tangent(end):
    """Coinciding end control points still give the unit tangent at that end.

    With r0 = r1 (or r2 = r3) p_u vanishes at that end; p_s there must be the limit of p_s
    from inside the curve (not a reversed direction).
    """
    ctrl = P.copy()
    if end == 'start':
        ctrl[1] = ctrl[0]
    else:
        ctrl[2] = ctrl[3]
    path = BezierPath(ctrl)
    L = path.length
    s_end, s_near = (0.0, 1e-7 * L) if end == 'start' else (L, L - 1e-7 * L)
    p, p_s, p_ss = path.evaluate(np.array([s_end, s_near]))
    assert np.isfinite(p_s).all() and np.isfinite(p_ss).all()
    assert np.abs(np.linalg.norm(p_s, axis=1) - 1.0).max() < 1e-12
    assert np.allclose(p[0], ctrl[0] if end == 'start' else ctrl[3], rtol=0.0, atol=1e-14)
    # The tangent at the end is the limit of the tangents approaching it.
    assert float(p_s[0] @ p_s[1]) > 0.999, (p_s[0], p_s[1])
    # And the chord direction from the end into the curve agrees with it.
    chord = (path.evaluate(np.array([s_near]))[0][0] - p[0]) / (s_near - s_end)
    assert float(chord @ p_s[0]) / np.linalg.norm(chord) > 0.999


# ---------------------------------------------------------------------------------------------
# Coinciding control points: |p_u| vanishes at an end (or p1 = p2 inside)


def _coinciding(kind, ctrl=P):
    """Control points ``ctrl`` with r0 = r1 ('start'), r2 = r3 ('end'), both, or r1 = r2."""
    ctrl = np.array(ctrl, dtype=float)
    if kind in ('start', 'both'):
        ctrl[1] = ctrl[0]
    if kind in ('end', 'both'):
        ctrl[2] = ctrl[3]
    if kind == 'inner':
        ctrl[2] = ctrl[1]
    return ctrl


COINCIDING = [(kind, _coinciding(kind)) for kind in ('start', 'end', 'both', 'inner')] + [
    (f'{kind}-random{seed}', _coinciding(kind, _random_controls(seed)))
    for seed, kind in ((1, 'start'), (2, 'end'))]
#: Distances from an end at which u(s) and the derivatives are checked.
NEAR_END = (1e-12, 1e-9, 1e-7)


def _exact_quad(ctrl, u0, u1):
    """int_{u0}^{u1} |p_u| du to ~1e-14 relative (no absolute floor: exact on tiny pieces)."""
    value, _ = quad(lambda u: _speed(ctrl, u), u0, u1, epsabs=0.0, epsrel=1e-13, limit=200)
    return value


def _near_end_positions(path):
    """Positions s at the NEAR_END distances from each end, and those distances L - s, s."""
    L = path.length
    s = np.array([d for d in NEAR_END] + [L - d for d in NEAR_END])
    return s, np.minimum(s, L - s)


def _exact_parameter(ctrl, path, s):
    """u(s) by root finding on the adaptive quadrature, measured from the nearer end."""
    from scipy.optimize import brentq

    L = path.length
    if s <= 0.5 * L:
        return brentq(lambda u: _exact_quad(ctrl, 0.0, u) - s, 0.0, 1.0, xtol=1e-300,
                      rtol=4.0 * np.finfo(float).eps)
    rest = L - s
    return brentq(lambda u: _exact_quad(ctrl, u, 1.0) - rest, 0.0, 1.0, xtol=1e-300,
                  rtol=4.0 * np.finfo(float).eps)


def _exact_derivatives(ctrl, u):
    """p_s and p_ss at parameter u from de Casteljau's derivatives (Eq. 18)."""
    d1 = 3.0 * np.diff(ctrl, axis=0)
    d2 = 2.0 * np.diff(d1, axis=0)
    pu, puu = _de_casteljau(d1, u), _de_casteljau(d2, u)
    speed = np.linalg.norm(pu)
    # (p_u x p_uu) x p_u / |p_u|^4 = (p_uu - (p_uu . p_s) p_s) / |p_u|^2, without the
    # cancellation of the latter where p_uu is nearly along p_u.
    return pu / speed, np.cross(np.cross(pu, puu), pu) / speed ** 4


@pytest.mark.parametrize('name, ctrl', COINCIDING, ids=[c[0] for c in COINCIDING])
def test_arc_length_parameter_is_exact_near_ends_with_coinciding_points(name, ctrl):
    """u(s) inverts s(u) near both ends, also where |p_u| vanishes there (u ~ sqrt(s)).

    Checked against scipy's adaptive quadrature of |p_u| from the nearer end, at 1e-12, 1e-9
    and 1e-7 m from it: to 1e-12 of that distance. Near the far end the distance L - s is
    itself only known to the rounding of s and L (~1e-16 m), hence the absolute floor there.
    The arc-length parameter used to return u = 6.5e-4 for s = 1e-12 (instead of ~6e-7) and a
    parameter 2e-3 short of the end at L - s = 1e-7.
    """
    path = BezierPath(ctrl)
    L = path.length
    assert L == pytest.approx(_exact_quad(ctrl, 0.0, 1.0), rel=1e-14)
    rounding = 8.0 * np.finfo(float).eps * L
    for d in NEAR_END:
        u = float(path.parameter(np.array([d]))[0])
        assert abs(_exact_quad(ctrl, 0.0, u) - d) <= 1e-12 * d, (d, u)
        s = L - d
        rest = L - s                                    # exact (Sterbenz)
        u = float(path.parameter(np.array([s]))[0])
        assert abs(_exact_quad(ctrl, u, 1.0) - rest) <= 1e-12 * rest + rounding, (d, u)
    # And exactly at the ends.
    assert np.array_equal(path.parameter(np.array([0.0, L])), [0.0, 1.0])


@pytest.mark.parametrize('name, ctrl', COINCIDING, ids=[c[0] for c in COINCIDING])
def test_derivatives_are_exact_near_ends_with_coinciding_points(name, ctrl):
    """p_s is a unit vector, p_s and p_ss are those at the exact u(s), near both ends.

    p_ss grows like 1/sqrt(distance) towards an end where |p_u| vanishes; it is compared
    relative to its size. The reference (de Casteljau's p_u and p_uu, nearly parallel there)
    loses ~1e-16 relative to the distance in u from such an end, hence the 1e-8.
    """
    path = BezierPath(ctrl)
    s, _ = _near_end_positions(path)
    _, p_s, p_ss = path.evaluate(s)
    assert np.abs(np.linalg.norm(p_s, axis=1) - 1.0).max() < 1e-15
    assert np.isfinite(p_ss).all()
    for k, sk in enumerate(s):
        exact_s, exact_ss = _exact_derivatives(ctrl, _exact_parameter(ctrl, path, sk))
        assert np.abs(p_s[k] - exact_s).max() < 1e-13, (sk, p_s[k], exact_s)
        scale = max(np.linalg.norm(exact_ss), 1.0)
        assert np.abs(p_ss[k] - exact_ss).max() < 1e-8 * scale, (sk, p_ss[k], exact_ss)
    # At the ends themselves: the unit limit tangent, pointing into the curve at the start
    # and out of it at the end (the chord from the nearest position checked above).
    _, tangent, curvature = path.evaluate(np.array([0.0, path.length]))
    assert np.abs(np.linalg.norm(tangent, axis=1) - 1.0).max() < 1e-15
    assert np.isfinite(curvature).all()
    assert float(tangent[0] @ p_s[0]) > 1.0 - 1e-5 and float(tangent[1] @ p_s[-1]) > 1.0 - 1e-5


@pytest.mark.parametrize('name, ctrl', COINCIDING, ids=[c[0] for c in COINCIDING])
def test_derivatives_match_finite_differences_near_ends_with_coinciding_points(name, ctrl):
    """p_s and p_ss against central differences of p(s) close to both ends.

    p_s at 1e-9, 1e-7 and 1e-5 m from each end (step a quarter of the distance); p_ss away
    from the end, at 1e-5 to 1e-3 m (step 1/20 of the distance). The truncation error of the
    differences grows towards an end where the curvature blows up, hence the tolerances.
    """
    path = BezierPath(ctrl)
    L = path.length
    for d, tol in ((1e-9, 1e-5), (1e-7, 1e-5), (1e-5, 1e-5)):
        s = np.array([d, L - d])
        fd, _ = _finite_differences(path, s, d / 4.0)
        assert np.abs(fd - path.evaluate(s)[1]).max() < tol, d
    for d in (1e-5, 1e-4, 1e-3):
        s = np.array([d, L - d])
        _, fd = _finite_differences(path, s, d / 20.0)
        exact = path.evaluate(s)[2]
        scale = 1.0 + np.abs(exact).max()
        assert np.abs(fd - exact).max() < 1e-2 * scale, d


@pytest.mark.parametrize('kind', ['start', 'end'])
def test_plan_with_coinciding_end_points_keeps_the_torque_limits(kind):
    """Plan the paper's curve with r0 = r1 or r2 = r3: torques within 0.1 % near the ends too.

    Lagrange-Euler torques on a 10x finer resampling (tpp_ros.reference.checks.check_plan) and
    at times approaching both ends geometrically (1e-10 s to 1e-3 s from them, 1000 a decade),
    where the wrong u(s) near a zero of |p_u| once gave q-ddot ~ 1e5 rad/s^2, torques thousands of
    times the limits at scattered times (L - s ~ 1e-14 m, 1e-7 s before the end): the resampling
    alone, whose last interval is ~1e-5 s long, hits them only by chance.
    """
    from tpp_ros import resources
    from tpp_ros.planner import DEFAULT_SAMPLE_PERIOD, plan_path
    from tpp_ros.reference import lagrange_euler
    from tpp_ros.reference.checks import check_plan, TORQUE_TOL, torque_excess
    from tpp_ros.robot.model import load_robot
    from tpp_ros.sampling import evaluate_trajectory, sample_times

    robot = load_robot(resources.default_robot_path())
    plan = plan_path(robot, _coinciding(kind))
    check_plan(plan)
    law = plan.profile.time_law
    T = law.duration
    dt = np.logspace(-10.0, -3.0, 7001)                 # 1000 a decade
    t = np.unique(np.concatenate([sample_times(T, DEFAULT_SAMPLE_PERIOD / 10), dt, T - dt]))
    tr = evaluate_trajectory(plan.joint_path, law, t)
    tau = lagrange_euler.inverse_dynamics(robot, tr.q, tr.qd, tr.qdd)
    excess = torque_excess(robot, tau).max(axis=1)
    worst = int(np.argmax(excess))
    assert excess[worst] < TORQUE_TOL, (
        f'torque {100 * excess[worst]:.3g} % over its limit at T - t = {T - t[worst]:.3g} s, '
        f'L - s = {plan.path_length - tr.s[worst]:.3g} m')


# ---------------------------------------------------------------------------------------------
# Straight line


def test_line_path():
    """p(s) = p0 + s d, p_s = d (unit), p_ss = 0, length |p1 - p0|."""
    p0, p1 = np.array([0.4, -0.4, -0.1]), np.array([0.1, 0.2, 0.7])
    path = path_from_points([p0, p1])
    assert isinstance(path, LinePath)
    L = np.linalg.norm(p1 - p0)
    assert path.length == pytest.approx(L, rel=1e-15)
    s = np.linspace(0.0, L, 17)
    p, p_s, p_ss = path.evaluate(s)
    d = (p1 - p0) / L
    assert np.allclose(p, p0 + s[:, None] * d, rtol=0.0, atol=1e-15)
    assert np.allclose(p_s, d, rtol=0.0, atol=1e-15)
    assert np.all(p_ss == 0.0)
    assert np.allclose(p[-1], p1, rtol=0.0, atol=1e-15)
    assert np.array_equal(path.piece_lengths, [path.length]) and path.stop_s.size == 0


# ---------------------------------------------------------------------------------------------
# Composite paths


@pytest.mark.parametrize('n_points', [7, 10])
def test_composite_path_pieces_lengths_and_continuity(n_points):
    """A 3n+1-point composite: n Bezier pieces end to end, continuous, lengths add up."""
    pts = _g1_points((n_points - 1) // 3)
    path = _composite(pts)
    pieces = path.pieces()
    assert len(pieces) == (n_points - 1) // 3
    expect = [_quad_length(pts[3 * k:3 * k + 4]) for k in range(len(pieces))]
    assert np.allclose(path.piece_lengths, expect, rtol=1e-12, atol=0.0)
    assert path.length == pytest.approx(sum(expect), rel=1e-12)
    assert np.allclose(path.evaluate(np.array([0.0, path.length]))[0], pts[[0, -1]],
                       rtol=0.0, atol=1e-13)
    junctions = np.cumsum(path.piece_lengths)[:-1]
    for k, sj in enumerate(junctions):
        before = path.evaluate(np.array([sj]), piece=np.array([k]))
        after = path.evaluate(np.array([sj]), piece=np.array([k + 1]))
        assert np.allclose(before[0], pts[3 * (k + 1)], rtol=0.0, atol=1e-13)
        assert np.allclose(after[0], pts[3 * (k + 1)], rtol=0.0, atol=1e-13)
        # G1: the tangent is continuous (the curvature need not be).
        assert np.allclose(before[1], after[1], rtol=0.0, atol=1e-12)
        # Position continuous across the junction, to first order in the step.
        h = 1e-7
        side = path.evaluate(np.array([sj - h, sj + h]))[0]
        assert np.linalg.norm(side[1] - side[0]) == pytest.approx(2 * h, rel=1e-4)
    s = np.linspace(0.0, path.length, 301)
    _, p_s, _ = path.evaluate(s)
    assert np.abs(np.linalg.norm(p_s, axis=1) - 1.0).max() < 1e-12
    # Finite differences inside each piece (away from the junctions).
    inner = s[np.min(np.abs(s[:, None] - np.r_[0.0, junctions, path.length]), axis=1) > 1e-3]
    assert_derivatives_match(path, inner)


@pytest.mark.parametrize('n_points', [7, 10])
def test_smooth_junctions_are_not_corners(n_points):
    """G1 junctions: no stop position."""
    path = _composite(_g1_points((n_points - 1) // 3))
    assert path.stop_s.size == 0


def test_corner_is_detected_at_the_junction():
    """A junction where the tangent turns (here by 90 degrees) is a stop position."""
    path = _composite(_corner_points())
    assert path.stop_s.shape == (1,)
    assert path.stop_s[0] == pytest.approx(path.piece_lengths[0], rel=1e-14)
    # Small but real turn (1 degree) is a corner too.
    pts = _g1_points(2)
    turn = np.deg2rad(1.0)
    axis = np.cross(pts[3] - pts[2], [0.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    v = pts[4] - pts[3]
    rotated = (v * np.cos(turn) + np.cross(axis, v) * np.sin(turn)
               + axis * (axis @ v) * (1.0 - np.cos(turn)))
    pts[4] = pts[3] + rotated
    assert _composite(pts).stop_s.size == 1


def test_ten_point_path_with_one_corner_and_one_smooth_junction():
    """stop_s lists exactly the corner junction."""
    pts = _g1_points(3)
    pts[7] = pts[6] + np.array([0.0, 0.0, 0.2]) - 0.3 * (pts[6] - pts[5])   # corner at r6
    path = _composite(pts)
    lengths = path.piece_lengths
    assert path.stop_s.shape == (1,)
    assert path.stop_s[0] == pytest.approx(lengths[0] + lengths[1], rel=1e-14)


@pytest.mark.parametrize('n_points', [7, 10])
def test_grid_duplicates_junction_nodes_and_marks_corners(n_points):
    """Uniform on each piece, each junction twice, corners listed among the junctions."""
    pts = _g1_points((n_points - 1) // 3)
    pts[4] = pts[3] + np.array([0.0, 0.0, 0.15])          # corner at the first junction
    path = _composite(pts)
    intervals = 300
    grid = path.grid(intervals)
    s, piece, junctions = grid.s, grid.piece, grid.junctions
    n_pieces = len(path.piece_lengths)
    assert junctions.shape == (n_pieces - 1, 2)
    assert np.array_equal(grid.stops, junctions[:1])
    assert np.array_equal(grid.stop_nodes, junctions[0])
    assert grid.requested == intervals and grid.node_count == len(s)
    starts = np.r_[0.0, np.cumsum(path.piece_lengths)]
    assert s[0] == 0.0 and s[-1] == pytest.approx(path.length, rel=1e-15)
    assert np.all(np.diff(s) >= 0.0)
    real = np.diff(s) > 0.0
    assert (~real).sum() == n_pieces - 1               # one zero-length interval per junction
    assert abs(real.sum() - intervals) <= n_pieces and grid.intervals == real.sum()
    for k, (left, right) in enumerate(junctions):
        assert right == left + 1
        assert s[left] == s[right] == pytest.approx(starts[k + 1], rel=1e-14)
        assert piece[left] == k and piece[right] == k + 1
    for k in range(n_pieces):
        nodes = s[piece == k]
        assert nodes[0] == pytest.approx(starts[k], rel=1e-14, abs=1e-15)
        assert nodes[-1] == pytest.approx(starts[k + 1], rel=1e-14)
        assert np.allclose(np.diff(nodes), np.diff(nodes)[0], rtol=1e-9, atol=0.0)
    # Evaluating on the grid with its piece indices is continuous in p.
    p = path.evaluate(s, piece)[0]
    left, right = junctions.T
    assert np.allclose(p[left], p[right], rtol=0.0, atol=1e-13)


def test_grid_of_a_single_curve():
    """No junctions, exactly the requested number of uniform intervals."""
    path = BezierPath(P)
    grid = path.grid(100)
    assert grid.node_count == 101 and grid.junctions.shape == (0, 2) and grid.stops.size == 0
    assert np.all(grid.piece == 0)
    assert np.allclose(grid.s, np.linspace(0.0, path.length, 101), rtol=0.0, atol=1e-15)


def test_every_corner_of_a_long_zigzag_is_a_stop_on_the_grid():
    """1000 straight strokes back and forth: all 999 junctions are corners, on the grid too.

    The grid used to find its corners by matching rounded positions, which missed some
    junctions of a long path (the arm would have reversed there at speed).
    """
    ends = np.array([[0.45, -0.1, 0.2], [0.45, 0.1, 0.2]])[np.arange(1001) % 2]
    thirds = np.linspace(0.0, 1.0, 4)[1:]
    inner = ends[:-1, None] + thirds[None, :, None] * (ends[1:] - ends[:-1])[:, None]
    path = _composite(np.vstack([ends[:1], inner.reshape(-1, 3)]))
    assert path.stop_junctions.shape == (999,) and path.stop_junctions.all()
    assert np.allclose(path.stop_s, 0.2 * np.arange(1, 1000), rtol=1e-12)
    grid = path.grid(1000)
    assert np.array_equal(grid.stops, grid.junctions) and len(grid.stops) == 999


def test_every_piece_gets_the_minimum_of_intervals():
    """A piece far shorter than the others still gets MIN_PIECE_INTERVALS uniform intervals."""
    pts = np.array([P[0], P[1], P[2], P[3], P[3] + [0.0, 1e-3, 0.0], P[3] + [0.0, 2e-3, 0.0],
                    P[3] + [0.0, 3e-3, 0.0]])
    path = _composite(pts)
    assert path.piece_lengths[1] < 1e-2 * path.piece_lengths[0]
    grid = path.grid(100)
    for k, expected in enumerate((100, MIN_PIECE_INTERVALS)):
        nodes = grid.s[grid.piece == k]
        assert len(nodes) == expected + 1
        assert np.allclose(np.diff(nodes), path.piece_lengths[k] / expected, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# Errors


@pytest.mark.parametrize('bad', [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize('count', [2, 4, 7])
def test_non_finite_points_are_invalid_input(bad, count):
    """Non-finite coordinates (NaN, inf): invalid_input, whatever the number of points."""
    pts = np.linspace([0.1, 0.2, 0.3], [0.5, -0.1, 0.2], count)
    pts[count // 2, 1] = bad
    with pytest.raises(TppError) as info:
        path_from_points(pts)
    assert info.value.kind == 'invalid_input'


@pytest.mark.parametrize('count', [0, 1, 3, 5, 6, 8, 9])
def test_wrong_number_of_points(count):
    """Only 2, 4 or 3n+1 (n >= 2) points make a path."""
    pts = np.random.default_rng(count).uniform(-0.5, 0.5, size=(count, 3))
    with pytest.raises(TppError) as info:
        path_from_points(pts)
    assert info.value.kind == 'invalid_input'


@pytest.mark.parametrize('shape', [(4, 2), (4,), (2, 4)])
def test_wrong_point_shape(shape):
    """Points must be (n, 3)."""
    with pytest.raises(TppError) as info:
        path_from_points(np.zeros(shape) + 0.1)
    assert info.value.kind == 'invalid_input'


def test_zero_length_line():
    """Two coinciding points: degenerate_path."""
    with pytest.raises(TppError) as info:
        path_from_points([[0.3, 0.1, 0.2], [0.3, 0.1, 0.2]])
    assert info.value.kind == 'degenerate_path'


def test_all_coincident_bezier():
    """Four coinciding points: degenerate_path; likewise one piece of a composite."""
    with pytest.raises(TppError) as info:
        path_from_points([[0.3, 0.1, 0.2]] * 4)
    assert info.value.kind == 'degenerate_path'
    pts = _g1_points(2)
    pts[4:7] = pts[3]
    with pytest.raises(TppError) as info:
        path_from_points(pts)
    assert info.value.kind == 'degenerate_path'


def test_valid_counts_build_the_right_path_type():
    """2 -> line, 4 -> Bezier, 7/10/13 -> composite with 2/3/4 pieces."""
    assert isinstance(path_from_points(P[[0, 3]]), LinePath)
    assert isinstance(path_from_points(P), BezierPath)
    for n in (2, 3, 4):
        path = path_from_points(_g1_points(n))
        assert isinstance(path, CompositePath) and len(path.pieces()) == n


def test_repeated_evaluation_returns_fresh_equal_arrays():
    """A Bezier keeps its last evaluations: a repeat gives equal numbers, in arrays of its own."""
    path = BezierPath(paper.CONTROL_POINTS)
    s = np.linspace(0.0, path.length, 301)
    first = path.evaluate(s)
    expect = [a.copy() for a in first]
    for a in first:
        a[:] = np.nan                           # the caller's to change
    again = path.evaluate(s.copy())
    for a, b in zip(again, expect):
        np.testing.assert_array_equal(a, b)
    other = path.evaluate(s[::2])
    for a, b in zip(other, expect):
        np.testing.assert_allclose(a, b[::2], rtol=1e-14, atol=1e-14)


def test_long_evaluations_in_chunks_equal_short_ones():
    """Beyond one pass the positions are evaluated in chunks: every value stays the same.

    (To rounding: the batched quadrature's last bit may depend on the batch.)
    """
    path = BezierPath(paper.CONTROL_POINTS)
    s = np.random.default_rng(3).uniform(0.0, path.length, 9000)
    whole = path.evaluate(s)
    for k in range(0, len(s), 997):
        for a, b in zip(BezierPath(paper.CONTROL_POINTS).evaluate(s[k:k + 997]), whole):
            np.testing.assert_allclose(a, b[k:k + 997], rtol=1e-14, atol=1e-14)
