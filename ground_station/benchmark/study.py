"""The study: for each seed, the four variants and the OMPL peers, in worker processes (one per seed).

Each seed runs in a fresh worker process, because OMPL seeds once per process. Our planners
stop at the first solution (like the OMPL peers) unless `anytime` is set, under the same
time cap. Before timing, each worker runs every variant briefly once, so no planner pays
the process's first-call costs for the others (measured: 1 to 1.4 ms for whichever ran
first) and the run order does not rank them.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import signal
import traceback
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.context import BaseContext
from multiprocessing.process import BaseProcess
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


STUDY_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _seed_process(spec: StudySpec, seed: int, out: Connection) -> None:
    """One seed in a forked worker. Ctrl-C (sent to the whole process group) is the parent's to handle, and the
    parent ends a worker with SIGKILL; both signals were blocked across the fork, so the parent's handlers never
    run here. The result goes back on the worker's own pipe, then the process ends at once: it prints nothing, and
    a lock another thread of the parent held at the fork (a console's) must not be waited on at exit."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STUDY_SIGNALS)
    try:
        result: tuple[bool, Any] = (True, run_seed(spec, seed))
    except Exception:
        result = (False, traceback.format_exc())
    out.send(result)
    out.close()
    os._exit(0)


def _start_seed(ctx: BaseContext, spec: StudySpec, seed: int) -> tuple[Connection, BaseProcess]:
    """Fork the worker of one seed with SIGINT and SIGTERM blocked (it sets its own handlers first): its pipe's
    reading end and the process."""
    reader, writer = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_seed_process, args=(spec, seed, writer), daemon=True)
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STUDY_SIGNALS)
    try:
        proc.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        writer.close()  # the worker holds the only writing end: its death is the reader's end of file
    return reader, proc


def _collect_seed(reader: Connection, proc: BaseProcess, seed: int) -> list[dict[str, Any]]:
    """A finished worker's runs; a worker that failed or died is a bug, reported with what it said."""
    try:
        ok, payload = reader.recv()
    except EOFError:
        proc.join()
        raise RuntimeError(f"the worker of seed {seed} ended (exit code {proc.exitcode}) without a result") from None
    finally:
        reader.close()
    proc.join()
    if not ok:
        raise RuntimeError(f"seed {seed} failed in its worker:\n{payload}")
    return payload


def run_study(spec: StudySpec, progress: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """All seeds, at most `spec.workers` at a time, each in a fresh forked process; runs sorted by seed.

    OMPL is imported only inside the workers, so each forked worker seeds a pristine OMPL. Each worker has its own
    pipe and nothing else shared: multiprocessing's Pool, whose terminate() can race its refilling of a worker
    after its one task (the new worker then waits forever on a queue lock), was only safe on the normal path. On
    any exit (done, Ctrl-C, a failed seed) the workers still running are killed and reaped.
    """
    warm_up()  # compile or load the search kernel once; the forked workers inherit it
    ctx = mp.get_context("fork")
    waiting = list(range(spec.seeds))[::-1]
    running: dict[Connection, tuple[int, BaseProcess]] = {}
    runs: list[dict[str, Any]] = []
    try:
        while waiting or running:
            while waiting and len(running) < spec.workers:
                seed = waiting.pop()
                reader, proc = _start_seed(ctx, spec, seed)
                running[reader] = (seed, proc)
            for reader in wait(list(running)):
                seed, proc = running.pop(reader)
                runs.extend(_collect_seed(reader, proc, seed))
                if progress is not None:
                    progress(1)
    finally:
        for reader, (_, proc) in running.items():
            proc.kill()
            proc.join()
            reader.close()
    order = {name: i for i, name in enumerate(spec.variants + spec.peers)}
    return sorted(runs, key=lambda r: (order[r["planner"]], r["seed"]))
