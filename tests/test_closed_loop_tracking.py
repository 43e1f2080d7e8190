"""Closed loop in one process: fidelity bounds on a short reference, convergence from an initial error, CLI."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import MISSIONS, REPO, SHORT

from cable_lift_common.analytic_reference import AnalyticReference, Arc, straight_toward
from cable_lift_common.flight.metrics import (
    cable_config_errors,
    fidelity_violations,
    tracking_metrics,
    uav_config_errors,
)
from cable_lift_common.reference import PayloadSetpoint
from closed_loop.runner import run_closed_loop


def _with_simulation(mission, **changes):
    sim = dataclasses.replace(mission.spec.simulation, **changes)
    return dataclasses.replace(mission, spec=dataclasses.replace(mission.spec, simulation=sim))


@pytest.fixture(scope="module")
def short_reference(paper_mission):
    """The collision-free first metres of the line from the paper's tracking start toward its goal."""
    m = paper_mission
    leg = straight_toward(m.tracking_start, m.goal, m.world, m.r_min, 4.0)
    assert leg.length > 2.5
    return AnalyticReference([leg], m.system, m.limits.v_max, m.limits.a_max)


def test_short_reference_meets_fidelity_bounds(paper_mission, short_reference):
    mission = _with_simulation(paper_mission, settle_time_s=1.0)
    log = run_closed_loop(mission, short_reference)
    metrics = tracking_metrics(mission, log)
    assert fidelity_violations(mission, metrics) == []
    assert metrics["sim_time_s"] == pytest.approx(short_reference.duration + 1.0, abs=0.011)
    # the reference was flown, not skipped
    assert np.linalg.norm(log.position[-1] - log.position[0]) > 2.5


def test_arc_reference_tracks_with_centripetal_load(paper_mission):
    p0 = paper_mission.tracking_start
    arc = Arc(p0 - np.array([2.0, 0.0, 0.0]), 2.0, 0.0, np.pi / 2)
    ref = AnalyticReference([arc], paper_mission.system, paper_mission.limits.v_max, paper_mission.limits.a_max)
    log = run_closed_loop(_with_simulation(paper_mission, settle_time_s=0.5), ref)
    e = np.linalg.norm(log.position - log.ref_position, axis=1)
    assert np.sqrt(np.mean(e**2)) < 0.05 and e.max() < 0.15
    assert log.slack_events == 0


def test_converges_from_initial_error(paper_mission, short_reference):
    """0.5 m payload offset and 15 deg per cable: configuration errors below 1e-3 within 3 s."""
    mission = _with_simulation(paper_mission, initial_position_error=(0.5, 0.0, 0.0), initial_cable_error_deg=15.0)
    log = run_closed_loop(mission, short_reference, duration=4.0)
    cable, uav = cable_config_errors(log), uav_config_errors(log)
    assert cable[0].max() > 0.02  # it did start with a large error (15 deg is 0.034)
    after = log.t >= 3.0
    assert cable[after].max() < 1e-3
    assert uav[after].max() < 1e-3
    assert log.slack_events == 0


CLOSED_LOOP_PLOTS = {"cable_config_errors.png", "payload_attitude.png", "payload_position.png",
                     "swing_tension.png", "trajectory_views.png", "uav_config_errors.png"}


@pytest.mark.parametrize("source", [[], ["--analytic"]], ids=["planned", "analytic"])
def test_cli_writes_the_issue_json_keys(tmp_path, source):
    out, js = tmp_path / "plots", tmp_path / "m.json"
    proc = subprocess.run([sys.executable, "-m", "ground_station.cli", "simulate", str(SHORT), *source, "--json",
                           str(js), "--out", str(out)], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr  # a normal flight: exit 0, no failure (tests/test_failed_flights.py)
    data = json.loads(js.read_text(), parse_constant=lambda token: pytest.fail(f"the JSON holds {token}"))
    assert set(data) == {"tracking", "sim_time_s", "wall_time_s", "real_time_factor"}
    assert set(data["tracking"]) == {"pos_rms_m", "pos_max_m", "att_rms_deg", "att_max_deg", "min_tension_n",
                                     "max_tension_n", "max_swing_deg", "slack_events", "collision_free",
                                     "final_pos_err_m", "failed"}
    assert data["tracking"]["collision_free"] is True and data["tracking"]["failed"] == []
    pngs = {p.name for p in out.glob("*.png")}
    if source:  # the analytic reference: only the closed loop's plots
        assert pngs == CLOSED_LOOP_PLOTS
    else:  # planned first: Stage I and Stage II outputs are in the same run directory
        assert CLOSED_LOOP_PLOTS < pngs and "top_view.png" in pngs
        assert (out / "trajectory.npz").is_file() and (out / "path.json").is_file()


@pytest.mark.parametrize("command", [["closed_loop"], ["ground_station.cli", "simulate"]])
@pytest.mark.parametrize("content, message", [(None, "not found"),
                                              (b"not an npz", "is not a Stage II trajectory file")])
def test_bad_reference_file_is_refused_clearly(tmp_path, command, content, message):
    ref = tmp_path / "t.npz"
    if content is not None:
        ref.write_bytes(content)
    proc = subprocess.run([sys.executable, "-m", *command, str(MISSIONS / "quick_small.toml"), "--reference",
                           str(ref), "--out", str(tmp_path / "out")], cwd=REPO, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count(message) == 1
    assert "Traceback" not in proc.stderr


def test_integral_action_rejects_steady_wind(paper_mission):
    """Hover in a steady 3 N wind: the integral removes the PD's static offset (about 0.2 m)."""
    p0 = paper_mission.tracking_start
    ref = AnalyticReference([straight_toward(p0, p0 + np.array([0.0, 0.0, 0.01]), paper_mission.world, 0.0, 1.0)],
                            paper_mission.system, 2.0, 1.0)
    windy = _with_simulation(paper_mission, wind_force=(3.0, 0.0, 0.0))
    finals = {}
    for k_i in (0.0, paper_mission.spec.controller.k_i):
        ctl = dataclasses.replace(windy.spec.controller, k_i=k_i)
        m = dataclasses.replace(windy, spec=dataclasses.replace(windy.spec, controller=ctl))
        log = run_closed_loop(m, ref, duration=15.0)
        finals[k_i] = float(np.linalg.norm(log.position[-1] - log.ref_position[-1]))
    assert finals[0.0] > 0.1
    assert finals[paper_mission.spec.controller.k_i] < 0.02


class _SqueezedHover:
    """Hover with planned cable forces leaning 15 deg outward (same net wrench, internal squeeze)."""

    duration = 0.0

    def __init__(self, mission, tilt_deg: float = 15.0) -> None:
        rho = mission.system.attach_points
        radial = rho[:, :2] / np.linalg.norm(rho[:, :2], axis=1)[:, None]
        tilt = np.deg2rad(tilt_deg)
        dirs = np.column_stack([np.sin(tilt) * radial, np.full(len(rho), np.cos(tilt))])
        weight = mission.system.payload_mass * 9.81
        self.forces = dirs * (weight / len(rho) / np.cos(tilt))
        self.position = mission.tracking_start

    def sample(self, t: float) -> PayloadSetpoint:
        sp = PayloadSetpoint.hover(self.position, np.zeros(len(self.forces)))
        return dataclasses.replace(sp, t=t, cable_forces=self.forces)


@pytest.mark.parametrize("use_planned", [True, False])
def test_planned_forces_set_the_internal_squeeze(paper_mission, use_planned):
    ref = _SqueezedHover(paper_mission)
    ctl = dataclasses.replace(paper_mission.spec.controller, use_planned_forces=use_planned)
    m = dataclasses.replace(paper_mission, spec=dataclasses.replace(paper_mission.spec, controller=ctl))
    log = run_closed_loop(m, ref, duration=8.0)  # starts on the planned (squeezed) cables either way
    planned = ref.forces / np.linalg.norm(ref.forces, axis=1)[:, None]
    final = log.cable_directions[-1]
    assert np.linalg.norm(log.position[-1] - ref.position) < 1e-3
    if use_planned:
        np.testing.assert_allclose(final, planned, atol=1e-3)
    else:  # minimum norm: vertical cables
        np.testing.assert_allclose(final, np.tile([0.0, 0.0, 1.0], (3, 1)), atol=1e-3)


@pytest.mark.slow
def test_paper_mission_default_reference_meets_every_goal(paper_mission):
    """The benchmark case: the analytic stand-in reference on the paper mission, fidelity and convergence."""
    from closed_loop.reference import default_reference

    ref = default_reference(paper_mission)
    assert ref.duration > 30.0
    log = run_closed_loop(paper_mission, ref)
    assert fidelity_violations(paper_mission, tracking_metrics(paper_mission, log)) == []
    mission = _with_simulation(paper_mission, initial_position_error=(0.5, 0.0, 0.0), initial_cable_error_deg=15.0)
    log = run_closed_loop(mission, ref, duration=4.0)
    after = log.t >= 3.0
    assert cable_config_errors(log)[after].max() < 1e-3 and uav_config_errors(log)[after].max() < 1e-3
