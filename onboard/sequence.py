"""The onboard's mission sequence, a small explicit state machine stepped once per controller tick.

    IDLE --start--> WAIT_VEHICLES --all heartbeats--> HOVER --hover_stream_s--> ARMING --all armed-->
    OFFBOARD --all in OFFBOARD--> TRACK --end of stream + settle--> DONE
    (abort: any flying state -> HOLD; land: -> LANDING -> LANDED; a denied command -> FAILED;
     failsafe: -> HOLD for failsafe_hold_s, then LANDING once every vehicle flies OFFBOARD;
     ground station lost: TRACK -> PAUSED at the end of the buffered stream -> TRACK once it is back)

A stop from TRACK (abort, failsafe, the end of what a lost ground station uploaded) brakes along the
planned path: mission time runs on ever slower until the payload rests (a `TimeWarp` from rate 1 to
0), so the stop stays inside the planned corridor and does not swing the payload as a step to zero
velocity would; resuming from PAUSED is the same warp from 0 to 1.

Commands the vehicles must acknowledge (arm, OFFBOARD) are sent again every RETRY_S to those that
have not, as MAVLink's command protocol does on a lossy link.

Before TRACK every tick flies the stream's first setpoint with a fresh controller (the physics is
held until all vehicles fly OFFBOARD), so the tick on which the vehicles enter OFFBOARD is the
in-process loop's tick 0: its controller carries on into TRACK, and mission time counts from it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from cable_lift_common.analytic_reference import AnalyticReference, Line
from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.system_model import SystemParams, hover_equilibrium


class State(str, Enum):
    """Sequence states (their values are what status and events carry)."""

    IDLE = "idle"
    WAIT_VEHICLES = "wait_vehicles"
    HOVER = "hover"
    ARMING = "arming"
    OFFBOARD = "offboard"
    TRACK = "track"
    DONE = "done"
    HOLD = "hold"
    PAUSED = "paused"  # at rest on the planned path where the buffered stream ends: the ground station is lost
    LANDING = "landing"
    LANDED = "landed"
    FAILED = "failed"


BRAKE_SHARE = 0.5  # braking decelerates at this share of a_max
RETRY_S = 0.5  # a vehicle's unacknowledged arm or mode command is sent again after this long
PREFLIGHT = {State.IDLE, State.WAIT_VEHICLES, State.HOVER, State.ARMING, State.OFFBOARD}
FLYING = {State.TRACK, State.DONE, State.HOLD, State.PAUSED, State.LANDING, State.LANDED}


@dataclass
class TickPlan:
    """What the sequence decided for one tick."""

    setpoint: PayloadSetpoint
    fresh_controller: bool  # pre-flight: start the controller anew (no integral carried over)
    mission_time: float
    arm_to: list[int] = field(default_factory=list)  # vehicles (0..n-1) to send the arm command to
    offboard_to: list[int] = field(default_factory=list)  # vehicles to send DO_SET_MODE OFFBOARD to
    underrun: bool = False
    transitions: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class TimeWarp:
    """Mission time along the planned path from tau0 at tick0, at a rate s = dtau/dt that goes linearly from s0 to
    s1 over `duration` s of flight time and stays s1 after: a brake (s1 = 0) or a resumption (s0 = 0, s1 = 1)."""

    tau0: float
    tick0: int
    duration: float  # s of flight time
    s0: float = 1.0
    s1: float = 0.0

    def time_scale(self, t: float) -> tuple[float, float, float]:
        """(tau, s, ds/dt) t seconds after the warp began; s is exactly s1 from `duration` on."""
        T = self.duration
        if t >= T:
            return self.tau0 + 0.5 * (self.s0 + self.s1) * T + self.s1 * (t - T), self.s1, 0.0
        c = (self.s1 - self.s0) / T
        return self.tau0 + self.s0 * t + 0.5 * c * t * t, self.s0 + c * t, c


@dataclass(frozen=True)
class VehicleView:
    """What the onboard knows of the vehicles at this tick (from HEARTBEAT and COMMAND_ACK)."""

    heard: list[bool]  # a HEARTBEAT has arrived from vehicle i
    armed_acked: list[bool]  # COMMAND_ACK accepted for the arm command
    offboard_acked: list[bool]  # COMMAND_ACK accepted for DO_SET_MODE OFFBOARD
    denied: str  # the first denial text, empty when none
    in_offboard: list[bool] | None = None  # the newest HEARTBEAT says armed in OFFBOARD (None: not known)


class MissionSequence:
    """The state machine; the runtime feeds it ticks and vehicle knowledge and flies its TickPlan."""

    def __init__(self, system: SystemParams, rate_hz: float, hover_stream_s: float, settle_s: float,
                 v_max: float, a_max: float,
                 landing_target: Callable[[np.ndarray], tuple[np.ndarray | None, str]],
                 failsafe_hold_s: float = 2.0, coverage: Callable[[], float] | None = None) -> None:
        self.system = system
        self.landing_target = landing_target
        self.rate = float(rate_hz)
        self.hover_ticks = int(round(hover_stream_s * rate_hz))
        self.retry_ticks = max(1, int(round(RETRY_S * rate_hz)))
        self.failsafe_hold_ticks = int(round(failsafe_hold_s * rate_hz))
        self.failsafe_reason = ""  # the first failsafe's cause, empty when none
        self._descend_tick: int | None = None  # failsafe: the tick from which the descent may start
        self._lost_s = 0.0  # flight time the mission clock lost in TRACK (underruns, a pause and its resumption)
        self.warp: TimeWarp | None = None  # the mission clock while braking or resuming
        self._stopped_at: float | None = None  # mission time where a brake came to rest (held until TRACK resumes)
        self.coverage = coverage  # mission time the buffered stream reaches (None: all of it)
        self.settle_s = float(settle_s)
        self.v_max, self.a_max = float(v_max), float(a_max)
        self.state = State.IDLE
        self.entered_tick = 0
        self.release_tick: int | None = None
        self._mode_tick = 0
        self.duration = 0.0  # of the stream
        self.hold: PayloadSetpoint | None = None
        self.landing: AnalyticReference | None = None
        self._landing_t0 = 0.0
        self.last_setpoint: PayloadSetpoint | None = None
        self.failure = ""
        self.pending: str | None = None  # abort | land, applied at the next tick

    def _go(self, state: State, tick: int, plan: TickPlan, why: str) -> None:
        plan.transitions.append(f"{self.state.value} -> {state.value}: {why}")
        self.state, self.entered_tick = state, tick

    def mission_time(self, tick: int) -> float:
        """Time along the trajectory at this tick (0 before TRACK): the warp's while braking or resuming, standing
        still at a stop and while the stream underruns."""
        if self.release_tick is None:
            return 0.0
        if self.warp is not None:
            return self._warp_at(tick)[0]
        if self._stopped_at is not None and self.state != State.TRACK:
            return self._stopped_at
        return (tick - self.release_tick) / self.rate - self._lost_s

    def _warp_at(self, tick: int) -> tuple[float, float, float]:
        """The warp's (tau, s, ds/dt) at this tick."""
        assert self.warp is not None
        return self.warp.time_scale((tick - self.warp.tick0) / self.rate)

    def _rate_at(self, tick: int) -> float:
        """The mission clock's rate s = dtau/dt at this tick (1 without a warp)."""
        return self._warp_at(tick)[1] if self.warp is not None else 1.0

    def _keep_clock_at(self, tick: int, tau: float) -> None:
        """The linear mission clock reads tau at tick (after an underrun or a finished resumption)."""
        self.warp = None
        self._lost_s = (tick - self.release_tick) / self.rate - tau

    def request_failsafe(self, reason: str) -> None:
        """A failsafe from the runtime (telemetry or a vehicle lost): applied at the next tick, the first one kept."""
        if not self.failsafe_reason:
            self.failsafe_reason = reason
            self.pending = "failsafe"

    def start(self, duration: float) -> None:
        """The ground station's start command: leave IDLE."""
        self.duration = float(duration)
        self.state = State.WAIT_VEHICLES

    def hover_at(self, p: np.ndarray, rotation: np.ndarray) -> PayloadSetpoint:
        """A still setpoint at p with the hover cable forces (vertical, the static shares)."""
        z = np.zeros(3)
        forces = np.zeros((self.system.n, 3))
        forces[:, 2] = hover_equilibrium(self.system).tensions
        return PayloadSetpoint(0.0, np.array(p, float), z, z, z, z, np.array(rotation, float), z, z, forces)

    def step(self, tick: int, first: PayloadSetpoint, sample, covers, view: VehicleView,
             ground: bool = True) -> TickPlan:
        """Advance the machine by one tick; `sample(tau)` and `covers(tau)` read the setpoint buffer; `ground`: the
        ground station is connected (it keeps the stream coming)."""
        plan = TickPlan(first, True, self.mission_time(tick))
        if view.denied and self.state in PREFLIGHT:
            self.failure = view.denied
            self._go(State.FAILED, tick, plan, view.denied)
        st = self.state
        if st == State.WAIT_VEHICLES and all(view.heard):
            self._go(State.HOVER, tick, plan, "every vehicle's HEARTBEAT heard")
        elif st == State.HOVER and tick - self.entered_tick >= self.hover_ticks:
            self._go(State.ARMING, tick, plan, f"hover setpoint streamed {self.hover_ticks / self.rate:.2f} s")
        elif st == State.ARMING and all(view.armed_acked):
            self._go(State.OFFBOARD, tick, plan, "every vehicle armed")
        elif st == State.OFFBOARD and all(view.offboard_acked):
            self.release_tick = self._mode_tick
            since = self._mode_tick / self.rate
            self._go(State.TRACK, tick, plan, f"every vehicle in OFFBOARD since t = {since:.3f} s")
        self._retry_commands(tick, plan, view)
        if self.pending and self.state in FLYING | PREFLIGHT:
            self._apply_pending(tick, plan)
        if (self.state == State.HOLD and self._descend_tick is not None and tick >= self._descend_tick
                and view.in_offboard is not None and all(view.in_offboard)):
            self._descend_tick = None
            self.pending = "land"
            self._apply_pending(tick, plan)
        plan.mission_time = self.mission_time(tick)
        self._choose_setpoint(tick, plan, sample, covers, ground)
        self.last_setpoint = plan.setpoint
        return plan

    def _retry_commands(self, tick: int, plan: TickPlan, view: VehicleView) -> None:
        """Arm and OFFBOARD to the vehicles that have not acknowledged them, on entry and every RETRY_S; in a
        failsafe hold, OFFBOARD to those that left it."""
        if (tick - self.entered_tick) % self.retry_ticks:
            return
        if self.state == State.ARMING:
            plan.arm_to = [k for k, ok in enumerate(view.armed_acked) if not ok]
        elif self.state == State.OFFBOARD:
            plan.offboard_to = [k for k, ok in enumerate(view.offboard_acked) if not ok]
            self._mode_tick = tick  # the physics starts when the last of them is accepted
        elif self.state == State.HOLD and self.failsafe_reason and view.in_offboard is not None:
            plan.offboard_to = [k for k, ok in enumerate(view.in_offboard) if not ok]

    def _braking_setpoint(self, tick: int, sample, covers) -> PayloadSetpoint:
        """The warped setpoint while the brake runs; at rest (or where the stream ends) the hold there."""
        tau, s, _ = self._warp_at(tick)
        if s <= 0.0 or not covers(tau):
            last = self.last_setpoint
            self.hold = self.hover_at(last.position, last.rotation)
            self._stopped_at = last.t
            self.warp = None
            return self.hold
        return self._warped_setpoint(tick, sample)

    def _warped_setpoint(self, tick: int, sample) -> PayloadSetpoint:
        """The planned path's setpoint at the warp's time tau, its derivatives by the chain rule with ds/dt = c
        constant (dx = v s, d2x = a s^2 + v c, d3x = j s^3 + 3 a s c, d4x = snap s^4 + 6 j s^2 c + 3 a c^2); the
        cable forces blend between the planned ones and the hover's as s^2."""
        tau, s, ds = self._warp_at(tick)
        sp = sample(tau)
        hover = self.hover_at(sp.position, sp.rotation).cable_forces
        a, j = sp.acceleration, sp.jerk
        return PayloadSetpoint(sp.t, sp.position, sp.velocity * s, a * s * s + sp.velocity * ds,
                               j * s ** 3 + 3.0 * a * s * ds, sp.snap * s ** 4 + 6.0 * j * s * s * ds
                               + 3.0 * a * ds * ds, sp.rotation, sp.angular_velocity * s,
                               sp.angular_acceleration * s * s + sp.angular_velocity * ds,
                               hover + (sp.cable_forces - hover) * s * s)

    def _brake_from(self, tick: int, ref: PayloadSetpoint) -> TimeWarp | None:
        """A stop along the path from TRACK (None elsewhere, or at the trajectory's end; PAUSED's own brake goes on):
        from the clock's rate s0, decelerating at BRAKE_SHARE a_max, or harder so that it stops within what is
        buffered (it stops at tau0 + s0 T / 2)."""
        if self.state == State.PAUSED:
            return self.warp
        if self.state != State.TRACK or ref.t >= self.duration:
            return None
        tau0 = self.mission_time(tick)
        s0 = self._rate_at(tick)
        if s0 <= 0.0:
            return None
        room = 2.0 * (self.coverage() - tau0) / s0 if self.coverage is not None else np.inf
        speed = float(np.linalg.norm(ref.velocity))  # the path's speed times s0
        return TimeWarp(tau0, tick, max(min(speed / (BRAKE_SHARE * self.a_max), room), 1.0 / self.rate), s0, 0.0)

    def _apply_pending(self, tick: int, plan: TickPlan) -> None:
        what, self.pending = self.pending, None
        ref = self.last_setpoint
        if ref is None or self.state in PREFLIGHT:
            self.failure = self.failsafe_reason if what == "failsafe" else f"{what} before take-off"
            self._go(State.FAILED if what in ("abort", "failsafe") else self.state, tick, plan, self.failure)
            return
        if what == "failsafe" and self.state in (State.HOLD, State.LANDING, State.LANDED):
            plan.transitions.append(f"failsafe while {self.state.value}: {self.failsafe_reason}; carrying on")
            return
        self.hold = self.hover_at(ref.position, ref.rotation)
        self.warp = self._brake_from(tick, ref)  # every hold from TRACK brakes first
        braking = f"braking along the path for {self.warp.duration:.2f} s, then " if self.warp else ""
        if what == "abort":
            self._go(State.HOLD, tick, plan, f"abort commanded: {braking}holding")
            return
        if what == "failsafe":
            braking_ticks = int(round(self.warp.duration * self.rate)) if self.warp else 0
            self._descend_tick = tick + braking_ticks + self.failsafe_hold_ticks
            self._go(State.HOLD, tick, plan, f"failsafe: {self.failsafe_reason}; {braking}holding "
                     f"{self.failsafe_hold_ticks / self.rate:.1f} s, then descending once every vehicle flies "
                     "OFFBOARD")
            return
        end, why = self.landing_target(ref.position)
        if end is None:
            self._go(State.HOLD, tick, plan, f"land refused ({why}): {braking}holding")
            return
        self.warp = None  # the descent is its own reference
        self.landing = AnalyticReference([Line(ref.position, end)], self.system, self.v_max, self.a_max)
        self._landing_t0 = tick / self.rate
        self._go(State.LANDING, tick, plan, f"land commanded: {why}")

    def _choose_setpoint(self, tick: int, plan: TickPlan, sample, covers, ground: bool) -> None:
        st = self.state
        if st in PREFLIGHT or st == State.FAILED:
            return  # the first setpoint, fresh controller
        plan.fresh_controller = False
        if st == State.TRACK:
            tau = plan.mission_time
            if tau >= self.duration + self.settle_s - 0.5 / self.rate:
                self._go(State.DONE, tick, plan, f"trajectory flown ({self.duration:.2f} s + {self.settle_s:.2f} s "
                         "settle)")
            if covers(tau):
                plan.setpoint = self._warped_setpoint(tick, sample) if self.warp is not None else sample(tau)
                if self.warp is not None and self._rate_at(tick) == 1.0:
                    self._keep_clock_at(tick, tau)  # resumed: the clock runs at rate 1 again
                if not ground and self.state == State.TRACK:
                    self._pause_if_due(tick, plan, tau)
            else:
                last = self.last_setpoint
                plan.setpoint = self.hover_at(last.position, last.rotation) if last else plan.setpoint
                plan.underrun = True
                self._keep_clock_at(tick + 1, tau)  # resume where the stream stopped, not further on
                if not ground and last is not None:  # lost with nothing left to brake on: rest here, resume later
                    end = self.coverage() if self.coverage is not None else tau  # where the last setpoint was
                    self.hold, self._stopped_at = plan.setpoint, min(end, tau)
                    self._go(State.PAUSED, tick, plan, f"the ground station is lost at the end of the buffered "
                             f"stream ({self._stopped_at:.2f} s): holding there, then waiting for it")
        elif st == State.DONE:
            plan.setpoint = sample(self.duration + self.settle_s)
        elif st in (State.HOLD, State.PAUSED) and self.warp is not None:
            plan.setpoint = self._braking_setpoint(tick, sample, covers)
        elif st == State.PAUSED:
            plan.setpoint = self.hold
            if ground:
                self._resume_if_covered(tick, plan, sample, covers)
        elif st == State.HOLD or st == State.LANDED:
            plan.setpoint = self.hold
        elif st == State.LANDING:
            assert self.landing is not None
            t = tick / self.rate - self._landing_t0
            plan.setpoint = self.landing.sample(t)
            if t >= self.landing.duration:
                self.hold = self.hover_at(plan.setpoint.position, plan.setpoint.rotation)
                self._go(State.LANDED, tick, plan, "landing height reached")

    def braking_room(self, tick: int) -> float:
        """Mission time a stop from this tick's speed at BRAKE_SHARE a_max runs on for (plus 1.5 ticks): what the
        buffer should hold past now, so that a lost ground station never leaves the flight without room to brake."""
        speed = float(np.linalg.norm(self.last_setpoint.velocity)) if self.last_setpoint is not None else 0.0
        return self._rate_at(tick) * speed / (BRAKE_SHARE * self.a_max) / 2.0 + 1.5 / self.rate

    def _pause_if_due(self, tick: int, plan: TickPlan, tau: float) -> None:
        """Ground station lost: fly on while what is buffered leaves room to brake at BRAKE_SHARE a_max, then brake
        to rest where it ends (PAUSED)."""
        room = self.coverage() - tau if self.coverage is not None else np.inf
        if room > self.braking_room(tick):
            return
        self.warp = self._brake_from(tick, plan.setpoint)
        if self.warp is None:  # at rest already
            self._stopped_at = tau
        self.hold = self.hover_at(plan.setpoint.position, plan.setpoint.rotation)
        self._go(State.PAUSED, tick, plan, f"the ground station is lost and the buffered stream ends at "
                 f"{self.coverage():.2f} s: braking to rest there, then waiting for it")

    def _resume_if_covered(self, tick: int, plan: TickPlan, sample, covers) -> None:
        """Ground station back: once the stream reaches past what speeding up to rate 1 at BRAKE_SHARE a_max uses
        (T / 2 of mission time), resume TRACK with that warp."""
        tau = self._stopped_at
        speed = float(np.linalg.norm(sample(tau).velocity))
        T = max(speed / (BRAKE_SHARE * self.a_max), 1.0 / self.rate)
        if not covers(tau + 0.5 * T):
            return
        self.warp, self._stopped_at = TimeWarp(tau, tick, T, 0.0, 1.0), None
        self._go(State.TRACK, tick, plan, f"the ground station is back: resuming at mission time {tau:.2f} s, "
                 f"speeding up over {T:.2f} s")
        plan.setpoint = self._warped_setpoint(tick, sample)
