"""Constraint rows: a row's bound on a factor, the rows' half-planes and interval polygons.

tpp_ros.planning.constraints (largest_admissible, node_halfplanes) and the geometry the phase
plane builds on them (max_velocity_curve, interval_polygons).
"""

from __future__ import annotations

import numpy as np
import pytest

from tpp_ros import paper
from tpp_ros.planner import plan_path, PlanOptions
from tpp_ros.planning.constraints import ConstraintRows, largest_admissible, node_halfplanes
from tpp_ros.planning.phase_plane import interval_polygons, max_velocity_curve
from tpp_ros.planning.time_law import acceleration_bounds
from tpp_ros.resources import default_robot_path
from tpp_ros.robot.model import load_robot


def test_largest_admissible_is_the_edge_of_the_feasible_factors():
    """The bound a row lo <= a c + rest <= hi puts on a, checked by trying factors around it.

    At the returned a the row holds (to rounding), a little more violates it; where c = 0 the
    row does not bound a (inf), and the mirror call gives the smallest a the same way.
    """
    rng = np.random.default_rng(5)
    c = rng.normal(size=500)
    c[::50] = 0.0
    rest = rng.normal(size=500)
    lo, hi = -1.0 - rng.random(500), 1.0 + rng.random(500)
    upper = largest_admissible(c, hi - rest, lo - rest)
    lower = -largest_admissible(-c, hi - rest, lo - rest)
    bounded = c != 0.0
    assert np.all(np.isinf(upper[~bounded])) and np.all(upper[~bounded] > 0)
    assert np.all(np.isinf(lower[~bounded])) and np.all(lower[~bounded] < 0)
    assert np.all(lower[bounded] < upper[bounded])
    for a, outward in ((upper, 1.0), (lower, -1.0)):
        value = a[bounded] * c[bounded] + rest[bounded]
        assert np.all(value <= hi[bounded] + 1e-12) and np.all(value >= lo[bounded] - 1e-12)
        beyond = (a[bounded] + outward * 1e-6) * c[bounded] + rest[bounded]
        assert np.all((beyond > hi[bounded]) | (beyond < lo[bounded]))


def test_coefficients_within_zero_bound_nothing():
    """|c| <= zero: no bound (the zero-inertia rows of the time law)."""
    c = np.array([1e-13, -1e-13, 2e-12, -2e-12])
    upper = largest_admissible(c, np.ones(4), -np.ones(4), zero=1e-12)
    assert np.array_equal(upper[:2], [np.inf, np.inf])
    assert np.allclose(upper[2:], [0.5e12, 0.5e12])


# ---------------------------------------------------------------------------------------------
# The phase plane's half-planes and interval polygons (tpp_ros.planning.phase_plane)


@pytest.fixture(scope='module')
def paper_rows():
    """Constraint rows of the paper's example on a 200-interval grid."""
    robot = load_robot(default_robot_path())
    plan = plan_path(robot, paper.CONTROL_POINTS,
                     PlanOptions(grid_points=200, conventional=False, branch='right_up'))
    return plan.rows


def test_node_halfplanes_are_the_rows():
    """A u + B x <= C_up and -A u - B x <= C_low hold exactly where lo <= c u + b x + g <= hi."""
    rng = np.random.default_rng(7)
    K1, R = 40, 4
    c, b, g = rng.normal(size=(3, K1, R))
    c[::7, 1] = 0.0
    lo, hi = -1.0 - rng.random(R), 1.0 + rng.random(R)
    rows = ConstraintRows(s=np.linspace(0.0, 1.0, K1), c=c, b=b, g=g, lo=lo, hi=hi,
                          x_cap=np.full(K1, np.inf), names=('r',) * R, scale=np.ones(R),
                          is_torque=np.ones(R, bool), joint=np.arange(R),
                          joint_names=('j',) * R)
    (A, B, C_up), (A_low, B_low, C_low) = node_halfplanes(rows)
    assert np.all(A >= 0.0) and np.array_equal(A_low, -A) and np.array_equal(B_low, -B)
    for _ in range(20):
        u, x = rng.normal(scale=2.0), rng.random() * 2.0
        value = (c * u + b * x + g).T                       # (R, K+1)
        inside = (value >= lo[:, None]) & (value <= hi[:, None])
        halves = (A * u + B * x <= C_up) & (A_low * u + B_low * x <= C_low)
        margin = np.minimum(np.abs(value - lo[:, None]), np.abs(value - hi[:, None]))
        clear = margin > 1e-9
        assert np.array_equal(inside[clear], halves[clear])


def test_max_velocity_curve_is_where_the_acceleration_ranges_close(paper_rows):
    """Just below x_max(s) the rows admit a common s_ddot (Eq. 23), just above they do not."""
    rows = paper_rows
    mvc = max_velocity_curve(rows)
    below = acceleration_bounds(rows, mvc * (1.0 - 1e-6))
    above = acceleration_bounds(rows, mvc * (1.0 + 1e-6))
    closed = mvc < rows.x_cap            # bounded by the torques, not by a velocity cap
    assert closed.sum() > len(mvc) // 2
    assert np.all(below[0] <= below[1])
    assert np.all(above[0][closed] > above[1][closed])


def test_polygon_steps_are_implicit_trapezoidal_steps(paper_rows):
    """The polygons' bounds are the implicit trapezoidal steps (see interval_polygons).

    From x_k well inside the curve, the largest x_k+1 (fwd) satisfies
    x_k+1 - x_k = ds (A_k(x_k) + A_k+1(x_k+1)) and the smallest (fwd_lo) the same with the
    decelerations D; backward, the largest x_k (bwd) from x_k+1 with D and the smallest
    (bwd_lo) with A. Each upper bound shares its slopes with the lower bound of the same pair.
    """
    rows = paper_rows
    poly = interval_polygons(rows)
    assert poly.fwd_lo_a is poly.fwd_a and poly.bwd_lo_a is poly.bwd_a
    ds, mvc = poly.ds, poly.mvc
    moving = ds > 0.0

    def relative_gap(x0, x1, lower_k, lower_k1):
        D0, A0 = acceleration_bounds(rows, np.concatenate((x0, [0.0])))
        D1, A1 = acceleration_bounds(rows, np.concatenate(([0.0], x1)))
        bound0 = D0[:-1] if lower_k else A0[:-1]
        bound1 = D1[1:] if lower_k1 else A1[1:]
        inside = moving & (x1 < 0.9 * mvc[1:]) & (x0 < 0.9 * mvc[:-1]) & (x1 > 0.0)
        assert inside.sum() > len(ds) // 3
        gap = (x1 - x0) / ds - (bound0 + bound1)
        return np.abs(gap[inside]) / (1.0 + np.abs(bound0[inside]) + np.abs(bound1[inside]))

    x0 = 0.5 * mvc[:-1]
    fwd = (poly.fwd_a * x0 + poly.fwd_b).min(axis=0)
    fwd_lo = (poly.fwd_lo_a * x0 + poly.fwd_lo_b).max(axis=0)
    assert relative_gap(x0, fwd, False, False).max() < 1e-9
    assert relative_gap(x0, fwd_lo, True, True).max() < 1e-9
    x1 = 0.5 * mvc[1:]
    bwd = (poly.bwd_a * x1 + poly.bwd_b).min(axis=0)
    bwd_lo = (poly.bwd_lo_a * x1 + poly.bwd_lo_b).max(axis=0)
    assert relative_gap(bwd, x1, True, True).max() < 1e-9
    assert relative_gap(bwd_lo, x1, False, False).max() < 1e-9
