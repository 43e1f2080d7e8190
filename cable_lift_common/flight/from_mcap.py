"""A SITL flight's FlightLog from its MCAP alone: the same record the in-process loop returns.

The tracked window runs from the tick on which the vehicles entered OFFBOARD (mission time 0, the
in-process loop's tick 0) over the reference's duration plus the settle time: tick k of the
in-process loop is the SITL tick release + k. At
each of them the sim bridge's GroundTruth gives the state (tensions under that tick's commands)
and the onboard's ControlOutput the reference and the desired cable directions and attitudes;
tension extremes and slack events cover the physics steps between the window's first and last tick.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..so3 import quat_wxyz_to_rot
from ..wire.messages import decode
from .log import FlightLog
from .mcap_reader import decode_with_schema, read_messages

TRUTH_TOPIC, CONTROL_TOPIC, STATUS_TOPIC, SETPOINTS_TOPIC = ("/sim/truth", "/onboard/control", "/onboard/status",
                                                            "/setpoints")
PLAN_TOPIC = "/plan/scene"
TRACKING_STATES = ("track", "done")


class FlightLogError(ValueError):
    """The log does not hold a complete tracked window."""


def _rotations(flat, n: int) -> np.ndarray:
    q = np.asarray(flat, dtype=float).reshape(n, 4)
    return np.array([quat_wxyz_to_rot(qi) for qi in q])


@dataclass
class RunRecord:
    """What a run's MCAP holds, read in one pass: per-tick truth and control by tick, events in order, the
    uploaded setpoint chunks, the last onboard status, each topic's message count and log times."""

    truth: dict[int, Any] = field(default_factory=dict)  # tick -> GroundTruth
    control: dict[int, Any] = field(default_factory=dict)  # tick -> ControlOutput
    events: list[Any] = field(default_factory=list)  # Event, as logged by every process
    setpoints: list[Any] = field(default_factory=list)  # SetpointChunk
    status: Any = None  # the last OnboardStatus
    plan: Any = None  # the plan's foxglove.SceneUpdate (/plan/scene), decoded with the schema in the file
    counts: dict[str, int] = field(default_factory=dict)
    times_ns: dict[str, list[int]] = field(default_factory=dict)
    truncated: bool = False  # the file ended early (a killed writer): only its complete chunks were read


_DECODED = {TRUTH_TOPIC: "GroundTruth", CONTROL_TOPIC: "ControlOutput", STATUS_TOPIC: "OnboardStatus",
            SETPOINTS_TOPIC: "SetpointChunk"}


def read_run(path: str | Path, topics: list[str] | None = None) -> RunRecord:
    """One pass over a run's MCAP (or only `topics`), decoding the streams a review and the metrics need."""
    run = RunRecord()
    messages = read_messages(path, topics=topics)
    for m in messages:
        run.counts[m.topic] = run.counts.get(m.topic, 0) + 1
        run.times_ns.setdefault(m.topic, []).append(m.log_time_ns)
        if m.topic == PLAN_TOPIC:
            run.plan = decode_with_schema(messages.schemas[m.schema_name], m.schema_name, m.data)
            continue
        kind = _DECODED.get(m.topic) or ("Event" if m.topic.endswith("/events") and m.schema_name.endswith(".Event")
                                         else None)
        if kind is None:
            continue
        msg = decode(kind, m.data)
        if kind == "GroundTruth":
            run.truth[int(msg.tick)] = msg
        elif kind == "ControlOutput":
            run.control[int(msg.tick)] = msg
        elif kind == "OnboardStatus":
            run.status = msg
        elif kind == "SetpointChunk":
            run.setpoints.append(msg)
        else:
            run.events.append(msg)
    run.truncated = messages.truncated
    run.events.sort(key=lambda e: e.t)
    return run


def flight_log_from_mcap(path: str | Path, duration_s: float | None, rate_hz: float,
                         wall_time_s: float = 0.0, until_t: float | None = None) -> FlightLog:
    """The tracked window (see flight_log) of a run's MCAP as a FlightLog."""
    return flight_log(read_run(path, topics=[TRUTH_TOPIC, CONTROL_TOPIC]), duration_s, rate_hz, wall_time_s, path,
                      until_t)


def tracking_release(run: RunRecord, rate_hz: float, path: str | Path = "") -> int:
    """The tick on which the vehicles entered OFFBOARD (mission time 0), from the first ControlOutput tracking."""
    tracking = [c for c in run.control.values() if c.state in TRACKING_STATES]
    if not tracking:
        raise FlightLogError(f"{path}: no ControlOutput in TRACK: the flight never started tracking")
    first = min(tracking, key=lambda c: c.tick)
    return int(first.tick) - int(round(first.mission_time * rate_hz))


def flight_log(run: RunRecord, duration_s: float | None, rate_hz: float, wall_time_s: float = 0.0,
               path: str | Path = "", until_t: float | None = None) -> FlightLog:
    """The tracked window of a read run as a FlightLog: mission time 0 .. duration_s; with duration_s None (a flight
    a failsafe ended or a lost link paused), up to simulated time until_t (where its ground station saw it end), or
    without it up to the last tick with truth and control. Every tick of the window must be in the log."""
    truth, control = run.truth, run.control
    release = tracking_release(run, rate_hz, path)
    if duration_s is not None:
        ticks = int(round(duration_s * rate_hz))
    elif until_t is not None:
        ticks = int(round(until_t * rate_hz)) - release
    else:
        ticks = max(k for k in truth if k in control) - release
    window = range(release, release + ticks + 1)
    missing = [k for k in window if k not in truth or k not in control]
    if missing:
        raise FlightLogError(f"{path}: {len(missing)} of {len(window)} ticks of the tracked window lack truth or "
                             f"control (first: tick {missing[0]}); the flight ended early or the log is cut")
    g = [truth[k] for k in window]
    c = [control[k] for k in window]
    n = len(g[0].tensions)
    steps = g[1:]  # the periods that end inside the window
    return FlightLog(
        t=np.array([(k - release) / rate_hz for k in window]),
        position=np.array([x.payload_position for x in g]),
        rotation=np.array([quat_wxyz_to_rot(x.payload_quaternion_wxyz) for x in g]),
        ref_position=np.array([x.setpoint_position for x in c]),
        ref_rotation=np.array([quat_wxyz_to_rot(x.setpoint_quaternion_wxyz) for x in c]),
        cable_directions=np.array([np.reshape(x.cable_directions, (n, 3)) for x in g]),
        cable_directions_desired=np.array([np.reshape(x.cable_directions_desired, (n, 3)) for x in c]),
        uav_rotations=np.array([_rotations(x.uav_quaternions_wxyz, n) for x in g]),
        uav_rotations_desired=np.array([_rotations(x.uav_quaternions_desired_wxyz, n) for x in c]),
        uav_positions=np.array([np.reshape(x.uav_positions, (n, 3)) for x in g]),
        tensions=np.array([x.tensions for x in g]),
        min_tensions=np.min([x.step_min_tensions for x in steps], axis=0) if steps else np.array(g[0].tensions),
        max_tensions=np.max([x.step_max_tensions for x in steps], axis=0) if steps else np.array(g[0].tensions),
        slack_events=int(g[-1].slack_events - g[0].slack_events),
        saturated_ticks=int(g[-1].saturated_ticks - g[0].saturated_ticks),
        wall_time_s=wall_time_s,
    )
