"""Benchmark: world clearance queries per second, for 1 and for 1000 points per call.

Run: python -m cable_lift_common.bench_clearance [MISSION] [--repeats N]
Prints the median over repeats of the time per call and the points (queries) per second.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from .mission import load_mission


def time_calls(fn, arg, repeats: int, inner: int) -> float:
    """Median seconds per call of fn(arg) over `repeats` batches of `inner` calls."""
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn(arg)
        samples.append((time.perf_counter() - t0) / inner)
    return float(np.median(samples))


def main(argv: list[str] | None = None) -> int:
    """Print a table of clearance-query throughput on the mission's world."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mission", nargs="?", default="missions/paper_dense_cubes.toml")
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args(argv)
    m = load_mission(args.mission)
    w = m.world
    rng = np.random.default_rng(0)
    table = Table(title=f"clearance on {m.name}: {w.num_obstacles} boxes, {platform.processor() or platform.machine()}")
    for col in ("query", "points/call", "median time/call", "points/s"):
        table.add_column(col)
    brute = lambda p: np.minimum(w.obstacle_distances(p).min(axis=1), w.boundary_clearance(p))  # noqa: E731
    rows = [
        ("brute force, all boxes", 1, brute, rng.uniform(w.lower, w.upper, (1, 3))),
        ("brute force, all boxes", 1000, brute, rng.uniform(w.lower, w.upper, (1000, 3))),
        ("clearance_at (float)", 1, w.clearance_at, rng.uniform(w.lower, w.upper)),
        ("point_query() (3 floats, OMPL's path)", 1, lambda p, q=w.point_query(): q(*p),
         tuple(rng.uniform(w.lower, w.upper).tolist())),
        ("clearance (vector)", 1, w.clearance, rng.uniform(w.lower, w.upper, (1, 3))),
        ("clearance (vector)", 1000, w.clearance, rng.uniform(w.lower, w.upper, (1000, 3))),
        ("segment_clearance (exact)", 1, lambda ab: w.segment_clearance(*ab), rng.uniform(w.lower, w.upper, (2, 3))),
    ]
    for name, n, fn, arg in rows:
        inner = 2000 if n == 1 else 50
        if "segment" in name:
            inner = 200
        t = time_calls(fn, arg, args.repeats, inner)
        table.add_row(name, str(n), f"{t * 1e6:.1f} us", f"{n / t:,.0f}")
    Console().print(table)
    t = w.clearance_tables
    print(f"candidate grid: {t.shape.tolist()} cells, {t.candidates.size / (t.starts.size - 1):.1f} boxes per cell on average")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
