"""[faults] section: faults injected into a SITL flight, in simulated time and seeded (docs/design.md, "Faults").

Link faults are played by each vehicle's simulated radio in the sim bridge (sim_bridge/radio.py);
process faults by the process itself at the first tick at or after `at_s` (a real SIGKILL or
SIGSTOP), and the ground station continues a frozen process after `for_s`; chunk faults by the
ground station's uploader (ground_station/runtime/chunk_faults.py); a ground-link cut by the ground
station, which closes its link session (setpoints, commands, its liveliness token) for the window.
Empty by default.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import in_range, non_negative, param, probability

MAX_DELAY_S = 1.0  # a radio that holds frames longer is a cut link: say so with `cut`
DIRECTIONS = ("telemetry", "commands", "both")  # telemetry: vehicle -> onboard; commands: onboard -> vehicle
PROCESSES = ("onboard", "sim_bridge")
CORRUPTIONS = ("bit_flip", "trajectory_id", "non_finite", "outside_workspace", "too_fast", "tension")
ACTIONS = ("kill", "freeze")


@dataclass(frozen=True)
class LinkFault:
    """What one vehicle's radio does to the frames between the onboard and that vehicle, within a time window."""

    vehicle: int = param(0, doc="system id of the vehicle (1..n); 0: every vehicle", check=non_negative,
                         hint="e.g. vehicle = 2")
    direction: str = param("both", doc="telemetry (vehicle -> onboard), commands (onboard -> vehicle) or both",
                           choices=DIRECTIONS, hint='e.g. direction = "telemetry"')
    start_s: float = param(0.0, doc="simulated time the fault begins, s", check=non_negative, hint="e.g. 5")
    end_s: float | None = param(None, doc="simulated time the fault ends, s (default: never)", check=non_negative,
                                hint="e.g. 6.5")
    cut: bool = param(False, doc="every frame in the window is lost", hint="cut = true")
    drop: float = param(0.0, doc="probability that a frame is lost", check=probability, hint="e.g. 0.2")
    duplicate: float = param(0.0, doc="probability that a frame arrives twice", check=probability,
                             hint="e.g. 0.05")
    delay_s: float = param(0.0, doc="fixed delay of every frame, s (rounded to the nearest controller tick)",
                           check=in_range(0.0, MAX_DELAY_S), hint="e.g. 0.01")
    jitter_s: float = param(0.0, doc="extra delay drawn uniformly in [0, jitter_s] per frame, s: frames arrive "
                            "out of order", check=in_range(0.0, MAX_DELAY_S), hint="e.g. 0.02")

    def covers(self, t: float) -> bool:
        """The window holds simulated time t."""
        return t >= self.start_s and (self.end_s is None or t < self.end_s)


@dataclass(frozen=True)
class ProcessFault:
    """A process killed (SIGKILL) or frozen (SIGSTOP) by itself at a simulated time."""

    process: str = param(doc="which process", choices=PROCESSES, hint='process = "onboard"')
    action: str = param(doc="kill: SIGKILL; freeze: SIGSTOP", choices=ACTIONS, hint='action = "kill"')
    at_s: float = param(doc="simulated time of the fault, s", check=non_negative, hint="e.g. 8")
    for_s: float | None = param(None, doc="freeze: wall seconds before the ground station continues it "
                                "(SIGCONT); default: frozen until the run ends", check=in_range(0.0, 600.0),
                                hint="e.g. 1.5")


@dataclass(frozen=True)
class ChunkFault:
    """A setpoint chunk the ground station corrupts before it sends it (the onboard must refuse it)."""

    index: int = param(doc="chunk number (0 is the first; chunks are [runtime] setpoint_chunk_s long)",
                       check=non_negative, hint="e.g. index = 8")
    corruption: str = param(doc="bit_flip (a byte of the message), trajectory_id (another stream's), non_finite, "
                            "outside_workspace, too_fast (10 x the velocity) or tension (10 x the cable forces); "
                            "all but bit_flip keep a valid checksum", choices=CORRUPTIONS,
                            hint='e.g. corruption = "non_finite"')


@dataclass(frozen=True)
class GroundLinkFault:
    """The ground station's zenoh link session closed for a window (its log session records on)."""

    start_s: float = param(doc="simulated time the ground station closes its link session, s", check=non_negative,
                           hint="e.g. start_s = 6")
    end_s: float = param(doc="simulated time it opens it again, s", check=non_negative, hint="e.g. end_s = 14")


@dataclass(frozen=True)
class FaultsParams:
    """The faults of one flight; none by default."""

    seed: int = param(0, doc="seed of every random fault decision (drops, delays, duplicates)",
                      check=non_negative, hint="e.g. 7")
    link: tuple[LinkFault, ...] = param((), doc="[[faults.link]] tables", hint="see README, Faults")
    process: tuple[ProcessFault, ...] = param((), doc="[[faults.process]] tables", hint="see README, Faults")
    chunk: tuple[ChunkFault, ...] = param((), doc="[[faults.chunk]] tables", hint="see README, Faults")
    ground_link: tuple[GroundLinkFault, ...] = param((), doc="[[faults.ground_link]] tables",
                                                     hint="see README, Faults")

    @property
    def any(self) -> bool:
        """Some fault is configured."""
        return bool(self.link or self.process or self.chunk or self.ground_link)
