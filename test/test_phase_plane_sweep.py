"""The sweeps' stretches checked only up to their first step above the cap, to the bit.

``phase_plane._sweep`` checks a stretch's steps against every half-plane only up to its
first step above the cap (it ends there if not before). The reference below is the sweep
that checks the whole window first and cuts at the cap after: both must give the same
values, to the bit, forward and backward, on the test cases' grids, with stretch ends too.
"""

from __future__ import annotations

import numpy as np
from planning_fixtures import CASE_NAMES, plan_case
import pytest

from tpp_ros.planning import phase_plane as pp
from tpp_ros.planning.constraints import node_halfplanes


def reference_sweep(a, b, cap, x0, stretch_ends=None):
    """Sweep stretch-wise, every stretch's whole window checked before the cap."""
    K = a.shape[1]
    out = [np.array([x0])]
    k, x = 0, x0
    finite_cap = np.minimum(cap, pp._X_HUGE)
    ride = pp._step(a, b, finite_cap[:-1]) >= finite_cap[1:] * (1.0 - pp._ON_CURVE_TOL)
    leave = np.flatnonzero(~ride)
    on_cap = cap * (1.0 - pp._ON_CURVE_TOL)
    above_cap = cap * (1.0 + pp._REL_TOL) + pp._ON_CURVE_TOL * (1.0 + x0)
    suited = (a > pp._SLOPE_RANGE[0]) & (a < pp._SLOPE_RANGE[1]) & np.isfinite(b)
    while k < K:
        if x >= on_cap[k] and ride[k]:
            j = leave[leave.searchsorted(k)] if leave.size and leave[-1] >= k else K
            out.append(cap[k + 1:j + 1])
            k, x = j, float(cap[j])
            continue
        vals = a[:, k] * x + b[:, k]
        h = int(vals.argmin())
        W = min(K - k, pp._WINDOW)
        if stretch_ends is not None:
            W = min(W, int(stretch_ends[stretch_ends.searchsorted(k, side='right')]) - k)
        fit = suited[h, k:k + W]
        if not fit.all():
            W = int(fit.argmin())
        if W == 0:
            seq, W = vals[h:h + 1], 1
        else:
            Pc = a[h, k:k + W].cumprod()
            seq = Pc * (x + (b[h, k:k + W] / Pc).cumsum())
            prev = np.concatenate(([x], seq[:-1]))
            true = np.minimum.reduce(a[:, k:k + W] * prev + b[:, k:k + W])
            off = true < seq - pp._ON_CURVE_TOL * (np.abs(true) + 1.0)
            if off.any():
                i = int(off.argmax())
                seq[i] = true[i]
                W = i + 1
                seq = seq[:W]
        above = seq > above_cap[k + 1:k + 1 + W]
        if above.any():
            W = int(above.argmax()) + 1
            seq = np.minimum(seq[:W], cap[k + 1:k + 1 + W])
        out.append(seq)
        k += W
        x = float(seq[-1])
    return np.concatenate(out)


@pytest.mark.parametrize('ends', [False, True])
@pytest.mark.parametrize('name', CASE_NAMES)
def test_the_sweeps_equal_the_whole_window_reference(name, ends):
    rows = plan_case(name, 1000, conventional=False).rows
    halfplanes = node_halfplanes(rows)
    mvc = pp._max_velocity_curve(halfplanes, rows.x_cap)
    poly = pp._interval_polygons(halfplanes, rows.s[1:] - rows.s[:-1], mvc)
    X = pp.grid_velocity_curve(poly, mvc)
    X[0] = X[-1] = 0.0
    K = len(X) - 1
    stretch_ends = np.array([K // 7, K // 3, K // 3 + 1, K // 2, K]) if ends else None
    bwd_a, bwd_b = pp._backward_sweep_arrays(poly)
    controllable = pp._sweep(bwd_a, bwd_b, X[::-1], X[-1], stretch_ends)
    np.testing.assert_array_equal(
        controllable, reference_sweep(bwd_a, bwd_b, X[::-1], X[-1], stretch_ends))
    cap = controllable[::-1]
    env = pp._sweep(poly.fwd_a, poly.fwd_b, cap, X[0], stretch_ends)
    np.testing.assert_array_equal(
        env, reference_sweep(poly.fwd_a, poly.fwd_b, cap, X[0], stretch_ends))
    # The cap is met, then left: the check's cut at the cap is exercised.
    assert (env >= cap * (1.0 - 1e-9)).any() and (env < cap * 0.99).any()
