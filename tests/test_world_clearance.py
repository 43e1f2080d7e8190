"""World clearance against a brute-force reference and against python-fcl."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
from scipy import stats

from cable_lift_common.mission import ForestSpec, generate_forest
from cable_lift_common.so3 import exp_so3
from cable_lift_common.world import Box, World


def random_world(seed: int, n: int = 12, oriented: bool = True) -> World:
    rng = np.random.default_rng(seed)
    boxes = []
    for _ in range(n):
        r = exp_so3(rng.normal(size=3)) if oriented else np.eye(3)
        boxes.append(Box(rng.uniform(2, 18, 3), rng.uniform(0.5, 4, 3), r))
    return World([0, 0, 0], [20, 20, 20], boxes)


def moved(world: World, offset: np.ndarray) -> World:
    """The same world with its workspace and every box translated by offset."""
    return World(world.lower + offset, world.upper + offset,
                 [Box(box.center + offset, box.size, box.rotation) for box in world.boxes])


def brute_force_box_distance(p: np.ndarray, box: Box, n: int = 60) -> float:
    """Signed distance by sampling the six faces densely (independent of the SDF formula)."""
    h = box.size / 2
    g = np.linspace(-1, 1, n)
    u, v = np.meshgrid(g, g)
    pts = []
    for axis in range(3):
        a, b = [i for i in range(3) if i != axis]
        for side in (-1, 1):
            f = np.zeros((u.size, 3))
            f[:, axis] = side * h[axis]
            f[:, a] = u.ravel() * h[a]
            f[:, b] = v.ravel() * h[b]
            pts.append(f)
    surface = box.center + np.concatenate(pts) @ box.rotation.T
    d = np.linalg.norm(surface - p, axis=1).min()
    local = box.rotation.T @ (p - box.center)
    return -d if np.all(np.abs(local) <= h) else d


@pytest.mark.parametrize("seed", range(4))
def test_obstacle_distance_matches_brute_force(seed):
    world = random_world(seed, n=4)
    rng = np.random.default_rng(100 + seed)
    pts = rng.uniform(0, 20, (40, 3))
    ours = world.obstacle_distances(pts)
    for i, p in enumerate(pts):
        for j, box in enumerate(world.boxes):
            ref = brute_force_box_distance(p, box)
            # The nearest face grid point is at most half a cell diagonal from the true closest point,
            # so |ref| exceeds |exact| by at most that, and never falls below it.
            half_cell = np.max(box.size) / 59 * np.sqrt(2) / 2
            assert np.sign(ours[i, j]) == np.sign(ref)
            assert abs(ref) - half_cell - 1e-9 <= abs(ours[i, j]) <= abs(ref) + 1e-9


@pytest.mark.parametrize("seed", range(3))
def test_clearance_matches_fcl_for_outside_points(seed):
    world = random_world(seed)
    objects = [fcl.CollisionObject(fcl.Box(*b.size), fcl.Transform(b.rotation, b.center)) for b in world.boxes]
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 20, (300, 3))
    ours = world.obstacle_clearance(pts)
    probe_r = 1e-4
    checked = 0
    for p, d in zip(pts, ours):
        if d <= 0.01:
            continue
        probe = fcl.CollisionObject(fcl.Sphere(probe_r), fcl.Transform(np.eye(3), p))
        ref = min(fcl.distance(probe, o, fcl.DistanceRequest(), fcl.DistanceResult()) for o in objects) + probe_r
        assert abs(ref - d) < 1e-5
        checked += 1
    assert checked > 100


def test_boundary_clearance_is_signed_distance_to_the_walls():
    w = World([0, 0, 0], [10, 20, 5])
    pts = np.array([[5, 10, 2.5], [1, 10, 2.5], [5, 10, 4.9], [-1, 10, 2.5], [-3, -4, 2.5]])
    assert np.allclose(w.boundary_clearance(pts), [2.5, 1.0, 0.1, -1.0, -5.0])
    assert np.all(np.isinf(w.obstacle_clearance(pts)))


def test_point_query_is_compiled_once_per_world():
    """World.point_query binds the tables into a compiled function once (about 0.25 s) and hands out that one."""
    w = random_world(3)
    query = w.point_query()
    assert w.point_query() is query
    assert query(5.0, 6.0, 7.0) == pytest.approx(w.clearance_at(np.array([5.0, 6.0, 7.0])), abs=1e-12)


def test_compiled_clearance_measures_each_wall_of_an_uneven_workspace():
    """The kernel's boundary term, at points near each of the six walls of a workspace whose sides all differ and
    whose corner is not the origin (in a cube a wall read for another passes), inside and outside."""
    lower, upper = np.array([-3.0, 2.0, 1.0]), np.array([9.0, 7.0, 4.0])
    w = World(lower, upper)
    centre = (lower + upper) / 2
    pts = []
    for axis in range(3):
        for wall in (lower[axis], upper[axis]):
            for offset in (0.3, -0.2):  # inside, outside
                p = centre.copy()
                p[axis] = wall + (offset if wall == lower[axis] else -offset)
                pts.append(p)
    pts = np.array(pts)
    expected = np.tile([0.3, -0.2], 6)
    np.testing.assert_allclose(w.boundary_clearance(pts), expected, atol=1e-12)
    np.testing.assert_allclose(w.clearance(pts), expected, atol=1e-12)
    np.testing.assert_allclose([w.clearance_at(p) for p in pts], expected, atol=1e-12)


def test_nearest_obstacle_closest_point_is_on_the_surface():
    world = random_world(7)
    rng = np.random.default_rng(7)
    for p in rng.uniform(0, 20, (50, 3)):
        near = world.nearest_obstacle(p)
        assert near.index == int(np.argmin(world.obstacle_distances(p)[0]))
        # the closest point is on the surface of that box
        assert abs(world.obstacle_distances(near.closest_point)[0, near.index]) < 1e-9
        if near.signed_distance > 0:
            assert np.isclose(np.linalg.norm(near.closest_point - p), near.signed_distance)


def test_nearest_obstacle_pushes_an_inside_point_out_through_its_nearest_face():
    """From inside a box the closest surface point lies on the nearest face, on the point's own side of the centre:
    for each axis and side, a point 0.1 m within that face of a rotated 2 x 4 x 6 m box."""
    r = exp_so3(np.array([0.3, -0.5, 0.7]))
    box = Box(np.array([10.0, 10.0, 10.0]), np.array([2.0, 4.0, 6.0]), r)
    world = World([0, 0, 0], [20, 20, 20], [box])
    for axis in range(3):
        for side in (-1.0, 1.0):
            local = np.zeros(3)
            local[axis] = side * (box.size[axis] / 2 - 0.1)
            near = world.nearest_obstacle(box.center + r @ local)
            expected = local.copy()
            expected[axis] = side * box.size[axis] / 2
            assert near.signed_distance == pytest.approx(-0.1)
            np.testing.assert_allclose(near.closest_point, box.center + r @ expected, atol=1e-12)


def test_a_segment_through_the_only_box_of_a_world_goes_inside_it():
    """One box is a world with obstacles: a segment through its centre reaches minus its half size, not the walls'
    clearance of its ends (a world without boxes takes that shortcut)."""
    box = Box(np.array([10.0, 10.0, 10.0]), np.array([2.0, 4.0, 6.0]), np.eye(3))
    world = World([0, 0, 0], [20, 20, 20], [box])
    a, b = np.array([5.0, 10.0, 10.0]), np.array([15.0, 10.0, 10.0])
    assert world.segment_clearance(a, b) == pytest.approx(-1.0, abs=1e-9)  # the centre: 1 m inside the x faces


@pytest.mark.parametrize("seed", range(5))
def test_segment_clearance_is_the_minimum_along_the_segment(seed):
    world = random_world(seed)
    rng = np.random.default_rng(seed)
    for _ in range(10):
        a, b = rng.uniform(0, 20, (2, 3))
        exact = world.segment_clearance(a, b)
        t = np.linspace(0, 1, 20001)[:, None]
        sampled = world.clearance(a + t * (b - a)).min()
        step = np.linalg.norm(b - a) / 20000
        assert exact <= sampled + 1e-9
        assert exact >= sampled - step  # clearance is 1-Lipschitz
        # the ends lie on the segment: never above either end's value, not even by the line search's tolerance
        for p, q in ((a, b), (b, a)):
            ends = np.stack([p, q])
            at_ends = min(world.boundary_clearance(ends).min(), world.obstacle_distances(ends).min())
            assert world.segment_clearance(p, q) <= at_ends


@pytest.mark.parametrize("seed", range(3))
def test_segment_clearance_is_the_same_in_a_world_moved_around_the_origin(seed):
    """Moving the world and the segment together changes no clearance, even where the segment crosses the origin
    (its length is |b - a|, whatever a + b is): the missions' worlds all lie in positive coordinates."""
    world = random_world(seed)
    shift = np.full(3, -10.0)
    centred = moved(world, shift)
    rng = np.random.default_rng(seed)
    for _ in range(10):
        a = rng.uniform(0, 20, 3)
        b = 20.0 - a + rng.normal(scale=0.1, size=3)  # about the mirror of a: a + b near the moved world's origin
        assert centred.segment_clearance(a + shift, b + shift) == pytest.approx(world.segment_clearance(a, b),
                                                                                abs=1e-9)


def test_candidate_grid_is_exact_in_a_sparse_world():
    """Few small boxes far apart in a large workspace: each point's nearest box is far, so the two-level grid's
    block and cell radii decide which boxes its lists keep; every clearance is still the brute-force minimum."""
    rng = np.random.default_rng(8)
    boxes = [Box(rng.uniform(0.0, 100.0, 3), rng.uniform(0.1, 0.5, 3), exp_so3(rng.normal(size=3)))
             for _ in range(40)]
    world = World([0, 0, 0], [100, 100, 100], boxes)
    assert world.clearance_tables.starts.size > 2  # the candidate grid, not one cell
    pts = rng.uniform(-5.0, 105.0, (4000, 3))
    brute = np.minimum(world.obstacle_distances(pts).min(axis=1), world.boundary_clearance(pts))
    np.testing.assert_allclose(world.clearance(pts), brute, atol=1e-12)


def test_a_segment_far_from_every_box_has_the_walls_clearance_of_its_ends():
    """A segment nearer the walls than the one box all along prunes that box (no line search): its clearance is the
    walls' clearance at its nearer end, as in a world without the box."""
    world = World([0, 0, 0], [20, 20, 20], [Box(np.array([16.0, 16.0, 16.0]), np.full(3, 1.0))])
    a, b = np.array([2.0, 3.0, 5.0]), np.array([4.0, 2.5, 9.0])
    assert world.segment_clearance(a, b) == pytest.approx(2.0)  # a: 2 m from x = 0
    assert world.segment_clearance(a, b) == World([0, 0, 0], [20, 20, 20], []).segment_clearance(a, b)


def test_a_one_metre_segment_finds_its_interior_minimum():
    """A segment exactly 1 m long passing over a box: its minimum lies inside, found by the line search (only a
    segment of length 0 keeps its ends' value without one)."""
    world = World([0, 0, 0], [20, 20, 20], [Box(np.array([10.0, 10.0, 5.0]), np.array([0.5, 0.5, 0.5]))])
    a, b = np.array([9.5, 10.0, 8.0]), np.array([10.5, 10.0, 8.0])  # ends 0.25 m beside the box's top edges
    assert world.segment_clearance(a, b) == pytest.approx(2.75, abs=1e-9)  # 8 - (5 + 0.25), over the top face
    assert world.segment_clearance(a, b) < world.clearance(np.stack([a, b])).min() - 1e-3


def test_a_segment_in_a_world_without_boxes_has_the_walls_clearance_of_its_nearer_end():
    """No obstacles: the walls' clearance is concave along a line, so the segment's minimum is at an end."""
    world = World([0, 0, 0], [20, 20, 10], [])
    a, b = np.array([3.0, 10.0, 5.0]), np.array([12.0, 18.5, 7.0])
    assert world.segment_clearance(a, b) == pytest.approx(1.5)  # b: 1.5 m below y = 20
    assert world.segment_clearance(b, a) == world.segment_clearance(a, b)


def test_forest_is_deterministic_and_respects_keep_out():
    spec = ForestSpec(count=60, seed=42, size_min=1.0, size_max=3.0, keep_out=2.0, random_yaw=True)
    keep = [np.array([2.0, 2.0, 5.0]), np.array([18.0, 18.0, 5.0])]
    a = generate_forest(spec, np.zeros(3), np.array([20.0, 20.0, 10.0]), keep)
    b = generate_forest(spec, np.zeros(3), np.array([20.0, 20.0, 10.0]), keep)
    assert len(a) == 60
    assert all(np.array_equal(x.center, y.center) and np.array_equal(x.rotation, y.rotation) for x, y in zip(a, b))
    world = World([0, 0, 0], [20, 20, 10], a)
    assert world.obstacle_clearance(np.array(keep)).min() >= 2.0
    # floating cubes (not on_ground) lie between floor and ceiling, and the draw spans that height
    signs = np.array(list(np.ndindex(2, 2, 2))) * 2.0 - 1.0  # a unit cube's eight corners
    heights = np.array([(c.center + (signs * c.size / 2.0) @ c.rotation.T)[:, 2] for c in a])
    assert heights.min() >= 0.0 and 9.0 < heights.max() <= 10.0
    other = generate_forest(ForestSpec(count=60, seed=43, size_min=1.0, size_max=3.0, keep_out=2.0),
                            np.zeros(3), np.array([20.0, 20.0, 10.0]), keep)
    assert not np.array_equal(a[0].center, other[0].center)
    # random yaws are uniform over a quarter turn, every heading a cube has; without random_yaw, none
    yaws = np.array([np.arctan2(c.rotation[1, 0], c.rotation[0, 0]) for c in a])
    assert np.all((yaws >= 0.0) & (yaws < np.pi / 2))
    assert stats.kstest(yaws, stats.uniform(0.0, np.pi / 2).cdf).pvalue > 0.01
    assert all(np.array_equal(c.rotation, np.eye(3)) for c in other)
    # on_ground: every cube stands on the floor, its bottom face at z = 0
    grounded = generate_forest(ForestSpec(count=30, seed=44, size_min=1.0, size_max=3.0, keep_out=2.0, on_ground=True,
                                          random_yaw=True), np.zeros(3), np.array([20.0, 20.0, 10.0]), keep)
    bottoms = np.array([(c.center + (signs * c.size / 2.0) @ c.rotation.T)[:, 2].min() for c in grounded])
    np.testing.assert_allclose(bottoms, 0.0, atol=1e-12)


@pytest.mark.parametrize("oriented, shift", [(False, 0.0), (True, 0.0), (True, -37.0)])
def test_candidate_grid_is_exact(oriented, shift):
    """After the grid is built, vector and scalar clearance equal the brute-force minimum; also in a world whose
    lower corner is not the origin (the grid's cells are measured from it)."""
    offset = np.array([shift, -0.5 * shift, 2.0 * shift])
    world = moved(random_world(11, n=60, oriented=oriented), offset)
    rng = np.random.default_rng(3)
    assert world.clearance_tables.starts.size > 2  # the candidate grid, not one cell
    pts = offset + np.concatenate([rng.uniform(-2, 22, (3000, 3)),        # some outside the workspace
                                   np.round(rng.uniform(0, 20, (500, 3)))])  # on cell and box borders
    brute = np.minimum(world.obstacle_distances(pts).min(axis=1), world.boundary_clearance(pts))
    assert np.allclose(world.clearance(pts), brute, atol=1e-12)
    scalar = np.array([world.clearance_at(p) for p in pts])
    assert np.allclose(scalar, brute, atol=1e-12)


def test_candidate_grid_is_exact_where_the_nearest_box_changes_inside_a_cell():
    """Many small boxes close together, queried at cell corners and on a fine lattice."""
    rng = np.random.default_rng(5)
    boxes = [Box(rng.uniform(1, 9, 3), rng.uniform(0.1, 0.4, 3), exp_so3(rng.normal(size=3))) for _ in range(80)]
    world = World([0, 0, 0], [10, 10, 10], boxes)
    grid = world.clearance_tables
    assert grid.starts.size > 2
    corners = np.stack(np.meshgrid(*[np.arange(n + 1) * c for n, c in zip(grid.shape, grid.cell)],
                                   indexing="ij"), axis=-1).reshape(-1, 3)
    lattice = rng.uniform(0, 10, (20000, 3))
    pts = np.concatenate([corners, lattice])
    brute = np.minimum(world.obstacle_distances(pts).min(axis=1), world.boundary_clearance(pts))
    assert np.allclose(world.clearance(pts), brute, rtol=0.0, atol=1e-12)  # a wrong candidate list errs by far more


@pytest.mark.parametrize("upper", [[10.0, 10.0, 10.0], [13.0, 7.0, 5.0]])
def test_two_level_candidate_build_lists_what_one_level_over_every_box_lists(upper):
    """The block level only narrows the search: each cell's list equals the one-level list over every box (the
    boxes within nearest + cell diagonal at the cell's centre, world.py's build_tables), block edges included."""
    from cable_lift_common.clearance_kernel import grid_candidates

    rng = np.random.default_rng(8)
    upper = np.array(upper)
    boxes = [Box(rng.uniform(0.5, upper - 0.5), rng.uniform(0.05, 0.3, 3), exp_so3(rng.normal(size=3)))
             for _ in range(120)]
    world = World([0, 0, 0], upper, boxes)
    grid = world.clearance_tables
    assert np.all(grid.shape > 4)  # more than one block along every axis
    centres = world.lower + (np.stack(np.meshgrid(*[np.arange(k) for k in grid.shape], indexing="ij"),
                                      axis=-1).reshape(-1, 3) + 0.5) * grid.cell
    n = len(boxes)
    one_starts, one_list = grid_candidates(grid._replace(starts=np.array([0, n], dtype=np.int64),
                                                         candidates=np.arange(n, dtype=np.int32)),
                                           centres, float(np.linalg.norm(grid.cell)),
                                           np.zeros(len(centres), dtype=np.int64), np.array([0, n], dtype=np.int64),
                                           np.arange(n, dtype=np.int32))
    distances = world.obstacle_distances(centres)  # numpy's signed distances, (cells, boxes)
    limit = distances.min(axis=1) + np.linalg.norm(grid.cell)
    for c in range(len(centres)):
        two = set(grid.candidates[grid.starts[c]:grid.starts[c + 1]].tolist())
        assert two == set(one_list[one_starts[c]:one_starts[c + 1]].tolist()), f"cell {c}"
        # and both are the definition itself: no box farther than the nearest + the cell's diagonal
        assert set(np.flatnonzero(distances[c] <= limit[c] - 1e-9)) <= two <= set(
            np.flatnonzero(distances[c] <= limit[c] + 1e-9)), f"cell {c}"


def test_candidate_grid_stays_small_for_thin_workspaces():
    from cable_lift_common.world import _GRID_CELLS, grid_shape

    for upper in ([1000, 1000, 0.001], [1000, 0.01, 0.001], [50, 50, 15]):
        boxes = [Box(np.array([i * 0.03 * upper[0], upper[1] / 2, upper[2] / 2]), np.full(3, 0.001)) for i in range(30)]
        world = World([0, 0, 0], upper, boxes)
        assert np.prod(grid_shape(world.lower, world.upper)) <= 1.2 * _GRID_CELLS
        assert np.prod(world.clearance_tables.shape) <= 1.2 * _GRID_CELLS


def test_prepare_queries_builds_the_tables_the_queries_use(paper_mission):
    from cable_lift_common.world import World

    fresh = World(paper_mission.world.lower, paper_mission.world.upper, paper_mission.world.boxes)
    assert fresh._tables is None
    fresh.prepare_queries()
    tables = fresh._tables
    assert tables is not None and tables.starts.size > 2
    pts = np.random.default_rng(9).uniform(fresh.lower, fresh.upper, (300, 3))
    brute = np.minimum(fresh.obstacle_distances(pts).min(axis=1), fresh.boundary_clearance(pts))
    assert np.allclose(fresh.clearance(pts), brute, rtol=0.0, atol=1e-12)
    assert fresh.clearance_tables is tables  # built once


def test_candidate_grid_is_exact_in_a_workspace_whose_corner_is_not_the_origin():
    """A workspace from (-30, 5, -2): each axis's cell index uses that axis's own lower corner and cell size."""
    rng = np.random.default_rng(21)
    lower, upper = np.array([-30.0, 5.0, -2.0]), np.array([10.0, 17.0, 9.0])
    boxes = [Box(rng.uniform(lower + 1, upper - 1), rng.uniform(0.3, 2.0, 3), exp_so3(rng.normal(size=3)))
             for _ in range(60)]
    world = World(lower, upper, boxes)
    pts = rng.uniform(lower, upper, size=(400, 3))
    got = world.obstacle_clearance(pts)
    assert world.clearance_tables.starts.size > 2  # the grid, not one cell
    exact = np.array([min(World(lower, upper, [b]).obstacle_clearance(p[None])[0] for b in boxes) for p in pts])
    np.testing.assert_allclose(got, exact, atol=1e-12)


def test_segment_clearance_finds_the_interior_minimum_near_a_single_box():
    """One box under the middle of a segment whose ends are far from it: the minimum is inside the segment."""
    world = World([0, 0, 0], [20, 20, 20], [Box(np.array([10.0, 10.0, 5.0]), np.array([2.0, 2.0, 2.0]))])
    a, b = np.array([2.0, 10.0, 8.0]), np.array([18.0, 10.0, 8.0])
    along = a + np.linspace(0.0, 1.0, 20001)[:, None] * (b - a)
    assert world.segment_clearance(a, b) == pytest.approx(world.clearance(along).min(), abs=1e-6)
    assert world.segment_clearance(a, b) == pytest.approx(2.0, abs=1e-6)  # 8 - (5 + 1)


def test_segment_clearance_takes_points_of_any_shape_that_holds_three_numbers():
    """a and b may be lists, tuples or (1, 3) rows: each is read as one point."""
    world = World([0, 0, 0], [20, 20, 20], [Box(np.array([10.0, 10.0, 5.0]), np.array([2.0, 2.0, 2.0]))])
    flat = world.segment_clearance(np.array([2.0, 10.0, 8.0]), np.array([18.0, 10.0, 8.0]))
    assert world.segment_clearance([2.0, 10.0, 8.0], np.array([[18.0, 10.0, 8.0]])) == flat
    assert world.segment_clearance(np.array([[2.0, 10.0, 8.0]]), (18.0, 10.0, 8.0)) == flat


def test_box_clearance_equals_the_worlds_distance_to_that_box():
    """box_clearance (the forest generator's test, no World built) is the World's signed distance to the box."""
    from cable_lift_common.world import box_clearance

    box = Box(np.array([10.0, 9.0, 5.0]), np.array([4.0, 2.0, 3.0]), exp_so3(np.array([0.2, -0.1, 0.7])))
    points = np.random.default_rng(4).uniform(0.0, 20.0, size=(200, 3))
    world = World([0, 0, 0], [20, 20, 20], [box])
    np.testing.assert_allclose(box_clearance(points, box), world.obstacle_distances(points)[:, 0], atol=1e-12)


def test_occupied_volume_fraction_of_a_known_world():
    """A box of one eighth of the workspace: the Monte Carlo fraction is 0.125 within its sampling error."""
    world = World([0, 0, 0], [10, 10, 10], [Box(np.array([2.5, 2.5, 2.5]), np.array([5.0, 5.0, 5.0]))])
    frac = world.occupied_volume_fraction(samples=40_000, seed=3)
    assert abs(frac - 0.125) < 4 * np.sqrt(0.125 * 0.875 / 40_000)
    full = World([0, 0, 0], [10, 10, 10], [Box(np.array([5.0, 5.0, 5.0]), np.array([12.0, 12.0, 12.0]))])
    assert [full.occupied_volume_fraction(samples=n) for n in (1, 3, 20_001)] == [1.0, 1.0, 1.0]  # every sample
