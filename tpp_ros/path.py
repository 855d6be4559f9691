"""Cartesian paths parameterised by arc length s (Eq. 17-18). Knows nothing of robots.

A path answers, for any array of s in [0, L], the point p(s), the unit tangent p_s = dp/ds and
p_ss = d^2p/ds^2 (curvature vector), exactly (to rounding), not by finite differences.

- :class:`LinePath`: the straight line between two points.
- :class:`BezierPath`: the cubic Bezier of Eq. 17, ``p(u) = U M_b R``, with the arc length
  s(u) = int |p_u| du by Gauss-Legendre quadrature and u(s) by Newton's method safeguarded by
  bisection (exact to rounding also near an end where |p_u| vanishes).
- :class:`CompositePath`: pieces joined end to end (a composite Bezier from 3n+1 points).
  Where the tangent turns at a junction (a corner) the arm must stop: see ``stop_s``.
"""

from __future__ import annotations

import functools

import numpy as np

from tpp_ros.chunks import even_slices
from tpp_ros.errors import TppError
from tpp_ros.planning.grid import Grid

#: Bernstein basis matrix M_b of Eq. 17: p(u) = [1 u u^2 u^3] M_b R.
BEZIER_BASIS = np.array([[1.0, 0.0, 0.0, 0.0],
                         [-3.0, 3.0, 0.0, 0.0],
                         [3.0, -6.0, 3.0, 0.0],
                         [-1.0, 3.0, -3.0, 1.0]])

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
_MIN_LENGTH = 1e-9            # m: shorter than this is not a path
_CORNER_COS = np.cos(np.deg2rad(0.01))   # tangents turning more than this at a junction
_MAX_COORDINATE = 1e6         # m: beyond this the arc-length arithmetic overflows
_EPS = np.finfo(float).eps
#: u(s) is solved until s(u) - s is this many times the distance of s to the nearer table node
#: (a few rounding units: the residual is computed from that node).
_SOLVE_TOLERANCE = 4.0 * _EPS
#: Bound on the safeguarded Newton iterations of u(s). Bisection alone would narrow the
#: bracket of 1/128 to adjacent doubles in at most ~64 steps near u = 0 (down to ~1e-300 with
#: a vanishing |p_u|, a few more); Newton's steps make it far fewer.
_SOLVE_ITERATIONS = 100
#: Evaluations a Bezier path keeps for repeated position arrays (see BezierPath.evaluate),
#: each of at most _RECENT_POSITIONS positions (some 2 MB).
_RECENT = 4
_RECENT_POSITIONS = 25_000
#: Most positions per evaluation pass of a Bezier path, so that its (8, n) temporaries stay
#: near the CPU (passes of ~3300 positions timed 15 % faster alone, but not inside a plan).
_CHUNK = 16384


def _check_points(points, count=None) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise TppError('invalid_input', f'control points must be an (n, 3) array, got shape '
                       f'{pts.shape}')
    if count is not None and pts.shape[0] != count:
        raise TppError('invalid_input', f'expected {count} control points, got {pts.shape[0]}')
    if not np.isfinite(pts).all():
        raise TppError('invalid_input', 'control points contain NaN or infinite values')
    if pts.size and np.abs(pts).max() > _MAX_COORDINATE:
        k = int(np.argmax(np.abs(pts).max(axis=1)))
        raise TppError('invalid_input', f'control point {k} {pts[k].tolist()} has a coordinate '
                       f'beyond {_MAX_COORDINATE:g} m')
    return pts


def parse_points(text: str) -> np.ndarray:
    """Parse ``"x,y,z x,y,z ..."`` into an (n, 3) array.

    Each coordinate is a plain finite decimal number: ``float()``'s extras (digit
    separators such as ``0_3``, ``nan``, ``inf``) are refused with TppError('invalid_input').
    """
    def number(item: str) -> float:
        try:
            value = float(item) if '_' not in item else float('nan')
        except ValueError:
            value = float('nan')
        if not np.isfinite(value):
            raise TppError('invalid_input', f'cannot read points {text!r}: {item!r} is not a '
                           'finite number; use "x,y,z x,y,z ..."')
        return value

    pts = [[number(v) for v in item.split(',')] for item in text.split()]
    if not pts or any(len(p) != 3 for p in pts):
        raise TppError('invalid_input', f'every point needs 3 coordinates: {text!r}')
    return np.array(pts)


class Path:
    """Interface of an arc-length parameterised curve."""

    length: float

    def evaluate(self, s, piece=None):
        """Return p, p_s, p_ss at the path positions ``s``, each of shape (N, 3).

        ``piece`` (optional, (N,) int) says which smooth piece each s belongs to, for points
        on a junction where the two sides differ; by default a junction belongs to the later
        piece.
        """
        raise NotImplementedError

    @property
    def piece_lengths(self) -> np.ndarray:
        """Lengths of the smooth pieces (one for a single curve)."""
        return np.array([self.length])

    @property
    def stop_s(self) -> np.ndarray:
        """Interior positions where the arm must be at rest (corners)."""
        return np.zeros(0)

    @property
    def stop_junctions(self) -> np.ndarray:
        """Per junction between pieces k and k+1, whether the arm must stop there (bool)."""
        return np.zeros(len(self.piece_lengths) - 1, dtype=bool)

    def pieces(self):
        """Return the smooth pieces in order (a single curve is its own only piece)."""
        return [self]

    def grid(self, intervals: int) -> Grid:
        """Return a grid of about ``intervals`` intervals, uniform in s on each piece.

        Each piece gets its share of ``intervals`` by length, and at least
        MIN_PIECE_INTERVALS. Every junction is a node twice (once per side, a zero-length
        interval between), so that a jump of the curvature (or a corner) lies exactly on the
        grid; the corners are the grid's stops (see :class:`tpp_ros.planning.grid.Grid`).
        """
        return Grid.uniform(self.piece_lengths, self.stop_junctions, intervals)


@functools.lru_cache(maxsize=8)
def _uniform_table(intervals: int) -> np.ndarray:
    """Return the u grid of the arc-length table, 0 to 1 in ``intervals`` steps (read-only)."""
    u = np.linspace(0.0, 1.0, intervals + 1)
    u.flags.writeable = False
    return u


def _cross_rows(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (k, 3) arrays: np.cross's arithmetic without its overhead."""
    return np.stack((u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1], u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                     u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]), axis=1)


class LinePath(Path):
    """Straight line p(s) = p0 + s (p1 - p0)/|p1 - p0|."""

    def __init__(self, p0, p1):
        pts = _check_points([p0, p1], 2)
        delta = pts[1] - pts[0]
        self.length = float(np.linalg.norm(delta))
        if self.length < _MIN_LENGTH:
            raise TppError('degenerate_path', 'the two points coincide: the path has zero '
                           'length')
        self.start = pts[0]
        self.direction = delta / self.length
        self.control_points = pts

    def evaluate(self, s, piece=None):
        """Return p, p_s, p_ss (the last is zero on a line)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        p = self.start + s[:, None] * self.direction
        p_s = np.broadcast_to(self.direction, p.shape).copy()
        return p, p_s, np.zeros_like(p)


class BezierPath(Path):
    """Cubic Bezier curve of Eq. 17 from four control points r0..r3, by arc length (Eq. 18).

    The arc length s(u) = int |p_u| du is tabulated by Gauss-Legendre quadrature. u(s) starts
    from a quintic Hermite interpolation of that table (du/ds = 1/|p_u| and d^2u/ds^2 at its
    nodes) and is solved to rounding by Newton's method safeguarded by bisection on the
    monotone s(u), inside the table interval (see :meth:`parameter`); a Newton step whose
    remaining residual is bounded below the tolerance ends it. This holds also near an end whose
    control points coincide (p0 = p1 or p2 = p3), where |p_u| vanishes and u(s) ~ sqrt(s) is
    not smooth (a plain Newton iteration there stopped up to 1e-3 away in u).

    p_u, p_uu and p_u x p_uu are evaluated in Bernstein form from the exact control-point
    differences, so that they keep their relative accuracy where p_u vanishes at an end; p_ss
    is ``(p_u x p_uu) x p_u / |p_u|^4``, free of the cancellation in ``p_uu - (p_uu . p_s) p_s``.
    """

    def __init__(self, control_points, table_intervals: int = 128):
        self.control_points = _check_points(control_points, 4)
        coeff = BEZIER_BASIS @ self.control_points            # p(u) = sum_k coeff[k] u^k
        self._c = coeff
        # Control-point differences a, b, c: p_u = 3 (a w^2 + 2 b u w + c u^2), w = 1 - u.
        self._diff = np.diff(self.control_points, axis=0)
        a, b, c = self._diff
        self._d2 = np.array([6.0 * (b - a), 6.0 * (c - b)])         # p_uu = d2[0] w + d2[1] u
        # p_u x p_uu = 18 (w^2 a x b + u w a x c + u^2 b x c).
        self._cross = 18.0 * _cross_rows(self._diff[[0, 0, 1]], self._diff[[1, 2, 2]])
        # |p_u|^2 = sum_k speed2[k] w^(4-k) u^k: where p0 = p1 (a = 0) or p2 = p3 (c = 0) the
        # terms that vanish at that end are exact zeros, so |p_u| keeps its relative accuracy.
        self._speed2 = 9.0 * np.array([a @ a, 4.0 * (a @ b), 4.0 * (b @ b) + 2.0 * (a @ c),
                                       4.0 * (b @ c), c @ c])
        # Arc-length table s(u_j) on a uniform u grid, Gauss-Legendre on each interval.
        self._u_table = _uniform_table(table_intervals)
        seg = self._integrate_speed(self._u_table[:-1], self._u_table[1:])
        self._s_table = np.concatenate(([0.0], np.cumsum(seg)))
        self._v_table = self._speed(self._u_table)
        self._curve_table = np.linalg.norm(self._accel_vec(self._u_table), axis=-1)  # |p_uu|
        # |p_uu| is linear in u: its largest value bounds |d^2 s/du^2| = |d|p_u|/du| anywhere.
        self._curve_max = float(self._curve_table.max())
        self._jerk = np.linalg.norm(self._d2[1] - self._d2[0])     # |p_uuu|
        self._recent = ()             # ((s key, (p, p_s, p_ss)), ...), newest first
        self._hermite = self._hermite_table()
        self.length = float(self._s_table[-1])
        if self.length < _MIN_LENGTH:
            raise TppError('degenerate_path', 'all control points coincide: the path has zero '
                           'length')

    def _hermite_table(self):
        """Per table interval, h u'(s) and h^2 u''(s) at both nodes (h: the interval in s).

        u' = 1/|p_u|, u'' = -(p_u . p_uu)/|p_u|^4. Where |p_u| is small at a node (below
        |p_uu| times the interval in u, see :meth:`parameter`) u(s) is not smooth there: the
        slope is bounded by 3 (u1 - u0) and the second derivative dropped.
        """
        u, v = self._u_table, self._v_table
        h, h_u = np.diff(self._s_table), np.diff(u)
        safe = np.where(v > 0.0, v, 1.0)
        bend = np.where(v > 0.0, -np.sum(self._speed_vec(u) * self._accel_vec(u), axis=-1)
                        / safe ** 4, 0.0)
        rows = []
        for node in (slice(0, -1), slice(1, None)):
            vk = v[node]
            slope = np.minimum(np.where(vk > 0.0, h / safe[node], h_u), 3.0 * h_u)
            smooth = vk >= self._curve_table[node] * h_u
            rows += [slope, np.where(smooth, h * h * bend[node], 0.0)]
        return np.array(rows)                 # m0, k0, m1, k1: (4, intervals)

    def point(self, u):
        """Return p(u) for parameter values u in [0, 1] (Eq. 17)."""
        u = np.asarray(u, dtype=float)
        c = self._c
        return c[0] + u[..., None] * (c[1] + u[..., None] * (c[2] + u[..., None] * c[3]))

    def _speed_vec(self, u):
        """p_u(u) in Bernstein form: exact zero terms stay zero at coinciding control points."""
        u = np.asarray(u, dtype=float)[..., None]
        w = 1.0 - u
        a, b, c = self._diff
        return 3.0 * (a * (w * w) + b * (2.0 * u * w) + c * (u * u))

    def _accel_vec(self, u):
        """p_uu(u)."""
        u = np.asarray(u, dtype=float)[..., None]
        return self._d2[0] * (1.0 - u) + self._d2[1] * u

    def _speed(self, u):
        """|p_u(u)| from the Bernstein quartic |p_u|^2, exact to rounding also at a zero end."""
        b = self._speed2
        w = 1.0 - u
        w2, u2, wu = w * w, u * u, w * u
        # w2 (b0 w2 + b1 w u + b2 u2) + u2 (b3 w u + b4 u2), in place: on the quadrature's
        # (8, N) nodes the temporaries, not the products, are the cost.
        sq = b[0] * w2
        sq += b[1] * wu
        sq += b[2] * u2
        sq *= w2
        tail = b[3] * wu
        tail += b[4] * u2
        tail *= u2
        sq += tail
        np.maximum(sq, 0.0, out=sq)
        return np.sqrt(sq, out=sq)

    def _integrate_speed(self, u0, u1):
        """Return int_{u0}^{u1} |p_u| du by 8-point Gauss-Legendre for 1-D arrays u0, u1."""
        half = 0.5 * (u1 - u0)
        mid = 0.5 * (u1 + u0)
        nodes = mid + half * _GL_NODES[:, None]                   # (8, N): contiguous rows
        return half * (_GL_WEIGHTS @ self._speed(nodes))

    def parameter(self, s):
        """Return u(s), the inverse of the arc length, to rounding.

        On the table interval [u0, u1] holding s, the equation s(u) = s is solved from the
        nearer node: ``int_{u0}^{u} |p_u| = s - s0`` in the lower half of the interval,
        ``int_{u}^{u1} |p_u| = s1 - s`` in the upper half, so that the residual keeps its
        relative accuracy near either end of the path. Newton steps on the monotone s(u) are
        kept inside a bracket that every evaluation shrinks, and replaced by bisection
        whenever they would leave it (as they do near a zero of |p_u|, where s(u) ~ u^2).
        A value ends its iteration when its residual is a few rounding units of that distance,
        when the Newton correction is below the resolution of u, or when no double is left
        inside its bracket. Vectorised: only the values not yet done are iterated.
        """
        shape = np.shape(s)
        s = np.minimum(np.maximum(np.asarray(s, dtype=float).ravel(), 0.0), self.length)
        j = np.minimum(np.maximum(np.searchsorted(self._s_table, s, side='right') - 1, 0),
                       len(self._u_table) - 2)
        u0, s0, v0 = self._u_table[j], self._s_table[j], self._v_table[j]
        u1, s1, v1 = self._u_table[j + 1], self._s_table[j + 1], self._v_table[j + 1]
        h = s1 - s0
        t = np.divide(s - s0, h, out=np.zeros_like(s), where=h > 0)
        # Starting value: quintic Hermite in s with du/ds = 1/|p_u| and d^2u/ds^2 at the
        # nodes (see _hermite_table). Away from a zero of |p_u| one Newton step then reaches
        # rounding.
        m0, k0, m1, k1 = self._hermite[:, j]
        t2 = t * t
        t3 = t2 * t
        rest = 1.0 - t
        rest2 = rest * rest                     # products: float powers are slower
        rise = t3 * (10.0 - t * (15.0 - 6.0 * t))
        u = ((1.0 - rise) * u0 + rise * u1 + (t - t3 * (6.0 - t * (8.0 - 3.0 * t))) * m0
             - t3 * (4.0 - t * (7.0 - 3.0 * t)) * m1
             + 0.5 * t2 * (rest2 * rest) * k0 + 0.5 * t3 * rest2 * k1)
        # Near a node where |p_u| is small (or zero: coinciding control points) u(s) is not
        # smooth and the Hermite guess is poor: there start from the quadratic model
        # s - s_k = v_k d + |p_uu| d^2 / 2 about the nearer node k (d = |u - u_k|), or from
        # s - s_k = |p_uuu| d^3 / 6 where p_uu vanishes too (three coinciding points).
        left = (s - s0) <= (s1 - s)
        node_u = np.where(left, u0, u1)
        node_v = np.where(left, v0, v1)
        h_u = u1 - u0
        curve = self._curve_table[np.where(left, j, j + 1)]
        jerk = self._jerk
        slow = node_v < curve * h_u
        flat = (node_v < jerk * h_u * h_u) & (curve < jerk * h_u)
        if (slow | flat).any():
            dist = np.where(left, s - s0, s1 - s)
            root = np.sqrt(node_v ** 2 + 2.0 * curve * dist)
            step = np.divide(2.0 * dist, node_v + root, out=np.zeros_like(dist),
                             where=slow & (root > 0.0))
            if flat.any():
                step[flat] = np.cbrt(6.0 * dist[flat] / jerk)
            u = np.where(slow | flat, np.where(left, node_u + step, node_u - step), u)
        u = np.minimum(np.maximum(u, u0), u1)
        return self._solve(s, u, u0, s0, u1, s1).reshape(shape)

    def _solve(self, s, u, u0, s0, u1, s1):
        """Solve s(u) = s on [u0, u1] (s(u0) = s0 <= s <= s1 = s(u1)) from the guess u."""
        u = u.copy()
        left = (s - s0) <= (s1 - s)
        target = np.where(left, s - s0, s1 - s)          # >= 0: distance to the nearer node
        lo, hi = u0.copy(), u1.copy()
        active = slice(None)              # all values at first, then the indices not done
        for _ in range(_SOLVE_ITERATIONS):
            x, lf, tg = u[active], left[active], target[active]
            part = self._integrate_speed(np.where(lf, u0[active], x), np.where(lf, x, u1[active]))
            err = np.where(lf, part - tg, tg - part)                # s(u) - s
            speed = self._speed(x)
            a, b = lo[active], hi[active]
            # Done: residual of rounding, a Newton correction below the resolution of u, or
            # no double left inside the bracket.
            a = np.where(err < 0.0, x, a)
            b = np.where(err > 0.0, x, b)
            mid = 0.5 * (a + b)
            done = ((np.abs(err) <= _SOLVE_TOLERANCE * tg)
                    | (np.abs(err) <= _EPS * x * speed) | (mid <= a) | (mid >= b))
            step = x - np.divide(err, speed, out=np.full_like(err, np.inf), where=speed > 0.0)
            inside = (step > a) & (step < b)
            # A Newton step leaves the residual |s''| dx^2 / 2 <= max |p_uu| dx^2 / 2: where
            # that is within a quarter of the tolerance, the step is the solution as it stands.
            dx = x - step
            solved = inside & (0.5 * self._curve_max * dx * dx <= 0.25 * _SOLVE_TOLERANCE * tg)
            u[active] = np.where(done, x, np.where(inside, step, mid))    # x may be a view
            done |= solved
            lo[active], hi[active] = a, b
            active = np.flatnonzero(~done) if isinstance(active, slice) else active[~done]
            if not len(active):
                break
        return u

    def evaluate(self, s, piece=None):
        """Return p, p_s, p_ss by the chain rule through u(s) (Eq. 18).

        The last _RECENT results (of up to _RECENT_POSITIONS positions) are kept, copies
        handed out: a plan evaluates the same grid once per IK branch it tries.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        key = (s.shape, s.tobytes()) if len(s) <= _RECENT_POSITIONS else None
        for seen, result in self._recent:
            if seen == key:
                return tuple(a.copy(order='K') for a in result)
        if len(s) <= _CHUNK:
            result = self._evaluate(s)
        else:                               # chunks whose temporaries stay in the CPU cache
            result = tuple(np.empty((3, len(s))).T for _ in range(3))     # as one pass has it
            for part in even_slices(len(s), _CHUNK):
                for whole, piece in zip(result, self._evaluate(s[part])):
                    whole[part] = piece
        if key is not None:
            # One assignment: a thread evaluating meanwhile sees the old tuple or the new one.
            self._recent = ((key, tuple(a.copy(order='K') for a in result)),) \
                + self._recent[:_RECENT - 1]
        return result

    def _evaluate(self, s):
        # Component-first (3, N) arrays, returned transposed: the same arithmetic as point,
        # _speed_vec and _accel_vec, on contiguous rows.
        u = self.parameter(s)
        w = 1.0 - u
        c0, c1, c2, c3 = self._c[:, :, None]
        p = c0 + u * (c1 + u * (c2 + u * c3))
        a, b, c = self._diff[:, :, None]
        pu = 3.0 * (a * (w * w) + b * (2.0 * u * w) + c * (u * u))
        speed = np.sqrt(pu[0] * pu[0] + pu[1] * pu[1] + pu[2] * pu[2])
        # Where p_u vanishes (coinciding control points at an end) the tangent is the limit
        # direction p_uu; the curvature there is irrelevant because the arm is at rest.
        tiny = speed < 1e-12 * max(self.length, 1.0)
        safe = np.where(tiny, 1.0, speed)
        p_s = pu / safe
        if tiny.any():
            # p_u ~ p_uu (u - u0) near the zero: the tangent is +p_uu leaving u0 = 0 and
            # -p_uu arriving at u0 = 1. Where p_uu vanishes too (three coinciding control
            # points) p_u ~ p_uuu (u - u0)^2 / 2: the tangent is +p_uuu at either end.
            puu = self._accel_vec(u[tiny])
            lim = np.where((u[tiny] > 0.5)[:, None], -puu, puu)
            norm = np.linalg.norm(lim, axis=-1, keepdims=True)
            flat = norm[:, 0] < 1e-12 * max(self.length, 1.0)
            p_uuu = self._d2[1] - self._d2[0]
            lim[flat] = p_uuu
            norm[flat] = np.linalg.norm(p_uuu)
            p_s[:, tiny] = (lim / norm).T
        # p_ss = (p_uu - (p_uu . p_s) p_s) / |p_u|^2 = (p_u x p_uu) x p_u / |p_u|^4.
        x0, x1, x2 = self._cross[:, :, None]
        n = x0 * (w * w) + x1 * (u * w) + x2 * (u * u)            # p_u x p_uu
        safe2 = safe * safe
        p_ss = np.array((n[1] * pu[2] - n[2] * pu[1], n[2] * pu[0] - n[0] * pu[2],
                         n[0] * pu[1] - n[1] * pu[0])) / (safe2 * safe2)
        p_ss[:, tiny] = 0.0
        return p.T, p_s.T, p_ss.T


class CompositePath(Path):
    """Smooth pieces joined end to end; s runs over all of them."""

    def __init__(self, pieces):
        self._pieces = list(pieces)
        self._lengths = np.array([p.length for p in self._pieces])
        self._starts = np.concatenate(([0.0], np.cumsum(self._lengths)))
        self.length = float(self._starts[-1])
        self.control_points = np.concatenate(
            [self._pieces[0].control_points] + [p.control_points[1:] for p in self._pieces[1:]])
        turns = [float(self._pieces[k].evaluate(np.array([self._lengths[k]]))[1][0]
                       @ self._pieces[k + 1].evaluate(np.array([0.0]))[1][0]) < _CORNER_COS
                 for k in range(len(self._pieces) - 1)]
        self._stop_junctions = np.array(turns, dtype=bool)

    @property
    def piece_lengths(self) -> np.ndarray:
        """Lengths of the pieces."""
        return self._lengths

    @property
    def stop_s(self) -> np.ndarray:
        """Junctions where the tangent turns (corners): the arm must stop there."""
        return self._starts[1:-1][self._stop_junctions]

    @property
    def stop_junctions(self) -> np.ndarray:
        """Per junction, whether the tangent turns there (a corner, where the arm stops)."""
        return self._stop_junctions

    def pieces(self):
        """Return the pieces in order."""
        return list(self._pieces)

    def evaluate(self, s, piece=None):
        """Evaluate each s on its piece (by default a junction point on the later piece)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if piece is None:
            idx = np.clip(np.searchsorted(self._starts, s, side='right') - 1, 0,
                          len(self._pieces) - 1)
        else:
            idx = np.asarray(piece)
        out = [np.empty((len(s), 3)) for _ in range(3)]
        for k, piece in enumerate(self._pieces):
            sel = idx == k
            if sel.any():
                for arr, val in zip(out, piece.evaluate(s[sel] - self._starts[k])):
                    arr[sel] = val
        return tuple(out)


def path_from_points(points) -> Path:
    """Build the path the number of points asks for (paper's Section 6).

    2 points: straight line; 4: cubic Bezier (Eq. 17); 3n+1 with n >= 2: composite Bezier of n
    cubic pieces sharing end points.
    """
    pts = _check_points(points)
    count = pts.shape[0]
    if count == 2:
        return LinePath(pts[0], pts[1])
    if count == 4:
        return BezierPath(pts)
    if count >= 7 and (count - 1) % 3 == 0:
        pieces = []
        for k in range((count - 1) // 3):
            try:
                pieces.append(BezierPath(pts[3 * k:3 * k + 4]))
            except TppError as exc:
                raise TppError('degenerate_path', f'Bezier piece {k + 1}: {exc.reason}') from None
        return CompositePath(pieces)
    raise TppError('invalid_input', f'{count} control points: give 2 (straight line), 4 (cubic '
                   'Bezier) or 3n+1 (composite Bezier of n pieces)')
