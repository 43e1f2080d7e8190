"""The controller's MAVLink boundary: ENU/FLU attitude + thrust <-> SET_ATTITUDE_TARGET's NED/FRD + [0, 1]."""

from __future__ import annotations

import numpy as np
import pytest

from cable_lift_common.frames import attitude_target_from_mavlink, attitude_target_to_mavlink, flu_to_frd
from cable_lift_common.so3 import exp_so3, quat_wxyz_to_rot, rot_z

S = np.sqrt(0.5)


@pytest.mark.parametrize(("r_enu", "q_ned"), [
    # nose east, level: in NED that is yaw +90 deg about down
    (np.eye(3), np.array([S, 0.0, 0.0, S])),
    # nose north, level (ENU yaw +90 deg): NED identity
    (rot_z(np.pi / 2), np.array([1.0, 0.0, 0.0, 0.0])),
    # nose north, rolled right by 30 deg (FLU: +30 deg about forward lifts the left wing): NED roll +30 deg
    (rot_z(np.pi / 2) @ exp_so3([np.deg2rad(30.0), 0.0, 0.0]),
     np.array([np.cos(np.deg2rad(15.0)), np.sin(np.deg2rad(15.0)), 0.0, 0.0])),
])
def test_known_attitudes(r_enu, q_ned):
    q, thrust = attitude_target_to_mavlink(r_enu, 30.0, 60.0)
    np.testing.assert_allclose(q, q_ned, atol=1e-12)
    assert thrust == pytest.approx(0.5)


def test_thrust_axis_maps_to_minus_body_z_frd():
    r = exp_so3([0.3, -0.2, 0.5])
    q, _ = attitude_target_to_mavlink(r, 20.0, 60.0)
    r_ned = quat_wxyz_to_rot(q)
    # thrust acts along +z FLU (up); in FRD it is -z; both describe the same world vector
    up_enu = r @ np.array([0.0, 0.0, 1.0])
    up_ned = r_ned @ flu_to_frd(np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(up_ned, [up_enu[1], up_enu[0], -up_enu[2]], atol=1e-12)


def test_round_trip_and_clipping():
    rng = np.random.default_rng(0)
    for _ in range(20):
        r = exp_so3(rng.normal(size=3))
        f = rng.uniform(0.0, 60.0)
        back, f_back = attitude_target_from_mavlink(*attitude_target_to_mavlink(r, f, 60.0), 60.0)
        np.testing.assert_allclose(back, r, atol=1e-12)
        assert f_back == pytest.approx(f)
    assert attitude_target_to_mavlink(np.eye(3), 90.0, 60.0)[1] == 1.0
    assert attitude_target_to_mavlink(np.eye(3), -1.0, 60.0)[1] == 0.0
