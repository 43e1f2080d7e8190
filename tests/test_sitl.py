"""The SITL: ground station, onboard and sim bridge as three processes over zenoh and MAVLink, in lockstep.

Every test uses its own port base (private UDP ports and zenoh endpoint), bounds every wait and
checks that no process of its run is left behind.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from conftest import MISSIONS, REPO, SHORT
from sitl_helpers import Gcs, free_port_base, kill_processes_with, processes_with, wait_for
from websockets import exceptions as ws_exceptions
from websockets.sync import client as ws_client

from cable_lift_common.flight.live_view import LIVE_EVERY
from cable_lift_common.flight.mcap_reader import decode_with_schema, read_messages
from cable_lift_common.flight.metrics import swing_angles_rad, tracking_metrics
from cable_lift_common.mission import load_mission
from cable_lift_common.trajectory_file import Trajectory
from cable_lift_common.wire import mavlink as mav
from cable_lift_common.wire.mavlink_schema import message_class
from cable_lift_common.wire.mavlink_signing import KEY_FILE, create_key_file, now_units
from cable_lift_common.wire.messages import decode
from cable_lift_common.wire.ports import PortMap
from cable_lift_common.wire.zenoh_security import create_pki
from closed_loop.runner import run_closed_loop

QUICK = SHORT  # the mission of the `trajectory` fixture (conftest.py)
LONG = MISSIONS / "quick_small.toml"  # the mission of `long_trajectory`, for the tests that need a long flight
#: wall-clock-dependent channels: buffer depth (upload timing), CPU and wall figures
WALL_CLOCK_TOPICS = {"/onboard/status", "/sim/stats", "/ground_station/events"}


@pytest.fixture(scope="module")
def quick_with_errors(tmp_path_factory) -> Path:
    """QUICK starting off its reference: the pre-flight ticks then see a tracking error, so the onboard
    must start its controller anew when tracking starts (no integral from the hover) to match the in-process
    loop."""
    path = tmp_path_factory.mktemp("mission") / "quick_small_errors.toml"
    errors = "[simulation]\ninitial_position_error = [0.04, -0.03, 0.02]\ninitial_cable_error_deg = 3.0\n"
    path.write_text(QUICK.read_text().replace("[simulation]\n", errors))  # into QUICK's own table
    return path


def fly(trajectory: Path, out: Path, base: int, *extra: str, timeout: float = 180,
        mission: Path = QUICK) -> subprocess.CompletedProcess:
    """`ground-station fly MISSION --trajectory T --no-plots` on private ports (QUICK unless told); test_fly
    draws the plots."""
    return subprocess.run([sys.executable, "-m", "ground_station.cli", "fly", str(mission), "--trajectory",
                           str(trajectory), "--out", str(out), "--port-base", str(base), "--no-plots", *extra],
                          cwd=REPO, capture_output=True, text=True, timeout=timeout)


@contextlib.contextmanager
def fly_in_background(trajectory: Path, out: Path, base: int, *extra: str, mission: Path = QUICK):
    """`ground-station fly` as a running process (its own session); killed with its group if the test fails."""
    gs = subprocess.Popen([sys.executable, "-m", "ground_station.cli", "fly", str(mission), "--trajectory",
                           str(trajectory), "--out", str(out), "--port-base", str(base), "--no-plots", *extra],
                          cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        yield gs
    finally:
        if gs.poll() is None:
            os.killpg(gs.pid, signal.SIGKILL)
            gs.wait()
            kill_processes_with(f"--port-base {base}")  # its children: each in a process group of its own


def messages_by_topic(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """(log time, data) per topic, in file order."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    for m in read_messages(path):
        out.setdefault(m.topic, []).append((m.log_time_ns, m.data))
    return out


def unsigned(topic: str, message: tuple[int, bytes]) -> tuple[int, bytes]:
    """A logged message without the MAVLink signature block of its raw frame (each run has its own key and the
    signatures carry wall-clock stamps; everything else is the same run to run)."""
    ns, data = message
    if not topic.startswith("/mavlink/"):
        return message
    frame = message_class(topic.rsplit("/", 1)[1]).FromString(data)
    if frame.frame_raw[2] & 1:
        frame.frame_raw = frame.frame_raw[:-13]
    return ns, frame.SerializeToString()


def done_time_ns(by_topic: dict[str, list[tuple[int, bytes]]]) -> int:
    """Log time of the first ControlOutput in state done: the end of the mission."""
    return min(ns for ns, data in by_topic["/onboard/control"] if decode("ControlOutput", data).state == "done")


def in_process(trajectory: Path, path: Path = QUICK) -> dict:
    """The in-process loop's tracking metrics for the same mission and trajectory."""
    mission = load_mission(path)
    return tracking_metrics(mission, run_closed_loop(mission, Trajectory.load(trajectory)))["tracking"]


def test_lockstep_flight_equals_in_process_is_deterministic_and_visible_to_a_gcs(trajectory, quick_with_errors,
                                                                                   tmp_path):
    base = free_port_base()
    gcs = Gcs(PortMap(base).gcs)
    try:
        first = fly(trajectory, tmp_path / "a", base, mission=quick_with_errors)
    finally:
        gcs.close()
    assert first.returncode == 0, first.stderr + first.stdout[-2000:]
    second = fly(trajectory, tmp_path / "b", free_port_base(), mission=quick_with_errors)
    assert second.returncode == 0, second.stderr

    report = json.loads((tmp_path / "a" / "fly.json").read_text())
    ref = in_process(trajectory, quick_with_errors)
    sitl = report["tracking"]
    assert abs(sitl["pos_rms_m"] - ref["pos_rms_m"]) < 1e-6  # float32 on the wire: about 1e-8 m apart
    assert (sitl["slack_events"], sitl["collision_free"]) == (ref["slack_events"], ref["collision_free"])
    ticks_flown = report["sim_time_s"] * load_mission(QUICK).spec.controller.rate_hz
    assert report["runtime"]["lockstep_resends"] * 100 < ticks_flown  # under 1 %: a resend comes only from a tick
    # answered later than lockstep_resend_s of wall time, which a loaded machine makes now and then
    assert report["files"]["plots"] == [] and not list((tmp_path / "a").glob("*.png"))  # --no-plots

    offboard = mav.px4_custom_mode(mav.MODE_OFFBOARD)
    for sysid in (1, 2, 3):  # the stock GCS saw every vehicle, armed in OFFBOARD during the flight
        beats = gcs.heartbeats.get(sysid, [])
        assert any(custom == offboard and base_mode & 128 for base_mode, custom in beats), (sysid, beats[:3])

    a, b = messages_by_topic(tmp_path / "a" / "flight.mcap"), messages_by_topic(tmp_path / "b" / "flight.mcap")
    for topic in ("/sim/truth", "/onboard/control", "/onboard/status", "/sim/events", "/onboard/events", "/tf",
                  "/events", "/setpoints", "/sim/stats", "/mavlink/vehicle1/offboard/tx/ODOMETRY",
                  "/mavlink/vehicle3/offboard/rx/SET_ATTITUDE_TARGET", "/mavlink/tracker/offboard/tx/ODOMETRY",
                  "/mavlink/vehicle2/gcs/tx/HEARTBEAT", "/mavlink/vehicle1/offboard/rx/COMMAND_LONG",
                  "/mavlink/vehicle1/offboard/tx/COMMAND_ACK"):
        assert a.get(topic), f"{topic} missing from the MCAP"
    end = done_time_ns(a)  # the mission's last tick; the hold after it lasts until the stop command
    ticks = len([m for m in a["/sim/truth"] if m[0] <= end])
    assert ticks == round(end * 1e-9 * load_mission(QUICK).spec.controller.rate_hz) + 1
    for topic in ("/onboard/control", "/tf", "/mavlink/vehicle1/offboard/tx/ODOMETRY",  # one per tick, no resend
                  "/mavlink/vehicle2/offboard/tx/ATTITUDE_QUATERNION", "/mavlink/tracker/offboard/tx/ODOMETRY",
                  "/mavlink/vehicle3/offboard/rx/SET_ATTITUDE_TARGET"):
        assert len([m for m in a[topic] if m[0] <= end]) == ticks, topic
    truth = {decode("GroundTruth", d).tick: decode("GroundTruth", d) for _, d in a["/sim/truth"]}
    for _, data in a["/onboard/control"][::50]:  # the errors the onboard logs, from its wire-fed estimate
        c = decode("ControlOutput", data)
        if c.tick not in truth:
            continue  # the last tick answered before the stop: the bridge never advanced past it to publish it
        q = np.reshape(truth[c.tick].cable_directions, (-1, 3))
        np.testing.assert_allclose(c.swing_deg, np.degrees(swing_angles_rad(q)), atol=1e-3)
        np.testing.assert_allclose(c.cable_config_errors, 1.0 - np.sum(q * np.reshape(
            c.cable_directions_desired, (-1, 3)), axis=1), atol=1e-6)
        assert 0.0 <= min(c.uav_config_errors) and max(c.uav_config_errors) < 0.1 and c.position_error < 0.2

    assert end == done_time_ns(b)
    for topic in sorted(set(a) | set(b)):  # the same flight bit for bit, up to the end of the mission
        if topic in WALL_CLOCK_TOPICS:
            continue
        mine = sorted(unsigned(topic, m) for m in a.get(topic, []) if m[0] <= end)  # /events merges sources:
        theirs = sorted(unsigned(topic, m) for m in b.get(topic, []) if m[0] <= end)  # arrival order varies
        assert mine == theirs, f"{topic} differs between two runs"
    assert not processes_with(f"--port-base {base}")


def test_attach_with_a_lost_setpoint_chunk_resends_it_and_flies_the_same(trajectory, tmp_path):
    base = free_port_base()
    common = ["--port-base", str(base)]
    logs = {name: (tmp_path / f"{name}.log").open("wb") for name in ("bridge", "onboard")}
    common += ["--signing-key", str(create_key_file(tmp_path / KEY_FILE))]  # as `fly` hands its children one
    common += ["--zenoh-tls", str(create_pki(tmp_path / "zenoh_tls"))]  # made beforehand, as for several hosts
    bridge = subprocess.Popen([sys.executable, "-m", "sim_bridge", str(QUICK), *common, "--initial", str(trajectory)],
                              stdout=logs["bridge"], stderr=subprocess.STDOUT, start_new_session=True, cwd=REPO)
    onboard = subprocess.Popen([sys.executable, "-m", "onboard", str(QUICK), *common, "--drop-chunk", "2"],
                               stdout=logs["onboard"], stderr=subprocess.STDOUT, start_new_session=True, cwd=REPO)
    try:
        proc = fly(trajectory, tmp_path / "run", base, "--attach", "--zenoh-tls", str(tmp_path / "zenoh_tls"))
        assert proc.returncode == 0, proc.stderr
        assert bridge.wait(20) == 0 and onboard.wait(20) == 0  # the ground station stopped them
    finally:
        for p in (bridge, onboard):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        for f in logs.values():
            f.close()
    report = json.loads((tmp_path / "run" / "fly.json").read_text())
    assert report["runtime"]["setpoint_chunks"]["resent"] >= 1
    chunks = report["runtime"]["setpoint_chunks"]
    assert chunks["acknowledged"] == chunks["sent"]
    ref = in_process(trajectory)
    assert abs(report["tracking"]["pos_rms_m"] - ref["pos_rms_m"]) < 1e-6  # the flight is unchanged
    assert not processes_with(f"--port-base {base}")


def kill_onboard(base: int) -> None:
    """SIGKILL the onboard child of the flight on `base`, once it has started."""
    wait_for(lambda: processes_with(f"onboard {QUICK} --port-base {base}"), 60, "the onboard process")
    os.kill(int(processes_with(f"onboard {QUICK} --port-base {base}")[0].split()[0]), signal.SIGKILL)


def test_killing_the_onboard_mid_flight_ends_fly_with_a_clear_message_and_no_orphans(trajectory, tmp_path):
    """In real time (the flight takes 12 s): the onboard is killed once a GCS hears every vehicle armed in
    OFFBOARD, so the kill lands in the flight; fly names it and the vehicles' failsafes."""
    base = free_port_base()
    gcs = Gcs(PortMap(base).gcs)
    try:
        with fly_in_background(trajectory, tmp_path / "run", base, "--realtime") as gs:
            wait_for(gcs.flying, 60, "every vehicle armed in OFFBOARD")
            kill_onboard(base)
            _, err = gs.communicate(timeout=30)
    finally:
        gcs.close()
    assert gs.returncode == 5, err
    assert "onboard was killed by SIGKILL" in err and "Traceback" not in err
    assert "every vehicle entered its failsafe (HOLD)" in err.replace("\n", " ")
    assert len(err.strip().splitlines()) <= 2, err  # one paragraph
    assert (tmp_path / "run" / "check.json").is_file()
    stream = read_messages(tmp_path / "run" / "flight.mcap")  # a run that ends in an error still finishes its file
    assert sum(1 for _ in stream) > 0 and not stream.truncated
    assert not processes_with(f"--port-base {base}")


def test_an_onboard_killed_before_the_flight_is_reported_at_once(trajectory, tmp_path):
    """Killed as soon as it starts, before any vehicle flies: fly says so and waits for no failsafe (it waited
    15 s for reports that could not come)."""
    base = free_port_base()
    with fly_in_background(trajectory, tmp_path / "run", base) as gs:
        kill_onboard(base)
        _, err = gs.communicate(timeout=30)
    assert gs.returncode == 5 and "onboard was killed by SIGKILL" in err, err
    assert "no vehicle had started flying" in err.replace("\n", " ") and "failsafe within" not in err, err
    assert not processes_with(f"--port-base {base}")


def test_a_ground_station_killed_mid_flight_takes_its_children_with_it(trajectory, tmp_path):
    base = free_port_base()
    with fly_in_background(trajectory, tmp_path / "run", base) as gs:
        wait_for(lambda: (tmp_path / "run" / "flight.mcap").exists(), 60, "the recording")
        wait_for(lambda: len(processes_with(f"{QUICK} --port-base {base}")) == 2, 60, "both children")
        os.kill(gs.pid, signal.SIGKILL)  # the ground station alone: its children are in process groups of their own
        gs.wait(10)
        wait_for(lambda: not processes_with(f"--port-base {base}"), 15, "the children to stop")


class FakeOnboard:
    """A pymavlink peer on vehicle 1's offboard port: what a third-party offboard program would send."""

    def __init__(self, base: int, key: bytes) -> None:
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{PortMap(base).offboard(0)}", source_system=200,
                                               source_component=191)
        sign_with(self.conn.mav, key)

    def drain(self) -> None:
        """Read everything waiting (telemetry streams at about 1000 frames/s: a backlog would overflow the socket)."""
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def command(self, command: int, *params: float) -> tuple[int, int]:
        """Send a COMMAND_LONG to vehicle 1 and return its COMMAND_ACK (result, result_param2)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.drain()
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        ack = self.conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack is not None, "no COMMAND_ACK"
        return ack.result, ack.result_param2

    def stream(self, seconds: float, hz: float = 50.0) -> None:
        """SET_ATTITUDE_TARGET at hz (level, 30 % thrust) for `seconds` of wall time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.conn.mav.set_attitude_target_send(0, 1, 1, mav.IGNORE_BODY_RATES, [1, 0, 0, 0], 0, 0, 0, 0.3)
            self.drain()
            time.sleep(1.0 / hz)


def sign_with(mav_obj, key: bytes | None, link_id: int = 0) -> None:
    """Make a pymavlink MAVLink object sign what it sends with `key` (None: stop signing)."""
    mav_obj.signing.secret_key, mav_obj.signing.link_id = key, link_id
    mav_obj.signing.sign_outgoing = key is not None
    mav_obj.signing.timestamp = now_units()


def test_offboard_rules_failsafe_and_gcs_commands_on_a_realtime_bridge(tmp_path):
    """Signed by default: a third-party offboard program with the run's key flies the PX4 rules; a GCS without
    the key watches but cannot command; with it, it can; a wrong key and a replayed command are refused."""
    base = free_port_base()
    key_file = create_key_file(tmp_path / KEY_FILE)
    key = key_file.read_bytes()
    log = (tmp_path / "bridge.log").open("wb")
    bridge = subprocess.Popen([sys.executable, "-m", "sim_bridge", str(QUICK), "--realtime", "--speed", "2",
                               "--port-base", str(base), "--signing-key", str(key_file), "--no-zenoh-tls"],
                              stdout=log,
                              stderr=subprocess.STDOUT, start_new_session=True, cwd=REPO)
    gcs = None
    try:
        fake = FakeOnboard(base, key)
        assert fake.conn.wait_heartbeat(timeout=60) is not None
        offboard = mav.MODE_OFFBOARD
        assert fake.command(mav.CMD_DO_SET_MODE, 1, *offboard) == (mav.RESULT_DENIED, 1)  # not armed
        assert fake.command(mav.CMD_ARM_DISARM, 1)[0] == mav.RESULT_ACCEPTED
        assert fake.command(mav.CMD_DO_SET_MODE, 1, *offboard) == (mav.RESULT_DENIED, 2)  # no setpoint stream
        fake.stream(0.75)  # 1.5 s of simulated time at 2x
        fake.conn.mav.set_attitude_target_send(0, 1, 1, mav.IGNORE_BODY_RATES, [1, 0, 0, 0], 0, 0, 0, 0.3)
        assert fake.command(mav.CMD_DO_SET_MODE, 1, *offboard)[0] == mav.RESULT_ACCEPTED
        lost = fake.conn.recv_match(type="STATUSTEXT", blocking=True, timeout=5)  # stream stopped: failsafe
        assert lost is not None and "offboard lost" in lost.text
        hold = mav.px4_custom_mode(mav.MODE_HOLD)
        wait_for(lambda: (hb := fake.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1)) is not None
                 and hb.custom_mode == hold, 10, "a HEARTBEAT in HOLD")

        gcs = Gcs(PortMap(base).gcs)
        wait_for(lambda: {1, 2, 3} <= set(gcs.heartbeats), 20, "the GCS to hear every vehicle")  # read-only

        def acks() -> list:
            return [m for m in gcs.messages if m.get_type() == "COMMAND_ACK"]
        for signer in (None, bytes(32)):  # a stock GCS, then one with the wrong key: refused, no answer
            sign_with(gcs.conn.mav, signer)
            gcs.conn.mav.command_long_send(2, 1, mav.CMD_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        time.sleep(1.0)
        assert acks() == [] and not any(base & 128 for base, _ in gcs.heartbeats[2][-3:])
        sign_with(gcs.conn.mav, key)
        arm = gcs.conn.mav.command_long_encode(2, 1, mav.CMD_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(gcs.conn.mav)
        gcs.conn.write(arm)
        wait_for(lambda: acks(), 10, "vehicle 2's COMMAND_ACK")
        time.sleep(0.3)
        assert [(m.get_srcSystem(), m.result) for m in acks()] == [(2, mav.RESULT_ACCEPTED)]  # 1 and 3 ignore it
        wait_for(lambda: any(base & 128 for base, _ in gcs.heartbeats[2][-3:]), 10, "vehicle 2 armed in HEARTBEAT")
        gcs.conn.write(arm)  # the same signed frame again: a replay, refused
        time.sleep(1.0)
        assert len(acks()) == 1
    finally:
        if gcs is not None:
            gcs.close()
        bridge.send_signal(signal.SIGTERM)
        try:
            code = bridge.wait(15)
        finally:
            if bridge.poll() is None:
                os.killpg(bridge.pid, signal.SIGKILL)
                bridge.wait()
            log.close()
    assert code == 0
    assert not processes_with(f"--port-base {base}")


def test_ctrl_c_of_the_ground_station_reaps_the_children_and_finishes_the_log(trajectory, tmp_path):
    """Ctrl-C once a GCS hears every vehicle armed in OFFBOARD: in real time (the flight takes 12 s), so the signal
    lands in the flight, after the onboard's status has been recorded (a fixed 2 s after the onboard's first line
    was sometimes before its first status on a loaded machine); a lockstep flight can be over by then."""
    base = free_port_base()
    gcs = Gcs(PortMap(base).gcs)
    try:
        with fly_in_background(trajectory, tmp_path / "run", base, "--realtime") as gs:
            wait_for(gcs.flying, 60, "every vehicle armed in OFFBOARD")
            gs.send_signal(signal.SIGINT)
            _, err = gs.communicate(timeout=30)
    finally:
        gcs.close()
    assert gs.returncode == 130 and "interrupted" in err and "Traceback" not in err, (gs.returncode, err[-3000:])
    log = read_messages(tmp_path / "run" / "flight.mcap")
    topics = {m.topic for m in log}
    assert not log.truncated and "/onboard/status" in topics  # a finished, valid file with what was recorded
    assert not processes_with(f"--port-base {base}")


def test_no_record_flies_without_a_log_and_reports_only_the_runtime(trajectory, tmp_path):
    proc = fly(trajectory, tmp_path / "run", free_port_base(), "--no-record")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "run" / "fly.json").read_text())
    assert not (tmp_path / "run" / "flight.mcap").exists() and report["tracking"] is None
    assert report["files"]["mcap"] is None and report["runtime"]["real_time_factor"] > 1.0
    assert report["runtime"]["setpoint_chunks"]["acknowledged"] == report["runtime"]["setpoint_chunks"]["sent"]


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def watch_live(port: int, deadline: float) -> tuple[dict, dict[int, dict], list[tuple[int, int, bytes]], list[int]]:
    """Be a Foxglove client of `fly --live`: connect (retrying while it starts), subscribe to /tf and /sim/truth,
    and collect until the server closes. (serverInfo, channels by id, (channel, log time, payload), times)."""
    while True:
        try:
            ws = ws_client.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=1,
                                   max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                pytest.fail(f"no live view on port {port} in time")
            time.sleep(0.1)
    info, channels, data, times, subscribed, statuses = {}, {}, [], [], {}, []
    with ws:
        while time.monotonic() < deadline:
            try:
                frame = ws.recv(timeout=max(deadline - time.monotonic(), 0.1))
            except (TimeoutError, ws_exceptions.ConnectionClosed):
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    info = msg
                elif msg["op"] == "advertise":
                    for ch in msg["channels"]:
                        new = ch["id"] not in channels  # a channel made while we connect may come twice
                        channels[ch["id"]] = ch
                        if new and ch["topic"] in ("/tf", "/sim/truth", "/plan/scene"):
                            subscribed[len(subscribed) + 1] = ch["id"]
                            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                                {"id": len(subscribed), "channelId": ch["id"]}]}))
                elif msg["op"] == "status":
                    statuses.append(msg)
            elif frame[0] == 1:  # messageData: subscription id, log time, payload
                sub, ns = struct.unpack_from("<IQ", frame, 1)
                data.append((subscribed[sub], ns, bytes(frame[13:])))
            elif frame[0] == 2:  # time
                times.append(struct.unpack_from("<Q", frame, 1)[0])
    return info, channels, data, times, statuses


def test_live_view_streams_the_recorded_channels_to_a_foxglove_client(trajectory, tmp_path):
    """`fly --live PORT`: a WebSocket client speaking Foxglove's protocol sees the channels advertised with their
    schemas (no MAVLink), gets /tf and /sim/truth every LIVE_EVERY-th tick as the flight goes and the plan,
    decodes them, and follows the simulated clock."""
    base, port = free_port_base(), _free_tcp_port()
    with fly_in_background(trajectory, tmp_path / "run", base, "--live", str(port)) as gs:
        info, channels, data, times, statuses = watch_live(port, time.monotonic() + 120)
        out, err = gs.communicate(timeout=60)
    assert gs.returncode == 0, err
    assert f"ws://127.0.0.1:{port}" in out and "time" in info["capabilities"]
    by_topic = {ch["topic"]: ch for ch in channels.values()}
    assert by_topic["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    assert {"/sim/truth", "/onboard/control", "/events", "/scene/cables", "/plan/scene"} <= by_topic.keys()
    assert not any(topic.startswith("/mavlink/") for topic in by_topic)
    tf = [(ns, payload) for ch, ns, payload in data if channels[ch]["topic"] == "/tf"]
    truth = [decode("GroundTruth", p) for ch, _, p in data if channels[ch]["topic"] == "/sim/truth"]
    got = Counter(channels[ch]["topic"] for ch, _, _ in data)
    assert len(tf) > 100 and len(truth) > 100 and not statuses, (got, statuses)  # 148 of 1480 ticks, from where
    # the client joined (its two subscriptions start a message apart)
    assert all(g.tick % LIVE_EVERY == 0 for g in truth)
    assert any(channels[ch]["topic"] == "/plan/scene" for ch, _, _ in data)
    schema = base64.b64decode(by_topic["/tf"]["schema"])
    last = decode_with_schema(schema, "foxglove.FrameTransforms", tf[-1][1])
    assert [t.child_frame_id for t in last.transforms] == ["payload", "uav1", "uav2", "uav3"]
    assert truth[-1].tick >= Trajectory.load(trajectory).duration * load_mission(QUICK).spec.controller.rate_hz
    assert times and times == sorted(times) and times[-1] >= tf[-1][0] - 10**9
    assert not processes_with(f"--port-base {base}")
