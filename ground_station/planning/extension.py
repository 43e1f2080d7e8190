"""Adaptive extension, Algorithm alg:adaptive_expand: potential-guided direction and soft-min step.

The forces are evaluated at the standard RRT* tentative point xi_s = xi_near + eps_0 u_rand
(eq:standard_rrt_expand): at xi_near itself the line term would vanish identically,
since v = xi_near - xi_p is parallel to l (eq:previous_direction). docs/design.md explains.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array

from .vec import norm3, unit3


@dataclass(frozen=True)
class Superquadric:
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
    axis_aligned: bool = False  # all rotations are the identity: skip the frame changes

    def implicit(self, x: Array) -> tuple[Array, Array]:
        """C(xi) of every box and its gradient in world coordinates, (N,), (N, 3)."""
        local = x - self.centers
        if not self.axis_aligned:
            local = np.einsum("nji,nj->ni", self.rotations, local)  # R^T (x - c)
        u = np.abs(local) / self.scales
        a, b = self.a, self.b
        s = u[:, 0] ** (2 * b) + u[:, 1] ** (2 * b)
        c = s ** (a / b) + u[:, 2] ** (2 * a) - 1.0
        s_pow = np.where(s > 0.0, s ** (a / b - 1.0), 0.0) if a < b else s ** (a / b - 1.0)
        g = np.empty_like(local)
        g[:, :2] = 2 * a * s_pow[:, None] * u[:, :2] ** (2 * b - 1)
        g[:, 2] = 2 * a * u[:, 2] ** (2 * a - 1)
        g *= np.sign(local) / self.scales
        return c, g if self.axis_aligned else np.einsum("nij,nj->ni", self.rotations, g)

    def potential(self, x: Array) -> float:
        """Sum over boxes of U(xi), with C floored at c_floor."""
        c, _ = self.implicit(x)
        c = np.maximum(c, self.c_floor)
        return float(np.sum(self.amplitude * np.exp(-self.eta * c) / c))

    def gradient(self, x: Array) -> Array:
        """Analytic grad U summed over boxes; dU/dC = -A exp(-eta C) (eta C + 1) / C^2.

        Where C < c_floor, dU/dC is taken at the floor, so the push still points outwards.
        """
        c, dc = self.implicit(x)
        c = np.maximum(c, self.c_floor)
        du = -self.amplitude * np.exp(-self.eta * c) * (self.eta * c + 1.0) / c**2
        return (du[:, None] * dc).sum(axis=0)


def adaptive_weight(d_obs: float, d0: float, f_norm: float, f0: float) -> float:
    """alpha(xi) = alpha_obs alpha_F of eq:alpha, clipped to [0, 1]."""
    alpha_obs = min(max((d0 - d_obs) / d0, 0.0), 1.0)
    return alpha_obs * f_norm / (f_norm + f0)


def turn_step(eps0: float, tau: float, beta: float, angle: float) -> float:
    """epsilon_1 = eps0 (tau + (1 - tau) exp(-beta theta / pi)), the turn-angle candidate step."""
    return eps0 * (tau + (1.0 - tau) * np.exp(-beta * angle / np.pi))


def density_step(eps0: float, k_lambda: float, s_max: float, rho_mean: float, rho_k: float) -> float:
    """epsilon_2 of eq:eps_proj_Slambda: eps0 (1 + Pi_[-S_max, S_max](S_lambda_k))."""
    s = k_lambda * (rho_mean - rho_k) / (1.0 - rho_mean) if rho_mean < 1.0 else -s_max
    return eps0 * (1.0 + float(np.clip(s, -s_max, s_max)))  # the projection onto an interval is a clip


def softmin(x1: float, x2: float, alpha: float) -> float:
    """softmin_alpha(x1, x2) = m - log(exp(-alpha (x1 - m)) + exp(-alpha (x2 - m))) / alpha, m = min."""
    m = min(x1, x2)
    return m - np.log(np.exp(-alpha * (x1 - m)) + np.exp(-alpha * (x2 - m))) / alpha


@dataclass(frozen=True)
class ExtensionParams:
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


class AdaptiveExtender:
    """Algorithm alg:adaptive_expand: xi_new = xi_near + eps d (eq:tree_expand)."""

    def __init__(self, field: Superquadric | None, goal: Array, p: ExtensionParams, rng: np.random.Generator) -> None:
        self.field = field
        self.goal = np.asarray(goal, float)
        self.p = p
        self.rng = rng

    def force(self, x: Array, parent: Array | None, near: Array) -> Array:
        """F_tot = F_att + F_rep + F_line at x (eq:total_force)."""
        p = self.p
        f = p.k_att * (self.goal - x)
        if self.field is not None:
            f = f - p.k_rep * self.field.gradient(x)
        if parent is not None:
            ell = unit3(near - parent)  # eq:previous_direction
            v = x - parent
            f = f - p.k_line * (v - (v @ ell) * ell)
        return f

    def extend(self, near: Array, parent: Array | None, d_obs: float, rand: Array,
               rho_mean: float, rho_k: float) -> Array:
        """The new point from the nearest node `near` (its parent and obstacle distance) toward `rand`."""
        p = self.p
        u_rand = unit3(rand - near)  # eq:rand_direction
        fused = u_rand  # alpha = 0 beyond d0 (eq:alpha): the field need not be evaluated
        if d_obs < p.d0:
            f = self.force(near + p.eps0 * u_rand, parent, near)
            f_norm = norm3(f)
            u_f = f / f_norm if f_norm > 0.0 else u_rand  # eq:potential_direction
            alpha = adaptive_weight(d_obs, p.d0, f_norm, p.f0)
            fused = unit3(alpha * u_f + (1.0 - alpha) * u_rand)  # eq:adaptive_direction
            if not np.any(fused):
                fused = u_rand
        d = u_rand if self.rng.uniform() <= p.p_e else fused  # eq:fallback_cn
        angle = 0.0
        if parent is not None:
            angle = float(np.arccos(np.clip(unit3(near - parent) @ d, -1.0, 1.0)))
        eps1 = turn_step(p.eps0, p.tau, p.beta, angle)
        eps2 = density_step(p.eps0, p.k_lambda, p.s_lambda_max, rho_mean, rho_k)
        return near + softmin(eps1, eps2, p.softmin_alpha) * d  # eq:tree_expand
