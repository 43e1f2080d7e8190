"""The tension-aware SOCP (eq:final_problem_cn) in cvxpy, solved with Clarabel (SCS as fallback).

Decision variables: x = vec(P), the stacked normalized-time coefficients (row-major, 3 per row),
and f, the cable forces F_k,i stacked cable by cable, sample by sample, 3 per force. Every
constraint and cost is one sparse matrix acting on x or f (no per-sample Python loop, field
notes section 4). Constraints: A_eq P = B_eq (eq:waypoint_continuity_cn); |v_k| <= v_max and
|a_k| <= a_max (eq:va_bounds_cn, as Euclidean norms); sum_i F_k,i = m0 (a_k + g e3) (eq:F_ki,
ENU, e3 up); |F_k,i| <= T_u (eq:tension_upper_cn); cos(alpha_u) |F_k,i| <= e3'F_k,i
(eq:tilt_cone_cn); e3'F_k,i >= T_l (no slack, field notes section 1); |xi_k - c_k| <= rho_k
(tube corridor, corridor.py). Cost: J_traj + J_dF + J_F + J_share + J_moment (eq:Jtraj_cn,
eq:J_share_cn, eq:J_moment_cn with eq:M_k_def), divided by one constant for conditioning.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from cable_lift_common.params.smoother import SmootherParams
from cable_lift_common.so3 import Array
from cable_lift_common.system_model import GRAVITY
from cable_lift_common.trajectory_file import PiecewisePolynomial

from .basis import cost_factor, sampling_matrix
from .constraints import equality_constraints
from .timing import SampleLimits

OK_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
INFEASIBLE_STATUSES = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
_VERBOSE = bool(__import__("os").environ.get("STAGE2_VERBOSE"))


@dataclass(frozen=True)
class SocpInputs:
    """Everything one solve needs: knots, durations, samples, bounds, corridor and fixed references."""

    knots: Array  # (S+1, 3) waypoints the polynomial passes through
    durations: Array  # (S,)
    segments: Array  # (N,) sample segment index
    tau: Array  # (N,) sample normalized time
    limits: SampleLimits
    corridor_centres: Array  # (N, 3)
    corridor_radii: Array  # (N,)
    moment_blocks: Array  # (N, n_C, 3, 3), eq:M_k_def
    moment_ref: Array  # (N, 3), eq:Md_ref_def
    payload_mass: float
    cables: int


@dataclass(frozen=True)
class SocpResult:
    """Solver outcome: status, the trajectory and forces when solved, and the bookkeeping."""

    status: str
    solver: str
    poly: PiecewisePolynomial | None
    forces: Array | None  # (N, n_C, 3)
    iterations: int | None
    compile_time_s: float
    solve_time_s: float
    objective: float | None
    note: str


def _kron3(a: sp.spmatrix) -> sp.csr_matrix:
    """a (x) I_3: the same map applied to each of the three coordinates of row-major 3-vectors."""
    return sp.kron(a, sp.identity(3), format="csr")


def build_problem(inp: SocpInputs, params: SmootherParams) -> tuple[cp.Problem, cp.Variable, cp.Variable, float]:
    """The cvxpy problem of eq:final_problem_cn plus the corridor and T_l, with x, f / unit and unit."""
    n, r = params.poly_degree, params.derivative_order
    s_count, nc, big_n = len(inp.durations), inp.cables, len(inp.segments)
    m0, lim = inp.payload_mass, inp.limits
    a_eq, b_eq = equality_constraints(inp.knots, inp.durations, n, r)
    k0, k1, k2 = (_kron3(sampling_matrix(inp.segments, inp.tau, inp.durations, n, q)) for q in range(3))
    x = cp.Variable(3 * s_count * (n + 1), name="coefficients")
    unit = m0 * GRAVITY / nc  # forces are solved in units of the hover share: keeps P and A O(1)
    f_unit = cp.Variable(3 * nc * big_n, name="forces")
    f = unit * f_unit
    forces = cp.reshape(f, (nc * big_n, 3), order="C")
    acc = k2 @ x
    gravity = np.tile([0.0, 0.0, GRAVITY], big_n)
    sum_cables = sp.hstack([sp.identity(3 * big_n)] * nc, format="csr")
    repeat = sp.vstack([sp.identity(3 * big_n)] * nc, format="csr")
    diff = _kron3(sp.block_diag([sp.diags([-np.ones(big_n - 1), np.ones(big_n - 1)], [0, 1],
                                          shape=(big_n - 1, big_n))] * nc))
    blocks = inp.moment_blocks  # (N, nc, 3, 3): row 3k + a, column 3 (i N + k) + c
    k = np.arange(big_n)[:, None, None, None]
    i = np.arange(nc)[None, :, None, None]
    a = np.arange(3)[None, None, :, None]
    c = np.arange(3)[None, None, None, :]
    rows = np.broadcast_to(3 * k + a, blocks.shape).ravel()
    cols = np.broadcast_to(3 * (i * big_n + k) + c, blocks.shape).ravel()
    moment = sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(3 * big_n, 3 * nc * big_n))
    constraints = [
        _kron3(a_eq) @ x == b_eq.ravel(),
        cp.norm(cp.reshape(k1 @ x, (big_n, 3), order="C"), 2, axis=1) <= lim.v_max,
        cp.norm(cp.reshape(acc, (big_n, 3), order="C"), 2, axis=1) <= lim.a_max,
        sum_cables @ f - m0 * acc == m0 * gravity,
        cp.norm(forces, 2, axis=1) <= lim.tension_max,
        np.cos(lim.tilt_max_rad) * cp.norm(forces, 2, axis=1) <= forces[:, 2],
        forces[:, 2] >= lim.tension_min,
        cp.norm(cp.reshape(k0 @ x, (big_n, 3), order="C") - inp.corridor_centres, 2, axis=1) <= inp.corridor_radii,
    ]
    j_traj = 0.5 * cp.sum_squares(_kron3(cost_factor(inp.durations, n, r)) @ x)
    j_df = params.lambda_f * cp.sum_squares(diff @ f)
    j_f = params.lambda_t * cp.sum_squares(f)
    j_share = params.lambda_share * cp.sum_squares(f - (m0 / nc) * (repeat @ (acc + gravity)))
    j_moment = params.lambda_m * cp.sum_squares(moment @ f - inp.moment_ref.ravel())
    scale = 1.0 / unit**2
    problem = cp.Problem(cp.Minimize(scale * (j_traj + j_df + j_f + j_share + j_moment)), constraints)
    return problem, x, f_unit, unit


def solve_socp(inp: SocpInputs, params: SmootherParams) -> SocpResult:
    """Build and solve with Clarabel; on a solver failure retry with SCS and say so in `note`."""
    t0 = time.perf_counter()
    problem, x, f, unit = build_problem(inp, params)
    build_time = time.perf_counter() - t0
    note = ""
    solver = cp.CLARABEL
    try:
        problem.solve(solver=cp.CLARABEL, verbose=_VERBOSE)
        failed = problem.status not in OK_STATUSES + INFEASIBLE_STATUSES
        if failed:
            note = f"Clarabel returned {problem.status}; retried with SCS"
    except cp.SolverError as exc:
        failed, note = True, f"Clarabel failed ({exc}); retried with SCS"
    if failed:
        solver = cp.SCS
        try:
            problem.solve(solver=cp.SCS, eps_abs=1e-7, eps_rel=1e-7, max_iters=20000)
        except cp.SolverError as exc:
            return SocpResult("solver_error", solver, None, None, None, build_time, 0.0, None, f"{note}; SCS failed: {exc}")
    stats = problem.solver_stats
    compile_time = build_time + float(problem.compilation_time or 0.0)
    solve_time = float(stats.solve_time or 0.0)
    if problem.status not in OK_STATUSES:
        return SocpResult(problem.status, solver, None, None, stats.num_iters, compile_time, solve_time, None, note)
    n = params.poly_degree
    coeffs = np.asarray(x.value).reshape(len(inp.durations), n + 1, 3)
    forces = unit * np.asarray(f.value).reshape(inp.cables, len(inp.segments), 3).transpose(1, 0, 2)
    return SocpResult(problem.status, solver, PiecewisePolynomial(coeffs, inp.durations.copy()), forces,
                      stats.num_iters, compile_time, solve_time, float(problem.value), note)
