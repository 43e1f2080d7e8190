"""Sampling of Stage I: the Voronoi partition with its obstacle densities, and the two samplers.

`Regions` is the Voronoi partition of the workspace into K subregions X_k. The generators
form a regular lattice (cell centres of an n_x x n_y x n_z grid), so each Voronoi cell is
exactly one grid box: uniform sampling inside X_k (eq:sampling) needs no rejection.
`draw_sample` and `update_posterior` are Algorithm alg:bass_srrtstar_cn (Beta priors, Thompson
sampling, the mixture eq:sampling_mixture_cn and the posterior update eq:beta_update) or, with
`mixed` false, Tube-RRT*'s uniform sampling with goal bias; they are compiled because the
search kernel draws every sample through them, from the inlined PCG64 stream of pcg64.py.
`ActiveSampler` / `UniformSampler` call them from Python.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any, Callable, NamedTuple

import numpy as np

from cable_lift_common.compiled import njit, njit_no_arrays
from cable_lift_common.so3 import Array

from .pcg64 import exponential, load, normal, store, uniform


@njit_no_arrays
def region_index(lower: Array, cell: Array, counts: Array, x: Array) -> int:
    """k of the subregion X_k holding x (nearest lattice generator; ties to the lower cell)."""
    idx = 0
    for a in range(3):
        i = min(max(int(math.floor((x[a] - lower[a]) / cell[a])), 0), counts[a] - 1)
        idx = idx * counts[a] + i
    return idx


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
        return region_index(self.lower, self.cell, self.counts, np.asarray(x, float))

    def sample_in(self, k: int, stream: Array) -> Array:
        """A uniform point of X_k (eq:sampling), drawn from a pcg64 stream."""
        out = np.empty(3)
        _sample_box(self.cell_lower[k], self.cell, stream, out)
        return out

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


DENSITY_SEED = 20251  # the densities' Monte Carlo stream: a property of the world, the same for every search seed
_densities: "weakref.WeakKeyDictionary[Any, dict[tuple, Array]]" = weakref.WeakKeyDictionary()


def world_densities(world: Any, regions: Regions, samples: int) -> Array:
    """rho_k^obs of `world` on this partition, estimated once per world and process from DENSITY_SEED's stream, so
    every seed's search sees the same densities and pays for them once (their cost is setup, not search)."""
    key = (tuple(regions.counts), tuple(regions.lower), tuple(regions.upper), samples)
    cache = _densities.setdefault(world, {})
    if key not in cache:
        cache[key] = regions.estimate_density(lambda x: world.clearance(x) <= 0.0, samples,
                                              np.random.default_rng(DENSITY_SEED)).copy()
    return cache[key]


@dataclass
class Sample:
    """One sample: the point and the subregion chosen by Thompson sampling (None otherwise)."""

    point: Array
    region: int | None


def beta_prior(density: Array, kappa_p: float) -> tuple[Array, Array]:
    """alpha_k^(0), beta_k^(0) of the Beta prior from the obstacle densities."""
    return 1.0 + kappa_p * (1.0 - density), 1.0 + kappa_p * density


@njit_no_arrays
def tsang_constants(shape: float) -> tuple[float, float]:
    """d = shape - 1/3 and c = 1 / sqrt(9 d) of Marsaglia and Tsang's gamma sampler."""
    d = shape - 1.0 / 3.0
    return d, 1.0 / math.sqrt(9.0 * d)


@njit(cache=True)
def tsang_table(alpha: Array, beta: Array) -> Array:
    """(K, 4) constants for the Beta(alpha_k, beta_k) draws."""
    out = np.empty((alpha.shape[0], 4))
    for k in range(alpha.shape[0]):
        out[k, 0], out[k, 1] = tsang_constants(alpha[k])
        out[k, 2], out[k, 3] = tsang_constants(beta[k])
    return out


@njit(inline="always")
def _standard_gamma(r: tuple, shape: float, d: float, c: float) -> tuple:
    """(A Gamma(shape, 1) variate, new stream state) for shape >= 1 (the Beta posteriors never go below 1).

    NumPy's own algorithm (the exponential at shape 1, else Marsaglia and Tsang's squeeze and
    rejection), so Generator.beta(a, b) == x / (x + y) draw for draw when max(a, b) > 1 (NumPy
    switches to Johnk's algorithm when both are <= 1); d and c come precomputed.
    """
    if shape == 1.0:
        return exponential(r)
    while True:
        v = -1.0
        while v <= 0.0:
            x, r = normal(r)
            v = 1.0 + c * x
        v = v * v * v
        u, r = uniform(r)
        if u < 1.0 - 0.0331 * (x * x) * (x * x):
            return d * v, r
        if math.log(u) < 0.5 * x * x + d * (1.0 - v + math.log(v)):
            return d * v, r


class SamplerState(NamedTuple):
    """What a draw needs; `alpha`, `beta` are the posteriors, updated in place."""

    lower: Array
    extent: Array  # upper - lower of the workspace
    cell_lower: Array  # (K, 3)
    cell: Array
    goal: Array
    alpha: Array  # (K,)
    beta: Array  # (K,)
    tsang: Array  # (K, 4): Marsaglia-Tsang constants (d, c) of alpha_k and of beta_k, kept with them
    epsilon_u: float  # mixed only
    p_goal: float
    mixed: bool  # Algorithm alg:bass_srrtstar_cn; else uniform + goal bias


@njit(inline="always")
def _uniform_in(lower: Array, size: Array, r: tuple, out: Array) -> tuple:
    """A uniform point of the box lower + [0, size] into out; returns the new stream state."""
    for a in range(3):
        u, r = uniform(r)
        out[a] = lower[a] + u * size[a]
    return r


@njit_no_arrays
def _sample_box(lower: Array, size: Array, stream: Array, out: Array) -> None:
    """`_uniform_in` on a stream in place (for Python callers)."""
    store(stream, _uniform_in(lower, size, load(stream), out))


@njit_no_arrays
def _thompson(s: SamplerState, r: tuple) -> tuple:
    """(argmax_k theta_k with theta_k ~ Beta(alpha_k, beta_k), first index on ties; new stream state)."""
    best, best_theta = 0, -1.0
    for k in range(s.alpha.shape[0]):
        x, r = _standard_gamma(r, s.alpha[k], s.tsang[k, 0], s.tsang[k, 1])
        y, r = _standard_gamma(r, s.beta[k], s.tsang[k, 2], s.tsang[k, 3])
        theta = x / (x + y)  # eq:beta_sample
        if theta > best_theta:
            best, best_theta = k, theta  # eq:best_region
    return best, r


@njit_no_arrays
def draw_sample(s: SamplerState, stream: Array, out: Array) -> int:
    """Write xi_rand into out; returns the Thompson-chosen subregion, or -1 (uniform or goal sample)."""
    r = load(stream)
    region = -1
    global_uniform = False
    if s.mixed:
        u, r = uniform(r)
        global_uniform = u < s.epsilon_u
    if global_uniform:
        r = _uniform_in(s.lower, s.extent, r, out)
    else:
        u, r = uniform(r)
        if u < s.p_goal:
            out[0], out[1], out[2] = s.goal[0], s.goal[1], s.goal[2]
        elif not s.mixed:
            r = _uniform_in(s.lower, s.extent, r, out)
        else:
            region, r = _thompson(s, r)
            r = _uniform_in(s.cell_lower[region], s.cell, r, out)  # eq:sampling
    store(stream, r)
    return region


@njit_no_arrays
def update_posterior(s: SamplerState, region: int, success: bool) -> None:
    """eq:beta_update for the chosen subregion (skipped for uniform and goal samples, region -1)."""
    if region < 0:
        return
    if success:
        s.alpha[region] += 1.0
        s.tsang[region, 0], s.tsang[region, 1] = tsang_constants(s.alpha[region])
    else:
        s.beta[region] += 1.0
        s.tsang[region, 2], s.tsang[region, 3] = tsang_constants(s.beta[region])


class _Sampler:
    """Python access to `draw_sample` / `update_posterior` (the search kernel takes `state`)."""

    def __init__(self, state: SamplerState, stream: Array) -> None:
        self.state = state
        self.stream = stream

    @property
    def alpha(self) -> Array:
        return self.state.alpha

    @property
    def beta(self) -> Array:
        return self.state.beta

    def sample(self) -> Sample:
        """Draw xi_rand."""
        out = np.empty(3)
        k = draw_sample(self.state, self.stream, out)
        return Sample(out, None if k < 0 else int(k))

    def update(self, sample: Sample, success: bool) -> None:
        """The posterior update for the sample's subregion."""
        update_posterior(self.state, -1 if sample.region is None else sample.region, success)


class ActiveSampler(_Sampler):
    """Algorithm alg:bass_srrtstar_cn: eps_u global uniform, else goal (p_g) or a Thompson-chosen subregion."""

    def __init__(self, regions: Regions, goal: Array, epsilon_u: float, p_goal: float, kappa_p: float,
                 stream: Array) -> None:
        alpha, beta = beta_prior(regions.density, kappa_p)
        super().__init__(SamplerState(regions.lower, regions.upper - regions.lower, regions.cell_lower, regions.cell,
                                      np.asarray(goal, float), alpha, beta, tsang_table(alpha, beta),
                                      float(epsilon_u), float(p_goal), True),
                         stream)


class UniformSampler(_Sampler):
    """Tube-RRT*'s sampling: the goal with probability p_g, else uniform over the workspace."""

    def __init__(self, lower: Array, upper: Array, goal: Array, p_goal: float, stream: Array) -> None:
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        ones = np.ones(1)
        super().__init__(SamplerState(lower, upper - lower, lower[None, :], upper - lower, np.asarray(goal, float),
                                      ones, ones.copy(), tsang_table(ones, ones), 0.0, float(p_goal), False), stream)
