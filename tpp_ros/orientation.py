"""Tool orientation along a path: unit quaternions, SLERP and spherical Bezier curves, exactly.

Conventions
-----------
- A quaternion is stored as ``(qx, qy, qz, qw)``, the order of geometry_msgs/Quaternion, and
  multiplied by Hamilton's rule. The unit quaternion q maps tool-frame vectors to the base
  frame, ``v_base = q v_tool q*``, the rotation matrix R(q) of :func:`quaternion_to_matrix`.
- An orientation curve is a function q(u) of the Bezier parameter u in [0, 1]:

  - two control orientations: ``SLERP(q0, q1, u) = q0 exp(u log(q0* q1))``;
  - four: de Casteljau's construction with SLERP in place of linear interpolation (a spherical
    Bezier curve, Shoemake 1985): ``a_i = SLERP(q_i, q_i+1, u)``, ``b_j = SLERP(a_j, a_j+1, u)``,
    ``q = SLERP(b_0, b_1, u)``.

  Here ``log(c + x) = (acos(c) / |x|) x`` (a pure quaternion, half the rotation vector) and
  ``exp(v) = (sin|v| / |v|) v + cos|v|``.

Exact derivatives by second-order jets
--------------------------------------
A *jet* of a quantity f(u) is the triple ``(f, df/du, d2f/du2)`` of arrays of one shape. Jets
are pushed through every operation of the construction exactly:

- products (quaternion or scalar times vector) by Leibniz's rule,
  ``(ab)' = a'b + ab'``, ``(ab)'' = a''b + 2a'b' + ab''``;
- a scalar function h(g(u)) by the chain rule, ``h' = h_g g'``, ``h'' = h_gg g'^2 + h_g g''``.
  exp is written ``exp(v) = f(w) v + g(w)`` with ``w = v.v``, ``f(w) = sin(sqrt w)/sqrt w``,
  ``g(w) = cos(sqrt w)``, and log of a unit quaternion ``c + x`` as ``k(c) x`` with
  ``k(c) = acos(c)/sqrt(1 - c^2)``. Both f and k are analytic at the identity (w = 0, c = 1),
  where their closed forms are 0/0; there their Taylor series are used (:data:`_EXP_SERIES`,
  :data:`_LOG_SERIES`), so nothing divides by a number near zero.

The controls do not depend on u, so de Casteljau's level 0 is in closed form
(``a_j = q_j exp(u L_j)``, ``a_j' = a_j L_j``, ``a_j'' = -|L_j|^2 a_j``) and level 1 needs no
product with a second derivative (for one curve its jets are per-curve 4x4 matrices times two
per-node quaternions, :func:`_one_curve_level_one`); only later levels run the general rule.

From the jet ``(q, q_u, q_uu)`` of a unit quaternion, the angular velocity and acceleration in the
base frame with respect to u are::

    omega_u = vec(2 q_u q*),      alpha_u = d omega_u / du = vec(2 q_uu q*).

Why: ``q q* = 1`` gives ``q_u q* + q q_u* = 0``, so ``2 q_u q*`` is a pure quaternion, and
``q_u = (1/2) omega_u q`` is the base-frame kinematic equation. Differentiating,
``d(2 q_u q*)/du = 2 q_uu q* + 2 q_u q_u*``, and ``q_u q_u* = |q_u|^2`` is real, so the second
term has no vector part: alpha_u = vec(2 q_uu q*) exactly, for unit q.
"""

from __future__ import annotations

import math

import numpy as np

from tpp_ros.errors import TppError

_CONJ = np.array([-1.0, -1.0, -1.0, 1.0])

#: exp: f(w) = sin(sqrt w)/sqrt w = sum_n (-1)^n w^n / (2n+1)!, used for w < _EXP_SWITCH
#: (|v| < 0.5 rad, where 9 terms leave a truncation error below 1e-20).
_EXP_SERIES = np.array([(-1.0) ** n / math.factorial(2 * n + 1) for n in range(9)])
_EXP_SWITCH = 0.25
#: log: k(c) = acos(c)/sqrt(1-c^2) = sum_n a_n e^n with e = 1 - c, a_0 = 1,
#: a_n = a_(n-1) n / (2n + 1) (from k_c (1 - c^2) = c k - 1). Used for e < _LOG_SWITCH, where
#: a_n e^n < 0.025^n: 12 terms leave a truncation error below 1e-19.
_LOG_SERIES = np.cumprod([1.0] + [n / (2.0 * n + 1.0) for n in range(1, 12)])
_LOG_SWITCH = 0.05
#: cos of the half angle below which log is refused: a rotation within 2e-6 rad of 2 pi has no
#: well-defined axis. Unreachable from sign-consistent controls (q_k . q_k+1 >= 0, i.e. at most
#: pi/2 apart on the unit sphere S^3): at every de Casteljau level the two neighbours lie at the
#: fraction u along arcs from a common point, so by the triangle inequality they are at most
#: (1 - u) pi/2 + u pi/2 = pi/2 apart again and every log has c >= 0. A guard for curves built
#: directly from arbitrary controls.
_LOG_MIN_COS = -1.0 + 5e-13


def _derivative_rows(coeff) -> np.ndarray:
    """Rows (3, n) giving P, P', P'' of the power series ``coeff`` (lowest first) on x^0..x^n-1.

    ``P' = sum_m (m+1) c_(m+1) x^m`` and ``P'' = sum_m (m+1)(m+2) c_(m+2) x^m``.
    """
    n = len(coeff)
    m = np.arange(n, dtype=float)
    rows = np.zeros((3, n))
    rows[0] = coeff
    rows[1, :-1] = (m[:-1] + 1.0) * coeff[1:]
    rows[2, :-2] = (m[:-2] + 1.0) * (m[:-2] + 2.0) * coeff[2:]
    return rows


#: The two series as :func:`_derivative_rows`; exp's with a fourth row, the series of
#: g(w) = cos(sqrt w) = sum_n (-1)^n w^n / (2n)! (9 terms: below 1e-21 for w < _EXP_SWITCH).
_EXP_ROWS = np.vstack([_derivative_rows(_EXP_SERIES),
                       [(-1.0) ** n / math.factorial(2 * n) for n in range(9)]])
_LOG_ROWS = _derivative_rows(_LOG_SERIES)


def _series_jet(rows, x):
    """Return P(x), P'(x), P''(x) (and any further rows) of a series as :func:`_derivative_rows`.

    The powers x^0..x^n-1 (one product each; ``np.cumprod`` along the first axis is several
    times slower), then one matrix product for all three (the series are used where x is
    small, so every term is smaller than the one before and the plain sum is as accurate as
    Horner's scheme).
    """
    x = np.asarray(x, dtype=float)
    powers = np.empty((rows.shape[1],) + x.shape)
    powers[0] = 1.0
    powers[1] = x
    for k in range(2, len(powers)):
        np.multiply(powers[k - 1], x, out=powers[k])
    return (rows @ powers.reshape(rows.shape[1], -1)).reshape((len(rows),) + x.shape)


def _hamilton_matrix() -> np.ndarray:
    """Hamilton's rule as a matrix (16, 4): ``L(a)[i, j] = sum_k M[4 i + j, k] a_k``.

    ``a b = L(a) b`` (xyzw order); the entries are 0 and +-1, so L(a) is exact.
    """
    rule = (((3, 1), (2, -1), (1, 1), (0, 1)),       # x: aw bx - az by + ay bz + ax bw
            ((2, 1), (3, 1), (0, -1), (1, 1)),       # y: az bx + aw by - ax bz + ay bw
            ((1, -1), (0, 1), (3, 1), (2, 1)),       # z: -ay bx + ax by + aw bz + az bw
            ((0, -1), (1, -1), (2, -1), (3, 1)))     # w: -ax bx - ay by - az bz + aw bw
    matrix = np.zeros((16, 4))
    for i, row in enumerate(rule):
        for j, (k, sign) in enumerate(row):
            matrix[4 * i + j, k] = sign
    return matrix


_LEFT = _hamilton_matrix()


def _left(a):
    """Return L(a) (4, 4, ...) of quaternions a stored component first (4, ...)."""
    a = np.asarray(a, dtype=float)
    return (_LEFT @ a.reshape(4, -1)).reshape((4, 4) + a.shape[1:])


def _apply_left(left, b):
    """Return L(a) b (4, ...) for L(a) from :func:`_left` and quaternions b (4, ...)."""
    return np.einsum('ij...,j...->i...', left, b)


#: Up to this many numbers in a, a b is formed as L(a) b (one matrix product and one
#: contraction: on few quaternions numpy's call cost dominates); beyond, component by
#: component, whose temporaries are a quarter of L(a)'s (on a few thousand nodes L(a) costs
#: more in memory traffic than the calls it saves). 32768: the jets of up to 1365 nodes.
_LEFT_MAX = 32768


def _mul(a, b):
    """Hamilton product of quaternions stored component first, (4, ...), broadcasting."""
    if np.size(a) <= _LEFT_MAX:
        return _apply_left(_left(a), b)
    return _mul_components(a, b)


def _mul_components(a, b):
    """Hamilton product of quaternions stored component first, (4, ...), component by component."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    out = np.empty((4,) + np.broadcast_shapes(ax.shape, bx.shape))
    x, y, z, w = out
    np.multiply(aw, bx, out=x)
    x += ax * bw
    x += ay * bz
    x -= az * by
    np.multiply(aw, by, out=y)
    y -= ax * bz
    y += ay * bw
    y += az * bx
    np.multiply(aw, bz, out=z)
    z += ax * by
    z -= ay * bx
    z += az * bw
    np.multiply(aw, bw, out=w)
    w -= ax * bx
    w -= ay * by
    w -= az * bz
    return out


def multiply(a, b):
    """Hamilton product a b of quaternions (..., 4), xyzw order, broadcasting."""
    a = np.moveaxis(np.asarray(a, float), -1, 0)
    b = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.moveaxis(_mul(a, b), 0, -1)


def conjugate(q):
    """Return q* = (-x, -y, -z, w)."""
    return np.asarray(q, float) * _CONJ


def quaternion_to_matrix(q):
    """Rotation matrices R (..., 3, 3) of unit quaternions q (..., 4), ``v_base = R v_tool``."""
    q = np.asarray(q, float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def normalize_quaternions(quats, first_index: int = 0) -> np.ndarray:
    """Return unit, sign-consistent copies of quaternions (n, 4) given in a sequence.

    Each is divided by its length (after scaling by its largest component, so that no square
    overflows or underflows); then, in order, a quaternion whose dot product with the previous
    (already corrected) one is negative is negated, so ``q_k . q_k+1 >= 0``: both signs are the
    same rotation, and the consistent sign makes every SLERP take the shorter way.

    Raises TppError('invalid_input') naming the pose index (counted from ``first_index``) of a
    NaN, infinite or zero quaternion.
    """
    q = np.array(quats, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise TppError('invalid_input', f'quaternions must be an (n, 4) array, got shape '
                       f'{q.shape}')
    for k, row in enumerate(q):
        if not np.isfinite(row).all():
            raise TppError('invalid_input', f'pose {k + first_index}: quaternion '
                           f'{row.tolist()} contains NaN or infinite values')
        if not np.abs(row).max() > 0.0:
            raise TppError('invalid_input', f'pose {k + first_index}: quaternion (0, 0, 0, 0) '
                           'has no direction: give a unit quaternion (qx, qy, qz, qw)')
    q /= np.abs(q).max(axis=1, keepdims=True)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for k in range(1, len(q)):
        if q[k] @ q[k - 1] < 0.0:
            q[k] = -q[k]
    return q


def quaternion_log(q) -> np.ndarray:
    """Return log q (..., 3), the vector part, half the rotation vector, of unit quaternions."""
    q = np.asarray(q, float)
    k, _, _ = _log_factor(np.clip(q[..., 3], -1.0, 1.0))
    return k[..., None] * q[..., :3]


def _log_factor(c):
    """Return k(c) = acos(c)/sqrt(1-c^2) and its first two derivatives in c."""
    e = 1.0 - c
    small = e < _LOG_SWITCH
    if small.all():                                   # d/dc = -d/de for the series
        k, k_e, k_ee = _series_jet(_LOG_ROWS, e)
        return k, -k_e, k_ee
    cc = np.where(small, 0.0, c)                      # a safe value where the series is used
    s2 = 1.0 - cc * cc
    k = np.arccos(cc) / np.sqrt(s2)
    k_c = (cc * k - 1.0) / s2
    k_cc = (k + 3.0 * cc * k_c) / s2
    if not small.any():
        return k, k_c, k_cc
    ser, ser_e, ser_ee = _series_jet(_LOG_ROWS, np.where(small, e, 0.0))
    return np.where(small, ser, k), np.where(small, -ser_e, k_c), np.where(small, ser_ee, k_cc)


def _exp_factor(w, with_cos=False):
    """Return f(w) = sin(sqrt w)/sqrt w and its first two derivatives in w.

    With ``with_cos`` also g(w) = cos(sqrt w): where w is small its series costs a row of the
    same matrix product, a fraction of np.cos.
    """
    small = w < _EXP_SWITCH
    if small.all():
        parts = _series_jet(_EXP_ROWS, w)
    else:
        t = np.sqrt(np.where(small, 1.0, w))
        sin, cos = np.sin(t), np.cos(t)
        parts = (sin / t, (t * cos - sin) / (2.0 * t ** 3),
                 (3.0 * sin - 3.0 * t * cos - t * t * sin) / (4.0 * t ** 5), cos)
        if small.any():
            series = _series_jet(_EXP_ROWS, np.where(small, w, 0.0))
            parts = [np.where(small, a, b) for a, b in zip(series, parts)]
    return tuple(parts[:4 if with_cos else 3])


# Jets below are stored component first: a quaternion jet is (4, 3, ...), axis 1 the order of
# the derivative (value, d/du, d2/du2); a vector jet (3, 3, ...); a scalar jet (3, ...).

def _left_times(left):
    """Return times(orders, x) = a[:, orders] x for L(a) (4, 4, 3, ...) of a jet a.

    ``orders`` indexes the jet's axis 1 (a slice, or a tuple such as ``(0, None)`` that also
    inserts an axis for broadcasting against x).
    """
    def times(orders, x):
        return _apply_left(left[(slice(None), slice(None)) + np.index_exp[orders]], x)
    return times


def _component_times(a):
    """Return times(orders, x) = a[:, orders] x, component by component, for a jet a."""
    def times(orders, x):
        return _mul_components(a[(slice(None),) + np.index_exp[orders]], x)
    return times


def _jet_products(a):
    """Return times, conj_times: ``times(orders, x) = a[:, orders] x``, the same with a*.

    For few numbers L(a) is formed once for both: L(a*) = L(a)^T exactly (a_w 1 plus an
    antisymmetric part linear in a's vector).
    """
    if a.size <= _LEFT_MAX:
        left = _left(a)
        return _left_times(left), _left_times(np.swapaxes(left, 0, 1))
    return _component_times(a), _component_times(a * _CONJ.reshape((4,) + (1,) * (a.ndim - 1)))


def _leibniz(times, b):
    """Return the jet a b (4, 3, ...) by Leibniz's rule; ``times(orders, x)``: a[:, orders] x."""
    out = times(slice(0, 3), b[:, 0:1])
    once = times(slice(0, 2), b[:, 1:2])
    out[:, 1] += once[:, 0]
    out[:, 2] += 2.0 * once[:, 1] + times(slice(0, 1), b[:, 2:3])[:, 0]
    return out


def _jet_scale(h, v, out=None):
    """Leibniz's rule for a scalar jet h (3 arrays (...)) times a vector jet v (n, 3, ...).

    Written order by order into ``out`` (n, 3, ...), a new array by default: on a few
    nodes np.stack's own cost is that of the products.
    """
    if out is None:
        out = np.empty(v.shape)
    np.multiply(h[0], v[:, 0], out=out[:, 0])
    np.multiply(h[1], v[:, 0], out=out[:, 1])
    out[:, 1] += h[0] * v[:, 1]
    np.multiply(h[2], v[:, 0], out=out[:, 2])
    out[:, 2] += 2.0 * h[1] * v[:, 1]
    out[:, 2] += h[0] * v[:, 2]
    return out


def _jet_log(r):
    """Jet of log r (pure, (3, 3, ...)) for a jet r of unit quaternions (4, 3, ...)."""
    c = r[3]
    if np.any(c[0] < _LOG_MIN_COS):
        raise TppError('degenerate_path', 'an intermediate orientation of the spherical Bezier '
                       'construction turns by 2 pi: its axis is undefined; move the control '
                       'orientations closer together')
    k0, k_c, k_cc = _log_factor(np.minimum(c[0], 1.0))
    return _jet_scale((k0, k_c * c[1], k_cc * c[1] * c[1] + k_c * c[2]), r[:3])


def _jet_exp(v):
    """Jet of exp v (unit quaternions (4, 3, ...)) for a jet v of pure quaternions (3, 3, ...)."""
    w0 = (v[:, 0] * v[:, 0]).sum(axis=0)
    w1 = 2.0 * (v[:, 0] * v[:, 1]).sum(axis=0)
    w2 = 2.0 * (v[:, 1] * v[:, 1] + v[:, 0] * v[:, 2]).sum(axis=0)
    f0, f_w, f_ww, g0 = _exp_factor(w0, with_cos=True)
    out = np.empty((4,) + v.shape[1:])
    f1 = f_w * w1
    f1_w1 = f1 * w1
    _jet_scale((f0, f1, f_ww * w1 * w1 + f_w * w2), v, out=out[:3])
    # g(w) = cos(sqrt w): g_w = -f / 2 and g_ww = -f_w / 2.
    out[3, 0] = g0
    np.multiply(-0.5 * f0, w1, out=out[3, 1])
    np.multiply(-0.5, f1_w1 + f0 * w2, out=out[3, 2])
    return out


def _jet_exp_of_u_times(log, u):
    """Jet of exp(u L) for the jet of L = log(a* b) (3, 3, ...); t = u is the jet (u, 1, 0).

    ``(t L)' = L + u L'`` and ``(t L)'' = 2 L' + u L''``.
    """
    v = np.empty(log.shape)
    np.multiply(u, log[:, 0], out=v[:, 0])
    np.add(log[:, 0], u * log[:, 1], out=v[:, 1])
    np.add(2.0 * log[:, 1], u * log[:, 2], out=v[:, 2])
    return _jet_exp(v)


def _jet_slerp(a, b, u):
    """Jet of SLERP(a(u), b(u), u) = a exp(u log(a* b)) for quaternion jets a, b (4, 3, m, N)."""
    times, conj_times = _jet_products(a)
    return _leibniz(times, _jet_exp_of_u_times(_jet_log(_leibniz(conj_times, b)), u))


def _constant_slerps(q0, q1, u):
    """Return a, a_u (4, 2, m, N) of a = SLERP(q0, q1, u), and |L|^2 (m, N or 1).

    q0, q1 are unit quaternions (m, 4) (one curve) or (m, N, 4) (a curve per sample) not
    depending on u; u is (N,). With L = log(q0* q1), a = q0 exp(u L), and exp(u L) commutes
    with L: ``a_u = q0 exp(u L) L`` and ``a_uu = a L L = -|L|^2 a``. In closed form, with
    w = u^2 |L|^2 and f, g of :func:`_exp_factor`: ``exp(u L) = (u f(w) L, g(w))`` and
    ``exp(u L) L = (g(w) L, -|L|^2 u f(w))`` (u f(w) = sin(u |L|)/|L|, g(w) = cos(u |L|)).
    """
    log = np.moveaxis(quaternion_log(multiply(conjugate(q0), q1)), -1, 0)   # (3, m[, N])
    q0 = np.moveaxis(q0, -1, 0)
    if log.ndim == 2:
        log, q0 = log[..., None], q0[..., None]
    squares = np.sum(log * log, axis=0)                            # (m, N or 1)
    f, _, _, g = _exp_factor(squares * (u * u), with_cos=True)     # (m, N)
    sin_over = u * f
    e = np.empty((4, 2) + f.shape)
    np.multiply(sin_over, log, out=e[:3, 0])
    e[3, 0] = g
    np.multiply(g, log, out=e[:3, 1])
    np.multiply(-squares, sin_over, out=e[3, 1])
    return _mul(q0[:, None], e), squares


def _slerps_of_constant_slerps(level, squares, u):
    """Jets (4, 3, m - 1, N) of SLERP(a_j, a_j+1, u) for the level-0 SLERPs a_j.

    ``level`` (4, 2, m, N) and ``squares`` |L_j|^2 (m, N or 1) as :func:`_constant_slerps`. As
    ``a_j'' = -|L_j|^2 a_j``, Leibniz's rule needs no product with a second derivative: with
    A = a_j, B = a_j+1, ``r = A* B``, ``r_u = A_u* B + A* B_u``,
    ``r_uu = 2 A_u* B_u - (|L_A|^2 + |L_B|^2) r``, and for the SLERP ``A e`` with
    e = exp(u log r): ``(A e)_u = A_u e + A e_u``, ``(A e)_uu = A e_uu + 2 A_u e_u - |L_A|^2 A e``.
    """
    times, conj_times = _jet_products(level[:, :, :-1])
    square_a, square_b = squares[:-1], squares[1:]
    pairs = conj_times((slice(0, 2), None), level[:, None, :, 1:])  # (4, A order, B order, ...)
    r = np.empty((4, 3) + pairs.shape[3:])
    r[:, 0] = pairs[:, 0, 0]
    np.add(pairs[:, 1, 0], pairs[:, 0, 1], out=r[:, 1])
    np.multiply(2.0, pairs[:, 1, 1], out=r[:, 2])
    r[:, 2] -= (square_a + square_b) * r[:, 0]
    e = _jet_exp_of_u_times(_jet_log(r), u)
    out = times((0, None), e)
    once = times((1, None), e[:, :2])
    out[:, 1] += once[:, 0]
    out[:, 2] += 2.0 * once[:, 1]
    out[:, 2] -= square_a * out[:, 0]
    return out


def _one_curve_level_one(controls, u):
    """Jets (4, 3, k - 2, N) of de Casteljau's level 1 for one curve's controls (k, 4).

    The controls do not depend on u, so the level-0 SLERPs a_j = q_j exp(u L_j) make the
    jets of level 1 linear in two per-node values with per-curve 4x4 matrices (one matrix
    product each): with A = a_j, B = a_j+1 and L_j pure, ``r = A* B`` has
    ``r_u = -L_j r + r L_j+1`` and ``r_uu = -(|L_j|^2 + |L_j+1|^2) r - 2 L_j r L_j+1``; with
    e = exp(u log r), ``A e`` has the jet A (e, L_j e + e_u, -|L_j|^2 e + 2 L_j e_u + e_uu)
    (A_u = A L_j, A_uu = -|L_j|^2 A).
    """
    control_left = _left(controls[:-1].T)                                     # (4, 4, m)
    # L_j = log(q_j* q_j+1) = atan2(|x|, c) x/|x| for q_j* q_j+1 = (x, c): accurate at any
    # angle, so these few values need no series.
    r = _apply_left(np.swapaxes(control_left, 0, 1), controls[1:].T)
    norm = np.sqrt(np.sum(r[:3] * r[:3], axis=0))
    log = (r[:3] * (np.arctan2(norm, r[3]) / np.where(norm > 0.0, norm, 1.0))).T  # (m, 3)
    squares = np.sum(log * log, axis=1)                                       # (m,)
    f, _, _, g = _exp_factor(squares[:, None] * (u * u), with_cos=True)       # (m, N)
    m, n = f.shape
    e = np.empty((m, 4, n))                                  # exp(u L_j), as _constant_slerps
    np.multiply((u * f)[:, None], log[:, :, None], out=e[:, :3])
    e[:, 3] = g
    level = np.moveaxis(control_left, -1, 0) @ e                              # (m, 4, N)
    level = np.ascontiguousarray(level.transpose(1, 0, 2))[:, None]           # (4, 1, m, N)
    times, conj_times = _jet_products(level[:, :, :-1])
    pure = np.zeros((m, 4))
    pure[:, :3] = log
    left = np.moveaxis(_left(pure.T), -1, 0)                                  # L(L_j)
    right = _CONJ[:, None] * np.swapaxes(left, 1, 2) * _CONJ                  # R(L_j) = C L^T C
    eye = np.broadcast_to(np.eye(4), (m - 1, 4, 4))
    rows = np.concatenate([eye, right[1:] - left[:-1],
                           -(squares[:-1] + squares[1:])[:, None, None] * eye
                           - 2.0 * left[:-1] @ right[1:]], axis=1)           # (m - 1, 12, 4)
    r = rows @ conj_times(slice(0, 1), level[:, :, 1:])[:, 0].transpose(1, 0, 2)
    r = r.reshape(m - 1, 3, 4, n).transpose(2, 1, 0, 3)                       # (4, 3, m - 1, N)
    e = _jet_exp_of_u_times(_jet_log(r), u)
    inner = np.zeros((m - 1, 3, 4, 3, 4))              # [orders out, in]: lower block triangle
    for k in range(3):
        inner[:, k, :, k] = eye
    inner[:, 1, :, 0] = left[:-1]
    inner[:, 2, :, 0] = -squares[:-1, None, None] * eye
    inner[:, 2, :, 1] = 2.0 * left[:-1]
    e = np.ascontiguousarray(e.transpose(2, 1, 0, 3)).reshape(m - 1, 12, n)
    inner = inner.reshape(m - 1, 12, 12) @ e
    return times(slice(0, 1), inner.reshape(m - 1, 3, 4, n).transpose(2, 1, 0, 3))


def curve_rates(controls, u):
    """Return q (N, 4), omega_u (N, 3), alpha_u (N, 3) of SLERP/spherical Bezier curves at u.

    ``controls`` is (k, 4) (one curve) or (N, k, 4) (each sample its own curve, e.g. the piece
    it lies on), k = 2 (SLERP) or 4 (spherical Bezier), unit and sign-consistent; u is (N,)
    in [0, 1]. ``omega_u = vec(2 q_u q*)`` and ``alpha_u = vec(2 q_uu q*)`` in rad per unit u,
    base frame (see the module docstring for why the second has no ``q_u q_u*`` term).
    """
    q, omega_u, alpha_u = curve_rates_by_component(controls, u)
    return q.T, omega_u.T, alpha_u.T


def curve_rates_by_component(controls, u):
    """Return q (4, N), omega_u (3, N), alpha_u (3, N): :func:`curve_rates` component first."""
    u = np.atleast_1d(np.asarray(u, dtype=float))
    jet = _curve_jet(np.asarray(controls, dtype=float), u)
    q = jet[:, 0]
    # vec(2 x q*) = -2 vec(q x*), as x q* = (q x*)*: one L(q), and only its vector rows.
    conj = jet[:, 1:] * _CONJ[:, None, None]
    if q.size <= _LEFT_MAX:
        left = (_LEFT[:12] @ q).reshape((3, 4) + q.shape[1:])
        rates = _apply_left(left[:, :, None], conj)
    else:
        rates = _mul_components(q[:, None], conj)[:3]
    rates *= -2.0
    return q, rates[:, 0], rates[:, 1]


def _curve_jet(controls, u):
    """Return the jet (4, 3, N) of q by de Casteljau's construction (levels 0, 1 by their forms).

    Level 0 in closed form and level 1 from it: for one curve by its per-curve matrices
    (:func:`_one_curve_level_one`), for a curve per sample by :func:`_constant_slerps` and
    :func:`_slerps_of_constant_slerps`; further levels by :func:`_jet_slerp`.
    """
    if controls.ndim == 2 and len(controls) > 2:
        level = _one_curve_level_one(controls, u)
    else:
        c = controls if controls.ndim == 2 else np.moveaxis(controls, 1, 0)     # (k[, N], 4)
        level, squares = _constant_slerps(c[:-1], c[1:], u)
        if level.shape[2] == 1:                                # SLERP: q_uu = -|L|^2 q
            jet = np.empty((4, 3) + level.shape[3:])
            jet[:, :2] = level[:, :, 0]
            np.multiply(-squares[0], level[:, 0, 0], out=jet[:, 2])
            return jet
        level = _slerps_of_constant_slerps(level, squares, u)
    while level.shape[2] > 1:
        level = _jet_slerp(level[:, :, :-1], level[:, :, 1:], u)
    return level[:, :, 0]


class OrientationCurve:
    """Orientation q(u), u in [0, 1], from 2 (SLERP) or 4 (spherical Bezier) control quaternions.

    The controls must already be unit and sign-consistent (:func:`normalize_quaternions`).
    """

    def __init__(self, controls):
        self.controls = np.array(controls, dtype=float)
        if self.controls.shape not in ((2, 4), (4, 4)):
            raise TppError('invalid_input', f'an orientation curve needs 2 or 4 control '
                           f'quaternions, got shape {self.controls.shape}')

    def jet(self, u):
        """Return (q, q_u, q_uu), each (N, 4), at parameter values u (N,) in [0, 1]."""
        jet = _curve_jet(self.controls, np.atleast_1d(np.asarray(u, dtype=float)))
        return jet[:, 0].T, jet[:, 1].T, jet[:, 2].T

    def evaluate(self, u):
        """Return q (N, 4), omega_u (N, 3) and alpha_u (N, 3) at u (N,): :func:`curve_rates`."""
        return curve_rates(self.controls, u)
