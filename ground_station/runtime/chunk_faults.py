"""[[faults.chunk]]: the ground station corrupts a setpoint chunk before sending it, one way per fault.

Each corruption but `bit_flip` re-encodes the chunk with a valid checksum, so the refusal the
onboard sends back shows which of its checks caught it (decode_chunk's or setpoint_limits').
"""

from __future__ import annotations

import numpy as np

from cable_lift_common.mission import Mission
from cable_lift_common.params.faults import ChunkFault
from cable_lift_common.wire.setpoint_stream import decode_chunk, encode_chunk


def corrupt_chunk(data: bytes, fault: ChunkFault, mission: Mission) -> bytes:
    """The chunk `data` corrupted as `fault.corruption` says."""
    if fault.corruption == "bit_flip":
        flipped = bytearray(data)
        flipped[len(flipped) // 2] ^= 0x40
        return bytes(flipped)
    chunk = decode_chunk(data)
    cols = {k: np.array(v, dtype=float) for k, v in chunk.samples.columns.items()}
    ident = chunk.trajectory_id
    if fault.corruption == "trajectory_id":
        ident = "f" * len(ident)
    elif fault.corruption == "non_finite":
        cols["position"][len(cols["t"]) // 2, 0] = np.nan
    elif fault.corruption == "outside_workspace":
        cols["position"][:, 2] += 2.0 * float(mission.world.upper[2] - mission.world.lower[2])
    elif fault.corruption == "too_fast":
        cols["velocity"] *= 10.0
    elif fault.corruption == "tension":
        cols["cable_forces"] *= 10.0
    return encode_chunk(ident, chunk.index, chunk.chunks_total, chunk.duration, cols)
