"""The onboard's buffer of the payload setpoint stream: chunks in, the setpoint for any mission time out.

Chunks arrive over zenoh (a query per chunk, answered with a ChunkAck); a chunk of another stream
than the first one seen, a malformed one, one whose chunk count or duration differ from its
stream's, one whose times do not continue its neighbours' or one outside the mission's limits
(setpoint_limits) is refused with its reason and counted, a duplicate is acknowledged again and
changes nothing. A refused chunk is never flown: the stream stops before it, and the onboard holds
there. The
setpoint at mission time tau is the sample at tau when one is there (the ground station samples at
the controller rate, so this is the normal case), otherwise interpolated between the bracketing
samples (linear; geodesic for the attitude), and the last sample after the end.
"""

from __future__ import annotations

import threading

import numpy as np

from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.so3 import exp_so3, log_so3
from cable_lift_common.wire.messages import encode
from cable_lift_common.wire.setpoint_stream import (
    COLUMNS,
    ChunkError,
    SetpointSamples,
    decode_chunk,
)

from .setpoint_limits import SetpointLimits

EXACT_S = 1e-9  # a mission time this close to a sample's time takes that sample as it is


class SetpointBuffer:
    """Thread-safe: zenoh's threads add chunks while the control loop samples."""

    def __init__(self, cables: int, limits: SetpointLimits | None = None) -> None:
        self.cables = cables
        self.limits = limits
        self.refused = 0
        self.last_refusal = ""
        self._refused_indices: set[int] = set()
        self.trajectory_id = ""
        self.chunks_total = 0
        self.duration = 0.0
        self._chunks: dict[int, SetpointSamples] = {}
        self._storage: dict[str, np.ndarray] = {}  # the contiguous prefix's columns, capacity doubling as it grows
        self._count = 0  # samples in the prefix
        self._prefix_chunks = 0  # chunks 0 .. _prefix_chunks - 1 are in it
        self._samples: SetpointSamples | None = None  # views of the prefix (never written again once made)
        self._lock = threading.Condition()
        self.drop_once: set[int] = set()  # test hook: chunk indices whose first arrival is ignored

    # ------------------------------------------------------------------ upload side
    def add(self, data: bytes) -> bytes | None:
        """Handle one upload: the ChunkAck to reply with, or None to stay silent (a dropped chunk)."""
        try:
            chunk = decode_chunk(data)
        except ChunkError as exc:
            with self._lock:
                self._count_refusal(str(exc) if exc.index is None else f"chunk {exc.index}: {exc}", exc.index,
                                    exc.trajectory_id)
            return encode("ChunkAck", trajectory_id=exc.trajectory_id, index=exc.index or 0, accepted=False,
                          reason=str(exc), retry=exc.damaged)
        with self._lock:
            if chunk.index in self.drop_once:
                self.drop_once.discard(chunk.index)
                return None
            reason = self._refusal(chunk)
            if reason:
                self._count_refusal(f"chunk {chunk.index}: {reason}", chunk.index, chunk.trajectory_id)
                return self._ack(chunk.trajectory_id, chunk.index, False, reason)
            if not self.trajectory_id:
                self.trajectory_id, self.chunks_total, self.duration = (chunk.trajectory_id, chunk.chunks_total,
                                                                        chunk.duration)
            if chunk.index not in self._chunks:
                self._chunks[chunk.index] = chunk.samples
                self._extend_prefix()
                self._lock.notify_all()
            return self._ack(chunk.trajectory_id, chunk.index, True, "")

    def _refusal(self, chunk) -> str:
        """Why this well-formed chunk must not be buffered (called under the lock), or ''."""
        if chunk.samples.cables != self.cables:
            return f"chunk has {chunk.samples.cables} cables, this system {self.cables}"
        if self.trajectory_id and chunk.trajectory_id != self.trajectory_id:
            return f"wrong trajectory id {chunk.trajectory_id}: buffering {self.trajectory_id}"
        if self.trajectory_id and (chunk.chunks_total, chunk.duration) != (self.chunks_total, self.duration):
            return (f"chunk says {chunk.chunks_total} chunks over {chunk.duration} s, its stream "
                    f"{self.chunks_total} over {self.duration} s")
        times = chunk.samples.columns["t"]
        before, after = self._chunks.get(chunk.index - 1), self._chunks.get(chunk.index + 1)
        if (before is not None and before.columns["t"][-1] >= times[0]) or (
                after is not None and times[-1] >= after.columns["t"][0]):  # the prefix's times must increase
            return "its sample times do not continue its neighbours'"
        if self.limits is not None:
            return self.limits.violation(chunk.samples) or ""
        return ""

    def _count_refusal(self, reason: str, index: int | None = None, trajectory_id: str = "") -> None:
        """Count a refusal; a chunk of this stream (or of the first one) refused stops any wait for it (called
        under the lock)."""
        self.refused += 1
        self.last_refusal = reason
        if index is not None and (not self.trajectory_id or trajectory_id == self.trajectory_id):
            self._refused_indices.add(index)
            self._lock.notify_all()

    @property
    def blocked(self) -> bool:
        """The next chunk the stream needs was refused: waiting for it is pointless."""
        with self._lock:
            return self._blocked()

    def _blocked(self) -> bool:
        # the prefix always stops at a chunk it does not hold (_extend_prefix), so that chunk was refused
        return self._prefix_chunks in self._refused_indices

    def _ack(self, ident: str, index: int, accepted: bool, reason: str) -> bytes:
        return encode("ChunkAck", trajectory_id=ident, index=index, accepted=accepted, reason=reason,
                      chunks_received=len(self._chunks))

    def _extend_prefix(self) -> None:
        """Append the chunks that now continue the contiguous prefix (called under the lock). Each sample is
        copied about twice in all: the zenoh thread that runs this holds the GIL the control loop needs."""
        while self._prefix_chunks in self._chunks:
            block = self._chunks[self._prefix_chunks].columns
            end = self._count + block["t"].shape[0]
            for key in COLUMNS:
                column = self._storage.get(key)
                if column is None or column.shape[0] < end:
                    grown = np.empty((max(end, 2 * (0 if column is None else column.shape[0])),
                                      *block[key].shape[1:]), dtype=block[key].dtype)
                    if column is not None:
                        grown[:self._count] = column[:self._count]
                    self._storage[key] = column = grown
                column[self._count:end] = block[key]
            self._count = end
            self._prefix_chunks += 1
        if self._count:
            self._samples = SetpointSamples({k: v[:self._count] for k, v in self._storage.items()})

    # ------------------------------------------------------------------ control side
    @property
    def complete(self) -> bool:
        """Every chunk of the stream has arrived."""
        with self._lock:
            return self.chunks_total > 0 and len(self._chunks) == self.chunks_total

    @property
    def covered_until(self) -> float:
        """Mission time up to which the buffer holds the stream without a gap (-1 when empty)."""
        with self._lock:
            return float(self._samples.columns["t"][-1]) if self._samples is not None else -1.0

    def covers(self, tau: float) -> bool:
        """The setpoint at tau is known: inside the contiguous prefix, or after the end of a complete stream."""
        return self.covered_until >= tau - EXACT_S or self.complete

    def wait_for(self, tau: float, timeout_s: float, give_up=lambda: False) -> bool:
        """Block until the buffer covers tau (True), or until timeout_s of wall time passed or `give_up()` holds
        after a wake() (False)."""
        with self._lock:
            return self._lock.wait_for(lambda: (self._samples is not None
                                                and self._samples.columns["t"][-1] >= tau - EXACT_S)
                                       or (self.chunks_total > 0 and len(self._chunks) == self.chunks_total)
                                       or self._blocked() or give_up(),
                                       timeout=timeout_s)

    def wake(self) -> None:
        """Make a wait_for look at its give_up condition again."""
        with self._lock:
            self._lock.notify_all()

    def first(self) -> PayloadSetpoint | None:
        """The stream's first sample (the hover setpoint before tracking), None before chunk 0 arrived."""
        with self._lock:
            return self._samples.setpoint(0) if self._samples is not None else None

    def sample(self, tau: float) -> PayloadSetpoint:
        """The setpoint at mission time tau within the prefix (clamped to its ends)."""
        with self._lock:
            s = self._samples
        if s is None:
            raise LookupError("no setpoint buffered")
        times = s.columns["t"]
        j = int(np.searchsorted(times, tau + EXACT_S, side="right")) - 1
        if j < 0:
            return s.setpoint(0)
        if j >= len(times) - 1 or abs(tau - times[j]) <= EXACT_S:
            return s.setpoint(j)
        h = (tau - times[j]) / (times[j + 1] - times[j])
        c = s.columns

        def lerp(key: str) -> np.ndarray:
            return (1.0 - h) * c[key][j] + h * c[key][j + 1]

        r_a, r_b = c["rotation"][j], c["rotation"][j + 1]
        rotation = r_a @ exp_so3(h * log_so3(r_a.T @ r_b))
        return PayloadSetpoint(tau, lerp("position"), lerp("velocity"), lerp("acceleration"), lerp("jerk"),
                               lerp("snap"), rotation, lerp("angular_velocity"), lerp("angular_acceleration"),
                               lerp("cable_forces"))
