"""The SITL run recorder: every zenoh stream of a flight into its MCAP (cable_lift_common.flight.run_writer).

Zenoh fills one FIFO per subscription; one writer thread, at the lowest priority, hands each sample to the
RunWriter's handler for its stream, and the ground station's own messages (setpoint chunks, events) go
through a queue to the same thread, so a single thread writes the file.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import zenoh

from cable_lift_common.errors import RuntimeFailure
from cable_lift_common.flight.run_writer import RunWriter
from cable_lift_common.flight.scene_messages import CableScene
from cable_lift_common.wire import mavlink_schema, topics

_STOP = None  # queue sentinel: everything before it is written, then the writer thread ends
FIFO_CAPACITY = 1 << 20  # samples a subscription holds before zenoh's receive path waits (never, at 3000 msg/s)
IDLE_WAIT_S = 0.02  # the writer thread's poll period when nothing is waiting (batches come every 50 ticks)
RECORDER_NICE = 19  # where SCHED_IDLE is refused
CLOSE_POLL_S = 0.5  # how often close() looks at the writer's progress


def _lower_priority() -> None:
    """Run this thread only when a core would otherwise idle (Linux's SCHED_IDLE, per thread; nice 19 where that
    is refused), so the lockstep processes get the cores first, at once on each wake-up, and the recorder writes
    in their gaps (the queue absorbs the lag; close() drains it). `fly`'s children stay in its session (each in
    its own process group) so that Linux's per-session scheduling groups (autogroup) weigh this thread against
    them (docs/benchmarks.md)."""
    tid = threading.get_native_id()
    try:
        os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
        return
    except (OSError, AttributeError):  # not Linux, or not allowed
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, tid, RECORDER_NICE)
    except (OSError, AttributeError):  # record at normal priority
        pass


def _normal_priority(tid: int) -> None:
    """Undo `_lower_priority` (SCHED_IDLE) for thread tid: once the flight is over, nothing needs the cores more
    than the writer, and on a busy machine an idle-class thread may get almost none (a nice value of 19 stays:
    raising a priority back needs a privilege)."""
    try:
        os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):  # not Linux, or not allowed: the progress rule of close() still holds
        pass


class Recorder:
    """One MCAP file per run, fed by zenoh subscriptions to every stream and by the ground station's calls."""

    def __init__(self, path: str | Path, session: zenoh.Session, *, metadata: dict[str, str] | None = None,
                 cables: CableScene | None = None, live_port: int | None = None) -> None:
        mavlink_schema.load_kernels()  # now: the first MAVLink batch must not pay for loading the kernel
        self._file = RunWriter(path, metadata=metadata, cables=cables, live_port=live_port)
        self.live_url = self._file.live_url
        self._error: BaseException | None = None
        self._dropped = 0
        self._written = 0  # messages handled by the writer thread: close() waits while this moves
        self._abandon = threading.Event()
        self._closed = False
        self._queue: queue.SimpleQueue[tuple[Callable[[Any], None], Any] | None] = queue.SimpleQueue()
        # FIFO handlers, not callbacks: zenoh's receive path then never waits for the GIL, which this
        # thread holds most of the time (callbacks starved it: a setpoint ack once waited over 10 s)
        self._subscribers = [(session.declare_subscriber(topic.key, zenoh.handlers.FifoChannel(FIFO_CAPACITY)),
                              self.stream_handler(topic)) for topic in topics.STREAMS]
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ callers' side (any thread)
    def log_setpoint_chunk(self, data: bytes) -> None:
        """Record an uploaded SetpointChunk on /setpoints at mission origin + its first sample time."""
        self._put(self._file.write_setpoint_chunk, data)

    def log_event(self, t: float, level: str, kind: str, text: str) -> None:
        """Record a ground-station event the station does not publish (published ones arrive by subscription)."""
        self._put(partial(self._file.write_event, "ground_station", t, level, kind), text)

    def write_mission(self, text: str, *, path: str = "") -> None:
        """Store the mission file's text, its sha256 and where it came from as the metadata record "mission"."""
        self._refuse_closed()
        self._file.write_mission(text, path=path)

    def log_plan(self, scene: Any) -> None:
        """Record the plan's SceneUpdate (scene_messages.plan_scene) once, on /plan/scene at log time 0."""
        self._refuse_closed()
        self._file.log_plan(scene)

    def counts(self) -> dict[str, int]:
        """Messages written so far, per MCAP topic."""
        return self._file.counts()

    def stream_handler(self, topic: topics.Topic) -> Callable[[bytes], None]:
        """What the writer thread does with one sample of a stream (bench_recorder calls it to time the writer)."""
        return self._file.stream_handler(topic)

    def close(self, stall_s: float = 10.0) -> dict[str, int]:
        """Stop listening, write what is queued at normal priority for as long as the writer makes progress (it
        is given up once stall_s pass without a message written), finish the file; re-raise a writer error."""
        if self._closed:
            return self.counts()
        self._closed = True
        self._queue.put(_STOP)
        if self._thread.native_id is not None:
            _normal_priority(self._thread.native_id)
        written, since = self._written, time.monotonic()
        while self._thread.is_alive() and time.monotonic() - since < stall_s:
            self._thread.join(min(CLOSE_POLL_S, stall_s))
            if self._written != written:
                written, since = self._written, time.monotonic()
        if self._thread.is_alive():
            self._abandon.set()
            self._thread.join()
        counts = self._file.finish()
        if self._error is not None:
            raise self._error
        if self._dropped:
            raise RuntimeFailure(f"recorder: the log writer wrote nothing for {stall_s:g} s, so the last "
                                 f"{self._dropped} queued messages were dropped; the MCAP is finished and holds "
                                 "everything before them (is the machine overloaded?)")
        return counts

    def _refuse_closed(self) -> None:
        if self._closed:
            raise RuntimeError("the recorder is closed")

    def _put(self, handler: Callable[[Any], None], data: Any) -> None:
        """Queue work for the writer thread; refused once closed (the file is finished)."""
        self._refuse_closed()
        self._queue.put((handler, data))

    # ------------------------------------------------------------------ writer thread
    def _run(self) -> None:
        """Write what the subscriptions and the callers deliver, in arrival order per stream, until the sentinel;
        then everything still waiting (the subscriptions are drained once more), then undeclare them."""
        _lower_priority()
        stop = False
        while not stop:
            busy = self._drain_subscriptions()
            while True:
                try:
                    item = self._queue.get(timeout=0 if busy else IDLE_WAIT_S)
                except queue.Empty:
                    break
                if item is _STOP:
                    stop = True
                    break
                self._handle(item)
                busy = True
        self._drain_subscriptions()
        for subscriber, _ in self._subscribers:
            subscriber.undeclare()
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                break
            if item is not _STOP:
                self._handle(item)

    def _drain_subscriptions(self) -> bool:
        """Handle every sample waiting in the subscriptions' FIFOs, one per stream in turn, so the file stays in
        about simulated-time order across streams even when the writer lags (a file cut by a crash then holds
        every stream up to about the same time); True when there was any."""
        any_sample = False
        while True:
            got = False
            for subscriber, handler in self._subscribers:
                sample = subscriber.try_recv()
                if sample is not None:
                    self._handle((handler, sample.payload.to_bytes()))
                    got = True
            if not got:
                return any_sample
            any_sample = True

    def _handle(self, item: tuple[Callable[[bytes], None], bytes]) -> None:
        """Write one queued message, or count it dropped when close gave up waiting."""
        handler, data = item
        if self._abandon.is_set():
            self._dropped += 1
        else:
            self._guarded(handler, data)
            self._written += 1

    def _guarded(self, work: Callable[..., None], *args: Any) -> None:
        """Run writer work; keep the first error for close() to raise and go on with the rest of the log."""
        try:
            work(*args)
        except Exception as exc:
            if self._error is None:
                exc.add_note(f"while recording with {work!r}")
                self._error = exc
