"""Equations of motion: conservation laws, exact hover, Newton's law per body, slack and saturation."""

from __future__ import annotations

import numpy as np
import pytest

from cable_lift_common.system_model import GRAVITY, hover_equilibrium
from sim_bridge.dynamics import CascadedDynamics, Wind
from sim_bridge.dynamics.invariants import angular_momentum, kinetic_energy, linear_momentum, potential_energy
from sim_bridge.dynamics.layout import CABLE_SIZE, OM, PAYLOAD_SIZE
from sim_bridge.dynamics.model import derivative

from dynamics_helpers import hover_state, tumbling_state


@pytest.fixture(scope="module")
def system(quick_mission):
    return quick_mission.system


def test_no_input_no_gravity_conserves_energy_and_momenta(system, quick_mission):
    s = tumbling_state(system.n, seed=3)
    dyn = CascadedDynamics(system, s, quick_mission.spec.simulation.physics_dt, gravity=0.0)
    e0, p0, h0 = kinetic_energy(s, system), linear_momentum(s, system), angular_momentum(s, system)
    dyn.step(np.zeros(system.n), np.zeros((system.n, 3)), steps=int(round(10.0 / dyn.dt)))
    assert dyn.t == pytest.approx(10.0)
    assert abs(kinetic_energy(s, system) - e0) / e0 < 1e-8
    assert np.linalg.norm(angular_momentum(s, system) - h0) / np.linalg.norm(h0) < 1e-8
    assert np.linalg.norm(linear_momentum(s, system) - p0) / np.linalg.norm(p0) < 1e-8
    # the motion was not trivial: the cables swung through a large angle
    assert np.max(np.abs(s.cable_directions - tumbling_state(system.n, seed=3).cable_directions)) > 0.1


def test_gravity_conserves_total_energy(system):
    s = tumbling_state(system.n, seed=4, speed=0.5)
    dyn = CascadedDynamics(system, s, 0.001)
    e0 = kinetic_energy(s, system) + potential_energy(s, system, GRAVITY)
    dyn.step(np.zeros(system.n), np.zeros((system.n, 3)), steps=3000)
    e1 = kinetic_energy(s, system) + potential_energy(s, system, GRAVITY)
    assert abs(e1 - e0) / abs(e0) < 1e-8
    assert s.payload_position[2] < -20.0  # it did fall


def test_manifolds_hold_after_1e5_steps(system):
    s = tumbling_state(system.n, seed=5, speed=2.0)
    dyn = CascadedDynamics(system, s, 0.001, gravity=0.0)
    dyn.step(np.zeros(system.n), 0.01 * np.ones((system.n, 3)), steps=100_000)
    assert np.max(np.abs(np.linalg.norm(s.cable_directions, axis=1) - 1.0)) < 1e-10
    assert np.max(np.abs(np.sum(s.cable_directions * s.cable_omegas, axis=1))) < 1e-10
    for r in [s.payload_rotation, *s.uav_rotations]:
        assert np.max(np.abs(r.T @ r - np.eye(3))) < 1e-10
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-10)


def test_exact_feedforward_hover_stays_put(system):
    s = hover_state(system, np.array([5.0, 5.0, 5.0]))
    start = s.y.copy()
    dyn = CascadedDynamics(system, s, 0.001)
    h = hover_equilibrium(system)
    rep = dyn.step(h.thrusts, np.zeros((system.n, 3)), steps=10_000)
    assert np.max(np.abs(s.y - start)) < 1e-9
    np.testing.assert_allclose(rep.tensions, h.tensions, atol=1e-9)


def test_newton_holds_for_every_body(system):
    """Tensions from the 6x6 solve satisfy m a = sum of forces for payload and UAVs (central differences)."""
    s = tumbling_state(system.n, seed=6, speed=0.7)
    f = hover_equilibrium(system).thrusts + np.array([3.0, -2.0, 1.0])
    moments = np.zeros((system.n, 3))
    dt = 1e-5
    dyn = CascadedDynamics(system, s, dt)
    v0_before, w0_before = s.payload_velocity.copy(), s.payload_omega.copy()
    v_before = s.uav_velocities(system.attach_points, system.cable_lengths)
    dyn.step(f, moments, steps=1)
    q, r, tension = s.cable_directions.copy(), s.uav_rotations.copy(), dyn.tensions(f, moments)
    r0, w0 = s.payload_rotation.copy(), s.payload_omega.copy()
    dyn.step(f, moments, steps=1)
    a0 = (s.payload_velocity - v0_before) / (2 * dt)
    dw0 = (s.payload_omega - w0_before) / (2 * dt)
    j0 = system.payload_inertia
    cable_moment = np.cross(system.attach_points, (tension[:, None] * q) @ r0).sum(axis=0)  # rho_i x R_0^T T_i q_i
    np.testing.assert_allclose(j0 @ dw0 + np.cross(w0, j0 @ w0), cable_moment, atol=1e-5)
    a = (s.uav_velocities(system.attach_points, system.cable_lengths) - v_before) / (2 * dt)
    e3 = np.array([0.0, 0.0, 1.0])
    weight0 = system.payload_mass * GRAVITY * e3
    np.testing.assert_allclose(system.payload_mass * a0, (tension[:, None] * q).sum(axis=0) - weight0, atol=1e-5)
    for i, uav in enumerate(system.uavs):
        force = f[i] * r[i][:, 2] - uav.mass * GRAVITY * e3 - tension[i] * q[i]
        np.testing.assert_allclose(uav.mass * a[i], force, atol=1e-5)
    assert np.all(tension > 0.0)


def test_thrust_off_makes_cable_slack_and_is_reported(system):
    s = hover_state(system, np.zeros(3))
    dyn = CascadedDynamics(system, s, 0.001)
    f = hover_equilibrium(system).thrusts.copy()
    f[0] = 0.0
    rep = dyn.step(f, np.zeros((system.n, 3)), steps=5)
    assert rep.slack[0] and not rep.slack[1:].any()
    assert rep.min_tensions[0] < 0.0
    assert rep.new_slack_events == 1 and dyn.slack_events == 1
    dyn.step(f, np.zeros((system.n, 3)), steps=5)
    assert dyn.slack_events == 1  # still slack: not a new event


def test_a_tension_at_the_slack_threshold_counts_as_slack(system):
    """slack is T_min <= slack_threshold: a threshold set to exactly a step's smallest tension flags that cable, the
    next float below it does not (the same step from the same state, so the tensions are bit for bit the same)."""
    f = hover_equilibrium(system).thrusts * np.array([0.9, 1.0, 1.1])

    def step(threshold: float):
        dyn = CascadedDynamics(system, hover_state(system, np.zeros(3)), 0.001, slack_threshold=threshold)
        return dyn.step(f, np.zeros((system.n, 3)), steps=3)

    t_min = step(-np.inf).min_tensions
    assert np.all(t_min > 0.0) and len(set(t_min)) == system.n
    at = step(t_min[1])
    assert at.slack.tolist() == [bool(t <= t_min[1]) for t in t_min] and at.slack[1]
    assert not step(np.nextafter(t_min[1], -np.inf)).slack[1]


def test_a_ticks_largest_tension_is_taken_over_every_physics_step(system):
    """max_tensions is the largest tension at any physics step of the tick, not only at its end: with UAV 1's
    thrust halved its cable's tension falls through the tick (7.4615 to 7.4612 N), so its largest is the first
    step's, to the bit."""
    dyn = CascadedDynamics(system, hover_state(system, np.zeros(3)), 0.001)
    f = hover_equilibrium(system).thrusts * np.array([0.5, 1.0, 1.0])
    first = dyn.tensions(f, np.zeros((system.n, 3)))
    rep = dyn.step(f, np.zeros((system.n, 3)), steps=5)
    assert rep.max_tensions[0] == first[0] and rep.tensions[0] < first[0] - 1e-4


def test_thrust_saturates_at_max_thrust(system):
    f_max = np.array([u.max_thrust for u in system.uavs])
    a, b = hover_state(system, np.zeros(3)), hover_state(system, np.zeros(3))
    rep = CascadedDynamics(system, a, 0.001).step(f_max + 50.0, np.zeros((system.n, 3)), steps=100)
    CascadedDynamics(system, b, 0.001).step(f_max, np.zeros((system.n, 3)), steps=100)
    assert rep.saturated.all()
    np.testing.assert_array_equal(a.y, b.y)


def test_steady_wind_changes_momentum_by_its_impulse(system):
    s = tumbling_state(system.n, seed=7)
    wind = Wind(steady=np.array([2.0, -1.0, 0.5]), uav_scale=0.2)
    dyn = CascadedDynamics(system, s, 0.001, gravity=0.0, wind=wind)
    p0 = linear_momentum(s, system)
    dyn.step(np.zeros(system.n), np.zeros((system.n, 3)), steps=2000)
    total_force = wind.steady * (1.0 + system.n * wind.uav_scale)
    np.testing.assert_allclose(linear_momentum(s, system) - p0, total_force * 2.0, atol=1e-9)


def test_uav_attitude_obeys_euler_with_a_full_inertia_and_a_disturbance_moment(system):
    """J_i dOmega_i = M_i + d_i - Omega_i x J_i Omega_i for each UAV (eq. of Lee's model), with an inertia that has
    products of inertia and a disturbance moment d_i: the tested missions have diagonal inertias and no moment
    disturbance, where a wrong off-diagonal term or the disturbance's sign would not show."""
    s = tumbling_state(system.n, seed=8, speed=1.3)
    dyn = CascadedDynamics(system, s, 1e-3)
    m0, j0, rho, m, lengths, _, _, g = dyn.model_constants()
    rng = np.random.default_rng(9)
    a = 0.2 * rng.normal(size=(system.n, 3, 3))
    j = np.ascontiguousarray(a @ a.transpose(0, 2, 1) + 0.05 * np.eye(3))  # SPD, every product of inertia nonzero
    moments, disturbance = rng.normal(size=(system.n, 3)), 0.4 * rng.normal(size=(system.n, 3))
    thrusts = hover_equilibrium(system).thrusts
    dy, tensions, z3 = np.empty_like(s.y), np.empty(system.n), np.zeros(3)
    derivative(s.y, dy, tensions, m0, j0, rho, m, lengths, j, np.linalg.inv(j), g, thrusts, moments, z3, z3,
               np.zeros((system.n, 3)), disturbance)
    for i in range(system.n):
        w = s.uav_omegas[i]
        o = PAYLOAD_SIZE + CABLE_SIZE * i + OM
        expected = np.linalg.solve(j[i], moments[i] + disturbance[i] - np.cross(w, j[i] @ w))
        np.testing.assert_allclose(dy[o:o + 3], expected, rtol=1e-12, atol=1e-12)
