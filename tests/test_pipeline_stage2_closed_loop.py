"""Stage II's trajectory flown in the closed loop: the planned reference is trackable within the bounds."""

from __future__ import annotations

import json

import pytest
from conftest import MISSIONS, REPO

from cable_lift_common.flight.metrics import fidelity_violations, tracking_metrics
from cable_lift_common.mission import load_mission
from cable_lift_common.trajectory_file import Trajectory
from closed_loop.reference import load_reference
from closed_loop.runner import run_closed_loop
from ground_station.smoothing import smooth_path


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


def _tampered(file, tmp_path, name, **changes):
    """A copy of the trajectory archive with some arrays replaced."""
    import numpy as np

    with np.load(file, allow_pickle=False) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    arrays.update(changes)
    out = tmp_path / name
    np.savez(out, **arrays)
    return out


def test_malformed_reference_files_are_refused(quick_trajectory, tmp_path):
    import numpy as np

    from cable_lift_common.errors import UserError

    mission, file = quick_trajectory
    with np.load(file) as data:
        forces, durations, coef = np.array(data["cable_forces"]), np.array(data["durations"]), np.array(data["coefficients"])
    np.save(tmp_path / "one.npy", np.zeros(3))
    cases = {
        tmp_path / "one.npy": "single array",
        _tampered(file, tmp_path, "two_cables.npz", cable_forces=forces[:, :2]): "plans 2 cables",
        _tampered(file, tmp_path, "zero.npz", durations=np.zeros_like(durations)): "durations positive",
        _tampered(file, tmp_path, "flat.npz", coefficients=coef[..., :2]): "do not form",
        tmp_path: "is a directory",
    }
    for path, message in cases.items():
        with pytest.raises(UserError, match=message):
            load_reference(path, mission)
