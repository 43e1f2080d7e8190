"""Unit tests of Stage I's pieces against hand-computed values (softmin, steps, Beta, potential, cost)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cable_lift_common.so3 import exp_so3
from ground_station.planning.cost import CostModel, path_length, turning_angle_sum
from ground_station.planning.extension import (
    ExtensionParams,
    Superquadric,
    adaptive_weight,
    density_step,
    extend,
    softmin,
    superquadric_gradient,
    total_force,
    turn_step,
)
from ground_station.planning.pcg64 import new_stream
from ground_station.planning.sampling import ActiveSampler, Regions, UniformSampler, beta_prior


def test_softmin_hand_values() -> None:
    assert softmin(1.0, 2.0, 8.0) == pytest.approx(1.0 - math.log(1.0 + math.exp(-8.0)) / 8.0, abs=1e-15)
    assert softmin(2.0, 2.0, 8.0) == pytest.approx(2.0 - math.log(2.0) / 8.0, abs=1e-15)
    assert softmin(3.0, 1.0, 8.0) == softmin(1.0, 3.0, 8.0)
    assert softmin(1.0, 50.0, 8.0) == pytest.approx(1.0, abs=1e-12)


def test_turn_step_epsilon_1() -> None:
    assert turn_step(3.0, 0.5, 2.5, 0.0) == pytest.approx(3.0)
    assert turn_step(3.0, 0.5, 2.5, math.pi / 2) == pytest.approx(3.0 * (0.5 + 0.5 * math.exp(-1.25)))
    assert turn_step(3.0, 1.0, 2.5, math.pi) == pytest.approx(3.0)  # tau = 1: no shortening


def test_density_step_epsilon_2_and_projection() -> None:
    assert density_step(3.0, 1.0, 0.5, 0.2, 0.1) == pytest.approx(3.0 * 1.125)  # S = 0.1 / 0.8
    assert density_step(3.0, 1.0, 0.5, 0.2, 0.5) == pytest.approx(3.0 * 0.625)  # S = -0.375
    assert density_step(3.0, 1.0, 0.5, 0.2, 0.9) == pytest.approx(1.5)  # S = -0.875 projected to -0.5
    assert density_step(3.0, 4.0, 0.5, 0.2, 0.0) == pytest.approx(4.5)  # S = 1.0 projected to +0.5


def test_adaptive_weight_alpha() -> None:
    assert adaptive_weight(1.0, 3.0, 2.0, 1.0) == pytest.approx(4.0 / 9.0)
    assert adaptive_weight(3.5, 3.0, 2.0, 1.0) == 0.0  # beyond d0 the field is off
    assert adaptive_weight(0.0, 3.0, 1e9, 1.0) == pytest.approx(1.0)


def test_beta_prior_and_update() -> None:
    a, b = beta_prior(np.array([0.3, 0.0]), 10.0)
    np.testing.assert_allclose(a, [8.0, 11.0])
    np.testing.assert_allclose(b, [4.0, 1.0])
    regions = Regions(np.zeros(3), np.ones(3) * 2, (2, 1, 1))
    regions.density = np.array([0.3, 0.0])
    sampler = ActiveSampler(regions, np.ones(3), epsilon_u=0.0, p_goal=0.0, kappa_p=10.0,
                            stream=new_stream(0))
    s = sampler.sample()
    assert s.region is not None and regions.index_of(s.point) == s.region
    k = s.region
    sampler.update(s, True)
    sampler.update(s, False)
    sampler.update(s, False)
    assert (sampler.alpha[k], sampler.beta[k]) == (a[k] + 1.0, b[k] + 2.0)
    other = 1 - k
    assert (sampler.alpha[other], sampler.beta[other]) == (a[other], b[other])
    # the cached Marsaglia-Tsang constants follow the posterior: d = shape - 1/3, c = 1 / sqrt(9 d), per shape
    for shape, (d, c) in ((sampler.alpha, (0, 1)), (sampler.beta, (2, 3))):
        np.testing.assert_allclose(sampler.state.tsang[:, d], shape - 1.0 / 3.0, rtol=1e-15)
        np.testing.assert_allclose(sampler.state.tsang[:, c], 1.0 / np.sqrt(9.0 * (shape - 1.0 / 3.0)), rtol=1e-15)


def test_uniform_and_region_samples_stay_in_their_boxes_off_the_origin() -> None:
    """In a workspace from (-8, 3, 1): Tube-RRT*'s uniform samples lie in it, and each region sample is a 3-vector
    in its own cell (a box read as upper + lower, or a longer buffer, passes where lower is the origin)."""
    lower, upper = np.array([-8.0, 3.0, 1.0]), np.array([4.0, 9.0, 6.0])
    uniform = UniformSampler(lower, upper, upper - 1.0, p_goal=0.0, stream=new_stream(5))
    points = np.array([uniform.sample().point for _ in range(400)])
    assert np.all(points >= lower) and np.all(points <= upper)
    assert np.all(points.max(axis=0) - points.min(axis=0) > 0.9 * (upper - lower))  # it fills the box
    regions = Regions(lower, upper, (3, 2, 2))
    stream = new_stream(6)
    for k in range(12):
        p = regions.sample_in(k, stream)
        assert p.shape == (3,) and regions.index_of(p) == k


def test_mixture_uniform_and_goal_samples_do_not_update() -> None:
    regions = Regions(np.zeros(3), np.ones(3), (1, 1, 1))
    goal = np.array([0.2, 0.5, 0.7])  # distinct coordinates: the goal sample copies each to its own axis
    all_goal = ActiveSampler(regions, goal, epsilon_u=0.0, p_goal=1.0, kappa_p=1.0, stream=new_stream(1))
    s = all_goal.sample()
    assert s.region is None and np.array_equal(s.point, goal)
    before = all_goal.alpha.copy()
    all_goal.update(s, True)
    assert np.array_equal(all_goal.alpha, before)
    uniform = ActiveSampler(regions, goal, epsilon_u=1.0, p_goal=1.0, kappa_p=1.0, stream=new_stream(1))
    draws = [uniform.sample() for _ in range(200)]
    assert all(d.region is None for d in draws)
    points = np.array([d.point for d in draws])  # the global uniform draw comes first: never the goal, p_g = 1 or not
    assert not any(np.array_equal(p, goal) for p in points) and np.all(points.max(axis=0) - points.min(axis=0) > 0.9)


def test_density_is_the_blocked_fraction_of_each_region() -> None:
    """estimate_density samples each region's own box: two cells along x, the half x > 7.5 blocked, give rho_obs
    0 and 0.5 (Monte Carlo, 4000 points a region)."""
    regions = Regions(np.zeros(3), np.array([10.0, 4.0, 2.0]), (2, 1, 1))
    rho = regions.estimate_density(lambda p: p[:, 0] > 7.5, 4000, np.random.default_rng(1))
    np.testing.assert_allclose(rho, [0.0, 0.5], atol=0.03)


def test_density_draws_independent_points_in_every_region() -> None:
    """Each region gets its own k x samples uniform draws (not one set of offsets shared by every cell): the points
    handed to `blocked` lie in their cells, and no two cells see the same offsets within them."""
    regions = Regions(np.zeros(3), np.array([10.0, 4.0, 2.0]), (2, 2, 1))
    seen: list[np.ndarray] = []
    regions.estimate_density(lambda p: seen.append(p.copy()) or np.zeros(len(p), bool), 300, np.random.default_rng(2))
    pts = np.concatenate(seen).reshape(regions.k, 300, 3)
    offsets = pts - regions.cell_lower[:, None, :]
    assert np.all(offsets >= 0.0) and np.all(offsets <= regions.cell)
    for a in range(regions.k):
        for b in range(a):
            assert not np.allclose(offsets[a], offsets[b])


def test_reserve_grows_the_tree_to_at_least_the_room_asked_for() -> None:
    """Tree.reserve doubles its capacity, or grows to size + room when that is more, keeping the nodes it holds
    and growing the node grid alike."""
    from ground_station.planning.tree import Tree

    model = CostModel(w_l=1.0, w_a=1.0, d_ref=2.3, v_ref=1.0, dt=0.01)
    tree = Tree(np.array([1.0, 2.0, 3.0]), 0.5, 0.5, model, np.zeros(3), np.full(3, 10.0), 1.0, capacity=4)
    capacity = lambda: len(tree.arrays.radius)  # noqa: E731
    tree.reserve(3)  # 1 + 3 fits in 4
    assert capacity() == 4
    tree.reserve(4)
    assert capacity() == 8  # doubled
    tree.reserve(20)
    assert capacity() == 21  # 1 + 20 is more than doubling
    assert tree.size == 1 and np.array_equal(tree.pos[0], [1.0, 2.0, 3.0])
    assert len(tree.grid.next) == capacity()  # the grid links every node slot


def test_edge_cost_from_a_node_takes_its_parent_edge_for_the_turn() -> None:
    """tree.edge_cost_from(i, x): eq:total_cost_taes for the edge node i -> x, turning against i's parent edge, and
    no turning term from the root."""
    from ground_station.planning.tree import NO_PARENT, add_node, edge_cost_from, empty_tree

    model = CostModel(w_l=1.3, w_a=0.7, d_ref=2.3, v_ref=1.1, dt=0.05)
    t = empty_tree(4)
    root = add_node(t, np.array([0.0, 0.0, 0.0]), 1.0, 1.0, NO_PARENT, 0.0)
    a = add_node(t, np.array([2.0, 0.5, 0.0]), 1.0, 1.0, root, 1.0)
    x = np.array([3.0, 2.0, 1.0])
    assert edge_cost_from(model, t, a, x) == pytest.approx(
        model.edge_cost(t.pos[root], t.pos[a], x, np.array([True]))[0], rel=1e-12)
    assert edge_cost_from(model, t, root, x) == pytest.approx(
        model.edge_cost(t.pos[root], t.pos[root], x, np.array([False]))[0], rel=1e-12)


def test_regions_are_the_voronoi_cells_of_their_generators() -> None:
    regions = Regions(np.array([0.0, 0.0, 0.0]), np.array([50.0, 50.0, 15.0]), (5, 4, 2))
    pts = np.random.default_rng(2).uniform(regions.lower, regions.upper, size=(500, 3))
    nearest = np.argmin(np.linalg.norm(pts[:, None] - regions.generators[None], axis=2), axis=1)
    assert [regions.index_of(p) for p in pts] == nearest.tolist()
    corner_cells = {tuple(c): k for k, c in enumerate(regions.cell_lower)}
    top = corner_cells[tuple(regions.upper - regions.cell)]
    assert regions.index_of(regions.upper) == top == regions.k - 1  # the upper corner is in the last cell
    faces = np.array([[50.0, 10.0, 3.0], [7.0, 50.0, 3.0], [7.0, 10.0, 15.0]])  # on each upper face
    nearest = np.argmin(np.linalg.norm(faces[:, None] - regions.generators[None], axis=2), axis=1)
    assert [regions.index_of(p) for p in faces] == nearest.tolist()
    stream = new_stream(3)
    assert all(regions.index_of(regions.sample_in(k, stream)) == k for k in range(regions.k))


def _field(a: float, b: float) -> Superquadric:
    """Two boxes, the first turned about a generic axis (about z alone, R[2, 0] = R[2, 1] = 0 hide a mixed-up
    entry of the gradient's rotation)."""
    return Superquadric.of(centers=np.array([[1.0, 2.0, 3.0], [-2.0, 0.0, 1.0]]),
                        rotations=np.stack([exp_so3(np.array([0.3, -0.5, 0.4])), np.eye(3)]),
                        scales=np.array([[2.0, 1.5, 1.0], [1.0, 1.0, 2.5]]),
                        amplitude=1.3, eta=0.7, a=a, b=b, c_floor=1e-3)


def test_total_force_at_a_generic_point_matches_eq_total_force() -> None:
    """F_tot = k_att (goal - x) - k_rep grad U + F_line, F_line = -k_line (v - (v.l) l), v = x - parent, at a point
    with every coordinate distinct (eq:total_force), near the boxes, where every component of the repulsion counts
    (far from them, at the first point tried, grad U was 1e-17 and a flipped repulsion passed); no line term
    without a parent. Far away the potential itself is nothing: U = A exp(-eta C) / C -> 0."""
    p = ExtensionParams(eps0=1.0, tau=0.5, beta=2.0, softmin_alpha=5.0, d0=3.0, p_e=0.1, k_rep=0.8, k_att=1.7,
                        k_line=0.6, f0=1.0, k_lambda=1.0, s_lambda_max=2.0)
    sq = _field(2.0, 2.0)
    assert sq.potential(np.array([3.1, -1.7, 4.3])) < 1e-15  # C = 53.9 there
    x, goal, parent = np.array([-2.28, 1.11, 2.44]), np.array([9.0, 6.5, -2.2]), np.array([1.2, -3.4, 2.8])
    assert np.abs(p.k_rep * sq.gradient(x)).min() > 0.1
    ell = (x - parent) / np.linalg.norm(x - parent) + np.array([0.1, -0.2, 0.3])
    ell = tuple(ell / np.linalg.norm(ell))
    base = p.k_att * (goal - x) - p.k_rep * sq.gradient(x)
    v, l_ = x - parent, np.array(ell)
    np.testing.assert_allclose(total_force(p, sq, goal, x, True, parent, ell), base - p.k_line * (v - (v @ l_) * l_),
                               rtol=1e-12)
    np.testing.assert_allclose(total_force(p, sq, goal, x, False, parent, ell), base, rtol=1e-12)


def test_superquadric_implicit_hand_values() -> None:
    sq = Superquadric.of(np.zeros((1, 3)), np.eye(3)[None], np.full((1, 3), 2.0), 1.0, 1.0, 2.0, 2.0, 1e-3)
    assert sq.implicit(np.array([4.0, 0.0, 0.0]))[0][0] == pytest.approx(15.0)  # u = (2, 0, 0): 2^4 - 1
    assert sq.implicit(np.array([2.0, 2.0, 2.0]))[0][0] == pytest.approx(2.0)  # (1 + 1)^1 + 1 - 1
    sq12 = Superquadric.of(np.zeros((1, 3)), np.eye(3)[None], np.full((1, 3), 2.0), 1.0, 1.0, 1.0, 2.0, 1e-3)
    assert sq12.implicit(np.array([2.0, 2.0, 0.0]))[0][0] == pytest.approx(math.sqrt(2.0) - 1.0)


@pytest.mark.parametrize("a,b", [(1.0, 2.0), (3.0, 1.5)])
def test_superquadric_gradient_has_no_component_across_a_boxs_symmetry_plane(a: float, b: float) -> None:
    """On a box's own x = 0 or y = 0 plane the general shape's gradient has no component across it (the sign
    factor is 0 there, and |l|^(2b - 1) sign(l) is smooth through 0), and the rest is finite."""
    sq = Superquadric.of(np.zeros((1, 3)), np.eye(3)[None], np.full((1, 3), 2.0), 1.0, 1.0, a, b, 1e-3)
    for x, across in ((np.array([0.0, 3.0, 1.0]), 0), (np.array([2.5, 0.0, -1.0]), 1)):
        _, grad = sq.implicit(x)
        assert grad[0, across] == 0.0 and np.all(np.isfinite(grad)) and np.abs(grad).max() > 0.1, grad
    _, grad = sq.implicit(np.array([0.0, 0.0, 3.0]))  # on the box's z axis (s = 0, and 0^(a/b - 1) for a < b)
    assert grad[0, 0] == grad[0, 1] == 0.0 and np.isfinite(grad[0, 2]) and grad[0, 2] > 0.1, grad


@pytest.mark.parametrize("a,b", [(2.0, 2.0), (1.0, 2.0), (3.0, 1.5)])
def test_superquadric_gradient_matches_finite_differences(a: float, b: float) -> None:
    sq = _field(a, b)
    rng = np.random.default_rng(4)
    checked = 0
    for x in rng.uniform(-6.0, 6.0, size=(200, 3)):
        c, grad_c = sq.implicit(x)
        if c.min() < 0.05:  # the analytic gradient is exact where C is above the floor
            continue
        h = 1e-6
        fd = np.array([(sq.potential(x + h * e) - sq.potential(x - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(sq.gradient(x), fd, rtol=1e-5, atol=1e-8)
        fd_c = np.array([(sq.implicit(x + h * e)[0] - sq.implicit(x - h * e)[0]) / (2 * h) for e in np.eye(3)]).T
        np.testing.assert_allclose(grad_c, fd_c, rtol=1e-5, atol=1e-7 * np.abs(fd_c).max())  # each box, each axis
        checked += 1
    assert checked > 50


def test_turn_energy_and_edge_cost_hand_values() -> None:
    model = CostModel(w_l=1.0, w_a=1.0, d_ref=2.3, v_ref=1.0, dt=0.01)
    pp, p, x = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[1.0, 2.0, 0]])
    # u_in = e1, u_out = e2: |a|^2 = 2 v^2 / dt^2, A_e = |a|^2 dt = 200
    assert model.turn_energy(pp, p, x, np.array([True]))[0] == pytest.approx(200.0)
    assert model.edge_cost(pp, p, x, np.array([True]))[0] == pytest.approx(2.0 / 2.3 + 200.0)
    assert model.edge_cost(pp, p, x, np.array([False]))[0] == pytest.approx(2.0 / 2.3)  # root edge: no turn
    straight = np.array([[3.0, 0, 0]])
    assert model.turn_energy(pp, p, straight, np.array([True]))[0] == pytest.approx(0.0)
    # a zero-length edge (a repeated point) has no direction, so it makes no turn: exactly no turning energy
    assert model.turn_energy(pp, p, p, np.array([True]))[0] == 0.0
    assert model.turn_energy(p, p, x, np.array([True]))[0] == 0.0


def test_edge_cost_at_generic_points_matches_the_formula() -> None:
    """w_L |x - p| / d_ref + w_A (v_ref^2 / dt) (2 - 2 cos(turn)) at points with every coordinate distinct (a mixed-up
    axis in the kernel passes the axis-aligned hand values above)."""
    model = CostModel(w_l=1.3, w_a=0.7, d_ref=2.3, v_ref=1.1, dt=0.05)
    rng = np.random.default_rng(8)
    pp, p, x = (rng.normal(size=(20, 3)) * [3.0, 5.0, 7.0] + [1.0, -2.0, 4.0] for _ in range(3))
    u_in = (p - pp) / np.linalg.norm(p - pp, axis=1)[:, None]
    u_out = (x - p) / np.linalg.norm(x - p, axis=1)[:, None]
    turn = model.v_ref**2 / model.dt * (2.0 - 2.0 * np.einsum("ij,ij->i", u_in, u_out))
    length = np.linalg.norm(x - p, axis=1)
    has = np.arange(20) % 2 == 0
    expected = model.w_l * length / model.d_ref + np.where(has, model.w_a * turn, 0.0)
    np.testing.assert_allclose(model.edge_cost(pp, p, x, has), expected, rtol=1e-12)


def test_path_metrics() -> None:
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1]])
    assert path_length(pts) == pytest.approx(3.0)
    assert turning_angle_sum(pts) == pytest.approx(math.pi)
    assert turning_angle_sum(pts[:3]) == pytest.approx(math.pi / 2)  # one turn: three points are enough
    assert turning_angle_sum(pts[:2]) == 0.0 and path_length(pts[:2]) == pytest.approx(1.0)
    bent = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [1 - 0.5**0.5, 1 + 0.5**0.5, 0]])  # turns of 90 and 45 deg
    assert turning_angle_sum(bent) == pytest.approx(0.75 * math.pi)  # each turn between its own two segments
    straight = np.array([[0.0, 0, 0], [0.1, 0.3, 0.9], [0.2, 0.6, 1.8]])  # its unit segments' dot is 1 + 2e-16
    assert turning_angle_sum(straight) == 0.0  # clipped to 1, not arccos's nan


def test_superquadric_axis_aligned_shortcut_matches_the_general_frames() -> None:
    kw = dict(centers=np.array([[1.0, 2.0, 3.0], [-2.0, 0.0, 1.0]]), rotations=np.stack([np.eye(3)] * 2),
              scales=np.array([[2.0, 1.5, 1.0], [1.0, 1.0, 2.5]]), amplitude=1.3, eta=0.7, a=2.0, b=2.0, c_floor=1e-3)
    x = np.array([3.5, -1.0, 4.0])
    general, fast = Superquadric.of(**kw), Superquadric.of(**kw, axis_aligned=True)
    np.testing.assert_allclose(fast.gradient(x), general.gradient(x), rtol=1e-14)
    np.testing.assert_allclose(fast.implicit(x)[0], general.implicit(x)[0], rtol=1e-14)


def _extension_params(p_e: float) -> ExtensionParams:
    return ExtensionParams(eps0=1.2, tau=0.4, beta=2.0, softmin_alpha=4.0, d0=3.0, p_e=p_e, k_rep=0.8, k_att=1.7,
                           k_line=0.6, f0=1.5, k_lambda=1.0, s_lambda_max=0.5)


def _expected_extension(p, sq: Superquadric, goal, near, parent, d_obs: float, rand, rho_mean: float, rho_k: float,
                        fallback: bool):
    """Algorithm alg:adaptive_expand written out with numpy: forces at the tentative point xi_near + eps0 u_rand
    (eq:standard_rrt_expand), eq:adaptive_direction, then the soft-min step (eq:tree_expand)."""
    r = (rand - near) / np.linalg.norm(rand - near)
    ell = (near - parent) / np.linalg.norm(near - parent)
    d = r
    if not fallback and d_obs < p.d0:
        force = np.array(total_force(p, sq, goal, near + p.eps0 * r, True, parent, tuple(ell)))
        alpha = adaptive_weight(d_obs, p.d0, np.linalg.norm(force), p.f0)
        d = alpha * force / np.linalg.norm(force) + (1.0 - alpha) * r
        d = d / np.linalg.norm(d)
    angle = math.acos(min(max(float(ell @ d), -1.0), 1.0))
    step = softmin(turn_step(p.eps0, p.tau, p.beta, angle),
                   density_step(p.eps0, p.k_lambda, p.s_lambda_max, rho_mean, rho_k), p.softmin_alpha)
    return near + step * d


@pytest.mark.parametrize("fallback, weak", [(False, False), (True, False), (False, True)])
def test_extend_at_a_generic_state_matches_algorithm_adaptive_expand(fallback: bool, weak: bool) -> None:
    """Near an obstacle (d_obs < d0) the direction blends the force at xi_s = xi_near + eps0 u_rand with u_rand;
    when the draw falls at or below p_e it is u_rand alone (eq:fallback_cn). The state is generic: a turn from the
    previous direction, a density step, every coordinate distinct."""
    seed = 7
    draw = np.random.default_rng(seed).random()  # the stream's first draw, the one extend compares with p_e
    p = _extension_params(p_e=draw + 0.01 if fallback else draw - 0.01)
    if weak:  # |F_tot| well below 1 N: its direction still counts
        p = p._replace(k_att=0.02 * p.k_att, k_rep=0.02 * p.k_rep, k_line=0.02 * p.k_line, f0=0.02 * p.f0)
    sq = _field(2.0, 2.0)
    goal, near, parent = np.array([9.0, 6.5, -2.2]), np.array([3.1, -1.7, 4.3]), np.array([2.2, -2.9, 3.6])
    rand, d_obs, rho_mean, rho_k = np.array([4.0, 1.5, 7.9]), 1.1, 0.3, 0.45
    out, probe = np.zeros(3), np.zeros(3)
    extend(p, sq, goal, new_stream(seed), near, True, parent, d_obs, rand, rho_mean, rho_k, probe, out)
    expected = _expected_extension(p, sq, goal, near, parent, d_obs, rand, rho_mean, rho_k, fallback)
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)
    if not fallback:  # the state is one where evaluating the forces at xi_near - eps0 u_rand would show
        mirrored = _expected_extension(p, sq, goal, near, parent, d_obs, rand, rho_mean, rho_k, fallback=True)
        assert np.linalg.norm(out - mirrored) > 1e-3


def _zero_turn_step(p: ExtensionParams, rho_mean: float, rho_k: float) -> float:
    """eq:tree_expand's step with no turn: the soft-min of the zero-angle and the density candidates."""
    return softmin(turn_step(p.eps0, p.tau, p.beta, 0.0),
                   density_step(p.eps0, p.k_lambda, p.s_lambda_max, rho_mean, rho_k), p.softmin_alpha)


def test_extend_straight_on_takes_the_zero_turn_step() -> None:
    """Going straight on, ell . d is 1 + 2^-52 in floating point for this direction (1, 1, 1): the cosine is clamped,
    so the turn angle is 0 and the step the zero-turn soft-min, not NaN."""
    p = _extension_params(p_e=0.1)
    parent, near, rand = np.zeros(3), np.ones(3), np.full(3, 2.0)
    unit = near / math.sqrt(3.0)
    assert unit @ unit > 1.0  # the rounding this test is about
    out, probe = np.zeros(3), np.zeros(3)
    extend(p, _field(2.0, 2.0), np.full(3, 9.0), new_stream(0), near, True, parent, p.d0 + 1.0, rand, 0.3, 0.3,
           probe, out)
    np.testing.assert_allclose(out, near + _zero_turn_step(p, 0.3, 0.3) * unit, rtol=1e-14)


@pytest.mark.parametrize("compiled", [True, False])
def test_extend_from_the_root_takes_the_zero_turn_step(compiled: bool) -> None:
    """The root has no parent: no previous direction, so the turn angle is 0 (eq:tree_expand takes the zero-turn
    soft-min step) toward u_rand, far from obstacles; the same as plain Python, where an unset angle would raise."""
    run = extend if compiled else extend.py_func
    p = _extension_params(p_e=0.1)
    near, rand = np.array([3.1, -1.7, 4.3]), np.array([4.0, 1.5, 7.9])
    out, probe = np.zeros(3), np.zeros(3)
    run(p, _field(2.0, 2.0), np.full(3, 9.0), new_stream(0), near, False, near, p.d0 + 1.0, rand, 0.3, 0.45,
        probe, out)
    np.testing.assert_allclose(out, near + _zero_turn_step(p, 0.3, 0.45) * (rand - near) / np.linalg.norm(rand - near),
                               rtol=1e-14)


@pytest.mark.parametrize("goal_x", [2.0, 10.0 + 1.2])
def test_extend_takes_u_rand_when_the_blend_has_no_direction(goal_x: float) -> None:
    """Only the attraction acts (k_rep = 0) and d_obs = 0 (alpha_obs = 1), u_rand = (1, 0, 0) from xi_near = (10, 10,
    10). Goal behind xi_near on that line, f0 = |F| (alpha_F = 1/2): the force is exactly opposite u_rand and
    eq:adaptive_direction's blend cancels to the zero vector. Goal at xi_s = xi_near + eps0 u_rand: F_tot = 0 and
    eq:potential_direction has none. Either way the step goes along u_rand, not nowhere."""
    p = _extension_params(p_e=-1.0)._replace(k_rep=0.0)
    near, rand, goal = np.array([10.0, 10.0, 10.0]), np.array([15.0, 10.0, 10.0]), np.array([goal_x, 10.0, 10.0])
    assert p.eps0 == 1.2  # the second goal is xi_s
    p = p._replace(f0=abs(p.k_att * (goal[0] - (near[0] + p.eps0))) or p.f0)  # |F| at xi_s, when it is not 0
    out, probe = np.zeros(3), np.zeros(3)
    extend(p, _field(2.0, 2.0), goal, new_stream(0), near, False, near, 0.0, rand, 0.3, 0.3, probe, out)
    np.testing.assert_allclose(out, near + _zero_turn_step(p, 0.3, 0.3) * np.array([1.0, 0.0, 0.0]), rtol=1e-14)


def test_a_far_box_pushes_until_its_exponential_underflows_and_not_before() -> None:
    """The skip of far boxes changes no bit: on a box's x axis the push is tiny but non-zero while eta C < 745
    (exp(-eta C) still a double; eta = 0.7, u = x / 2 = 5.2 to 5.6 gives eta C = 511 to 688) and exactly 0 past it."""
    sq = Superquadric.of(np.zeros((1, 3)), np.eye(3)[None], np.full((1, 3), 2.0), 1.0, 0.7, 2.0, 2.0, 1e-3)
    for u in (5.2, 5.41, 5.6):
        g = superquadric_gradient(sq, np.array([2.0 * u, 0.0, 0.0]))
        assert g[0] < 0.0 and g[1] == g[2] == 0.0, (u, g)
    assert superquadric_gradient(sq, np.array([2.0 * 5.8, 0.0, 0.0])) == (0.0, 0.0, 0.0)  # eta C = 791


def test_superquadric_of_takes_plain_lists() -> None:
    """Superquadric.of converts its inputs: a mission's numbers may arrive as lists."""
    sq = Superquadric.of(centers=[[1.0, 2.0, 3.0]], rotations=[np.eye(3).tolist()], scales=[[2, 1, 4]],
                         amplitude=1, eta=0.5, a=1, b=1, c_floor=1e-3)
    np.testing.assert_array_equal(sq.inv_scales, [[0.5, 1.0, 0.25]])
    assert sq.scales.dtype == float and sq.centers.dtype == float


def test_uniform_sampler_takes_plain_lists() -> None:
    """UniformSampler converts its bounds: lists give the same draws as float arrays from the same stream."""
    lists = UniformSampler([-8, 3, 1], [4, 9, 6], [3, 8, 5], p_goal=0.1, stream=new_stream(4))
    arrays = UniformSampler(np.array([-8.0, 3.0, 1.0]), np.array([4.0, 9.0, 6.0]), np.array([3.0, 8.0, 5.0]),
                            p_goal=0.1, stream=new_stream(4))
    for _ in range(50):
        np.testing.assert_array_equal(lists.sample().point, arrays.sample().point)


def test_a_region_sample_names_its_region_even_region_0() -> None:
    """A Thompson sample reports the subregion it came from, 0 included (only uniform and goal samples report
    none), so its posterior is the one updated."""
    regions = Regions(np.zeros(3), np.ones(3), (1, 1, 1))
    sampler = ActiveSampler(regions, np.full(3, 0.5), epsilon_u=0.0, p_goal=0.0, kappa_p=1.0, stream=new_stream(2))
    s = sampler.sample()
    assert s.region == 0 and regions.index_of(s.point) == 0
    before = sampler.alpha.copy()
    sampler.update(s, True)
    np.testing.assert_array_equal(sampler.alpha, before + 1.0)


def test_is_ancestor_walks_the_root_path() -> None:
    """is_ancestor(a, i): a is on the path from i to the root (i itself included), never a sibling or a child."""
    from ground_station.planning.tree import NO_PARENT, add_node, empty_tree, is_ancestor

    t = empty_tree(8)
    root = add_node(t, np.zeros(3), 1.0, 1.0, NO_PARENT, 0.0)
    a = add_node(t, np.ones(3), 1.0, 1.0, root, 1.0)
    b = add_node(t, np.ones(3), 1.0, 1.0, root, 1.0)
    a1 = add_node(t, np.ones(3), 1.0, 1.0, a, 2.0)
    a11 = add_node(t, np.ones(3), 1.0, 1.0, a1, 3.0)
    assert all(is_ancestor(t, x, a11) for x in (a11, a1, a, root))
    assert not is_ancestor(t, b, a11) and not is_ancestor(t, a1, a) and not is_ancestor(t, a11, root)


def test_the_edge_rule_joins_balls_at_exactly_the_distance_it_allows() -> None:
    """|q - p| <= min(c_p, r_max) + min(c_q, r_max) - 2 r_min (binary fractions, so the sums are exact): at equality
    the balls are joined, a hair beyond they are not, and r_max caps each clearance."""
    from ground_station.planning.certify import _overlap

    p, q = np.zeros(3), np.array([0.0, 1.5, 0.0])
    assert _overlap(p, 1.25, q, 1.25, 0.5, 4.0)  # 1.5 = 1.25 + 1.25 - 1
    assert not _overlap(p, 1.25, q * (1.0 + 2.0**-40), 1.25, 0.5, 4.0)
    assert _overlap(p, 3.0, q, 5.0, 0.5, 1.25) and not _overlap(p, 3.0, q * 1.01, 5.0, 0.5, 1.25)  # capped at 1.25


def test_chain_balls_bisects_and_reuses_the_known_midpoint(quick_mission) -> None:
    """Two balls too far apart for the edge rule are bridged by their midpoint (one bisection); a midpoint whose
    fraction is in known_t is taken from the known points with its clearance, not queried again."""
    from ground_station.planning.certify import chain_balls, chain_work

    tables = quick_mission.world.clearance_tables
    a, b = np.array([3.0, 3.0, 5.0]), np.array([7.0, 3.0, 5.0])  # 4 m apart in free space
    r_min, r_max, c = 1.0, 10.0, 2.5  # 2.5 + 2.5 - 2 = 3 < 4: no overlap; a half of 2 m overlaps
    mid = 0.5 * (a + b)
    out_p, out_c, queries = np.zeros((4, 3)), np.zeros(4), np.zeros(1, dtype=np.int64)
    n = chain_balls(tables, r_min, r_max, a, c, b, c, 2, np.array([0.5]), mid[None, :], np.array([2.25]), out_p,
                    out_c, queries, chain_work(2))
    assert n == 2 and queries[0] == 0  # the known midpoint, with its (deliberately lower) clearance 2.25
    np.testing.assert_array_equal(out_p[:2], [mid, b])
    np.testing.assert_array_equal(out_c[:2], [2.25, c])
    n = chain_balls(tables, r_min, r_max, a, c, b, c, 2, np.array([0.25]), mid[None, :], np.array([2.25]), out_p,
                    out_c, queries, chain_work(2))
    assert n == 2 and queries[0] == 1 and out_c[0] == quick_mission.world.clearance_at(mid)  # no known 0.5: queried
