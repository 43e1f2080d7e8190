"""Stage I end to end: certified edges (exact clearance and fcl), costs after rewires, determinism, errors."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from cable_lift_common.mission import Mission, load_mission
from cable_lift_common.system_volume import SystemVolume
from ground_station.cli import main
from cable_lift_common.errors import NoSolutionError, UserError
from ground_station.planning import PlanResult, make_planner, plan_path

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


SEALED = Path(__file__).parent / "data" / "sealed_goal.toml"  # a goal inside a closed box


@pytest.fixture(scope="module")
def quick_run(quick_mission: Mission) -> tuple[PlanResult, object]:
    """Enhanced on quick_small for 1500 iterations (anytime), with its planner."""
    params = dataclasses.replace(quick_mission.spec.planner, stop_at_first=False)
    planner = make_planner(quick_mission, params, seed=5, variant="enhanced")
    return planner.run(1500), planner


def _dense(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    n = max(int(np.ceil(np.linalg.norm(b - a) / spacing)), 1)
    return a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)


def test_every_tree_and_path_edge_keeps_clearance_r_min(quick_run, quick_mission: Mission) -> None:
    result, _ = quick_run
    world, r_min = quick_mission.world, quick_mission.r_min
    tree = result.tree
    edges = tree.edges()
    assert len(edges) > 500
    pts = np.concatenate([_dense(tree.positions[i], tree.positions[j], 0.02) for i, j in edges])
    assert world.clearance(pts).min() >= r_min
    worst = min(world.segment_clearance(tree.positions[i], tree.positions[j]) for i, j in edges[::7])
    assert worst >= r_min - 1e-6
    wp = result.waypoints
    assert np.array_equal(wp[0], quick_mission.start) and np.array_equal(wp[-1], quick_mission.goal)
    assert min(world.segment_clearance(a, b) for a, b in zip(wp[:-1], wp[1:])) >= r_min - 1e-6
    # tube radii: each waypoint ball is obstacle-free and consecutive balls overlap by the edge rule
    assert np.all(world.clearance(wp) >= result.radii - 1e-12) and np.all(result.radii > r_min)
    gaps = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    assert np.all(gaps <= result.radii[:-1] + result.radii[1:] - 2 * r_min + 1e-12)


def test_path_clears_the_system_volume_in_fcl(quick_run, quick_mission: Mission) -> None:
    result, _ = quick_run
    volume = SystemVolume(quick_mission.world, quick_mission.system)
    tilt = np.deg2rad(quick_mission.limits.tilt_max_deg)
    rho = quick_mission.system.attach_points
    outward = rho[:, :2] / np.linalg.norm(rho[:, :2], axis=1, keepdims=True)
    tilted = np.column_stack([np.sin(tilt) * outward, np.full(len(rho), np.cos(tilt))])
    vertical = np.tile([0.0, 0.0, 1.0], (len(rho), 1))
    wp = result.waypoints
    samples = np.concatenate([_dense(a, b, 0.1) for a, b in zip(wp[:-1], wp[1:])])
    for x in samples:
        for dirs in (vertical, tilted):
            assert not volume.check(x, np.eye(3), dirs).collides
    tree = result.tree
    for i, j in tree.edges()[::25]:
        for x in _dense(tree.positions[i], tree.positions[j], 0.25):
            assert not volume.check(x, np.eye(3), vertical).collides


def test_stored_costs_equal_recomputed_costs_after_rewires(quick_run) -> None:
    result, planner = quick_run
    assert planner.rewires > 50
    np.testing.assert_allclose(planner.tree.cost[: planner.tree.size], planner.tree.recomputed_costs(),
                               rtol=1e-12, atol=1e-9)
    assert result.metrics["final_cost"] == pytest.approx(planner.tree.recomputed_costs()[planner.goal_index])


def test_metrics_are_consistent(quick_run, quick_mission: Mission) -> None:
    result, _ = quick_run
    m = result.metrics
    assert m["success"] and m["iterations"] == m["samples"] == 1500
    assert m["nodes"] == len(result.tree.positions) == m["nodes_added"] + 2  # the root, the added nodes, the goal
    assert m["effective_sampling_ratio"] == m["samples_added"] / m["samples"]
    assert m["path_length_ratio"] == pytest.approx(m["path_length_m"] / np.linalg.norm(
        quick_mission.goal - quick_mission.start))
    assert 0 < m["iteration_first"] <= m["iterations"] and m["t_first_s"] <= m["setup_s"] + m["time_s"]
    assert m["path_length_m"] <= m["first_path_length_m"] + 1e-9  # anytime: never worse than the first


@pytest.mark.parametrize("variant", ["tube", "stube", "aetube", "enhanced"])
def test_same_seed_same_path_bit_for_bit(quick_mission: Mission, variant: str) -> None:
    params = dataclasses.replace(quick_mission.spec.planner, stop_at_first=True)
    a = plan_path(quick_mission, dataclasses.replace(params, variant=variant), seed=11, budget=3000)
    b = plan_path(quick_mission, dataclasses.replace(params, variant=variant), seed=11, budget=3000)
    assert a.waypoints.tobytes() == b.waypoints.tobytes()
    assert a.tree.positions.tobytes() == b.tree.positions.tobytes()
    c = plan_path(quick_mission, dataclasses.replace(params, variant=variant), seed=12, budget=3000)
    assert c.tree.positions.shape != a.tree.positions.shape or not np.array_equal(c.tree.positions, a.tree.positions)


def test_narrow_gap_is_solved() -> None:
    mission = load_mission(MISSIONS / "narrow_gap.toml")
    params = dataclasses.replace(mission.spec.planner, stop_at_first=True)
    result = plan_path(mission, params, seed=0, budget=4000)
    window = result.waypoints[np.argmin(np.abs(result.waypoints[:, 0] - 15.0))]
    assert abs(window[0] - 15.0) < 1.0 and 8.0 < window[1] < 12.0 and 4.0 < window[2] < 8.0
    assert min(mission.world.segment_clearance(a, b)
               for a, b in zip(result.waypoints[:-1], result.waypoints[1:])) >= mission.r_min - 1e-6


def test_sealed_goal_is_unreachable_exit_3(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = SEALED
    with pytest.raises(NoSolutionError, match="found no path"):
        plan_path(load_mission(path), budget=300)
    assert main(["plan", str(path), "--budget", "300", "--out", str(tmp_path / "out")]) == 3
    err = capsys.readouterr().err
    assert "no path" in err and "iterations" in err and "Traceback" not in err


def test_start_without_clearance_is_refused(quick_mission: Mission, tmp_path: Path) -> None:
    bad = dataclasses.replace(quick_mission, spec=dataclasses.replace(quick_mission.spec, start=(1.0, 3.0, 5.0)))
    with pytest.raises(UserError, match="r_min") as exc:
        plan_path(bad)
    assert exc.value.exit_code == 2
    text = (MISSIONS / "quick_small.toml").read_text().replace("start = [3.0, 3.0, 5.0]", "start = [1.0, 3.0, 5.0]")
    path = tmp_path / "bad_start.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["plan", str(path), "--budget", "10"]) == 2


def test_plan_command_writes_path_metrics_and_png(tmp_path: Path) -> None:
    out = tmp_path / "run"
    code = main(["plan", str(MISSIONS / "quick_small.toml"), "--planner", "aetube", "--seed", "3", "--budget", "600",
                 "--out", str(out), "--json", str(tmp_path / "m.json")])
    assert code == 0
    path = json.loads((out / "path.json").read_text())
    assert set(path) == {"waypoints", "radii", "mission", "planner", "seed"}
    assert path["planner"] == "aetube" and path["seed"] == 3 and path["mission"] == "quick_small"
    assert len(path["waypoints"]) == len(path["radii"]) >= 2
    metrics = json.loads((tmp_path / "m.json").read_text())
    stage2 = metrics.pop("stage2")  # plan runs Stage II on the tube too (issue 3: --json adds "stage2")
    assert len(path["waypoints"]) == metrics["shortcut"]["waypoints"], "path.json holds the shortcut path"
    assert metrics == json.loads((out / "metrics.json").read_text())
    assert {"status", "verified", "duration_s", "segments", "compile_time_s", "solve_time_s", "max_speed_mps",
            "max_accel_mps2", "min_tension_n", "max_tension_n", "max_tilt_deg", "min_clearance_m"} <= set(stage2)
    assert stage2["verified"] is True
    assert (out / "trajectory.npz").is_file()
    for key in ("iterations", "samples", "collision_checks", "nodes", "effective_sampling_ratio", "t_first_s",
                "iteration_first", "path_length_m", "path_length_ratio", "turning_angle_sum_rad", "final_cost"):
        assert metrics[key] is not None
    assert (out / "top_view.png").stat().st_size > 10_000


@pytest.mark.slow
def test_paper_world_enhanced_solves_ten_seeds_with_certified_paths(paper_mission: Mission) -> None:
    """The study's budget on the paper's world (slow: about 30 s)."""
    params = dataclasses.replace(paper_mission.spec.planner, stop_at_first=True)
    for seed in range(10):
        result = plan_path(paper_mission, params, seed=seed, budget=20000)
        wp = result.waypoints
        assert min(paper_mission.world.segment_clearance(a, b) for a, b in zip(wp[:-1], wp[1:])) \
            >= paper_mission.r_min - 1e-6


def test_paper_mission_path_has_no_repeated_nodes_and_smooths(paper_mission: Mission) -> None:
    """Seed 0 of the paper mission once planned a node twice (a repeated goal sample); Stage II refused it."""
    from ground_station.smoothing import smooth_path

    result = plan_path(paper_mission, seed=0)
    steps = np.linalg.norm(np.diff(result.waypoints, axis=0), axis=1)
    assert steps.min() > 1e-6
    positions = result.tree.positions
    assert len(np.unique(positions, axis=0)) == len(positions), "no two tree nodes share a centre"
    assert smooth_path(paper_mission, result.waypoints, result.radii).summary()["verified"] is True


def test_shortcut_keeps_a_certified_chain_and_straightens_the_path(paper_mission: Mission) -> None:
    from ground_station.planning.cost import path_length, turning_angle_sum
    from ground_station.planning.shortcut import shortcut_path

    raw = plan_path(paper_mission, seed=2)
    p = paper_mission.spec.planner
    pts, radii, clear = shortcut_path(paper_mission.world, raw.waypoints, paper_mission.r_min, p.r_max,
                                      p.certify_depth)
    assert np.array_equal(pts[0], raw.waypoints[0]) and np.array_equal(pts[-1], raw.waypoints[-1])
    gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.all(gaps <= radii[:-1] + radii[1:] - 2 * paper_mission.r_min + 1e-9), "edge rule on every link"
    assert np.allclose(clear, paper_mission.world.clearance(pts))
    assert min(paper_mission.world.segment_clearance(a, b) for a, b in zip(pts[:-1], pts[1:])) \
        >= paper_mission.r_min - 1e-9
    assert path_length(pts) < path_length(raw.waypoints)
    assert turning_angle_sum(pts) < 0.5 * turning_angle_sum(raw.waypoints)


def test_time_cap_stops_the_search_between_chunks(paper_mission: Mission) -> None:
    from ground_station.planning.tube_rrt import CHUNK

    params = dataclasses.replace(paper_mission.spec.planner, time_limit_s=1e-6, stop_at_first=False)
    result = make_planner(paper_mission, params, seed=0).run(20000)
    assert CHUNK <= result.metrics["iterations"] <= 2 * CHUNK  # one chunk runs, then the cap is seen
    assert not result.success


def test_progress_reports_every_chunk_up_to_the_budget(quick_mission: Mission) -> None:
    params = dataclasses.replace(quick_mission.spec.planner, stop_at_first=False)
    seen: list[tuple[int, int]] = []
    result = make_planner(quick_mission, params, seed=1).run(450, lambda done, total: seen.append((done, total)))
    assert [d for d, _ in seen] == [100, 200, 300, 400] and {t for _, t in seen} == {450}
    assert result.metrics["iterations"] == 450


def test_integer_parameters_and_no_uniform_component_run(quick_mission: Mission) -> None:
    """r_max = 5 (an int, as Python callers may pass) and epsilon_u = 0 (rho = 0 in eq:rho_lower)."""
    params = dataclasses.replace(quick_mission.spec.planner, r_max=5, step=3, epsilon_u=0.0, stop_at_first=True)
    result = make_planner(quick_mission, params, seed=2).run(4000)
    assert result.success
    from ground_station.planning import search

    assert len(search.search.signatures) == 1, "an int parameter must not compile a second kernel"


def test_the_obstacle_densities_are_the_worlds_drawn_once_and_each_seed_stays_reproducible(quick_mission: Mission):
    """The densities cost setup, not search: estimated once per world and process from their own stream, so a seed's
    search is the same bit for bit whichever seeds ran before it in the process."""
    from ground_station.planning.sampling import DENSITY_SEED, Regions, world_densities

    world, params = quick_mission.world, quick_mission.spec.planner
    regions = Regions(world.lower, world.upper, params.regions)
    fresh = Regions(world.lower, world.upper, params.regions).estimate_density(
        lambda x: world.clearance(x) <= 0.0, params.density_samples, np.random.default_rng(DENSITY_SEED))
    first = world_densities(world, regions, params.density_samples)
    assert np.array_equal(first, fresh) and world_densities(world, regions, params.density_samples) is first
    alone = make_planner(quick_mission, params, seed=3).run(3000)
    make_planner(quick_mission, params, seed=7).run(3000)
    again = make_planner(quick_mission, params, seed=3).run(3000)
    assert np.array_equal(alone.waypoints, again.waypoints) and alone.metrics["nodes"] == again.metrics["nodes"]
    assert np.array_equal(make_planner(quick_mission, params, seed=7).regions.density, first)  # every seed's
    wider = Regions(world.lower, world.upper + np.array([0.0, 0.0, 10.0]), params.regions)  # same counts and lower
    wider_fresh = wider.estimate_density(lambda x: world.clearance(x) <= 0.0, params.density_samples,
                                         np.random.default_rng(DENSITY_SEED))
    assert np.array_equal(world_densities(world, wider, params.density_samples), wider_fresh)  # its own, not cached
    assert not np.array_equal(wider_fresh, first)
    higher = Regions(world.lower + np.array([0.0, 0.0, 2.0]), world.upper, params.regions)  # same counts and upper
    higher_fresh = higher.estimate_density(lambda x: world.clearance(x) <= 0.0, params.density_samples,
                                           np.random.default_rng(DENSITY_SEED))
    assert np.array_equal(world_densities(world, higher, params.density_samples), higher_fresh)
    assert not np.array_equal(higher_fresh, first)


def test_a_study_seed_gives_each_planner_the_same_result_in_any_run_order():
    from ground_station.benchmark.study import StudySpec, run_seed

    spec = StudySpec(MISSIONS / "quick_small.toml", seeds=1, budget=3000, time_limit_s=10.0)
    ahead = {r["planner"]: r for r in run_seed(spec, 4)}
    behind = {r["planner"]: r for r in run_seed(dataclasses.replace(spec, variants=spec.variants[::-1]), 4)}
    for name, run in ahead.items():
        other = behind[name]
        assert np.array_equal(run["waypoints"], other["waypoints"]), name
        untimed = [k for k, v in run.items() if not k.endswith("_s") and k != "iterations_per_s"
                   and not isinstance(v, np.ndarray) and k != "tree"]
        assert {k: run[k] for k in untimed} == {k: other[k] for k in untimed}, name
