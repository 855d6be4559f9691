"""Time-optimal velocity profile in the phase plane (the paper's Section 6).

State x = s_dot^2, control u = s_ddot, dx/ds = 2u. Each constraint row (see
``constraints.py``) reads ``lo <= c u + b x + g <= hi``; for a torque row this is Eq. 21 and the
admissible acceleration range of Eq. 23 is the intersection of the rows' intervals in u.

Discretisation (second order, limits enforced at every node)
------------------------------------------------------------
Between nodes s_k and s_k+1 the path acceleration varies linearly, from u_k^L at the left end
to u_k^R at the right end, so x = s_dot^2 is exactly quadratic in s and
``x_k+1 - x_k = ds (u_k^L + u_k^R)`` (the trapezoidal rule, exact for linear u). Every row is
enforced at every node with the acceleration on each side of it; s_ddot may jump at a node, as
bang-bang control does. Eliminating u_k^L, u_k^R, each interval is a convex polygon in the two
node values

    P x_k + Q x_k+1 <= R      (4 r^2 + 2 half-planes for r rows)

and the planner works on these polygons only. Forward integration with maximum acceleration is
"largest x_k+1 in the polygon given x_k" (the implicit trapezoidal step of dx/ds = 2 A(s, x)),
backward integration with maximum deceleration is "largest x_k given x_k+1"; both are a minimum
of affine functions, evaluated in closed form.

Algorithm (Section 6)
---------------------
1. ``max_velocity_curve``: x_max(s) of Eq. 23 at the nodes (the largest x for which the rows'
   acceleration ranges overlap), and the grid-consistent curve X_k <= x_max(s_k) (the largest
   x_k that both intervals meeting at node k admit).
2. Backward integration with maximum deceleration from the end state. Where it would rise
   above X it follows X instead, and it leaves X again exactly where a trajectory can leave
   the curve going backward: at the switching points of Section 6 (tangency, Eq. 24-25;
   discontinuities of the curve; zero-inertia points m_i(s) = 0, where Eq. 23 divides by zero
   and integrating towards the curve fails). Plain numerical integration would have to find
   those points first; this sweep meets them on its way, so none is missed.
   The result is the largest x from which the end can still be reached at every s.
3. Forward integration with maximum acceleration from the start state, capped by that curve:
   where it meets the curve the profile switches from acceleration to deceleration.
4. Every interval of the result is checked against its polygon (``interval_violation``).
   The switching points are then read off the profile: where maximum deceleration gives way
   to maximum acceleration on the curve (named by what makes the curve admit it), and where
   acceleration gives way to deceleration (``accel_to_decel``).

On a grid whose half-planes keep their signs (always, away from zero-inertia points, once
ds is small) the result is the componentwise largest admissible profile, hence the one of
least time: the discrete form of the paper's optimality argument.

The two integrations run stretch-wise: while the same half-plane is binding, the recursion
x_k+1 = a_k x_k + b_k is linear and is solved for a whole stretch with cumulative products
(the discrete form of the paper's integrating factor, Eq. 22).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import functools
import math

import numpy as np

from tpp_ros.errors import ErrorKind, HoldingError, NoProfileOnGrid, TppError
from tpp_ros.planning.constraints import ConstraintRows, node_halfplanes
from tpp_ros.planning.time_law import end_accelerations, TimeLaw

_WINDOW = 256        # nodes per vectorised stretch
_REL_TOL = 1e-9      # relative slack when comparing x against the curves
_VIOLATION_TOL = 1e-9   # m^2/s^2: largest accepted excess of a half-plane
_RIDE_FRACTION = 5e-3  # a stretch on the curve longer than this share of the path is an arc
_X_HUGE = 1e9        # stands for "no bound" on x = s_dot^2 (m^2/s^2)
#: Grid positions per pass of the vectorised (r^2, K) computations: over a whole long grid
#: their temporaries leave the CPU cache (at 100000 nodes a pass then costs some 3 times
#: as much per node).
CHUNK = 4096
#: Slack (relative, and absolute in m^2/s^2) within which x counts as on a curve: a few
#: thousand roundings of the sweeps' affine steps.
_ON_CURVE_TOL = 1e-12
#: A pair of half-planes whose eliminated coefficient is below this share of its terms'
#: size is parallel (it bounds nothing): rounding of the products, not a bound.
_PARALLEL_TOL = 1e-13
#: Denominators of the interval bounds below this are zero (no bound from that pair).
_DIVISION_TINY = 1e-300
#: The cumulative product of a stretch's step slopes a_k stays well conditioned only while
#: each slope is near 1 (it leaves that range next to zero-inertia points): a stretch ends
#: before the first slope outside [1/4, 4].
_SLOPE_RANGE = (0.25, 4.0)
#: x within this share of the velocity cap counts as on it (a velocity-limit switch).
_CAP_SHARE = 1e-6
#: Nodes either side of a switching point searched for a sign change of the inertia terms
#: (a zero-inertia point between nodes shows as a sign change near the switch).
_ZERO_INERTIA_REACH = 2


@dataclass(frozen=True)
class SwitchingPoint:
    """Where the optimal profile changes between maximum acceleration and deceleration.

    ``kind`` is one of ``tangent`` (Eq. 24-25), ``discontinuity`` (of the
    maximum-velocity curve), ``zero_inertia`` (some m_i(s) = 0), ``velocity_limit``,
    ``corner`` (the arm must stop) or ``accel_to_decel`` (a forward curve meets a backward one).
    """

    s: float
    kind: str
    index: int


@dataclass(frozen=True)
class PhasePlaneProfile:
    """The optimal profile on the grid and what produced it.

    ``switching_points`` are named when first asked for (:func:`_classify`, a pass over the
    grid): the profile of a refinement round that the next round replaces, and a plan whose
    caller never looks at them, need not pay for it. ``switch_inputs`` are its arguments
    (empty: none to name).
    """

    s: np.ndarray                 # (K+1,) grid
    x: np.ndarray                 # (K+1,) optimal s_dot^2
    time_law: TimeLaw             # s(t) with the end accelerations of every interval
    mvc: np.ndarray               # (K+1,) x_max(s) of Eq. 23 at the nodes
    mvc_grid: np.ndarray          # (K+1,) grid-consistent curve X_k
    controllable: np.ndarray      # (K+1,) backward-integrated curve: the largest x from
    #                               which the end can still be reached
    switch_inputs: tuple = dataclasses.field(default=(), repr=False, compare=False)

    @functools.cached_property
    def switching_points(self) -> tuple:
        """The :class:`SwitchingPoint` s of the profile, in order along the path."""
        return _classify(*self.switch_inputs) if self.switch_inputs else ()

    @property
    def s_dot(self) -> np.ndarray:
        """Optimal path speed at the nodes."""
        return np.sqrt(self.x)

    @property
    def cycle_time(self) -> float:
        """Total time t = int ds / s_dot (Eq. 26)."""
        return self.time_law.duration


# ---------------------------------------------------------------------------------------------
# Constraint geometry


@dataclass(frozen=True)
class IntervalPolygons:
    """Each interval's polygon as affine bounds of one node value in terms of the other.

    Together with x_k <= x_max(s_k) at every node (``mvc``) these are all the half-planes:
    node k's acceleration bound paired with node k+1's (trapezoid with maximum acceleration)
    bounds x_k+1 from above and x_k from below; the deceleration pairs bound x_k from above
    and x_k+1 from below. Arrays have shape (r^2, K); b = inf (or -inf) where a pair bounds
    nothing.

    Row h of every array is the pair (i, j) = divmod(h, r) of node k's row i and node k+1's
    row j. An upper bound and the lower bound of the same pair share their slope (``fwd_a``
    is ``fwd_lo_a``, ``bwd_a`` is ``bwd_lo_a``): a step and its lower bound at the same x
    share one product.
    """

    fwd_a: np.ndarray      # x_k+1 <= fwd_a x_k + fwd_b      (maximum acceleration)
    fwd_b: np.ndarray
    fwd_lo_a: np.ndarray   # x_k+1 >= fwd_lo_a x_k + fwd_lo_b (maximum deceleration)
    fwd_lo_b: np.ndarray
    bwd_a: np.ndarray      # x_k <= bwd_a x_k+1 + bwd_b      (maximum deceleration)
    bwd_b: np.ndarray
    bwd_lo_a: np.ndarray   # x_k >= bwd_lo_a x_k+1 + bwd_lo_b (maximum acceleration)
    bwd_lo_b: np.ndarray
    ds: np.ndarray         # (K,)
    mvc: np.ndarray        # (K+1,) x_max(s_k) of Eq. 23


def interval_polygons(rows: ConstraintRows, mvc: np.ndarray | None = None) -> IntervalPolygons:
    """Build each interval's polygon by eliminating the accelerations at its two ends.

    With w = ds u^L and u^R = (x_k+1 - x_k - w)/ds, node k's half-planes read
    ``A w + ds B x_k <= ds C`` and node k+1's ``-A w - A x_k + (A + ds B) x_k+1 <= ds C``.
    Fourier-Motzkin elimination of w pairs each half-plane bounding w from above with each
    one bounding it from below; the pairs of an acceleration bound at node k (|c_i| u <= C_i -
    B_i x) with one at node k+1 (row j) give

        |c_i| (|c_j'| + ds B_j') x_k+1
            <= |c_j'| (|c_i| - ds B_i) x_k + ds (|c_j'| C_i + |c_i| C_j')

    which is the implicit trapezoidal step x_k+1 = x_k + ds (A_k(x_k) + A_k+1(x_k+1)) with
    both divisions by c multiplied out: zero-inertia points need no special case.
    """
    halfplanes = node_halfplanes(rows)
    mvc = _max_velocity_curve(halfplanes, rows.x_cap) if mvc is None else mvc
    return _interval_polygons(halfplanes, rows.s[1:] - rows.s[:-1], mvc)


def _interval_polygons(halfplanes, ds, mvc) -> IntervalPolygons:
    """:func:`interval_polygons` from the rows' node half-planes (R, K+1) and the steps ds.

    Written as P x_k + Q x_k+1 <= R, the acceleration pair (i at k, j at k+1) has
    -P_ij = |c_j'| (|c_i| - ds B_i) and Q_ij = |c_i| (|c_j'| + ds B_j'). The deceleration pair
    (i at k+1, j at k) has, to the last bit, the coefficients -Q_ji of x_k+1 and -P_ji of x_k
    (only its right-hand side, made of the lower half-planes' C, differs): so the four
    families of bounds share two products and six divisions. Where a pair's coefficient of
    the bounded value is not positive (below _DIVISION_TINY) the pair bounds nothing.
    """
    (A, B, C_up), (_, _, C_low) = halfplanes
    R, K = len(A), len(ds)
    bounds = [np.empty((R, R, K)) for _ in range(6)]
    for part in _chunks(K):
        nodes = slice(part.start, part.stop + 1)
        _pair_bounds(A[:, nodes], B[:, nodes], C_up[:, nodes], C_low[:, nodes], ds[part],
                     [arr[:, :, part] for arr in bounds])
    fwd_a, fwd_b, fwd_lo_b, bwd_a, bwd_b, bwd_lo_b = (arr.reshape(-1, K) for arr in bounds)
    return IntervalPolygons(fwd_a=fwd_a, fwd_b=fwd_b, fwd_lo_a=fwd_a, fwd_lo_b=fwd_lo_b,
                            bwd_a=bwd_a, bwd_b=bwd_b, bwd_lo_a=bwd_a, bwd_lo_b=bwd_lo_b,
                            ds=ds, mvc=mvc)


def _pair_bounds(A, B, C_up, C_low, ds, out):
    """Fill the bounds of n intervals from their n + 1 nodes (see :func:`_interval_polygons`).

    ``out`` is (fwd_a, fwd_b, fwd_lo_b, bwd_a, bwd_b, bwd_lo_b), (R, R, n) each.
    """
    A0, A1 = A[:, :-1], A[:, 1:]                         # |c| at node k and at node k+1
    dB0, dB1 = ds * B[:, :-1], ds * B[:, 1:]
    minus_P = A1[None, :, :] * (A0 - dB0)[:, None, :]    # (R, R, n): pair (i at k, j at k+1)
    Q = A0[:, None, :] * (A1 + dB1)[None, :, :]
    R_up = ds * (A1[None, :, :] * C_up[:, None, :-1] + A0[:, None, :] * C_up[None, :, 1:])
    R_low = ds * (A1[None, :, :] * C_low[:, None, :-1] + A0[:, None, :] * C_low[None, :, 1:])
    fwd_a, fwd_b, fwd_lo_b, bwd_a, bwd_b, bwd_lo_b = out
    # Divide everywhere (one call per array is far cheaper than a masked division) and
    # overwrite the few pairs that bound nothing.
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        for num, den, quotient in ((minus_P, Q, fwd_a), (R_up, Q, fwd_b), (R_low, Q, fwd_lo_b),
                                   (Q, minus_P, bwd_a), (R_low, minus_P, bwd_b),
                                   (R_up, minus_P, bwd_lo_b)):
            np.divide(num, den, out=quotient)
    np.negative(fwd_lo_b, out=fwd_lo_b)
    np.negative(bwd_lo_b, out=bwd_lo_b)
    for den, arrays in ((Q, (fwd_a, fwd_b, fwd_lo_b)), (minus_P, (bwd_a, bwd_b, bwd_lo_b))):
        void = ~(den > _DIVISION_TINY)
        if void.any():
            for arr, nothing in zip(arrays, (0.0, np.inf, -np.inf)):
                arr[void] = nothing


def _backward_sweep_arrays(poly: IntervalPolygons):
    """bwd_a, bwd_b reversed along the grid for the backward sweep, as contiguous copies.

    Their rows are put in the order of the deceleration pairs (node k+1's row first), in
    which the sweep has always met them: where two pairs bind equally it continues along
    the first.
    """
    r = math.isqrt(len(poly.bwd_a))
    K = len(poly.ds)
    return tuple(np.ascontiguousarray(arr.reshape(r, r, K).transpose(1, 0, 2)[:, :, ::-1])
                 .reshape(-1, K) for arr in (poly.bwd_a, poly.bwd_b))


@functools.lru_cache(maxsize=16)
def _row_pairs(count: int):
    """Row indices (i, j) of every unordered pair i < j of ``count`` rows (cached: a few)."""
    return np.triu_indices(count, 1)


def max_velocity_curve(rows: ConstraintRows) -> np.ndarray:
    """Maximum-velocity curve x_max(s) = s_dot_max^2 of Eq. 23 at the nodes, shape (K+1,).

    At each node the admissible accelerations of all rows (Eq. 23) must overlap; x_max is the
    largest x for which they do. Computed division-free (Fourier-Motzkin on the pairs of rows)
    so that zero-inertia points, where Eq. 23 divides by m_i = 0, need no special case.
    """
    return _max_velocity_curve(node_halfplanes(rows), rows.x_cap)


def _max_velocity_curve(halfplanes, x_cap) -> np.ndarray:
    """:func:`max_velocity_curve` from the node half-planes (R, K+1).

    Row i's upper bound on u (|c_i| u <= C_i - B_i x) and row j's lower one (-|c_j| u <=
    C'_j + B_j x) overlap while (B_i |c_j| - B_j |c_i|) x <= C_i |c_j| + C'_j |c_i|: a bound
    on x where that coefficient is positive (beyond the rounding of its two products). The
    pair (j, i) has the same coefficient negated, so each unordered pair {i, j} bounds x at
    most once: by the ordered pair whose coefficient is positive.
    """
    (A, B, C_up), (_, _, C_low) = halfplanes
    R, n = A.shape
    upper = np.full(n, np.inf)
    if R < 2:
        return np.minimum(upper, x_cap)
    i, j = _row_pairs(R)
    for part in _chunks(n):
        Ai, Aj, Bi, Bj = A[i, part], A[j, part], B[i, part], B[j, part]
        BiAj, BjAi = Bi * Aj, Bj * Ai
        coef = BiAj - BjAi                           # pair (i, j); pair (j, i) has -coef
        size = np.abs(BiAj) + np.abs(BjAi)
        rhs = np.where(coef > 0.0, C_up[i, part] * Aj + C_low[j, part] * Ai,
                       C_up[j, part] * Ai + C_low[i, part] * Aj)
        bounded = np.abs(coef) > _PARALLEL_TOL * size
        with np.errstate(divide='ignore', invalid='ignore'):
            bound = np.where(bounded, rhs / np.abs(coef), np.inf)
        bound.min(axis=0, out=upper[part])
    return np.minimum(upper, x_cap)


def _chunks(count: int):
    """Slices of at most CHUNK consecutive grid positions covering ``count`` of them."""
    return [slice(start, start + CHUNK) for start in range(0, count, CHUNK)]


def _step(a, b, x):
    """Evaluate min_h(a x + b) for finite node values x (K,); a, b are (H, K).

    One (H, K) temporary, added to in place (a x + b would allocate a second one).
    """
    out = np.empty(len(x))
    for part in _chunks(len(x)):
        terms = a[:, part] * x[part]
        terms += b[:, part]
        terms.min(axis=0, out=out[part])
    return out


def _steps(a, b, b_lo, x):
    """Evaluate a step and its lower bound (they share the slopes a): min and max over h."""
    upper, lower = np.empty(len(x)), np.empty(len(x))
    for part in _chunks(len(x)):
        ax = a[:, part] * x[part]
        (ax + b[:, part]).min(axis=0, out=upper[part])
        (ax + b_lo[:, part]).max(axis=0, out=lower[part])
    return upper, lower


def grid_velocity_curve(poly: IntervalPolygons, mvc: np.ndarray) -> np.ndarray:
    """Grid-consistent curve X_k <= x_max(s_k): the largest x_k both neighbouring intervals admit.

    The projection of interval k's polygon onto x_k is bounded by the backward step from
    x_max(s_k+1) when that point can be reached at all (else x_max(s_k) itself); likewise for
    the interval before with the forward step.
    """
    top = np.minimum(mvc, _X_HUGE)
    bwd, bwd_lo = _steps(poly.bwd_a, poly.bwd_b, poly.bwd_lo_b, top[1:])
    left = np.where(bwd_lo <= bwd, np.minimum(top[:-1], bwd), top[:-1])
    fwd, fwd_lo = _steps(poly.fwd_a, poly.fwd_b, poly.fwd_lo_b, top[:-1])
    right = np.where(fwd_lo <= fwd, np.minimum(top[1:], fwd), top[1:])
    X = top.copy()
    X[:-1] = np.minimum(X[:-1], left)
    X[1:] = np.minimum(X[1:], right)
    return np.maximum(X, 0.0)


# ---------------------------------------------------------------------------------------------
# Integration


def _sweep(a, b, cap, x0, stretch_ends=None):
    """Integrate x_k+1 = min(min_h(a[h, k] x_k + b[h, k]), cap[k+1]) from x_0 = x0 to the end.

    The steps are maximum acceleration (forward arrays) or maximum deceleration (the backward
    arrays, reversed); where the step would cross ``cap`` the result follows the cap. Returns
    the values at every node. ``stretch_ends``: nodes (sorted) that no stretch passes, as
    if each were the end of the grid: the ends of grids laid end to end (the branch
    ranking's), where a stretch over the whole window would be computed for nothing (the
    next grid starts afresh from rest), and each grid's stretches are then those of its own
    sweep.
    """
    K = a.shape[1]
    # The values so far; past the current node a stretch is first computed in place, and
    # the nodes it does not keep are computed again by the next one.
    xs = np.empty(K + 1)
    xs[0] = x0
    k, x = 0, x0
    finite_cap = np.minimum(cap, _X_HUGE)
    # Nodes from which the cap itself can be followed to the next node, and the others.
    ride = _step(a, b, finite_cap[:-1]) >= finite_cap[1:] * (1.0 - _ON_CURVE_TOL)
    leave = np.flatnonzero(~ride)
    # What each stretch tests, once for all the nodes: whether x is on the cap, whether a
    # step is above it, and which steps suit the cumulative product (it is only well
    # conditioned for steps near the identity; they leave it near zero-inertia points).
    on_cap = cap * (1.0 - _ON_CURVE_TOL)
    above_cap = cap * (1.0 + _REL_TOL) + _ON_CURVE_TOL * (1.0 + x0)
    suited = (a > _SLOPE_RANGE[0]) & (a < _SLOPE_RANGE[1]) & np.isfinite(b)
    while k < K:
        if x >= on_cap[k] and ride[k]:
            j = leave[leave.searchsorted(k)] if leave.size and leave[-1] >= k else K
            xs[k + 1:j + 1] = cap[k + 1:j + 1]
            k, x = j, float(cap[j])
            continue
        vals = a[:, k] * x + b[:, k]
        h = int(vals.argmin())
        W = min(K - k, _WINDOW)
        if stretch_ends is not None:
            W = min(W, int(stretch_ends[stretch_ends.searchsorted(k, side='right')]) - k)
        # A stretch ends before the first step that does not suit the cumulative product.
        fit = suited[h, k:k + W]
        first_unfit = int(fit.argmin())
        if not fit[first_unfit]:
            W = first_unfit
        seq = xs[k + 1:k + 1 + max(W, 1)]
        if W == 0:
            seq[0] = vals[h]
            W = 1
            capped = seq[0] > above_cap[k + 1]
        else:
            Pc = a[h, k:k + W].cumprod()
            np.multiply(Pc, x + (b[h, k:k + W] / Pc).cumsum(), out=seq)
            # It ends at its first step above the cap if not before: the steps up to there
            # are checked to keep the stretch while the same half-plane stays the binding
            # one (at x before each step: xs[k:], in place).
            above = seq > above_cap[k + 1:k + 1 + W]
            W = int(above.argmax()) + 1
            capped = bool(above[W - 1])
            if not capped:
                W = len(seq)
            true = np.minimum.reduce(a[:, k:k + W] * xs[k:k + W] + b[:, k:k + W])
            off = true < seq[:W] - _ON_CURVE_TOL * (np.abs(true) + 1.0)
            i = int(off.argmax())
            if off[i]:
                # The steps before it are below the cap; the one it replaces may not be.
                seq[i] = true[i]
                W = i + 1
                capped = seq[i] > above_cap[k + 1 + i]
        if capped:
            np.minimum(seq[:W], cap[k + 1:k + 1 + W], out=seq[:W])
        k += W
        x = float(xs[k])
    return xs


def interval_violation(poly: IntervalPolygons, x: np.ndarray) -> np.ndarray:
    """Largest excess of each interval's constraints at (x_k, x_k+1), relative to x."""
    return _interval_violation(poly, x, _steps(poly.fwd_a, poly.fwd_b, poly.fwd_lo_b, x[:-1]),
                               _steps(poly.bwd_a, poly.bwd_b, poly.bwd_lo_b, x[1:]))


def _interval_violation(poly, x, fwd_steps, bwd_steps):
    """Return :func:`interval_violation` given the steps (see :func:`_steps`).

    ``fwd_steps`` are the forward step and its lower bound from x_k, ``bwd_steps`` the
    backward ones from x_k+1, (K,) each.
    """
    x0, x1 = x[:-1], x[1:]
    (fwd, fwd_lo), (bwd, bwd_lo) = fwd_steps, bwd_steps
    excess = np.maximum.reduce([x1 - fwd, fwd_lo - x1, x0 - bwd, bwd_lo - x0,
                                x0 - poly.mvc[:-1], x1 - poly.mvc[1:], -x0, -x1])
    return excess / (1.0 + np.maximum(x0, x1))


def time_optimal_profile(rows: ConstraintRows, x_start: float = 0.0, x_end: float = 0.0,
                         corner_nodes=(), junction_nodes=(),
                         check_holding: bool = True,
                         switching_points: bool = True, steps=None,
                         rest_nodes=()) -> PhasePlaneProfile:
    """Compute the time-optimal s_dot(s) for the constraint rows (Section 6).

    ``check_holding=False`` leaves the holding check to the caller (the drive rows hold the
    arm at rest with static friction, see :func:`drive_optimal_profile`);
    ``switching_points=False`` leaves the profile's switching points unnamed (an empty
    tuple: the branch ranking needs only the times); else they are named when first asked
    for (:attr:`PhasePlaneProfile.switching_points`). ``steps``: the interval lengths (K,),
    if not the differences of ``rows.s`` (the branch ranking's grids laid end to end: each
    one's own steps, to the bit, where the differences of the shifted s would round);
    ``rest_nodes``: nodes inside the grid where the arm is at rest as at a start or end
    from rest (there, their grids' ends): x = 0 there, and only there (a zero velocity cap
    would also lower the grid-consistent curve next to them), and no stretch of the sweeps
    passes one (see :func:`_sweep`).
    """
    s = rows.s
    K = len(s) - 1
    ds = s[1:] - s[:-1] if steps is None else steps
    if K < 1 or (ds < 0.0).any() or s[-1] <= s[0]:
        raise TppError(ErrorKind.INVALID_INPUT, 'the grid needs at least 2 nodes, in '
                       'increasing order')
    if check_holding:
        require_holding(rows)
    halfplanes = node_halfplanes(rows)
    mvc = _max_velocity_curve(halfplanes, rows.x_cap)
    poly = _interval_polygons(halfplanes, ds, mvc)
    X = grid_velocity_curve(poly, mvc)
    for value, k, name in ((x_start, 0, 'start'), (x_end, K, 'end')):
        if value > X[k] * (1.0 + _REL_TOL) + _ON_CURVE_TOL:
            raise TppError(ErrorKind.INVALID_INPUT, f'{name} path speed {np.sqrt(value):.4g} '
                           f'm/s exceeds the largest admissible {np.sqrt(X[k]):.4g} m/s',
                           s=s[k])
    X[0] = min(X[0], x_start)
    X[-1] = min(X[-1], x_end)
    ends = (None, None)
    if len(rest_nodes):
        rest_nodes = np.unique(np.asarray(rest_nodes, dtype=int))
        X[rest_nodes] = 0.0
        # No stretch of the sweeps passes a rest node (in the backward sweep's reversed
        # order too) or the grid's end.
        ends = (np.append(rest_nodes, K), np.append(K - rest_nodes[::-1], K))
    # Backward integration with maximum deceleration from the end (on reversed arrays); where
    # it would cross the maximum-velocity curve it follows the curve and leaves it again at
    # the next switching point (tangent, discontinuity or zero-inertia point) it reaches.
    controllable = _sweep(*_backward_sweep_arrays(poly), X[::-1], X[-1], ends[1])[::-1]
    # Forward integration with maximum acceleration, never above that curve: where it meets
    # it, the profile switches from acceleration to deceleration.
    env = _sweep(poly.fwd_a, poly.fwd_b, controllable, X[0], ends[0])
    # Largest x_k+1 that maximum acceleration reaches from x_k, and largest x_k from which
    # maximum deceleration reaches x_k+1: the accuracy check and the switching points use both.
    fwd_steps = _steps(poly.fwd_a, poly.fwd_b, poly.fwd_lo_b, env[:-1])
    bwd_steps = _steps(poly.bwd_a, poly.bwd_b, poly.bwd_lo_b, env[1:])
    violation = _interval_violation(poly, env, fwd_steps, bwd_steps)
    if violation.max() > _VIOLATION_TOL:
        bad = np.flatnonzero(violation > _VIOLATION_TOL)
        raise NoProfileOnGrid('no admissible velocity profile found (the limits are too '
                              'tight here)', s=s, intervals=bad, excess=violation[bad])
    if env[-1] < x_end * (1.0 - _REL_TOL) - _ON_CURVE_TOL:
        raise TppError(ErrorKind.INVALID_INPUT, f'end path speed {np.sqrt(x_end):.4g} m/s '
                       f'cannot be reached: the fastest admissible arrival is '
                       f'{np.sqrt(env[-1]):.4g} m/s', s=s[-1])
    root = np.sqrt(env)
    stuck = (root[:-1] + root[1:] <= 0.0) & (poly.ds > 0.0)
    if stuck.any():
        bad = np.flatnonzero(stuck)
        raise NoProfileOnGrid('the arm cannot move off this point within its limits', s=s,
                              intervals=bad, excess=np.ones(len(bad)))
    u_left, u_right = end_accelerations(rows, env, halfplanes, ds)
    law = TimeLaw.from_profile(s, env, u_left, u_right, ds)
    points = () if not switching_points else (
        rows, env, X, fwd_steps[0], bwd_steps[0], poly.ds, corner_nodes, junction_nodes)
    return PhasePlaneProfile(s=s, x=env, time_law=law, mvc=mvc, mvc_grid=X,
                             controllable=controllable, switch_inputs=points)


def require_holding(rows: ConstraintRows):
    """Raise HoldingError unless every node can hold the arm at rest (docs/design.md, choice)."""
    excess = np.maximum(rows.g - rows.hi, rows.lo - rows.g)
    if (excess > 0.0).any():
        k, r = np.unravel_index(int(np.argmax(excess)), excess.shape)
        need = rows.g[k, r] * rows.scale[r]
        raise HoldingError(f'{rows.names[r]}: holding the arm at rest needs {need:.4g}, '
                           f'outside the limits [{rows.lo[r] * rows.scale[r]:.4g}, '
                           f'{rows.hi[r] * rows.scale[r]:.4g}]', s=rows.s[k],
                           joint=rows.joint_name(r), joint_index=int(rows.joint[r]))


def _curve_kind(rows, k, X, corner, junction):
    """Name what makes the maximum-velocity curve admit a switch at node k."""
    K = len(X) - 1
    if k in corner:
        return 'corner'
    if k in junction:
        return 'discontinuity'
    if np.isfinite(rows.x_cap[k]) and rows.x_cap[k] <= X[k] * (1.0 + _CAP_SHARE):
        return 'velocity_limit'
    lo_k, hi_k = max(k - _ZERO_INERTIA_REACH, 0), min(k + _ZERO_INERTIA_REACH, K)
    torque_c = rows.c[lo_k:hi_k + 1, rows.is_torque]
    if (np.sign(torque_c) != np.sign(torque_c[0])).any():
        return 'zero_inertia'
    return 'tangent'


#: What an interval of the profile does (see :func:`_classify`): maximum acceleration,
#: maximum deceleration, both (on the maximum-velocity curve) or neither.
_NEITHER, _ACC, _DEC, _BOTH = 0, 1, 2, 3


def _classify(rows, x, X, fwd, bwd, ds, corner_nodes, junction_nodes):
    """Find the switching points of the final profile from what each interval does.

    An interval is at maximum acceleration (x_k+1 = ``fwd``, the forward step from x_k:
    _ACC), maximum deceleration (x_k = ``bwd``, the backward step from x_k+1: _DEC), both
    (or on the maximum-velocity curve: _BOTH) or neither (_NEITHER: where a forward and a
    backward curve meet). A run of _ACC followed by one of _DEC is an
    acceleration-to-deceleration switch; _DEC followed by _ACC is a switching point on the
    curve (Eq. 24-25), named by :func:`_curve_kind`.
    """
    corner = set(int(k) for k in corner_nodes)
    junction = set(int(k) for k in junction_nodes)
    tol = _REL_TOL * (1.0 + x)
    acc = x[1:] >= fwd - tol[1:]
    dec = x[:-1] >= bwd - tol[:-1]
    near_curve = x >= X - tol
    on_curve = near_curve[:-1] & near_curve[1:]
    label = np.where(on_curve, _BOTH, _ACC * acc + _DEC * dec)    # acc and dec: _BOTH
    idx = np.flatnonzero(ds > 0.0)          # zero-length junction intervals say nothing
    lab = label[idx]
    cut = np.flatnonzero(lab[1:] != lab[:-1]) + 1
    first_of = np.concatenate(([0], cut))
    last_of = np.concatenate((cut - 1, [len(lab) - 1]))
    # Runs of equal label: (label, first interval, last interval).
    runs = list(zip(lab[first_of].tolist(), idx[first_of].tolist(), idx[last_of].tolist()))
    points = []
    bangs = [i for i, r in enumerate(runs) if r[0] in (_ACC, _DEC)]
    for i0, i1 in zip(bangs[:-1], bangs[1:]):
        first, last = runs[i0], runs[i1]
        lo_node, hi_node = first[2] + 1, last[1]       # nodes between the two bang arcs
        ride = [r for r in runs[i0 + 1:i1] if r[0] == _BOTH
                and rows.s[r[2] + 1] - rows.s[r[1]] > _RIDE_FRACTION * rows.s[-1]]
        if ride:
            for r in ride:
                for k in (r[1], r[2] + 1):
                    points.append(SwitchingPoint(float(rows.s[k]),
                                                 _curve_kind(rows, k, X, corner, junction), k))
        elif first[0] == _ACC and last[0] == _DEC:
            k = (lo_node + hi_node) // 2
            s_mid = 0.5 * (rows.s[lo_node] + rows.s[hi_node]) if hi_node > lo_node \
                else float(rows.s[lo_node])
            points.append(SwitchingPoint(float(s_mid), 'accel_to_decel', int(k)))
        elif first[0] == _DEC and last[0] == _ACC:
            window = np.arange(max(lo_node - 1, 0), min(hi_node + 1, len(x) - 1) + 1)
            ratio = np.divide(x[window], X[window], out=np.zeros(len(window)),
                              where=X[window] > 0.0)
            ratio[X[window] == 0.0] = 1.0
            at_corner = [k for k in window if k in corner]
            k = at_corner[0] if at_corner else int(window[np.argmax(ratio)])
            points.append(SwitchingPoint(float(rows.s[k]),
                                         _curve_kind(rows, k, X, corner, junction), k))
    return tuple(points)


# ---------------------------------------------------------------------------------------------
# Velocity-dependent bounds (real drives)

#: Most linearisation rounds of :func:`drive_optimal_profile`.
DRIVE_MAX_ROUNDS = 60
#: The rounds end when no node's x moves by more than this (relative to 1 + max x).
DRIVE_TOL = 1e-13
#: A round that admits no profile is retried with xbar scaled by this.
DRIVE_BACKTRACK = 0.5
#: Consecutive such retries before the refusal is final.
DRIVE_BACKTRACKS = 6


def drive_optimal_profile(drive_rows, x_start: float = 0.0, x_end: float = 0.0,
                          corner_nodes=(), junction_nodes=(), x_guess=None):
    """Time-optimal profile with velocity-dependent bounds (friction, torque-speed limits).

    With y = s_dot = sqrt(x) the rows read ``lo <= c u + b x + e y + g <= hi``
    (``tpp_ros.planning.constraints.DriveConstraints``): at a fixed x they are linear in u,
    and the admissible interval [D(s, x), A(s, x)] closes at the maximum-velocity curve. The
    planner solves them by successive linearisation: at a profile xbar every e y is replaced
    by its tangent ``e (ybar + x / ybar) / 2`` (exact at x = xbar, a Newton step in x), the
    linear problem is solved by the sweeps above (implicit trapezoidal integration, switching
    points, the grid-consistent curve), and xbar is set to the result until no node moves.
    At the fixed point every node's rows are the exact ones at its own x: each forward step is
    the implicit trapezoidal step with the bounds evaluated at the current x, and where the
    profile rides the curve it is on the exact (velocity-dependent) curve. The first round
    takes xbar = 0 (the y-terms left out), or ``x_guess`` (K+1,) if given: a warm start, such
    as the profile of the grid before a refinement interpolated onto this one (on the
    paper's path with friction it saves two of five rounds); where the rounds from it admit
    no profile, they start again from rest. Returns ``(rows, profile)``: the rows linearised
    at the result, and the profile whose ``mvc`` is the exact curve
    (:meth:`DriveConstraints.max_velocity_curve`, bisection on x vectorised over the nodes).
    """
    require_holding(drive_rows.rest_rows())
    mvc = drive_rows.max_velocity_curve()
    rest = np.zeros(len(drive_rows.s))
    warm = x_guess is not None
    xbar = np.minimum(np.maximum(np.asarray(x_guess, dtype=float), 0.0), mvc) if warm else rest
    step = np.inf
    failures = 0
    for _ in range(DRIVE_MAX_ROUNDS):
        rows = drive_rows.at(xbar)
        try:
            profile = time_optimal_profile(rows, x_start, x_end, corner_nodes, junction_nodes,
                                           check_holding=False)
            failures = 0
        except NoProfileOnGrid as exc:
            if warm:                    # the guess misled the tangents: start from rest
                warm, xbar = False, rest
                continue
            failures += 1
            if not xbar.any() or failures > DRIVE_BACKTRACKS:
                raise NoProfileOnGrid(f'{exc.reason} with the velocity-dependent limits '
                                      '(friction, torque-speed): e.g. the admissible speeds '
                                      'there exclude slow motion', s=drive_rows.s,
                                      intervals=exc.intervals, excess=exc.excess) from None
            # Far from the result the tangent can over-state a term at low speed (it is exact
            # only at xbar): step back towards rest, where the first round planned.
            xbar = DRIVE_BACKTRACK * xbar
            continue
        x = profile.x
        step = float(np.abs(x - xbar).max())
        # Never linearise above the exact curve: there Newton's tangent can cut it to zero.
        xbar = np.minimum(x, mvc)
        if step <= DRIVE_TOL * (1.0 + float(x.max())):
            break
    else:
        raise NoProfileOnGrid(f'the velocity-dependent limits did not settle in '
                              f'{DRIVE_MAX_ROUNDS} rounds (last change of s_dot^2 {step:.3g})',
                              s=drive_rows.s, intervals=np.array([0]), excess=np.ones(1))
    return rows, dataclasses.replace(profile, mvc=mvc)
