"""Centralized controller: allocation identity, planned internal forces, cable estimation, hover fixed point."""

from __future__ import annotations

import numpy as np

from cable_lift_common.allocation import allocation_matrix
from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.so3 import exp_so3, hat
from cable_lift_common.system_model import hover_equilibrium
from onboard.controller import Allocation, CentralizedController, cable_states

from closed_loop.runner import estimate
from dynamics_helpers import hover_state, tumbling_state


def test_allocation_identity(quick_mission):
    rho = quick_mission.system.attach_points
    alloc = Allocation(rho)
    p = allocation_matrix(rho)
    assert p.shape == (6, 9) and np.linalg.matrix_rank(p) == 6
    np.testing.assert_allclose(p[3:, 3:6], hat(rho[1]))
    rng = np.random.default_rng(2)
    for _ in range(20):
        r0 = exp_so3(rng.normal(size=3))
        f_d, m_d = rng.normal(size=3) * 50.0, rng.normal(size=3) * 5.0
        internal = rng.normal(size=(3, 3)) * 10.0
        wrench = np.concatenate([r0.T @ f_d, m_d])
        for extra in (None, internal):
            mu_body = alloc.body_forces(wrench, extra)
            np.testing.assert_allclose(p @ mu_body.reshape(-1), wrench, atol=1e-9)
            mu = mu_body @ r0.T  # world
            np.testing.assert_allclose(mu.sum(axis=0), f_d, atol=1e-9)


def test_consistent_planned_forces_are_reproduced(quick_mission):
    """When the planned forces already produce the wrench, the allocation returns them exactly."""
    rho = quick_mission.system.attach_points
    alloc = Allocation(rho)
    planned = np.array([[1.0, 2.0, 15.0], [-3.0, 0.5, 17.0], [2.0, -2.5, 16.0]])
    wrench = allocation_matrix(rho) @ planned.reshape(-1)
    np.testing.assert_allclose(alloc.body_forces(wrench, planned), planned, atol=1e-9)
    # without them, the minimum-norm answer differs (the planned set carries internal force)
    assert np.max(np.abs(alloc.body_forces(wrench) - planned)) > 0.1


def test_cable_states_from_uav_and_payload_states(quick_mission):
    system = quick_mission.system
    s = tumbling_state(system.n, seed=9)
    s.payload_rotation[:] = exp_so3([0.1, -0.2, 0.3])
    q, omega = cable_states(estimate(s, quick_mission), system.attach_points)
    np.testing.assert_allclose(q, s.cable_directions, atol=1e-12)
    np.testing.assert_allclose(omega, s.cable_omegas, atol=1e-12)


def test_exact_hover_is_a_fixed_point(quick_mission):
    system = quick_mission.system
    h = hover_equilibrium(system)
    s = hover_state(system, np.array([4.0, 5.0, 6.0]))
    ctrl = CentralizedController(system, quick_mission.spec.controller)
    out = ctrl.step(estimate(s, quick_mission), PayloadSetpoint.hover(s.payload_position.copy(), h.tensions))
    np.testing.assert_allclose(out.thrusts, h.thrusts, atol=1e-9)
    np.testing.assert_allclose(out.rotations, np.array([np.eye(3)] * system.n), atol=1e-12)
    np.testing.assert_allclose(out.cable_forces_desired, np.outer(h.tensions, [0, 0, 1.0]), atol=1e-9)


def test_position_error_pushes_back(quick_mission):
    """Payload displaced east: F_d points west and every desired cable leans west."""
    system = quick_mission.system
    h = hover_equilibrium(system)
    s = hover_state(system, np.array([4.25, 5.0, 6.0]))
    out = CentralizedController(system, quick_mission.spec.controller).step(
        estimate(s, quick_mission), PayloadSetpoint.hover(np.array([4.0, 5.0, 6.0]), h.tensions))
    k = quick_mission.spec.controller
    # PD plus one controller tick of the integral (below the feedback saturation)
    assert k.k_x * 0.25 < k.feedback_accel_max
    np.testing.assert_allclose(out.force[0], -system.payload_mass * (k.k_x * 0.25 + k.k_i * 0.25 / k.rate_hz),
                               atol=1e-9)
    assert np.all(out.cable_directions_desired[:, 0] < 0.0)
    # a large error is saturated at feedback_accel_max
    far = hover_state(system, np.array([9.0, 5.0, 6.0]))
    out = CentralizedController(system, k).step(estimate(far, quick_mission),
                                                PayloadSetpoint.hover(np.array([4.0, 5.0, 6.0]), h.tensions))
    np.testing.assert_allclose(out.force[0], -system.payload_mass * k.feedback_accel_max, atol=1e-9)
