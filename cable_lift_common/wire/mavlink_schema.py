"""Protobuf schemas for MAVLink messages, generated from pymavlink's field metadata, for the MCAP log.

One proto3 message per MAVLink message (`mavlink.common.ODOMETRY`): the `frame_*` envelope (when,
which link, which way, the frame as on the wire) followed by the MAVLink fields in their XML order.
Any protobuf reader (Foxglove, rerun, `decode_with_schema`) decodes them from the schema in the log.
Envelope fields take numbers 1..9 and MAVLink fields 16 on, so extensions appended to a message keep
every earlier number. `to_protobuf` takes a pymavlink message; `frame_to_protobuf` decodes the frame
itself from the same metadata (as `decode_frame` would, about six times cheaper: the recorder decodes
every frame of a run; `cable_lift_common.wire.mavlink.decode_fields`).
"""

from __future__ import annotations

from functools import cache
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from .mavlink import decode_fields, frame_sender, frame_sequence, mavlink2

PACKAGE = "mavlink.common"
UNKNOWN = "UNKNOWN"  # the schema of a frame that does not decode: envelope (and raw bytes) only
FIRST_MAVLINK_FIELD = 16

_F = descriptor_pb2.FieldDescriptorProto
_SCALARS = {"float": _F.TYPE_FLOAT, "double": _F.TYPE_DOUBLE, "char": _F.TYPE_STRING,
            "int8_t": _F.TYPE_INT32, "int16_t": _F.TYPE_INT32, "int32_t": _F.TYPE_INT32, "int64_t": _F.TYPE_INT64,
            "uint8_t": _F.TYPE_UINT32, "uint16_t": _F.TYPE_UINT32, "uint32_t": _F.TYPE_UINT32,
            "uint64_t": _F.TYPE_UINT64}
ENVELOPE = (
    ("frame_t", _F.TYPE_DOUBLE),  # s, simulated time of the tick the frame belongs to
    ("frame_tick", _F.TYPE_UINT64),  # controller tick index
    ("frame_link", _F.TYPE_STRING),  # offboard | gcs
    ("frame_to_vehicle", _F.TYPE_BOOL),  # true: received by the vehicle (or tracker); false: sent by it
    ("frame_vehicle_system_id", _F.TYPE_UINT32),  # the vehicle (or tracker) end of the link
    ("frame_sender_system_id", _F.TYPE_UINT32),  # from the frame header
    ("frame_sender_component_id", _F.TYPE_UINT32),
    ("frame_sequence", _F.TYPE_UINT32),  # the sender's packet sequence number
    ("frame_raw", _F.TYPE_BYTES),  # the MAVLink 2 frame as on the wire
)


def schema_name(msg_type: str) -> str:
    """Fully qualified schema name of a MAVLink message name (or UNKNOWN), e.g. mavlink.common.ODOMETRY."""
    return f"{PACKAGE}.{msg_type}"


@cache
def _fields(msg_type: str) -> tuple[tuple[str, str, bool], ...]:
    """(name, C type, is array) of each field of a MAVLink message, in XML order (none for UNKNOWN)."""
    if msg_type == UNKNOWN:
        return ()
    cls = getattr(mavlink2, f"MAVLink_{msg_type.lower()}_message")
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))  # array_lengths follow the wire order
    return tuple((name, kind, kind != "char" and lengths[name] > 0)
                 for name, kind in zip(cls.fieldnames, cls.fieldtypes))


@cache
def file_descriptor_proto(msg_type: str) -> descriptor_pb2.FileDescriptorProto:
    """One proto3 file holding the message of `msg_type` (`mavlink/common/<NAME>.proto`)."""
    fdp = descriptor_pb2.FileDescriptorProto(name=f"{PACKAGE.replace('.', '/')}/{msg_type}.proto", package=PACKAGE,
                                             syntax="proto3")
    m = fdp.message_type.add(name=msg_type)
    for number, (name, kind) in enumerate(ENVELOPE, start=1):
        m.field.add(name=name, number=number, type=kind, label=_F.LABEL_OPTIONAL)
    for number, (name, kind, array) in enumerate(_fields(msg_type), start=FIRST_MAVLINK_FIELD):
        m.field.add(name=name, number=number, type=_SCALARS[kind],
                    label=_F.LABEL_REPEATED if array else _F.LABEL_OPTIONAL)
    return fdp


@cache
def file_descriptor_set(msg_type: str) -> bytes:
    """Serialized FileDescriptorSet of one MAVLink message: the MCAP schema data of its channels."""
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.append(file_descriptor_proto(msg_type))
    return fds.SerializeToString()


@cache
def _pool() -> descriptor_pool.DescriptorPool:
    """A pool of our own, so these files never meet another package's generated descriptors."""
    return descriptor_pool.DescriptorPool()


@cache
def message_class(msg_type: str) -> Any:
    """The generated protobuf class of one MAVLink message (or UNKNOWN), built on first use."""
    _pool().Add(file_descriptor_proto(msg_type))
    return message_factory.GetMessageClass(_pool().FindMessageTypeByName(schema_name(msg_type)))


def _text(value: str | bytes) -> str:
    """A char array as text, cut at the first NUL (as pymavlink decodes them; encoders may hold bytes)."""
    return value.split(b"\x00", 1)[0].decode("ascii", "replace") if isinstance(value, bytes) else value


def _serialize(msg_type: str, fields: dict[str, Any], frame: bytes, t: float, tick: int, link: str,
               to_vehicle: bool, vehicle_system_id: int) -> bytes:
    """One frame's protobuf: the envelope (header fields from the frame itself) and the decoded fields."""
    sender = frame_sender(frame) or (0, 0)
    return message_class(msg_type)(
        frame_t=t, frame_tick=tick, frame_link=link, frame_to_vehicle=to_vehicle,
        frame_vehicle_system_id=vehicle_system_id, frame_sender_system_id=sender[0],
        frame_sender_component_id=sender[1], frame_sequence=frame_sequence(frame) or 0, frame_raw=bytes(frame),
        **fields).SerializeToString()


def to_protobuf(msg: mavlink2.MAVLink_message | None, frame: bytes, *, t: float, tick: int, link: str,
                to_vehicle: bool, vehicle_system_id: int) -> bytes:
    """Serialize one frame and its pymavlink message (None or an unknown id: UNKNOWN, envelope fields only)."""
    known = msg is not None and msg.get_msgId() in mavlink2.mavlink_map  # pymavlink's MAVLink_unknown is not
    msg_type = msg.get_type() if known else UNKNOWN
    fields = {name: _text(getattr(msg, name)) if kind == "char" else getattr(msg, name)
              for name, kind, _ in _fields(msg_type)}
    return _serialize(msg_type, fields, frame, t, tick, link, to_vehicle, vehicle_system_id)


def frame_to_protobuf(frame: bytes, *, t: float, tick: int, link: str, to_vehicle: bool,
                      vehicle_system_id: int) -> tuple[str, bytes]:
    """(message name or UNKNOWN, protobuf) of one frame, decoded by `decode_fields`."""
    decoded = decode_fields(frame)
    msg_type, fields = decoded if decoded is not None else (UNKNOWN, {})
    return msg_type, _serialize(msg_type, fields, frame, t, tick, link, to_vehicle, vehicle_system_id)
