"""The paper's "conventional control": a trapezoidal path-speed profile (Section 7).

Definition used here (the paper only says "constant velocity and acceleration"): from rest,
constant path acceleration s_ddot = +a until s_dot = v, constant s_dot = v, then constant
s_ddot = -a to rest at the end (a triangle when v is never reached). Of all such profiles the
fastest one whose every constraint row (joint torques; and velocity/acceleration limits where
given) holds at every grid node. The same magnitude a is used to speed up and to slow down.

A path with corners (where the arm must stop) gets one such trapezoid per stretch between
stops; the cycle time is their sum.

For a given a, the cruise speed is the largest v whose acceleration phase [0, s1], cruise
phase and deceleration phase [L - s1, L] (s1 = v^2 / 2a) are all admissible; the cycle time
T(a) = (L + 2 s1) / v is then minimised over a (grid search, then bounded golden section).
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from dataclasses import dataclass, replace
import math

import numpy as np
from scipy.optimize import minimize_scalar

from tpp_ros.errors import ErrorKind, TppError
from tpp_ros.planning.constraints import ConstraintRows, largest_admissible


@dataclass(frozen=True)
class TrapezoidProfile:
    """The fastest admissible trapezoid: acceleration a, cruise speed v, switch distance s1."""

    acceleration: float   # m/s^2 (path)
    speed: float          # m/s (path)
    s1: float             # m: end of the acceleration phase
    length: float         # m

    @property
    def cycle_time(self) -> float:
        """Total time (L + 2 s1) / v."""
        return (self.length + 2.0 * self.s1) / self.speed

    def x(self, s):
        """Path speed squared along s (for plotting beside the optimal profile)."""
        s = np.asarray(s, dtype=float)
        a, L = self.acceleration, self.length
        return np.minimum.reduce([2.0 * a * s, np.full_like(s, self.speed ** 2),
                                  2.0 * a * (L - s)]).clip(min=0.0)


def _largest_a(coef, g, lo, hi):
    """Largest a >= 0 with lo <= a coef + g <= hi, per node and row (inf: no bound)."""
    return np.maximum(largest_admissible(coef, hi - g, lo - g), 0.0).min(axis=1)


class _Trapezoids:
    """Everything about the trapezoids on one set of rows that does not depend on a.

    In the acceleration phase node k has u = a and x = 2 a r_k, so each row is linear in a and
    node k admits a <= A_k; the phase [0, s1] is admissible for a exactly when a <= the
    prefix minimum of A up to s1. Likewise from the end for the deceleration phase.

    The cruise at x = v^2 = 2 a s1 must hold on the nodes farther than s1 from both ends. With
    the nodes sorted by that distance d (falling) and phi_i the smallest cruise cap of the
    first i + 1 of them, segment i (s1 in [d_i+1, d_i)) admits s1 up to
    cand_i = min(d_i, phi_i / 2a, s1_max); it is a candidate when cand_i >= d_i+1. Every term
    of cand_i falls with i, so the largest candidate is the first: one scan from the first
    segment s1_max reaches to the first that admits its own lower end, instead of the whole
    (acceleration x node) table. Per acceleration a this costs a few searches and a short
    scan; the values are bit for bit those of the table.
    """

    #: Segments searched one by one for the first candidate before an array search of the rest.
    HEAD = 32

    def __init__(self, rows: ConstraintRows):
        s = rows.s
        self.r = r = s - s[0]
        self.L = L = float(r[-1])
        self.n = len(r)
        lo, hi = rows.lo, rows.hi
        with np.errstate(divide='ignore', invalid='ignore'):
            cap_acc = np.where(r > 0.0, rows.x_cap / (2.0 * r), np.inf)
            cap_dec = np.where(L - r > 0.0, rows.x_cap / (2.0 * (L - r)), np.inf)
        acc = np.minimum(_largest_a(rows.c + 2.0 * rows.b * r[:, None], rows.g, lo, hi),
                         cap_acc)
        dec = np.minimum(_largest_a(-rows.c + 2.0 * rows.b * (L - r)[:, None], rows.g, lo,
                                    hi), cap_dec)
        self.acc_prefix = np.minimum.accumulate(acc)                  # non-increasing
        self.dec_suffix = np.minimum.accumulate(dec[::-1])[::-1]      # non-decreasing
        # Cruise at x = v^2 must hold on the nodes with min(r, L - r) > s1.
        dist = np.minimum(r, L - r)
        order = np.argsort(-dist)
        self.d_sorted = dist[order]
        self.phi = np.minimum.accumulate(_cruise_cap(rows)[order])  # min cap, d >= d_i
        self.seg_lo = np.concatenate((self.d_sorted[1:], [0.0]))
        # Python lists for the per-a searches (bisect compares like searchsorted).
        self._neg_acc = (-self.acc_prefix).tolist()                  # non-decreasing
        self._dec = self.dec_suffix.tolist()
        self._neg_seg_lo = (-self.seg_lo).tolist()                   # non-decreasing
        self._r = r.tolist()
        self._head = min(self.n, self.HEAD)
        self._phi = self.phi[:self._head].tolist()
        self._d = self.d_sorted[:self._head].tolist()
        self._lo = self.seg_lo[:self._head].tolist()

    def _s1_max(self, a: float) -> float:
        """Largest s1 the acceleration and deceleration phases admit at acceleration a."""
        L, n = self.L, self.n
        first_bad = bisect_right(self._neg_acc, -a)
        if first_bad == 0:
            acc_limit = 0.0
        else:
            acc_limit = L if first_bad >= n else self._r[first_bad - 1]
        n_bad = bisect_left(self._dec, a)                       # nodes 0..n_bad-1 fail
        if n_bad >= n:
            dec_limit = 0.0
        else:
            dec_limit = L if n_bad == 0 else L - self._r[n_bad]
        return min(acc_limit, dec_limit, 0.5 * L)

    def s1_scalar(self, a: float) -> float:
        """Largest admissible s1 at the acceleration a > 0 (0 where none)."""
        s1_max = self._s1_max(a)
        if not s1_max > 0.0:
            return 0.0
        # Segments before i0 have d_i+1 > s1_max: not candidates.
        i0 = bisect_left(self._neg_seg_lo, -s1_max)
        two_a = 2.0 * a
        for i in range(i0, self._head):           # the first candidate is nearly always here
            cap = self._phi[i] / two_a
            if cap >= self._lo[i]:
                return max(min(self._d[i], cap, s1_max), 0.0)
        start = max(i0, self._head)
        if start >= self.n:
            return 0.0
        cap = self.phi[start:] / two_a
        ok = cap >= self.seg_lo[start:]
        if not ok.any():
            return 0.0
        i = int(np.argmax(ok))
        return max(min(float(self.d_sorted[start + i]), float(cap[i]), s1_max), 0.0)

    def s1(self, a: np.ndarray) -> np.ndarray:
        """Largest admissible s1 for each acceleration in ``a`` (0 where none).

        :meth:`s1_scalar` for many a at once, to the bit: the same searches (array ones)
        and the same first-candidate scan, over the HEAD segments as one (a x HEAD) table;
        an acceleration without a candidate there is scanned on by :meth:`s1_scalar`.
        """
        a = np.atleast_1d(np.asarray(a, dtype=float))
        L, n, r = self.L, self.n, self.r
        first_bad = np.searchsorted(-self.acc_prefix, -a, side='right')
        acc_limit = np.where(first_bad == 0, 0.0,
                             np.where(first_bad >= n, L, r[np.clip(first_bad - 1, 0, n - 1)]))
        n_bad = np.searchsorted(self.dec_suffix, a, side='left')     # nodes 0..n_bad-1 fail
        dec_limit = np.where(n_bad >= n, 0.0,
                             np.where(n_bad == 0, L, L - r[np.clip(n_bad, 0, n - 1)]))
        s1_max = np.minimum(np.minimum(acc_limit, dec_limit), 0.5 * L)
        # Segments before i0 have d_i+1 > s1_max: not candidates.
        i0 = np.searchsorted(-self.seg_lo, -s1_max, side='left')
        head = np.arange(self._head)
        cap = self.phi[:self._head] / (2.0 * a)[:, None]                  # (a, HEAD)
        candidate = (cap >= self.seg_lo[:self._head]) & (head >= i0[:, None])
        first = candidate.argmax(axis=1)
        found = candidate[np.arange(len(a)), first]
        rows = np.arange(len(a))
        out = np.maximum(np.minimum(np.minimum(self.d_sorted[first], cap[rows, first]), s1_max),
                         0.0)
        out = np.where(found, out, 0.0)
        positive = s1_max > 0.0
        out[~positive] = 0.0
        for i in np.flatnonzero(positive & ~found):
            out[i] = self.s1_scalar(float(a[i]))
        return out

    def time_scalar(self, a: float) -> float:
        """Return the cycle time (L + 2 s1) / v at the acceleration a > 0 (inf if none)."""
        s1 = self.s1_scalar(a)
        if not s1 > 0.0:
            return np.inf
        return (self.L + 2.0 * s1) / math.sqrt(2.0 * a * s1)

    def cycle_time(self, a):
        """Return the cycle time (L + 2 s1) / v for each acceleration a (inf if none) and s1."""
        a = np.atleast_1d(np.asarray(a, dtype=float))
        s1 = self.s1(a)
        v = np.sqrt(2.0 * a * s1)
        with np.errstate(divide='ignore', invalid='ignore'):
            return np.where(s1 > 0.0, (self.L + 2.0 * s1) / v, np.inf), s1


def _cruise_cap(rows: ConstraintRows) -> np.ndarray:
    """Largest x with s_ddot = 0 at each node: b x + g in [lo, hi]."""
    up = largest_admissible(rows.b, rows.hi - rows.g, rows.lo - rows.g)
    return np.minimum(up.min(axis=1), rows.x_cap)


def fastest_trapezoid(rows: ConstraintRows) -> TrapezoidProfile:
    """Return the fastest admissible trapezoidal path-speed profile (see module docstring)."""
    # Upper bound on a: the start (x = 0) must admit s_ddot = a, the end s_ddot = -a.
    a_max = _start_acceleration_bound(rows)
    if not a_max > 0.0:
        raise TppError(ErrorKind.TORQUE_INFEASIBLE, 'no constant acceleration can start the '
                       'motion', s=rows.s[0])
    problem = _Trapezoids(rows)
    grid = a_max * np.logspace(-4, 0, 81)
    times, _ = problem.cycle_time(grid)
    i = int(np.argmin(times))
    if not np.isfinite(times[i]):
        raise TppError(ErrorKind.TORQUE_INFEASIBLE, 'no admissible trapezoidal profile (the '
                       'conventional comparison)', s=rows.s[0])
    lo = np.log(grid[max(i - 1, 0)])
    hi = np.log(grid[min(i + 1, len(grid) - 1)])
    # The time is inf where no cruise fits (e.g. near the ends of a pure reorientation's
    # bracket); Brent's parabolic step then meets inf - inf, harmlessly: silence it.
    with np.errstate(invalid='ignore'):
        res = minimize_scalar(lambda la: problem.time_scalar(float(np.exp(la))),
                              bounds=(lo, hi), method='bounded', options={'xatol': 1e-10})
    best_a = float(np.exp(res.x)) if res.fun < times[i] else float(grid[i])
    _, s1 = problem.cycle_time(best_a)
    return TrapezoidProfile(acceleration=best_a, speed=float(np.sqrt(2.0 * best_a * s1[0])),
                            s1=float(s1[0]), length=problem.L)


def _start_acceleration_bound(rows: ConstraintRows) -> float:
    """Largest a admissible at both ends at rest (c a + g within limits)."""
    bounds = []
    for k, sign in ((0, 1.0), (-1, -1.0)):
        g = rows.g[k]
        bounds.append(largest_admissible(rows.c[k] * sign, rows.hi - g, rows.lo - g).min())
    return float(min(bounds))


@dataclass(frozen=True)
class ConventionalProfile:
    """One fastest trapezoid per stretch between stops; ``starts`` are their first s."""

    trapezoids: tuple
    starts: tuple

    @property
    def cycle_time(self) -> float:
        """Total time of all stretches."""
        return float(sum(t.cycle_time for t in self.trapezoids))

    @property
    def acceleration(self) -> float:
        """Path acceleration a (of the first stretch)."""
        return self.trapezoids[0].acceleration

    @property
    def speed(self) -> float:
        """Cruise speed v (of the first stretch)."""
        return self.trapezoids[0].speed

    def x(self, s):
        """Path speed squared along s."""
        s = np.asarray(s, dtype=float)
        out = np.zeros_like(s)
        for start, trap in zip(self.starts, self.trapezoids):
            inside = (s >= start) & (s <= start + trap.length)
            out[inside] = trap.x(s[inside] - start)
        return out


def conventional_profile(rows: ConstraintRows, stops=()) -> ConventionalProfile:
    """Fastest trapezoid on each stretch between the stop node pairs ``stops`` (corners).

    ``stops`` is (C, 2): the two nodes of each stop junction (``Grid.stops``).
    """
    stops = np.asarray(stops, dtype=int).reshape(-1, 2)
    bounds, first = [], 0
    for left, right in stops[np.argsort(stops[:, 0], kind='stable')]:
        bounds.append((first, left))
        first = right
    bounds.append((first, len(rows.s) - 1))
    traps, starts = [], []
    for i0, i1 in bounds:
        sl = slice(i0, i1 + 1)
        part = replace(rows, s=rows.s[sl], c=rows.c[sl], b=rows.b[sl], g=rows.g[sl],
                       x_cap=rows.x_cap[sl])
        traps.append(fastest_trapezoid(part))
        starts.append(float(rows.s[i0]))
    return ConventionalProfile(trapezoids=tuple(traps), starts=tuple(starts))
