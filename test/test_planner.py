"""The planning pipeline (tpp_ros.planner.plan_path) checked by physics and by other methods.

(a) torques re-computed by Lagrange-Euler dynamics on a 10x finer resampling stay within
    the limits; (b) rest-to-rest boundary conditions and the sampled trajectory's bookkeeping;
(c) grid convergence and Richardson extrapolation; (d) agreement with the LP reference
    solver; (e) bang-bang structure between switching points; (f) infeasible torque limits;
(g) given end speeds; (h) the conventional trapezoid is admissible, slower and the fastest of
    its kind; (i) joint velocity and acceleration limits; (j) corners; (k) optimality: the
    optimum dominates every admissible profile tried and cannot be raised anywhere; (l) a
    refusal does not depend on the grid the user chose; (m) the drive rows' successive
    linearisation reaches the same profile from a warm start.
"""

from __future__ import annotations


import dataclasses
from dataclasses import replace

import numpy as np
from planning_fixtures import (CASE_NAMES, CASES, limit_excess, node_rows, node_torques,
                               plan_case, ROBOT, torque_excess)
import pytest

from tpp_ros import paper
from tpp_ros.errors import TppError
from tpp_ros.path import path_from_points
from tpp_ros.planner import DEFAULT_GRID_POINTS, DEFAULT_SAMPLE_PERIOD, plan_path, PlanOptions, \
    ROW_ERROR_TOL, with_conventional
from tpp_ros.planning.constraints import DriveConstraints
from tpp_ros.planning.phase_plane import drive_optimal_profile
from tpp_ros.reference import lagrange_euler
from tpp_ros.reference.lp_solver import reference_cycle_time, richardson
from tpp_ros.robot.drives import Drives
from tpp_ros.robot.kinematics import forward_kinematics
from tpp_ros.sampling import evaluate_trajectory, sample_times

TORQUE_TOL = 1e-3          # relative to the limit, on the 10x finer resampling
SATURATED = 1e-6           # relative: a torque this close to its limit is "at the limit"
CONVERGENCE_GRIDS = (250, 500, 1000, 2000, 4000, 8000)
REFERENCE_GRIDS = (1000, 2000, 4000)


# ---------------------------------------------------------------------------------------------
# Helpers: an independent admissibility test of a profile on the planner's discretisation


def acceleration_ranges(rows, x, slack=1e-9):
    """Admissible s_ddot range [D_k, A_k] at every node for the given x (Eq. 23).

    Written from the row definition lo <= c u + b x + g <= hi only. Rows with c = 0 do not
    bound u; they must hold by themselves (else the range is empty: D = +inf).
    """
    lo, hi = rows.lo - slack, rows.hi + slack
    rest = rows.b * x[:, None] + rows.g
    D = np.full(len(x), -np.inf)
    A = np.full(len(x), np.inf)
    for r in range(rows.c.shape[1]):
        c = rows.c[:, r]
        nonzero = np.abs(c) > 1e-12
        with np.errstate(divide='ignore', invalid='ignore'):
            u_hi = (hi[r] - rest[:, r]) / c
            u_lo = (lo[r] - rest[:, r]) / c
        upper = np.where(c > 0.0, u_hi, u_lo)
        lower = np.where(c > 0.0, u_lo, u_hi)
        A = np.where(nonzero, np.minimum(A, upper), A)
        D = np.where(nonzero, np.maximum(D, lower), D)
        bad = ~nonzero & ((rest[:, r] > hi[r]) | (rest[:, r] < lo[r]))
        D = np.where(bad, np.inf, D)
    return D, A


def interval_admissible(rows, x, slack=1e-9):
    """Tell, per interval, whether the profile x is admissible on the planner's grid.

    Admissible: there are u_L in node k's range and u_R in node k+1's with
    x_k+1 - x_k = ds (u_L + u_R) (the trapezoidal rule of the planner); x >= 0 and
    x <= x_cap at the nodes.
    """
    D, A = acceleration_ranges(rows, x, slack)
    ds = np.diff(rows.s)
    node_ok = (D <= A) & (x >= -slack) & (x <= rows.x_cap * (1.0 + 1e-9) + slack)
    real = ds > 0.0
    total = np.divide(np.diff(x), ds, out=np.zeros_like(ds), where=real)
    tol = slack * (1.0 + np.abs(total))
    flow = np.where(real, (total >= D[:-1] + D[1:] - tol) & (total <= A[:-1] + A[1:] + tol),
                    np.abs(np.diff(x)) <= slack)
    return flow & node_ok[:-1] & node_ok[1:]


def profile_time(s, x):
    """Time of a profile, sum 2 ds / (sqrt(x_k) + sqrt(x_k+1)): decreasing in every x_k."""
    r = np.sqrt(np.maximum(x, 0.0))
    den = r[:-1] + r[1:]
    ds = np.diff(s)
    with np.errstate(divide='ignore'):
        return float(np.sum(np.where(ds > 0.0, 2.0 * ds / den, 0.0)))


def fine_trajectory(plan, factor=10):
    """Resample the plan's trajectory ``factor`` times finer than its sample period."""
    law = plan.profile.time_law
    return evaluate_trajectory(plan.joint_path, law,
                               sample_times(law.duration, DEFAULT_SAMPLE_PERIOD / factor))


def _rows_fn(name):
    def rows(K):
        r = plan_case(name, K, conventional=False).rows
        return r.s, r.c, r.b, r.g, r.lo, r.hi, r.x_cap
    return rows


# ---------------------------------------------------------------------------------------------
# (a) torques on a finer sampling, by an independent inverse dynamics


@pytest.mark.parametrize('name', CASE_NAMES)
def test_torques_within_limits_on_fine_resampling(name):
    """Lagrange-Euler torques on a 10x finer resampling stay within the limits.

    Every joint within its limits to 0.1 % of the limit; some joint reaches its limit
    (time-optimal).
    """
    plan = plan_case(name)
    tr = fine_trajectory(plan)
    tau = lagrange_euler.inverse_dynamics(ROBOT, tr.q, tr.qd, tr.qdd)
    # The package's own torques (RNEA) are the same physics.
    assert np.abs(tau - tr.tau).max() < 1e-8 * np.abs(ROBOT.torque_max).max()
    excess = torque_excess(ROBOT, tau)
    worst = np.unravel_index(int(np.argmax(excess)), excess.shape)
    assert excess.max() < TORQUE_TOL, (
        f'{name}: torque of {ROBOT.joint_names[worst[1]]} exceeds its limit by '
        f'{100 * excess.max():.3f} % at t = {tr.t[worst[0]]:.4f} s, s = {tr.s[worst[0]]:.4f} m')
    assert excess.max() > -1e-3
    # The published samples as well.
    assert torque_excess(ROBOT, plan.trajectory.tau).max() < TORQUE_TOL
    assert plan.max_torque_ratio < 1.0 + TORQUE_TOL


# ---------------------------------------------------------------------------------------------
# (b) boundary conditions and bookkeeping of the sampled trajectory


@pytest.mark.parametrize('name', CASE_NAMES)
def test_trajectory_starts_and_ends_at_rest_on_the_path(name):
    """Rest to rest, t from 0 strictly increasing to exactly the cycle time, on the path."""
    plan = plan_case(name)
    tr = plan.trajectory
    assert tr.t[0] == 0.0
    assert np.all(np.diff(tr.t) > 0.0)
    assert tr.t[-1] == plan.cycle_time
    assert np.allclose(np.diff(tr.t)[:-1], DEFAULT_SAMPLE_PERIOD, rtol=0.0, atol=1e-12)
    assert 0.0 < tr.t[-1] - tr.t[-2] <= DEFAULT_SAMPLE_PERIOD * (1.0 + 1e-9)
    assert tr.s[0] == 0.0 and tr.s[-1] == pytest.approx(plan.path_length, rel=1e-12)
    assert np.all(np.diff(tr.s) > 0.0)
    assert tr.s_dot[0] == 0.0 and tr.s_dot[-1] == 0.0
    assert np.all(tr.qd[-1] == 0.0)
    assert np.abs(tr.qd[0]).max() == 0.0
    assert np.all(tr.s_dot[1:-1] > 0.0)
    # On the path: the end point of q and the recorded p are the path point of s.
    on_path = plan.path.evaluate(tr.s)[0]
    assert np.abs(forward_kinematics(ROBOT, tr.q) - on_path).max() < 1e-6
    assert np.abs(tr.p - on_path).max() < 1e-6
    assert np.allclose(tr.p[[0, -1]], CASES[name][[0, -1]], rtol=0.0, atol=1e-9)


@pytest.mark.parametrize('name', ['paper_bezier', 'paper_line'])
def test_sampled_rates_are_the_time_derivatives(name):
    """The sampled rates are the time derivatives of the sampled positions.

    qd and s_dot against central differences of q(t) and s(t) on the finer sampling; the
    cycle time is int ds / s_dot of the profile (Eq. 26).
    """
    plan = plan_case(name)
    tr = fine_trajectory(plan)
    dt = np.diff(tr.t)[0]
    inner = slice(1, len(tr.t) - 2)
    fd_q = (tr.q[2:-1] - tr.q[:-3]) / (2.0 * dt)
    fd_s = (tr.s[2:-1] - tr.s[:-3]) / (2.0 * dt)
    assert np.abs(fd_q - tr.qd[inner]).max() < dt * np.abs(tr.qdd).max()
    assert np.abs(fd_s - tr.s_dot[inner]).max() < dt * np.abs(tr.s_ddot).max()
    fd_qd = (tr.qd[2:-1] - tr.qd[:-3]) / (2.0 * dt)
    smooth = np.abs(fd_qd - tr.qdd[inner]).max(axis=1) < 0.05 * np.abs(tr.qdd).max()
    assert smooth.mean() > 0.98        # the acceleration jumps only at switches
    # Eq. 26 on the profile (2nd-order formula on the grid; the time law is exact).
    assert plan.cycle_time == pytest.approx(profile_time(plan.profile.s, plan.profile.x),
                                            rel=1e-3)


# ---------------------------------------------------------------------------------------------
# (c) convergence, (d) the reference solver


def _convergence(name):
    times = [plan_case(name, K, conventional=False).cycle_time for K in CONVERGENCE_GRIDS]
    return times, richardson(CONVERGENCE_GRIDS[-3:], times[-3:])


@pytest.mark.parametrize('name', ['paper_bezier', 'paper_line'])
def test_cycle_time_converges_with_the_grid(name):
    """The cycle time T(N), N = 250 .. 8000, converges with the grid.

    Within a first-order envelope C/N of the finest value, the last refinements change it
    by < 1e-7 relative; the default grid is within 1e-4 of the extrapolated value.
    """
    times, ext = _convergence(name)
    grids = np.array(CONVERGENCE_GRIDS, dtype=float)
    err = np.abs(np.array(times) - times[-1])
    envelope = 2.0 * err[0] * grids[0] / grids
    assert np.all(err[1:-1] <= envelope[1:-1]), (times, err)
    assert err[0] < 1e-4 * times[-1]
    assert abs(times[-1] - times[-2]) < 1e-7 * times[-1]
    assert abs(times[-1] - ext.T) < 1e-6 * ext.T
    default = plan_case(name).cycle_time
    assert DEFAULT_GRID_POINTS in CONVERGENCE_GRIDS
    assert abs(default - ext.T) < 1e-4 * ext.T, (default, ext)


@pytest.mark.filterwarnings('ignore::RuntimeWarning')
@pytest.mark.parametrize('name', ['paper_bezier', 'paper_line'])
def test_converged_cycle_time_agrees_with_the_lp_reference(name):
    """The LP reference solver gives the same continuous optimum to 1e-4 relative.

    Same rows, its own discretisation (collocation with piecewise-constant u, first order),
    extrapolated.
    """
    _, ext = _convergence(name)
    ref = reference_cycle_time(_rows_fn(name), grids=REFERENCE_GRIDS, keep_profiles=True)
    assert abs(ref.T - ext.T) < 1e-4 * ext.T, (ref, ext)
    # Its finest profile is close to ours on the same grid (x within 0.2 % of the peak).
    s_ref, x_ref = ref.profiles[-1]
    ours = plan_case(name, REFERENCE_GRIDS[-1], conventional=False).profile
    assert np.array_equal(ours.s, s_ref)
    assert np.abs(x_ref - ours.x).max() < 2e-3 * ours.x.max()


# ---------------------------------------------------------------------------------------------
# (e) bang-bang structure


@pytest.mark.parametrize('name', CASE_NAMES)
def test_some_torque_is_saturated_on_every_interval(name):
    """Some joint torque is at a limit on every interval: the control is bang-bang.

    Away from the switching points (by more than two nominal grid spacings: the grid may be
    refined around them), at least one joint torque at one of the interval's ends is at a
    limit (on the maximum-velocity curve too).
    """
    plan = plan_case(name)
    rows = plan.rows
    left, right = node_rows(plan)
    torque = rows.is_torque
    lo, hi = rows.lo[torque], rows.hi[torque]

    def gap(values):
        values = values[:, torque]
        return np.minimum(np.abs(values - hi) / np.abs(hi),
                          np.abs(values - lo) / np.abs(lo)).min(axis=1)

    closest = np.minimum(gap(left), gap(right))
    K = len(closest)
    keep = np.ones(K, dtype=bool)
    spacing = plan.path_length / plan.options.grid_points
    mid = 0.5 * (rows.s[:-1] + rows.s[1:])
    for point in plan.profile.switching_points:
        keep &= np.abs(mid - point.s) > 2.5 * spacing
    assert keep.sum() > 0.9 * K
    bad = np.flatnonzero(keep & (closest > SATURATED))
    assert bad.size == 0, (f'{bad.size} intervals with no saturated torque, e.g. s = '
                           f'{rows.s[bad[:5]]}, gaps {closest[bad[:5]]}; switching points '
                           f'{plan.profile.switching_points}')
    # And no torque beyond its limit at any node (the discretisation's own constraint).
    tl, tr = node_torques(plan)
    assert max(torque_excess(ROBOT, tl).max(), torque_excess(ROBOT, tr).max()) < 1e-9


# ---------------------------------------------------------------------------------------------
# (f) infeasible limits


def test_torque_limit_below_holding_torque_is_infeasible():
    """A joint_2 limit below the holding torque is torque_infeasible, naming joint_2.

    The error is at a node where holding the arm needs more than the limit.
    """
    g2 = np.abs(plan_case('paper_bezier').g[:, 1])
    s = plan_case('paper_bezier').rows.s
    for fraction in (0.2, 0.95):
        limit = fraction * g2.max()
        weak = replace(ROBOT, torque_min=np.array([-40.0, -limit, -30.0]),
                       torque_max=np.array([40.0, limit, 30.0]))
        with pytest.raises(TppError) as info:
            plan_path(weak, paper.CONTROL_POINTS, PlanOptions(conventional=False))
        err = info.value
        assert err.kind == 'torque_infeasible'
        assert err.joint == 'joint_2'
        assert err.s is not None and 0.0 <= err.s <= s[-1]
        assert g2[np.argmin(np.abs(s - err.s))] > limit
    # Just above the largest holding torque the path is feasible, and slow.
    limit = 1.05 * g2.max()
    strong_enough = replace(ROBOT, torque_min=np.array([-40.0, -limit, -30.0]),
                            torque_max=np.array([40.0, limit, 30.0]))
    plan = plan_path(strong_enough, paper.CONTROL_POINTS, PlanOptions(conventional=False))
    assert plan.cycle_time > plan_case('paper_bezier').cycle_time


# ---------------------------------------------------------------------------------------------
# (g) start and end speeds


def test_given_end_speeds_are_honoured():
    """The requested start and end path speeds are s_dot(0) and s_dot(L).

    q_dot = q' s_dot there; a moving start makes the motion faster than from rest.
    """
    v0, v1 = 0.3, 0.2
    plan = plan_path(ROBOT, paper.CONTROL_POINTS,
                     PlanOptions(start_speed=v0, end_speed=v1, conventional=False))
    tr = plan.trajectory
    assert tr.s_dot[0] == pytest.approx(v0, rel=1e-12)
    assert tr.s_dot[-1] == pytest.approx(v1, rel=1e-12)
    assert plan.profile.x[0] == pytest.approx(v0 ** 2, rel=1e-12)
    assert plan.profile.x[-1] == pytest.approx(v1 ** 2, rel=1e-12)
    ends = plan.joint_path.evaluate(np.array([0.0, plan.path_length]))
    assert np.allclose(tr.qd[0], ends.dq[0] * v0, rtol=1e-9, atol=1e-12)
    assert np.allclose(tr.qd[-1], ends.dq[1] * v1, rtol=1e-9, atol=1e-12)
    assert plan.cycle_time < plan_case('paper_bezier').cycle_time
    assert torque_excess(ROBOT, fine_trajectory(plan).tau).max() < TORQUE_TOL


@pytest.mark.parametrize('end', ['start_speed', 'end_speed'])
def test_end_speed_above_the_admissible_maximum_is_refused(end):
    """Faster than the maximum-velocity curve allows at that end: TppError at that end."""
    rest = plan_case('paper_bezier')
    k = 0 if end == 'start_speed' else -1
    v_max = np.sqrt(rest.profile.mvc[k])
    assert np.isfinite(v_max) and v_max > 0.0
    with pytest.raises(TppError) as info:
        plan_path(ROBOT, paper.CONTROL_POINTS, PlanOptions(conventional=False,
                                                           **{end: 1.05 * v_max}))
    assert info.value.s == pytest.approx(rest.rows.s[k], abs=1e-12)


SHORT_LINE = np.array([paper.CONTROL_POINTS[0], paper.CONTROL_POINTS[0] + 0.03 * (
    paper.CONTROL_POINTS[3] - paper.CONTROL_POINTS[0]) / np.linalg.norm(
    paper.CONTROL_POINTS[3] - paper.CONTROL_POINTS[0])])


@pytest.mark.parametrize('points, fraction', [(SHORT_LINE, 0.3), (paper.CONTROL_POINTS, 0.9)],
                         ids=['short_line', 'paper_bezier'])
def test_end_speed_that_cannot_be_reached_is_not_silently_changed(points, fraction):
    """An end speed below the curve's maximum but out of reach from rest: refuse or honour.

    The maximum-velocity curve admits the speed at s = L, but accelerating at the limits from
    rest cannot get there; the plan must then be a TppError, not a plan ending at another
    speed.
    """
    rest = plan_path(ROBOT, points, PlanOptions(conventional=False))
    v_end = fraction * np.sqrt(rest.profile.mvc_grid[-1] if rest.profile.mvc_grid[-1] > 0.0
                               else rest.profile.mvc[-1])
    try:
        plan = plan_path(ROBOT, points, PlanOptions(conventional=False, end_speed=v_end))
    except TppError as exc:     # refused (both cases today): at the end, saying so
        assert exc.s == pytest.approx(rest.path_length, rel=1e-12), exc
        assert 'cannot be reached' in exc.reason, exc
        return
    assert plan.trajectory.s_dot[-1] == pytest.approx(v_end, rel=1e-9), (
        f'asked for end speed {v_end:.4f} m/s, the plan ends at '
        f'{plan.trajectory.s_dot[-1]:.4f} m/s without an error')


def test_start_speed_too_fast_to_stop_is_infeasible():
    """A start speed from which the arm cannot stop within the path: torque_infeasible."""
    rest = plan_path(ROBOT, SHORT_LINE, PlanOptions(conventional=False))
    v0 = 0.3 * np.sqrt(rest.profile.mvc[0])
    assert v0 > 2.0 * np.sqrt(rest.profile.x.max())
    with pytest.raises(TppError) as info:
        plan_path(ROBOT, SHORT_LINE, PlanOptions(conventional=False, start_speed=v0))
    assert info.value.kind == 'torque_infeasible' and info.value.s is not None


# ---------------------------------------------------------------------------------------------
# (h) the conventional trapezoid


def _trapezoid_admissible(rows, a, v, slack=1e-9):
    """Rows at every node for the trapezoid with acceleration a and cruise speed v.

    x(s) = min(2 a s, v^2, 2 a (L - s)); s_ddot = +a on the acceleration phase, -a on the
    deceleration phase, 0 on the cruise (a node on a phase boundary is checked with both).
    """
    s = rows.s - rows.s[0]
    L = s[-1]
    s1 = min(v * v / (2.0 * a), 0.5 * L)
    x = np.minimum.reduce([2.0 * a * s, np.full_like(s, v * v), 2.0 * a * (L - s)])
    ok = x <= rows.x_cap * (1.0 + 1e-12) + slack
    for u, on in ((a, s <= s1 * (1.0 + 1e-12)), (-a, s >= L - s1 * (1.0 + 1e-12)),
                  (0.0, (s >= s1 * (1.0 - 1e-12)) & (s <= (L - s1) * (1.0 + 1e-12)))):
        val = rows.c * u + rows.b * x[:, None] + rows.g
        good = ((val <= rows.hi + slack) & (val >= rows.lo - slack)).all(axis=1)
        ok &= good | ~on
    return bool(ok.all())


@pytest.mark.parametrize('name', CASE_NAMES)
def test_conventional_trapezoid_is_admissible_slower_and_the_fastest(name):
    """The conventional trapezoid is admissible, slower than the optimum, and the fastest.

    It satisfies every row at every node; a 1 % larger acceleration or cruise speed
    violates some limit.
    """
    plan = plan_case(name)
    assert len(plan.conventional.trapezoids) == 1          # no corner: one stretch
    trap = plan.conventional.trapezoids[0]
    rows = plan.rows
    a, v = trap.acceleration, trap.speed
    assert a > 0.0 and v > 0.0
    assert trap.s1 == pytest.approx(min(v * v / (2.0 * a), 0.5 * plan.path_length),
                                    rel=1e-9)
    assert np.allclose(trap.x(rows.s), np.minimum.reduce(
        [2 * a * rows.s, np.full_like(rows.s, v * v), 2 * a * (rows.s[-1] - rows.s)]),
        rtol=1e-12, atol=1e-12)
    assert _trapezoid_admissible(rows, a, v)
    assert trap.cycle_time == pytest.approx((plan.path_length + 2.0 * trap.s1) / v, rel=1e-12)
    assert trap.cycle_time > plan.cycle_time
    assert plan.conventional_cycle_time == trap.cycle_time
    assert not _trapezoid_admissible(rows, 1.01 * a, v)
    if trap.s1 < 0.49 * plan.path_length:       # a cruise phase: v itself is a choice
        assert not _trapezoid_admissible(rows, a, 1.01 * v)
    # Its profile lies below the optimum (the optimum is the largest admissible profile).
    assert np.all(trap.x(rows.s) <= plan.profile.x * (1.0 + 1e-6) + 1e-9)


def test_paper_reduction_is_reported():
    """Optimal vs conventional on the paper's Bezier: a reduction of about a fifth."""
    plan = plan_case('paper_bezier')
    reduction = 1.0 - plan.cycle_time / plan.conventional_cycle_time
    assert 0.1 < reduction < 0.4


# ---------------------------------------------------------------------------------------------
# (i) joint velocity and acceleration limits


def test_joint_velocity_limits_are_respected():
    """Joint velocity limits (60 % of the free peaks) are never exceeded.

    To 1e-4 relative on a 10x finer resampling; they are reached, and the motion is slower.
    """
    free = plan_case('paper_bezier')
    v_max = 0.6 * np.abs(fine_trajectory(free).qd).max(axis=0)
    plan = plan_path(replace(ROBOT, velocity_max=v_max), paper.CONTROL_POINTS)
    for tr in (plan.trajectory, fine_trajectory(plan)):
        ratio = np.abs(tr.qd).max(axis=0) / v_max
        assert ratio.max() < 1.0 + 1e-4, ratio
    assert ratio.max() > 0.999
    assert plan.cycle_time > free.cycle_time
    assert torque_excess(ROBOT, fine_trajectory(plan).tau).max() < TORQUE_TOL
    assert np.all(plan.profile.x <= plan.rows.x_cap * (1.0 + 1e-9))


def test_velocity_limited_arc_is_reported_at_its_ends():
    """Switching points where the profile joins and leaves a velocity-limited arc.

    With velocity limits at 60 % of the free peaks the profile rides the velocity limit over
    most of the path; the switches are where it reaches the limit and where it leaves it,
    not in the middle of the arc where the arm moves at its velocity limit.
    """
    free = plan_case('paper_bezier')
    v_max = 0.6 * np.abs(fine_trajectory(free).qd).max(axis=0)
    plan = plan_path(replace(ROBOT, velocity_max=v_max), paper.CONTROL_POINTS,
                     PlanOptions(conventional=False))
    capped = plan.profile.x >= plan.rows.x_cap * (1.0 - 1e-9)
    on = np.flatnonzero(capped)
    first, last = int(on[0]), int(on[-1])
    assert last - first > 0.5 * len(capped)            # one long arc on the limit
    assert capped[first:last + 1].mean() > 0.95
    points = plan.profile.switching_points
    inside = [p for p in points if first + 3 <= p.index <= last - 3]
    assert not inside, f'switching points inside the velocity-limited arc: {inside}'
    for end in (first, last):
        assert any(abs(p.index - end) <= 3 for p in points), (end, points)


def test_joint_acceleration_limits_are_respected():
    """Joint acceleration limits (60 % of the free peaks) are respected.

    To 1e-3 relative on a 10x finer resampling; reached, the motion slower, still within
    the torque limits.
    """
    free = plan_case('paper_bezier')
    a_max = 0.6 * np.abs(fine_trajectory(free).qdd).max(axis=0)
    plan = plan_path(replace(ROBOT, acceleration_max=a_max), paper.CONTROL_POINTS)
    assert any(name.startswith('acceleration') for name in plan.rows.names)
    for tr in (plan.trajectory, fine_trajectory(plan)):
        excess = limit_excess(tr.qdd, -a_max, a_max)
        assert excess.max() < 1e-3, excess.max(axis=0)
    assert excess.max() > -1e-3
    assert plan.cycle_time > free.cycle_time
    assert torque_excess(ROBOT, fine_trajectory(plan).tau).max() < TORQUE_TOL


# ---------------------------------------------------------------------------------------------
# (j) corners


CORNER_POINTS = np.array([paper.CONTROL_POINTS[0], paper.CONTROL_POINTS[0] + [0.05, 0.1, 0.05],
                          [0.5, 0.0, 0.2], [0.45, 0.05, 0.25], [0.45, 0.2, 0.2],
                          [0.42, 0.3, 0.3], paper.CONTROL_POINTS[3]])


def test_the_arm_stops_at_a_corner():
    """The arm is at rest where the path has a corner, reported as a 'corner' switch.

    A composite path whose tangent turns at the junction: s_dot = 0 on the junction nodes,
    the samples slow to a stop around it.
    """
    path = path_from_points(CORNER_POINTS)
    assert path.stop_s.size == 1
    corner = float(path.stop_s[0])
    plan = plan_path(ROBOT, CORNER_POINTS, PlanOptions(grid_points=600))
    at = np.flatnonzero(plan.profile.s == corner)
    assert at.size == 2
    assert np.all(plan.profile.x[at] == 0.0)
    kinds = {p.kind for p in plan.profile.switching_points if abs(p.s - corner) < 1e-9}
    assert 'corner' in kinds, plan.profile.switching_points
    tr = plan.trajectory
    assert np.all(np.diff(tr.t) > 0.0)
    near = np.abs(tr.s - corner) < 0.01
    assert tr.s_dot[near].min() < 0.1 * tr.s_dot.max()
    law = plan.profile.time_law
    t_corner = float(law.t[at[0]])
    s_c, v_c, _ = law.evaluate(np.array([t_corner]))
    assert s_c[0] == pytest.approx(corner, abs=1e-12) and v_c[0] == pytest.approx(0.0, abs=1e-9)
    assert torque_excess(ROBOT, fine_trajectory(plan).tau).max() < TORQUE_TOL


# ---------------------------------------------------------------------------------------------
# (k) optimality


@pytest.mark.parametrize('name', CASE_NAMES)
def test_optimal_profile_is_admissible_and_maximal(name):
    """The optimum is admissible and cannot be raised anywhere.

    It passes the independent admissibility test; scaled-down profiles (always admissible:
    a convex combination with holding at rest) pass and are slower; the optimum raised
    anywhere (random bumps of 0.1 %) fails.
    """
    plan = plan_case(name)
    rows, x = plan.rows, plan.profile.x
    assert interval_admissible(rows, x).all()
    t_opt = profile_time(rows.s, x)
    for lam in (0.5, 0.9, 0.99):
        assert interval_admissible(rows, lam * x).all()
        assert profile_time(rows.s, lam * x) > t_opt
    rng = np.random.default_rng(11)
    K = len(x) - 1
    for _ in range(60):
        centre = rng.integers(1, K)
        width = int(rng.integers(1, 40))
        k = np.arange(K + 1)
        bump = np.clip(1.0 - np.abs(k - centre) / width, 0.0, None)
        bump[[0, -1]] = 0.0
        raised = x * (1.0 + 1e-3 * bump)
        assert not interval_admissible(rows, raised).all(), (centre, width)
    assert plan.cycle_time <= plan.conventional_cycle_time


# ---------------------------------------------------------------------------------------------
# (l) refusals that do not depend on the grid


STROKE_ENDS = np.array([[0.45, -0.1, 0.2], [0.45, 0.1, 0.2]])


def zigzag(strokes):
    """Control points of ``strokes`` straight strokes back and forth between STROKE_ENDS.

    Each stroke is a cubic Bezier with its inner control points at the thirds; the tangent
    reverses at every junction, a corner where the arm must stop.
    """
    ends = STROKE_ENDS[np.arange(strokes + 1) % 2]
    thirds = np.linspace(0.0, 1.0, 4)[1:]
    inner = ends[:-1, None] + thirds[None, :, None] * (ends[1:] - ends[:-1])[:, None]
    return np.vstack([ends[:1], inner.reshape(-1, 3)])


#: Cycle times planned on different grids agree to the planner's accuracy target: between
#: the nodes every row is within ROW_ERROR_TOL of its limits' half range, so the time is
#: good to about that share (on these paths grids 1000 to 4000 spread by 5e-5).
GRID_AGREEMENT = ROW_ERROR_TOL


def _stroke_pair_time():
    """Cycle time of one stroke there and back (two pieces, one corner) on a fine grid."""
    return plan_path(ROBOT, zigzag(2), PlanOptions(grid_points=4000, conventional=False,
                                                   sample_period=1.0)).cycle_time


@pytest.mark.parametrize('strokes, grids', [(10, (10, 20)), (1000, (1000,))],
                         ids=['10_strokes', '1000_strokes'])
def test_many_short_pieces_plan_on_a_coarse_grid(strokes, grids):
    """A zig-zag of identical strokes plans on grids with one or two intervals per piece.

    Such grids used to refuse it as torque_infeasible (a piece of one interval has the arm at
    rest at both of its nodes) while grid 3000 planned it. The arm stops at every corner,
    so the cycle time is strokes / 2 times that of one stroke there and back on a fine grid.
    """
    points = zigzag(strokes)
    path = path_from_points(points)
    assert path.stop_s.size == strokes - 1
    expected = strokes / 2 * _stroke_pair_time()
    for grid in grids:
        plan = plan_path(ROBOT, points, PlanOptions(grid_points=grid, conventional=False,
                                                    sample_period=1.0))
        assert plan.cycle_time == pytest.approx(expected, rel=GRID_AGREEMENT), grid
        at_corner = np.isin(plan.profile.s, path.stop_s)
        assert at_corner.sum() == 2 * (strokes - 1)
        assert np.all(plan.profile.x[at_corner] == 0.0)
        assert np.all(plan.profile.x[~at_corner][1:-1] > 0.0)


@pytest.mark.parametrize('grid', [10, 20, 1000])
def test_infeasible_zigzag_is_refused_at_every_grid(grid):
    """With joint_2 unable to hold the arm somewhere on the strokes: refused at every grid."""
    g2 = np.abs(plan_path(ROBOT, zigzag(2), PlanOptions(conventional=False)).g[:, 1]).max()
    limit = 0.95 * g2
    weak = replace(ROBOT, torque_min=np.array([-40.0, -limit, -30.0]),
                   torque_max=np.array([40.0, limit, 30.0]))
    with pytest.raises(TppError) as info:
        plan_path(weak, zigzag(10), PlanOptions(grid_points=grid, conventional=False))
    assert info.value.kind == 'torque_infeasible' and info.value.joint == 'joint_2'


@pytest.mark.parametrize('grid', [10, 100, 1000, 4000])
def test_start_too_fast_to_stop_is_refused_at_every_grid(grid):
    """A start speed the arm cannot brake from within the path: refused on every grid.

    The grid-dependent refinement before a refusal must not turn it into a plan.
    """
    rest = plan_path(ROBOT, SHORT_LINE, PlanOptions(conventional=False))
    v0 = 0.3 * np.sqrt(rest.profile.mvc[0])
    with pytest.raises(TppError) as info:
        plan_path(ROBOT, SHORT_LINE, PlanOptions(grid_points=grid, conventional=False,
                                                 start_speed=v0))
    assert info.value.kind == 'torque_infeasible' and info.value.s is not None


#: A Bezier stroke whose maximum-velocity curve has a sharp dip: at grid 100 the grid admits
#: no profile next to it until the intervals there are refined (test_hard_cases.py, dip_c).
DIP_STROKE = np.array([[0.5742, -0.118, 0.2368], [0.2743, 0.2477, -0.1901],
                       [0.3441, 0.387, 0.3133], [0.4075, -0.0109, -0.1978]])


def test_a_dip_on_every_piece_is_refined_before_a_refusal():
    """Six dip strokes there and back at 100 intervals per piece: planned, not refused.

    Each piece needs the refinement that a single stroke gets; it used to be given to one
    place per round only, so six places were refused after four rounds. The arm stops at
    every reversal, so the time is three times that of the stroke and of its reverse.
    """
    strokes = [(DIP_STROKE if k % 2 == 0 else DIP_STROKE[::-1])[1:] for k in range(6)]
    points = np.vstack([DIP_STROKE[:1]] + strokes)
    options = PlanOptions(grid_points=600, conventional=False, sample_period=1.0)
    plan = plan_path(ROBOT, points, options)
    fine = PlanOptions(grid_points=2000, conventional=False, sample_period=1.0)
    expected = 3 * (plan_path(ROBOT, DIP_STROKE, fine).cycle_time
                    + plan_path(ROBOT, DIP_STROKE[::-1], fine).cycle_time)
    assert plan.cycle_time == pytest.approx(expected, rel=GRID_AGREEMENT)


# ---------------------------------------------------------------------------------------------
# (m) the drive rows from a warm start


def test_drive_profile_from_a_warm_start_is_the_cold_one():
    """A coarser grid's profile as the first linearisation gives the same fixed point.

    So do a guess far above the curve (clipped to it) and one halfway below the result.
    """
    friction = np.array([2.0, 6.0, 1.5])
    robot = dataclasses.replace(ROBOT, drives=dataclasses.replace(
        Drives.none(3), viscous=friction, coulomb=friction))
    options = PlanOptions(grid_points=300, conventional=False, branch='right_up')
    coarse = plan_path(robot, paper.CONTROL_POINTS, options)
    fine = plan_path(robot, paper.CONTROL_POINTS, replace(options, grid_points=600))
    grid, nodes = fine.grid, fine.nodes
    drive_rows = DriveConstraints(nodes.s, fine.m, fine.b, fine.g, robot.torque_min,
                                  robot.torque_max, robot.joint_names, grid.dq, robot.drives,
                                  ddq=grid.ddq, velocity_max=robot.velocity_max,
                                  acceleration_max=robot.acceleration_max,
                                  stop_nodes=nodes.stop_nodes)
    _, cold = drive_optimal_profile(drive_rows, corner_nodes=nodes.stop_nodes,
                                    junction_nodes=nodes.junction_nodes)
    guesses = (np.interp(nodes.s, coarse.nodes.s, coarse.profile.x),
               np.full(len(nodes.s), 1e6), 0.5 * cold.x)
    for guess in guesses:
        _, warm = drive_optimal_profile(drive_rows, corner_nodes=nodes.stop_nodes,
                                        junction_nodes=nodes.junction_nodes, x_guess=guess)
        assert warm.cycle_time == pytest.approx(cold.cycle_time, rel=1e-12)
        np.testing.assert_allclose(warm.x, cold.x, rtol=1e-9, atol=1e-12)


def test_the_trapezoid_added_after_the_plan_is_the_same():
    """with_conventional (the node adds the trapezoid after publishing) = planning with it.

    Also for a plan with an approach (the approach's trapezoid and the path's).
    """
    points = paper.CONTROL_POINTS
    with_it = plan_path(ROBOT, points, PlanOptions())
    later = with_conventional(plan_path(ROBOT, points, PlanOptions(conventional=False)))
    assert later.conventional_cycle_time == with_it.conventional_cycle_time
    assert np.isfinite(later.conventional_cycle_time)
    assert later.cycle_time == with_it.cycle_time
    start = np.array([-0.8, -0.9, 3.4])
    options = PlanOptions(start_configuration=start, approach='plan')
    approached = plan_path(ROBOT, points, options)
    added = with_conventional(plan_path(ROBOT, points, replace(options, conventional=False)))
    assert added.conventional_cycle_time == approached.conventional_cycle_time
    assert added.summary()['conventional_cycle_time'] == \
        approached.summary()['conventional_cycle_time']
