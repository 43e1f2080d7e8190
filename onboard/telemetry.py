"""What the onboard learns from the vehicles' MAVLink: each tick's estimate, modes, arming and acks.

A tick is complete when the ODOMETRY of every vehicle and of the payload tracker with the same
time_usec has arrived; `SystemEstimate` is built from those messages alone (the onboard never sees
the simulator's memory). Messages the onboard does not use are counted from their header and not
decoded (cable_lift_common.wire.mavlink.frame_message_id).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from cable_lift_common.frames import enu_from_odometry_rows
from cable_lift_common.wire import mavlink as mav

from .controller import SystemEstimate

USED = {mav.MSG_ID[name] for name in ("ODOMETRY", "HEARTBEAT", "COMMAND_ACK")}


@dataclass
class VehicleLinkState:
    """One vehicle as seen over its link."""

    system: int
    heard: bool = False
    armed: bool = False
    mode: str = "?"
    last_frame_wall: float = field(default_factory=time.perf_counter)
    arm_acked: bool = False
    offboard_acked: bool = False
    denied: str = ""

    def link_ok(self, now: float, timeout_s: float) -> bool:
        """Any frame from the vehicle within the timeout: the link is up even before its first HEARTBEAT (1 Hz),
        which only the mission sequence waits for."""
        return now - self.last_frame_wall < timeout_s

    def on_ack(self, f: dict) -> None:
        """COMMAND_ACK (decoded fields) for our arm or mode command."""
        ok = f["result"] == mav.RESULT_ACCEPTED
        if f["command"] == mav.CMD_ARM_DISARM:
            self.arm_acked = ok
        elif f["command"] == mav.CMD_DO_SET_MODE:
            self.offboard_acked = ok
        if not ok and not self.denied:
            self.denied = (f"vehicle {self.system} denied command {f['command']} (result {f['result']}, "
                           f"reason {f['result_param2']})")


class TickAssembler:
    """Collects ODOMETRY by stamp until every vehicle and the payload tracker have reported."""

    def __init__(self, vehicles: int) -> None:
        self.vehicles = vehicles
        self._pending: dict[int, dict[int, list[float]]] = {}
        self.last_complete = -1

    def add(self, source: int, t_us: int, row: list[float]) -> None:
        """An ODOMETRY's fields (mav.odometry_row) from source: vehicle index 0..n-1, or -1 for the tracker."""
        if t_us <= self.last_complete:
            return  # a resent tick already flown
        self._pending.setdefault(t_us, {})[source] = row

    def complete(self) -> list[tuple[int, dict[int, list[float]]]]:
        """Ticks now complete, oldest first; older incomplete ticks are dropped (their packets were lost)."""
        done = []
        for stamp in sorted(self._pending):
            parts = self._pending[stamp]
            if len(parts) == self.vehicles + 1:
                done.append((stamp, parts))
                self.last_complete = stamp
        if done:
            self._pending = {s: p for s, p in self._pending.items() if s > self.last_complete}
        return done


def estimate_from(parts: dict[int, list[float]], vehicles: int) -> SystemEstimate:
    """The SystemEstimate of one complete tick (ENU/FLU), every body converted in one call."""
    p, r, v, w = enu_from_odometry_rows(np.array([parts[k] for k in range(vehicles)] + [parts[-1]]))
    return SystemEstimate(p[-1], v[-1], r[-1], w[-1], p[:-1], v[:-1], r[:-1], w[:-1])
