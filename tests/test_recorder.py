"""The run recorder end to end: real zenoh sessions on loopback, real MAVLink frames, the MCAP read back."""

from __future__ import annotations

import hashlib
import io
import os
import random
import socket
import struct
import time
from collections import Counter
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import pytest
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
from google.protobuf.message import DecodeError
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from cable_lift_common.flight import transforms
from cable_lift_common.flight.mcap_reader import decode_with_schema, read_messages
from cable_lift_common.flight.run_writer import CHUNK_SIZE
from cable_lift_common.wire import mavlink as mav
from cable_lift_common.wire import messages, topics
from cable_lift_common.wire.mavlink_schema import (
    UNKNOWN,
    frames_to_protobuf,
    message_class,
    schema_name,
    to_protobuf,
)
from cable_lift_common.wire.zenoh_session import open_session, reliable_publisher
from ground_station.runtime.bench_recorder import published_samples, time_recorder
from ground_station.runtime.recorder import Recorder

TICKS = 1500  # enough for about 40 chunks, so that a cut file loses some and keeps most
N_UAV = 3
TRACK_FROM = 100  # first tick whose ControlOutput is tracking
MISSION_AT_TRACK = 0.25  # s of mission time in that first tracking output
CHUNK_T0 = 0.5  # s, mission time of the logged setpoint chunk's first sample
MISSION_TEXT = 'start = [3.0, 3.0, 5.0]\ngoal = [17.0, 17.0, 5.0]\n'
GARBAGE_FRAME = b"\xfd\x09\x00\x00\x07\x03\x01\x4b\x01\x00" + b"\x00" * 12  # MAVLink 2 header, wrong CRC
TIMEOUT_S = 10.0


def free_endpoint() -> str:
    """A zenoh TCP endpoint on a loopback port that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"tcp/127.0.0.1:{port}"


def wait_for(condition, what: str, timeout_s: float = TIMEOUT_S) -> None:
    """Poll until condition() holds, or fail naming what did not happen."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.01)


def tick_time(k: int) -> float:
    """Simulated time of tick k at 1000 ticks/s."""
    return k / 1000.0


def truth(k: int) -> bytes:
    """A GroundTruth of tick k with distinct positions and unit quaternions."""
    t = tick_time(k)
    return messages.encode("GroundTruth", t=t, tick=k, released=True, payload_position=[t, 2.0, 3.0],
                           payload_quaternion_wxyz=[0.0, 1.0, 0.0, 0.0],
                           uav_positions=[v for i in range(N_UAV) for v in (i + t, 10.0 + i, 20.0 + i)],
                           uav_quaternions_wxyz=[v for i in range(N_UAV) for v in (0.6, 0.0, 0.8, 0.0)])


def mission_time(k: int) -> float:
    """Mission time at tick k: 0 while holding, then from MISSION_AT_TRACK on."""
    return MISSION_AT_TRACK + tick_time(k) - tick_time(TRACK_FROM) if k >= TRACK_FROM else 0.0


def control(k: int) -> bytes:
    """A ControlOutput of tick k: holding before TRACK_FROM, then tracking."""
    return messages.encode("ControlOutput", t=tick_time(k), tick=k, state="track" if k >= TRACK_FROM else "hold",
                           mission_time=mission_time(k), thrusts=[10.0] * N_UAV)


def odometry_x(k: int) -> float:
    """The ODOMETRY x packed at tick k (not a float32: the log must hold the float32 on the wire)."""
    return 0.1 * k + 0.123456789


@dataclass
class Encoders:
    """MAVLink encoders of the three ends that send frames in the test."""

    vehicle: mav.mavlink2.MAVLink
    onboard: mav.mavlink2.MAVLink
    tracker: mav.mavlink2.MAVLink


def encoders() -> Encoders:
    """Vehicle 1's autopilot, the onboard computer and the payload tracker."""
    return Encoders(mav.mavlink2.MAVLink(None, srcSystem=1, srcComponent=mav.VEHICLE_COMPONENT),
                    mav.mavlink2.MAVLink(None, srcSystem=mav.ONBOARD_SYSTEM, srcComponent=mav.ONBOARD_COMPONENT),
                    mav.mavlink2.MAVLink(None, srcSystem=mav.TRACKER_SYSTEM, srcComponent=mav.TRACKER_COMPONENT))


def pack(encoder: mav.mavlink2.MAVLink, msg: mav.mavlink2.MAVLink_message) -> bytes:
    """A frame as a sender puts it on the wire: numbered, then the sequence advances (as MAVLink.send does)."""
    frame = msg.pack(encoder)
    encoder.seq = (encoder.seq + 1) % 256
    return frame


def frames(enc: Encoders, k: int) -> list[tuple[str, bool, int, bytes]]:
    """Tick k's frames as (link, to_vehicle, system id, raw): ODOMETRY, SET_ATTITUDE_TARGET, HEARTBEAT, garbage."""
    m = enc.vehicle.odometry_encode(k * 1000, 1, 12, odometry_x(k), 2.0, 3.0, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0, 0, 0,
                                    [0.0] * 21, [0.0] * 21, 0, 1, 100)
    s = enc.onboard.set_attitude_target_encode(k, 2, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5)
    h = enc.tracker.heartbeat_encode(mav.mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mav.mavlink2.MAV_AUTOPILOT_INVALID,
                                     0, 0, mav.mavlink2.MAV_STATE_ACTIVE)
    return [("offboard", False, 1, pack(enc.vehicle, m)), ("offboard", True, 2, pack(enc.onboard, s)),
            ("gcs", False, mav.TRACKER_SYSTEM, pack(enc.tracker, h)), ("gcs", False, 3, GARBAGE_FRAME)]


def batch(enc: Encoders, ks: range) -> tuple[bytes, dict[int, list[tuple[str, bool, int, bytes]]]]:
    """The MavlinkFrames batch of ticks ks and each tick's frames."""
    per_tick = {k: frames(enc, k) for k in ks}
    rows = [(k, f) for k in ks for f in per_tick[k]]
    data = messages.encode("MavlinkFrames", t=tick_time(ks[-1]), tick=[k for k, _ in rows],
                           time=[tick_time(k) for k, _ in rows], link=[f[0] for _, f in rows],
                           to_vehicle=[f[1] for _, f in rows], system_id=[f[2] for _, f in rows],
                           raw=[f[3] for _, f in rows])
    return data, per_tick


EVENTS = [
    (topics.SIM_EVENTS, "sim_bridge", "info", "released"),
    (topics.ONBOARD_EVENTS, "onboard", "warning", "transition"),
    (topics.GROUND_EVENTS, "ground_station", "error", "abort"),
]
INFO, WARNING, ERROR = 2, 3, 4  # foxglove.Log levels
MAVLINK_TOPICS = ["/mavlink/vehicle1/offboard/tx/ODOMETRY", "/mavlink/vehicle2/offboard/rx/SET_ATTITUDE_TARGET",
                  "/mavlink/tracker/gcs/tx/HEARTBEAT", "/mavlink/vehicle3/gcs/tx/UNKNOWN"]


def expected_counts() -> dict[str, int]:
    """Messages per topic the recorded run must hold."""
    per_tick = ["/sim/truth", "/tf", "/onboard/control", *MAVLINK_TOPICS]
    return {**{topic: TICKS for topic in per_tick}, "/sim/events": 1, "/onboard/events": 1,
            "/ground_station/events": 2, "/events": 4, "/setpoints": 1, "/onboard/status": 1}


@dataclass
class Run:
    """A recorded file and what went into it."""

    path: Path
    counts: dict[str, int]
    frames: dict[int, list[tuple[str, bool, int, bytes]]]
    chunk: bytes


def publish_run(path: Path) -> Run:
    """Two zenoh sessions on loopback: the recorder on the listening one, publishers on the other."""
    endpoint = free_endpoint()
    listener = open_session(listen=[endpoint])
    talker = open_session(connect=[endpoint])
    recorder = Recorder(path, listener, metadata={"run_id": "test-1"})
    try:
        chunk = messages.encode("SetpointChunk", trajectory_id="abc", index=0, chunks_total=1, t=[CHUNK_T0, 0.6])
        recorder.log_setpoint_chunk(chunk)  # before the origin is known: held
        recorder.write_mission(MISSION_TEXT, path="missions/test.toml")
        pubs = {topic.key: reliable_publisher(talker, topic) for topic in topics.STREAMS}
        wait_for(lambda: all(p.matching_status.matching for p in pubs.values()), "the recorder's subscriptions")
        enc = encoders()
        sent = {}
        for first in range(0, TICKS, topics.BATCH_TICKS):  # in batches, as the bridge and the onboard publish
            ks = range(first, min(first + topics.BATCH_TICKS, TICKS))
            t = tick_time(ks[-1])
            pubs[topics.TRUTH.key].put(messages.encode_batch("GroundTruthBatch", t, [truth(k) for k in ks]))
            pubs[topics.CONTROL.key].put(messages.encode_batch("ControlOutputBatch", t, [control(k) for k in ks]))
            data, frames_of = batch(enc, ks)
            sent.update(frames_of)
            pubs[topics.MAVLINK.key].put(data)
        for topic, source, level, kind in EVENTS:
            pubs[topic.key].put(messages.encode("Event", t=1.0, source=source, level=level, kind=kind, text=kind))
        pubs[topics.STATUS.key].put(messages.encode("OnboardStatus", t=1.25, state="track"))
        recorder.log_event(1.5, "info", "note", "logged, not published")
        want = sum(expected_counts().values())
        wait_for(lambda: sum(recorder.counts().values()) >= want, "every message to be written")
        return Run(path, recorder.close(), sent, chunk)
    finally:
        recorder.close()  # idempotent: only does something when the run failed half-way
        talker.close()
        listener.close()


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Run:
    """One recorded run shared by the tests below."""
    return publish_run(tmp_path_factory.mktemp("recorder") / "run.mcap")


def summary(path: Path):
    """The finished file's summary (channels, schemas, statistics)."""
    with path.open("rb") as f:
        return make_reader(f).get_summary()


def test_counts_and_channels(run):
    assert run.counts == expected_counts()
    s = summary(run.path)
    channels = {c.topic: c for c in s.channels.values()}
    assert set(channels) == set(expected_counts())
    names = {topic: s.schemas[c.schema_id].name for topic, c in channels.items()}
    assert names["/sim/truth"] == "cable_lift.v1.GroundTruth"
    assert names["/onboard/control"] == "cable_lift.v1.ControlOutput"
    assert names["/onboard/events"] == names["/ground_station/events"] == "cable_lift.v1.Event"
    assert names["/setpoints"] == "cable_lift.v1.SetpointChunk"
    assert names["/tf"] == "foxglove.FrameTransforms" and names["/events"] == "foxglove.Log"
    assert names["/mavlink/vehicle1/offboard/tx/ODOMETRY"] == schema_name("ODOMETRY") == "mavlink.common.ODOMETRY"
    assert names["/mavlink/vehicle3/gcs/tx/UNKNOWN"] == "mavlink.common.UNKNOWN"
    assert {c.message_encoding for c in channels.values()} == {"protobuf"}
    assert {schema.encoding for schema in s.schemas.values()} == {"protobuf"}
    assert dict(s.statistics.channel_message_counts) == {c.id: expected_counts()[c.topic] for c in channels.values()}


def test_log_times_are_simulated_ns(run):
    origin = tick_time(TRACK_FROM) - mission_time(TRACK_FROM)  # from the first tracking output
    project = ["/sim/truth", "/onboard/control", "/onboard/status", "/onboard/events", "/ground_station/events"]
    stream = read_messages(run.path, [*project, "/setpoints"])
    seen = Counter()
    for m in stream:
        seen[m.topic] += 1
        if m.topic == "/setpoints":
            assert m.log_time_ns == round((origin + CHUNK_T0) * 1e9) and m.data == run.chunk
        else:  # decoded from the schema in the file alone
            assert m.log_time_ns == round(decode_with_schema(stream.schemas[m.schema_name], m.schema_name,
                                                             m.data).t * 1e9)
    assert seen["/sim/truth"] == TICKS and seen["/setpoints"] == 1


def test_mavlink_frames_decode_from_the_file_schema(run):
    stream = read_messages(run.path, MAVLINK_TOPICS)
    seen = Counter()
    for m in stream:
        msg = decode_with_schema(stream.schemas[m.schema_name], m.schema_name, m.data)
        k = msg.frame_tick
        link, to_vehicle, system_id, raw = run.frames[k][MAVLINK_TOPICS.index(m.topic)]
        assert msg.frame_raw == raw and msg.frame_link == link and msg.frame_to_vehicle == to_vehicle
        assert msg.frame_vehicle_system_id == system_id and m.log_time_ns == round(tick_time(k) * 1e9)
        assert msg.frame_t == tick_time(k)
        if m.topic.endswith("ODOMETRY"):
            assert msg.x == struct.unpack("<f", struct.pack("<f", odometry_x(k)))[0] != odometry_x(k)
            assert list(msg.q) == [1.0, 0.0, 0.0, 0.0] and len(msg.pose_covariance) == 21
            assert (msg.frame_sender_system_id, msg.frame_sender_component_id) == (1, 1)
            assert msg.frame_sequence == k % 256 and msg.time_usec == k * 1000 and msg.quality == 100
        elif m.topic.endswith("SET_ATTITUDE_TARGET"):
            assert (msg.target_system, msg.type_mask, msg.thrust) == (2, 7, 0.5)
            assert msg.frame_sender_system_id == mav.ONBOARD_SYSTEM
        elif m.topic.endswith("HEARTBEAT"):
            assert msg.type == mav.mavlink2.MAV_TYPE_ONBOARD_CONTROLLER and msg.frame_sender_system_id == 201
        seen[m.topic] += 1
    assert seen == {topic: TICKS for topic in MAVLINK_TOPICS} and not stream.truncated


def test_tf_and_events_are_foxglove_messages(run):
    stream = read_messages(run.path, ["/tf", "/events"])
    logs = []
    for m in stream:
        msg = decode_with_schema(stream.schemas[m.schema_name], m.schema_name, m.data)
        if m.topic == "/events":
            logs.append((msg.name, msg.level, msg.message))
            continue
        t = m.log_time_ns / 1e9
        assert (msg.transforms[0].timestamp.seconds * 10**9 + msg.transforms[0].timestamp.nanos) == m.log_time_ns
        assert [(tf.parent_frame_id, tf.child_frame_id) for tf in msg.transforms] == [
            ("world", "payload"), ("world", "uav1"), ("world", "uav2"), ("world", "uav3")]
        p = msg.transforms[0].translation
        assert (p.x, p.y, p.z) == pytest.approx((t, 2.0, 3.0))
        u = msg.transforms[3]
        assert (u.translation.x, u.translation.y, u.translation.z) == pytest.approx((2 + t, 12.0, 22.0))
        assert (u.rotation.x, u.rotation.y, u.rotation.z, u.rotation.w) == (0.0, 0.8, 0.0, 0.6)
    assert sorted(logs) == sorted([
        ("sim_bridge", INFO, "[released] released"),
        ("onboard", WARNING, "[transition] transition"),
        ("ground_station", ERROR, "[abort] abort"),
        ("ground_station", INFO, "[note] logged, not published"),
    ])


def test_hand_encoded_transforms_equal_foxglove_typed_message():
    """The recorder's bytes parse (with the schema in the file) to the message foxglove-sdk's own types encode."""
    rng = random.Random(3)
    decode = partial(decode_with_schema, bytes(transforms.SCHEMA.data), transforms.SCHEMA.name)
    for ns in (0, 999_999_999, 1_000_000_000, 12_345_678_901_234, rng.randrange(2**50)):
        g = messages.decode("GroundTruth", truth(7))
        g.payload_position[:] = [rng.uniform(-1e3, 1e3) for _ in range(3)]
        g.uav_quaternions_wxyz[:] = [rng.uniform(-1.0, 1.0) for _ in range(4 * N_UAV)]
        stamp = Timestamp(sec=ns // 10**9, nsec=ns % 10**9)
        poses = [("payload", g.payload_position, g.payload_quaternion_wxyz)] + [
            (f"uav{i + 1}", g.uav_positions[3 * i:3 * i + 3], g.uav_quaternions_wxyz[4 * i:4 * i + 4])
            for i in range(N_UAV)]
        typed = FrameTransforms(transforms=[FrameTransform(
            timestamp=stamp, parent_frame_id="world", child_frame_id=child,
            translation=Vector3(x=p[0], y=p[1], z=p[2]), rotation=Quaternion(x=q[1], y=q[2], z=q[3], w=q[0]))
            for child, p, q in poses])
        assert decode(transforms.frame_transforms(g, ns)) == decode(typed.encode())


def test_bench_recorder_rebuilds_the_samples_a_recording_was_made_of(run, tmp_path):
    """The recorder benchmark's input: the samples rebuilt from a file record the same file again."""
    samples = published_samples(run.path)
    assert Counter(topic.message for topic, _ in samples)["MavlinkFrames"] == -(-TICKS // topics.BATCH_TICKS)
    cpu, written, _ = time_recorder(samples, None, tmp_path / "again.mcap")
    assert set(cpu) >= {"GroundTruthBatch", "MavlinkFrames", "ControlOutputBatch", "Event", "close"}

    def contents(path: Path) -> dict[str, list[tuple[int, bytes]]]:
        by_topic: dict[str, list[tuple[int, bytes]]] = {}
        for m in read_messages(path):
            by_topic.setdefault(m.topic, []).append((m.log_time_ns, m.data))
        return {topic: sorted(items) for topic, items in by_topic.items()}

    original = contents(run.path)
    del original["/setpoints"]  # logged by the ground station itself, not a stream
    assert contents(tmp_path / "again.mcap") == original
    assert written == sum(len(items) for items in original.values())


def test_mission_and_run_metadata(run):
    with run.path.open("rb") as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert records["mission"] == {"text": MISSION_TEXT, "path": "missions/test.toml",
                                  "sha256": hashlib.sha256(MISSION_TEXT.encode()).hexdigest()}
    assert records["run"] == {"run_id": "test-1"}


def chunk_ends(data: bytes) -> list[tuple[int, int, int]]:
    """(end offset, uncompressed size, messages) of every chunk record of an MCAP file."""
    stream = io.BytesIO(data)
    out = []
    for record in StreamReader(stream, emit_chunks=True).records:
        if isinstance(record, Chunk):
            n = sum(isinstance(r, Message) for r in breakup_chunk(record))
            out.append((stream.tell(), record.uncompressed_size, n))
    return out


def test_chunks_are_small_and_a_cut_file_keeps_its_complete_chunks(run, tmp_path):
    data = run.path.read_bytes()
    chunks = chunk_ends(data)
    assert len(chunks) > 10 and max(size for _, size, _ in chunks) <= CHUNK_SIZE
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(0.6 * len(data))])
    stream = read_messages(cut)
    got = list(stream)
    assert stream.truncated
    assert len(got) == sum(n for end, _, n in chunks if end <= int(0.6 * len(data))) > 0
    assert got == list(read_messages(run.path))[:len(got)]


def test_writer_errors_are_raised_by_close(tmp_path):
    endpoint = free_endpoint()
    listener = open_session(listen=[endpoint])
    talker = open_session(connect=[endpoint])
    recorder = Recorder(tmp_path / "bad.mcap", listener)
    try:
        pub = reliable_publisher(talker, topics.STATUS)
        wait_for(lambda: pub.matching_status.matching, "the recorder's subscription")
        pub.put(b"\xff\xff\xff")  # not an OnboardStatus
        pub.put(messages.encode("OnboardStatus", t=2.0))
        wait_for(lambda: recorder.counts().get("/onboard/status") == 1, "the good message")
        with pytest.raises(DecodeError, match="OnboardStatus"):
            recorder.close()
        assert recorder.close() == {"/onboard/status": 1}  # closed once: later calls only report
    finally:
        recorder.close()
        talker.close()
        listener.close()
    assert [m.log_time_ns for m in read_messages(tmp_path / "bad.mcap")] == [2_000_000_000]


def _recorder_with_slow_events(path: Path, delays: list[float]) -> tuple[Recorder, object]:
    """A Recorder on a private session whose event writes take delays[i] s each (a starved writer, for real)."""
    session = open_session(listen=[free_endpoint()])
    recorder = Recorder(path, session)
    write = recorder._file.write_event
    pending = iter(delays)

    def slow(*args) -> None:
        recorder.policies.append(os.sched_getscheduler(0))  # the writer thread's scheduling class
        time.sleep(next(pending, 0.0))
        write(*args)

    recorder.policies = []
    recorder._file.write_event = slow
    for i in range(len(delays)):
        recorder.log_event(0.1 * i, "info", "test", f"event {i}")
    return recorder, session


def test_close_waits_for_a_slow_writer_while_it_makes_progress(tmp_path):
    """Writing the queue takes 1.6 s, more than the 0.5 s stall allowance, but never stalls: everything is kept,
    and the writer leaves the idle scheduling class it flew in (a busy machine would starve it)."""
    recorder, session = _recorder_with_slow_events(tmp_path / "slow.mcap", [0.04] * 40)
    try:
        counts = recorder.close(stall_s=0.5)
    finally:
        session.close()
    assert counts["/ground_station/events"] == 40
    assert recorder.policies[-1] == os.SCHED_OTHER
    assert len([m for m in read_messages(tmp_path / "slow.mcap") if m.topic == "/ground_station/events"]) == 40


def test_close_gives_up_on_a_stalled_writer_with_a_clear_error_and_a_finished_file(tmp_path):
    """One write stalls 1.5 s (> stall_s 0.5 s): close stops waiting, drops what is left and says so as a
    RuntimeFailure (one paragraph, exit code 5), and the MCAP is finished with what was written before."""
    from cable_lift_common.errors import EXIT_RUNTIME, RuntimeFailure

    recorder, session = _recorder_with_slow_events(tmp_path / "stalled.mcap", [0.0, 0.0, 1.5] + [0.0] * 7)
    try:
        with pytest.raises(RuntimeFailure, match="wrote nothing for 0.5 s, so the last 7 queued messages were "
                                                 "dropped") as refused:
            recorder.close(stall_s=0.5)
    finally:
        session.close()
    assert refused.value.exit_code == EXIT_RUNTIME
    stream = read_messages(tmp_path / "stalled.mcap")
    assert [m.topic for m in stream].count("/ground_station/events") == 3 and not stream.truncated


def random_value(kind: str, rng: random.Random) -> float | int:
    """A random value of a MAVLink scalar type (floats exact in float32)."""
    if kind in ("float", "double"):
        return struct.unpack("<f", struct.pack("<f", rng.uniform(-1e3, 1e3)))[0]
    bits = int(kind.removeprefix("u").removeprefix("int").removesuffix("_t"))
    return rng.randint(0, 2**bits - 1) if kind.startswith("u") else rng.randint(-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)


def random_fields(cls, rng: random.Random, zeros: bool) -> list:
    """Constructor arguments of a pymavlink message class: random values of each field's type, or all zeros."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    args = []
    for name, kind in zip(cls.fieldnames, cls.fieldtypes):
        n = lengths[name]
        if kind == "char":
            args.append(b"" if zeros else bytes(rng.choice(b"abcXYZ09 _") for _ in range(rng.randint(1, n))))
        else:
            draw = (lambda: 0) if zeros else (lambda kind=kind: random_value(kind, rng))
            args.append([draw() for _ in range(n)] if n else draw())
    return args


def test_batch_encoder_gives_the_generated_classes_message_for_every_frame():
    """Every message of the dialect, random and all-zero, plain and signed, shuffled into one batch with frames
    that do not decode: each encodes to what pymavlink's decoding through the generated class gives."""
    rng = random.Random(7)
    signer = mav.mavlink2.MAVLink(None, srcSystem=7, srcComponent=9)
    signer.signing.secret_key, signer.signing.sign_outgoing, signer.signing.timestamp = bytes(range(32)), True, 1
    plain = mav.mavlink2.MAVLink(None, srcSystem=42, srcComponent=1)
    batch = [pack(encoder, cls(*random_fields(cls, rng, zeros)))
             for cls in mav.mavlink2.mavlink_map.values() for zeros in (False, True) for encoder in (plain, signer)]
    good = batch[-1]
    bad_crc = good[:-14] + bytes([good[-14] ^ 1]) + good[-13:]
    unknown_id = b"\xfd\x01\x00\x00\x00\x01\x01\xff\xff\x00\x00" + b"\x00\x00"
    batch += [bad_crc, unknown_id, GARBAGE_FRAME, b"\x01\x02", good[:-1]]
    rng.shuffle(batch)
    envelopes = [dict(t=rng.uniform(0.0, 1e3), tick=rng.randrange(2**40), link=rng.choice(["gcs", "offboard"]),
                      to_vehicle=rng.random() < 0.5, vehicle_system_id=rng.randrange(256)) for _ in batch]
    columns = {key: [e[key] for e in envelopes] for key in envelopes[0]}
    encoded = frames_to_protobuf(batch, **columns)
    assert len(encoded) == len(batch)
    for frame, envelope, (msg_type, pb) in zip(batch, envelopes, encoded):
        reference = mav.decode_frame(frame)
        expected = reference.get_type() if reference is not None and reference.get_msgId() in mav.mavlink2.mavlink_map \
            else UNKNOWN
        assert msg_type == expected
        cls = message_class(msg_type)
        assert cls.FromString(pb) == cls.FromString(to_protobuf(reference, frame, **envelope)), msg_type
    assert sum(msg_type == UNKNOWN for msg_type, _ in encoded) == 5
