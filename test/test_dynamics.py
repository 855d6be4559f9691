"""Dynamics and kinematics: RNEA against the paper's Lagrange-Euler form, physics, derivatives.

(a) :mod:`tpp_ros.robot.dynamics` (recursive Newton-Euler) and
:mod:`tpp_ros.reference.lagrange_euler` (Eq. 9-16, traces of transform derivatives) share nothing
but the DH transforms, so agreement to 1e-9 N m on random states checks both.
(b) Physical laws that hold whatever the implementation: symmetric positive definite inertia,
power balance, the skew symmetry of dM/dt - 2C, gravity as the gradient of potential energy,
and textbook arms.
(c) Kinematics: Jacobian, Hessian and J' q' against finite differences, and the PUMA's
forward kinematics derived by hand.
"""

from __future__ import annotations

from dataclasses import replace

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from robots import puma, PUMA_A3_PRINTED_YAML, random_robot, random_robot_dict, random_states
from tpp_ros.reference import lagrange_euler as le
from tpp_ros.robot import dynamics as rnea, reduced_dynamics as reduced
from tpp_ros.robot.chain import chain_frames, cos_sin, end_point_bias, end_point_jacobian, \
    inverse_dynamics3
from tpp_ros.robot.kinematics import (forward_kinematics, frame_transforms, jacobian,
                                      jacobian_dot_qdot, position_hessian)
from tpp_ros.robot.model import load_robot, robot_from_dict
from tpp_ros.robot.reduced_dynamics import reduced_dynamics

TORQUE_TOL = 1e-9     # N m (N for prismatic joints): RNEA vs Lagrange-Euler
STATES = 25           # random states per robot


def _all_prismatic_robot():
    data = random_robot_dict(np.random.default_rng(99), 3, prismatic=False)
    for joint in data['joints']:
        joint['type'] = 'prismatic'
    return robot_from_dict(data)


def _robots():
    """(id, robot) pairs: both PUMA readings and random DH chains of 3-6 joints."""
    cases = [('puma560', puma()), ('puma560_a3_printed', load_robot(PUMA_A3_PRINTED_YAML))]
    for seed in range(10):
        n = 3 + seed % 4
        prismatic = seed % 3 != 2
        rng = np.random.default_rng(1000 + seed)
        cases.append((f'random{seed}_{n}dof_{"P" if prismatic else "R"}',
                      random_robot(rng, n, prismatic=prismatic)))
    cases.append(('random_all_prismatic', _all_prismatic_robot()))
    return cases


ROBOTS = _robots()
ROBOT_IDS = [name for name, _ in ROBOTS]


@pytest.fixture(params=[robot for _, robot in ROBOTS], ids=ROBOT_IDS)
def robot(request):
    """Each test robot in turn."""
    return request.param


@pytest.fixture
def states(robot, request):
    """Random (q, q', q'') for the robot, seeded by the test id for reproducibility."""
    seed = sum(map(ord, request.node.name))
    return random_states(np.random.default_rng(seed), robot, STATES)


DYNAMICS = pytest.mark.parametrize('dyn', [rnea, le], ids=['rnea', 'lagrange_euler'])


# ----------------------------------------------------------------------------------------
# (a) RNEA against Lagrange-Euler
# ----------------------------------------------------------------------------------------

def test_inverse_dynamics_rnea_matches_lagrange_euler(robot, states):
    """Full inverse dynamics (Eq. 16) agree to 1e-9 N m."""
    q, qd, qdd = states
    np.testing.assert_allclose(rnea.inverse_dynamics(robot, q, qd, qdd),
                               le.inverse_dynamics(robot, q, qd, qdd), rtol=0, atol=TORQUE_TOL)


def test_inverse_dynamics_without_gravity_matches(robot, states):
    """With gravity switched off the two formulations still agree."""
    q, qd, qdd = states
    np.testing.assert_allclose(rnea.inverse_dynamics(robot, q, qd, qdd, gravity=False),
                               le.inverse_dynamics(robot, q, qd, qdd, gravity=False),
                               rtol=0, atol=TORQUE_TOL)


def test_mass_matrix_rnea_matches_lagrange_euler(robot, states):
    """M(q) from unit-acceleration RNEA columns equals D_ij + I^a delta_ij."""
    q = states[0]
    np.testing.assert_allclose(rnea.mass_matrix(robot, q), le.mass_matrix(robot, q),
                               rtol=0, atol=TORQUE_TOL)


def test_coriolis_centrifugal_rnea_matches_lagrange_euler(robot, states):
    """RNEA at q'' = 0 without gravity equals sum_jk D_ijk q'_j q'_k."""
    q, qd, _ = states
    np.testing.assert_allclose(rnea.coriolis_centrifugal(robot, q, qd),
                               le.coriolis_centrifugal(robot, q, qd), rtol=0, atol=TORQUE_TOL)


def test_gravity_torque_rnea_matches_lagrange_euler(robot, states):
    """RNEA at rest equals D_i = -sum_p m_p g^T U_pi r_p."""
    q = states[0]
    np.testing.assert_allclose(rnea.gravity_torque(robot, q), le.gravity_torque(robot, q),
                               rtol=0, atol=TORQUE_TOL)


def test_velocity_tensor_gives_coriolis_and_is_symmetric(robot, states):
    """q'^T C_i q' reproduces the Coriolis torques; D_ijk = D_ikj."""
    q, qd, _ = states
    C = le.velocity_tensor(robot, q)
    n = robot.dof
    assert C.shape == (STATES, n, n, n)
    np.testing.assert_allclose(C, np.swapaxes(C, 2, 3), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.einsum('nijk,nj,nk->ni', C, qd, qd),
                               rnea.coriolis_centrifugal(robot, q, qd), rtol=0, atol=TORQUE_TOL)


def test_terms_add_up_to_inverse_dynamics(robot, states):
    """Eq. 16/19: tau = M q'' + q'^T C q' + G, each term computed on its own."""
    q, qd, qdd = states
    for dyn in (rnea, le):
        tau = (np.einsum('nij,nj->ni', dyn.mass_matrix(robot, q), qdd)
               + dyn.coriolis_centrifugal(robot, q, qd) + dyn.gravity_torque(robot, q))
        np.testing.assert_allclose(tau, dyn.inverse_dynamics(robot, q, qd, qdd),
                                   rtol=0, atol=TORQUE_TOL)


def test_reduced_dynamics_single_pass_matches_lagrange_euler(robot, states):
    """Eq. 21 in one pass: m = M q', b = M q'' + q'^T C q', g = G as Lagrange-Euler has them."""
    q, dq, ddq = states
    m, b, g = reduced_dynamics(robot, q, dq, ddq)
    mass = le.mass_matrix(robot, q)                      # I^a included
    np.testing.assert_allclose(m, np.einsum('nij,nj->ni', mass, dq), rtol=0, atol=TORQUE_TOL)
    np.testing.assert_allclose(b, np.einsum('nij,nj->ni', mass, ddq)
                               + le.coriolis_centrifugal(robot, q, dq), rtol=0, atol=TORQUE_TOL)
    np.testing.assert_allclose(g, le.gravity_torque(robot, q), rtol=0, atol=TORQUE_TOL)


def test_reduced_dynamics_in_chunks_equals_one_batch(monkeypatch):
    """Beyond CHUNK nodes the batch is cut into chunks: every node's numbers stay the same."""
    robot = puma()
    q, dq, ddq = random_states(np.random.default_rng(7), robot, 2 * 64 + 5)
    whole = reduced_dynamics(robot, q, dq, ddq)
    monkeypatch.setattr(reduced, 'CHUNK', 64)
    for x, y in zip(reduced_dynamics(robot, q, dq, ddq), whole):
        np.testing.assert_array_equal(x, y)


@DYNAMICS
def test_actuator_inertia_adds_on_the_diagonal(dyn, robot, states):
    """I^a of Eq. 15-16 enters M(q) only on its diagonal."""
    q = states[0]
    bare = replace(robot, actuator_inertia=np.zeros(robot.dof))
    diff = dyn.mass_matrix(robot, q) - dyn.mass_matrix(bare, q)
    np.testing.assert_allclose(diff, np.broadcast_to(np.diag(robot.actuator_inertia), diff.shape),
                               rtol=0, atol=1e-12)


def test_single_configuration_accepts_1d_input(robot, states):
    """A single state of shape (n,) is treated as a batch of one: same shape, same values."""
    q, qd, qdd = (x[0] for x in states)
    for dyn in (rnea, le):
        tau = dyn.inverse_dynamics(robot, q, qd, qdd)
        assert tau.shape == (1, robot.dof)
        np.testing.assert_allclose(tau[0], dyn.inverse_dynamics(robot, *states)[0],
                                   rtol=0, atol=1e-12)
        mass = dyn.mass_matrix(robot, q)
        assert mass.shape == (1, robot.dof, robot.dof)
        np.testing.assert_allclose(mass[0], dyn.mass_matrix(robot, states[0])[0],
                                   rtol=0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 6), prismatic=st.booleans())
def test_rnea_matches_lagrange_euler_on_generated_robots(seed, n, prismatic):
    """Agreement on hypothesis-generated DH robots and states."""
    rng = np.random.default_rng(seed)
    robot = random_robot(rng, n, prismatic=prismatic)
    q, qd, qdd = random_states(rng, robot, 8)
    np.testing.assert_allclose(rnea.inverse_dynamics(robot, q, qd, qdd),
                               le.inverse_dynamics(robot, q, qd, qdd), rtol=0, atol=TORQUE_TOL)


# ----------------------------------------------------------------------------------------
# (b) Physics
# ----------------------------------------------------------------------------------------

def _kinetic_energy(dyn, robot, q, qd):
    return 0.5 * np.einsum('ni,nij,nj->n', qd, dyn.mass_matrix(robot, q), qd)


def _potential_energy(robot, q):
    """P(q) = -sum_i m_i g^T c_i(q), c_i the centre of mass of link i in the base frame."""
    T = frame_transforms(robot, q)[:, 1:]
    com = np.einsum('nkij,kj->nki', T[..., :3, :3], robot.com) + T[..., :3, 3]
    return -np.einsum('k,nki,i->n', robot.mass, com, robot.gravity)


@DYNAMICS
def test_mass_matrix_is_symmetric_positive_definite(dyn, robot, states):
    """M(q) = M(q)^T > 0 at random configurations."""
    M = dyn.mass_matrix(robot, states[0])
    np.testing.assert_allclose(M, np.swapaxes(M, 1, 2), rtol=0, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 0.0


@DYNAMICS
def test_puma_mass_matrix_positive_definite_over_joint_range(dyn):
    """M(q) is positive definite on a grid over the PUMA's joint limits.

    Table 2's inertias are not those of real bodies (see test_model), so this is not implied by
    physics; M depends on q2 and q3 only.
    """
    robot = puma()
    q2, q3 = np.meshgrid(np.linspace(robot.position_min[1], robot.position_max[1], 61),
                         np.linspace(robot.position_min[2], robot.position_max[2], 61))
    q = np.stack([np.zeros(q2.size), q2.ravel(), q3.ravel()], axis=1)
    assert np.linalg.eigvalsh(dyn.mass_matrix(robot, q)).min() > 0.1


@DYNAMICS
def test_power_balance(dyn, robot, states):
    """d/dt (q'^T M q' / 2) = q'^T (tau - G) along q(t) = q + q' t + q'' t^2 / 2."""
    q, qd, qdd = states
    h = 1e-5

    def energy(t):
        return _kinetic_energy(dyn, robot, q + qd * t + 0.5 * qdd * t * t, qd + qdd * t)

    dkdt = (energy(h) - energy(-h)) / (2.0 * h)
    tau = dyn.inverse_dynamics(robot, q, qd, qdd)
    power = np.einsum('ni,ni->n', qd, tau - dyn.gravity_torque(robot, q))
    np.testing.assert_allclose(dkdt, power, rtol=1e-7, atol=1e-7)


def test_mdot_minus_2c_is_skew_symmetric(robot, states):
    """With C_ij = sum_k D_ijk q'_k (Christoffel form), dM/dt - 2C is skew-symmetric."""
    q, qd, _ = states
    h = 1e-6
    Mdot = (rnea.mass_matrix(robot, q + h * qd) - rnea.mass_matrix(robot, q - h * qd)) / (2 * h)
    C = np.einsum('nijk,nk->nij', le.velocity_tensor(robot, q), qd)
    N = Mdot - 2.0 * C
    np.testing.assert_allclose(N, -np.swapaxes(N, 1, 2), rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.einsum('ni,nij,nj->n', qd, N, qd), 0.0, atol=1e-6)


def test_velocity_tensor_is_christoffel_symbols_of_mass_matrix(robot, states):
    """D_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2, dM by central differences."""
    q = states[0][:6]
    n = robot.dof
    h = 1e-6
    dM = np.empty((q.shape[0], n, n, n))     # dM[:, i, j, k] = dM_ij / dq_k
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        dM[..., k] = (rnea.mass_matrix(robot, q + e) - rnea.mass_matrix(robot, q - e)) / (2 * h)
    christoffel = 0.5 * (dM + np.swapaxes(dM, 2, 3) - np.transpose(dM, (0, 3, 1, 2)))
    np.testing.assert_allclose(le.velocity_tensor(robot, q), christoffel, rtol=0, atol=1e-6)


@DYNAMICS
def test_gravity_is_gradient_of_potential_energy(dyn, robot, states):
    """G(q) = dP/dq with P = -sum_i m_i g^T c_i(q) (central differences)."""
    q = states[0]
    h = 1e-6
    grad = np.empty_like(q)
    for i in range(robot.dof):
        e = np.zeros(robot.dof)
        e[i] = h
        grad[:, i] = (_potential_energy(robot, q + e) - _potential_energy(robot, q - e)) / (2 * h)
    np.testing.assert_allclose(dyn.gravity_torque(robot, q), grad, rtol=0, atol=1e-6)


def _planar_arm(lengths, masses, coms, inertias, actuator=0.0, g=9.81):
    """Revolute arm moving in the base x-y plane (alpha = 0), gravity along -y."""
    joints = []
    for i, (length, mass, com) in enumerate(zip(lengths, masses, coms)):
        joints.append({'name': f'j{i}', 'dh': {'a': length, 'alpha': 0.0},
                       'link': {'mass': mass, 'com': list(com),
                                'inertia': np.eye(3).tolist(), 'actuator_inertia': actuator},
                       'limits': {'torque': [-1e3, 1e3]}})
    robot = robot_from_dict({'angle_unit': 'rad', 'gravity': [0.0, -g, 0.0], 'joints': joints})
    # Point masses have zero inertia, which the YAML validation (rightly) refuses for m > 0.
    return replace(robot, inertia=np.array(inertias, dtype=float))


@DYNAMICS
def test_point_mass_pendulum_textbook_torque(dyn):
    """Mass m at distance L: tau = (m L^2 + I^a) q'' + m g L cos q (gravity along -y)."""
    m, L, ia, g = 3.0, 0.7, 0.05, 9.81
    robot = _planar_arm([L], [m], [(0.0, 0.0, 0.0)], np.zeros((1, 3, 3)), actuator=ia, g=g)
    rng = np.random.default_rng(5)
    q, qd, qdd = rng.uniform(-3, 3, size=(3, 40, 1))
    expected = (m * L * L + ia) * qdd + m * g * L * np.cos(q)
    np.testing.assert_allclose(dyn.inverse_dynamics(robot, q, qd, qdd), expected,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(dyn.coriolis_centrifugal(robot, q, qd), 0.0, atol=1e-12)


@DYNAMICS
def test_uniform_rod_pendulum_textbook_torque(dyn):
    """Uniform rod of length L about one end: tau = (m L^2 / 3) q'' + m g (L / 2) cos q."""
    m, L, g = 2.0, 0.9, 9.81
    rod = m * L * L / 12.0 * np.diag([0.0, 1.0, 1.0])   # about its centre, axis along x
    robot = _planar_arm([L], [m], [(-L / 2, 0.0, 0.0)], [rod], g=g)
    rng = np.random.default_rng(6)
    q, qd, qdd = rng.uniform(-3, 3, size=(3, 40, 1))
    expected = m * L * L / 3.0 * qdd + m * g * L / 2.0 * np.cos(q)
    np.testing.assert_allclose(dyn.inverse_dynamics(robot, q, qd, qdd), expected,
                               rtol=0, atol=1e-12)


@DYNAMICS
def test_two_link_planar_arm_textbook_equations(dyn):
    """Point masses at the ends of two links (e.g. Spong, Robot Modeling and Control, 7.4)."""
    m1, m2, l1, l2, g = 1.5, 0.8, 0.6, 0.45, 9.81
    robot = _planar_arm([l1, l2], [m1, m2], [(0, 0, 0), (0, 0, 0)], np.zeros((2, 3, 3)), g=g)
    rng = np.random.default_rng(7)
    q, qd, qdd = rng.uniform(-3, 3, size=(3, 40, 2))
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    m11 = m1 * l1**2 + m2 * (l1**2 + l2**2 + 2 * l1 * l2 * c2)
    m12 = m2 * (l2**2 + l1 * l2 * c2)
    m22 = np.full_like(c2, m2 * l2**2)
    h = m2 * l1 * l2 * s2
    g1 = (m1 + m2) * g * l1 * np.cos(q[:, 0]) + m2 * g * l2 * np.cos(q[:, 0] + q[:, 1])
    g2 = m2 * g * l2 * np.cos(q[:, 0] + q[:, 1])
    tau1 = m11 * qdd[:, 0] + m12 * qdd[:, 1] - h * (2 * qd[:, 0] * qd[:, 1] + qd[:, 1]**2) + g1
    tau2 = m12 * qdd[:, 0] + m22 * qdd[:, 1] + h * qd[:, 0]**2 + g2
    np.testing.assert_allclose(dyn.mass_matrix(robot, q),
                               np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], 1),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(dyn.inverse_dynamics(robot, q, qd, qdd),
                               np.stack([tau1, tau2], -1), rtol=0, atol=1e-12)


@DYNAMICS
def test_vertical_prismatic_joint_lifts_its_weight(dyn):
    """A slider along the vertical base z axis: F = (m + I^a) q'' + m g."""
    m, ia, g = 4.0, 0.3, 9.81
    robot = robot_from_dict({'angle_unit': 'rad', 'gravity': [0.0, 0.0, -g], 'joints': [{
        'name': 'lift', 'type': 'prismatic', 'dh': {'a': 0.2, 'alpha': 0.4, 'theta': 0.3},
        'link': {'mass': m, 'com': [0.1, -0.2, 0.05], 'inertia': (0.1 * np.eye(3)).tolist(),
                 'actuator_inertia': ia},
        'limits': {'torque': [-500.0, 500.0]}}]})
    rng = np.random.default_rng(8)
    q, qd, qdd = rng.uniform(-1, 1, size=(3, 20, 1))
    np.testing.assert_allclose(dyn.inverse_dynamics(robot, q, qd, qdd), (m + ia) * qdd + m * g,
                               rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------------------
# (c) Kinematics
# ----------------------------------------------------------------------------------------

def _numeric_jacobian(robot, q, h=1e-6):
    cols = []
    for j in range(robot.dof):
        e = np.zeros(robot.dof)
        e[j] = h
        dp = forward_kinematics(robot, q + e) - forward_kinematics(robot, q - e)
        cols.append(dp / (2 * h))
    return np.stack(cols, axis=-1)


def test_jacobian_matches_finite_differences(robot, states):
    """J(q) = dp/dq (Eq. 9, 13) by central differences of p(q)."""
    q = states[0]
    np.testing.assert_allclose(jacobian(robot, q), _numeric_jacobian(robot, q),
                               rtol=0, atol=1e-8)


def test_position_hessian_matches_finite_differences_of_jacobian(robot, states):
    """H_kij = dJ_ki/dq_j (Eq. 12) by central differences; H is symmetric."""
    q = states[0]
    h = 1e-6
    H = position_hessian(robot, q)
    for j in range(robot.dof):
        e = np.zeros(robot.dof)
        e[j] = h
        dJ = (jacobian(robot, q + e) - jacobian(robot, q - e)) / (2 * h)   # dJ[:, :, i] = H_ij
        np.testing.assert_allclose(H[:, :, :, j], dJ, rtol=0, atol=1e-7)
    np.testing.assert_allclose(H, np.swapaxes(H, 2, 3), rtol=0, atol=1e-12)


def test_jacobian_dot_qdot_equals_hessian_contraction(robot, states):
    """The velocity recursion J' q' equals q'^T H q' (Eq. 14)."""
    q, qd, _ = states
    H = position_hessian(robot, q)
    np.testing.assert_allclose(jacobian_dot_qdot(robot, q, qd),
                               np.einsum('nkij,ni,nj->nk', H, qd, qd), rtol=0, atol=1e-12)


def test_batched_end_point_jacobian_and_bias_equal_the_hessian_forms(robot, states):
    """The planner's component-first J and J' q' equal Eq. 9 and q'^T H q' (Eq. 14)."""
    q, qd, _ = states
    fr = chain_frames(robot, q)
    np.testing.assert_allclose(np.moveaxis(end_point_jacobian(robot, fr), -1, 0),
                               jacobian(robot, q), rtol=0, atol=1e-12)
    H = position_hessian(robot, q)
    np.testing.assert_allclose(end_point_bias(robot, fr, qd.T).T,
                               np.einsum('nkij,ni,nj->nk', H, qd, qd), rtol=0, atol=1e-12)


def test_cos_sin_by_the_half_angle_tangent_is_within_rounding():
    """chain.cos_sin against np.cos, np.sin: within 2 rounding units of 1, also at +-pi."""
    theta = np.concatenate([np.random.default_rng(3).uniform(-10.0, 10.0, 100000),
                            [0.0, np.pi, -np.pi, 0.5 * np.pi, -0.5 * np.pi, 2 * np.pi, 1e-300]])
    c, s = cos_sin(theta)
    np.testing.assert_allclose(c, np.cos(theta), rtol=0, atol=2.5e-16)
    np.testing.assert_allclose(s, np.sin(theta), rtol=0, atol=2.5e-16)
    assert np.all(c * c + s * s <= 1.0 + 4.5e-16)


def test_the_bias_from_a_jacobian_at_hand_is_the_same(robot, states):
    """end_point_bias(jacobian=J) is its own Jacobian's bias, to the bit."""
    q, qd, _ = states
    fr = chain_frames(robot, q)
    np.testing.assert_array_equal(
        end_point_bias(robot, fr, qd.T, jacobian=end_point_jacobian(robot, fr)),
        end_point_bias(robot, fr, qd.T))


@pytest.mark.parametrize('gravity', [True, False])
def test_the_sampling_inverse_dynamics_agrees_with_lagrange_euler(robot, states, gravity):
    """inverse_dynamics3 (the sampled torques) against Eq. 15-16."""
    q, qd, qdd = states
    np.testing.assert_allclose(inverse_dynamics3(robot, chain_frames(robot, q), qd, qdd,
                                                 gravity=gravity),
                               le.inverse_dynamics(robot, q, qd, qdd, gravity=gravity),
                               rtol=0, atol=TORQUE_TOL)


def test_jacobian_dot_qdot_is_end_point_acceleration(robot, states):
    """d^2 p(q + q' t) / dt^2 at t = 0, by second central differences."""
    q, qd, _ = states
    h = 1e-4
    acc = (forward_kinematics(robot, q + h * qd) - 2.0 * forward_kinematics(robot, q)
           + forward_kinematics(robot, q - h * qd)) / (h * h)
    np.testing.assert_allclose(jacobian_dot_qdot(robot, q, qd), acc, rtol=0, atol=1e-5)


def test_lagrange_euler_transform_derivatives_match_jacobian(robot, states):
    """Eq. 9 applied to the end point: dT_n/dq_j (tool; 1) is column j of the Jacobian."""
    q = states[0]
    td = le.transform_derivatives(robot, q)
    tool = np.append(robot.tool_offset, 1.0)
    cols = np.einsum('njab,b->naj', td.U[:, -1], tool)
    np.testing.assert_allclose(cols[:, :3], jacobian(robot, q), rtol=0, atol=1e-12)
    assert np.allclose(cols[:, 3], 0.0)


def test_puma_forward_kinematics_at_zero_is_hand_derived_wrist_centre():
    """Wrist centre at q = 0 with the DH of config/puma560.yaml, multiplied out by hand.

    A_1 = Rot_x(-90 deg): frame 1 has x1 = x0, y1 = -z0, z1 = y0, origin at 0.
    A_2 = Trans_x(a2): frame 2 = frame 1 moved by a2 along x1 = x0: origin (a2, 0, 0).
    A_3 = Trans_z(d3) Trans_x(a3) Rot_x(+90 deg): d3 along z2 = z1 = y0, then a3 along
    x2 = x0, then Rot_x(-90) Rot_x(90) = I so frame 3 is parallel to the base: origin
    (a2 + a3, d3, 0), z3 = z0. The tool offset d4 along z3 gives the wrist centre
    p = (a2 + a3, d3, d4) = (0.432 - 0.02, 0.149, 0.433).
    """
    robot = puma()
    a2, a3, d3, d4 = 0.432, -0.02, 0.149, 0.433
    np.testing.assert_allclose(forward_kinematics(robot, np.zeros(3))[0], [a2 + a3, d3, d4],
                               rtol=0, atol=1e-12)
    T = frame_transforms(robot, np.zeros(3))[0]
    np.testing.assert_allclose(T[3, :3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(T[2, :3, 3], [a2, 0.0, 0.0], atol=1e-12)


def test_puma_forward_kinematics_hand_derived_other_configurations():
    """Joints 1 and 2 turn the q = 0 wrist centre w = (a2 + a3, d3, d4) rigidly.

    Joint 1's axis is z0 and joint 2's is z1 = y0, both through the base origin. q1 = 90 deg
    is Rot_z(90): w -> (-d3, a2 + a3, d4). q2 = -90 deg is Rot_y(-90) (x -> z0, z -> -x0):
    w -> (-d4, d3, a2 + a3), the upper arm pointing up and the forearm along -x0.
    """
    a2, a3, d3, d4 = 0.432, -0.02, 0.149, 0.433
    robot = puma()
    p = forward_kinematics(robot, np.array([[np.pi / 2, 0, 0], [0, -np.pi / 2, 0]]))
    np.testing.assert_allclose(p[0], [-d3, a2 + a3, d4], atol=1e-12)
    np.testing.assert_allclose(p[1], [-d4, d3, a2 + a3], atol=1e-12)


def test_puma_printed_a3_moves_the_wrist_centre_by_the_difference():
    """With the printed a3 = -0.2 m the wrist centre at q = 0 is (a2 + a3, d3, d4)."""
    robot = load_robot(PUMA_A3_PRINTED_YAML)
    np.testing.assert_allclose(forward_kinematics(robot, np.zeros(3))[0],
                               [0.432 - 0.2, 0.149, 0.433], rtol=0, atol=1e-12)
