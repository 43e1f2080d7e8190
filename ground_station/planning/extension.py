"""Adaptive extension, Algorithm alg:adaptive_expand: potential-guided direction and soft-min step.

The forces are evaluated at the standard RRT* tentative point xi_s = xi_near + eps_0 u_rand
(eq:standard_rrt_expand): at xi_near itself the line term would vanish identically,
since v = xi_near - xi_p is parallel to l (eq:previous_direction). docs/design.md explains.
Everything here is compiled (numba) because the search kernel calls it every iteration;
the scalar pieces are plain functions Python can call too.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cable_lift_common.compiled import njit, njit_no_arrays
from cable_lift_common.so3 import Array

from .pcg64 import random


class Superquadric(NamedTuple):
    """Superquadric repulsive potential U = A exp(-eta C) / C of every box, in the box's own frame.

    The scaling functions are constant, f_i = h_i + r_min (the box half-size grown by the
    system radius), so C = 0 passes through the face centres of the inflated obstacle.
    """

    centers: Array  # (N, 3)
    rotations: Array  # (N, 3, 3) box -> world
    scales: Array  # (N, 3) f_1, f_2, f_3
    amplitude: float  # A
    eta: float
    a: float
    b: float
    c_floor: float
    axis_aligned: bool  # all rotations are the identity: skip the frame changes
    inv_scales: Array  # (N, 3) 1 / f_i, so the hot loop multiplies instead of dividing

    @classmethod
    def of(cls, centers: Array, rotations: Array, scales: Array, amplitude: float, eta: float, a: float, b: float,
           c_floor: float, axis_aligned: bool = False) -> Superquadric:
        """The potential of boxes with these scaling functions (the inverse scales are derived)."""
        scales = np.asarray(scales, float)
        return cls(np.asarray(centers, float), np.asarray(rotations, float), scales, float(amplitude), float(eta),
                   float(a), float(b), float(c_floor), bool(axis_aligned), 1.0 / scales)

    def implicit(self, x: Array) -> tuple[Array, Array]:
        """C(xi) of every box and its gradient in world coordinates, (N,), (N, 3)."""
        return superquadric_implicit(self, np.asarray(x, float))

    def potential(self, x: Array) -> float:
        """Sum over boxes of U(xi), with C floored at c_floor."""
        return superquadric_potential(self, np.asarray(x, float))

    def gradient(self, x: Array) -> Array:
        """Analytic grad U summed over boxes (see `superquadric_gradient`)."""
        return np.array(superquadric_gradient(self, np.asarray(x, float)))


EXP_UNDERFLOW = 746.0  # exp(-t) is exactly 0.0 in IEEE double beyond t = 745.2


@njit_no_arrays
def _box_local(sq: Superquadric, n: int, x: Array) -> tuple[float, float, float]:
    """x in the frame of box n: R^T (x - c)."""
    dx, dy, dz = x[0] - sq.centers[n, 0], x[1] - sq.centers[n, 1], x[2] - sq.centers[n, 2]
    if sq.axis_aligned:
        return dx, dy, dz
    r = sq.rotations[n]
    return (r[0, 0] * dx + r[1, 0] * dy + r[2, 0] * dz, r[0, 1] * dx + r[1, 1] * dy + r[2, 1] * dz,
            r[0, 2] * dx + r[1, 2] * dy + r[2, 2] * dz)


@njit_no_arrays
def box_implicit(sq: Superquadric, n: int, x: Array) -> tuple[float, float, float, float]:
    """C of box n at x and its world gradient (gx, gy, gz):
    C = (u1^(2b) + u2^(2b))^(a/b) + u3^(2a) - 1 with u = |R^T (x - c)| / f."""
    lx, ly, lz = _box_local(sq, n, x)
    return _implicit_local(sq, n, lx, ly, lz)


@njit_no_arrays
def _implicit_local(sq: Superquadric, n: int, lx: float, ly: float, lz: float) -> tuple[float, float, float, float]:
    """`box_implicit` from x already in box n's frame (lx, ly, lz).

    The default shape a = b = 2 is C = u1^4 + u2^4 + u3^4 - 1 with gradient 4 u_i^3 / f_i
    (signed u): written with products, it costs a few nanoseconds instead of eight pow calls.
    """
    ix, iy, iz = sq.inv_scales[n, 0], sq.inv_scales[n, 1], sq.inv_scales[n, 2]
    a, b = sq.a, sq.b
    if a == 2.0 and b == 2.0:
        ux, uy, uz = lx * ix, ly * iy, lz * iz
        ux2, uy2, uz2 = ux * ux, uy * uy, uz * uz
        c = (ux2 * ux2 + uy2 * uy2) + uz2 * uz2 - 1.0
        gx, gy, gz = 4.0 * ux2 * ux * ix, 4.0 * uy2 * uy * iy, 4.0 * uz2 * uz * iz
    else:
        ux, uy, uz = abs(lx) * ix, abs(ly) * iy, abs(lz) * iz
        s = ux ** (2 * b) + uy ** (2 * b)
        c = s ** (a / b) + uz ** (2 * a) - 1.0
        s_pow = s ** (a / b - 1.0) if (s > 0.0 or a >= b) else 0.0
        gx = 2 * a * s_pow * ux ** (2 * b - 1) * np.sign(lx) * ix
        gy = 2 * a * s_pow * uy ** (2 * b - 1) * np.sign(ly) * iy
        gz = 2 * a * uz ** (2 * a - 1) * np.sign(lz) * iz
    if sq.axis_aligned:
        return c, gx, gy, gz
    r = sq.rotations[n]
    return (c, r[0, 0] * gx + r[0, 1] * gy + r[0, 2] * gz, r[1, 0] * gx + r[1, 1] * gy + r[1, 2] * gz,
            r[2, 0] * gx + r[2, 1] * gy + r[2, 2] * gz)


@njit(cache=True)
def superquadric_implicit(sq: Superquadric, x: Array) -> tuple[Array, Array]:
    """C of every box and its world gradient, (N,), (N, 3)."""
    n = sq.centers.shape[0]
    c, g = np.empty(n), np.empty((n, 3))
    for i in range(n):
        c[i], g[i, 0], g[i, 1], g[i, 2] = box_implicit(sq, i, x)
    return c, g


@njit(cache=True)
def superquadric_potential(sq: Superquadric, x: Array) -> float:
    """Sum over boxes of A exp(-eta C) / C with C floored at c_floor."""
    total = 0.0
    for i in range(sq.centers.shape[0]):
        c = max(box_implicit(sq, i, x)[0], sq.c_floor)
        total += sq.amplitude * math.exp(-sq.eta * c) / c
    return total


@njit_no_arrays
def superquadric_gradient(sq: Superquadric, x: Array) -> tuple[float, float, float]:
    """grad U summed over boxes, as (gx, gy, gz); dU/dC = -A exp(-eta C) (eta C + 1) / C^2.

    Where C < c_floor, dU/dC is taken at the floor, so the push still points outwards. A box with
    eta C > EXP_UNDERFLOW adds exactly zero (exp underflows), so it is skipped without changing a bit;
    since C >= max_i u_i^(2a) - 1 for every shape, most far boxes are skipped before C is formed.
    """
    g0, g1, g2 = 0.0, 0.0, 0.0
    u_skip = (EXP_UNDERFLOW / sq.eta + 1.0) ** (1.0 / (2.0 * sq.a))
    for i in range(sq.centers.shape[0]):
        lx, ly, lz = _box_local(sq, i, x)
        u_max = max(abs(lx) * sq.inv_scales[i, 0], max(abs(ly) * sq.inv_scales[i, 1], abs(lz) * sq.inv_scales[i, 2]))
        if u_max > u_skip:
            continue
        c, gx, gy, gz = _implicit_local(sq, i, lx, ly, lz)
        c = max(c, sq.c_floor)
        if sq.eta * c > EXP_UNDERFLOW:
            continue
        du = -sq.amplitude * math.exp(-sq.eta * c) * (sq.eta * c + 1.0) / (c * c)
        g0 += du * gx
        g1 += du * gy
        g2 += du * gz
    return g0, g1, g2


@njit_no_arrays
def adaptive_weight(d_obs: float, d0: float, f_norm: float, f0: float) -> float:
    """alpha(xi) = alpha_obs alpha_F of eq:alpha, clipped to [0, 1]."""
    alpha_obs = min(max((d0 - d_obs) / d0, 0.0), 1.0)
    return alpha_obs * f_norm / (f_norm + f0)


@njit_no_arrays
def turn_step(eps0: float, tau: float, beta: float, angle: float) -> float:
    """epsilon_1 = eps0 (tau + (1 - tau) exp(-beta theta / pi)), the turn-angle candidate step."""
    return eps0 * (tau + (1.0 - tau) * math.exp(-beta * angle / math.pi))


@njit_no_arrays
def density_step(eps0: float, k_lambda: float, s_max: float, rho_mean: float, rho_k: float) -> float:
    """epsilon_2 of eq:eps_proj_Slambda: eps0 (1 + Pi_[-S_max, S_max](S_lambda_k))."""
    s = k_lambda * (rho_mean - rho_k) / (1.0 - rho_mean) if rho_mean < 1.0 else -s_max
    return eps0 * (1.0 + min(max(s, -s_max), s_max))  # the projection onto an interval is a clip


@njit_no_arrays
def softmin(x1: float, x2: float, alpha: float) -> float:
    """softmin_alpha(x1, x2) = m - log(exp(-alpha (x1 - m)) + exp(-alpha (x2 - m))) / alpha, m = min."""
    m = min(x1, x2)
    return m - math.log(math.exp(-alpha * (x1 - m)) + math.exp(-alpha * (x2 - m))) / alpha


class ExtensionParams(NamedTuple):
    """Constants of Algorithm alg:adaptive_expand."""

    eps0: float
    tau: float
    beta: float
    softmin_alpha: float
    d0: float
    p_e: float
    k_rep: float
    k_att: float
    k_line: float
    f0: float
    k_lambda: float
    s_lambda_max: float


@njit_no_arrays
def _unit(x: float, y: float, z: float) -> tuple[float, float, float]:
    """v / |v| for v = (x, y, z); the zero vector stays zero."""
    n = math.sqrt(x * x + y * y + z * z)
    return (x / n, y / n, z / n) if n > 0.0 else (x, y, z)


@njit_no_arrays
def total_force(p: ExtensionParams, field: Superquadric, goal: Array, x: Array, has_parent: bool, parent: Array,
                ell: tuple[float, float, float]) -> tuple[float, float, float]:
    """F_tot = F_att + F_rep + F_line at x (eq:total_force); F_line only when the near node has a parent,
    with ell the unit previous direction (eq:previous_direction)."""
    g0, g1, g2 = superquadric_gradient(field, x)
    f0 = p.k_att * (goal[0] - x[0]) - p.k_rep * g0
    f1 = p.k_att * (goal[1] - x[1]) - p.k_rep * g1
    f2 = p.k_att * (goal[2] - x[2]) - p.k_rep * g2
    if has_parent:
        l0, l1, l2 = ell
        v0, v1, v2 = x[0] - parent[0], x[1] - parent[1], x[2] - parent[2]
        along = v0 * l0 + v1 * l1 + v2 * l2
        f0 -= p.k_line * (v0 - along * l0)
        f1 -= p.k_line * (v1 - along * l1)
        f2 -= p.k_line * (v2 - along * l2)
    return f0, f1, f2


@njit_no_arrays
def extend(p: ExtensionParams, field: Superquadric, goal: Array, stream: Array, near: Array,
           has_parent: bool, parent: Array, d_obs: float, rand: Array, rho_mean: float, rho_k: float,
           probe: Array, out: Array) -> None:
    """The new point xi_near + eps d (eq:tree_expand) from the nearest node toward `rand`, into out.

    `probe` (3,) is scratch for the tentative point xi_s. Written per component, with no array
    temporaries (numba would allocate and reference-count each one), in the order of operations
    of the vector formulas, so the result is the same to the bit.
    """
    r0, r1, r2 = _unit(rand[0] - near[0], rand[1] - near[1], rand[2] - near[2])  # eq:rand_direction
    ell = _unit(near[0] - parent[0], near[1] - parent[1], near[2] - parent[2])  # eq:previous_direction
    d0, d1, d2 = r0, r1, r2  # alpha = 0 beyond d0 (eq:alpha): the field need not be evaluated
    if d_obs < p.d0:
        probe[0], probe[1], probe[2] = near[0] + p.eps0 * r0, near[1] + p.eps0 * r1, near[2] + p.eps0 * r2
        f0, f1, f2 = total_force(p, field, goal, probe, has_parent, parent, ell)
        f_norm = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        u0, u1, u2 = (f0 / f_norm, f1 / f_norm, f2 / f_norm) if f_norm > 0.0 else (r0, r1, r2)  # eq:potential_direction
        alpha = adaptive_weight(d_obs, p.d0, f_norm, p.f0)
        d0, d1, d2 = _unit(alpha * u0 + (1.0 - alpha) * r0, alpha * u1 + (1.0 - alpha) * r1,
                           alpha * u2 + (1.0 - alpha) * r2)  # eq:adaptive_direction
        if not (d0 != 0.0 or d1 != 0.0 or d2 != 0.0):
            d0, d1, d2 = r0, r1, r2
    if random(stream) <= p.p_e:  # eq:fallback_cn
        d0, d1, d2 = r0, r1, r2
    angle = 0.0
    if has_parent:
        angle = math.acos(min(max(ell[0] * d0 + ell[1] * d1 + ell[2] * d2, -1.0), 1.0))
    eps1 = turn_step(p.eps0, p.tau, p.beta, angle)
    eps2 = density_step(p.eps0, p.k_lambda, p.s_lambda_max, rho_mean, rho_k)
    step = softmin(eps1, eps2, p.softmin_alpha)
    out[0], out[1], out[2] = near[0] + step * d0, near[1] + step * d1, near[2] + step * d2  # eq:tree_expand
