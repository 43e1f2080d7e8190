"""The study: for each seed, the four variants and the OMPL peers, in worker processes (one per seed).

Each task is one seed in a fresh worker process (`maxtasksperchild=1`), because OMPL
seeds once per process. Our planners stop at the first solution (like the OMPL peers)
unless `anytime` is set, under the same time cap. Before timing, each worker runs every
variant briefly once, so no planner pays the process's first-call costs for the others
(measured: 1 to 1.4 ms for whichever ran first) and the run order does not rank them.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import signal
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from cable_lift_common.mission import load_mission
from cable_lift_common.params.planner import VARIANTS

from ..planning import make_planner, warm_up

WARM_UP_SEED = 2**31 - 1  # a seed no study uses: the warm-up's search does not touch the timed ones
WARM_UP_ITERATIONS = 50


@dataclass(frozen=True)
class StudySpec:
    """What to run: mission file, seeds, iteration budget, time cap, peers, anytime mode, workers."""

    mission: Path
    seeds: int = 50
    budget: int = 20000
    time_limit_s: float = 30.0
    variants: tuple[str, ...] = VARIANTS
    peers: tuple[str, ...] = ()
    anytime: bool = False
    workers: int = 2


def run_seed(spec: StudySpec, seed: int) -> list[dict[str, Any]]:
    """Every variant and every peer on one seed (the body of one worker process)."""
    mission = load_mission(spec.mission)
    mission.world.prepare_queries()  # before any timing: every planner and peer meets the same world
    params = dataclasses.replace(mission.spec.planner, stop_at_first=not spec.anytime,
                                 time_limit_s=spec.time_limit_s, max_iterations=spec.budget)
    for variant in spec.variants:  # each planner's first call in a process pays a one-time cost: not timed
        make_planner(mission, params, seed=WARM_UP_SEED, variant=variant).run(WARM_UP_ITERATIONS)
    runs: list[dict[str, Any]] = []
    for variant in spec.variants:
        result = make_planner(mission, params, seed=seed, variant=variant).run(spec.budget)
        run = {"planner": variant, **result.metrics}
        if result.success:
            run.update(waypoints=result.waypoints, radii=result.radii, tree=result.tree)
        runs.append(run)
    if spec.peers:
        from .ompl_peers import run_peers

        runs.extend(run_peers(mission, seed, spec.time_limit_s, spec.peers))
    return runs


def _task(args: tuple[StudySpec, int]) -> list[dict[str, Any]]:
    return run_seed(*args)


def _worker_signals() -> None:
    """Pool worker initializer: Ctrl-C (sent to the whole process group) is the parent's to handle, and the
    parent's pool then ends its workers with SIGTERM, which must kill them outright (not raise
    KeyboardInterrupt through the inherited handler of cli.py): no worker prints a traceback of its own."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def run_study(spec: StudySpec, progress: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """All seeds on `spec.workers` processes (fork, one fresh process per seed); runs sorted by seed.

    OMPL is imported only inside the workers, so each forked worker seeds a pristine OMPL.
    """
    warm_up()  # compile or load the search kernel once; the forked workers inherit it
    ctx = mp.get_context("fork")
    runs: list[dict[str, Any]] = []
    with ctx.Pool(spec.workers, initializer=_worker_signals, maxtasksperchild=1) as pool:
        for seed_runs in pool.imap_unordered(_task, [(spec, s) for s in range(spec.seeds)]):
            runs.extend(seed_runs)
            if progress is not None:
                progress(1)
        # let the workers exit on their own: the exit's terminate() can race the pool's refilling of a worker
        # after its one task, and the new worker then waits forever on a queue lock its killed peer held
        pool.close()
        pool.join()
    order = {name: i for i, name in enumerate(spec.variants + spec.peers)}
    return sorted(runs, key=lambda r: (order[r["planner"]], r["seed"]))
