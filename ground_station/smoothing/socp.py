"""The tension-aware SOCP (eq:final_problem_cn) in cvxpy, solved with Clarabel (SCS as fallback).

Decision vector z = z0 + delta = [u; f]: u the free knot data of the parameterization P = G U + P_fixed
(hermite.py, so eq:waypoint_continuity_cn holds by construction), row-major 3 per row; f the cable
forces F_k,i in units of the hover share m0 g / n_C, stacked cable by cable, sample by sample.
Every map is one sparse matrix (no per-sample Python loop, field notes section 4) and the cost is
one sparse quadratic form z' P z + q' z assembled in scipy, so cvxpy adds no auxiliary rows.
Constraints: |v_k| <= v_max and |a_k| <= a_max (eq:va_bounds_cn, as Euclidean norms);
sum_i F_k,i = m0 (a_k + g e3) (eq:F_ki in ENU, e3 up, gravity compensated); |F_k,i| <= T_u
(eq:tension_upper_cn); cos(alpha_u) |F_k,i| <= e3'F_k,i (eq:tilt_cone_cn); e3'F_k,i >= T_l (no
slack cable, field notes section 1); |xi_k - c_k| <= rho_k (corridor.py). Cost: J_traj + J_dF +
J_F + J_share + J_moment (eq:Jtraj_cn, eq:J_share_cn, eq:J_moment_cn with eq:M_k_def).
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from cable_lift_common.params.smoother import SmootherParams
from cable_lift_common.so3 import Array
from cable_lift_common.system_model import GRAVITY
from cable_lift_common.trajectory_file import PiecewisePolynomial

from .basis import cost_factor, sampling_matrix
from .closed_form import min_derivative_free_rows
from .hermite import KnotParameterization, knot_parameterization, pinned_rows
from .timing import SampleLimits

OK_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
INFEASIBLE_STATUSES = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
_VERBOSE = bool(os.environ.get("STAGE2_SOLVER_VERBOSE"))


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
    initial_forces: Array  # (N, n_C, 3) F_k,i^(0) of eq:F0_guess_cn, the origin of the solve
    pinned: dict[int, float] = field(default_factory=dict)  # r_k^(0)'s pinned knots (pinned_knots.py)


@dataclass(frozen=True)
class SocpResult:
    """Solver outcome: status, the trajectory and forces when solved, and the bookkeeping."""

    status: str
    solver: str
    poly: PiecewisePolynomial | None
    forces: Array | None  # (N, n_C, 3), N
    iterations: int | None
    compile_time_s: float
    solve_time_s: float
    objective: float | None
    note: str


def _kron3(a: sp.spmatrix) -> sp.csr_matrix:
    """a (x) I_3: the same map applied to each coordinate of row-major 3-vectors."""
    return sp.kron(a, sp.identity(3), format="csr")


def _moment_matrix(blocks: Array) -> sp.csr_matrix:
    """(3N, 3 n_C N) sparse map f -> (M_k)_k from blocks (N, n_C, 3, 3) (eq:M_k_def)."""
    big_n, nc = blocks.shape[:2]
    k = np.arange(big_n)[:, None, None, None]
    i = np.arange(nc)[None, :, None, None]
    a = np.arange(3)[None, None, :, None]
    c = np.arange(3)[None, None, None, :]
    rows = np.broadcast_to(3 * k + a, blocks.shape).ravel()
    cols = np.broadcast_to(3 * (i * big_n + k) + c, blocks.shape).ravel()
    return sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(3 * big_n, 3 * nc * big_n))


@dataclass(frozen=True)
class _Maps:
    """Affine maps of z = [u; f] used by constraints and cost."""

    pos: tuple[sp.csr_matrix, Array]
    vel: tuple[sp.csr_matrix, Array]
    acc: tuple[sp.csr_matrix, Array]
    cost_p: sp.csr_matrix
    cost_q: Array
    unit: float
    n_u: int
    origin: Array


def _maps(inp: SocpInputs, params: SmootherParams) -> tuple[KnotParameterization, _Maps]:
    """Sampling maps in u, and the cost's quadratic form in z (divided by unit^2 for conditioning)."""
    n, r = params.poly_degree, params.derivative_order
    nc, big_n, m0 = inp.cables, len(inp.segments), inp.payload_mass
    par = knot_parameterization(inp.knots, inp.durations, n, r)
    n_u, n_f = 3 * par.free_rows, 3 * nc * big_n
    g3, fixed = _kron3(par.G), par.fixed.ravel()

    def sampled(order: int) -> tuple[sp.csr_matrix, Array]:
        a = _kron3(sampling_matrix(inp.segments, inp.tau, inp.durations, n, order))
        return (a @ g3).tocsr(), a @ fixed

    pos, vel, acc = sampled(0), sampled(1), sampled(2)
    unit = m0 * GRAVITY / nc
    zeros_u = sp.csr_matrix((n_f, n_u))
    eye_f = sp.identity(n_f, format="csr")
    gravity = np.tile([0.0, 0.0, GRAVITY], big_n)
    repeat = sp.vstack([sp.identity(3 * big_n)] * nc, format="csr")
    diff = _kron3(sp.block_diag([sp.diags([-np.ones(big_n - 1), np.ones(big_n - 1)], [0, 1],
                                          shape=(big_n - 1, big_n))] * nc))
    lk = _kron3(cost_factor(inp.durations, n, r))
    moment = _moment_matrix(inp.moment_blocks)
    terms = [  # (weight, W, c): weight * ||W z + c||^2, z = [u; f / unit]
        (0.5, sp.hstack([lk @ g3, sp.csr_matrix((lk.shape[0], n_f))]), lk @ fixed),
        (params.lambda_f, sp.hstack([sp.csr_matrix((diff.shape[0], n_u)), unit * diff]), np.zeros(diff.shape[0])),
        (params.lambda_t, sp.hstack([zeros_u, unit * eye_f]), np.zeros(n_f)),
        (params.lambda_share, sp.hstack([-(m0 / nc) * (repeat @ acc[0]), unit * eye_f]),
         -(m0 / nc) * (repeat @ (acc[1] + gravity))),
        (params.lambda_m, sp.hstack([sp.csr_matrix((3 * big_n, n_u)), unit * moment]), -inp.moment_ref.ravel()),
    ]
    p = sp.csr_matrix(sum(w * (wm.T @ wm) for w, wm, _ in terms) / unit**2)
    q = np.asarray(sum(2.0 * w * (wm.T @ c) for w, wm, c in terms) / unit**2).ravel()
    held = pinned_rows(inp.knots, inp.pinned, r, par.free_rows)
    origin = np.concatenate([min_derivative_free_rows(par, r, held).ravel(),
                             inp.initial_forces.transpose(1, 0, 2).ravel() / unit])
    return par, _Maps(pos, vel, acc, p, q + 2.0 * (p @ origin), unit, n_u, origin)


def build_problem(inp: SocpInputs,
                  params: SmootherParams) -> tuple[cp.Problem, cp.Variable, KnotParameterization, _Maps]:
    """The cvxpy problem of eq:final_problem_cn plus corridor and T_l, in delta = z - z0.

    z0 is the initialization of eq:F0_guess_cn (closed-form trajectory, forces r_k / n_C projected
    onto the cone): J_traj's gradient vanishes there, so the linear term stays small and the
    solver's relative gap is meaningful (in z the cost carries a large constant that the solver
    never sees).
    """
    par, mp = _maps(inp, params)
    nc, big_n, m0, lim = inp.cables, len(inp.segments), inp.payload_mass, inp.limits
    delta = cp.Variable(mp.n_u + 3 * nc * big_n, name="delta")
    z = mp.origin + delta
    u, f = z[:mp.n_u], z[mp.n_u:]
    forces = cp.reshape(f, (nc * big_n, 3), order="C")

    def rows(m: tuple[sp.csr_matrix, Array]) -> cp.Expression:
        return cp.reshape(m[0] @ u + m[1], (big_n, 3), order="C")

    sum_cables = sp.hstack([sp.identity(3 * big_n)] * nc, format="csr")
    gravity = np.tile([0.0, 0.0, GRAVITY], big_n)
    fnorm = cp.norm(forces, 2, axis=1)
    constraints = [
        mp.unit * (sum_cables @ f) - m0 * (mp.acc[0] @ u) == m0 * (mp.acc[1] + gravity),
        cp.norm(rows(mp.vel), 2, axis=1) <= lim.v_max,
        cp.norm(rows(mp.acc), 2, axis=1) <= lim.a_max,
        fnorm <= lim.tension_max / mp.unit,
        np.cos(lim.tilt_max_rad) * fnorm <= forces[:, 2],
        forces[:, 2] >= lim.tension_min / mp.unit,
        cp.norm(rows(mp.pos) - inp.corridor_centres, 2, axis=1) <= inp.corridor_radii,
    ]
    objective = cp.quad_form(delta, mp.cost_p, assume_PSD=True) + mp.cost_q @ delta
    return cp.Problem(cp.Minimize(objective), constraints), delta, par, mp


def solve_socp(inp: SocpInputs, params: SmootherParams) -> SocpResult:
    """Build and solve with Clarabel; on a solver failure retry with SCS and say so in `note`."""
    t0 = time.perf_counter()
    problem, delta, par, mp = build_problem(inp, params)
    build_time = time.perf_counter() - t0
    note = ""
    solver = cp.CLARABEL
    with warnings.catch_warnings():  # an inaccurate solution is reported in the status, not as a warning
        warnings.simplefilter("ignore", UserWarning)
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
                problem.solve(solver=cp.SCS, eps_abs=1e-7, eps_rel=1e-7, max_iters=50000, verbose=_VERBOSE)
            except cp.SolverError as exc:
                return SocpResult("solver_error", solver, None, None, None, build_time, 0.0, None,
                                  f"{note}; SCS failed too: {exc}")
    stats = problem.solver_stats
    compile_time = build_time + float(problem.compilation_time or 0.0)
    solve_time = float(stats.solve_time or 0.0)
    if problem.status not in OK_STATUSES:
        return SocpResult(problem.status, solver, None, None, stats.num_iters, compile_time, solve_time, None, note)
    zv = mp.origin + np.asarray(delta.value)
    poly = par.polynomial(zv[:mp.n_u].reshape(-1, 3))
    forces = mp.unit * zv[mp.n_u:].reshape(inp.cables, len(inp.segments), 3).transpose(1, 0, 2)
    return SocpResult(problem.status, solver, poly, forces, stats.num_iters, compile_time, solve_time,
                      float(problem.value), note)
