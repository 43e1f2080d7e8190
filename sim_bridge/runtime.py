"""The sim bridge process loop: the plant behind one MAVLink 2 endpoint per vehicle, in lockstep or real time.

Each controller tick k (t_k = k / rate): send every vehicle's telemetry stamped t_k (and the payload
tracker's ODOMETRY), collect the commands, publish the ground truth, then advance the plant one
controller period. In lockstep the bridge waits until every vehicle has a SET_ATTITUDE_TARGET whose
time_boot_ms echoes t_k, so the flight depends on nothing but the messages (no wall clock); the
clock starts once the onboard computer's HEARTBEAT has arrived on every vehicle link. A tick whose
commands do not come is resent after `lockstep_resend_s` and abandoned with an error after
`lockstep_resends` tries. In real time the same loop is paced to the wall clock (times --speed) and
flies the latest commands. Until every vehicle is armed and in OFFBOARD the physics holds the
initial state (the pre-flight hold), so the flight starts exactly where the in-process loop does.

Faults ([faults], docs/design.md "Faults"): each vehicle's offboard link passes a simulated radio
(radio.py) that drops, delays and duplicates frames in simulated time; lockstep still counts a
command's arrival before the radio (the clock is the simulator's, not the vehicle's). When the
onboard stops answering in lockstep, the bridge goes on in real time so that the vehicles'
failsafes act, and says so.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, replace

import numpy as np

from cable_lift_common.errors import RuntimeFailure
from cable_lift_common.fault_injection import SelfFaults
from cable_lift_common.frames import rot_of_wire_quat, wire_rows
from cable_lift_common.mission import Mission
from cable_lift_common.params.faults import LinkFault
from cable_lift_common.process_signals import ReadyWaiter, Waker, run_until_stopped
from cable_lift_common.system_model import hover_equilibrium
from cable_lift_common.vec_kernels import quats_of_rots
from cable_lift_common.wire import mavlink as mav
from cable_lift_common.wire import topics
from cable_lift_common.wire.messages import decode, encode, encode_batch
from cable_lift_common.wire.ports import PAYLOAD_SLOT, PortMap, ground_station_endpoints
from cable_lift_common.wire.zenoh_session import PLAIN, ZenohAccess, open_session, reliable_publisher

from .dynamics import SystemState
from .dynamics.layout import body_states
from .plant import PeriodReport, Plant, nested_ratio
from .radio import COMMANDS, TELEMETRY, Radio
from .truth_message import ground_truth
from .vehicle import VehicleModes

PROCESS = "sim_bridge"
OFFBOARD, GCS = "offboard", "gcs"


@dataclass(frozen=True)
class BridgeOptions:
    """How this bridge runs (from the command line)."""

    lockstep: bool = True
    speed: float = 1.0
    ports: PortMap = PortMap()
    zenoh_endpoint: str = ""
    onboard_host: str = "127.0.0.1"
    gcs_host: str = "127.0.0.1"
    bind_host: str = "127.0.0.1"
    signing_key: bytes | None = None  # MAVLink 2 signing (mavlink_signing); None: unsigned (--no-signing)
    zenoh_access: ZenohAccess = PLAIN  # TLS identity and router (zenoh_session); PLAIN: tcp, no ACL


@dataclass(frozen=True)
class Snapshot:
    """One tick's bodies as the wire and the truth need them: the n UAVs, then the payload (n + 1 rows)."""

    positions: np.ndarray  # (n + 1, 3) ENU
    velocities: np.ndarray  # (n + 1, 3)
    quaternions: np.ndarray  # (n + 1, 4) (w, x, y, z), FLU -> ENU
    wire: list[list[float]]  # n + 1 rows of frames.wire_rows (NED/FRD)


@dataclass(frozen=True)
class TickRecord:
    """A tick's truth and frames, captured before the plant advances (published after the next telemetry)."""

    t: float
    tick: int
    released: bool
    state: SystemState  # a copy
    snapshot: Snapshot
    tensions: np.ndarray
    thrusts: np.ndarray
    report: PeriodReport | None  # the period that ended at t
    slack_events: int
    saturated_ticks: int
    frames: list[tuple[str, bool, int, bytes]]


class VehicleEndpoint:
    """Vehicle k's (or the tracker's) two MAVLink link ends: toward the onboard computer and toward a GCS."""

    def __init__(self, slot: int, system: int, component: int, opts: BridgeOptions,
                 radios: tuple[Radio | None, Radio | None] = (None, None)) -> None:
        p = opts.ports
        self.slot = slot
        self.system = system
        self.telemetry_radio, self.commands_radio = radios  # [faults] on the offboard link; None: a perfect link
        key = opts.signing_key
        self.offboard = mav.UdpLink(system, component, (opts.bind_host, p.vehicle_offboard_local(slot)),
                                    (opts.onboard_host, p.offboard(slot)), key=key, link_id=slot % 256)
        # signed too: a GCS without the key still reads signed frames, but only frames signed by it are acted on
        self.gcs = mav.UdpLink(system, component, (opts.bind_host, p.vehicle_gcs_local(slot)), (opts.gcs_host, p.gcs),
                               key=key, link_id=(slot + 128) % 256)

    def links(self) -> tuple[tuple[str, mav.UdpLink], ...]:
        """(name, link) pairs."""
        return (OFFBOARD, self.offboard), (GCS, self.gcs)

    def close(self) -> None:
        """Release both ports."""
        self.offboard.close()
        self.gcs.close()


def cable_geometry(mission: Mission) -> tuple[np.ndarray, np.ndarray]:
    """Attach points (n, 3) and cable lengths (n,) as contiguous float arrays, the types body_states is compiled for."""
    sysp = mission.system
    return (np.ascontiguousarray(sysp.attach_points, dtype=float),
            np.ascontiguousarray(sysp.cable_lengths, dtype=float))


def load_tick_kernels(mission: Mission, plant: Plant) -> None:
    """Run a tick's compiled code once (plant, body states and wire rows, command decoding) on `plant`'s state
    without changing it: compiles or loads every kernel of a tick before the clock starts, so neither a lockstep
    tick nor a real-time one waits for numba (tests/test_compiled_cache.py checks that a flight compiles nothing
    after it)."""
    plant.load_kernels()
    p, v, r, w = body_states(plant.state.y, *cable_geometry(mission))
    quats_of_rots(r)
    wire_rows(p, v, r, w)
    rot_of_wire_quat(np.array([1.0, 0.0, 0.0, 0.0]))


class SimBridge:
    """The bridge: plant, vehicles' mode logic, MAVLink endpoints and the zenoh side (truth, frames, events)."""

    def __init__(self, mission: Mission, state: SystemState, opts: BridgeOptions) -> None:
        self.mission, self.opts = mission, opts
        sysp, ctl, rt = mission.system, mission.spec.controller, mission.spec.runtime
        self.n = sysp.n
        self.rate = float(ctl.rate_hz)
        self.gcs_every = nested_ratio(1.0 / rt.gcs_rate_hz, 1.0 / self.rate, "GCS telemetry period / controller period")
        self.heartbeat_every = max(1, int(round(self.rate)))  # 1 Hz
        self.telemetry_every = nested_ratio(1.0 / (rt.telemetry_rate_hz or self.rate), 1.0 / self.rate,
                                            "telemetry period / controller period")
        self.plant = Plant(mission, state)
        hover = hover_equilibrium(sysp)
        self.vehicles = [VehicleModes(k, u.max_thrust, hover.thrusts[k], rt.offboard_loss_timeout_s)
                         for k, u in enumerate(sysp.uavs)]
        self.max_thrust = [u.max_thrust for u in sysp.uavs]
        self._attach_points, self._cable_lengths = cable_geometry(mission)
        self.endpoints: list[VehicleEndpoint] = []
        try:
            faults = mission.spec.faults
            for k in range(self.n):
                system = mav.vehicle_system_id(k)
                radios = (Radio.for_link(faults, k, system, TELEMETRY, self.rate),
                          Radio.for_link(faults, k, system, COMMANDS, self.rate))
                self.endpoints.append(VehicleEndpoint(k, system, mav.VEHICLE_COMPONENT, opts, radios))
            self.tracker = VehicleEndpoint(PAYLOAD_SLOT, mav.TRACKER_SYSTEM, mav.TRACKER_COMPONENT, opts)
        except OSError as exc:
            for e in self.endpoints:
                e.close()
            raise RuntimeFailure(f"sim-bridge: {exc}") from None
        self.released = False
        self.free_running = False  # lockstep without an answering onboard: ticks paced to the wall clock
        self.self_faults = SelfFaults(mission.spec.faults, PROCESS)
        self._fault_windows = [False] * len(mission.spec.faults.link)
        self.tick = 0
        self.frames: list[tuple[str, bool, int, bytes]] = []
        self.resends = 0
        self.round_trips_ms: list[float] = []
        self._sent_wall = 0.0
        self._echoed = [False] * self.n
        self._last_report: PeriodReport | None = None
        self._snapshot: Snapshot | None = None
        self._unpublished: TickRecord | None = None  # real time: the last tick's truth, published after its commands
        self._truth_batch: list[bytes] = []
        self._frames_batch: list[tuple] = []
        self._batch_t = 0.0
        self._stop = threading.Event()
        self._waker = Waker()
        self._ready = ReadyWaiter(self._waker, [(link.sock, (ep, name, link)) for ep in (*self.endpoints, self.tracker)
                                                for name, link in ep.links()])
        self._wall0, self._cpu0 = time.perf_counter(), time.process_time()
        self._open_zenoh()

    # ------------------------------------------------------------------ zenoh side
    def _open_zenoh(self) -> None:
        self.session = open_session(connect=ground_station_endpoints(self.opts.zenoh_endpoint),
                                    access=self.opts.zenoh_access)
        self.pub_truth = reliable_publisher(self.session, topics.TRUTH)
        self.pub_frames = reliable_publisher(self.session, topics.MAVLINK)
        self.pub_events = reliable_publisher(self.session, topics.SIM_EVENTS)
        self.pub_stats = reliable_publisher(self.session, topics.BRIDGE_STATS)
        self.commands = self.session.declare_queryable(topics.SIM_COMMAND, self._on_command)
        self.token = self.session.liveliness().declare_token(topics.alive_key(PROCESS))

    def _on_command(self, query) -> None:
        """zenoh query: `stop` ends the loop after the current tick."""
        try:
            name = decode("CommandRequest", query.payload.to_bytes()).name if query.payload else ""
        except Exception:
            name = ""
        if name == "stop":
            query.reply(query.key_expr, encode("CommandReply", accepted=True, reason="stopping"))
            self.stop()
        else:
            query.reply(query.key_expr, encode("CommandReply", accepted=False,
                                               reason=f"unknown command {name!r}; the sim bridge takes: stop"))

    def stop(self) -> None:
        """Ask the loop to end (thread- and signal-safe)."""
        self._stop.set()
        self._waker.wake()

    def event(self, kind: str, text: str, level: str = "info", statustext: bool = True,
              severity: int = mav.SEVERITY_INFO, endpoint: VehicleEndpoint | None = None) -> None:
        """Publish an event on zenoh and (optionally) as STATUSTEXT from the vehicle it concerns."""
        self.pub_events.put(encode("Event", t=self.t, source=PROCESS, level=level, kind=kind, text=text))
        if statustext and endpoint is not None:
            for _, link in endpoint.links():
                link.queue(mav.statustext(severity, text))

    # ------------------------------------------------------------------ time
    @property
    def t(self) -> float:
        """Simulated time of the current tick, s."""
        return self.tick / self.rate

    # ------------------------------------------------------------------ MAVLink out
    def flush_sends(self) -> None:
        """Transmit every link's queued frames (a link's tick leaves at once) and keep them for the log."""
        for ep in (*self.endpoints, self.tracker):
            for name, link in ep.links():
                radio = ep.telemetry_radio if name == OFFBOARD else None
                sent = link.flush() if radio is None else link.transmit(radio.transmit(self.tick, link.take_queued()))
                self.frames.extend((name, False, ep.system, frame) for frame in sent)

    def snapshot(self) -> Snapshot:
        """The current state's derived quantities, computed once per tick (compiled) for the telemetry and the truth."""
        if self._snapshot is None:
            p, v, r, w = body_states(self.plant.state.y, self._attach_points, self._cable_lengths)
            self._snapshot = Snapshot(p, v, quats_of_rots(r), wire_rows(p, v, r, w).tolist())
        return self._snapshot

    def send_telemetry(self) -> None:
        """This tick's telemetry: offboard link every tick, GCS link at gcs_rate_hz, HEARTBEAT and SYS_STATUS 1 Hz."""
        snap = self.snapshot()
        t_ms, t_us = int(round(self.t * 1e3)), int(round(self.t * 1e6))
        heartbeat = self.tick % self.heartbeat_every == 0
        to_gcs = self.tick % self.gcs_every == 0
        telemetry = self.tick % self.telemetry_every == 0
        for k, (ep, veh) in enumerate(zip(self.endpoints, self.vehicles)):
            row = snap.wire[k]
            for name, link in ep.links():
                if heartbeat:
                    link.queue(mav.heartbeat(vehicle=True, armed=veh.armed, mode=veh.mode, state=self._mav_state(veh)))
                    link.queue(mav.sys_status())
                if (name == OFFBOARD and telemetry) or (name == GCS and to_gcs):
                    link.queue(mav.attitude_quaternion(t_ms, row))
                    link.queue(mav.local_position_ned(t_ms, row))
                if name == OFFBOARD or to_gcs:
                    link.queue(mav.odometry(t_us, row, mav.ESTIMATOR_AUTOPILOT))
        ep, row = self.tracker, snap.wire[-1]
        for name, link in ep.links():
            if heartbeat:
                link.queue(mav.heartbeat(vehicle=False))
            if name == OFFBOARD or to_gcs:
                link.queue(mav.odometry(t_us, row, mav.ESTIMATOR_MOCAP))
        self.flush_sends()
        self._sent_wall = time.perf_counter()

    def _announce_mode(self, ep: VehicleEndpoint, veh: VehicleModes) -> None:
        """A HEARTBEAT at once when arming or mode changed (besides the 1 Hz ones), so a failsafe is seen within
        a tick."""
        for _, link in ep.links():
            link.queue(mav.heartbeat(vehicle=True, armed=veh.armed, mode=veh.mode, state=self._mav_state(veh)))

    @staticmethod
    def _mav_state(veh: VehicleModes) -> int:
        return mav.mavlink2.MAV_STATE_ACTIVE if veh.armed else mav.mavlink2.MAV_STATE_STANDBY

    # ------------------------------------------------------------------ MAVLink in
    def receive(self, timeout: float) -> None:
        """Wait up to `timeout` s for datagrams on any link and handle all that are waiting."""
        for ep, name, link in self._ready.wait(timeout):
            frames = link.receive()
            self.frames.extend((name, True, ep.system, frame) for frame in frames)
            if ep is self.tracker:
                continue  # the tracker only sends; what reaches it is logged and dropped
            radio = ep.commands_radio if name == OFFBOARD else None
            if radio is not None:
                self._note_echoes(ep, frames)
                frames = radio.transmit(self.tick, frames)
            self._deliver(ep, name, link, frames)

    def _deliver(self, ep: VehicleEndpoint, name: str, link: mav.UdpLink, frames: list[bytes]) -> None:
        """The vehicle acts on frames that reached it: signature checked, then decoded and handled."""
        for frame in frames:
            reason = link.refusal(frame)
            if reason is not None:
                self._refused(ep, name, link, reason)
                continue
            decoded = link.decode(frame)  # a frame that does not decode is counted (refused: malformed)
            if decoded is not None:
                self._handle(ep, name, link, frame, *decoded)

    def _note_echoes(self, ep: VehicleEndpoint, frames: list[bytes]) -> None:
        """Lockstep's own bookkeeping on a faulty link: the onboard answered this tick, whatever the radio does."""
        for frame in frames:
            if mav.frame_message_id(frame) == mav.MSG_ID["SET_ATTITUDE_TARGET"]:
                decoded = mav.decode_fields(frame)
                if decoded is not None and decoded[1]["target_system"] == ep.system:
                    self._note_echo(ep.slot, decoded[1]["time_boot_ms"])

    def _note_echo(self, k: int, t_ms: int) -> None:
        """Vehicle k's command stamped t_ms came: it echoes this tick once (lockstep's wait; the round trip in real
        time)."""
        if t_ms == int(round(self.t * 1e3)) and not self._echoed[k]:
            self._echoed[k] = True
            if not self.opts.lockstep:
                self.round_trips_ms.append(1e3 * (time.perf_counter() - self._sent_wall))

    def _refused(self, ep: VehicleEndpoint, name: str, link: mav.UdpLink, reason: str) -> None:
        """A frame not acted on (signing): an event for the first of each reason on a link, then every 100th."""
        count = link.counters.refused[reason]
        if count == 1 or count % 100 == 0:
            self.event("refused", f"vehicle {ep.system} refused a {reason.replace('_', ' ')} frame on the {name} "
                       f"link ({count} so far)", "warning", statustext=False)

    def _handle(self, ep: VehicleEndpoint, name: str, link: mav.UdpLink, frame: bytes, kind: str, f: dict) -> None:
        k = ep.slot
        veh = self.vehicles[k]
        if kind == "SET_ATTITUDE_TARGET":
            if f["target_system"] != ep.system:
                return  # pymavlink peers send every packet to every address they heard from
            target = mav.attitude_target_to_enu(f, self.max_thrust[k])
            veh.on_setpoint(self.t, target)
            self._note_echo(k, target.t_ms)  # already noted on arrival when the link has a commands radio
        elif kind == "COMMAND_LONG":
            if f["target_system"] not in (ep.system, 0):
                return
            sender_system, sender_component = mav.frame_sender(frame)
            params = tuple(f[f"param{i}"] for i in range(1, 8))
            before = (veh.armed, veh.mode)
            res = veh.command(self.t, f["command"], params)
            if (veh.armed, veh.mode) != before:
                self._announce_mode(ep, veh)
            link.queue(mav.command_ack(f["command"], res.result, sender_system,
                                                       sender_component, res.reason))
            ok = res.result == mav.RESULT_ACCEPTED
            self.event("command" if ok else "command_denied", f"{res.text} (from system {sender_system} "
                       f"on the {name} link)", "info" if ok else "warning", statustext=not ok,
                       severity=mav.SEVERITY_WARNING, endpoint=ep)

    # ------------------------------------------------------------------ one tick
    def _apply_commands(self) -> None:
        """Delayed commands now due, failsafes, then what each autopilot tracks; release the pre-flight hold once
        all fly offboard."""
        for ep in self.endpoints:
            if ep.commands_radio is not None:
                self._deliver(ep, OFFBOARD, ep.offboard, ep.commands_radio.due(self.tick))
        for ep, veh in zip(self.endpoints, self.vehicles):
            lost = veh.check_offboard_loss(self.t)
            if lost:
                self.event("offboard_loss", lost, "warning", severity=mav.SEVERITY_CRITICAL, endpoint=ep)
                self._announce_mode(ep, veh)
        outs = [veh.output() for veh in self.vehicles]
        rates = None if all(o[2] is None for o in outs) else np.array(
            [o[2] if o[2] is not None else np.zeros(3) for o in outs])
        self.plant.set_targets(np.array([o[0] for o in outs]), np.array([o[1] for o in outs]), rates)
        if not self.released and all(v.in_offboard for v in self.vehicles):
            self.released = True
            self.event("released", f"all {self.n} vehicles armed in OFFBOARD: physics released at t = {self.t:.3f} s",
                       statustext=False)

    def record(self) -> TickRecord:
        """What the truth of this tick needs, kept before the plant moves on (it is published afterwards)."""
        frames, self.frames = self.frames, []
        p, d = self.plant, self.plant.dynamics
        return TickRecord(self.t, self.tick, self.released, p.state.copy(), self.snapshot(), p.tensions(),
                          p.autopilot.thrust.copy(), self._last_report, d.slack_events, p.saturated_ticks, frames)

    def publish(self, r: TickRecord) -> None:
        """Queue the ground truth at t_k (tensions under this tick's commands) and its frames; send full batches."""
        snap = r.snapshot
        self._truth_batch.append(ground_truth(r.t, r.tick, r.released, r.state, snap.positions, snap.velocities,
                                              snap.quaternions, r.tensions, r.thrusts, r.report, r.slack_events,
                                              r.saturated_ticks))
        self._frames_batch.extend((r.tick, r.t, *f) for f in r.frames)
        self._batch_t = r.t
        if len(self._truth_batch) >= topics.BATCH_TICKS:
            self.flush()
        if r.tick % self.heartbeat_every == 0:
            self.publish_stats(final=False)

    def flush(self) -> None:
        """Publish the queued truth and frames (a batch of ticks each)."""
        if self._truth_batch:
            self.pub_truth.put(encode_batch("GroundTruthBatch", self._batch_t, self._truth_batch))
        if self._frames_batch:
            fb = self._frames_batch
            self.pub_frames.put(encode("MavlinkFrames", t=self._batch_t, tick=[f[0] for f in fb],
                                       time=[f[1] for f in fb], link=[f[2] for f in fb],
                                       to_vehicle=[f[3] for f in fb], system_id=[f[4] for f in fb],
                                       raw=[f[5] for f in fb]))
        self._truth_batch, self._frames_batch = [], []

    def publish_stats(self, final: bool) -> None:
        """Link counters, resends, round trips and CPU share (1 Hz of simulated time and at exit)."""
        names, sent, received, lost, refused = [], [], [], [], []
        for ep in (*self.endpoints, self.tracker):
            who = "tracker" if ep is self.tracker else f"vehicle{ep.system}"
            for name, link in ep.links():
                c = link.counters
                names.append(f"{who}/{name}")
                sent.append(c.sent)
                received.append(c.received)
                lost.append(c.lost)
                refused.append(sum(c.refused.values()))
        radios = [r for ep in self.endpoints for r in (ep.telemetry_radio, ep.commands_radio) if r is not None]
        rtt = np.array(self.round_trips_ms) if self.round_trips_ms else np.zeros(1)
        self.pub_stats.put(encode(
            "BridgeStats", t=self.t, ticks=self.tick, link=names, sent=sent, received=received, lost=lost,
            refused=refused, signed=self.opts.signing_key is not None,
            resends=self.resends, round_trip_p50_ms=float(np.percentile(rtt, 50)),
            round_trip_p99_ms=float(np.percentile(rtt, 99)), round_trip_samples=len(self.round_trips_ms),
            cpu_s=time.process_time() - self._cpu0, wall_s=time.perf_counter() - self._wall0, final=final,
            radio=[f"vehicle{mav.vehicle_system_id(r.slot)}/{r.direction}" for r in radios],
            radio_passed=[r.counters.passed for r in radios], radio_dropped=[r.counters.dropped for r in radios],
            radio_delayed=[r.counters.delayed for r in radios],
            radio_duplicated=[r.counters.duplicated for r in radios], free_running=self.free_running))

    @property
    def commands_complete(self) -> bool:
        """Every vehicle's SET_ATTITUDE_TARGET echoing the current tick has arrived."""
        return all(self._echoed)

    def advance(self) -> None:
        """Integrate one controller period (not during the pre-flight hold) and move to the next tick."""
        self._last_report = self.plant.advance() if self.released else None
        self._snapshot = None
        self.tick += 1
        self._echoed = [False] * self.n

    # ------------------------------------------------------------------ loops
    def load_kernels(self) -> None:
        """`load_tick_kernels` on this bridge's plant, so numba's loading is not inside the flight."""
        load_tick_kernels(self.mission, self.plant)

    def wait_for_onboard(self, timeout_s: float) -> None:
        """Lockstep: the clock starts when the onboard computer's HEARTBEAT has reached every vehicle."""
        heard = [False] * self.n
        deadline = time.perf_counter() + timeout_s
        while not all(heard):
            if self._stop.is_set():
                return
            left = deadline - time.perf_counter()
            if left <= 0:
                missing = [self.endpoints[k].system for k in range(self.n) if not heard[k]]
                raise RuntimeFailure(f"sim-bridge: no HEARTBEAT from the onboard computer on the links of vehicle(s) "
                                     f"{missing} within {timeout_s:.0f} s (it listens on UDP "
                                     f"{self.opts.onboard_host}:{self.opts.ports.offboard(0)}...); start `onboard` "
                                     "with the same --port-base")
            for ep, name, link in self._ready.wait(min(left, 0.2)):
                if name != OFFBOARD or ep is self.tracker:
                    continue  # a GCS's commands wait in their socket for the first tick
                for frame in link.receive():
                    if mav.frame_message_id(frame) == mav.MSG_ID["HEARTBEAT"]:
                        heard[ep.slot] = True
        for ep in self.endpoints:
            ep.offboard.counters = mav.LinkCounters()  # the announcement is not part of the flight
        self.event("clock_started", "onboard computer heard on every vehicle link: lockstep clock started",
                   statustext=False)

    def lockstep_tick(self) -> None:
        """Wait for every vehicle's echo of this tick (resending on silence), apply, advance, send the next tick.

        The tick's truth is published after the next tick's telemetry left, so the onboard computes
        while the bridge publishes.
        """
        rt = self.mission.spec.runtime
        tries = 0
        deadline = time.perf_counter() + rt.lockstep_resend_s
        while not self.commands_complete:
            if self._stop.is_set():
                return
            left = deadline - time.perf_counter()
            if left <= 0:
                tries += 1
                if tries > rt.lockstep_resends:
                    missing = [self.endpoints[k].system for k in range(self.n) if not self._echoed[k]]
                    self.free_running = True
                    self.event("onboard_lost", f"lockstep stalled at tick {self.tick} (t = {self.t:.3f} s): no "
                               f"SET_ATTITUDE_TARGET echoing it from vehicle(s) {missing} after "
                               f"{rt.lockstep_resends} resends over {rt.lockstep_resends * rt.lockstep_resend_s:.1f} "
                               "s; the onboard stopped answering, so the vehicles fly on in real time (their "
                               "failsafes)", "error", statustext=False)
                    self.flush()
                    return
                self.resends += 1
                self.send_telemetry()
                deadline = time.perf_counter() + rt.lockstep_resend_s
                continue
            self.receive(left)
        self.step_and_send()

    def realtime_tick(self, wall_start: float) -> None:
        """Take whatever commands arrive until this tick's wall deadline, apply, advance, send the next tick.

        The previous tick's truth is published once every vehicle's command for this tick is in (or at the
        deadline), so that its encoding never delays reading them: the round trip is the onboard's.
        """
        deadline = wall_start + (self.tick + 1) / (self.rate * self.opts.speed)
        while not self._stop.is_set():
            if self._unpublished is not None and self.commands_complete:
                self._publish_pending()
            left = deadline - time.perf_counter()
            if left <= 0:
                break
            self.receive(left)
        self.step_and_send()

    def step_and_send(self) -> None:
        """Apply the commands, keep the tick's truth, advance the plant, send the next tick's telemetry."""
        self._apply_commands()
        record = self.record()
        self.advance()
        self._faults_at_tick()
        self.send_telemetry()
        self._publish_pending()  # real time: a tick whose commands did not all come
        if self.opts.lockstep:
            self.publish(record)  # while the onboard computes this tick
        else:
            self._unpublished = record

    def _faults_at_tick(self) -> None:
        """Events where a [faults.link] window opens or closes, and this process's own faults due now."""
        for i, f in enumerate(self.mission.spec.faults.link):
            active = f.covers(self.t)
            if active != self._fault_windows[i]:
                self._fault_windows[i] = active
                who = f"vehicle {f.vehicle}" if f.vehicle else "every vehicle"
                self.event("fault", f"[faults.link] {i} {'begins' if active else 'ends'}: {f.direction} of {who}"
                           + (f" ({_fault_words(f)})" if active else ""), "warning", statustext=False)
        self.self_faults.check(self.t, lambda text: (self.event("fault", text, "warning", statustext=False),
                                                     self.flush()))

    def _publish_pending(self) -> None:
        if self._unpublished is not None:
            self.publish(self._unpublished)
            self._unpublished = None

    def run(self) -> None:
        """Until stopped: lockstep or real-time ticks."""
        self.load_kernels()
        if self.opts.lockstep:
            self.wait_for_onboard(self.mission.spec.runtime.startup_timeout_s)
            self.send_telemetry()
            while not self._stop.is_set() and not self.free_running:
                self.lockstep_tick()
            self.opts = replace(self.opts, lockstep=False)  # free running from here (or stopping)
        else:
            self.send_telemetry()
        wall_start = time.perf_counter() - self.tick / (self.rate * self.opts.speed)
        while not self._stop.is_set():
            self.realtime_tick(wall_start)

    def close(self) -> None:
        """Final statistics, then release sockets and the zenoh session."""
        try:
            self.flush_sends()
            self._publish_pending()
            self.flush()
            self.publish_stats(final=True)
            self.event("stopped", f"sim bridge stopped at t = {self.t:.3f} s after {self.tick} ticks", statustext=False)
        finally:
            self.token.undeclare()
            self.session.close()
            self._ready.close()
            for ep in (*self.endpoints, self.tracker):
                ep.close()
            self._waker.close()


def run_bridge(mission: Mission, state: SystemState, opts: BridgeOptions) -> int:
    """Run until a `stop` command or SIGTERM/SIGINT; exit code 0, or RuntimeFailure on a stall."""
    bridge = SimBridge(mission, state, opts)
    run_until_stopped(bridge.run, bridge.stop, bridge.close)
    print(f"sim-bridge: stopped at t = {bridge.t:.2f} s after {bridge.tick} ticks, CPU {time.process_time():.2f} s "
          f"(pid {os.getpid()})", flush=True)
    return 0


def _fault_words(f: LinkFault) -> str:
    """A link fault's effects in a few words."""
    if f.cut:
        return "cut"
    parts = [f"drop {f.drop:g}" if f.drop else "", f"duplicate {f.duplicate:g}" if f.duplicate else "",
             f"delay {1e3 * f.delay_s:g} ms" if f.delay_s else "",
             f"jitter {1e3 * f.jitter_s:g} ms" if f.jitter_s else ""]
    return ", ".join(p for p in parts if p) or "no effect"

