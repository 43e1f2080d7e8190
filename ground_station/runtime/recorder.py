"""The run recorder: every zenoh stream of a run into one MCAP file, stamped with simulated time.

Streams go in verbatim as protobuf (schema in the file), MAVLink batches as one message per frame
with a generated schema, and ground truth and events also as Foxglove's FrameTransforms and Log so
Foxglove and rerun draw them. Zenoh fills one FIFO per subscription; one writer thread decodes and
writes (per-tick streams arrive in batches of 10 ticks and are written one message per tick).
"""

from __future__ import annotations

import hashlib
import os
import queue
import threading
from collections import Counter
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
import zenoh
from foxglove.channels import LogChannel, SceneUpdateChannel
from foxglove.messages import Log, LogLevel

from cable_lift_common.wire import mavlink_schema, messages, topics
from cable_lift_common.wire.mavlink import TRACKER_SYSTEM

from . import transforms
from .scene_messages import CABLE_EVERY, CABLES_TOPIC, PLAN_TOPIC, CableScene, foxglove_timestamp

CHUNK_SIZE = 64 * 1024  # uncompressed chunk bound: at most this much is lost when the process dies
CHUNK_MARGIN = 4 * 1024  # the writer closes a chunk after the message that crosses its target, so aim below
LEVELS = {"info": LogLevel.Info, "warning": LogLevel.Warning, "error": LogLevel.Error}
TF_TOPIC, EVENTS_TOPIC, SETPOINTS_TOPIC = "/tf", "/events", "/setpoints"
_STOP = None  # queue sentinel: everything before it is written, then the writer thread ends
FIFO_CAPACITY = 1 << 20  # samples a subscription holds before zenoh's receive path waits (never, at 3000 msg/s)
IDLE_WAIT_S = 0.02  # the writer thread's poll period when nothing is waiting (batches come every 10 ticks)
RECORDER_NICE = 19  # where SCHED_IDLE is refused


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


def log_time_ns(t: float) -> int:
    """MCAP log time of a message: its simulated time in ns."""
    return round(t * 1e9)


def stream_topic(key: str) -> str:
    """MCAP topic of a zenoh key: the key after the versioned root, e.g. /sim/truth."""
    return key.removeprefix(topics.ROOT)


def mavlink_topic(system_id: int, link: str, to_vehicle: bool, msg_type: str) -> str:
    """MCAP topic of one MAVLink frame: /mavlink/<vehicle<id>|tracker>/<link>/<tx|rx>/<MESSAGE>."""
    who = "tracker" if system_id == TRACKER_SYSTEM else f"vehicle{system_id}"
    return f"/mavlink/{who}/{link}/{'rx' if to_vehicle else 'tx'}/{msg_type}"


def event_log(event: Any, ns: int) -> Log:
    """An Event as a Foxglove Log: name = source, message = [kind] text."""
    return Log(timestamp=foxglove_timestamp(ns), level=LEVELS.get(event.level, LogLevel.Unknown), name=event.source,
               message=f"[{event.kind}] {event.text}")


class Recorder:
    """One MCAP file per run, fed by zenoh subscriptions to every stream and by the ground station's calls."""

    def __init__(self, path: str | Path, session: zenoh.Session, *, metadata: dict[str, str] | None = None,
                 cables: CableScene | None = None) -> None:
        mavlink_schema.load_kernels()  # before the flight: the writer thread must not compile on its first batch
        self._context = foxglove.Context()  # our own: nothing logged here reaches another sink of the process
        # LZ4: a third cheaper per message than zstd on this path, files about 15 % larger (docs/benchmarks.md)
        options = foxglove.mcap.MCAPWriteOptions(chunk_size=CHUNK_SIZE - CHUNK_MARGIN,
                                                 compression=foxglove.mcap.MCAPCompression.Lz4)
        self._writer = foxglove.open_mcap(path, context=self._context, writer_options=options)
        if metadata:
            self._writer.write_metadata("run", metadata)
        self._channels: dict[str, Any] = {}
        self._mavlink_channels: dict[tuple[int, str, bool, str], tuple[str, Any]] = {}
        self._counts: dict[str, int] = {}
        self._counts_lock = threading.Lock()
        self._tf = self._channel(TF_TOPIC, transforms.SCHEMA.name, bytes(transforms.SCHEMA.data))
        self._events = LogChannel(EVENTS_TOPIC, context=self._context)
        self._cables = cables  # with it, every CABLE_EVERY-th GroundTruth also draws the cables on /scene/cables
        self._cable_channel = None if cables is None else self._channel(CABLES_TOPIC, CableScene.SCHEMA.name,
                                                                          bytes(CableScene.SCHEMA.data))
        self._origin: float | None = None
        self._held_chunks: list[bytes] = []
        self._error: BaseException | None = None
        self._dropped = 0
        self._abandon = threading.Event()
        self._closed = False
        self._queue: queue.SimpleQueue[tuple[Callable[[bytes], None], bytes] | None] = queue.SimpleQueue()
        # FIFO handlers, not callbacks: zenoh's receive path then never waits for the GIL, which this
        # thread holds most of the time (callbacks starved it: a setpoint ack once waited over 10 s)
        self._subscribers = [(session.declare_subscriber(topic.key, zenoh.handlers.FifoChannel(FIFO_CAPACITY)),
                              self.stream_handler(topic)) for topic in topics.STREAMS]
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ callers' side (any thread)
    def log_setpoint_chunk(self, data: bytes) -> None:
        """Record an uploaded SetpointChunk on /setpoints at mission origin + its first sample time."""
        self._put(self._on_setpoint_chunk, data)

    def log_event(self, t: float, level: str, kind: str, text: str) -> None:
        """Record a ground-station event the station does not publish (published ones arrive by subscription)."""
        data = messages.encode("Event", t=t, source="ground_station", level=level, kind=kind, text=text)
        self._put(partial(self._on_event, stream_topic(topics.GROUND_EVENTS.key)), data)

    def write_mission(self, text: str, *, path: str = "") -> None:
        """Store the mission file's text, its sha256 and where it came from as the metadata record "mission"."""
        if self._closed:
            raise RuntimeError("the recorder is closed")
        sha256 = hashlib.sha256(text.encode("utf-8")).hexdigest()
        self._writer.write_metadata("mission", {"text": text, "sha256": sha256, "path": path})

    def log_plan(self, scene: Any) -> None:
        """Record the plan's SceneUpdate (scene_messages.plan_scene) once, on /plan/scene at log time 0."""
        if self._closed:
            raise RuntimeError("the recorder is closed")
        self._log(PLAN_TOPIC, SceneUpdateChannel(PLAN_TOPIC, context=self._context), scene, 0)

    def counts(self) -> dict[str, int]:
        """Messages written so far, per MCAP topic."""
        with self._counts_lock:
            return dict(self._counts)

    def close(self, timeout_s: float = 10.0) -> dict[str, int]:
        """Stop listening, write what is queued (up to timeout_s), finish the file; re-raise a writer error."""
        if self._closed:
            return self.counts()
        self._closed = True
        self._queue.put(_STOP)
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            self._abandon.set()
            self._thread.join()
        self._writer.close()
        if self._error is not None:
            raise self._error
        if self._dropped:
            raise TimeoutError(f"recorder: {self._dropped} queued messages were not written within {timeout_s} s; "
                               "the MCAP holds everything before them")
        return self.counts()

    def _put(self, handler: Callable[[bytes], None], data: bytes) -> None:
        """Queue work for the writer thread; refused once closed (the file is finished)."""
        if self._closed:
            raise RuntimeError("the recorder is closed")
        self._queue.put((handler, data))

    def stream_handler(self, topic: topics.Topic) -> Callable[[bytes], None]:
        """What the writer thread does with one sample of a stream (bench_recorder calls it to time the writer)."""
        if topic.message == "MavlinkFrames":
            return self._on_mavlink
        name = stream_topic(topic.key)
        special = {"GroundTruthBatch": self._on_truth, "ControlOutputBatch": self._on_control,
                   "Event": self._on_event}.get(topic.message)
        return partial(special, name) if special else partial(self._write_stream, name, topic.message)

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
        self._guarded(self._write_held_chunks, self._origin or 0.0)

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

    def _guarded(self, work: Callable[..., None], *args: Any) -> None:
        """Run writer work; keep the first error for close() to raise and go on with the rest of the log."""
        try:
            work(*args)
        except Exception as exc:
            if self._error is None:
                exc.add_note(f"while recording with {work!r}")
                self._error = exc

    def _log(self, topic: str, channel: Any, data: Any, ns: int) -> None:
        """Write one message and count it."""
        if isinstance(channel, foxglove.Channel):
            channel.base.log(data, ns, None)
        else:  # a typed channel: it encodes the message
            channel.log(data, log_time=ns)
        self._count({topic: 1})

    def _count(self, written: dict[str, int]) -> None:
        """Add messages written, per topic, to the counts."""
        with self._counts_lock:
            for topic, n in written.items():
                self._counts[topic] = self._counts.get(topic, 0) + n

    def _channel(self, topic: str, schema_name: str, schema_data: bytes) -> Any:
        """The protobuf channel of a topic, created on its first message."""
        channel = self._channels.get(topic)
        if channel is None:
            schema = foxglove.Schema(name=schema_name, encoding="protobuf", data=schema_data)
            channel = foxglove.Channel(topic, schema=schema, message_encoding="protobuf", context=self._context)
            self._channels[topic] = channel
        return channel

    def _write_verbatim(self, topic: str, message: str, data: bytes, t: float) -> int:
        """Write a project message as it came; returns its log time."""
        ns = log_time_ns(t)
        channel = self._channel(topic, messages.full_name(message), messages.file_descriptor_set(message))
        self._log(topic, channel, data, ns)
        return ns

    def _write_stream(self, topic: str, message: str, data: bytes) -> None:
        """A stream written verbatim only."""
        self._write_verbatim(topic, message, data, messages.decode(message, data).t)

    def _on_truth(self, topic: str, data: bytes) -> None:
        """Each GroundTruth of a batch as its own message, and its poses on /tf (the per-tick hot path: bytes go
        to each channel's `base`, the SDK's own call below `Channel.log`'s type checks)."""
        ticks = messages.decode("GroundTruthBatch", data).ticks
        channel = self._channel(topic, messages.full_name("GroundTruth"), messages.file_descriptor_set("GroundTruth"))
        cables = 0
        for truth in ticks:
            ns = log_time_ns(truth.t)
            channel.base.log(truth.SerializeToString(), ns, None)
            self._tf.base.log(transforms.frame_transforms(truth, ns), ns, None)
            if self._cables is not None and truth.tick % CABLE_EVERY == 0:
                self._cable_channel.base.log(self._cables.update(truth, ns), ns, None)
                cables += 1
        self._count({topic: len(ticks), TF_TOPIC: len(ticks), **({CABLES_TOPIC: cables} if cables else {})})

    def _on_control(self, topic: str, data: bytes) -> None:
        """Each ControlOutput of a batch as its own message; the first one tracking fixes the mission origin."""
        outputs = messages.decode("ControlOutputBatch", data).outputs
        channel = self._channel(topic, messages.full_name("ControlOutput"),
                                messages.file_descriptor_set("ControlOutput"))
        for control in outputs:
            channel.base.log(control.SerializeToString(), log_time_ns(control.t), None)
            if self._origin is None and control.state == "track":
                self._origin = control.t - control.mission_time
                self._write_held_chunks(self._origin)
        self._count({topic: len(outputs)})

    def _on_event(self, topic: str, data: bytes) -> None:
        """Event verbatim on its source's topic, and as a Log on /events."""
        event = messages.decode("Event", data)
        ns = self._write_verbatim(topic, "Event", data, event.t)
        self._log(EVENTS_TOPIC, self._events, event_log(event, ns), ns)

    def _on_mavlink(self, data: bytes) -> None:
        """Each frame of a batch as its own decoded message at its tick's time (UNKNOWN when it does not decode)."""
        batch = messages.decode("MavlinkFrames", data)
        encoded = mavlink_schema.frames_to_protobuf(batch.raw, t=batch.time, tick=batch.tick, link=batch.link,
                                                    to_vehicle=batch.to_vehicle, vehicle_system_id=batch.system_id)
        log_times = np.round(np.asarray(batch.time) * 1e9).astype(np.int64).tolist()
        written = []
        for (msg_type, pb), ns, link, to_vehicle, system_id in zip(encoded, log_times, batch.link, batch.to_vehicle,
                                                                   batch.system_id):
            key = (system_id, link, to_vehicle, msg_type)
            topic, channel = self._mavlink_channels.get(key) or self._mavlink_channel(*key)
            channel.log(pb, ns, None)
            written.append(topic)
        self._count(Counter(written))

    def _mavlink_channel(self, system_id: int, link: str, to_vehicle: bool, msg_type: str) -> tuple[str, Any]:
        """(topic, the channel's `base`) of one direction of one link for one message type, made on its first frame."""
        topic = mavlink_topic(system_id, link, to_vehicle, msg_type)
        channel = self._channel(topic, mavlink_schema.schema_name(msg_type),
                                mavlink_schema.file_descriptor_set(msg_type))
        self._mavlink_channels[system_id, link, to_vehicle, msg_type] = topic, channel.base
        return topic, channel.base

    def _on_setpoint_chunk(self, data: bytes) -> None:
        """Hold chunks until the mission origin is known, then write them."""
        self._held_chunks.append(data)
        if self._origin is not None:
            self._write_held_chunks(self._origin)

    def _write_held_chunks(self, origin: float) -> None:
        """Write held chunks on /setpoints at origin + their first sample's mission time."""
        while self._held_chunks:
            data = self._held_chunks.pop(0)
            chunk = messages.decode("SetpointChunk", data)
            self._write_verbatim(SETPOINTS_TOPIC, "SetpointChunk", data, origin + (chunk.t[0] if chunk.t else 0.0))
