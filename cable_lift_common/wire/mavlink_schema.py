"""Protobuf schemas for MAVLink messages, generated from pymavlink's field metadata, for the MCAP log.

One proto3 message per MAVLink message (`mavlink.common.ODOMETRY`): the `frame_*` envelope (when,
which link, which way, the frame as on the wire) followed by the MAVLink fields in their XML order.
Any protobuf reader (Foxglove, rerun, `decode_with_schema`) decodes them from the schema in the log.
Envelope fields take numbers 1..9 and MAVLink fields 16 on, so extensions appended to a message keep
every earlier number. Integers are fixed-width (fixed32, sfixed64, ...) so that every field but the
link name and the raw frame has a constant size.

`to_protobuf` takes a pymavlink message and serializes it with the generated class (the reference);
`frames_to_protobuf` encodes a batch of frames straight from their bytes in one compiled pass
(`mavlink_encode`), the same messages at about a tenth of the cost: the recorder encodes every frame
of a run. It writes every field, zeros too, in the payload's wire order, and arrays unpacked (one key
per element): valid encodings that every protobuf parser reads (tests parse the two and compare).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from .mavlink import decode_fields, frame_sender, frame_sequence, mavlink2
from .mavlink_encode import KEY0, KEY1, KEY_LEN, OFFSET, SIGNED, SIZE, WIRE_SIZE, encode_frames
from .protobuf_wire import FIXED32, FIXED64, string_field, varint

PACKAGE = "mavlink.common"
UNKNOWN = "UNKNOWN"  # the schema of a frame that does not decode: envelope (and raw bytes) only
FIRST_MAVLINK_FIELD = 16

_F = descriptor_pb2.FieldDescriptorProto
# C type -> (protobuf type, bytes on the MAVLink wire, bytes encoded, signed); integers widen to fixed width
_SCALARS = {"float": (_F.TYPE_FLOAT, 4, 4, False), "double": (_F.TYPE_DOUBLE, 8, 8, False),
            "int8_t": (_F.TYPE_SFIXED32, 1, 4, True), "int16_t": (_F.TYPE_SFIXED32, 2, 4, True),
            "int32_t": (_F.TYPE_SFIXED32, 4, 4, True), "int64_t": (_F.TYPE_SFIXED64, 8, 8, True),
            "uint8_t": (_F.TYPE_FIXED32, 1, 4, False), "uint16_t": (_F.TYPE_FIXED32, 2, 4, False),
            "uint32_t": (_F.TYPE_FIXED32, 4, 4, False), "uint64_t": (_F.TYPE_FIXED64, 8, 8, False),
            "char": (_F.TYPE_STRING, None, None, False), "bool": (_F.TYPE_BOOL, None, None, False)}
ENVELOPE = (  # (name, C type) in field-number order 1..9
    ("frame_t", "double"),  # s, simulated time of the tick the frame belongs to
    ("frame_tick", "uint64_t"),  # controller tick index
    ("frame_link", "char"),  # offboard | gcs
    ("frame_to_vehicle", "bool"),  # true: received by the vehicle (or tracker); false: sent by it
    ("frame_vehicle_system_id", "uint32_t"),  # the vehicle (or tracker) end of the link
    ("frame_sender_system_id", "uint32_t"),  # from the frame header
    ("frame_sender_component_id", "uint32_t"),
    ("frame_sequence", "uint32_t"),  # the sender's packet sequence number
    ("frame_raw", "bytes"),  # the MAVLink 2 frame as on the wire
)
_LINK_FIELD = 3  # frame_link's number (the kernel writes the fixed-size envelope fields itself)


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
        m.field.add(name=name, number=number, type=_F.TYPE_BYTES if kind == "bytes" else _SCALARS[kind][0],
                    label=_F.LABEL_OPTIONAL)
    for number, (name, kind, array) in enumerate(_fields(msg_type), start=FIRST_MAVLINK_FIELD):
        m.field.add(name=name, number=number, type=_SCALARS[kind][0],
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


@dataclass(frozen=True)
class _Programs:
    """Per message id (arrays indexed by id): CRC extra (-1: not in the dialect), payload size, and the rows of
    `ops` that encode its payload (start -1: it has text fields and is encoded by its class), their size."""

    crc_extra: np.ndarray
    payload_size: np.ndarray
    start: np.ndarray
    end: np.ndarray
    size: np.ndarray
    ops: np.ndarray


@cache
def _programs() -> _Programs:
    """The encoding programs of every message of the dialect (see `mavlink_encode`)."""
    size = max(mavlink2.mavlink_map) + 1
    crc_extra, payload_size = np.full(size, -1, np.int64), np.zeros(size, np.int64)
    start, end, encoded = np.full(size, -1, np.int64), np.zeros(size, np.int64), np.zeros(size, np.int64)
    ops: list[list[int]] = []
    for msg_id, cls in mavlink2.mavlink_map.items():
        crc_extra[msg_id], payload_size[msg_id] = cls.crc_extra, cls.unpacker.size
        kinds = dict(zip(cls.fieldnames, cls.fieldtypes))
        if "char" in kinds.values():
            continue
        numbers = {name: n for n, (name, _, _) in enumerate(_fields(cls.msgname), start=FIRST_MAVLINK_FIELD)}
        start[msg_id], offset = len(ops), 0
        for name, count in zip(cls.ordered_fieldnames, cls.lengths):  # wire order, count items each
            _, wire, width, signed = _SCALARS[kinds[name]]
            key = varint(numbers[name] << 3 | (FIXED32 if width == 4 else FIXED64))
            for _ in range(count):
                ops.append([len(key), key[0], key[-1], offset, wire, width, signed])
                encoded[msg_id] += len(key) + width
                offset += wire
        end[msg_id] = len(ops)
    table = np.zeros((len(ops), 7), np.int64)
    table[:, [KEY_LEN, KEY0, KEY1, OFFSET, WIRE_SIZE, SIZE, SIGNED]] = np.array(ops, np.int64)
    return _Programs(crc_extra, payload_size, start, end, encoded, table)


def _one_by_one(frame: bytes, t: float, tick: int, link: str, to_vehicle: bool,
                vehicle_system_id: int) -> tuple[str, bytes]:
    """A frame the kernel leaves (text fields, or not valid: UNKNOWN) through the generated class."""
    name, fields = decode_fields(frame) or (UNKNOWN, {})
    return name, _serialize(name, fields, frame, t, tick, link, to_vehicle, vehicle_system_id)


def frames_to_protobuf(frames: Sequence[bytes], *, t: Sequence[float], tick: Sequence[int], link: Sequence[str],
                       to_vehicle: Sequence[bool], vehicle_system_id: Sequence[int]) -> list[tuple[str, bytes]]:
    """(message name or UNKNOWN, protobuf) of each frame of a batch (each argument one entry per frame): the
    message `to_protobuf` gives for the frame's decoded form."""
    n = len(frames)
    if n == 0:
        return []
    lengths = np.fromiter(map(len, frames), np.int64, n)
    starts = np.zeros(n, np.int64)
    np.cumsum(lengths[:-1], out=starts[1:])
    link_ids: dict[str, int] = {}
    link_id = np.fromiter((link_ids.setdefault(name, len(link_ids)) for name in link), np.int64, n)
    fields = [string_field(_LINK_FIELD, name) for name in link_ids]
    link_fields = np.zeros((len(fields), max(map(len, fields))), np.uint8)
    for row, field in zip(link_fields, fields):
        row[:len(field)] = np.frombuffer(field, np.uint8)
    p = _programs()
    out, offsets, ids = encode_frames(
        np.frombuffer(b"".join(frames), np.uint8), starts, lengths, np.fromiter(t, "<f8", n).view(np.uint8),
        np.fromiter(tick, np.uint64, n), np.fromiter(to_vehicle, np.bool_, n),
        np.fromiter(vehicle_system_id, np.int64, n), link_id, link_fields,
        np.fromiter(map(len, fields), np.int64, len(fields)), p.crc_extra, p.payload_size, p.start, p.end, p.size,
        p.ops)
    data, cuts = out.tobytes(), offsets.tolist()
    names = _names()
    return [(names[msg_id], data[cuts[i]:cuts[i + 1]]) if msg_id >= 0 else
            _one_by_one(frames[i], t[i], tick[i], link[i], to_vehicle[i], vehicle_system_id[i])
            for i, msg_id in enumerate(ids.tolist())]


def load_kernels() -> None:
    """Compile or load the encoding kernel and build its tables now (first use otherwise costs about 0.5 s)."""
    heartbeat = mavlink2.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 3).pack(mavlink2.MAVLink(None, 1, 1))
    frames_to_protobuf([heartbeat], t=[0.0], tick=[0], link=[""], to_vehicle=[False], vehicle_system_id=[1])


@cache
def _names() -> dict[int, str]:
    """Message name by id."""
    return {msg_id: cls.msgname for msg_id, cls in mavlink2.mavlink_map.items()}
