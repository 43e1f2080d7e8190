"""The UAV attitude loop (Lee, Leok, McClamroch 2010) on the full dynamics' rotational part."""

from __future__ import annotations

import numpy as np
import pytest

from cable_lift_common.so3 import config_error_so3, exp_so3
from sim_bridge.autopilot import AttitudeAutopilot
from sim_bridge.dynamics import CascadedDynamics, SystemState


def _fly(system, sim, start: np.ndarray, target: np.ndarray, seconds: float) -> tuple[SystemState, list[float]]:
    """Zero gravity and zero thrust: each UAV's rotation evolves under its own M_i only."""
    s = SystemState.zeros(system.n)
    s.uav_rotations[:] = start
    ap = AttitudeAutopilot(np.array([u.inertia for u in system.uavs]), sim.attitude_k_r, sim.attitude_k_omega,
                           sim.attitude_rate_hz)
    ap.set_target(target, np.zeros(system.n))
    dyn = CascadedDynamics(system, s, sim.physics_dt, gravity=0.0)
    sub = int(round(1.0 / (sim.attitude_rate_hz * sim.physics_dt)))
    errors = []
    for _ in range(int(round(seconds * sim.attitude_rate_hz))):
        f, m = ap.update(s.uav_rotations, s.uav_omegas)
        dyn.step(f, m, steps=sub)
        errors.append(max(config_error_so3(r, rd) for r, rd in zip(s.uav_rotations, target)))
    return s, errors


def test_converges_from_170_degrees(quick_mission):
    system, sim = quick_mission.system, quick_mission.spec.simulation
    axes = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [1.0, -1.0, 0.5]])
    target = np.array([exp_so3(0.2 * a) for a in axes])
    start = np.array([t @ exp_so3(np.deg2rad(170.0) * a / np.linalg.norm(a)) for t, a in zip(target, axes)])
    assert config_error_so3(start[0], target[0]) > 1.9
    s, errors = _fly(system, sim, start, target, 3.0)
    assert errors[-1] < 1e-8
    assert np.max(np.abs(s.uav_omegas)) < 1e-3


def test_tracks_a_small_step_quickly(quick_mission):
    system, sim = quick_mission.system, quick_mission.spec.simulation
    target = np.array([exp_so3([0.0, np.deg2rad(10.0), 0.0])] * system.n)
    _, errors = _fly(system, sim, np.array([np.eye(3)] * system.n), target, 0.3)
    assert errors[-1] < 1e-3 * errors[0]


def test_passes_thrust_and_latches_target(quick_mission):
    system, sim = quick_mission.system, quick_mission.spec.simulation
    ap = AttitudeAutopilot(np.array([u.inertia for u in system.uavs]), sim.attitude_k_r, sim.attitude_k_omega,
                           sim.attitude_rate_hz)
    ap.set_target(np.array([np.eye(3)] * system.n), np.array([10.0, 20.0, 30.0]))
    f, m = ap.update(np.array([np.eye(3)] * system.n), np.zeros((system.n, 3)))
    np.testing.assert_array_equal(f, [10.0, 20.0, 30.0])
    np.testing.assert_allclose(m, 0.0, atol=1e-15)
    # a pure rate error gives a damping moment -J k_Omega Omega (gyroscopic term vanishes about one axis)
    w = np.array([[0.0, 0.0, 1.0]] * system.n)
    _, m = ap.update(np.array([np.eye(3)] * system.n), w)
    for i, u in enumerate(system.uavs):
        np.testing.assert_allclose(m[i], -sim.attitude_k_omega * u.inertia @ w[i]
                                   + np.cross(w[i], u.inertia @ w[i]), atol=1e-12)
    assert sim.attitude_rate_hz >= 500.0
    assert pytest.approx(1.0 / sim.attitude_rate_hz) == 2 * sim.physics_dt
