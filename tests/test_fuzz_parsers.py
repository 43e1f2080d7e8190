"""Every input parser is fuzzed (issue 13): zero crashes; bad input counted and dropped, absurd values never flown.

Targets: the MAVLink receive path (cable_lift_common/wire/mavlink.py and mavlink_signing.py) on random bytes,
truncated, extended and bit-flipped frames of the module's own packers; valid frames with absurd values
(NaN/inf/zero quaternions, thrust outside [0, 1], huge body rates, far-future stamps, unknown modes and
commands) through what the sim bridge (attitude_target_to_enu, VehicleModes, the Plant) and the onboard
(TickAssembler, estimate_from, VehicleLinkState) do with them; the setpoint-chunk decoder and SetpointBuffer;
and the mission loader (TOML documents mutated from missions/quick_small.toml, random text, `ground-station
check`). Deterministic: every test is derandomized, so CI runs the same inputs each time. The default suite
runs a third of the inputs each test names; `make fuzz` runs them all.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import MISSIONS, REPO
from dynamics_helpers import tumbling_state
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from cable_lift_common.errors import UserError
from cable_lift_common.mission import MissionError, MissionSpec, load_mission, mission_from_text
from cable_lift_common.wire import mavlink as mav
from cable_lift_common.wire.mavlink_signing import BAD_SIGNATURE, REPLAYED, UNSIGNED, Verifier
from cable_lift_common.wire.messages import decode, encode
from cable_lift_common.wire.setpoint_stream import (
    COLUMNS,
    Chunk,
    ChunkError,
    SetpointSamples,
    checksum,
    decode_chunk,
    encode_chunks,
)
from onboard.setpoint_buffer import SetpointBuffer
from onboard.setpoint_limits import SetpointLimits
from onboard.telemetry import MAX_STAMP_US, TickAssembler, VehicleLinkState, estimate_from
from sim_bridge.plant import Plant
from sim_bridge.vehicle import VehicleModes

FUZZ = settings(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
KEY = bytes(range(32))
N = 3  # vehicles
MAX_THRUST = 60.0
PERIOD_US = 10_000  # a controller period at 100 Hz


# The default suite generates a third of each fuzzer's inputs, to stay within its time (issue 15); `make fuzz`
# (FUZZ_FULL=1) generates them all.
DEPTH = 1 if os.environ.get("FUZZ_FULL") else 3


def fuzz(examples: int) -> settings:
    """The file's settings with this many generated inputs (a third of them in the default suite)."""
    return settings(FUZZ, max_examples=max(1, examples // DEPTH))


# ------------------------------------------------------------------ 1. MAVLink frames as bytes
ROW = [1.0, 2.0, -3.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 1.0, 0.0, 0.0, 0.0, 0.01, 0.02, 0.03]  # frames.wire_rows


def _outgoing() -> list[mav.Outgoing]:
    """One of every message the stack sends."""
    return [mav.heartbeat(vehicle=True, armed=True, mode=mav.MODE_OFFBOARD), mav.heartbeat(vehicle=False),
            mav.sys_status(), mav.attitude_quaternion(1234, ROW), mav.local_position_ned(1234, ROW),
            mav.odometry(1_234_000, ROW, mav.ESTIMATOR_MOCAP), mav.attitude_target(1, 1234, ROW[9:13], 0.5),
            mav.arm_command(1, True), mav.set_mode_command(1), mav.command_ack(mav.CMD_ARM_DISARM,
                                                                                mav.RESULT_ACCEPTED, 200, 191),
            mav.statustext(mav.SEVERITY_WARNING, "vehicle 1: offboard lost, failsafe HOLD")]


def _packed(key: bytes | None) -> list[bytes]:
    """Those messages as a link end packs them (signed with `key`, or not)."""
    link = mav.UdpLink(1, 1, ("127.0.0.1", 0), key=key)
    try:
        return [link.pack(msg) for msg in _outgoing()]
    finally:
        link.close()


UNSIGNED_FRAMES = _packed(None)
SIGNED_FRAMES = _packed(KEY)  # stamped at import: only age-independent properties are checked on them
FRAMES = UNSIGNED_FRAMES + SIGNED_FRAMES


@st.composite
def flipped(draw: st.DrawFn, frames: list[bytes] = FRAMES, flips: int = 3) -> tuple[bytes, bytes]:
    """(a valid frame, the same with 1..flips bits flipped)."""
    frame = draw(st.sampled_from(frames))
    data = bytearray(frame)
    for bit in draw(st.lists(st.integers(0, 8 * len(frame) - 1), min_size=1, max_size=flips, unique=True)):
        data[bit // 8] ^= 1 << (bit % 8)
    return frame, bytes(data)


def truncations(frames: list[bytes]) -> st.SearchStrategy[bytes]:
    """Strict prefixes of these frames."""
    return st.sampled_from(frames).flatmap(lambda f: st.integers(0, len(f) - 1).map(lambda n: f[:n]))


truncated = truncations(FRAMES)
extended = st.tuples(st.sampled_from(FRAMES), st.binary(min_size=1, max_size=40)).map(lambda p: p[0] + p[1])
datagrams = st.lists(st.one_of(st.sampled_from(FRAMES), truncated, extended, flipped().map(lambda p: p[1]),
                               st.binary(max_size=300), st.just(b"\xfd")), min_size=1, max_size=6).map(b"".join)
any_bytes = st.one_of(st.binary(max_size=400), truncated, extended, flipped().map(lambda p: p[1]), datagrams)


def _same(a: Any, b: Any) -> bool:
    """Equal field values, NaN equal to NaN (decode_fields against pymavlink)."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


@fuzz(3000)
@given(any_bytes)
def test_the_receive_path_takes_any_bytes(data):
    pieces = mav.split_frames(data)
    assert b"".join(pieces) == data and all(pieces)
    counters = mav.LinkCounters()
    signed, plain = Verifier(KEY), mav.UdpLink(200, 191, ("127.0.0.1", 0))
    try:
        for piece in pieces:
            counters.count_received(piece)
            for value in (mav.frame_message_id(piece), mav.frame_sequence(piece)):
                assert value is None or value >= 0
            assert mav.frame_sender(piece) is None or len(mav.frame_sender(piece)) == 2
            assert signed.refusal(piece) in (None, UNSIGNED, BAD_SIGNATURE, REPLAYED)
            assert plain.refusal(piece) is None  # a link without a key checks no signature
            decoded = plain.decode(piece)
            reference = mav.decode_frame(piece)
            if decoded is None:
                continue
            name, fields = decoded
            assert reference is not None and reference.get_type() == name  # pymavlink's parser agrees
            assert all(_same(fields[k], getattr(reference, k)) for k in fields if k != "text")
            if name == "ODOMETRY":
                mav.odometry_row(fields)
            elif name == "SET_ATTITUDE_TARGET":
                mav.attitude_target_to_enu(fields, MAX_THRUST)
            elif name == "HEARTBEAT":
                assert isinstance(mav.mode_name(fields["custom_mode"]), str)
        assert counters.received == len(pieces) and 0 <= counters.lost <= 255 * len(pieces)
        malformed = sum(mav.decode_fields(p) is None for p in pieces)
        assert plain.counters.refused.get(mav.MALFORMED, 0) == malformed
    finally:
        plain.close()


@fuzz(800)
@given(flipped(UNSIGNED_FRAMES, flips=1))
def test_a_single_bit_flip_never_decodes(pair):
    _, data = pair
    assert mav.decode_fields(data) is None  # X.25 catches every single-bit error; a flipped length breaks framing


@fuzz(600)
@given(st.one_of(flipped(SIGNED_FRAMES).map(lambda p: p[1]), truncations(SIGNED_FRAMES)))
def test_a_damaged_signed_frame_is_always_refused(data):
    link = mav.UdpLink(1, 1, ("127.0.0.1", 0), key=KEY)
    try:
        assert link.refusal(data) in (UNSIGNED, BAD_SIGNATURE)
        assert sum(link.counters.refused.values()) == 1
    finally:
        link.close()


def test_a_bad_crc_decodes_to_none_and_a_fresh_signed_frame_is_taken_once():
    for frame in UNSIGNED_FRAMES:
        assert mav.decode_fields(frame) is not None
        bad = frame[:-2] + bytes(((frame[-2] + 1) % 256, frame[-1]))
        assert mav.decode_fields(bad) is None and mav.decode_frame(bad) is None
    link = mav.UdpLink(1, 1, ("127.0.0.1", 0), key=KEY)
    try:
        for frame in _packed(KEY):
            assert link.refusal(frame) is None and link.refusal(frame) == REPLAYED
    finally:
        link.close()


# ------------------------------------------------------------------ 2. valid frames, absurd values
f32 = st.floats(width=32)  # every float32 the wire carries: NaN, inf, subnormals, 3.4e38
absurd = st.one_of(f32, st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e3, -1e3, 3.4e38, math.nan, math.inf, -math.inf]))
uint32 = st.integers(0, 2**32 - 1)
_SENDER = mav.mavlink2.MAVLink(None, srcSystem=200, srcComponent=191)


def _decoded(name: str, fields: dict[str, Any]) -> dict[str, Any]:
    """The fields a receiver decodes from the frame our packer makes of `fields` (float32 on the wire)."""
    frame = mav.pack_fields(_SENDER, name, fields)
    got = mav.decode_fields(frame)
    assert got is not None and got[0] == name
    return got[1]


@st.composite
def attitude_targets(draw: st.DrawFn) -> dict[str, Any]:
    """SET_ATTITUDE_TARGET fields as the bridge decodes them, anything in every field."""
    return _decoded("SET_ATTITUDE_TARGET", dict(
        time_boot_ms=draw(uint32), target_system=1, target_component=1, type_mask=draw(st.integers(0, 255)),
        q=draw(st.lists(absurd, min_size=4, max_size=4)), body_roll_rate=draw(absurd), body_pitch_rate=draw(absurd),
        body_yaw_rate=draw(absurd), thrust=draw(absurd)))


@fuzz(1500)
@given(attitude_targets())
def test_an_absurd_attitude_target_is_clamped_or_ignored(f):
    target = mav.attitude_target_to_enu(f, MAX_THRUST)
    if target.rotation is not None:
        assert np.allclose(target.rotation.T @ target.rotation, np.eye(3), atol=1e-6)
    if target.thrust_n is not None:
        assert 0.0 <= target.thrust_n <= MAX_THRUST
    if target.body_rates is not None:
        assert np.all(np.abs(target.body_rates) <= np.array(mav.MAX_BODY_RATES) + 1e-12)
    veh = VehicleModes(0, MAX_THRUST, 26.0, 0.5)
    veh.armed, veh.mode = True, mav.MODE_OFFBOARD
    veh.on_setpoint(0.0, target)
    rotation, thrust, rates = veh.output()
    assert np.all(np.isfinite(rotation)) and math.isfinite(thrust) and (rates is None or np.all(np.isfinite(rates)))


@pytest.fixture(scope="module")
def quick():
    return load_mission(MISSIONS / "quick_small.toml")


@fuzz(40)
@given(st.lists(attitude_targets(), min_size=N, max_size=N))
def test_absurd_attitude_targets_never_put_nan_into_the_simulation(quick, targets):
    plant = Plant(quick, tumbling_state(N, seed=1, speed=0.0))
    vehicles = [VehicleModes(k, MAX_THRUST, 26.0, 0.5) for k in range(N)]
    for veh, f in zip(vehicles, targets):
        veh.armed, veh.mode = True, mav.MODE_OFFBOARD
        veh.on_setpoint(0.0, mav.attitude_target_to_enu(f, MAX_THRUST))
    outs = [veh.output() for veh in vehicles]
    rates = np.array([o[2] if o[2] is not None else np.zeros(3) for o in outs])
    plant.set_targets(np.array([o[0] for o in outs]), np.array([o[1] for o in outs]), rates)
    for _ in range(50):  # held for half a second: 1000 rad/s of feed-forward reached NaN within it
        plant.advance()
    assert np.all(np.isfinite(plant.state.y))


command_params = st.lists(absurd, min_size=7, max_size=7)


@fuzz(1000)
@given(st.one_of(st.sampled_from([mav.CMD_ARM_DISARM, mav.CMD_DO_SET_MODE]), st.integers(0, 65535)), command_params,
       st.booleans())
def test_an_absurd_command_is_answered_and_never_crashes_the_vehicle(command, params, armed):
    f = _decoded("COMMAND_LONG", dict(target_system=1, target_component=1, command=command, confirmation=0,
                                      **{f"param{i + 1}": p for i, p in enumerate(params)}))
    veh = VehicleModes(0, MAX_THRUST, 26.0, 0.5)
    veh.armed = armed
    res = veh.command(1.0, f["command"], tuple(f[f"param{i}"] for i in range(1, 8)))
    assert res.result in (mav.RESULT_ACCEPTED, mav.RESULT_DENIED, mav.RESULT_UNSUPPORTED) and res.text
    p1 = f["param1"]
    if command == mav.CMD_ARM_DISARM and not -0.5 < p1 < 1.5:
        assert veh.armed == armed and res.result == mav.RESULT_DENIED  # a garbled param never disarms
    if command == mav.CMD_DO_SET_MODE and not all(map(math.isfinite, (f["param2"], f["param3"]))):
        assert veh.mode == mav.MODE_HOLD and res.result == mav.RESULT_DENIED
    mav.command_ack(f["command"], res.result, 200, 191, res.reason)  # the ack packs


stamps = st.one_of(st.integers(0, 2**64 - 1), st.sampled_from([MAX_STAMP_US, MAX_STAMP_US + 1, 2**63, 2**64 - 1]),
                   st.integers(0, 5).map(lambda k: k * PERIOD_US), st.integers(0, 10**8))


@st.composite
def odometry_frames(draw: st.DrawFn) -> tuple[int, list[float]]:
    """(time_usec, ODOMETRY_ROW) as the onboard decodes them, anything in every field."""
    row = [draw(absurd) if draw(st.booleans()) else v for v in ROW]
    return mav.odometry_row(_decoded("ODOMETRY", mav.odometry(draw(stamps), row, mav.ESTIMATOR_AUTOPILOT)[1]))


def _good_row(t_us: int) -> list[float]:
    return mav.odometry_row(_decoded("ODOMETRY", mav.odometry(t_us, ROW, mav.ESTIMATOR_AUTOPILOT)[1]))[1]


HOVER_OFFSETS = np.array([[0.3, 0.0, 1.0], [-0.2, 0.2, 1.0], [-0.2, -0.2, 1.0]])


@fuzz(800)
@given(st.lists(st.tuples(st.integers(-1, N - 1), odometry_frames()), min_size=1, max_size=6))
def test_absurd_odometry_is_refused_and_never_stalls_or_poisons_the_estimate(rows):
    asm = TickAssembler(N, max_ahead_us=PERIOD_US)  # lockstep's bound (the onboard/runtime.py patch)
    for k in (*range(N), -1):  # tick 0 flown
        asm.add(k, 0, _good_row(0))
    assert len(asm.complete()) == 1
    bad = 0
    for source, (t_us, row) in rows:
        bad += not (math.isfinite(sum(row)) and math.hypot(*row[3:7]) > 0.5 and t_us <= asm.last_complete + PERIOD_US)
        asm.add(source, t_us, row)
        for tick in asm.complete():
            est = estimate_from(tick.parts, N, tick.held, HOVER_OFFSETS)
            assert all(np.all(np.isfinite(getattr(est, f.name))) for f in dataclasses.fields(est))
    assert sum(asm.refused.values()) == bad
    assert asm.last_complete <= MAX_STAMP_US  # the echo's time_boot_ms can carry it
    nxt = asm.last_complete + PERIOD_US
    for k in (*range(N), -1):
        asm.add(k, nxt, _good_row(nxt))
    assert [t.stamp_us for t in asm.complete()] == [nxt]  # the next real tick is flown: lockstep goes on


@fuzz(300)
@given(stamps)
def test_the_default_assembler_refuses_what_it_cannot_echo(t_us):
    asm = TickAssembler(N)
    asm.add(-1, t_us, _good_row(0))
    ticks = asm.complete()
    assert (ticks == []) == (t_us > MAX_STAMP_US) and sum(asm.refused.values()) == (t_us > MAX_STAMP_US)


@fuzz(800)
@given(uint32, st.integers(0, 255), st.integers(0, 65535), st.integers(0, 255))
def test_heartbeats_and_acks_with_unknown_values(custom_mode, base_mode, command, result):
    f = _decoded("HEARTBEAT", dict(type=2, autopilot=12, base_mode=base_mode, custom_mode=custom_mode,
                                   system_status=4, mavlink_version=3))
    name = mav.mode_name(f["custom_mode"])
    assert (name == "OFFBOARD") == (mav.px4_mode_of(custom_mode) == mav.MODE_OFFBOARD)
    veh = VehicleLinkState(1)
    veh.on_ack(_decoded("COMMAND_ACK", dict(command=command, result=result, progress=0, result_param2=0,
                                            target_system=200, target_component=191)))
    ours = command in (mav.CMD_ARM_DISARM, mav.CMD_DO_SET_MODE) and result != mav.mavlink2.MAV_RESULT_IN_PROGRESS
    assert veh.acks_ignored == (not ours)
    assert bool(veh.denied) == (ours and result != mav.RESULT_ACCEPTED)  # a stray denial fails nothing


# ------------------------------------------------------------------ 3. setpoint chunks
def _samples(count: int = 12, rate: float = 10.0) -> SetpointSamples:
    """A small still stream: `count` samples at `rate`, 3 cables."""
    t = np.arange(count) / rate
    cols = {"t": t, "rotation": np.tile(np.eye(3), (count, 1, 1)), "cable_forces": np.full((count, N, 3), 5.0)}
    for key in ("position", "velocity", "acceleration", "jerk", "snap", "angular_velocity", "angular_acceleration"):
        cols[key] = np.zeros((count, 3)) + (np.array([1.0, 2.0, 3.0]) if key == "position" else 0.0)
    return SetpointSamples(cols)


IDENT, CHUNKS = encode_chunks(_samples(), 0.4, 10.0)  # 3 chunks of 4 samples
DURATION = _samples().duration
WIDE_LIMITS = SetpointLimits(np.full(3, -100.0), np.full(3, 100.0), 100.0, 100.0, 0.0, 100.0)


@st.composite
def forged_chunks(draw: st.DrawFn) -> bytes:
    """Protobuf-valid SetpointChunks: any header, column lengths and values, checksum right or not; or one posing
    as the stream's (its id, sizes and a right checksum) with any times, duration and finite values."""
    posing = draw(st.booleans())
    if posing:
        ident, index, total, cables = IDENT, draw(st.integers(0, 3)), len(CHUNKS), N
        duration = draw(st.sampled_from([DURATION] * 3 + [DURATION + 1.0, 0.0, math.nan, math.inf]))
    else:
        ident = draw(st.sampled_from([IDENT, "", "0" * 16])) if draw(st.booleans()) else draw(st.text(max_size=20))
        index, total = draw(st.one_of(uint32, st.integers(0, 4))), draw(st.one_of(uint32, st.integers(0, 4)))
        cables, duration = draw(st.one_of(uint32, st.integers(0, 4))), draw(st.floats())
    n = draw(st.integers(1 if posing else 0, 5))
    values = st.floats(-10, 10) if posing else st.one_of(st.floats(-10, 10), st.floats())
    pool = draw(st.lists(values, min_size=1, max_size=8))  # cheap to draw, reused along the columns
    broken = None if posing else draw(st.sampled_from((None,) * 4 + COLUMNS))  # the column whose length is off
    cols = {}
    for key in COLUMNS:
        size = n * {"t": 1, "rotation": 9, "cable_forces": 3 * min(cables, 4)}.get(key, 3)
        size = max(0, size + draw(st.sampled_from([-1, 1]))) if key == broken else size
        cols[key] = [pool[(i * 7 + len(key)) % len(pool)] for i in range(size)]
    if posing or draw(st.booleans()):  # increasing times, so that the checks after the times' are reached too
        start = 0.4 * index + draw(st.sampled_from([0.0, 0.0, -0.2, 0.2, 1e300]))  # the stream's chunks: 0.4 s
        cols["t"] = [start + 0.1 * i for i in range(len(cols["t"]))]
    if posing:  # rotations (or a reflection): only the stream's checks or the reflection rule refuse it
        cols["rotation"] = np.tile(draw(st.sampled_from([np.eye(3), np.diag([1.0, 1.0, -1.0])])).ravel(), n).tolist()
    crc = checksum(ident, index, total, duration, {k: np.array(v, dtype=float) for k, v in cols.items()})
    crc = crc if posing or draw(st.integers(0, 3)) else draw(uint32)
    return encode("SetpointChunk", trajectory_id=ident, index=index, chunks_total=total, duration=duration,
                  cables=cables, checksum=crc, **cols)


chunk_bytes = st.one_of(st.binary(max_size=600), flipped(CHUNKS).map(lambda p: p[1]), forged_chunks(),
                        truncations(CHUNKS))


@fuzz(1500)
@given(chunk_bytes)
def test_a_chunk_decodes_or_raises_chunk_error_and_the_buffer_counts_each_refusal(data):
    try:
        chunk = decode_chunk(data)
    except ChunkError:
        chunk = None
    if chunk is not None:
        cols = chunk.samples.columns
        assert 0 <= chunk.index < chunk.chunks_total and chunk.samples.count > 0
        assert all(np.all(np.isfinite(v)) for v in cols.values()) and np.all(np.diff(cols["t"]) > 0)
        assert math.isfinite(chunk.duration) and chunk.duration >= cols["t"][-1]
    buf = SetpointBuffer(N)
    ack = decode("ChunkAck", buf.add(data))
    assert buf.refused == (not ack.accepted) and (ack.accepted or ack.reason)
    assert not ack.accepted or chunk is not None


@fuzz(800)
@given(flipped(CHUNKS, flips=1))
def test_a_flipped_chunk_is_refused_as_damaged_or_decodes_unchanged(pair):
    frame, data = pair
    try:
        chunk = decode_chunk(data)
    except ChunkError as exc:
        assert exc.damaged, exc  # sent again, never taken for another stream's or a bad plan
        return
    assert _same_chunk(chunk, decode_chunk(frame))


def _same_chunk(a: Chunk, b: Chunk) -> bool:
    """Two decoded chunks carry the same header and bit-identical columns."""
    return (a.trajectory_id, a.index, a.chunks_total, a.duration) == (b.trajectory_id, b.index, b.chunks_total,
                                                                      b.duration) and \
        all(np.array_equal(a.samples.columns[k], b.samples.columns[k]) for k in COLUMNS)


@fuzz(150)
@given(st.lists(st.one_of(st.sampled_from(CHUNKS), forged_chunks()), min_size=1, max_size=6))
def test_a_stream_mixed_with_forged_chunks_only_flies_increasing_finite_samples(uploads):
    buf = SetpointBuffer(N, WIDE_LIMITS)  # as the onboard's, which refuses a non-rotation
    for data in uploads + CHUNKS:
        if decode("ChunkAck", buf.add(data)).accepted:
            chunk = decode_chunk(data)
            assert (chunk.trajectory_id, chunk.chunks_total, chunk.duration) == (buf.trajectory_id, buf.chunks_total,
                                                                                 buf.duration)
    if buf.covered_until < 0:
        return
    t, r = buf._samples.columns["t"], buf._samples.columns["rotation"]
    assert np.all(np.diff(t) > 0) and np.all(np.linalg.det(r) > 0)
    for tau in np.linspace(-0.5, float(t[-1]) + 0.5, 23):
        sp = buf.sample(float(tau))
        assert all(np.all(np.isfinite(np.asarray(getattr(sp, f.name)))) for f in dataclasses.fields(sp))


# ------------------------------------------------------------------ 4. the mission loader
def _plain(x: Any) -> Any:
    """A spec's defaults as TOML values (None: left out)."""
    if dataclasses.is_dataclass(x):
        return {f.name: _plain(getattr(x, f.name)) for f in dataclasses.fields(x) if getattr(x, f.name) is not None}
    if isinstance(x, tuple):
        return [_plain(v) for v in x]
    return x


def _full_mission() -> dict[str, Any]:
    """quick_small.toml with every section written out (defaults), a small forest and one fault of each kind."""
    doc = _plain(MissionSpec(start=(3.0, 3.0, 5.0), goal=(17.0, 17.0, 5.0)))
    doc.update(tomllib.loads((MISSIONS / "quick_small.toml").read_text()))
    doc["obstacles"]["forest"] = {"count": 3, "seed": 1, "size_min": 1.0, "size_max": 2.0, "keep_out": 3.0}
    doc["tracking"] = {"start": [3.0, 3.0, 5.0]}
    doc["system"]["payload"].update(size=[0.91, 1.03, 0.77],
                                    attach_points=[[0, 0.38, 0.39], [-0.33, -0.19, 0.39], [0.33, -0.19, 0.39]])
    doc["faults"] = {"seed": 1, "link": [{"vehicle": 1, "direction": "telemetry", "start_s": 1.0, "end_s": 2.0,
                                          "drop": 0.1}],
                     "process": [{"process": "onboard", "action": "freeze", "at_s": 3.0, "for_s": 1.0}],
                     "chunk": [{"index": 2, "corruption": "non_finite"}]}
    return doc


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\U{ord(c):08x}" for c in v) + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"


def _toml_key(k: str) -> str:
    return k if k and all(c.isascii() and (c.isalnum() or c in "_-") for c in k) else _toml_value(k)


def dumps(doc: dict[str, Any], prefix: str = "") -> str:
    """A TOML document of `doc` (tables as [sections], lists of tables as [[arrays]])."""
    out, tables = [], []
    for k, v in doc.items():
        if isinstance(v, dict) or (isinstance(v, list) and v and all(isinstance(x, dict) for x in v)):
            tables.append((k, v))
        else:
            out.append(f"{_toml_key(k)} = {_toml_value(v)}")
    text = "\n".join(out) + "\n"
    for k, v in tables:
        name = prefix + _toml_key(k)
        for item in (v if isinstance(v, list) else [v]):
            text += f"\n{'[[' if isinstance(v, list) else '['}{name}{']]' if isinstance(v, list) else ']'}\n"
            text += dumps(item, name + ".")
    return text


FULL = _full_mission()


def _paths(node: Any, path: tuple = ()) -> list[tuple]:
    """Every key path of a document (into tables and arrays)."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else []
    for k, v in items:
        out.append(path + (k,))
        out.extend(_paths(v, path + (k,)))
    return out


PATHS = _paths(FULL)


def _leaf(doc: Any, path: tuple) -> Any:
    """The node of a document at a key path (the document itself for the empty path)."""
    for k in path:
        doc = doc[k]
    return doc


keys = st.one_of(st.sampled_from(["mass", "count", "lower", "box", "uav", "a"]), st.text(max_size=8))
scalars = st.one_of(st.text(max_size=12), st.integers(), st.integers(-2**63, 2**63 - 1), st.floats(), st.booleans(),
                    st.sampled_from([0, -1, 3, 10**9, 10**9 + 1, 0.0, -0.0, 1e-300, 1e9, 89.0, math.nan, math.inf,
                                     "telemetry", "freeze", "kill", "bit_flip"]))
toml_values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                            st.dictionaries(keys, inner, max_size=3)), max_leaves=10)
FOREST_COUNT_MAX = 50  # a forest of up to 10 000 cubes is valid and slow to place (issue 11): kept out


@st.composite
def mutated_missions(draw: st.DrawFn) -> str:
    """FULL with 1..3 keys replaced by random TOML values or deleted."""
    doc = copy.deepcopy(FULL)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        try:
            node = _leaf(doc, path[:-1])
            node[path[-1]]
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed it
        if draw(st.integers(0, 4)) == 0:
            del node[path[-1]]
        else:
            value = draw(toml_values)
            assume(not (path[-1] == "count" and isinstance(value, int) and FOREST_COUNT_MAX < value <= 10_000))
            node[path[-1]] = value
    return dumps(doc)


def _load_or_refuse(text: str) -> None:
    """The loader accepts, or refuses with a MissionError or UserError (one message, exit code 2)."""
    try:
        mission_from_text(text, "fuzzed.toml")
    except (MissionError, UserError) as exc:
        assert str(exc)


def test_the_full_document_is_a_valid_mission():
    tomllib.loads(dumps(FULL))
    assert mission_from_text(dumps(FULL), "full.toml").world.num_obstacles == 6 + 3


@fuzz(700)
@given(mutated_missions())
def test_a_mutated_mission_loads_or_is_refused_with_a_user_error(text):
    _load_or_refuse(text)


NUMERIC_PATHS = [p for p in PATHS if isinstance(_leaf(FULL, p), (int, float)) and not isinstance(_leaf(FULL, p), bool)]


@st.composite
def perturbed_missions(draw: st.DrawFn) -> str:
    """FULL with 1..3 numbers scaled (x0.1 .. x10, or an integer moved by one): odd but mostly valid missions."""
    doc = copy.deepcopy(FULL)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(NUMERIC_PATHS))
        node = _leaf(doc, path[:-1])
        value = node[path[-1]]
        if isinstance(value, int):
            node[path[-1]] = value + draw(st.sampled_from([-1, 1])) if value else draw(st.integers(0, 3))
        else:
            node[path[-1]] = value * draw(st.sampled_from([0.1, 0.5, 0.9, 1.1, 2.0, 10.0])) if value else \
                draw(st.sampled_from([0.1, 1.0]))
    return dumps(doc)


@fuzz(15)
@given(perturbed_missions())
def test_a_perturbed_mission_plans_or_says_why_not(text):
    """`check` then a short `plan` (Stage I with 300 iterations, shortcut, Stage II) of a mission with a few numbers
    scaled: exit 0, 2 (bad input) or 3 (no solution), never an exception (issue 11's property test)."""
    import tempfile

    from ground_station.cli import main

    try:
        mission_from_text(text, "fuzzed.toml")
    except (MissionError, UserError):
        return  # refused at load: the loader's own fuzz test covers it
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzzed.toml"
        path.write_text(text)
        assert main(["check", str(path)]) == 0
        assert main(["plan", str(path), "--budget", "300", "--out", str(Path(tmp) / "run")]) in (0, 2, 3)


@fuzz(400)
@given(st.one_of(st.text(max_size=300), st.text(alphabet="[]{}=.,\"'#\n abc123", max_size=300),
                 st.integers(1, 2000).map(lambda d: "start = " + "[" * d + "]" * d)))
def test_random_text_is_refused_with_a_user_error(text):
    _load_or_refuse(text)


CONSOLE_SCRIPT = Path(sys.executable).with_name("ground-station")
HOSTILE = {
    "deep.toml": "start = " + "[" * 5000 + "]" * 5000 + "\n",
    "absurd.toml": "start = [nan, inf, 1e999]\ngoal = [0, 0, 0]\n[workspace]\nupper = [1e400, 18446744073709551616]\n",
}


def test_ground_station_check_refuses_hostile_files_without_a_traceback(tmp_path):
    assert CONSOLE_SCRIPT.exists(), "the project must be installed (make test does it)"
    for name, content in HOSTILE.items():
        path = tmp_path / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        proc = subprocess.run([str(CONSOLE_SCRIPT), "check", str(path)], cwd=REPO, capture_output=True, text=True)
        assert proc.returncode == 2, (name, proc.stderr)
        assert "Traceback" not in proc.stderr and str(path) in proc.stderr, (name, proc.stderr)
