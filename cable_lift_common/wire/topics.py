"""The zenoh key expressions of a run, their messages, rates and QoS (defined once; README lists them).

All keys live under `cable_lift/v<WIRE_VERSION>/`. Streams that the log must hold whole are
published reliably with congestion control BLOCK, so zenoh never drops them (the recorder's queue is
unbounded, so it never holds zenoh up); requests (setpoint upload, commands) are zenoh queries
answered by the owner.
"""

from __future__ import annotations

from dataclasses import dataclass

from .messages import WIRE_VERSION

ROOT = f"cable_lift/v{WIRE_VERSION}"
#: per-tick streams go out in batches of this many ticks (a zenoh put to a subscriber costs 60-80 us of CPU in
#: each process here, a tick under 1 ms: fewer puts make recording cheaper; 50 ticks are 0.5 s at 100 Hz)
BATCH_TICKS = 50


@dataclass(frozen=True)
class Topic:
    """A published stream: key expression, message (wire.messages), who publishes, how often."""

    key: str
    message: str
    publisher: str
    rate: str


TRUTH = Topic(f"{ROOT}/sim/truth", "GroundTruthBatch", "sim_bridge", "every tick, in batches of BATCH_TICKS")
MAVLINK = Topic(f"{ROOT}/sim/mavlink", "MavlinkFrames", "sim_bridge", "every frame, in batches of BATCH_TICKS ticks")
BRIDGE_STATS = Topic(f"{ROOT}/sim/stats", "BridgeStats", "sim_bridge", "1 Hz of simulated time, and at exit")
SIM_EVENTS = Topic(f"{ROOT}/sim/events", "Event", "sim_bridge", "on events")
CONTROL = Topic(f"{ROOT}/onboard/control", "ControlOutputBatch", "onboard", "every tick, in batches of BATCH_TICKS")
STATUS = Topic(f"{ROOT}/onboard/status", "OnboardStatus", "onboard", "10 Hz of simulated time")
ONBOARD_EVENTS = Topic(f"{ROOT}/onboard/events", "Event", "onboard", "on events (every sequence transition)")
GROUND_EVENTS = Topic(f"{ROOT}/ground_station/events", "Event", "ground_station", "on events")
STREAMS = (TRUTH, MAVLINK, BRIDGE_STATS, SIM_EVENTS, CONTROL, STATUS, ONBOARD_EVENTS, GROUND_EVENTS)
EVENT_STREAMS = (SIM_EVENTS, ONBOARD_EVENTS, GROUND_EVENTS)

# queryables: request message -> reply message
SETPOINT_UPLOAD = f"{ROOT}/onboard/setpoints"  # SetpointChunk -> ChunkAck
ONBOARD_COMMAND = f"{ROOT}/onboard/command"  # CommandRequest (start | abort | land | stop) -> CommandReply
SIM_COMMAND = f"{ROOT}/sim/command"  # CommandRequest (stop) -> CommandReply

ALIVE = f"{ROOT}/alive"  # liveliness tokens: ALIVE/<process>


def alive_key(process: str) -> str:
    """The liveliness token of one process (sim_bridge, onboard, ground_station)."""
    return f"{ALIVE}/{process}"
