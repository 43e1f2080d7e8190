"""The fault table of docs/design.md ("Faults"), a lockstep flight per row: the fault injected for real, what each
process does, the exit code, the log, no orphan process. The flights are QUICK's 10.8 s trajectory (the mission
clock reaches its end at 11.8 s); faults that end in a descent start at 9 s, where the path is clear below. The
ground-station pause and the hostile datagrams need the 24 s trajectory (LONG).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from sitl_helpers import free_port_base, processes_with
from test_sitl import LONG, QUICK, fly

from cable_lift_common.errors import EXIT_FAILSAFE, EXIT_RUNTIME
from cable_lift_common.flight.mcap_reader import read_messages
from cable_lift_common.trajectory_file import Trajectory
from cable_lift_common.wire.messages import decode
from onboard.sequence import BRAKE_SHARE

EVENT_TOPICS = ("/onboard/events", "/sim/events")


def faulty(tmp_path: Path, faults: str, mission: Path = QUICK) -> Path:
    """The mission with a [faults] section."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / "faulty.toml"
    path.write_text(mission.read_text() + "\n" + faults)
    return path


def events(run: Path) -> list:
    """Every onboard and bridge event of a run's MCAP (the file must read to its end)."""
    stream = read_messages(run / "flight.mcap")
    out = [decode("Event", m.data) for m in stream if m.topic in EVENT_TOPICS]
    assert not stream.truncated
    return out


def fly_faulty(trajectory: Path, tmp_path: Path, faults: str, mission: Path = QUICK):
    base = free_port_base()
    proc = fly(trajectory, tmp_path / "run", base, mission=faulty(tmp_path, faults, mission))
    assert not processes_with(f"--port-base {base}")
    report = tmp_path / "run" / "fly.json"
    return proc, (json.loads(report.read_text()) if report.exists() else None), events(tmp_path / "run")


def kinds(evs: list) -> list[str]:
    return [e.kind for e in evs]


def test_a_short_telemetry_dropout_is_ridden_through(trajectory, tmp_path):
    proc, report, evs = fly_faulty(trajectory, tmp_path, "[[faults.link]]\nvehicle = 2\ndirection = \"telemetry\"\n"
                                   "start_s = 4.0\nend_s = 4.1\ncut = true\n")
    assert proc.returncode == 0, proc.stderr
    faults = report["runtime"]["faults"]
    assert faults["telemetry_held_ticks"] == [0, 10, 0] and faults["failsafe"] is None
    assert faults["radio"]["vehicle2/telemetry"]["dropped"] == 3 * 10 + 2  # 3 streams a tick, 1 Hz HEARTBEAT..
    assert report["tracking"]["slack_events"] == 0 and report["tracking"]["pos_max_m"] < 0.02
    assert "failsafe" not in kinds(evs) and kinds(evs).count("fault") == 2  # the window's start and end


def test_telemetry_lost_past_the_threshold_brakes_holds_and_descends(trajectory, tmp_path):
    proc, report, evs = fly_faulty(trajectory, tmp_path, "[[faults.link]]\nvehicle = 2\ndirection = \"telemetry\"\n"
                                   "start_s = 9.0\nend_s = 9.5\ncut = true\n")
    assert proc.returncode == EXIT_FAILSAFE, proc.stderr
    assert "no ODOMETRY from vehicle 2 for 0.20 s" in proc.stderr and "Traceback" not in proc.stderr
    failsafe = next(e for e in evs if e.kind == "failsafe")
    assert 9.19 <= failsafe.t <= 9.21  # detected within telemetry_loss_s (0.2 s) of the cut
    texts = [e.text for e in evs if e.kind == "transition"]
    assert any("braking along the path" in t for t in texts) and any("landing -> landed" in t for t in texts)
    tr = report["tracking"]
    assert tr["slack_events"] == 0 and tr["collision_free"] and tr["pos_max_m"] < 0.1


def test_commands_lost_put_the_vehicle_in_its_failsafe_and_the_onboard_lands_with_all_three(trajectory,
                                                                                           tmp_path):
    proc, report, evs = fly_faulty(trajectory, tmp_path, "[[faults.link]]\nvehicle = 2\ndirection = \"commands\"\n"
                                   "start_s = 9.0\nend_s = 10.0\ncut = true\n")
    assert proc.returncode == EXIT_FAILSAFE, proc.stderr
    loss = next(e for e in evs if e.kind == "offboard_loss")
    failsafe = next(e for e in evs if e.kind == "failsafe")
    assert "vehicle 2" in loss.text and 9.5 <= loss.t <= 9.52  # offboard_loss_timeout_s 0.5
    assert "vehicle 2 left OFFBOARD" in failsafe.text and failsafe.t - loss.t <= 0.02  # seen within two ticks
    back = [e for e in evs if e.kind == "command" and "vehicle 2 in OFFBOARD" in e.text]
    assert len(back) == 2 and back[1].t > 10.0  # asked again once its link was back
    landing = next(e for e in evs if e.kind == "transition" and "-> landing" in e.text)
    assert landing.t > back[1].t
    assert report["tracking"]["slack_events"] == 0 and report["tracking"]["collision_free"]


@pytest.mark.parametrize("action, words", [("kill", "was killed by SIGKILL"), ("freeze", "it is frozen")])
def test_a_lost_onboard_leaves_every_vehicle_in_its_failsafe_and_fly_says_so(trajectory, tmp_path,
                                                                            action, words):
    proc, _, evs = fly_faulty(trajectory, tmp_path, f"[[faults.process]]\nprocess = \"onboard\"\naction = "
                              f"\"{action}\"\nat_s = 4.0\n" + ("for_s = 20\n" if action == "freeze" else ""))
    assert proc.returncode == EXIT_RUNTIME, proc.stderr
    assert words in proc.stderr and "every vehicle entered its failsafe (HOLD)" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert "onboard_lost" in kinds(evs) and kinds(evs).count("offboard_loss") == 3
    assert any(e.kind == "fault" and action in e.text for e in evs)  # the onboard logged its own fault first


def test_a_killed_sim_bridge_stops_the_run_with_one_message(trajectory, tmp_path):
    proc, _, evs = fly_faulty(trajectory, tmp_path, "[[faults.process]]\nprocess = \"sim_bridge\"\naction = \"kill\"\n"
                              "at_s = 4.0\n")
    assert proc.returncode == EXIT_RUNTIME, proc.stderr
    assert "sim-bridge was killed by SIGKILL" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("corruption, words", [("non_finite", "non-finite values"),
                                               ("outside_workspace", "outside the workspace")])
def test_a_refused_chunk_is_never_flown_and_the_flight_holds_then_descends(trajectory, tmp_path,
                                                                          corruption, words):
    proc, report, evs = fly_faulty(trajectory, tmp_path, f"[[faults.chunk]]\nindex = 8\ncorruption = "
                                   f"\"{corruption}\"\n")
    assert proc.returncode == EXIT_FAILSAFE, proc.stderr
    total = re.search(r"refused setpoint chunk 8 of (\d+)", proc.stderr)
    assert total and words in proc.stderr.replace("\n", " ")  # 1 s chunks, the last one shorter
    assert int(total.group(1)) == math.ceil(Trajectory.load(trajectory).duration)
    refused = next(e for e in evs if e.kind == "chunk_refused")
    assert words in refused.text and report["runtime"]["faults"]["chunks_refused"] == 1
    assert report["runtime"]["setpoint_chunks"]["acknowledged"] == 8  # chunks 0..7: the stream stops before 8
    assert "failsafe" in kinds(evs) and report["tracking"]["collision_free"]  # (its smoothness depends on the lead
    # the ground station kept when the refusal came: docs/design.md, "Faults")


def test_a_chunk_damaged_in_transit_is_sent_again_and_the_flight_is_unchanged(trajectory, tmp_path):
    proc, report, _ = fly_faulty(trajectory, tmp_path, "[[faults.chunk]]\nindex = 3\ncorruption = \"bit_flip\"\n")
    assert proc.returncode == 0, proc.stderr
    assert report["runtime"]["setpoint_chunks"]["resent"] == 1 and report["runtime"]["faults"]["chunks_refused"] == 1
    assert report["tracking"]["pos_max_m"] < 0.01


def test_a_lossy_duplicating_link_flies_the_same_in_every_lockstep_run(trajectory, tmp_path):
    faults = "[faults]\nseed = 5\n[[faults.link]]\ndirection = \"both\"\ndrop = 0.05\nduplicate = 0.02\n"
    runs = [fly_faulty(trajectory, tmp_path / name, faults) for name in ("a", "b")]
    (pa, ra, _), (pb, rb, _) = runs
    assert pa.returncode == 0 and pb.returncode == 0, pa.stderr + pb.stderr
    assert ra["tracking"] == rb["tracking"]  # the mission window bit for bit (the hold after it lasts until the
    # stop command, a wall-clock matter, so the whole run's counters differ a little)
    radio = ra["runtime"]["faults"]["radio"]
    assert set(radio) == {f"vehicle{k}/{d}" for k in (1, 2, 3) for d in ("telemetry", "commands")}
    assert all(r["dropped"] > 0 and r["duplicated"] > 0 for r in radio.values())
    assert ra["tracking"]["slack_events"] == 0 and ra["tracking"]["collision_free"]
    # lockstep counts each command on arrival, before its radio drops it: a drop never costs a resend (a resend
    # comes from a tick answered later than lockstep_resend_s of wall time, which a loaded machine makes: 2 seen
    # against about 180 dropped commands), and the bridge never runs free
    dropped = sum(radio[f"vehicle{k}/commands"]["dropped"] for k in (1, 2, 3))
    assert ra["runtime"]["lockstep_resends"] * 10 < dropped and ra["runtime"]["faults"]["bridge_free_running"] is False


def test_a_lost_ground_station_pauses_the_flight_at_the_buffer_end_and_a_returning_one_resumes_it(
        long_trajectory, quick_mission, tmp_path):
    """On the 24 s trajectory: a cut at 6 s (up to 4.4 s late on a loaded machine) plus the 5 s lead must end
    before the trajectory does, so the flight pauses."""
    trajectory = long_trajectory
    proc, report, evs = fly_faulty(trajectory, tmp_path, "[runtime]\nground_loss_s = 60\n"  # the pause, not the
                                   "[[faults.ground_link]]\nstart_s = 6\nend_s = 20\n", LONG)  # failsafe, here
    assert proc.returncode == 0, proc.stderr
    cuts = report["runtime"]["faults"]["ground_link_cuts"]
    assert len(cuts) == 1 and 6.0 <= cuts[0][0] < 12.0 and cuts[0][1] >= 20.0  # timed from the status: late when
    # the machine is loaded (4.4 s seen under the full suite); the cut outlasts the 5 s lead even then
    lost = next(e for e in evs if e.kind == "ground_station_lost")
    back = next(e for e in evs if e.kind == "ground_station_back")
    texts = [(e.t, e.text) for e in evs if e.kind == "transition"]
    paused = next(t for t, text in texts if "track -> paused" in text)
    resumed = next(t for t, text in texts if "paused -> track" in text)
    assert cuts[0][0] <= lost.t < cuts[0][1]  # the token goes with the session, seen long before it is back (how
    # long the close takes is wall time, and so 0.2 to 3.6 s of simulated time at x12 depending on the load)
    assert lost.t < paused < cuts[0][1] <= back.t <= resumed  # flown on, paused, resumed only once it was back
    held = re.search(r"buffered stream \(([\d.]+) s\)", lost.text).group(1)  # what it held when the link went
    assert f"the buffered stream ends at {held} s" in next(text for _, text in texts if "track -> paused" in text)
    ground = [decode("Event", m.data) for m in read_messages(tmp_path / "run" / "flight.mcap")
              if m.topic == "/ground_station/events"]
    assert [e.kind for e in ground] == ["fault", "fault"]  # the log session recorded through the cut
    tr = report["tracking"]
    assert tr["slack_events"] == 0 and tr["collision_free"] and tr["pos_max_m"] < 0.05
    flown = Trajectory.load(trajectory).duration + 3.0  # the trajectory and its settle time
    # the whole flight is in the log, pause and all: the clock stood from the brake's start to the resumption's end
    # but for half of each ramp, so the pause adds (resumed - paused) + (T_up - T_down) / 2 of simulated time,
    # T_down at most v_max / (BRAKE_SHARE a_max) (onboard/sequence.py)
    limits = quick_mission.limits  # LONG's
    longest_brake = limits.v_max / (BRAKE_SHARE * limits.a_max)
    assert report["sim_time_s"] > flown + (resumed - paused) - 0.5 * longest_brake
    assert "done" in [t.split(" -> ")[-1].split(":")[0] for _, t in texts]


def test_a_ground_station_lost_past_ground_loss_s_puts_the_onboard_into_its_failsafe(trajectory,
                                                                                    tmp_path):
    """The cut lasts past the flight (it lands about 20 s in): its end is an hour away in simulated time, because
    closing the link session can hold the ground station's watch loop for seconds of wall time, which a fast
    lockstep flight turns into tens of simulated seconds (a cut ending at 60 s was once reopened at 60.3 s)."""
    proc, report, evs = fly_faulty(trajectory, tmp_path, "[runtime]\nground_loss_s = 3\n"
                                   "[[faults.ground_link]]\nstart_s = 5\nend_s = 3600\n")
    assert proc.returncode == EXIT_FAILSAFE, proc.stderr
    assert "the ground station has been lost for 3.0 s (ground_loss_s 3)" in proc.stderr.replace("\n", " ")
    lost = next(e for e in evs if e.kind == "ground_station_lost")
    failsafe = next(e for e in evs if e.kind == "failsafe")
    assert 3.0 <= failsafe.t - lost.t <= 3.0 + 0.05  # counted from the first tick flown without it
    assert any("-> hold: failsafe: the ground station has been lost" in e.text for e in evs
               if e.kind == "transition")  # then a descent, where the clearance allows it
    assert report["tracking"]["slack_events"] == 0 and report["runtime"]["faults"]["ground_link_cuts"][0][1] is None


def test_hostile_datagrams_on_every_mavlink_port_are_counted_dropped_and_change_nothing(long_trajectory,
                                                                                         tmp_path):
    """Random bytes, damaged frames, unsigned frames, and frames signed with the run's own key but absurd inside
    (NaN odometry, a stamp a minute ahead, NaN attitude targets), sent at every onboard and vehicle port mid-flight
    (the 24 s trajectory: the 2 s of sending stays inside the flight)."""
    trajectory = long_trajectory
    import random
    import time

    from sitl_helpers import wait_for
    from test_sitl import fly_in_background, in_process

    from cable_lift_common.wire import mavlink as mav
    from cable_lift_common.wire.ports import PAYLOAD_SLOT, PortMap

    base, run = free_port_base(), tmp_path / "run"
    ports, rng, nan = PortMap(base), random.Random(5), math.nan
    with fly_in_background(trajectory, run, base, mission=LONG) as gs:
        wait_for(lambda: (run / "mavlink_signing.key").exists(), 60, "the run's key")
        key = (run / "mavlink_signing.key").read_bytes()
        forgers = {who: mav.UdpLink(sysid, 1, ("127.0.0.1", 0), key=key, link_id=77)
                   for who, sysid in (("vehicle", 1), ("onboard", mav.ONBOARD_SYSTEM))}
        plain = mav.UdpLink(1, 1, ("127.0.0.1", 0))
        row = [nan] * 3 + [0.0] * 6 + [1.0, 0.0, 0.0, 0.0] + [0.0] * 3
        gcs = mav.UdpLink(255, 190, ("127.0.0.1", ports.gcs))  # the flight has begun once a vehicle says armed

        def armed() -> bool:
            beats = [mav.decode_fields(f) for f in gcs.receive() if mav.frame_message_id(f) == mav.MSG_ID["HEARTBEAT"]]
            return any(b and b[1]["base_mode"] & mav.mavlink2.MAV_MODE_FLAG_SAFETY_ARMED for b in beats)
        wait_for(armed, 60, "an armed vehicle")
        gcs.close()
        sent = 0
        for i in range(400):  # about 2 s of wall time, some 20 s of the lockstep flight
            odometry = forgers["vehicle"].pack(mav.odometry(10**12 if i % 2 else 10**6, row, 0))
            target = forgers["onboard"].pack(mav.attitude_target(1, 1000, [nan] * 4, nan))
            valid = plain.pack(mav.odometry(10**6, row, 0))
            for port, frame in [(ports.offboard(rng.choice([0, 1, 2, PAYLOAD_SLOT])), odometry),
                                (ports.vehicle_offboard_local(rng.randrange(3)), target)]:
                damaged = bytearray(frame)
                damaged[rng.randrange(len(damaged))] ^= 1 << rng.randrange(8)
                for datagram in (frame, bytes(damaged), valid, frame[:rng.randrange(len(frame))],
                                 rng.randbytes(rng.randrange(300))):
                    plain.sock.sendto(datagram, ("127.0.0.1", port))
                    sent += 1
            time.sleep(0.005)
        for link in (*forgers.values(), plain):
            link.close()
        _, err = gs.communicate(timeout=120)
    assert gs.returncode == 0, err
    report = json.loads((run / "fly.json").read_text())
    mavlink, faults = report["runtime"]["mavlink"], report["runtime"]["faults"]
    for k in (1, 2, 3):  # each link end counted what it dropped (vehicles 2 and 3: the forger claims to be 1)
        assert mavlink[f"vehicle{k}"]["from_vehicle"]["refused"] > 50 and mavlink[f"vehicle{k}"]["to_vehicle"][
            "refused"] > 50, mavlink
    assert faults["odometry_refused"] > 10 and faults["failsafe"] is None
    tracking, ref = report["tracking"], in_process(trajectory, LONG)  # the flight is unchanged: as in process
    assert abs(tracking["pos_rms_m"] - ref["pos_rms_m"]) < 1e-6 and tracking["slack_events"] == 0
    assert sent > 3000 and not processes_with(f"--port-base {base}")
