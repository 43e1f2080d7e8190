"""The in-process closed loop: dynamics, UAV attitude loops and the centralized controller at their own rates.

Physics steps every `physics_dt`; each autopilot tick (attitude_rate_hz) holds M_i and
f_i for an integer number of physics steps; each controller tick (controller rate_hz)
latches new attitude targets for an integer number of autopilot ticks. The onboard
estimate is the true state (perfect sensing); cable states are still inferred from
UAV and payload states by the controller, as onboard. With a RunWriter, every tick's
GroundTruth and ControlOutput go into the run's MCAP as the sim bridge and the onboard
publish them (tick 0 is the release, mission time t), so a review reads both runs alike.
"""

from __future__ import annotations

import time

import numpy as np

from cable_lift_common.flight import FlightLog
from cable_lift_common.flight.run_writer import RunWriter
from cable_lift_common.mission import Mission
from cable_lift_common.reference import PayloadReference, PayloadSetpoint
from cable_lift_common.vec_kernels import quats_of_rots
from cable_lift_common.wire import topics
from cable_lift_common.wire.messages import encode_batch
from onboard.control_message import control_output
from onboard.controller import CentralizedController, SystemEstimate
from onboard.controller.geometric import ControlOutput
from sim_bridge.dynamics import SystemState
from sim_bridge.initial_state import initial_state
from sim_bridge.plant import PeriodReport, Plant
from sim_bridge.truth_message import ground_truth

Bodies = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # SystemState.bodies: (p, v, R, omega), UAVs first


def estimate(s: SystemState, mission: Mission, bodies: Bodies | None = None) -> SystemEstimate:
    """The onboard estimate from the true state (perfect sensing); `bodies`: this state's, once computed."""
    sysp = mission.system
    p, v, _, _ = bodies if bodies is not None else s.bodies(sysp.attach_points, sysp.cable_lengths)
    return SystemEstimate(s.payload_position.copy(), s.payload_velocity.copy(), s.payload_rotation.copy(),
                          s.payload_omega.copy(), p[:-1], v[:-1], s.uav_rotations.copy(), s.uav_omegas.copy())


class TickLog:
    """Each tick's GroundTruth and ControlOutput into a RunWriter, in batches of BATCH_TICKS as published."""

    def __init__(self, writer: RunWriter) -> None:
        self.truth_handler = writer.stream_handler(topics.TRUTH)
        self.control_handler = writer.stream_handler(topics.CONTROL)
        self.truth: list[bytes] = []
        self.control: list[bytes] = []

    def tick(self, k: int, t: float, plant: Plant, bodies: Bodies, tensions: np.ndarray, sp: PayloadSetpoint,
             out: ControlOutput, est: SystemEstimate, ctrl: CentralizedController, report: PeriodReport | None,
             last: bool) -> None:
        """Tick k's messages at t (after its commands, before the plant moves on)."""
        p, v, r, _ = bodies
        self.truth.append(ground_truth(t, k, True, plant.state, p, v, quats_of_rots(r), tensions,
                                       plant.autopilot.thrust.copy(), report, plant.dynamics.slack_events,
                                       plant.saturated_ticks))
        self.control.append(control_output(t, k, t, "done" if last else "track", sp, out,
                                           ctrl.position_error_integral, est))
        if len(self.truth) >= topics.BATCH_TICKS or last:
            self.truth_handler(encode_batch("GroundTruthBatch", t, self.truth))
            self.control_handler(encode_batch("ControlOutputBatch", t, self.control))
            self.truth, self.control = [], []

    def flush(self, t: float) -> None:
        """Write the messages of a batch cut short (the loop stopped early)."""
        if self.truth:
            self.truth_handler(encode_batch("GroundTruthBatch", t, self.truth))
            self.control_handler(encode_batch("ControlOutputBatch", t, self.control))
            self.truth, self.control = [], []


def _log_diverged(log: dict[str, list], t: float, s: SystemState, sp: PayloadSetpoint, n: int) -> None:
    """The sample of a non-finite state: the state as it is, NaN where a command or a derived value would be."""
    nan3, nan33 = np.full((n, 3), np.nan), np.full((n, 3, 3), np.nan)
    for key, value in (("t", t), ("p", s.payload_position.copy()), ("r", s.payload_rotation.copy()),
                       ("rp", sp.position), ("rr", sp.rotation), ("q", s.cable_directions.copy()), ("qd", nan3),
                       ("ur", s.uav_rotations.copy()), ("urd", nan33), ("ux", nan3), ("ten", np.full(n, np.nan))):
        log[key].append(value)


def run_closed_loop(mission: Mission, reference: PayloadReference, duration: float | None = None,
                    state: SystemState | None = None, writer: RunWriter | None = None) -> FlightLog:
    """Fly the reference (plus settle_time_s) from `state` (default: initial_state) and log it (also into
    `writer`'s MCAP when given).

    A state that turns non-finite (the simulation diverged) ends the flight at that tick: its sample is logged
    with the state as it is and NaN commands, UAV positions and tensions, and the metrics report it
    (flight_failures); the controller never sees it.
    """
    sysp, sim, ctl = mission.system, mission.spec.simulation, mission.spec.controller
    s = state or initial_state(mission, reference.sample(0.0))
    plant = Plant(mission, s)
    ctrl = CentralizedController(sysp, ctl)
    total = reference.duration + sim.settle_time_s if duration is None else duration
    ticks = int(round(total * ctl.rate_hz))
    n = sysp.n
    log = {k: [] for k in ("t", "p", "r", "rp", "rr", "q", "qd", "ur", "urd", "ux", "ten")}
    t_min, t_max = np.full(n, np.inf), np.full(n, -np.inf)
    tick_log = TickLog(writer) if writer is not None else None
    report = None
    plant.load_kernels()
    CentralizedController(sysp, ctl).step(estimate(s, mission), PayloadSetpoint.hover(s.payload_position.copy(),
                                                                                        np.full(n, 1.0)))
    wall0 = time.perf_counter()
    for k in range(ticks + 1):
        t = plant.dynamics.t
        sp = reference.sample(t)
        if not np.isfinite(s.y).all():
            _log_diverged(log, t, s, sp, n)
            if tick_log is not None:
                tick_log.flush(t)
            break
        bodies = s.bodies(sysp.attach_points, sysp.cable_lengths)  # once a tick: estimate and logs
        est = estimate(s, mission, bodies)
        out = ctrl.step(est, sp)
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
        tensions = plant.tensions()  # under the commands just set
        log["ux"].append(bodies[0][:-1])
        log["ten"].append(tensions)
        if tick_log is not None:
            tick_log.tick(k, t, plant, bodies, tensions, sp, out, est, ctrl, report, k == ticks)
        if k == ticks:
            break
        rep = report = plant.advance()
        np.minimum(t_min, rep.min_tensions, out=t_min)
        np.maximum(t_max, rep.max_tensions, out=t_max)
    wall = time.perf_counter() - wall0
    a = {k: np.array(v) for k, v in log.items()}
    return FlightLog(a["t"], a["p"], a["r"], a["rp"], a["rr"], a["q"], a["qd"], a["ur"], a["urd"], a["ux"], a["ten"],
                     t_min, t_max, plant.dynamics.slack_events, plant.saturated_ticks, wall)
