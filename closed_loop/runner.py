"""The in-process closed loop: dynamics, UAV attitude loops and the centralized controller at their own rates.

Physics steps every `physics_dt`; each autopilot tick (attitude_rate_hz) holds M_i and
f_i for an integer number of physics steps; each controller tick (controller rate_hz)
latches new attitude targets for an integer number of autopilot ticks. The onboard
estimate is the true state (perfect sensing); cable states are still inferred from
UAV and payload states by the controller, as onboard.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from cable_lift_common.mission import Mission
from cable_lift_common.reference import PayloadReference, PayloadSetpoint
from cable_lift_common.so3 import Array, exp_so3, normalize
from cable_lift_common.system_model import E3, GRAVITY
from onboard.controller import CentralizedController, SystemEstimate, attitude_from_thrust
from sim_bridge.autopilot import AttitudeAutopilot
from sim_bridge.dynamics import CascadedDynamics, SystemState, Wind


@dataclass
class FlightLog:
    """Samples at the controller rate, plus tension extremes over every physics step."""

    t: Array  # (K,)
    position: Array  # (K, 3)
    rotation: Array  # (K, 3, 3)
    ref_position: Array  # (K, 3)
    ref_rotation: Array  # (K, 3, 3)
    cable_directions: Array  # (K, n, 3)
    cable_directions_desired: Array  # (K, n, 3)
    uav_rotations: Array  # (K, n, 3, 3)
    uav_rotations_desired: Array  # (K, n, 3, 3)
    uav_positions: Array  # (K, n, 3)
    tensions: Array  # (K, n) at the sample instants, under the thrust commanded there
    min_tensions: Array  # (n,) over every physics step
    max_tensions: Array  # (n,)
    slack_events: int
    saturated_ticks: int  # autopilot ticks in which some thrust was clipped
    wall_time_s: float


def _ratio(a: float, b: float, what: str) -> int:
    """a / b as a positive integer, or ValueError when the rates do not nest."""
    k = int(round(a / b))
    if k < 1 or abs(k * b - a) > 1e-9 * a:
        raise ValueError(f"{what}: {a} is not an integer multiple of {b}")
    return k


def initial_state(mission: Mission, reference: PayloadReference) -> SystemState:
    """The reference's first setpoint in hover, plus the mission's initial position and cable errors."""
    sysp, sim = mission.system, mission.spec.simulation
    sp = reference.sample(0.0)
    s = SystemState.zeros(sysp.n)
    s.payload_position[:] = sp.position + np.array(sim.initial_position_error)
    s.payload_velocity[:] = sp.velocity
    s.payload_rotation[:] = sp.rotation
    q = normalize(sp.cable_forces)
    tilt = np.deg2rad(sim.initial_cable_error_deg)
    for i in range(sysp.n):
        # tilt each cable about a horizontal axis whose azimuth is spread evenly over the cables
        az = 2.0 * np.pi * i / sysp.n
        axis = np.cross(q[i], [np.cos(az), np.sin(az), 0.0])
        axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-9 else np.array([1.0, 0.0, 0.0])
        q[i] = exp_so3(tilt * axis) @ q[i]
    s.cable_directions[:] = q
    thrust = sysp.uav_masses[:, None] * GRAVITY * E3 + np.linalg.norm(sp.cable_forces, axis=1)[:, None] * q
    s.uav_rotations[:] = attitude_from_thrust(thrust)[0]
    return s


def estimate(s: SystemState, mission: Mission) -> SystemEstimate:
    """The onboard estimate from the true state (perfect sensing)."""
    sysp = mission.system
    return SystemEstimate(s.payload_position.copy(), s.payload_velocity.copy(), s.payload_rotation.copy(),
                          s.payload_omega.copy(), s.uav_positions(sysp.attach_points, sysp.cable_lengths),
                          s.uav_velocities(sysp.attach_points, sysp.cable_lengths), s.uav_rotations.copy(),
                          s.uav_omegas.copy())


def _load_kernels(mission: Mission, s: SystemState, ap: AttitudeAutopilot) -> None:
    """Call every compiled kernel once on throwaway copies, so numba's one-off loading is not timed."""
    sysp = mission.system
    CascadedDynamics(sysp, s.copy(), mission.spec.simulation.physics_dt).step(np.zeros(sysp.n), np.zeros((sysp.n, 3)),
                                                                              0)
    ap.update(s.uav_rotations, s.uav_omegas)
    sp = PayloadSetpoint.hover(s.payload_position.copy(), np.full(sysp.n, 1.0))
    CentralizedController(sysp, mission.spec.controller).step(estimate(s, mission), sp)


def run_closed_loop(mission: Mission, reference: PayloadReference, duration: float | None = None,
                    state: SystemState | None = None) -> FlightLog:
    """Fly the reference (plus settle_time_s) from `state` (default: initial_state) and log it."""
    sysp, sim, ctl = mission.system, mission.spec.simulation, mission.spec.controller
    dt = sim.physics_dt
    n_phys = _ratio(1.0 / sim.attitude_rate_hz, dt, "autopilot period / physics step")
    n_ap = _ratio(1.0 / ctl.rate_hz, n_phys * dt, "controller period / autopilot period")
    wind = Wind(np.array(sim.wind_force), np.array(sim.wind_gust), sim.wind_gust_period_s, sim.wind_uav_scale)
    s = state or initial_state(mission, reference)
    dyn = CascadedDynamics(sysp, s, dt, wind=wind)
    ap = AttitudeAutopilot(np.array([u.inertia for u in sysp.uavs]), sim.attitude_k_r, sim.attitude_k_omega,
                           sim.attitude_rate_hz)
    ctrl = CentralizedController(sysp, ctl)
    total = reference.duration + sim.settle_time_s if duration is None else duration
    ticks = int(round(total * ctl.rate_hz))
    n = sysp.n
    log = {k: [] for k in ("t", "p", "r", "rp", "rr", "q", "qd", "ur", "urd", "ux", "ten")}
    t_min, t_max = np.full(n, np.inf), np.full(n, -np.inf)
    saturated = 0
    _load_kernels(mission, s, ap)
    wall0 = time.perf_counter()
    for k in range(ticks + 1):
        t = dyn.t
        sp = reference.sample(t)
        out = ctrl.step(estimate(s, mission), sp)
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
        log["ten"].append(dyn.tensions(out.thrusts, np.zeros((n, 3))))
        if k == ticks:
            break
        ap.set_target(out.rotations, out.thrusts, out.body_rates)
        for _ in range(n_ap):
            f, m = ap.update(s.uav_rotations, s.uav_omegas)
            rep = dyn.step(f, m, n_phys)
            np.minimum(t_min, rep.min_tensions, out=t_min)
            np.maximum(t_max, rep.max_tensions, out=t_max)
            saturated += bool(rep.saturated.any())
    wall = time.perf_counter() - wall0
    a = {k: np.array(v) for k, v in log.items()}
    return FlightLog(a["t"], a["p"], a["r"], a["rp"], a["rr"], a["q"], a["qd"], a["ur"], a["urd"], a["ux"], a["ten"],
                     t_min, t_max, dyn.slack_events, saturated, wall)
