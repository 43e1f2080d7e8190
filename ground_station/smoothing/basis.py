"""Normalized-time monomial basis: exact cost matrix (eq:Jtraj_cn) and sparse sampling matrices.

Segment s is xi_s(t) = sum_j p_{s,j} tau^j, tau = (t - t_{s-1}) / T_s (eq:ps_poly_cn with
c_{s,j} = p_{s,j} / T_s^j). Normalizing keeps every column O(1) whatever T_s is (field notes,
section 4: raw-time monomials make Clarabel fail). Coefficients of all segments are stacked as
the rows of a matrix P (S (n+1), 3); a sampling matrix A maps P to derivatives at sample times
(A @ P), with no per-sample Python loop.
"""

from __future__ import annotations

from math import factorial

import numpy as np
import scipy.sparse as sp

from cable_lift_common.so3 import Array
from cable_lift_common.trajectory_file import derivative_rows


def unit_cost_matrix(degree: int, r: int) -> Array:
    """(n+1, n+1) matrix Qbar with int_0^1 (d^r/dtau^r p(tau))^2 dtau = p' Qbar p (exact)."""
    q = np.zeros((degree + 1, degree + 1))
    for i in range(r, degree + 1):
        for j in range(r, degree + 1):
            ci = factorial(i) / factorial(i - r)
            cj = factorial(j) / factorial(j - r)
            q[i, j] = ci * cj / (i + j - 2 * r + 1)
    return q


def cost_matrix(durations: Array, degree: int, r: int) -> sp.csr_matrix:
    """Block-diagonal Q with J_traj = 1/2 tr(P' Q P) (eq:Jtraj_cn): block s is T_s^(1-2r) Qbar."""
    qbar = unit_cost_matrix(degree, r)
    return sp.block_diag([t ** (1 - 2 * r) * qbar for t in durations], format="csr")


def cost_factor(durations: Array, degree: int, r: int) -> sp.csr_matrix:
    """L with Q = L' L, so J_traj = 1/2 ||L P||_F^2 (Cholesky of Qbar's non-zero block)."""
    qbar = unit_cost_matrix(degree, r)
    g = np.linalg.cholesky(qbar[r:, r:])  # qbar[r:, r:] = g g'
    block = np.hstack([np.zeros((degree + 1 - r, r)), g.T])
    return sp.block_diag([t ** ((1 - 2 * r) / 2.0) * block for t in durations], format="csr")


def sampling_matrix(segments: Array, tau: Array, durations: Array, degree: int, order: int) -> sp.csr_matrix:
    """(M, S (n+1)) sparse matrix giving the order-th time derivative at (segment, tau) samples."""
    segments = np.asarray(segments, dtype=int)
    rows = derivative_rows(tau, degree, order) / durations[segments, None] ** order
    m = len(segments)
    cols = segments[:, None] * (degree + 1) + np.arange(degree + 1)[None, :]
    return sp.csr_matrix((rows.ravel(), (np.repeat(np.arange(m), degree + 1), cols.ravel())),
                         shape=(m, len(durations) * (degree + 1)))


def segment_samples(durations: Array, per_segment: int | Array) -> tuple[Array, Array, Array]:
    """Uniform samples in tau: m_s per segment (tau = j / m_s) plus the final instant.

    Returns (segment index, tau, time), each of length sum(m_s) + 1.
    """
    s_count = len(durations)
    counts = np.broadcast_to(np.asarray(per_segment, dtype=int), (s_count,))
    seg = np.repeat(np.arange(s_count), counts)
    start = np.repeat(np.cumsum(counts) - counts, counts)
    tau = (np.arange(len(seg)) - start) / counts[seg]
    seg = np.append(seg, s_count - 1)
    tau = np.append(tau, 1.0)
    knots = np.concatenate([[0.0], np.cumsum(durations)])
    return seg, tau, knots[seg] + tau * durations[seg]
