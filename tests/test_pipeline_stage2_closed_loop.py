"""Stage II's trajectory flown in the closed loop: the planned reference is trackable within the bounds."""

from __future__ import annotations

import json

import pytest

from cable_lift_common.mission import load_mission
from cable_lift_common.trajectory_file import Trajectory
from closed_loop.metrics import fidelity_violations, tracking_metrics
from closed_loop.reference import load_reference
from closed_loop.runner import run_closed_loop
from ground_station.smoothing import smooth_path

from conftest import MISSIONS, REPO


@pytest.fixture(scope="module")
def quick_trajectory(tmp_path_factory):
    """Stage II on the quick mission's fixture tube, written to and read back from trajectory.npz."""
    mission = load_mission(MISSIONS / "quick_small.toml")
    path = json.loads((REPO / "tests" / "data" / "quick_small_path.json").read_text())
    out = tmp_path_factory.mktemp("stage2")
    result = smooth_path(mission, path["waypoints"], path["radii"], out_dir=out)
    assert result.summary()["verified"] is True
    return mission, out / "trajectory.npz"


def test_stage2_trajectory_is_tracked_within_the_fidelity_bounds(quick_trajectory):
    mission, file = quick_trajectory
    reference = load_reference(file, mission)
    assert isinstance(reference, Trajectory)
    log = run_closed_loop(mission, reference)
    metrics = tracking_metrics(mission, log)
    assert fidelity_violations(mission, metrics) == []
    assert metrics["tracking"]["collision_free"] is True
    assert metrics["sim_time_s"] >= reference.duration


def test_reference_planned_for_another_mission_is_refused(quick_trajectory):
    from cable_lift_common.errors import UserError

    _, file = quick_trajectory
    with pytest.raises(UserError, match="planned for mission 'quick_small'"):
        load_reference(file, load_mission(MISSIONS / "narrow_gap.toml"))
