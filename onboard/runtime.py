"""The onboard process loop: vehicles' and payload's telemetry in over MAVLink, attitude targets out.

It listens on each vehicle's offboard port and the payload tracker's, builds the estimate of a
tick from its ODOMETRY messages, steps the mission sequence (onboard.sequence) and the centralized
controller, and answers every vehicle with SET_ATTITUDE_TARGET echoing the tick's stamp. The
setpoint stream and commands arrive over zenoh (queries), status, controller outputs and events
leave over zenoh. In lockstep, a tick whose setpoint has not arrived waits for it (the ground
station keeps the stream `setpoint_lead_s` ahead), so the flight never depends on upload timing;
in real time it holds the last setpoint at zero velocity, with the mission clock stopped, and counts
an underrun.

Failsafes (docs/design.md, "Faults"): a vehicle whose ODOMETRY is missing is flown on its held
estimate; missing longer than `telemetry_loss_s`, or a vehicle seen leaving OFFBOARD, puts the
sequence into its failsafe (hold, then a coordinated descent). A lost ground station (its liveliness
token gone) is not waited for: the onboard flies what is buffered, brakes to rest where it ends
(PAUSED), resumes when the ground station is back, and enters the failsafe after `ground_loss_s`.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np
import zenoh

from cable_lift_common.errors import RuntimeFailure
from cable_lift_common.fault_injection import SelfFaults
from cable_lift_common.frames import normalized_thrust, wire_quats_of_rots
from cable_lift_common.mission import Mission
from cable_lift_common.process_signals import ReadyWaiter, Waker, run_until_stopped
from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.so3 import rotation_error_angle
from cable_lift_common.system_model import hover_equilibrium
from cable_lift_common.vec_kernels import quats_of_rots
from cable_lift_common.wire import mavlink as mav
from cable_lift_common.wire import topics
from cable_lift_common.wire.messages import decode, encode, encode_batch
from cable_lift_common.wire.ports import PAYLOAD_SLOT, PortMap, ground_station_endpoints
from cable_lift_common.wire.zenoh_session import PLAIN, ZenohAccess, open_session, reliable_publisher

from .control_message import control_output
from .controller import CentralizedController, SystemEstimate
from .controller.geometric import ControlOutput
from .sequence import FLYING, MissionSequence, State, TickPlan, VehicleView
from .setpoint_buffer import SetpointBuffer
from .setpoint_limits import SetpointLimits
from .telemetry import USED, AssembledTick, TickAssembler, VehicleLinkState, estimate_from

PROCESS = "onboard"
STATUS_RATE_HZ = 10.0
ANNOUNCE_S = 0.5  # wall period of the HEARTBEAT that tells the bridge the onboard is up, before tick 0
SETPOINT_WAIT_S = 30.0  # lockstep: longest wall wait for a setpoint before holding (an underrun)
LANDING_MARGIN_M = 0.1  # the descent stops when the system's sphere (r_min) is this far above the floor


@dataclass(frozen=True)
class OnboardOptions:
    """How this onboard process runs (from the command line)."""

    lockstep: bool = True
    ports: PortMap = PortMap()
    zenoh_endpoint: str = ""
    vehicle_host: str = "127.0.0.1"
    bind_host: str = "127.0.0.1"
    drop_chunks: frozenset[int] = frozenset()
    signing_key: bytes | None = None  # MAVLink 2 signing (mavlink_signing); None: unsigned (--no-signing)
    zenoh_access: ZenohAccess = PLAIN  # TLS identity and router (zenoh_session); PLAIN: tcp, no ACL


class Onboard:
    """Links, buffer, sequence and controller of the onboard computer."""

    def __init__(self, mission: Mission, opts: OnboardOptions) -> None:
        self.mission, self.opts = mission, opts
        sysp, ctl, rt = mission.system, mission.spec.controller, mission.spec.runtime
        self.n, self.rate = sysp.n, float(ctl.rate_hz)
        self.status_every = max(1, int(round(self.rate / STATUS_RATE_HZ)))
        self.max_thrust = [u.max_thrust for u in sysp.uavs]
        self.links: list[mav.UdpLink] = []
        try:
            for k in range(self.n):
                self.links.append(mav.UdpLink(mav.ONBOARD_SYSTEM, mav.ONBOARD_COMPONENT,
                                              (opts.bind_host, opts.ports.offboard(k)),
                                              (opts.vehicle_host, opts.ports.vehicle_offboard_local(k)),
                                              key=opts.signing_key, link_id=k % 256))
            self.tracker = mav.UdpLink(mav.ONBOARD_SYSTEM, mav.ONBOARD_COMPONENT,
                                       (opts.bind_host, opts.ports.offboard(PAYLOAD_SLOT)), key=opts.signing_key,
                                       link_id=PAYLOAD_SLOT % 256)
        except OSError as exc:
            for link in self.links:
                link.close()
            raise RuntimeFailure(f"onboard: {exc}") from None
        self.vehicles = [VehicleLinkState(mav.vehicle_system_id(k)) for k in range(self.n)]
        # lockstep: the bridge sends tick k + 1 only once tick k is answered, so a stamp further ahead is forged
        self.assembler = TickAssembler(self.n, math.ceil(1e6 / self.rate)) if opts.lockstep else TickAssembler(self.n)
        self.buffer = SetpointBuffer(self.n, SetpointLimits.of(mission))
        self.buffer.drop_once = set(opts.drop_chunks)
        self.sequence = MissionSequence(sysp, self.rate, rt.hover_stream_s, mission.spec.simulation.settle_time_s,
                                        mission.limits.v_max, mission.limits.a_max, self.landing_target,
                                        rt.failsafe_hold_s, self._coverage)
        self.self_faults = SelfFaults(mission.spec.faults, PROCESS)
        self.telemetry_held = [0] * self.n
        self.hover_offsets = sysp.attach_points + sysp.cable_lengths[:, None] * np.array([0.0, 0.0, 1.0])
        self.controller = CentralizedController(sysp, ctl)
        self.underruns = 0
        self.ticks = 0
        self._started = threading.Event()
        self._stop = threading.Event()
        self._waker = Waker()
        self._ready = ReadyWaiter(self._waker, [(link.sock, k) for k, link in enumerate(self.links)]
                                  + [(self.tracker.sock, PAYLOAD_SLOT)])
        self._lock = threading.Lock()
        self._wall0, self._cpu0 = time.perf_counter(), time.process_time()
        self.t = 0.0
        self._ground_up = threading.Event()  # the ground station's liveliness token is there (or was never gone)
        self._ground_up.set()
        self._ground_lost_t: float | None = None  # simulated time the lost ground station was first missed
        self._control_batch: list[bytes] = []
        self._open_zenoh()

    # ------------------------------------------------------------------ zenoh side
    def _open_zenoh(self) -> None:
        self.session = open_session(connect=ground_station_endpoints(self.opts.zenoh_endpoint),
                                    access=self.opts.zenoh_access)
        self.pub_control = reliable_publisher(self.session, topics.CONTROL)
        self.pub_status = reliable_publisher(self.session, topics.STATUS)
        self.pub_events = reliable_publisher(self.session, topics.ONBOARD_EVENTS)
        self.q_setpoints = self.session.declare_queryable(topics.SETPOINT_UPLOAD, self._on_chunk)
        self.q_commands = self.session.declare_queryable(topics.ONBOARD_COMMAND, self._on_command)
        self.token = self.session.liveliness().declare_token(topics.alive_key(PROCESS))
        self.ground_watch = self.session.liveliness().declare_subscriber(topics.alive_key("ground_station"),
                                                                         self._on_ground_station)

    def _on_ground_station(self, sample) -> None:
        """The ground station's token went (its link is lost: stop waiting for setpoints) or came back."""
        if sample.kind == zenoh.SampleKind.DELETE and self._ground_up.is_set():
            self._ground_up.clear()
            self.buffer.wake()
            self.event("ground_station_lost", "the ground station's zenoh link is lost: flying the buffered stream "
                       f"({max(self.buffer.covered_until, 0.0):.2f} s), then waiting at its end", "warning")
        elif sample.kind == zenoh.SampleKind.PUT and not self._ground_up.is_set():
            self._ground_up.set()
            self.event("ground_station_back", "the ground station's zenoh link is back")

    def _on_chunk(self, query) -> None:
        refused = self.buffer.refused
        ack = self.buffer.add(query.payload.to_bytes() if query.payload is not None else b"")
        if self.buffer.refused != refused:
            self.event("chunk_refused", f"refused a setpoint chunk ({self.buffer.last_refusal}); it is never "
                       "flown: the flight holds where the stream stops", "error")
        if ack is not None:
            query.reply(query.key_expr, ack)

    def _on_command(self, query) -> None:
        try:
            req = decode("CommandRequest", query.payload.to_bytes())
        except Exception:
            query.reply(query.key_expr, encode("CommandReply", accepted=False, reason="not a CommandRequest"))
            return
        accepted, reason = self.command(req.name, req.trajectory_id, req.reason)
        query.reply(query.key_expr, encode("CommandReply", accepted=accepted, reason=reason))

    def command(self, name: str, trajectory_id: str, why: str = "") -> tuple[bool, str]:
        """start | abort | land | failsafe | stop: (accepted, reason)."""
        with self._lock:
            state = self.sequence.state
            if name == "start":
                if state != State.IDLE:
                    return False, f"already started (state {state.value})"
                if trajectory_id != self.buffer.trajectory_id:
                    return False, (f"trajectory {trajectory_id!r} is not the buffered one "
                                   f"({self.buffer.trajectory_id or 'none yet'}); upload it first")
                lead = min(self.mission.spec.runtime.setpoint_lead_s, self.buffer.duration)
                if not self.buffer.covers(lead):
                    return False, (f"only {max(self.buffer.covered_until, 0.0):.2f} s of the stream buffered; "
                                   f"upload at least {lead:.2f} s first")
                self.sequence.start(self.buffer.duration)
                self._started.set()
                self._waker.wake()
                return True, f"starting: {self.buffer.duration:.2f} s trajectory"
            if name in ("abort", "land"):
                if state not in FLYING - {State.LANDED}:
                    return False, f"not flying (state {state.value})"
                if name == "land":
                    end, why = self.landing_target(self.sequence.last_setpoint.position)
                    if end is None:
                        return False, why
                self.sequence.pending = name
                return True, f"{name} at the next tick"
            if name == "failsafe":
                if state not in FLYING:
                    return False, f"not flying (state {state.value})"
                self._failsafe_locked(f"the ground station: {why or 'no reason given'}")
                return True, "failsafe at the next tick"
            if name == "stop":
                self.stop()
                return True, "stopping"
            return False, f"unknown command {name!r}; the onboard takes: start, abort, land, failsafe, stop"

    def _coverage(self) -> float:
        """Mission time the buffered stream reaches (infinite once complete: the end is held)."""
        return np.inf if self.buffer.complete else self.buffer.covered_until

    def landing_target(self, position: np.ndarray) -> tuple[np.ndarray | None, str]:
        """Straight down until the system's sphere of radius r_min is LANDING_MARGIN_M above the floor (there is no
        ground contact model, and the UAVs hang above the payload), if the whole descent keeps clearance r_min."""
        m = self.mission
        bottom = m.world.lower[2] + m.r_min + LANDING_MARGIN_M
        end = np.array([position[0], position[1], min(position[2], bottom)])
        clearance = m.world.segment_clearance(position, end)
        if clearance < m.r_min:
            return None, (f"the descent to z = {end[2]:.2f} m passes {clearance:.2f} m from an obstacle or wall "
                          f"(r_min {m.r_min:.2f} m)")
        return end, f"descending to z = {end[2]:.2f} m"

    def event(self, kind: str, text: str, level: str = "info") -> None:
        """Publish an event on zenoh."""
        self.pub_events.put(encode("Event", t=self.t, source=PROCESS, level=level, kind=kind, text=text))

    def stop(self) -> None:
        """End the loop (thread- and signal-safe), also from inside a wait for setpoints."""
        self._stop.set()
        self._waker.wake()
        self.buffer.wake()

    # ------------------------------------------------------------------ MAVLink in
    def receive(self, timeout: float) -> None:
        """Wait up to `timeout` s and handle every datagram waiting."""
        ready = self._ready.wait(timeout)
        now = time.perf_counter()
        for k in ready:
            if k == PAYLOAD_SLOT:
                for frame in self.tracker.receive():  # only what is acted on is checked (signing costs)
                    if mav.frame_message_id(frame) == mav.MSG_ID["ODOMETRY"] and not self._refused(
                            self.tracker, "the tracker", frame):
                        decoded = self.tracker.decode(frame)
                        if decoded is not None:
                            self.assembler.add(-1, *mav.odometry_row(decoded[1]))
                continue
            veh = self.vehicles[k]
            for frame in self.links[k].receive():  # the link is up while frames it acts on arrive, verified
                if mav.frame_message_id(frame) not in USED:
                    continue
                if mav.frame_sender(frame) != (veh.system, mav.VEHICLE_COMPONENT):
                    self.links[k].count_refused(mav.FOREIGN)
                    continue
                if self._refused(self.links[k], f"vehicle {veh.system}", frame):
                    continue
                veh.last_frame_wall = now
                decoded = self.links[k].decode(frame)
                if decoded is not None:
                    self._handle_vehicle(k, veh, *decoded)

    def _refused(self, link: mav.UdpLink, who: str, frame: bytes) -> bool:
        """A frame not to act on (signing): True, with an event for the first of each reason, then every 100th."""
        reason = link.refusal(frame)
        if reason is None:
            return False
        count = link.counters.refused[reason]
        if count == 1 or count % 100 == 0:
            self.event("refused", f"refused a {reason.replace('_', ' ')} frame from {who} ({count} so far)",
                       "warning")
        return True

    def _handle_vehicle(self, k: int, veh: VehicleLinkState, kind: str, f: dict) -> None:
        if kind == "ODOMETRY":
            self.assembler.add(k, *mav.odometry_row(f))
        elif kind == "HEARTBEAT":
            was_flying = veh.in_offboard
            veh.heard = True
            veh.armed = bool(f["base_mode"] & mav.mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
            veh.mode = mav.mode_name(f["custom_mode"])
            if was_flying and not veh.in_offboard and not veh.left_offboard:
                veh.left_offboard = f"vehicle {veh.system} left OFFBOARD (now {veh.mode}" + \
                    ("" if veh.armed else ", disarmed") + "): its failsafe, so its commands were lost"
        elif kind == "COMMAND_ACK" and f["target_system"] == mav.ONBOARD_SYSTEM:
            veh.on_ack(f)

    # ------------------------------------------------------------------ one tick
    def fly_tick(self, tick: AssembledTick) -> None:
        """Check the vehicles' telemetry and modes for failsafes, then fly the tick."""
        self.t = tick.stamp_us * 1e-6
        self.self_faults.check(self.t, lambda text: (self.event("fault", text, "warning"), self.flush()))
        loss = self.mission.spec.runtime.telemetry_loss_s
        for k, (age, _) in tick.held.items():
            self.telemetry_held[k] += 1
            if age > loss - 0.5 / self.rate and self.sequence.release_tick is not None:
                self._failsafe(f"no ODOMETRY from vehicle {self.vehicles[k].system} for {age:.2f} s "
                               f"(telemetry_loss_s {loss:g})")
        for veh in self.vehicles:
            if veh.left_offboard:
                self._failsafe(veh.left_offboard)
        if self.buffer.blocked and self.sequence.release_tick is not None:
            self._failsafe(f"the next setpoint chunk was refused ({self.buffer.last_refusal})")
        self._check_ground_station()
        self.run_tick(tick.stamp_us, estimate_from(tick.parts, self.n, tick.held, self.hover_offsets))

    def _stop_waiting(self) -> bool:
        """A wait for setpoints is pointless: stopping, or the ground station that would send them is lost."""
        return self._stop.is_set() or not self._ground_up.is_set()

    def _check_ground_station(self) -> None:
        """The failsafe once the ground station has been lost `ground_loss_s` of simulated time while flying."""
        if self._ground_up.is_set():
            self._ground_lost_t = None
            return
        if self._ground_lost_t is None:
            self._ground_lost_t = self.t
        loss = self.mission.spec.runtime.ground_loss_s
        if self.t - self._ground_lost_t >= loss and self.sequence.release_tick is not None:
            self._failsafe(f"the ground station has been lost for {self.t - self._ground_lost_t:.1f} s "
                           f"(ground_loss_s {loss:g})")

    def _failsafe(self, reason: str) -> None:
        """Ask the sequence for its failsafe (the first cause is kept) and say so once."""
        with self._lock:
            self._failsafe_locked(reason)

    def _failsafe_locked(self, reason: str) -> None:
        if not self.sequence.failsafe_reason:
            self.event("failsafe", reason, "error")
            self.sequence.request_failsafe(reason)

    def run_tick(self, stamp_us: int, est: SystemEstimate) -> None:
        """Sequence, controller, commands out, status and logs for the tick stamped `stamp_us`."""
        self.t = stamp_us * 1e-6
        tick = int(round(self.t * self.rate))
        seq = self.sequence
        ground = self._ground_up.is_set()
        if self.opts.lockstep and seq.state == State.TRACK and ground:
            # wait for the setpoint and the room to brake after it: a ground station lost now still leaves a smooth stop
            tau = seq.mission_time(tick) + seq.braking_room(tick)
            if not self.buffer.covers(tau) and not self.buffer.wait_for(tau, SETPOINT_WAIT_S, self._stop_waiting) \
                    and not self._stop_waiting():
                self.event("setpoint_wait", f"no setpoint for mission time {tau:.2f} s after {SETPOINT_WAIT_S:.0f} s "
                           "of waiting", "warning")
        view = VehicleView([v.heard for v in self.vehicles], [v.arm_acked for v in self.vehicles],
                           [v.offboard_acked for v in self.vehicles],
                           next((v.denied for v in self.vehicles if v.denied), ""),
                           [v.in_offboard for v in self.vehicles])
        with self._lock:
            plan = seq.step(tick, self.buffer.first(), self.buffer.sample, self.buffer.covers, view, ground)
        for text in plan.transitions:
            self.event("transition", text, "error" if seq.state == State.FAILED else "info")
        if plan.underrun:
            self.underruns += 1
            if self.underruns == 1 or self.underruns % int(self.rate) == 0:
                self.event("underrun", f"setpoint for {plan.mission_time:.2f} s not buffered: holding the last one "
                           f"({self.underruns} ticks so far)", "warning")
        if plan.fresh_controller:
            self.controller = CentralizedController(self.mission.system, self.mission.spec.controller)
        out = self.controller.step(est, plan.setpoint)
        self._send_commands(tick, plan, out)
        self._publish(tick, plan, out, est)
        self.ticks += 1

    def _send_commands(self, tick: int, plan: TickPlan, out: ControlOutput) -> None:
        t_ms = int(round(self.t * 1e3))
        quats = wire_quats_of_rots(out.rotations).tolist()
        for k, link in enumerate(self.links):  # queued, then sent: the bridge reads a vehicle's tick at once
            system = self.vehicles[k].system
            if tick % int(round(self.rate)) == 0:
                link.queue(mav.heartbeat(vehicle=False))
            if k in plan.arm_to:
                link.queue(mav.arm_command(system, True))
            if k in plan.offboard_to:
                link.queue(mav.set_mode_command(system, mav.MODE_OFFBOARD))
            link.queue(mav.attitude_target(system, t_ms, quats[k], normalized_thrust(out.thrusts[k],
                                                                                    self.max_thrust[k])))
        for link in self.links:
            link.flush()

    def _publish(self, tick: int, plan: TickPlan, out: ControlOutput, est: SystemEstimate) -> None:
        sp = plan.setpoint
        self._control_batch.append(control_output(self.t, tick, plan.mission_time, self.sequence.state.value, sp,
                                                  out, self.controller.position_error_integral, est))
        if len(self._control_batch) >= topics.BATCH_TICKS or plan.transitions:
            self.flush()
        if tick % self.status_every == 0:
            self.publish_status(plan.mission_time, float(np.linalg.norm(est.payload_position - sp.position)),
                                float(np.degrees(rotation_error_angle(est.payload_rotation, sp.rotation))))

    def flush(self) -> None:
        """Publish the queued controller outputs as one batch."""
        if self._control_batch:
            self.pub_control.put(encode_batch("ControlOutputBatch", self.t, self._control_batch))
            self._control_batch = []

    def publish_status(self, mission_time: float, pos_err: float = 0.0, att_err: float = 0.0) -> None:
        """OnboardStatus (10 Hz of simulated time; also while idle, on the wall clock)."""
        now = time.perf_counter()
        covered = self.buffer.covered_until
        timeout = self.mission.spec.runtime.link_timeout_s
        self.pub_status.put(encode(
            "OnboardStatus", t=self.t, state=self.sequence.state.value, mission_time=mission_time,
            duration=self.buffer.duration + self.mission.spec.simulation.settle_time_s if self.buffer.duration else 0.0,
            trajectory_id=self.buffer.trajectory_id, buffered_until=covered,
            buffer_depth=max(covered - mission_time, 0.0), stream_complete=self.buffer.complete,
            underruns=self.underruns, position_error=pos_err, attitude_error_deg=att_err,
            vehicle_link_ok=[v.link_ok(now, timeout) for v in self.vehicles],
            vehicle_mode=[v.mode for v in self.vehicles], vehicle_armed=[v.armed for v in self.vehicles],
            frames_to_vehicle=[link.counters.sent for link in self.links],
            frames_from_vehicle=[link.counters.received for link in self.links],
            frames_lost_from_vehicle=[link.counters.lost for link in self.links],
            cpu_s=time.process_time() - self._cpu0, wall_s=now - self._wall0, telemetry_held=self.telemetry_held,
            failsafe=self.sequence.failsafe_reason, chunks_refused=self.buffer.refused,
            frames_refused_from_vehicle=[sum(link.counters.refused.values()) for link in self.links],
            odometry_refused=sum(self.assembler.refused.values()),
            acks_ignored=sum(v.acks_ignored for v in self.vehicles)))

    # ------------------------------------------------------------------ loop
    def run(self) -> None:
        """Until stopped: wait for start, announce, then fly every complete tick."""
        self.load_kernels()
        last_idle_status = last_announce = 0.0
        while not self._stop.is_set():
            now = time.perf_counter()
            if not self._started.is_set() or self.ticks == 0:
                if now - last_idle_status > 1.0 / STATUS_RATE_HZ:
                    self.publish_status(0.0)
                    last_idle_status = now
                if self._started.is_set() and now - last_announce > ANNOUNCE_S:
                    for link in self.links:  # tells the lockstep bridge to start its clock
                        link.send(mav.heartbeat(vehicle=False))
                    last_announce = now
            self.receive(0.05 if self.ticks == 0 else 0.5)
            if self.assembler.closed_with_gaps:
                self.receive(0.0)  # a vehicle's row sent before the tracker's may still be on its way in
            ticks = self.assembler.complete()

            if not self._started.is_set():
                continue  # a real-time bridge ticks before the start: nothing to answer yet
            if ticks and self.ticks == 0:
                for link in self.links:  # the flight's frames are numbered from 0, however long the announcing took
                    link.mav.seq = 0
                    link.counters = mav.LinkCounters()
            for tick in ticks:
                self.fly_tick(tick)

    def load_kernels(self) -> None:
        """`load_tick_kernels` for this mission, so numba's loading is not inside the first tick."""
        load_tick_kernels(self.mission)

    def close(self) -> None:
        """Final status, release sockets and the session."""
        try:
            self.flush()
            self.publish_status(self.sequence.mission_time(int(round(self.t * self.rate))))
            self.event("stopped", f"onboard stopped at t = {self.t:.3f} s in state {self.sequence.state.value}")
        finally:
            self.ground_watch.undeclare()
            self.token.undeclare()
            self.session.close()
            self._ready.close()
            for link in (*self.links, self.tracker):
                link.close()
            self._waker.close()


def run_onboard(mission: Mission, opts: OnboardOptions) -> int:
    """Run until a `stop` command or SIGTERM/SIGINT."""
    onboard = Onboard(mission, opts)
    run_until_stopped(onboard.run, onboard.stop, onboard.close)
    print(f"onboard: stopped at t = {onboard.t:.2f} s, state {onboard.sequence.state.value}, {onboard.ticks} ticks, "
          f"CPU {time.process_time():.2f} s", flush=True)
    return 0


def load_tick_kernels(mission: Mission) -> None:
    """Run a tick's compiled path once (estimate from ODOMETRY rows, controller, attitude-target and log
    quaternions) on a hover estimate at the origin: compiles or loads every kernel of a tick before the clock
    starts, so neither a lockstep tick nor a real-time one waits for numba (tests/test_compiled_cache.py checks
    that a flight compiles nothing after it)."""
    sysp = mission.system
    level = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # at the origin, identity attitude
    est = estimate_from({k: level for k in (*range(sysp.n), -1)}, sysp.n)
    out = CentralizedController(sysp, mission.spec.controller).step(
        est, PayloadSetpoint.hover(np.zeros(3), hover_equilibrium(sysp).tensions))
    wire_quats_of_rots(out.rotations)
    quats_of_rots(out.rotations)
