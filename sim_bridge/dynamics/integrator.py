"""Geometric integrator: classical RK4 in the embedding, then exact re-projection onto SO(3) and S^2.

RK4 leaves R and q off their manifolds by O(dt^5) per step; the projection
(q <- q / |q|, omega <- tangent part, R <- polar factor by Newton-Schulz) removes
that drift to round-off without lowering the order: tests/test_dynamics_integrator.py
measures order 4 against DOP853 and |q| - 1, R^T R - I below 1e-10 after 1e5 steps.
Inputs (thrust, moments, disturbances) are held constant over each call (zero-order hold).
"""

from __future__ import annotations

import numpy as np

from cable_lift_common.compiled import njit

from .layout import CABLE_SIZE, PAYLOAD_SIZE
from .model import derivative


@njit(cache=True)
def _orthonormalize(y, o):
    """Replace the 3x3 block at y[o:o+9] by its polar factor (two Newton-Schulz steps, X (3I - X^T X) / 2).

    Written with scalar loops: numba sends small matrix products to BLAS, whose call overhead
    dominates at 3 x 3.
    """
    x = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            x[r, c] = y[o + 3 * r + c]
    a = np.empty((3, 3))
    for _ in range(2):
        for r in range(3):
            for c in range(3):
                a[r, c] = (3.0 if r == c else 0.0) - (x[0, r] * x[0, c] + x[1, r] * x[1, c] + x[2, r] * x[2, c])
        for r in range(3):
            x0, x1, x2 = x[r, 0], x[r, 1], x[r, 2]
            for c in range(3):
                x[r, c] = 0.5 * (x0 * a[0, c] + x1 * a[1, c] + x2 * a[2, c])
    for r in range(3):
        for c in range(3):
            y[o + 3 * r + c] = x[r, c]


@njit(cache=True)
def project(y):
    """Put every rotation back on SO(3), every q_i on S^2 and omega_i in its tangent plane."""
    _orthonormalize(y, 6)
    n = (y.shape[0] - PAYLOAD_SIZE) // CABLE_SIZE
    for i in range(n):
        o = PAYLOAD_SIZE + CABLE_SIZE * i
        nq = np.sqrt(y[o] ** 2 + y[o + 1] ** 2 + y[o + 2] ** 2)
        for r in range(3):
            y[o + r] /= nq
        d = y[o] * y[o + 3] + y[o + 1] * y[o + 4] + y[o + 2] * y[o + 5]
        for r in range(3):
            y[o + 3 + r] -= d * y[o + r]
        _orthonormalize(y, o + 6)


@njit(cache=True)
def advance(y, dt, steps, m0, j0, rho, m, l, j, jinv, g, f_cmd, max_thrust, moments, d0, dr0, dxi, dri,
            slack_threshold, was_slack, t_min, t_max, t_last, saturated, slack):
    """Take `steps` RK4 steps of size dt in place and report on them; returns the number of new slack events.

    Thrust is clipped to [0, max_thrust] (saturated[i] set when clipped). t_min / t_max get each
    cable's extreme tension over the step starts and the final state, t_last the final tensions;
    slack[i] is t_min[i] <= slack_threshold, and a new event is a cable slack now but not in
    was_slack (which is updated).
    """
    n = m.shape[0]
    f = np.empty(n)
    for i in range(n):
        f[i] = min(max(f_cmd[i], 0.0), max_thrust[i])
        saturated[i] = f[i] != f_cmd[i]
        t_min[i] = np.inf
        t_max[i] = -np.inf
    size = y.shape[0]
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    tmp = np.empty(size)
    ten = np.empty(n)
    junk = np.empty(n)
    for _ in range(steps):
        derivative(y, k1, ten, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
        for i in range(n):
            t_min[i] = min(t_min[i], ten[i])
            t_max[i] = max(t_max[i], ten[i])
        for k in range(size):
            tmp[k] = y[k] + 0.5 * dt * k1[k]
        derivative(tmp, k2, junk, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
        for k in range(size):
            tmp[k] = y[k] + 0.5 * dt * k2[k]
        derivative(tmp, k3, junk, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
        for k in range(size):
            tmp[k] = y[k] + dt * k3[k]
        derivative(tmp, k4, junk, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
        for k in range(size):
            y[k] += dt / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k])
        project(y)
    derivative(y, k1, t_last, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
    new = 0
    for i in range(n):
        t_min[i] = min(t_min[i], t_last[i])
        t_max[i] = max(t_max[i], t_last[i])
        slack[i] = t_min[i] <= slack_threshold
        if slack[i] and not was_slack[i]:
            new += 1
        was_slack[i] = slack[i]
    return new
