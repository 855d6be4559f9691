"""Task paths: a tool pose (position and orientation) along a path parameter s. Knows no robot.

A pose is ``(x, y, z, qx, qy, qz, qw)``: position in m, orientation as a quaternion in the order
of geometry_msgs/Pose (normalised here; see :mod:`tpp_ros.orientation`). 2, 4 or 3n+1 poses
make one SLERP line, one cubic Bezier piece, or a composite of n cubic pieces sharing end poses,
as :func:`tpp_ros.path.path_from_points` does for points. On each piece the position is today's
curve of :mod:`tpp_ros.path` in its Bezier parameter u, and the orientation at the same u is
``SLERP(q0, q1, u)`` (2 poses) or the spherical Bezier of the four control orientations.

The path parameter s
--------------------
The planner needs s in [0, L] with L > 0 on every piece. s is defined piece by piece, and the
pieces' lengths add up:

- a piece whose position moves (control points not all within 1e-9 m, the bound of
  :mod:`tpp_ros.path`): **s is the arc length of the position, in m**, exactly as for a
  position-only path, so the planner's speeds (m/s), lengths and errors keep their meaning and a
  pose path with constant orientation is the position path it was;
- a piece whose positions coincide (a pure reorientation): **s = rho phi**, where
  ``phi(u) = int_0^u |omega_u| du`` is the rotation angle the tool has turned through (rad, the
  arc length of the orientation curve on SO(3)) and ``rho`` is ``rotation_length_scale``
  (m/rad, default :data:`ROTATION_LENGTH_SCALE` = 1 m/rad, so that s in m reads as the angle
  in rad). The arc length of the position cannot serve (it is zero); the angle turned through
  is the natural measure of progress of a rotation, and a constant rho keeps s in m throughout.
  rho changes nothing in the planned motion (up to the grid): the time-optimal motion along a
  geometric path does not depend on how the path is parameterised (s -> rho s only scales s-dot
  by rho and s-ddot by rho); rho only sets the unit of the path speed reported on that piece and
  how grid intervals are shared with moving pieces.

Derivatives
-----------
With u(s) on a piece, ``u_s = 1/|m_u|`` and ``u_ss = -(m_u . m_uu)/|m_u|^4``, where m is the
curve s measures (m = p, or m = rho q on SO(3) with ``m_u = rho omega_u``). The task-space
derivatives are 6-vectors ``x_s = [p_s; omega_s]`` and ``x_ss = [p_ss; d omega_s/ds]``::

    omega_s = omega_u u_s                               (rad/m)
    d omega_s/ds = alpha_u u_s^2 + omega_u u_ss         (rad/m^2)

with omega_u, alpha_u exact from :func:`tpp_ros.orientation.curve_rates` (base frame), and
p_s, p_ss by Eq. 18 as :mod:`tpp_ros.path` computes them (equal to rounding; at points where
p_u vanishes, its limits). On a moving piece u(s) is the position curve's own
(:meth:`tpp_ros.path.BezierPath.parameter`, exact to rounding, also near ends where p_u
vanishes), so that s is exactly the arc length of :mod:`tpp_ros.path`; on a pure reorientation
it comes from a table of s(u) by the same Gauss-Legendre rule, with an error below 1e-12
relative, also near ends where the speed vanishes. All samples of all pieces are evaluated in
one vectorised pass (only u(s) loops over pieces).

Corners
-------
The joint velocity is ``q-dot = J^-1 x_s s-dot``: wherever x_s jumps at a junction the arm must
be at rest there (``stop_s``). A junction is a stop if the weighted jump
``|[delta p_s; rho delta omega_s]|`` exceeds :data:`CORNER_CHORD`, the chord ``2 sin(0.005 deg)``
between unit tangents 0.01 deg apart. For positions alone that is exactly the corner rule of
:mod:`tpp_ros.path` (tangent turning by more than 0.01 deg); for orientations it catches a turn of
the angular-velocity direction and also a jump of its magnitude (equally a jump of q-dot), and a
junction between a moving piece and a pure reorientation (p_s jumps between 1 and 0).
"""

from __future__ import annotations

import re
from typing import NamedTuple

import numpy as np

from tpp_ros.errors import TppError
from tpp_ros.orientation import (curve_rates_by_component, normalize_quaternions,
                                 OrientationCurve, quaternion_to_matrix)
from tpp_ros.path import BEZIER_BASIS, BezierPath, CompositePath, LinePath, Path

#: rho (m/rad): s advances rho per radian turned on a pure-reorientation piece (module docstring).
ROTATION_LENGTH_SCALE = 1.0
#: Weighted jump of x_s at a junction beyond which the arm must stop: the chord between unit
#: tangents 0.01 deg apart, i.e. the corner rule of tpp_ros.path.
CORNER_CHORD = 2.0 * np.sin(np.deg2rad(0.005))
#: rad: a pure reorientation turning less than this is no path (as 1e-9 m is none in path.py).
MIN_ANGLE = 1e-9
#: m: the coordinate bound of tpp_ros.path (beyond it the arc-length arithmetic overflows); the
#: parser applies it to quaternion components too (their scale is free, so a component beyond
#: it is a mistake such as shifted fields, and its square could overflow).
MAX_COORDINATE = 1e6
#: The most poses parse_poses reads (100 Bezier pieces): evaluation runs one vectorised pass per
#: piece, so the cost of a grid grows with the number of pieces, not only with the grid.
MAX_POSES = 3 * 100 + 1
#: Longest text parse_poses reads: MAX_POSES poses of 7 fields, each at most 32 characters
#: (a double's repr needs 24) plus one separator.
MAX_TEXT = MAX_POSES * 7 * 33
#: A decimal number in ASCII: no '_' digit separators, no nan/inf, no hex, no Unicode digits
#: (all of which Python's float() accepts).
_NUMBER = re.compile(r'[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?')
#: Relative |m_u| below which a piece's speed counts as zero (the threshold of tpp_ros.path).
_TINY_SPEED = 1e-12
#: Gauss-Legendre rule for s(u) on each table interval (that of tpp_ros.path).
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
#: Relative error of s(u(s)) up to which the quintic interpolation of u(s) is used as it is.
_QUINTIC_TOLERANCE = 1e-12
#: Relative error of s(u(s)) to which u(s) is solved elsewhere (a few units of rounding).
_ARC_TOLERANCE = 1e-15
#: Bisection halves the bracket, 1/128 wide, to below 1e-16 in about 46 steps; Newton's steps
#: make it far fewer: this bound is never the one that stops the iteration on a valid piece.
_ARC_ITERATIONS = 64


class PoseEvaluation(NamedTuple):
    """A task path evaluated at N positions s."""

    #: Position (N, 3), m, base frame.
    p: np.ndarray
    #: Orientation (N, 4), unit quaternions (qx, qy, qz, qw).
    q: np.ndarray
    #: dx/ds (N, 6): [p_s (m/m); omega_s (rad/m)], base frame.
    x_s: np.ndarray
    #: d2x/ds2 (N, 6): [p_ss (1/m); d omega_s/ds (rad/m^2)], base frame.
    x_ss: np.ndarray

    @property
    def rotation(self) -> np.ndarray:
        """Rotation matrices (N, 3, 3) of q: tool-frame vectors to the base frame."""
        return quaternion_to_matrix(self.q)


class _ArcLength:
    """s(u) = int_0^u v du for a speed v(u) = |m_u| >= 0, and its inverse u(s), on a table.

    s(u) is tabulated by 8-point Gauss-Legendre quadrature on 128 uniform u intervals (the
    table of :class:`tpp_ros.path.BezierPath`). u(s) is the quintic Hermite interpolation of the
    table with the exact ``u_s = 1/v`` and ``u_ss = -v_u/v^3`` at its nodes: for a smooth u(s)
    its error is of order h^6 ~ 2e-13 relative on 1/128 intervals, so no Newton iteration (and
    no further evaluation of the curve) is needed. Where u(s) is not smooth enough for that (near
    a node where v vanishes, u ~ sqrt(s)), found once by checking the interpolation at every
    interval's midpoint against the exact integral, u(s) is solved instead by Newton's method
    safeguarded by bisection, to :data:`_ARC_TOLERANCE` relative.

    ``speed(u, rate=False)`` returns v (N,), with ``rate`` also v_u (N,). Used for pure
    reorientations; a position curve has its own u(s) (:meth:`tpp_ros.path.BezierPath.parameter`).
    """

    def __init__(self, speed, intervals: int = 128):
        self._speed = speed
        self._u = np.linspace(0.0, 1.0, intervals + 1)
        seg = self._integrate(self._u[:-1], self._u[1:])
        self._s = np.concatenate(([0.0], np.cumsum(seg)))
        self.length = float(self._s[-1])
        self._tol = _ARC_TOLERANCE * max(self.length, 1.0)
        v, v_u = speed(self._u, rate=True)
        zero = v <= _TINY_SPEED * max(self.length, 1.0)
        safe = np.where(zero, 1.0, v)
        self._u_s = np.where(zero, 0.0, 1.0 / safe)
        self._u_ss = np.where(zero, 0.0, -v_u / safe ** 3)
        self._slow = np.zeros(intervals, dtype=bool)
        mid = 0.5 * (self._s[:-1] + self._s[1:])
        err = self._integrate(self._u[:-1], self.parameter(mid)) + self._s[:-1] - mid
        self._slow = zero[:-1] | zero[1:] | (np.abs(err) > _QUINTIC_TOLERANCE * self.length)

    def _integrate(self, u0, u1):
        half = 0.5 * (u1 - u0)
        nodes = (0.5 * (u1 + u0))[:, None] + half[:, None] * _GL_NODES
        return half * (self._speed(nodes.ravel()).reshape(nodes.shape) @ _GL_WEIGHTS)

    def parameter(self, s):
        """Return u(s) for s in [0, length]."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        j = np.clip(np.searchsorted(self._s, s, side='right') - 1, 0, len(self._u) - 2)
        u0, u1 = self._u[j], self._u[j + 1]
        h = self._s[j + 1] - self._s[j]
        t = np.divide(s - self._s[j], h, out=np.zeros_like(s), where=h > 0)
        t3 = t ** 3
        u = ((1.0 - t3 * (10.0 - t * (15.0 - 6.0 * t))) * u0
             + t3 * (10.0 - t * (15.0 - 6.0 * t)) * u1
             + h * (t - t3 * (6.0 - t * (8.0 - 3.0 * t))) * self._u_s[j]
             - h * t3 * (4.0 - t * (7.0 - 3.0 * t)) * self._u_s[j + 1]
             + h * h * 0.5 * t * t * (1.0 - t) ** 3 * self._u_ss[j]
             + h * h * 0.5 * t3 * (1.0 - t) ** 2 * self._u_ss[j + 1])
        u = np.clip(u, u0, u1)
        slow = self._slow[j]
        if slow.any():
            u[slow] = self._solve(s[slow], j[slow], u[slow])
        return u

    def _solve(self, s, j, u):
        """Solve s(u) = s on interval j by Newton steps kept inside a shrinking bracket."""
        lo, hi, s0 = self._u[j].copy(), self._u[j + 1].copy(), self._s[j]
        for _ in range(_ARC_ITERATIONS):
            err = s0 + self._integrate(self._u[j], u) - s
            done = np.abs(err) <= self._tol
            if done.all():
                break
            hi = np.where(err > 0.0, u, hi)
            lo = np.where(err < 0.0, u, lo)
            speed = self._speed(u)
            step = u - np.divide(err, speed, out=np.full_like(err, np.inf), where=speed > 0.0)
            inside = (step > lo) & (step < hi)
            u = np.where(done, u, np.where(inside, step, 0.5 * (lo + hi)))
        return u


class PosePiece:
    """One smooth piece: a position curve (or a fixed point) and an orientation on the same u.

    ``points`` (2 or 4, 3) in m, ``quaternions`` (2 or 4, 4) unit and sign-consistent. ``index``
    (from 1) only names the piece in errors.
    """

    def __init__(self, points, quaternions, rotation_length_scale: float, index: int = 1):
        self.control_points = np.array(points, dtype=float)
        self.orientation = OrientationCurve(quaternions)
        self._rho = float(rotation_length_scale)
        name = f'piece {index}' if index else 'the path'
        line = len(self.control_points) == 2
        try:
            self.position = (LinePath(*self.control_points) if line
                             else BezierPath(self.control_points))
        except TppError as exc:
            if exc.kind != 'degenerate_path':
                raise
            self.position = None                    # positions coincide: a pure reorientation
        #: p(u) = sum_k coefficients[k] u^k (4, 3): the Bezier's (Eq. 17), a line's or a point's.
        self.coefficients = np.zeros((4, 3))
        self.coefficients[0] = self.control_points[0]
        if self.position is not None:
            # s and u(s) are the position curve's (tpp_ros.path), exact to rounding also near
            # ends where p_u vanishes.
            self.length = self.position.length
            if line:
                self.coefficients[1] = self.control_points[1] - self.control_points[0]
            else:
                self.coefficients = BEZIER_BASIS @ self.control_points
        else:
            self._arc = _ArcLength(self._rotation_speed)
            self.length = self._arc.length
            if self.length < self._rho * MIN_ANGLE:
                raise TppError('degenerate_path', f'{name}: the poses coincide in position and '
                               'orientation: nothing moves')
        self._check_ends(name)

    @property
    def is_reorientation(self) -> bool:
        """True if the position stands still on this piece and s measures the rotation."""
        return self.position is None

    def _rotation_speed(self, u, rate=False):
        """Return v = rho |omega_u| (m per unit u), the rate of s in u on a pure reorientation.

        With ``rate``, also ``v_u = rho (omega_u . alpha_u)/|omega_u|`` (0 where omega_u = 0).
        """
        _, omega_u, alpha_u = self.orientation.evaluate(u)
        norm = np.linalg.norm(omega_u, axis=-1)
        if not rate:
            return self._rho * norm
        dot = np.einsum('ni,ni->n', omega_u, alpha_u)
        return self._rho * norm, self._rho * np.divide(dot, norm, out=np.zeros_like(dot),
                                                       where=norm > 0.0)

    def parameter(self, s):
        """Return u(s) in [0, 1] for s in [0, length]."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if self.position is None:
            return self._arc.parameter(s)
        if len(self.control_points) == 2:
            return np.clip(s / self.length, 0.0, 1.0)
        return self.position.parameter(s)

    def _metric(self, u, omega_u, alpha_u):
        """Return m_u, m_uu (N, 3): the derivatives in u of the curve s measures."""
        if self.position is None:
            return self._rho * omega_u, self._rho * alpha_u
        c = self.coefficients
        uu = np.asarray(u)[:, None]
        return c[1] + uu * (2.0 * c[2] + uu * 3.0 * c[3]), 2.0 * c[2] + uu * 6.0 * c[3]

    def _tiny(self, speed):
        return speed < _TINY_SPEED * max(self.length, 1.0)

    def _check_ends(self, name):
        """Refuse ends where s stands still but the limit of omega_s is not finite.

        Where |m_u| = 0 at an end (coinciding control points) omega_s = omega_u/|m_u| is finite
        only if omega_u = 0 there too; its limit is then +-alpha_u/|m_uu|, which needs m_uu != 0.
        """
        u = np.array([0.0, 1.0])
        if self.position is not None and not any(
                self._tiny(np.linalg.norm(m_u)) for m_u in self._metric(u, None, None)[0]):
            return            # the position moves at both ends: nothing to check (the usual)
        _, omega_u, alpha_u = self.orientation.evaluate(u)
        m_u, m_uu = self._metric(u, omega_u, alpha_u)
        for k, end in enumerate(('start', 'end')):
            if not self._tiny(np.linalg.norm(m_u[k])):
                continue
            if self.position is not None and np.linalg.norm(omega_u[k]) > MIN_ANGLE:
                raise TppError('degenerate_path', f'{name}: at its {end} the position stands '
                               'still (coinciding control points) while the orientation turns: '
                               'the tool would turn by a finite angle over no distance; give '
                               'the neighbouring control pose the same orientation or make '
                               'the turn a pure reorientation')
            if self._tiny(np.linalg.norm(m_uu[k])) and (
                    self.position is None or np.linalg.norm(alpha_u[k]) > MIN_ANGLE):
                raise TppError('degenerate_path', f'{name}: three control poses coincide at '
                               f'its {end} while the orientation turns: the direction of the '
                               'angular velocity there is undefined')

    def evaluate(self, s) -> PoseEvaluation:
        """Return the pose and its derivatives at positions s (N,) in [0, length] on this piece."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return _evaluate([self], None, s, self.orientation.controls, self.coefficients[None],
                         np.array([self.is_reorientation]), np.array([self.length]), self._rho)


def _evaluate(pieces, idx, s, controls, coeff, rotating, lengths, rho) -> PoseEvaluation:
    """Evaluate samples s (N,) (local to their pieces ``idx``, None for one piece) in one pass.

    ``controls`` (k, 4) or (N, k, 4), ``coeff`` (1 or N, 4, 3), ``rotating`` and ``lengths``
    (1 or N,) are the pieces' data, gathered per sample. With u(s) from each piece, the
    orientation and the position of all samples are computed together (module docstring):
    ``u_s = 1/|m_u|``, ``u_ss = -(m_u . m_uu)/|m_u|^4``, ``p_s = p_u u_s``,
    ``p_ss = (p_uu - (p_uu . p_s) p_s) u_s^2`` (Eq. 18), ``omega_s = omega_u u_s`` and
    ``d omega_s/ds = alpha_u u_s^2 + omega_u u_ss``.

    Where |m_u| = 0 (only at an end, see ``PosePiece._check_ends``) omega_s is its limit
    +-alpha_u/|m_uu| (+ leaving u = 0, - arriving at u = 1) and d omega_s/ds is set to 0, as
    tpp_ros.path sets p_ss there (the arm is at rest at such a point); p_s and p_ss there are
    tpp_ros.path's own limits.
    """
    if idx is None:
        u = pieces[0].parameter(s)
    else:
        u = np.empty(len(s))
        for k in np.unique(idx):
            sel = idx == k
            u[sel] = pieces[k].parameter(s[sel])
    # Component first (3, N): every product below runs along the N samples (on (N, 3) rows
    # numpy's inner loops would be 3 long).
    q, omega_u, alpha_u = curve_rates_by_component(controls, u)
    c0, c1, c2, c3 = np.moveaxis(coeff, 0, -1)                     # each (3, 1 or N)
    p = c0 + u * (c1 + u * (c2 + u * c3))
    p_u = c1 + u * (2.0 * c2 + u * 3.0 * c3)
    p_uu = 2.0 * c2 + u * 6.0 * c3
    if rotating.any():
        m_u = np.where(rotating, rho * omega_u, p_u)
        m_uu = np.where(rotating, rho * alpha_u, p_uu)
    else:
        m_u, m_uu = p_u, p_uu
    speed = np.sqrt(_dot(m_u, m_u))
    tiny = speed < _TINY_SPEED * np.maximum(lengths, 1.0)
    u_s = 1.0 / np.where(tiny, 1.0, speed)
    u_s2 = u_s * u_s
    u_ss = -_dot(m_u, m_uu) * (u_s2 * u_s2)
    p_s = p_u * u_s                                   # zero on a reorientation (p_u = 0)
    p_ss = (p_uu - _dot(p_uu, p_s) * p_s) * u_s2
    omega_s = omega_u * u_s
    d_omega_s = alpha_u * u_s2 + omega_u * u_ss
    if tiny.any():
        which = np.zeros(len(s), dtype=int) if idx is None else idx
        for k in np.unique(which[tiny]):
            sel = tiny & (which == k)
            if pieces[k].position is not None:
                _, p_s_k, p_ss_k = pieces[k].position.evaluate(s[sel])
                p_s[:, sel], p_ss[:, sel] = p_s_k.T, p_ss_k.T
        curv = np.sqrt(_dot(m_uu[:, tiny], m_uu[:, tiny]))
        sign = np.where(u[tiny] > 0.5, -1.0, 1.0)
        omega_s[:, tiny] = sign * alpha_u[:, tiny] / np.where(curv > 0.0, curv, 1.0)
        d_omega_s[:, tiny] = 0.0
    x_s, x_ss = np.empty((len(s), 6)), np.empty((len(s), 6))
    x_s[:, :3], x_s[:, 3:] = p_s.T, omega_s.T
    x_ss[:, :3], x_ss[:, 3:] = p_ss.T, d_omega_s.T
    return PoseEvaluation(np.ascontiguousarray(p.T), q.T, x_s, x_ss)


def _dot(a, b):
    """Return the dot products (N,) of vectors stored component first, (3, N)."""
    out = a[0] * b[0]
    out += a[1] * b[1]
    out += a[2] * b[2]
    return out


class PosePath:
    """A task path: pose pieces end to end, s over all of them (module docstring for s).

    The same piece/junction semantics as :class:`tpp_ros.path.CompositePath`: ``piece_lengths``,
    ``stop_s`` (junctions where x_s jumps: the arm must stop), ``pieces()`` and ``grid()``.
    """

    #: Grid with every junction a node twice, as for position paths (tpp_ros.path.Path.grid).
    grid = Path.grid

    def __init__(self, pieces, rotation_length_scale: float = ROTATION_LENGTH_SCALE):
        self._pieces = list(pieces)
        self.rotation_length_scale = float(rotation_length_scale)
        self._lengths = np.array([p.length for p in self._pieces])
        self._starts = np.concatenate(([0.0], np.cumsum(self._lengths)))
        self.length = float(self._starts[-1])
        self._controls = np.stack([p.orientation.controls for p in self._pieces])
        self._coeff = np.stack([p.coefficients for p in self._pieces])
        self._rotating = np.array([p.is_reorientation for p in self._pieces])
        self._memo = None      # (s, piece, PoseEvaluation) of the last evaluate()
        # Both sides of every junction in one evaluation: x_s arriving (piece k at its end)
        # and leaving (piece k + 1 at its start).
        joints = self._starts[1:-1]
        self._stop_junctions = np.zeros(len(joints), dtype=bool)
        if len(joints):
            k = np.arange(len(joints))
            x_s = self.evaluate(np.concatenate([joints, joints]),
                                piece=np.concatenate([k, k + 1])).x_s
            jump = x_s[len(joints):] - x_s[:len(joints)]
            jump[:, 3:] *= self.rotation_length_scale
            self._stop_junctions = np.linalg.norm(jump, axis=1) > CORNER_CHORD
        self._stops = np.array(joints[self._stop_junctions])

    @property
    def piece_lengths(self) -> np.ndarray:
        """Lengths of the pieces (m)."""
        return self._lengths

    @property
    def stop_s(self) -> np.ndarray:
        """Junctions (s, m) where x_s jumps, so that the arm must be at rest there."""
        return self._stops

    @property
    def stop_junctions(self) -> np.ndarray:
        """Per junction between pieces k and k+1, whether the arm must stop there (bool)."""
        return self._stop_junctions

    def pieces(self):
        """Return the pieces in order, each a :class:`PosePiece`."""
        return list(self._pieces)

    @property
    def control_poses(self) -> np.ndarray:
        """The control poses (k, 7) as used: quaternions unit and sign-consistent."""
        first = self._pieces[0]
        rows = [np.hstack([first.control_points, first.orientation.controls])]
        rows += [np.hstack([p.control_points, p.orientation.controls])[1:]
                 for p in self._pieces[1:]]
        return np.concatenate(rows)

    @property
    def position_path(self) -> Path | None:
        """The position curve as a tpp_ros.path.Path (same s), or None with a reorientation."""
        positions = [p.position for p in self._pieces]
        if any(p is None for p in positions):
            return None
        return positions[0] if len(positions) == 1 else CompositePath(positions)

    def evaluate(self, s, piece=None) -> PoseEvaluation:
        """Return p (N, 3), q (N, 4), x_s (N, 6), x_ss (N, 6) at path positions s (N,).

        ``piece`` (optional, (N,) int) says which piece each s belongs to, for points on a
        junction where the two sides differ; by default a junction belongs to the later piece.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        piece = None if piece is None else np.asarray(piece, dtype=int)
        memo = self._memo
        if (memo is not None and np.array_equal(memo[0], s)
                and (memo[1] is None if piece is None else np.array_equal(memo[1], piece))):
            return memo[2]
        if len(self._pieces) == 1:
            out = self._pieces[0].evaluate(s)
        else:
            idx = piece if piece is not None else np.clip(
                np.searchsorted(self._starts, s, side='right') - 1, 0, len(self._pieces) - 1)
            out = _evaluate(self._pieces, idx, s - self._starts[idx], self._controls[idx],
                            self._coeff[idx], self._rotating[idx], self._lengths[idx],
                            self.rotation_length_scale)
        for array in out:
            array.flags.writeable = False
        # The ranking of ``auto`` evaluates every IK branch's task on the same nodes: the
        # last evaluation is kept (read-only, so that it cannot change under a caller).
        self._memo = (s.copy(), None if piece is None else piece.copy(), out)
        return out


def _check_poses(poses) -> np.ndarray:
    arr = np.array(poses, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 7:
        raise TppError('invalid_input', f'poses must be a (k, 7) array of (x, y, z, qx, qy, qz, '
                       f'qw), got shape {arr.shape}')
    for k, row in enumerate(arr):
        if not np.isfinite(row[:3]).all():
            raise TppError('invalid_input', f'pose {k}: position {row[:3].tolist()} contains '
                           'NaN or infinite values')
        if np.abs(row[:3]).max() > MAX_COORDINATE:
            raise TppError('invalid_input', f'pose {k}: position {row[:3].tolist()} has a '
                           f'coordinate beyond {MAX_COORDINATE:g} m')
    return arr


def pose_path_from_poses(poses,
                         rotation_length_scale: float = ROTATION_LENGTH_SCALE) -> PosePath:
    """Build the task path the number of poses asks for.

    ``poses`` is (k, 7): rows (x, y, z, qx, qy, qz, qw), m and a quaternion of any nonzero
    length. 2 poses: a line with SLERP; 4: a cubic Bezier with a spherical Bezier orientation;
    3n+1 with n >= 2: n such pieces sharing end poses. The quaternions are normalised and made
    sign-consistent in order (``q_k . q_k+1 >= 0``, flipping the later one) before use.
    ``rotation_length_scale`` is rho (m/rad) of the definition of s on pure reorientations.
    """
    rho = float(rotation_length_scale)
    if not (np.isfinite(rho) and rho > 0.0):
        raise TppError('invalid_input', f'rotation_length_scale must be a positive number of m '
                       f'per rad, got {rotation_length_scale!r}')
    arr = _check_poses(poses)
    count = arr.shape[0]
    quats = normalize_quaternions(arr[:, 3:])
    points = arr[:, :3]
    if count in (2, 4):
        return PosePath([PosePiece(points, quats, rho, index=0)], rho)
    if count >= 7 and (count - 1) % 3 == 0:
        pieces = [PosePiece(points[3 * k:3 * k + 4], quats[3 * k:3 * k + 4], rho, index=k + 1)
                  for k in range((count - 1) // 3)]
        return PosePath(pieces, rho)
    raise TppError('invalid_input', f'{count} poses: give 2 (line, SLERP), 4 (cubic Bezier, '
                   'spherical Bezier) or 3n+1 (composite of n pieces)')


def parse_poses(text: str) -> np.ndarray:
    """Parse ``"x,y,z,qx,qy,qz,qw x,y,z,qx,qy,qz,qw ..."`` (m; quaternion) into a (k, 7) array.

    Strict: poses are separated by whitespace, fields by single commas; every pose has exactly
    7 fields; every field is an ASCII decimal number (``0_3``, ``nan``, ``inf``, ``0x1p3`` and
    non-ASCII digits, which Python's float() accepts, are refused); values must be finite and
    within :data:`MAX_COORDINATE`; at most :data:`MAX_POSES` poses and :data:`MAX_TEXT`
    characters. Raises TppError('invalid_input') naming the pose (from 0) and field.
    """
    if not isinstance(text, str):
        raise TppError('invalid_input', f'poses must be given as text, got {type(text).__name__}')
    if len(text) > MAX_TEXT:
        raise TppError('invalid_input', f'pose text of {len(text)} characters: at most '
                       f'{MAX_TEXT} ({MAX_POSES} poses)')
    items = text.split()
    if not items:
        raise TppError('invalid_input', 'no poses given: use "x,y,z,qx,qy,qz,qw ..."')
    if len(items) > MAX_POSES:
        raise TppError('invalid_input', f'{len(items)} poses: at most {MAX_POSES}')
    names = ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw')
    rows = []
    for k, item in enumerate(items):
        fields = item.split(',')
        if len(fields) != 7:
            raise TppError('invalid_input', f'pose {k} {item!r} has {len(fields)} fields: each '
                           'pose needs 7, x,y,z,qx,qy,qz,qw')
        row = []
        for name, field in zip(names, fields):
            if not _NUMBER.fullmatch(field):
                raise TppError('invalid_input', f'pose {k}: {name} = {field!r} is not a decimal '
                               'number')
            value = float(field)
            if not abs(value) <= MAX_COORDINATE:
                raise TppError('invalid_input', f'pose {k}: {name} = {field} is beyond '
                               f'{MAX_COORDINATE:g}')
            row.append(value)
        rows.append(row)
    return np.array(rows)


def poses_from_messages(poses) -> np.ndarray:
    """Return the (k, 7) array of geometry_msgs/Pose-like objects (e.g. PoseArray.poses).

    Duck-typed (``p.position.x .. z``, ``p.orientation.x .. w``), so the core needs no ROS
    message types; the result feeds :func:`pose_path_from_poses` or ``plan_path``. At most
    :data:`MAX_POSES` poses; a missing field or a non-number is TppError('invalid_input')
    naming the pose.
    """
    poses = list(poses)
    if len(poses) > MAX_POSES:
        raise TppError('invalid_input', f'{len(poses)} poses: at most {MAX_POSES}')
    rows = []
    for k, pose in enumerate(poses):
        try:
            pos, rot = pose.position, pose.orientation
            rows.append([float(pos.x), float(pos.y), float(pos.z), float(rot.x), float(rot.y),
                         float(rot.z), float(rot.w)])
        except (AttributeError, TypeError, ValueError) as exc:
            raise TppError('invalid_input', f'pose {k} is not a geometry_msgs/Pose ({exc})') \
                from None
    return np.array(rows, dtype=float).reshape(-1, 7)
