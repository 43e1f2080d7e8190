"""Each vehicle's simulated radio to the onboard computer: the [faults] link faults, in simulated ticks.

A radio carries one direction of one vehicle's offboard link (telemetry: vehicle -> onboard;
commands: onboard -> vehicle). While a fault's window holds the tick's time, each frame is lost
(`cut`, or with probability `drop`), delayed by `delay_s` plus a uniform share of `jitter_s`
(rounded to the nearest tick: the bridge moves frames once a tick, so jitter reorders frames across
ticks) and sent twice with probability `duplicate`. The draws of tick k come from a generator
seeded with (seed, vehicle slot, direction, k), taken in the order the frames pass, so a faulty
flight is the same in every lockstep run, whatever the wall clock does.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from cable_lift_common.params.faults import FaultsParams, LinkFault

TELEMETRY, COMMANDS = "telemetry", "commands"
_DIRECTION_CODE = {TELEMETRY: 0, COMMANDS: 1}


@dataclass
class RadioCounters:
    """Frames through one radio."""

    passed: int = 0  # frames that went in
    dropped: int = 0
    delayed: int = 0  # delivered one tick or more later
    duplicated: int = 0


class Radio:
    """One direction of one vehicle's link, with the faults that concern it."""

    def __init__(self, slot: int, direction: str, faults: list[LinkFault], seed: int, rate_hz: float) -> None:
        self.slot, self.direction = slot, direction
        self.faults = faults
        self.seed = seed
        self.rate = float(rate_hz)
        self.counters = RadioCounters()
        self._held: list[tuple[int, int, bytes]] = []  # (due tick, order, frame)
        self._order = 0
        self._tick = -1
        self._rng: np.random.Generator | None = None

    @classmethod
    def for_link(cls, faults: FaultsParams, slot: int, system_id: int, direction: str,
                 rate_hz: float) -> "Radio | None":
        """The radio of vehicle `system_id` (ports slot `slot`) in `direction`, or None when no fault concerns it."""
        mine = [f for f in faults.link if f.vehicle in (0, system_id) and f.direction in (direction, "both")]
        return cls(slot, direction, mine, faults.seed, rate_hz) if mine else None

    def active(self, t: float) -> list[LinkFault]:
        """The faults whose window holds simulated time t."""
        return [f for f in self.faults if f.covers(t)]

    def _generator(self, tick: int) -> np.random.Generator:
        if tick != self._tick:
            self._tick = tick
            self._rng = np.random.default_rng([self.seed, self.slot, _DIRECTION_CODE[self.direction], tick])
        assert self._rng is not None
        return self._rng

    def transmit(self, tick: int, frames: list[bytes]) -> list[bytes]:
        """Frames handed to the radio at `tick`: those delivered now (earlier delayed ones first); the rest wait."""
        out = self.due(tick)
        active = self.active(tick / self.rate) if frames else []
        if not active:
            out.extend(frames)
            self.counters.passed += len(frames)
            return out
        rng = self._generator(tick)
        for frame in frames:
            self.counters.passed += 1
            lost, duplicate, delay_s = False, False, 0.0
            for f in active:
                u_drop, u_dup, u_jitter = rng.random(3)
                lost |= f.cut or u_drop < f.drop
                duplicate |= u_dup < f.duplicate
                delay_s += f.delay_s + u_jitter * f.jitter_s
            if lost:
                self.counters.dropped += 1
                continue
            copies = 2 if duplicate else 1
            self.counters.duplicated += copies - 1
            ticks = math.floor(delay_s * self.rate + 0.5)  # the nearest tick: the mean delay is kept
            if ticks <= 0:
                out.extend([frame] * copies)
                continue
            self.counters.delayed += 1
            for _ in range(copies):
                heapq.heappush(self._held, (tick + ticks, self._order, frame))
                self._order += 1
        return out

    def due(self, tick: int) -> list[bytes]:
        """Delayed frames whose delivery tick has come, in the order they are due."""
        out = []
        while self._held and self._held[0][0] <= tick:
            out.append(heapq.heappop(self._held)[2])
        return out
