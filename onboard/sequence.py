"""The onboard's mission sequence, a small explicit state machine stepped once per controller tick.

    IDLE --start--> WAIT_VEHICLES --all heartbeats--> HOVER --hover_stream_s--> ARMING --all armed-->
    OFFBOARD --all in OFFBOARD--> TRACK --end of stream + settle--> DONE
    (abort: any flying state -> HOLD; land: -> LANDING -> LANDED; a denied command -> FAILED)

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
    LANDING = "landing"
    LANDED = "landed"
    FAILED = "failed"


PREFLIGHT = {State.IDLE, State.WAIT_VEHICLES, State.HOVER, State.ARMING, State.OFFBOARD}
FLYING = {State.TRACK, State.DONE, State.HOLD, State.LANDING, State.LANDED}


@dataclass
class TickPlan:
    """What the sequence decided for one tick."""

    setpoint: PayloadSetpoint
    fresh_controller: bool  # pre-flight: start the controller anew (no integral carried over)
    mission_time: float
    send_arm: bool = False
    send_offboard: bool = False
    underrun: bool = False
    transitions: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class VehicleView:
    """What the onboard knows of the vehicles at this tick (from HEARTBEAT and COMMAND_ACK)."""

    heard: list[bool]  # a HEARTBEAT has arrived from vehicle i
    armed_acked: list[bool]  # COMMAND_ACK accepted for the arm command
    offboard_acked: list[bool]  # COMMAND_ACK accepted for DO_SET_MODE OFFBOARD
    denied: str  # the first denial text, empty when none


class MissionSequence:
    """The state machine; the runtime feeds it ticks and vehicle knowledge and flies its TickPlan."""

    def __init__(self, system: SystemParams, rate_hz: float, hover_stream_s: float, settle_s: float,
                 v_max: float, a_max: float,
                 landing_target: Callable[[np.ndarray], tuple[np.ndarray | None, str]]) -> None:
        self.system = system
        self.landing_target = landing_target
        self.rate = float(rate_hz)
        self.hover_ticks = int(round(hover_stream_s * rate_hz))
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
        """Time along the trajectory at this tick (0 before TRACK)."""
        return 0.0 if self.release_tick is None else (tick - self.release_tick) / self.rate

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

    def step(self, tick: int, first: PayloadSetpoint, sample, covers, view: VehicleView) -> TickPlan:
        """Advance the machine by one tick; `sample(tau)` and `covers(tau)` read the setpoint buffer."""
        plan = TickPlan(first, True, self.mission_time(tick))
        if view.denied and self.state in PREFLIGHT:
            self.failure = view.denied
            self._go(State.FAILED, tick, plan, view.denied)
        st = self.state
        if st == State.WAIT_VEHICLES and all(view.heard):
            self._go(State.HOVER, tick, plan, "every vehicle's HEARTBEAT heard")
        elif st == State.HOVER and tick - self.entered_tick >= self.hover_ticks:
            self._go(State.ARMING, tick, plan, f"hover setpoint streamed {self.hover_ticks / self.rate:.2f} s")
            plan.send_arm = True
        elif st == State.ARMING and all(view.armed_acked):
            self._go(State.OFFBOARD, tick, plan, "every vehicle armed")
            plan.send_offboard = True
            self._mode_tick = tick
        elif st == State.OFFBOARD and all(view.offboard_acked):
            self.release_tick = self._mode_tick
            since = self._mode_tick / self.rate
            self._go(State.TRACK, tick, plan, f"every vehicle in OFFBOARD since t = {since:.3f} s")
        if self.pending and self.state in FLYING | PREFLIGHT:
            self._apply_pending(tick, plan)
        plan.mission_time = self.mission_time(tick)
        self._choose_setpoint(tick, plan, sample, covers)
        self.last_setpoint = plan.setpoint
        return plan

    def _apply_pending(self, tick: int, plan: TickPlan) -> None:
        what, self.pending = self.pending, None
        ref = self.last_setpoint
        if ref is None or self.state in PREFLIGHT:
            self._go(State.FAILED if what == "abort" else self.state, tick, plan, f"{what} before take-off")
            self.failure = f"{what} before take-off"
            return
        self.hold = self.hover_at(ref.position, ref.rotation)
        if what == "abort":
            self._go(State.HOLD, tick, plan, "abort commanded: holding the current setpoint")
            return
        end, why = self.landing_target(ref.position)
        if end is None:
            self._go(State.HOLD, tick, plan, f"land refused ({why}): holding the current setpoint")
            return
        self.landing = AnalyticReference([Line(ref.position, end)], self.system, self.v_max, self.a_max)
        self._landing_t0 = tick / self.rate
        self._go(State.LANDING, tick, plan, f"land commanded: {why}")

    def _choose_setpoint(self, tick: int, plan: TickPlan, sample, covers) -> None:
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
                plan.setpoint = sample(tau)
            else:
                last = self.last_setpoint
                plan.setpoint = self.hover_at(last.position, last.rotation) if last else plan.setpoint
                plan.underrun = True
        elif st == State.DONE:
            plan.setpoint = sample(self.duration + self.settle_s)
        elif st == State.HOLD or st == State.LANDED:
            plan.setpoint = self.hold
        elif st == State.LANDING:
            assert self.landing is not None
            t = tick / self.rate - self._landing_t0
            plan.setpoint = self.landing.sample(t)
            if t >= self.landing.duration:
                self.hold = self.hover_at(plan.setpoint.position, plan.setpoint.rotation)
                self._go(State.LANDED, tick, plan, "landing height reached")
