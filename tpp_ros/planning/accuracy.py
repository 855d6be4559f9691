"""How far the constraint rows can stray from their limits between grid nodes.

The planner enforces every row exactly at every node. Between two nodes the true row value
``c(s) u(s) + b(s) x(s) + g(s)`` differs from what the nodes imply by two effects, estimated
here per interval in the rows' scaled units (1 = half the limit range):

- the curvature of c, b, g along s: linear interpolation misses ``h^2/8 max|f''|``;
- the curvature of x(s) itself: with u changing from u^L to u^R across the interval, x bulges
  by up to ``|u^R - u^L| h / 4`` above the chord, times |b|.

The planner refines the intervals whose estimate exceeds its tolerance and plans again; an
interval that the time law cannot cross in finite time counts as infinitely wrong.
"""

from __future__ import annotations

import numpy as np

from tpp_ros.planning.constraints import ConstraintRows
from tpp_ros.planning.phase_plane import CHUNK, PhasePlaneProfile


def _second_derivative(f: np.ndarray, h: np.ndarray) -> np.ndarray:
    """|f''| at the nodes (R, K+1) by divided differences; 0 next to zero-length intervals.

    ``h`` are the interval lengths (K,).
    """
    out = np.zeros_like(f)
    ok = (h[:-1] > 0.0) & (h[1:] > 0.0)
    hl, hr = np.where(ok, h[:-1], 1.0), np.where(ok, h[1:], 1.0)
    d = ((f[:, 2:] - f[:, 1:-1]) / hr - (f[:, 1:-1] - f[:, :-2]) / hl) * (2.0 / (hl + hr))
    out[:, 1:-1] = np.where(ok, np.abs(d), 0.0)
    return out


def interval_error(rows: ConstraintRows, profile: PhasePlaneProfile,
                   steps: np.ndarray | None = None) -> np.ndarray:
    """Estimated largest deviation of any row between the nodes of each interval, (K,).

    ``steps``: the interval lengths (K,), if not the differences of ``rows.s`` (see
    :func:`~tpp_ros.planning.phase_plane.time_optimal_profile`).
    """
    K = len(rows.s) - 1
    steps = rows.s[1:] - rows.s[:-1] if steps is None else steps
    out = np.empty(K)
    for start in range(0, K, CHUNK):
        part = slice(start, min(start + CHUNK, K))
        out[part] = _interval_error(rows, profile, part, steps)
    return out


def _interval_error(rows: ConstraintRows, profile: PhasePlaneProfile, part: slice,
                    steps: np.ndarray):
    """:func:`interval_error` of the intervals ``part`` (a slice, step 1)."""
    # Their nodes, and one more on either side for the second differences (f'' at the
    # block's own ends is 0, as at the ends of the path).
    first, last = max(part.start - 1, 0), min(part.stop + 2, len(rows.s))
    nodes = slice(first, last)
    inner = slice(part.start - first, part.stop - first + 1)    # part's nodes in the block
    h = steps[part]
    law = profile.time_law
    x = profile.x[part.start:part.stop + 1]
    u_left, u_right = law.u_left[part], law.u_right[part]
    u_abs = np.maximum(np.abs(u_left), np.abs(u_right))
    x_max = np.maximum(x[:-1], x[1:])
    # max |f''| over each interval's two nodes, for c, b and g at once (3R, n), the grid
    # the fast axis whatever the rows' layout (the reductions run over the short one).
    R = rows.c.shape[1]
    block = np.empty((3 * R, last - first))
    for k, f in enumerate((rows.c, rows.b, rows.g)):
        block[k * R:(k + 1) * R] = f[nodes].T
    f2 = _second_derivative(block, steps[first:last - 1])[:, inner]
    curvature = np.maximum(f2[:, :-1], f2[:, 1:])
    c2, b2, g2 = curvature[:R], curvature[R:2 * R], curvature[2 * R:]
    interp = (c2 * u_abs + b2 * x_max + g2) * (h * h / 8.0)
    b = block[R:2 * R, inner]
    bulge = (np.abs(u_right - u_left) * h / 4.0) * np.maximum(np.abs(b[:, :-1]), np.abs(b[:, 1:]))
    # An interval whose quadratic x(s) touches zero inside takes an infinite time: the grid
    # is too coarse there.
    return np.where(np.isfinite(law.dt[part]), (interp + bulge).max(axis=0), np.inf)
