"""fit_branches works joint-major: its refusals name the first node, then the first joint.

The reference is the node-major formulation it replaced (np.argwhere over (nodes, joints),
np.median along the nodes), written out here.
"""

from __future__ import annotations

import numpy as np
import pytest

from robots import puma
from tpp_ros.robot.robot_kinematics import _median_last, JUMP_FACTOR, JUMP_MIN, wrap


@pytest.mark.parametrize('shape', [(1, 3, 1000), (4, 3, 999), (2, 6, 1), (1, 1, 2), (3, 2, 64)])
def test_median_by_partition_is_np_median_to_the_bit(shape):
    x = np.random.default_rng(sum(shape)).random(shape)
    np.testing.assert_array_equal(_median_last(x), np.median(x, axis=-1, keepdims=True))
    if shape[-1] > 3:
        x[0, 0, 1] = np.nan
        np.testing.assert_array_equal(_median_last(x), np.median(x, axis=-1, keepdims=True))


@pytest.mark.parametrize('scale', [1e-8, 0.5, 3.0, 6.3, 9.42, 20.0])
def test_wrap_is_the_remainder_to_the_bit(scale):
    """The wrap (a remainder only outside [-3 pi, 3 pi)) is (q + pi) % (2 pi) - pi, 0 signs too."""
    two_pi = 2.0 * np.pi
    edges = np.array([0.0, -0.0, np.pi, -np.pi, 3 * np.pi, -3 * np.pi, two_pi, -two_pi,
                      np.nextafter(np.pi, 0), np.nextafter(-np.pi, 0), np.nextafter(3 * np.pi, 0),
                      np.nextafter(-3 * np.pi, 0), 1e-300, -1e-300])
    q = np.concatenate([edges, np.random.default_rng(7).uniform(-scale, scale, 20000)])
    for x in (q, q.reshape(-1, 2), np.array([np.nan, 1.0]), np.array([np.inf, 1.0]), q[:0]):
        with np.errstate(invalid='ignore'):
            want = (x + np.pi) % two_pi - np.pi
            got = wrap(x)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(np.signbit(got), np.signbit(want))


def _first_jump_node_major(s, q, revolute):
    """(node, joint) of the first jump by the node-major rule, or None."""
    step = np.diff(q, axis=0)
    step[:, revolute] = wrap(step[:, revolute])
    q = q[:1] + np.concatenate((np.zeros_like(q[:1]), np.cumsum(step, axis=0)))
    step = np.abs(np.diff(q, axis=0))
    jump = step > np.maximum(JUMP_FACTOR * (np.median(step, axis=0) + 1e-9), JUMP_MIN)
    return tuple(int(i) for i in np.argwhere(jump)[0]) if jump.any() else None


def test_the_first_jump_is_the_earliest_node_then_the_lowest_joint():
    robot = puma()
    kin = robot.kinematics
    s = np.linspace(0.0, 1.0, 80)
    base = 0.2 * np.sin(np.outer(s, [1.0, 2.0, 3.0]))
    cases = []
    # (joint, node) jumps: a high joint before a low one; two joints at the same node; one.
    for jumps in [((2, 20), (0, 60)), ((2, 30), (0, 30), (1, 50)), ((1, 50),)]:
        q = base.copy()
        for joint, node in jumps:
            q[node:, joint] += 1.0
        cases.append(q)
    for q, (_, problem) in zip(cases, kin.fit_branches(s, np.stack(cases))):
        node, joint = _first_jump_node_major(s, q, kin.revolute)
        assert (node, joint) in {(19, 2), (29, 0), (49, 1)}
        assert problem is not None and str(problem.kind) == 'singular'
        assert problem.s == s[node + 1]
        assert problem.joint == kin.joint_names[joint]
