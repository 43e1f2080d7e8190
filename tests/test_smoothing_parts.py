"""Stage II parts: time allocation, cone projection, corridor soundness, and the smooth command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import MISSIONS, REPO

from cable_lift_common.mission import load_mission, straight_line_time
from cable_lift_common.system_model import E3, GRAVITY
from cable_lift_common.trajectory_file import Trajectory
from ground_station.cli import main
from ground_station.smoothing import timing as timing_module
from ground_station.smoothing.basis import segment_samples
from ground_station.smoothing.closed_form import min_derivative_trajectory
from ground_station.smoothing.corridor import Corridor, assign_balls, build_corridor
from ground_station.smoothing.pinned_knots import PIN_ROOM, TANGENT_FRACTIONS, pinned_allocation
from ground_station.smoothing.timing import (SampleLimits, allocate_durations, block_max, blocks, cone_contains,
                                             limit_ratio, paper_durations, project_to_tilt_cone, segment_time_scales,
                                             trapezoid_durations)

DATA = REPO / "tests" / "data"


def test_trapezoid_total_time() -> None:
    knots = np.array([[0.0, 0, 0], [3.0, 0, 0], [10.0, 0, 0], [20.0, 0, 0]])
    d = trapezoid_durations(knots, v_max=2.0, a_max=1.0)
    assert d.sum() == pytest.approx(20.0 / 2.0 + 2.0 / 1.0)  # L / v + v / a
    assert d[0] == pytest.approx(np.sqrt(2 * 2.0) + 1.0 / 2.0)  # 2 m ramp then 1 m cruise
    short = trapezoid_durations(knots[:2], v_max=2.0, a_max=1.0)  # triangular: 3 m < v^2 / a
    assert short.sum() == pytest.approx(2.0 * np.sqrt(3.0 / 1.0))


@pytest.mark.parametrize("v_max, a_max", [(1.0, 2.5), (1.3, 0.35)])
def test_trapezoid_total_is_the_closed_form_to_the_last_bits(v_max: float, a_max: float) -> None:
    """The last knot's time is 2 v / a + (L - v^2 / a) / v, set, not read off the braking branch, whose square root
    of a difference that rounds to a few 1e-16 put 5e-9 to 4e-8 s of error there for these limits."""
    knots = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    d = trapezoid_durations(knots, v_max=v_max, a_max=a_max)
    assert abs(d.sum() - (2.0 * v_max / a_max + (10.0 - v_max**2 / a_max) / v_max)) < 1e-12


@pytest.mark.parametrize("length", [10.0, 2.0])  # trapezoid (2.5 m ramps), triangle (v peaks at sqrt(1.6) m/s)
def test_trapezoid_times_at_knots_in_every_phase(length: float) -> None:
    """Each knot's time is that of the rest-to-rest profile at its arc length, written out here: sqrt(2 x / a) while
    speeding up, then cruising at v_peak, then T - sqrt(2 (L - x) / a) while braking (knots in all three). a_max is
    not 1, so a ramp's time v / a and its v * a differ."""
    v_max, a_max = 2.0, 0.8
    v_peak = min(v_max, np.sqrt(a_max * length))
    ramp = v_peak**2 / (2.0 * a_max)
    total = 2.0 * v_peak / a_max + (length - 2.0 * ramp) / v_peak
    x = length * np.array([0.0, 0.05, 0.15, 0.5, 0.85, 0.9, 0.95, 1.0])
    path = np.column_stack([x, 0.5 * x, np.zeros_like(x)]) / np.sqrt(1.25)  # arc length x along a slanted line

    def time_at(s: float) -> float:
        if s <= ramp:
            return np.sqrt(2.0 * s / a_max)
        if s >= length - ramp:
            return total - np.sqrt(2.0 * (length - s) / a_max)
        return v_peak / a_max + (s - ramp) / v_peak

    expected = np.diff([time_at(s) for s in x])
    np.testing.assert_allclose(trapezoid_durations(path, v_max, a_max), expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("length", [0.5, 3.0, 5.0, 12.0, 100.0])  # v^2 / a = 5 m: triangles, the joint, trapezoids
def test_the_missions_flight_time_bound_is_the_smoothers_trapezoid_on_the_straight_line(length: float) -> None:
    """mission.straight_line_time, which sizes a flight before it is planned, is the rest-to-rest profile the
    smoother times a path with, here on a straight two-knot line at v_max = 2 m/s, a_max = 0.8 m/s^2."""
    knots = np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]])
    assert straight_line_time(length, 2.0, 0.8) == pytest.approx(trapezoid_durations(knots, 2.0, 0.8).sum(),
                                                                 rel=1e-12)


@pytest.mark.parametrize("alpha_deg", [20.0, 60.0])  # narrower and wider than 45 deg: the polar cone's test differs
def test_cone_projection(alpha_deg: float) -> None:
    rng = np.random.default_rng(5)
    f = rng.normal(size=(2000, 3)) * [10.0, 10.0, 20.0]
    alpha = np.deg2rad(alpha_deg)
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


def test_the_papers_allocation_is_each_chord_over_v_ref() -> None:
    """time_allocation = "paper" (Table I): T_s = |chord_s| / v_ref, at a v_ref other than 1 m/s."""
    knots = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 2.5]])
    np.testing.assert_allclose(paper_durations(knots, 2.0), [2.5, 1.25], rtol=1e-15)


def _count_scale_evaluations(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """A list that grows by one at each segment_time_scales call allocate_durations makes."""
    calls: list[int] = []
    real = timing_module.segment_time_scales
    monkeypatch.setattr(timing_module, "segment_time_scales", lambda *a, **k: calls.append(1) or real(*a, **k))
    return calls


@pytest.mark.parametrize("iterations", [0, 3])
def test_the_allocation_takes_as_many_rescaling_passes_as_asked(monkeypatch, iterations: int) -> None:
    """`iterations` rescaling passes after the first allocation, then one evaluation of the kept one: the segment
    scales are computed iterations + 2 times (on a path whose rescaling does not diverge)."""
    knots = np.array([[0.0, 0.0, 5.0], [4.0, 0.0, 5.0], [4.0, 3.0, 6.0], [9.0, 3.0, 6.0]])
    lim = SampleLimits(v_max=2.0, a_max=1.0, tension_min=1.0, tension_max=30.0, tilt_max_rad=np.deg2rad(20.0))
    calls = _count_scale_evaluations(monkeypatch)
    allocate_durations(knots, lim, 5.0, 3, 20, 9, 5, iterations=iterations, ratio=10.0)
    assert len(calls) == iterations + 2


def test_a_diverging_rescaling_stops_and_keeps_its_best_allocation(monkeypatch) -> None:
    """A 45 m segment after a 0.6 m one (neighbours allowed 100 times apart): the rescaling diverges within a few
    passes. It stops there, spending none of the passes left, and the allocation kept is feasible and tight."""
    knots = np.array([[0.0, 0.0, 5.0], [-3.33, 1.76, 9.52], [-3.28, 1.39, 9.06], [-21.59, 10.19, -31.33]])
    lim = SampleLimits(v_max=2.0, a_max=1.0, tension_min=1.0, tension_max=30.0, tilt_max_rad=np.deg2rad(20.0))
    calls = _count_scale_evaluations(monkeypatch)
    with np.errstate(all="ignore"):
        durations = allocate_durations(knots, lim, 5.0, 3, 20, 9, 5, iterations=8, ratio=100.0)
    assert len(calls) < 8 + 2  # stopped early
    assert np.all(np.isfinite(durations))
    scales = segment_time_scales(min_derivative_trajectory(knots, durations, 9, 5), lim, 5.0, 3, 20)
    assert 1.0 - 1e-3 < scales.max() <= 1.0 + 1e-9  # feasible, and within 0.1 % of a limit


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


def test_segment_time_scales_put_every_sample_in_the_cone_with_no_slack() -> None:
    """With speed and acceleration loose, each segment's scale is where its worst sample's share r_k / n_C meets
    the cone: every sample of the segment lies inside at alpha_s, and one lies outside 1e-6 below it."""
    knots = np.array([[0.0, 0, 5], [5.0, 3, 6], [10.0, 0, 5], [15.0, 4, 5], [30.0, 4, 5]])
    lim = SampleLimits(v_max=100.0, a_max=100.0, tension_min=1.0, tension_max=17.0, tilt_max_rad=np.deg2rad(3.0))
    shape = min_derivative_trajectory(knots, np.full(4, 3.0), 9, 5)
    scales = segment_time_scales(shape, lim, 5.0, 3, 40)
    seg, _, t = segment_samples(shape.durations, 40)
    acc = shape.evaluate(t, 2)

    def inside(alpha: np.ndarray) -> np.ndarray:
        return cone_contains(5.0 * (acc / alpha[seg, None] ** 2 + GRAVITY * E3) / 3, lim)

    assert np.all(inside(scales))
    for s in range(len(scales)):
        below = scales.copy()
        below[s] *= 1.0 - 1e-6
        assert not np.all(inside(below)[seg == s]), s


def test_time_allocation_never_worse_than_uniform() -> None:
    knots = np.array([[0.0, 0, 5], [5.0, 3, 6], [10.0, 0, 5], [15.0, 4, 5], [30.0, 4, 5]])
    lim = SampleLimits(v_max=2.0, a_max=1.0, tension_min=1.0, tension_max=17.0, tilt_max_rad=np.deg2rad(5.0))
    uniform = allocate_durations(knots, lim, 5.0, 3, 60, 9, 5, iterations=0, ratio=10.0)
    assert allocate_durations(knots, lim, 5.0, 3, 60, 9, 5, iterations=6, ratio=10.0).sum() <= uniform.sum()


def test_each_block_between_stops_gets_its_own_scale(paper_mission) -> None:
    """With a stop the allocation stretches each side only as far as that side needs: feasible and tight on each
    block (a global stretch would leave the easier block below its limits)."""
    w = np.array(json.loads((DATA / "paper_dense_cubes_path.json").read_text())["waypoints"])
    knots = build_corridor(paper_mission.world, w, paper_mission.r_min, 0.3, max_length=4.0).knots
    lim = SampleLimits(v_max=2.0, a_max=1.0, tension_min=1.0, tension_max=17.0, tilt_max_rad=np.deg2rad(10.0))
    mid = len(knots) // 2
    stops = {0: 0.0, mid: 0.0, len(knots) - 1: 0.0}
    durations = allocate_durations(knots, lim, 5.0, 3, 60, 9, 5, iterations=4, ratio=10.0, pinned=stops)
    scales = segment_time_scales(min_derivative_trajectory(knots, durations, 9, 5, stops), lim, 5.0, 3, 60)
    assert scales[:mid].max() == pytest.approx(1.0, abs=1e-3)
    assert scales[mid:].max() == pytest.approx(1.0, abs=1e-3)
    # a pinned tangent couples the blocks a little: the common last stretch still makes the shape feasible
    moving = {0: 0.0, mid: 0.5, len(knots) - 1: 0.0}
    durations = allocate_durations(knots, lim, 5.0, 3, 60, 9, 5, iterations=4, ratio=10.0, pinned=moving)
    scales = segment_time_scales(min_derivative_trajectory(knots, durations, 9, 5, moving), lim, 5.0, 3, 60)
    assert scales.max() <= 1.0 + 1e-6


def test_knots_are_pinned_only_where_the_moving_shape_leaves_the_tube(paper_mission, tmp_path) -> None:
    """On a tight Stage I tube (paper mission, seed 10) the allocated shape keeps PIN_ROOM at every sample of a
    segment that moves through one of its knots, pinning some knots to do so (slowing before stopping); on a free
    line it pins nothing between the ends."""
    m = paper_mission
    params = m.spec.smoother
    lim = SampleLimits(v_max=2.0, a_max=1.0, tension_min=1.0, tension_max=30.0, tilt_max_rad=np.deg2rad(15.0))
    line = tmp_path / "line.toml"
    line.write_text('name = "line"\nstart = [4.0, 10.0, 5.0]\ngoal = [56.0, 10.0, 5.0]\n[workspace]\n'
                    'lower = [0.0, 0.0, 0.0]\nupper = [60.0, 20.0, 10.0]\n')
    free = load_mission(line)
    cases = ((m, np.array(json.loads((DATA / "paper_tight_turns_path.json").read_text())["waypoints"])),
             (free, np.array([free.start, free.goal])))
    for mission, w in cases:
        knots = build_corridor(mission.world, w, mission.r_min, 0.3, max_length=4.0).knots
        last = len(knots) - 1

        def room(points, mission=mission):
            return mission.world.clearance(points) - mission.r_min

        plan = pinned_allocation(
            knots, lambda pinned, knots=knots: allocate_durations(knots, lim, 5.0, 3, 40, 9, 5, 4, 10.0, pinned),
            lambda d: np.full(len(d), 8), room, 9, 5)
        seg, tau, times = segment_samples(plan.durations, 8)
        clear = room(min_derivative_trajectory(knots, plan.durations, 9, 5, plan.pinned).evaluate(times))
        stops = [k for k, f in plan.pinned.items() if f == 0.0]
        moving = ~(np.isin(seg, stops) & np.isin(seg + 1, stops))
        assert clear[moving].min() >= PIN_ROOM and clear.min() >= 0.0
        assert set(plan.pinned.values()) <= set(TANGENT_FRACTIONS)
        if mission is free:
            assert plan.pinned == {0: 0.0, last: 0.0} and plan.rounds == 1
        else:
            assert 2 < len(plan.pinned) < last + 1 and plan.rounds > 1
    assert params.max_segment_length == 4.0


def test_the_knot_nearer_to_the_trouble_is_pinned_first_and_slowed_step_by_step() -> None:
    """A stub world whose only tight spot lies late in segment 1 (near knot 2): knot 2 is pinned at f = 1, then
    0.5, 0.25, 0; once it stops and the spot is still tight, knot 1 follows, and the walk ends with both stopped."""
    knots = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])
    seen = []

    def allocate(pinned):
        seen.append(dict(pinned))
        return np.ones(3)

    def room(points):
        return np.where((points[:, 0] > 1.7) & (points[:, 0] < 1.95), 0.0, 1.0)

    plan = pinned_allocation(knots, allocate, lambda d: np.full(len(d), 8), room, 9, 5)
    assert [p.get(2) for p in seen[1:6]] == [1.0, 0.5, 0.25, 0.0, 0.0] and 1 not in seen[4]
    assert [p.get(1) for p in seen[5:9]] == [1.0, 0.5, 0.25, 0.0]
    assert plan.pinned == {0: 0.0, 1: 0.0, 2: 0.0, 3: 0.0} and plan.rounds == len(seen) == 9


def test_the_deepest_low_sample_of_each_segment_is_found() -> None:
    """Per segment, the index of its smallest value, whatever the order the low samples come in."""
    from ground_station.smoothing.pinned_knots import _deepest_per_segment

    segments = np.array([0, 0, 0, 2, 2, 5])
    values = np.array([0.01, -0.02, 0.0, 0.015, 0.005, 0.01])
    index = np.array([3, 4, 5, 20, 21, 40])
    assert sorted(_deepest_per_segment(segments, values, index).tolist()) == [4, 21, 40]
    assert _deepest_per_segment(segments[:0], values[:0], index[:0]).size == 0


def test_interpolated_forces_balance_the_payload_for_any_number_of_cables() -> None:
    """Four cables: forces linear in time between samples, then an equal share of the residual each, so their sum
    is m0 (a + g e3) at every time (the cable count read from the forces' own axis, not the 3 of a vector)."""
    from ground_station.smoothing.verify import interpolate_forces

    rng = np.random.default_rng(9)
    sample_times = np.array([0.0, 1.0, 2.0])
    forces = rng.normal(size=(3, 4, 3)) + [0.0, 0.0, 12.0]
    times = np.array([0.25, 1.5, 2.0])
    accel = rng.normal(size=(3, 3))
    out = interpolate_forces(sample_times, forces, times, accel, 5.0)
    assert out.shape == (3, 4, 3)
    np.testing.assert_allclose(out.sum(axis=1), 5.0 * (accel + [0.0, 0.0, 9.81]), atol=1e-9)
    linear = 0.75 * forces[0] + 0.25 * forces[1]
    np.testing.assert_allclose(out[0] - linear, np.broadcast_to((out[0] - linear)[0], (4, 3)), atol=1e-12)


def test_corridor_balls_are_safe(paper_mission) -> None:
    d = json.loads((DATA / "paper_dense_cubes_path.json").read_text())
    w = np.array(d["waypoints"])
    m = paper_mission
    cor = build_corridor(m.world, w, m.r_min, 0.3)
    assert cor.knot_indices[0] == 0 and cor.knot_indices[-1] == len(w) - 1
    assert np.all(np.diff(cor.knot_indices) > 0) and len(cor.knot_indices) < len(w)
    np.testing.assert_array_equal(cor.knots, w[cor.knot_indices])  # no chord longer than max_length (inf)
    for c, r in zip(cor.centres, cor.radii):
        np.testing.assert_allclose(m.world.clearance(c) - m.r_min, r)
    for c, a, b in zip(cor.centres, cor.knot_indices[:-1], cor.knot_indices[1:]):  # each segment's own chord:
        chord = c[:len(c) - (b - a + 1)]  # its points, then the tube waypoints a..b it spans
        np.testing.assert_array_equal(c[len(chord):], w[a:b + 1])
        u = (chord - w[a]) @ (w[b] - w[a]) / np.sum((w[b] - w[a]) ** 2)
        assert len(chord) >= 2 and np.all((u > -1e-12) & (u < 1.0 + 1e-12))
        np.testing.assert_allclose(chord, w[a] + u[:, None] * (w[b] - w[a]), atol=1e-9)
    # the reference lies in its (margin-reduced) ball, and any point inside an assigned ball keeps clearance
    # >= r_min, for the stop-at-every-knot reference and for one that moves through the knots
    rng = np.random.default_rng(2)
    knots = cor.knots
    seg = np.repeat(np.arange(len(knots) - 1), 5)
    tau = np.tile(np.arange(5) / 5.0, len(knots) - 1)
    durations = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    t = np.concatenate([[0.0], np.cumsum(durations)])[seg] + tau * durations[seg]
    for pinned in (dict.fromkeys(range(len(knots)), 0.0), {0: 0.0, len(knots) - 1: 0.0}):
        reference = min_derivative_trajectory(knots, durations, 9, 5, pinned).evaluate(t)
        room = m.world.clearance(reference) - m.r_min
        centre, radius = assign_balls(cor, reference, room, seg, tau, 0.1, 0.05)
        held = room >= 0.0
        assert np.all(radius > 0.0)
        assert np.all((np.linalg.norm(reference - centre, axis=1) <= radius + 1e-12)[held])
        np.testing.assert_array_equal(centre[tau == 0], knots[seg[tau == 0]])  # pinned knots
        dirs = rng.normal(size=reference.shape)
        inside = (centre + dirs / np.linalg.norm(dirs, axis=1)[:, None] * radius[:, None] * 0.999)[tau > 0]
        assert np.all(m.world.clearance(inside) >= m.r_min - 1e-9)


def test_a_tight_ball_keeps_half_the_references_room_as_margin() -> None:
    """One segment, one tube ball of radius 1 m about the origin. A sample 0.9 m out has 0.1 m of room in it and
    0.05 m of its own: the tube ball wins, and its radius loses min(margin, half the room), so with a margin of
    0.2 m it is 0.95 m and with 0.01 m it is 0.99 m. A sample at the centre loses the whole margin."""
    cor = Corridor(knot_indices=np.array([0, 1]), knots=np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
                   centres=(np.zeros((1, 3)),), radii=(np.array([1.0]),))
    reference = np.array([[0.9, 0.0, 0.0], [0.0, 0.0, 0.0]])
    room, seg, tau = np.array([0.05, 1.0]), np.zeros(2, dtype=int), np.array([0.5, 0.5])
    for margin, expected in ((0.2, [0.95, 0.8]), (0.01, [0.99, 0.99])):
        centre, radius = assign_balls(cor, reference, room, seg, tau, 0.1, margin)
        np.testing.assert_array_equal(centre, np.zeros((2, 3)))
        np.testing.assert_allclose(radius, expected, rtol=1e-12)


def test_a_knot_sample_keeps_its_knot_as_centre_and_at_least_min_room() -> None:
    """A sample at a knot (tau = 0) is pinned there by the parameterization: its ball is centred on it and at least
    min_room wide, so its constraint is vacuous, even where the only ball holding it is its own 1 cm one."""
    cor = Corridor(knot_indices=np.array([0, 1]), knots=np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]),
                   centres=(np.zeros((1, 3)),), radii=(np.array([1.0]),))
    reference = np.array([[3.0, 0.0, 0.0], [3.0, 0.0, 0.0]])  # 2 m outside the tube ball
    room, seg, tau = np.array([0.01, 0.01]), np.zeros(2, dtype=int), np.array([0.0, 0.5])
    centre, radius = assign_balls(cor, reference, room, seg, tau, 0.1, 0.05)
    np.testing.assert_array_equal(centre, reference)  # both in their own ball
    np.testing.assert_allclose(radius, [0.1, 0.005], rtol=1e-12)  # the knot's min_room; the other's half room


def test_blocks_start_at_every_interior_pinned_knot() -> None:
    """Segments between pinned knots form a block (the ends never start one); block_max is each block's largest."""
    assert blocks(4, {0: 0.0, 1: 0.0, 4: 0.0}).tolist() == [0, 1, 1, 1]
    assert blocks(4, [2, 3]).tolist() == [0, 0, 1, 2] and blocks(4, []).tolist() == [0, 0, 0, 0]
    np.testing.assert_array_equal(block_max(np.array([1.0, 3.0, 2.0, 5.0]), np.array([0, 1, 1, 2])), [1, 3, 3, 5])


@pytest.mark.parametrize("room_m, pins", [(0.025, False), (0.015, True)])
def test_knots_are_pinned_below_2_cm_of_room(room_m: float, pins: bool) -> None:
    """The pinning rule's threshold is docs/design.md's 0.02 m above r_min: a shape with 2.5 cm of room at every
    sample keeps its free knots, one with 1.5 cm pins them (room given directly, so nothing else decides)."""
    lim = SampleLimits(v_max=2.0, a_max=1.0, tension_min=1.0, tension_max=30.0, tilt_max_rad=np.deg2rad(15.0))
    knots = np.array([[0.0, 0.0, 5.0], [4.0, 1.0, 5.0], [8.0, 0.0, 5.5], [12.0, 1.0, 5.0]])
    plan = pinned_allocation(
        knots, lambda pinned: allocate_durations(knots, lim, 5.0, 3, 40, 9, 5, 4, 10.0, pinned),
        lambda d: np.full(len(d), 8), lambda points: np.full(len(points), room_m), 9, 5)
    assert (plan.pinned != {0: 0.0, 3: 0.0}) is pins
    assert (plan.rounds > 1) is pins
    if pins:  # room never comes back: each knot slows, then stops, the far ends of segments included
        assert plan.pinned == {0: 0.0, 1: 0.0, 2: 0.0, 3: 0.0}


def test_limit_ratio_sweeps_both_ways_to_the_first_segment() -> None:
    """Neighbouring durations end within `ratio`: a long last segment lengthens every one before it, the first
    included (the backward sweep), and a long first one those after it (the forward sweep)."""
    np.testing.assert_allclose(limit_ratio([1.0, 1.0, 100.0], 2.0), [25.0, 50.0, 100.0])
    np.testing.assert_allclose(limit_ratio([100.0, 1.0, 1.0], 2.0), [100.0, 50.0, 25.0])


def test_merged_chords_keep_their_room_and_long_ones_are_cut(paper_mission) -> None:
    """Every merged chord keeps clearance >= r_min + room on a 1 mm grid (the sparse check is sound); long chords
    come back as equal collinear pieces no longer than max_length, each with its chord's candidate balls."""
    m = paper_mission
    w = np.array(json.loads((DATA / "paper_dense_cubes_path.json").read_text())["waypoints"])
    cor = build_corridor(m.world, w, m.r_min, 0.3, max_length=2.0)
    way_clear = m.world.clearance(w)
    for a, b in zip(cor.knot_indices[:-1], cor.knot_indices[1:]):
        if b == a + 1:
            continue  # a tube edge, certified by Stage I
        room = min(0.3, 0.5 * (min(way_clear[a], way_clear[b]) - m.r_min))
        pts = w[a] + np.linspace(0.0, 1.0, int(np.linalg.norm(w[b] - w[a]) / 1e-3) + 2)[:, None] * (w[b] - w[a])
        assert m.world.clearance(pts).min() >= m.r_min + room - 1e-9
    lengths = np.linalg.norm(np.diff(cor.knots, axis=0), axis=1)
    assert lengths.max() <= 2.0 + 1e-9 and len(cor.knots) > len(cor.knot_indices)
    assert len(cor.centres) == len(cor.knots) - 1 == len(cor.radii)
    start = 0
    for a, b in zip(cor.knot_indices[:-1], cor.knot_indices[1:]):
        pieces = int(np.ceil(np.linalg.norm(w[b] - w[a]) / 2.0))
        run = cor.knots[start:start + pieces + 1]
        np.testing.assert_allclose(run[[0, -1]], w[[a, b]])
        np.testing.assert_allclose(np.diff(run, axis=0), np.broadcast_to((w[b] - w[a]) / pieces, (pieces, 3)),
                                   atol=1e-12)
        assert all(cor.centres[start + j] is cor.centres[start] for j in range(pieces))
        start += pieces
    assert start == len(cor.knots) - 1


@pytest.mark.parametrize("above", [0.12, 0.012])
def test_a_tight_tube_merges_when_checked_densely(tmp_path, above: float) -> None:
    """Waypoints `above` r_min beside a long wall. At 0.12 m the 0.25 m check step's allowance (0.125 m) alone would
    forbid merging them; the step shrinks to the room (0.06 m), so the straight run is one chord. At 0.012 m the
    room is 0.006 m and the step stops at its 0.01 m floor: 0.006 + 0.005 <= 0.012 still merges (a 0.015 m floor
    would ask for 0.0135)."""
    mission = tmp_path / "wall.toml"
    mission.write_text('name = "wall"\nstart = [20.0, 10.0, 5.0]\ngoal = [40.0, 10.0, 5.0]\n[workspace]\n'
                       'lower = [0.0, 0.0, 0.0]\nupper = [60.0, 20.0, 10.0]\n[[obstacles.box]]\n'
                       'center = [30.0, 3.0, 5.0]\nsize = [50.0, 2.0, 10.0]\n')
    m = load_mission(mission)
    y = 4.0 + m.r_min + above
    w = np.array([[x, y, 5.0] for x in np.linspace(20.0, 40.0, 9)])
    np.testing.assert_allclose(m.world.clearance(w) - m.r_min, above, atol=1e-9)
    corridor = build_corridor(m.world, w, m.r_min, 0.3)
    assert corridor.knot_indices.tolist() == [0, 8]
    # its candidate balls are the chord at the default 0.25 m spacing (81 points over 20 m, ends included), not
    # at the check's step, then the tube's waypoints
    chord = w[0] + np.linspace(0.0, 1.0, 81)[:, None] * (w[8] - w[0])
    np.testing.assert_allclose(corridor.centres[0], np.vstack([chord, w]), atol=1e-12)
    np.testing.assert_allclose(corridor.radii[0], m.world.clearance(np.vstack([chord, w])) - m.r_min, atol=1e-12)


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


def test_moment_matrix_maps_each_cable_force_through_its_own_block() -> None:
    """eq:M_k_def: (M f)_k = sum_i B_ki f_ik, with f stacked cable by cable (cable i's N samples, then the next);
    generic blocks, so a transposed or misplaced block shows."""
    from ground_station.smoothing.socp import _moment_matrix

    rng = np.random.default_rng(11)
    big_n, nc = 4, 3
    blocks, f = rng.normal(size=(big_n, nc, 3, 3)), rng.normal(size=(nc, big_n, 3))
    expected = np.array([sum(blocks[k, i] @ f[i, k] for i in range(nc)) for k in range(big_n)])
    np.testing.assert_allclose(_moment_matrix(blocks) @ f.ravel(), expected.ravel(), rtol=1e-12, atol=1e-12)


def test_stop_and_go_durations_put_the_peak_speed_exactly_at_v_max(quick_mission) -> None:
    """A chord whose speed bound binds (a_max large) is flown from rest to rest with its peak speed exactly v_max:
    the smoothstep's peak rate is found on a grid that holds tau = 1/2, where it lies."""
    from cable_lift_common.trajectory_file import derivative_rows
    from ground_station.smoothing.hermite import hermite_columns
    from ground_station.smoothing.timing import stop_and_go_durations

    sm = quick_mission.spec.smoother
    degree, r, v_max = sm.poly_degree, sm.derivative_order, 2.0
    lengths = np.array([3.0, 0.7])
    durations = stop_and_go_durations(lengths, v_max, 100.0, degree, r)
    rate = derivative_rows(np.linspace(0.0, 1.0, 100_001), degree, 1) @ hermite_columns(degree, r)[1][:, 0]
    np.testing.assert_allclose(lengths * np.abs(rate).max() / durations, v_max, rtol=1e-9)


def test_stop_and_go_durations_put_the_peak_acceleration_at_a_max(quick_mission) -> None:
    """A chord whose acceleration bound binds (v_max large) is flown with its peak acceleration a_max: the time
    grows with the square root of the length, T = sqrt(g2 L / a_max). The peak lies between the 201 grid points
    the function looks at, which find it to 3.4e-5."""
    from cable_lift_common.trajectory_file import derivative_rows
    from ground_station.smoothing.hermite import hermite_columns
    from ground_station.smoothing.timing import stop_and_go_durations

    sm = quick_mission.spec.smoother
    degree, r, a_max = sm.poly_degree, sm.derivative_order, 0.8
    lengths = np.array([3.0, 0.7])
    durations = stop_and_go_durations(lengths, 100.0, a_max, degree, r)
    curve = derivative_rows(np.linspace(0.0, 1.0, 100_001), degree, 2) @ hermite_columns(degree, r)[1][:, 0]
    np.testing.assert_allclose(lengths * np.abs(curve).max() / durations**2, a_max, rtol=1e-4)


def test_a_force_on_the_tilt_cones_surface_is_its_own_projection_to_the_bit() -> None:
    """The cone is closed: a force exactly at tilt_max (horizontal part fz tan(tilt_max), to the bit) comes back
    unchanged, as one inside it does; projecting it as if outside rounds about half of these by an ulp."""
    rng = np.random.default_rng(3)
    for tilt in np.deg2rad(np.linspace(5.0, 40.0, 8)):
        fz = rng.uniform(1.0, 20.0, 30)
        edge = fz * np.tan(tilt)
        zero = np.zeros_like(fz)
        f = np.concatenate([np.stack([edge, zero, fz], axis=1), np.stack([zero, -edge, fz], axis=1)])
        assert np.all(np.linalg.norm(f[:, :2], axis=1) == f[:, 2] * np.tan(tilt))  # on the surface exactly
        np.testing.assert_array_equal(project_to_tilt_cone(f, tilt), f)


def test_project_to_tilt_cone_treats_every_leading_axis_alike() -> None:
    """Forces of shape (N, n_C, 3) project as each (n_C, 3) row alone does: the cone acts on the last axis."""
    rng = np.random.default_rng(12)
    f = rng.normal(size=(5, 3, 3)) * np.array([4.0, 4.0, 1.0]) + np.array([0.0, 0.0, 5.0])
    alpha = np.deg2rad(12.0)
    np.testing.assert_array_equal(project_to_tilt_cone(f, alpha), np.stack([project_to_tilt_cone(r, alpha) for r in f]))


def test_segment_time_scales_refuse_a_cone_that_cannot_hold_the_hover_share() -> None:
    """With tension_max below the hover share m0 g / n_C no stretch is feasible: a clear ValueError, not an endless
    doubling."""
    knots = np.array([[0.0, 0.0, 5.0], [4.0, 0.0, 5.0], [4.0, 3.0, 6.0]])
    shape = min_derivative_trajectory(knots, np.array([3.0, 3.0]), 9, 5)
    lim = SampleLimits(v_max=2.0, a_max=1.0, tension_min=1.0, tension_max=10.0, tilt_max_rad=np.deg2rad(10.0))
    with pytest.raises(ValueError, match="no time scale"):
        segment_time_scales(shape, lim, 5.0, 3, 20)  # hover share 5 * 9.81 / 3 = 16.4 N > 10 N
