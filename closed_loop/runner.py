"""The in-process closed loop: dynamics, UAV attitude loops and the centralized controller at their own rates.

Physics steps every `physics_dt`; each autopilot tick (attitude_rate_hz) holds M_i and
f_i for an integer number of physics steps; each controller tick (controller rate_hz)
latches new attitude targets for an integer number of autopilot ticks. The onboard
estimate is the true state (perfect sensing); cable states are still inferred from
UAV and payload states by the controller, as onboard.
"""

from __future__ import annotations

import time

import numpy as np

from cable_lift_common.flight import FlightLog
from cable_lift_common.mission import Mission
from cable_lift_common.reference import PayloadReference, PayloadSetpoint
from onboard.controller import CentralizedController, SystemEstimate
from sim_bridge.dynamics import SystemState
from sim_bridge.initial_state import initial_state
from sim_bridge.plant import Plant


def estimate(s: SystemState, mission: Mission) -> SystemEstimate:
    """The onboard estimate from the true state (perfect sensing)."""
    sysp = mission.system
    return SystemEstimate(s.payload_position.copy(), s.payload_velocity.copy(), s.payload_rotation.copy(),
                          s.payload_omega.copy(), s.uav_positions(sysp.attach_points, sysp.cable_lengths),
                          s.uav_velocities(sysp.attach_points, sysp.cable_lengths), s.uav_rotations.copy(),
                          s.uav_omegas.copy())


def run_closed_loop(mission: Mission, reference: PayloadReference, duration: float | None = None,
                    state: SystemState | None = None) -> FlightLog:
    """Fly the reference (plus settle_time_s) from `state` (default: initial_state) and log it."""
    sysp, sim, ctl = mission.system, mission.spec.simulation, mission.spec.controller
    s = state or initial_state(mission, reference.sample(0.0))
    plant = Plant(mission, s)
    ctrl = CentralizedController(sysp, ctl)
    total = reference.duration + sim.settle_time_s if duration is None else duration
    ticks = int(round(total * ctl.rate_hz))
    n = sysp.n
    log = {k: [] for k in ("t", "p", "r", "rp", "rr", "q", "qd", "ur", "urd", "ux", "ten")}
    t_min, t_max = np.full(n, np.inf), np.full(n, -np.inf)
    plant.load_kernels()
    CentralizedController(sysp, ctl).step(estimate(s, mission), PayloadSetpoint.hover(s.payload_position.copy(),
                                                                                        np.full(n, 1.0)))
    wall0 = time.perf_counter()
    for k in range(ticks + 1):
        t = plant.dynamics.t
        sp = reference.sample(t)
        out = ctrl.step(estimate(s, mission), sp)
        plant.set_targets(out.rotations, out.thrusts, out.body_rates)
        log["t"].append(t)
        log["p"].append(s.payload_position.copy())
        log["r"].append(s.payload_rotation.copy())
        log["rp"].append(sp.position)
        log["rr"].append(sp.rotation)
        log["q"].append(s.cable_directions.copy())
        log["qd"].append(out.cable_directions_desired)
        log["ur"].append(s.uav_rotations.copy())
        log["urd"].append(out.rotations)
        log["ux"].append(s.uav_positions(sysp.attach_points, sysp.cable_lengths))
        log["ten"].append(plant.tensions())
        if k == ticks:
            break
        rep = plant.advance()
        np.minimum(t_min, rep.min_tensions, out=t_min)
        np.maximum(t_max, rep.max_tensions, out=t_max)
    wall = time.perf_counter() - wall0
    a = {k: np.array(v) for k, v in log.items()}
    return FlightLog(a["t"], a["p"], a["r"], a["rp"], a["rr"], a["q"], a["qd"], a["ur"], a["urd"], a["ux"], a["ten"],
                     t_min, t_max, plant.dynamics.slack_events, plant.saturated_ticks, wall)
