"""The ground truth as Foxglove's FrameTransforms (world -> payload, world -> uav<i>), encoded by hand.

One message per tick, so Foxglove's 3D panel and rerun (which maps it to Transform3D) move the bodies.
Built straight as protobuf bytes (one struct per body) rather than from foxglove-sdk's typed objects and
channel: 8 instead of about 40 us a tick, on the recorder's per-tick path. Every field is written, zeros
too (valid protobuf); tests parse it with the schema and compare it with the typed message.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from functools import cache
from typing import Any

from foxglove.messages import FrameTransforms

from cable_lift_common.wire.protobuf_wire import (
    FIXED64,
    LENGTH_DELIMITED,
    VARINT,
    key,
    length_delimited,
    string_field,
    varint,
)

SCHEMA = FrameTransforms.get_schema()  # foxglove.FrameTransforms, protobuf
PARENT_FRAME = "world"
_TIMESTAMP, _PARENT, _CHILD, _TRANSLATION, _ROTATION = 1, 2, 3, 4, 5  # FrameTransform's field numbers
_TRANSFORMS = 1  # FrameTransforms.transforms
_D = key(1, FIXED64)[0], key(2, FIXED64)[0], key(3, FIXED64)[0], key(4, FIXED64)[0]  # x, y, z, w keys
# translation (Vector3: x, y, z) and rotation (Quaternion: x, y, z, w), each field a key and a double
_POSE = struct.Struct("<2sBdBdBd2sBdBdBdBd")
_TRANSLATION_KEY = key(_TRANSLATION, LENGTH_DELIMITED) + varint(3 * 9)  # 3 fields of a 1-byte key and 8 bytes
_ROTATION_KEY = key(_ROTATION, LENGTH_DELIMITED) + varint(4 * 9)


@cache
def _seconds(sec: int) -> bytes:
    """Timestamp.sec as a field (a run spans few seconds: remembered)."""
    return key(1, VARINT) + varint(sec)


def _timestamp(ns: int) -> bytes:
    """The Timestamp field (sec, nsec) of a time in ns."""
    sec, nsec = divmod(ns, 1_000_000_000)
    return length_delimited(_TIMESTAMP, _seconds(sec) + key(2, VARINT) + varint(nsec))


@cache
def _head(child: str, stamp_size: int) -> bytes:
    """A FrameTransform's key and length, then its frame ids (fields may come in any order): what precedes its
    timestamp and pose."""
    names = string_field(_PARENT, PARENT_FRAME) + string_field(_CHILD, child)
    return key(_TRANSFORMS, LENGTH_DELIMITED) + varint(len(names) + stamp_size + _POSE.size) + names


def _pose(p: Sequence[float], q_wxyz: Sequence[float]) -> bytes:
    """Translation and rotation fields (Foxglove's quaternion is x, y, z, w)."""
    return _POSE.pack(_TRANSLATION_KEY, _D[0], p[0], _D[1], p[1], _D[2], p[2],
                      _ROTATION_KEY, _D[0], q_wxyz[1], _D[1], q_wxyz[2], _D[2], q_wxyz[3], _D[3], q_wxyz[0])


def frame_transforms(truth: Any, ns: int) -> bytes:
    """FrameTransforms of one GroundTruth: world -> payload and world -> uav<i> (i = 1..n), stamped ns."""
    stamp = _timestamp(ns)
    size = len(stamp)
    parts = [_head("payload", size), stamp, _pose(truth.payload_position, truth.payload_quaternion_wxyz)]
    p, q = truth.uav_positions, truth.uav_quaternions_wxyz
    for i in range(len(p) // 3):
        parts += (_head(f"uav{i + 1}", size), stamp,
                  _pose(p[3 * i:3 * i + 3], q[4 * i:4 * i + 4]))
    return b"".join(parts)
