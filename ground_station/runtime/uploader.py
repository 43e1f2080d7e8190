"""The setpoint stream's upload: numbered chunks as zenoh queries, each acknowledged by the onboard.

A chunk whose query gets no reply within `ACK_TIMEOUT_S`, or that the onboard refused as damaged
in transit (ChunkAck.retry), is sent again (duplicates are harmless: the onboard acknowledges a
chunk it holds without changing anything); any other refusal (ChunkRefused) carries the onboard's
reason, and the upload goes no further. The ground station keeps the uploaded
stream `setpoint_lead_s` of mission time ahead of the onboard's mission clock (docs/design.md,
"Runtime").
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from cable_lift_common.errors import RuntimeFailure
from cable_lift_common.reference import PayloadReference
from cable_lift_common.wire import topics
from cable_lift_common.wire.messages import decode
from cable_lift_common.wire.setpoint_stream import (
    decode_chunk,
    encode_chunks,
    sample_reference,
)

ACK_TIMEOUT_S = 0.5
MAX_TRIES = 20


class ChunkRefused(RuntimeFailure):
    """The onboard refused a chunk: its reason; the chunk is never flown."""


@dataclass
class UploadCounters:
    """Chunks sent (first sends), acknowledged and sent again."""

    sent: int = 0
    acknowledged: int = 0
    resent: int = 0

    def as_dict(self) -> dict[str, int]:
        """For the JSON report."""
        return {"sent": self.sent, "acknowledged": self.acknowledged, "resent": self.resent}


class SetpointUploader:
    """Samples the reference at the controller rate, cuts it into chunks and uploads them in order."""

    def __init__(self, session: zenoh.Session, reference: PayloadReference, rate_hz: float, chunk_s: float,
                 on_chunk=None, corrupt: dict[int, Callable[[bytes], bytes]] | None = None,
                 between_tries: Callable[[], None] | None = None) -> None:
        self.session = session
        samples = sample_reference(reference, rate_hz)
        self.duration = samples.duration
        self.trajectory_id, self.chunks = encode_chunks(samples, chunk_s, rate_hz)
        self._ends = [float(decode_chunk(c).samples.columns["t"][-1]) for c in self.chunks]
        self.next = 0
        self.counters = UploadCounters()
        self.on_chunk = on_chunk  # called with each chunk once acknowledged (the recorder logs it)
        self.corrupt = corrupt or {}  # [[faults.chunk]]: index -> what the chunk becomes before it is sent
        self.between_tries = between_tries  # raises when the run is already lost (a dead or frozen onboard)

    @property
    def uploaded_until(self) -> float:
        """Mission time the acknowledged chunks reach (-1 before the first)."""
        return self._ends[self.next - 1] if self.next else -1.0

    @property
    def complete(self) -> bool:
        """Every chunk acknowledged."""
        return self.next == len(self.chunks)

    def upload_until(self, tau: float) -> None:
        """Upload chunks in order until the stream reaches mission time tau (or ends)."""
        while not self.complete and self.uploaded_until < tau:
            self._upload(self.next)
            self.next += 1

    def _upload(self, index: int) -> None:
        for attempt in range(MAX_TRIES):
            data = self.chunks[index]
            if attempt == 0 and index in self.corrupt:
                data = self.corrupt[index](data)  # damaged on its first way out only
            if attempt == 0:
                self.counters.sent += 1
            else:
                self.counters.resent += 1
                if self.between_tries is not None:
                    self.between_tries()
            asked = time.monotonic()
            replies = self.session.get(topics.SETPOINT_UPLOAD, payload=data, timeout=ACK_TIMEOUT_S)
            damaged = False
            for reply in replies:
                if reply.ok is None:
                    continue
                ack = decode("ChunkAck", reply.ok.payload.to_bytes())
                if not ack.accepted and ack.retry:
                    damaged = True
                    break  # damaged in transit: send it again
                if not ack.accepted:
                    raise ChunkRefused(f"the onboard refused setpoint chunk {index} of {len(self.chunks)}: "
                                         f"{ack.reason}")
                self.counters.acknowledged += 1
                if self.on_chunk is not None:
                    self.on_chunk(data)
                return
            if not damaged:  # unanswered: a get that no queryable serves returns at once, so each try waits out
                # its timeout, and the tries span MAX_TRIES x ACK_TIMEOUT_S (a frozen onboard is seen within them)
                time.sleep(max(0.0, asked + ACK_TIMEOUT_S - time.monotonic()))
        raise RuntimeFailure(f"setpoint chunk {index} was not acknowledged after {MAX_TRIES} tries of "
                             f"{ACK_TIMEOUT_S} s: is the onboard process running and connected to zenoh?")
