"""`ground-station review`: a real flight's MCAP to a summary, figures and a rerun recording read back with
rerun's own reader; a log cut short, a writer killed with SIGKILL, and files that are not flight logs."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from conftest import REPO, SHORT, SHORT_PATH
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from sitl_helpers import free_port_base

from cable_lift_common.flight.from_mcap import read_run
from cable_lift_common.flight.mcap_reader import decode_with_schema, read_messages
from cable_lift_common.flight.metrics import cable_config_errors, swing_angles_rad, uav_config_errors
from cable_lift_common.flight.scene_messages import CABLE_EVERY

QUICK = REPO / "missions" / "quick_small.toml"
FIGURES = ("payload_position.png", "payload_attitude.png", "cable_config_errors.png", "uav_config_errors.png",
           "swing_tension.png", "trajectory_views.png")


def ground_station(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ground_station.cli", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, "DISPLAY": "", "WAYLAND_DISPLAY": ""})


@pytest.fixture(scope="module")
def flight(tmp_path_factory, trajectory) -> Path:
    """A lockstep SITL flight of SHORT on its stored Stage I path (the `trajectory` fixture): its run directory."""
    out = tmp_path_factory.mktemp("review")
    (out / "plan").mkdir()
    shutil.copy(trajectory, out / "plan" / "trajectory.npz")
    shutil.copy(SHORT_PATH, out / "plan" / "path.json")  # beside the trajectory, as `plan` leaves it: the log then
    # holds the tube
    fly = ground_station("fly", str(SHORT), "--trajectory", str(out / "plan" / "trajectory.npz"), "--out",
                         str(out / "run"), "--port-base", str(free_port_base()), "--no-plots")  # review draws them
    assert fly.returncode == 0, fly.stderr
    return out / "run"


def rrd_rows(path: Path) -> tuple[Counter, set[str]]:
    """(rows per (entity, archetype field) over the time-varying chunks, entities with static data), read with
    rerun's own reader."""
    rows, static = Counter(), set()
    for chunk in rr.chunk.RrdReader(path).store().stream():
        if chunk.is_static:
            static.add(chunk.entity_path)
            continue
        for name in chunk.to_record_batch().schema.names:
            if ":" in name:
                rows[(chunk.entity_path, name)] += chunk.num_rows
    return rows, static


def mcap_counts(path: Path) -> dict[str, int]:
    """Messages per topic from the file's own statistics (mcap's reader, no project code)."""
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    return {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}


def test_review_of_a_flight_writes_a_recording_rerun_reads_back_and_the_figures(flight, tmp_path):
    alone = tmp_path / "alone"  # the MCAP by itself: figures and recording come from the log, not the run dir
    alone.mkdir()
    shutil.copy(flight / "flight.mcap", alone / "flight.mcap")
    rrd = tmp_path / "flight.rrd"
    proc = ground_station("review", str(alone), "--png", "--rrd", str(rrd))
    assert proc.returncode == 0, proc.stderr
    assert "/sim/truth" in proc.stdout and "transition" in proc.stdout and "cut short" not in proc.stdout
    for name in FIGURES:
        assert (alone / "review" / name).stat().st_size > 10_000, name
    counts = mcap_counts(flight / "flight.mcap")
    ticks = counts["/sim/truth"]
    rows, static = rrd_rows(rrd)
    assert rows[("/world/payload", "Transform3D:translation")] == ticks
    assert rows[("/world/uav3", "Transform3D:quaternion")] == ticks
    assert rows[("/world/cables", "LineStrips3D:strips")] == ticks  # one row per tick, three strips each
    assert rows[("/plots/tension/cable2", "Scalars:scalars")] == ticks
    run = read_run(flight / "flight.mcap")
    assert rows[("/plots/position/x/reference", "Scalars:scalars")] == len(run.truth.keys() & run.control.keys())
    events = sum(n for topic, n in counts.items() if topic.endswith("/events") and topic != "/events")
    assert rows[("/events", "TextLog:text")] == events
    assert {"/world/obstacles", "/world/payload", "/world/reference", "/world/flown", "/world/plan/tube",
            "/world/plan/stage1_path", "/world/plan/cable_forces"} <= static


def test_every_channel_decodes_with_its_own_schema_by_mcap_s_decoder_and_foxglove_draws_the_plan(flight):
    """mcap-protobuf-support decodes each message from the schema in the file (no project code); Foxglove's
    messages carry Foxglove's own schema names; the plan and the cables are SceneUpdates with their parts."""
    path = flight / "flight.mcap"
    seen, plan, cables = Counter(), None, None
    with path.open("rb") as f:
        for schema, channel, _, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            seen[channel.topic] += 1
            assert type(decoded).DESCRIPTOR.full_name == schema.name
            if channel.topic == "/plan/scene":
                plan = decoded
            elif channel.topic == "/scene/cables" and cables is None:
                cables = decoded
    assert seen == mcap_counts(path)
    assert seen["/scene/cables"] == len(range(0, seen["/sim/truth"], CABLE_EVERY)) and seen["/plan/scene"] == 1
    parts = {e.id: e for e in plan.entities}
    mission_boxes = SHORT.read_text().count("[[obstacles.box]]")
    path_json = json.loads(SHORT_PATH.read_text())
    assert len(parts["obstacles"].cubes) == mission_boxes
    assert len(parts["tube"].spheres) == len(path_json["waypoints"])
    assert parts["tube"].spheres[0].size.x == pytest.approx(2 * path_json["radii"][0])
    assert len(parts["reference"].lines[0].points) > 10 and len(parts["workspace"].lines[0].points) == 24
    assert len(cables.entities[0].lines[0].points) == 6  # three cables, two ends each


def test_a_log_cut_short_is_reviewed_as_far_as_it_goes_with_a_warning(flight, tmp_path):
    data = (flight / "flight.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(0.6 * len(data))])
    rrd = tmp_path / "cut.rrd"
    proc = ground_station("review", str(cut), "--png", "--rrd", str(rrd), "--out", str(tmp_path / "figures"))
    assert proc.returncode == 0, proc.stderr
    assert "cut short" in " ".join(proc.stdout.split())
    rows, _ = rrd_rows(rrd)
    kept = sum(1 for m in read_messages(cut, topics=["/sim/truth"]))
    assert 0 < rows[("/world/payload", "Transform3D:translation")] == kept < mcap_counts(flight / "flight.mcap")[
        "/sim/truth"]
    assert (tmp_path / "figures" / "payload_position.png").is_file()


def test_a_flights_window_ends_where_its_ground_station_saw_it_end(flight):
    """flight_log without a duration (a failsafe or a paused flight) ends at until_t: ticks lost from the log after
    it (the hold until the stop command) do not matter; ticks lost inside it are refused; without until_t the
    window runs to the last tick with truth and control."""
    from cable_lift_common.flight.from_mcap import FlightLogError, flight_log, tracking_release
    from cable_lift_common.mission import load_mission

    run = read_run(flight / "flight.mcap")
    rate = load_mission(SHORT).spec.controller.rate_hz
    release = tracking_release(run, rate)
    end = release + 500  # 5 s into the flight
    for tick in range(end + 20, end + 120):  # a gap after the end
        del run.truth[tick]
    log = flight_log(run, None, rate, until_t=end / rate)
    assert log.t[-1] == pytest.approx(5.0) and len(log.t) == 501
    with pytest.raises(FlightLogError, match="100 of"):
        flight_log(run, None, rate)  # up to the last tick logged: the gap is inside
    with pytest.raises(FlightLogError, match="lack truth or control"):
        flight_log(run, None, rate, until_t=(end + 30) / rate)


def test_a_recorder_killed_with_sigkill_loses_at_most_its_open_chunk(tmp_path):
    out = tmp_path / "killed.mcap"
    child = subprocess.Popen([sys.executable, str(REPO / "tests" / "crash_writer.py"), str(out), str(QUICK),
                              "40000"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
    try:
        line = child.stdout.readline()  # blocks until the child reports (or dies)
        assert line.startswith("written "), child.stderr.read()
        written = int(line.split()[1])
    finally:
        os.killpg(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    stream = read_messages(out)
    recovered = sum(1 for _ in stream)
    assert stream.truncated and 0.99 * written <= recovered <= written
    proc = ground_station("review", str(out), "--rrd", str(tmp_path / "killed.rrd"))
    assert proc.returncode == 0, proc.stderr
    assert "cut short" in " ".join(proc.stdout.split())
    rows, _ = rrd_rows(tmp_path / "killed.rrd")
    truth = sum(1 for _ in read_messages(out, topics=["/sim/truth"]))
    assert rows[("/world/payload", "Transform3D:translation")] == truth > 0.49 * recovered  # truth and /tf per tick


@pytest.mark.parametrize("make", ["missing", "directory", "garbage", "not_a_flight"])
def test_what_is_not_a_flight_log_gets_one_clear_error(make, tmp_path):
    target = tmp_path / "x.mcap"
    if make == "directory":
        target = tmp_path
    elif make == "garbage":
        target.write_bytes(os.urandom(5000))
    elif make == "not_a_flight":
        from mcap.writer import Writer
        with target.open("wb") as f:
            w = Writer(f)
            w.start()
            w.finish()
    proc = ground_station("review", str(target), "--rrd", str(tmp_path / "o.rrd"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "review:" in proc.stderr and len(proc.stderr.strip().splitlines()) <= 4


def test_the_plan_scene_holds_the_stage1_tree_when_the_run_planned():
    from cable_lift_common.analytic_reference import AnalyticReference, Line
    from cable_lift_common.flight.scene_messages import plan_scene
    from cable_lift_common.mission import load_mission

    mission = load_mission(QUICK)
    reference = AnalyticReference([Line(mission.tracking_start, mission.tracking_start + [2.0, 0.0, 0.0])],
                                  mission.system, 2.0, 1.0)
    segments = np.array([[[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], [[1.0, 0.0, 1.0], [1.0, 2.0, 1.0]]])
    def entities(scene) -> dict:
        schema = scene.get_schema()
        return {e.id: e for e in decode_with_schema(bytes(schema.data), schema.name, scene.encode()).entities}

    parts = entities(plan_scene(mission, reference, None, segments))
    tree = parts["stage1_tree"].lines[0]
    assert [(p.x, p.y, p.z) for p in tree.points] == [tuple(p) for p in segments.reshape(-1, 3)]
    assert "tube" not in parts and "stage1_tree" not in entities(plan_scene(mission, reference, None))


def test_spawn_without_a_display_says_how_to_save_instead(flight):
    proc = ground_station("review", str(flight), "--spawn")  # ground_station() clears DISPLAY and WAYLAND_DISPLAY
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "no display" in proc.stderr and "--rrd FILE" in proc.stderr


def test_an_in_process_run_writes_the_same_channels_and_reviews_alike(quick_mission, tmp_path):
    """`python -m closed_loop --out DIR` (what `simulate` runs) writes flight.mcap: read back, it is the loop's own
    FlightLog, and `review` builds its summary, figures and recording from it as from a SITL flight's."""
    out = tmp_path / "sim"
    proc = subprocess.run([sys.executable, "-m", "closed_loop", str(QUICK), "--out", str(out), "--duration", "3"],
                          cwd=REPO, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    counts = mcap_counts(out / "flight.mcap")
    ticks = int(round(3.0 * quick_mission.spec.controller.rate_hz)) + 1
    assert {t: counts.get(t) for t in ("/sim/truth", "/onboard/control", "/tf")} == dict.fromkeys(
        ("/sim/truth", "/onboard/control", "/tf"), ticks)
    assert counts["/plan/scene"] == 1 and counts["/scene/cables"] == -(-ticks // CABLE_EVERY)
    assert counts["/closed_loop/events"] == counts["/events"] == 2

    from cable_lift_common.flight.from_mcap import flight_log
    from closed_loop.reference import choose_reference
    from closed_loop.runner import run_closed_loop

    direct = run_closed_loop(quick_mission, choose_reference(quick_mission, None), duration=3.0)
    logged = flight_log(read_run(out / "flight.mcap"), 3.0, quick_mission.spec.controller.rate_hz)
    np.testing.assert_allclose(logged.t, direct.t, atol=1e-9)  # k / rate against the integrator's sum of steps
    for name in ("position", "ref_position", "cable_directions", "cable_directions_desired", "uav_positions",
                 "tensions", "min_tensions", "max_tensions"):
        np.testing.assert_array_equal(getattr(logged, name), getattr(direct, name), err_msg=name)
    for name in ("rotation", "ref_rotation", "uav_rotations", "uav_rotations_desired"):  # through quaternions
        np.testing.assert_allclose(getattr(logged, name), getattr(direct, name), atol=1e-12, err_msg=name)
    assert (logged.slack_events, logged.saturated_ticks) == (direct.slack_events, direct.saturated_ticks)
    control = [c for _, c in sorted(read_run(out / "flight.mcap").control.items())]  # the errors it saw, per tick
    np.testing.assert_allclose([c.swing_deg for c in control], np.degrees(swing_angles_rad(direct.cable_directions)),
                               atol=1e-5)  # arccos near 0: the inferred q's 1e-16 becomes 1e-6 deg
    np.testing.assert_allclose([c.cable_config_errors for c in control], cable_config_errors(direct), atol=1e-12)
    np.testing.assert_allclose([c.uav_config_errors for c in control], uav_config_errors(direct), atol=1e-12)
    np.testing.assert_allclose([c.position_error for c in control],
                               np.linalg.norm(direct.position - direct.ref_position, axis=1), atol=1e-12)

    rrd = tmp_path / "sim.rrd"
    proc = ground_station("review", str(out), "--png", "--rrd", str(rrd))
    assert proc.returncode == 0, proc.stderr
    assert "in-process" in proc.stdout and "released" in proc.stdout
    for name in FIGURES:
        assert (out / "review" / name).stat().st_size > 10_000, name
    rows, static = rrd_rows(rrd)
    assert rows[("/world/payload", "Transform3D:translation")] == ticks
    assert rows[("/plots/tension/cable2", "Scalars:scalars")] == ticks
    assert {"/world/obstacles", "/world/reference", "/world/flown"} <= static
