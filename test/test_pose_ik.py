"""6-DOF pose inverse kinematics (tpp_ros.robot.pose_ik) on the shipped UR5e and PUMA 560."""

from pathlib import Path
import re

import numpy as np
import pytest

from tpp_ros.errors import TppError
from tpp_ros.robot import pose_ik as ik
from tpp_ros.robot.robot_kinematics import SerialKinematics
from tpp_ros.robot.serial_dynamics import serial_frames, tool_jacobian, tool_pose
from tpp_ros.robot.urdf import load_urdf
from tpp_ros.task_path import pose_path_from_poses

CONFIG = Path(__file__).resolve().parent.parent / 'config'
UR5E = CONFIG / 'ur5e.urdf'
PUMA = CONFIG / 'puma560.urdf'
#: UR10e DH numbers (d1, a2, a3, d4, d5, d6), m, Universal Robots' published table.
UR10E = {'0 0 0.1625': '0 0 0.1807', '-0.425 0 0': '-0.6127 0 0',
         '-0.3922 0 0.1333': '-0.57155 0 0.17415', '0 -0.0997 0': '0 -0.11985 0',
         '0 0.0996 0': '0 0.11655 0'}
#: Two joint paths (start, end) per robot, inside the limits and away from singularities.
PATHS = {'ur5e': ([0.3, -1.2, 1.4, -1.5, 1.2, 0.4], [0.9, -1.0, 1.0, -1.2, 1.6, 1.0]),
         'puma560': ([0.3, -0.8, 2.0, 0.4, 0.8, 0.3], [0.9, -0.6, 1.8, 0.9, 1.2, 0.9])}


@pytest.fixture(scope='module')
def ur5e():
    return load_urdf(UR5E)


@pytest.fixture(scope='module')
def puma():
    return load_urdf(PUMA, physical_inertia=False)


@pytest.fixture(scope='module', params=['ur5e', 'puma560'])
def robot(request, ur5e, puma):
    return ur5e if request.param == 'ur5e' else puma


def _edit(text, changes):
    for old, new in changes.items():
        pattern = f'<origin xyz="{old}"'
        assert text.count(pattern) == 1, old
        text = text.replace(pattern, f'<origin xyz="{new}"')
    return text


def _random_q(chain, count, seed=1):
    rng = np.random.default_rng(seed)
    lo = np.clip(chain.position_min, -np.pi, np.pi)
    hi = np.clip(chain.position_max, -np.pi, np.pi)
    return lo + (hi - lo) * rng.random((count, chain.dof))


def _sigma_min(chain, q):
    return ik.smallest_singular_values(tool_jacobian(chain, serial_frames(chain, q)))


def _errors(chain, q, p, R):
    e, _ = ik.pose_error(chain, q, p, R)
    return np.linalg.norm(e[:, :3], axis=1), np.linalg.norm(e[:, 3:], axis=1)


def _pose_path(chain, qa, qb, nodes):
    qs = np.linspace(qa, qb, 4)
    p, R = tool_pose(chain, qs)
    path = pose_path_from_poses(np.hstack([p, ik.matrix_to_quaternion(R)]))
    s = np.linspace(0.0, path.length, nodes)
    return s, path.evaluate(s), qs[0]


def test_geometry_is_detected_from_the_chain(ur5e, puma):
    assert ik.closed_form_kind(ur5e) == 'ur'
    assert ik.closed_form_kind(puma) == 'spherical_wrist'
    assert len(set(ik.branch_names(ur5e))) == 8
    assert 'shoulder_left-elbow_up-wrist_flip' in ik.branch_names(puma)
    # A wrist axis tilted by 1 mrad is no UR any more: numeric seeds instead.
    tilted = _edit(UR5E.read_text(), {'0 0.0996 0': '0.0001 0.0996 0'})
    tilted = tilted.replace('rpy="1.570796326794897 3.141592653589793 3.141592653589793"',
                            'rpy="1.571796326794897 3.141592653589793 3.141592653589793"')
    assert ik.closed_form_kind(load_urdf(tilted)) is None
    with pytest.raises(TppError, match='no closed-form'):
        ik.closed_form_branches(load_urdf(tilted), np.zeros((1, 3)), np.eye(3)[None])


def test_ur10e_numbers_work_too():
    chain = load_urdf(_edit(UR5E.read_text(), UR10E))
    assert ik.closed_form_kind(chain) == 'ur'
    q = _random_q(chain, 200, seed=7)
    p, R = tool_pose(chain, q)
    found = np.zeros(len(q), dtype=bool)
    for sol in ik.closed_form_branches(chain, p, R).values():
        ep, er = _errors(chain, sol.q[sol.valid], p[sol.valid], R[sol.valid])
        assert ep.max() < 1e-10 and er.max() < 1e-10
        found |= sol.valid & ik._same(sol.q, q)
    assert found.all()


def test_closed_form_branches_reproduce_random_poses(robot):
    q = _random_q(robot, 300)
    p, R = tool_pose(robot, q)
    branches = ik.closed_form_branches(robot, p, R)
    assert len(branches) == 8
    found = np.zeros(len(q), dtype=bool)
    for name, sol in branches.items():
        assert sol.q.shape == q.shape
        assert sol.valid.sum() > len(q) // 3, name
        ep, er = _errors(robot, sol.q[sol.valid], p[sol.valid], R[sol.valid])
        assert ep.max() < 1e-10 and er.max() < 1e-10, name
        pq, _ = tool_pose(robot, sol.q[sol.valid])
        assert np.abs(pq - p[sol.valid]).max() < 1e-10
        found |= sol.valid & ik._same(sol.q, q)
    assert found.all()                       # the original q is among the branches (mod 2 pi)
    # The closed form alone (no numeric polish) is as exact.
    for name, raw in ik.closed_form_branches(robot, p, R, polish=0).items():
        np.testing.assert_array_equal(raw.valid, branches[name].valid)
        assert np.abs(raw.q - branches[name].q)[raw.valid].max() < 1e-12
    # Away from the singular sets every branch is real and the 8 solutions are distinct.
    Q = np.stack([sol.q for sol in branches.values()], axis=1)             # (N, 8, 6)
    margin = np.min([sol.margin for sol in branches.values()], axis=0)
    regular = (margin > 1e-3) & (_sigma_min(robot, q) > 1e-2)
    assert regular.sum() >= 20
    valid = np.stack([sol.valid for sol in branches.values()], axis=1)
    assert valid[regular].all()
    gap = np.abs(ik._wrap(Q[:, :, None] - Q[:, None])).max(axis=-1)       # (N, 8, 8)
    off = ~np.eye(8, dtype=bool)
    assert (gap[regular][:, off] > 1e-3).all()


def test_tolerance_check_of_the_closed_form_is_the_pose_error_test(robot):
    """meets_tolerances (tool frame, Frobenius distance) decides as pose_error's norms do."""
    q = _random_q(robot, 400, seed=4)
    p, R = tool_pose(robot, q)
    rng = np.random.default_rng(4)
    moved = q + rng.normal(size=q.shape) * 10.0 ** rng.uniform(-12.0, -8.0, (len(q), 1))
    ep, er = _errors(robot, moved, p, R)
    expected = (ep < ik.POSITION_TOLERANCE) & (er < ik.ORIENTATION_TOLERANCE)
    assert expected.any() and not expected.all()
    # Away from the boundary (the two angle measures agree to rounding, some 1e-16 rad).
    clear = (np.abs(ep / ik.POSITION_TOLERANCE - 1.0) > 1e-4) & \
        (np.abs(er / ik.ORIENTATION_TOLERANCE - 1.0) > 1e-4)
    np.testing.assert_array_equal(ik.meets_tolerances(robot, moved, p, R)[clear],
                                  expected[clear])


def test_unpolished_branches_at_once_are_each_branch_alone(robot):
    q = _random_q(robot, 60, seed=6)
    p, R = tool_pose(robot, q)
    names = ik.branch_names(robot)
    together = ik.closed_form_unpolished(robot, p, R, names)
    for name in names:
        alone = ik.closed_form_unpolished(robot, p, R, (name,))[name]
        np.testing.assert_array_equal(alone.q, together[name].q)
        np.testing.assert_array_equal(alone.valid, together[name].valid)
    # Subsets in any order (the UR form solves each shoulder-wrist pair once for them all).
    for subset in (names[::2], names[::-1], names[1:4]):
        some = ik.closed_form_unpolished(robot, p, R, subset)
        for name in subset:
            np.testing.assert_array_equal(some[name].q, together[name].q)
            np.testing.assert_array_equal(some[name].margin, together[name].margin)


def test_quaternions_and_matrices_agree(ur5e):
    q = _random_q(ur5e, 20)
    p, R = tool_pose(ur5e, q)
    a = ik.closed_form_branches(ur5e, p, R)
    b = ik.closed_form_branches(ur5e, p, ik.matrix_to_quaternion(R))
    for name in a:
        assert np.abs(ik._wrap(a[name].q - b[name].q)).max() < 1e-9
    np.testing.assert_allclose(ik.quaternion_to_matrix(ik.matrix_to_quaternion(R)), R,
                               atol=1e-14)


def test_numeric_ik_converges_from_a_nearby_seed(robot):
    q = _random_q(robot, 300, seed=3)
    q = q[_sigma_min(robot, q) > 2e-2]
    p, R = tool_pose(robot, q)
    rng = np.random.default_rng(4)
    sol = ik.pose_ik(robot, p, R, q + 0.02 * rng.standard_normal(q.shape))
    assert sol.converged.all()
    assert sol.position_error.max() < 1e-10 and sol.orientation_error.max() < 1e-10
    assert np.abs(sol.q - q).max() < 1e-8


def test_path_ik_is_continuous_and_exact(robot):
    s, ev, q0 = _pose_path(robot, *PATHS[robot.name], 400)
    q = ik.path_ik(robot, ev.p, ev.q, s, q0)
    assert q.shape == (400, 6)
    ep, er = _errors(robot, q, ev.p, ev.rotation)
    assert ep.max() < 1e-9 and er.max() < 1e-9
    np.testing.assert_allclose(q[0], q0, atol=1e-8)
    step = np.abs(np.diff(q, axis=0))
    assert step.max() < 5.0 * np.median(step, axis=0).max()
    assert ik.check_continuity(robot, s, q) is None
    (branch,) = ik.pose_branches(robot, ev.p, ev.q, s, q_start=q0)     # the closed form
    assert branch.name != 'numeric'
    np.testing.assert_allclose(q, branch.q, atol=1e-8)
    fitted, problem = ik.fit_pose_branch(robot, s, q)
    assert problem is None
    np.testing.assert_allclose(fitted, q, atol=1e-12)


def test_robot_names(ur5e, puma):
    assert ur5e.name in PATHS and puma.name in PATHS


def test_q_start_selects_the_branch_containing_it(robot):
    s, ev, q0 = _pose_path(robot, *PATHS[robot.name], 300)
    first = ik.closed_form_branches(robot, ev.p[:1], ev.q[:1])
    tried = 0
    for name, sol in first.items():
        if not sol.valid[0]:
            continue
        start = sol.q[0] + np.where(np.arange(6) == 5, 2.0 * np.pi, 0.0)   # a 2 pi turn
        full = ik.closed_form_branches(robot, ev.p, ev.q, names=(name,))[name]
        if not full.valid.all():
            with pytest.raises(TppError) as exc:
                ik.pose_branches(robot, ev.p, ev.q, s, q_start=start)
            assert exc.value.kind == 'unreachable' and exc.value.s == s[np.argmin(full.valid)]
            continue                          # this branch leaves the workspace on the way
        (cand,) = ik.pose_branches(robot, ev.p, ev.q, s, q_start=start)
        tried += 1
        assert cand.name == name
        np.testing.assert_allclose(cand.q[0], start, atol=1e-9)
        ep, er = _errors(robot, cand.q, ev.p, ev.rotation)
        assert ep.max() < 1e-9 and er.max() < 1e-9
        assert ik.check_continuity(robot, s, cand.q) is None
    assert tried >= 4
    # The path's own start: its branch; off every branch (not at the pose): numeric.
    (cand,) = ik.pose_branches(robot, ev.p, ev.q, s, q_start=q0)
    assert cand.name in first and ik._same(cand.q[0], q0)
    (cand,) = ik.pose_branches(robot, ev.p, ev.q, s, q_start=q0 + 1e-4)   # a measured state
    assert cand.name in first and ik._same(cand.q[0], q0)
    (cand,) = ik.pose_branches(robot, ev.p, ev.q, s, q_start=q0 + 1e-2)
    assert cand.name == 'numeric' and np.abs(cand.q[0] - q0).max() < 1e-8
    ep, er = _errors(robot, cand.q, ev.p, ev.rotation)
    assert ep.max() < 1e-9 and er.max() < 1e-9


def test_branches_without_q_start(robot):
    s, ev, q0 = _pose_path(robot, *PATHS[robot.name], 300)
    candidates = ik.pose_branches(robot, ev.p, ev.q, s)
    names = [c.name for c in candidates]
    assert len(set(names)) == len(names) >= 4
    assert any(ik._same(c.q[0], q0) for c in candidates)
    fits = 0
    for c in candidates:
        assert ik.check_continuity(robot, s, c.q) is None
        ep, er = _errors(robot, c.q, ev.p, ev.rotation)
        assert ep.max() < 1e-10 and er.max() < 1e-10
        fits += ik.fit_pose_branch(robot, s, c.q)[1] is None
    assert fits >= 1


def test_generic_arm_uses_numeric_seeds():
    text = _edit(UR5E.read_text(), {'0 0.0996 0': '0.002 0.0996 0'})
    chain = load_urdf(text)
    assert ik.closed_form_kind(chain) is None
    s, ev, q0 = _pose_path(chain, *PATHS['ur5e'], 40)
    candidates = ik.pose_branches(chain, ev.p, ev.q, s)
    assert all(c.name.startswith('seed_') for c in candidates)
    assert len(candidates) >= 2
    for i, a in enumerate(candidates):
        ep, er = _errors(chain, a.q, ev.p, ev.rotation)
        assert ep.max() < 1e-9 and er.max() < 1e-9
        for b in candidates[:i]:
            assert not ik._same(a.q[0], b.q[0])


def test_path_through_the_ur_wrist_singularity_is_refused(ur5e):
    qa = np.array([0.3, -1.2, 1.4, -1.5, 0.3, 0.4])
    qb = np.array([0.5, -1.1, 1.3, -1.4, -0.3, 0.6])          # wrist_2 changes sign
    p, R = tool_pose(ur5e, np.stack([qa, qb]))
    path = pose_path_from_poses(np.hstack([p, ik.matrix_to_quaternion(R)]))
    s = np.linspace(0.0, path.length, 201)
    ev = path.evaluate(s)
    (cand,) = ik.pose_branches(ur5e, ev.p, ev.q, s, q_start=qa)
    _, problem = ik.fit_pose_branch(ur5e, s, cand.q)
    assert problem is not None and problem.kind == 'singular'
    assert 0.3 * path.length < problem.s < 0.7 * path.length
    assert problem.joint in ur5e.joint_names
    with pytest.raises(TppError) as exc:
        ik.path_ik(ur5e, ev.p, ev.q, s, qa)
    assert exc.value.kind == 'singular' and 0.3 * path.length < exc.value.s < 0.7 * path.length


def test_singularity_between_nodes_is_found(ur5e):
    s = np.linspace(0.0, 1.0, 101)
    q = np.linspace([0.3, -1.2, 1.4, -1.5, 0.3, 0.4], [0.5, -1.1, 1.3, -1.4, -0.2969, 0.6], 101)
    crossing = 0.3 / (0.3 + 0.2969)                            # wrist_2 = 0, not a node
    assert np.abs(s - crossing).min() > 2e-3
    assert _sigma_min(ur5e, q).min() > ik.MIN_POSE_SINGULAR_VALUE   # the nodes alone pass
    problem = ik.check_singularity(ur5e, s, q)
    assert problem is not None and problem.kind == 'singular'
    assert abs(problem.s - crossing) < 1e-3
    assert problem.joint in ('wrist_1_joint', 'wrist_3_joint')
    assert ik.check_singularity(ur5e, s, q + [0, 0, 0, 0, 0.6, 0]) is None


def test_joint_limits_refused_naming_the_joint(ur5e, puma):
    s, ev, q0 = _pose_path(ur5e, *PATHS['ur5e'], 200)
    q = ik.path_ik(ur5e, ev.p, ev.q, s, q0)
    elbow = ur5e.joint_names.index('elbow_joint')
    hi = ur5e.position_max.copy()
    hi[elbow] = 1.2                                             # the path runs 1.4 -> 1.0
    narrow = ur5e.with_changes(position_max=hi)
    _, problem = ik.fit_pose_branch(narrow, s, q)
    assert problem is not None and problem.kind == 'joint_limit'
    assert problem.joint == 'elbow_joint' and problem.s == s[0]
    assert 'elbow_joint' in str(problem)
    # Revolute joints are shifted by 2 pi into their limits when that fits.
    s, ev, q0 = _pose_path(puma, *PATHS['puma560'], 100)
    q = ik.path_ik(puma, ev.p, ev.q, s, q0)
    turned = q + np.where(np.arange(6) == 0, 2.0 * np.pi, 0.0)
    fitted, problem = ik.fit_joint_limits(puma, s, turned)
    assert problem is None
    np.testing.assert_allclose(fitted, q, atol=1e-12)


def _grow(chain, extra):
    """Return a copy of the chain with ``extra`` copies of its last joint (< 0: joints cut)."""
    n = chain.dof
    idx = list(range(n)) + [n - 1] * extra if extra >= 0 else list(range(n + extra))
    changes = {}
    for name in chain.__dataclass_fields__:
        value = getattr(chain, name)
        if isinstance(value, np.ndarray) and value.shape[:1] == (n,):
            changes[name] = value[idx]
        elif name in ('joint_names', 'link_names'):
            changes[name] = tuple(value[i] if k < n else f'{value[i]}_{k}'
                                  for k, i in enumerate(idx))
    return chain.with_changes(**changes)


@pytest.mark.parametrize('extra', [1, -1])
def test_chains_other_than_six_joints_are_refused(ur5e, extra):
    chain = _grow(ur5e, extra)
    assert chain.dof == 6 + extra
    p, R = tool_pose(chain, np.zeros((3, chain.dof)))
    for call in (lambda: ik.check_pose_chain(chain),
                 lambda: ik.path_ik(chain, p, R, np.arange(3.0), np.zeros(chain.dof)),
                 lambda: ik.pose_branches(chain, p, R, np.arange(3.0))):
        with pytest.raises(TppError) as exc:
            call()
        assert exc.value.kind == 'robot_model'
        assert re.search(f'exactly 6 joints.*has {chain.dof}', str(exc.value))
    assert ik.closed_form_kind(chain) is None


def test_unreachable_pose_is_refused_naming_s(ur5e):
    s, ev, q0 = _pose_path(ur5e, *PATHS['ur5e'], 50)
    far = ev.p.copy()
    far[30:] += [2.0, 0.0, 0.0]                               # 2 m beyond the reach
    with pytest.raises(TppError) as exc:
        ik.path_ik(ur5e, far, ev.q, s, q0)
    assert exc.value.kind == 'unreachable' and exc.value.s <= s[30]
    with pytest.raises(TppError) as exc:
        ik.pose_branches(ur5e, far, ev.q, s)
    assert exc.value.kind == 'unreachable' and exc.value.s == s[30]


def test_position_ik_of_a_three_joint_chain(puma):
    tool = np.eye(4)
    tool[:3, 3] = [-0.02, -0.433, 0.149]          # the wrist centre in the joint_3 frame
    arm = _grow(puma, -3).with_changes(tool=tool)
    assert arm.dof == 3
    q = _random_q(arm, 200, seed=9)
    fr = serial_frames(arm, q)
    J = tool_jacobian(arm, fr)[:3]
    q = q[np.linalg.svd(np.transpose(J, (2, 0, 1)), compute_uv=False)[:, -1] > 2e-2]
    p, _ = tool_pose(arm, q)
    full = serial_frames(puma, np.hstack([q, np.zeros_like(q)]))
    np.testing.assert_allclose(p, full.p[:, 4].T, atol=1e-12)          # joint_5 origin
    rng = np.random.default_rng(10)
    sol = ik.position_ik(arm, p, q + 0.02 * rng.standard_normal(q.shape))
    assert sol.converged.all() and sol.position_error.max() < 1e-10
    assert np.abs(sol.q - q).max() < 1e-8
    with pytest.raises(TppError, match='finite'):
        ik.position_ik(arm, p * np.nan, q)


def test_inverse6_by_blocks_agrees_with_lu(robot):
    """inverse6: the block inverse agrees with LU, and is LU near a wrist singularity.

    On a few nodes it is LU too; an exactly singular Jacobian raises LinAlgError, as
    np.linalg.inv does.
    """
    q = _random_q(robot, 500, seed=7)
    q[:6, 4] = [0.0, 1e-9, 1e-6, 1e-3, 0.05, 0.2]    # joint 5 near 0: D ill-conditioned
    J = tool_jacobian(robot, serial_frames(robot, q))
    Jn = np.transpose(J, (2, 0, 1))
    exact = np.linalg.inv(Jn)
    inv = ik.inverse6(J)
    assert inv.shape == (500, 6, 6)
    scale = np.abs(exact).max(axis=(1, 2))[:, None, None]
    cond = np.linalg.cond(Jn)[:, None, None]
    assert np.all(np.abs(inv - exact) <= 1e-14 * cond * scale)
    np.testing.assert_array_equal(inv[:3], exact[:3])    # LU where D is near singular
    np.testing.assert_array_equal(ik.inverse6(J[..., 6:20]), exact[6:20])    # a few nodes
    singular = J.copy()
    singular[:, 1, 123] = 0.0                            # an arm joint's column
    with pytest.raises(np.linalg.LinAlgError):
        ik.inverse6(singular)


def test_the_kinematics_singular_values_and_inverse_of_6x6_jacobians(robot):
    """SerialKinematics: exact (SVD) below 10x the threshold, a lower bound above it.

    The inverse it forms for them is the one q' and q'' then use (J^-1 J = 1, J^-1 v as
    solved).
    """
    kin = SerialKinematics(robot)
    q = _random_q(robot, 400, seed=3)
    q[:5, 4] = [0.0, 1e-6, 1e-5, 1e-4, 1e-3]        # joint 5 near 0: a wrist singularity
    J = tool_jacobian(robot, serial_frames(robot, q))
    exact = np.linalg.svd(np.transpose(J, (2, 0, 1)), compute_uv=False)[:, -1]
    sv = kin.smallest_singular_value(J)
    low = sv < 10.0 * ik.MIN_POSE_SINGULAR_VALUE
    assert low.any() and (~low).any()
    np.testing.assert_allclose(sv[low], exact[low], rtol=1e-9, atol=1e-15)
    assert np.all(sv[~low] <= exact[~low] * (1.0 + 1e-12))
    inv = kin.inverse(J[..., :])                          # the same numbers: the kept one
    far = ~low
    np.testing.assert_allclose(np.einsum('nij,jkn->nik', inv[far], J[..., far]),
                               np.broadcast_to(np.eye(6), (far.sum(), 6, 6)), atol=1e-9)
    v = np.random.default_rng(4).normal(size=(6, len(q)))
    np.testing.assert_allclose(kin.apply(kin.inverse(J), v)[:, far],
                               np.linalg.solve(np.transpose(J, (2, 0, 1))[far],
                                               v.T[far][..., None])[..., 0].T, rtol=1e-9,
                               atol=1e-9)
