"""`python -m tests.mutation` (`make mutation`): a seeded sample of mutants of each core module, and their score.

Each worker owns a scratch clone of the committed HEAD (the working tree is never touched). For
each target of targets.toml it runs the module's tests once unmutated (they must pass), then for
each sampled mutant writes the mutated module into its clone, runs the tests with `-x` under a
time limit, and restores the file: a failure or a timeout kills the mutant, a pass lets it survive.
Mutants listed in equivalent.toml (no behaviour can tell them apart, with the reason) are left out
of the score. numba kernels need no care: compiled.py keys the on-disk cache by a hash of every
compiled source, so a mutated kernel compiles afresh and the restored one finds its cache again.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import random
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from .operators import Mutant, mutants_of

REPO = Path(__file__).resolve().parents[2]
_MIN_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class Target:
    """A module to mutate and the test files that should notice."""

    module: str
    tests: tuple[str, ...]


@dataclass
class Outcome:
    """What one mutant did to its module's tests."""

    module: str
    description: str
    operator: str
    verdict: str  # "killed", "timeout" (counted as killed) or "survived"
    seconds: float


def load_targets(clone: Path, modules: list[str] | None) -> list[Target]:
    """The clone's targets.toml, restricted to `modules` (path suffixes) when given; test files the clone does not
    have are dropped."""
    data = tomllib.loads((clone / "tests" / "mutation" / "targets.toml").read_text())
    targets = []
    for row in data["target"]:
        if modules and not any(row["module"].endswith(m) for m in modules):
            continue
        tests = tuple(t for t in row["tests"] if (clone / t).is_file())
        targets.append(Target(row["module"], tests))
    return targets


def equivalent_keys(clone: Path) -> dict[tuple[str, str], str]:
    """(module, description) -> reason, from the clone's equivalent.toml."""
    path = clone / "tests" / "mutation" / "equivalent.toml"
    rows = tomllib.loads(path.read_text()).get("mutant", []) if path.is_file() else []
    return {(r["module"], r["mutant"]): r["reason"] for r in rows}


def stale_entries(mutants: dict[str, list[Mutant]], equivalent: dict[tuple[str, str], str]) -> set[tuple[str, str]]:
    """Entries of equivalent.toml that match no mutant of the code now (an edit moved or removed their line)."""
    live = {(module, m.description) for module, points in mutants.items() for m in points}
    return {key for key in equivalent if key[0] in mutants and key not in live}


def sample(module: str, mutants: list[Mutant], per_module: int, seed: int, equivalent: dict[tuple[str, str], str],
           shard: tuple[int, int]) -> tuple[list[Mutant], int]:
    """This shard's part of a seeded sample of the module's non-equivalent mutants, and how many it has in all."""
    points = [m for m in mutants if (module, m.description) not in equivalent]
    rng = random.Random(f"{seed}:{module}")
    chosen = sorted(rng.sample(points, min(per_module, len(points))), key=lambda m: m.start) if per_module else points
    index, count = shard
    return [m for k, m in enumerate(chosen) if k % count == index], len(points)


def make_clone(base: Path, name: str) -> Path:
    """A scratch clone of the committed HEAD, sharing nothing with the working tree."""
    path = base / name
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(REPO), str(path)], check=True)
    return path


def run_tests(clone: Path, tests: tuple[str, ...], timeout: float) -> tuple[str, float]:
    """("passed" | "failed" | "timeout", seconds) for the test files in this clone."""
    # NUMBA_BOUNDSCHECK: an index a mutant pushes out of bounds raises in a kernel instead of reading or writing
    # past the array unnoticed (numba does not check by default)
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", NUMBA_BOUNDSCHECK="1")
    env.pop("NUMBA_CACHE_DIR", None)  # the clone's own .numba_cache, keyed by its sources
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                              cwd=clone, env=env, capture_output=True, timeout=timeout, start_new_session=True)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0
    return ("passed" if proc.returncode == 0 else "failed"), time.perf_counter() - t0


def run_baselines(clones: list[Path], targets: list[Target], console: Console) -> tuple[dict[str, float], set[str]]:
    """Seconds each target's tests take unmutated (the clones share the targets out), and the targets whose tests
    fail unmutated (they are skipped: a mutant cannot be judged against a failing suite)."""
    seconds: dict[str, float] = {}
    failing: list[str] = []

    def run(clone: Path, mine: list[Target]) -> None:
        for target in mine:
            verdict, took = run_tests(clone, target.tests, 1800.0)
            seconds[target.module] = took
            if verdict != "passed":
                failing.append(target.module)

    with console.status("baseline: each target's tests on the unmutated code"):
        threads = [threading.Thread(target=run, args=(c, targets[k::len(clones)])) for k, c in enumerate(clones)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    for module in failing:
        console.print(f"[red]{module}: its tests fail on the unmutated code; skipped (fix that first)[/red]")
    return seconds, set(failing)


def _drop_mutant_caches(clone: Path, keep: set[str]) -> None:
    """Remove numba cache directories of mutated sources (any digest not seen unmutated)."""
    cache = clone / ".numba_cache"
    if cache.is_dir():
        for entry in cache.iterdir():
            if entry.name not in keep:
                shutil.rmtree(entry, ignore_errors=True)


def mutate_and_test(clone: Path, target: Target, mutant: Mutant, timeout: float, keep: set[str]) -> Outcome:
    """Apply one mutant in the clone, run the tests, restore the module."""
    path = clone / target.module
    original = path.read_text()
    try:
        path.write_text(mutant.apply(original))
        verdict, seconds = run_tests(clone, target.tests, timeout)
    finally:
        path.write_text(original)
        _drop_mutant_caches(clone, keep)
    name = {"failed": "killed", "timeout": "timeout", "passed": "survived"}[verdict]
    return Outcome(target.module, mutant.description, mutant.operator, name, seconds)


def main() -> int:
    """Parse the flags, run the sample, print the scores and write the JSON report."""
    ap = argparse.ArgumentParser(prog="python -m tests.mutation", description=__doc__.splitlines()[0])
    ap.add_argument("--per-module", type=int, default=10, help="mutants sampled per module (0: all); default 10")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sample (the same seed, the same mutants)")
    ap.add_argument("--workers", type=int, default=2, help="parallel scratch clones (default 2)")
    ap.add_argument("--modules", nargs="*", help="only targets whose path ends with one of these")
    ap.add_argument("--shard", default="0/1", help="K/N: run the K-th of N interleaved parts of the sample")
    ap.add_argument("--out", default=str(REPO / "logs" / "mutation"), help="directory of the JSON report")
    args = ap.parse_args()
    index, count = (int(x) for x in args.shard.split("/"))
    console = Console(width=max(Console().width, 140))
    with tempfile.TemporaryDirectory(prefix="mutation-") as tmp:
        clones = [make_clone(Path(tmp), f"w{k}") for k in range(args.workers)]
        equivalent = equivalent_keys(clones[0])
        targets = load_targets(clones[0], args.modules)
        mutants = {t.module: mutants_of(t.module, (clones[0] / t.module).read_text()) for t in targets}
        work: list[tuple[Target, Mutant]] = []
        totals: dict[str, int] = {}
        for target in targets:
            chosen, totals[target.module] = sample(target.module, mutants[target.module], args.per_module, args.seed,
                                                   equivalent, (index, count))
            work.extend((target, m) for m in chosen)
        stale = stale_entries(mutants, equivalent)
        equivalent = {key: why for key, why in equivalent.items() if key not in stale}
        console.print(f"{len(work)} mutants of {len(targets)} modules (seed {args.seed}, shard {args.shard}), "
                      f"{args.workers} workers, on the committed HEAD")
        baseline, failing = run_baselines(clones, targets, console)
        targets = [t for t in targets if t.module not in failing]
        work = [(t, m) for t, m in work if t.module not in failing]
        keep = {p.name for c in clones if (c / ".numba_cache").is_dir() for p in (c / ".numba_cache").iterdir()}
        jobs: queue.Queue = queue.Queue()
        for item in work:
            jobs.put(item)
        outcomes: list[Outcome] = []
        lock = threading.Lock()
        with Progress(console=console) as bar:
            task = bar.add_task("mutants", total=len(work))

            def worker(clone: Path) -> None:
                while True:
                    try:
                        target, mutant = jobs.get_nowait()
                    except queue.Empty:
                        return
                    limit = max(_MIN_TIMEOUT_S, 3.0 * baseline[target.module] + 30.0)  # a fresh numba compile too
                    outcome = mutate_and_test(clone, target, mutant, limit, keep)
                    with lock:
                        outcomes.append(outcome)
                        bar.advance(task)

            threads = [threading.Thread(target=worker, args=(c,)) for c in clones]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
    return report(console, targets, outcomes, totals, equivalent, stale, args)


def report(console: Console, targets: list[Target], outcomes: list[Outcome], totals: dict[str, int],
           equivalent: dict[tuple[str, str], str], stale: set[tuple[str, str]], args: argparse.Namespace) -> int:
    """Print the score per module, the survivors and the stale equivalent entries; write the JSON report."""
    table = Table(title=f"Mutation score (seed {args.seed}, {args.per_module or 'all'} per module, shard {args.shard})")
    for c in ("module", "points", "equivalent", "sampled", "killed", "survived", "score"):
        table.add_column(c, justify="right" if c != "module" else "left")
    for target in targets:
        mine = [o for o in outcomes if o.module == target.module]
        killed = sum(o.verdict != "survived" for o in mine)
        eq = sum(1 for (m, _) in equivalent if m == target.module)
        score = f"{100.0 * killed / len(mine):.0f} %" if mine else "-"
        table.add_row(target.module, str(totals[target.module]), str(eq), str(len(mine)), str(killed),
                      str(len(mine) - killed), score)
    console.print(table)
    survivors = sorted((o for o in outcomes if o.verdict == "survived"), key=lambda o: (o.module, o.description))
    for o in survivors:
        console.print(f"survived  {o.module}:{o.description}  [{o.operator}]", markup=False, highlight=False,
                      emoji=False)
    for module, description in sorted(stale):
        console.print(f"stale in equivalent.toml (no such mutant now): {module}:{description}", markup=False,
                      highlight=False, emoji=False)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"mutation-seed{args.seed}-{time.strftime('%Y%m%d-%H%M%S')}.json"
    path.write_text(json.dumps({"seed": args.seed, "per_module": args.per_module, "shard": args.shard,
                                "points": totals, "outcomes": [asdict(o) for o in outcomes]}, indent=1) + "\n")
    console.print(f"report: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
