"""The URDF reader and the generic serial-chain dynamics, against Pinocchio and today's DH code.

Pinocchio (PyPI ``pin``, a test-only dependency) is the reference: forward kinematics of the
tip frame, its geometric Jacobian and classical acceleration (J_dot q_dot) in LOCAL_WORLD_ALIGNED
coordinates, and RNEA torques, on random states of every shipped URDF and of a test robot
with fixed links in odd places, a continuous joint (nq = 2 in Pinocchio), a prismatic joint and
a slanted axis.
"""

import math
import os
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tpp_ros.errors import TppError
from tpp_ros.robot.chain import chain_frames, end_point_bias, point_jacobians
from tpp_ros.robot.dynamics import inverse_dynamics
from tpp_ros.robot.model import load_robot, robot_from_dict
from tpp_ros.robot.reduced_dynamics import reduced_dynamics
from tpp_ros.robot.serial_chain import chain_from_robot_model
from tpp_ros.robot.serial_dynamics import (friction_torque, serial_frames,
                                           serial_inverse_dynamics, serial_mass_matrix,
                                           serial_reduced_dynamics, tool_bias, tool_jacobian,
                                           tool_pose)
from tpp_ros.robot.urdf import load_urdf, MAX_URDF_BYTES

pin = pytest.importorskip('pinocchio', reason='Pinocchio (pip package pin) is the reference')

CONFIG = Path(__file__).resolve().parents[1] / 'config'
TAU_TOL = 1e-9      # N m
POS_TOL = 1e-12     # m (and the dimensionless rotation and Jacobian entries)
ACC_TOL = 1e-12     # m/s^2, rad/s^2 (J_dot q_dot, accelerations of order 10)


# -- a test robot ------------------------------------------------------------------------------

def _inertia_xml(rng, mass):
    """Return an <inertial> with a valid tensor (a box's, turned) at an odd origin."""
    sides = rng.uniform(0.05, 0.4, 3)
    moments = mass / 12.0 * np.array([sides[1] ** 2 + sides[2] ** 2,
                                      sides[0] ** 2 + sides[2] ** 2,
                                      sides[0] ** 2 + sides[1] ** 2])
    rpy = rng.uniform(-math.pi, math.pi, 3)
    R = _rpy(rpy)
    tensor = R @ np.diag(moments) @ R.T
    xyz = rng.uniform(-0.2, 0.2, 3)
    t = tensor.tolist()
    return (f'<inertial><origin xyz="{_v(xyz)}" rpy="{_v(rng.uniform(-3, 3, 3))}"/>'
            f'<mass value="{mass!r}"/><inertia ixx="{t[0][0]!r}" ixy="{t[0][1]!r}" '
            f'ixz="{t[0][2]!r}" iyy="{t[1][1]!r}" iyz="{t[1][2]!r}" izz="{t[2][2]!r}"/>'
            '</inertial>')


def _rpy(rpy):
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _v(values):
    return ' '.join(repr(float(x)) for x in values)


def _origin(rng):
    return f'<origin xyz="{_v(rng.uniform(-0.3, 0.3, 3))}" rpy="{_v(rng.uniform(-3, 3, 3))}"/>'


def robot_xml(extra='', seed=7):
    """Return the URDF text of a 4-joint test robot with fixed links in odd places.

    world -> plate (fixed) -> j1 revolute -> l1 (+ bracket and camera, fixed) -> j2 continuous
    about a slanted axis -> l2 -> j3 prismatic -> l3 -> j4 revolute about -x -> l4 -> tool
    (fixed, with mass). ``extra`` is inserted before ``</robot>``.
    """
    rng = np.random.default_rng(seed)
    lim = '<limit lower="-2.5" upper="2.5" effort="50" velocity="3"/>'
    return f'''<?xml version="1.0"?>
<robot name="testbot">
  <link name="world"/>
  <joint name="world-plate" type="fixed"><parent link="world"/><child link="plate"/>
    {_origin(rng)}</joint>
  <link name="plate">{_inertia_xml(rng, 3.0)}</link>
  <joint name="j1" type="revolute"><parent link="plate"/><child link="l1"/>{_origin(rng)}
    <axis xyz="0 0 1"/>{lim}<dynamics damping="0.5" friction="1.25"/></joint>
  <link name="l1">{_inertia_xml(rng, 4.0)}</link>
  <joint name="l1-bracket" type="fixed"><parent link="l1"/><child link="bracket"/>
    {_origin(rng)}</joint>
  <link name="bracket">{_inertia_xml(rng, 1.5)}</link>
  <joint name="l1-camera" type="fixed"><parent link="l1"/><child link="camera"/>
    {_origin(rng)}</joint>
  <link name="camera">{_inertia_xml(rng, 0.4)}</link>
  <joint name="j2" type="continuous"><parent link="bracket"/><child link="l2"/>{_origin(rng)}
    <axis xyz="0.6 0 0.8"/><limit effort="30" velocity="4"/></joint>
  <link name="l2">{_inertia_xml(rng, 2.5)}</link>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/>{_origin(rng)}
    <axis xyz="0 1 0"/><limit lower="-0.4" upper="0.4" effort="200" velocity="0.5"/>
    <dynamics damping="20" friction="5"/></joint>
  <link name="l3">{_inertia_xml(rng, 1.2)}</link>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/>{_origin(rng)}
    <axis xyz="-1 0 0"/>{lim}</joint>
  <link name="l4">{_inertia_xml(rng, 0.8)}</link>
  <joint name="l4-tool" type="fixed"><parent link="l4"/><child link="tool"/>{_origin(rng)}
  </joint>
  <link name="tool">{_inertia_xml(rng, 0.6)}</link>
  {extra}
</robot>
'''


def _pin_model(xml):
    model = pin.buildModelFromXML(xml)
    return model, model.createData()


def _pin_q(model, chain, q):
    """Pinocchio configuration of our q (continuous joints are (cos, sin))."""
    out = np.zeros(model.nq)
    for jid in range(1, model.njoints):
        k = chain.joint_names.index(model.names[jid])
        iq = model.joints[jid].idx_q
        if model.joints[jid].nq == 2:
            out[iq:iq + 2] = (math.cos(q[k]), math.sin(q[k]))
        else:
            out[iq] = q[k]
    return out


def _pin_v(model, chain, v):
    out = np.zeros(model.nv)
    for jid in range(1, model.njoints):
        out[model.joints[jid].idx_v] = v[chain.joint_names.index(model.names[jid])]
    return out


def _states(chain, N=25, seed=3):
    rng = np.random.default_rng(seed)
    n = chain.dof
    q = rng.uniform(-2.0, 2.0, (N, n))
    q[:, ~chain.revolute] = rng.uniform(-0.4, 0.4, (N, int((~chain.revolute).sum())))
    return q, rng.uniform(-2.0, 2.0, (N, n)), rng.uniform(-5.0, 5.0, (N, n))


def _compare_with_pinocchio(chain, xml):
    """Return the largest differences (tool position, rotation, Jacobian, bias, torque)."""
    model, data = _pin_model(xml)
    assert model.nv == chain.dof
    fid = model.getFrameId(chain.tip_link)
    q, qd, qdd = _states(chain)
    fr = serial_frames(chain, q)
    J = tool_jacobian(chain, fr)
    bias = tool_bias(chain, fr, qd.T)
    tau = serial_inverse_dynamics(chain, q, qd, qdd)
    err = np.zeros(5)
    for i in range(q.shape[0]):
        pq, pv, pa = _pin_q(model, chain, q[i]), _pin_v(model, chain, qd[i]), \
            _pin_v(model, chain, qdd[i])
        order = [model.names[jid] for jid in range(1, model.njoints)]
        perm = [chain.joint_names.index(name) for name in order]
        pin.forwardKinematics(model, data, pq, pv, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        err[0] = max(err[0], abs(data.oMf[fid].translation - fr.tool_p[:, i]).max())
        err[1] = max(err[1], abs(data.oMf[fid].rotation - fr.tool_R[:, :, i]).max())
        err[3] = max(err[3], abs(np.r_[acc.linear, acc.angular] - bias[:, i]).max())
        pin.computeJointJacobians(model, data, pq)
        pin.updateFramePlacements(model, data)
        Jp = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        err[2] = max(err[2], abs(Jp - J[:, perm, i]).max())
        tp = pin.rnea(model, data, pq, pv, pa)
        err[4] = max(err[4], abs(tp - tau[i, perm]).max())
    return err


def _assert_agrees(err):
    assert err[0] < POS_TOL and err[1] < POS_TOL and err[2] < POS_TOL, err
    assert err[3] < ACC_TOL, err
    assert err[4] < TAU_TOL, err


# -- against Pinocchio -------------------------------------------------------------------------

@pytest.mark.parametrize('name, options', [('ur5e.urdf', {}),
                                           ('puma560.urdf', {'physical_inertia': False})])
def test_shipped_urdf_matches_pinocchio(name, options):
    path = CONFIG / name
    chain = load_urdf(path, **options)
    assert chain.dof == 6
    _assert_agrees(_compare_with_pinocchio(chain, path.read_text()))


def test_test_robot_matches_pinocchio_with_fixed_links_merged():
    xml = robot_xml()
    chain = load_urdf(xml)
    assert chain.joint_names == ('j1', 'j2', 'j3', 'j4')
    assert chain.tip_link == 'tool' and chain.base_link == 'world'
    assert list(chain.revolute) == [True, True, False, True]
    assert list(chain.continuous) == [False, True, False, False]
    np.testing.assert_allclose(chain.mass, [4.0 + 1.5 + 0.4, 2.5, 1.2, 0.8 + 0.6], rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(chain.axis, axis=1), 1.0, rtol=1e-15)
    _assert_agrees(_compare_with_pinocchio(chain, xml))


def test_limits_and_friction_as_pinocchio_reads_them():
    xml = robot_xml()
    chain = load_urdf(xml)
    model, _ = _pin_model(xml)
    for jid in range(1, model.njoints):
        k = chain.joint_names.index(model.names[jid])
        iv = model.joints[jid].idx_v
        assert chain.torque_max[k] == model.effortLimit[iv] == -chain.torque_min[k]
        assert chain.velocity_max[k] == model.velocityLimit[iv]
        assert chain.damping[k] == model.damping[iv]
        assert chain.friction[k] == model.friction[iv]
        if not chain.continuous[k]:
            iq = model.joints[jid].idx_q
            assert (chain.position_min[k], chain.position_max[k]) == \
                (model.lowerPositionLimit[iq], model.upperPositionLimit[iq])
    assert chain.position_min[1] == -np.inf and chain.position_max[1] == np.inf
    qd = np.array([[0.5, -1.0, 0.2, 0.0]])
    np.testing.assert_allclose(friction_torque(chain, qd),
                               [[0.5 * 0.5 + 1.25, 0.0, 20 * 0.2 + 5.0, 0.0]], rtol=1e-15)


def _without(xml, links=(), joints=()):
    """Return the URDF text without the named links and joints (a pruned robot)."""
    root = ET.fromstring(xml)
    for element in list(root):
        if (element.tag == 'link' and element.get('name') in links) or \
                (element.tag == 'joint' and element.get('name') in joints):
            root.remove(element)
    return ET.tostring(root, encoding='unicode')


def test_sub_chain_between_base_link_and_tip_link():
    xml = robot_xml()
    chain = load_urdf(xml, base_link='l1', tip_link='l3')
    assert chain.joint_names == ('j2', 'j3') and chain.tip_link == 'l3'
    # The same robot for Pinocchio: l1 is its root (fixed to the world), j4 and below removed.
    pruned = _without(xml, links=('world', 'plate', 'l4', 'tool'),
                      joints=('world-plate', 'j1', 'j4', 'l4-tool'))
    _assert_agrees(_compare_with_pinocchio(chain, pruned))


def test_puma_urdf_first_three_joints_are_the_yaml_model():
    robot = load_robot(CONFIG / 'puma560.yaml')
    chain = load_urdf(CONFIG / 'puma560.urdf', tip_link='link_3', physical_inertia=False)
    assert chain.joint_names == robot.joint_names
    np.testing.assert_array_equal(chain.torque_max, robot.torque_max)
    np.testing.assert_array_equal(chain.torque_min, robot.torque_min)
    np.testing.assert_allclose(chain.position_min, robot.position_min, rtol=1e-15)
    np.testing.assert_allclose(chain.position_max, robot.position_max, rtol=1e-15)
    q, qd, qdd = _states(chain)
    np.testing.assert_allclose(serial_inverse_dynamics(chain, q, qd, qdd),
                               inverse_dynamics(robot, q, qd, qdd), rtol=0, atol=TAU_TOL)
    # The full arm's wrist centre (the flange: d6 = 0) is the yaml's end point.
    full = load_urdf(CONFIG / 'puma560.urdf', physical_inertia=False)
    q6 = np.hstack((q, _states(full)[0][:, 3:]))
    np.testing.assert_allclose(tool_pose(full, q6)[0], chain_frames(robot, q).p.T,
                               rtol=0, atol=POS_TOL)


def test_ur5e_urdf_is_urs_published_dh_table():
    """wrist_3_link is DH frame 6 of UR's table, base_link_inertia (pi about z) its base."""
    chain = load_urdf(CONFIG / 'ur5e.urdf', tip_link='wrist_3_link')
    joints = []
    dh = [(0.0, 90.0, 0.1625), (-0.425, 0.0, 0.0), (-0.3922, 0.0, 0.0), (0.0, 90.0, 0.1333),
          (0.0, -90.0, 0.0997), (0.0, 0.0, 0.0996)]
    for i, (a, alpha, d) in enumerate(dh):
        joints.append({'name': f'j{i}', 'dh': {'a': a, 'alpha': alpha, 'd': d},
                       'link': {'mass': 1.0, 'com': [0, 0, 0], 'inertia': np.eye(3).tolist()},
                       'limits': {'torque': [-1.0, 1.0]}})
    robot = robot_from_dict({'name': 'ur5e_dh', 'joints': joints})
    q = _states(chain)[0]
    fr = chain_frames(robot, q)
    turn = np.diag([-1.0, -1.0, 1.0])                        # Rot_z(pi)
    p, R = tool_pose(chain, q)
    np.testing.assert_allclose(p, fr.p.T @ turn.T, rtol=0, atol=POS_TOL)
    np.testing.assert_allclose(R, turn @ np.transpose(fr.R[:, :, 6], (2, 0, 1)),
                               rtol=0, atol=POS_TOL)


# -- today's DH code through the generic chain -------------------------------------------------

def _dh_models():
    puma = load_robot(CONFIG / 'puma560.yaml')
    joints = [
        {'name': 'a', 'dh': {'a': 0.1, 'alpha': 30.0, 'd': 0.2, 'theta': 15.0},
         'link': {'mass': 2.0, 'com': [0.1, -0.05, 0.02], 'radii_of_gyration': [0.1, 0.12, 0.08],
                  'actuator_inertia': 0.3}, 'limits': {'torque': [-10, 12]}},
        {'name': 'b', 'type': 'prismatic',
         'dh': {'a': -0.2, 'alpha': -60.0, 'd': 0.1, 'theta': 40.0},
         'link': {'mass': 1.5, 'com': [0.0, 0.1, -0.1], 'radii_of_gyration': [0.05, 0.05, 0.1],
                  'actuator_inertia': 0.1}, 'limits': {'torque': [-100, 100]}},
        {'name': 'c', 'dh': {'a': 0.3, 'alpha': 90.0, 'd': -0.1, 'theta': -20.0},
         'link': {'mass': 0.7, 'com': [0.05, 0.0, 0.1], 'radii_of_gyration': [0.1, 0.1, 0.05]},
         'limits': {'torque': [-5, 5]}}]
    other = robot_from_dict({'name': 'rpr', 'joints': joints, 'tool_offset': [0.05, 0.02, 0.1],
                             'gravity': [1.0, -2.0, -9.0]})
    return [puma, other]


@pytest.mark.parametrize('robot', _dh_models(), ids=['puma560_yaml', 'rpr_prismatic'])
def test_dh_model_through_generic_chain_is_todays_chain(robot):
    chain = chain_from_robot_model(robot)
    for name in ('torque_min', 'torque_max', 'position_min', 'position_max', 'velocity_max',
                 'acceleration_max', 'mass'):
        np.testing.assert_array_equal(getattr(chain, name), getattr(robot, name))
    q, qd, qdd = _states(chain, N=40)
    fr = chain_frames(robot, q)
    sf = serial_frames(chain, q)
    np.testing.assert_allclose(sf.tool_p, fr.p, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sf.tool_R, fr.R[:, :, -1], rtol=0, atol=1e-12)
    Jv, Jw = point_jacobians(robot, fr, fr.p[:, None], np.ones((1, robot.dof)))
    J = tool_jacobian(chain, sf)
    np.testing.assert_allclose(J[:3], Jv[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(J[3:], Jw[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tool_bias(chain, sf, qd.T)[:3], end_point_bias(robot, fr, qd.T),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(serial_inverse_dynamics(chain, q, qd, qdd),
                               inverse_dynamics(robot, q, qd, qdd), rtol=0, atol=1e-12)
    g = np.random.default_rng(5).normal(size=(q.shape[0], 3))
    np.testing.assert_allclose(serial_inverse_dynamics(chain, q, qd, qdd, gravity=g),
                               inverse_dynamics(robot, q, qd, qdd, gravity=g), rtol=0, atol=1e-12)
    for ours, theirs in zip(serial_reduced_dynamics(chain, q, qd, qdd, fr=sf),
                            reduced_dynamics(robot, q, qd, qdd)):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)


def test_reduced_dynamics_rebuild_the_torque_and_mass_matrix_is_symmetric():
    chain = load_urdf(robot_xml())
    q, dq, ddq = _states(chain)
    sdot, sddot = 1.7, -0.6
    m, b, g = serial_reduced_dynamics(chain, q, dq, ddq)
    tau = serial_inverse_dynamics(chain, q, dq * sdot, dq * sddot + ddq * sdot ** 2)
    np.testing.assert_allclose(m * sddot + b * sdot ** 2 + g, tau, rtol=0, atol=TAU_TOL)
    M = serial_mass_matrix(chain, q)
    np.testing.assert_allclose(M, np.transpose(M, (0, 2, 1)), rtol=0, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 0.0
    model, data = _pin_model(robot_xml())
    perm = [chain.joint_names.index(model.names[j]) for j in range(1, model.njoints)]
    Mp = pin.crba(model, data, _pin_q(model, chain, q[0]))
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    np.testing.assert_allclose(M[0][np.ix_(perm, perm)], Mp, rtol=0, atol=TAU_TOL)


@pytest.mark.parametrize('name', ['ur5e.urdf', 'puma560.urdf', 'test robot'])
def test_reduced_dynamics_are_pinocchios_rnea_of_three_motion_sets(name):
    """Reduced dynamics m = M q', b = M q'' + q'^T C q', g (Eq. 21) are Pinocchio's RNEA.

    The all-revolute arms take the one-pass recursion, the test robot (a prismatic joint) the
    general passes.
    """
    xml = robot_xml() if name == 'test robot' else (CONFIG / name).read_text()
    chain = load_urdf(xml, physical_inertia=name != 'puma560.urdf')
    q, dq, ddq = _states(chain, N=12, seed=11)
    m, b, g = serial_reduced_dynamics(chain, q, dq, ddq)
    model, data = _pin_model(xml)
    perm = [chain.joint_names.index(model.names[j]) for j in range(1, model.njoints)]
    rest = np.zeros(model.nv)
    for i in range(len(q)):
        pq = _pin_q(model, chain, q[i])
        gi = pin.rnea(model, data, pq, rest, rest)
        mi = pin.rnea(model, data, pq, rest, _pin_v(model, chain, dq[i])) - gi
        bi = pin.rnea(model, data, pq, _pin_v(model, chain, dq[i]),
                      _pin_v(model, chain, ddq[i])) - gi
        for ours, theirs in ((m, mi), (b, bi), (g, gi)):
            assert np.abs(ours[i, perm] - theirs).max() < TAU_TOL


# -- refusals ----------------------------------------------------------------------------------

def _refused(source, *names, **options):
    with pytest.raises(TppError) as info:
        load_urdf(source, **options)
    assert info.value.kind == 'robot_model'
    for name in names:
        assert name in str(info.value), str(info.value)
    return info.value


def _edit(old, new, seed=7):
    xml = robot_xml(seed=seed)
    assert old in xml
    return xml.replace(old, new, 1)


def test_refuses_a_mimic_joint_on_the_chain():
    xml = _edit('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><mimic joint="j1"/>')
    assert _refused(xml, "'j3'", 'mimic').joint == 'j3'


def test_refuses_a_moving_branch_off_the_chain():
    branch = ('<joint name="arm2" type="revolute"><parent link="l2"/><child link="x"/>'
              '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint><link name="x"/>')
    err = _refused(robot_xml(extra=branch), "'arm2'", 'branches off', tip_link='tool')
    assert err.joint == 'arm2'


def test_refuses_a_closed_chain():
    loop = ('<joint name="loop" type="revolute"><parent link="l1"/><child link="l3"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')
    _refused(robot_xml(extra=loop), "'l3'", "'j3'", "'loop'", 'two parents')


def test_refuses_a_floating_joint():
    xml = _edit('<joint name="j1" type="revolute">', '<joint name="j1" type="floating">')
    assert _refused(xml, "'j1'", 'floating').joint == 'j1'


def test_refuses_a_fifo_without_blocking(tmp_path):
    fifo = tmp_path / 'robot.urdf'
    os.mkfifo(fifo)
    _refused(fifo, 'not a regular file')
    _refused(tmp_path, 'not a regular file')
    _refused('/dev/zero', 'not a regular file')


def test_refuses_an_oversized_file_and_string(tmp_path):
    xml = robot_xml()
    big = xml.replace('<robot name="testbot">',
                      '<robot name="testbot"><!--' + 'x' * MAX_URDF_BYTES + '-->')
    path = tmp_path / 'big.urdf'
    path.write_text(big)
    _refused(path, 'too large')
    _refused(big, 'too large')


@pytest.mark.parametrize('prolog', [
    '<!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>',
    '<!doctype robot SYSTEM "file:///etc/passwd">'])
def test_refuses_doctype_and_entities(prolog):
    xml = robot_xml().replace('<robot name', prolog + '\n<robot name', 1)
    _refused(xml, 'DOCTYPE')


@pytest.mark.parametrize('bad', ['nan', 'inf', '1e300', '1_0', '0x10', '-'])
def test_refuses_numbers_that_are_not_finite_plain_and_bounded(bad):
    xml = _edit('<axis xyz="0 1 0"/>', f'<axis xyz="0 {bad} 0"/>')
    err = _refused(xml, "'j3'", 'axis', repr(bad))
    assert err.joint == 'j3'


def test_refuses_a_negative_mass():
    xml = _edit('<mass value="2.5"/>', '<mass value="-2.5"/>')
    _refused(xml, "link 'l2'", 'mass', 'negative')


def test_refuses_inertia_that_no_body_has():
    not_psd = ('<link name="l9"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" '
               'iyy="1" iyz="0" izz="-0.1"/></inertial></link>')
    _refused(robot_xml(extra=not_psd), "link 'l9'", 'positive semidefinite')
    triangle = not_psd.replace('izz="-0.1"', 'izz="2.5"')
    _refused(robot_xml(extra=triangle), "link 'l9'", 'triangle inequality')
    # The paper's radii of gyration give such tensors: refused unless asked for.
    _refused(CONFIG / 'puma560.urdf', "link 'link_1'", 'triangle inequality')
    assert load_urdf(CONFIG / 'puma560.urdf', physical_inertia=False).dof == 6


def test_refuses_a_zero_axis():
    xml = _edit('<axis xyz="0.6 0 0.8"/>', '<axis xyz="0 0 0"/>')
    assert _refused(xml, "'j2'", 'zero').joint == 'j2'


def test_several_leaves_need_a_tip_link():
    gripper = ('<joint name="l4-gripper" type="fixed"><parent link="l4"/><child link="gripper"/>'
               '</joint><link name="gripper"/>')
    xml = robot_xml(extra=gripper)
    _refused(xml, "'gripper'", "'tool'", 'tip_link')
    chain = load_urdf(xml, tip_link='gripper')
    assert chain.tip_link == 'gripper' and chain.dof == 4
    np.testing.assert_array_equal(chain.tool, np.eye(4))
    # The camera, fixed to l1 which carries the rest of the arm, is no candidate tip.
    assert load_urdf(robot_xml()).tip_link == 'tool'


def test_refuses_missing_parts_naming_them():
    xml = _edit('<limit lower="-0.4" upper="0.4" effort="200" velocity="0.5"/>',
                '<limit lower="-0.4" upper="0.4" velocity="0.5"/>')
    _refused(xml, "'j3'", 'effort')
    _refused(robot_xml(), "'nowhere'", tip_link='nowhere')
    _refused(robot_xml(), "'l2'", "'l3'", base_link='l3', tip_link='l2')
    _refused('<robot name="x"><link name="a"/>', 'not well-formed')


def test_axis_is_normalised():
    chain = load_urdf(_edit('<axis xyz="0.6 0 0.8"/>', '<axis xyz="3 0 4"/>'))
    np.testing.assert_allclose(chain.axis[1], [0.6, 0.0, 0.8], rtol=0, atol=1e-15)
    q, qd, qdd = _states(chain)
    np.testing.assert_allclose(serial_inverse_dynamics(chain, q, qd, qdd),
                               serial_inverse_dynamics(load_urdf(robot_xml()), q, qd, qdd),
                               rtol=0, atol=TAU_TOL)
