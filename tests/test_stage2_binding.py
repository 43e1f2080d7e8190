"""Stage II bounds that bind: each SOCP constraint active at its bound, each dense-check bound reported when crossed.

The SOCP tests solve small rest-to-rest problems in an open world with limits chosen so that the loose solution
crosses exactly one bound; the constrained solution must then touch that bound (max over the samples within 1 %)
without crossing it. The dense-check tests feed `dense_check` analytic trajectories and hand-made balanced cable
forces that cross exactly one bound by a relative 1e-6 (reported, with its kind and message) or stay inside by as
much (verified).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable

import numpy as np
import pytest

from cable_lift_common.mission import Mission, load_mission
from cable_lift_common.system_model import E3, GRAVITY
from cable_lift_common.system_volume import SystemVolume
from cable_lift_common.trajectory_file import PiecewisePolynomial
from ground_station.smoothing.attitude import AttitudeReference, level_reference
from ground_station.smoothing.corridor import build_corridor
from ground_station.smoothing.pipeline import prepare_inputs
from ground_station.smoothing.socp import SocpInputs, SocpResult, _maps, solve_socp
from ground_station.smoothing.timing import SampleLimits, trapezoid_durations
from ground_station.smoothing.verify import DenseCheck, dense_check

# An open 40 m cube with one low box (top face at z = 2 m) for the clearance case; everything else flies far from it.
_MISSION = """name = "binding"
start = [5.0, 5.0, 5.0]
goal = [35.0, 5.0, 5.0]
[workspace]
lower = [0.0, 0.0, 0.0]
upper = [40.0, 40.0, 40.0]
[[obstacles.box]]
center = [30.0, 30.0, 1.0]
size = [4.0, 4.0, 2.0]
"""
_BOX_TOP = np.array([30.0, 30.0, 2.0])  # centre of the box's top face

# Bounds no solution of the problems below comes near: the loose solve shows what each shape does unconstrained.
_LOOSE = SampleLimits(v_max=100.0, a_max=100.0, tension_min=0.0, tension_max=1000.0, tilt_max_rad=np.deg2rad(80.0))
_BIND = 0.01  # "binds": the largest sampled value is within 1 % of its bound
_SOLVER_TOL = 1e-6  # relative: how far past a bound the solver's answer may lie
_EDGE = 1e-6  # relative: how far the dense-check cases lie outside / inside a bound
_CHECK_TOL = 1e-9  # absolute: the rounding the dense check allows past a bound (verify.py)

# 10 m along x, and straight up, in four segments (one rest-to-rest segment of degree 2 r - 1 has no freedom left)
_HORIZONTAL = np.array([5.0, 5.0, 5.0]) + np.linspace(0.0, 10.0, 5)[:, None] * np.array([1.0, 0.0, 0.0])
_CLIMB = np.array([5.0, 5.0, 5.0]) + np.linspace(0.0, 10.0, 5)[:, None] * E3
# 1.3 x the 2 m/s, 1 m/s^2 trapezoid's times at the knots: 9.1 s
_DURATIONS = 1.3 * trapezoid_durations(_HORIZONTAL, 2.0, 1.0)


@pytest.fixture(scope="module")
def mission(tmp_path_factory) -> Mission:
    """The open world above, default system and limits."""
    f = tmp_path_factory.mktemp("binding") / "binding.toml"
    f.write_text(_MISSION)
    return load_mission(f)


@pytest.fixture(scope="module")
def volume(mission: Mission) -> SystemVolume:
    """The system's fcl geometry in that world."""
    return SystemVolume(mission.world, mission.system)


def _with_limits(m: Mission, **limits) -> Mission:
    return dataclasses.replace(m, spec=dataclasses.replace(m.spec, limits=dataclasses.replace(m.spec.limits, **limits)))


# ---------------------------------------------------------------------------------------------------------------
# SOCP: every constraint active at its bound


def _inputs(m: Mission, knots: np.ndarray, slim: SampleLimits, per_segment: int = 8) -> tuple[SocpInputs, np.ndarray]:
    """Inputs through `knots` at _DURATIONS, only the ends being stops, and the sample times."""
    corridor = build_corridor(m.world, knots, m.r_min, m.spec.smoother.knot_slack, merge=False)
    per_seg = np.full(len(knots) - 1, per_segment)
    inp, times, _ = prepare_inputs(m, corridor, _DURATIONS, per_seg, slim, {0: 0.0, len(knots) - 1: 0.0})
    return inp, times


def _solve(m: Mission, inp: SocpInputs) -> SocpResult:
    sol = solve_socp(inp, m.spec.smoother)
    assert sol.status == "optimal" and sol.poly is not None and sol.forces is not None, sol.status
    return sol


def _pair(m: Mission, knots: np.ndarray, **bound: float) -> tuple[SocpResult, SocpResult, np.ndarray]:
    """The loose solution and the one with `bound` (SampleLimits fields) tightened, on the same samples."""
    loose_inp, times = _inputs(m, knots, _LOOSE)
    tight_inp, _ = _inputs(m, knots, dataclasses.replace(_LOOSE, **bound))
    return _solve(m, loose_inp), _solve(m, tight_inp), times


def _speed(sol: SocpResult, times: np.ndarray) -> np.ndarray:
    return np.linalg.norm(sol.poly.evaluate(times, 1), axis=1)


def _accel(sol: SocpResult, times: np.ndarray) -> np.ndarray:
    return np.linalg.norm(sol.poly.evaluate(times, 2), axis=1)


def _tilt_deg(forces: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(np.linalg.norm(forces[..., :2], axis=-1), forces[..., 2]))


def _assert_binds_above(peak: float, bound: float, loose_peak: float) -> None:
    """An upper bound the loose solution crosses is touched (within 1 %) and held (to the solver's tolerance)."""
    assert loose_peak > (1.0 + _BIND) * bound  # without the constraint the shape would cross it
    assert (1.0 - _BIND) * bound <= peak <= (1.0 + _SOLVER_TOL) * bound, (peak, bound)


def test_socp_speed_bound_binds(mission: Mission) -> None:
    """|v_k| <= v_max is enforced: at v_max = 1.65 m/s (loose peak near 1.75, tightest feasible near 1.54) it binds."""
    loose, tight, t = _pair(mission, _HORIZONTAL, v_max=1.65)
    _assert_binds_above(_speed(tight, t).max(), 1.65, _speed(loose, t).max())


def test_socp_force_costs_are_the_papers_sums_over_every_sample(mission: Mission) -> None:
    """The paper's force regularization, J_dF = lambda_f sum_i sum_{k < N_s} |F_k+1,i - F_k,i|^2 and J_F = lambda_T
    sum_i sum_k |F_k,i|^2: the assembled quadratic form (in z = [u; F / unit], divided by unit^2) at random forces
    and no trajectory part is each sum written out here, with its weight alone on."""
    inp, _ = _inputs(mission, _HORIZONTAL, _LOOSE)
    forces = np.random.default_rng(3).normal(size=(inp.cables, len(inp.segments), 3))  # N: cable by cable
    off = dataclasses.replace(mission.spec.smoother, lambda_f=0.0, lambda_t=0.0, lambda_share=0.0, lambda_m=0.0)
    for weight, expected in (("lambda_f", np.sum(np.diff(forces, axis=1) ** 2)), ("lambda_t", np.sum(forces**2))):
        _, maps = _maps(inp, dataclasses.replace(off, **{weight: 2.5}))
        z = np.concatenate([np.zeros(maps.n_u), forces.ravel() / maps.unit])
        assert z @ (maps.cost_p @ z) == pytest.approx(2.5 * expected / maps.unit**2, rel=1e-12), weight


def test_socp_trajectory_cost_is_the_papers_integral_of_the_squared_derivative(mission: Mission) -> None:
    """J_traj = 1/2 sum_s int_0^T_s |p_s^(r)(t)|^2 dt (eq:Jtraj_cn): with every force weight off, the assembled cost
    (in delta = z - z0, divided by unit^2) changes between two random trajectories by exactly the change of that
    integral, computed here by Gauss-Legendre quadrature of the polynomials' r-th derivatives."""
    inp, _ = _inputs(mission, _HORIZONTAL, _LOOSE)
    smoother = mission.spec.smoother
    off = dataclasses.replace(smoother, lambda_f=0.0, lambda_t=0.0, lambda_share=0.0, lambda_m=0.0)
    par, maps = _maps(inp, off)
    r = smoother.derivative_order
    nodes, weights = np.polynomial.legendre.leggauss(smoother.poly_degree + 1)  # exact for degree 2 (n - r)
    tau, weights = (nodes + 1.0) / 2.0, weights / 2.0

    def j_traj(u: np.ndarray) -> float:
        poly = par.polynomial(u.reshape(-1, 3))
        total = 0.0
        for coefficients, duration in zip(poly.coefficients, poly.durations):  # normalized time tau = t / T
            d = np.polynomial.polynomial.polyval(tau, np.polynomial.polynomial.polyder(coefficients, r))  # (3, Q)
            total += duration ** (1 - 2 * r) * float(np.sum(weights * np.sum(d**2, axis=0)))
        return 0.5 * total

    def cost(u: np.ndarray) -> float:
        delta = np.concatenate([u, maps.origin[maps.n_u:]]) - maps.origin  # the forces at z0's
        return float(delta @ (maps.cost_p @ delta) + maps.cost_q @ delta)

    rng = np.random.default_rng(4)
    u1, u2 = (maps.origin[:maps.n_u] + rng.normal(scale=0.5, size=maps.n_u) for _ in range(2))
    expected = (j_traj(u1) - j_traj(u2)) / maps.unit**2
    assert abs(expected) > 1e-6 * abs(j_traj(u1)) / maps.unit**2  # the two differ: a real test of the form
    assert cost(u1) - cost(u2) == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize("failure", ["raises", "returns"])
def test_a_clarabel_failure_is_retried_with_scs_and_said(mission: Mission, monkeypatch: pytest.MonkeyPatch,
                                                         failure: str) -> None:
    """When Clarabel raises a SolverError or returns a failed status, solve_socp solves the same problem with SCS,
    names SCS as the solver and says why in `note`; the solution is SCS's, close to Clarabel's."""
    import cvxpy as cp

    inp, times = _inputs(mission, _HORIZONTAL, _LOOSE)
    reference = _solve(mission, inp)
    solve = cp.Problem.solve

    def clarabel_fails(problem: cp.Problem, *args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        if kwargs.get("solver") == cp.CLARABEL:
            if failure == "raises":
                raise cp.SolverError("injected")
            problem._status = "solver_error"  # what cvxpy reports for a failed solve
            return None
        return solve(problem, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "solve", clarabel_fails)
    sol = solve_socp(inp, mission.spec.smoother)
    assert sol.solver == cp.SCS and sol.status == "optimal", (sol.solver, sol.status)
    assert "retried with SCS" in sol.note and ("injected" in sol.note) is (failure == "raises")
    np.testing.assert_allclose(sol.poly.evaluate(times), reference.poly.evaluate(times), atol=1e-3)


@pytest.mark.parametrize("status, solved", [("optimal_inaccurate", True), ("infeasible_inaccurate", False)])
def test_an_inaccurate_clarabel_answer_is_taken_as_it_says(mission: Mission, monkeypatch: pytest.MonkeyPatch,
                                                          status: str, solved: bool) -> None:
    """Clarabel's inaccurate statuses are answers, not failures: an inaccurate optimum is returned with its
    trajectory, an inaccurate infeasibility as infeasible (the pipeline's hint then says so); neither is retried
    with SCS."""
    import cvxpy as cp

    from ground_station.smoothing.pipeline import _relax_hint

    inp, _ = _inputs(mission, _HORIZONTAL, _LOOSE)
    solve = cp.Problem.solve

    def inaccurate(problem: cp.Problem, *args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        assert kwargs.get("solver") == cp.CLARABEL, "retried with another solver"
        value = solve(problem, *args, **kwargs)
        problem._status = status
        warnings.warn("Solution may be inaccurate.", UserWarning)  # as cvxpy warns on such a status
        return value

    monkeypatch.setattr(cp.Problem, "solve", inaccurate)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sol = solve_socp(inp, mission.spec.smoother)
    assert not [w for w in caught if issubclass(w.category, UserWarning)]  # the status says it, not a warning
    assert (sol.solver, sol.status, sol.note) == (cp.CLARABEL, status, "")
    assert (sol.poly is not None) is solved and (sol.forces is not None) is solved
    assert _relax_hint(set(), status).startswith("no trajectory fits") is not solved


def test_the_reported_compile_time_is_the_build_plus_cvxpys_compilation(mission: Mission,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """compile_time_s adds the sparse maps' build (timed here around build_problem) to cvxpy's own compilation."""
    import time

    import ground_station.smoothing.socp as socp

    inp, _ = _inputs(mission, _HORIZONTAL, _LOOSE)
    build, seen = socp.build_problem, {}

    def timed(*args):  # noqa: ANN002, ANN202 - build_problem's own arguments
        t0 = time.perf_counter()
        out = build(*args)
        seen["build_s"], seen["problem"] = time.perf_counter() - t0, out[0]
        return out

    monkeypatch.setattr(socp, "build_problem", timed)
    sol = _solve(mission, inp)
    compilation = float(seen["problem"].compilation_time)
    assert compilation > 0.0 and sol.compile_time_s >= seen["build_s"] + compilation


def test_socp_accel_bound_binds(mission: Mission) -> None:
    """|a_k| <= a_max is enforced: at a_max = 1.05 m/s^2 (loose peak near 1.2, tightest feasible near 0.94) it binds."""
    loose, tight, t = _pair(mission, _HORIZONTAL, a_max=1.05)
    _assert_binds_above(_accel(tight, t).max(), 1.05, _accel(loose, t).max())


def test_socp_force_balance_holds_at_every_sample(mission: Mission) -> None:
    """sum_i F_k,i = m0 (a_k + g e3) at every sample of an accelerating diagonal climb, not just at rest."""
    diagonal = _HORIZONTAL[0] + np.linspace(0.0, 10.0, 5)[:, None] * np.array([2.0, 1.0, 2.0]) / 3.0
    inp, t = _inputs(mission, diagonal, _LOOSE)
    sol = _solve(mission, inp)
    acc = sol.poly.evaluate(t, 2)
    assert np.abs(acc[:, 0]).max() > 0.5 and np.abs(acc[:, 2]).max() > 0.5  # the balance is not just the weight
    m0 = mission.system.payload_mass
    residual = sol.forces.sum(axis=1) - m0 * (acc + GRAVITY * E3)
    assert np.abs(residual).max() < 1e-6 * m0 * GRAVITY


def test_socp_share_term_vanishes_at_its_optimum_so_its_weight_moves_nothing(mission: Mission) -> None:
    """J_share = sum ||F_k,i - m0 (a_k + g e3) / n_C||^2 (eq:J_share_cn) is nearly zero at the optimum (the forces
    are close to equal shares, which meet the balance), so raising lambda_share 100 times leaves the trajectory as it
    is; a share reference that is not the balance's (a sign flipped in it) makes the weight pull the trajectory."""
    diagonal = _HORIZONTAL[0] + np.linspace(0.0, 10.0, 5)[:, None] * np.array([2.0, 1.0, 2.0]) / 3.0
    inp, t = _inputs(mission, diagonal, _LOOSE)
    base = solve_socp(inp, mission.spec.smoother)
    heavy = solve_socp(inp, dataclasses.replace(mission.spec.smoother, lambda_share=100.0))
    assert base.status == heavy.status == "optimal"
    np.testing.assert_allclose(heavy.poly.evaluate(t, 2), base.poly.evaluate(t, 2), atol=1e-4)
    share = mission.system.payload_mass * (base.poly.evaluate(t, 2) + GRAVITY * E3) / mission.system.n
    np.testing.assert_allclose(base.forces, np.repeat(share[:, None, :], mission.system.n, axis=1),
                               atol=2e-3 * mission.system.payload_mass * GRAVITY)  # the moment term asks a little more


def test_socp_upper_tension_binds(mission: Mission) -> None:
    """|F_k,i| <= T_u is enforced: climbing with T_u = 18.05 N (hover 16.35 N, loose peak near 18.4 N) it binds."""
    loose, tight, _ = _pair(mission, _CLIMB, tension_max=18.05)
    hover = mission.system.payload_mass * GRAVITY / mission.system.n
    assert 18.05 > (1.0 + 5 * _BIND) * hover  # touching T_u within 1 % is not merely hovering
    _assert_binds_above(np.linalg.norm(tight.forces, axis=2).max(), 18.05, np.linalg.norm(loose.forces, axis=2).max())


def test_socp_tilt_cone_binds(mission: Mission) -> None:
    """cos(alpha_u) |F_k,i| <= e3'F_k,i is enforced: along x with alpha_u = 6 deg (loose tilt near 7 deg) it binds."""
    loose, tight, _ = _pair(mission, _HORIZONTAL, tilt_max_rad=np.deg2rad(6.0))
    peak = _tilt_deg(tight.forces).max()
    assert _tilt_deg(loose.forces).max() > (1.0 + 2 * _BIND) * 6.0
    assert (1.0 - _BIND) * 6.0 <= peak <= 6.0 + 1e-4, peak


def test_socp_lower_tension_binds(mission: Mission) -> None:
    """e3'F_k,i >= T_l is enforced: descending, T_l = 14.6 N binds (loose dip near 14.4 N, weight share 16.35 N)."""
    loose, tight, _ = _pair(mission, _CLIMB[::-1], tension_min=14.6)
    low, loose_low = tight.forces[..., 2].min(), loose.forces[..., 2].min()
    assert loose_low < (1.0 - _BIND) * 14.6  # without the constraint a cable would go below T_l
    assert (1.0 - _SOLVER_TOL) * 14.6 <= low <= (1.0 + _BIND) * 14.6, low


def test_socp_corridor_balls_bind(mission: Mission) -> None:
    """|xi_k - c_k| <= rho_k is enforced: 0.25 m balls bulging 0.5 m off the straight line pull it onto their rims."""
    # centres: the loose straight solution moved sideways by 0.5 sin^2(pi tau) (0 at the knots, which it must pass)
    inp, t = _inputs(mission, _HORIZONTAL, _LOOSE)
    straight = _solve(mission, inp).poly.evaluate(t)
    bulge = 0.5 * np.sin(np.pi * inp.tau) ** 2
    centres = straight + bulge[:, None] * np.array([0.0, 1.0, 0.0])
    radii = np.full(len(t), 0.25)
    assert (np.linalg.norm(straight - centres, axis=1) / radii).max() > 1.9  # the straight line leaves the balls
    sol = _solve(mission, dataclasses.replace(inp, corridor_centres=centres, corridor_radii=radii))
    ratio = np.linalg.norm(sol.poly.evaluate(t) - centres, axis=1) / radii
    assert 1.0 - _BIND <= ratio.max() <= 1.0 + _SOLVER_TOL, ratio.max()


# ---------------------------------------------------------------------------------------------------------------
# Dense check: each bound reported when crossed by a relative 1e-6, silent when held by as much

_T = 10.0  # s, every dense-check trajectory
_L = 10.0  # m, the straight line's length
_TAU_ACC = (3.0 - np.sqrt(3.0)) / 6.0  # min-jerk: |s''| peaks at tau = 1/2 -+ sqrt(3)/6
_TIMES = np.linspace(0.0, _T, 101)  # holds t = T / 2


def _quintic(start: np.ndarray, end: np.ndarray) -> PiecewisePolynomial:
    """One rest-to-rest min-jerk segment p = start + (end - start) s(tau), s = 10 tau^3 - 15 tau^4 + 6 tau^5."""
    d = np.asarray(end, float) - np.asarray(start, float)
    coef = np.zeros((1, 6, 3))
    coef[0, 0] = start
    coef[0, 3:] = np.outer([10.0, -15.0, 6.0], d)
    return PiecewisePolynomial(coef, np.array([_T]))


def _hover(point: np.ndarray) -> PiecewisePolynomial:
    """The payload held still at `point` for _T."""
    return _quintic(point, point)


def _share(m: Mission, poly: PiecewisePolynomial, times: np.ndarray) -> np.ndarray:
    """(M, n_C, 3) the balanced equal share m0 (a + g e3) / n_C per cable."""
    acc = poly.evaluate(times, 2)
    f = m.system.payload_mass * (acc + GRAVITY * E3) / m.system.n
    return np.repeat(f[:, None, :], m.system.n, axis=1)


def _bump(times: np.ndarray) -> np.ndarray:
    """0 at both ends, 1 at T / 2 only."""
    return np.sin(np.pi * times / _T)


def _moved(f: np.ndarray, cable: int, delta: np.ndarray) -> np.ndarray:
    """Forces with `delta` (M, 3) moved from cable 2 to `cable` (0-based): the sum is unchanged."""
    g = f.copy()
    g[:, cable] += delta
    g[:, 1] -= delta
    return g


def _check(m: Mission, volume: SystemVolume, poly: PiecewisePolynomial, times: np.ndarray, forces: np.ndarray,
           attitude: Callable[[np.ndarray], AttitudeReference] | None = None) -> DenseCheck:
    """dense_check with the optimization samples at the dense times, so the forces checked are `forces` exactly."""
    np.testing.assert_allclose(forces.sum(axis=1), m.system.payload_mass * (poly.evaluate(times, 2) + GRAVITY * E3),
                               atol=1e-9)  # balanced: the check's residual share is zero
    return dense_check(m, volume, poly, times, forces, attitude or (lambda t: level_reference(t, 0.0)), times,
                       m.spec.smoother.fcl_max_checks)


def _assert_edges(check: Callable[[float], DenseCheck], value: float, kind: str, message: Callable[[float], str],
                  upper: bool) -> None:
    """Crossing the bound by _EDGE is reported once, with this kind and message; staying inside by _EDGE, or being
    on it, passes."""
    out = value * (1.0 - _EDGE) if upper else value * (1.0 + _EDGE)
    inside = value * (1.0 + _EDGE) if upper else value * (1.0 - _EDGE)
    bad = check(out)
    assert bad.kinds == {kind} and bad.violations == [message(out)], bad.violations
    assert not bad.ok
    good = check(inside)
    assert good.ok and not good.kinds, good.violations
    at = check(value)  # on the bound (to rounding): allowed, the check's tolerance lies outside the bound
    assert at.ok and not at.kinds, at.violations
    for factor, held in ((1.25, False), (0.75, True)):  # that tolerance is 1e-9 (absolute), and no more
        crossed = value - factor * _CHECK_TOL if upper else value + factor * _CHECK_TOL
        assert check(crossed).ok is held, (factor, check(crossed).violations)
    measured = getattr(at, _REPORTED[kind, upper])  # the check's own extreme, to the bit
    edge = _limit_one_tolerance_away(measured, upper)
    assert check(edge).ok, check(edge).violations  # the tolerance is inclusive: exactly at it still passes


_REPORTED = {("speed", True): "max_speed", ("accel", True): "max_accel", ("tension", True): "max_tension",
             ("tension", False): "min_vertical", ("tilt", True): "max_tilt_deg",
             ("payload_tilt", True): "max_payload_tilt_deg"}  # the DenseCheck figure each bound tests


def _limit_one_tolerance_away(measured: float, upper: bool) -> float:
    """A limit whose limit + _CHECK_TOL (limit - _CHECK_TOL for a lower bound) rounds to `measured` exactly."""
    sign = -1.0 if upper else 1.0
    limit = measured + sign * _CHECK_TOL
    for _ in range(16):
        reach = limit - sign * _CHECK_TOL
        if reach == measured:
            return limit
        limit = np.nextafter(limit, np.inf if reach < measured else -np.inf)
    raise AssertionError(f"no limit puts {measured!r} exactly one tolerance past it")


def test_dense_check_speed(mission: Mission, volume: SystemVolume) -> None:
    """Speed above v_max is reported as kind "speed", "speed ... exceeds"; the min-jerk peak is 1.875 L / T at T / 2."""
    poly = _quintic(np.array([5.0, 5.0, 5.0]), np.array([5.0 + _L, 5.0, 5.0]))
    f = _share(mission, poly, _TIMES)
    peak = 1.875 * _L / _T
    assert _check(mission, volume, poly, _TIMES, f).max_speed == pytest.approx(peak, rel=1e-12)
    _assert_edges(lambda v: _check(_with_limits(mission, v_max=v), volume, poly, _TIMES, f), peak, "speed",
                  lambda v: f"speed {peak:.4g} m/s exceeds {v:.4g} m/s at t = {_T / 2:.2f} s", upper=True)


def test_dense_check_accel(mission: Mission, volume: SystemVolume) -> None:
    """Acceleration above a_max is reported as kind "accel", "acceleration ... exceeds"; peak 10 / sqrt(3) L / T^2."""
    poly = _quintic(np.array([5.0, 5.0, 5.0]), np.array([5.0 + _L, 5.0, 5.0]))
    times = np.sort(np.append(_TIMES, _TAU_ACC * _T))
    f = _share(mission, poly, times)
    peak = 10.0 / np.sqrt(3.0) * _L / _T**2
    assert _check(mission, volume, poly, times, f).max_accel == pytest.approx(peak, rel=1e-12)
    _assert_edges(lambda a: _check(_with_limits(mission, a_max=a), volume, poly, times, f), peak, "accel",
                  lambda a: f"acceleration {peak:.4g} m/s^2 exceeds {a:.4g} m/s^2 at t = {_TAU_ACC * _T:.2f} s",
                  upper=True)


def test_dense_check_tension_max(mission: Mission, volume: SystemVolume) -> None:
    """A cable tension |F| above T_u is reported as kind "tension", "cable tension ... exceeds" (|F| > e3'F here)."""
    poly = _hover(np.array([5.0, 5.0, 5.0]))
    hover = mission.system.payload_mass * GRAVITY / mission.system.n
    f = _moved(_share(mission, poly, _TIMES), 0, _bump(_TIMES)[:, None] * np.array([3.0, 0.0, 2.0]))
    peak = np.hypot(3.0, hover + 2.0)  # cable 1 at T / 2; cable 2 dips to hover - 2 N, far above T_l
    assert peak > (1.0 + 1e-2) * (hover + 2.0)  # a test on e3'F would pass
    _assert_edges(lambda u: _check(_with_limits(mission, tension_max=u), volume, poly, _TIMES, f), peak, "tension",
                  lambda u: f"cable tension {peak:.4g} N exceeds {u:.4g} N at t = {_T / 2:.2f} s", upper=True)


def test_dense_check_tension_min_is_on_the_vertical_force(mission: Mission, volume: SystemVolume) -> None:
    """e3'F below T_l is reported as kind "tension", "vertical cable force ... is below", though |F| is above T_l."""
    poly = _hover(np.array([5.0, 5.0, 5.0]))
    hover = mission.system.payload_mass * GRAVITY / mission.system.n
    s = _bump(_TIMES)[:, None]
    f = _moved(_share(mission, poly, _TIMES), 0, s * np.array([3.0, 0.0, -6.0]))
    low = hover - 6.0  # cable 1's vertical force at T / 2
    assert np.hypot(3.0, low) > (1.0 + 1e-2) * low  # its magnitude is well above: a |F| test would pass
    assert np.degrees(np.arctan2(3.0, low)) < mission.limits.tilt_max_deg  # and its tilt is allowed
    report = _check(mission, volume, poly, _TIMES, f)
    assert report.min_vertical == pytest.approx(f[..., 2].min(), rel=1e-12)  # over every sample and cable
    assert report.min_vertical == pytest.approx(low, rel=1e-6)  # cable 1 at T / 2
    _assert_edges(lambda lo: _check(_with_limits(mission, tension_min=lo), volume, poly, _TIMES, f), low, "tension",
                  lambda lo: f"vertical cable force {low:.4g} N is below {lo:.4g} N at t = {_T / 2:.2f} s",
                  upper=False)


def test_dense_check_tests_the_balanced_forces_between_samples(mission: Mission, volume: SystemVolume) -> None:
    """Between samples the check tests forces rebalanced to m0 (a + g e3): vertical end forces lean by atan(a / g)."""
    # forces given only at the two rest ends (vertical weight shares); in between, the acceleration tilts them
    poly = _quintic(np.array([5.0, 5.0, 5.0]), np.array([5.0 + _L, 5.0, 5.0]))
    ends = np.array([0.0, _T])
    f = _share(mission, poly, ends)  # vertical weight shares
    times = np.sort(np.append(_TIMES, _TAU_ACC * _T))
    peak = np.degrees(np.arctan(10.0 / np.sqrt(3.0) * _L / _T**2 / GRAVITY))

    def check(alpha: float) -> DenseCheck:
        return dense_check(_with_limits(mission, tilt_max_deg=alpha), volume, poly, ends, f,
                           lambda t: level_reference(t, 0.0), times, mission.spec.smoother.fcl_max_checks)

    assert check(mission.limits.tilt_max_deg).max_tilt_deg == pytest.approx(peak, rel=1e-9)
    _assert_edges(check, peak, "tilt",
                  lambda a: f"cable tilt {peak:.4g} deg exceeds {a:.4g} deg at t = {_TAU_ACC * _T:.2f} s", upper=True)


def test_dense_check_cable_tilt(mission: Mission, volume: SystemVolume) -> None:
    """A cable tilted beyond alpha_u is reported as kind "tilt", "cable tilt ... exceeds": atan(4 N / (m0 g / 3))."""
    poly = _hover(np.array([5.0, 5.0, 5.0]))
    hover = mission.system.payload_mass * GRAVITY / mission.system.n
    f = _moved(_share(mission, poly, _TIMES), 0, 4.0 * _bump(_TIMES)[:, None] * np.array([1.0, 0.0, 0.0]))
    peak = np.degrees(np.arctan(4.0 / hover))
    assert _check(mission, volume, poly, _TIMES, f).max_tilt_deg == pytest.approx(peak, rel=1e-9)
    _assert_edges(lambda a: _check(_with_limits(mission, tilt_max_deg=a), volume, poly, _TIMES, f), peak, "tilt",
                  lambda a: f"cable tilt {peak:.4g} deg exceeds {a:.4g} deg at t = {_T / 2:.2f} s", upper=True)


def test_dense_check_payload_tilt(mission: Mission, volume: SystemVolume) -> None:
    """A payload attitude tilted beyond payload_tilt_max_deg is reported as kind "payload_tilt" (6 deg roll at T/2)."""
    poly = _hover(np.array([5.0, 5.0, 5.0]))
    f = _share(mission, poly, _TIMES)

    def rolled(t: np.ndarray) -> AttitudeReference:
        phi = np.deg2rad(6.0) * _bump(t)
        c, s, zero, one = np.cos(phi), np.sin(phi), np.zeros_like(phi), np.ones_like(phi)
        rot = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, c, -s], -1), np.stack([zero, s, c], -1)], 1)
        return AttitudeReference(rot, np.zeros((len(t), 3)), np.zeros((len(t), 3)))

    assert _check(mission, volume, poly, _TIMES, f, rolled).max_payload_tilt_deg == pytest.approx(6.0, rel=1e-9)
    _assert_edges(lambda a: _check(_with_limits(mission, payload_tilt_max_deg=a), volume, poly, _TIMES, f, rolled),
                  6.0, "payload_tilt", lambda a: f"payload tilt {6.0:.4g} deg exceeds {a:.4g} deg at t = "
                  f"{_T / 2:.2f} s", upper=True)


_OVERHANG = """name = "overhang"
start = [5.0, 5.0, 5.0]
goal = [15.0, 5.0, 5.0]
[workspace]
lower = [0.0, 0.0, 0.0]
upper = [40.0, 40.0, 40.0]
[[obstacles.box]]
center = [4.0, 9.0, 5.0]
size = [6.0, 3.0, 6.0]
[[obstacles.box]]
center = [15.0, 5.0, 9.3]
size = [6.0, 4.0, 3.0]
"""


@pytest.fixture(scope="module")
def overhang(tmp_path_factory) -> tuple[Mission, SystemVolume, PiecewisePolynomial, np.ndarray]:
    """The overhang world, its fcl geometry, a quintic from start to goal and the forces that carry it."""
    path = tmp_path_factory.mktemp("overhang") / "overhang.toml"
    path.write_text(_OVERHANG)
    m = load_mission(path)
    poly = _quintic(m.start, m.goal)
    return m, SystemVolume(m.world, m.system), poly, _share(m, poly, _TIMES)


def test_dense_check_clearance_finds_the_system_nearest_where_the_centre_is_not(overhang) -> None:
    """The fcl sweep visits samples by a lower bound from the payload centre's clearance (clearance - r_sys) and
    stops when no bound can beat the best distance found. Here the centre is nearest beside a wall at the start
    (2.5 m) but the system is nearest at the end, its UAVs under an overhang 2.8 m above the centre: the reported
    minimum is the one a check of every sample finds, and it is at the end."""
    m, volume, poly, f = overhang
    report = _check(m, volume, poly, _TIMES, f)
    pos = poly.evaluate(_TIMES)
    every = volume.check_trajectory(_TIMES, pos, level_reference(_TIMES, 0.0).rotations,
                                    f / np.linalg.norm(f, axis=2)[..., None])
    np.testing.assert_allclose(m.world.clearance(pos[[0, -1]]), [2.5, 2.8])  # the centre: nearest at the start
    assert report.min_clearance == pytest.approx(every.min_distance, abs=1e-9) and report.min_clearance_exact
    assert every.min_distance_time > _T / 2 and every.min_distance < 1.7  # the system: nearest at the end


def test_dense_check_fcl_sweep_stops_when_its_budget_is_spent(overhang) -> None:
    """Under the overhang every sample is certified by its centre's clearance, and the best-first sweep needs 96
    checks (three chunks of 32) to make the minimum exact. A budget of 32 or 64 checks stops it after exactly that
    many, with a lower bound below the true minimum and said not to be exact; a budget of 0 means no budget."""
    m, volume, poly, f = overhang

    def check(budget: int) -> DenseCheck:
        return dense_check(m, volume, poly, _TIMES, f, lambda t: level_reference(t, 0.0), _TIMES, budget)

    full = check(0)
    assert full.min_clearance_exact and full.fcl_checks == 96
    for budget in (32, 64):
        cut = check(budget)
        assert cut.fcl_checks == budget and not cut.min_clearance_exact, (budget, cut.fcl_checks)
        assert cut.min_clearance < full.min_clearance and cut.ok


def test_dense_check_clearance(mission: Mission, volume: SystemVolume) -> None:
    """System clearance below clearance_margin is reported as kind "clearance" with the part and distance that fail."""
    # the level payload descends onto the box until its bottom face, the system's nearest part, is 0.3 m above the top
    gap = 0.3
    above = _BOX_TOP + (mission.system.payload_size[2] / 2.0 + gap) * E3
    poly = _quintic(above + 1.5 * E3, above)
    f = _share(mission, poly, _TIMES)
    near = _check(mission, volume, poly, _TIMES, f)
    assert near.ok and near.min_clearance == pytest.approx(gap, abs=1e-6) and near.fcl_checks > 0

    def check(need: float) -> DenseCheck:
        return _check(_with_limits(mission, clearance_margin=need), volume, poly, _TIMES, f)

    out, inside = gap + 1e-3, gap - 1e-3  # fcl's distances are exact to well below 1 mm
    bad = check(out)
    assert bad.kinds == {"clearance"} and bad.violations == [
        f"system clearance {gap:.3f} m (payload) is below {out:.3f} m at t = {_T:.2f} s"], bad.violations
    good = check(inside)
    assert good.ok and not good.kinds, good.violations
