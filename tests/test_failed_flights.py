"""Failed flights (issue 11, "nonsense accepted"): a flight that leaves the workspace, diverges, goes slack or
collides exits EXIT_FLIGHT_FAILED with its report written and naming why; no NaN reaches a JSON file."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import MISSIONS, REPO

from cable_lift_common.errors import EXIT_BAD_INPUT, EXIT_FAILSAFE, EXIT_FLIGHT_FAILED, EXIT_NO_SOLUTION, EXIT_RUNTIME
from cable_lift_common.flight.metrics import finite_part, tracking_metrics
from cable_lift_common.run_output import write_json
from closed_loop.reference import choose_reference
from closed_loop.runner import run_closed_loop
from sim_bridge.plant import Plant

GROUND_STATION = shutil.which("ground-station", path=str(Path(sys.executable).parent))


def _no_nan(token: str) -> None:
    raise AssertionError(f"JSON holds {token}, which is not JSON")


def _load_strict(path: Path) -> dict:
    """The JSON file, refusing NaN and Infinity (which json.loads accepts by default)."""
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_nan)


def _mission(tmp_path: Path, simulation: str) -> Path:
    """quick_small with a [simulation] table (no settle time, to keep the flight short)."""
    path = tmp_path / "mission.toml"
    text = (MISSIONS / "quick_small.toml").read_text(encoding="utf-8")
    path.write_text(text + "\n[simulation]\nsettle_time_s = 0.0\n" + simulation, encoding="utf-8")
    return path


def _simulate(tmp_path: Path, mission: Path) -> tuple[subprocess.CompletedProcess, Path]:
    assert GROUND_STATION, "the ground-station console script is not installed next to this Python"
    out, report = tmp_path / "run", tmp_path / "simulate.json"
    proc = subprocess.run([GROUND_STATION, "simulate", str(mission), "--analytic", "--no-record", "--out", str(out),
                           "--json", str(report)], cwd=REPO, capture_output=True, text=True, timeout=120)
    return proc, report


def test_exit_code_is_distinct():
    assert EXIT_FLIGHT_FAILED not in (0, EXIT_BAD_INPUT, EXIT_NO_SOLUTION, EXIT_RUNTIME, EXIT_FAILSAFE, 130)


def test_flight_out_of_the_workspace_fails_with_its_report(tmp_path):
    proc, report = _simulate(tmp_path, _mission(tmp_path, "wind_force = [1e6, 0.0, 0.0]\n"))
    assert proc.returncode == EXIT_FLIGHT_FAILED, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "flight failed" in proc.stderr and "left the workspace" in proc.stderr
    failed = _load_strict(report)["tracking"]["failed"]
    assert any(why.startswith("left the workspace at t = ") for why in failed), failed
    assert (tmp_path / "run" / "payload_position.png").is_file()  # the plots were written before the exit


def test_write_json_turns_non_finite_numbers_into_null(tmp_path):
    data = {"nan": float("nan"), "inf": math.inf, "ninf": -math.inf, "ok": 1.5, "np": np.float64("nan"),
            "np32": np.float32(np.inf), "int": np.int64(3), "arr": np.array([1.0, np.nan, np.inf]),
            "nested": [{"t": (np.nan, 2.0)}, np.array([[np.nan], [4.0]])], "flag": np.bool_(True), "s": "nan"}
    path = write_json(tmp_path / "x.json", data)
    text = path.read_text(encoding="utf-8")
    assert "NaN" not in text and "Infinity" not in text
    assert _load_strict(path) == {"nan": None, "inf": None, "ninf": None, "ok": 1.5, "np": None, "np32": None,
                                  "int": 3, "arr": [1.0, None, None], "nested": [{"t": [None, 2.0]}, [[None], [4.0]]],
                                  "flag": True, "s": "nan"}


def test_write_json_refuses_what_json_cannot_hold(tmp_path):
    with pytest.raises(TypeError):
        write_json(tmp_path / "y.json", {"x": object()})
    assert not (tmp_path / "y.json").exists()


def test_diverged_flight_stops_and_is_reported(quick_mission, monkeypatch, tmp_path):
    """A state that turns non-finite ends the in-process loop at that tick; metrics, JSON and plots survive."""
    advance = Plant.advance

    def diverging(self):
        rep = advance(self)
        if self.dynamics.t > 0.195:
            self.state.y[:] = np.nan
        return rep

    monkeypatch.setattr(Plant, "advance", diverging)
    reference = choose_reference(quick_mission, None)
    log = run_closed_loop(quick_mission, reference, duration=1.0)
    rate = quick_mission.spec.controller.rate_hz
    assert len(log.t) == 21 < int(round(rate)) + 1  # stopped at the first non-finite state
    metrics = tracking_metrics(quick_mission, log)
    failed = metrics["tracking"]["failed"]
    assert failed and failed[0] == "diverged (non-finite state) at t = 0.20 s", failed
    assert math.isfinite(metrics["tracking"]["pos_max_m"])  # the figures of the finite part
    _load_strict(write_json(tmp_path / "m.json", metrics))
    from cable_lift_common.flight.plots import write_plots

    assert write_plots(quick_mission, finite_part(log), tmp_path / "plots")
