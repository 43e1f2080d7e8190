"""What the onboard learns from the vehicles' MAVLink: each tick's estimate, modes, arming and acks.

A tick is flown when the payload tracker's ODOMETRY of that time_usec has arrived, with every
vehicle's ODOMETRY of the same stamp that came (a missing one is held: TickAssembler);
`SystemEstimate` is built from those messages alone (the onboard never sees the simulator's memory).
Messages the onboard does not use are counted from their header and not decoded
(cable_lift_common.wire.mavlink.frame_message_id). An ODOMETRY no tick can be flown on (a non-finite
value, a quaternion near zero, a stamp the SET_ATTITUDE_TARGET echo cannot carry or far ahead of the
last tick flown) is counted in `TickAssembler.refused` and dropped, and a COMMAND_ACK of a command
the onboard does not send (or an IN_PROGRESS one) in `VehicleLinkState.acks_ignored`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from cable_lift_common.frames import enu_from_odometry_rows
from cable_lift_common.wire import mavlink as mav

from .controller import SystemEstimate

USED = {mav.MSG_ID[name] for name in ("ODOMETRY", "HEARTBEAT", "COMMAND_ACK")}
PAYLOAD_HISTORY = 200  # ticks of the tracker's rows kept, so that a late vehicle row can still be held from
ACKED_COMMANDS = (mav.CMD_ARM_DISARM, mav.CMD_DO_SET_MODE)  # the commands the onboard sends
MAX_STAMP_US = (2**32 - 1) * 1000  # the tick's SET_ATTITUDE_TARGET echoes the stamp in time_boot_ms, a uint32 of ms
MAX_AHEAD_US = 60_000_000  # a stamp further past the last tick flown is refused: it would make every later tick late
NON_FINITE, BAD_QUATERNION, BAD_STAMP = "non_finite", "bad_quaternion", "bad_stamp"  # why an ODOMETRY is refused


@dataclass
class VehicleLinkState:
    """One vehicle as seen over its link."""

    system: int
    heard: bool = False
    armed: bool = False
    mode: str = "?"
    last_frame_wall: float = field(default_factory=time.perf_counter)
    left_offboard: str = ""  # set when a HEARTBEAT shows the vehicle out of OFFBOARD after one showed it in
    arm_acked: bool = False
    offboard_acked: bool = False
    denied: str = ""
    acks_ignored: int = 0  # COMMAND_ACKs of commands the onboard did not send, or not final (IN_PROGRESS)

    @property
    def in_offboard(self) -> bool:
        """The newest HEARTBEAT says armed in OFFBOARD."""
        return self.armed and self.mode == "OFFBOARD"

    def link_ok(self, now: float, timeout_s: float) -> bool:
        """Any frame from the vehicle within the timeout: the link is up even before its first HEARTBEAT (1 Hz),
        which only the mission sequence waits for."""
        return now - self.last_frame_wall < timeout_s

    def on_ack(self, f: dict) -> None:
        """COMMAND_ACK (decoded fields) for our arm or mode command; any other ack is counted and ignored, so a
        stray denial cannot fail the mission."""
        if f["command"] not in ACKED_COMMANDS or f["result"] == mav.mavlink2.MAV_RESULT_IN_PROGRESS:
            self.acks_ignored += 1
            return
        ok = f["result"] == mav.RESULT_ACCEPTED
        if f["command"] == mav.CMD_ARM_DISARM:
            self.arm_acked = ok
        else:
            self.offboard_acked = ok
        if not ok and not self.denied:
            self.denied = (f"vehicle {self.system} denied command {f['command']} (result {f['result']}, "
                           f"reason {f['result_param2']})")


@dataclass(frozen=True)
class AssembledTick:
    """One tick's ODOMETRY rows by source (vehicle 0..n-1, tracker -1) and, for each vehicle flown on an older
    row, that row's age and the tracker's row of the same stamp."""

    stamp_us: int
    parts: dict[int, list[float]]
    held: dict[int, tuple[float, list[float] | None]]  # vehicle -> (age s, payload row when its row was fresh;
    #                                                       None: never heard, flown at its hover place)


class TickAssembler:
    """Collects ODOMETRY by stamp; the payload tracker's closes a tick.

    The bridge sends the tracker's ODOMETRY after every vehicle's, so when it arrives the tick's vehicle
    rows that are coming are in. A vehicle whose row is missing (its radio lost or delayed it) is flown on
    its newest row, held relative to the payload (`estimate_from`), or at its hover place above the
    payload before its first row; so every tick the tracker closes is answered, and lockstep goes on. A
    row that arrives after its tick was flown still becomes the newest one to hold from.
    """

    def __init__(self, vehicles: int, max_ahead_us: int = MAX_AHEAD_US) -> None:
        """max_ahead_us: how far past the last tick flown a stamp may be (lockstep: one controller period)."""
        self.vehicles = vehicles
        self.max_ahead_us = max_ahead_us
        self.refused: dict[str, int] = {}  # ODOMETRY rows dropped, per reason
        self._pending: dict[int, dict[int, list[float]]] = {}
        self.last_complete = -1
        self._fresh: list[tuple[int, list[float], list[float]] | None] = [None] * vehicles  # (stamp, row, payload)
        self._payload_rows: dict[int, list[float]] = {}  # the tracker's rows of the last PAYLOAD_HISTORY ticks

    def add(self, source: int, t_us: int, row: list[float]) -> None:
        """An ODOMETRY's fields (mav.odometry_row) from source: vehicle index 0..n-1, or -1 for the tracker."""
        reason = self._refusal(t_us, row)
        if reason is not None:
            self.refused[reason] = self.refused.get(reason, 0) + 1
            return
        if t_us <= self.last_complete:
            fresh = self._fresh[source] if source >= 0 else None
            if source >= 0 and t_us in self._payload_rows and (fresh is None or fresh[0] < t_us):
                self._fresh[source] = (t_us, row, self._payload_rows[t_us])  # late, but newer than the held one
            return  # its tick was flown (or it is a resent tick)
        self._pending.setdefault(t_us, {})[source] = row

    def _refusal(self, t_us: int, row: list[float]) -> str | None:
        """Why a row must not be flown on, or None: NaN would stay in the controller's integral, a zero quaternion
        divides by zero in the estimate, and a far-future stamp would close a tick that makes the real ones late."""
        if not math.isfinite(sum(row)):  # NaN or inf anywhere (float32 fields cannot overflow the sum)
            return NON_FINITE
        if not math.hypot(*row[3:7]) > 0.5:  # ODOMETRY carries unit quaternions
            return BAD_QUATERNION
        if t_us > MAX_STAMP_US or (self.last_complete >= 0 and t_us > self.last_complete + self.max_ahead_us):
            return BAD_STAMP
        return None

    @property
    def closed_with_gaps(self) -> bool:
        """Some tick's tracker row is in while one of its vehicle rows is not (worth one more look at the sockets)."""
        return any(-1 in parts and len(parts) <= self.vehicles for parts in self._pending.values())

    def complete(self) -> list[AssembledTick]:
        """Ticks now closed, oldest first; older ticks without the tracker's row are dropped (lost)."""
        done = []
        for stamp in sorted(self._pending):
            parts = self._pending[stamp]
            if -1 not in parts:
                continue
            held: dict[int, tuple[float, list[float] | None]] = {}
            for k in range(self.vehicles):
                if k in parts:
                    self._fresh[k] = (stamp, parts[k], parts[-1])
                elif self._fresh[k] is None:
                    parts[k] = parts[-1]  # a placeholder: estimate_from puts it at its hover place
                    held[k] = (stamp * 1e-6, None)
                else:
                    fresh_stamp, row, payload_then = self._fresh[k]  # type: ignore[misc]
                    parts[k] = row
                    held[k] = ((stamp - fresh_stamp) * 1e-6, payload_then)
            done.append(AssembledTick(stamp, parts, held))
            self.last_complete = stamp
            self._payload_rows[stamp] = parts[-1]
            if len(self._payload_rows) > PAYLOAD_HISTORY:
                del self._payload_rows[min(self._payload_rows)]
        if done:
            self._pending = {s: p for s, p in self._pending.items() if s > self.last_complete}
        return done


def estimate_from(parts: dict[int, list[float]], vehicles: int,
                  held: dict[int, tuple[float, list[float] | None]] | None = None,
                  hover_offsets: np.ndarray | None = None) -> SystemEstimate:
    """The SystemEstimate of one tick (ENU/FLU), every body converted in one call. A held vehicle keeps its
    position and velocity relative to the payload from when its row was fresh (its cable's direction and rate
    held), and its attitude and body rates; one never heard sits at the payload plus its `hover_offsets` row
    (attach point plus a vertical cable), level and moving with the payload."""
    held = held or {}
    extra = [k for k in held if held[k][1] is not None]
    rows = [parts[k] for k in range(vehicles)] + [parts[-1]] + [held[k][1] for k in extra]
    p, r, v, w = enu_from_odometry_rows(np.array(rows))
    for i, k in enumerate(extra):
        then = vehicles + 1 + i
        p[k] += p[vehicles] - p[then]
        v[k] += v[vehicles] - v[then]
    for k in held:
        if held[k][1] is None:
            assert hover_offsets is not None, "a vehicle never heard needs hover_offsets"
            p[k], v[k], r[k], w[k] = p[vehicles] + hover_offsets[k], v[vehicles], np.eye(3), 0.0
    n = vehicles
    return SystemEstimate(p[n], v[n], r[n], w[n], p[:n], v[:n], r[:n], w[:n])
