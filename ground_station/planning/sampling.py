"""Sampling of Stage I: the Voronoi partition with its obstacle densities, and the two samplers.

`Regions` is the Voronoi partition of the workspace into K subregions X_k. The generators
form a regular lattice (cell centres of an n_x x n_y x n_z grid), so each Voronoi cell is
exactly one grid box: uniform sampling inside X_k (eq:sampling) needs no rejection.
`ActiveSampler` is Algorithm alg:bass_srrtstar_cn (Beta priors, Thompson sampling, the
mixture eq:sampling_mixture_cn and the posterior update eq:beta_update);
`UniformSampler` is Tube-RRT*'s uniform sampling with goal bias.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from cable_lift_common.so3 import Array


class Regions:
    """Voronoi partition of the workspace by a lattice of generators, with obstacle densities rho_k^obs."""

    def __init__(self, lower: Array, upper: Array, counts: tuple[int, int, int]) -> None:
        self.lower = np.asarray(lower, float)
        self.upper = np.asarray(upper, float)
        self.counts = np.asarray(counts, dtype=np.int64)
        self.cell = (self.upper - self.lower) / self.counts
        grid = np.stack(np.meshgrid(*[np.arange(n) for n in self.counts], indexing="ij"), axis=-1).reshape(-1, 3)
        self.cell_lower = self.lower + grid * self.cell
        self.generators = self.cell_lower + self.cell / 2.0  # r_k: the Voronoi cells are the grid boxes
        self.density = np.zeros(self.k)

    @property
    def k(self) -> int:
        """K, the number of subregions."""
        return int(np.prod(self.counts))

    def index_of(self, x: Array) -> int:
        """k of the subregion X_k holding point x (nearest generator; ties to the lower cell)."""
        n = self.counts
        i, j, k = (min(max(int((x[a] - self.lower[a]) // self.cell[a]), 0), int(n[a]) - 1) for a in range(3))
        return int((i * n[1] + j) * n[2] + k)

    def sample_in(self, k: int, rng: np.random.Generator) -> Array:
        """A uniform point of X_k (eq:sampling)."""
        return self.cell_lower[k] + rng.uniform(size=3) * self.cell

    def estimate_density(self, blocked: Callable[[Array], Array], samples: int, rng: np.random.Generator) -> Array:
        """Monte Carlo rho_k^obs: the fraction of uniform points of X_k where `blocked` is true."""
        pts = (self.cell_lower[:, None, :] + rng.uniform(size=(self.k, samples, 3)) * self.cell).reshape(-1, 3)
        hits = np.concatenate([blocked(pts[i:i + 512]) for i in range(0, len(pts), 512)])  # cache-sized chunks
        self.density = hits.reshape(self.k, samples).mean(axis=1)
        return self.density

    @property
    def mean_density(self) -> float:
        """rho_obs(X) of eq:eps_proj_Slambda: the mean of the subregion densities."""
        return float(self.density.mean())


@dataclass
class Sample:
    """One sample: the point and the subregion chosen by Thompson sampling (None otherwise)."""

    point: Array
    region: int | None


def beta_prior(density: Array, kappa_p: float) -> tuple[Array, Array]:
    """alpha_k^(0), beta_k^(0) of the Beta prior from the obstacle densities."""
    return 1.0 + kappa_p * (1.0 - density), 1.0 + kappa_p * density


class ActiveSampler:
    """Algorithm alg:bass_srrtstar_cn: eps_u global uniform, else goal (p_g) or a Thompson-chosen subregion."""

    def __init__(self, regions: Regions, goal: Array, epsilon_u: float, p_goal: float, kappa_p: float,
                 rng: np.random.Generator) -> None:
        self.regions = regions
        self.goal = np.asarray(goal, float)
        self.epsilon_u = epsilon_u
        self.p_goal = p_goal
        self.rng = rng
        self.alpha, self.beta = beta_prior(regions.density, kappa_p)

    def sample(self) -> Sample:
        """Draw xi_rand from the mixture eq:sampling_mixture_cn."""
        rng = self.rng
        if rng.uniform() < self.epsilon_u:
            return Sample(rng.uniform(self.regions.lower, self.regions.upper), None)
        if rng.uniform() < self.p_goal:
            return Sample(self.goal.copy(), None)
        theta = rng.beta(self.alpha, self.beta)  # eq:beta_sample
        k = int(np.argmax(theta))  # eq:best_region
        return Sample(self.regions.sample_in(k, rng), k)

    def update(self, sample: Sample, success: bool) -> None:
        """eq:beta_update for the chosen subregion (skipped for uniform and goal samples)."""
        if sample.region is None:
            return
        y = 1.0 if success else 0.0
        self.alpha[sample.region] += y
        self.beta[sample.region] += 1.0 - y


class UniformSampler:
    """Tube-RRT*'s sampling: the goal with probability p_g, else uniform over the workspace."""

    def __init__(self, lower: Array, upper: Array, goal: Array, p_goal: float, rng: np.random.Generator) -> None:
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.goal = np.asarray(goal, float)
        self.p_goal = p_goal
        self.rng = rng

    def sample(self) -> Sample:
        """Draw xi_rand."""
        if self.rng.uniform() < self.p_goal:
            return Sample(self.goal.copy(), None)
        return Sample(self.rng.uniform(self.lower, self.upper), None)

    def update(self, sample: Sample, success: bool) -> None:
        """Uniform sampling learns nothing."""
