"""Path constraints in the form the phase-plane planner works on.

Every limit along the path is a row ``lo <= c(s) s_ddot + b(s) s_dot^2 + g(s) <= hi``:

- joint torques, from Eq. 21: c = m(s), b = b(s), g = g(s), [lo, hi] = [tau_min, tau_max];
- joint accelerations (optional), from Eq. 20: c = q', b = q'', g = 0;

and joint velocity limits are a cap on x = s_dot^2: ``|q'_i| s_dot <= v_i``. Points where the
arm must be at rest (corners) have a cap of zero. Rows are scaled by their half-range so that
every row is dimensionless and tolerances mean the same for all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ConstraintRows:
    """Rows of the phase-plane constraints at the grid nodes s_0..s_K.

    ``c``, ``b``, ``g`` have shape (K+1, R), ``lo``/``hi`` shape (R,), ``x_cap`` shape (K+1,)
    (use inf for none). ``scale`` is the factor each row was divided by; ``names`` say what
    each row limits (e.g. ``torque joint_2``), ``joint`` the index of the joint each row
    belongs to (into ``joint_names``, the model's joints).
    """

    s: np.ndarray
    c: np.ndarray
    b: np.ndarray
    g: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    x_cap: np.ndarray
    names: tuple
    scale: np.ndarray
    is_torque: np.ndarray
    joint: np.ndarray
    joint_names: tuple

    def joint_name(self, row: int) -> str:
        """Name of the joint that row ``row`` limits."""
        return self.joint_names[self.joint[row]]


def build_constraints(s, m, b, g, tau_min, tau_max, joint_names, dq=None, ddq=None,
                      velocity_max=None, acceleration_max=None, stop_nodes=()):
    """Assemble the torque (and optional velocity/acceleration) constraints on the grid."""
    s = np.asarray(s, dtype=float)
    n = m.shape[1]
    cs, bs, gs, los, his, names, torque = [m], [b], [g], [tau_min], [tau_max], [], []
    names += [f'torque {name}' for name in joint_names]
    torque += [True] * n
    joint = list(range(n))
    if acceleration_max is not None and ddq is not None:
        finite = np.isfinite(acceleration_max)
        for j in np.flatnonzero(finite):
            cs.append(dq[:, j:j + 1])
            bs.append(ddq[:, j:j + 1])
            gs.append(np.zeros((len(s), 1)))
            los.append([-acceleration_max[j]])
            his.append([acceleration_max[j]])
            names.append(f'acceleration {joint_names[j]}')
            torque.append(False)
            joint.append(int(j))
    # In Fortran order (the grid the fast axis), as the phase plane and the accuracy
    # estimate read them: m, b, g merged by a refinement come in C order.
    c, bb, gg = (np.asfortranarray(np.concatenate(v, axis=1)) for v in (cs, bs, gs))
    lo = np.concatenate([np.atleast_1d(v) for v in los]).astype(float)
    hi = np.concatenate([np.atleast_1d(v) for v in his]).astype(float)
    # Half the limit range normalises a row; a row with an infinite limit (no bound on that
    # side) keeps unit scale, so that its finite side still binds and nothing divides by inf.
    span = hi - lo
    scale = np.where(np.isfinite(span), 0.5 * span, 1.0)
    x_cap = np.full(len(s), np.inf)
    if velocity_max is not None and dq is not None:
        finite = np.isfinite(velocity_max)
        if finite.any():
            with np.errstate(divide='ignore'):
                caps = (velocity_max[finite] / np.abs(dq[:, finite])) ** 2
            x_cap = np.minimum(x_cap, caps.min(axis=1))
    x_cap[np.asarray(stop_nodes, dtype=int)] = 0.0
    return ConstraintRows(s=s, c=c / scale, b=bb / scale, g=gg / scale, lo=lo / scale,
                          hi=hi / scale, x_cap=x_cap, names=tuple(names),
                          scale=scale, is_torque=np.array(torque), joint=np.array(joint),
                          joint_names=tuple(joint_names))


def node_halfplanes(rows: ConstraintRows):
    """Each row at each node as an upper (A >= 0) and a lower (A <= 0) half-plane A u + B x <= C.

    Returns ``(A, B, C_up), (-A, -B, C_low)``, arrays (R, K+1): numpy reduces fast over a
    leading short axis, slowly over a trailing one, so the planner keeps the grid last.

    The row lo <= c u + b x + g <= hi is c u + b x <= hi - g and -c u - b x <= g - lo; which of
    the two bounds u from above depends on the sign of c: A = |c|, B = b sign(c) and C_up the
    room on that side, C_low the room on the other.
    """
    # (R, K+1) with the grid the fast axis in memory too: rows assembled from values merged
    # by a refinement (or stacked segments) come (K+1, R) in C order, and every (R, R, K)
    # pass of the phase plane over strided half-planes would cost some 3 times as much.
    c, b, g = (np.ascontiguousarray(v.T) for v in (rows.c, rows.b, rows.g))
    room_up = rows.hi[:, None] - g
    room_down = g - rows.lo[:, None]
    pos = c >= 0.0
    A, B = np.abs(c), np.where(pos, b, -b)
    upper = (A, B, np.where(pos, room_up, room_down))
    lower = (-A, -B, np.where(pos, room_down, room_up))
    return upper, lower


def largest_admissible(coef, room_up, room_down, zero: float = 0.0):
    """Largest a with ``room_down <= a coef <= room_up``, elementwise (the bound of a row).

    A row ``lo <= a coef + rest <= hi`` has room_up = hi - rest and room_down = lo - rest; it
    bounds a from above by room_up / coef where coef > 0 and by room_down / coef where
    coef < 0. Where |coef| <= ``zero`` the row does not bound a: inf. The smallest a is
    ``-largest_admissible(-coef, room_up, room_down, zero)``.
    """
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(coef > zero, room_up / coef,
                        np.where(coef < -zero, room_down / coef, np.inf))


# ---------------------------------------------------------------------------------------------
# Real drives: velocity-dependent rows (friction, torque-speed limits)


#: Relative room left at a zero-intercept table segment (a table ending at zero torque).
_TINY_CAPACITY = 1e-12


class DriveConstraints:
    """Rows with friction and torque-speed limits: ``lo <= c u + b x + e y + g <= hi``.

    Here y = s_dot = sqrt(x).

    Per joint j the torque row has ``e = F_v q'_j`` and ``g`` shifted by ``F_c sign(q'_j)`` (the
    path speed is never negative: the joint moves with the sign of q'; at rest the planner uses
    this kinetic value, the limit s_dot -> 0+). Where ``q'_j = 0`` (``|q'_j| <= STILL_TOL``) the
    joint does not move, the Coulomb term is the set [-F_c, F_c] and the row's limits are widened
    by F_c at that node. A torque-speed line adds two rows per joint, ``|tau| <= stall - k |qd|``
    with ``k = stall / qd_noload``: ``tau + k |q'| y <= stall`` and ``tau - k |q'| y >= -stall``
    (each with the other side implied, so both are two-sided with limits +-stall); a table adds
    the same two rows with the line of the table segment at the current speed. Node-dependent
    limits (widening, a table's intercept) are folded into the row by an affine map of its
    value, so that every row keeps constant limits.

    :meth:`at` returns the rows of ``ConstraintRows`` form linearised at a profile xbar:
    ``y ~= (ybar + x / ybar) / 2`` (the tangent, exact at x = xbar; where xbar = 0, y = 0).
    """

    def __init__(self, s, m, b, g, tau_min, tau_max, joint_names, dq, drives, ddq=None,
                 velocity_max=None, acceleration_max=None, stop_nodes=()):
        from tpp_ros.robot.drives import STILL_TOL
        self.s = np.asarray(s, dtype=float)
        self.drives = drives
        n = m.shape[1]
        vmax = np.full(n, np.inf) if velocity_max is None else np.asarray(velocity_max, float)
        vmax = np.minimum(vmax, drives.speed_limit())
        # The rigid rows (torque, acceleration) and the velocity cap, no drive terms.
        self.rigid = build_constraints(s, m, b, g, tau_min, tau_max, joint_names, dq=dq,
                                       ddq=ddq, velocity_max=vmax,
                                       acceleration_max=acceleration_max,
                                       stop_nodes=stop_nodes)
        self.n = n
        self.dq = dq
        self.still = np.abs(dq) <= STILL_TOL
        sign = np.where(self.still, 0.0, np.sign(dq))
        fv, fc = drives.viscous, drives.coulomb
        # Unscaled per-row data: c, b, g, e (K+1,) and the rows' constant limits.
        rows = []
        for j in range(n):
            rows.append(dict(c=m[:, j], b=b[:, j], g=g[:, j] + fc[j] * sign[:, j],
                             e=fv[j] * dq[:, j], lo=tau_min[j], hi=tau_max[j], joint=j,
                             name=f'torque {joint_names[j]}', kind='torque'))
        for j in np.flatnonzero(drives.has_line):
            k = drives.stall_torque[j] / drives.no_load_speed[j] * np.abs(dq[:, j])
            for side, name in ((1.0, 'up'), (-1.0, 'down')):
                rows.append(dict(c=m[:, j], b=b[:, j], g=g[:, j] + fc[j] * sign[:, j],
                                 e=fv[j] * dq[:, j] + side * k, lo=-drives.stall_torque[j],
                                 hi=drives.stall_torque[j], joint=int(j),
                                 name=f'torque-speed {name} {joint_names[j]}', kind='line'))
        for j, table in enumerate(drives.tables):
            if table is None:
                continue
            for side, name in ((1.0, 'up'), (-1.0, 'down')):
                rows.append(dict(c=m[:, j], b=b[:, j], g=g[:, j] + fc[j] * sign[:, j],
                                 e=fv[j] * dq[:, j], lo=-table[1][0], hi=table[1][0],
                                 joint=j, side=side, name=f'torque-speed table {name} '
                                 f'{joint_names[j]}', kind='table'))
        # The rows side by side, (K+1, R_d) and (R_d,): at() maps them all at once.
        self._c, self._b, self._g, self._e = (np.column_stack([r[key] for r in rows])
                                              for key in ('c', 'b', 'g', 'e'))
        self._lo = np.array([float(r['lo']) for r in rows])
        self._hi = np.array([float(r['hi']) for r in rows])
        self._row_joint = np.array([r['joint'] for r in rows], dtype=int)
        self._tables = [(q, r['joint'], r['side']) for q, r in enumerate(rows)
                        if r['kind'] == 'table']
        self._names = tuple(r['name'] for r in rows)
        self._mapped_rows = {}             # rest -> the mapped rows (see _mapped)
        acc = ~self.rigid.is_torque
        self._acc = (self.rigid.c[:, acc], self.rigid.b[:, acc], self.rigid.g[:, acc],
                     self.rigid.lo[acc], self.rigid.hi[acc], self.rigid.scale[acc],
                     tuple(np.array(self.rigid.names)[acc]), self.rigid.joint[acc])
        self.x_cap = self.rigid.x_cap
        self.joint_names = tuple(joint_names)

    def rest_rows(self) -> ConstraintRows:
        """Return the rows at rest for the holding check: no Coulomb shift, limits +- F_c."""
        out = self._scaled(np.zeros(len(self.s)), rest=True)
        return out

    def at(self, xbar) -> ConstraintRows:
        """Return the rows linearised at xbar (K+1,): exact at x = xbar."""
        return self._scaled(np.maximum(np.asarray(xbar, dtype=float), 0.0))

    def _scaled(self, xbar, rest=False):
        ybar = np.sqrt(xbar)
        moving = ybar > 0.0
        inv = np.divide(0.5, ybar, out=np.zeros_like(ybar), where=moving)
        c, b, g, e = self._mapped(ybar, rest)
        # Linearise e y at ybar.
        b_lin = b + e * inv[:, None]
        g_lin = g + 0.5 * e * ybar[:, None]
        lo, hi = self._lo, self._hi
        span = hi - lo
        scale = np.where(np.isfinite(span), 0.5 * span, 1.0)   # as in build_constraints
        ac, ab, ag, alo, ahi, ascale, anames, ajoint = self._acc
        return ConstraintRows(
            s=self.s, c=np.concatenate([c / scale, ac], axis=1),
            b=np.concatenate([b_lin / scale, ab], axis=1),
            g=np.concatenate([g_lin / scale, ag], axis=1),
            lo=np.concatenate([lo / scale, alo]), hi=np.concatenate([hi / scale, ahi]),
            x_cap=self.x_cap, names=self._names + tuple(anames),
            scale=np.concatenate([scale, ascale]),
            is_torque=np.concatenate([np.ones(len(lo), bool), np.zeros(len(anames), bool)]),
            joint=np.concatenate([self._row_joint, ajoint.astype(int)]),
            joint_names=self.joint_names)

    def _mapped(self, ybar, rest):
        """Return c, b, g, e (K+1, R_d) of the rows with their node limits mapped onto [lo, hi].

        Without a table the node limits do not depend on the speed: the result is computed
        once per ``rest`` and kept.
        """
        if not self._tables and rest in self._mapped_rows:
            return self._mapped_rows[rest]
        j = self._row_joint
        fc = self.drives.coulomb[j]
        c, b, g, e = self._c, self._b, self._g, self._e
        lo, hi = self._lo, self._hi
        lo_k = np.broadcast_to(lo, c.shape)
        hi_k = np.broadcast_to(hi, c.shape)
        if self._tables:
            # A table's line at the current speed: its intercept T0 is the row's node limit.
            e, lo_k, hi_k = e.copy(), lo_k.copy(), hi_k.copy()
            for q, joint, side in self._tables:
                torques = self.drives.tables[joint][1]
                v = np.abs(self.dq[:, joint]) * ybar
                T0, k = self.drives.segment_line(joint, v)
                T0 = np.maximum(T0, _TINY_CAPACITY * torques[0])
                e[:, q] = e[:, q] + side * k * np.abs(self.dq[:, joint])
                lo_k[:, q], hi_k[:, q] = -T0, T0
        still = self.still[:, j]
        widen = np.where(still | rest, fc, 0.0)
        if rest:
            g = g - fc * np.where(still, 0.0, np.sign(self.dq[:, j]))
        lo_k, hi_k = lo_k - widen, hi_k + widen
        # Map [lo_k, hi_k] onto [lo, hi] (affine in the row's value), row by row as its
        # limits are finite on both sides, on one or on none.
        both = np.isfinite(lo) & np.isfinite(hi)
        hi_only = ~np.isfinite(lo) & np.isfinite(hi)
        lo_only = np.isfinite(lo) & ~np.isfinite(hi)
        with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
            alpha = (hi - lo) / (hi_k - lo_k)
            mid_k, mid = 0.5 * (hi_k + lo_k), 0.5 * (hi + lo)
            mapped_g = alpha * (g - mid_k) + mid
        c, b, e = (np.where(both, alpha * f, f) for f in (c, b, e))
        g = np.where(both, mapped_g, np.where(hi_only, g - (hi_k - hi),
                                              np.where(lo_only, g - (lo_k - lo), g)))
        if not self._tables:
            self._mapped_rows[rest] = (c, b, g, e)
        return c, b, g, e

    def admissible(self, x) -> np.ndarray:
        """Whether some s_ddot meets every row (exactly, with sqrt(x)) at each node, (K+1,)."""
        x = np.maximum(np.asarray(x, dtype=float), 0.0)
        rows = self.at(x)
        c, b, g = rows.c.T, rows.b.T, rows.g.T
        rest = b * x + g
        up = rows.hi[:, None] - rest
        dn = rows.lo[:, None] - rest
        zero = np.abs(c) <= 1e-12
        with np.errstate(divide='ignore', invalid='ignore'):
            A = np.where(zero, np.inf, np.where(c > 0, up / c, dn / c)).min(axis=0)
            D = np.where(zero, -np.inf, np.where(c > 0, dn / c, up / c)).max(axis=0)
        zero_ok = np.all(~zero | ((dn <= 0.0) & (up >= 0.0)), axis=0)
        return (D <= A) & zero_ok & (x <= self.x_cap * (1.0 + 1e-12))

    def max_velocity_curve(self, rounds: int = 200) -> np.ndarray:
        """x_max(s) with the velocity-dependent bounds, vectorised over the nodes, (K+1,).

        Root finding on x where the admissible s_ddot interval closes (the admissible x at a
        node are taken to be one interval [0, x_max], as the linear rows always give where
        rest is admissible): safeguarded Newton. Each Newton step is the (division-free)
        curve of the rows linearised at the current x (``phase_plane.max_velocity_curve``);
        every trial x is tested with the exact rows (:meth:`admissible`), which keeps a
        bracket [lo, hi] per node, and a step that leaves the bracket is replaced by
        bisection (geometric while the bracket spans decades). inf where nothing bounds x.
        """
        from tpp_ros.planning.phase_plane import max_velocity_curve as linear_curve
        top = np.where(np.isfinite(self.x_cap), self.x_cap, 1e9)
        done_top = self.admissible(top)
        lo = np.zeros(len(self.s))
        hi = top.copy()
        x = np.clip(linear_curve(self.at(lo)), 0.0, top)
        active = ~done_top
        for _ in range(rounds):
            ok = self.admissible(x)
            lo = np.where(active & ok, np.maximum(lo, x), lo)
            hi = np.where(active & ~ok, np.minimum(hi, x), hi)
            newton = linear_curve(self.at(x))
            # A Newton step that no longer moves is the root (to rounding: the exact test
            # may fall either side of it).
            root = active & (np.abs(newton - x) <= 1e-13 * (1.0 + x))
            x = np.where(root, np.minimum(newton, x), x)
            active &= ~root & (hi - lo > 1e-14 * (1.0 + hi))
            if not active.any():
                break
            inside = (newton > lo) & (newton < hi)
            floor = np.maximum(lo, 1e-12 * hi)
            mid = np.where(hi > 1e3 * floor, np.sqrt(floor * hi), 0.5 * (lo + hi))
            x = np.where(active, np.where(inside, newton, mid), x)
        return np.where(done_top & ~np.isfinite(self.x_cap), np.inf, np.where(done_top, top, x))
