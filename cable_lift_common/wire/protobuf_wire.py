"""Protobuf's wire format, the few pieces the recorder writes by hand: varints, field keys, length-delimited fields.

The recorder encodes its per-tick messages (MAVLink frames, transforms) straight into bytes instead of building
message objects, several times cheaper; tests parse what it writes with the generated classes.
See https://protobuf.dev/programming-guides/encoding/.
"""

from __future__ import annotations

from functools import cache

VARINT, FIXED64, LENGTH_DELIMITED, FIXED32 = 0, 1, 2, 5  # wire types


def varint(value: int) -> bytes:
    """Base-128 varint of a non-negative integer."""
    out = bytearray()
    while value >= 0x80:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def key(number: int, wire_type: int) -> bytes:
    """A field's key: its number and wire type as one varint."""
    return varint((number << 3) | wire_type)


def length_delimited(number: int, data: bytes) -> bytes:
    """A length-delimited field (a string, bytes or an embedded message)."""
    return key(number, LENGTH_DELIMITED) + varint(len(data)) + data


@cache
def string_field(number: int, text: str) -> bytes:
    """A string field, whole, remembered (for the few constant names a recorder repeats: links, frame ids)."""
    return length_delimited(number, text.encode("utf-8"))
