"""Stage II polynomial machinery: exact cost matrix, sampling, knot parameterization, closed form."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from numpy.polynomial import legendre

from cable_lift_common.trajectory_file import PiecewisePolynomial
from ground_station.smoothing.basis import cost_matrix, sampling_matrix, segment_samples, unit_cost_matrix
from ground_station.smoothing.closed_form import min_derivative_trajectory
from ground_station.smoothing.constraints import equality_constraints
from ground_station.smoothing.hermite import knot_parameterization

def rng() -> np.random.Generator:
    """A fresh seeded generator per use: each test draws the same numbers whatever ran before it (xdist)."""
    return np.random.default_rng(7)
WAYPOINTS = np.array([[0.0, 0.0, 5.0], [1.0, 2.0, 5.5], [30.0, 5.0, 8.0], [31.0, 6.0, 7.0], [33.0, 3.0, 6.0]])
DURATIONS = np.array([1.0, 20.0, 0.8, 2.0])  # one long 20 s segment between short ones


def _integrate_rth_derivative_squared(poly: PiecewisePolynomial, r: int) -> float:
    """1/2 int |d^r xi/dt^r|^2 dt by Gauss-Legendre (exact for these degrees), segment by segment."""
    x, w = legendre.leggauss(30)
    total = 0.0
    for t0, t1 in zip(poly.knots[:-1], poly.knots[1:]):
        t = 0.5 * (t1 - t0) * (x + 1.0) + t0
        t = np.clip(t, t0 + 1e-12, t1 - 1e-12)
        d = poly.evaluate(t, r)
        total += 0.5 * (t1 - t0) * float(np.sum(w * np.sum(d**2, axis=1)))
    return 0.5 * total


@pytest.mark.parametrize("degree,r", [(9, 5), (11, 5), (13, 6)])
def test_cost_matrix_matches_numerical_integration(degree: int, r: int) -> None:
    coeffs = rng().normal(size=(len(DURATIONS), degree + 1, 3))
    poly = PiecewisePolynomial(coeffs, DURATIONS)
    q = cost_matrix(DURATIONS, degree, r)
    p = coeffs.reshape(-1, 3)
    exact = 0.5 * float(np.trace(p.T @ (q @ p)))
    assert exact == pytest.approx(_integrate_rth_derivative_squared(poly, r), rel=1e-9)
    assert np.all(np.linalg.eigvalsh(unit_cost_matrix(degree, r)) > -1e-6)


@pytest.mark.parametrize("order", [0, 1, 2, 3, 4])
def test_sampling_matrix_matches_evaluation(order: int) -> None:
    coeffs = rng().normal(size=(len(DURATIONS), 10, 3))
    poly = PiecewisePolynomial(coeffs, DURATIONS)
    seg, tau, times = segment_samples(DURATIONS, np.array([3, 7, 2, 5]))
    a = sampling_matrix(seg, tau, DURATIONS, 9, order)
    assert sp.issparse(a)
    np.testing.assert_allclose(a @ coeffs.reshape(-1, 3), poly.evaluate(times, order), rtol=1e-10, atol=1e-10)
    assert len(times) == 3 + 7 + 2 + 5 + 1 and times[-1] == pytest.approx(DURATIONS.sum())


def _segment_end_derivatives(poly: PiecewisePolynomial, s: int, end: float, q: int) -> np.ndarray:
    """Derivative q of segment s alone at tau = end (0 or 1), bypassing knot lookup."""
    from cable_lift_common.trajectory_file import derivative_rows
    return (derivative_rows(end, poly.degree, q) @ poly.coefficients[s])[0] / poly.durations[s] ** q


@pytest.mark.parametrize("degree", [9, 11])
def test_knot_parameterization_continuity_waypoints_rest(degree: int) -> None:
    r = 5
    par = knot_parameterization(WAYPOINTS, DURATIONS, degree, r)
    poly = par.polynomial(rng().normal(size=(par.free_rows, 3)))  # any free rows
    for s in range(len(DURATIONS)):
        np.testing.assert_allclose(_segment_end_derivatives(poly, s, 0.0, 0), WAYPOINTS[s], atol=1e-9)
        np.testing.assert_allclose(_segment_end_derivatives(poly, s, 1.0, 0), WAYPOINTS[s + 1], atol=1e-9)
    for s in range(1, len(DURATIONS)):
        for q in range(1, r):
            left = _segment_end_derivatives(poly, s - 1, 1.0, q)
            right = _segment_end_derivatives(poly, s, 0.0, q)
            np.testing.assert_allclose(left, right, rtol=1e-7, atol=1e-8)  # roundoff of O(1) values
    for q in range(1, r):
        assert np.allclose(_segment_end_derivatives(poly, 0, 0.0, q), 0.0, atol=1e-9)
        assert np.allclose(_segment_end_derivatives(poly, len(DURATIONS) - 1, 1.0, q), 0.0, atol=1e-9)
    a, b = equality_constraints(WAYPOINTS, DURATIONS, degree, r)
    assert np.abs(a @ poly.coefficients.reshape(-1, 3) - b).max() < 1e-8


def test_closed_form_matches_equality_constrained_qp() -> None:
    """The reduced SPD solve equals the paper's KKT form min 1/2 c'Qc s.t. A_eq c = b_eq (eq:Jtraj_cn)."""
    durations = np.array([2.0, 3.0, 1.5, 2.5])
    degree, r = 9, 5
    poly = min_derivative_trajectory(WAYPOINTS, durations, degree, r)
    q = cost_matrix(durations, degree, r).toarray()
    a, b = equality_constraints(WAYPOINTS, durations, degree, r)
    a = a.toarray()
    kkt = np.block([[q, a.T], [a, np.zeros((a.shape[0], a.shape[0]))]])
    sol = np.linalg.solve(kkt, np.vstack([np.zeros((q.shape[0], 3)), b]))[:q.shape[0]]
    ref = PiecewisePolynomial(sol.reshape(poly.coefficients.shape), durations)
    t = np.linspace(0.0, durations.sum(), 200)
    np.testing.assert_allclose(poly.evaluate(t), ref.evaluate(t), atol=1e-6)
    np.testing.assert_allclose(poly.evaluate(t, 2), ref.evaluate(t, 2), atol=1e-6)


def test_closed_form_long_segment_is_optimal() -> None:
    """With a 20 s segment beside 0.8 s ones, the solution still hits the waypoints and is a minimum."""
    degree, r = 9, 5
    par = knot_parameterization(WAYPOINTS, DURATIONS, degree, r)
    poly = min_derivative_trajectory(WAYPOINTS, DURATIONS, degree, r)
    np.testing.assert_allclose(poly.evaluate(poly.knots), WAYPOINTS, atol=1e-8)
    q = cost_matrix(DURATIONS, degree, r)
    cost = lambda p: 0.5 * float(np.trace(p.reshape(-1, 3).T @ (q @ p.reshape(-1, 3))))  # noqa: E731
    best = cost(poly.coefficients)
    draws = rng()
    for _ in range(20):  # 20 different bumps in the free directions
        bump = par.G @ (1e-3 * draws.normal(size=(par.free_rows, 3)))
        assert cost(poly.coefficients.reshape(-1, 3) + bump) >= best * (1 - 1e-12)


@pytest.mark.parametrize("degree,r", [(9, 5), (11, 5)])
def test_closed_form_at_a_stop_knot_stops_there_and_splits_into_independent_blocks(degree: int, r: int) -> None:
    """A knot pinned with fraction 0 has zero derivatives 1..r-1, the shape is optimal among those that stop there,
    and the blocks on either side do not see each other's durations; with every knot a stop each segment is its
    chord."""
    durations = np.array([2.0, 3.0, 1.5, 2.5])
    poly = min_derivative_trajectory(WAYPOINTS, durations, degree, r, {2: 0.0})
    t2 = durations[:2].sum()
    np.testing.assert_allclose(poly.evaluate(poly.knots), WAYPOINTS, atol=1e-8)
    for q in range(1, r):
        np.testing.assert_allclose(poly.evaluate(np.array([t2 - 1e-12, t2 + 1e-12]), q), 0.0, atol=1e-6)
    moving = min_derivative_trajectory(WAYPOINTS, durations, degree, r)
    assert np.abs(moving.evaluate(np.array([t2]), 1)).max() > 0.1  # without the rest knot it moves through
    # optimal under the rest condition: no bump keeping the rest knot's derivatives zero lowers the cost
    par = knot_parameterization(WAYPOINTS, durations, degree, r)
    q_mat = cost_matrix(durations, degree, r)
    cost = lambda p: 0.5 * float(np.trace(p.reshape(-1, 3).T @ (q_mat @ p.reshape(-1, 3))))  # noqa: E731
    best, draws = cost(poly.coefficients), rng()
    locked = np.zeros(par.free_rows, dtype=bool)
    locked[(2 - 1) * (r - 1):2 * (r - 1)] = True
    for _ in range(20):
        bump = draws.normal(size=(par.free_rows, 3)) * 1e-3
        bump[locked] = 0.0
        assert cost(poly.coefficients.reshape(-1, 3) + par.G @ bump) >= best - 1e-9
    # blocks: changing a duration after the rest knot leaves the first block's shape as it was
    other = min_derivative_trajectory(WAYPOINTS, np.array([2.0, 3.0, 4.0, 1.0]), degree, r, {2: 0.0})
    t = np.linspace(0.0, t2, 50)
    np.testing.assert_allclose(other.evaluate(t), poly.evaluate(t), atol=1e-9)
    chords = min_derivative_trajectory(WAYPOINTS, durations, degree, r, dict.fromkeys(range(len(WAYPOINTS)), 0.0))
    seg, tau, times = segment_samples(durations, 7)
    off_chord = np.cross(chords.evaluate(times) - WAYPOINTS[seg], WAYPOINTS[seg + 1] - WAYPOINTS[seg])
    np.testing.assert_allclose(off_chord, 0.0, atol=1e-8)


def test_a_pinned_knot_holds_its_tangent_along_the_bisector_and_keeps_it_when_time_stretches() -> None:
    """Fraction f at knot k: velocity f d_k b_k / h_k (b_k the chords' unit bisector, d_k the shorter chord, h_k
    the mean neighbouring duration), higher derivatives zero; stretching every duration keeps the shape."""
    degree, r, k, f = 9, 5, 2, 0.5
    durations = np.array([2.0, 3.0, 1.5, 2.5])
    poly = min_derivative_trajectory(WAYPOINTS, durations, degree, r, {k: f})
    before, after = WAYPOINTS[k] - WAYPOINTS[k - 1], WAYPOINTS[k + 1] - WAYPOINTS[k]
    bisector = before / np.linalg.norm(before) + after / np.linalg.norm(after)
    expected = f * min(np.linalg.norm(before), np.linalg.norm(after)) * bisector / np.linalg.norm(bisector)
    t_k, h_k = durations[:k].sum(), 0.5 * (durations[k - 1] + durations[k])
    np.testing.assert_allclose(poly.evaluate(np.array([t_k - 1e-12, t_k + 1e-12]), 1), [expected / h_k] * 2,
                               atol=1e-6)
    for q in range(2, r):
        np.testing.assert_allclose(poly.evaluate(np.array([t_k]), q), 0.0, atol=1e-6)
    slower = min_derivative_trajectory(WAYPOINTS, 1.7 * durations, degree, r, {k: f})
    t = np.linspace(0.0, durations.sum(), 60)
    np.testing.assert_allclose(slower.evaluate(1.7 * t), poly.evaluate(t), atol=1e-9)
