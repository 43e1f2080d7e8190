"""System model: payload box from inertia, hover equilibrium, r_min and the fcl system volume."""

from __future__ import annotations

import dataclasses

import numpy as np

from cable_lift_common.so3 import exp_so3, rot_z
from cable_lift_common.system_model import (
    GRAVITY,
    box_size_from_inertia,
    hover_equilibrium,
    system_radius,
)
from cable_lift_common.system_volume import SystemVolume
from cable_lift_common.world import Box, World


def test_payload_box_matches_the_paper_inertia():
    size = box_size_from_inertia(5.0, [0.6875, 0.59375, 0.78333])
    a, b, c = size
    assert np.allclose([5 * (b * b + c * c) / 12, 5 * (a * a + c * c) / 12, 5 * (a * a + b * b) / 12],
                       [0.6875, 0.59375, 0.78333])
    assert np.allclose(size, [0.910, 1.026, 0.773], atol=1e-3)  # field notes, section 1


def test_hover_equilibrium_balances_force_and_moment(paper_mission):
    sys_ = paper_mission.system
    hover = hover_equilibrium(sys_)
    assert hover.feasible
    assert np.isclose(hover.tensions.sum(), sys_.payload_mass * GRAVITY)
    moment = sum(np.cross(r, [0, 0, t]) for r, t in zip(sys_.attach_points, hover.tensions))
    assert np.allclose(moment, 0.0, atol=1e-12)
    assert np.allclose(hover.tensions, 5 * GRAVITY / 3)  # equilateral attach points share equally
    assert np.allclose(hover.thrusts, 1.0 * GRAVITY + hover.tensions)


def _uav_rotation_reaching(direction, uav):
    """A UAV attitude that puts a rim corner (radius, 0, height/2) along `direction`."""
    corner = np.array([uav.radius, 0.0, uav.height / 2])
    a, b = corner / np.linalg.norm(corner), direction / np.linalg.norm(direction)
    # rotation taking a to b (Rodrigues on the shortest arc)
    v, c = np.cross(a, b), float(np.dot(a, b))
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def _farthest_point(sys_, r0, q, uav_rotations):
    """Largest distance from the payload centre of the box corners and UAV cylinder rims."""
    half = sys_.payload_size / 2
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    best = np.linalg.norm(corners @ r0.T, axis=1).max()
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    for rho, l, u, qi, ru in zip(sys_.attach_points, sys_.cable_lengths, sys_.uavs, q, uav_rotations):
        centre = r0 @ rho + l * qi
        for hz in (-u.height / 2, u.height / 2):
            rim = np.stack([u.radius * np.cos(ang), u.radius * np.sin(ang), np.full_like(ang, hz)], axis=1)
            best = max(best, np.linalg.norm(centre + rim @ ru.T, axis=1).max())
    return best


def test_r_min_contains_every_admissible_configuration_and_is_tight(paper_mission):
    """Random admissible configurations stay inside r_min; the constructed worst case reaches it."""
    sys_ = paper_mission.system
    alpha, theta0 = np.deg2rad(22.0), np.deg2rad(10.0)
    r_min = system_radius(sys_, alpha, theta0)
    rng = np.random.default_rng(0)
    e3 = np.array([0.0, 0.0, 1.0])
    for _ in range(300):
        tilt_axis = np.array([*rng.normal(size=2), 0.0])
        r0 = exp_so3(tilt_axis / np.linalg.norm(tilt_axis) * rng.uniform(0, theta0)) @ rot_z(rng.uniform(0, 6.3))
        q = []
        for _ in sys_.attach_points:
            phi, az = rng.uniform(0, alpha), rng.uniform(0, 2 * np.pi)
            q.append([np.sin(phi) * np.cos(az), np.sin(phi) * np.sin(az), np.cos(phi)])
        q = np.array(q)
        uav_r = [exp_so3(rng.normal(size=3)) for _ in sys_.uavs]
        assert _farthest_point(sys_, r0, q, uav_r) <= r_min + 1e-12
    # Worst case for UAV 1: tilt the payload so rho_1 leans towards vertical by theta0, lean the
    # cable towards rho_1's azimuth by alpha, and turn the UAV so a rim corner points outward.
    rho = sys_.attach_points[0]
    horiz = np.array([rho[0], rho[1], 0.0]) / np.linalg.norm(rho[:2])
    r0 = exp_so3(np.cross(horiz, e3) * theta0)
    out = r0 @ rho
    out_h = np.array([out[0], out[1], 0.0]) / np.linalg.norm(out[:2])
    q = np.tile(e3, (3, 1))
    q[0] = np.cos(alpha) * e3 + np.sin(alpha) * out_h
    centre = r0 @ rho + sys_.cable_lengths[0] * q[0]
    uav_r = [_uav_rotation_reaching(centre, sys_.uavs[0]), np.eye(3), np.eye(3)]
    worst = _farthest_point(sys_, r0, q, uav_r)
    assert worst <= r_min + 1e-12
    assert worst >= r_min - 1e-3  # the bound is attained


def test_r_min_grows_with_the_tilt_bounds(paper_mission):
    sys_ = paper_mission.system
    assert system_radius(sys_, 0.1, 0.0) < system_radius(sys_, 0.4, 0.0) < system_radius(sys_, 0.4, 0.2)
    longer = dataclasses.replace(sys_, cable_lengths=sys_.cable_lengths * 2)
    assert system_radius(longer, 0.4, 0.2) > system_radius(sys_, 0.4, 0.2)


def test_system_volume_agrees_with_r_min_bound(paper_mission):
    """A system with payload centre at clearance c >= r_min never collides and keeps distance >= c - r_min."""
    m = paper_mission
    vol = SystemVolume(m.world, m.system)
    rng = np.random.default_rng(1)
    q_up = np.tile([0.0, 0.0, 1.0], (3, 1))
    found = 0
    while found < 40:
        p = rng.uniform(m.world.lower, m.world.upper)
        c = m.world.clearance_at(p)
        if c < m.r_min:
            continue
        res = vol.check(p, np.eye(3), q_up)
        assert not res.collides
        assert res.min_distance >= c - m.r_min - 1e-6
        found += 1


def test_system_volume_detects_collision_of_each_part():
    from cable_lift_common.mission import load_mission
    from conftest import MISSIONS

    m = load_mission(MISSIONS / "quick_small.toml")
    wall = Box(np.array([5.0, 5.0, 5.0]), np.array([0.2, 0.2, 0.2]))
    world = World(m.world.lower, m.world.upper, [wall])
    vol = SystemVolume(world, m.system)
    q_up = np.tile([0.0, 0.0, 1.0], (3, 1))
    # payload centred on the small box: payload collides
    res = vol.check([5.0, 5.0, 5.0], np.eye(3), q_up)
    assert res.collides and res.min_distance == 0.0
    # UAV 1 sits above attach point 1: put the box there
    uav1 = np.array([5.0, 5.0, 5.0]) - (m.system.attach_points[0] + 0.75 * np.array([0, 0, 1.0]))
    res = vol.check(uav1, np.eye(3), q_up)
    assert res.collides
    # far from the box: clear, and the distance is that of the nearest part
    res = vol.check([5.0, 5.0, 6.5], np.eye(3), q_up)
    assert not res.collides and res.closest_part == "payload"
    assert np.isclose(res.min_distance, 6.5 - m.system.payload_size[2] / 2 - 5.1, atol=1e-6)
    # trajectory: first violation found at the right sample
    times = np.linspace(0, 1, 11)
    pos = np.stack([np.full(11, 5.0), np.full(11, 5.0), np.linspace(9.0, 5.0, 11)], axis=1)
    traj = vol.check_trajectory(times, pos, np.tile(np.eye(3), (11, 1, 1)), np.tile(q_up, (11, 1, 1)))
    assert not traj.ok
    k = traj.first_violation_index
    assert all(not vol.check(pos[i], np.eye(3), q_up).collides for i in range(k))
    assert vol.check(pos[k], np.eye(3), q_up).collides


def test_hover_equilibrium_with_an_asymmetric_triangle(paper_mission):
    """Unequal tensions still balance force and both horizontal moments."""
    rho = np.array([[0.40, 0.10, 0.38], [-0.30, 0.35, 0.38], [-0.20, -0.40, 0.38]])  # centroid off the COM
    sys_ = dataclasses.replace(paper_mission.system, attach_points=rho)
    hover = hover_equilibrium(sys_)
    assert hover.feasible
    assert np.ptp(hover.tensions) > 1.0  # genuinely unequal
    assert np.isclose(hover.tensions.sum(), sys_.payload_mass * GRAVITY)
    moment = sum(np.cross(r, [0, 0, t]) for r, t in zip(rho, hover.tensions))
    assert np.allclose(moment, 0.0, atol=1e-12)
