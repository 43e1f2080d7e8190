"""The runtime's pieces on their own: vehicle mode rules, the mission sequence, the setpoint buffer, the codecs."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from cable_lift_common.frames import (
    attitude_target_to_mavlink,
    enu_from_odometry_rows,
    enu_to_ned,
    flu_to_frd,
    rot_enu_flu_to_ned_frd,
    wire_rows,
)
from cable_lift_common.so3 import exp_so3, quat_wxyz_to_rot
from cable_lift_common.wire import mavlink as mav
from cable_lift_common.wire.messages import decode
from cable_lift_common.wire.setpoint_stream import decode_chunk, encode_chunk, encode_chunks, sample_reference
from onboard.sequence import MissionSequence, State, VehicleView
from onboard.setpoint_buffer import SetpointBuffer
from onboard.telemetry import VehicleLinkState
from sim_bridge.vehicle import REASON_NO_STREAM, REASON_NOT_ARMED, VehicleModes

OFFBOARD = (1.0, float(mav.MODE_OFFBOARD[0]), float(mav.MODE_OFFBOARD[1]))


def test_offboard_needs_arming_and_a_stream_and_falls_back_to_hold_when_it_stops():
    v = VehicleModes(0, 60.0, 26.0, offboard_timeout_s=0.5)
    assert v.command(0.0, mav.CMD_DO_SET_MODE, OFFBOARD).reason == REASON_NOT_ARMED
    assert v.command(0.0, mav.CMD_ARM_DISARM, (1.0,)).result == mav.RESULT_ACCEPTED
    assert v.command(0.0, mav.CMD_DO_SET_MODE, OFFBOARD).reason == REASON_NO_STREAM
    target = mav.AttitudeTarget(0, exp_so3([0.1, 0.0, 0.0]), 30.0, None)
    for k in range(3):  # two setpoints in a second are not "faster than 2 Hz"; a third is
        v.on_setpoint(0.1 * k, target)
        if k < 2:
            assert v.command(0.1 * k, mav.CMD_DO_SET_MODE, OFFBOARD).reason == REASON_NO_STREAM
    assert v.command(0.2, mav.CMD_DO_SET_MODE, OFFBOARD).result == mav.RESULT_ACCEPTED
    rotation, thrust, _ = v.output()
    assert thrust == 30.0 and np.allclose(rotation, target.rotation)
    assert v.check_offboard_loss(0.7) is None  # 0.5 s after the last setpoint: still in time
    assert "offboard lost" in v.check_offboard_loss(0.71)
    rotation, thrust, _ = v.output()
    assert v.mode == mav.MODE_HOLD and thrust == 26.0 and np.allclose(rotation, np.eye(3))
    v.command(1.0, mav.CMD_ARM_DISARM, (0.0,))
    assert v.output()[1] == 0.0


def test_attitude_target_round_trip_and_type_mask():
    link = mav.UdpLink(200, 191, ("127.0.0.1", 0))
    try:
        r = exp_so3([0.3, -0.2, 1.1])
        name, fields = mav.attitude_target(1, 1230, *attitude_target_to_mavlink(r, 24.0, 60.0))
        decoded = mav.decode_fields(link.pack((name, fields)))
        assert decoded is not None and decoded[0] == "SET_ATTITUDE_TARGET"
        target = mav.attitude_target_to_enu(decoded[1], 60.0)
        assert target.t_ms == 1230 and target.body_rates is None
        assert np.allclose(target.rotation, r, atol=1e-6) and target.thrust_n == pytest.approx(24.0, rel=1e-6)
        # the wire quaternion is NED/FRD: it is R's NED/FRD form, not R's own
        assert np.allclose(quat_wxyz_to_rot(fields["q"]), rot_enu_flu_to_ned_frd(r))
        masked = dict(decoded[1], type_mask=mav.IGNORE_ATTITUDE | mav.IGNORE_THRUST)
        assert mav.attitude_target_to_enu(masked, 60.0).rotation is None
        assert mav.attitude_target_to_enu(masked, 60.0).thrust_n is None
    finally:
        link.close()


@pytest.fixture(scope="module")
def chunks():
    """The chunks of a 3 m rest-to-rest leg from quick_small's tracking start, and the reference itself."""
    from cable_lift_common.analytic_reference import AnalyticReference, Line
    from cable_lift_common.mission import load_mission

    mission = load_mission(REPO / "missions" / "quick_small.toml")
    ref = AnalyticReference([Line(mission.tracking_start, mission.tracking_start + [3.0, 0.0, 0.0])],
                            mission.system, 2.0, 1.0)
    return encode_chunks(sample_reference(ref, 100.0), 1.0, 100.0), ref


def test_setpoint_buffer_refuses_bad_chunks_and_ignores_duplicates(chunks):
    (ident, data), ref = chunks
    buf = SetpointBuffer(3)
    assert decode("ChunkAck", buf.add(b"garbage")).accepted is False
    corrupted = bytearray(data[1])
    corrupted[-20] ^= 0xFF
    assert "checksum" in decode("ChunkAck", buf.add(bytes(corrupted))).reason
    assert decode("ChunkAck", buf.add(data[1])).accepted  # out of order: held, not yet flyable
    assert not buf.covers(0.0)
    assert decode("ChunkAck", buf.add(data[0])).accepted
    assert decode("ChunkAck", buf.add(data[0])).chunks_received == 2  # a duplicate changes nothing
    assert buf.covers(1.5) and not buf.covers(2.5)
    sp = buf.sample(1.23)  # a sample time: the very sample
    assert np.array_equal(sp.position, decode_chunk(data[1]).samples.columns["position"][23])
    half = buf.sample(1.235)  # between samples: interpolated
    assert np.allclose(half.position, ref.sample(1.235).position, atol=1e-4)
    two = decode_chunk(data[2])  # another stream's chunk (its own valid checksum), while this one is buffered
    foreign = encode_chunk("0" * 16, two.index, two.chunks_total, two.duration, two.samples.columns)
    assert "wrong trajectory id" in decode("ChunkAck", buf.add(foreign)).reason


def test_sequence_runs_start_to_done_and_holds_on_abort(chunks):
    (_, data), ref = chunks
    from cable_lift_common.mission import load_mission

    mission = load_mission(REPO / "missions" / "quick_small.toml")
    buf = SetpointBuffer(3)
    for c in data:
        buf.add(c)
    seq = MissionSequence(mission.system, 100.0, 1.0, 0.5, 2.0, 1.0, lambda p: (None, "no room"))
    seq.start(buf.duration)
    view = VehicleView([True] * 3, [False] * 3, [False] * 3, "")
    states, tick = [], 0

    def step(v: VehicleView):
        nonlocal tick
        plan = seq.step(tick, buf.first(), buf.sample, buf.covers, v)
        states.append(seq.state)
        tick += 1
        return plan

    plan = step(view)
    assert seq.state == State.HOVER and plan.fresh_controller
    while seq.state == State.HOVER:
        plan = step(view)
    assert seq.state == State.ARMING and plan.arm_to == [0, 1, 2] and tick == 101
    for _ in range(seq.retry_ticks - 1):  # vehicle 2's arm is not acknowledged: only it is asked again
        assert step(VehicleView([True] * 3, [True, False, True], [False] * 3, "")).arm_to == []
    assert step(VehicleView([True] * 3, [True, False, True], [False] * 3, "")).arm_to == [1]
    plan = step(VehicleView([True] * 3, [True] * 3, [False] * 3, ""))
    assert seq.state == State.OFFBOARD and plan.offboard_to == [0, 1, 2]
    mode_tick = tick - 1
    plan = step(VehicleView([True] * 3, [True] * 3, [True] * 3, ""))
    assert seq.state == State.TRACK and not plan.fresh_controller
    assert seq.release_tick == mode_tick and plan.mission_time == pytest.approx(0.01)
    seq.pending = "abort"
    plan = step(view)
    assert seq.state == State.HOLD and np.allclose(plan.setpoint.velocity, 0.0, atol=1e-6)  # barely moving yet
    hold = plan.setpoint.position
    assert np.allclose(step(view).setpoint.position, hold)


def test_a_denied_command_fails_the_sequence(chunks):
    (_, data), _ = chunks
    from cable_lift_common.mission import load_mission

    mission = load_mission(REPO / "missions" / "quick_small.toml")
    buf = SetpointBuffer(3)
    buf.add(data[0])
    seq = MissionSequence(mission.system, 100.0, 1.0, 0.5, 2.0, 1.0, lambda p: (None, ""))
    seq.start(buf.duration)
    seq.step(0, buf.first(), buf.sample, buf.covers, VehicleView([True] * 3, [False] * 3, [False] * 3,
                                                                 "vehicle 2 denied command 400"))
    assert seq.state == State.FAILED and "vehicle 2" in seq.failure


def test_pack_fields_gives_pymavlink_s_own_bytes_for_every_message_we_send():
    ref = mav.mavlink2.MAVLink(None, srcSystem=7, srcComponent=1)
    fast = mav.mavlink2.MAVLink(None, srcSystem=7, srcComponent=1)
    q = np.array([0.9, 0.1, -0.2, 0.3]) / np.linalg.norm([0.9, 0.1, -0.2, 0.3])
    row = wire_rows(np.array([[1.5, -2.0, 3.25]]), np.array([[0.1, -0.2, 0.3]]), quat_wxyz_to_rot(q)[None],
                    np.array([[0.01, 0.0, -0.03]]))[0].tolist()
    sent = [mav.odometry(123456789, row, mav.ESTIMATOR_MOCAP), mav.attitude_quaternion(4321, row),
            mav.local_position_ned(4321, row), mav.heartbeat(vehicle=True, armed=True, mode=mav.MODE_OFFBOARD),
            mav.heartbeat(vehicle=False), mav.sys_status(), mav.arm_command(2, True), mav.set_mode_command(3),
            mav.command_ack(mav.CMD_DO_SET_MODE, mav.RESULT_DENIED, 200, 191, 2),
            mav.attitude_target(1, 1000, *attitude_target_to_mavlink(exp_so3([0.2, -0.1, 0.4]), 20.0, 60.0))]
    for seq, (name, fields) in enumerate(sent):
        ref.seq = fast.seq = seq * 37 % 256
        expected = getattr(ref, f"{name.lower()}_encode")(**fields).pack(ref)
        assert mav.pack_fields(fast, name, fields) == expected, name


def test_telemetry_rows_follow_the_reference_maps_and_odometry_inverts_them():
    """wire_rows against frames' matrix definitions; ODOMETRY packed, decoded and converted back (float32)."""
    rng = np.random.default_rng(5)
    m = 4
    p, v, w = rng.normal(scale=5.0, size=(m, 3)), rng.normal(size=(m, 3)), rng.normal(size=(m, 3))
    r = np.array([exp_so3(rng.normal(size=3)) for _ in range(m)])
    rows = wire_rows(p, v, r, w)
    link = mav.UdpLink(1, 1, ("127.0.0.1", 0))
    try:
        odometry_rows = []
        for i in range(m):
            r_ned = rot_enu_flu_to_ned_frd(r[i])
            np.testing.assert_allclose(rows[i, 0:3], enu_to_ned(p[i]), atol=1e-15)
            np.testing.assert_allclose(rows[i, 3:6], enu_to_ned(v[i]), atol=1e-15)
            np.testing.assert_allclose(rows[i, 6:9], r_ned.T @ enu_to_ned(v[i]), atol=1e-14)  # body FRD velocity
            np.testing.assert_allclose(quat_wxyz_to_rot(rows[i, 9:13]), r_ned, atol=1e-14)
            assert rows[i, 9] >= 0.0
            np.testing.assert_allclose(rows[i, 13:16], flu_to_frd(w[i]), atol=1e-15)
            decoded = mav.decode_fields(link.pack(mav.odometry(77 + i, rows[i].tolist(), mav.ESTIMATOR_MOCAP)))
            t_us, row = mav.odometry_row(decoded[1])
            assert t_us == 77 + i
            odometry_rows.append(row)
    finally:
        link.close()
    p2, r2, v2, w2 = enu_from_odometry_rows(np.array(odometry_rows))
    for got, want in ((p2, p), (r2, r), (v2, v), (w2, w)):
        np.testing.assert_allclose(got, want, atol=2e-6 * max(1.0, np.abs(want).max()))


def test_a_vehicle_link_is_up_while_frames_flow_even_before_its_first_heartbeat():
    """A real-time bridge may send its 1 Hz HEARTBEAT before the onboard listens: telemetry alone keeps the link up
    (a run once failed with "lost the MAVLink link" 0.2 s after start because of that)."""
    veh = VehicleLinkState(1, last_frame_wall=10.0)
    assert not veh.heard
    assert veh.link_ok(10.9, 1.0)
    assert not veh.link_ok(11.1, 1.0)


def test_a_vehicle_link_not_up_yet_is_a_slow_start_and_one_that_was_up_is_lost():
    """The ground station ends the run for a link that was up and went quiet past LINK_LOST_S, but waits up to
    STARTUP_TIMEOUT_S for a link never up (a loaded machine made a fly fail 1.2 s in, before the first packet)."""
    from ground_station.runtime.sitl import LINK_LOST_S, STARTUP_TIMEOUT_S, LinkWatch

    watch = LinkWatch(started=0.0, link_timeout_s=1.0)
    assert watch.verdict([False, True, False], 5.0) is None  # vehicles 1 and 3 still starting: no verdict
    assert watch.verdict([True, True, False], 6.0) is None
    assert watch.verdict([False, True, False], 6.1) is None  # vehicle 1 down for 0 s of its LINK_LOST_S
    lost = watch.verdict([False, True, False], 6.1 + LINK_LOST_S + 0.01)
    assert lost and lost.startswith("lost the MAVLink link of vehicle 1") and "1.2 s" in lost
    late = LinkWatch(started=0.0, link_timeout_s=1.0)
    assert late.verdict([True, True, False], STARTUP_TIMEOUT_S - 1.0) is None
    never = late.verdict([True, True, False], STARTUP_TIMEOUT_S + 1.0)
    assert never and never.startswith("vehicle 3 (system id 3) sent no MAVLink packet")
    assert LinkWatch(0.0, 1.0).verdict([True, False, True], 1.0) is None  # never up, within the start-up time


@pytest.mark.parametrize("code", [0, 3])
def test_exit_without_teardown_keeps_the_code_and_every_buffered_line(code: int) -> None:
    """The processes end with os._exit: the exit code, the atexit handlers (multiprocessing's ends a pool's workers)
    and what stdout and stderr still buffered (both pipes, so block-buffered) must come out."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # buffered, as a process usually is
    script = ("import atexit, sys; from cable_lift_common.process_signals import exit_without_teardown; "
              "atexit.register(lambda: print(' and the atexit handler', end='')); "
              "print('last line', end=''); sys.stderr.write('last error'); exit_without_teardown(%d)" % code)
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=60)
    assert (proc.returncode, proc.stdout, proc.stderr) == (code, "last line and the atexit handler", "last error")


def test_each_unanswered_chunk_try_waits_out_its_timeout(chunks, monkeypatch):
    """A zenoh get that no queryable serves returns at once (a frozen onboard's queryable goes with its lease).
    Each try still lasts ACK_TIMEOUT_S, so the tries span MAX_TRIES x ACK_TIMEOUT_S and the checks between them
    see a frozen onboard before the upload gives up (they once burnt out in milliseconds, first under load)."""
    import time

    import ground_station.runtime.uploader as uploader_module
    from cable_lift_common.errors import RuntimeFailure
    from cable_lift_common.wire.zenoh_session import open_session
    from sitl_helpers import free_port_base

    monkeypatch.setattr(uploader_module, "MAX_TRIES", 4)
    monkeypatch.setattr(uploader_module, "ACK_TIMEOUT_S", 0.1)
    session = open_session(listen=[f"tcp/127.0.0.1:{free_port_base()}"])  # nobody answers on it
    checks: list[float] = []
    try:
        up = uploader_module.SetpointUploader(session, chunks[1], 100.0, 1.0,
                                              between_tries=lambda: checks.append(time.monotonic()))
        t0 = time.monotonic()
        with pytest.raises(RuntimeFailure, match="not acknowledged after 4 tries"):
            up.upload_until(0.5)
        spent = time.monotonic() - t0
    finally:
        session.close()
    assert len(checks) == 3 and spent >= 4 * 0.1 - 0.01
