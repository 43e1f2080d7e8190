"""The payload setpoint stream on the wire: a reference sampled at the controller rate, cut into chunks.

The ground station samples its `PayloadReference` at t_j = j / rate (plus the end), so the onboard
controller meets the very setpoints the in-process loop computes; chunks (`SetpointChunk`) carry
every `PayloadSetpoint` field as columns, the stream's id (a hash of all samples) and a CRC-32 of
the chunk's header fields and columns, so a corrupted or foreign chunk is refused.
"""

from __future__ import annotations

import hashlib
import math
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from ..reference import PayloadReference, PayloadSetpoint
from ..so3 import Array
from .messages import decode, encode

COLUMNS = ("t", "position", "velocity", "acceleration", "jerk", "snap", "rotation", "angular_velocity",
           "angular_acceleration", "cable_forces")
_TAIL = {"t": (), "position": (3,), "velocity": (3,), "acceleration": (3,), "jerk": (3,), "snap": (3,),
         "rotation": (3, 3), "angular_velocity": (3,), "angular_acceleration": (3,)}


@dataclass(frozen=True)
class SetpointSamples:
    """N setpoints as columns (keys of COLUMNS; cable_forces is (N, n, 3))."""

    columns: dict[str, Array]

    @property
    def count(self) -> int:
        """Number of samples N."""
        return int(self.columns["t"].shape[0])

    @property
    def cables(self) -> int:
        """Cables per sample n."""
        return int(self.columns["cable_forces"].shape[1])

    @property
    def duration(self) -> float:
        """The last sample's time, s."""
        return float(self.columns["t"][-1])

    def setpoint(self, j: int) -> PayloadSetpoint:
        """Sample j as a PayloadSetpoint."""
        c = self.columns
        return PayloadSetpoint(float(c["t"][j]), c["position"][j], c["velocity"][j], c["acceleration"][j],
                               c["jerk"][j], c["snap"][j], c["rotation"][j], c["angular_velocity"][j],
                               c["angular_acceleration"][j], c["cable_forces"][j])

    def slice(self, start: int, stop: int) -> "SetpointSamples":
        """Samples start .. stop - 1."""
        return SetpointSamples({k: v[start:stop] for k, v in self.columns.items()})


def sample_reference(reference: PayloadReference, rate_hz: float) -> SetpointSamples:
    """The reference at t_j = j / rate_hz for j = 0, 1, ... up to its duration, and at the duration itself."""
    duration = float(reference.duration)
    count = int(np.floor(duration * rate_hz + 1e-9)) + 1
    times = [j / rate_hz for j in range(count)]
    if duration - times[-1] > 1e-9:
        times.append(duration)
    sps = [reference.sample(t) for t in times]
    cols = {"t": np.array(times)}
    for key in COLUMNS[1:]:
        cols[key] = np.array([getattr(sp, key) for sp in sps], dtype=float)
    return SetpointSamples(cols)


def _column_bytes(cols: dict[str, Array]) -> list[bytes]:
    return [np.ascontiguousarray(cols[k], dtype="<f8").tobytes() for k in COLUMNS]


_HEADER = struct.Struct("<IId")  # index, chunks_total, duration


def checksum(ident: str, index: int, chunks_total: int, duration: float, cols: dict[str, Array]) -> int:
    """CRC-32 of the header (index, chunks_total, duration, trajectory id) and the columns' little-endian float64
    bytes in COLUMNS order: the header too, as a flipped index or id would file the chunk elsewhere unseen."""
    crc = zlib.crc32(_HEADER.pack(index, chunks_total, duration) + ident.encode())
    for b in _column_bytes(cols):
        crc = zlib.crc32(b, crc)
    return crc


def trajectory_id(samples: SetpointSamples) -> str:
    """16 hex digits of the SHA-256 of every sample: the same reference always gets the same id."""
    h = hashlib.sha256()
    for b in _column_bytes(samples.columns):
        h.update(b)
    return h.hexdigest()[:16]


def encode_chunks(samples: SetpointSamples, chunk_s: float, rate_hz: float) -> tuple[str, list[bytes]]:
    """(trajectory id, serialized SetpointChunk messages of about chunk_s seconds each)."""
    per_chunk = max(1, int(round(chunk_s * rate_hz)))
    ident = trajectory_id(samples)
    bounds = list(range(0, samples.count, per_chunk))
    out = []
    for index, start in enumerate(bounds):
        part = samples.slice(start, min(start + per_chunk, samples.count)).columns
        out.append(encode_chunk(ident, index, len(bounds), samples.duration, part))
    return ident, out


def encode_chunk(ident: str, index: int, chunks_total: int, duration: float, columns: dict[str, Array]) -> bytes:
    """One serialized SetpointChunk of these columns, with their checksum."""
    return encode("SetpointChunk", trajectory_id=ident, index=index, chunks_total=chunks_total, duration=duration,
                  cables=int(columns["cable_forces"].shape[1]),
                  checksum=checksum(ident, index, chunks_total, duration, columns),
                  **{k: np.asarray(columns[k]).ravel().tolist() for k in COLUMNS})


@dataclass(frozen=True)
class Chunk:
    """A decoded, checked chunk."""

    trajectory_id: str
    index: int
    chunks_total: int
    duration: float
    samples: SetpointSamples


class ChunkError(ValueError):
    """A chunk that must not be flown; the message is the reason sent back in the ChunkAck.

    `damaged`: it did not arrive as sent (not a chunk, wrong shapes, checksum), so sending it again may
    help; otherwise it arrived as sent and its `index` and `trajectory_id` are known."""

    def __init__(self, reason: str, damaged: bool = True, index: int | None = None, trajectory_id: str = "") -> None:
        super().__init__(reason)
        self.damaged, self.index, self.trajectory_id = damaged, index, trajectory_id


def decode_chunk(data: bytes) -> Chunk:
    """Parse and check one chunk: shapes, checksum, finite values, increasing times within the duration."""
    try:
        msg = decode("SetpointChunk", data)
    except Exception as exc:  # protobuf's DecodeError and friends: garbage on the wire
        raise ChunkError(f"not a SetpointChunk ({type(exc).__name__})") from None
    n_samples, cables = len(msg.t), int(msg.cables)
    if n_samples == 0 or cables == 0 or msg.index >= msg.chunks_total:
        raise ChunkError(f"empty or mis-numbered chunk (index {msg.index} of {msg.chunks_total}, "
                         f"{n_samples} samples, {cables} cables)")
    cols = {}
    for key in COLUMNS:
        values = np.array(getattr(msg, key), dtype=float)
        shape = (n_samples, cables, 3) if key == "cable_forces" else (n_samples, *_TAIL[key])
        if values.size != int(np.prod(shape)):
            raise ChunkError(f"column {key} has {values.size} values, not {int(np.prod(shape))}")
        cols[key] = values.reshape(shape)
    if checksum(msg.trajectory_id, msg.index, msg.chunks_total, msg.duration, cols) != msg.checksum:
        raise ChunkError("checksum mismatch")
    if not all(np.all(np.isfinite(v)) for v in cols.values()):
        raise ChunkError("non-finite values", False, int(msg.index), msg.trajectory_id)
    if np.any(np.diff(cols["t"]) <= 0.0):
        raise ChunkError("sample times do not increase", False, int(msg.index), msg.trajectory_id)
    if not (math.isfinite(msg.duration) and msg.duration >= cols["t"][-1]):  # the sequence ends at the duration
        raise ChunkError(f"duration {msg.duration} s is not a finite time at or after the chunk's last sample "
                         f"({cols['t'][-1]:.3f} s)", False, int(msg.index), msg.trajectory_id)
    return Chunk(msg.trajectory_id, int(msg.index), int(msg.chunks_total), float(msg.duration),
                 SetpointSamples(cols))
