"""A batch of MAVLink 2 frames to their protobuf messages in one compiled pass (the recorder's hot path).

Each message type is a small program, built once by `mavlink_schema` from its field table: for every
payload item in wire order, the field key to write, where the item sits in the payload, its size on the
wire and its size in the message (integers widen to fixed32/fixed64, sign-extended when signed; floats
copy). The kernel checks each frame as `mavlink.decode_fields` does (magic, known id, length, CRC with
the message's CRC extra), restores MAVLink 2's truncated trailing zeros, and writes the envelope, the
payload fields, the link name and the raw frame. Frames it does not encode (text fields, or not valid)
are left to the caller, which encodes them one by one.
"""

from __future__ import annotations

import numpy as np

from ..compiled import njit
from .mavlink_signing import SIGNED_FLAG

MAGIC, HEADER, CHECKSUM, SIGNATURE = 0xFD, 10, 2, 13  # MAVLink 2: start byte, header, CRC and signature bytes
# op columns: key length (1 or 2), key bytes, offset in the payload, size on the wire, size encoded, signed
KEY_LEN, KEY0, KEY1, OFFSET, WIRE_SIZE, SIZE, SIGNED = range(7)
# envelope keys (mavlink_schema.ENVELOPE): frame_t double, frame_tick fixed64, frame_to_vehicle bool,
# vehicle, sender system, sender component, sequence fixed32; then link (3) and raw frame (9) at the end
_K_T, _K_TICK, _K_TO_VEHICLE = 0x09, 0x11, 0x20
_K_VEHICLE, _K_SYSTEM, _K_COMPONENT, _K_SEQUENCE = 0x2D, 0x35, 0x3D, 0x45
ENVELOPE_SIZE = 2 * 9 + 2 + 4 * 5  # the constant-size envelope fields, keys included
RAW_KEY = 0x4A


@njit(cache=True)
def _crc_ok(buf: np.ndarray, start: int, end: int, crc_extra: int) -> bool:
    """MAVLink's CRC-16/MCRF4XX over buf[start + 1:end] and the CRC extra, against the two bytes at end."""
    crc = 0xFFFF
    for j in range(start + 1, end + 1):
        b = buf[j] if j < end else crc_extra
        tmp = (b ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc == (buf[end] | (buf[end + 1] << 8))


@njit(cache=True)
def _message_id(buf: np.ndarray, start: int, length: int, crc_extra: np.ndarray, program_start: np.ndarray) -> int:
    """The frame's message id when it is valid and has a program, else -1."""
    if length < HEADER + CHECKSUM or buf[start] != MAGIC:
        return -1
    msg_id = np.int64(buf[start + 7]) | (np.int64(buf[start + 8]) << 8) | (np.int64(buf[start + 9]) << 16)
    if msg_id >= crc_extra.size or crc_extra[msg_id] < 0 or program_start[msg_id] < 0:
        return -1
    payload_len = np.int64(buf[start + 1])
    signature = SIGNATURE if buf[start + 2] & SIGNED_FLAG else 0
    if length != HEADER + payload_len + CHECKSUM + signature or not _crc_ok(buf, start, start + HEADER + payload_len,
                                                                            crc_extra[msg_id]):
        return -1
    return msg_id


@njit(cache=True)
def _put(out: np.ndarray, at: int, src: np.ndarray, src_at: int, count: int) -> int:
    """Copy count bytes; returns the next write position."""
    for j in range(count):
        out[at + j] = src[src_at + j]
    return at + count


@njit(cache=True)
def _put_fixed(out: np.ndarray, at: int, key: int, value: int, size: int) -> int:
    """A one-byte key and a little-endian unsigned integer of size bytes."""
    out[at] = key
    for j in range(size):
        out[at + 1 + j] = (value >> (8 * j)) & 0xFF
    return at + 1 + size


@njit(cache=True)
def _put_payload(out: np.ndarray, at: int, buf: np.ndarray, start: int, ops: np.ndarray, first: int, last: int,
                 padded: np.ndarray) -> int:
    """The payload fields of one frame (its payload restored to full size in `padded` first)."""
    payload_len = np.int64(buf[start + 1])
    padded[:] = 0
    for j in range(min(payload_len, padded.size)):
        padded[j] = buf[start + HEADER + j]
    for k in range(first, last):
        out[at] = ops[k, KEY0]
        if ops[k, KEY_LEN] == 2:
            out[at + 1] = ops[k, KEY1]
        at += ops[k, KEY_LEN]
        offset, wire, size = ops[k, OFFSET], ops[k, WIRE_SIZE], ops[k, SIZE]
        for j in range(wire):
            out[at + j] = padded[offset + j]
        fill = 0xFF if ops[k, SIGNED] and padded[offset + wire - 1] & 0x80 else 0
        for j in range(wire, size):
            out[at + j] = fill
        at += size
    return at


@njit(cache=True)
def encode_frames(buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, t_bytes: np.ndarray,
                  tick: np.ndarray, to_vehicle: np.ndarray, vehicle: np.ndarray, link_id: np.ndarray,
                  link_fields: np.ndarray, link_lengths: np.ndarray, crc_extra: np.ndarray, payload_size: np.ndarray,
                  program_start: np.ndarray, program_end: np.ndarray, program_size: np.ndarray,
                  ops: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(bytes of every encoded message, back to back; offsets, n + 1; message id or -1 per frame).

    Frame i is buf[starts[i]:starts[i] + lengths[i]]; t_bytes holds the times as little-endian doubles;
    link_fields[link_id[i], :link_lengths[link_id[i]]] is its encoded link name.
    """
    n = starts.size
    ids = np.empty(n, dtype=np.int64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        msg_id = _message_id(buf, starts[i], lengths[i], crc_extra, program_start)
        ids[i] = msg_id
        size = 0
        if msg_id >= 0:
            raw = lengths[i]
            size = ENVELOPE_SIZE + program_size[msg_id] + link_lengths[link_id[i]] + 1 + (1 if raw < 128 else 2) + raw
        offsets[i + 1] = offsets[i] + size
    out = np.empty(offsets[n], dtype=np.uint8)
    padded = np.empty(payload_size.max(), dtype=np.uint8)
    for i in range(n):
        msg_id = ids[i]
        if msg_id < 0:
            continue
        start, raw = starts[i], lengths[i]
        at = offsets[i]
        out[at] = _K_T
        at = _put(out, at + 1, t_bytes, 8 * i, 8)
        at = _put_fixed(out, at, _K_TICK, tick[i], 8)
        at = _put_fixed(out, at, _K_TO_VEHICLE, 1 if to_vehicle[i] else 0, 1)
        at = _put_fixed(out, at, _K_VEHICLE, vehicle[i], 4)
        at = _put_fixed(out, at, _K_SYSTEM, buf[start + 5], 4)
        at = _put_fixed(out, at, _K_COMPONENT, buf[start + 6], 4)
        at = _put_fixed(out, at, _K_SEQUENCE, buf[start + 4], 4)
        at = _put_payload(out, at, buf, start, ops, program_start[msg_id], program_end[msg_id],
                          padded[:payload_size[msg_id]])
        at = _put(out, at, link_fields[link_id[i]], 0, link_lengths[link_id[i]])
        out[at] = RAW_KEY
        if raw < 128:
            out[at + 1] = raw
            at += 2
        else:
            out[at + 1] = (raw & 0x7F) | 0x80
            out[at + 2] = raw >> 7
            at += 3
        _put(out, at, buf, start, raw)
    return out, offsets, ids
