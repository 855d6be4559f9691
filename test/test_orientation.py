"""Orientation along task paths (tpp_ros.orientation, tpp_ros.task_path).

Everything is checked against something computed another way: SLERP against scipy's Slerp, the
angular velocity omega_s and its derivative against central finite differences of R(s) (scipy's
rotation vectors), the arc length of a pure reorientation against scipy's adaptive quadrature,
the series near the identity against the closed forms just past the switch.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial.transform import Rotation, Slerp

from tpp_ros import paper
from tpp_ros.errors import TppError
from tpp_ros.orientation import (_exp_factor, _EXP_SWITCH, _log_factor, _LOG_SWITCH,
                                 curve_rates, normalize_quaternions, OrientationCurve)
from tpp_ros.path import path_from_points
from tpp_ros.task_path import (CORNER_CHORD, parse_poses, pose_path_from_poses,
                               ROTATION_LENGTH_SCALE)

P = paper.CONTROL_POINTS


def _quats(count, seed, spread=None):
    """Return ``count`` random unit quaternions; with ``spread`` (rad) near one orientation."""
    if spread is None:
        return Rotation.random(count, random_state=seed).as_quat()
    rng = np.random.default_rng(seed)
    base = Rotation.random(random_state=seed)
    return (base * Rotation.from_rotvec(rng.uniform(-spread, spread, (count, 3)))).as_quat()


def _composite_points(seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.6, 0.6, size=(7, 3))


def _same_rotation(qa, qb, tol):
    """Assert that unit quaternions (N, 4) give the same rotations (either sign)."""
    dot = np.abs(np.einsum('ni,ni->n', qa, qb))
    assert np.all(dot > 1.0 - tol), (1.0 - dot).max()


def _fd_check(path, s, h=1e-5, tol=1e-6):
    """omega_s and d omega_s/ds against central differences of R(s) and of omega_s.

    ``rotvec(R(s + h) R(s - h)^T) / 2h`` is the base-frame angular velocity with an error of
    order h^2.
    """
    ev, ahead, behind = path.evaluate(s), path.evaluate(s + h), path.evaluate(s - h)
    omega_fd = (Rotation.from_quat(ahead.q) * Rotation.from_quat(behind.q).inv()).as_rotvec()
    omega_fd /= 2.0 * h
    omega = ev.x_s[:, 3:]
    scale = max(np.abs(omega).max(), 1e-300)
    assert np.abs(omega_fd - omega).max() <= tol * scale
    rate_fd = (ahead.x_s - behind.x_s) / (2.0 * h)
    scale = max(np.abs(ev.x_ss[:, 3:]).max(), np.abs(omega).max() ** 2)
    assert np.abs(rate_fd[:, 3:] - ev.x_ss[:, 3:]).max() <= tol * scale
    p_fd = (ahead.p - behind.p) / (2.0 * h)
    assert np.abs(p_fd - ev.x_s[:, :3]).max() <= tol
    return ev


def _interior(path, count=201, margin=1e-4):
    """Positions s strictly inside each piece (finite differences must not cross a junction)."""
    out, start = [], 0.0
    for length in path.piece_lengths:
        out.append(start + np.linspace(margin, length - margin, count))
        start += length
    return np.concatenate(out)


# -- two poses: SLERP ---------------------------------------------------------------------------

def test_slerp_endpoints_and_constant_angular_velocity():
    q = _quats(2, 0)
    path = pose_path_from_poses(np.hstack([P[[0, 3]], q]))
    line = path_from_points(P[[0, 3]])
    assert path.length == pytest.approx(line.length, rel=1e-15)
    s = np.linspace(0.0, path.length, 101)
    ev = path.evaluate(s)
    _same_rotation(ev.q[[0, -1]], q, 1e-15)
    # Against scipy's Slerp at u = s / L.
    ref = Slerp([0.0, 1.0], Rotation.from_quat(q))(s / path.length)
    _same_rotation(ev.q, ref.as_quat(), 1e-14)
    # omega_s = rotvec(R1 R0^T) / L everywhere (base frame), and its derivative is 0.
    omega = (Rotation.from_quat(q[1]) * Rotation.from_quat(q[0]).inv()).as_rotvec()
    np.testing.assert_allclose(ev.x_s[:, 3:], np.tile(omega / path.length, (len(s), 1)),
                               rtol=0, atol=1e-13)
    np.testing.assert_allclose(ev.x_ss[:, 3:], 0.0, atol=1e-13)
    np.testing.assert_allclose(ev.x_s[:, :3], line.evaluate(s)[1], atol=1e-15)
    _fd_check(path, s[1:-1])


def test_rotation_matrices_match_scipy():
    q = _quats(50, 1)
    ev = pose_path_from_poses(np.hstack([P[[0, 3]], q[:2]])).evaluate(np.array([0.0]))
    np.testing.assert_allclose(ev.rotation[0], Rotation.from_quat(q[0]).as_matrix(),
                               atol=1e-15)


# -- four poses: spherical Bezier --------------------------------------------------------------

def test_spherical_bezier_reduces_to_slerp_on_a_geodesic():
    q03 = _quats(2, 2)
    slerp = Slerp([0.0, 1.0], Rotation.from_quat(q03))
    q = np.vstack([q03[0], slerp([1.0 / 3.0, 2.0 / 3.0]).as_quat(), q03[1]])
    # Equally spaced collinear control points: s is proportional to u, so R(s) = SLERP(s / L).
    points = P[0] + np.linspace(0.0, 1.0, 4)[:, None] * (P[3] - P[0])
    path = pose_path_from_poses(np.hstack([points, q]))
    s = np.linspace(0.0, path.length, 201)
    ev = path.evaluate(s)
    _same_rotation(ev.q, slerp(s / path.length).as_quat(), 1e-14)
    omega = (Rotation.from_quat(q03[1]) * Rotation.from_quat(q03[0]).inv()).as_rotvec()
    np.testing.assert_allclose(ev.x_s[:, 3:], np.tile(omega / path.length, (len(s), 1)),
                               atol=1e-12)
    np.testing.assert_allclose(ev.x_ss[:, 3:], 0.0, atol=1e-11)


@pytest.mark.parametrize('seed', range(4))
def test_spherical_bezier_endpoints_exact(seed):
    q = normalize_quaternions(_quats(4, seed))
    path = pose_path_from_poses(np.hstack([P, q]))
    ev = path.evaluate(np.array([0.0, path.length]))
    np.testing.assert_array_equal(ev.q[0], q[0])
    np.testing.assert_allclose(ev.q[1], q[3], rtol=0, atol=1e-15)


@pytest.mark.parametrize('seed', range(4))
def test_bezier_angular_velocity_and_acceleration_vs_finite_differences(seed):
    path = pose_path_from_poses(np.hstack([P, _quats(4, seed)]))
    _fd_check(path, _interior(path))


def _assert_parts_agree(curve, samples, parts):
    """Assert that the rates at u in ``parts`` batches are those of one batch, to rounding."""
    u = np.linspace(0.0, 1.0, samples)
    whole = curve.evaluate(u)
    for part in np.array_split(np.arange(len(u)), parts):
        for big, small in zip(whole, curve.evaluate(u[part])):
            # the same to rounding: a few units in the last place of the largest value
            np.testing.assert_allclose(big[part], small, rtol=0,
                                       atol=1e-13 * np.abs(big).max())


@pytest.mark.parametrize('seed', range(3))
def test_many_samples_and_few_give_the_same_rates(seed):
    """Quaternion products take two forms by batch size (orientation._LEFT_MAX): they agree."""
    _assert_parts_agree(OrientationCurve(normalize_quaternions(_quats(4, seed))), 3001, 100)


def test_rates_of_very_many_samples_by_components():
    """Beyond orientation._LEFT_MAX numbers also the final rates go component by component."""
    _assert_parts_agree(OrientationCurve(normalize_quaternions(_quats(4, 7))), 9001, 10)


@pytest.mark.parametrize('seed, spread', [(0, None), (1, None), (2, 0.4), (3, 1e-3)])
def test_one_curve_and_a_curve_per_sample_give_the_same_rates(seed, spread):
    """One curve's controls take their own level 1, the same controls per sample the general.

    They agree to rounding: a few units in the last place of the rates or of the unit
    quaternions they come from (small rates carry the products' absolute rounding).
    """
    controls = normalize_quaternions(_quats(4, seed, spread))
    u = np.linspace(0.0, 1.0, 201)
    for one, per_sample in zip(curve_rates(controls, u),
                               curve_rates(np.broadcast_to(controls, (len(u), 4, 4)), u)):
        np.testing.assert_allclose(one, per_sample, rtol=0,
                                   atol=1e-14 * max(np.abs(one).max(), 1.0))


def test_half_turns_between_neighbours():
    """180 deg between neighbouring controls (q_k . q_k+1 = 0): the closed forms far from 1."""
    half_turn = Rotation.from_rotvec([0.0, np.pi, 0.0])
    q = (Rotation.from_rotvec([[0.0, 0.0, 0.0], [np.pi, 0.0, 0.0], [np.pi, 0.0, 0.0],
                               [0.0, 0.0, 0.0]]) * half_turn).as_quat()
    q[2] = (Rotation.from_quat(q[1]) * Rotation.from_rotvec([0.0, 0.0, np.pi])).as_quat()
    for poses in (np.hstack([P[[0, 3]], q[:2]]), np.hstack([P, q])):
        path = pose_path_from_poses(poses)
        ev = _fd_check(path, _interior(path))
        np.testing.assert_allclose(np.linalg.norm(ev.q, axis=1), 1.0, atol=1e-15)
    two = pose_path_from_poses(np.hstack([P[[0, 3]], q[:2]]))
    angle = np.linalg.norm(two.evaluate(np.array([0.3])).x_s[0, 3:]) * two.length
    assert angle == pytest.approx(np.pi, rel=1e-14)


@pytest.mark.parametrize('spread', [1e-3, 0.05, 0.4])
def test_small_rotations_use_the_series_exactly(spread):
    """Control orientations close together: exp/log run on their series near the identity."""
    path = pose_path_from_poses(np.hstack([P, _quats(4, 5, spread)]))
    _fd_check(path, _interior(path))


def test_identical_orientations_give_zero_angular_velocity():
    q = np.tile(_quats(1, 6), (4, 1))
    ev = pose_path_from_poses(np.hstack([P, q])).evaluate(np.linspace(0.0, 0.5, 11))
    assert np.isfinite(ev.x_s).all() and np.isfinite(ev.x_ss).all()
    np.testing.assert_allclose(ev.x_s[:, 3:], 0.0, atol=1e-15)
    np.testing.assert_allclose(ev.x_ss[:, 3:], 0.0, atol=1e-15)


def test_constant_orientation_is_the_position_path():
    """With one orientation throughout, p, p_s, p_ss, s and the corners are tpp_ros.path's."""
    points = _composite_points(7)
    q = np.tile(_quats(1, 7), (7, 1))
    path = pose_path_from_poses(np.hstack([points, q]))
    ref = path_from_points(points)
    np.testing.assert_allclose(path.piece_lengths, ref.piece_lengths, rtol=1e-14)
    np.testing.assert_allclose(path.stop_s, ref.stop_s, rtol=1e-14)
    s = np.linspace(0.0, path.length, 301)
    ev = path.evaluate(s)
    p, p_s, p_ss = ref.evaluate(s)
    np.testing.assert_allclose(ev.p, p, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ev.x_s[:, :3], p_s, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ev.x_ss[:, :3], p_ss, rtol=0, atol=1e-13 * np.abs(p_ss).max())
    np.testing.assert_allclose(ev.x_s[:, 3:], 0.0, rtol=0, atol=1e-15)


def test_series_and_closed_forms_agree_at_the_switch():
    """Each side of the switch alone: a wrong series or a wrong closed form fails this."""
    w = _EXP_SWITCH * np.array([1.0 - 1e-9, 1.0 + 1e-9])
    exp_jets = np.array(_exp_factor(w))                  # (3, 2): f, f_w, f_ww each side
    np.testing.assert_allclose(exp_jets[:, 0], exp_jets[:, 1], rtol=1e-8)
    c = 1.0 - _LOG_SWITCH * np.array([1.0 - 1e-9, 1.0 + 1e-9])
    log_jets = np.array(_log_factor(c))
    np.testing.assert_allclose(log_jets[:, 0], log_jets[:, 1], rtol=1e-8)
    # And the derivatives against central differences of the values, in each regime.
    for fun, x, h in ((_exp_factor, np.array([0.1, 2.0]), 1e-5),
                      (_log_factor, np.array([0.99, 0.3]), 1e-5)):
        val, d1, d2 = fun(x)
        np.testing.assert_allclose((fun(x + h)[0] - fun(x - h)[0]) / (2 * h), d1, rtol=1e-8)
        np.testing.assert_allclose((fun(x + h)[1] - fun(x - h)[1]) / (2 * h), d2, rtol=1e-8)


def test_unit_quaternions_throughout():
    path = pose_path_from_poses(np.hstack([_composite_points(8), _quats(7, 8)]))
    ev = path.evaluate(np.linspace(0.0, path.length, 1000))
    np.testing.assert_allclose(np.linalg.norm(ev.q, axis=1), 1.0, rtol=0, atol=1e-15)


def test_sign_consistency_flipped_input_gives_the_same_path():
    q = _quats(7, 9)
    flipped = q * np.array([1, -1, 1, -1, -1, 1, -1])[:, None]
    scaled = flipped * np.array([1.0, 3.0, 0.5, 1e-3, 7.0, 1.0, 2.0])[:, None]
    a = pose_path_from_poses(np.hstack([_composite_points(9), q]))
    b = pose_path_from_poses(np.hstack([_composite_points(9), scaled]))
    s = np.linspace(0.0, a.length, 500)
    ea, eb = a.evaluate(s), b.evaluate(s)
    _same_rotation(ea.q, eb.q, 1e-15)
    np.testing.assert_allclose(ea.x_s, eb.x_s, atol=1e-12)
    np.testing.assert_allclose(ea.x_ss, eb.x_ss, atol=1e-10)
    used = b.control_poses[:, 3:]
    assert np.all(np.einsum('ni,ni->n', used[:-1], used[1:]) >= 0.0)


def test_sign_consistency_takes_the_short_way():
    """Both signs are one rotation: a 90 deg turn given with q1 . q0 < 0 still turns 90 deg."""
    q0 = Rotation.identity().as_quat()
    q1 = -Rotation.from_rotvec([0.0, 0.0, np.pi / 2]).as_quat()
    path = pose_path_from_poses(np.hstack([P[[0, 3]], [q0, q1]]))
    angle = np.linalg.norm(path.evaluate(np.array([0.0])).x_s[0, 3:]) * path.length
    assert angle == pytest.approx(np.pi / 2, rel=1e-14)


# -- pure reorientation ------------------------------------------------------------------------

@pytest.mark.parametrize('count', [2, 4])
@pytest.mark.parametrize('rho', [ROTATION_LENGTH_SCALE, 0.25])
def test_pure_reorientation_is_a_valid_path(count, rho):
    q = _quats(count, 10)
    points = np.tile([0.3, 0.1, 0.4], (count, 1))
    path = pose_path_from_poses(np.hstack([points, q]), rotation_length_scale=rho)
    piece = path.pieces()[0]
    assert piece.is_reorientation and path.position_path is None
    s = np.linspace(0.0, path.length, 401)
    ev = path.evaluate(s)
    np.testing.assert_array_equal(ev.p, np.tile(points[0], (len(s), 1)))
    np.testing.assert_array_equal(ev.x_s[:, :3], 0.0)
    # s = rho * angle turned: |omega_s| = 1 / rho everywhere, and L = rho * total angle.
    np.testing.assert_allclose(np.linalg.norm(ev.x_s[:, 3:], axis=1), 1.0 / rho, rtol=1e-13)
    curve = OrientationCurve(normalize_quaternions(q))
    total, _ = quad(lambda u: np.linalg.norm(curve.evaluate(np.array([u]))[1][0]), 0.0, 1.0,
                    epsabs=1e-13, epsrel=1e-13, limit=200)
    assert path.length == pytest.approx(rho * total, rel=1e-12)
    if count == 2:
        angle = (Rotation.from_quat(q[1]) * Rotation.from_quat(q[0]).inv()).magnitude()
        assert path.length == pytest.approx(rho * angle, rel=1e-13)
    # u(s) inverts s(u): s = rho * int_0^u |omega_u| for a few s.
    for s_k in s[[50, 200, 333]]:
        u_k = piece.parameter(np.array([s_k]))[0]
        arc, _ = quad(lambda u: np.linalg.norm(curve.evaluate(np.array([u]))[1][0]), 0.0, u_k,
                      epsabs=1e-13, epsrel=1e-13, limit=200)
        assert rho * arc == pytest.approx(s_k, abs=1e-12 * path.length)
    _fd_check(path, s[1:-1], h=1e-5 * rho)
    nodes = path.grid(50).s
    assert nodes[0] == 0.0 and nodes[-1] == pytest.approx(path.length) and np.all(
        np.diff(nodes) >= 0.0)


def test_reorientation_between_moves_is_a_stop():
    points = np.vstack([P, np.tile(P[3], (3, 1))])
    path = pose_path_from_poses(np.hstack([points, _quats(7, 11)]))
    assert [p.is_reorientation for p in path.pieces()] == [False, True]
    np.testing.assert_allclose(path.stop_s, [path.piece_lengths[0]])
    _fd_check(path, _interior(path))


# -- composite paths ---------------------------------------------------------------------------

def _smooth_composite(seed):
    """Seven poses C1 in x_s at the junction: p4 - p3 = p3 - p2 and R4 R3^T = R3 R2^T."""
    points = _composite_points(seed)
    points[4] = 2.0 * points[3] - points[2]
    rots = Rotation.from_quat(_quats(7, seed, spread=0.6))
    step = rots[3] * rots[2].inv()
    q = rots.as_quat()
    q[4] = (step * rots[3]).as_quat()
    return np.hstack([points, q])


def test_composite_continuous_at_junctions():
    poses = _smooth_composite(12)
    path = pose_path_from_poses(poses)
    assert path.stop_s.size == 0
    js = np.array([path.piece_lengths[0]] * 2)
    ev = path.evaluate(js, piece=np.array([0, 1]))
    np.testing.assert_allclose(ev.p[0], ev.p[1], atol=1e-15)
    _same_rotation(ev.q[:1], ev.q[1:], 1e-15)
    np.testing.assert_allclose(ev.x_s[0], ev.x_s[1], atol=1e-12)
    _fd_check(path, _interior(path))


def test_composite_orientation_kink_is_a_stop():
    poses = _smooth_composite(13)
    poses[4, 3:] = Rotation.from_rotvec([0.0, 0.3, 0.0]).as_quat()
    path = pose_path_from_poses(poses)
    np.testing.assert_allclose(path.stop_s, [path.piece_lengths[0]])
    ev = path.evaluate(np.array([path.piece_lengths[0]] * 2), piece=np.array([0, 1]))
    np.testing.assert_allclose(ev.x_s[0, :3], ev.x_s[1, :3], atol=1e-12)   # the position is C1
    assert np.linalg.norm(ev.x_s[0, 3:] - ev.x_s[1, 3:]) > CORNER_CHORD
    corners = path.grid(40).stops
    assert len(corners) == 1


def test_angular_speed_jump_alone_is_a_stop():
    """The same axis but a faster turn after the junction: q-dot would jump, so stop."""
    poses = _smooth_composite(14)
    rots = Rotation.from_quat(poses[:, 3:])
    step = rots[3] * rots[2].inv()
    poses[4, 3:] = (Rotation.from_rotvec(1.5 * step.as_rotvec()) * rots[3]).as_quat()
    path = pose_path_from_poses(poses)
    np.testing.assert_allclose(path.stop_s, [path.piece_lengths[0]])


# -- errors ------------------------------------------------------------------------------------

def test_pose_path_refusals():
    good = np.hstack([P, _quats(4, 15)])
    cases = {
        'zero quaternion': (2, [0.0, 0.0, 0.0, 0.0], 'pose 2'),
        'NaN quaternion': (1, [np.nan, 0.0, 0.0, 1.0], 'pose 1'),
        'inf position': (3, [np.inf, 0.0, 0.0], 'pose 3'),
    }
    for name, (k, value, where) in cases.items():
        bad = good.copy()
        if len(value) == 4:
            bad[k, 3:] = value
        else:
            bad[k, :3] = value
        with pytest.raises(TppError) as exc:
            pose_path_from_poses(bad)
        assert exc.value.kind == 'invalid_input' and where in exc.value.reason, name
    for bad in (good[:3], good[:, :6], np.vstack([good, good[:1]])):
        with pytest.raises(TppError) as exc:
            pose_path_from_poses(bad)
        assert exc.value.kind == 'invalid_input'
    with pytest.raises(TppError) as exc:
        pose_path_from_poses(good, rotation_length_scale=0.0)
    assert exc.value.kind == 'invalid_input'
    still = np.hstack([np.tile(P[0], (2, 1)), np.tile(_quats(1, 16), (2, 1))])
    with pytest.raises(TppError) as exc:
        pose_path_from_poses(still)
    assert exc.value.kind == 'degenerate_path'


def test_turning_where_the_position_stands_still_is_refused():
    points = P.copy()
    points[1] = points[0]                       # p_u = 0 at u = 0 ...
    q = _quats(4, 17)                           # ... while R0 != R1: omega_s would be infinite
    with pytest.raises(TppError) as exc:
        pose_path_from_poses(np.hstack([points, q]))
    assert exc.value.kind == 'degenerate_path' and 'stands still' in exc.value.reason
    q[1] = q[0]                                 # same orientation there: a finite limit
    path = pose_path_from_poses(np.hstack([points, q]))
    ev = path.evaluate(np.array([0.0, 1e-4, 1e-6, 1e-8, 1e-10]))
    assert np.isfinite(ev.x_s).all() and np.isfinite(ev.x_ss).all()
    # omega_s(s) -> omega_s(0) like sqrt(s) (u ~ sqrt(s) near a point where p_u = 0).
    gap = np.linalg.norm(ev.x_s[1:, 3:] - ev.x_s[0, 3:], axis=1)
    np.testing.assert_allclose(gap[1:] / gap[:-1], 0.1, rtol=0.05)
    # And u(s) is exact there: s = int_0^u |p_u| du (scipy) even for s of 1e-10 m.
    piece = path.pieces()[0]
    ctrl = points
    for s_k in (1e-10, 1e-7, 1e-4):
        u_k = piece.parameter(np.array([s_k]))[0]
        arc, _ = quad(lambda u: np.linalg.norm(3 * ((1 - u) ** 2 * (ctrl[1] - ctrl[0])
                                                    + 2 * u * (1 - u) * (ctrl[2] - ctrl[1])
                                                    + u * u * (ctrl[3] - ctrl[2]))),
                      0.0, u_k, epsabs=1e-20, epsrel=1e-13)
        assert arc == pytest.approx(s_k, rel=1e-10)


def test_limit_where_the_position_stands_still_at_the_end():
    """The same at u = 1 (arriving): omega_s(L) is the limit from below, sign included."""
    points = P.copy()
    points[2] = points[3]
    q = _quats(4, 18)
    q[2] = q[3]
    path = pose_path_from_poses(np.hstack([points, q]))
    ev = path.evaluate(path.length - np.array([0.0, 1e-6, 1e-8, 1e-10]))
    gap = np.linalg.norm(ev.x_s[1:, 3:] - ev.x_s[0, 3:], axis=1)
    np.testing.assert_allclose(gap[1:] / gap[:-1], 0.1, rtol=0.05)
    assert gap[-1] < 1e-4 * np.linalg.norm(ev.x_s[0, 3:])


def test_parse_poses_reads_good_text():
    text = ' 0.4,-0.4,-0.1,0,0,0,1\n0.5,.2,5e-1,0.0,1.,0,0\t'
    np.testing.assert_array_equal(parse_poses(text), [[0.4, -0.4, -0.1, 0, 0, 0, 1],
                                                      [0.5, 0.2, 0.5, 0, 1, 0, 0]])


def test_parsed_poses_make_a_path_whose_position_is_tpp_ros_path():
    text = ' '.join(','.join(repr(float(v)) for v in row)
                    for row in np.hstack([P, _quats(4, 19)]))
    path = pose_path_from_poses(parse_poses(text))
    position = path.position_path
    assert position.length == pytest.approx(path_from_points(P).length, rel=1e-15)
    s = np.linspace(0.0, path.length, 50)
    np.testing.assert_allclose(path.evaluate(s).p, position.evaluate(s)[0], atol=1e-14)
    assert path.evaluate(np.zeros(0)).x_ss.shape == (0, 6)


@pytest.mark.parametrize('text,needle', [
    ('', 'no poses'),
    ('0,0,0,0,0,0,1 0,0,1,0,0,1', '6 fields'),
    ('0,0,0,0,0,0,1,0 0,0,1,0,0,0,1', '8 fields'),
    ('0,0,0,0,0,0,1 0,0,nan,0,0,0,1', 'z ='),
    ('0,0,0,0,0,0,1 0,0,inf,0,0,0,1', 'z ='),
    ('0,0,0,0,0,0,1 0,0_3,1,0,0,0,1', 'y ='),
    ('0,0,0,0,0,0,1 0,0,1,0,0,0,0x1', 'qw ='),
    ('0,0,0,0,0,0,1 0,0,\u0661,0,0,0,1', 'z ='),
    ('0,0,0,0,0,0,1 0,,1,0,0,0,1', 'y ='),
    ('0,0,0,0,0,0,1 0,0,1e400,0,0,0,1', 'beyond'),
    ('0,0,0,0,0,0,1 0,0,2e6,0,0,0,1', 'beyond'),
    ('0,0,0,0,0,0,1 0,0,1,0,0,0,-1e7', 'beyond'),
])
def test_parse_poses_refusals(text, needle):
    with pytest.raises(TppError) as exc:
        parse_poses(text)
    assert exc.value.kind == 'invalid_input' and needle in exc.value.reason


def test_parse_poses_bounds_the_text():
    with pytest.raises(TppError) as exc:
        parse_poses('0,0,0,0,0,0,1 ' * 1000)
    assert exc.value.kind == 'invalid_input'
    with pytest.raises(TppError) as exc:
        parse_poses(' ' * 10 ** 6)
    assert exc.value.kind == 'invalid_input' and 'characters' in exc.value.reason


def test_pose_path_keeps_its_last_evaluation_read_only_and_only_for_the_same_nodes():
    poses = np.array([[0.4, 0.1, 0.3, 0, 0, 0, 1], [0.5, 0.2, 0.35, 0.1, 0, 0, 1],
                      [0.6, 0.1, 0.4, 0.1, 0.2, 0, 1], [0.7, 0.0, 0.3, 0, 0.3, 0.1, 1]])
    path = pose_path_from_poses(poses)
    s = np.linspace(0.0, path.length, 50)
    first = path.evaluate(s)
    assert path.evaluate(s.copy()) is first
    assert not any(array.flags.writeable for array in first)
    s[7] += 1e-3                                     # the caller's array changes in place
    again = path.evaluate(s)
    other = pose_path_from_poses(poses).evaluate(s)
    assert again is not first
    for ours, theirs in zip(again, other):
        np.testing.assert_array_equal(ours, theirs)
    piece = np.zeros(len(s), dtype=int)
    assert path.evaluate(s, piece) is not again      # another piece assignment, evaluated anew
