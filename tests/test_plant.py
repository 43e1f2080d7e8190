"""The plant's compiled controller period equals its parts (autopilot ticks, then physics steps) run one by one."""

from __future__ import annotations

import dataclasses

import numpy as np

from cable_lift_common.so3 import exp_so3
from sim_bridge.autopilot import AttitudeAutopilot
from sim_bridge.dynamics import CascadedDynamics, Wind
from sim_bridge.plant import Plant

from dynamics_helpers import tumbling_state


def _step_by_step(plant: Plant, dyn: CascadedDynamics, ap: AttitudeAutopilot) -> tuple[np.ndarray, ...]:
    """One controller period from the parts: what Plant.advance must reproduce bit for bit."""
    n = dyn.system.n
    t_min, t_max = np.full(n, np.inf), np.full(n, -np.inf)
    slack, saturated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    ticks = 0
    for _ in range(plant.n_ap):
        f, m = ap.update(dyn.state.uav_rotations, dyn.state.uav_omegas)
        rep = dyn.step(f, m, plant.n_phys)
        t_min, t_max = np.minimum(t_min, rep.min_tensions), np.maximum(t_max, rep.max_tensions)
        slack |= rep.slack
        saturated |= rep.saturated
        ticks += bool(rep.saturated.any())
    return t_min, t_max, slack, saturated, ticks


def test_compiled_period_equals_autopilot_and_physics_step_by_step(quick_mission):
    sim = dataclasses.replace(quick_mission.spec.simulation, wind_force=(1.5, -0.5, 0.2), wind_gust=(0.8, 0.3, 0.0),
                              wind_gust_period_s=0.7)
    mission = dataclasses.replace(quick_mission, spec=dataclasses.replace(quick_mission.spec, simulation=sim))
    sysp = mission.system
    rng = np.random.default_rng(3)
    start = tumbling_state(sysp.n, seed=11, speed=0.5)
    plant = Plant(mission, start.copy())
    ref_dyn = CascadedDynamics(sysp, start.copy(), plant.dynamics.dt,
                               wind=Wind(np.array(sim.wind_force), np.array(sim.wind_gust), sim.wind_gust_period_s,
                                         sim.wind_uav_scale))
    ref_ap = AttitudeAutopilot(plant.autopilot.inertias, sim.attitude_k_r, sim.attitude_k_omega, sim.attitude_rate_hz)
    max_thrust = np.array([u.max_thrust for u in sysp.uavs])
    assert plant.n_ap > 1 and plant.n_phys > 1  # the test means something only if both loops loop
    saw_clipping = False
    for period in range(40):
        rotations = np.array([exp_so3(rng.normal(scale=0.3, size=3)) for _ in range(sysp.n)])
        thrusts = max_thrust * rng.uniform(0.2, 1.3, sysp.n)  # some above max_thrust: clipped
        if period % 7 == 3:
            thrusts = np.zeros(sysp.n) + max_thrust * (rng.uniform(size=sysp.n) < 0.3)  # cables may go slack
        rates = rng.normal(scale=0.5, size=(sysp.n, 3)) if period % 2 else None
        plant.set_targets(rotations, thrusts, rates)
        ref_ap.set_target(rotations, thrusts, rates)
        rep = plant.advance()
        t_min, t_max, slack, saturated, ticks = _step_by_step(plant, ref_dyn, ref_ap)
        np.testing.assert_array_equal(plant.state.y, ref_dyn.state.y)
        np.testing.assert_array_equal(rep.min_tensions, t_min)
        np.testing.assert_array_equal(rep.max_tensions, t_max)
        np.testing.assert_array_equal(rep.slack, slack)
        np.testing.assert_array_equal(rep.saturated, saturated)
        assert rep.saturated_ticks == ticks
        assert plant.dynamics.t == ref_dyn.t and plant.dynamics.slack_events == ref_dyn.slack_events
        saw_clipping |= bool(saturated.any())
    assert saw_clipping and plant.dynamics.slack_events > 0  # saturation and slack were both exercised
