"""Stage II parts: time allocation, cone projection, corridor soundness, and the smooth command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cable_lift_common.mission import load_mission
from cable_lift_common.trajectory_file import Trajectory
from ground_station.cli import main
from ground_station.smoothing.corridor import assign_balls, build_corridor, chord_progress
from ground_station.smoothing.timing import (SampleLimits, allocate_durations, cone_contains, project_to_tilt_cone,
                                             segment_time_scales, trapezoid_durations)
from ground_station.smoothing.closed_form import min_derivative_trajectory

from conftest import MISSIONS, REPO

DATA = REPO / "tests" / "data"


def test_trapezoid_total_time() -> None:
    knots = np.array([[0.0, 0, 0], [3.0, 0, 0], [10.0, 0, 0], [20.0, 0, 0]])
    d = trapezoid_durations(knots, v_max=2.0, a_max=1.0)
    assert d.sum() == pytest.approx(20.0 / 2.0 + 2.0 / 1.0)  # L / v + v / a
    assert d[0] == pytest.approx(np.sqrt(2 * 2.0) + 1.0 / 2.0)  # 2 m ramp then 1 m cruise
    short = trapezoid_durations(knots[:2], v_max=2.0, a_max=1.0)  # triangular: 3 m < v^2 / a
    assert short.sum() == pytest.approx(2.0 * np.sqrt(3.0 / 1.0))


def test_cone_projection() -> None:
    rng = np.random.default_rng(5)
    f = rng.normal(size=(2000, 3)) * [10.0, 10.0, 20.0]
    alpha = np.deg2rad(20.0)
    p = project_to_tilt_cone(f, alpha)
    loose = SampleLimits(1.0, 1.0, -np.inf, np.inf, alpha + 1e-9)
    assert np.all(cone_contains(p + [0.0, 0.0, 1e-9], loose))
    inside = cone_contains(f, loose)
    np.testing.assert_allclose(p[inside], f[inside])
    np.testing.assert_allclose(project_to_tilt_cone(p, alpha), p, atol=1e-9)  # idempotent
    # nearest point: no sampled cone point is closer
    g = rng.normal(size=(20000, 3))
    g[:, 2] = np.abs(g[:, 2]) * 3.0
    cone_pts = project_to_tilt_cone(g, alpha) * rng.uniform(0, 40, size=(20000, 1))
    for k in np.flatnonzero(~inside)[:50]:
        assert np.linalg.norm(f[k] - p[k]) <= np.linalg.norm(cone_pts - f[k], axis=1).min() + 1e-9


def test_time_allocation_meets_limits_and_is_tight(paper_mission) -> None:
    w = np.array(json.loads((DATA / "paper_dense_cubes_path.json").read_text())["waypoints"])
    knots = w[build_corridor(paper_mission.world, w, paper_mission.r_min, 0.3).knot_indices]
    lim = SampleLimits(v_max=2.0, a_max=1.0, tension_min=1.0, tension_max=17.0, tilt_max_rad=np.deg2rad(10.0))
    uniform = allocate_durations(knots, lim, 5.0, 3, 60, 9, 5, iterations=0, ratio=10.0)
    durations = allocate_durations(knots, lim, 5.0, 3, 60, 9, 5, iterations=4, ratio=10.0)
    assert durations.sum() < 0.9 * uniform.sum()  # per-segment rescaling shortens the trajectory
    scales = segment_time_scales(min_derivative_trajectory(knots, durations, 9, 5), lim, 5.0, 3, 60)
    assert scales.max() == pytest.approx(1.0, abs=1e-3)  # feasible, and tight on some segment
    poly = min_derivative_trajectory(knots, durations, 9, 5)
    t = np.linspace(0, poly.duration, 20001)
    assert np.linalg.norm(poly.evaluate(t, 1), axis=1).max() <= 2.0 * 1.01
    share = 5.0 * (poly.evaluate(t, 2) + [0.0, 0.0, 9.81]) / 3
    loose = SampleLimits(2.0, 1.0, 1.0 * 0.99, 17.0 * 1.01, lim.tilt_max_rad * 1.01)
    assert np.all(cone_contains(share, loose))  # holds at its samples, to 1 % on another grid
    faster = min_derivative_trajectory(knots, durations * 0.95, 9, 5)
    assert segment_time_scales(faster, lim, 5.0, 3, 60).max() > 1.0


def test_time_allocation_never_worse_than_uniform() -> None:
    knots = np.array([[0.0, 0, 5], [5.0, 3, 6], [10.0, 0, 5], [15.0, 4, 5], [30.0, 4, 5]])
    lim = SampleLimits(v_max=2.0, a_max=1.0, tension_min=1.0, tension_max=17.0, tilt_max_rad=np.deg2rad(5.0))
    uniform = allocate_durations(knots, lim, 5.0, 3, 60, 9, 5, iterations=0, ratio=10.0)
    assert allocate_durations(knots, lim, 5.0, 3, 60, 9, 5, iterations=6, ratio=10.0).sum() <= uniform.sum()


def test_corridor_balls_are_safe(paper_mission) -> None:
    d = json.loads((DATA / "paper_dense_cubes_path.json").read_text())
    w = np.array(d["waypoints"])
    m = paper_mission
    cor = build_corridor(m.world, w, m.r_min, 0.3)
    assert cor.knot_indices[0] == 0 and cor.knot_indices[-1] == len(w) - 1
    assert np.all(np.diff(cor.knot_indices) > 0) and len(cor.knot_indices) < len(w)
    for c, r in zip(cor.centres, cor.radii):
        np.testing.assert_allclose(m.world.clearance(c) - m.r_min, r)
    # any point inside an assigned ball keeps clearance >= r_min, under both assignment rules
    rng = np.random.default_rng(2)
    knots = w[cor.knot_indices]
    seg = np.repeat(np.arange(len(knots) - 1), 5)
    tau = np.tile(np.arange(5) / 5.0, len(knots) - 1)
    reference = chord_progress(knots, seg, tau, 9, 5)
    pts = reference + rng.normal(scale=0.3, size=reference.shape)
    for conservative in (False, True):
        room = (m.world.clearance(reference) - m.r_min, m.world.clearance(pts) - m.r_min)
        centre, radius = assign_balls(cor, reference, pts, room, seg, tau, 0.1, 0.05, conservative)
        assert np.all(radius > 0.0)
        if conservative:  # the stop-at-knots reference lies in its (margin-reduced) ball
            assert np.all(np.linalg.norm(reference - centre, axis=1) <= radius + 1e-12)
        np.testing.assert_array_equal(centre[tau == 0], knots[seg[tau == 0]])  # pinned knots
        dirs = rng.normal(size=pts.shape)
        inside = (centre + dirs / np.linalg.norm(dirs, axis=1)[:, None] * radius[:, None] * 0.999)[tau > 0]
        assert np.all(m.world.clearance(inside) >= m.r_min - 1e-9)


def test_smooth_command(tmp_path, capsys) -> None:
    out, js = tmp_path / "run", tmp_path / "s.json"
    rc = main(["smooth", str(MISSIONS / "quick_small.toml"), "--path", str(DATA / "quick_small_path.json"),
               "--out", str(out), "--json", str(js)])
    assert rc == 0
    s = json.loads(js.read_text())["stage2"]
    assert s["verified"] is True and s["status"] == "optimal"
    traj = Trajectory.load(out / "trajectory.npz")
    assert traj.duration == pytest.approx(s["duration_s"])
    assert traj.header["mission"] == "quick_small"
    assert main(["smooth", str(MISSIONS / "quick_small.toml"), "--path", str(tmp_path / "missing.json")]) == 2


def test_smooth_command_refuses_foreign_tube(tmp_path, capsys) -> None:
    """A path planned in another world (radii above this world's clearance) is bad input, exit 2."""
    bad = tmp_path / "p.json"
    bad.write_text((DATA / "paper_dense_cubes_path.json").read_text())
    m = load_mission(MISSIONS / "quick_small.toml")
    assert m.name == "quick_small"
    rc = main(["smooth", str(MISSIONS / "quick_small.toml"), "--path", str(bad), "--out", str(tmp_path / "o")])
    assert rc == 2
    assert "error:" in capsys.readouterr().err


def test_smooth_command_no_solution_exit_3(tmp_path, capsys) -> None:
    """An infeasible program reaches the user as one paragraph naming what to relax, exit code 3."""
    mission = tmp_path / "narrow.toml"
    mission.write_text((MISSIONS / "quick_small.toml").read_text() + "\n[smoother]\ntime_scale = 0.3\n"
                       "max_attempts = 1\n")
    rc = main(["smooth", str(mission), "--path", str(DATA / "quick_small_path.json"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 3
    assert "To relax" in err and "time_scale" in err and "Traceback" not in err
