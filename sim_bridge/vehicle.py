"""One simulated vehicle's flight-mode logic, after PX4: arming, OFFBOARD entry and offboard-loss failsafe.

Rules (docs/design.md, "Runtime"), all in simulated time:
- arm and disarm are always accepted (the vehicle has no pre-arm checks to fail);
- OFFBOARD is accepted only while setpoints stream faster than 2 Hz: more than two
  SET_ATTITUDE_TARGETs in the last second and the newest younger than OFFBOARD_MIN_PERIOD_S;
  it is denied when disarmed (result_param2 REASON_NOT_ARMED) or without a stream (REASON_NO_STREAM);
- a parameter that encodes no state (arm param1 other than 0 or 1, a non-finite mode) is denied, as PX4's
  commander denies an unsupported ARM_DISARM param (REASON_BAD_PARAM, REASON_UNKNOWN_MODE);
- in OFFBOARD, no setpoint for longer than the offboard-loss timeout (PX4's COM_OF_LOSS_T) puts the
  vehicle into HOLD, its failsafe: level attitude, thrust for its share of the hover.
What the autopilot tracks: OFFBOARD the latest setpoint; HOLD armed the failsafe command; disarmed
zero thrust.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array
from cable_lift_common.wire import mavlink as mav

OFFBOARD_MIN_RATE_HZ = 2.0
OFFBOARD_MIN_PERIOD_S = 1.0 / OFFBOARD_MIN_RATE_HZ
REASON_NOT_ARMED, REASON_NO_STREAM, REASON_UNKNOWN_MODE, REASON_BAD_PARAM = 1, 2, 3, 4
REASONS = {REASON_NOT_ARMED: "not armed", REASON_NO_STREAM: "no setpoint stream above 2 Hz",
           REASON_UNKNOWN_MODE: "mode not supported (OFFBOARD and HOLD only)",
           REASON_BAD_PARAM: "param1 must be 1 (arm) or 0 (disarm)"}


@dataclass(frozen=True)
class CommandResult:
    """The COMMAND_ACK to send and the event to report."""

    result: int
    reason: int
    text: str


class VehicleModes:
    """Arming state, PX4 mode and the latest offboard setpoint of vehicle k."""

    def __init__(self, k: int, max_thrust: float, hover_thrust: float, offboard_timeout_s: float) -> None:
        self.k = k
        self.system_id = mav.vehicle_system_id(k)
        self.max_thrust = float(max_thrust)
        self.hover_thrust = float(hover_thrust)
        self.offboard_timeout_s = float(offboard_timeout_s)
        self.armed = False
        self.mode = mav.MODE_HOLD
        self._setpoint_times: deque[float] = deque()
        self.target_rotation = np.eye(3)
        self.target_thrust = 0.0
        self.target_rates: Array | None = None

    @property
    def mode_name(self) -> str:
        """The mode as a GCS names it."""
        return mav.MODE_NAMES[self.mode]

    @property
    def in_offboard(self) -> bool:
        """Armed and flying the offboard setpoints."""
        return self.armed and self.mode == mav.MODE_OFFBOARD

    def on_setpoint(self, t: float, target: mav.AttitudeTarget) -> None:
        """A SET_ATTITUDE_TARGET arrived at simulated time t: count it, latch the fields type_mask keeps."""
        self._setpoint_times.append(t)
        while self._setpoint_times and self._setpoint_times[0] <= t - 1.0:
            self._setpoint_times.popleft()
        if target.rotation is not None:
            self.target_rotation = target.rotation
        if target.thrust_n is not None:
            self.target_thrust = target.thrust_n
        self.target_rates = target.body_rates

    def _streaming(self, t: float) -> bool:
        recent = [s for s in self._setpoint_times if s > t - 1.0]
        return len(recent) > 2 and t - recent[-1] < OFFBOARD_MIN_PERIOD_S

    def command(self, t: float, command: int, params: tuple[float, ...]) -> CommandResult:
        """Handle a COMMAND_LONG (arm/disarm, DO_SET_MODE) at simulated time t."""
        if command == mav.CMD_ARM_DISARM:
            if not -0.5 < params[0] < 1.5:  # NaN too: a garbled param must not disarm a flying vehicle
                return CommandResult(mav.RESULT_DENIED, REASON_BAD_PARAM, f"vehicle {self.system_id}: arm/disarm "
                                     f"param1 {params[0]} denied, {REASONS[REASON_BAD_PARAM]}")
            arm = params[0] >= 0.5
            changed = arm != self.armed
            self.armed = arm
            if not arm:
                self.mode = mav.MODE_HOLD
            word = "armed" if arm else "disarmed"
            return CommandResult(mav.RESULT_ACCEPTED, 0, f"vehicle {self.system_id} {word}" +
                                 ("" if changed else " (already)"))
        if command == mav.CMD_DO_SET_MODE:
            mode = (_mode_number(params[1]), _mode_number(params[2]))
            if mode == mav.MODE_HOLD:
                self.mode = mode
                return CommandResult(mav.RESULT_ACCEPTED, 0, f"vehicle {self.system_id} in HOLD")
            if mode != mav.MODE_OFFBOARD:
                return self._denied(REASON_UNKNOWN_MODE, mode)
            if not self.armed:
                return self._denied(REASON_NOT_ARMED, mode)
            if not self._streaming(t):
                return self._denied(REASON_NO_STREAM, mode)
            self.mode = mode
            return CommandResult(mav.RESULT_ACCEPTED, 0, f"vehicle {self.system_id} in OFFBOARD")
        return CommandResult(mav.RESULT_UNSUPPORTED, 0, f"vehicle {self.system_id}: command {command} not supported")

    def _denied(self, reason: int, mode: tuple[int, int]) -> CommandResult:
        name = mav.MODE_NAMES.get(mode, f"{mode[0]}.{mode[1]}")
        return CommandResult(mav.RESULT_DENIED, reason, f"vehicle {self.system_id}: {name} denied, {REASONS[reason]}")

    def check_offboard_loss(self, t: float) -> str | None:
        """Enter the failsafe when OFFBOARD setpoints stopped for longer than the timeout; returns the event text."""
        if self.mode != mav.MODE_OFFBOARD:
            return None
        last = self._setpoint_times[-1] if self._setpoint_times else -np.inf
        if t - last <= self.offboard_timeout_s:
            return None
        self.mode = mav.MODE_HOLD
        return (f"vehicle {self.system_id}: offboard lost ({t - last:.2f} s without setpoint), failsafe HOLD"
                if np.isfinite(last) else f"vehicle {self.system_id}: offboard lost, failsafe HOLD")

    def output(self) -> tuple[Array, float, Array | None]:
        """(attitude target, collective thrust N, body-rate feed-forward) the autopilot tracks now."""
        if not self.armed:
            return np.eye(3), 0.0, None
        if self.mode == mav.MODE_OFFBOARD:
            return self.target_rotation, self.target_thrust, self.target_rates
        return np.eye(3), self.hover_thrust, None


def _mode_number(param: float) -> int:
    """A DO_SET_MODE main or sub mode from its float param; -1 (no mode) for NaN or inf, which int() refuses."""
    return int(param) if math.isfinite(param) else -1
