"""Every project message on the wire, defined once: fields, units, frames (the uORB msg/ of this stack).

The messages are protobuf (proto3), built at import from the table below, so zenoh payloads and the
MCAP log share one definition and any protobuf reader decodes them from the schema in the log
(`file_descriptor_set()`), without this project's code. Conventions: ENU world, FLU body, SI units,
quaternions (w, x, y, z), vectors of n items flattened row-major (`uav_positions` is n x 3).
Every message carries `t`, simulated seconds since the sim bridge booted (its lockstep clock).
The package name carries the wire version: a change that breaks readers bumps it.
"""

from __future__ import annotations

from functools import cache
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from .protobuf_wire import length_delimited

WIRE_VERSION = 1
PACKAGE = f"cable_lift.v{WIRE_VERSION}"

_F = descriptor_pb2.FieldDescriptorProto
_TYPES = {"double": _F.TYPE_DOUBLE, "uint32": _F.TYPE_UINT32, "uint64": _F.TYPE_UINT64, "bool": _F.TYPE_BOOL,
          "string": _F.TYPE_STRING, "bytes": _F.TYPE_BYTES}

# message -> [(field, type, repeated, unit and meaning)]; field numbers follow the order (append only)
MESSAGES: dict[str, list[tuple[str, str, bool, str]]] = {
    "GroundTruth": [
        ("t", "double", False, "s, simulated time of this state"),
        ("tick", "uint64", False, "controller tick index k (t = k / rate)"),
        ("released", "bool", False, "physics running (false: pre-flight hold at the initial state)"),
        ("payload_position", "double", True, "m, ENU (3)"),
        ("payload_velocity", "double", True, "m/s, ENU (3)"),
        ("payload_quaternion_wxyz", "double", True, "payload FLU body -> ENU (4)"),
        ("payload_omega", "double", True, "rad/s, payload body (3)"),
        ("cable_directions", "double", True, "unit q_i from payload to UAV i, ENU (n x 3)"),
        ("cable_omegas", "double", True, "rad/s, cable angular velocity omega_i, ENU (n x 3)"),
        ("tensions", "double", True, "N, cable tension T_i under the thrusts commanded at t (n)"),
        ("uav_positions", "double", True, "m, ENU (n x 3)"),
        ("uav_velocities", "double", True, "m/s, ENU (n x 3)"),
        ("uav_quaternions_wxyz", "double", True, "UAV FLU body -> ENU (n x 4)"),
        ("uav_omegas", "double", True, "rad/s, UAV body (n x 3)"),
        ("thrusts", "double", True, "N, collective thrust commanded to the physics at t, before saturation (n)"),
        ("slack", "bool", True, "cable i slack in the step that ended at t (n)"),
        ("saturated", "bool", True, "thrust of UAV i clipped in the step that ended at t (n)"),
        ("step_min_tensions", "double", True, "N, smallest tension over the physics steps that ended at t (n)"),
        ("step_max_tensions", "double", True, "N, largest tension over the physics steps that ended at t (n)"),
        ("slack_events", "uint32", False, "taut -> slack transitions since boot"),
        ("saturated_ticks", "uint32", False, "autopilot ticks with some thrust clipped since boot"),
    ],
    "ControlOutput": [
        ("t", "double", False, "s, simulated time of the estimate this output answers"),
        ("tick", "uint64", False, "controller tick index"),
        ("mission_time", "double", False, "s, time along the trajectory (0 before tracking)"),
        ("state", "string", False, "mission sequence state (onboard.sequence)"),
        ("setpoint_position", "double", True, "m, ENU, payload reference position (3)"),
        ("setpoint_velocity", "double", True, "m/s, ENU (3)"),
        ("setpoint_quaternion_wxyz", "double", True, "payload reference attitude R_ref (4)"),
        ("cable_directions_desired", "double", True, "q_id, ENU (n x 3)"),
        ("cable_forces_desired", "double", True, "N, mu_i, ENU (n x 3)"),
        ("cable_directions", "double", True, "q_i as estimated from telemetry, ENU (n x 3)"),
        ("uav_quaternions_desired_wxyz", "double", True, "R_id commanded, FLU -> ENU (n x 4)"),
        ("thrusts", "double", True, "N, collective thrust commanded (n)"),
        ("force", "double", True, "N, F_d, ENU (3)"),
        ("moment", "double", True, "N m, M_d, payload body (3)"),
        ("position_error_integral", "double", True, "m s, ENU (3)"),
        ("position_error", "double", False, "m, |x_0 - x_ref| from the estimate"),
        ("attitude_error_deg", "double", False, "deg, geodesic angle between R_0 (estimated) and R_ref"),
        ("swing_deg", "double", True, "deg, each estimated cable's angle from the vertical (n)"),
        ("cable_config_errors", "double", True, "Psi_q = 1 - q_d . q per cable, estimated q (n)"),
        ("uav_config_errors", "double", True, "Psi = tr(I - R_d^T R) / 2 per UAV, estimated R (n)"),
    ],
    "OnboardStatus": [
        ("t", "double", False, "s, simulated time"),
        ("state", "string", False, "mission sequence state"),
        ("mission_time", "double", False, "s, time along the trajectory"),
        ("duration", "double", False, "s, trajectory duration plus settle time (0 before upload)"),
        ("trajectory_id", "string", False, "id of the buffered setpoint stream"),
        ("buffered_until", "double", False, "s of mission time the setpoint buffer reaches"),
        ("buffer_depth", "double", False, "s, buffered_until - mission_time"),
        ("stream_complete", "bool", False, "every chunk of the stream has arrived"),
        ("underruns", "uint32", False, "ticks that held the last setpoint because the next had not arrived"),
        ("position_error", "double", False, "m, |x_0 - x_ref|"),
        ("attitude_error_deg", "double", False, "deg, geodesic angle between R_0 and R_ref"),
        ("vehicle_link_ok", "bool", True, "vehicle i heard from within the link timeout (n)"),
        ("vehicle_mode", "string", True, "vehicle i's PX4 mode name from its HEARTBEAT (n)"),
        ("vehicle_armed", "bool", True, "vehicle i armed (n)"),
        ("frames_to_vehicle", "uint32", True, "MAVLink frames sent to vehicle i (n)"),
        ("frames_from_vehicle", "uint32", True, "MAVLink frames received from vehicle i (n)"),
        ("frames_lost_from_vehicle", "uint32", True, "gaps in vehicle i's sequence numbers (n)"),
        ("cpu_s", "double", False, "s, CPU time of the onboard process so far"),
        ("wall_s", "double", False, "s, wall time since the onboard process started"),
        ("telemetry_held", "uint32", True, "ticks flown on vehicle i's held estimate, its ODOMETRY missing (n)"),
        ("failsafe", "string", False, "the failsafe's cause, empty when none"),
        ("chunks_refused", "uint32", False, "setpoint chunks refused (malformed, foreign, out of limits)"),
        ("frames_refused_from_vehicle", "uint32", True, "frames from vehicle i not acted on: unsigned, bad "
                                                        "signature, replayed or malformed (n)"),
        ("odometry_refused", "uint32", False, "ODOMETRY rows dropped: non-finite, a quaternion near zero, a stamp "
                                              "out of reach (onboard.telemetry)"),
        ("acks_ignored", "uint32", False, "COMMAND_ACKs of commands the onboard did not send, or not final"),
    ],
    "BridgeStats": [
        ("t", "double", False, "s, simulated time"),
        ("ticks", "uint64", False, "controller ticks simulated"),
        ("link", "string", True, "per link end: vehicle<id>/offboard, vehicle<id>/gcs, tracker/..."),
        ("sent", "uint32", True, "frames sent on the link"),
        ("received", "uint32", True, "frames received on the link"),
        ("lost", "uint32", True, "gaps in the peer's sequence numbers"),
        ("resends", "uint32", False, "lockstep ticks whose telemetry was sent again"),
        ("refused", "uint32", True, "frames received on the link and not acted on: unsigned, bad signature, "
                                    "replayed (mavlink_signing) or malformed"),
        ("signed", "bool", False, "MAVLink 2 signing is on"),
        ("round_trip_p50_ms", "double", False, "ms, telemetry sent -> its command back (realtime mode)"),
        ("round_trip_p99_ms", "double", False, "ms"),
        ("round_trip_samples", "uint32", False, "commands measured"),
        ("cpu_s", "double", False, "s, CPU time of the bridge so far"),
        ("wall_s", "double", False, "s, wall time since the bridge started"),
        ("final", "bool", False, "the bridge's last report before it exits"),
        ("radio", "string", True, "per faulty radio ([faults.link]): vehicle<id>/telemetry or vehicle<id>/commands"),
        ("radio_passed", "uint32", True, "frames handed to the radio"),
        ("radio_dropped", "uint32", True, "frames the radio lost"),
        ("radio_delayed", "uint32", True, "frames delivered one tick or more late"),
        ("radio_duplicated", "uint32", True, "extra copies delivered"),
        ("free_running", "bool", False, "lockstep gave up on a silent onboard: ticks paced to the wall clock"),
    ],
    "SetpointChunk": [
        ("trajectory_id", "string", False, "hash of the whole stream: chunks of another stream are refused"),
        ("index", "uint32", False, "chunk number, 0 .. chunks_total - 1"),
        ("chunks_total", "uint32", False, "number of chunks in the stream"),
        ("duration", "double", False, "s, trajectory duration (the last sample's t)"),
        ("cables", "uint32", False, "n, cables per sample"),
        ("checksum", "uint32", False, "CRC-32 of the header and the columns (setpoint_stream.checksum)"),
        ("t", "double", True, "s, mission time of each of the N samples"),
        ("position", "double", True, "m, ENU (N x 3)"),
        ("velocity", "double", True, "m/s, ENU (N x 3)"),
        ("acceleration", "double", True, "m/s^2, ENU (N x 3)"),
        ("jerk", "double", True, "m/s^3, ENU (N x 3)"),
        ("snap", "double", True, "m/s^4, ENU (N x 3)"),
        ("rotation", "double", True, "R_ref payload body -> ENU, row-major (N x 9)"),
        ("angular_velocity", "double", True, "rad/s, Omega_ref, body (N x 3)"),
        ("angular_acceleration", "double", True, "rad/s^2, dOmega_ref, body (N x 3)"),
        ("cable_forces", "double", True, "N, planned F_i on the payload, ENU (N x n x 3)"),
    ],
    "ChunkAck": [
        ("trajectory_id", "string", False, "stream the chunk belongs to"),
        ("index", "uint32", False, "chunk number acknowledged"),
        ("accepted", "bool", False, "stored (or already held: duplicates are harmless)"),
        ("reason", "string", False, "why it was refused (empty when accepted)"),
        ("chunks_received", "uint32", False, "distinct chunks of this stream held"),
        ("retry", "bool", False, "refused as damaged in transit (malformed, checksum): send it again"),
    ],
    "CommandRequest": [
        ("name", "string", False, "start | abort | land | failsafe | stop"),
        ("trajectory_id", "string", False, "stream the command refers to (start)"),
        ("reason", "string", False, "why (failsafe)"),
    ],
    "CommandReply": [
        ("accepted", "bool", False, "the command was taken"),
        ("reason", "string", False, "why it was refused, or what it does"),
    ],
    "Event": [
        ("t", "double", False, "s, simulated time"),
        ("source", "string", False, "process: sim_bridge | onboard | ground_station"),
        ("level", "string", False, "info | warning | error"),
        ("kind", "string", False, "machine-readable event name, e.g. transition, offboard_loss"),
        ("text", "string", False, "what happened, for a person"),
    ],
    "MavlinkFrames": [
        ("t", "double", False, "s, simulated time of the newest tick in the batch"),
        ("tick", "uint64", True, "controller tick each frame belongs to, per frame"),
        ("link", "string", True, "offboard | gcs, per frame"),
        ("to_vehicle", "bool", True, "true: received by the vehicle; false: sent by it, per frame"),
        ("system_id", "uint32", True, "MAVLink system id of the vehicle (or payload tracker) end, per frame"),
        ("raw", "bytes", True, "the MAVLink 2 frame as on the wire, per frame"),
        ("time", "double", True, "s, simulated time of each frame's tick, per frame"),
    ],
    "GroundTruthBatch": [
        ("t", "double", False, "s, simulated time of the newest tick in the batch"),
        ("ticks", "GroundTruth", True, "consecutive ticks, oldest first"),
    ],
    "ControlOutputBatch": [
        ("t", "double", False, "s, simulated time of the newest output in the batch"),
        ("outputs", "ControlOutput", True, "consecutive ticks, oldest first"),
    ],
}


@cache
def _pool() -> descriptor_pool.DescriptorPool:
    """The descriptor pool holding the one generated file, built once."""
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file_descriptor_proto())
    return pool


def file_descriptor_proto() -> descriptor_pb2.FileDescriptorProto:
    """The table above as one proto3 file (`cable_lift/v1/messages.proto`)."""
    fdp = descriptor_pb2.FileDescriptorProto(name=f"{PACKAGE.replace('.', '/')}/messages.proto", package=PACKAGE,
                                             syntax="proto3")
    for name, fields in MESSAGES.items():
        m = fdp.message_type.add(name=name)
        for number, (field, kind, repeated, _) in enumerate(fields, start=1):
            label = _F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL
            if kind in MESSAGES:  # a nested project message
                m.field.add(name=field, number=number, type=_F.TYPE_MESSAGE, type_name=f".{PACKAGE}.{kind}",
                            label=label)
            else:
                m.field.add(name=field, number=number, type=_TYPES[kind], label=label)
    return fdp


@cache
def file_descriptor_set(name: str) -> bytes:
    """Serialized FileDescriptorSet of one message type: the MCAP schema data for protobuf channels."""
    del name  # every message lives in the one file, which imports nothing
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.append(file_descriptor_proto())
    return fds.SerializeToString()


@cache
def message_class(name: str) -> Any:
    """The generated protobuf class of message `name` (a key of MESSAGES)."""
    return message_factory.GetMessageClass(_pool().FindMessageTypeByName(f"{PACKAGE}.{name}"))


def full_name(name: str) -> str:
    """Fully qualified schema name, e.g. cable_lift.v1.GroundTruth."""
    return f"{PACKAGE}.{name}"


def encode(message: str, /, **fields: Any) -> bytes:
    """Serialize one `message` from keyword fields (repeated fields take any iterable of numbers)."""
    return message_class(message)(**fields).SerializeToString()


def decode(name: str, data: bytes) -> Any:
    """Parse bytes as message `name`; raises google.protobuf.message.DecodeError on garbage."""
    msg = message_class(name)()
    msg.ParseFromString(bytes(data))
    return msg


def encode_batch(message: str, t: float, items: list[bytes]) -> bytes:
    """A *Batch message (field 1 `t`, field 2 the repeated items) from items already serialized.

    Protobuf encodes a repeated embedded message as tag, length, bytes per item, so concatenating
    the items' own encodings is the batch's encoding, without parsing them again.
    """
    out = [encode(message, t=t)]
    for item in items:
        out.append(length_delimited(2, item))
    return b"".join(out)

