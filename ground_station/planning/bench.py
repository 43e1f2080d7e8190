"""Benchmark: Stage I time per iteration per variant, and what each compiled step costs.

Run: python -m ground_station.planning.bench [MISSION] [--seeds N] [--calls N]
Part 1 runs every variant on seeds 0..N-1 in this process (first solution, the mission's
[planner] budget) and prints median T_first, iterations and microseconds per iteration.
Part 2 grows an enhanced tree for the median iteration count, then times each step of one
iteration on it, called `--calls` times from a compiled loop (median of 7 repeats): a
per-call price list to set against the per-iteration total.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from cable_lift_common.compiled import njit
from cable_lift_common.mission import load_mission
from cable_lift_common.params.planner import VARIANTS

from . import search as kernel
from .extension import superquadric_gradient
from .node_grid import grid_nearest
from .pcg64 import new_stream
from .sampling import draw_sample
from .tube_rrt import TubeRRTStar


@njit(cache=True)
def _draws(s, stream, n):  # noqa: ANN001, ANN202 - numba signatures
    out, acc = np.empty(3), 0
    for _ in range(n):
        acc += draw_sample(s, stream, out)
    return acc


@njit(cache=True)
def _nearest(g, t, pts):  # noqa: ANN001, ANN202
    acc = 0
    for i in range(pts.shape[0]):
        acc += grid_nearest(g, t, pts[i])[0]
    return acc


@njit(cache=True)
def _steer(k, f, g, t, stream, pts):  # noqa: ANN001, ANN202
    acc, probe, out = 0.0, np.empty(3), np.empty(3)
    for i in range(pts.shape[0]):
        kernel.steer(k, f, t, stream, grid_nearest(g, t, pts[i])[0], pts[i], probe, out)
        acc += out[0]
    return acc


@njit(cache=True)
def _field(sq, pts):  # noqa: ANN001, ANN202
    acc = 0.0
    for i in range(pts.shape[0]):
        acc += superquadric_gradient(sq, pts[i])[0]
    return acc


@njit(cache=True)
def _admit(k, tables, f, g, t, stream, pts, work, counters):  # noqa: ANN001, ANN202
    acc, probe, x = 0, np.empty(3), np.empty(3)
    for i in range(pts.shape[0]):
        j = grid_nearest(g, t, pts[i])[0]
        kernel.steer(k, f, t, stream, j, pts[i], probe, x)
        acc += kernel.admit(k, tables, t, j, x, work, counters)
    return acc


@njit(cache=True)
def _neighbours(k, t, pts, r):  # noqa: ANN001, ANN202
    out, acc = np.empty(t.radius.shape[0], dtype=np.int64), 0
    for i in range(pts.shape[0]):
        acc += kernel.certified_neighbours(k, t, pts[i], r, out)
    return acc


def _median_call_us(fn, args: tuple, calls: int) -> float:  # noqa: ANN001
    fn(*args)
    times = []
    for _ in range(7):
        t0 = time.perf_counter()
        fn(*args)
        times.append((time.perf_counter() - t0) / calls)
    return statistics.median(times) * 1e6


def main(argv: list[str] | None = None) -> int:
    """Print the per-variant table and the per-step price list."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mission", nargs="?", default="missions/paper_dense_cubes.toml")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--calls", type=int, default=3000)
    args = parser.parse_args(argv)
    m = load_mission(args.mission)
    m.world.prepare_queries()
    console = Console()
    table = Table(title=f"Stage I on {m.name}, seeds 0..{args.seeds - 1}, {platform.machine()}, one process")
    for col in ("variant", "T_first median (ms)", "iterations median", "us / iteration median"):
        table.add_column(col)
    iterations_enhanced = 0
    for variant in VARIANTS:
        t_first, its, per_it = [], [], []
        for seed in range(args.seeds):
            metrics = TubeRRTStar(m.world, m.start, m.goal, m.r_min, m.spec.planner, variant=variant,
                                  seed=seed).run().metrics
            t_first.append(metrics["t_first_s"] if metrics["success"] else float("inf"))
            its.append(metrics["iterations"])
            per_it.append(metrics["time_s"] / max(metrics["iterations"], 1) * 1e6)
        if variant == "enhanced":
            iterations_enhanced = int(statistics.median(its))
        table.add_row(variant, f"{statistics.median(t_first) * 1e3:.1f}", f"{statistics.median(its):.0f}",
                      f"{statistics.median(per_it):.1f}")
    console.print(table)

    planner = TubeRRTStar(m.world, m.start, m.goal, m.r_min, m.spec.planner, variant="enhanced", seed=0)
    planner.run(budget=iterations_enhanced)
    t, g, n = planner.tree.arrays, planner.tree.grid, args.calls
    rng = np.random.default_rng(1)
    pts = rng.uniform(m.world.lower, m.world.upper, (n, 3))
    near_tree = t.pos[rng.integers(0, t.size[0], n)] + rng.normal(0.0, 1.0, (n, 3))
    k, f, tables = planner.constants, planner.field, m.world.clearance_tables
    stream = new_stream(1)
    steps = [
        ("draw_sample (mixture; Thompson over K regions in 64 %)", _draws, (planner.sampler.state, stream, n)),
        ("grid_nearest (uniform points)", _nearest, (g, t, pts)),
        ("superquadric_gradient (near the tree)", _field, (f.potential, near_tree)),
        ("nearest + steer (adaptive extension)", _steer, (k, f, g, t, stream, pts)),
        ("nearest + steer + admit (tube core)", _admit, (k, tables, f, g, t, stream, pts, planner.work, planner.counters.copy())),
        ("certified_neighbours (r = 2 m, near the tree)", _neighbours, (k, t, near_tree, 2.0)),
    ]
    prices = Table(title=f"compiled steps on the enhanced tree of seed 0 after {iterations_enhanced} iterations "
                         f"({t.size[0]} nodes), median of 7 x {n} calls")
    prices.add_column("step")
    prices.add_column("us per call")
    for name, fn, fn_args in steps:
        prices.add_row(name, f"{_median_call_us(fn, fn_args, n):.2f}")
    console.print(prices)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
