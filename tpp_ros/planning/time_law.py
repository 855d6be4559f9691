"""The time law s(t) of a phase-plane profile, and the cycle time (Eq. 26).

On each grid interval the path acceleration is linear in s, from u^L at the left node to u^R
at the right one, so x(s) = s_dot^2 is the quadratic ``x_k + 2 u^L r + (u^R - u^L) r^2 / ds``
(r = s - s_k) and the interval takes ``dt = int_0^ds dr / sqrt(x)``. The integral is computed
after the substitution r = ds (1 - cos theta) / 2, which removes the 1/sqrt singularity where
the arm starts or stops (x = 0 at an end), and 8-point Gauss-Legendre in theta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpp_ros.planning.constraints import ConstraintRows, node_halfplanes

#: Gauss-Legendre nodes per interval for the time integral: after the substitution the
#: integrand is smooth, and 8 nodes give the interval times to rounding (docs/design.md).
TIME_QUADRATURE_NODES = 8
#: Rows whose (scaled, dimensionless) coefficient of s_ddot is below this in magnitude bound
#: x only, not s_ddot (zero-inertia points): they are left out of the acceleration range.
ZERO_COEFFICIENT = 1e-12
#: A start (stop) from rest whose acceleration at the resting node is below this share of
#: the interval's total would take x ~ (s - s_k)^2, an infinite time: constant acceleration
#: is used there instead.
WEAK_START_SHARE = 0.01
#: Intervals per pass of the quadrature (its temporaries are 8 times as many).
TIME_CHUNK = 4096
#: Newton-bisection steps for s(t) inside one interval: bisection alone halves the bracket
#: each step, so this many always reach rounding; Newton ends it after a few.
TIME_SOLVE_STEPS = 100
#: Relative tolerance (of the time and of the interval length) that ends those steps.
TIME_SOLVE_TOL = 1e-15

_THETA, _THETA_W = np.polynomial.legendre.leggauss(TIME_QUADRATURE_NODES)
_THETA = 0.5 * np.pi * (_THETA + 1.0)
_THETA_W = 0.5 * np.pi * _THETA_W
#: r = ds (1 - cos theta) / 2 and dr/dtheta = ds sin(theta) / 2 at the nodes, per unit ds
#: (the halving is exact, so these give the same bits as halving ds r first).
_R_OF_THETA = 0.5 * (1.0 - np.cos(_THETA))
_DR_OF_THETA = 0.5 * np.sin(_THETA)


def acceleration_bounds(rows: ConstraintRows, x: np.ndarray, halfplanes=None):
    """Admissible s_ddot range [D(s, x), A(s, x)] of Eq. 23 at every node for the given x.

    Rows with (numerically) zero inertia coefficient bound x, not s_ddot, and are skipped.
    ``halfplanes`` are the rows' :func:`node_halfplanes`, if already at hand.
    """
    (A, B, C_up), (_, _, C_low) = node_halfplanes(rows) if halfplanes is None else halfplanes
    # Row i admits -(C_low_i + B_i x) / A_i <= u <= (C_up_i - B_i x) / A_i.
    Bx = B * x
    with np.errstate(divide='ignore', invalid='ignore'):
        upper = (C_up - Bx) / A
        lower = (C_low + Bx) / A
    free = A <= ZERO_COEFFICIENT
    if free.any():
        upper[free] = np.inf
        lower[free] = np.inf
    return -lower.min(axis=0), upper.min(axis=0)


def end_accelerations(rows: ConstraintRows, x: np.ndarray, halfplanes=None, ds=None):
    """Split each interval's x_k+1 - x_k = ds (u^L + u^R) into admissible end accelerations.

    u^L must lie in node k's range and u^R in node k+1's. On a bang-bang arc the split is
    forced (both ends saturated); elsewhere the one closest to constant acceleration is used.
    ``halfplanes`` are the rows' :func:`node_halfplanes`, if already at hand; ``ds`` the
    interval lengths (K,), if not the differences of ``rows.s``.
    """
    ds = rows.s[1:] - rows.s[:-1] if ds is None else ds
    D, A = acceleration_bounds(rows, x, halfplanes)
    moving = ds > 0.0
    total = _per_length(x[1:] - x[:-1], ds, moving)
    lo = np.maximum(D[:-1], total - A[1:])
    hi = np.minimum(A[:-1], total - D[1:])
    mid = np.where(lo <= hi, 0.5 * total, 0.5 * (lo + hi))
    u_left = np.minimum(np.maximum(mid, np.minimum(lo, hi)), np.maximum(lo, hi))   # clip
    # Leaving (or reaching) rest with next to no acceleration at the resting node would take
    # x ~ (s - s_k)^2 and an infinite time; there the curve pins x near zero anyway (the
    # limits leave almost no acceleration), and constant acceleration is used instead.
    weak_start = moving & (x[:-1] <= 0.0) & (u_left < WEAK_START_SHARE * total)
    weak_stop = moving & (x[1:] <= 0.0) & (total - u_left > WEAK_START_SHARE * total)
    u_left = np.where(weak_start | weak_stop, 0.5 * total, u_left)
    return u_left, total - u_left


def _per_length(value, ds, moving):
    """Divide value by ds on the intervals of positive length; 0 on the zero-length ones."""
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(moving, value / ds, 0.0)


def _quadratic_x(x0, u_left, gamma, r):
    return np.maximum(x0 + 2.0 * u_left * r + gamma * r * r, 0.0)


def _time_to(x0, u_left, gamma, r):
    """Time to travel r along an interval from its left node, elementwise."""
    r = r[..., None]
    rr = r * _R_OF_THETA
    dr = r * _DR_OF_THETA
    # x of the interval's quadratic at rr (as _quadratic_x), (..., nodes).
    x = (2.0 * u_left)[..., None] * rr
    x += x0[..., None]
    curve = gamma[..., None] * rr
    curve *= rr
    x += curve
    np.maximum(x, 0.0, out=x)
    with np.errstate(divide='ignore', invalid='ignore'):
        f = dr / np.sqrt(x)
    still = ~(dr > 0.0)                 # r = 0 (a zero-length interval): no time
    if still.any():
        f[still] = 0.0
    return f @ _THETA_W


@dataclass(frozen=True)
class TimeLaw:
    """s(t), s_dot(t), s_ddot(t) of a profile; ``t`` holds the time at each node."""

    s: np.ndarray
    x: np.ndarray
    u_left: np.ndarray
    u_right: np.ndarray
    dt: np.ndarray
    t: np.ndarray

    @classmethod
    def from_profile(cls, s, x, u_left, u_right, ds=None):
        """Integrate the interval times of the profile (Eq. 26).

        ``ds``: the interval lengths (K,), if not the differences of ``s``.
        """
        ds = s[1:] - s[:-1] if ds is None else ds
        gamma = _per_length(u_right - u_left, ds, ds > 0.0)
        dt = np.empty(len(ds))
        for start in range(0, len(ds), TIME_CHUNK):    # (n, 8) temporaries stay in the cache
            part = slice(start, start + TIME_CHUNK)
            dt[part] = _time_to(x[:-1][part], u_left[part], gamma[part], ds[part])
        return cls(s=s, x=x, u_left=u_left, u_right=u_right, dt=dt,
                   t=np.concatenate(([0.0], np.cumsum(dt))))

    @property
    def duration(self) -> float:
        """Cycle time t_f = int ds / s_dot (Eq. 26)."""
        return float(self.t[-1])

    def evaluate(self, t):
        """Return s, s_dot, s_ddot at times t (clipped to [0, duration])."""
        t = np.minimum(np.maximum(np.atleast_1d(np.asarray(t, dtype=float)), 0.0),
                       self.duration)
        k = np.minimum(np.maximum(np.searchsorted(self.t, t, side='right') - 1, 0),
                       len(self.dt) - 1)
        k1 = k + 1
        t_left, t_right, s_left = self.t[k], self.t[k1], self.s[k]
        u_left, u_right = self.u_left[k], self.u_right[k]
        tau = t - t_left
        ds = self.s[k1] - s_left
        gamma = _per_length(u_right - u_left, ds, ds > 0.0)
        # Solve from the nearer end of the interval (in time), so that a start or a stop
        # (x = 0 at that end, where dt/ds is infinite) is always the well-conditioned side.
        from_right = tau > 0.5 * self.dt[k]
        x0 = np.where(from_right, self.x[k1], self.x[k])
        u0 = np.where(from_right, -u_right, u_left)
        elapsed = np.where(from_right, t_right - t, tau)
        r_end = _distance_after(x0, u0, gamma, elapsed, ds)
        x = _quadratic_x(x0, u0, gamma, r_end)
        r = np.where(from_right, ds - r_end, r_end)
        return s_left + r, np.sqrt(x), u_left + gamma * r


def _distance_after(x0, u0, gamma, elapsed, ds):
    """Distance r travelled in time ``elapsed`` from an end with x0, initial s_ddot u0.

    Newton's method on the travel time, which increases with r, safeguarded by bisection:
    where x nearly vanishes inside the interval (a slow start or stop) a plain Newton step
    can jump to the far end, where the speed is zero and Newton cannot come back.
    """
    lo, hi = np.zeros_like(ds), np.array(ds, dtype=float)
    # Started from the Taylor polynomial of r(t) to t^4 (s_ddot = u0 + gamma r, so that
    # d^3s/dt^3 = gamma s_dot and d^4s/dt^4 = gamma s_ddot): one Newton step fewer than
    # from constant acceleration.
    v0 = np.sqrt(x0)
    r = elapsed * (v0 + elapsed * (0.5 * u0 + elapsed * gamma * (v0 / 6.0
                                                                 + elapsed * u0 / 24.0)))
    r = np.minimum(np.maximum(r, 0.0), ds)
    bracket_tol = TIME_SOLVE_TOL * ds
    two_u0 = 2.0 * u0
    for _ in range(TIME_SOLVE_STEPS):
        err = _time_to(x0, u0, gamma, r) - elapsed
        done = (np.abs(err) < TIME_SOLVE_TOL) | (hi - lo <= bracket_tol)
        if done.all():
            break
        lo = np.where(err < 0.0, r, lo)
        hi = np.where(err > 0.0, r, hi)
        speed = np.sqrt(np.maximum(x0 + two_u0 * r + gamma * r * r, 0.0))   # _quadratic_x
        newton = r - err * speed
        inside = (newton > lo) & (newton < hi)
        r = np.where(done, r, np.where(inside, newton, 0.5 * (lo + hi)))
    return r
