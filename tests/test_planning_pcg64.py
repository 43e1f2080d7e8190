"""The search's inlined PCG64 stream gives exactly NumPy's draws: uniform, normal, exponential, gamma and beta."""

from __future__ import annotations

import numpy as np
import pytest

from cable_lift_common.compiled import njit
from ground_station.planning.pcg64 import _EXP_R, _NOR_R, exponential, load, new_stream, normal, random, store, uniform
from ground_station.planning.sampling import ActiveSampler, Regions, _standard_gamma, _thompson, tsang_constants


@njit(cache=True)
def _draws(stream, kinds, out):  # noqa: ANN001, ANN202 - kinds[i]: 0 uniform, 1 normal, 2 exponential
    r = load(stream)
    for i in range(kinds.shape[0]):
        if kinds[i] == 0:
            out[i], r = uniform(r)
        elif kinds[i] == 1:
            out[i], r = normal(r)
        else:
            out[i], r = exponential(r)
    store(stream, r)


@njit(cache=True)
def _betas(stream, a, b, n, out):  # noqa: ANN001, ANN202
    da, ca = tsang_constants(a)
    db, cb = tsang_constants(b)
    r = load(stream)
    for i in range(n):
        x, r = _standard_gamma(r, a, da, ca)
        y, r = _standard_gamma(r, b, db, cb)
        out[i] = x / (x + y)
    store(stream, r)


@njit(cache=True)
def _thompson_choices(state, stream, out):  # noqa: ANN001, ANN202
    r = load(stream)
    for i in range(out.shape[0]):
        out[i], r = _thompson(state, r)
    store(stream, r)


@pytest.mark.parametrize("seed", [0, 7, 2**40 + 3])
def test_interleaved_draws_equal_numpys_generator(seed: int) -> None:
    """200 000 draws of mixed kinds (the ziggurat tails included: ~1 % of normals) equal default_rng's, and the
    streams stay in step afterwards."""
    kinds = np.random.default_rng(seed + 1).integers(0, 3, 200_000)
    stream, ref = new_stream(seed), np.random.default_rng(seed)
    out = np.empty(kinds.size)
    _draws(stream, kinds, out)
    calls = (ref.random, ref.standard_normal, ref.standard_exponential)
    expected = np.array([calls[k]() for k in kinds])
    assert np.array_equal(out, expected)
    assert np.abs(out[kinds == 1]).max() > _NOR_R  # the base strip's tail ran (the wedges are ~1 % of draws)
    assert out[kinds == 2].max() > _EXP_R
    assert random(stream) == ref.random()


@pytest.mark.parametrize("a,b", [(11.0, 1.0), (1.0, 11.0), (3.5, 7.25), (37.0, 2.0)])
def test_beta_draws_equal_numpys_beta(a: float, b: float) -> None:
    """x / (x + y) of two stream gammas is Generator.beta(a, b), draw for draw, when max(a, b) > 1 (NumPy
    uses Johnk's algorithm when both are <= 1; x / (x + y) is then still exactly Beta distributed)."""
    stream, ref = new_stream(11), np.random.default_rng(11)
    out = np.empty(20_000)
    _betas(stream, a, b, out.size, out)
    assert np.array_equal(out, ref.beta(a, b, size=out.size))


def test_a_thompson_choice_is_the_argmax_of_each_regions_numpy_beta_draw() -> None:
    """eq:beta_sample and eq:best_region: region by region, theta_k is Generator.beta(alpha_k, beta_k) drawn from
    the same stream (each region's own cached Marsaglia-Tsang constants), and the choice is the largest theta_k."""
    regions = Regions(np.zeros(3), np.full(3, 2.0), (2, 2, 1))
    regions.density = np.array([0.3, 0.0, 0.6, 0.1])
    state = ActiveSampler(regions, np.ones(3), 0.0, 0.0, 10.0, new_stream(0)).state  # alpha 8 11 5 10, beta 4 1 7 2
    stream, ref = new_stream(3), np.random.default_rng(3)
    out = np.empty(300, np.int64)
    _thompson_choices(state, stream, out)
    expected = [np.argmax([ref.beta(a, b) for a, b in zip(state.alpha, state.beta)]) for _ in range(out.size)]
    np.testing.assert_array_equal(out, expected)
    assert len(set(out)) == 3  # three regions win somewhere: the test sees more than one argmax
