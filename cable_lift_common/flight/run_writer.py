"""One run's MCAP file: every stream's messages at simulated time, written by foxglove-sdk.

Shared by the SITL recorder (which feeds it the zenoh samples of a flight from its writer thread) and the
in-process closed loop (which feeds it the same messages itself), so a review reads both alike. Streams go
in verbatim as protobuf (schema in the file), MAVLink batches as one message per frame with a generated
schema, and ground truth and events also as Foxglove's FrameTransforms and Log so Foxglove and rerun draw
them. Per-tick streams arrive in batches and are written one message per tick. Not thread-safe: one thread
writes (the SITL's writer thread; `counts` may be read from any).
"""

from __future__ import annotations

import hashlib
import threading
from collections import Counter
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import LogChannel, SceneUpdateChannel
from foxglove.messages import Log, LogLevel, SceneUpdate

from ..wire import mavlink_schema, messages, topics
from ..wire.mavlink import TRACKER_SYSTEM
from . import transforms
from .channels import ProtobufChannels
from .live_view import LIVE_EVERY, LiveView
from .scene_messages import CABLE_EVERY, CABLES_TOPIC, PLAN_TOPIC, CableScene, foxglove_timestamp

CHUNK_SIZE = 64 * 1024  # uncompressed chunk bound: at most this much is lost when the process dies
CHUNK_MARGIN = 4 * 1024  # the writer closes a chunk after the message that crosses its target, so aim below
LEVELS = {"info": LogLevel.Info, "warning": LogLevel.Warning, "error": LogLevel.Error}
TF_TOPIC, EVENTS_TOPIC, SETPOINTS_TOPIC = "/tf", "/events", "/setpoints"
_LOG, _SCENE = Log.get_schema(), SceneUpdate.get_schema()  # Foxglove's, for the live view's bytes channels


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


def _live_channels() -> list[tuple[str, str, bytes]]:
    """Every channel the live view serves: (topic, schema name, schema data)."""
    project = [(stream_topic(t.key), t.message.removesuffix("Batch")) for t in (topics.TRUTH, topics.CONTROL,
                                                                                   *topics.EVENT_STREAMS)]
    return [(topic, messages.full_name(m), messages.file_descriptor_set(m)) for topic, m in project] + [
        (TF_TOPIC, transforms.SCHEMA.name, bytes(transforms.SCHEMA.data)),
        (CABLES_TOPIC, CableScene.SCHEMA.name, bytes(CableScene.SCHEMA.data)),
        (EVENTS_TOPIC, _LOG.name, bytes(_LOG.data)), (PLAN_TOPIC, _SCENE.name, bytes(_SCENE.data))]


class RunWriter:
    """The MCAP of one run: metadata, the plan, and a handler per stream that writes one sample of it."""

    def __init__(self, path: str | Path, *, metadata: dict[str, str] | None = None,
                 cables: CableScene | None = None, live_port: int | None = None) -> None:
        """live_port: also serve a thinned copy live to Foxglove (live_view.LiveView; 0 picks a free port)."""
        self._context = foxglove.Context()  # our own: nothing logged here reaches another sink of the process
        # LZ4: 0.7 us a message cheaper than zstd here, the file larger (docs/design.md, "Recording")
        options = foxglove.mcap.MCAPWriteOptions(chunk_size=CHUNK_SIZE - CHUNK_MARGIN,
                                                 compression=foxglove.mcap.MCAPCompression.Lz4)
        self._writer = foxglove.open_mcap(path, context=self._context, writer_options=options)
        if metadata:
            self._writer.write_metadata("run", metadata)
        self._channels = ProtobufChannels(self._context)
        self._mavlink_channels: dict[tuple[int, str, bool, str], tuple[str, Any]] = {}
        self._counts: dict[str, int] = {}
        self._counts_lock = threading.Lock()
        self._tf = self._channels.get(TF_TOPIC, transforms.SCHEMA.name, bytes(transforms.SCHEMA.data))
        self._events = LogChannel(EVENTS_TOPIC, context=self._context)
        self._cables = cables  # with it, every CABLE_EVERY-th GroundTruth also draws the cables on /scene/cables
        self._cable_channel = None if cables is None else self._channels.get(CABLES_TOPIC, CableScene.SCHEMA.name,
                                                                          bytes(CableScene.SCHEMA.data))
        self._origin: float | None = None
        self._held_chunks: list[bytes] = []
        self._live = None if live_port is None else LiveView(
            live_port, f"cable-lift {(metadata or {}).get('mission', '')}".strip(), _live_channels())

    @property
    def live_url(self) -> str | None:
        """ws://host:port of the live view, when serving one."""
        return None if self._live is None else self._live.url

    def write_mission(self, text: str, *, path: str = "") -> None:
        """Store the mission file's text, its sha256 and where it came from as the metadata record "mission"."""
        sha256 = hashlib.sha256(text.encode("utf-8")).hexdigest()
        self._writer.write_metadata("mission", {"text": text, "sha256": sha256, "path": path})

    def log_plan(self, scene: Any) -> None:
        """Record the plan's SceneUpdate (scene_messages.plan_scene) once, on /plan/scene at log time 0."""
        self._log(PLAN_TOPIC, SceneUpdateChannel(PLAN_TOPIC, context=self._context), scene, 0)
        if self._live is not None:
            self._live.set_plan(PLAN_TOPIC, scene.encode())

    def write_setpoint_chunk(self, data: bytes) -> None:
        """An uploaded SetpointChunk, on /setpoints at mission origin + its first sample time (held until the
        first tracking ControlOutput fixes the origin)."""
        self._held_chunks.append(data)
        if self._origin is not None:
            self._write_held_chunks(self._origin)

    def write_event(self, source: str, t: float, level: str, kind: str, text: str) -> None:
        """An event of `source` (ground_station, closed_loop) that is not a stream sample: Event and Log."""
        data = messages.encode("Event", t=t, source=source, level=level, kind=kind, text=text)
        self._on_event(f"/{source}/events", data)

    def counts(self) -> dict[str, int]:
        """Messages written so far, per MCAP topic (any thread)."""
        with self._counts_lock:
            return dict(self._counts)

    def finish(self) -> dict[str, int]:
        """Write the chunks still held (at origin 0 when tracking never began), close the file, stop serving."""
        self._write_held_chunks(self._origin or 0.0)
        self._writer.close()
        if self._live is not None:
            self._live.stop()
        return self.counts()

    def stream_handler(self, topic: topics.Topic) -> Callable[[bytes], None]:
        """What to do with one sample of a stream."""
        if topic.message == "MavlinkFrames":
            return self._on_mavlink
        name = stream_topic(topic.key)
        special = {"GroundTruthBatch": self._on_truth, "ControlOutputBatch": self._on_control,
                   "Event": self._on_event}.get(topic.message)
        return partial(special, name) if special else partial(self._write_stream, name, topic.message)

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

    def _write_verbatim(self, topic: str, message: str, data: bytes, t: float) -> int:
        """Write a project message as it came; returns its log time."""
        ns = log_time_ns(t)
        channel = self._channels.get(topic, messages.full_name(message), messages.file_descriptor_set(message))
        self._log(topic, channel, data, ns)
        return ns

    def _write_stream(self, topic: str, message: str, data: bytes) -> None:
        """A stream written verbatim only."""
        self._write_verbatim(topic, message, data, messages.decode(message, data).t)

    def _on_truth(self, topic: str, data: bytes) -> None:
        """Each GroundTruth of a batch as its own message, and its poses on /tf (the per-tick hot path: bytes go
        to each channel's `base`, the SDK's own call below `Channel.log`'s type checks)."""
        ticks = messages.decode("GroundTruthBatch", data).ticks
        channel = self._channels.get(topic, messages.full_name("GroundTruth"),
                                     messages.file_descriptor_set("GroundTruth"))
        cables = 0
        for truth in ticks:
            ns = log_time_ns(truth.t)
            pb, tf = truth.SerializeToString(), transforms.frame_transforms(truth, ns)
            channel.base.log(pb, ns, None)
            self._tf.base.log(tf, ns, None)
            scene = None
            if self._cables is not None and truth.tick % CABLE_EVERY == 0:
                scene = self._cables.update(truth, ns)
                self._cable_channel.base.log(scene, ns, None)
                cables += 1
            if self._live is not None and truth.tick % LIVE_EVERY == 0:
                self._live.log(topic, pb, ns)
                self._live.log(TF_TOPIC, tf, ns)
                if scene is not None:
                    self._live.log(CABLES_TOPIC, scene, ns)
        if self._live is not None and ticks:
            self._live.clock(log_time_ns(ticks[-1].t))
        self._count({topic: len(ticks), TF_TOPIC: len(ticks), **({CABLES_TOPIC: cables} if cables else {})})

    def _on_control(self, topic: str, data: bytes) -> None:
        """Each ControlOutput of a batch as its own message; the first one tracking fixes the mission origin."""
        outputs = messages.decode("ControlOutputBatch", data).outputs
        channel = self._channels.get(topic, messages.full_name("ControlOutput"),
                                messages.file_descriptor_set("ControlOutput"))
        for control in outputs:
            pb, ns = control.SerializeToString(), log_time_ns(control.t)
            channel.base.log(pb, ns, None)
            if self._live is not None and control.tick % LIVE_EVERY == 0:
                self._live.log(topic, pb, ns)
            if self._origin is None and control.state == "track":
                self._origin = control.t - control.mission_time
                self._write_held_chunks(self._origin)
        self._count({topic: len(outputs)})

    def _on_event(self, topic: str, data: bytes) -> None:
        """Event verbatim on its source's topic, and as a Log on /events (both live too)."""
        event = messages.decode("Event", data)
        ns = self._write_verbatim(topic, "Event", data, event.t)
        log = event_log(event, ns)
        self._log(EVENTS_TOPIC, self._events, log, ns)
        if self._live is not None:
            self._live.log(topic, data, ns)
            self._live.log(EVENTS_TOPIC, log.encode(), ns)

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
        channel = self._channels.get(topic, mavlink_schema.schema_name(msg_type),
                                mavlink_schema.file_descriptor_set(msg_type))
        self._mavlink_channels[system_id, link, to_vehicle, msg_type] = topic, channel.base
        return topic, channel.base

    def _write_held_chunks(self, origin: float) -> None:
        """Write held chunks on /setpoints at origin + their first sample's mission time."""
        while self._held_chunks:
            data = self._held_chunks.pop(0)
            chunk = messages.decode("SetpointChunk", data)
            self._write_verbatim(SETPOINTS_TOPIC, "SetpointChunk", data, origin + (chunk.t[0] if chunk.t else 0.0))
