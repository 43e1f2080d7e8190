"""Stage II end to end: verified trajectories, force balance, bounds, tight limits, refusals, solver agreement."""

from __future__ import annotations

import dataclasses
import json

import cvxpy as cp
import numpy as np
import pytest

from cable_lift_common.mission import Mission, load_mission
from cable_lift_common.system_model import E3, GRAVITY, hover_equilibrium
from cable_lift_common.errors import EXIT_NO_SOLUTION, NoSolutionError
from ground_station.smoothing import pipeline, smooth_path
from ground_station.smoothing.corridor import build_corridor
from ground_station.smoothing.socp import build_problem
from ground_station.smoothing.timing import trapezoid_durations

from conftest import REPO

DATA = REPO / "tests" / "data"


def _path(name: str) -> tuple[np.ndarray, np.ndarray]:
    d = json.loads((DATA / f"{name}_path.json").read_text())
    return np.array(d["waypoints"]), np.array(d["radii"])


def _with_limits(m: Mission, **limits) -> Mission:
    return dataclasses.replace(m, spec=dataclasses.replace(m.spec, limits=dataclasses.replace(m.spec.limits, **limits)))


@pytest.fixture(scope="module")
def paper_result(paper_mission):
    return smooth_path(paper_mission, *_path("paper_dense_cubes"))


def _recheck_reference(m: Mission, res) -> None:
    """Independent check on the 100 Hz reference the controller will read."""
    s, lim = res.reference.samples, m.limits
    assert np.linalg.norm(s["velocity"], axis=1).max() <= lim.v_max + 1e-9
    assert np.linalg.norm(s["acceleration"], axis=1).max() <= lim.a_max + 1e-9
    f = s["cable_forces"]
    mag = np.linalg.norm(f, axis=2)
    assert mag.max() <= lim.tension_max + 1e-9
    assert f[..., 2].min() >= lim.tension_min - 1e-9
    assert np.degrees(np.arccos(f[..., 2] / mag)).max() <= lim.tilt_max_deg + 1e-9
    # force balance sum_i F_i = m0 (a + g e3) with e3 up: the cables hold the payload up
    required = m.system.payload_mass * (s["acceleration"] + GRAVITY * E3)
    np.testing.assert_allclose(f.sum(axis=1), required, atol=1e-9)
    assert m.world.clearance(s["position"]).min() >= m.r_min - m.limits.clearance_margin - 0.05


def test_paper_mission_verified(paper_mission, paper_result) -> None:
    res = paper_result
    s = res.summary()
    assert list(s)[:12] == ["status", "verified", "duration_s", "segments", "compile_time_s", "solve_time_s",
                            "max_speed_mps", "max_accel_mps2", "min_tension_n", "max_tension_n", "max_tilt_deg",
                            "min_clearance_m"]
    assert s["status"] == cp.OPTIMAL and s["verified"] and s["solver"] == cp.CLARABEL
    assert s["solve_time_s"] > 0.0 and s["compile_time_s"] > 0.0  # Clarabel's own solve time, reported
    assert res.check.ok and s["min_clearance_m"] >= paper_mission.limits.clearance_margin
    np.testing.assert_allclose(res.poly.evaluate(res.poly.knots), res.knots, atol=1e-8)  # knots hit
    np.testing.assert_allclose(res.knots[[0, -1]], [paper_mission.start, paper_mission.goal], atol=1e-9)
    assert s["waypoint_continuity_residual"] < 1e-7  # the paper's A_eq c = b_eq holds
    assert [a["status"] for a in s["attempt_log"]] == [cp.OPTIMAL]
    lim = paper_mission.limits
    bound = np.linalg.norm(np.diff(res.waypoints, axis=0), axis=1).sum() / lim.v_max + lim.v_max / lim.a_max
    assert res.poly.duration <= 1.6 * bound  # issue 14's goal on the paper mission (1.19 x measured)
    _recheck_reference(paper_mission, res)
    json.dumps(s)  # JSON-ready


def _line_mission(tmp_path, smoother: str = "") -> Mission:
    """A 52 m obstacle-free straight line (issue 14's case)."""
    f = tmp_path / "line.toml"
    f.write_text('name = "line"\nstart = [4.0, 10.0, 5.0]\ngoal = [56.0, 10.0, 5.0]\n[workspace]\n'
                 'lower = [0.0, 0.0, 0.0]\nupper = [60.0, 20.0, 10.0]\n' + smoother)
    return load_mission(f)


def test_a_free_straight_line_cruises_near_v_max(tmp_path) -> None:
    """Within 1.3 x the rest-to-rest bound L / v_max + v_max / a_max (one polynomial took 2.3 x), in one attempt."""
    m = _line_mission(tmp_path)
    ends = np.array([m.start, m.goal])
    res = smooth_path(m, ends, m.world.clearance(ends))
    lim = m.limits
    assert res.verified and len(res.attempts) == 1 and res.pinned_knots == {0: 0.0, len(res.knots) - 1: 0.0}
    assert res.poly.duration <= 1.3 * (52.0 / lim.v_max + lim.v_max / lim.a_max)
    assert res.check.max_speed >= 0.9 * lim.v_max
    _recheck_reference(m, res)


def test_the_papers_allocation_flies_every_chord_at_v_ref(tmp_path) -> None:
    """time_allocation = "paper": T_s = chord / v_ref (Table I), so the 52 m line's first attempt takes 52 s at
    1 m/s; the allocation knows no limits, so where the dense check finds one crossed between samples the retries
    stretch it uniformly, and every segment keeps its chord's share of the time."""
    m = _line_mission(tmp_path, '[smoother]\ntime_allocation = "paper"\n')
    ends = np.array([m.start, m.goal])
    res = smooth_path(m, ends, m.world.clearance(ends))
    assert res.verified and res.attempts[0].duration_s == pytest.approx(52.0)
    chords = np.linalg.norm(np.diff(res.knots, axis=0), axis=1)
    np.testing.assert_allclose(res.poly.durations / chords, res.poly.duration / 52.0)
    assert res.poly.duration == pytest.approx(52.0 * 1.25 ** (len(res.attempts) - 1))


def test_force_balance_at_samples(paper_mission, paper_result) -> None:
    res = paper_result
    acc = res.poly.evaluate(res.sample_times, 2)
    residual = res.forces.sum(axis=1) - paper_mission.system.payload_mass * (acc + GRAVITY * E3)
    assert np.abs(residual).max() < 1e-6
    hover = paper_mission.system.payload_mass * GRAVITY
    assert res.forces[0].sum(axis=0) == pytest.approx([0.0, 0.0, hover], abs=1e-6)  # at rest: weight, upwards


@pytest.mark.parametrize("t_u,alpha_u", [(20.0, 15.0), (16.6, 22.0)])
def test_tight_limits_still_solve(paper_mission, t_u, alpha_u) -> None:
    """The issue's tight limits, and T_u 0.25 N above hover where the tension bound binds (Remark 3)."""
    m = _with_limits(paper_mission, tension_max=t_u, tilt_max_deg=alpha_u)
    res = smooth_path(m, *_path("paper_dense_cubes"))
    assert res.verified and res.check.max_tension <= t_u and res.check.max_tilt_deg <= alpha_u
    _recheck_reference(m, res)
    if t_u < 17.0:
        assert res.check.max_tension > t_u - 0.1  # the bound is active


def test_quick_mission_writes_outputs(quick_mission, tmp_path) -> None:
    res = smooth_path(quick_mission, *_path("quick_small"), out_dir=tmp_path)
    assert res.verified
    for key in ("trajectory", "plot_kinematics", "plot_tension", "plot_tilt", "plot_tube"):
        assert (tmp_path / res.files[key].split("/")[-1]).stat().st_size > 1000
    _recheck_reference(quick_mission, res)


def test_hover_tension_refused_before_solving(paper_mission, monkeypatch) -> None:
    def never(*_a, **_k):
        raise AssertionError("solver must not run")

    monkeypatch.setattr(pipeline, "solve_socp", never)
    m = _with_limits(paper_mission, tension_max=10.0)
    with pytest.raises(NoSolutionError, match="below the hover tension per cable") as err:
        smooth_path(m, *_path("paper_dense_cubes"))
    assert err.value.exit_code == EXIT_NO_SOLUTION == 3
    hover = hover_equilibrium(paper_mission.system).tensions.max()
    assert f"{hover:.2f} N" in str(err.value)


@pytest.mark.parametrize("limits,needle", [({"v_max": 0.0}, "must both be positive"),
                                           ({"tension_min": 17.0}, "lower tension_min"),
                                           ({"tilt_max_deg": 90.0}, "between 0 and 90")])
def test_other_physical_prechecks(quick_mission, limits, needle) -> None:
    with pytest.raises(NoSolutionError, match=needle):
        smooth_path(_with_limits(quick_mission, **limits), *_path("quick_small"))


def test_infeasible_reports_bound_to_relax(quick_mission) -> None:
    """Durations far too short and no second attempt: exit 3 naming what to relax."""
    params = dataclasses.replace(quick_mission.spec.smoother, time_scale=0.3, max_attempts=1)
    m = dataclasses.replace(quick_mission, spec=dataclasses.replace(quick_mission.spec, smoother=params))
    with pytest.raises(NoSolutionError, match="To relax: .*smoother.time_scale") as err:
        smooth_path(m, *_path("quick_small"))
    assert err.value.exit_code == 3


def test_long_segment_solves(tmp_path) -> None:
    """A 20 s segment beside short ones (conditioning of normalized time): long chords left uncut."""
    mission_file = tmp_path / "long.toml"
    mission_file.write_text('name = "long"\nstart = [5.0, 10.0, 5.0]\ngoal = [55.0, 10.0, 5.0]\n'
                            "[workspace]\nlower = [0.0, 0.0, 0.0]\nupper = [60.0, 20.0, 10.0]\n"
                            "[smoother]\nmax_segment_length = 1000.0\n")
    m = load_mission(mission_file)
    waypoints = np.array([[5.0, 10.0, 5.0], [7.0, 10.5, 5.0], [52.0, 10.0, 5.0], [55.0, 10.0, 5.0]])
    radii = m.world.clearance(waypoints)
    res = smooth_path(m, waypoints, radii)
    assert res.verified and res.attempts[-1].socp.solver == cp.CLARABEL
    assert res.poly.durations.max() >= 20.0
    _recheck_reference(m, res)


def test_clarabel_matches_scs(quick_mission) -> None:
    m = quick_mission
    params = m.spec.smoother
    waypoints, radii = _path("quick_small")
    corridor = build_corridor(m.world, waypoints[:12], m.r_min, params.knot_slack)
    knots = corridor.knots
    durations = 1.6 * trapezoid_durations(knots, m.limits.v_max, m.limits.a_max)
    lengths = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    per_seg = np.maximum(params.samples_per_segment, np.ceil(lengths / params.sample_spacing)).astype(int)
    inp, _, _ = pipeline.prepare_inputs(m, corridor, durations, per_seg,
                                        pipeline._sample_limits(m, params.limit_margin, params.tilt_margin_deg),
                                        pinned={0: 0.0, len(knots) - 1: 0.0})
    values = {}
    for solver, kw in ((cp.CLARABEL, {}), (cp.SCS, {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200000})):
        problem, delta, _, _ = build_problem(inp, params)
        problem.solve(solver=solver, **kw)
        assert problem.status == cp.OPTIMAL, solver
        values[solver] = (problem.value, np.array(delta.value))
    (v_c, d_c), (v_s, d_s) = values[cp.CLARABEL], values[cp.SCS]
    assert v_s == pytest.approx(v_c, rel=1e-4, abs=1e-4)
    assert np.abs(d_c - d_s).max() < 1e-2


def test_infeasible_first_attempt_falls_back_to_a_verified_trajectory(quick_mission) -> None:
    """Durations far too short: the first program is infeasible; the stop-and-go fallback is verified."""
    params = dataclasses.replace(quick_mission.spec.smoother, time_scale=0.3)
    m = dataclasses.replace(quick_mission, spec=dataclasses.replace(quick_mission.spec, smoother=params))
    res = smooth_path(m, *_path("quick_small"))
    assert res.attempts[0].socp.status == cp.INFEASIBLE
    assert res.verified and len(res.attempts) >= 2
    _recheck_reference(m, res)


def test_tight_zigzag_tube_verified(paper_mission) -> None:
    """A raw RRT zigzag with 0.1 m of room (like a Stage I tube) still gives a verified trajectory."""
    res = smooth_path(paper_mission, *_path("paper_dense_cubes_raw"))
    assert res.verified and res.summary()["waypoint_continuity_residual"] < 1e-7
    _recheck_reference(paper_mission, res)


def test_an_initial_shape_leaving_the_tube_gets_the_reference_corridor_at_the_first_attempt(paper_mission):
    """A Stage I path (paper mission, seed 0 before the planner's densities became the world's) on which the
    closed-form initial shape leaves the tube by up to 3.5 m: its own balls made the first SOCP infeasible."""
    res = smooth_path(paper_mission, *_path("paper_shape_leaves_tube"))
    assert res.verified and len(res.attempts) == 1 and res.attempts[0].socp.status == "optimal"


def test_a_tube_with_tight_turns_slows_at_pinned_knots_in_one_attempt(paper_mission):
    """Stage I's path for paper seed 10: flying through every knot leaves the tube at tight turns (the first SOCP was
    infeasible, then stop-and-go took 3 x the bound); pinned knots slow there instead, in one verified attempt."""
    res = smooth_path(paper_mission, *_path("paper_tight_turns"))
    lim = paper_mission.limits
    bound = np.linalg.norm(np.diff(res.waypoints, axis=0), axis=1).sum() / lim.v_max + lim.v_max / lim.a_max
    assert res.verified and len(res.attempts) == 1 and res.initial_feasible
    assert any(0.0 < f for f in res.pinned_knots.values())  # slowed, not stopped, somewhere
    assert res.poly.duration <= 1.6 * bound
    _recheck_reference(paper_mission, res)
