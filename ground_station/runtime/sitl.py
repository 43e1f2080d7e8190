"""A SITL flight from the ground station: start (or attach to) sim-bridge and onboard, upload, start, watch.

The ground station opens two zenoh sessions, both listened on and connected to by the children: the
link session (the run's endpoint) carries setpoint uploads, commands and its liveliness token; the
log session (the next port) records every stream into `<run>/flight.mcap` and watches the flight. A
[[faults.ground_link]] window closes the link session and opens it again, while the log records on.
It keeps the setpoint stream `setpoint_lead_s` ahead of the
onboard's mission clock, and ends the run with one clear message (RuntimeFailure, exit code 5) when
a child dies, a liveliness token goes, a vehicle's link is lost or the flight stalls; when the onboard
is the one lost, it first waits for the vehicles' failsafes and reports them. A flight that the
onboard's failsafe ends (hold, then descent) finishes its log and report and exits with code 6.
Whatever happens, the children are stopped and reaped and the MCAP is finished.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import zenoh
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn

from cable_lift_common.errors import EXIT_FAILSAFE, RuntimeFailure, UserError
from cable_lift_common.flight.from_mcap import flight_log_from_mcap
from cable_lift_common.flight.log import FlightLog
from cable_lift_common.flight.scene_messages import CableScene, plan_scene
from cable_lift_common.mission import Mission
from cable_lift_common.trajectory_file import load_for_mission
from cable_lift_common.wire import topics
from cable_lift_common.wire.mavlink_signing import KEY_FILE, create_key_file
from cable_lift_common.wire.messages import decode, encode
from cable_lift_common.wire.ports import log_endpoint, run_ports
from cable_lift_common.wire.zenoh_security import TlsIdentity, create_pki
from cable_lift_common.wire.zenoh_session import LOG_LEASE_MS, ZenohAccess, open_session

from .children import Child, Children, process_state
from .chunk_faults import corrupt_chunk
from .ground_link import GroundLink
from .recorder import Recorder
from .uploader import ChunkRefused, SetpointUploader

STARTUP_TIMEOUT_S = 120.0  # wall: both liveliness tokens must appear (process start, numba loading)
STALL_TIMEOUT_S = 10.0  # wall without a new onboard status while flying
LINK_LOST_S = 0.2  # wall a vehicle's link may stay lost (beyond link_timeout_s) before the run ends
STOP_TIMEOUT_S = 10.0
#: the recorder's thread holds the GIL most of the time; zenoh delivers every message through a callback that
#: needs it, and at Python's default 5 ms switch interval that starved zenoh's receive path (a setpoint ack once
#: waited over 10 s under a full test run): hand the GIL over ten times as often
SWITCH_INTERVAL_S = 5e-4
PROCESSES = ("sim_bridge", "onboard")
FAILSAFE_REPORT_S = 15.0  # wall: after losing the onboard, how long the vehicles' failsafes may take to be reported
TLS_DIR = "zenoh_tls"  # the run's zenoh certificates, in the run directory
REAP_WAIT_S = 0.5  # wall: how long a child whose token went may take to show its exit code
FROZEN_S = 1.0  # wall a child of ours may stay stopped (SIGSTOP) before it counts as lost: the zenoh lease
FAILSAFE_END_S = 30.0  # simulated: a failsafe hold that has not landed after this long ends the run
LOG_CATCH_UP_S = 5.0  # wall: how long the end of a flight may take to reach the log before the link reopens


@dataclass
class LinkWatch:
    """Which vehicle links have been up during this run, and since when each one that was is down (wall).

    A link that was up and stays down past LINK_LOST_S ends the run; one never up yet is a slow start
    (a loaded machine, a process still loading its compiled kernels) until STARTUP_TIMEOUT_S: a
    vehicle that answers late is not a lost one (a fly on a busy machine once failed 1.2 s in).
    """

    started: float
    link_timeout_s: float
    up: set[int] = field(default_factory=set)
    down_since: dict[int, float] = field(default_factory=dict)

    def verdict(self, link_ok: Sequence[bool], now: float) -> str | None:
        """Why the run must end because of a vehicle link, or None."""
        for k, ok in enumerate(link_ok):
            if ok:
                self.up.add(k)
                self.down_since.pop(k, None)
            elif k in self.up:
                if now - self.down_since.setdefault(k, now) > LINK_LOST_S:
                    return (f"lost the MAVLink link of vehicle {k + 1} (system id {k + 1}): no packet for over "
                            f"{self.link_timeout_s + LINK_LOST_S:.1f} s")
            elif now - self.started > STARTUP_TIMEOUT_S:
                return (f"vehicle {k + 1} (system id {k + 1}) sent no MAVLink packet within {STARTUP_TIMEOUT_S:.0f} s "
                        "of the start: is the sim bridge running, and does it reach the onboard's ports?")
        return None


@dataclass(frozen=True)
class SitlOptions:
    """How the flight runs (from `fly`'s options and the mission's [runtime])."""

    realtime: bool = False
    speed: float = 1.0
    attach: bool = False
    port_base: int | None = None
    zenoh_endpoint: str | None = None
    record: bool = True  # False: no flight.mcap (and so no tracking metrics): how the recorder's cost is measured
    live_port: int | None = None  # serve the recorded channels live to Foxglove on this loopback port
    signing: bool = True  # MAVLink 2 signing between onboard and vehicles, with a key made for the run
    zenoh_tls: bool = True  # zenoh over mutual TLS with access control (wire/zenoh_security.py)
    zenoh_tls_dir: Path | None = None  # certificates made beforehand (several hosts); None: new ones for the run
    zenoh_router: str | None = None  # every process a client of this router; None: the ground station listens


@dataclass
class Watch:
    """What the ground station has heard, updated from zenoh's threads."""

    status: Any = None
    status_wall: float = 0.0
    final_stats: Any = None
    stats: Any = None
    alive: set[str] = field(default_factory=set)
    lost: list[str] = field(default_factory=list)
    events: list[Any] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)


@dataclass
class SitlResult:
    """A finished SITL flight: the FlightLog (from the MCAP) and the runtime figures (no log without a recording)."""

    log: FlightLog | None
    runtime: dict[str, Any]
    mcap: Path | None
    sim_time_s: float
    wall_time_s: float
    failsafe: str = ""  # the onboard failsafe that ended the flight, empty when the mission was flown

    def raise_for_failsafe(self, report_path: Path) -> None:
        """Exit code 6 with the failsafe's cause, once the report is written."""
        if self.failsafe:
            raise UserError(f"the flight ended in the onboard failsafe: {self.failsafe} (report: {report_path}; "
                            "the events are in the MCAP)", EXIT_FAILSAFE)


class SitlFlight:
    """One run: session, recorder, children, upload, watch."""

    def __init__(self, mission: Mission, mission_path: Path, trajectory_path: Path, out: Path, opts: SitlOptions,
                 console: Console, tree_segments: np.ndarray | None = None) -> None:
        self.mission, self.mission_path, self.trajectory_path = mission, mission_path, trajectory_path
        self.tree_segments = tree_segments  # the Stage I tree's edges (E, 2, 3) for the log, when fly planned
        self.out, self.opts, self.console = out, opts, console
        self.ports, self.endpoint = run_ports(mission, opts.port_base, opts.zenoh_endpoint, tls=opts.zenoh_tls)
        self.trajectory = load_for_mission(trajectory_path, mission, "--trajectory")
        self.rate = float(mission.spec.controller.rate_hz)
        self.flight_s = self.trajectory.duration + mission.spec.simulation.settle_time_s
        self.watch = Watch()
        self.children = Children(out)
        self._continued: set[int] = set()  # indices of [[faults.process]] freezes already continued
        self.failsafe = ""
        self._failsafe_since: float | None = None  # simulated time the ground station first saw the failsafe
        self.link: GroundLink | None = None
        self.tls_dir: Path | None = None  # the certificates the run's processes use
        self._tracked_s = 0.0  # simulated time from TRACK to the end (the flight plus any pause)
        self._end_t = 0.0  # simulated time of the status that ended the flight (done, landed or the failsafe's end)

    # ------------------------------------------------------------------ zenoh
    def _subscribe(self, session: zenoh.Session) -> list:
        w = self.watch

        def on_status(sample: zenoh.Sample) -> None:
            msg = decode("OnboardStatus", sample.payload.to_bytes())
            with w.lock:
                w.status, w.status_wall = msg, time.monotonic()

        def on_stats(sample: zenoh.Sample) -> None:
            msg = decode("BridgeStats", sample.payload.to_bytes())
            with w.lock:
                w.stats = msg
                if msg.final:
                    w.final_stats = msg

        def on_event(sample: zenoh.Sample) -> None:
            msg = decode("Event", sample.payload.to_bytes())
            with w.lock:
                w.events.append(msg)

        def on_alive(sample: zenoh.Sample) -> None:
            name = str(sample.key_expr).rsplit("/", 1)[-1]
            if name not in PROCESSES:
                return  # the ground station's own link token
            with w.lock:
                if sample.kind == zenoh.SampleKind.PUT:
                    w.alive.add(name)
                elif name in w.alive:
                    w.alive.discard(name)
                    w.lost.append(name)

        return [session.declare_subscriber(topics.STATUS.key, on_status),
                session.declare_subscriber(topics.BRIDGE_STATS.key, on_stats),
                session.declare_subscriber(topics.SIM_EVENTS.key, on_event),
                session.declare_subscriber(topics.ONBOARD_EVENTS.key, on_event),
                session.liveliness().declare_subscriber(f"{topics.ALIVE}/*", on_alive, history=True)]

    def _command(self, key: str, name: str, trajectory_id: str = "", reason: str = "") -> tuple[bool, str]:
        """A command over the link session: (accepted, reason)."""
        request = encode("CommandRequest", name=name, trajectory_id=trajectory_id, reason=reason)
        for reply in self.link.session.get(key, payload=request, timeout=2.0):
            if reply.ok is not None:
                r = decode("CommandReply", reply.ok.payload.to_bytes())
                return bool(r.accepted), r.reason
        return False, "no reply within 2 s"

    # ------------------------------------------------------------------ children
    def _zenoh_access(self) -> ZenohAccess:
        """The ground station's way into zenoh: its certificate (from --zenoh-tls DIR, or a new set for the run in
        `<run>/zenoh_tls`, mode 0700) and the router, if any."""
        if not self.opts.zenoh_tls:
            return ZenohAccess(None, self.opts.zenoh_router)
        self.tls_dir = self.opts.zenoh_tls_dir or create_pki(self.out / TLS_DIR)
        return ZenohAccess(TlsIdentity.load(self.tls_dir, "ground_station"), self.opts.zenoh_router)

    def _zenoh_arguments(self) -> list[str]:
        """The children's zenoh options: the same certificates (or none) and router."""
        tls = ["--zenoh-tls", str(self.tls_dir)] if self.tls_dir is not None else ["--no-zenoh-tls"]
        return tls + (["--zenoh-router", self.opts.zenoh_router] if self.opts.zenoh_router else [])

    def _start_children(self) -> None:
        common = ["--port-base", str(self.ports.base), "--zenoh", self.endpoint, *self._signing_arguments(),
                  *self._zenoh_arguments()]
        bridge = [str(self.mission_path), *common, "--initial", str(self.trajectory_path)]
        onboard = [str(self.mission_path), *common]
        if self.opts.realtime:
            bridge += ["--realtime", "--speed", str(self.opts.speed)]
            onboard += ["--realtime"]
        self.children.start("sim_bridge", "sim_bridge", bridge)
        self.children.start("onboard", "onboard", onboard)

    def _signing_arguments(self) -> list[str]:
        """A new MAVLink signing key for this run (mode 0600 in the run directory), or --no-signing."""
        if not self.opts.signing:
            return ["--no-signing"]
        key = self.out / KEY_FILE
        key.unlink(missing_ok=True)  # a run directory used again gets a new key
        return ["--signing-key", str(create_key_file(key))]

    def _check_failures(self) -> None:
        """RuntimeFailure naming the process when a child died or a liveliness token went (after the vehicles'
        failsafes when it is the onboard)."""
        self._continue_frozen()
        with self.watch.lock:
            lost = list(self.watch.lost)
            stalled = next((e for e in self.watch.events if e.kind == "onboard_lost"), None)
        if lost:  # a killed child's connection drops a moment before it can be reaped: let its exit speak first
            child = self.children.named(lost[0])
            if child is not None:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    child.proc.wait(REAP_WAIT_S)
        dead = self.children.first_dead()
        if dead is not None:
            code = dead.exit_code()
            words = dead.last_words()
            how = f"was killed by {signal.Signals(-code).name}" if code < 0 else f"exited with code {code}"
            why = f"{dead.name.replace('_', '-')} {how} during the flight" + \
                (f": {words}" if words else "") + f" (log: {dead.log_path})"
            if dead.name == "onboard":
                why += self._vehicle_failsafes()
            raise RuntimeFailure(why)
        if lost:
            child = self.children.named(lost[0])
            state = process_state(child.proc.pid) if child is not None else ""
            how = "it is frozen (stopped)" if state == "T" else "it died, hung or lost the network"
            why = f"lost the {lost[0].replace('_', '-')} process: its zenoh liveliness token went ({how})"
            if lost[0] == "onboard":
                why += self._vehicle_failsafes()
            raise RuntimeFailure(why)
        frozen = self._frozen_child()
        if frozen is not None:
            why = f"lost the {frozen.name.replace('_', '-')} process: it is frozen (stopped for {FROZEN_S:.0f} s)"
            if frozen.name == "onboard":
                why += self._vehicle_failsafes()
            raise RuntimeFailure(why)
        if stalled is not None:  # the onboard lives (its token is there) but let lockstep wait too long
            raise RuntimeFailure(f"sim-bridge: {stalled.text}; yet the onboard process is alive: it was too slow "
                                 "(an overloaded machine, or code compiled in the middle of the flight)")

    def _vehicle_failsafes(self) -> str:
        """Wait for every vehicle's failsafe after the onboard was lost; what the vehicles did, in words. Before the
        bridge released the physics no vehicle was flying, so none owes a failsafe and none is waited for."""
        n = self.mission.system.n
        with self.watch.lock:
            released = any(e.kind == "released" for e in self.watch.events)
        if not released:
            return "; no vehicle had started flying (the physics was not yet released), so none needed its failsafe"
        deadline = time.monotonic() + FAILSAFE_REPORT_S
        while True:
            with self.watch.lock:
                losses = [e for e in self.watch.events if e.kind == "offboard_loss"]
            bridge = self.children.named("sim_bridge")
            if len(losses) >= n or time.monotonic() > deadline or bridge is None or bridge.exit_code() is not None:
                break
            time.sleep(0.05)
        if len(losses) >= n:
            return (f"; every vehicle entered its failsafe (HOLD) by t = {max(e.t for e in losses):.2f} s of "
                    "simulated time")
        return f"; only {len(losses)} of {n} vehicles reported their failsafe within {FAILSAFE_REPORT_S:.0f} s"

    def _frozen_child(self) -> Child | None:
        """A child of ours stopped (state T) for FROZEN_S, before or whatever its zenoh lease says: the lease alone
        was once seen to take over 10 s while an upload to the stopped onboard kept the link busy."""
        now = time.monotonic()
        return next((c for c in self.children.children if (c.stopped_for(now) or 0.0) >= FROZEN_S), None)

    def _continue_frozen(self) -> None:
        """SIGCONT a child that a [[faults.process]] freeze stopped, `for_s` wall seconds after it stopped."""
        for i, fault in enumerate(self.mission.spec.faults.process):
            if fault.action != "freeze" or fault.for_s is None or i in self._continued:
                continue
            child = self.children.named(fault.process)
            stopped = child.stopped_for(time.monotonic()) if child is not None else None
            if stopped is not None and stopped >= fault.for_s:
                self.children.resume(child)
                self._continued.add(i)

    def _wait_alive(self) -> None:
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while True:
            self._check_failures()
            with self.watch.lock:
                missing = [p for p in PROCESSES if p not in self.watch.alive]
            if not missing and not self.link.ready():
                missing = ["sim-bridge or onboard on the link session"]
            if not missing:
                return
            if time.monotonic() > deadline:
                how = "" if self.opts.attach else f" (logs in {self.out})"
                raise RuntimeFailure(f"{', '.join(m.replace('_', '-') for m in missing)} did not come up on zenoh "
                                     f"{self.endpoint} within {STARTUP_TIMEOUT_S:.0f} s{how}")
            time.sleep(0.05)

    # ------------------------------------------------------------------ the flight
    def fly(self) -> SitlResult:
        """Run the whole flight; the children are reaped and the MCAP finished on every exit path."""
        mcap = self.out / "flight.mcap"
        mcap.unlink(missing_ok=True)
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        access = self._zenoh_access()
        session = open_session(listen=[log_endpoint(self.endpoint)], access=access, lease_ms=LOG_LEASE_MS)
        recorder = None
        try:
            self.link = GroundLink(self.endpoint, session, PROCESSES, access)
            if self.opts.record:
                recorder = self._open_recorder(session, mcap)
            subscriptions = self._subscribe(session)
            if not self.opts.attach:
                self._start_children()
            with self.console.status(f"starting sim-bridge and onboard (zenoh {escape(self.endpoint)})"):
                self._wait_alive()
            wall, uploader = self._run(recorder)
            if self.link.cut_open():
                self._let_the_log_catch_up()
            if self.link.restore() and not self.link.wait_ready(STOP_TIMEOUT_S):
                raise RuntimeFailure(f"the children did not connect to the reopened zenoh link {self.endpoint} "
                                     f"within {STOP_TIMEOUT_S:.0f} s")
            for key in (topics.SIM_COMMAND, topics.ONBOARD_COMMAND):
                self._command(key, "stop")
            if not self.opts.attach and not self.children.wait_all(STOP_TIMEOUT_S):
                raise RuntimeFailure(f"the children did not exit within {STOP_TIMEOUT_S:.0f} s of the stop command")
            self._wait_final_stats()
            codes = {c.name: c.exit_code() for c in self.children.children}
            bad = {k: v for k, v in codes.items() if v != 0}
            if bad:
                raise RuntimeFailure(f"children exited with {bad} after the flight (logs in {self.out})")
            for s in subscriptions:
                s.undeclare()
            if recorder is None:
                return SitlResult(None, self._runtime(uploader, wall), None, self.flight_s, wall, self.failsafe)
            recorder.close()
            whole = self.failsafe or self.link.cuts  # the mission clock stopped or paused: up to the flight's end
            log = flight_log_from_mcap(mcap, None if whole else self.flight_s, self.rate, wall, until_t=self._end_t)
            return SitlResult(log, self._runtime(uploader, wall), mcap, float(log.t[-1]), wall, self.failsafe)
        finally:
            self.children.stop_all()
            if recorder is not None:
                try:
                    recorder.close()
                except Exception as exc:  # the flight's own error (if any) matters more; say what the log lost
                    self.console.print(f"[yellow]warning:[/yellow] the recorder reported: {escape(str(exc))}")
            if self.link is not None:
                self.link.close()
            session.close()

    def _open_recorder(self, session: zenoh.Session, mcap: Path) -> Recorder:
        """The run's recorder, with the mission, the plan and the cable scene."""
        recorder = Recorder(mcap, session, metadata={"mission": self.mission.name,
                                                     "trajectory": str(self.trajectory_path),
                                                     "mode": "realtime" if self.opts.realtime else "lockstep"},
                            cables=CableScene.for_mission(self.mission),
                            live_port=self.opts.live_port)
        if recorder.live_url:
            self.console.print("live view: in Foxglove, Open connection -> Foxglove WebSocket -> "
                               f"{escape(recorder.live_url)}")
        try:
            recorder.write_mission(self.mission_path.read_text(encoding="utf-8"), path=str(self.mission_path))
            recorder.log_plan(plan_scene(self.mission, self.trajectory, self.trajectory_path.parent / "path.json",
                                         self.tree_segments))
        except BaseException:
            recorder.close()
            raise
        return recorder

    def _run(self, recorder: Recorder | None) -> tuple[float, Any]:
        """Upload the lead, start, keep the stream ahead and watch until the onboard reports done."""
        rt = self.mission.spec.runtime
        corrupt = {f.index: partial(corrupt_chunk, fault=f, mission=self.mission)
                   for f in self.mission.spec.faults.chunk}
        uploader = SetpointUploader(self.link.session, self.trajectory, self.rate, rt.setpoint_chunk_s,
                                    on_chunk=recorder.log_setpoint_chunk if recorder is not None else None,
                                    corrupt=corrupt, between_tries=self._check_failures)
        uploader.upload_until(min(rt.setpoint_lead_s, uploader.duration))  # a refusal here: nothing has flown
        ok, reason = self._command(topics.ONBOARD_COMMAND, "start", uploader.trajectory_id)
        if not ok:
            raise RuntimeFailure(f"the onboard refused to start: {reason}")
        track_wall0 = done_wall = track_t0 = None
        links = LinkWatch(time.monotonic(), rt.link_timeout_s)
        with Progress(TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[info]}"),
                      console=self.console, transient=True) as bar:
            task = bar.add_task("SITL", total=self.flight_s, info="")
            while True:
                self._check_failures()
                with self.watch.lock:
                    st, st_wall = self.watch.status, self.watch.status_wall
                now = time.monotonic()
                if st is not None:
                    if st.state == "failed":
                        raise RuntimeFailure(f"the onboard mission sequence failed: {self._last_error()}")
                    if st.state in ("track", "done") and track_wall0 is None:
                        track_wall0, track_t0 = now, st.t
                    self.link.follow_faults(self.mission.spec.faults.ground_link, st.t, uploader)
                    if not self.failsafe and self.link.ready():
                        self._keep_ahead(uploader, st.mission_time + rt.setpoint_lead_s)
                    if st.failsafe and not self.failsafe:
                        self.failsafe = st.failsafe
                    if self.failsafe and self._failsafe_since is None:
                        self._failsafe_since = st.t
                    if self.failsafe and self._failsafe_over(st):
                        done_wall = now
                        break
                    self._check_links(st, now, links)
                    if track_wall0 is not None and now - st_wall > STALL_TIMEOUT_S:
                        raise RuntimeFailure(f"no onboard status for {STALL_TIMEOUT_S:.0f} s: the flight stalled at "
                                             f"mission time {st.mission_time:.2f} s")
                    bar.update(task, completed=st.mission_time, description=f"SITL {st.state}",
                               info=self._progress_text(st, track_wall0, now))
                    if st.state == "done":
                        done_wall = now
                        break
                time.sleep(0.02)
        self._tracked_s = st.t - track_t0 if track_t0 is not None else 0.0
        self._end_t = st.t
        return (done_wall - track_wall0) if track_wall0 is not None else 0.0, uploader

    def _keep_ahead(self, uploader: SetpointUploader, tau: float) -> None:
        """Upload up to mission time tau; a refused chunk ends the upload and puts the onboard into its failsafe
        (it brakes along what it holds, holds, then descends)."""
        try:
            uploader.upload_until(tau)
        except ChunkRefused as exc:
            self.failsafe = str(exc)
            ok, reason = self._command(topics.ONBOARD_COMMAND, "failsafe", reason=str(exc))
            if not ok:
                raise RuntimeFailure(f"{exc}; the onboard refused the failsafe: {reason}") from None

    def _let_the_log_catch_up(self) -> None:
        """Before a cut link reopens at the end of the flight: wait (at most LOG_CATCH_UP_S) until the onboard's status
        is a batch of ticks past the end, so the truth and control batches holding the end have reached the log.
        Under a heavy load some seconds of log data were lost while the children reconnected (a failsafe flight
        under the cold full suite lost 12 s of simulated time right after it landed); the flight's window must not
        depend on them."""
        past = self._end_t + (topics.BATCH_TICKS + 1) / self.rate
        deadline = time.monotonic() + LOG_CATCH_UP_S
        while time.monotonic() < deadline:
            self._check_failures()
            with self.watch.lock:
                st = self.watch.status
            if st is not None and st.t >= past:
                return
            time.sleep(0.02)

    def _failsafe_over(self, st: Any) -> bool:
        """A failsafe flight has ended: landed, or still holding FAILSAFE_END_S after the failsafe was seen."""
        return st.state in ("landed", "failed") or st.t - self._failsafe_since > FAILSAFE_END_S

    def _check_links(self, st: Any, now: float, links: LinkWatch) -> None:
        reason = links.verdict(st.vehicle_link_ok, now)
        if reason:
            raise RuntimeFailure(reason)

    def _progress_text(self, st: Any, track_wall0: float | None, now: float) -> str:
        rtf = st.mission_time / (now - track_wall0) if track_wall0 and now > track_wall0 else 0.0
        modes = " ".join(f"{m}{'*' if a else ''}{'' if ok else '!'}" for m, a, ok in
                         zip(st.vehicle_mode, st.vehicle_armed, st.vehicle_link_ok))
        return (f"{st.mission_time:6.1f}/{self.flight_s:.1f} s  x{rtf:4.1f} real time  buffer "
                f"{st.buffer_depth:4.1f} s  error {100 * st.position_error:5.2f} cm  {modes}")

    def _last_error(self) -> str:
        with self.watch.lock:
            errors = [e for e in self.watch.events if e.level == "error"]
        return errors[-1].text if errors else "see the events in the MCAP"

    def _wait_final_stats(self) -> None:
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            with self.watch.lock:
                if self.watch.final_stats is not None:
                    return
            time.sleep(0.02)

    def _runtime(self, uploader: Any, wall: float) -> dict[str, Any]:
        """The `runtime` object of the JSON report."""
        with self.watch.lock:
            stats = self.watch.final_stats or self.watch.stats
            st = self.watch.status
        links = dict(zip(stats.link, zip(stats.sent, stats.received, stats.lost, stats.refused))) if stats else {}
        mavlink: dict[str, Any] = {"signed": bool(stats.signed) if stats else None}
        for k in range(self.mission.system.n):
            v_sent, v_recv, v_lost, v_refused = links.get(f"vehicle{k + 1}/offboard", (0, 0, 0, 0))
            mavlink[f"vehicle{k + 1}"] = {
                "to_vehicle": {"sent": int(st.frames_to_vehicle[k]), "received": int(v_recv), "lost": int(v_lost),
                               "refused": int(v_refused)},
                "from_vehicle": {"sent": int(v_sent), "received": int(st.frames_from_vehicle[k]),
                                 "lost": int(st.frames_lost_from_vehicle[k]),
                                 "refused": int(st.frames_refused_from_vehicle[k])},
            }
        rtt = None
        if self.opts.realtime and stats is not None and stats.round_trip_samples:
            rtt = {"p50": stats.round_trip_p50_ms, "p99": stats.round_trip_p99_ms,
                   "samples": int(stats.round_trip_samples)}
        cpu = {"sim_bridge": stats.cpu_s if stats else None, "onboard": st.cpu_s,
               "ground_station": time.process_time()}
        walls = {"sim_bridge": stats.wall_s if stats else None, "onboard": st.wall_s}
        return {
            "real_time_factor": self._tracked_s / wall if wall > 0 else None,
            "mode": "realtime" if self.opts.realtime else "lockstep",
            "mavlink": mavlink,
            "setpoint_chunks": uploader.counters.as_dict(),
            "round_trip_ms": rtt,
            "cpu_s": cpu,
            "cpu_share": {k: (cpu[k] / walls[k] if walls.get(k) else None) for k in walls},
            "lockstep_resends": int(stats.resends) if stats else None,
            "faults": self._fault_figures(stats, st, self.link.cuts),
        }

    @staticmethod
    def _fault_figures(stats: Any, st: Any, link_cuts: list[tuple[float, float | None]]) -> dict[str, Any]:
        """What the [faults] did: each faulty radio's frames, ticks flown on held telemetry, refused chunks."""
        radios = {}
        if stats is not None:
            for i, name in enumerate(stats.radio):
                radios[name] = {"passed": int(stats.radio_passed[i]), "dropped": int(stats.radio_dropped[i]),
                                "delayed": int(stats.radio_delayed[i]), "duplicated": int(stats.radio_duplicated[i])}
        return {"radio": radios, "telemetry_held_ticks": [int(x) for x in st.telemetry_held],
                "ground_link_cuts": [list(cut) for cut in link_cuts],
                "chunks_refused": int(st.chunks_refused), "odometry_refused": int(st.odometry_refused),
                "acks_ignored": int(st.acks_ignored), "failsafe": st.failsafe or None,
                "bridge_free_running": bool(stats.free_running) if stats is not None else None}
