"""`ground-station fly`: every stage in one run directory; a failing stage stops it with its exit code."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import MISSIONS, REPO, SHORT
from sitl_helpers import free_port_base

from cable_lift_common.mission import load_mission


def test_fly_runs_every_stage_into_one_directory(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "ground_station.cli", "fly", str(SHORT),
                           "--out", str(out), "--port-base", str(free_port_base()), "--json",
                           str(tmp_path / "report.json")], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "fly.json").read_text())
    assert json.loads((tmp_path / "report.json").read_text()) == report
    assert report["failsafe"] is None  # the mission was flown
    assert set(report) == {"mission", "check", "stage1", "stage2", "tracking", "runtime", "sim_time_s", "failsafe",
                           "wall_time_s", "files"}
    assert report["stage2"]["verified"] is True
    tracking = report["tracking"]
    assert tracking["collision_free"] is True and tracking["slack_events"] == 0
    assert tracking["pos_rms_m"] <= 0.05 and tracking["final_pos_err_m"] < 0.1
    # it flew the planned trajectory (not the analytic one): as long as Stage II's plus the settle time
    settle = load_mission(SHORT).spec.simulation.settle_time_s
    assert report["sim_time_s"] == pytest.approx(report["stage2"]["duration_s"] + settle, abs=0.02)
    runtime = report["runtime"]
    assert runtime["mode"] == "lockstep" and runtime["real_time_factor"] > 1.0
    assert runtime["mavlink"]["signed"] is True  # by default, with a key made for the run, private to its owner
    key = out / "mavlink_signing.key"
    assert key.stat().st_mode & 0o777 == 0o600 and key.read_bytes() not in (out / "flight.mcap").read_bytes()
    for k in (1, 2, 3):
        link = runtime["mavlink"][f"vehicle{k}"]
        assert link["to_vehicle"]["refused"] == 0
        for way in ("to_vehicle", "from_vehicle"):  # only the last tick's frames may be in flight at the stop
            assert link[way]["received"] > 1000 and 0 <= link[way]["sent"] - link[way]["received"] <= 12, link
            assert link[way]["lost"] == 0
    for name in ("check.json", "path.json", "metrics.json", "top_view.png", "trajectory.npz", "flight.mcap",
                 "payload_position.png", "sim_bridge.log", "onboard.log"):
        assert (out / name).is_file(), name
    assert "fly quick_short: done" in proc.stdout


def test_fly_stops_at_the_failing_stage_with_its_exit_code(tmp_path):
    """A goal sealed in a box: check passes, Stage I finds no path (exit 3), nothing later runs."""
    mission = Path(__file__).parent / "data" / "sealed_goal.toml"
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "ground_station.cli", "fly", str(mission), "--out", str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3
    assert "Traceback" not in proc.stderr and "no path" in proc.stderr
    assert (out / "check.json").is_file(), "what was written before the failure is kept"
    assert not (out / "fly.json").exists() and not (out / "trajectory.npz").exists()


def test_simulate_reports_a_bad_reference_from_the_child_process(tmp_path):
    """The closed loop runs in a child process; its refusal reaches the user once, exit 2, no traceback."""
    bad = tmp_path / "t.npz"
    bad.write_bytes(b"not an archive")
    proc = subprocess.run([sys.executable, "-m", "ground_station.cli", "simulate", str(MISSIONS / "quick_small.toml"),
                           "--reference", str(bad), "--out", str(tmp_path / "run")], cwd=REPO, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("is not a Stage II trajectory file") == 1


def test_fly_refuses_a_bad_trajectory_file_before_starting_anything(tmp_path):
    bad = tmp_path / "t.npz"
    bad.write_bytes(b"not an archive")
    base = free_port_base()
    proc = subprocess.run([sys.executable, "-m", "ground_station.cli", "fly", str(MISSIONS / "quick_small.toml"),
                           "--trajectory", str(bad), "--out", str(tmp_path / "run"), "--port-base", str(base)],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "is not a Stage II trajectory file" in proc.stderr
    assert not (tmp_path / "run" / "sim_bridge.log").exists()  # no child was started
