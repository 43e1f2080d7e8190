"""Property tests for SO(3)/S^2 maths and the ENU/NED, FLU/FRD conversions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cable_lift_common import frames, so3

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)
vec3 = arrays(np.float64, 3, elements=finite)
# rotation vectors with angle strictly inside (0, pi) so log is unique
rotvec = arrays(np.float64, 3, elements=st.floats(-1.0, 1.0)).filter(
    lambda v: 1e-6 < np.linalg.norm(v) < 1.0).map(lambda v: v / np.linalg.norm(v) * (np.linalg.norm(v) * 3.1))
quat = arrays(np.float64, 4, elements=st.floats(-1.0, 1.0)).filter(lambda q: np.linalg.norm(q) > 1e-3)


def is_rotation(r: np.ndarray, tol: float = 1e-12) -> bool:
    return np.allclose(r.T @ r, np.eye(3), atol=tol) and abs(np.linalg.det(r) - 1.0) < tol


@given(vec3, vec3)
def test_hat_is_cross_product_and_vee_inverts_it(a, b):
    assert np.allclose(so3.hat(a) @ b, np.cross(a, b), atol=1e-12)
    assert np.allclose(so3.vee(so3.hat(a)), a)
    assert np.allclose(so3.hat(a), -so3.hat(a).T)


@given(rotvec)
def test_exp_gives_rotation_and_log_inverts_it(w):
    r = so3.exp_so3(w)
    assert is_rotation(r)
    assert np.allclose(so3.log_so3(r), w, atol=1e-9)
    # rotation about w leaves w fixed
    assert np.allclose(r @ w, w, atol=1e-12)


def test_log_near_pi_and_identity():
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    for angle in (np.pi - 1e-9, np.pi, 1e-10, 0.0):
        w = so3.log_so3(so3.exp_so3(angle * axis))
        assert np.isclose(np.linalg.norm(w), angle, atol=1e-7)
        if angle > 1e-3:
            assert abs(abs(np.dot(w / np.linalg.norm(w), axis)) - 1.0) < 1e-7


@given(arrays(np.float64, (3, 3), elements=finite).filter(lambda m: abs(np.linalg.det(m)) > 1e-3))
def test_projection_onto_so3_is_a_rotation_and_idempotent(m):
    r = so3.project_to_so3(m)
    assert is_rotation(r, 1e-10)
    assert np.allclose(so3.project_to_so3(r), r, atol=1e-10)


@given(quat)
def test_quaternion_round_trip_in_wxyz_order(q):
    q = q / np.linalg.norm(q)
    r = so3.quat_wxyz_to_rot(q)
    assert is_rotation(r, 1e-10)
    back = so3.rot_to_quat_wxyz(r)
    assert back[0] >= 0.0
    assert np.allclose(back, q if q[0] >= 0 else -q, atol=1e-9) or np.isclose(q[0], 0.0, atol=1e-9)


def test_quaternion_order_is_w_first():
    # 90 deg about z: (w, x, y, z) = (cos 45, 0, 0, sin 45) maps x to y
    q = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    assert np.allclose(so3.quat_wxyz_to_rot(q) @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(so3.rot_to_quat_wxyz(so3.rot_z(np.pi / 2)), q)


@given(rotvec, rotvec)
def test_configuration_errors(w1, w2):
    r1, r2 = so3.exp_so3(w1), so3.exp_so3(w2)
    psi = so3.config_error_so3(r1, r2)
    angle = so3.rotation_error_angle(r1, r2)
    assert np.isclose(psi, 1.0 - np.cos(angle), atol=1e-9)  # tr(I - R)/2 = 1 - cos(theta)
    q = so3.normalize(w1)
    assert np.isclose(so3.config_error_s2(q, q), 0.0, atol=1e-12)
    p = so3.tangent_projector(q)
    assert np.allclose(p, -so3.hat(q) @ so3.hat(q), atol=1e-12)


def test_batched_configuration_errors_equal_the_definitions():
    """metrics' (K, n) batches of Psi_q and Psi equal so3's one-at-a-time definitions."""
    from cable_lift_common.flight.metrics import cable_config_errors_of, uav_config_errors_of

    rng = np.random.default_rng(5)
    r, rd = (np.array([[so3.exp_so3(w) for w in rng.normal(size=(3, 3))] for _ in range(4)]) for _ in range(2))
    q, qd = (so3.normalize(rng.normal(size=(4, 3, 3)).reshape(-1, 3)).reshape(4, 3, 3) for _ in range(2))
    assert np.allclose(uav_config_errors_of(r, rd), [[so3.config_error_so3(a, b) for a, b in zip(x, y)]
                                                     for x, y in zip(r, rd)], rtol=0, atol=1e-14)
    assert np.allclose(cable_config_errors_of(q, qd), [[so3.config_error_s2(a, b) for a, b in zip(x, y)]
                                                       for x, y in zip(q, qd)], rtol=0, atol=1e-14)


@given(vec3)
def test_frame_conversions_are_involutions(v):
    assert np.allclose(frames.ned_to_enu(frames.enu_to_ned(v)), v)
    assert np.allclose(frames.frd_to_flu(frames.flu_to_frd(v)), v)


def test_known_frame_conversions():
    east, north, up = np.eye(3)
    assert np.allclose(frames.enu_to_ned(east), [0, 1, 0])   # east is NED's y
    assert np.allclose(frames.enu_to_ned(north), [1, 0, 0])  # north is NED's x
    assert np.allclose(frames.enu_to_ned(up), [0, 0, -1])    # up is -down
    assert np.allclose(frames.flu_to_frd([0, 1, 0]), [0, -1, 0])
    # Level, nose east in ENU/FLU is yaw 90 deg (nose east) in NED/FRD.
    r_ned = frames.rot_enu_flu_to_ned_frd(np.eye(3))
    assert np.allclose(r_ned @ [1, 0, 0], [0, 1, 0])         # FRD forward points east
    assert np.allclose(r_ned @ [0, 0, 1], [0, 0, 1])         # FRD down points NED down
    q = frames.quat_enu_flu_to_ned_frd([1, 0, 0, 0])
    assert np.allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])


@settings(max_examples=50)
@given(rotvec, vec3)
def test_attitude_conversion_preserves_vectors(w, v_body_flu):
    r = so3.exp_so3(w)
    r_ned = frames.rot_enu_flu_to_ned_frd(r)
    assert np.allclose(r_ned @ frames.flu_to_frd(v_body_flu), frames.enu_to_ned(r @ v_body_flu), atol=1e-9)
    q = so3.rot_to_quat_wxyz(r)
    back = frames.quat_ned_frd_to_enu_flu(frames.quat_enu_flu_to_ned_frd(q))
    assert np.allclose(so3.quat_wxyz_to_rot(back), r, atol=1e-9)


@pytest.mark.parametrize("gap", [1e-3, 1e-5, 2e-6, 1e-9])
def test_log_is_accurate_near_pi(gap):
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    w = (np.pi - gap) * axis
    assert np.allclose(so3.log_so3(so3.exp_so3(w)), w, atol=1e-9)


@given(rotvec, arrays(np.float64, (3, 3), elements=st.floats(-1e-3, 1e-3)))
def test_projection_returns_the_nearest_rotation(w, noise):
    r = so3.exp_so3(w)
    assert np.allclose(so3.project_to_so3(r + noise), r, atol=5e-3)
    # and no other rotation is closer (checked against nearby candidates)
    m = r + noise
    best = np.linalg.norm(m - so3.project_to_so3(m))
    for k in range(3):
        other = r @ so3.exp_so3(np.eye(3)[k] * 1e-3)
        assert best <= np.linalg.norm(m - other) + 1e-12


def test_projection_of_a_reflection_is_the_nearest_rotation():
    m = np.diag([1.0, 2.0, -3.0])  # det < 0: the nearest rotation flips the smallest singular direction
    r = so3.project_to_so3(m)
    assert np.allclose(r, np.diag([-1.0, 1.0, -1.0]))
    rng = np.random.default_rng(0)
    best = np.linalg.norm(m - r)
    for _ in range(2000):
        assert best <= np.linalg.norm(m - so3.exp_so3(rng.normal(size=3) * 2)) + 1e-12
